//! The UVFA Q-network: `[state, condition] → 4 linear layers (hidden 128, ReLU) → one Q-value per action`.
//!
//! The first layer is split as `W_s·s + W_c·c + b`, so that [`QNetwork::forward_pairs`] (every
//! condition paired with every state) costs `B + M` rows in the first layer instead of `B·M`.
//!
//! Parameters are initialised like PyTorch's `nn.Linear` (uniform in `±1/sqrt(fan_in)`), from a
//! seeded ChaCha8 stream, so that a seed fixes the initial weights on every backend.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::Linear;
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// A seeded parameter initialiser (uniform `±bound`), shared by the agent's modules.
pub(crate) struct ParamInit {
    rng: ChaCha8Rng,
}

impl ParamInit {
    /// A stream fixed by `seed`.
    pub(crate) fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// A stream from a fresh random seed (for the configs' plain `init`).
    pub(crate) fn random() -> Self {
        Self::new(rand::random::<u64>())
    }

    /// `n` values uniform in `[-bound, bound)`.
    pub(crate) fn uniform_vec(&mut self, n: usize, bound: f32) -> Vec<f32> {
        (0..n)
            .map(|_| {
                if bound > 0.0 {
                    self.rng.random_range(-bound..bound)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// A parameter of the given shape, uniform in `±bound`.
    pub(crate) fn uniform<const D: usize>(
        &mut self,
        shape: [usize; D],
        bound: f32,
        device: &Device,
    ) -> Param<Tensor<D>> {
        let n = shape.iter().product();
        let values = self.uniform_vec(n, bound);
        Param::from_tensor(Tensor::from_data(TensorData::new(values, shape), device))
    }

    /// A PyTorch-style linear layer `[d_in → d_out]` (weight `[d_in, d_out]`).
    pub(crate) fn linear(
        &mut self,
        d_in: usize,
        d_out: usize,
        bias: bool,
        fan_in: usize,
        device: &Device,
    ) -> Linear {
        let bound = 1.0 / (fan_in.max(1) as f32).sqrt();
        let weight = self.uniform([d_in, d_out], bound, device);
        let bias = bias.then(|| self.uniform([d_out], bound, device));
        Linear { weight, bias }
    }
}

/// Configuration of a [`QNetwork`].
#[derive(Config, Debug)]
pub struct QNetworkConfig {
    /// Size of the state input.
    pub state_dim: usize,
    /// Size of the conditioning input (spec encoding or weight vector); 0 for none.
    pub cond_dim: usize,
    /// Number of actions (outputs).
    pub n_actions: usize,
    /// Hidden width.
    #[config(default = 128)]
    pub hidden: usize,
    /// Number of linear layers (at least 1; the last maps to `n_actions`).
    #[config(default = 4)]
    pub layers: usize,
}

impl QNetworkConfig {
    /// A network with random initial weights.
    pub fn init(&self, device: &Device) -> QNetwork {
        self.init_with(&mut ParamInit::random(), device)
    }

    /// A network whose initial weights are fixed by `seed`.
    pub fn init_seeded(&self, device: &Device, seed: u64) -> QNetwork {
        self.init_with(&mut ParamInit::new(seed), device)
    }

    pub(crate) fn init_with(&self, init: &mut ParamInit, device: &Device) -> QNetwork {
        let layers = self.layers.max(1);
        let fan_in = self.state_dim + self.cond_dim;
        let first_out = if layers == 1 {
            self.n_actions
        } else {
            self.hidden
        };
        let first_state = init.linear(self.state_dim, first_out, true, fan_in, device);
        let first_cond = (self.cond_dim > 0)
            .then(|| init.linear(self.cond_dim, first_out, false, fan_in, device));
        let mut rest = Vec::new();
        for l in 1..layers {
            let d_out = if l + 1 == layers {
                self.n_actions
            } else {
                self.hidden
            };
            rest.push(init.linear(self.hidden, d_out, true, self.hidden, device));
        }
        QNetwork {
            first_state,
            first_cond,
            rest,
        }
    }
}

/// The UVFA Q-network (see the module docs). Input `[state, cond]`, output one Q-value per action.
#[derive(Module, Debug)]
pub struct QNetwork {
    /// First layer, state part `W_s` and the bias: `[state_dim → hidden]`.
    pub first_state: Linear,
    /// First layer, condition part `W_c` (no bias): `[cond_dim → hidden]`; `None` when `cond_dim == 0`.
    pub first_cond: Option<Linear>,
    /// The remaining layers (ReLU between them; the last outputs the Q-values).
    pub rest: Vec<Linear>,
}

impl QNetwork {
    /// Size of the state input.
    pub fn state_dim(&self) -> usize {
        self.first_state.weight.shape().dims::<2>()[0]
    }

    /// Size of the condition input (0 for none).
    pub fn cond_dim(&self) -> usize {
        self.first_cond
            .as_ref()
            .map_or(0, |l| l.weight.shape().dims::<2>()[0])
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        match self.rest.last() {
            Some(l) => l.weight.shape().dims::<2>()[1],
            None => self.first_state.weight.shape().dims::<2>()[1],
        }
    }

    fn tail(&self, mut x: Tensor<2>) -> Tensor<2> {
        for layer in &self.rest {
            x = layer.forward(relu(x));
        }
        x
    }

    /// Q-values of states under (row-aligned) conditions.
    ///
    /// # Shapes
    /// `states: [B, S]`, `cond: [B, C]` (or `[1, C]`, broadcast to every state; `None` when
    /// `cond_dim == 0`) → `[B, A]`.
    pub fn forward(&self, states: Tensor<2>, cond: Option<Tensor<2>>) -> Tensor<2> {
        let mut x = self.first_state.forward(states);
        if let (Some(layer), Some(c)) = (&self.first_cond, cond) {
            x = x + c.matmul(layer.weight.val());
        }
        self.tail(x)
    }

    /// Q-values of every `(condition m, state b)` pair.
    ///
    /// # Shapes
    /// `states: [B, S]`, `cond: [M, C]` → `[M, B, A]` (row `m` = condition `m`).
    pub fn forward_pairs(&self, states: Tensor<2>, cond: Tensor<2>) -> Tensor<3> {
        let [b, _] = states.dims();
        let [m, _] = cond.dims();
        let xs = self.first_state.forward(states); // [B, H]
        let h = xs.dims()[1];
        let x = match &self.first_cond {
            Some(layer) => {
                let xc = cond.matmul(layer.weight.val()); // [M, H]
                xs.unsqueeze_dim::<3>(0) + xc.unsqueeze_dim::<3>(1) // [M, B, H]
            }
            None => xs.unsqueeze_dim::<3>(0).repeat_dim(0, m),
        };
        let out = self.tail(x.reshape([m * b, h]));
        let a = out.dims()[1];
        out.reshape([m, b, a])
    }
}

/// Index of the largest value of each row of a row-major `[rows × cols]` host buffer.
pub fn argmax_rows(values: &[f32], cols: usize) -> Vec<usize> {
    if cols == 0 {
        return Vec::new();
    }
    values
        .chunks(cols)
        .map(|row| {
            let mut best = 0;
            for (i, v) in row.iter().enumerate() {
                if *v > row[best] {
                    best = i;
                }
            }
            best
        })
        .collect()
}

/// Host copy of a float tensor (row-major).
pub fn to_host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data_as::<f32>()
        .try_into_vec::<f32>()
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dev() -> Device {
        Device::flex()
    }

    fn rand_tensor(init: &mut ParamInit, shape: [usize; 2], device: &Device) -> Tensor<2> {
        let n = shape[0] * shape[1];
        Tensor::from_data(TensorData::new(init.uniform_vec(n, 1.0), shape), device)
    }

    #[test]
    fn shapes() {
        let d = dev();
        let q = QNetworkConfig::new(10, 6, 4).init_seeded(&d, 1);
        assert_eq!(q.state_dim(), 10);
        assert_eq!(q.cond_dim(), 6);
        assert_eq!(q.n_actions(), 4);
        let mut r = ParamInit::new(3);
        let s = rand_tensor(&mut r, [5, 10], &d);
        let c = rand_tensor(&mut r, [5, 6], &d);
        assert_eq!(q.forward(s.clone(), Some(c.clone())).dims(), [5, 4]);
        assert_eq!(q.forward_pairs(s, c.slice(0..3)).dims(), [3, 5, 4]);
        let p = QNetworkConfig::new(10, 0, 4).init_seeded(&d, 1);
        assert_eq!(p.rest.len(), 3);
        let s = rand_tensor(&mut r, [5, 10], &d);
        assert_eq!(p.forward(s, None).dims(), [5, 4]);
    }

    #[test]
    fn forward_pairs_matches_expanded_forward() {
        let d = dev();
        let q = QNetworkConfig::new(7, 5, 4).init_seeded(&d, 2);
        let mut r = ParamInit::new(9);
        let (b, m) = (6, 3);
        let s = rand_tensor(&mut r, [b, 7], &d);
        let c = rand_tensor(&mut r, [m, 5], &d);
        let pairs = to_host(q.forward_pairs(s.clone(), c.clone()));
        for mi in 0..m {
            let cm = c.clone().slice(mi..mi + 1).repeat_dim(0, b);
            let direct = to_host(q.forward(s.clone(), Some(cm)));
            let got = &pairs[mi * b * 4..(mi + 1) * b * 4];
            for (x, y) in direct.iter().zip(got) {
                assert!((x - y).abs() < 1e-5, "{x} vs {y}");
            }
        }
    }

    #[test]
    fn seed_fixes_init() {
        let d = dev();
        let a = QNetworkConfig::new(3, 2, 4).init_seeded(&d, 5);
        let b = QNetworkConfig::new(3, 2, 4).init_seeded(&d, 5);
        let c = QNetworkConfig::new(3, 2, 4).init_seeded(&d, 6);
        let wa = to_host(a.rest[0].weight.val());
        assert_eq!(wa, to_host(b.rest[0].weight.val()));
        assert_ne!(wa, to_host(c.rest[0].weight.val()));
    }

    #[test]
    fn argmax_rows_works() {
        assert_eq!(argmax_rows(&[1.0, 3.0, 2.0, 5.0, 0.0, -1.0], 3), vec![1, 0]);
    }
}
