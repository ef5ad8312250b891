//! `experiments`: every experiment of the paper as a subcommand, plus the language, environment
//! and oracle tools. `experiments --help` lists them; each subcommand's `--help` documents its
//! settings.
//!
//! Exit codes: 0 success, 2 bad input (a spec, a map, a config file, an agent file, a flag), 1
//! any other failure (see [`failure`]).

/// The training loops allocate and free megabyte buffers every update (gradients, activations):
/// glibc's allocator maps and unmaps them, page-faulting on every first touch.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod backend;
mod commands;
mod failure;
mod figures;
mod files;
mod inputs;
mod results;
mod run;
mod server;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use run::experiment::{self, Experiment};
use run::settings::ExperimentConfig;

pub use failure::{CmdResult, Failure};

/// Logical specifications of objectives in multi-objective RL: train, evaluate and query agents
/// that take a formula such as `o2 >= 1 & o3` and act on it with no retraining.
#[derive(Parser, Debug)]
#[command(name = "experiments", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Lists each experiment once: its subcommand (its doc is its help), and the [`Experiment`] that
/// runs it directly, under `plan`, and as `job` / `merge`. Adding an experiment is its file in
/// `commands/` and one line here.
macro_rules! experiments {
    ($($(#[doc = $doc:literal])* $variant:ident => $exp:ty,)*) => {
        /// The experiments of the paper, each run directly or split into jobs by `plan`.
        #[derive(Subcommand, Debug)]
        enum Experiments {
            $($(#[doc = $doc])* $variant(experiment::ExperimentArgs<<$exp as Experiment>::Args>),)*
        }

        impl Experiments {
            /// Runs the experiment in this process.
            fn run(self) -> CmdResult {
                match self {
                    $(Experiments::$variant(a) => experiment::run::<$exp>(a),)*
                }
            }

            /// Writes the experiment's planned run.
            fn plan(self, engines: &run::plan::EngineArgs) -> CmdResult {
                match self {
                    $(Experiments::$variant(a) => experiment::plan::<$exp>(a, engines),)*
                }
            }
        }

        /// The experiments' names, as their config.json records them.
        const EXPERIMENT_NAMES: &[&str] = &[$(<<$exp as Experiment>::Config as ExperimentConfig>::NAME,)*];

        /// Redraws the figures of the run in `dir` of the experiment `name` (its config.json's
        /// `config` is `config`); `None` if no experiment has that name.
        fn replot(
            name: &str,
            dir: &std::path::Path,
            config: serde_json::Value,
        ) -> Option<Result<Vec<std::path::PathBuf>, Failure>> {
            $(if name == <<$exp as Experiment>::Config as ExperimentConfig>::NAME {
                return Some(experiment::replot::<$exp>(dir, config));
            })*
            None
        }

        /// Runs a stage of the planned run in `dir`, by the experiment its config.json records.
        fn planned(dir: &std::path::Path, stage: run::plan::Stage) -> CmdResult {
            let name = run::plan::experiment_of(dir)?;
            $(if name == <<$exp as Experiment>::Config as ExperimentConfig>::NAME {
                return experiment::stage::<$exp>(dir, stage);
            })*
            Err(Failure::input(format!(
                "error: {} holds a `{name}` run, which is not split into jobs (plan zero-shot, \
                 grid, warm-start or linear)",
                dir.display()
            )))
        }
    };
}

experiments! {
    /// Zero-shot generalisation: logic agents (with / without curriculum) on unseen specs vs
    /// single-spec DQN baselines (the paper's left plot). The main job.
    ZeroShot => commands::zero_shot::ZeroShot,
    /// Warm start: the curriculum agent fine-tuned on single test specs (or a `--from` sf-gpi
    /// agent given each spec as one more policy) vs baselines from scratch (the paper's middle
    /// plot).
    WarmStart => commands::compare::WarmStart,
    /// The logic agent vs a linear Dirichlet-weights agent on the conjunctions of soft objectives,
    /// each scored by both scalarisations (the paper's right plot).
    Linear => commands::compare::Linear,
    /// The 3x3 grid of sizes (5, 12, 20) x objective counts (2, 4, 6), nine panels.
    Grid => commands::zero_shot::Grid,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Check or evaluate one specification.
    #[command(subcommand)]
    Spec(commands::spec::SpecCmd),
    /// Generate or verify the shipped spec sets in `assets/specs`.
    #[command(subcommand)]
    Specs(commands::spec::SpecsCmd),
    /// Draw or dump a navigation environment.
    #[command(subcommand)]
    Env(commands::env::EnvCmd),
    /// Exact optimum, random-policy value and optimal policy of a spec (dynamic programming).
    Oracle(commands::env::OracleArgs),
    #[command(flatten)]
    Experiment(Experiments),
    /// Reward maps and greedy policies of given specs beside the oracle's optimal policies.
    Policies(commands::agent::StudyArgs),
    /// Value maps along the interpolation -o3 → o3, t-SNE of equivalent specs, and value maps of
    /// equivalent specs.
    Encodings(commands::agent::StudyArgs),
    /// Load a trained agent and give it any spec: its greedy policy and exact score.
    Query(commands::agent::QueryArgs),
    /// The trained agents shipped in assets/agents: list, export a run's agent, check scores.
    #[command(subcommand)]
    Agents(commands::agents::AgentsCmd),
    /// Write `report.md` for a run folder: final scores and figures.
    Report(commands::report::ReportArgs),
    /// Throughput figures: environment steps, oracle solves, spec evaluations, training.
    Bench(commands::bench::BenchArgs),
    /// The playground: a web page to type a spec and see the agent's policy beside the optimal
    /// one, with exact scores, and its JSON API (`--port 0`: any free port).
    Serve(commands::serve::ServeArgs),
    /// Split a run into independent jobs for a cluster: `plan <experiment> [its flags] --out DIR`
    /// writes the run folder's config.json, DIR/jobs.jsonl (one job per line: id, name, command
    /// line) and DIR/commands.txt (for GNU parallel), and with --slurm / --k8s the files of those
    /// engines. Each logic agent, each fine-tuned agent and each chunk of baselines (of each seed,
    /// of each grid panel) is one job. Run each job with `job`, then `merge`. A warm-start
    /// without --from pretrains its agent here, in this process, first; `policies` and
    /// `encodings` (one pretrained agent) are not split and run as a single process.
    Plan(PlanArgs),
    /// Run one job of a planned run (a finished job is left as it is, so retries are harmless).
    Job(run::plan::JobArgs),
    /// Build metrics.csv, summary.json and the figures of a planned run whose jobs are all done:
    /// the same as the single-process run of the experiment gives.
    Merge(run::plan::MergeArgs),
}

/// `plan`: an experiment and its flags, and the engines to write files for.
#[derive(clap::Args, Debug)]
struct PlanArgs {
    #[command(subcommand)]
    experiment: Experiments,
    #[command(flatten)]
    engines: run::plan::EngineArgs,
}

/// A reader that closed our stdout early (`experiments env dump | head`) ends the command
/// quietly, as for other Unix tools (exit 141, the code of death by SIGPIPE), instead of the
/// panic `println!` raises on a broken pipe.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or_default();
        if text.starts_with("failed printing to stdout") && text.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    quiet_on_broken_pipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Spec(c) => commands::spec::run_spec(c),
        Command::Specs(c) => commands::spec::run_specs(c),
        Command::Env(c) => commands::env::run_env(c),
        Command::Oracle(a) => commands::env::run_oracle(a),
        Command::Experiment(e) => e.run(),
        Command::Policies(a) => commands::agent::run_policies(a),
        Command::Encodings(a) => commands::agent::run_encodings(a),
        Command::Query(a) => commands::agent::run_query(a),
        Command::Agents(c) => commands::agents::run_agents(c),
        Command::Report(a) => commands::report::run(
            a,
            &commands::report::Experiments {
                names: EXPERIMENT_NAMES,
                replot,
            },
        ),
        Command::Bench(a) => commands::bench::run(a),
        Command::Serve(a) => commands::serve::run(a),
        Command::Plan(p) => p
            .engines
            .check()
            .and_then(|()| p.experiment.plan(&p.engines)),
        Command::Job(a) => planned(&a.dir, run::plan::Stage::Job(a.index)),
        Command::Merge(a) => planned(&a.dir, run::plan::Stage::Merge),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            match &f {
                Failure::Input(msg) => eprint!("{}", with_newline(msg)),
                Failure::Other(msg) => eprint!("error: {}", with_newline(msg)),
                Failure::Finished(msg) => print!("{}", with_newline(msg)),
            }
            ExitCode::from(f.exit_code())
        }
    }
}

fn with_newline(s: &str) -> String {
    if s.ends_with('\n') {
        s.to_string()
    } else {
        format!("{s}\n")
    }
}
