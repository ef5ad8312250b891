//! `agents list`, `agents export`, `agents check` and `agents score`: the trained agents shipped in
//! `assets/agents/` (`<name>.ckpt`, model-only agent files) and their manifest `agents.json`,
//! which records each agent's world, training steps and exact scores on a few test specs.

use std::path::PathBuf;

use burn::tensor::Device;
use clap::{Args, Subcommand};
use morl_env::MoEnv;
use serde::{Deserialize, Serialize};
use spec_lang::Spec;

use crate::agentfile::{self, LoadedAgent};
use crate::{CmdResult, Failure, backend, runfs, specs, stats};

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
    /// Score an agent (a file or a shipped name) exactly on specs: the first test specs of a
    /// shipped set (tenths, or hundredths with --constant-steps 100), or a spec file.
    Score(ScoreArgs),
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
fn score(ag: &LoadedAgent, specs: &[Spec], device: &Device) -> Result<Vec<Scored>, Failure> {
    let (recs, _) = agentfile::exact_scores(ag, specs, 0, 0, device)?;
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
    let ag = agentfile::load(&a.agent, &device)?;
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
    let scored = score(&ag, &chosen, &device)?;
    let mut sorted: Vec<f64> = scored.iter().map(|s| s.normalised).collect();
    sorted.sort_by(f64::total_cmp);
    let mean = stats::mean(sorted.iter().copied());
    let median = stats::quantile(&sorted, 0.5);
    let iqm = stats::iqm(&sorted);
    let below = sorted.iter().filter(|&&v| v < 0.5).count();
    if let Some(path) = &a.csv {
        let mut csv = runfs::Csv::new(&["spec", "exact", "normalised"]);
        for s in &scored {
            csv.push(vec![
                s.spec.clone(),
                runfs::f(s.exact),
                runfs::f(s.normalised),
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
    let (_, test) = specs::load_spec_set(ag.meta.objectives, a.constant_steps)?;
    let specs: Vec<Spec> = test.into_iter().take(a.specs).collect();
    let scores = score(&ag, &specs, &device)?;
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
        constant_steps: a.constant_steps,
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
        for (now, was) in score(&ag, &specs, &device)?.iter().zip(&e.test_specs) {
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
