//! One DQN learning step (the hot path), one learner per conditioning.
//!
//! Every learner holds the online model on `device.autodiff()`, a target copy without autodiff
//! (the encoder included, for the logic agent) and an Adam optimiser. A step computes
//! `y = r + bootstrap · Q̂(s', a*)` with `a* = argmax_a Q(s', a)` (Double DQN) or
//! `argmax_a Q̂(s', a)` (plain DQN), the Huber loss of `Q(s, a)` against `y` (mean over all rows),
//! backpropagates, optionally clips each parameter's gradient norm, and applies Adam.

use burn::config::Config;
use burn::module::Module;
use burn::nn::loss::{HuberLossConfig, Reduction};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::store::RecordError;
use burn::tensor::{Bytes, Device, Int, Tensor, TensorData};

use std::collections::HashMap;
use std::time::{Duration, Instant};

use crate::encoder::token_batch;
use crate::model::{
    BatchedQ, BatchedQConfig, LogicQ, LogicQConfig, PlainQ, PlainQConfig, WeightQ, WeightQConfig,
};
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
    /// Logic agent: use a second thread — the target network's side of a step (target encoder
    /// and Q̂ on the next states) overlaps the online forward pass, and the two directions of
    /// the encoder's backward pass run concurrently. Results are identical either way. Off by
    /// default: on the shared 2-core machine (other processes busy) it measured slower; it can
    /// only pay on otherwise idle cores.
    #[config(default = false)]
    pub parallel: bool,
}

/// A relabelled batch: `B` tuples × `M` conditions (specs or weight vectors).
///
/// For the single-network learners `M = 1`; for [`BatchedLearner`] the `N` networks play the
/// role of `M` (each with its own tuples, see there).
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
    /// Online encoder forward (with autodiff), logic agent only.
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
    /// Time the learning thread waited for the target thread (logic agent, parallel targets).
    pub target_wait: Duration,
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
        self.target_wait += o.target_wait;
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

/// The pieces every learner shares: the optimiser and the step settings.
struct Core {
    optim: ModuleOptimizer,
    cfg: UpdateConfig,
    lr: f64,
    /// The plain device (targets, acting).
    device: Device,
    /// `device.autodiff()` (the online model).
    ad: Device,
}

impl Core {
    fn new(cfg: &UpdateConfig, device: &Device) -> Self {
        let device = device.clone().inner();
        Self {
            optim: adam(cfg, &device),
            cfg: cfg.clone(),
            lr: cfg.lr,
            ad: device.clone().autodiff(),
            device,
        }
    }

    /// Huber loss of `q_sa: [R]` (autodiff) against `y: [R]` (constant), backward and Adam;
    /// returns the updated module and the loss, and adds the backward and optimiser times to
    /// `timings`.
    fn step<M: Module>(
        &mut self,
        online: M,
        q_sa: Tensor<1>,
        y: Tensor<1>,
        timings: &mut UpdateTimings,
    ) -> (M, f32) {
        let t0 = Instant::now();
        let loss = HuberLossConfig::new(self.cfg.huber_delta).init().forward(
            q_sa,
            y.autodiff(),
            Reduction::Mean,
        );
        let value = to_host(loss.clone().inner())
            .first()
            .copied()
            .unwrap_or(f32::NAN);
        let grads = loss.backward();
        let t1 = Instant::now();
        let grads = GradientsParams::from_grads(grads, &online);
        let online = self.optim.step(self.lr, online, grads);
        let t2 = Instant::now();
        timings.backward += t1 - t0;
        timings.optimizer += t2 - t1;
        (online, value)
    }

    fn optimizer_bytes(&self) -> Result<Vec<u8>, RecordError> {
        Ok(self.optim.to_record().into_bytes()?.to_vec())
    }

    fn load_optimizer_bytes(&mut self, bytes: &[u8]) -> Result<(), RecordError> {
        let record =
            burn::optim::OptimizerRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec()))?;
        self.optim = adam(&self.cfg, &self.device).load_record(record);
        Ok(())
    }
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

macro_rules! target_common {
    ($model:ty) => {
        /// Copies the online weights into the target network.
        pub fn sync_target(&mut self) {
            self.target = self.online.valid();
        }

        /// Replaces the target model (e.g. when resuming from a checkpoint).
        pub fn set_target(&mut self, target: $model) {
            self.target = target.valid().to_device(&self.core.device);
        }
    };
}

macro_rules! learner_common {
    ($model:ty) => {
        /// A copy of the online model without autodiff (for acting, evaluation and saving).
        pub fn model(&self) -> $model {
            self.online.valid()
        }

        /// A copy of the target model.
        pub fn target_model(&self) -> $model {
            self.target.clone()
        }

        /// Sets the learning rate of the following steps.
        pub fn set_lr(&mut self, lr: f64) {
            self.core.lr = lr;
        }

        /// The current learning rate.
        pub fn lr(&self) -> f64 {
            self.core.lr
        }

        /// The step settings.
        pub fn config(&self) -> &UpdateConfig {
            &self.core.cfg
        }

        /// The plain (non-autodiff) device the learner works on.
        pub fn device(&self) -> &Device {
            &self.core.device
        }

        /// The optimiser state as bytes (burnpack), for checkpoints.
        pub fn optimizer_bytes(&self) -> Result<Vec<u8>, RecordError> {
            self.core.optimizer_bytes()
        }

        /// Restores the optimiser state from [`Self::optimizer_bytes`].
        pub fn load_optimizer_bytes(&mut self, bytes: &[u8]) -> Result<(), RecordError> {
            self.core.load_optimizer_bytes(bytes)
        }
    };
}

// ---------------------------------------------------------------------------------------------

/// Learner of the logic agent ([`LogicQ`]): the encoder trains end to end with the Q-network.
///
/// The target network's encodings are cached per token sequence until the next
/// [`LogicLearner::sync_target`] (they cannot change before it), so a spec seen again within a
/// target period costs no target-encoder work. This is exact.
pub struct LogicLearner {
    online: LogicQ,
    target: LogicQ,
    core: Core,
    /// Target encodings `[1, C]` by token sequence (cleared when the target changes).
    target_cache: HashMap<Vec<u32>, Tensor<2>>,
}

/// At most this many cached target encodings (then the cache starts over).
const TARGET_CACHE_MAX: usize = 1 << 16;

impl LogicLearner {
    /// A fresh model whose initial weights are fixed by `seed`.
    pub fn new(model: &LogicQConfig, update: &UpdateConfig, device: &Device, seed: u64) -> Self {
        let core = Core::new(update, device);
        let online = model.init_seeded(&core.ad, seed);
        Self {
            target: online.valid(),
            online,
            core,
            target_cache: HashMap::new(),
        }
    }

    /// Starts from an existing model (warm start); the target starts as a copy of it.
    pub fn from_model(model: LogicQ, update: &UpdateConfig, device: &Device) -> Self {
        let core = Core::new(update, device);
        let online = model.valid().to_device(&core.device).fork(&core.ad).train();
        Self {
            target: online.valid(),
            online,
            core,
            target_cache: HashMap::new(),
        }
    }

    learner_common!(LogicQ);

    /// Copies the online weights into the target network.
    pub fn sync_target(&mut self) {
        self.target = self.online.valid();
        self.target_cache.clear();
    }

    /// Replaces the target model (e.g. when resuming from a checkpoint).
    pub fn set_target(&mut self, target: LogicQ) {
        self.target = target.valid().to_device(&self.core.device);
        self.target_cache.clear();
    }

    /// The cached target encodings, sorted by token sequence (for a checkpoint).
    pub fn target_cache(&self) -> Vec<(Vec<u32>, Vec<f32>)> {
        let mut entries: Vec<(Vec<u32>, Vec<f32>)> = self
            .target_cache
            .iter()
            .map(|(tokens, row)| (tokens.clone(), to_host(row.clone())))
            .collect();
        entries.sort_by(|a, b| a.0.cmp(&b.0));
        entries
    }

    /// Restores target encodings saved by [`Self::target_cache`] (after [`Self::set_target`],
    /// which clears the cache). Every row must have the encoder's output size.
    pub fn restore_target_cache(&mut self, entries: &[(Vec<u32>, Vec<f32>)]) -> Result<(), String> {
        let width = self.target.encoder.output_dim();
        self.target_cache.clear();
        for (tokens, row) in entries {
            if row.len() != width {
                return Err(format!(
                    "a cached target encoding has {} values, the encoder gives {width}",
                    row.len()
                ));
            }
            self.target_cache
                .insert(tokens.clone(), float2(row, [1, width], &self.core.device));
        }
        Ok(())
    }

    /// One learning step on `batch` relabelled with the `M = spec_tokens.len()` specs; returns
    /// the loss. The specs are encoded once by each network; Q covers all `M × B` pairs.
    pub fn update(&mut self, batch: &PairBatch, spec_tokens: &[Vec<u32>]) -> f32 {
        self.update_timed(batch, spec_tokens).0
    }

    /// [`Self::update`], also returning where the time went.
    ///
    /// The encoder runs without autodiff ([`crate::encoder::SpecEncoder::forward_tape`]); its
    /// gradients come from the hand-written backward pass through time, fed with the gradient
    /// of the loss with respect to the encodings; the Q-network uses Burn's autodiff.
    pub fn update_timed(
        &mut self,
        batch: &PairBatch,
        spec_tokens: &[Vec<u32>],
    ) -> (f32, UpdateTimings) {
        let mut tm = UpdateTimings::default();
        let b = batch.actions.len();
        let m = spec_tokens.len();
        if b == 0 || m == 0 {
            return (0.0, tm);
        }
        let s = batch.states.len() / b;
        let (dev, ad) = (self.core.device.clone(), self.core.ad.clone());
        let (tokens, lengths) = token_batch(spec_tokens, &dev);
        let next = float2(&batch.next_states, [b, s], &dev);

        // The target network's side: Q̂(s', ·) for all pairs, encoding only the specs whose
        // target encoding is not cached.
        let cached: Vec<Option<Tensor<2>>> = spec_tokens
            .iter()
            .map(|sp| self.target_cache.get(sp).cloned())
            .collect();
        let mut missing: Vec<Vec<u32>> = Vec::new();
        for (sp, c) in spec_tokens.iter().zip(&cached) {
            if c.is_none() && !missing.contains(sp) {
                missing.push(sp.clone());
            }
        }
        let target_side = {
            let target = self.target.clone();
            let (next, dev) = (next.clone(), dev.clone());
            let specs = spec_tokens.to_vec();
            let missing = missing.clone();
            move || {
                let t0 = Instant::now();
                let fresh: Vec<Tensor<2>> = if missing.is_empty() {
                    Vec::new()
                } else {
                    let enc = target.encode_specs(&missing, &dev);
                    (0..missing.len())
                        .map(|i| enc.clone().slice(i..i + 1))
                        .collect()
                };
                let rows: Vec<Tensor<2>> = specs
                    .iter()
                    .zip(cached)
                    .map(|(sp, c)| match c {
                        Some(row) => row,
                        None => {
                            let i = missing.iter().position(|x| x == sp).unwrap_or(0);
                            fresh[i].clone()
                        }
                    })
                    .collect();
                let enc_t = Tensor::cat(rows, 0);
                let t1 = Instant::now();
                let q = target.q_pairs(next, enc_t);
                let [m, b, a] = q.dims();
                let q = q.reshape([m * b, a]);
                (q, fresh, t1 - t0, t1.elapsed())
            }
        };

        std::thread::scope(|scope| {
            let (handle, inline) = if self.core.cfg.parallel {
                (Some(scope.spawn(target_side)), None)
            } else {
                (None, Some(target_side()))
            };

            // Online encoder (plain, taped).
            let t0 = Instant::now();
            let (enc, tape) = self.online.encoder.forward_tape(tokens, &lengths);
            let t1 = Instant::now();
            // Online Q(s, a) over all pairs (autodiff from the encodings on).
            let enc_leaf = enc.clone().autodiff().require_grad();
            let states = float2(&batch.states, [b, s], &ad);
            let q = self.online.q_pairs(states, enc_leaf.clone());
            let [_, _, a] = q.dims();
            let q_sa = q_taken(q.reshape([m * b, a]), &batch.actions, &ad);
            let t2 = Instant::now();
            // Double DQN: the online network's choice on the next states.
            let q_next_o = self.core.cfg.double_dqn.then(|| {
                self.online
                    .q
                    .valid()
                    .forward_pairs(next, enc)
                    .reshape([m * b, a])
            });
            let t3 = Instant::now();
            let (q_next_t, fresh, t_enc, t_q) = match (handle, inline) {
                (Some(h), _) => h.join().expect("target thread"),
                (None, Some(r)) => r,
                (None, None) => unreachable!(),
            };
            let t4 = Instant::now();
            if self.target_cache.len() + missing.len() > TARGET_CACHE_MAX {
                self.target_cache.clear();
            }
            self.target_cache.extend(missing.into_iter().zip(fresh));
            let y = td_target(q_next_t, q_next_o, &batch.rewards, &batch.bootstrap);
            tm.encoder = t1 - t0;
            tm.q_forward = t2 - t1;
            tm.target_q = (t3 - t2) + t_q;
            tm.target_encoder = t_enc;
            tm.target_wait = t4 - t3;

            // Loss, autodiff backward (Q-network), encoder backward through time, Adam.
            let t5 = Instant::now();
            let loss = HuberLossConfig::new(self.core.cfg.huber_delta)
                .init()
                .forward(q_sa, y.autodiff(), Reduction::Mean);
            let value = to_host(loss.clone().inner())
                .first()
                .copied()
                .unwrap_or(f32::NAN);
            let mut grads = loss.backward();
            let d_enc = enc_leaf.grad(&grads);
            let t6 = Instant::now();
            let mut params = GradientsParams::from_module(&mut grads, &self.online.q);
            if let Some(d_enc) = d_enc {
                let enc_grads = self
                    .online
                    .encoder
                    .backward(tape, d_enc, self.core.cfg.parallel);
                for (layer, g) in self.online.encoder.layers.iter().zip(enc_grads) {
                    params.register(layer.w_ih.id, g.w_ih);
                    params.register(layer.b_ih.id, g.b_ih);
                    params.register(layer.w_hh.id, g.w_hh);
                    params.register(layer.b_hh.id, g.b_hh);
                }
            }
            let t7 = Instant::now();
            let online = self.online.clone();
            self.online = self.core.optim.step(self.core.lr, online, params);
            let t8 = Instant::now();
            tm.backward = t6 - t5;
            tm.encoder_backward = t7 - t6;
            tm.optimizer = t8 - t7;
            (value, tm)
        })
    }
}

/// Learner of the linear agent ([`WeightQ`]): conditions are weight vectors.
pub struct WeightLearner {
    online: WeightQ,
    target: WeightQ,
    core: Core,
}

impl WeightLearner {
    /// A fresh model whose initial weights are fixed by `seed`.
    pub fn new(model: &WeightQConfig, update: &UpdateConfig, device: &Device, seed: u64) -> Self {
        let core = Core::new(update, device);
        let online = model.init_seeded(&core.ad, seed);
        Self {
            target: online.valid(),
            online,
            core,
        }
    }

    /// Starts from an existing model; the target starts as a copy of it.
    pub fn from_model(model: WeightQ, update: &UpdateConfig, device: &Device) -> Self {
        let core = Core::new(update, device);
        let online = model.valid().to_device(&core.device).fork(&core.ad).train();
        Self {
            target: online.valid(),
            online,
            core,
        }
    }

    learner_common!(WeightQ);
    target_common!(WeightQ);

    /// One learning step on `batch` relabelled with the `M = weights.len()` weight vectors
    /// (each of length `k`); returns the loss.
    pub fn update(&mut self, batch: &PairBatch, weights: &[Vec<f32>]) -> f32 {
        let b = batch.actions.len();
        let m = weights.len();
        if b == 0 || m == 0 {
            return 0.0;
        }
        let s = batch.states.len() / b;
        let k = weights[0].len();
        let flat: Vec<f32> = weights
            .iter()
            .flat_map(|w| {
                let mut w = w.clone();
                w.resize(k, 0.0);
                w
            })
            .collect();
        let (dev, ad) = (self.core.device.clone(), self.core.ad.clone());

        let states = float2(&batch.states, [b, s], &ad);
        let w_ad = float2(&flat, [m, k], &ad);
        let q = self.online.q_pairs(states, w_ad);
        let [_, _, a] = q.dims();
        let q_sa = q_taken(q.reshape([m * b, a]), &batch.actions, &ad);

        let next = float2(&batch.next_states, [b, s], &dev);
        let w = float2(&flat, [m, k], &dev);
        let q_next_t = self
            .target
            .q_pairs(next.clone(), w.clone())
            .reshape([m * b, a]);
        let q_next_o = self
            .core
            .cfg
            .double_dqn
            .then(|| self.online.valid().q_pairs(next, w).reshape([m * b, a]));
        let y = td_target(q_next_t, q_next_o, &batch.rewards, &batch.bootstrap);

        let online = self.online.clone();
        let (online, loss) = self
            .core
            .step(online, q_sa, y, &mut UpdateTimings::default());
        self.online = online;
        loss
    }
}

/// Learner of the single-spec DQN ([`PlainQ`]): rewards and bootstrap are `[B]`.
pub struct PlainLearner {
    online: PlainQ,
    target: PlainQ,
    core: Core,
}

impl PlainLearner {
    /// A fresh model whose initial weights are fixed by `seed`.
    pub fn new(model: &PlainQConfig, update: &UpdateConfig, device: &Device, seed: u64) -> Self {
        let core = Core::new(update, device);
        let online = model.init_seeded(&core.ad, seed);
        Self {
            target: online.valid(),
            online,
            core,
        }
    }

    /// Starts from an existing model; the target starts as a copy of it.
    pub fn from_model(model: PlainQ, update: &UpdateConfig, device: &Device) -> Self {
        let core = Core::new(update, device);
        let online = model.valid().to_device(&core.device).fork(&core.ad).train();
        Self {
            target: online.valid(),
            online,
            core,
        }
    }

    learner_common!(PlainQ);
    target_common!(PlainQ);

    /// One learning step; returns the loss.
    pub fn update(&mut self, batch: &PairBatch) -> f32 {
        let b = batch.actions.len();
        if b == 0 {
            return 0.0;
        }
        let s = batch.states.len() / b;
        let (dev, ad) = (self.core.device.clone(), self.core.ad.clone());
        let q = self.online.forward(float2(&batch.states, [b, s], &ad));
        let q_sa = q_taken(q, &batch.actions, &ad);
        let next = float2(&batch.next_states, [b, s], &dev);
        let q_next_t = self.target.forward(next.clone());
        let q_next_o = self
            .core
            .cfg
            .double_dqn
            .then(|| self.online.valid().forward(next));
        let y = td_target(q_next_t, q_next_o, &batch.rewards, &batch.bootstrap);
        let online = self.online.clone();
        let (online, loss) = self
            .core
            .step(online, q_sa, y, &mut UpdateTimings::default());
        self.online = online;
        loss
    }
}

/// Learner of `N` independent single-spec networks ([`BatchedQ`]) trained together.
///
/// Batch layout: `states`, `next_states`: `[N·B·S]` (network-major); `actions`, `rewards`,
/// `bootstrap`: `[N·B]`. The loss is the mean over all `N·B` rows, so each network's gradient is
/// `1/N` of what it would be alone (Adam is invariant to that scale, up to ε).
pub struct BatchedLearner {
    online: BatchedQ,
    target: BatchedQ,
    core: Core,
}

impl BatchedLearner {
    /// Fresh networks whose initial weights are fixed by `seed`.
    pub fn new(model: &BatchedQConfig, update: &UpdateConfig, device: &Device, seed: u64) -> Self {
        let core = Core::new(update, device);
        let online = model.init_seeded(&core.ad, seed);
        Self {
            target: online.valid(),
            online,
            core,
        }
    }

    /// Starts from existing networks; the target starts as a copy.
    pub fn from_model(model: BatchedQ, update: &UpdateConfig, device: &Device) -> Self {
        let core = Core::new(update, device);
        let online = model.valid().to_device(&core.device).fork(&core.ad).train();
        Self {
            target: online.valid(),
            online,
            core,
        }
    }

    learner_common!(BatchedQ);
    target_common!(BatchedQ);

    /// One learning step of all networks; returns the mean loss.
    pub fn update(&mut self, batch: &PairBatch) -> f32 {
        let n = self.online.n_nets();
        let rows = batch.actions.len();
        if n == 0 || rows == 0 {
            return 0.0;
        }
        let b = rows / n;
        let s = batch.states.len() / rows;
        let (dev, ad) = (self.core.device.clone(), self.core.ad.clone());
        let shape = [n, b, s];
        let states: Tensor<3> =
            Tensor::from_data(TensorData::new(batch.states.clone(), shape), &ad);
        let q = self.online.forward(states);
        let a = q.dims()[2];
        let q_sa = q_taken(q.reshape([n * b, a]), &batch.actions, &ad);
        let next: Tensor<3> =
            Tensor::from_data(TensorData::new(batch.next_states.clone(), shape), &dev);
        let q_next_t = self.target.forward(next.clone()).reshape([n * b, a]);
        let q_next_o = self
            .core
            .cfg
            .double_dqn
            .then(|| self.online.valid().forward(next).reshape([n * b, a]));
        let y = td_target(q_next_t, q_next_o, &batch.rewards, &batch.bootstrap);
        let online = self.online.clone();
        let (online, loss) = self
            .core
            .step(online, q_sa, y, &mut UpdateTimings::default());
        self.online = online;
        loss
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::encoder::SpecEncoderConfig;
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

    fn q_of(model: &LogicQ, batch: &PairBatch) -> Vec<f32> {
        let d = dev();
        let b = batch.actions.len();
        let enc = model.encode_specs(&specs(), &d);
        model.q_values_pairs(t2(&batch.states, [b, 6]), enc)
    }

    #[test]
    fn logic_update_reduces_the_loss() {
        let cfg = UpdateConfig::new().with_lr(2e-3);
        let mut l = LogicLearner::new(&logic_config(), &cfg, &dev(), 1);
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
        let mut l = LogicLearner::new(&logic_config(), &UpdateConfig::new(), &dev(), 3);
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
            let mut l = LogicLearner::new(&logic_config(), &UpdateConfig::new(), &dev(), seed);
            let losses: Vec<f32> = (0..3)
                .map(|i| l.update(&logic_batch(6, 6, 3, 10 + i), &specs()))
                .collect();
            (losses, q_of(&l.model(), &logic_batch(6, 6, 3, 99)))
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5).0, run(6).0);
    }

    #[test]
    fn cached_parallel_and_uncached_sequential_steps_agree() {
        let par = UpdateConfig::new().with_parallel(true);
        let mut a = LogicLearner::new(&logic_config(), &par, &dev(), 11);
        let seq = UpdateConfig::new().with_parallel(false);
        let mut b = LogicLearner::new(&logic_config(), &seq, &dev(), 11);
        // Overlapping spec sets: later steps hit a's target cache.
        let sets = [specs(), vec![specs()[1].clone(), vec![9, 9, 1]], specs()];
        for (i, sp) in sets.iter().enumerate() {
            let batch = logic_batch(5, 6, sp.len(), 20 + i as u64);
            let la = a.update(&batch, sp);
            b.set_target(b.target_model()); // clears b's cache
            let lb = b.update(&batch, sp);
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
        let mut a = LogicLearner::new(&logic_config(), &cfg, &dev(), 7);
        let batch = logic_batch(6, 6, 3, 8);
        for _ in 0..2 {
            a.update(&batch, &specs());
        }
        let mut b = LogicLearner::from_model(a.model(), &cfg, &dev());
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
        let mut a = LogicLearner::new(&logic_config(), &cfg, &dev(), 7);
        let batch = logic_batch(6, 6, 3, 8);
        for _ in 0..3 {
            a.update(&batch, &specs());
        }
        let (online, target, optim) = (
            bytes(a.model()),
            bytes(a.target_model()),
            a.optimizer_bytes().unwrap(),
        );
        let mut b = LogicLearner::from_model(load(online), &cfg, &dev());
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
        let weights = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let mut w = WeightLearner::new(
            &WeightQConfig::new(2, 6, 4).with_hidden(32),
            &cfg,
            &dev(),
            1,
        );
        let first = w.update(&batch, &weights);
        let last = (0..60).map(|_| w.update(&batch, &weights)).last().unwrap();
        assert!(last < 0.3 * first, "weight: {first} -> {last}");

        let single = PairBatch {
            rewards: batch.rewards[..8].to_vec(),
            ..batch.clone()
        };
        let mut p = PlainLearner::new(&PlainQConfig::new(6, 4).with_hidden(32), &cfg, &dev(), 1);
        let first = p.update(&single);
        let last = (0..60).map(|_| p.update(&single)).last().unwrap();
        assert!(last < 0.3 * first, "plain: {first} -> {last}");

        // Two batched nets, each on its own 8 tuples.
        let two = PairBatch {
            states: [batch.states.clone(), batch.next_states.clone()].concat(),
            next_states: [batch.next_states.clone(), batch.states.clone()].concat(),
            actions: [batch.actions.clone(), batch.actions.clone()].concat(),
            rewards: batch.rewards.clone(),
            bootstrap: vec![0.0; 16],
        };
        let mut n = BatchedLearner::new(
            &BatchedQConfig::new(2, 6, 4).with_hidden(32),
            &cfg,
            &dev(),
            1,
        );
        let first = n.update(&two);
        let last = (0..60).map(|_| n.update(&two)).last().unwrap();
        assert!(last < 0.3 * first, "batched: {first} -> {last}");
    }
}
