//! An experiment as one thing: the [`Experiment`] trait that `zero-shot`, `grid`, `warm-start`
//! and `linear` implement once (their flags, their configuration, the jobs they split into and
//! how they run), and the three ways every one of them is run through it: directly ([`run`],
//! with `--resume` and `--force`), planned for a cluster ([`plan`]), and one planned job or the
//! merge of all of them ([`stage`]). `main.rs` lists each experiment once.

use std::path::Path;

use burn::tensor::Device;

use crate::run::folder::RunDir;
use crate::run::plan::{self, EngineArgs, PlannedJob, Stage};
use crate::run::settings::{self, CommonArgs, ExperimentConfig};
use crate::{CmdResult, Failure};

/// One experiment of the paper. Its run is its configuration's jobs (each agent, each chunk of
/// baselines; see [`crate::run::jobs`]), run in one process or as separate `job` processes, and
/// the outputs built from all of their rows; both ways give the same files.
pub trait Experiment {
    /// Its flags (`CommonArgs` among them).
    type Args;
    /// Its configuration (its name is the subcommand's and the one `config.json` records).
    type Config: ExperimentConfig;
    /// What the flags give besides the configuration, loaded once (`warm-start --from`: the
    /// agent to start from); `Default` when a planned job runs (it reads what `plan` left).
    type Given: Default;

    /// The flags every experiment shares.
    fn common(a: &Self::Args) -> &CommonArgs;

    /// The configuration from the flags, every input checked, nothing written.
    fn config(a: &Self::Args) -> Result<(Self::Config, Self::Given), Failure>;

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
}

/// Runs the experiment in one process (a new run, `--force`, or `--resume`).
pub fn run<E: Experiment>(a: E::Args) -> CmdResult {
    let (c, given) = E::config(&a)?;
    let (dir, device, threads) = settings::start_run(E::common(&a), E::Config::NAME, &c)?;
    E::run(&c, &dir, &device, threads, given, None)
}

/// `plan <experiment>`: the run folder and its jobs, for `job` and `merge`.
pub fn plan<E: Experiment>(a: E::Args, engines: &EngineArgs) -> CmdResult {
    let (c, given) = E::config(&a)?;
    let (dir, device, threads) = settings::start_run(E::common(&a), E::Config::NAME, &c)?;
    E::before_plan(&c, &dir, &device, threads, given)?;
    let jobs = E::jobs(&c, &dir, &device)?;
    plan::write_plan(&dir, E::Config::NAME, &c, &jobs, engines)
}

/// `job` or `merge` of a planned run of the experiment in `dir`.
pub fn stage<E: Experiment>(dir: &Path, stage: Stage) -> CmdResult {
    plan::run_stage(dir, stage, E::jobs, |c, run, device, only| {
        E::run(c, run, device, 1, E::Given::default(), only)
    })
}
