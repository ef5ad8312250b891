//! The training loops: the logic agent ([`LogicTrainer`]), the linear agent ([`LinearTrainer`]) and the
//! single-spec DQN ([`DqnTrainer`]).
//!
//! Each is one explicit loop in the style of CleanRL's `dqn.py` ([`LogicTrainer::run`] reads top to
//! bottom): act ε-greedily in the environment under the episode's conditioning, store the transition
//! with its reward VECTOR, and every `update_every` steps sample a batch, relabel it with freshly
//! sampled specifications (n-step returns from spec-lang's batched evaluator), take one DQN step
//! (Huber, Adam, Double DQN, target network synced on a period). Bootstrapping goes through the time
//! limit (truncation) and never through a termination.
//!
//! One seeded ChaCha8 stream drives every draw of a trainer (ε, actions, environment seeds per
//! episode, replay and specification sampling); the network initialisation is seeded from the same
//! seed. The same seed therefore gives the same run, and a checkpoint (which stores the stream's
//! position, the replay buffer and the running episode's seed and actions) resumes it exactly.

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device, Tensor, TensorData};
use morl_env::NavEnv;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use spec_lang::{CompiledSpec, Spec, Vocab};

use crate::checkpoint::{CachedEncodings, Checkpoint, CheckpointHeader, EpisodeState, RngState};
use crate::config::TrainConfig;
use crate::curriculum::Curriculum;
use crate::encoder::{SpecEncoderConfig, token_batch};
use crate::model::{LogicQ, LogicQConfig, PlainQ, PlainQConfig, WeightQ, WeightQConfig};
use crate::qnet::to_host;
use crate::replay::{NStepBatch, Replay};
use crate::update::{LogicLearner, PairBatch, PlainLearner, UpdateConfig, WeightLearner};
use crate::{Error, Result};

/// What a trainer reports to its hook after every environment step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Progress {
    /// Environment steps done.
    pub step: usize,
    /// Episodes finished.
    pub episodes: usize,
    /// ε used for the last action.
    pub epsilon: f64,
    /// Loss of the last gradient update (`None` before the first).
    pub loss: Option<f32>,
    /// Curriculum maximum text length `L` at this step (0 for trainers without specifications).
    pub curriculum_len: usize,
    /// Gradient updates done.
    pub updates: usize,
    /// Undiscounted score of the last finished episode under its own conditioning.
    pub episode_score: Option<f64>,
}

/// The DQN update settings of a configuration.
pub fn update_config(cfg: &TrainConfig) -> UpdateConfig {
    UpdateConfig::new()
        .with_lr(cfg.lr)
        .with_double_dqn(cfg.double_dqn)
        .with_huber_delta(cfg.huber_delta as f32)
        .with_grad_clip(cfg.grad_clip as f32)
}

/// The environment with the observation kind of the configuration (same map, slip and horizon).
pub fn env_with_obs(env: &NavEnv, obs: morl_env::ObsKind) -> Result<NavEnv> {
    if env.obs_kind() == obs {
        return Ok(env.clone());
    }
    Ok(NavEnv::new(env.map().clone(), env.n_objectives(), obs)?
        .with_slip(env.slip())?
        .with_horizon(env.horizon())?)
}

/// Observation of every cell, row-major `[n_cells × obs_size]`.
pub fn observation_table(env: &NavEnv) -> Vec<f32> {
    let s = env.obs_size();
    let mut obs = vec![0.0f32; env.n_cells() * s];
    for (c, row) in obs.chunks_exact_mut(s).enumerate() {
        env.observe_cell(c, row);
    }
    obs
}

/// Observations of some cells, row-major `[cells.len() × obs_size]`.
fn gather_obs(table: &[f32], s: usize, cells: &[usize]) -> Vec<f32> {
    let mut out = Vec::with_capacity(cells.len() * s);
    for &c in cells {
        out.extend_from_slice(&table[c * s..(c + 1) * s]);
    }
    out
}

/// The acting side shared by every trainer: the environment, ε-greedy draws, the running episode.
#[derive(Clone, Debug)]
pub(crate) struct Actor {
    pub(crate) env: NavEnv,
    pub(crate) obs: Vec<f32>,
    pub(crate) obs_size: usize,
    pub(crate) rng: ChaCha8Rng,
    /// The running episode (None between episodes).
    pub(crate) episode: Option<EpisodeState>,
    pub(crate) cell: usize,
    reward: Vec<f32>,
    pub(crate) step: usize,
    pub(crate) episodes: usize,
    pub(crate) last_score: Option<f64>,
}

impl Actor {
    pub(crate) fn new(env: &NavEnv, cfg: &TrainConfig) -> Result<Self> {
        let env = env_with_obs(env, cfg.obs)?;
        let obs = observation_table(&env);
        Ok(Self {
            obs_size: env.obs_size(),
            reward: vec![0.0; env.n_objectives()],
            env,
            obs,
            // The trainer's stream; the network initialisation uses other seeds derived from cfg.seed.
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            episode: None,
            cell: 0,
            step: 0,
            episodes: 0,
            last_score: None,
        })
    }

    /// Starts an episode: the environment is reset with a seed from the trainer's stream.
    pub(crate) fn begin(&mut self, spec: usize, weights: Vec<f32>) {
        let seed = self.rng.random::<u64>();
        self.cell = self.env.reset(Some(seed));
        self.episode = Some(EpisodeState {
            seed,
            actions: Vec::new(),
            spec,
            weights,
            score: 0.0,
        });
    }

    /// Restores a running episode by replaying its actions from its seed.
    pub(crate) fn restore(&mut self, ep: Option<EpisodeState>) {
        self.episode = None;
        if let Some(ep) = ep {
            self.cell = self.env.reset(Some(ep.seed));
            for &a in &ep.actions {
                self.env.step_into(a, &mut self.reward);
                self.cell = self.env.cell();
            }
            self.episode = Some(ep);
        }
    }

    /// Progress at this point of a run with `updates` updates done.
    fn progress(
        &self,
        cfg: &TrainConfig,
        updates: usize,
        loss: Option<f32>,
        curriculum_len: usize,
    ) -> Progress {
        Progress {
            step: self.step,
            episodes: self.episodes,
            epsilon: cfg.epsilon(self.step),
            loss,
            curriculum_len,
            updates,
            episode_score: self.last_score,
        }
    }

    /// Whether a round of updates is due after the step just taken (every `update_every` steps,
    /// once `learning_starts` steps are done and the buffer holds a batch).
    fn update_due(&self, cfg: &TrainConfig, replay: &Replay) -> bool {
        self.step >= cfg.learning_starts
            && self.step.is_multiple_of(cfg.update_every)
            && replay.len() >= cfg.batch_size
    }

    /// The checkpoint header of the run at this point.
    fn header(
        &self,
        kind: &str,
        cfg: &TrainConfig,
        updates: usize,
        last_loss: Option<f32>,
    ) -> CheckpointHeader {
        CheckpointHeader {
            kind: kind.into(),
            config_json: cfg.to_json(),
            step: self.step,
            episodes: self.episodes,
            updates,
            rng: RngState::capture(&self.rng),
            episode: self.episode.clone(),
            last_loss,
            last_score: self.last_score,
        }
    }

    /// Restores the acting side (random stream, counters, running episode) and, if saved, the
    /// replay buffer; returns the update count and last loss of the header.
    fn restore_from(
        &mut self,
        ck: &Checkpoint,
        n_specs: usize,
        replay: &mut Replay,
    ) -> Result<(usize, Option<f32>)> {
        let h = &ck.header;
        if let Some(ep) = &h.episode
            && ep.spec >= n_specs
        {
            return Err(Error::Checkpoint("episode spec index out of range".into()));
        }
        self.rng = h.rng.restore()?;
        self.step = h.step;
        self.episodes = h.episodes;
        self.last_score = h.last_score;
        self.restore(h.episode.clone());
        if let Some(r) = &ck.replay {
            *replay = r.clone();
        }
        Ok((h.updates, h.last_loss))
    }

    /// ε-greedy: draws one uniform number every step (and an action when exploring), so that the
    /// stream does not depend on the network.
    pub(crate) fn explore(&mut self, eps: f64) -> Option<usize> {
        let u = self.rng.random::<f64>();
        (u < eps).then(|| self.rng.random_range(0..self.env.n_actions()))
    }

    /// The observation of the current cell.
    pub(crate) fn state(&self) -> &[f32] {
        &self.obs[self.cell * self.obs_size..(self.cell + 1) * self.obs_size]
    }

    /// Steps the environment, stores the transition, scores the step with `score`. Returns whether the
    /// episode ended.
    pub(crate) fn act(
        &mut self,
        action: usize,
        replay: &mut Replay,
        score: impl Fn(&[f32]) -> f32,
    ) -> bool {
        let (next, terminated, truncated) = self.env.step_into(action, &mut self.reward);
        replay.push(self.cell, action, next, &self.reward, terminated, truncated);
        let r = score(&self.reward) as f64;
        let ep = self.episode.as_mut().expect("an episode is running");
        ep.score += r;
        ep.actions.push(action);
        self.cell = next;
        self.step += 1;
        if terminated || truncated {
            self.episodes += 1;
            self.last_score = Some(ep.score);
            self.episode = None;
            true
        } else {
            false
        }
    }
}

/// The inputs of one learning step shared by every learner: states and TD-target pieces.
pub(crate) fn pair_batch(actor: &Actor, batch: &NStepBatch, rewards: Vec<f32>) -> PairBatch {
    PairBatch {
        states: gather_obs(&actor.obs, actor.obs_size, &batch.cells),
        next_states: gather_obs(&actor.obs, actor.obs_size, &batch.next_cells),
        actions: batch.actions.clone(),
        rewards,
        bootstrap: batch.bootstrap.clone(),
    }
}

fn model_config(
    cfg: &TrainConfig,
    vocab_size: usize,
    state_dim: usize,
    n_actions: usize,
) -> LogicQConfig {
    LogicQConfig {
        encoder: SpecEncoderConfig {
            vocab_size,
            hidden: cfg.enc_hidden,
            layers: cfg.enc_layers,
        },
        state_dim,
        n_actions,
        hidden: cfg.q_hidden,
        layers: cfg.q_layers,
    }
}

fn record_err(e: burn::store::RecordError) -> Error {
    Error::Record(e.to_string())
}

/// A module's parameters as burnpack bytes.
pub fn module_bytes<M: Module>(m: M) -> Result<Vec<u8>> {
    Ok(m.into_record().into_bytes().map_err(record_err)?.to_vec())
}

/// Loads burnpack bytes (from [`module_bytes`]) into a module of the same architecture.
pub fn load_module<M: Module>(m: M, bytes: &[u8]) -> Result<M> {
    let record =
        ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes.to_vec())).map_err(record_err)?;
    m.try_load_record(record).map_err(record_err)
}

/// The checkpoint of a trainer (fields `actor`, `cfg`, `updates`, `last_loss`, `learner`,
/// `replay`) of `kind`, with the replay buffer if asked and the given cached encodings.
macro_rules! checkpoint_of {
    ($t:ident, $kind:literal, $with_replay:expr, $encodings:expr) => {
        Ok(Checkpoint {
            header: $t.actor.header($kind, &$t.cfg, $t.updates, $t.last_loss),
            model: module_bytes($t.learner.model())?,
            target: module_bytes($t.learner.target_model())?,
            optimizer: $t.learner.optimizer_bytes().map_err(record_err)?,
            replay: $with_replay.then(|| $t.replay.clone()),
            encodings: $encodings,
        })
    };
}

/// Replaces `$t.learner` by a `$learner` that holds the checkpoint's online and target models
/// and optimiser state.
macro_rules! restore_learner {
    ($t:ident, $learner:ident, $ck:expr, $cfg:expr, $device:expr) => {{
        let (online, target) = checkpoint_models($t.learner.model(), $ck)?;
        $t.learner = $learner::from_model(online, &update_config($cfg), $device);
        $t.learner.set_target(target);
        if !$ck.optimizer.is_empty() {
            $t.learner
                .load_optimizer_bytes(&$ck.optimizer)
                .map_err(record_err)?;
        }
    }};
}

/// The configuration of a checkpoint written by a trainer of `kind`.
fn checkpoint_config(ck: &Checkpoint, kind: &str) -> Result<TrainConfig> {
    if ck.header.kind != kind {
        return Err(Error::Checkpoint(format!(
            "a `{}` checkpoint, not a {kind} one",
            ck.header.kind
        )));
    }
    ck.config()
}

/// The online and target models of a checkpoint, loaded into copies of `fresh` (an empty target
/// record means the target is the online model).
fn checkpoint_models<M: Module + Clone>(fresh: M, ck: &Checkpoint) -> Result<(M, M)> {
    let online = load_module(fresh.clone(), &ck.model)?;
    let target = if ck.target.is_empty() {
        online.clone()
    } else {
        load_module(fresh, &ck.target)?
    };
    Ok((online, target))
}

/// Seed of the network initialisation (distinct from the trainer's stream, fixed by `cfg.seed`).
pub(crate) fn init_seed(cfg: &TrainConfig) -> u64 {
    cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(1)
}

// ---------------------------------------------------------------------------------------------------
// The logic agent
// ---------------------------------------------------------------------------------------------------

/// Trains the logic-conditioned agent (spec encoder + UVFA Q-network) over a set of specifications.
pub struct LogicTrainer {
    cfg: TrainConfig,
    device: Device,
    actor: Actor,
    specs: Vec<Spec>,
    compiled: Vec<CompiledSpec>,
    tokens: Vec<Vec<u32>>,
    curriculum: Curriculum,
    learner: LogicLearner,
    replay: Replay,
    updates: usize,
    last_loss: Option<f32>,
    /// Acting copy of the online model (refreshed after updates) and the episode's cached encoding.
    acting: Option<LogicQ>,
    encoding: Option<Tensor<2>>,
}

impl LogicTrainer {
    /// A fresh trainer over `train_specs` (tokenised with `vocab`) in `env`.
    pub fn new(
        env: &NavEnv,
        train_specs: &[Spec],
        vocab: &Vocab,
        cfg: &TrainConfig,
        device: &Device,
    ) -> Result<Self> {
        cfg.validate()?;
        let actor = Actor::new(env, cfg)?;
        let mcfg = model_config(cfg, vocab.len(), actor.obs_size, actor.env.n_actions());
        let learner = LogicLearner::new(&mcfg, &update_config(cfg), device, init_seed(cfg));
        Self::build(actor, train_specs, vocab, cfg, device, learner)
    }

    /// Warm start: fine-tunes `model` (e.g. from a logic-agent checkpoint) on one fixed specification
    /// (curriculum off; every episode and every relabelling uses `spec`).
    pub fn warm_start(
        model: LogicQ,
        env: &NavEnv,
        spec: &Spec,
        vocab: &Vocab,
        cfg: &TrainConfig,
        device: &Device,
    ) -> Result<Self> {
        let mut cfg = cfg.clone();
        cfg.curriculum.enabled = false;
        cfg.specs_per_batch = 1;
        cfg.validate()?;
        let actor = Actor::new(env, &cfg)?;
        let learner = LogicLearner::from_model(model, &update_config(&cfg), device);
        Self::build(
            actor,
            std::slice::from_ref(spec),
            vocab,
            &cfg,
            device,
            learner,
        )
    }

    fn build(
        actor: Actor,
        specs: &[Spec],
        vocab: &Vocab,
        cfg: &TrainConfig,
        device: &Device,
        learner: LogicLearner,
    ) -> Result<Self> {
        if specs.is_empty() {
            return Err(Error::Input("no training specifications".into()));
        }
        let k = actor.env.n_objectives();
        if let Some(s) = specs
            .iter()
            .find(|s| CompiledSpec::new(s).max_objective() > k)
        {
            return Err(Error::Input(format!(
                "spec `{s}` uses an objective beyond {k}"
            )));
        }
        let tokens = specs
            .iter()
            .map(|s| vocab.encode_spec(s))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        Ok(Self {
            cfg: cfg.clone(),
            device: device.clone(),
            specs: specs.to_vec(),
            compiled: specs.iter().map(CompiledSpec::new).collect(),
            tokens,
            curriculum: Curriculum::new(specs, &cfg.curriculum),
            replay: Replay::new(cfg.buffer_size, k),
            actor,
            learner,
            updates: 0,
            last_loss: None,
            acting: None,
            encoding: None,
        })
    }

    /// Environment steps done.
    pub fn step(&self) -> usize {
        self.actor.step
    }

    /// Gradient updates done.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    /// The training specifications.
    pub fn specs(&self) -> &[Spec] {
        &self.specs
    }

    /// The current online model.
    pub fn model(&self) -> LogicQ {
        self.learner.model()
    }

    /// Progress at this point.
    pub fn progress(&self) -> Progress {
        self.actor.progress(
            &self.cfg,
            self.updates,
            self.last_loss,
            self.curriculum.max_len(self.actor.step),
        )
    }

    /// Trains for `steps` environment steps, calling `hook` after each.
    pub fn run(&mut self, steps: usize, hook: &mut dyn FnMut(&Progress)) -> Result<()> {
        let cfg = self.cfg.clone();
        for _ in 0..steps {
            let step = self.actor.step;
            // 1. A new episode acts under one specification sampled from the curriculum-filtered set;
            //    its encoding is computed once and cached for the whole episode.
            if self.actor.episode.is_none() {
                let spec = self
                    .curriculum
                    .sample(step, &mut self.actor.rng)
                    .expect("non-empty set");
                self.actor.begin(spec, Vec::new());
                self.encoding = None;
            }
            let spec = self.actor.episode.as_ref().map_or(0, |e| e.spec);

            // 2. ε-greedy action.
            let eps = cfg.epsilon(step);
            let action = match self.actor.explore(eps) {
                Some(a) => a,
                None => self.greedy_action(spec),
            };

            // 3. Environment step; the transition is stored with its reward vector.
            let compiled = &self.compiled[spec];
            self.actor
                .act(action, &mut self.replay, |r| compiled.eval(r));

            // 4. Learning: every `update_every` steps, `updates_per_round` DQN updates.
            let step = self.actor.step;
            if self.actor.update_due(&cfg, &self.replay) {
                for _ in 0..cfg.updates_per_round {
                    self.update(step)?;
                }
            }
            hook(&self.progress());
        }
        Ok(())
    }

    /// Greedy action in the current cell under the episode's specification.
    fn greedy_action(&mut self, spec: usize) -> usize {
        let model = self.acting.get_or_insert_with(|| self.learner.model());
        if self.encoding.is_none() {
            let (tokens, lengths) =
                token_batch(std::slice::from_ref(&self.tokens[spec]), &self.device);
            self.encoding = Some(model.encode(tokens, &lengths));
        }
        let s = self.actor.obs_size;
        let state = Tensor::<2>::from_data(
            TensorData::new(self.actor.state().to_vec(), [1, s]),
            &self.device,
        );
        model.greedy(state, self.encoding.clone().expect("encoded"))[0]
    }

    /// One DQN update: 32 transitions × 8 distinct specifications (256 rows, 8 sequences encoded).
    fn update(&mut self, step: usize) -> Result<()> {
        let cfg = &self.cfg;
        let positions = self.replay.sample(cfg.batch_size, &mut self.actor.rng);
        let batch = self.replay.nstep(&positions, cfg.n_step, cfg.gamma);
        let chosen =
            self.curriculum
                .sample_distinct(step, cfg.specs_per_batch, &mut self.actor.rng);
        let specs: Vec<CompiledSpec> = chosen.iter().map(|&i| self.compiled[i].clone()).collect();
        let rewards = batch.relabel_specs(&specs);
        let tokens: Vec<Vec<u32>> = chosen.iter().map(|&i| self.tokens[i].clone()).collect();
        let pairs = pair_batch(&self.actor, &batch, rewards);
        self.learner.set_lr(cfg.learning_rate(step));
        self.last_loss = Some(self.learner.update(&pairs, &tokens));
        self.updates += 1;
        if self.updates.is_multiple_of(cfg.target_sync) {
            self.learner.sync_target();
        }
        // The acting copy is refreshed lazily; the episode's encoding stays cached.
        self.acting = None;
        Ok(())
    }

    /// A checkpoint of everything needed to continue this run identically (`with_replay = false`
    /// leaves out the replay buffer: smaller, but a resumed run then refills it).
    pub fn checkpoint(&self, with_replay: bool) -> Result<Checkpoint> {
        checkpoint_of!(
            self,
            "logic",
            with_replay,
            CachedEncodings {
                target: self.learner.target_cache(),
                episode: self.encoding.clone().map(to_host),
            }
        )
    }

    /// Resumes a run from a checkpoint written by [`LogicTrainer::checkpoint`] (same environment and
    /// specifications as the original run).
    pub fn resume(
        env: &NavEnv,
        train_specs: &[Spec],
        vocab: &Vocab,
        ck: &Checkpoint,
        device: &Device,
    ) -> Result<Self> {
        let cfg = checkpoint_config(ck, "logic")?;
        let mut t = Self::new(env, train_specs, vocab, &cfg, device)?;
        restore_learner!(t, LogicLearner, ck, &cfg, device);
        (t.updates, t.last_loss) = t.actor.restore_from(ck, t.specs.len(), &mut t.replay)?;
        t.learner
            .restore_target_cache(&ck.encodings.target)
            .map_err(Error::Checkpoint)?;
        if let Some(e) = &ck.encodings.episode {
            let width = t.learner.model().encoder.output_dim();
            if e.len() != width || t.actor.episode.is_none() {
                return Err(Error::Checkpoint(
                    "the saved episode encoding does not fit the model or the episode".into(),
                ));
            }
            t.encoding = Some(Tensor::from_data(
                TensorData::new(e.clone(), [1, width]),
                device,
            ));
        }
        Ok(t)
    }
}

// ---------------------------------------------------------------------------------------------------
// The linear agent
// ---------------------------------------------------------------------------------------------------

/// A weight vector drawn from Dirichlet(α = 1) (normalised unit exponentials).
pub fn dirichlet_ones<R: rand::Rng + ?Sized>(k: usize, rng: &mut R) -> Vec<f32> {
    let mut w: Vec<f64> = (0..k).map(|_| -(1.0 - rng.random::<f64>()).ln()).collect();
    let s: f64 = w.iter().sum();
    if s <= 0.0 || !s.is_finite() {
        return vec![1.0 / k as f32; k];
    }
    w.iter_mut().for_each(|x| *x /= s);
    w.into_iter().map(|x| x as f32).collect()
}

/// Trains the linear agent: the same loop with weight vectors drawn from Dirichlet(α = 1) per episode
/// and per relabelling instead of specifications, reward `w · r`.
pub struct LinearTrainer {
    cfg: TrainConfig,
    device: Device,
    actor: Actor,
    learner: WeightLearner,
    replay: Replay,
    updates: usize,
    last_loss: Option<f32>,
    acting: Option<WeightQ>,
}

impl LinearTrainer {
    /// A fresh trainer in `env`.
    pub fn new(env: &NavEnv, cfg: &TrainConfig, device: &Device) -> Result<Self> {
        cfg.validate()?;
        let actor = Actor::new(env, cfg)?;
        let k = actor.env.n_objectives();
        let mcfg = WeightQConfig {
            state_dim: actor.obs_size,
            n_objectives: k,
            n_actions: actor.env.n_actions(),
            hidden: cfg.q_hidden,
            layers: cfg.q_layers,
        };
        let learner = WeightLearner::new(&mcfg, &update_config(cfg), device, init_seed(cfg));
        Ok(Self {
            cfg: cfg.clone(),
            device: device.clone(),
            replay: Replay::new(cfg.buffer_size, k),
            actor,
            learner,
            updates: 0,
            last_loss: None,
            acting: None,
        })
    }

    /// Environment steps done.
    pub fn step(&self) -> usize {
        self.actor.step
    }

    /// The current online model.
    pub fn model(&self) -> WeightQ {
        self.learner.model()
    }

    /// Progress at this point.
    pub fn progress(&self) -> Progress {
        self.actor
            .progress(&self.cfg, self.updates, self.last_loss, 0)
    }

    /// A checkpoint of everything needed to continue this run identically (see
    /// [`LogicTrainer::checkpoint`]).
    pub fn checkpoint(&self, with_replay: bool) -> Result<Checkpoint> {
        checkpoint_of!(self, "linear", with_replay, CachedEncodings::default())
    }

    /// Resumes a run from a checkpoint written by [`LinearTrainer::checkpoint`] (same environment).
    pub fn resume(env: &NavEnv, ck: &Checkpoint, device: &Device) -> Result<Self> {
        let cfg = checkpoint_config(ck, "linear")?;
        let mut t = Self::new(env, &cfg, device)?;
        restore_learner!(t, WeightLearner, ck, &cfg, device);
        (t.updates, t.last_loss) = t.actor.restore_from(ck, 1, &mut t.replay)?;
        Ok(t)
    }

    /// Trains for `steps` environment steps, calling `hook` after each.
    pub fn run(&mut self, steps: usize, hook: &mut dyn FnMut(&Progress)) -> Result<()> {
        let cfg = self.cfg.clone();
        let k = self.actor.env.n_objectives();
        for _ in 0..steps {
            let step = self.actor.step;
            if self.actor.episode.is_none() {
                let w = dirichlet_ones(k, &mut self.actor.rng);
                self.actor.begin(0, w);
            }
            let w = self
                .actor
                .episode
                .as_ref()
                .map(|e| e.weights.clone())
                .unwrap_or_default();
            let action = match self.actor.explore(cfg.epsilon(step)) {
                Some(a) => a,
                None => {
                    let model = self.acting.get_or_insert_with(|| self.learner.model());
                    let s = self.actor.obs_size;
                    let state = Tensor::<2>::from_data(
                        TensorData::new(self.actor.state().to_vec(), [1, s]),
                        &self.device,
                    );
                    let wt =
                        Tensor::<2>::from_data(TensorData::new(w.clone(), [1, k]), &self.device);
                    model.greedy(state, wt)[0]
                }
            };
            self.actor.act(action, &mut self.replay, |r| {
                w.iter().zip(r).map(|(a, b)| a * b).sum()
            });
            let step = self.actor.step;
            if self.actor.update_due(&cfg, &self.replay) {
                for _ in 0..cfg.updates_per_round {
                    let positions = self.replay.sample(cfg.batch_size, &mut self.actor.rng);
                    let batch = self.replay.nstep(&positions, cfg.n_step, cfg.gamma);
                    let weights: Vec<Vec<f32>> = (0..cfg.specs_per_batch)
                        .map(|_| dirichlet_ones(k, &mut self.actor.rng))
                        .collect();
                    let rewards = batch.relabel_weights(&weights);
                    let pairs = pair_batch(&self.actor, &batch, rewards);
                    self.learner.set_lr(cfg.learning_rate(step));
                    self.last_loss = Some(self.learner.update(&pairs, &weights));
                    self.updates += 1;
                    if self.updates.is_multiple_of(cfg.target_sync) {
                        self.learner.sync_target();
                    }
                    self.acting = None;
                }
            }
            hook(&self.progress());
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------------
// The single-spec DQN baseline
// ---------------------------------------------------------------------------------------------------

/// Trains a plain DQN (no encoder, no conditioning) on one fixed specification.
pub struct DqnTrainer {
    cfg: TrainConfig,
    device: Device,
    actor: Actor,
    spec: CompiledSpec,
    learner: PlainLearner,
    replay: Replay,
    updates: usize,
    last_loss: Option<f32>,
    acting: Option<PlainQ>,
}

impl DqnTrainer {
    /// A fresh trainer for `spec` in `env`.
    pub fn new(env: &NavEnv, spec: &Spec, cfg: &TrainConfig, device: &Device) -> Result<Self> {
        cfg.validate()?;
        let actor = Actor::new(env, cfg)?;
        let k = actor.env.n_objectives();
        let compiled = CompiledSpec::new(spec);
        if compiled.max_objective() > k {
            return Err(Error::Input(format!(
                "spec `{spec}` uses an objective beyond {k}"
            )));
        }
        let mcfg = PlainQConfig {
            state_dim: actor.obs_size,
            n_actions: actor.env.n_actions(),
            hidden: cfg.q_hidden,
            layers: cfg.q_layers,
        };
        let learner = PlainLearner::new(&mcfg, &update_config(cfg), device, init_seed(cfg));
        Ok(Self {
            cfg: cfg.clone(),
            device: device.clone(),
            replay: Replay::new(cfg.buffer_size, k),
            spec: compiled,
            actor,
            learner,
            updates: 0,
            last_loss: None,
            acting: None,
        })
    }

    /// Environment steps done.
    pub fn step(&self) -> usize {
        self.actor.step
    }

    /// The current online model.
    pub fn model(&self) -> PlainQ {
        self.learner.model()
    }

    /// Progress at this point.
    pub fn progress(&self) -> Progress {
        self.actor
            .progress(&self.cfg, self.updates, self.last_loss, 0)
    }

    /// A checkpoint of everything needed to continue this run identically (see
    /// [`LogicTrainer::checkpoint`]).
    pub fn checkpoint(&self, with_replay: bool) -> Result<Checkpoint> {
        checkpoint_of!(self, "dqn", with_replay, CachedEncodings::default())
    }

    /// Resumes a run from a checkpoint written by [`DqnTrainer::checkpoint`] (same environment and
    /// specification).
    pub fn resume(env: &NavEnv, spec: &Spec, ck: &Checkpoint, device: &Device) -> Result<Self> {
        let cfg = checkpoint_config(ck, "dqn")?;
        let mut t = Self::new(env, spec, &cfg, device)?;
        restore_learner!(t, PlainLearner, ck, &cfg, device);
        (t.updates, t.last_loss) = t.actor.restore_from(ck, 1, &mut t.replay)?;
        Ok(t)
    }

    /// Trains for `steps` environment steps, calling `hook` after each.
    pub fn run(&mut self, steps: usize, hook: &mut dyn FnMut(&Progress)) -> Result<()> {
        let cfg = self.cfg.clone();
        for _ in 0..steps {
            let step = self.actor.step;
            if self.actor.episode.is_none() {
                self.actor.begin(0, Vec::new());
            }
            let action = match self.actor.explore(cfg.epsilon(step)) {
                Some(a) => a,
                None => {
                    let model = self.acting.get_or_insert_with(|| self.learner.model());
                    let s = self.actor.obs_size;
                    let state = Tensor::<2>::from_data(
                        TensorData::new(self.actor.state().to_vec(), [1, s]),
                        &self.device,
                    );
                    model.greedy(state)[0]
                }
            };
            let spec = &self.spec;
            self.actor.act(action, &mut self.replay, |r| spec.eval(r));
            let step = self.actor.step;
            if self.actor.update_due(&cfg, &self.replay) {
                for _ in 0..cfg.updates_per_round {
                    let positions = self.replay.sample(cfg.batch_size, &mut self.actor.rng);
                    let batch = self.replay.nstep(&positions, cfg.n_step, cfg.gamma);
                    let rewards = batch.relabel_specs(std::slice::from_ref(&self.spec));
                    let pairs = pair_batch(&self.actor, &batch, rewards);
                    self.learner.set_lr(cfg.learning_rate(step));
                    self.last_loss = Some(self.learner.update(&pairs));
                    self.updates += 1;
                    if self.updates.is_multiple_of(cfg.target_sync) {
                        self.learner.sync_target();
                    }
                    self.acting = None;
                }
            }
            hook(&self.progress());
        }
        Ok(())
    }
}
