//! The three conditionings behind the same [`QNetwork`]: a spec encoding ([`LogicQ`], the
//! paper's agent), a weight vector ([`WeightQ`], the linear baseline) and none ([`PlainQ`], the
//! single-spec DQN); plus [`BatchedQ`], `N` independent single-spec networks in one module.
//!
//! Acting helpers (`greedy`, `q_values_pairs`) run without autodiff on whatever device the model
//! lives on and return host values.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Int, Tensor};

use crate::nets::encoder::{SpecEncoder, SpecEncoderConfig};
use crate::nets::host::{HostParam, HostValues, ParamInit, greedy_rows, to_host};
use crate::nets::qnet::{
    DistinctRows, GradsMut, LinRef, QNetwork, QNetworkConfig, col_sums_into,
    input_weight_grad_into, mlp_tail, mlp_tail_backward_into,
};

// ---------------------------------------------------------------------------------------------
// Logic agent

/// Configuration of a [`LogicQ`] (spec encoder + Q-network).
#[derive(Config, Debug)]
pub struct LogicQConfig {
    /// The spec encoder.
    pub encoder: SpecEncoderConfig,
    /// Size of the state input.
    pub state_dim: usize,
    /// Number of actions.
    pub n_actions: usize,
    /// Hidden width of the Q-network.
    #[config(default = 128)]
    pub hidden: usize,
    /// Number of linear layers of the Q-network.
    #[config(default = 4)]
    pub layers: usize,
}

impl LogicQConfig {
    /// The Q-network's configuration (its condition is the encoding).
    pub fn q_config(&self) -> QNetworkConfig {
        QNetworkConfig::new(self.state_dim, 2 * self.encoder.hidden, self.n_actions)
            .with_hidden(self.hidden)
            .with_layers(self.layers)
    }

    /// A model with random initial weights.
    pub fn init(&self, device: &Device) -> LogicQ {
        self.init_with(&mut ParamInit::random(), device)
    }

    /// A model whose initial weights are fixed by `seed`.
    pub fn init_seeded(&self, device: &Device, seed: u64) -> LogicQ {
        self.init_with(&mut ParamInit::new(seed), device)
    }

    fn init_with(&self, init: &mut ParamInit, device: &Device) -> LogicQ {
        LogicQ {
            encoder: self.encoder.init_with(init, device),
            q: self.q_config().init_with(init, device),
        }
    }
}

/// The logic-conditioned agent: the spec encoder feeds the UVFA Q-network.
#[derive(Module, Debug)]
pub struct LogicQ {
    /// The spec encoder.
    pub encoder: SpecEncoder,
    /// The Q-network, conditioned on the encoding.
    pub q: QNetwork,
}

impl LogicQ {
    /// Encodes a padded batch of specs (see [`crate::nets::encoder::token_batch`]).
    ///
    /// # Shapes
    /// `tokens: [M, T]`, `lengths: [M]` → `[M, 2·hidden]` (128 by default).
    pub fn encode(&self, tokens: Tensor<2, Int>, lengths: &[usize]) -> Tensor<2> {
        self.encoder.forward(tokens, lengths)
    }

    /// Encodes spec token sequences given on the host, on `device` (the encoder's host path,
    /// no autodiff).
    pub fn encode_specs(&self, specs: &[Vec<u32>], device: &Device) -> Tensor<2> {
        self.encoder.encode_specs(specs, device)
    }

    /// Greedy actions. `enc: [1, C]` (one spec for all states) or `[B, C]` (one per state).
    ///
    /// # Shapes
    /// `states: [B, S]` → `B` actions.
    pub fn greedy(&self, states: Tensor<2>, enc: Tensor<2>) -> Vec<usize> {
        self.q.greedy(states, enc)
    }

    /// Host copy of the Q-values of every (spec, state) pair, row-major `[M, B, A]`
    /// (`enc: [M, C]`).
    pub fn q_values_pairs(&self, states: Tensor<2>, enc: Tensor<2>) -> Vec<f32> {
        self.q.q_values_pairs(states, enc)
    }
}

// ---------------------------------------------------------------------------------------------
// Linear (weight-vector) agent

/// Configuration of a [`WeightQ`] (the linear agent: the condition is the weight vector).
#[derive(Config, Debug)]
pub struct WeightQConfig {
    /// Number of objectives (size of a weight vector).
    pub n_objectives: usize,
    /// Size of the state input.
    pub state_dim: usize,
    /// Number of actions.
    pub n_actions: usize,
    /// Hidden width.
    #[config(default = 128)]
    pub hidden: usize,
    /// Number of linear layers.
    #[config(default = 4)]
    pub layers: usize,
}

impl WeightQConfig {
    /// The Q-network's configuration.
    pub fn q_config(&self) -> QNetworkConfig {
        QNetworkConfig::new(self.state_dim, self.n_objectives, self.n_actions)
            .with_hidden(self.hidden)
            .with_layers(self.layers)
    }

    /// A model with random initial weights.
    pub fn init(&self, device: &Device) -> WeightQ {
        WeightQ {
            q: self.q_config().init(device),
        }
    }

    /// A model whose initial weights are fixed by `seed`.
    pub fn init_seeded(&self, device: &Device, seed: u64) -> WeightQ {
        WeightQ {
            q: self.q_config().init_seeded(device, seed),
        }
    }
}

/// The linear agent: a Q-network conditioned on a weight vector.
#[derive(Module, Debug)]
pub struct WeightQ {
    /// The Q-network.
    pub q: QNetwork,
}

impl WeightQ {
    /// Greedy actions. `weights: [1, k]` (for all states) or `[B, k]` (one per state).
    pub fn greedy(&self, states: Tensor<2>, weights: Tensor<2>) -> Vec<usize> {
        self.q.greedy(states, weights)
    }

    /// Host copy of the Q-values of every (weight vector, state) pair, row-major `[M, B, A]`
    /// (`weights: [M, k]`).
    pub fn q_values_pairs(&self, states: Tensor<2>, weights: Tensor<2>) -> Vec<f32> {
        self.q.q_values_pairs(states, weights)
    }

    /// Greedy action of every (weight vector, state) pair, row-major `[M, B]`.
    pub fn greedy_pairs(&self, states: Tensor<2>, weights: Tensor<2>) -> Vec<usize> {
        self.q.greedy_pairs(states, weights)
    }
}

// ---------------------------------------------------------------------------------------------
// Single-spec DQN

/// Configuration of a [`PlainQ`] (no conditioning).
#[derive(Config, Debug)]
pub struct PlainQConfig {
    /// Size of the state input.
    pub state_dim: usize,
    /// Number of actions.
    pub n_actions: usize,
    /// Hidden width.
    #[config(default = 128)]
    pub hidden: usize,
    /// Number of linear layers.
    #[config(default = 4)]
    pub layers: usize,
}

impl PlainQConfig {
    /// The Q-network's configuration.
    pub fn q_config(&self) -> QNetworkConfig {
        QNetworkConfig::new(self.state_dim, 0, self.n_actions)
            .with_hidden(self.hidden)
            .with_layers(self.layers)
    }

    /// A model with random initial weights.
    pub fn init(&self, device: &Device) -> PlainQ {
        PlainQ {
            q: self.q_config().init(device),
        }
    }

    /// A model whose initial weights are fixed by `seed`.
    pub fn init_seeded(&self, device: &Device, seed: u64) -> PlainQ {
        PlainQ {
            q: self.q_config().init_seeded(device, seed),
        }
    }
}

/// The single-spec DQN: an unconditioned Q-network.
#[derive(Module, Debug)]
pub struct PlainQ {
    /// The Q-network (`cond_dim == 0`).
    pub q: QNetwork,
}

impl PlainQ {
    /// Q-values.
    ///
    /// # Shapes
    /// `states: [B, S]` → `[B, A]`.
    pub fn forward(&self, states: Tensor<2>) -> Tensor<2> {
        self.q.forward(states, None)
    }

    /// Greedy actions, one per state.
    pub fn greedy(&self, states: Tensor<2>) -> Vec<usize> {
        greedy_rows(self.forward(states))
    }

    /// Host copy of the Q-values, row-major `[B, A]`.
    pub fn q_values(&self, states: Tensor<2>) -> Vec<f32> {
        to_host(self.forward(states))
    }
}

// ---------------------------------------------------------------------------------------------
// N independent single-spec networks

/// Configuration of a [`BatchedQ`]: `n_nets` independent unconditioned Q-networks.
#[derive(Config, Debug)]
pub struct BatchedQConfig {
    /// Number of independent networks.
    pub n_nets: usize,
    /// Size of the state input.
    pub state_dim: usize,
    /// Number of actions.
    pub n_actions: usize,
    /// Hidden width.
    #[config(default = 128)]
    pub hidden: usize,
    /// Number of linear layers.
    #[config(default = 4)]
    pub layers: usize,
}

impl BatchedQConfig {
    /// Networks with random initial weights.
    pub fn init(&self, device: &Device) -> BatchedQ {
        self.init_with(&mut ParamInit::random(), device)
    }

    /// Networks whose initial weights are fixed by `seed`.
    pub fn init_seeded(&self, device: &Device, seed: u64) -> BatchedQ {
        self.init_with(&mut ParamInit::new(seed), device)
    }

    fn init_with(&self, init: &mut ParamInit, device: &Device) -> BatchedQ {
        let layers = self.layers.max(1);
        let n = self.n_nets;
        let mut weights = Vec::with_capacity(layers);
        let mut biases = Vec::with_capacity(layers);
        for l in 0..layers {
            let d_in = if l == 0 { self.state_dim } else { self.hidden };
            let d_out = if l + 1 == layers {
                self.n_actions
            } else {
                self.hidden
            };
            let bound = 1.0 / (d_in.max(1) as f32).sqrt();
            weights.push(init.uniform([n, d_in, d_out], bound, device));
            biases.push(init.uniform([n, 1, d_out], bound, device));
        }
        BatchedQ { weights, biases }
    }
}

/// `N` independent unconditioned Q-networks evaluated with batched matmuls.
#[derive(Module, Debug)]
pub struct BatchedQ {
    /// Per layer: weights `[N, in, out]`.
    pub weights: Vec<Param<Tensor<3>>>,
    /// Per layer: biases `[N, 1, out]`.
    pub biases: Vec<Param<Tensor<3>>>,
}

impl BatchedQ {
    /// Number of networks.
    pub fn n_nets(&self) -> usize {
        self.weights.first().map_or(0, |w| w.shape().dims::<3>()[0])
    }

    /// Q-values of every network on its own states.
    ///
    /// # Shapes
    /// `states: [N, B, S]` → `[N, B, A]`.
    pub fn forward(&self, states: Tensor<3>) -> Tensor<3> {
        let mut x = states;
        let last = self.weights.len().saturating_sub(1);
        for (l, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            x = x.matmul(w.val()) + b.val();
            if l < last {
                x = relu(x);
            }
        }
        x
    }

    /// Greedy actions, row-major `[N, B]`.
    pub fn greedy(&self, states: Tensor<3>) -> Vec<usize> {
        greedy_rows(self.forward(states))
    }

    /// Host copy of the Q-values, row-major `[N, B, A]`.
    pub fn q_values(&self, states: Tensor<3>) -> Vec<f32> {
        to_host(self.forward(states))
    }

    /// Network `i` as a [`PlainQ`] (a copy of its weights).
    pub fn net(&self, i: usize) -> PlainQ {
        let mut layers = self.weights.iter().zip(&self.biases).map(|(w, b)| {
            let [n, d_in, d_out] = w.shape().dims();
            let i = i.min(n.saturating_sub(1));
            let wi = w.val().slice(i..i + 1).reshape([d_in, d_out]);
            let bi = b.val().slice(i..i + 1).reshape([d_out]);
            burn::nn::Linear {
                weight: Param::from_tensor(wi),
                bias: Some(Param::from_tensor(bi)),
            }
        });
        let first_state = layers.next().expect("at least one layer");
        PlainQ {
            q: QNetwork {
                first_state,
                first_cond: None,
                rest: layers.collect(),
            },
        }
    }
}

/// A [`BatchedQ`]'s parameters on the host, for the learners' forward and backward passes.
pub struct HostBatched {
    n: usize,
    /// Per layer: weights `[N, in, out]`, biases `[N, out]`, `in`, `out`.
    layers: Vec<(HostParam, HostParam, usize, usize)>,
}

/// What [`HostBatched::forward`] keeps for [`HostBatched::backward`].
pub struct BatchedTape {
    rows: usize,
    /// Per network, its distinct states (the pass ran on those only, see [`DistinctRows`]).
    distinct: Vec<DistinctRows>,
    /// Per network, its distinct states `[n_i, S]`.
    states: Vec<Vec<f32>>,
    /// Per network, the kept activations of its further layers.
    acts: Vec<Vec<Vec<f32>>>,
}

impl HostBatched {
    /// `q`'s parameters, read from `values`.
    pub(crate) fn of(q: &BatchedQ, values: HostValues<'_>) -> Self {
        let layers = q
            .weights
            .iter()
            .zip(&q.biases)
            .map(|(w, b)| {
                let [_, d_in, d_out] = w.shape().dims::<3>();
                (values.read(w), values.read(b), d_in, d_out)
            })
            .collect();
        Self {
            n: q.n_nets(),
            layers,
        }
    }

    /// Layer `l` of network `i`.
    fn layer(&self, i: usize, l: usize) -> LinRef<'_> {
        let (w, b, d_in, d_out) = &self.layers[l];
        LinRef {
            w: &w[i * d_in * d_out..(i + 1) * d_in * d_out],
            b: &b[i * d_out..(i + 1) * d_out],
            d_in: *d_in,
            d_out: *d_out,
        }
    }

    /// Q-values `[N·B, A]` of `states` `[N·B, S]` (network-major: network `i` on rows
    /// `i·B..(i+1)·B`); with `keep`, the tape.
    pub(crate) fn forward(
        &self,
        states: &[f32],
        rows: usize,
        keep: bool,
    ) -> (Vec<f32>, Option<BatchedTape>) {
        let n = self.n.max(1);
        let b = rows / n;
        let s = self.layers.first().map_or(0, |l| l.2);
        let a_out = self.layers.last().map_or(0, |l| l.3);
        let mut q = Vec::new();
        let kept_n = if keep { n } else { 0 };
        let (mut acts, mut distincts, mut kept_states) = (
            Vec::with_capacity(kept_n),
            Vec::with_capacity(kept_n),
            Vec::with_capacity(kept_n),
        );
        for i in 0..self.n {
            let own = &states[i * b * s..(i + 1) * b * s];
            let mut distinct = DistinctRows::of(own, b, s);
            let first = self.layer(i, 0);
            let a = first.forward_input(distinct.rows(own), distinct.len());
            let rest: Vec<LinRef<'_>> = (1..self.layers.len()).map(|l| self.layer(i, l)).collect();
            let (out, kept) = mlp_tail(&rest, a, distinct.len(), keep);
            q.extend_from_slice(&distinct.expand(out, 1, a_out));
            if keep {
                acts.push(kept);
                kept_states.push(distinct.take_rows(own, s));
                distincts.push(distinct);
            }
        }
        let tape = keep.then_some(BatchedTape {
            rows,
            distinct: distincts,
            states: kept_states,
            acts,
        });
        (q, tape)
    }

    /// The gradients `(weights [N, in, out], biases [N, out])` of every layer from `dq` `[N·B, A]`.
    pub(crate) fn backward(&self, tape: BatchedTape, dq: &[f32]) -> Vec<(Vec<f32>, Vec<f32>)> {
        let n = self.n.max(1);
        let b = tape.rows / n;
        // Each network's gradients are written straight into its part of the `[N, …]` buffers.
        let mut grads: Vec<(Vec<f32>, Vec<f32>)> = self
            .layers
            .iter()
            .map(|(w, bias, _, _)| (vec![0.0f32; w.len()], vec![0.0f32; bias.len()]))
            .collect();
        let a_out = self.layers.last().map_or(0, |l| l.3);
        for i in 0..self.n {
            let rest: Vec<LinRef<'_>> = (1..self.layers.len()).map(|l| self.layer(i, l)).collect();
            let distinct = &tape.distinct[i];
            let d = distinct.reduce(dq[i * b * a_out..(i + 1) * b * a_out].to_vec(), 1, a_out);
            let rows = distinct.len();
            let mut parts = grads.iter_mut().zip(&self.layers).map(|((gw, gb), l)| {
                let (d_in, d_out) = (l.2, l.3);
                (
                    &mut gw[i * d_in * d_out..(i + 1) * d_in * d_out],
                    &mut gb[i * d_out..(i + 1) * d_out],
                )
            });
            let (dw0, db0) = parts.next().expect("at least one layer");
            let mut out: Vec<GradsMut<'_>> = parts.collect();
            let da = mlp_tail_backward_into(&rest, &tape.acts[i], d, rows, &mut out);
            let first = self.layer(i, 0);
            input_weight_grad_into(dw0, &tape.states[i], rows, &da, first.d_in, first.d_out);
            col_sums_into(db0, &da);
        }
        grads
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;

    fn dev() -> Device {
        Device::flex()
    }

    fn rand3(seed: u64, shape: [usize; 3], d: &Device) -> Tensor<3> {
        let n = shape.iter().product();
        Tensor::from_data(
            TensorData::new(ParamInit::new(seed).uniform_vec(n, 1.0), shape),
            d,
        )
    }

    #[test]
    fn logic_shapes_and_greedy() {
        let d = dev();
        let m = LogicQConfig::new(SpecEncoderConfig::new(12), 9, 4).init_seeded(&d, 1);
        let enc = m.encode_specs(&[vec![1, 2, 3], vec![4, 5]], &d);
        assert_eq!(enc.dims(), [2, 128]);
        let s = rand3(2, [1, 5, 9], &d).reshape([5, 9]);
        assert_eq!(m.q.forward_pairs(s.clone(), enc.clone()).dims(), [2, 5, 4]);
        let g = m.greedy(s.clone(), enc.clone().slice(0..1));
        assert_eq!(g.len(), 5);
        let pairs = m.q.greedy_pairs(s.clone(), enc.clone());
        assert_eq!(&pairs[..5], &g[..]);
        assert_eq!(m.q_values_pairs(s, enc).len(), 2 * 5 * 4);
    }

    #[test]
    fn weight_and_plain_shapes() {
        let d = dev();
        let w = WeightQConfig::new(3, 9, 4).init_seeded(&d, 1);
        let s = rand3(2, [1, 5, 9], &d).reshape([5, 9]);
        let ws = rand3(3, [1, 2, 3], &d).reshape([2, 3]);
        assert_eq!(w.q.forward_pairs(s.clone(), ws.clone()).dims(), [2, 5, 4]);
        assert_eq!(w.greedy(s.clone(), ws.slice(0..1)).len(), 5);
        let p = PlainQConfig::new(9, 4).init_seeded(&d, 1);
        assert_eq!(p.forward(s.clone()).dims(), [5, 4]);
        assert_eq!(p.greedy(s).len(), 5);
    }

    #[test]
    fn batched_net_equals_plain_net() {
        let d = dev();
        let bq = BatchedQConfig::new(3, 6, 4).init_seeded(&d, 7);
        assert_eq!(bq.n_nets(), 3);
        let s = rand3(8, [3, 5, 6], &d);
        let all = to_host(bq.forward(s.clone()));
        for i in 0..3 {
            let si = s.clone().slice(i..i + 1).reshape([5, 6]);
            let alone = to_host(bq.net(i).forward(si));
            for (a, b) in alone.iter().zip(&all[i * 20..(i + 1) * 20]) {
                assert!((a - b).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn batched_host_backward_matches_autodiff() {
        let ad = dev().autodiff();
        let bq = BatchedQConfig::new(3, 6, 4)
            .with_hidden(8)
            .init_seeded(&ad, 9);
        // Network 1's rows 3 and 4 repeat its rows 0 and 1 (the pass runs on its distinct rows).
        let mut sv = to_host(rand3(10, [3, 5, 6], &ad).inner());
        sv.copy_within(30..42, 48);
        let s = Tensor::<3>::from_data(TensorData::new(sv, [3, 5, 6]), &ad);
        let g_out = ParamInit::new(11).uniform_vec(3 * 5 * 4, 1.0);
        let out = bq.forward(s.clone());
        let g_t = Tensor::<3>::from_data(TensorData::new(g_out.clone(), [3, 5, 4]), &ad);
        let grads = (out.clone() * g_t).sum().backward();
        let host = HostBatched::of(&bq, HostValues::backend());
        let (values, tape) = host.forward(&to_host(s.inner()), 15, true);
        for (x, y) in values.iter().zip(to_host(out.inner())) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
        let g = host.backward(tape.unwrap(), &g_out);
        for (l, ((w, b), (gw, gb))) in bq.weights.iter().zip(&bq.biases).zip(&g).enumerate() {
            for (want, got) in [(w, gw), (b, gb)] {
                let want = to_host(want.val().grad(&grads).unwrap());
                assert_eq!(want.len(), got.len(), "layer {l}");
                for (x, y) in want.iter().zip(got) {
                    assert!((x - y).abs() < 1e-4, "layer {l}: {x} vs {y}");
                }
            }
        }
    }
}
