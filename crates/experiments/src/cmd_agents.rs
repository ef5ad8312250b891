//! `agents list`, `agents export` and `agents check`: the trained agents shipped in
//! `assets/agents/` (`<name>.ckpt`, model-only agent files) and their manifest `agents.json`,
//! which records each agent's world, training steps and exact scores on a few test specs.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use morl_env::MoEnv;
use serde::{Deserialize, Serialize};
use spec_lang::Spec;

use crate::agentfile::{self, LoadedAgent};
use crate::{CmdResult, Failure, backend, runfs, specs};

/// The shipped agents.
#[derive(Subcommand, Debug)]
pub enum AgentsCmd {
    /// List the shipped agents: world, steps, size and recorded test scores.
    List,
    /// Copy a trained agent into assets/agents as `<name>.ckpt`, model only (no optimiser, target
    /// network or replay), and record its exact scores on the first test specs in agents.json.
    Export(ExportArgs),
    /// Score every shipped agent again on its recorded specs; fails if a score differs.
    Check,
}

/// `agents export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The agent file to ship (e.g. `runs/zero-shot/checkpoints/curriculum.ckpt`).
    pub agent: PathBuf,
    /// Its short name, `<N>x<N>-o<k>` for a navigation grid (`12x12-o3`), or the world's name.
    #[arg(long)]
    pub name: String,
    /// How many of the shipped test specs (the first ones) to score and record.
    #[arg(long, default_value_t = 5)]
    pub specs: usize,
    /// The run's final mean normalised score over its test specs, recorded beside the agent.
    #[arg(long)]
    pub test_mean: Option<f64>,
}

/// One spec's recorded exact score.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Scored {
    spec: String,
    exact: f64,
    normalised: f64,
}

/// One shipped agent in `agents.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    name: String,
    env: String,
    objectives: usize,
    label: String,
    steps: usize,
    seed: u64,
    bytes: u64,
    /// The run's final mean normalised score over its test specs, if given at export.
    test_mean: Option<f64>,
    /// Exact scores on the first shipped test specs.
    test_specs: Vec<Scored>,
}

/// `agents.json`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    agents: Vec<Entry>,
}

/// Scores recorded and recomputed must agree to this (the same code; only the CPU's kernels may
/// round differently).
const TOLERANCE: f64 = 1e-6;

fn manifest_path() -> PathBuf {
    agentfile::shipped_dir().join("agents.json")
}

fn read_manifest() -> Result<Manifest, Failure> {
    let path = manifest_path();
    if !path.exists() {
        return Ok(Manifest::default());
    }
    let text = runfs::read_text(&path)?;
    serde_json::from_str(&text)
        .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))
}

/// Exact scores of `ag` on `specs`.
fn score(ag: &LoadedAgent, specs: &[Spec]) -> Result<Vec<Scored>, Failure> {
    let (device, _) = backend::device().map_err(Failure::other)?;
    let (recs, _) = agentfile::exact_scores(ag, specs, 0, 0, &device)?;
    Ok(recs
        .into_iter()
        .map(|r| Scored {
            spec: r.spec,
            exact: r.exact,
            normalised: r.normalised,
        })
        .collect())
}

/// Runs `agents`.
pub fn run_agents(c: AgentsCmd) -> CmdResult {
    match c {
        AgentsCmd::List => list(),
        AgentsCmd::Export(a) => export(a),
        AgentsCmd::Check => check(),
    }
}

fn list() -> CmdResult {
    let m = read_manifest()?;
    println!(
        "{:<20} {:<20} {:>4} {:>8} {:>9} {:>9}",
        "name", "world", "obj", "steps", "size", "test mean"
    );
    for e in &m.agents {
        println!(
            "{:<20} {:<20} {:>4} {:>8} {:>8.1}M {:>9}",
            e.name,
            e.env,
            e.objectives,
            e.steps,
            e.bytes as f64 / 1e6,
            e.test_mean.map_or("-".into(), |v| format!("{v:.3}"))
        );
    }
    for name in agentfile::shipped_names() {
        if !m.agents.iter().any(|e| e.name == name) {
            println!("{name:<20} (not in agents.json)");
        }
    }
    Ok(())
}

fn export(a: ExportArgs) -> CmdResult {
    let name_ok = !a.name.is_empty()
        && a.name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if !name_ok {
        return Err(Failure::input(format!(
            "error: --name `{}`: use letters, digits, `-` and `_` only",
            a.name
        )));
    }
    if !(1..=100).contains(&a.specs) {
        return Err(Failure::input("error: --specs must be in 1..=100"));
    }
    let (device, _) = backend::device().map_err(Failure::other)?;
    let path = agentfile::resolve(&a.agent)?;
    let ag = agentfile::load(&path, &device)?;
    let bytes = std::fs::read(&path)
        .map_err(|e| Failure::input(format!("error: cannot read {}: {e}", path.display())))?;
    let (meta, ck) = agent::agentfile::from_bytes(&bytes)?;
    let (_, test) = specs::load_spec_set(ag.meta.objectives)?;
    let specs: Vec<Spec> = test.into_iter().take(a.specs).collect();
    let scores = score(&ag, &specs)?;
    let mut m = read_manifest()?;
    let out = agentfile::shipped_dir().join(format!("{}.ckpt", a.name));
    agentfile::save(&out, &meta, &agent::agentfile::slim(&ck))?;
    let size = std::fs::metadata(&out).map(|m| m.len()).unwrap_or(0);
    let entry = Entry {
        name: a.name.clone(),
        env: ag.env.name(),
        objectives: ag.meta.objectives,
        label: ag.meta.label.clone(),
        steps: ag.meta.step,
        seed: ag.config.seed,
        bytes: size,
        test_mean: a.test_mean,
        test_specs: scores,
    };
    m.agents.retain(|e| e.name != a.name);
    m.agents.push(entry);
    m.agents.sort_by(|x, y| x.name.cmp(&y.name));
    runfs::write_json(&manifest_path(), &m)
        .map_err(|e| Failure::other(format!("cannot write {}: {e}", manifest_path().display())))?;
    println!("wrote {} ({:.1} MB)", out.display(), size as f64 / 1e6);
    Ok(())
}

fn check() -> CmdResult {
    let m = read_manifest()?;
    let (device, _) = backend::device().map_err(Failure::other)?;
    let mut bad = Vec::new();
    for e in &m.agents {
        let ag = agentfile::load(
            &agentfile::shipped_dir().join(format!("{}.ckpt", e.name)),
            &device,
        )?;
        let specs: Vec<Spec> = e
            .test_specs
            .iter()
            .map(|s| specs::parse_spec(&s.spec, Some(e.objectives)))
            .collect::<Result<_, _>>()?;
        for (now, was) in score(&ag, &specs)?.iter().zip(&e.test_specs) {
            let ok = (now.normalised - was.normalised).abs() <= TOLERANCE
                && (now.exact - was.exact).abs() <= TOLERANCE;
            println!(
                "{:<14} {:<40} normalised {:.4} (recorded {:.4}) {}",
                e.name,
                was.spec,
                now.normalised,
                was.normalised,
                if ok { "ok" } else { "DIFFERS" }
            );
            if !ok {
                bad.push(format!("{} on {}", e.name, was.spec));
            }
        }
    }
    if bad.is_empty() {
        Ok(())
    } else {
        Err(Failure::other(format!(
            "shipped agents score differently from agents.json: {}",
            bad.join("; ")
        )))
    }
}
