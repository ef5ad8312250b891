//! An experiment as one thing: the [`Experiment`] trait that `zero-shot`, `grid`, `warm-start`
//! and `linear` implement once (their flags, their configuration, the jobs they split into, how
//! they run and the figures they draw), and the ways every one of them is run through it:
//! directly ([`run`], with `--resume` and `--force`), planned for a cluster ([`plan`]), one
//! planned job or the merge of all of them ([`stage`]), and its figures redrawn ([`replot`]).
//! `main.rs` lists each experiment once.

use std::path::{Path, PathBuf};

use burn::tensor::Device;

use crate::results::metrics::{self, Row};
use crate::run::folder::{self, RunDir};
use crate::run::plan::{self, EngineArgs, PlannedJob, Stage};
use crate::run::settings::{self, CommonArgs, ExperimentConfig};
use crate::{CmdResult, Failure};

/// The flags of an experiment's subcommand: those every experiment shares, then its own.
#[derive(clap::Args, Debug)]
pub struct ExperimentArgs<A: clap::Args> {
    #[command(flatten)]
    pub common: CommonArgs,
    #[command(flatten)]
    pub own: A,
}

/// Sets a configuration field to a flag's value when the flag is given, and leaves it otherwise
/// (an optional field takes the value as `Some`).
pub fn flag<T: Clone, S: From<T>>(field: &mut S, value: &Option<T>) {
    if let Some(v) = value {
        *field = S::from(v.clone());
    }
}

/// One experiment of the paper. Its run is its configuration's jobs (each agent, each chunk of
/// baselines; see [`crate::run::folder::JobDir`]), run in one process or as separate `job` processes, and
/// the outputs built from all of their rows; both ways give the same files.
pub trait Experiment {
    /// Its own flags (the common ones come with them in [`ExperimentArgs`]).
    type Args: clap::Args;
    /// Its configuration (its name is the subcommand's and the one `config.json` records).
    type Config: ExperimentConfig;
    /// What the configuration gives besides itself, loaded once (`warm-start --from`: the agent
    /// to start from); `Default` when a planned job runs (it reads what `plan` left).
    type Given: Default;

    /// Copies its own flags that are given into the configuration (over the defaults or
    /// `--quick`, the `--config` file, `--seed` and `--steps`; before the checks).
    fn apply_flags(a: &Self::Args, c: &mut Self::Config);

    /// Checks the inputs of a valid configuration that its own checks do not read (the world,
    /// the spec set, an agent file), so that they fail before the run folder is written, and
    /// loads what it gives.
    fn given(c: &Self::Config) -> Result<Self::Given, Failure>;

    /// What `plan` does itself before its jobs exist (`warm-start` pretrains the agent to start
    /// from when `from` is not given); nothing by default.
    fn before_plan(
        _c: &Self::Config,
        _dir: &RunDir,
        _device: &Device,
        _threads: usize,
        _given: Self::Given,
    ) -> CmdResult {
        Ok(())
    }

    /// The independent jobs of a run of `c` in `dir`, in their order.
    fn jobs(c: &Self::Config, dir: &RunDir, device: &Device) -> Result<Vec<PlannedJob>, Failure>;

    /// The run into `dir` (whose `config.json` is written), on `threads` worker threads; with
    /// `only`, its one job. Finished jobs are read back, unfinished ones continue from their
    /// saved state: with every job done this builds the outputs (metrics, summary, figures).
    fn run(
        c: &Self::Config,
        dir: &RunDir,
        device: &Device,
        threads: usize,
        given: Self::Given,
        only: Option<usize>,
    ) -> CmdResult;

    /// Its figures drawn again into the run folder `dir` from the run's rows (`report
    /// --replot`, with this version's plotting), as the run drew them; returns the files.
    fn figures(dir: &Path, c: &Self::Config, rows: &[Row]) -> Result<Vec<PathBuf>, Failure>;
}

/// The configuration from the flags, every input checked, nothing written.
fn config<E: Experiment>(a: &ExperimentArgs<E::Args>) -> Result<(E::Config, E::Given), Failure> {
    let c = settings::resolve_with(&a.common, |c| E::apply_flags(&a.own, c))?;
    let given = E::given(&c)?;
    Ok((c, given))
}

/// Runs the experiment in one process (a new run, `--force`, or `--resume`).
pub fn run<E: Experiment>(a: ExperimentArgs<E::Args>) -> CmdResult {
    let (c, given) = config::<E>(&a)?;
    let (dir, device, threads) = settings::start_run(&a.common, E::Config::NAME, &c)?;
    E::run(&c, &dir, &device, threads, given, None)
}

/// `plan <experiment>`: the run folder and its jobs, for `job` and `merge`.
pub fn plan<E: Experiment>(a: ExperimentArgs<E::Args>, engines: &EngineArgs) -> CmdResult {
    let (c, given) = config::<E>(&a)?;
    let (dir, device, threads) = settings::start_run(&a.common, E::Config::NAME, &c)?;
    E::before_plan(&c, &dir, &device, threads, given)?;
    let jobs = E::jobs(&c, &dir, &device)?;
    plan::write_plan(&dir, E::Config::NAME, &c, &jobs, engines)
}

/// `report --replot` of a run of the experiment in `dir`: `config` (the configuration its
/// `config.json` records) read as the experiment's, its `metrics.csv` read, its figures redrawn.
pub fn replot<E: Experiment>(
    dir: &Path,
    config: serde_json::Value,
) -> Result<Vec<PathBuf>, Failure> {
    let c: E::Config = serde_json::from_value(config).map_err(|e| {
        Failure::input(format!(
            "error: {}: `config` is not a {} configuration: {e}",
            dir.join(folder::CONFIG).display(),
            E::Config::NAME
        ))
    })?;
    let rows = metrics::read_metrics(&dir.join(folder::METRICS))?;
    E::figures(dir, &c, &rows)
}

/// `job` or `merge` of a planned run of the experiment in `dir`.
pub fn stage<E: Experiment>(dir: &Path, stage: Stage) -> CmdResult {
    plan::run_stage(dir, stage, E::jobs, |c, run, device, only| {
        E::run(c, run, device, 1, E::Given::default(), only)
    })
}
