//! The zero-shot run that `zero-shot`, every panel of `grid` and the pretraining of `warm-start`,
//! `policies` and `encodings` train ([`run_config`], configured by
//! [`crate::run::config::ZeroShotConfig`]): logic agents with and without the length curriculum
//! on the training split and single-spec baselines on the test specs, all evaluated every few
//! thousand steps on the held-out test specs.

use std::path::{Path, PathBuf};

use agent::learn::config::TrainConfig;
use agent::learn::train::{Logic, SfGpi, Trainer};
use burn::tensor::Device;

use crate::Failure;
use crate::inputs::agentfile::AgentMeta;
use crate::results::metrics::{self, Row};
use crate::results::stats::{self, AgentSummary};
use crate::run::config::ZeroShotConfig;
use crate::run::pool::{self, Job};
use crate::run::progress::Bars;
use crate::run::seeds;
use crate::run::training::{self, EvalPlan};
use crate::run::world::World;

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
    for seed in sf_seeds(c) {
        out.push(format!("{label_prefix}{SF_GPI} s{seed}"));
    }
    out
}

/// The label of the successor-feature GPI agent's rows, jobs and agent files.
pub const SF_GPI: &str = "sf-gpi";

/// The seeds of the successor-feature agents (none when `sf_gpi` is off).
fn sf_seeds(c: &ZeroShotConfig) -> Vec<u64> {
    if c.sf_gpi {
        (0..c.seeds).map(|s| c.seed + s as u64).collect()
    } else {
        Vec::new()
    }
}

/// Runs a zero-shot configuration into `dir` (checkpoints under `dir/checkpoints`), or with
/// `only = Some(i)` just its job `i` (of [`job_labels`]): that job's state, event file and agent
/// file are written and nothing else (`None` is returned).
pub fn run_config(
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
    /// Each seed's successor-feature agent settings.
    sf: Vec<(u64, TrainConfig)>,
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
        let sf = sf_seeds(c)
            .into_iter()
            .map(|seed| {
                let mut t = c.sf.train_config(&c.train);
                t.seed = seed;
                t.total_steps = c.steps;
                (seed, t)
            })
            .collect();
        Setup {
            sf,
            c,
            bars: bars.in_folder(dir, c),
            label_prefix: label_prefix.to_string(),
            ck_dir: dir.join(crate::run::folder::CHECKPOINTS),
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
        for (seed, t) in &self.sf {
            let file = if *seed == c.seed {
                self.ck_dir.join(format!("{SF_GPI}.ckpt"))
            } else {
                self.ck_dir.join(format!("{SF_GPI}-seed{seed}.ckpt"))
            };
            let m = AgentMeta::sf_gpi(SF_GPI, &world.env);
            jobs.push(Box::new(move || {
                let name = format!("{label_prefix}{SF_GPI} s{seed}");
                let pb = bars.bar(c.steps as u64, &name);
                let out = bars.outputs(&name, t.checkpoint_every);
                let k = morl_env::MoEnv::n_objectives(&world.env);
                let cond = SfGpi::new(&world.train, k, &c.sf)?;
                let t = training::evaluated(t, c.eval_every);
                let mut trainer = Trainer::new(&world.env, cond, &t, device)?;
                let recs =
                    training::sf_run(&mut trainer, plan, c.steps, &pb, out, Some((&file, m)))?;
                Ok(metrics::rows_of(SF_GPI, *seed, recs))
            }));
        }
        jobs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::config::{GridConfig, check_common};
    use crate::run::settings::ExperimentConfig;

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
