//! `agents list`, `agents export`, `agents check` and `agents score`: the trained agents shipped in
//! `assets/agents/` (`<name>.ckpt`, model-only agent files) and their manifest `agents.json`,
//! which records each agent's world, training steps and exact scores on a few test specs.

use std::path::{Path, PathBuf};

use agent::query::QueryAgent;
use clap::{Args, Subcommand};
use morl_env::MoEnv;
use serde::{Deserialize, Serialize};
use spec_lang::Spec;

use crate::inputs::agentfile;
use crate::inputs::specs;
use crate::results::stats;
use crate::{CmdResult, Failure, backend, files};

/// The shipped agents.
#[derive(Subcommand, Debug)]
pub enum AgentsCmd {
    /// List the shipped agents: world, steps, size and recorded test scores.
    List,
    /// Copy a trained agent into assets/agents as `<name>.ckpt`, model only (no optimiser, target
    /// network or replay), and record its exact scores on the first test specs in agents.json.
    Export(ExportArgs),
    /// Score every shipped agent again on its recorded specs; fails if a score differs or an
    /// agent cannot be read (every agent is checked, and every problem listed).
    Check(CheckArgs),
    /// Score an agent (a file or a shipped name) exactly on specs: the first test specs of a
    /// shipped set (tenths, or hundredths with --constant-steps 100), or a spec file.
    Score(ScoreArgs),
}

/// `agents check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// The folder of agents and their `agents.json` (default: the shipped `assets/agents/`).
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
}

/// `agents score`.
#[derive(Args, Debug)]
pub struct ScoreArgs {
    /// The agent: an agent file or the name of a shipped agent.
    #[arg(long_help = agentfile::agent_help())]
    pub agent: PathBuf,
    /// A spec file (one spec per line, `#` comments) instead of a shipped test split.
    #[arg(long)]
    pub specs: Option<PathBuf>,
    /// The shipped test split whose constants are k / N (10: tenths; 100: hundredths).
    #[arg(long, default_value_t = specs::TENTHS, conflicts_with = "specs")]
    pub constant_steps: u32,
    /// Score the first this many specs.
    #[arg(long, default_value_t = 100)]
    pub count: usize,
    /// Also write each spec's scores to this CSV file (spec, exact, normalised).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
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
    /// The shipped test split those specs come from: constants k / N (10: tenths; 100:
    /// hundredths, for an agent trained on them).
    #[arg(long, default_value_t = specs::TENTHS)]
    pub constant_steps: u32,
    /// The run's final mean normalised score over its test specs, recorded beside the agent
    /// (a normalised score: at most 1).
    #[arg(long)]
    pub test_mean: Option<f64>,
    /// The folder to write `<name>.ckpt` and `agents.json` into. Default: `assets/agents/` of
    /// the checkout the current directory is in (an error outside a checkout).
    #[arg(long)]
    pub to: Option<PathBuf>,
    /// Replace an agent of the same name in that folder (refused without it).
    #[arg(long)]
    pub replace: bool,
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
    /// The test split `test_specs` come from: constants k / N (absent: tenths).
    #[serde(default = "tenths", skip_serializing_if = "specs::is_tenths")]
    constant_steps: u32,
    /// Exact scores on the first shipped test specs.
    test_specs: Vec<Scored>,
}

fn tenths() -> u32 {
    specs::TENTHS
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

/// The manifest of the agents in `dir`.
fn manifest_path(dir: &Path) -> PathBuf {
    dir.join("agents.json")
}

/// The manifest of the agents in `dir` (empty when it has none yet).
fn read_manifest(dir: &Path) -> Result<Manifest, Failure> {
    let path = manifest_path(dir);
    if !path.exists() {
        return Ok(Manifest::default());
    }
    let text = files::read_text(&path)?;
    serde_json::from_str(&text)
        .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))
}

/// Exact scores of an agent on `specs`.
fn score(q: &QueryAgent, specs: &[Spec]) -> Result<Vec<Scored>, Failure> {
    let (recs, _) = q.scores(specs, 0, 0)?;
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
        AgentsCmd::Check(a) => check(&a.dir.unwrap_or_else(agentfile::shipped_dir)),
        AgentsCmd::Score(a) => score_cmd(a),
    }
}

fn score_cmd(a: ScoreArgs) -> CmdResult {
    if !(1..=specs::MAX_SCORED).contains(&a.count) {
        return Err(Failure::input(format!(
            "error: --count {}: between 1 and {}",
            a.count,
            specs::MAX_SCORED
        )));
    }
    let (device, _) = backend::device().map_err(Failure::other)?;
    let q = QueryAgent::new(agentfile::load_any(&a.agent, &device)?, device)?;
    let ag = q.agent();
    let k = ag.meta.objectives;
    let (from, all) = match &a.specs {
        Some(path) => (path.display().to_string(), specs::read_spec_file(path, k)?),
        None => {
            let name = specs::SpecSetDef::find(k, a.constant_steps)
                .map(|d| d.file_name("test"))
                .unwrap_or_default();
            (name, specs::load_spec_set(k, a.constant_steps)?.1)
        }
    };
    let chosen: Vec<Spec> = all.into_iter().take(a.count).collect();
    if chosen.is_empty() {
        return Err(Failure::input(format!("error: {from} holds no specs")));
    }
    let scored = score(&q, &chosen)?;
    let mut sorted: Vec<f64> = scored.iter().map(|s| s.normalised).collect();
    sorted.sort_by(f64::total_cmp);
    let mean = stats::mean(sorted.iter().copied());
    let median = stats::quantile(&sorted, 0.5);
    let iqm = stats::iqm(&sorted);
    let below = sorted.iter().filter(|&&v| v < 0.5).count();
    if let Some(path) = &a.csv {
        let mut csv = files::Csv::new(&["spec", "exact", "normalised"]);
        for s in &scored {
            csv.push(vec![
                s.spec.clone(),
                files::f(s.exact),
                files::f(s.normalised),
            ]);
        }
        csv.write(path)?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "agent": a.agent.display().to_string(),
                "env": ag.env.name(),
                "specs": from,
                "count": scored.len(),
                "mean": mean,
                "median": median,
                "iqm": iqm,
                "min": sorted[0],
                "below_half": below,
                "scores": scored,
            })
        );
    } else {
        println!(
            "{} on the first {} specs of {from} ({}): normalised mean {mean:.4}, median {median:.4}, IQM {iqm:.4}, min {:.4}, {below} below 0.5",
            a.agent.display(),
            scored.len(),
            ag.env.name(),
            sorted[0]
        );
    }
    Ok(())
}

fn list() -> CmdResult {
    let m = read_manifest(&agentfile::shipped_dir())?;
    println!(
        "{:<20} {:<20} {:>4} {:>8} {:>9} {:>9}",
        "name", "world", "obj", "steps", "size", "test mean"
    );
    for e in &m.agents {
        println!(
            "{:<20} {:<20} {:>4} {:>8} {:>9} {:>9}",
            e.name,
            e.env,
            e.objectives,
            e.steps,
            size_text(e.bytes),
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
    if let Some(v) = a.test_mean.filter(|v| !(v.is_finite() && *v <= 1.0)) {
        return Err(Failure::input(format!(
            "error: --test-mean {v}: a mean normalised score, at most 1 (1 is optimal)"
        )));
    }
    let dir = match &a.to {
        Some(d) => d.clone(),
        None => checkout_agents_dir()?,
    };
    let mut m = read_manifest(&dir)?;
    let out = dir.join(format!("{}.ckpt", a.name));
    if !a.replace && (out.exists() || m.agents.iter().any(|e| e.name == a.name)) {
        return Err(Failure::input(format!(
            "error: --name {}: {} already holds an agent of that name; give --replace to replace \
             it, or another --name",
            a.name,
            dir.display()
        )));
    }
    let (device, _) = backend::device().map_err(Failure::other)?;
    let path = agentfile::resolve(&a.agent)?;
    // Read once and slimmed; what is loaded (every check, its errors naming the file) and scored
    // is the agent as written (a successor-feature model rebuilt from its compact form). Bytes
    // that do not slim go to the loader as they are, which says what is wrong with them.
    let written = std::fs::read(&path).map(|bytes| {
        agent::agentfile::from_bytes(&bytes)
            .and_then(|(meta, ck)| agent::agentfile::to_bytes(&meta, &agent::agentfile::slim(&ck)?))
            .unwrap_or(bytes)
    });
    let kept = written.as_ref().ok().cloned();
    let loaded = agent::agentfile::load_read(&path, written, &device)?;
    let written = kept.expect("the loader read it");
    let q = QueryAgent::new(loaded, device)?;
    let ag = q.agent();
    let (_, test) = specs::load_spec_set(ag.meta.objectives, a.constant_steps)?;
    let specs: Vec<Spec> = test.into_iter().take(a.specs).collect();
    let scores = score(&q, &specs)?;
    std::fs::create_dir_all(&dir).map_err(|e| files::io_failure("create", &dir, &e))?;
    files::write_file(&out, &written)?;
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
        constant_steps: a.constant_steps,
        test_specs: scores,
    };
    m.agents.retain(|e| e.name != a.name);
    m.agents.push(entry);
    m.agents.sort_by(|x, y| x.name.cmp(&y.name));
    let manifest = manifest_path(&dir);
    files::write_json(&manifest, &m)
        .map_err(|e| Failure::other(format!("cannot write {}: {e}", manifest.display())))?;
    println!("wrote {} ({})", out.display(), size_text(size));
    Ok(())
}

/// A file size in words: megabytes to one decimal, or kilobytes below one megabyte (a compact
/// successor-feature agent is a few kilobytes).
fn size_text(bytes: u64) -> String {
    if bytes >= 1_000_000 {
        format!("{:.1} MB", bytes as f64 / 1e6)
    } else {
        format!("{:.0} kB", bytes as f64 / 1e3)
    }
}

/// `assets/agents/` of the checkout the current directory is in: the nearest folder upwards
/// that holds `Cargo.toml` and `assets/agents/`.
fn checkout_agents_dir() -> Result<PathBuf, Failure> {
    let cwd = std::env::current_dir().map_err(|e| Failure::other(format!("current dir: {e}")))?;
    cwd.ancestors()
        .find(|d| d.join("Cargo.toml").is_file() && d.join("assets").join("agents").is_dir())
        .map(|d| d.join("assets").join("agents"))
        .ok_or_else(|| {
            Failure::input(format!(
                "error: {} is not inside a morl-logic checkout (no Cargo.toml beside \
                 assets/agents/ here or above): give the folder to export into with --to DIR",
                cwd.display()
            ))
        })
}

fn check(dir: &Path) -> CmdResult {
    let m = read_manifest(dir)?;
    let (device, _) = backend::device().map_err(Failure::other)?;
    let mut differ = Vec::new();
    let mut unreadable = Vec::new();
    for e in &m.agents {
        // One agent that cannot be read or scored is reported, and the others still checked.
        let scored =
            agentfile::load_any(&dir.join(format!("{}.ckpt", e.name)), &device).and_then(|ag| {
                let specs: Vec<Spec> = e
                    .test_specs
                    .iter()
                    .map(|s| specs::parse_spec(&s.spec, Some(e.objectives)))
                    .collect::<Result<_, _>>()?;
                score(&QueryAgent::new(ag, device.clone())?, &specs)
            });
        let scored = match scored {
            Ok(s) => s,
            Err(f) => {
                let why = f.message().trim().to_string();
                println!("{:<14} cannot be checked: {why}", e.name);
                unreadable.push(format!("{}: {why}", e.name));
                continue;
            }
        };
        for (now, was) in scored.iter().zip(&e.test_specs) {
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
                differ.push(format!("{} on {}", e.name, was.spec));
            }
        }
    }
    let mut problems = Vec::new();
    if !unreadable.is_empty() {
        problems.push(format!(
            "{} of {} agents cannot be checked ({})",
            unreadable.len(),
            m.agents.len(),
            unreadable.join("; ")
        ));
    }
    if !differ.is_empty() {
        problems.push(format!(
            "agents score differently from agents.json: {}",
            differ.join("; ")
        ));
    }
    match (problems.is_empty(), unreadable.is_empty()) {
        (true, _) => Ok(()),
        // A corrupt or foreign agent file is bad input; a changed score is another failure.
        (false, false) => Err(Failure::input(format!("error: {}", problems.join("\n")))),
        (false, true) => Err(Failure::other(problems.join("\n"))),
    }
}
