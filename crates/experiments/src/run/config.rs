//! The run configuration that `zero-shot`, every panel of `grid` and the pretraining of
//! `warm-start`, `policies` and `encodings` share: [`ZeroShotConfig`] (one world, its spec
//! splits, the agents and baselines to train and how they are evaluated), its `--quick` form
//! and checks, and [`GridConfig`] (one configuration applied to every panel, with the logic
//! agents' settings by world size).

use std::path::PathBuf;

use agent::learn::config::TrainConfig;
use agent::learn::successor::SfGpiConfig;
use serde::{Deserialize, Serialize};

use crate::Failure;
use crate::inputs::specs;
use crate::run::experiment::flag;
use crate::run::settings::{self, ExperimentConfig};

/// Configuration of one zero-shot run (also one panel of `grid`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZeroShotConfig {
    /// Seed of the first run.
    pub seed: u64,
    /// Number of seeds (runs `seed`, `seed + 1`, …); figures band over specs × seeds.
    pub seeds: usize,
    /// Side of the built-in grid.
    pub size: usize,
    /// Number of objectives (a shipped spec set must exist: 2, 3, 4 or 6).
    pub objectives: usize,
    /// A map file instead of the built-in map.
    pub map: Option<PathBuf>,
    /// A built-in world by name instead (`four-room`, `resource-gathering`, `nav-12x12`, …);
    /// `size` and `map` then do not apply, and `objectives` must be the world's.
    pub env: Option<String>,
    /// Environment steps per agent.
    pub steps: usize,
    /// Evaluate every this many steps.
    pub eval_every: usize,
    /// Held-out test specs evaluated (the first of the shipped test split).
    pub test_specs: usize,
    /// Use only the first this many training specs (0 = all).
    pub train_specs: usize,
    /// The spec set's constants are `k / constant_steps`: 10 (tenths, the paper's) or 100
    /// (hundredths; a shipped set over 3 objectives), for training and test specs alike. Left
    /// out of `config.json` at 10, so that runs from before the field resume and merge.
    #[serde(skip_serializing_if = "specs::is_tenths")]
    pub constant_steps: u32,
    /// Single-spec DQN baselines, trained on the first this many test specs (0 = none).
    pub baselines: usize,
    /// Baselines per batched network (fixes the random streams; each chunk is one job).
    pub baseline_chunk: usize,
    /// Batch size of the single-spec baselines (the paper's vanilla DQN: 32).
    pub baseline_batch_size: usize,
    /// Gradient updates per round of the single-spec baselines (the paper's vanilla DQN: 1, one
    /// update every `train.update_every` steps), whatever `train.updates_per_round` gives the
    /// logic agents. Left out of `config.json` at 1, so that runs from before the field resume
    /// and merge.
    #[serde(skip_serializing_if = "is_one")]
    pub baseline_updates_per_round: usize,
    /// The training settings the single-spec baselines start from (before their batch size and
    /// updates per round), when they differ from `train`: `grid` sets it on the panels whose
    /// logic agents train with settings of their world size (`GridConfig::by_size`). `None` (the
    /// default, left out of `config.json`) is `train`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline_train: Option<TrainConfig>,
    /// Sampled episodes per spec per evaluation (the paper's sampled score).
    pub episodes: usize,
    /// Train the curriculum agent.
    pub curriculum: bool,
    /// Train the agent without curriculum.
    pub no_curriculum: bool,
    /// Extra steps at which the curriculum agent is saved (`curriculum-<step>.ckpt`, for warm-start).
    pub save_at: Vec<usize>,
    /// The agents' training settings (`total_steps`, `seed` and `curriculum.enabled` are set per agent).
    pub train: TrainConfig,
    /// Train the successor-feature GPI agent (`sf-gpi` rows; its loop settings are `train`'s,
    /// with `sf`'s discount, batch size, update period and TD window). Missing from a `config.json` (a run from before
    /// it) reads as `false`, so that those runs resume and merge as they were.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub sf_gpi: bool,
    /// The successor-feature agent's own settings (left out of `config.json` at the defaults).
    #[serde(default, skip_serializing_if = "is_default_sf")]
    pub sf: SfGpiConfig,
}

/// Whether the successor-feature settings are the defaults (serde's `skip_serializing_if`).
fn is_default_sf(c: &SfGpiConfig) -> bool {
    *c == SfGpiConfig::default()
}

impl Default for ZeroShotConfig {
    fn default() -> Self {
        ZeroShotConfig {
            seed: 0,
            seeds: 1,
            size: 12,
            objectives: 3,
            map: None,
            env: None,
            steps: 100_000,
            eval_every: 5_000,
            test_specs: 100,
            train_specs: 0,
            constant_steps: specs::TENTHS,
            baselines: 100,
            baseline_chunk: 25,
            baseline_batch_size: 32,
            baseline_updates_per_round: 1,
            baseline_train: None,
            episodes: 10,
            curriculum: true,
            no_curriculum: true,
            save_at: vec![],
            train: TrainConfig::default(),
            sf_gpi: true,
            sf: SfGpiConfig::default(),
        }
    }
}

impl ZeroShotConfig {
    /// `--quick` settings that train one curriculum agent (no baselines) on a `size` grid: the
    /// pretraining step of `policies`, `encodings` and `warm-start`.
    pub fn quick_pretrain(size: usize) -> Self {
        ZeroShotConfig {
            steps: 300,
            eval_every: 300,
            test_specs: 2,
            train_specs: 200,
            baselines: 0,
            no_curriculum: false,
            sf_gpi: false,
            size,
            train: quick_train(),
            ..ZeroShotConfig::default()
        }
    }
}

/// Whether a count is 1 (serde's `skip_serializing_if`).
fn is_one(n: &usize) -> bool {
    *n == 1
}

/// Training settings shrunk for `--quick`.
pub fn quick_train() -> TrainConfig {
    let mut t = TrainConfig {
        buffer_size: 2_000,
        learning_starts: 100,
        eps_decay_steps: 300,
        target_sync: 20,
        eval_every: 200,
        batch_size: 32,
        specs_per_batch: 4,
        ..TrainConfig::default()
    };
    t.curriculum.period = 40;
    t
}

impl ExperimentConfig for ZeroShotConfig {
    const NAME: &'static str = "zero-shot";

    fn quick() -> Self {
        ZeroShotConfig {
            size: 5,
            objectives: 3,
            steps: 400,
            eval_every: 200,
            test_specs: 3,
            train_specs: 300,
            baselines: 2,
            baseline_chunk: 1,
            episodes: 2,
            train: quick_train(),
            ..Default::default()
        }
    }

    fn apply(&mut self, seed: Option<u64>, steps: Option<usize>) {
        flag(&mut self.seed, &seed);
        flag(&mut self.steps, &steps);
    }

    fn validate(&self) -> Result<(), String> {
        check_common(self)
    }
}

pub(crate) fn check_common(c: &ZeroShotConfig) -> Result<(), String> {
    if c.seeds == 0 {
        return Err("seeds must be >= 1".into());
    }
    if c.seeds > settings::MAX_SEEDS {
        return Err(format!(
            "seeds = {} is more than the {} allowed",
            c.seeds,
            settings::MAX_SEEDS
        ));
    }
    settings::check_episodes("episodes", c.episodes)?;
    if c.steps == 0 || c.eval_every == 0 {
        return Err("steps and eval_every must be >= 1".into());
    }
    if c.baseline_batch_size == 0 || c.baseline_updates_per_round == 0 {
        return Err("baseline_batch_size and baseline_updates_per_round must be >= 1".into());
    }
    if c.test_specs == 0 {
        return Err("test_specs must be >= 1".into());
    }
    if c.baselines > c.test_specs {
        return Err(format!(
            "baselines ({}) cannot exceed test_specs ({}): baselines train on the test specs",
            c.baselines, c.test_specs
        ));
    }
    if let Some(name) = &c.env {
        if c.map.is_some() {
            return Err("give either env or map, not both".into());
        }
        morl_env::World::by_name(name, Some(c.objectives), c.train.obs)
            .map_err(|e| format!("env: {e}"))?;
    }
    if !c.curriculum && !c.no_curriculum && c.baselines == 0 && !c.sf_gpi {
        return Err(
            "nothing to train: enable curriculum, no_curriculum, baselines or sf_gpi".into(),
        );
    }
    c.sf.validate().map_err(|e| format!("sf: {e}"))?;
    c.train.validate().map_err(|e| format!("train: {e}"))
}

/// Configuration of `grid`: one zero-shot configuration applied to every panel, and the logic
/// agents' settings by world size.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridConfig {
    /// Environment sizes.
    pub sizes: Vec<usize>,
    /// Objective counts.
    pub objectives: Vec<usize>,
    /// Settings of each panel (`size` and `objectives` are set per panel).
    pub panel: ZeroShotConfig,
    /// Training settings of the logic agents by world size, over `panel.train` (entries in
    /// order, a later one winning); the baselines keep `panel.train`'s. The default trains the
    /// 20x20 panels' logic agents at twice the learning rate, which gains there at no cost
    /// (the agent crate's tuning table); `by_size = []` trains every panel alike. Left out of
    /// `config.json` when empty, and read as empty when absent there, so that the records of
    /// runs from before the field read as what those runs did.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub by_size: Vec<SizeSettings>,
}

/// Training settings of the logic agents of the panels of some world sizes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SizeSettings {
    /// The world sizes these settings apply to.
    pub sizes: Vec<usize>,
    /// Fields of `panel.train` replaced for those panels' logic agents (a partial training
    /// configuration, e.g. `{ lr = 0.004, lr_end = 0.0004 }`).
    pub train: serde_json::Map<String, serde_json::Value>,
}

impl Default for GridConfig {
    fn default() -> Self {
        GridConfig {
            sizes: vec![5, 12, 20],
            objectives: vec![2, 4, 6],
            panel: ZeroShotConfig {
                steps: 50_000,
                test_specs: 50,
                baselines: 20,
                baseline_chunk: 20,
                ..ZeroShotConfig::default()
            },
            by_size: vec![SizeSettings {
                sizes: vec![20],
                train: serde_json::Map::from_iter([
                    ("lr".to_string(), serde_json::json!(4e-3)),
                    ("lr_end".to_string(), serde_json::json!(4e-4)),
                ]),
            }],
        }
    }
}

impl GridConfig {
    /// The training settings of the logic agents of a `size` panel: `panel.train` with every
    /// matching [`SizeSettings`] applied in order.
    ///
    /// # Errors
    /// A message naming the entry and the field when a setting is not a training setting or
    /// does not fit one, or the result does not validate.
    pub fn logic_train(&self, size: usize) -> Result<TrainConfig, String> {
        let mut train = self.panel.train.clone();
        for (i, e) in self.by_size.iter().enumerate() {
            if !e.sizes.contains(&size) {
                continue;
            }
            let overlay = serde_json::Value::Object(e.train.clone());
            train = settings::overlaid(&train, &overlay)
                .map_err(|why| format!("by_size[{i}].train: {why}"))?;
        }
        train
            .validate()
            .map_err(|why| format!("the {size}x{size} panels' training settings: {why}"))?;
        Ok(train)
    }
}

impl ExperimentConfig for GridConfig {
    const NAME: &'static str = "grid";

    fn quick() -> Self {
        GridConfig {
            sizes: vec![5, 12],
            objectives: vec![2, 4],
            panel: ZeroShotConfig {
                steps: 200,
                eval_every: 100,
                test_specs: 2,
                baselines: 1,
                ..ZeroShotConfig::quick()
            },
            ..GridConfig::default()
        }
    }

    fn apply(&mut self, seed: Option<u64>, steps: Option<usize>) {
        self.panel.apply(seed, steps);
    }

    fn validate(&self) -> Result<(), String> {
        if self.sizes.is_empty() || self.objectives.is_empty() {
            return Err("sizes and objectives must not be empty".into());
        }
        if let Some(i) = self.by_size.iter().position(|e| e.sizes.is_empty()) {
            return Err(format!("by_size[{i}].sizes must not be empty"));
        }
        for &n in &self.sizes {
            self.logic_train(n)?;
        }
        if let Some(k) = self
            .objectives
            .iter()
            .find(|k| specs::SpecSetDef::find(**k, self.panel.constant_steps).is_none())
        {
            return Err(specs::SpecSetDef::missing(*k, self.panel.constant_steps));
        }
        check_common(&self.panel)
    }
}

impl ZeroShotConfig {
    /// Checks a zero-shot configuration's inputs that its `validate` does not read, so that they fail
    /// before a run folder is written: the navigation world builds (map file, size), the shipped spec
    /// set over its objectives exists and holds as many train and test specs as asked for.
    pub fn check_inputs(&self) -> Result<(), Failure> {
        let c = self;
        let k = match &c.env {
            Some(name) => morl_env::MoEnv::n_objectives(
                &morl_env::World::by_name(name, Some(c.objectives), c.train.obs)
                    .map_err(|e| Failure::input(format!("error: --env: {e}")))?,
            ),
            None => {
                crate::inputs::envs::check_nav(c.size, c.objectives, &c.map, c.train.obs)?;
                c.objectives
            }
        };
        let def = crate::inputs::specs::SpecSetDef::find(k, c.constant_steps).ok_or_else(|| {
            Failure::input(format!(
                "error: {}",
                crate::inputs::specs::SpecSetDef::missing(k, c.constant_steps)
            ))
        })?;
        let (train, test) = (def.train_count(), def.test_count());
        if c.test_specs > test {
            return Err(Failure::input(format!(
                "error: test_specs = {}: the spec set over {k} objectives has {test} test specs",
                c.test_specs
            )));
        }
        if c.train_specs > train {
            return Err(Failure::input(format!(
                "error: train_specs = {}: the spec set over {k} objectives has {train} training specs",
                c.train_specs
            )));
        }
        Ok(())
    }
}
