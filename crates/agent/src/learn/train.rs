//! The training loop: one DQN loop ([`Trainer`]) over any environment `E: MoEnv` and any
//! [`Conditioning`] — a spec through the encoder ([`Logic`], the paper's agent), a weight vector
//! ([`Linear`], the Dirichlet agent), one fixed spec ([`SingleSpec`], the DQN baseline), `N`
//! fixed specs in one batched network ([`Baselines`], many baselines trained in lockstep), or the
//! training specs' fingerprints over the reward alphabet ([`SfGpi`], successor features and GPI,
//! whose learner is the successor-feature TD learner rather than a DQN one).
//!
//! The loop reads top to bottom in [`Trainer::run`], in the style of CleanRL's `dqn.py`: start
//! an episode under a condition, act ε-greedily, store the transition with its reward VECTOR, and
//! every `update_every` steps sample a batch, relabel it with freshly drawn conditions (n-step
//! returns from spec-lang's batched evaluator), take one DQN step (Huber, Adam, Double DQN, target
//! network synced on a period). A termination ends bootstrapping; a truncation (the time limit)
//! does not. [`Trainer::run_schedule`] adds the evaluation schedule (`eval_every`).
//!
//! One seeded ChaCha8 stream drives every draw of a trainer (conditions, environment seeds per
//! episode, ε, actions, replay and relabelling samples), in a fixed order over the actors; the
//! network initialisation has its own seed derived from the same seed ([`init_seed`]). The same seed
//! gives the same run, and a checkpoint (the stream's position, the replay buffers, each running
//! episode's seed and actions) resumes it exactly.

use burn::tensor::{Device, Tensor, TensorData};
use morl_env::MoEnv;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use spec_lang::{CompiledSpec, Spec, Vocab};

use crate::learn::checkpoint::{
    ActorState, CachedEncodings, Checkpoint, CheckpointHeader, EpisodeState, RngState,
};
use crate::learn::config::TrainConfig;
use crate::learn::curriculum::Curriculum;
use crate::learn::replay::{NStepBatch, Replay};
use crate::learn::successor::{SfGpiConfig, SfLearner};
use crate::learn::update::{
    Learn, Learner, PairBatch, QModel, TargetCache, UpdateConfig, target_cache_entries,
    target_cache_from_entries,
};
use crate::nets::host::{HostValues, argmax_rows, to_host};
use crate::nets::model::HostBatched;
use crate::nets::model::{
    BatchedQ, BatchedQConfig, LogicQ, PlainQ, PlainQConfig, WeightQ, WeightQConfig,
};
use crate::nets::successor::SfModel;
use crate::{Error, Result};

/// What a trainer reports to its hook after every environment step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Progress {
    /// Environment steps done (per actor).
    pub step: usize,
    /// Episodes finished (by the first actor).
    pub episodes: usize,
    /// ε used for the last action.
    pub epsilon: f64,
    /// Loss of the last gradient update (`None` before the first).
    pub loss: Option<f32>,
    /// Curriculum maximum text length `L` at this step (0 without a curriculum).
    pub curriculum_len: usize,
    /// Gradient updates done.
    pub updates: usize,
    /// Undiscounted score of the first actor's last finished episode under its own condition.
    pub episode_score: Option<f64>,
    /// The learning rate of the last update.
    pub learning_rate: f64,
    /// Mean online `Q(s, a)` over the rows of the last update (CleanRL's `losses/q_values`;
    /// `None` before this trainer's first update, also after a resume).
    pub q_values: Option<f32>,
}

/// A stop of [`Trainer::run_schedule`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stop {
    /// Environment steps done.
    pub step: usize,
    /// Whether this is an evaluation point (the start, every `eval_every` steps, the end) rather
    /// than only one of the extra stops asked for.
    pub evaluate: bool,
}

/// The seed of the network initialisation, derived from the run's seed (the trainer's own stream
/// is seeded with the run's seed itself).
pub fn init_seed(seed: u64) -> u64 {
    seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(1)
}

/// The DQN update settings of a configuration.
pub fn update_config(cfg: &TrainConfig) -> UpdateConfig {
    UpdateConfig::new()
        .with_lr(cfg.lr)
        .with_double_dqn(cfg.double_dqn)
        .with_huber_delta(cfg.huber_delta as f32)
        .with_grad_clip(cfg.grad_clip as f32)
}

pub use crate::learn::update::{load_module, module_bytes};

// ---------------------------------------------------------------------------------------------------
// What conditions the network

/// The condition an episode runs under: an index into the conditioning's specifications, and a
/// weight vector (the linear agent's; empty otherwise).
pub type Condition = EpisodeState;

/// What the Q-network is conditioned on — the one thing that differs between the logic agent, the
/// linear agent and the single-spec baselines. Everything else is [`Trainer`]'s loop.
pub trait Conditioning {
    /// What learns from its relabelled batches: the DQN [`Learner`] of a Q-model, or the
    /// successor-feature learner.
    type Learner: Learn;
    /// The checkpoint kind (`"logic"`, `"linear"`, `"dqn"`, `"baselines"`).
    const KIND: &'static str;

    /// Takes the run's settings (the curriculum, conditions per batch) before training starts.
    fn configure(&mut self, _cfg: &TrainConfig) {}
    /// Environments stepped in lockstep, one per actor (1, or `N` for [`Baselines`]).
    fn n_actors(&self) -> usize {
        1
    }
    /// A fresh learner on `device`, its weights fixed by `seed`.
    fn init(
        &self,
        cfg: &TrainConfig,
        obs_dim: usize,
        n_actions: usize,
        device: &Device,
        seed: u64,
    ) -> Self::Learner;
    /// How its episodes' conditions score reward vectors.
    fn scoring(&self) -> Scoring<'_>;
    /// The condition of a new episode of `actor` at `step` (`spec` and `weights` of the result;
    /// the caller fills in the rest).
    fn episode(&mut self, actor: usize, step: usize, rng: &mut ChaCha8Rng) -> (usize, Vec<f32>);
    /// Greedy actions of the actors (observations `[K × S]`) under their episodes' conditions,
    /// by the learner's current online model (`acting`).
    fn greedy(
        &mut self,
        acting: Acting<'_, Self::Learner>,
        states: &[f32],
        conds: &[&Condition],
        device: &Device,
    ) -> Vec<usize>;
    /// The conditions and the n-step returns `[M·B]` of a learning step, one batch per actor.
    fn relabel(
        &mut self,
        batches: &[NStepBatch],
        step: usize,
        rng: &mut ChaCha8Rng,
    ) -> (Vec<f32>, <Self::Learner as Learn>::Conds);
    /// Takes the mean |TD error| of each condition of the last [`Conditioning::relabel`]'s
    /// update, in its order (what sampling by TD error weighs specifications by).
    fn observe_td(&mut self, _td: &[f32]) {}
    /// The curriculum's maximum spec length at `step` (0 without one).
    fn curriculum_len(&self, _step: usize) -> usize {
        0
    }
    /// The sampling weights a checkpoint keeps (empty when sampling is uniform).
    fn spec_weights(&self) -> Vec<u64> {
        Vec::new()
    }
    /// Restores [`Conditioning::spec_weights`].
    fn restore_spec_weights(&mut self, saved: &[u64]) -> Result<()> {
        if saved.is_empty() {
            Ok(())
        } else {
            Err(Error::Checkpoint(format!(
                "the checkpoint has specification weights; a {} run has none",
                Self::KIND
            )))
        }
    }
    /// The caches a checkpoint keeps so that a resume is exact.
    fn save_caches(&self, _learner: &Self::Learner) -> CachedEncodings {
        CachedEncodings::default()
    }
    /// Restores [`Conditioning::save_caches`] (into the learner's cache, too).
    fn restore_caches(
        &mut self,
        _saved: &CachedEncodings,
        _learner: &mut Self::Learner,
        _device: &Device,
    ) -> Result<()> {
        Ok(())
    }
}

/// A state row for the acting forward pass.
fn state_tensor(states: &[f32], rows: usize, device: &Device) -> Tensor<2> {
    let s = states.len() / rows.max(1);
    Tensor::from_data(TensorData::new(states.to_vec(), [rows, s]), device)
}

/// Specifications with their compiled forms, indexed by a condition's `spec`.
pub struct SpecSet {
    specs: Vec<Spec>,
    compiled: Vec<CompiledSpec>,
}

impl SpecSet {
    fn new(specs: &[Spec]) -> Self {
        Self {
            specs: specs.to_vec(),
            compiled: specs.iter().map(CompiledSpec::new).collect(),
        }
    }
}

/// How an episode's condition scores a reward vector.
#[derive(Clone, Copy)]
pub enum Scoring<'a> {
    /// By the specification of the set that the condition's `spec` indexes.
    Specs(&'a SpecSet),
    /// By the condition's weight vector of this many values, `w · r`.
    Weights(usize),
}

impl Scoring<'_> {
    /// Checks the conditions against an environment of `k` objectives.
    fn check(self, k: usize) -> Result<()> {
        match self {
            Scoring::Specs(set) => match set
                .specs
                .iter()
                .find(|s| CompiledSpec::new(s).max_objective() > k)
            {
                Some(s) => Err(Error::Input(format!(
                    "spec `{s}` uses an objective beyond the environment's {k}"
                ))),
                None => Ok(()),
            },
            Scoring::Weights(n) if n != k => Err(Error::Input(format!(
                "weight vectors of {n} values for an environment of {k} objectives"
            ))),
            Scoring::Weights(_) => Ok(()),
        }
    }

    /// Whether a restored episode's condition is one of these.
    fn valid(self, cond: &Condition) -> bool {
        match self {
            Scoring::Specs(set) => cond.spec < set.specs.len(),
            Scoring::Weights(n) => cond.weights.len() == n,
        }
    }

    /// The scalar reward of a reward vector under an episode's condition.
    fn reward(self, cond: &Condition, r: &[f32]) -> f32 {
        match self {
            Scoring::Specs(set) => set.compiled[cond.spec].eval(r),
            Scoring::Weights(_) => cond.weights.iter().zip(r).map(|(a, b)| a * b).sum(),
        }
    }
}

/// The logic agent: episodes and relabelling draw specifications from the training set through
/// the length curriculum; the network sees them through the spec encoder.
pub struct Logic {
    set: SpecSet,
    tokens: Vec<Vec<u32>>,
    vocab_size: usize,
    curriculum: Curriculum,
    specs_per_batch: usize,
    /// The specifications of the last relabelling, in its order (for [`Conditioning::observe_td`]).
    last_chosen: Vec<usize>,
    /// The running episode's encoding, computed once per episode by the acting model.
    encoding: Option<Tensor<2>>,
}

impl Logic {
    /// The logic conditioning over `specs` (tokenised with `vocab`); the run's configuration
    /// sets its curriculum.
    pub fn new(specs: &[Spec], vocab: &Vocab) -> Result<Self> {
        if specs.is_empty() {
            return Err(Error::Input("no training specifications".into()));
        }
        let tokens = specs
            .iter()
            .map(|s| vocab.encode_spec(s))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        Ok(Self {
            set: SpecSet::new(specs),
            curriculum: Curriculum::new(specs, &TrainConfig::default().curriculum),
            tokens,
            vocab_size: vocab.len(),
            specs_per_batch: TrainConfig::default().specs_per_batch,
            last_chosen: Vec::new(),
            encoding: None,
        })
    }

    /// The training specifications.
    pub fn specs(&self) -> &[Spec] {
        &self.set.specs
    }
}

impl Conditioning for Logic {
    type Learner = Learner<LogicQ>;
    const KIND: &'static str = "logic";

    fn configure(&mut self, cfg: &TrainConfig) {
        self.curriculum = Curriculum::new(&self.set.specs, &cfg.curriculum)
            .with_priority(cfg.spec_priority.as_ref());
        self.specs_per_batch = cfg.specs_per_batch;
    }
    fn init(
        &self,
        cfg: &TrainConfig,
        obs: usize,
        actions: usize,
        device: &Device,
        seed: u64,
    ) -> Learner<LogicQ> {
        Learner::new(&update_config(cfg), device, |ad| {
            cfg.logic_model(self.vocab_size, obs, actions)
                .init_seeded(ad, seed)
        })
    }
    fn scoring(&self) -> Scoring<'_> {
        Scoring::Specs(&self.set)
    }
    fn episode(&mut self, _: usize, step: usize, rng: &mut ChaCha8Rng) -> (usize, Vec<f32>) {
        self.encoding = None;
        let spec = self.curriculum.sample(step, rng).expect("non-empty set");
        (spec, Vec::new())
    }
    fn greedy(
        &mut self,
        mut acting: Acting<'_, Learner<LogicQ>>,
        states: &[f32],
        conds: &[&Condition],
        device: &Device,
    ) -> Vec<usize> {
        let model = acting.model();
        let tokens = &self.tokens[conds[0].spec];
        let enc = self
            .encoding
            .get_or_insert_with(|| model.encode_specs(std::slice::from_ref(tokens), device));
        model.greedy(state_tensor(states, conds.len(), device), enc.clone())
    }
    fn relabel(
        &mut self,
        batches: &[NStepBatch],
        step: usize,
        rng: &mut ChaCha8Rng,
    ) -> (Vec<f32>, Vec<Vec<u32>>) {
        let chosen = self
            .curriculum
            .sample_distinct(step, self.specs_per_batch, rng);
        let specs: Vec<CompiledSpec> = chosen
            .iter()
            .map(|&i| self.set.compiled[i].clone())
            .collect();
        let rewards = batches[0].relabel_specs(&specs);
        let tokens = chosen.iter().map(|&i| self.tokens[i].clone()).collect();
        self.last_chosen = chosen;
        (rewards, tokens)
    }
    fn observe_td(&mut self, td: &[f32]) {
        if self.curriculum.is_weighted() {
            for (&spec, &e) in self.last_chosen.iter().zip(td) {
                self.curriculum.observe(spec, e);
            }
        }
    }
    fn curriculum_len(&self, step: usize) -> usize {
        self.curriculum.max_len(step)
    }
    fn spec_weights(&self) -> Vec<u64> {
        self.curriculum.spec_weights()
    }
    fn restore_spec_weights(&mut self, saved: &[u64]) -> Result<()> {
        self.curriculum
            .restore_spec_weights(saved)
            .map_err(Error::Checkpoint)
    }
    fn save_caches(&self, learner: &Learner<LogicQ>) -> CachedEncodings {
        CachedEncodings {
            target: target_cache_entries(learner.cache()),
            episode: self.encoding.clone().map(to_host),
        }
    }
    fn restore_caches(
        &mut self,
        saved: &CachedEncodings,
        learner: &mut Learner<LogicQ>,
        device: &Device,
    ) -> Result<()> {
        let width = learner.online_structure().encoder.output_dim();
        self.encoding = match &saved.episode {
            Some(e) if e.len() == width => Some(Tensor::from_data(
                TensorData::new(e.clone(), [1, width]),
                device,
            )),
            Some(_) => {
                return Err(Error::Checkpoint(
                    "the saved episode encoding does not fit the model".into(),
                ));
            }
            None => None,
        };
        let cache: TargetCache =
            target_cache_from_entries(&saved.target, width, device).map_err(Error::Checkpoint)?;
        learner.set_cache(cache);
        Ok(())
    }
}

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

/// The linear agent: weight vectors drawn from Dirichlet(α = 1) per episode and per relabelling,
/// reward `w · r`.
pub struct Linear {
    k: usize,
    per_batch: usize,
}

impl Linear {
    /// The linear conditioning over `n_objectives` objectives.
    pub fn new(n_objectives: usize) -> Self {
        Self {
            k: n_objectives,
            per_batch: TrainConfig::default().specs_per_batch,
        }
    }
}

impl Conditioning for Linear {
    type Learner = Learner<WeightQ>;
    const KIND: &'static str = "linear";

    fn configure(&mut self, cfg: &TrainConfig) {
        self.per_batch = cfg.specs_per_batch;
    }
    fn init(
        &self,
        cfg: &TrainConfig,
        obs: usize,
        actions: usize,
        device: &Device,
        seed: u64,
    ) -> Learner<WeightQ> {
        Learner::new(&update_config(cfg), device, |ad| {
            WeightQConfig::new(self.k, obs, actions)
                .with_hidden(cfg.q_hidden)
                .with_layers(cfg.q_layers)
                .init_seeded(ad, seed)
        })
    }
    fn scoring(&self) -> Scoring<'_> {
        Scoring::Weights(self.k)
    }
    fn episode(&mut self, _: usize, _: usize, rng: &mut ChaCha8Rng) -> (usize, Vec<f32>) {
        (0, dirichlet_ones(self.k, rng))
    }
    fn greedy(
        &mut self,
        mut acting: Acting<'_, Learner<WeightQ>>,
        states: &[f32],
        conds: &[&Condition],
        device: &Device,
    ) -> Vec<usize> {
        let model = acting.model();
        let w = Tensor::<2>::from_data(
            TensorData::new(conds[0].weights.clone(), [1, self.k]),
            device,
        );
        model.greedy(state_tensor(states, conds.len(), device), w)
    }
    fn relabel(
        &mut self,
        batches: &[NStepBatch],
        _: usize,
        rng: &mut ChaCha8Rng,
    ) -> (Vec<f32>, Vec<Vec<f32>>) {
        let weights: Vec<Vec<f32>> = (0..self.per_batch)
            .map(|_| dirichlet_ones(self.k, rng))
            .collect();
        (batches[0].relabel_weights(&weights), weights)
    }
}

/// The single-spec DQN baseline: no conditioning, one fixed specification.
pub struct SingleSpec {
    set: SpecSet,
}

impl SingleSpec {
    /// The baseline of `spec`.
    pub fn new(spec: &Spec) -> Self {
        Self {
            set: SpecSet::new(std::slice::from_ref(spec)),
        }
    }
}

impl Conditioning for SingleSpec {
    type Learner = Learner<PlainQ>;
    const KIND: &'static str = "dqn";

    fn init(
        &self,
        cfg: &TrainConfig,
        obs: usize,
        actions: usize,
        device: &Device,
        seed: u64,
    ) -> Learner<PlainQ> {
        Learner::new(&update_config(cfg), device, |ad| {
            PlainQConfig::new(obs, actions)
                .with_hidden(cfg.q_hidden)
                .with_layers(cfg.q_layers)
                .init_seeded(ad, seed)
        })
    }
    fn scoring(&self) -> Scoring<'_> {
        Scoring::Specs(&self.set)
    }
    fn episode(&mut self, _: usize, _: usize, _: &mut ChaCha8Rng) -> (usize, Vec<f32>) {
        (0, Vec::new())
    }
    fn greedy(
        &mut self,
        mut acting: Acting<'_, Learner<PlainQ>>,
        states: &[f32],
        conds: &[&Condition],
        device: &Device,
    ) -> Vec<usize> {
        acting
            .model()
            .greedy(state_tensor(states, conds.len(), device))
    }
    fn relabel(&mut self, batches: &[NStepBatch], _: usize, _: &mut ChaCha8Rng) -> (Vec<f32>, ()) {
        (batches[0].relabel_specs(&self.set.compiled), ())
    }
}

/// `N` single-spec baselines trained together: `N` plain Q-networks (one per specification) in one
/// batched network ([`BatchedQ`]), `N` environments stepped in lockstep, acting as one batched
/// forward pass and every update one batched step (each network on its own batch from its own
/// replay buffer). 100 baselines cost far less than 100 runs.
pub struct Baselines {
    set: SpecSet,
}

impl Baselines {
    /// One baseline per specification.
    pub fn new(specs: &[Spec]) -> Result<Self> {
        if specs.is_empty() {
            return Err(Error::Input("no specifications for the baselines".into()));
        }
        Ok(Self {
            set: SpecSet::new(specs),
        })
    }

    /// The specifications, in network order.
    pub fn specs(&self) -> &[Spec] {
        &self.set.specs
    }
}

impl Conditioning for Baselines {
    type Learner = Learner<BatchedQ>;
    const KIND: &'static str = "baselines";

    fn n_actors(&self) -> usize {
        self.set.specs.len()
    }
    fn init(
        &self,
        cfg: &TrainConfig,
        obs: usize,
        actions: usize,
        device: &Device,
        seed: u64,
    ) -> Learner<BatchedQ> {
        Learner::new(&update_config(cfg), device, |ad| {
            BatchedQConfig::new(self.set.specs.len(), obs, actions)
                .with_hidden(cfg.q_hidden)
                .with_layers(cfg.q_layers)
                .init_seeded(ad, seed)
        })
    }
    fn scoring(&self) -> Scoring<'_> {
        Scoring::Specs(&self.set)
    }
    fn episode(&mut self, actor: usize, _: usize, _: &mut ChaCha8Rng) -> (usize, Vec<f32>) {
        (actor, Vec::new())
    }
    /// On the host, from the optimiser's values: no copy of the `N` networks into the backend
    /// per update (each network on its own actor's observation).
    fn greedy(
        &mut self,
        acting: Acting<'_, Learner<BatchedQ>>,
        states: &[f32],
        conds: &[&Condition],
        _: &Device,
    ) -> Vec<usize> {
        let (model, values) = acting.host();
        let (q, _) = HostBatched::of(model, values).forward(states, conds.len(), false);
        argmax_rows(&q, q.len() / conds.len().max(1))
    }
    fn relabel(&mut self, batches: &[NStepBatch], _: usize, _: &mut ChaCha8Rng) -> (Vec<f32>, ()) {
        let rewards = batches
            .iter()
            .zip(&self.set.compiled)
            .flat_map(|(b, spec)| b.relabel_specs(std::slice::from_ref(spec)))
            .collect();
        (rewards, ())
    }
}

/// The successor-feature agent (issue 27): episodes under training specifications acting by GPI
/// over the learned policies with the episode spec's fingerprint; every learning step a TD step
/// of all `K` policies' successor features on the replayed pairs (the reward vectors' symbols
/// are its "relabelling", counted as they are experienced). No spec encoder: any spec is answered
/// by GPI over its fingerprint.
pub struct SfGpi {
    set: SpecSet,
    policies: Vec<Spec>,
    n_objectives: usize,
    cfg: SfGpiConfig,
    /// The running episode's spec and fingerprint (recomputed when the alphabet grows).
    fingerprint: Option<(usize, Vec<f32>)>,
    scratch: Vec<f32>,
}

impl SfGpi {
    /// Episodes under `specs`; the policies are the first `cfg.policies` of them (all of them
    /// when there are fewer), in a world of `n_objectives` objectives.
    ///
    /// # Errors
    /// [`Error::Input`] with no specifications, [`Error::Config`] with settings out of range.
    pub fn new(specs: &[Spec], n_objectives: usize, cfg: &SfGpiConfig) -> Result<Self> {
        if specs.is_empty() {
            return Err(Error::Input("no training specifications".into()));
        }
        cfg.validate().map_err(Error::Config)?;
        Ok(Self {
            set: SpecSet::new(specs),
            policies: specs[..cfg.policies.min(specs.len())].to_vec(),
            n_objectives,
            cfg: cfg.clone(),
            fingerprint: None,
            scratch: Vec::new(),
        })
    }

    /// The policies' specifications.
    pub fn policies(&self) -> &[Spec] {
        &self.policies
    }

    /// A warm start's conditioning: every episode under `spec`, acting by GPI over `policies`
    /// (an existing model's, `spec`'s own last), in a world of `n_objectives` objectives.
    ///
    /// # Errors
    /// [`Error::Config`] with settings out of range.
    pub fn warm(
        spec: &Spec,
        policies: &[Spec],
        n_objectives: usize,
        cfg: &SfGpiConfig,
    ) -> Result<Self> {
        let cfg = SfGpiConfig {
            policies: policies.len(),
            policy_episodes: 0.0,
            ..cfg.clone()
        };
        cfg.validate().map_err(Error::Config)?;
        Ok(Self {
            set: SpecSet::new(std::slice::from_ref(spec)),
            policies: policies.to_vec(),
            n_objectives,
            cfg,
            fingerprint: None,
            scratch: Vec::new(),
        })
    }
}

/// An action for an observation the learner never met: spread over the actions by the
/// observation's bits and the episode's step, so that unmet states are walked through rather than
/// pushed against one wall.
fn unmet_action(obs: &[f32], t: usize, n_actions: usize) -> usize {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for x in obs {
        h = (h ^ u64::from(x.to_bits())).wrapping_mul(0x0100_0000_01b3);
    }
    h = (h ^ t as u64).wrapping_mul(0x0100_0000_01b3);
    (h % n_actions as u64) as usize
}

impl Conditioning for SfGpi {
    type Learner = SfLearner;
    const KIND: &'static str = "sf-gpi";

    /// The features' discount is the loop's (`SfGpiConfig::train_config` sets it from the
    /// agent's `gamma`), so that a checkpoint's configuration states it.
    fn init(&self, cfg: &TrainConfig, obs: usize, actions: usize, _: &Device, _: u64) -> SfLearner {
        // The settings as they act (the policies there are), which the checkpoints keep.
        let sf = SfGpiConfig {
            gamma: cfg.gamma,
            policies: self.policies.len(),
            ..self.cfg.clone()
        };
        SfLearner::new(&sf, &self.policies, self.n_objectives, actions, obs)
            .expect("checked by SfGpi::new and the loop's configuration")
    }
    fn scoring(&self) -> Scoring<'_> {
        Scoring::Specs(&self.set)
    }
    fn episode(&mut self, _: usize, _: usize, rng: &mut ChaCha8Rng) -> (usize, Vec<f32>) {
        self.fingerprint = None;
        let own = rng.random::<f64>() < self.cfg.policy_episodes;
        let n = if own {
            self.policies.len()
        } else {
            self.set.specs.len()
        };
        (rng.random_range(0..n), Vec::new())
    }
    fn greedy(
        &mut self,
        acting: Acting<'_, SfLearner>,
        states: &[f32],
        conds: &[&Condition],
        _: &Device,
    ) -> Vec<usize> {
        let sf = acting.learner().sf();
        let a = sf.n_actions();
        let spec = conds[0].spec;
        let fresh = match &self.fingerprint {
            Some((s, w)) => *s != spec || w.len() != sf.alphabet().len(),
            None => true,
        };
        if fresh {
            self.fingerprint = Some((spec, sf.fingerprint(&self.set.compiled[spec])));
        }
        let w = &self.fingerprint.as_ref().expect("set").1;
        let od = states.len() / conds.len().max(1);
        let mut q = vec![0f32; a];
        states
            .chunks_exact(od.max(1))
            .zip(conds)
            .map(|(obs, c)| match sf.row(obs) {
                Some(row) => {
                    sf.gpi_q(Some(row), w, &mut q, &mut self.scratch);
                    if self.cfg.try_untried {
                        // An action never taken here first, then a tie spread as at unmet
                        // observations: a greedy step never pushes against one wall for good.
                        let best = q.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                        let untried = |x: &usize| sf.seen(row, *x).1 == 0;
                        let greedy = |x: &usize| q[*x] == best;
                        let pick: &dyn Fn(&usize) -> bool = if (0..a).any(|x| untried(&x)) {
                            &untried
                        } else {
                            &greedy
                        };
                        let n = (0..a).filter(pick).count();
                        let i = unmet_action(obs, c.actions.len(), n);
                        (0..a).filter(pick).nth(i).expect("i < n")
                    } else {
                        crate::learn::successor::argmax(&q)
                    }
                }
                None => unmet_action(obs, c.actions.len(), a),
            })
            .collect()
    }
    fn relabel(&mut self, _: &[NStepBatch], _: usize, _: &mut ChaCha8Rng) -> (Vec<f32>, ()) {
        (Vec::new(), ())
    }
}

// ---------------------------------------------------------------------------------------------------
// The loop

/// One environment with its replay buffer and running episode.
struct Actor<E> {
    env: E,
    replay: Replay,
    /// The current observation (before the step) and the next one (written by the step).
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    reward: Vec<f32>,
    episode: Option<EpisodeState>,
    episodes: usize,
    last_score: Option<f64>,
}

impl<E: MoEnv> Actor<E> {
    /// Starts an episode under `cond`: the environment is reset with a seed from the stream.
    fn begin(&mut self, (spec, weights): (usize, Vec<f32>), rng: &mut ChaCha8Rng) {
        let seed = rng.random::<u64>();
        self.env.reset(Some(seed), &mut self.obs);
        self.episode = Some(EpisodeState {
            seed,
            actions: Vec::new(),
            spec,
            weights,
            score: 0.0,
        });
    }

    /// Restores a running episode by replaying its actions from its seed.
    fn restore(&mut self, ep: Option<EpisodeState>) {
        self.episode = None;
        if let Some(ep) = ep {
            self.env.reset(Some(ep.seed), &mut self.obs);
            for &a in &ep.actions {
                self.env.step(a, &mut self.reward, &mut self.obs);
            }
            self.episode = Some(ep);
        }
    }

    /// Steps the environment, stores the transition (and shows it to the learner), adds the
    /// step's score; returns whether the episode ended.
    fn act<L: Learn>(
        &mut self,
        action: usize,
        score: impl Fn(&EpisodeState, &[f32]) -> f32,
        learner: &mut L,
    ) -> Result<bool> {
        let (terminated, truncated) = self.env.step(action, &mut self.reward, &mut self.next_obs);
        if self.reward.iter().any(|r| !(0.0..=1.0).contains(r)) {
            // The name is built only for the error (this is the per-step hot path).
            morl_env::check_reward(&self.env.name(), &self.reward)?;
        }
        learner.observe(&self.obs, action, &self.reward, &self.next_obs, terminated)?;
        self.replay.push(
            &self.obs,
            action,
            &self.next_obs,
            &self.reward,
            terminated,
            truncated,
        );
        std::mem::swap(&mut self.obs, &mut self.next_obs);
        let ep = self.episode.as_mut().expect("an episode is running");
        ep.score += score(ep, &self.reward) as f64;
        ep.actions.push(action);
        if terminated || truncated {
            self.episodes += 1;
            self.last_score = Some(ep.score);
            self.episode = None;
        }
        Ok(terminated || truncated)
    }
}

/// One DQN training run of a conditioning `C` in copies of an environment `E`.
pub struct Trainer<E: MoEnv, C: Conditioning> {
    cfg: TrainConfig,
    device: Device,
    cond: C,
    actors: Vec<Actor<E>>,
    learner: C::Learner,
    rng: ChaCha8Rng,
    step: usize,
    updates: usize,
    last_loss: Option<f32>,
    /// Acting copy of the online model (refreshed lazily after updates).
    acting: Option<<C::Learner as Learn>::Model>,
}

/// The learner's current online model, for the acting pass of one step: a backend copy made
/// at most once between two updates ([`Acting::model`]), or the host values the optimiser
/// keeps ([`Acting::host`]), which cost no copy.
pub struct Acting<'a, L: Learn> {
    learner: &'a L,
    copy: &'a mut Option<L::Model>,
}

impl<L: Learn> Acting<'_, L> {
    /// The online model with its current values on the backend.
    pub fn model(&mut self) -> &L::Model {
        self.copy.get_or_insert_with(|| self.learner.model())
    }

    /// The learner itself (a learner that acts from its own state, with no copy).
    pub fn learner(&self) -> &L {
        self.learner
    }
}

impl<M: QModel> Acting<'_, Learner<M>> {
    /// The online model's structure and its current values on the host.
    pub fn host(&self) -> (&M, HostValues<'_>) {
        (self.learner.online_structure(), self.learner.host_values())
    }
}

/// The paper's agent: the logic-conditioned DQN.
pub type LogicTrainer<E> = Trainer<E, Logic>;
/// The linear Dirichlet-weights agent.
pub type LinearTrainer<E> = Trainer<E, Linear>;
/// One single-spec DQN baseline.
pub type DqnTrainer<E> = Trainer<E, SingleSpec>;
/// `N` single-spec baselines in one batched network.
pub type BaselineTrainer<E> = Trainer<E, Baselines>;
/// The successor-feature GPI agent.
pub type SfGpiTrainer<E> = Trainer<E, SfGpi>;

impl<E: MoEnv + Clone, C: Conditioning> Trainer<E, C> {
    /// A fresh run of `cond` in (copies of) `env`.
    pub fn new(env: &E, cond: C, cfg: &TrainConfig, device: &Device) -> Result<Self> {
        let seed = init_seed(cfg.seed);
        let (obs, actions) = (env.obs_dim(), env.n_actions());
        let learner = cond.init(cfg, obs, actions, device, seed);
        Self::with_learner(env, cond, cfg, device, learner)
    }

    /// A run of `cond` with this learner (a warm start's, from an existing model).
    pub fn with_learner(
        env: &E,
        mut cond: C,
        cfg: &TrainConfig,
        device: &Device,
        learner: C::Learner,
    ) -> Result<Self> {
        cfg.validate()?;
        cond.configure(cfg);
        let k = env.n_objectives();
        cond.scoring().check(k)?;
        if env.n_actions() == 0 || env.n_actions() > 256 || env.obs_dim() == 0 {
            return Err(Error::Input(format!(
                "environment `{}` has {} actions and observations of {} values (need 1..=256 actions and at least one value)",
                env.name(),
                env.n_actions(),
                env.obs_dim()
            )));
        }
        let actors = (0..cond.n_actors())
            .map(|_| Actor {
                env: env.clone(),
                replay: Replay::new(cfg.buffer_size, env.obs_dim(), k),
                obs: vec![0.0; env.obs_dim()],
                next_obs: vec![0.0; env.obs_dim()],
                reward: vec![0.0; k],
                episode: None,
                episodes: 0,
                last_score: None,
            })
            .collect();
        Ok(Self {
            cfg: cfg.clone(),
            device: device.clone(),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cond,
            actors,
            learner,
            step: 0,
            updates: 0,
            last_loss: None,
            acting: None,
        })
    }

    /// Trains for `steps` environment steps, calling `hook` after each.
    pub fn run(&mut self, steps: usize, hook: &mut dyn FnMut(&Progress)) -> Result<()> {
        let cfg = self.cfg.clone();
        let n = self.actors.len();
        for _ in 0..steps {
            let step = self.step;
            // 1. Every actor whose episode ended starts a new one under a fresh condition, then
            //    draws its ε-greedy uniform (and a random action when exploring).
            let eps = cfg.epsilon(step);
            let mut actions: Vec<Option<usize>> = Vec::with_capacity(n);
            for (i, a) in self.actors.iter_mut().enumerate() {
                if a.episode.is_none() {
                    let c = self.cond.episode(i, step, &mut self.rng);
                    a.begin(c, &mut self.rng);
                }
                let explore = self.rng.random::<f64>() < eps;
                actions.push(explore.then(|| self.rng.random_range(0..a.env.n_actions())));
            }

            // 2. The greedy actions: one forward pass for all actors under their conditions.
            if actions.iter().any(Option::is_none) {
                let acting = Acting {
                    learner: &self.learner,
                    copy: &mut self.acting,
                };
                let states = self
                    .actors
                    .iter()
                    .map(|a| &a.obs[..])
                    .collect::<Vec<_>>()
                    .concat();
                let conds: Vec<&Condition> = self
                    .actors
                    .iter()
                    .map(|a| a.episode.as_ref().expect("running"))
                    .collect();
                let greedy = self.cond.greedy(acting, &states, &conds, &self.device);
                for (a, g) in actions.iter_mut().zip(greedy) {
                    a.get_or_insert(g);
                }
            }

            // 3. Environment steps; every transition is stored with its reward vector.
            for (a, action) in self.actors.iter_mut().zip(actions) {
                let scoring = self.cond.scoring();
                a.act(
                    action.unwrap_or(0),
                    |ep, r| scoring.reward(ep, r),
                    &mut self.learner,
                )?;
            }
            self.step += 1;

            // 4. Learning: every `update_every` steps, `updates_per_round` DQN updates.
            if self.step >= cfg.learning_starts
                && self.step.is_multiple_of(cfg.update_every)
                && self.actors[0].replay.len() >= cfg.batch_size
            {
                for _ in 0..cfg.updates_per_round {
                    self.update()?;
                }
            }
            hook(&self.progress());
        }
        Ok(())
    }

    /// One DQN update: a batch from every actor's buffer, relabelled with fresh conditions.
    fn update(&mut self) -> Result<()> {
        let cfg = &self.cfg;
        let batches: Vec<NStepBatch> = self
            .actors
            .iter()
            .map(|a| {
                let positions = a.replay.sample(cfg.batch_size, &mut self.rng);
                a.replay.nstep(&positions, cfg.n_step, cfg.gamma)
            })
            .collect();
        let (rewards, conds) = self.cond.relabel(&batches, self.step, &mut self.rng);
        // One actor's batch moves as it is; `N` actors' are concatenated, actor-major.
        fn joined<T: Clone>(batches: &[NStepBatch], part: impl Fn(&NStepBatch) -> &[T]) -> Vec<T> {
            batches.iter().map(part).collect::<Vec<_>>().concat()
        }
        let pairs = match <[NStepBatch; 1]>::try_from(batches) {
            Ok([b]) => PairBatch {
                states: b.states,
                next_states: b.next_states,
                actions: b.actions,
                bootstrap: b.bootstrap,
                rewards,
            },
            Err(batches) => PairBatch {
                states: joined(&batches, |b| &b.states),
                next_states: joined(&batches, |b| &b.next_states),
                actions: joined(&batches, |b| &b.actions),
                bootstrap: joined(&batches, |b| &b.bootstrap),
                rewards,
            },
        };
        self.learner.set_lr(cfg.learning_rate(self.step));
        self.last_loss = Some(self.learner.learn(&pairs, &conds)?);
        self.cond.observe_td(self.learner.last_condition_td());
        self.updates += 1;
        if self.updates.is_multiple_of(cfg.target_sync) {
            self.learner.sync_target();
        }
        self.acting = None;
        Ok(())
    }

    /// Trains up to `total` environment steps with the evaluation schedule: `at_stop` is called
    /// at the start, at every multiple of `eval_every`, at `total` (all with `evaluate`), and at
    /// each of `extra_stops` (a checkpoint, say); `on_step` after every step.
    pub fn run_schedule<X: From<Error>>(
        &mut self,
        total: usize,
        extra_stops: &[usize],
        on_step: &mut dyn FnMut(&Progress),
        at_stop: &mut dyn FnMut(&Self, Stop) -> std::result::Result<(), X>,
    ) -> std::result::Result<(), X> {
        let every = if self.cfg.eval_every == 0 {
            total.max(1)
        } else {
            self.cfg.eval_every
        };
        at_stop(
            self,
            Stop {
                step: self.step,
                evaluate: true,
            },
        )?;
        while self.step < total {
            let next_eval = ((self.step / every + 1) * every).min(total);
            let next = extra_stops
                .iter()
                .copied()
                .filter(|&s| s > self.step)
                .fold(next_eval, usize::min);
            self.run(next - self.step, on_step)?;
            let step = self.step;
            at_stop(
                self,
                Stop {
                    step,
                    evaluate: step == next_eval,
                },
            )?;
        }
        Ok(())
    }

    /// Environment steps done (per actor).
    pub fn step(&self) -> usize {
        self.step
    }

    /// Gradient updates done.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// Lets the learning step use a second thread (see [`Learner::set_parallel`]); results are
    /// the same either way.
    pub fn set_parallel(&mut self, parallel: bool) {
        self.learner.set_parallel(parallel);
    }

    /// The configuration.
    pub fn config(&self) -> &TrainConfig {
        &self.cfg
    }

    /// The device the models live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The conditioning.
    pub fn conditioning(&self) -> &C {
        &self.cond
    }

    /// The environment (of the first actor).
    pub fn env(&self) -> &E {
        &self.actors[0].env
    }

    /// The current online model.
    pub fn model(&self) -> <C::Learner as Learn>::Model {
        self.learner.model()
    }

    /// The learner.
    pub fn learner(&self) -> &C::Learner {
        &self.learner
    }

    /// Progress at this point.
    pub fn progress(&self) -> Progress {
        Progress {
            step: self.step,
            episodes: self.actors[0].episodes,
            epsilon: self.cfg.epsilon(self.step),
            loss: self.last_loss,
            curriculum_len: self.cond.curriculum_len(self.step),
            updates: self.updates,
            episode_score: self.actors[0].last_score,
            learning_rate: self.learner.lr(),
            q_values: self.learner.last_q(),
        }
    }

    /// A checkpoint of everything needed to continue this run identically (`with_replay = false`
    /// leaves out the replay buffers: smaller, but a resumed run then refills them).
    pub fn checkpoint(&self, with_replay: bool) -> Result<Checkpoint> {
        let [model, target, optimizer] = self.learner.save()?;
        Ok(Checkpoint {
            header: CheckpointHeader {
                kind: C::KIND.into(),
                config_json: self.cfg.to_json(),
                step: self.step,
                updates: self.updates,
                rng: RngState::capture(&self.rng),
                actors: self
                    .actors
                    .iter()
                    .map(|a| ActorState {
                        episodes: a.episodes,
                        last_score: a.last_score,
                        episode: a.episode.clone(),
                    })
                    .collect(),
                last_loss: self.last_loss,
                spec_weights: self.cond.spec_weights(),
            },
            model,
            target,
            optimizer,
            replays: with_replay.then(|| self.actors.iter().map(|a| a.replay.clone()).collect()),
            encodings: self.cond.save_caches(&self.learner),
        })
    }

    /// Resumes a run of `cond` in `env` from a checkpoint written by [`Trainer::checkpoint`] (the
    /// same environment and conditioning as the original run).
    pub fn resume(env: &E, cond: C, ck: &Checkpoint, device: &Device) -> Result<Self> {
        let cfg = ck.config()?;
        let mut t = Self::new(env, cond, &cfg, device)?;
        t.restore(ck)?;
        Ok(t)
    }

    /// Puts this run in the state of a checkpoint written by [`Trainer::checkpoint`] of a run of
    /// the same environment, conditioning and configuration (so the run continues as the
    /// checkpointed one did): the in-place form of [`Trainer::resume`], for runs built in ways
    /// `resume` cannot rebuild (a warm start).
    ///
    /// # Errors
    /// [`Error::Checkpoint`] if the checkpoint is of another kind or configuration, or does not
    /// fit this run's actors, environment or conditioning.
    pub fn restore(&mut self, ck: &Checkpoint) -> Result<()> {
        if ck.header.kind != C::KIND {
            return Err(Error::Checkpoint(format!(
                "a `{}` checkpoint, not a {} one",
                ck.header.kind,
                C::KIND
            )));
        }
        let cfg = ck.config()?;
        if cfg.to_json() != self.cfg.to_json() {
            return Err(Error::Checkpoint(
                "the checkpoint was written by a run of another configuration".into(),
            ));
        }
        let device = &self.device.clone();
        let t = self;
        let h = &ck.header;
        if h.actors.len() != t.actors.len() {
            return Err(Error::Checkpoint(format!(
                "{} actors saved, this run has {}",
                h.actors.len(),
                t.actors.len()
            )));
        }
        // The learner: online and target models, optimiser state.
        t.learner
            .restore(&ck.model, &ck.target, &ck.optimizer, device)?;
        // The acting side: stream, counters, replay buffers, running episodes.
        t.rng = h.rng.restore()?;
        t.step = h.step;
        t.updates = h.updates;
        t.last_loss = h.last_loss;
        t.cond.restore_spec_weights(&h.spec_weights)?;
        if let Some(replays) = &ck.replays {
            if replays.len() != t.actors.len() {
                return Err(Error::Checkpoint(
                    "one replay buffer per actor expected".into(),
                ));
            }
            for (a, r) in t.actors.iter_mut().zip(replays) {
                if r.obs_dim() != a.env.obs_dim() || r.n_objectives() != a.env.n_objectives() {
                    return Err(Error::Checkpoint(
                        "the saved replay buffer does not fit the environment".into(),
                    ));
                }
                a.replay = r.clone();
            }
        }
        for (a, s) in t.actors.iter_mut().zip(&h.actors) {
            if let Some(ep) = &s.episode
                && !t.cond.scoring().valid(ep)
            {
                return Err(Error::Checkpoint(
                    "the running episode's condition does not fit this run".into(),
                ));
            }
            a.episodes = s.episodes;
            a.last_score = s.last_score;
            a.restore(s.episode.clone());
        }
        t.cond
            .restore_caches(&ck.encodings, &mut t.learner, device)?;
        t.acting = None;
        Ok(())
    }
}

impl<E: MoEnv + Clone> Trainer<E, SfGpi> {
    /// Warm start of a successor-feature agent on `spec`: the model gains `spec` as one more
    /// policy (`SfModel::with_policy`), and every episode runs under `spec`, acting by GPI over
    /// all the policies, while every policy's features keep learning from the counts (the
    /// model's and the new experience). `cfg` is the loop's (its `gamma` the features' discount,
    /// as `SfGpiConfig::train_config` makes it), `sf` the agent's other settings.
    ///
    /// # Errors
    /// As [`Trainer::with_learner`]; [`Error::Input`] if `spec` reads an objective the world
    /// lacks or the model was learned in another world.
    pub fn warm_start_sf(
        model: &SfModel,
        env: &E,
        spec: &Spec,
        cfg: &TrainConfig,
        sf: &SfGpiConfig,
        device: &Device,
    ) -> Result<Self> {
        model
            .check_fits(
                &format!("`{}`", env.name()),
                (env.n_objectives(), env.n_actions(), env.obs_dim()),
            )
            .map_err(Error::Input)?;
        let model = model.with_policy(spec)?;
        let sf = SfGpiConfig {
            gamma: cfg.gamma,
            ..sf.clone()
        };
        let cond = SfGpi::warm(spec, model.policy_specs(), env.n_objectives(), &sf)?;
        // The settings as the warm start acts on them (all policies, every episode the spec's).
        let learner = SfLearner::from_model(model, &cond.cfg)?;
        Self::with_learner(env, cond, cfg, device, learner)
    }
}

impl<E: MoEnv + Clone> Trainer<E, Logic> {
    /// Warm start: fine-tunes `model` (e.g. from a logic-agent checkpoint) on one fixed
    /// specification (curriculum off; every episode and every relabelling uses `spec`).
    pub fn warm_start(
        model: LogicQ,
        env: &E,
        spec: &Spec,
        vocab: &Vocab,
        cfg: &TrainConfig,
        device: &Device,
    ) -> Result<Self> {
        let mut cfg = cfg.clone();
        cfg.curriculum.enabled = false;
        cfg.specs_per_batch = 1;
        let cond = Logic::new(std::slice::from_ref(spec), vocab)?;
        let learner = Learner::from_model(model, &update_config(&cfg), device);
        Self::with_learner(env, cond, &cfg, device, learner)
    }
}
