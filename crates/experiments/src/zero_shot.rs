//! The zero-shot run that `zero-shot`, every panel of `grid` and the pretraining of `warm-start`,
//! `policies` and `encodings` train: its configuration ([`ZeroShotConfig`], [`GridConfig`] for
//! the nine panels) and [`run_config`], which trains logic agents with and without the length
//! curriculum on the training split and single-spec baselines on the test specs, evaluating all
//! of them every few thousand steps on the held-out test specs.

use std::path::{Path, PathBuf};

use agent::config::TrainConfig;
use agent::train::{Logic, Trainer};
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::agentfile::AgentMeta;
use crate::metrics::{self, Row};
use crate::pool::{self, Job};
use crate::progress::Bars;
use crate::settings::{self, ExperimentConfig};
use crate::specs;
use crate::stats::{self, AgentSummary};
use crate::training::{self, EvalPlan};
use crate::world::World;
use crate::{Failure, seeds};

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
        if let Some(s) = seed {
            self.seed = s;
        }
        if let Some(s) = steps {
            self.steps = s;
        }
    }

    fn validate(&self) -> Result<(), String> {
        check_common(self)
    }
}

fn check_common(c: &ZeroShotConfig) -> Result<(), String> {
    if c.seeds == 0 {
        return Err("seeds must be >= 1".into());
    }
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
    if !c.curriculum && !c.no_curriculum && c.baselines == 0 {
        return Err("nothing to train: enable curriculum, no_curriculum or baselines".into());
    }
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

/// What one zero-shot run produced.
pub struct ZeroShotResult {
    /// Every evaluation.
    pub rows: Vec<Row>,
    /// The final-step summary per agent.
    pub summary: Vec<AgentSummary>,
}

/// The logic agents of a configuration in job order: `(label, seed, curriculum on)`.
fn agent_labels(c: &ZeroShotConfig) -> Vec<(&'static str, u64, bool)> {
    let mut out = Vec::new();
    for s in 0..c.seeds {
        let seed = c.seed + s as u64;
        for (label, on, enabled) in [
            ("curriculum", c.curriculum, true),
            ("no-curriculum", c.no_curriculum, false),
        ] {
            if on {
                out.push((label, seed, enabled));
            }
        }
    }
    out
}

/// The names of the independent jobs of [`run_config`] in its job order (each logic agent of
/// each seed, then each baseline chunk of each seed): where each keeps its state under
/// `dir/jobs/`, and what `plan` lists.
pub fn job_labels(c: &ZeroShotConfig, label_prefix: &str) -> Vec<String> {
    let mut out: Vec<String> = agent_labels(c)
        .into_iter()
        .map(|(label, seed, _)| format!("{label_prefix}{label} s{seed}"))
        .collect();
    let baselines = c.baselines.min(c.test_specs);
    if baselines > 0 {
        for s in 0..c.seeds {
            let seed = c.seed + s as u64;
            out.extend(training::baseline_labels(baselines, c.baseline_chunk, seed));
        }
    }
    out
}

/// Runs a zero-shot configuration into `dir` (checkpoints under `dir/checkpoints`).
pub fn run_config(
    c: &ZeroShotConfig,
    dir: &Path,
    device: &Device,
    threads: usize,
    bars: &Bars,
    label_prefix: &str,
) -> Result<ZeroShotResult, Failure> {
    run_config_only(c, dir, device, threads, bars, label_prefix, None)?
        .ok_or_else(|| Failure::other("a whole zero-shot run gave no result"))
}

/// [`run_config`], or with `only = Some(i)` just its job `i` (of [`job_labels`]): that job's
/// state, event file and agent file are written and nothing else (`None` is returned).
pub fn run_config_only(
    c: &ZeroShotConfig,
    dir: &Path,
    device: &Device,
    threads: usize,
    bars: &Bars,
    label_prefix: &str,
    only: Option<usize>,
) -> Result<Option<ZeroShotResult>, Failure> {
    let world = World::load(c)?;
    let plan = eval_plan(c, &world);
    let setup = Setup::new(c, dir, bars, label_prefix);
    let jobs = setup.jobs(&world, &plan, device);
    let labels = job_labels(c, label_prefix);
    let Some(done) = pool::run_named(threads, jobs, &labels, only, "the zero-shot run")? else {
        return Ok(None);
    };
    Ok(Some(result(done)))
}

/// How a configuration's runs are evaluated in `world` (loaded from it).
pub fn eval_plan<'a>(c: &ZeroShotConfig, world: &'a World) -> EvalPlan<'a> {
    EvalPlan {
        scorer: &world.scorer,
        test: &world.test,
        every: c.eval_every,
        episodes: c.episodes,
        seed: seeds::EVAL_EPISODES.seed(c.seed, 0),
    }
}

/// The result of a configuration's jobs, given their outputs in job order.
pub fn result(done: Vec<Vec<Row>>) -> ZeroShotResult {
    let rows: Vec<Row> = done.into_iter().flatten().collect();
    let summary = stats::summarise(&rows);
    ZeroShotResult { rows, summary }
}

/// What a configuration's jobs share besides its world: their training settings, progress bars
/// and output folders. [`Setup::jobs`] borrows it, so that several configurations' jobs (the
/// panels of `grid`) can run in one pool.
pub struct Setup<'c> {
    c: &'c ZeroShotConfig,
    bars: Bars,
    label_prefix: String,
    ck_dir: PathBuf,
    /// Each logic agent: label, seed, training settings.
    agents: Vec<(String, u64, TrainConfig)>,
    /// Each seed's baseline settings.
    baselines: Vec<(u64, TrainConfig)>,
}

impl<'c> Setup<'c> {
    /// The setup of `c`'s run into `dir`; its jobs are named `label_prefix` + [`job_labels`].
    pub fn new(c: &'c ZeroShotConfig, dir: &Path, bars: &Bars, label_prefix: &str) -> Self {
        let mut agents = Vec::new();
        for (label, seed, enabled) in agent_labels(c) {
            let mut t = c.train.clone();
            t.seed = seed;
            t.total_steps = c.steps;
            t.curriculum.enabled = enabled;
            agents.push((label.to_string(), seed, t));
        }
        let mut baselines = Vec::new();
        if c.baselines.min(c.test_specs) > 0 {
            for s in 0..c.seeds {
                let seed = c.seed + s as u64;
                let mut t = c.baseline_train.clone().unwrap_or_else(|| c.train.clone());
                t.seed = seed;
                t.total_steps = c.steps;
                t.batch_size = c.baseline_batch_size;
                t.updates_per_round = c.baseline_updates_per_round;
                baselines.push((seed, t));
            }
        }
        Setup {
            c,
            bars: bars.in_folder(dir),
            label_prefix: label_prefix.to_string(),
            ck_dir: dir.join("checkpoints"),
            agents,
            baselines,
        }
    }

    /// The jobs of the run in [`job_labels`] order, in `world` (loaded from the configuration)
    /// evaluated by `plan` ([`eval_plan`]).
    pub fn jobs<'a>(
        &'a self,
        world: &'a World,
        plan: &'a EvalPlan<'a>,
        device: &'a Device,
    ) -> Vec<Job<'a, Vec<Row>>> {
        let c = self.c;
        let bars = &self.bars;
        let label_prefix = self.label_prefix.as_str();
        let baseline_specs = &world.test[..c.baselines.min(world.test.len())];
        let meta = |label: &str| AgentMeta::logic(label, &world.env, &world.vocab);
        let mut jobs: Vec<Job<'a, Vec<Row>>> = Vec::new();
        for (label, seed, t) in &self.agents {
            let file = if *seed == c.seed {
                self.ck_dir.join(format!("{label}.ckpt"))
            } else {
                self.ck_dir.join(format!("{label}-seed{seed}.ckpt"))
            };
            let m = meta(label);
            let save_at: Vec<usize> = if label == "curriculum" {
                c.save_at.clone()
            } else {
                vec![]
            };
            jobs.push(Box::new(move || {
                let name = format!("{label_prefix}{label} s{seed}");
                let pb = bars.bar(c.steps as u64, &name);
                let out = bars.outputs(&name, t.checkpoint_every);
                let logic = Logic::new(&world.train, &world.vocab)?;
                let t = training::evaluated(t, c.eval_every);
                let mut trainer = Trainer::new(&world.env, logic, &t, device)?;
                let recs = training::logic_run(
                    &mut trainer,
                    plan,
                    &world.vocab,
                    device,
                    c.steps,
                    &pb,
                    out,
                    Some((&file, m)),
                    &save_at,
                )?;
                Ok(metrics::rows_of(label, *seed, recs))
            }));
        }
        if baseline_specs.is_empty() {
            return jobs;
        }
        for (seed, t) in &self.baselines {
            for job in training::baseline_jobs(
                &world.env,
                plan,
                baseline_specs,
                t,
                c.baseline_chunk,
                c.steps,
                device,
                bars,
            ) {
                let seed = *seed;
                jobs.push(Box::new(move || {
                    Ok(metrics::rows_of("baseline", seed, job()?))
                }));
            }
        }
        jobs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baselines_keep_their_own_batch_and_updates_per_round() {
        let mut c = ZeroShotConfig {
            seeds: 2,
            ..ZeroShotConfig::default()
        };
        c.train.updates_per_round = 2;
        c.train.batch_size = 64;
        let dir = Path::new("unused");
        let s = Setup::new(&c, dir, &Bars::new(), "");
        assert!(!s.agents.is_empty());
        assert!(
            s.agents
                .iter()
                .all(|(_, _, t)| t.updates_per_round == 2 && t.batch_size == 64)
        );
        assert_eq!(s.baselines.len(), 2);
        for (seed, t) in &s.baselines {
            assert_eq!((t.updates_per_round, t.batch_size), (1, 32));
            assert_eq!(t.seed, *seed);
        }
        // The field stays out of config.json at its default (older run folders resume), and a
        // file that sets it reads back.
        let json = serde_json::to_value(&c).unwrap();
        assert!(json.get("baseline_updates_per_round").is_none());
        c.baseline_updates_per_round = 3;
        let back: ZeroShotConfig =
            serde_json::from_value(serde_json::to_value(&c).unwrap()).unwrap();
        assert_eq!(back.baseline_updates_per_round, 3);
        c.baseline_updates_per_round = 0;
        assert!(
            check_common(&c)
                .unwrap_err()
                .contains("baseline_updates_per_round")
        );
    }

    #[test]
    fn grid_settings_by_size_reach_the_logic_agents_only() {
        let g = GridConfig::default();
        let large = g.logic_train(20).unwrap();
        assert_eq!((large.lr, large.lr_end), (4e-3, Some(4e-4)));
        assert_eq!(g.logic_train(12).unwrap(), g.panel.train);
        assert_eq!(g.logic_train(5).unwrap(), g.panel.train);
        // A panel's baselines start from `baseline_train` when it is set.
        let c = ZeroShotConfig {
            train: large.clone(),
            baseline_train: Some(g.panel.train.clone()),
            ..g.panel.clone()
        };
        let s = Setup::new(&c, Path::new("unused"), &Bars::new(), "");
        assert!(s.agents.iter().all(|(_, _, t)| t.lr == 4e-3));
        assert!(!s.baselines.is_empty());
        assert!(s.baselines.iter().all(|(_, t)| t.lr == g.panel.train.lr));
        // A later entry wins; nested fields reach their section; errors name the entry and field.
        let toml = r#"
            [[by_size]]
            sizes = [12, 20]
            train = { lr = 0.001, curriculum = { period = 7000 } }
            [[by_size]]
            sizes = [20]
            train = { lr = 0.003 }
        "#;
        let g: GridConfig = toml::from_str(toml).unwrap();
        assert_eq!(g.logic_train(20).unwrap().lr, 3e-3);
        assert_eq!(g.logic_train(12).unwrap().lr, 1e-3);
        assert_eq!(g.logic_train(12).unwrap().curriculum.period, 7000);
        assert_eq!(g.logic_train(5).unwrap(), g.panel.train);
        assert!(g.validate().is_ok());
        let bad: GridConfig =
            toml::from_str("[[by_size]]\nsizes = [5]\ntrain = { lrr = 0.1 }\n").unwrap();
        let e = bad.validate().unwrap_err();
        assert!(e.contains("by_size[0].train") && e.contains("`lrr`"), "{e}");
        let bad: GridConfig =
            toml::from_str("[[by_size]]\nsizes = [5]\ntrain = { lr = 2.0 }\n").unwrap();
        assert!(bad.validate().unwrap_err().contains("lr must be"));
        let bad: GridConfig =
            toml::from_str("[[by_size]]\nsizes = []\ntrain = { lr = 0.1 }\n").unwrap();
        assert!(bad.validate().unwrap_err().contains("by_size[0].sizes"));
        // A record without the field (a run from before it) reads as no settings by size, and
        // no settings stay out of the record.
        let mut record = serde_json::to_value(GridConfig::default()).unwrap();
        record.as_object_mut().unwrap().remove("by_size");
        let old: GridConfig = serde_json::from_value(record.clone()).unwrap();
        assert!(old.by_size.is_empty());
        assert_eq!(serde_json::to_value(&old).unwrap(), record);
    }
}
