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

mod agentfile;
mod backend;
mod cmd_agent;
mod cmd_agents;
mod cmd_bench;
mod cmd_compare;
mod cmd_env;
mod cmd_report;
mod cmd_spec;
mod cmd_zero_shot;
mod curves;
mod diag;
mod envs;
mod failure;
mod figures;
mod heatmaps;
mod jobs;
mod metrics;
mod plan;
mod plot;
mod pool;
mod progress;
mod runfs;
mod seeds;
mod settings;
mod specs;
mod stats;
mod tensorboard;
mod training;
mod tsne;
mod world;
mod zero_shot;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use failure::{CmdResult, Failure};

/// Logical specifications of objectives in multi-objective RL: train, evaluate and query agents
/// that take a formula such as `o2 >= 1 & o3` and act on it with no retraining.
#[derive(Parser, Debug)]
#[command(name = "experiments", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Check or evaluate one specification.
    #[command(subcommand)]
    Spec(cmd_spec::SpecCmd),
    /// Generate or verify the shipped spec sets in `assets/specs`.
    #[command(subcommand)]
    Specs(cmd_spec::SpecsCmd),
    /// Draw or dump a navigation environment.
    #[command(subcommand)]
    Env(cmd_env::EnvCmd),
    /// Exact optimum, random-policy value and optimal policy of a spec (dynamic programming).
    Oracle(cmd_env::OracleArgs),
    /// Zero-shot generalisation: logic agents (with / without curriculum) on unseen specs vs
    /// single-spec DQN baselines (the paper's left plot). The main job.
    ZeroShot(cmd_zero_shot::ZeroShotArgs),
    /// Warm start: the curriculum agent fine-tuned on single test specs vs baselines from scratch
    /// (the paper's middle plot).
    WarmStart(cmd_compare::WarmStartArgs),
    /// The logic agent vs a linear Dirichlet-weights agent on the conjunctions of soft objectives,
    /// each scored by both scalarisations (the paper's right plot).
    Linear(cmd_compare::LinearArgs),
    /// The 3x3 grid of sizes (5, 12, 20) x objective counts (2, 4, 6), nine panels.
    Grid(cmd_zero_shot::GridArgs),
    /// Reward maps and greedy policies of given specs beside the oracle's optimal policies.
    Policies(cmd_agent::StudyArgs),
    /// Value maps along the interpolation -o3 → o3, t-SNE of equivalent specs, and value maps of
    /// equivalent specs.
    Encodings(cmd_agent::StudyArgs),
    /// Load a trained agent and give it any spec: its greedy policy and exact score.
    Query(cmd_agent::QueryArgs),
    /// The trained agents shipped in assets/agents: list, export a run's agent, check scores.
    #[command(subcommand)]
    Agents(cmd_agents::AgentsCmd),
    /// Write `report.md` for a run folder: final scores and figures.
    Report(cmd_report::ReportArgs),
    /// Throughput figures: environment steps, oracle solves, spec evaluations, training.
    Bench(cmd_bench::BenchArgs),
    /// Split a run into independent jobs for a cluster: `plan <experiment> [its flags] --out DIR`
    /// writes the run folder's config.json, DIR/jobs.jsonl (one job per line: id, name, command
    /// line) and DIR/commands.txt (for GNU parallel), and with --slurm / --k8s the files of those
    /// engines. Run each job with `job`, then `merge`. A warm-start without --from pretrains its
    /// agent here, in this process, first; `policies` and `encodings` (one pretrained agent) are
    /// not split and run as a single process.
    Plan(PlanArgs),
    /// Run one job of a planned run (a finished job is left as it is, so retries are harmless).
    Job(plan::JobArgs),
    /// Build metrics.csv, summary.json and the figures of a planned run whose jobs are all done:
    /// the same as the single-process run of the experiment gives.
    Merge(plan::MergeArgs),
}

/// `plan`: an experiment and its flags, and the engines to write files for.
#[derive(clap::Args, Debug)]
struct PlanArgs {
    #[command(subcommand)]
    experiment: Planned,
    #[command(flatten)]
    engines: plan::EngineArgs,
}

/// The experiments that `plan` splits into jobs (their flags as when run directly).
#[derive(Subcommand, Debug)]
enum Planned {
    /// Each logic agent and each baseline chunk of each seed is one job.
    ZeroShot(cmd_zero_shot::ZeroShotArgs),
    /// Each job of each panel is one job.
    Grid(cmd_zero_shot::GridArgs),
    /// Each fine-tuned agent and each baseline chunk is one job (the pretraining, when --from is
    /// not given, runs in `plan` itself).
    WarmStart(cmd_compare::WarmStartArgs),
    /// The logic and the linear agent are one job each.
    Linear(cmd_compare::LinearArgs),
}

/// Runs a stage of the planned run in `dir`, by the experiment its config.json records.
fn planned(dir: &std::path::Path, stage: plan::Stage) -> CmdResult {
    match plan::experiment_of(dir)?.as_str() {
        "zero-shot" => cmd_zero_shot::planned(dir, stage),
        "grid" => cmd_zero_shot::planned_grid(dir, stage),
        "warm-start" => cmd_compare::planned_warm_start(dir, stage),
        "linear" => cmd_compare::planned_linear(dir, stage),
        other => Err(Failure::input(format!(
            "error: {} holds a `{other}` run, which is not split into jobs (plan zero-shot, grid, \
             warm-start or linear)",
            dir.display()
        ))),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Spec(c) => cmd_spec::run_spec(c),
        Command::Specs(c) => cmd_spec::run_specs(c),
        Command::Env(c) => cmd_env::run_env(c),
        Command::Oracle(a) => cmd_env::run_oracle(a),
        Command::ZeroShot(a) => cmd_zero_shot::run(a),
        Command::Grid(a) => cmd_zero_shot::run_grid(a),
        Command::WarmStart(a) => cmd_compare::run_warm_start(a),
        Command::Linear(a) => cmd_compare::run_linear(a),
        Command::Policies(a) => cmd_agent::run_policies(a),
        Command::Encodings(a) => cmd_agent::run_encodings(a),
        Command::Query(a) => cmd_agent::run_query(a),
        Command::Agents(c) => cmd_agents::run_agents(c),
        Command::Report(a) => cmd_report::run(a),
        Command::Bench(a) => cmd_bench::run(a),
        Command::Plan(p) => match p.experiment {
            Planned::ZeroShot(a) => cmd_zero_shot::plan(a, &p.engines),
            Planned::Grid(a) => cmd_zero_shot::plan_grid(a, &p.engines),
            Planned::WarmStart(a) => cmd_compare::plan_warm_start(a, &p.engines),
            Planned::Linear(a) => cmd_compare::plan_linear(a, &p.engines),
        },
        Command::Job(a) => planned(&a.dir, plan::Stage::Job(a.index)),
        Command::Merge(a) => planned(&a.dir, plan::Stage::Merge),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            match &f {
                Failure::Input(msg) => eprint!("{}", with_newline(msg)),
                Failure::Other(msg) => eprint!("error: {}", with_newline(msg)),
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
