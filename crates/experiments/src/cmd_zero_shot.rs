//! `zero-shot` (the paper's left plot) and `grid` (its nine-panel figure): logic agents with and
//! without the length curriculum, trained on the training split of a spec set, evaluated every few
//! thousand steps on held-out test specs they never saw, against single-spec DQN baselines trained
//! on those same test specs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use agent::config::TrainConfig;
use agent::train::LogicTrainer;
use burn::tensor::Device;
use clap::Args;
use morl_env::{NavEnv, Oracle};
use serde::{Deserialize, Serialize};
use spec_lang::{Spec, Vocab};

use crate::agentfile::AgentMeta;
use crate::common::{self, EnvArgs};
use crate::plot::{self, LinePanel};
use crate::runner::{self, AgentSummary, Bars, EvalPlan, Job, Measure, Row};
use crate::settings::{self, CommonArgs, ExperimentConfig};
use crate::{CmdResult, Failure};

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
    /// Environment steps per agent.
    pub steps: usize,
    /// Evaluate every this many steps.
    pub eval_every: usize,
    /// Held-out test specs evaluated (the first of the shipped test split).
    pub test_specs: usize,
    /// Use only the first this many training specs (0 = all).
    pub train_specs: usize,
    /// Single-spec DQN baselines, trained on the first this many test specs (0 = none).
    pub baselines: usize,
    /// Baselines per batched network (fixes the random streams; each chunk is one job).
    pub baseline_chunk: usize,
    /// Batch size of the single-spec baselines (the paper's vanilla DQN: 32).
    pub baseline_batch_size: usize,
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
            steps: 100_000,
            eval_every: 5_000,
            test_specs: 100,
            train_specs: 0,
            baselines: 100,
            baseline_chunk: 25,
            baseline_batch_size: 32,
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
    if c.baseline_batch_size == 0 {
        return Err("baseline_batch_size must be >= 1".into());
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
    if !c.curriculum && !c.no_curriculum && c.baselines == 0 {
        return Err("nothing to train: enable curriculum, no_curriculum or baselines".into());
    }
    c.train.validate().map_err(|e| format!("train: {e}"))
}

/// `zero-shot`.
#[derive(Args, Debug)]
pub struct ZeroShotArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Number of single-spec DQN baselines (trained on the first N test specs).
    #[arg(long)]
    pub baselines: Option<usize>,
    /// Number of seeds (figures band over specs × seeds).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Number of held-out test specs to evaluate.
    #[arg(long)]
    pub test_specs: Option<usize>,
}

/// What one zero-shot run produced.
pub struct ZeroShotResult {
    /// Every evaluation.
    pub rows: Vec<Row>,
    /// The final-step summary per agent.
    pub summary: Vec<AgentSummary>,
}

/// The environment, spec sets and oracle of a configuration.
pub struct World {
    /// The environment (with the configured observation kind).
    pub env: NavEnv,
    /// Its oracle.
    pub oracle: Oracle,
    /// Training specs.
    pub train: Vec<Spec>,
    /// Test specs evaluated.
    pub test: Vec<Spec>,
    /// The vocabulary.
    pub vocab: Vocab,
}

impl World {
    /// Loads the world of a configuration.
    pub fn load(c: &ZeroShotConfig) -> Result<World, Failure> {
        let env = EnvArgs {
            size: c.size,
            objectives: c.objectives,
            map: c.map.clone(),
        }
        .load_with_obs(c.train.obs)?;
        let (mut train, mut test) = common::load_spec_set(c.objectives)?;
        if c.train_specs > 0 {
            train.truncate(c.train_specs);
        }
        test.truncate(c.test_specs);
        Ok(World {
            oracle: Oracle::new(&env),
            env,
            train,
            test,
            vocab: Vocab::new(c.objectives),
        })
    }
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
    let world = World::load(c)?;
    let plan = EvalPlan {
        env: &world.env,
        oracle: &world.oracle,
        test: &world.test,
        every: c.eval_every,
        episodes: c.episodes,
        seed: c.seed ^ 0xE7A1,
    };
    let baseline_specs = &world.test[..c.baselines.min(world.test.len())];
    let mut agent_cfgs: Vec<(String, u64, TrainConfig)> = Vec::new();
    let mut baseline_cfgs: Vec<(u64, TrainConfig)> = Vec::new();
    for s in 0..c.seeds {
        let seed = c.seed + s as u64;
        for (label, on, enabled) in [
            ("curriculum", c.curriculum, true),
            ("no-curriculum", c.no_curriculum, false),
        ] {
            if on {
                let mut t = c.train.clone();
                t.seed = seed;
                t.total_steps = c.steps;
                t.curriculum.enabled = enabled;
                agent_cfgs.push((label.to_string(), seed, t));
            }
        }
        if !baseline_specs.is_empty() {
            let mut t = c.train.clone();
            t.seed = seed;
            t.total_steps = c.steps;
            t.batch_size = c.baseline_batch_size;
            baseline_cfgs.push((seed, t));
        }
    }
    let ck_dir = dir.join("checkpoints");
    let meta = |label: &str| AgentMeta {
        kind: "logic".into(),
        label: label.to_string(),
        map: world.env.map().rows(),
        objectives: c.objectives,
        vocab: world.vocab.clone(),
        step: 0,
    };
    let world_ref = &world;
    let plan_ref = &plan;
    let mut jobs: Vec<Job<'_, Vec<Row>>> = Vec::new();
    for (label, seed, t) in &agent_cfgs {
        let file = if *seed == c.seed {
            ck_dir.join(format!("{label}.ckpt"))
        } else {
            ck_dir.join(format!("{label}-seed{seed}.ckpt"))
        };
        let m = meta(label);
        let save_at: Vec<usize> = if label == "curriculum" {
            c.save_at.clone()
        } else {
            vec![]
        };
        jobs.push(Box::new(move || {
            let pb = bars.bar(c.steps as u64, &format!("{label_prefix}{label} s{seed}"));
            let mut trainer = LogicTrainer::new(
                &world_ref.env,
                &world_ref.train,
                &world_ref.vocab,
                t,
                device,
            )
            .map_err(Failure::other)?;
            let recs = runner::logic_run(
                &mut trainer,
                plan_ref,
                &world_ref.vocab,
                device,
                c.steps,
                &pb,
                Some((&file, m)),
                &save_at,
            )?;
            Ok(runner::rows_of(label, *seed, recs))
        }));
    }
    for (seed, t) in &baseline_cfgs {
        for job in runner::baseline_jobs(
            &world.env,
            plan_ref,
            baseline_specs,
            t,
            c.baseline_chunk,
            c.steps,
            device,
            bars,
        ) {
            let seed = *seed;
            jobs.push(Box::new(move || {
                Ok(runner::rows_of("baseline", seed, job()?))
            }));
        }
    }
    let rows: Vec<Row> = runner::run_jobs(threads, jobs)?
        .into_iter()
        .flatten()
        .collect();
    let summary = runner::summarise(&rows);
    Ok(ZeroShotResult { rows, summary })
}

/// Prints the final-step summary as a table.
pub fn print_summary(title: &str, summary: &[AgentSummary]) {
    println!("{title}");
    let w = summary
        .iter()
        .map(|s| s.agent.chars().count())
        .max()
        .unwrap_or(0)
        .max(16);
    println!(
        "  {:<w$} {:>8} {:>5} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "agent", "step", "n", "norm.mean", "norm.med", "exact", "optimum", "random"
    );
    for s in summary {
        println!(
            "  {:<w$} {:>8} {:>5} {:>10.3} {:>10.3} {:>10.2} {:>10.2} {:>10.2}",
            s.agent,
            s.step,
            s.n,
            s.mean_normalised,
            s.median_normalised,
            s.mean_exact,
            s.mean_optimum,
            s.mean_random
        );
    }
}

/// The summary written as `summary.json`.
#[derive(Serialize)]
struct ZeroShotSummary<'a> {
    experiment: &'a str,
    wall_seconds: f64,
    agents: &'a [AgentSummary],
}

/// The title of `zero-shot`'s figures.
pub fn title(c: &ZeroShotConfig) -> String {
    format!(
        "Zero-shot: {n}x{n}, {k} objectives, {t} unseen test specs",
        n = c.size,
        k = c.objectives,
        t = c.test_specs
    )
}

/// Runs `zero-shot`.
pub fn run(a: ZeroShotArgs) -> CmdResult {
    let mut c: ZeroShotConfig = settings::resolve(&a.common)?;
    if let Some(b) = a.baselines {
        c.baselines = b;
    }
    if let Some(s) = a.seeds {
        c.seeds = s;
    }
    if let Some(t) = a.test_specs {
        c.test_specs = t;
    }
    c.validate()
        .map_err(|e| Failure::input(format!("error: invalid zero-shot configuration: {e}")))?;
    let (dir, device, threads) = settings::start_run(&a.common, "zero-shot", &c)?;
    let start = Instant::now();
    let bars = Bars::new();
    let res = run_config(&c, dir.root(), &device, threads, &bars, "")?;
    runner::write_metrics(&dir.path("metrics.csv"), &res.rows)?;
    let title = title(&c);
    let files = runner::curve_figures(dir.root(), "zero-shot", &title, &res.rows)?;
    let wall = start.elapsed().as_secs_f64();
    dir.write_json(
        "summary.json",
        &ZeroShotSummary {
            experiment: "zero-shot",
            wall_seconds: wall,
            agents: &res.summary,
        },
    )?;
    print_summary(&format!("{title} (wall time {wall:.0} s)"), &res.summary);
    for f in files {
        println!("wrote {}", f.display());
    }
    println!("run folder: {}", dir.root().display());
    Ok(())
}

/// `grid`: the 3×3 grid of sizes × objective counts.
#[derive(Args, Debug)]
pub struct GridArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Sizes to run (default 5, 12, 20).
    #[arg(long, value_delimiter = ',')]
    pub sizes: Option<Vec<usize>>,
    /// Objective counts to run (default 2, 4, 6).
    #[arg(long, value_delimiter = ',')]
    pub objectives: Option<Vec<usize>>,
}

/// Configuration of `grid`: one zero-shot configuration applied to every panel.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GridConfig {
    /// Environment sizes.
    pub sizes: Vec<usize>,
    /// Objective counts.
    pub objectives: Vec<usize>,
    /// Settings of each panel (`size` and `objectives` are set per panel).
    pub panel: ZeroShotConfig,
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
        }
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
        }
    }

    fn apply(&mut self, seed: Option<u64>, steps: Option<usize>) {
        self.panel.apply(seed, steps);
    }

    fn validate(&self) -> Result<(), String> {
        if self.sizes.is_empty() || self.objectives.is_empty() {
            return Err("sizes and objectives must not be empty".into());
        }
        if let Some(k) = self
            .objectives
            .iter()
            .find(|k| common::SpecSetDef::for_objectives(**k).is_none())
        {
            return Err(format!(
                "no shipped spec set for {k} objectives (2, 3, 4, 6)"
            ));
        }
        check_common(&self.panel)
    }
}

#[derive(Serialize)]
struct GridPanelSummary {
    size: usize,
    objectives: usize,
    agents: Vec<AgentSummary>,
}

/// Runs `grid`.
pub fn run_grid(a: GridArgs) -> CmdResult {
    let mut c: GridConfig = settings::resolve(&a.common)?;
    if let Some(s) = a.sizes {
        c.sizes = s;
    }
    if let Some(o) = a.objectives {
        c.objectives = o;
    }
    c.validate()
        .map_err(|e| Failure::input(format!("error: invalid grid configuration: {e}")))?;
    let (dir, device, threads) = settings::start_run(&a.common, "grid", &c)?;
    let start = Instant::now();
    let bars = Bars::new();
    let mut all_rows = Vec::new();
    let mut summaries = Vec::new();
    for &k in &c.objectives {
        for &n in &c.sizes {
            let pc = ZeroShotConfig {
                size: n,
                objectives: k,
                ..c.panel.clone()
            };
            let sub = dir.root().join(format!("{n}x{n}-{k}obj"));
            let res = run_config(&pc, &sub, &device, threads, &bars, &format!("{n}x{n}/{k} "))?;
            let title = format!("{n}x{n}, {k} objectives");
            print_summary(&title, &res.summary);
            summaries.push(GridPanelSummary {
                size: n,
                objectives: k,
                agents: res.summary,
            });
            all_rows.extend(res.rows.into_iter().map(|mut r| {
                r.agent = format!("{n}x{n}/{k}obj/{}", r.agent);
                r
            }));
            runner::write_metrics(&dir.path("metrics.csv"), &all_rows)?;
        }
    }
    let files = grid_figures(dir.root(), &all_rows, &c)?;
    let wall = start.elapsed().as_secs_f64();
    dir.write_json(
        "summary.json",
        &serde_json::json!({ "experiment": "grid", "wall_seconds": wall, "panels": summaries }),
    )?;
    for f in files {
        println!("wrote {}", f.display());
    }
    println!(
        "run folder: {} (wall time {wall:.0} s)",
        dir.root().display()
    );
    Ok(())
}

/// Draws `grid-sampled` and `grid-normalised`: one panel per size (columns) and objective count
/// (rows), from the grid's rows (agents named `<n>x<n>/<k>obj/<agent>`).
pub fn grid_figures(dir: &Path, rows: &[Row], c: &GridConfig) -> Result<Vec<PathBuf>, Failure> {
    let mut files = Vec::new();
    for (stem, title, y_label, m) in [
        (
            "grid-sampled",
            "Agents vs baselines: sizes (columns) x objectives (rows)",
            "mean sampled score",
            Measure::Sampled,
        ),
        (
            "grid-normalised",
            "Normalised score: sizes (columns) x objectives (rows)",
            "normalised score",
            Measure::Normalised,
        ),
    ] {
        let mut panels = Vec::new();
        for &k in &c.objectives {
            for &n in &c.sizes {
                let prefix = format!("{n}x{n}/{k}obj/");
                let sub: Vec<Row> = rows
                    .iter()
                    .filter_map(|r| {
                        r.agent.strip_prefix(&prefix).map(|a| Row {
                            agent: a.to_string(),
                            ..r.clone()
                        })
                    })
                    .collect();
                panels.push(LinePanel {
                    title: format!("{n}x{n}, {k} objectives"),
                    x_label: "environment steps".into(),
                    y_label: y_label.into(),
                    series: runner::curves(&sub, m),
                    refs: runner::refs(&sub, m),
                });
            }
        }
        files.extend(plot::line_panels(
            &dir.join(stem),
            title,
            &panels,
            c.sizes.len(),
        )?);
    }
    Ok(files)
}
