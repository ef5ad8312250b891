//! The commands `zero-shot` (the paper's left plot) and `grid` (its nine-panel figure): their
//! flags, and each run's metrics, summary and figures. The run itself is [`crate::zero_shot`].

use std::time::Instant;

use clap::Args;
use serde::Serialize;

use crate::figures::{self, zero_shot_title};
use crate::metrics;
use crate::progress::Bars;
use crate::settings::{self, CommonArgs, ExperimentConfig};
use crate::stats::{AgentSummary, print_summary};
use crate::zero_shot::{GridConfig, ZeroShotConfig, run_config};
use crate::{CmdResult, Failure};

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
    /// A built-in world by name: nav-5x5, nav-12x12, nav-20x20, four-room or resource-gathering
    /// (MO-Gymnasium's, 3 objectives).
    #[arg(long)]
    pub env: Option<String>,
}

/// The summary written as `summary.json`.
#[derive(Serialize)]
struct ZeroShotSummary<'a> {
    experiment: &'a str,
    wall_seconds: f64,
    agents: &'a [AgentSummary],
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
    if a.env.is_some() {
        c.env = a.env;
    }
    c.validate()
        .map_err(|e| Failure::input(format!("error: invalid zero-shot configuration: {e}")))?;
    settings::check_zero_shot(&c)?;
    let (dir, device, threads) = settings::start_run(&a.common, "zero-shot", &c)?;
    let start = Instant::now();
    let bars = Bars::new();
    let res = run_config(&c, dir.root(), &device, threads, &bars, "")?;
    metrics::write_metrics(&dir.path("metrics.csv"), &res.rows)?;
    let title = zero_shot_title(&c);
    let files = figures::zero_shot_figures(dir.root(), &c, &res.rows)?;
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
    for &k in &c.objectives {
        for &n in &c.sizes {
            settings::check_zero_shot(&ZeroShotConfig {
                size: n,
                objectives: k,
                ..c.panel.clone()
            })?;
        }
    }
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
            metrics::write_metrics(&dir.path("metrics.csv"), &all_rows)?;
        }
    }
    let files = figures::grid_figures(dir.root(), &all_rows, &c)?;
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
