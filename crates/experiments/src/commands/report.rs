//! `report`: reads a run folder and writes `report.md` with its configuration, a table of final
//! scores (recomputed from `metrics.csv`) and its figures; `--replot` first redraws the score
//! curves from `metrics.csv`.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::results::metrics;
use crate::results::stats;
use crate::run::folder;
use crate::{CmdResult, Failure, files};

/// `report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The run folder (holding `config.json`, `metrics.csv`, figures).
    pub dir: PathBuf,
    /// First redraw the run's score curves from its `metrics.csv` with this version's plotting
    /// (`zero-shot`, `grid`, `warm-start` and `linear` runs), replacing the figures it holds.
    #[arg(long)]
    pub replot: bool,
}

/// What `report` knows of the experiments (`main.rs`'s list): their names, and how each redraws
/// its figures from a run folder (`None`: no experiment of that name).
pub struct Experiments {
    /// The experiments' names, as a run's `config.json` records them.
    pub names: &'static [&'static str],
    /// Redraws the figures of a run of the named experiment from its `config` and rows.
    #[expect(
        clippy::type_complexity,
        reason = "the dispatch's signature is its whole contract; an alias would hide it"
    )]
    pub replot: fn(&str, &Path, serde_json::Value) -> Option<Result<Vec<PathBuf>, Failure>>,
}

/// Runs `report`.
pub fn run(a: ReportArgs, experiments: &Experiments) -> CmdResult {
    // Every input (config.json, each metrics file) is read and checked before anything is
    // written: a bad row fails here, before `--replot` could redraw figures from it.
    render(&a.dir, experiments)?;
    if a.replot {
        for f in replot(&a.dir, experiments)? {
            println!("wrote {}", f.display());
        }
    }
    let text = render(&a.dir, experiments)?;
    let path = a.dir.join(folder::REPORT);
    files::write_file(&path, text.as_bytes())?;
    if !a.dir.join(folder::SUMMARY).is_file() {
        println!(
            "note: the run is incomplete (no summary.json: it stopped, or is still running); the report shows what it wrote"
        );
    }
    println!("wrote {}", path.display());
    Ok(())
}

fn read_json(path: &Path) -> Result<serde_json::Value, Failure> {
    let text = files::read_text(path)?;
    serde_json::from_str(&text)
        .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))
}

fn not_a_run(dir: &Path) -> Failure {
    Failure::input(format!("error: {} is not a run folder", dir.display()))
}

/// Redraws a run's figures from its `metrics.csv` and `config.json` (and, for `warm-start` and
/// `linear`, the title kept in `summary.json`), as its experiment draws them. Returns the files
/// written.
pub fn replot(dir: &Path, experiments: &Experiments) -> Result<Vec<PathBuf>, Failure> {
    if !dir.is_dir() {
        return Err(not_a_run(dir));
    }
    let config_path = dir.join(folder::CONFIG);
    let config = read_json(&config_path)?;
    let experiment = config
        .get("experiment")
        .and_then(|v| v.as_str())
        .unwrap_or("");
    let inner = config.get("config").cloned().unwrap_or_default();
    (experiments.replot)(experiment, dir, inner).unwrap_or_else(|| {
        Err(Failure::input(format!(
            "error: {}: --replot redraws the runs of {}, not `{experiment}` (its figures are \
             not drawn from metrics.csv)",
            config_path.display(),
            experiments.names.join(", ")
        )))
    })
}

/// The report's Markdown for a run folder.
pub fn render(dir: &std::path::Path, experiments: &Experiments) -> Result<String, Failure> {
    if !dir.is_dir() {
        return Err(not_a_run(dir));
    }
    let config = read_json(&dir.join(folder::CONFIG))?;
    let experiment = config
        .get("experiment")
        .and_then(|v| v.as_str())
        .unwrap_or("run");
    let mut md = format!("# {experiment}: {}\n\n", dir.display());
    for key in ["version", "backend", "threads", "quick"] {
        if let Some(v) = config.get(key) {
            md.push_str(&format!("- {key}: `{v}`\n"));
        }
    }
    match std::fs::read_to_string(dir.join(folder::SUMMARY)) {
        Ok(s) => {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&s)
                && let Some(w) = v.get("wall_seconds").and_then(|w| w.as_f64())
            {
                md.push_str(&format!("- wall time: {w:.0} s\n"));
            }
        }
        Err(_) => md.push_str(
            "- status: **incomplete** (no `summary.json`: the run stopped or is still running; \
             the scores below are those it wrote)\n",
        ),
    }
    md.push('\n');
    // These experiments write their scores before their summary: a report without them would
    // show no scores at all.
    let scored = experiments.names.contains(&experiment) || experiment == "policies";
    if scored && !dir.join(folder::METRICS).exists() {
        return Err(Failure::input(format!(
            "error: {} has no {}: the `{experiment}` run wrote no scores yet (it stopped before \
             its first evaluation, or the file was removed), so there is nothing to report",
            dir.display(),
            folder::METRICS
        )));
    }
    for name in [folder::METRICS, folder::TRAINING_METRICS] {
        let metrics = dir.join(name);
        if metrics.exists() {
            let rows = metrics::read_metrics(&metrics)?;
            md.push_str(&format!("## Final scores (`{name}`)\n\n"));
            md.push_str("| agent | step | specs × seeds | mean normalised | median normalised | IQM normalised | mean exact | mean sampled | mean optimum | mean random |\n");
            md.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
            let summary = stats::summarise(&rows);
            for s in &summary {
                md.push_str(&format!("| {} |\n", s.cells().join(" | ")));
            }
            md.push('\n');
            if summary.iter().any(|s| s.seeds.len() > 1) {
                md.push_str(
                    "Per seed (mean normalised), and 95% stratified-bootstrap confidence intervals \
                     (seeds resampled within each spec, as `rliable` does):\n\n\
                     | agent | per seed | mean [95% CI] | IQM [95% CI] |\n|---|---|---|---|\n",
                );
                for s in &summary {
                    let per: Vec<String> = s
                        .seeds
                        .iter()
                        .map(|x| format!("{}: {:.3}", x.seed, x.mean_normalised))
                        .collect();
                    let ci = |c: Option<[f64; 2]>| {
                        c.map_or("-".to_string(), |[lo, hi]| format!("[{lo:.3}, {hi:.3}]"))
                    };
                    md.push_str(&format!(
                        "| {} | {} | {:.3} {} | {:.3} {} |\n",
                        s.agent,
                        per.join(", "),
                        s.mean_normalised,
                        ci(s.ci95_mean_normalised),
                        s.iqm_normalised,
                        ci(s.ci95_iqm_normalised)
                    ));
                }
                md.push('\n');
            }
            let diffs = stats::differences(&rows);
            if !diffs.is_empty() {
                md.push_str(
                    "Differences of mean normalised scores at the last step (curriculum against no \
                     curriculum on every test spec; baselines against the curriculum agent on the \
                     specs the baselines were trained on), with 95% stratified-bootstrap intervals \
                     (each agent's seeds resampled within each spec, independently):\n\n\
                     | difference | specs | mean | 95% CI |\n|---|---:|---:|---|\n",
                );
                for d in &diffs {
                    md.push_str(&format!(
                        "| {} − {} | {} | {:+.3} | {} |\n",
                        d.a,
                        d.b,
                        d.specs,
                        d.diff,
                        d.ci95
                            .map_or("-".to_string(), |[lo, hi]| format!("[{lo:+.3}, {hi:+.3}]"))
                    ));
                }
                md.push('\n');
            }
        }
    }
    let mut figures: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| files::io_failure("read", dir, &e))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png"))
        .collect();
    figures.sort();
    if !figures.is_empty() {
        md.push_str("## Figures\n\n");
        for f in &figures {
            let stem = f.trim_end_matches(".png");
            md.push_str(&format!(
                "### {stem}\n\n![{stem}]({f})\n\n(SVG: [{stem}.svg]({stem}.svg))\n\n"
            ));
        }
    }
    md.push_str("## Configuration\n\n```json\n");
    md.push_str(&serde_json::to_string_pretty(&config).map_err(Failure::other)?);
    md.push_str("\n```\n");
    Ok(md)
}
