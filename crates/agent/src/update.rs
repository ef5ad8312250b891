//! One DQN learning step (the hot path), for every conditioning: one generic [`Learner`].
//!
//! A learner holds the online model on `device.autodiff()`, a target copy without autodiff (the
//! encoder included, for the logic agent) and an Adam optimiser. A step computes
//! `y = r + bootstrap · Q̂(s', a*)` with `a* = argmax_a Q(s', a)` (Double DQN) or
//! `argmax_a Q̂(s', a)` (plain DQN), the Huber loss of `Q(s, a)` against `y` (mean over all rows),
//! backpropagates, optionally clips each parameter's gradient norm, and applies Adam.
//!
//! What differs between the conditionings — how a model turns states and conditions into
//! Q-values, and how its gradients are collected — is the [`QModel`] trait, implemented by
//! [`LogicQ`] (spec tokens through the encoder, whose backward pass is hand-written), [`WeightQ`]
//! (weight vectors), [`PlainQ`] (none) and [`BatchedQ`] (`N` unconditioned networks at once).

use burn::config::Config;
use burn::module::Module;
use burn::nn::loss::{HuberLossConfig, Reduction};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::store::RecordError;
use burn::tensor::{Bytes, Device, Gradients, Int, Tensor, TensorData};

use std::collections::HashMap;
use std::time::{Duration, Instant};

use crate::encoder::{EncoderTape, token_batch};
use crate::model::{BatchedQ, LogicQ, PlainQ, WeightQ};
use crate::qnet::to_host;

/// Settings of a learning step.
#[derive(Config, Debug)]
pub struct UpdateConfig {
    /// Adam learning rate.
    #[config(default = 5e-4)]
    pub lr: f64,
    /// Double DQN: the online network picks the next action, the target network values it.
    #[config(default = true)]
    pub double_dqn: bool,
    /// Huber loss threshold δ.
    #[config(default = 1.0)]
    pub huber_delta: f32,
    /// Gradient clipping: maximum L2 norm of each parameter's gradient; `≤ 0` turns it off.
    #[config(default = 10.0)]
    pub grad_clip: f32,
    /// Adam's ε (PyTorch's default).
    #[config(default = 1e-8)]
    pub adam_epsilon: f32,
}

/// A relabelled batch: `B` tuples × `M` conditions (specs or weight vectors).
///
/// For the unconditioned models `M = 1`; for [`BatchedQ`] the `N` networks play the role of `M`,
/// each with its own `B` tuples (`states` and `actions` are then `[N·B]` rows, network-major).
#[derive(Clone, Debug, Default)]
pub struct PairBatch {
    /// States, row-major `[B, S]`.
    pub states: Vec<f32>,
    /// Next states, row-major `[B, S]`.
    pub next_states: Vec<f32>,
    /// Actions taken, `[B]`.
    pub actions: Vec<usize>,
    /// Scalar rewards `[M·B]` (row `m` = condition `m`), already scalarised (and n-step summed)
    /// by the caller.
    pub rewards: Vec<f32>,
    /// Factor on the bootstrapped value, `γ^k·(1 − terminated)`: `[M·B]`, or `[B]` shared by all
    /// conditions.
    pub bootstrap: Vec<f32>,
}

/// Where the time of one update went (wall clock; exact on eager CPU backends, on lazy GPU
/// backends the work may be charged to a later phase).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateTimings {
    /// Online encoder forward, logic agent only.
    pub encoder: Duration,
    /// Target encoder forward, logic agent only.
    pub target_encoder: Duration,
    /// Online Q-network forward on the `M·B` pairs (with autodiff), and `Q(s, a)`.
    pub q_forward: Duration,
    /// TD targets: target Q-network (and online, for Double DQN) on the next states.
    pub target_q: Duration,
    /// Huber loss and the autodiff backward pass (Q-network, down to the encodings).
    pub backward: Duration,
    /// Hand-written backward pass through the encoder (logic agent only).
    pub encoder_backward: Duration,
    /// Gradient collection, clipping and the Adam step.
    pub optimizer: Duration,
}

impl UpdateTimings {
    /// Sum of all phases.
    pub fn total(&self) -> Duration {
        self.encoder
            + self.target_encoder
            + self.q_forward
            + self.target_q
            + self.backward
            + self.encoder_backward
            + self.optimizer
    }
}

impl std::ops::AddAssign for UpdateTimings {
    fn add_assign(&mut self, o: Self) {
        self.encoder += o.encoder;
        self.target_encoder += o.target_encoder;
        self.q_forward += o.q_forward;
        self.target_q += o.target_q;
        self.backward += o.backward;
        self.encoder_backward += o.encoder_backward;
        self.optimizer += o.optimizer;
    }
}

fn float2(values: &[f32], shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(values.to_vec(), shape), device)
}

fn adam(cfg: &UpdateConfig, device: &Device) -> ModuleOptimizer {
    let clip = (cfg.grad_clip > 0.0).then_some(burn::grad_clipping::GradientClippingConfig::Norm(
        cfg.grad_clip,
    ));
    crate::adam::fused_or_burn_adam(cfg.adam_epsilon, clip, device)
}

/// `bootstrap` repeated to `rows` values (it is either `[rows]` or `[rows / m]`).
fn expand(bootstrap: &[f32], rows: usize) -> Vec<f32> {
    if bootstrap.len() == rows || bootstrap.is_empty() {
        let mut v = bootstrap.to_vec();
        v.resize(rows, 0.0);
        v
    } else {
        bootstrap.iter().copied().cycle().take(rows).collect()
    }
}

/// TD targets `[R]` on the plain device: `r + bootstrap · Q̂(s', a*)`.
///
/// `q_next_target: [R, A]` from the target network; `q_next_online: [R, A]` from the online
/// network (Double DQN) or `None` (max over the target's values).
pub fn td_target(
    q_next_target: Tensor<2>,
    q_next_online: Option<Tensor<2>>,
    rewards: &[f32],
    bootstrap: &[f32],
) -> Tensor<1> {
    let device = q_next_target.device();
    let [rows, _] = q_next_target.dims();
    let next = match q_next_online {
        Some(online) => q_next_target.gather(1, online.argmax(1)),
        None => q_next_target.max_dim(1),
    }
    .reshape([rows]);
    let mut r = rewards.to_vec();
    r.resize(rows, 0.0);
    let r: Tensor<1> = Tensor::from_data(TensorData::new(r, [rows]), &device);
    let boot: Tensor<1> =
        Tensor::from_data(TensorData::new(expand(bootstrap, rows), [rows]), &device);
    r + boot * next
}

/// `Q(s, a)` of each row: `q: [R, A]`, `actions: [B]` repeated for the `R / B` conditions → `[R]`.
fn q_taken(q: Tensor<2>, actions: &[usize], device: &Device) -> Tensor<1> {
    let [rows, _] = q.dims();
    let idx: Vec<i64> = actions
        .iter()
        .map(|&a| a as i64)
        .cycle()
        .take(rows)
        .collect();
    let idx: Tensor<2, Int> = Tensor::from_data(TensorData::new(idx, [rows, 1]), device);
    q.gather(1, idx).reshape([rows])
}

// ---------------------------------------------------------------------------------------------
// What a model contributes to the step

/// A Q-model the generic [`Learner`] can train: how it turns `B` states and `M` conditions into
/// Q-values for every (condition, state) pair, and how its parameter gradients are collected.
///
/// Rows are condition-major: row `m·B + b` is condition `m` on state `b`.
pub trait QModel: Module + Clone {
    /// The conditions of a batch on the host: spec token sequences, weight vectors, or `()`.
    type Conds;
    /// What the online forward pass leaves for [`QModel::gradients`] (the encoder's tape).
    type Tape;
    /// What the target side keeps between updates until the target network changes.
    type Cache: Default;

    /// The number `M` of condition rows (1 for an unconditioned model).
    fn n_conds(&self, conds: &Self::Conds) -> usize;

    /// Online `Q(s, ·)` `[M·B, A]` of `states: [B, S]` (on the autodiff device `ad`), and the
    /// tape of the pass. Adds its time to `tm`.
    fn online_q(
        &self,
        states: Tensor<2>,
        conds: &Self::Conds,
        ad: &Device,
        tm: &mut UpdateTimings,
    ) -> (Tensor<2>, Self::Tape);

    /// Online `Q(s', ·)` `[M·B, A]` without autodiff (Double DQN's choice of `a*`).
    fn online_next_q(&self, tape: &Self::Tape, next: Tensor<2>, conds: &Self::Conds) -> Tensor<2>;

    /// Target `Q̂(s', ·)` `[M·B, A]` (`self` is the target model; `device` the plain device).
    fn target_q(
        &self,
        cache: &mut Self::Cache,
        next: Tensor<2>,
        conds: &Self::Conds,
        device: &Device,
        tm: &mut UpdateTimings,
    ) -> Tensor<2>;

    /// The parameter gradients after `loss.backward()` (`self` is the online model).
    fn gradients(
        &self,
        grads: &mut Gradients,
        tape: Self::Tape,
        tm: &mut UpdateTimings,
    ) -> GradientsParams;
}

// ---------------------------------------------------------------------------------------------
// The learner

/// The DQN learner of any [`QModel`]: online and target models, Adam, the step settings.
pub struct Learner<M: QModel> {
    online: M,
    target: M,
    cache: M::Cache,
    optim: ModuleOptimizer,
    cfg: UpdateConfig,
    lr: f64,
    /// The plain device (targets, acting).
    device: Device,
    /// `device.autodiff()` (the online model).
    ad: Device,
}

impl<M: QModel> Learner<M> {
    /// A fresh model made by `init` on the autodiff device (e.g. `|ad| cfg.init_seeded(ad, seed)`);
    /// the target starts as a copy of it.
    pub fn new(update: &UpdateConfig, device: &Device, init: impl FnOnce(&Device) -> M) -> Self {
        let device = device.clone().inner();
        let ad = device.clone().autodiff();
        let online = init(&ad);
        Self {
            target: online.valid(),
            online,
            cache: M::Cache::default(),
            optim: adam(update, &device),
            cfg: update.clone(),
            lr: update.lr,
            device,
            ad,
        }
    }

    /// Starts from an existing model (warm start, resume); the target starts as a copy of it.
    pub fn from_model(model: M, update: &UpdateConfig, device: &Device) -> Self {
        Self::new(update, device, |ad| {
            model
                .valid()
                .to_device(&ad.clone().inner())
                .fork(ad)
                .train()
        })
    }

    /// A copy of the online model without autodiff (for acting, evaluation and saving).
    pub fn model(&self) -> M {
        self.online.valid()
    }

    /// A copy of the target model.
    pub fn target_model(&self) -> M {
        self.target.clone()
    }

    /// Copies the online weights into the target network (and forgets the target cache).
    pub fn sync_target(&mut self) {
        self.target = self.online.valid();
        self.cache = M::Cache::default();
    }

    /// Replaces the target model (e.g. when resuming from a checkpoint).
    pub fn set_target(&mut self, target: M) {
        self.target = target.valid().to_device(&self.device);
        self.cache = M::Cache::default();
    }

    /// The target side's cache (the logic agent's target encodings).
    pub fn cache(&self) -> &M::Cache {
        &self.cache
    }

    /// Replaces the target side's cache (after [`Self::set_target`], when resuming).
    pub fn set_cache(&mut self, cache: M::Cache) {
        self.cache = cache;
    }

    /// Sets the learning rate of the following steps.
    pub fn set_lr(&mut self, lr: f64) {
        self.lr = lr;
    }

    /// The current learning rate.
    pub fn lr(&self) -> f64 {
        self.lr
    }

    /// The step settings.
    pub fn config(&self) -> &UpdateConfig {
        &self.cfg
    }

    /// The plain (non-autodiff) device the learner works on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The optimiser state as bytes (burnpack), for checkpoints.
    pub fn optimizer_bytes(&self) -> Result<Vec<u8>, RecordError> {
        Ok(self.optim.to_record().into_bytes()?.to_vec())
    }

    /// Restores the optimiser state from [`Self::optimizer_bytes`].
    pub fn load_optimizer_bytes(&mut self, bytes: &[u8]) -> Result<(), RecordError> {
        let record =
            burn::optim::OptimizerRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))?;
        self.optim = adam(&self.cfg, &self.device).load_record(record);
        Ok(())
    }

    /// One learning step on `batch` relabelled with `conds`; returns the loss.
    pub fn update(&mut self, batch: &PairBatch, conds: &M::Conds) -> f32 {
        self.update_timed(batch, conds).0
    }

    /// [`Self::update`], also returning where the time went.
    pub fn update_timed(&mut self, batch: &PairBatch, conds: &M::Conds) -> (f32, UpdateTimings) {
        let mut tm = UpdateTimings::default();
        let b = batch.actions.len();
        if b == 0 || self.online.n_conds(conds) == 0 {
            return (0.0, tm);
        }
        let s = batch.states.len() / b;
        let (dev, ad) = (self.device.clone(), self.ad.clone());
        let next = float2(&batch.next_states, [b, s], &dev);

        // 1. The target network's side: Q̂(s', ·) of every pair.
        let q_next_t = self
            .target
            .target_q(&mut self.cache, next.clone(), conds, &dev, &mut tm);

        // 2. The online side: Q(s, a) of every pair (autodiff), and for Double DQN the online
        //    network's choice of a* on the next states.
        let states = float2(&batch.states, [b, s], &ad);
        let (q, tape) = self.online.online_q(states, conds, &ad, &mut tm);
        let t0 = Instant::now();
        let q_sa = q_taken(q, &batch.actions, &ad);
        let t1 = Instant::now();
        let q_next_o = self
            .cfg
            .double_dqn
            .then(|| self.online.online_next_q(&tape, next, conds));
        let y = td_target(q_next_t, q_next_o, &batch.rewards, &batch.bootstrap);
        tm.q_forward += t1 - t0;
        tm.target_q += t1.elapsed();

        // 3. Huber loss, backward, Adam.
        let t2 = Instant::now();
        let loss = HuberLossConfig::new(self.cfg.huber_delta).init().forward(
            q_sa,
            y.autodiff(),
            Reduction::Mean,
        );
        let value = to_host(loss.clone().inner())
            .first()
            .copied()
            .unwrap_or(f32::NAN);
        let mut grads = loss.backward();
        tm.backward += t2.elapsed();
        let params = self.online.gradients(&mut grads, tape, &mut tm);
        let t3 = Instant::now();
        let online = self.online.clone();
        self.online = self.optim.step(self.lr, online, params);
        tm.optimizer += t3.elapsed();
        (value, tm)
    }
}

// ---------------------------------------------------------------------------------------------
// The logic agent: spec tokens through the encoder

/// Target encodings `[1, C]` by token sequence, valid until the target network changes: a spec
/// seen again within a target period costs no target-encoder work. This is exact.
pub type TargetEncodings = HashMap<Vec<u32>, Tensor<2>>;

/// At most this many cached target encodings (then the cache starts over).
const TARGET_CACHE_MAX: usize = 1 << 16;

/// The online encoder's forward pass, for the hand-written backward pass and Double DQN.
pub struct LogicTape {
    /// The encoder's tape.
    encoder: EncoderTape,
    /// The encodings `[M, C]` as plain values.
    enc: Tensor<2>,
    /// The same as an autodiff leaf (its gradient feeds the encoder's backward pass).
    leaf: Tensor<2>,
}

impl QModel for LogicQ {
    type Conds = Vec<Vec<u32>>;
    type Tape = LogicTape;
    type Cache = TargetEncodings;

    fn n_conds(&self, conds: &Self::Conds) -> usize {
        conds.len()
    }

    fn online_q(
        &self,
        states: Tensor<2>,
        conds: &Self::Conds,
        ad: &Device,
        tm: &mut UpdateTimings,
    ) -> (Tensor<2>, LogicTape) {
        // The encoder runs without autodiff; the Q-network's autodiff starts at the encodings.
        let t0 = Instant::now();
        let (tokens, lengths) = token_batch(conds, &ad.clone().inner());
        let (enc, encoder) = self.encoder.forward_tape(tokens, &lengths);
        let t1 = Instant::now();
        let leaf = enc.clone().autodiff().require_grad();
        let q = self.q_pairs(states, leaf.clone());
        let [m, b, a] = q.dims();
        tm.encoder += t1 - t0;
        tm.q_forward += t1.elapsed();
        (q.reshape([m * b, a]), LogicTape { encoder, enc, leaf })
    }

    fn online_next_q(&self, tape: &LogicTape, next: Tensor<2>, _: &Self::Conds) -> Tensor<2> {
        let q = self.q.valid().forward_pairs(next, tape.enc.clone());
        let [m, b, a] = q.dims();
        q.reshape([m * b, a])
    }

    fn target_q(
        &self,
        cache: &mut TargetEncodings,
        next: Tensor<2>,
        conds: &Self::Conds,
        device: &Device,
        tm: &mut UpdateTimings,
    ) -> Tensor<2> {
        // Encode only the specs whose target encoding is not cached.
        let t0 = Instant::now();
        let mut missing: Vec<Vec<u32>> = Vec::new();
        for sp in conds {
            if !cache.contains_key(sp) && !missing.contains(sp) {
                missing.push(sp.clone());
            }
        }
        if !missing.is_empty() {
            if cache.len() + missing.len() > TARGET_CACHE_MAX {
                cache.clear();
            }
            let enc = self.encode_specs(&missing, device);
            for (i, sp) in missing.into_iter().enumerate() {
                cache.insert(sp, enc.clone().slice(i..i + 1));
            }
        }
        let rows: Vec<Tensor<2>> = conds.iter().map(|sp| cache[sp].clone()).collect();
        let enc_t = Tensor::cat(rows, 0);
        let t1 = Instant::now();
        let q = self.q_pairs(next, enc_t);
        let [m, b, a] = q.dims();
        tm.target_encoder += t1 - t0;
        tm.target_q += t1.elapsed();
        q.reshape([m * b, a])
    }

    fn gradients(
        &self,
        grads: &mut Gradients,
        tape: LogicTape,
        tm: &mut UpdateTimings,
    ) -> GradientsParams {
        let t0 = Instant::now();
        let d_enc = tape.leaf.grad(grads);
        let mut params = GradientsParams::from_module(grads, &self.q);
        if let Some(d_enc) = d_enc {
            let enc_grads = self.encoder.backward(tape.encoder, d_enc, false);
            for (layer, g) in self.encoder.layers.iter().zip(enc_grads) {
                params.register(layer.w_ih.id, g.w_ih);
                params.register(layer.b_ih.id, g.b_ih);
                params.register(layer.w_hh.id, g.w_hh);
                params.register(layer.b_hh.id, g.b_hh);
            }
        }
        tm.encoder_backward += t0.elapsed();
        params
    }
}

/// The cached target encodings, sorted by token sequence (for a checkpoint).
pub fn target_cache_entries(cache: &TargetEncodings) -> Vec<(Vec<u32>, Vec<f32>)> {
    let mut entries: Vec<(Vec<u32>, Vec<f32>)> = cache
        .iter()
        .map(|(tokens, row)| (tokens.clone(), to_host(row.clone())))
        .collect();
    entries.sort_by(|a, b| a.0.cmp(&b.0));
    entries
}

/// Target encodings saved by [`target_cache_entries`], back on `device`; every row must have
/// `width` values.
pub fn target_cache_from_entries(
    entries: &[(Vec<u32>, Vec<f32>)],
    width: usize,
    device: &Device,
) -> Result<TargetEncodings, String> {
    entries
        .iter()
        .map(|(tokens, row)| {
            if row.len() == width {
                Ok((tokens.clone(), float2(row, [1, width], device)))
            } else {
                Err(format!(
                    "a cached target encoding has {} values, the encoder gives {width}",
                    row.len()
                ))
            }
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The linear agent: weight vectors

/// Weight vectors `[M, k]` as one row-major host vector.
fn weight_rows(weights: &[Vec<f32>]) -> (Vec<f32>, [usize; 2]) {
    let k = weights.first().map_or(0, Vec::len);
    let flat = weights
        .iter()
        .flat_map(|w| {
            let mut w = w.clone();
            w.resize(k, 0.0);
            w
        })
        .collect();
    (flat, [weights.len(), k])
}

fn pairs_2d(q: Tensor<3>) -> Tensor<2> {
    let [m, b, a] = q.dims();
    q.reshape([m * b, a])
}

impl QModel for WeightQ {
    type Conds = Vec<Vec<f32>>;
    type Tape = ();
    type Cache = ();

    fn n_conds(&self, conds: &Self::Conds) -> usize {
        conds.len()
    }

    fn online_q(
        &self,
        states: Tensor<2>,
        conds: &Self::Conds,
        ad: &Device,
        tm: &mut UpdateTimings,
    ) -> (Tensor<2>, ()) {
        let t0 = Instant::now();
        let (flat, shape) = weight_rows(conds);
        let q = pairs_2d(self.q_pairs(states, float2(&flat, shape, ad)));
        tm.q_forward += t0.elapsed();
        (q, ())
    }

    fn online_next_q(&self, _: &(), next: Tensor<2>, conds: &Self::Conds) -> Tensor<2> {
        let (flat, shape) = weight_rows(conds);
        let w = float2(&flat, shape, &next.device());
        pairs_2d(self.valid().q_pairs(next, w))
    }

    fn target_q(
        &self,
        _: &mut (),
        next: Tensor<2>,
        conds: &Self::Conds,
        device: &Device,
        tm: &mut UpdateTimings,
    ) -> Tensor<2> {
        let t0 = Instant::now();
        let (flat, shape) = weight_rows(conds);
        let q = pairs_2d(self.q_pairs(next, float2(&flat, shape, device)));
        tm.target_q += t0.elapsed();
        q
    }

    fn gradients(&self, grads: &mut Gradients, _: (), _: &mut UpdateTimings) -> GradientsParams {
        GradientsParams::from_module(grads, self)
    }
}

// ---------------------------------------------------------------------------------------------
// The single-spec baseline: no condition

impl QModel for PlainQ {
    type Conds = ();
    type Tape = ();
    type Cache = ();

    fn n_conds(&self, _: &()) -> usize {
        1
    }

    fn online_q(
        &self,
        states: Tensor<2>,
        _: &(),
        _: &Device,
        tm: &mut UpdateTimings,
    ) -> (Tensor<2>, ()) {
        let t0 = Instant::now();
        let q = self.forward(states);
        tm.q_forward += t0.elapsed();
        (q, ())
    }

    fn online_next_q(&self, _: &(), next: Tensor<2>, _: &()) -> Tensor<2> {
        self.valid().forward(next)
    }

    fn target_q(
        &self,
        _: &mut (),
        next: Tensor<2>,
        _: &(),
        _: &Device,
        tm: &mut UpdateTimings,
    ) -> Tensor<2> {
        let t0 = Instant::now();
        let q = self.forward(next);
        tm.target_q += t0.elapsed();
        q
    }

    fn gradients(&self, grads: &mut Gradients, _: (), _: &mut UpdateTimings) -> GradientsParams {
        GradientsParams::from_module(grads, self)
    }
}

/// `N` networks on their own `B` states each: `[N·B, S]` rows (network-major) → `[N·B, A]`.
fn batched_rows(model: &BatchedQ, states: Tensor<2>) -> Tensor<2> {
    let n = model.n_nets();
    let [rows, s] = states.dims();
    let q = model.forward(states.reshape([n, rows / n.max(1), s]));
    let a = q.dims()[2];
    q.reshape([rows, a])
}

impl QModel for BatchedQ {
    type Conds = ();
    type Tape = ();
    type Cache = ();

    fn n_conds(&self, _: &()) -> usize {
        self.n_nets()
    }

    fn online_q(
        &self,
        states: Tensor<2>,
        _: &(),
        _: &Device,
        tm: &mut UpdateTimings,
    ) -> (Tensor<2>, ()) {
        let t0 = Instant::now();
        let q = batched_rows(self, states);
        tm.q_forward += t0.elapsed();
        (q, ())
    }

    fn online_next_q(&self, _: &(), next: Tensor<2>, _: &()) -> Tensor<2> {
        batched_rows(&self.valid(), next)
    }

    fn target_q(
        &self,
        _: &mut (),
        next: Tensor<2>,
        _: &(),
        _: &Device,
        tm: &mut UpdateTimings,
    ) -> Tensor<2> {
        let t0 = Instant::now();
        let q = batched_rows(self, next);
        tm.target_q += t0.elapsed();
        q
    }

    fn gradients(&self, grads: &mut Gradients, _: (), _: &mut UpdateTimings) -> GradientsParams {
        GradientsParams::from_module(grads, self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoder::SpecEncoderConfig;
    use crate::model::{BatchedQConfig, LogicQConfig, PlainQConfig, WeightQConfig};
    use crate::qnet::ParamInit;

    fn dev() -> Device {
        Device::flex()
    }

    fn t2(v: &[f32], shape: [usize; 2]) -> Tensor<2> {
        float2(v, shape, &dev())
    }

    #[test]
    fn td_target_by_hand() {
        let qt = t2(&[1.0, 5.0, 3.0, 2.0], [2, 2]);
        let r = [0.5, 1.0];
        let boot = [0.9, 0.0];
        // Double DQN: the online network picks (0, 1); the target values them (1, 2).
        let qo = t2(&[1.0, 0.0, 0.0, 1.0], [2, 2]);
        let y = to_host(td_target(qt.clone(), Some(qo), &r, &boot));
        assert!(
            (y[0] - 1.4).abs() < 1e-6 && (y[1] - 1.0).abs() < 1e-6,
            "{y:?}"
        );
        // Plain DQN: max of the target (5, 3).
        let y = to_host(td_target(qt.clone(), None, &r, &boot));
        assert!(
            (y[0] - 5.0).abs() < 1e-6 && (y[1] - 1.0).abs() < 1e-6,
            "{y:?}"
        );
        // A [B] bootstrap is shared by all M conditions.
        let qt = t2(&[1.0, 5.0, 3.0, 2.0, 1.0, 5.0, 3.0, 2.0], [4, 2]);
        let y = to_host(td_target(qt, None, &[0.0, 0.0, 1.0, 1.0], &boot));
        assert_eq!(y, vec![4.5, 0.0, 5.5, 1.0]);
    }

    fn specs() -> Vec<Vec<u32>> {
        vec![vec![1, 2, 3, 4], vec![5, 6], vec![7, 1, 2, 8, 9, 3]]
    }

    fn logic_batch(b: usize, s: usize, m: usize, seed: u64) -> PairBatch {
        let mut r = ParamInit::new(seed);
        PairBatch {
            states: r.uniform_vec(b * s, 1.0),
            next_states: r.uniform_vec(b * s, 1.0),
            actions: (0..b).map(|i| i % 4).collect(),
            rewards: r.uniform_vec(m * b, 1.0),
            bootstrap: vec![0.9; b],
        }
    }

    fn logic_config() -> LogicQConfig {
        LogicQConfig::new(SpecEncoderConfig::new(10).with_hidden(16), 6, 4).with_hidden(32)
    }

    fn logic(cfg: &UpdateConfig, seed: u64) -> Learner<LogicQ> {
        Learner::new(cfg, &dev(), |ad| logic_config().init_seeded(ad, seed))
    }

    fn q_of(model: &LogicQ, batch: &PairBatch) -> Vec<f32> {
        let d = dev();
        let b = batch.actions.len();
        let enc = model.encode_specs(&specs(), &d);
        model.q_values_pairs(t2(&batch.states, [b, 6]), enc)
    }

    #[test]
    fn logic_update_reduces_the_loss() {
        let cfg = UpdateConfig::new().with_lr(2e-3);
        let mut l = logic(&cfg, 1);
        // No bootstrap: a fixed regression target.
        let batch = PairBatch {
            bootstrap: vec![0.0; 8],
            ..logic_batch(8, 6, 3, 2)
        };
        let first = l.update(&batch, &specs());
        let mut last = first;
        for _ in 0..40 {
            last = l.update(&batch, &specs());
        }
        assert!(last.is_finite() && last < 0.3 * first, "{first} -> {last}");
    }

    #[test]
    fn sync_target_copies_online() {
        let mut l = logic(&UpdateConfig::new(), 3);
        let batch = logic_batch(5, 6, 3, 4);
        for _ in 0..3 {
            l.update(&batch, &specs());
        }
        let online = q_of(&l.model(), &batch);
        assert_ne!(online, q_of(&l.target_model(), &batch));
        l.sync_target();
        assert_eq!(online, q_of(&l.target_model(), &batch));
    }

    #[test]
    fn a_seed_fixes_the_run() {
        let run = |seed| {
            let mut l = logic(&UpdateConfig::new(), seed);
            let losses: Vec<f32> = (0..3)
                .map(|i| l.update(&logic_batch(6, 6, 3, 10 + i), &specs()))
                .collect();
            (losses, q_of(&l.model(), &logic_batch(6, 6, 3, 99)))
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5).0, run(6).0);
    }

    #[test]
    fn cached_and_uncached_target_encodings_agree() {
        let mut a = logic(&UpdateConfig::new(), 11);
        let mut b = logic(&UpdateConfig::new(), 11);
        // Overlapping spec sets: later steps hit a's target cache.
        let sets = [specs(), vec![specs()[1].clone(), vec![9, 9, 1]], specs()];
        for (i, sp) in sets.iter().enumerate() {
            let batch = logic_batch(5, 6, sp.len(), 20 + i as u64);
            let la = a.update(&batch, &sp.clone());
            b.set_target(b.target_model()); // clears b's cache
            let lb = b.update(&batch, &sp.clone());
            assert_eq!(la, lb, "step {i}");
        }
        assert_eq!(
            q_of(&a.model(), &logic_batch(5, 6, 3, 1)),
            q_of(&b.model(), &logic_batch(5, 6, 3, 1))
        );
    }

    #[test]
    fn warm_start_and_optimizer_bytes_resume_exactly() {
        let cfg = UpdateConfig::new();
        let mut a = logic(&cfg, 7);
        let batch = logic_batch(6, 6, 3, 8);
        for _ in 0..2 {
            a.update(&batch, &specs());
        }
        let mut b = Learner::from_model(a.model(), &cfg, &dev());
        b.set_target(a.target_model());
        b.load_optimizer_bytes(&a.optimizer_bytes().unwrap())
            .unwrap();
        assert_eq!(q_of(&a.model(), &batch), q_of(&b.model(), &batch));
        let la = a.update(&batch, &specs());
        let lb = b.update(&batch, &specs());
        assert_eq!(la, lb);
        assert_eq!(q_of(&a.model(), &batch), q_of(&b.model(), &batch));
    }

    #[test]
    fn checkpoint_bytes_round_trip_resumes_exactly() {
        use burn::store::ModuleRecord;
        let bytes = |m: LogicQ| m.into_record().into_bytes().unwrap().to_vec();
        let load = |b: Vec<u8>| {
            let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(b)).unwrap();
            logic_config().init_seeded(&dev(), 999).load_record(record)
        };
        let cfg = UpdateConfig::new();
        let mut a = logic(&cfg, 7);
        let batch = logic_batch(6, 6, 3, 8);
        for _ in 0..3 {
            a.update(&batch, &specs());
        }
        let (online, target, optim) = (
            bytes(a.model()),
            bytes(a.target_model()),
            a.optimizer_bytes().unwrap(),
        );
        let mut b = Learner::from_model(load(online), &cfg, &dev());
        b.set_target(load(target));
        b.load_optimizer_bytes(&optim).unwrap();
        for _ in 0..2 {
            assert_eq!(a.update(&batch, &specs()), b.update(&batch, &specs()));
        }
        assert_eq!(q_of(&a.model(), &batch), q_of(&b.model(), &batch));
    }

    #[test]
    fn the_other_learners_learn() {
        let cfg = UpdateConfig::new().with_lr(2e-3).with_double_dqn(false);
        let batch = PairBatch {
            bootstrap: vec![0.0; 8],
            ..logic_batch(8, 6, 2, 3)
        };
        let weights: Vec<Vec<f32>> = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let mut w = Learner::new(&cfg, &dev(), |ad| {
            WeightQConfig::new(2, 6, 4)
                .with_hidden(32)
                .init_seeded(ad, 1)
        });
        let first = w.update(&batch, &weights);
        let last = (0..60).map(|_| w.update(&batch, &weights)).last().unwrap();
        assert!(last < 0.3 * first, "weight: {first} -> {last}");

        let single = PairBatch {
            rewards: batch.rewards[..8].to_vec(),
            ..batch.clone()
        };
        let mut p = Learner::new(&cfg, &dev(), |ad| {
            PlainQConfig::new(6, 4).with_hidden(32).init_seeded(ad, 1)
        });
        let first = p.update(&single, &());
        let last = (0..60).map(|_| p.update(&single, &())).last().unwrap();
        assert!(last < 0.3 * first, "plain: {first} -> {last}");

        // Two batched nets, each on its own 8 tuples.
        let two = PairBatch {
            states: [batch.states.clone(), batch.next_states.clone()].concat(),
            next_states: [batch.next_states.clone(), batch.states.clone()].concat(),
            actions: [batch.actions.clone(), batch.actions.clone()].concat(),
            rewards: batch.rewards.clone(),
            bootstrap: vec![0.0; 16],
        };
        let mut n = Learner::new(&cfg, &dev(), |ad| {
            BatchedQConfig::new(2, 6, 4)
                .with_hidden(32)
                .init_seeded(ad, 1)
        });
        let first = n.update(&two, &());
        let last = (0..60).map(|_| n.update(&two, &())).last().unwrap();
        assert!(last < 0.3 * first, "batched: {first} -> {last}");
    }
}
