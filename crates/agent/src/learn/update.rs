//! One DQN learning step (the hot path), for every conditioning: one generic [`Learner`].
//!
//! A learner holds the online model on `device.autodiff()`, a target copy without autodiff (the
//! encoder included, for the logic agent) and an Adam optimiser on the host ([`HostAdam`]). A
//! step computes `y = r + bootstrap · Q̂(s', a*)` with `a* = argmax_a Q(s', a)` (Double DQN) or
//! `argmax_a Q̂(s', a)` (plain DQN), the Huber loss of `Q(s, a)` against `y` (mean over all rows),
//! backpropagates, optionally clips each parameter's gradient norm, and applies Adam.
//!
//! What differs between the conditionings — how a model turns states and conditions into
//! Q-values, and how its gradients are collected — is the [`QModel`] trait, implemented by
//! [`LogicQ`] (spec tokens through the encoder, whose backward pass is hand-written), [`WeightQ`]
//! (weight vectors), [`PlainQ`] (none) and [`BatchedQ`] (`N` unconditioned networks at once).

use burn::config::Config;
use burn::module::Module;
use burn::store::RecordError;
use burn::tensor::Device;

use std::collections::HashMap;
use std::time::{Duration, Instant};

use crate::learn::adam::HostAdam;
use crate::nets::encoder::{EncoderTape, HostEncoder};
use crate::nets::host::{HostGrads, HostValues, argmax_rows};
use crate::nets::model::{BatchedQ, BatchedTape, HostBatched, LogicQ, PlainQ, WeightQ};
use crate::nets::qnet::{HostQNet, QNetwork, QTape, add_q_grads};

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

/// Runs `f`, adding its wall-clock time to `phase` (the one-phase passes).
fn timed<T>(phase: &mut Duration, f: impl FnOnce() -> T) -> T {
    let t0 = Instant::now();
    let out = f();
    *phase += t0.elapsed();
    out
}

fn adam(cfg: &UpdateConfig) -> HostAdam {
    HostAdam::new(cfg.adam_epsilon, Some(cfg.grad_clip))
}

/// TD targets `[R]`: `r + bootstrap · Q̂(s', a*)`.
///
/// `q_next_target: [R, A]` (row-major) from the target network; `q_next_online: [R, A]` from the
/// online network (Double DQN: `a*` is its first argmax) or `None` (`a*` maximises the target's
/// values). `rewards: [R]`; `bootstrap: [R]`, or `[R / M]` shared by the `M` conditions.
pub fn td_target(
    q_next_target: &[f32],
    q_next_online: Option<&[f32]>,
    n_actions: usize,
    rewards: &[f32],
    bootstrap: &[f32],
) -> Vec<f32> {
    let a = n_actions.max(1);
    let rows = q_next_target.len() / a;
    let boot = |r: usize| {
        if bootstrap.is_empty() {
            0.0
        } else if bootstrap.len() == rows {
            bootstrap[r]
        } else {
            bootstrap[r % bootstrap.len()]
        }
    };
    (0..rows)
        .map(|r| {
            let target = &q_next_target[r * a..(r + 1) * a];
            let next = match q_next_online {
                Some(online) => target[argmax_rows(&online[r * a..(r + 1) * a], a)[0]],
                None => target.iter().copied().fold(f32::NEG_INFINITY, f32::max),
            };
            rewards.get(r).copied().unwrap_or(0.0) + boot(r) * next
        })
        .collect()
}

/// The Huber loss (mean over rows) of `Q(s, a)` against the targets `y`, its gradient with
/// respect to the Q-values `q: [R, A]` (nonzero only at the taken actions; `actions: [B]`
/// repeated for the `R / B` conditions), and the mean `|Q(s, a) − y|` of each of the `m`
/// conditions (rows condition-major, `R / m` each: what sampling by TD error scores a
/// specification by).
fn huber(
    q: &[f32],
    n_actions: usize,
    actions: &[usize],
    y: &[f32],
    delta: f32,
    m: usize,
) -> (f32, Vec<f32>, Vec<f32>) {
    let a = n_actions.max(1);
    let rows = y.len();
    let per = (rows / m.max(1)).max(1);
    let mut dq = vec![0.0f32; q.len()];
    let mut td = vec![0.0f64; m];
    let mut sum = 0.0f32;
    let scale = 1.0 / rows.max(1) as f32;
    for (r, &target) in y.iter().enumerate() {
        let i = r * a + actions[r % actions.len()].min(a - 1);
        let d = q[i] - target;
        let ad = d.abs();
        sum += if ad <= delta {
            0.5 * d * d
        } else {
            delta * (ad - 0.5 * delta)
        };
        dq[i] = d.clamp(-delta, delta) * scale;
        if let Some(t) = td.get_mut(r / per) {
            *t += f64::from(ad);
        }
    }
    let td = td.into_iter().map(|t| (t / per as f64) as f32).collect();
    (sum * scale, dq, td)
}

/// Mean of `Q(s, a)` over `rows` rows (row `r` took `actions[r % len]`), as [`huber`] reads them.
fn taken_mean(q: &[f32], n_actions: usize, actions: &[usize], rows: usize) -> f32 {
    let a = n_actions.max(1);
    let sum: f64 = (0..rows)
        .map(|r| f64::from(q[r * a + actions[r % actions.len()].min(a - 1)]))
        .sum();
    (sum / rows.max(1) as f64) as f32
}

// ---------------------------------------------------------------------------------------------
// What a model contributes to the step

/// A Q-model the generic [`Learner`] can train: how it turns `B` states and `M` conditions into
/// Q-values for every (condition, state) pair, and how its parameter gradients follow from the
/// gradient of those Q-values. The step runs on the host (see [`crate::nets::qnet`]'s host path): the
/// parameters are read with `into_data`, the passes use `faer`'s matrix multiply, and the
/// gradients stay host vectors for the host optimiser ([`HostAdam`]), so it is the same on every
/// backend.
///
/// Rows are condition-major: row `m·B + b` is condition `m` on state `b`; host buffers are
/// row-major.
pub trait QModel: Module + Clone {
    /// The conditions of a batch on the host: spec token sequences, weight vectors, or `()`.
    type Conds;
    /// What the online forward pass leaves for [`QModel::gradients`].
    type Tape;
    /// What the target side keeps between updates until the target network changes.
    type Cache: Default;

    /// The number `M` of condition rows (1 for an unconditioned model).
    fn n_conds(&self, conds: &Self::Conds) -> usize;

    /// The Q-value rows of a batch of `b` tuples and `m` conditions (`M·B`; a batched model
    /// whose `b` rows already hold every network's tuples overrides this).
    fn rows(&self, b: usize, m: usize) -> usize {
        m * b
    }

    /// Online `Q(s, ·)` `[M·B, A]` of the `b` states `[B, S]`, and the tape of the pass, on the
    /// parameters read from `values` (`self` is the online model); `parallel` allows a second
    /// thread. Adds its time to `tm`.
    fn online_q(
        &self,
        states: &[f32],
        b: usize,
        conds: &Self::Conds,
        parallel: bool,
        values: HostValues<'_>,
        tm: &mut UpdateTimings,
    ) -> (Vec<f32>, Self::Tape);

    /// Online `Q(s', ·)` `[M·B, A]` with the weights of the tape's pass (Double DQN's `a*`).
    fn online_next_q(
        &self,
        tape: &Self::Tape,
        next: &[f32],
        b: usize,
        conds: &Self::Conds,
    ) -> Vec<f32>;

    /// Target `Q̂(s', ·)` `[M·B, A]` (`self` is the target model).
    fn target_q(
        &self,
        cache: &mut Self::Cache,
        next: &[f32],
        b: usize,
        conds: &Self::Conds,
        tm: &mut UpdateTimings,
    ) -> Vec<f32>;

    /// The parameter gradients given `dq`, the loss's gradient with respect to the Q-values of
    /// [`QModel::online_q`] (`self` is the online model).
    fn gradients(
        &self,
        tape: Self::Tape,
        dq: Vec<f32>,
        parallel: bool,
        tm: &mut UpdateTimings,
    ) -> HostGrads;
}

// ---------------------------------------------------------------------------------------------
// What the training loop learns with

/// The learning step of the training loop (`Trainer`): one update from a relabelled batch, and
/// what a checkpoint keeps of the learner. The DQN [`Learner`] of any [`QModel`] is one; the
/// successor-feature learner (`learn::successor`) is the other.
pub trait Learn {
    /// The conditions of a batch, as its conditioning relabels them.
    type Conds;
    /// A snapshot of what was learned (for acting, evaluation and agent files).
    type Model: Clone;

    /// One learning step on `batch` relabelled with `conds`; returns the loss.
    ///
    /// # Errors
    /// When the batch cannot be learned from (the successor-feature learner's reward alphabet
    /// past its cap).
    fn learn(&mut self, batch: &PairBatch, conds: &Self::Conds) -> crate::Result<f32>;
    /// Takes one experienced transition as it happens (before it is replayed); the DQN learner
    /// learns from replay only.
    ///
    /// # Errors
    /// When the transition cannot be taken (the successor-feature learner's reward alphabet
    /// past its cap).
    fn observe(
        &mut self,
        _obs: &[f32],
        _action: usize,
        _reward: &[f32],
        _next_obs: &[f32],
        _terminated: bool,
    ) -> crate::Result<()> {
        Ok(())
    }
    /// Sets the learning rate of the following steps.
    fn set_lr(&mut self, lr: f64);
    /// The current learning rate.
    fn lr(&self) -> f64;
    /// The target side takes the online side's values.
    fn sync_target(&mut self);
    /// The mean online value of the taken actions in the last step (`None` before the first).
    fn last_q(&self) -> Option<f32>;
    /// Mean |TD error| of each condition of the last step, in its order.
    fn last_condition_td(&self) -> &[f32];
    /// Lets a step use a second thread; results are the same either way.
    fn set_parallel(&mut self, parallel: bool);
    /// The current online model.
    fn model(&self) -> Self::Model;
    /// The bytes a checkpoint keeps: the online model, the target (may be empty) and the
    /// optimiser (may be empty).
    ///
    /// # Errors
    /// If a record cannot be written.
    fn save(&self) -> crate::Result<[Vec<u8>; 3]>;
    /// Takes the state of [`Learn::save`]'s bytes (of a learner of the same architecture).
    ///
    /// # Errors
    /// [`crate::Error::Record`] / [`crate::Error::Checkpoint`] if they do not load.
    fn restore(
        &mut self,
        model: &[u8],
        target: &[u8],
        optimizer: &[u8],
        device: &Device,
    ) -> crate::Result<()>;
}

fn record_err(e: RecordError) -> crate::Error {
    crate::Error::Record(e.to_string())
}

/// A module's parameters as burnpack bytes.
pub fn module_bytes<M: Module>(m: M) -> crate::Result<Vec<u8>> {
    Ok(m.into_record().into_bytes().map_err(record_err)?.to_vec())
}

/// Loads burnpack bytes (from [`module_bytes`]) into a module of the same architecture.
pub fn load_module<M: Module>(m: M, bytes: &[u8]) -> crate::Result<M> {
    let record =
        burn::store::ModuleRecord::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes.to_vec()))
            .map_err(record_err)?;
    m.try_load_record(record).map_err(record_err)
}

impl<M: QModel> Learn for Learner<M> {
    type Conds = M::Conds;
    type Model = M;

    fn learn(&mut self, batch: &PairBatch, conds: &M::Conds) -> crate::Result<f32> {
        Ok(self.update(batch, conds))
    }
    fn set_lr(&mut self, lr: f64) {
        Learner::set_lr(self, lr);
    }
    fn lr(&self) -> f64 {
        Learner::lr(self)
    }
    fn sync_target(&mut self) {
        Learner::sync_target(self);
    }
    fn last_q(&self) -> Option<f32> {
        Learner::last_q(self)
    }
    fn last_condition_td(&self) -> &[f32] {
        Learner::last_condition_td(self)
    }
    fn set_parallel(&mut self, parallel: bool) {
        Learner::set_parallel(self, parallel);
    }
    fn model(&self) -> M {
        Learner::model(self)
    }
    fn save(&self) -> crate::Result<[Vec<u8>; 3]> {
        Ok([
            module_bytes(Learner::model(self))?,
            module_bytes(self.target_model())?,
            self.optimizer_bytes().map_err(record_err)?,
        ])
    }
    fn restore(
        &mut self,
        model: &[u8],
        target: &[u8],
        optimizer: &[u8],
        device: &Device,
    ) -> crate::Result<()> {
        let fresh = Learner::model(self);
        let online = load_module(fresh.clone(), model)?;
        let target = if target.is_empty() {
            online.clone()
        } else {
            load_module(fresh, target)?
        };
        let cfg = self.cfg.clone();
        *self = Learner::from_model(online, &cfg, device);
        self.set_target(target);
        if !optimizer.is_empty() {
            self.load_optimizer_bytes(optimizer).map_err(record_err)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// The learner

/// The DQN learner of any [`QModel`]: online and target models, Adam, the step settings.
pub struct Learner<M: QModel> {
    online: M,
    target: M,
    cache: M::Cache,
    optim: HostAdam,
    cfg: UpdateConfig,
    lr: f64,
    /// Whether a step may use a second thread (the encoder's two directions).
    parallel: bool,
    /// The plain device (targets, acting).
    device: Device,
    /// Mean online `Q(s, a)` over the rows of the last step.
    last_q: Option<f32>,
    /// Mean |TD error| of each condition of the last step.
    last_td: Vec<f32>,
}

impl<M: QModel> Learner<M> {
    /// A fresh model made by `init` on the autodiff device (e.g. `|ad| cfg.init_seeded(ad, seed)`);
    /// the target starts as a copy of it.
    pub fn new(update: &UpdateConfig, device: &Device, init: impl FnOnce(&Device) -> M) -> Self {
        let device = device.clone().inner();
        let ad = device.clone().autodiff();
        let online = init(&ad);
        let mut optim = adam(update);
        optim.read_values(&online);
        Self {
            target: online.valid(),
            online,
            cache: M::Cache::default(),
            optim,
            cfg: update.clone(),
            lr: update.lr,
            parallel: false,
            device,
            last_q: None,
            last_td: Vec::new(),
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

    /// A copy of the online model without autodiff (for acting, evaluation and saving), its
    /// parameters written from the optimiser's values (the steps keep them on the host).
    pub fn model(&self) -> M {
        self.optim.write_values(self.online.valid())
    }

    /// The online model's structure and parameter ids, for host passes. Its tensors are not
    /// kept current (the steps keep the values on the host): read values through
    /// [`Self::host_values`], or take [`Self::model`].
    pub fn online_structure(&self) -> &M {
        &self.online
    }

    /// Where host passes read the online model's current values.
    pub fn host_values(&self) -> HostValues<'_> {
        self.optim.host_values()
    }

    /// A copy of the target model.
    pub fn target_model(&self) -> M {
        self.target.clone()
    }

    /// Copies the online weights into the target network (and forgets the target cache).
    pub fn sync_target(&mut self) {
        self.target = self.model();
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
        self.optim.to_bytes(&self.online)
    }

    /// Restores the optimiser state from [`Self::optimizer_bytes`] (of a learner of the same
    /// model: the state goes to the parameters by their ids).
    pub fn load_optimizer_bytes(&mut self, bytes: &[u8]) -> Result<(), RecordError> {
        // The loaded state holds no values: the online tensors take the current ones first.
        self.online = self.optim.write_values(self.online.clone());
        self.optim = HostAdam::from_bytes(
            self.cfg.adam_epsilon,
            Some(self.cfg.grad_clip),
            &self.online,
            bytes,
        )?;
        self.optim.read_values(&self.online);
        Ok(())
    }

    /// Lets a step use a second thread (the logic encoder's two directions run side by side);
    /// results are the same either way.
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// Mean online `Q(s, a)` over the rows of the last step (`None` before the first).
    pub fn last_q(&self) -> Option<f32> {
        self.last_q
    }

    /// Mean |TD error| `|Q(s, a) − y|` of each condition of the last step, in the order of its
    /// conditions (empty before the first).
    pub fn last_condition_td(&self) -> &[f32] {
        &self.last_td
    }

    /// One learning step on `batch` relabelled with `conds`; returns the loss.
    pub fn update(&mut self, batch: &PairBatch, conds: &M::Conds) -> f32 {
        self.update_timed(batch, conds).0
    }

    /// [`Self::update`], also returning where the time went.
    pub fn update_timed(&mut self, batch: &PairBatch, conds: &M::Conds) -> (f32, UpdateTimings) {
        let mut tm = UpdateTimings::default();
        let b = batch.actions.len();
        let m = self.online.n_conds(conds);
        if b == 0 || m == 0 {
            return (0.0, tm);
        }

        // 1. The target network's side: Q̂(s', ·) of every pair.
        let q_next_t = self
            .target
            .target_q(&mut self.cache, &batch.next_states, b, conds, &mut tm);

        // 2. The online side: Q(s, ·) of every pair, and for Double DQN the online network's
        //    choice of a* on the next states.
        let (q, tape) = self.online.online_q(
            &batch.states,
            b,
            conds,
            self.parallel,
            self.optim.host_values(),
            &mut tm,
        );
        let t1 = Instant::now();
        let n_actions = q.len() / self.online.rows(b, m).max(1);
        let q_next_o = self.cfg.double_dqn.then(|| {
            self.online
                .online_next_q(&tape, &batch.next_states, b, conds)
        });
        let y = td_target(
            &q_next_t,
            q_next_o.as_deref(),
            n_actions,
            &batch.rewards,
            &batch.bootstrap,
        );
        tm.target_q += t1.elapsed();

        // 3. Huber loss and its gradient, the backward passes, Adam.
        let t2 = Instant::now();
        let (value, dq, td) = huber(&q, n_actions, &batch.actions, &y, self.cfg.huber_delta, m);
        self.last_q = Some(taken_mean(&q, n_actions, &batch.actions, y.len()));
        self.last_td = td;
        tm.backward += t2.elapsed();
        let params = self.online.gradients(tape, dq, self.parallel, &mut tm);
        let t3 = Instant::now();
        self.optim.step_values(self.lr, &self.online, params);
        tm.optimizer += t3.elapsed();
        (value, tm)
    }
}

// ---------------------------------------------------------------------------------------------
// The logic agent: spec tokens through the encoder

/// Target encodings (`C` host values each) by token sequence, valid until the target network
/// changes: a spec seen again within a target period costs no target-encoder work. This is exact.
pub type TargetEncodings = HashMap<Vec<u32>, Vec<f32>>;

/// The logic agent's target side between two target syncs: its encodings by token sequence and
/// the target network's parameters on the host (read at the first step after a sync).
#[derive(Default)]
pub struct TargetCache {
    /// The cached target encodings.
    pub encodings: TargetEncodings,
    host: Option<(HostQNet, HostEncoder)>,
}

/// At most this many cached target encodings (then the cache starts over).
const TARGET_CACHE_MAX: usize = 1 << 16;

/// The online pass of the logic agent, for the backward passes and Double DQN.
pub struct LogicTape {
    /// The encoder's tape.
    encoder: EncoderTape,
    /// The encodings `[M, C]`.
    enc: Vec<f32>,
    /// The Q-network's parameters the pass used.
    q: HostQNet,
    /// The Q-network's tape.
    q_tape: QTape,
}

impl QModel for LogicQ {
    type Conds = Vec<Vec<u32>>;
    type Tape = LogicTape;
    type Cache = TargetCache;

    fn n_conds(&self, conds: &Self::Conds) -> usize {
        conds.len()
    }

    fn online_q(
        &self,
        states: &[f32],
        b: usize,
        conds: &Self::Conds,
        parallel: bool,
        values: HostValues<'_>,
        tm: &mut UpdateTimings,
    ) -> (Vec<f32>, LogicTape) {
        let t0 = Instant::now();
        let (enc, encoder) = self.encoder.forward_tape_host(conds, parallel, values);
        let t1 = Instant::now();
        let q = HostQNet::of(&self.q, values);
        let (values, q_tape) = q.forward_pairs(states, b, &enc, conds.len(), true);
        tm.encoder += t1 - t0;
        tm.q_forward += t1.elapsed();
        let tape = LogicTape {
            encoder,
            enc,
            q,
            q_tape: q_tape.expect("tape kept"),
        };
        (values, tape)
    }

    fn online_next_q(
        &self,
        tape: &LogicTape,
        next: &[f32],
        b: usize,
        conds: &Self::Conds,
    ) -> Vec<f32> {
        tape.q
            .forward_pairs(next, b, &tape.enc, conds.len(), false)
            .0
    }

    fn target_q(
        &self,
        cache: &mut TargetCache,
        next: &[f32],
        b: usize,
        conds: &Self::Conds,
        tm: &mut UpdateTimings,
    ) -> Vec<f32> {
        let t0 = Instant::now();
        let TargetCache { encodings, host } = cache;
        // The target network's parameters, read once per target period.
        let (q_host, enc_host) = host.get_or_insert_with(|| {
            (
                HostQNet::of(&self.q, HostValues::backend()),
                self.encoder.host_weights(HostValues::backend()),
            )
        });
        // Encode only the specs whose target encoding is not cached.
        let mut missing: Vec<Vec<u32>> = Vec::new();
        for sp in conds {
            if !encodings.contains_key(sp) && !missing.contains(sp) {
                missing.push(sp.clone());
            }
        }
        let c = self.encoder.output_dim();
        if !missing.is_empty() {
            if encodings.len() + missing.len() > TARGET_CACHE_MAX {
                encodings.clear();
            }
            let enc = self.encoder.encode_host_with(enc_host, &missing);
            for (sp, row) in missing.into_iter().zip(enc.chunks_exact(c)) {
                encodings.insert(sp, row.to_vec());
            }
        }
        let mut enc_t = Vec::with_capacity(conds.len() * c);
        for sp in conds {
            enc_t.extend_from_slice(&encodings[sp]);
        }
        let t1 = Instant::now();
        let q = q_host.forward_pairs(next, b, &enc_t, conds.len(), false).0;
        tm.target_encoder += t1 - t0;
        tm.target_q += t1.elapsed();
        q
    }

    fn gradients(
        &self,
        tape: LogicTape,
        dq: Vec<f32>,
        parallel: bool,
        tm: &mut UpdateTimings,
    ) -> HostGrads {
        let t0 = Instant::now();
        let LogicTape {
            encoder, q, q_tape, ..
        } = tape;
        let mut g = q.backward(q_tape, dq);
        let d_enc = g.d_cond.take().expect("the encoding's gradient");
        let mut params = HostGrads::new();
        add_q_grads(&mut params, &self.q, g);
        let t1 = Instant::now();
        let enc_grads = self.encoder.backward_host(encoder, &d_enc, parallel);
        for (layer, g) in self.encoder.layers.iter().zip(enc_grads) {
            params.insert(layer.w_ih.id, g.w_ih);
            params.insert(layer.b_ih.id, g.b_ih);
            params.insert(layer.w_hh.id, g.w_hh);
            params.insert(layer.b_hh.id, g.b_hh);
        }
        tm.backward += t1 - t0;
        tm.encoder_backward += t1.elapsed();
        params
    }
}

/// The cached target encodings, sorted by token sequence (for a checkpoint).
pub fn target_cache_entries(cache: &TargetCache) -> Vec<(Vec<u32>, Vec<f32>)> {
    let mut entries: Vec<(Vec<u32>, Vec<f32>)> = cache
        .encodings
        .iter()
        .map(|(tokens, row)| (tokens.clone(), row.clone()))
        .collect();
    entries.sort_by(|a, b| a.0.cmp(&b.0));
    entries
}

/// Target encodings saved by [`target_cache_entries`]; every row must have `width` values.
pub fn target_cache_from_entries(
    entries: &[(Vec<u32>, Vec<f32>)],
    width: usize,
    _device: &Device,
) -> Result<TargetCache, String> {
    let encodings = entries
        .iter()
        .map(|(tokens, row)| {
            if row.len() == width {
                Ok((tokens.clone(), row.clone()))
            } else {
                Err(format!(
                    "a cached target encoding has {} values, the encoder gives {width}",
                    row.len()
                ))
            }
        })
        .collect::<Result<_, _>>()?;
    Ok(TargetCache {
        encodings,
        host: None,
    })
}

// ---------------------------------------------------------------------------------------------
// The linear agent and the single-spec baseline: a Q-network fed its condition rows directly

/// Weight vectors `[M, k]` as one row-major host vector.
fn weight_rows(weights: &[Vec<f32>]) -> Vec<f32> {
    let k = weights.first().map_or(0, Vec::len);
    weights
        .iter()
        .flat_map(|w| {
            let mut w = w.clone();
            w.resize(k, 0.0);
            w
        })
        .collect()
}

/// A model that is one Q-network fed its condition rows directly: weight vectors ([`WeightQ`])
/// or none ([`PlainQ`]). Every such model is a [`QModel`] in the same way.
pub trait DirectQ: Module + Clone {
    /// The conditions of a batch on the host: weight vectors, or `()`.
    type Conds;
    /// The Q-network.
    fn net(&self) -> &QNetwork;
    /// The number `M` of condition rows.
    fn n_rows(conds: &Self::Conds) -> usize;
    /// The condition rows `[M, C]` as one row-major host vector (empty for none).
    fn cond_rows(conds: &Self::Conds) -> Vec<f32>;
}

impl DirectQ for WeightQ {
    type Conds = Vec<Vec<f32>>;

    fn net(&self) -> &QNetwork {
        &self.q
    }
    fn n_rows(conds: &Vec<Vec<f32>>) -> usize {
        conds.len()
    }
    fn cond_rows(conds: &Vec<Vec<f32>>) -> Vec<f32> {
        weight_rows(conds)
    }
}

impl DirectQ for PlainQ {
    type Conds = ();

    fn net(&self) -> &QNetwork {
        &self.q
    }
    fn n_rows(_: &()) -> usize {
        1
    }
    fn cond_rows(_: &()) -> Vec<f32> {
        Vec::new()
    }
}

/// The Q-network's parameters and tape of one online pass of a [`DirectQ`] model.
pub struct QNetTape {
    q: HostQNet,
    tape: QTape,
}

impl<T: DirectQ> QModel for T {
    type Conds = T::Conds;
    type Tape = QNetTape;
    /// The target network's parameters on the host, read once per target period.
    type Cache = Option<HostQNet>;

    fn n_conds(&self, conds: &T::Conds) -> usize {
        T::n_rows(conds)
    }

    fn online_q(
        &self,
        states: &[f32],
        b: usize,
        conds: &T::Conds,
        _: bool,
        values: HostValues<'_>,
        tm: &mut UpdateTimings,
    ) -> (Vec<f32>, QNetTape) {
        let cond = T::cond_rows(conds);
        let (q, (values, tape)) = timed(&mut tm.q_forward, || {
            let q = HostQNet::of(self.net(), values);
            let pass = q.forward_pairs(states, b, &cond, T::n_rows(conds), true);
            (q, pass)
        });
        let tape = tape.expect("tape kept");
        (values, QNetTape { q, tape })
    }

    fn online_next_q(&self, tape: &QNetTape, next: &[f32], b: usize, conds: &T::Conds) -> Vec<f32> {
        let cond = T::cond_rows(conds);
        tape.q
            .forward_pairs(next, b, &cond, T::n_rows(conds), false)
            .0
    }

    fn target_q(
        &self,
        cache: &mut Option<HostQNet>,
        next: &[f32],
        b: usize,
        conds: &T::Conds,
        tm: &mut UpdateTimings,
    ) -> Vec<f32> {
        let cond = T::cond_rows(conds);
        timed(&mut tm.target_q, || {
            cache
                .get_or_insert_with(|| HostQNet::of(self.net(), HostValues::backend()))
                .forward_pairs(next, b, &cond, T::n_rows(conds), false)
                .0
        })
    }

    fn gradients(
        &self,
        tape: QNetTape,
        dq: Vec<f32>,
        _: bool,
        tm: &mut UpdateTimings,
    ) -> HostGrads {
        timed(&mut tm.backward, || {
            let mut params = HostGrads::new();
            add_q_grads(&mut params, self.net(), tape.q.backward(tape.tape, dq));
            params
        })
    }
}

// ---------------------------------------------------------------------------------------------
// `N` single-spec networks at once

/// The parameters and tape of one online pass of the batched networks.
pub struct BatchedPass {
    q: HostBatched,
    tape: BatchedTape,
}

impl QModel for BatchedQ {
    type Conds = ();
    type Tape = BatchedPass;
    /// The target networks' parameters on the host, read once per target period.
    type Cache = Option<HostBatched>;

    fn n_conds(&self, _: &()) -> usize {
        self.n_nets()
    }

    fn rows(&self, b: usize, _: usize) -> usize {
        b
    }

    /// `states`: `[N·B, S]`, network-major (each network on its own `B` states).
    fn online_q(
        &self,
        states: &[f32],
        rows: usize,
        _: &(),
        _: bool,
        values: HostValues<'_>,
        tm: &mut UpdateTimings,
    ) -> (Vec<f32>, BatchedPass) {
        let (q, (q_values, tape)) = timed(&mut tm.q_forward, || {
            let q = HostBatched::of(self, values);
            let pass = q.forward(states, rows, true);
            (q, pass)
        });
        let tape = tape.expect("tape kept");
        (q_values, BatchedPass { q, tape })
    }

    fn online_next_q(&self, tape: &BatchedPass, next: &[f32], rows: usize, _: &()) -> Vec<f32> {
        tape.q.forward(next, rows, false).0
    }

    fn target_q(
        &self,
        cache: &mut Option<HostBatched>,
        next: &[f32],
        rows: usize,
        _: &(),
        tm: &mut UpdateTimings,
    ) -> Vec<f32> {
        timed(&mut tm.target_q, || {
            cache
                .get_or_insert_with(|| HostBatched::of(self, HostValues::backend()))
                .forward(next, rows, false)
                .0
        })
    }

    fn gradients(
        &self,
        tape: BatchedPass,
        dq: Vec<f32>,
        _: bool,
        tm: &mut UpdateTimings,
    ) -> HostGrads {
        timed(&mut tm.backward, || {
            let mut params = HostGrads::new();
            let grads = tape.q.backward(tape.tape, &dq);
            for ((w, b), (gw, gb)) in self.weights.iter().zip(&self.biases).zip(grads) {
                params.insert(w.id, gw);
                params.insert(b.id, gb);
            }
            params
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::encoder::SpecEncoderConfig;
    use crate::nets::host::{ParamInit, to_host};
    use crate::nets::model::{BatchedQConfig, LogicQConfig, PlainQConfig, WeightQConfig};
    use burn::tensor::{Bytes, Tensor, TensorData};

    fn dev() -> Device {
        Device::flex()
    }

    fn t2(v: &[f32], shape: [usize; 2]) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v.to_vec(), shape), &dev())
    }

    #[test]
    fn td_target_by_hand() {
        let qt = [1.0, 5.0, 3.0, 2.0];
        let r = [0.5, 1.0];
        let boot = [0.9, 0.0];
        // Double DQN: the online network picks (0, 1); the target values them (1, 2).
        let qo = [1.0, 0.0, 0.0, 1.0];
        let y = td_target(&qt, Some(&qo), 2, &r, &boot);
        assert!(
            (y[0] - 1.4).abs() < 1e-6 && (y[1] - 1.0).abs() < 1e-6,
            "{y:?}"
        );
        // Plain DQN: max of the target (5, 3).
        let y = td_target(&qt, None, 2, &r, &boot);
        assert!(
            (y[0] - 5.0).abs() < 1e-6 && (y[1] - 1.0).abs() < 1e-6,
            "{y:?}"
        );
        // A [B] bootstrap is shared by all M conditions.
        let qt = [1.0, 5.0, 3.0, 2.0, 1.0, 5.0, 3.0, 2.0];
        let y = td_target(&qt, None, 2, &[0.0, 0.0, 1.0, 1.0], &boot);
        assert_eq!(y, vec![4.5, 0.0, 5.5, 1.0]);
    }

    #[test]
    fn taken_mean_reads_the_rows_huber_reads() {
        // Rows of 2 actions; row r took actions[r % 2]: q[1], q[2], q[5].
        let q = [0.5, -2.0, 3.0, 0.1, 1.0, 4.0];
        assert_eq!(taken_mean(&q, 2, &[1, 0], 3), (-2.0 + 3.0 + 4.0) / 3.0);
    }

    #[test]
    fn huber_and_its_gradient_match_burns() {
        use burn::nn::loss::{HuberLossConfig, Reduction};
        let ad = dev().autodiff();
        let q = [0.5, -2.0, 3.0, 0.1, 1.0, 4.0];
        let actions = [1, 0];
        let y = [0.0, 1.5, 2.0];
        let (loss, dq, _) = huber(&q, 2, &actions, &y, 1.0, 1);
        let qt: Tensor<2> =
            Tensor::from_data(TensorData::new(q.to_vec(), [3, 2]), &ad).require_grad();
        let idx: Tensor<2, burn::tensor::Int> =
            Tensor::from_data(TensorData::new(vec![1i64, 0, 1], [3, 1]), &ad);
        let taken = qt.clone().gather(1, idx).reshape([3]);
        let yt: Tensor<1> = Tensor::from_data(TensorData::new(y.to_vec(), [3]), &ad);
        let l = HuberLossConfig::new(1.0)
            .init()
            .forward(taken, yt, Reduction::Mean);
        let want = to_host(l.clone().inner())[0];
        let grads = l.backward();
        let g = to_host(qt.grad(&grads).unwrap());
        assert!((loss - want).abs() < 1e-6, "{loss} vs {want}");
        for (a, b) in dq.iter().zip(&g) {
            assert!((a - b).abs() < 1e-6, "{dq:?} vs {g:?}");
        }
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
