//! The experiments `warm-start` (the paper's middle plot) and `linear` (its right plot): their
//! flags, configurations and [`Experiment`]s.

use std::path::{Path, PathBuf};
use std::time::Instant;

use agent::learn::config::TrainConfig;

use agent::learn::successor::SfGpiConfig;
use agent::learn::train::{self, LinearTrainer, Logic, LogicTrainer, Trainer};
use agent::score::scoring::Scorer;
use burn::tensor::Device;
use clap::Args;
use morl_env::{MoEnv, ReachedPolicy};
use serde::{Deserialize, Serialize};
use serde_json::json;
use spec_lang::Spec;

use crate::figures::runs;
use crate::inputs::agentfile::{self, AgentMeta, AgentModel, AnyAgent};
use crate::inputs::specs;
use crate::results::metrics::{self, Row, rows_of};
use crate::results::stats::{self, print_summary};
use crate::run::config::{ZeroShotConfig, quick_train};
use crate::run::experiment::{Experiment, flag};
use crate::run::folder::{self, RunDir};
use crate::run::plan::{self, PlannedJob};
use crate::run::pool::{self, Job};
use crate::run::progress::Bars;
use crate::run::seeds;
use crate::run::settings::{self, ExperimentConfig};
use crate::run::training::{self, EvalPlan};
use crate::run::world::World;
use crate::run::zero_shot;
use crate::{CmdResult, Failure, backend};

fn finish(
    dir: &RunDir,
    name: &str,
    title: &str,
    rows: &[Row],
    start: Instant,
    extra: serde_json::Value,
) -> CmdResult {
    metrics::write_metrics(&dir.path(folder::METRICS), rows)?;
    let files = runs::compare_figures(name, dir.root(), title, rows)?;
    let summary = stats::summarise(rows);
    let wall = start.elapsed().as_secs_f64();
    dir.write_json(
        folder::SUMMARY,
        &json!({
            "experiment": name,
            "title": title,
            "wall_seconds": wall,
            "agents": summary,
            "details": extra,
        }),
    )?;
    print_summary(&format!("{title} (wall time {wall:.0} s)"), &summary);
    for f in files {
        println!("wrote {}", f.display());
    }
    println!("run folder: {}", dir.root().display());
    Ok(())
}

/// The title a comparison run recorded in its `summary.json` (its figures' title).
fn summary_title(dir: &Path) -> Result<String, Failure> {
    let path = dir.join(folder::SUMMARY);
    let summary: serde_json::Value = serde_json::from_str(&crate::files::read_text(&path)?)
        .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))?;
    summary
        .get("title")
        .and_then(|t| t.as_str())
        .map(str::to_string)
        .ok_or_else(|| {
            Failure::input(format!(
                "error: {} has no `title` (the run predates `--replot`; rerun it to redraw its figures)",
                path.display()
            ))
        })
}

// ------------------------------------------------------------------------------------------------
// warm-start

/// Whether `n` is 1 (serde's `skip_serializing_if`).
fn is_one(n: &usize) -> bool {
    *n == 1
}

/// Configuration of `warm-start`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WarmStartConfig {
    /// The curriculum agent to start from (e.g. `runs/zero-shot/checkpoints/curriculum-100000.ckpt`);
    /// without one, it is trained first with `pretrain`.
    pub from: Option<PathBuf>,
    /// How to pretrain the agent when `from` is not given.
    pub pretrain: ZeroShotConfig,
    /// Test specs fine-tuned on (each against a baseline from scratch): the first test specs of
    /// the spec set that `pretrain.constant_steps` names, whether or not `from` is given.
    pub specs: usize,
    /// Fine-tuning (and baseline) steps per spec.
    pub steps: usize,
    /// Evaluate every this many steps.
    pub eval_every: usize,
    /// Sampled episodes per evaluation.
    pub episodes: usize,
    /// Seed of the first run.
    pub seed: u64,
    /// Number of seeds (runs `seed`, `seed + 1`, …): each pretrains its own agent (unless `from`
    /// is given) and fine-tunes and trains baselines with its own seed. Left out of `config.json`
    /// at 1, so that runs from before the field resume and merge.
    #[serde(skip_serializing_if = "is_one")]
    pub seeds: usize,
    /// Fine-tuning and baseline settings (ε starts low for the warm agent: see `warm_eps_start`).
    pub train: TrainConfig,
    /// ε at the start of fine-tuning (the warm agent already acts well).
    pub warm_eps_start: f64,
}

impl Default for WarmStartConfig {
    fn default() -> Self {
        WarmStartConfig {
            from: None,
            pretrain: ZeroShotConfig {
                no_curriculum: false,
                baselines: 0,
                ..ZeroShotConfig::default()
            },
            specs: 10,
            steps: 20_000,
            eval_every: 2_000,
            episodes: 10,
            seed: 0,
            seeds: 1,
            train: TrainConfig {
                eps_decay_steps: 10_000,
                ..TrainConfig::default()
            },
            warm_eps_start: 0.2,
        }
    }
}

impl ExperimentConfig for WarmStartConfig {
    const NAME: &'static str = "warm-start";

    fn quick() -> Self {
        WarmStartConfig {
            pretrain: ZeroShotConfig::quick_pretrain(5),
            specs: 2,
            steps: 300,
            eval_every: 150,
            episodes: 2,
            train: quick_train(),
            ..Default::default()
        }
    }

    fn apply(&mut self, seed: Option<u64>, steps: Option<usize>) {
        // `--steps` is the fine-tuning's; the pretraining keeps its own.
        self.pretrain.apply(seed, None);
        flag(&mut self.seed, &seed);
        flag(&mut self.steps, &steps);
    }

    fn validate(&self) -> Result<(), String> {
        if self.specs == 0 || self.steps == 0 || self.eval_every == 0 || self.seeds == 0 {
            return Err("specs, steps, eval_every and seeds must be >= 1".into());
        }
        settings::bounded("seeds", self.seeds)?;
        if !(0.0..=1.0).contains(&self.warm_eps_start) {
            return Err("warm_eps_start must be in [0, 1]".into());
        }
        // An sf-gpi agent's warm start reads `pretrain.sf`'s settings.
        self.pretrain
            .sf
            .validate()
            .map_err(|e| format!("pretrain.sf: {e}"))?;
        self.train.validate().map_err(|e| format!("train: {e}"))
    }
}

/// `warm-start`'s own flags.
#[derive(Args, Debug)]
pub struct WarmStartArgs {
    /// The agent to start from (a `.ckpt`: a logic agent is fine-tuned on each spec, an sf-gpi
    /// agent gains each spec as one more policy); without it, a curriculum agent is pretrained
    /// first.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Number of test specs.
    #[arg(long)]
    pub specs: Option<usize>,
    /// Number of seeds (figures band over specs × seeds).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// The world of the agent pretrained when `--from` is not given (`nav-12x12`, `four-room`,
    /// `resource-gathering`, …); with `--from`, the agent's own world is used.
    #[arg(long, conflicts_with = "from")]
    pub env: Option<String>,
}

/// Baselines per batched network in `warm-start`.
const WARM_BASELINE_CHUNK: usize = 25;

/// The seeds of a run: `seed`, `seed + 1`, …
fn run_seeds(c: &WarmStartConfig) -> Vec<u64> {
    (0..c.seeds).map(|s| c.seed + s as u64).collect()
}

/// The jobs of `warm-start` over `n` specs, in job order: for each seed, each fine-tuned agent,
/// then each baseline chunk.
fn warm_labels(c: &WarmStartConfig, n: usize) -> Vec<String> {
    let mut out = Vec::new();
    for seed in run_seeds(c) {
        out.extend((0..n).map(|i| warm_label(c, i, seed)));
        out.extend(training::baseline_labels(n, WARM_BASELINE_CHUNK, seed));
    }
    out
}

/// The job name of the agent fine-tuned on spec `i` (from 0) under `seed` (no seed in the name
/// of a one-seed run, as before seeds existed).
fn warm_label(c: &WarmStartConfig, i: usize, seed: u64) -> String {
    if c.seeds > 1 {
        format!("warm {} s{seed}", i + 1)
    } else {
        format!("warm {}", i + 1)
    }
}

/// The agent file the run of `seed` starts from: `from`, else the curriculum agent pretrained
/// with that seed in the run folder (named as `zero-shot` names its seeds' agents).
fn start_agent_path(c: &WarmStartConfig, dir: &RunDir, seed: u64) -> PathBuf {
    c.from.clone().unwrap_or_else(|| {
        if seed == c.seed {
            dir.path(folder::CHECKPOINTS).join("curriculum.ckpt")
        } else {
            dir.path(folder::CHECKPOINTS)
                .join(format!("curriculum-seed{seed}.ckpt"))
        }
    })
}

/// The starting agents, one per seed: `given` (or the file `from` names) for every seed, else
/// the curriculum agents pretrained into the run folder (trained now unless their jobs are done).
fn warm_agents(
    c: &WarmStartConfig,
    dir: &RunDir,
    device: &Device,
    threads: usize,
    bars: &Bars,
    given: Option<AnyAgent>,
) -> Result<Vec<AnyAgent>, Failure> {
    if let Some(ag) = given {
        return Ok(vec![ag]);
    }
    if c.from.is_some() {
        return Ok(vec![agentfile::load_any(
            &start_agent_path(c, dir, c.seed),
            device,
        )?]);
    }
    let pre = ZeroShotConfig {
        seed: c.seed,
        seeds: c.seeds,
        curriculum: true,
        no_curriculum: false,
        baselines: 0,
        ..c.pretrain.clone()
    };
    zero_shot::run_config(&pre, dir.root(), device, threads, bars, "pretrain ", None)?;
    run_seeds(c)
        .into_iter()
        .map(|seed| agentfile::load_any(&start_agent_path(c, dir, seed), device))
        .collect()
}

/// The starting agent of the `s`-th seed (all seeds share a given one).
fn start_of(agents: &[AnyAgent], s: usize) -> &AnyAgent {
    &agents[s.min(agents.len() - 1)]
}

/// The test specs fine-tuned on.
fn warm_specs(c: &WarmStartConfig, ag: &AnyAgent) -> Result<Vec<Spec>, Failure> {
    let (_, test) = specs::load_spec_set(ag.meta.objectives, c.pretrain.constant_steps)?;
    Ok(test.into_iter().take(c.specs).collect())
}

/// `warm-start`: each fine-tuned agent and each baseline chunk of each seed is one job; the
/// agent they start from is pretrained first (by `plan` itself for a planned run) unless `from`
/// names one.
pub struct WarmStart;

impl Experiment for WarmStart {
    type Args = WarmStartArgs;
    type Config = WarmStartConfig;
    type Given = Option<AnyAgent>;

    fn figures(dir: &Path, _: &WarmStartConfig, rows: &[Row]) -> Result<Vec<PathBuf>, Failure> {
        runs::compare_figures(Self::Config::NAME, dir, &summary_title(dir)?, rows)
    }

    fn apply_flags(a: &WarmStartArgs, c: &mut WarmStartConfig) {
        flag(&mut c.from, &a.from);
        flag(&mut c.specs, &a.specs);
        flag(&mut c.seeds, &a.seeds);
        flag(&mut c.pretrain.env, &a.env);
    }

    /// The starting agent, when given, is read before the run folder is written.
    fn given(c: &WarmStartConfig) -> Result<Option<AnyAgent>, Failure> {
        match &c.from {
            Some(p) => Ok(Some(agentfile::load_any(
                p,
                &backend::device().map_err(Failure::other)?.0,
            )?)),
            None => c.pretrain.check_inputs().map(|()| None),
        }
    }

    fn before_plan(
        c: &WarmStartConfig,
        dir: &RunDir,
        device: &Device,
        threads: usize,
        given: Option<AnyAgent>,
    ) -> CmdResult {
        let bars = Bars::new().in_folder(dir.root(), c);
        warm_agents(c, dir, device, threads, &bars, given).map(|_| ())
    }

    fn jobs(
        c: &WarmStartConfig,
        dir: &RunDir,
        device: &Device,
    ) -> Result<Vec<PlannedJob>, Failure> {
        let ag = agentfile::load_any(&start_agent_path(c, dir, c.seed), device)?;
        Ok(plan::planned(
            "",
            "",
            warm_labels(c, warm_specs(c, &ag)?.len()),
        ))
    }

    fn run(
        c: &WarmStartConfig,
        dir: &RunDir,
        device: &Device,
        threads: usize,
        given: Option<AnyAgent>,
        only: Option<usize>,
    ) -> CmdResult {
        let start = Instant::now();
        let bars = Bars::new().in_folder(dir.root(), c);
        let agents = warm_agents(c, dir, device, threads, &bars, given)?;
        let env = agents[0].env.clone();
        let scorer = Scorer::new(env.clone())?;
        let specs = warm_specs(c, &agents[0])?;
        let per_seed: Vec<WarmSeed<'_>> = run_seeds(c)
            .into_iter()
            .enumerate()
            .map(|(s, seed)| {
                let ag = start_of(&agents, s);
                let mut fine = c.train.clone();
                fine.seed = seed;
                fine.total_steps = c.steps;
                fine.obs = ag.config.obs;
                fine.learning_starts = fine.learning_starts.min(c.steps / 10);
                let mut warm_cfg = fine.clone();
                warm_cfg.eps_start = c.warm_eps_start;
                warm_cfg.eps_end = warm_cfg.eps_end.min(c.warm_eps_start);
                // The warm agent keeps the pretrained architecture.
                warm_cfg.enc_hidden = ag.config.enc_hidden;
                warm_cfg.enc_layers = ag.config.enc_layers;
                warm_cfg.q_hidden = ag.config.q_hidden;
                warm_cfg.q_layers = ag.config.q_layers;
                let plan = EvalPlan {
                    scorer: &scorer,
                    test: &specs,
                    every: c.eval_every,
                    episodes: c.episodes,
                    seed: seeds::EVAL_EPISODES.seed(seed, 0),
                };
                WarmSeed {
                    seed,
                    ag,
                    warm_cfg,
                    fine,
                    plan,
                }
            })
            .collect();
        let (env_ref, scorer_ref, device_ref, bars_ref) = (&env, &scorer, device, &bars);
        let mut jobs: Vec<Job<'_, Vec<Row>>> = Vec::new();
        for ws in &per_seed {
            let seed = ws.seed;
            for (i, spec) in specs.iter().enumerate() {
                jobs.push(Box::new(move || {
                    let plan = EvalPlan {
                        scorer: scorer_ref,
                        test: std::slice::from_ref(spec),
                        every: c.eval_every,
                        episodes: c.episodes,
                        seed: seeds::EVAL_EPISODES.seed(seed, 0),
                    };
                    let cfg = TrainConfig {
                        seed: seeds::WARM_START.seed(seed, i),
                        eval_every: c.eval_every,
                        ..ws.warm_cfg.clone()
                    };
                    let name = warm_label(c, i, seed);
                    let pb = bars_ref.bar(c.steps as u64, &name);
                    let out = bars_ref.outputs(&name, ws.warm_cfg.checkpoint_every);
                    let recs = match &ws.ag.model {
                        AgentModel::Logic(model) => {
                            let mut t = Trainer::warm_start(
                                model.clone(),
                                env_ref,
                                spec,
                                &ws.ag.meta.vocab,
                                &cfg,
                                device_ref,
                            )?;
                            training::logic_run(
                                &mut t,
                                &plan,
                                &ws.ag.meta.vocab,
                                device_ref,
                                c.steps,
                                &pb,
                                out,
                                None,
                                &[],
                            )?
                        }
                        AgentModel::SfGpi(model) => {
                            // The agent's own discount (its features'), `[sf]`'s other settings,
                            // and the warm start's exploration.
                            let sf = SfGpiConfig {
                                gamma: ws.ag.config.gamma,
                                ..c.pretrain.sf.clone()
                            };
                            let mut sf_cfg = sf.train_config(&cfg);
                            sf_cfg.eps_end = sf_cfg.eps_end.min(c.warm_eps_start);
                            let mut t = Trainer::warm_start_sf(
                                model, env_ref, spec, &sf_cfg, &sf, device_ref,
                            )?;
                            training::sf_run(&mut t, &plan, c.steps, &pb, out, None)?
                        }
                    };
                    Ok(rows_of("warm start", seed, recs))
                }));
            }
            for job in training::baseline_jobs(
                &env,
                &ws.plan,
                &specs,
                &ws.fine,
                WARM_BASELINE_CHUNK,
                c.steps,
                device,
                &bars,
            ) {
                jobs.push(Box::new(move || Ok(rows_of("baseline", seed, job()?))));
            }
        }
        let labels = warm_labels(c, specs.len());
        let Some(done) = pool::run_named(threads, jobs, &labels, only, "warm-start")? else {
            return Ok(());
        };
        let rows: Vec<Row> = done.into_iter().flatten().collect();
        let from: Vec<PathBuf> = run_seeds(c)
            .into_iter()
            .map(|seed| start_agent_path(c, dir, seed))
            .collect();
        finish(
            dir,
            "warm-start",
            &format!(
                "Warm start from the {} agent at {} steps vs baselines ({} specs)",
                match agents[0].model {
                    AgentModel::Logic(_) => "curriculum",
                    AgentModel::SfGpi(_) => "sf-gpi",
                },
                agents[0].meta.step,
                specs.len()
            ),
            &rows,
            start,
            json!({
                "from": if c.from.is_some() || c.seeds == 1 { json!(from[0]) } else { json!(from) },
                "from_step": agents[0].meta.step,
            }),
        )
    }
}

/// What one seed of `warm-start` trains with: its seed, starting agent, fine-tuning settings of
/// the warm agent and of the baselines, and its evaluation plan.
struct WarmSeed<'a> {
    seed: u64,
    ag: &'a AnyAgent,
    warm_cfg: TrainConfig,
    fine: TrainConfig,
    plan: EvalPlan<'a>,
}

// ------------------------------------------------------------------------------------------------
// linear

/// Configuration of `linear`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinearConfig {
    /// The world and training scale (`test_specs`, `baselines` and `no_curriculum` are unused).
    pub run: ZeroShotConfig,
}

impl Default for LinearConfig {
    fn default() -> Self {
        LinearConfig {
            run: ZeroShotConfig {
                baselines: 0,
                no_curriculum: false,
                ..ZeroShotConfig::default()
            },
        }
    }
}

impl ExperimentConfig for LinearConfig {
    const NAME: &'static str = "linear";

    fn quick() -> Self {
        LinearConfig {
            run: ZeroShotConfig {
                baselines: 0,
                no_curriculum: false,
                ..ZeroShotConfig::quick()
            },
        }
    }

    fn apply(&mut self, seed: Option<u64>, steps: Option<usize>) {
        self.run.apply(seed, steps);
    }

    fn validate(&self) -> Result<(), String> {
        if self.run.objectives < 1 {
            return Err("objectives must be >= 1".into());
        }
        self.run.validate().map_err(|e| format!("run: {e}"))
    }
}

/// `linear`'s own flags.
#[derive(Args, Debug)]
pub struct LinearArgs {
    /// A built-in world by name: nav-5x5, nav-12x12, nav-20x20, four-room or resource-gathering.
    #[arg(long)]
    pub env: Option<String>,
    /// Number of seeds (each trains both agents; figures band over specs × seeds).
    #[arg(long)]
    pub seeds: Option<usize>,
}

/// The 2^k − 1 conjunctions of soft objectives and their weight vectors (normalised to sum 1, as
/// the Dirichlet weights the linear agent trains on).
pub fn conjunctions(k: usize) -> Vec<(Spec, Vec<f32>)> {
    (1..(1usize << k))
        .map(|mask| {
            let idx: Vec<usize> = (0..k).filter(|i| mask & (1 << i) != 0).collect();
            let spec = idx[1..].iter().fold(Spec::Obj(idx[0] + 1), |acc, &i| {
                Spec::And(Box::new(acc), Box::new(Spec::Obj(i + 1)))
            });
            let mut w = vec![0.0f32; k];
            for &i in &idx {
                w[i] = 1.0 / idx.len() as f32;
            }
            (spec, w)
        })
        .collect()
}

/// Scores policies of the conjunctions under both scalarisations: the spec's semantics (min) and
/// the weighted sum.
fn score_both(
    scorer: &Scorer<morl_env::World>,
    combos: &[(Spec, Vec<f32>)],
    policies: &[ReachedPolicy],
    agent: &str,
    (seed, step, episodes): (u64, usize, usize),
) -> Result<Vec<Row>, Failure> {
    let (specs, weights): (Vec<Spec>, Vec<Vec<f32>>) = combos.iter().cloned().unzip();
    let mut rows = rows_of(
        &format!("{agent} (scored by logic)"),
        seed,
        scorer.score(&specs, policies, step, episodes, seed)?,
    );
    rows.extend(rows_of(
        &format!("{agent} (scored by weights)"),
        seed,
        scorer.score_weighted(&specs, &weights, policies, step, episodes, seed)?,
    ));
    Ok(rows)
}

/// The two agents of `linear`.
const LINEAR_JOBS: [&str; 2] = ["logic", "linear"];

/// The jobs of `linear`, in job order: for each seed, the logic agent and the linear agent (no
/// seed in the names of a one-seed run, as before seeds existed).
fn linear_labels(run: &ZeroShotConfig) -> Vec<String> {
    (0..run.seeds)
        .flat_map(|s| {
            LINEAR_JOBS.map(|j| {
                if run.seeds > 1 {
                    format!("{j} s{}", run.seed + s as u64)
                } else {
                    j.to_string()
                }
            })
        })
        .collect()
}

/// `linear`: the logic and the linear agent of each seed are one job each.
pub struct Linear;

impl Experiment for Linear {
    type Args = LinearArgs;
    type Config = LinearConfig;
    type Given = ();

    fn figures(dir: &Path, _: &LinearConfig, rows: &[Row]) -> Result<Vec<PathBuf>, Failure> {
        runs::compare_figures(Self::Config::NAME, dir, &summary_title(dir)?, rows)
    }

    fn apply_flags(a: &LinearArgs, c: &mut LinearConfig) {
        flag(&mut c.run.env, &a.env);
        flag(&mut c.run.seeds, &a.seeds);
    }

    fn given(c: &LinearConfig) -> Result<(), Failure> {
        c.run.check_inputs()
    }

    fn jobs(c: &LinearConfig, _: &RunDir, _: &Device) -> Result<Vec<PlannedJob>, Failure> {
        Ok(plan::planned("", "", linear_labels(&c.run)))
    }

    fn run(
        c: &LinearConfig,
        dir: &RunDir,
        device: &Device,
        threads: usize,
        (): (),
        only: Option<usize>,
    ) -> CmdResult {
        let start = Instant::now();
        let bars = Bars::new().in_folder(dir.root(), c);
        let run = &c.run;
        let world = World::load(run)?;
        let combos = conjunctions(world.env.n_objectives());
        let labels = linear_labels(run);
        // Per seed: its training settings and where its logic agent is saved. Only the logic agent
        // is saved: an agent file holds a logic agent (`query`, `policies`, `encodings` and
        // `warm-start` take one); the linear agent's scores are in metrics.csv.
        let per_seed: Vec<(u64, TrainConfig, PathBuf)> = (0..run.seeds)
            .map(|s| {
                let seed = run.seed + s as u64;
                let mut t = run.train.clone();
                t.seed = seed;
                t.total_steps = run.steps;
                let file = if s == 0 {
                    dir.path(folder::CHECKPOINTS).join("logic.ckpt")
                } else {
                    dir.path(folder::CHECKPOINTS)
                        .join(format!("logic-seed{seed}.ckpt"))
                };
                (seed, t, file)
            })
            .collect();
        let (w, combos_ref, device_ref, bars_ref) = (&world, &combos, device, &bars);
        let env = &world.env;
        let scorer = &world.scorer;
        let mut jobs: Vec<Job<'_, Vec<Row>>> = Vec::new();
        for (s, (seed, t_ref, logic_ck)) in per_seed.iter().enumerate() {
            let seed = *seed;
            let (logic_name, linear_name) = (&labels[2 * s], &labels[2 * s + 1]);
            // Both agents' policies are scored the same way (by the specs and by the weights).
            let at = move |step: usize| (seed, step, run.episodes);
            jobs.push(Box::new(move || -> Result<Vec<Row>, Failure> {
                let pb = bars_ref.bar(run.steps as u64, logic_name);
                let out = bars_ref.outputs(logic_name, t_ref.checkpoint_every);
                let t = training::evaluated(t_ref, run.eval_every);
                let mut tr = Trainer::new(env, Logic::new(&w.train, &w.vocab)?, &t, device_ref)?;
                let specs: Vec<Spec> = combos_ref.iter().map(|c| c.0.clone()).collect();
                let meta = AgentMeta::logic("logic", &w.env, &w.vocab);
                training::train_run(
                    &mut tr,
                    run.steps,
                    &pb,
                    out,
                    Some((logic_ck.as_path(), meta)),
                    &[],
                    &mut |tr: &LogicTrainer<morl_env::World>| {
                        let pol =
                            scorer.logic_policies(&tr.model(), &w.vocab, &specs, device_ref)?;
                        score_both(scorer, combos_ref, &pol, "logic", at(tr.step()))
                    },
                )
            }));
            jobs.push(Box::new(move || -> Result<Vec<Row>, Failure> {
                let pb = bars_ref.bar(run.steps as u64, linear_name);
                let out = bars_ref.outputs(linear_name, t_ref.checkpoint_every);
                let t = training::evaluated(t_ref, run.eval_every);
                let k = env.n_objectives();
                let mut tr = Trainer::new(env, train::Linear::new(k), &t, device_ref)?;
                let weights: Vec<Vec<f32>> = combos_ref.iter().map(|c| c.1.clone()).collect();
                training::train_run(
                    &mut tr,
                    run.steps,
                    &pb,
                    out,
                    None,
                    &[],
                    &mut |tr: &LinearTrainer<morl_env::World>| {
                        let pol = scorer.weight_policies(&tr.model(), &weights, device_ref)?;
                        score_both(scorer, combos_ref, &pol, "linear", at(tr.step()))
                    },
                )
            }));
        }
        let Some(done) = pool::run_named(threads, jobs, &labels, only, "linear")? else {
            return Ok(());
        };
        let rows: Vec<Row> = done.into_iter().flatten().collect();
        finish(
            dir,
            "linear",
            &format!(
                "Logic vs linear agent on the {} conjunctions of soft objectives",
                combos.len()
            ),
            &rows,
            start,
            json!({
                "combinations": combos.iter().map(|(s, w)| json!({"spec": s.to_string(), "weights": w})).collect::<Vec<_>>(),
            }),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agent::score::scoring::linear_weights;

    #[test]
    fn seven_conjunctions_of_three_objectives() {
        let c = conjunctions(3);
        assert_eq!(c.len(), 7);
        assert_eq!(c[0].0.to_string(), "o1");
        assert_eq!(c[6].0.to_string(), "o1 & o2 & o3");
        assert_eq!(c[5].0.to_string(), "o2 & o3");
        assert_eq!(c[5].1, vec![0.0, 0.5, 0.5]);
        for (spec, w) in &c {
            // Each is a soft conjunction: the agent crate maps it to the same 0/1 support.
            let ones = linear_weights(spec, 3).unwrap();
            for (a, b) in ones.iter().zip(w) {
                assert_eq!(*a > 0.0, *b > 0.0);
            }
        }
    }
}
