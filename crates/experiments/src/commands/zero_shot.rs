//! The experiments `zero-shot` (the paper's left plot) and `grid` (its nine-panel figure): their
//! flags, their [`Experiment`]s (jobs, and each run's metrics, summary and figures). The run
//! itself is [`crate::run::zero_shot`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::Device;
use clap::Args;
use serde::Serialize;

use crate::figures::runs::{self, zero_shot_title};
use crate::results::metrics::{self, Row};
use crate::results::stats::{self, AgentSummary, Difference, print_summary};
use crate::run::config::{GridConfig, ZeroShotConfig};
use crate::run::experiment::{Experiment, flag};
use crate::run::folder::{self, RunDir};
use crate::run::plan::{self, PlannedJob};
use crate::run::pool;
use crate::run::progress::Bars;
use crate::run::world::World;
use crate::run::zero_shot::{self, Setup, run_config};
use crate::{CmdResult, Failure};

/// `zero-shot`'s own flags.
#[derive(Args, Debug)]
pub struct ZeroShotArgs {
    /// Number of single-spec DQN baselines (trained on the first N test specs).
    #[arg(long)]
    pub baselines: Option<usize>,
    /// Number of seeds (figures band over specs × seeds).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Number of held-out test specs to evaluate.
    #[arg(long)]
    pub test_specs: Option<usize>,
    /// Constants of the spec set are k / N: 10 (tenths, the paper's) or 100 (hundredths, a
    /// shipped set over 3 objectives), for training and test specs alike.
    #[arg(long)]
    pub constant_steps: Option<u32>,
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
    /// Curriculum − no curriculum and baseline − curriculum, with their intervals.
    differences: &'a [Difference],
}

/// `zero-shot`: the logic agents and the baselines of each seed, each one job.
pub struct ZeroShot;

impl Experiment for ZeroShot {
    type Args = ZeroShotArgs;
    type Config = ZeroShotConfig;
    type Given = ();

    fn apply_flags(a: &ZeroShotArgs, c: &mut ZeroShotConfig) {
        flag(&mut c.baselines, &a.baselines);
        flag(&mut c.seeds, &a.seeds);
        flag(&mut c.test_specs, &a.test_specs);
        flag(&mut c.constant_steps, &a.constant_steps);
        flag(&mut c.env, &a.env);
    }

    fn given(c: &ZeroShotConfig) -> Result<(), Failure> {
        c.check_inputs()
    }

    fn jobs(c: &ZeroShotConfig, _: &RunDir, _: &Device) -> Result<Vec<PlannedJob>, Failure> {
        Ok(plan::planned("", "", zero_shot::job_labels(c, "")))
    }

    fn run(
        c: &ZeroShotConfig,
        dir: &RunDir,
        device: &Device,
        threads: usize,
        (): (),
        only: Option<usize>,
    ) -> CmdResult {
        let start = Instant::now();
        let bars = Bars::new();
        let Some(res) = run_config(c, dir.root(), device, threads, &bars, "", only)? else {
            return Ok(());
        };
        metrics::write_metrics(&dir.path(folder::METRICS), &res.rows)?;
        let title = zero_shot_title(c);
        let files = Self::figures(dir.root(), c, &res.rows)?;
        let wall = start.elapsed().as_secs_f64();
        let differences = stats::differences(&res.rows);
        dir.write_json(
            folder::SUMMARY,
            &ZeroShotSummary {
                experiment: "zero-shot",
                wall_seconds: wall,
                agents: &res.summary,
                differences: &differences,
            },
        )?;
        print_summary(&format!("{title} (wall time {wall:.0} s)"), &res.summary);
        stats::print_differences(&differences);
        for f in files {
            println!("wrote {}", f.display());
        }
        println!("run folder: {}", dir.root().display());
        Ok(())
    }

    fn figures(dir: &Path, c: &ZeroShotConfig, rows: &[Row]) -> Result<Vec<PathBuf>, Failure> {
        runs::zero_shot_figures(dir, c, rows)
    }
}

/// `grid`'s own flags.
#[derive(Args, Debug)]
pub struct GridArgs {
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
    /// Curriculum − no curriculum and baseline − curriculum in this panel, with their intervals.
    differences: Vec<Difference>,
}

/// One panel of a grid: its configuration, sub-folder and job-name prefix.
struct Panel {
    config: ZeroShotConfig,
    size: usize,
    objectives: usize,
}

impl Panel {
    fn folder(&self) -> String {
        crate::run::folder::panel_folder(self.size, self.objectives)
    }

    fn prefix(&self) -> String {
        format!("{n}x{n}/{k} ", n = self.size, k = self.objectives)
    }
}

/// The panels in run order (objective counts, then sizes), each with its size's training
/// settings for the logic agents (the baselines keep `panel.train`'s). `c` has been validated.
fn panels(c: &GridConfig) -> Vec<Panel> {
    let mut out = Vec::new();
    for &k in &c.objectives {
        for &n in &c.sizes {
            let train = c.logic_train(n).expect("a validated grid configuration");
            let baseline_train = (train != c.panel.train).then(|| c.panel.train.clone());
            out.push(Panel {
                config: ZeroShotConfig {
                    size: n,
                    objectives: k,
                    train,
                    baseline_train,
                    ..c.panel.clone()
                },
                size: n,
                objectives: k,
            });
        }
    }
    out
}

/// `grid`: every job of every panel, each one job (numbered over the panels in order).
pub struct Grid;

impl Experiment for Grid {
    type Args = GridArgs;
    type Config = GridConfig;
    type Given = ();

    fn apply_flags(a: &GridArgs, c: &mut GridConfig) {
        flag(&mut c.sizes, &a.sizes);
        flag(&mut c.objectives, &a.objectives);
    }

    fn given(c: &GridConfig) -> Result<(), Failure> {
        panels(c).iter().try_for_each(|p| p.config.check_inputs())
    }

    fn jobs(c: &GridConfig, _: &RunDir, _: &Device) -> Result<Vec<PlannedJob>, Failure> {
        Ok(panels(c)
            .iter()
            .flat_map(|p| {
                let prefix = p.prefix();
                plan::planned(
                    &p.folder(),
                    &prefix,
                    zero_shot::job_labels(&p.config, &prefix),
                )
            })
            .collect())
    }

    fn run(
        c: &GridConfig,
        dir: &RunDir,
        device: &Device,
        threads: usize,
        (): (),
        only: Option<usize>,
    ) -> CmdResult {
        let start = Instant::now();
        let bars = Bars::new();
        let panels = panels(c);
        if let Some(only) = only {
            // One job of a planned run: only its panel's world is loaded.
            let mut first = 0;
            for p in &panels {
                let n_jobs = zero_shot::job_labels(&p.config, &p.prefix()).len();
                if (first..first + n_jobs).contains(&only) {
                    let sub = dir.root().join(p.folder());
                    let local = Some(only - first);
                    run_config(&p.config, &sub, device, threads, &bars, &p.prefix(), local)?;
                    return Ok(());
                }
                first += n_jobs;
            }
            return Err(Failure::other(
                "the job number is past the grid's last panel",
            ));
        }
        // Every panel's jobs in one pool, in panel order, so that no core idles while a panel's
        // last job runs (the results do not depend on how the jobs are scheduled).
        let worlds = panels
            .iter()
            .map(|p| World::load(&p.config))
            .collect::<Result<Vec<_>, _>>()?;
        let plans: Vec<_> = panels
            .iter()
            .zip(&worlds)
            .map(|(p, w)| zero_shot::eval_plan(&p.config, w))
            .collect();
        let setups: Vec<_> = panels
            .iter()
            .map(|p| Setup::new(&p.config, &dir.root().join(p.folder()), &bars, &p.prefix()))
            .collect();
        let mut jobs = Vec::new();
        let mut labels = Vec::new();
        let mut counts = Vec::new();
        for (((p, w), plan), setup) in panels.iter().zip(&worlds).zip(&plans).zip(&setups) {
            let panel_jobs = setup.jobs(w, plan, device);
            counts.push(panel_jobs.len());
            jobs.extend(panel_jobs);
            labels.extend(zero_shot::job_labels(&p.config, &p.prefix()));
        }
        let Some(done) = pool::run_named(threads, jobs, &labels, None, "the grid")? else {
            return Ok(());
        };
        let mut done = done.into_iter();
        let mut all_rows = Vec::new();
        let mut summaries = Vec::new();
        for (p, n_jobs) in panels.iter().zip(counts) {
            let res = zero_shot::result(done.by_ref().take(n_jobs).collect());
            let (n, k) = (p.size, p.objectives);
            let title = format!("{n}x{n}, {k} objectives");
            print_summary(&title, &res.summary);
            let differences = stats::differences(&res.rows);
            stats::print_differences(&differences);
            summaries.push(GridPanelSummary {
                size: n,
                objectives: k,
                agents: res.summary,
                differences,
            });
            all_rows.extend(res.rows.into_iter().map(|mut r| {
                r.agent = format!("{n}x{n}/{k}obj/{}", r.agent);
                r
            }));
        }
        metrics::write_metrics(&dir.path(folder::METRICS), &all_rows)?;
        let files = Self::figures(dir.root(), c, &all_rows)?;
        let wall = start.elapsed().as_secs_f64();
        dir.write_json(
            folder::SUMMARY,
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

    fn figures(dir: &Path, c: &GridConfig, rows: &[Row]) -> Result<Vec<PathBuf>, Failure> {
        runs::grid_figures(dir, rows, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_take_their_size_settings_and_baselines_keep_the_panels() {
        let c = GridConfig::default();
        let ps = panels(&c);
        assert_eq!(ps.len(), 9);
        for p in &ps {
            let base = &c.panel.train;
            if p.size == 20 {
                assert_eq!(p.config.train.lr, 4e-3);
                assert_eq!(p.config.baseline_train.as_ref(), Some(base));
            } else {
                assert_eq!(&p.config.train, base);
                assert!(p.config.baseline_train.is_none());
            }
        }
        // With no settings by size every panel trains alike (the grid before `by_size`).
        let plain = GridConfig {
            by_size: vec![],
            ..GridConfig::default()
        };
        assert!(
            panels(&plain)
                .iter()
                .all(|p| p.config.train == plain.panel.train && p.config.baseline_train.is_none())
        );
    }
}
