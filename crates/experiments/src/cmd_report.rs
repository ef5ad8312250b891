//! `report`: reads a run folder and writes `report.md` with its configuration, a table of final
//! scores (recomputed from `metrics.csv`) and its figures.

use std::path::PathBuf;

use clap::Args;

use crate::runner;
use crate::{CmdResult, Failure, runfs};

/// `report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The run folder (holding `config.json`, `metrics.csv`, figures).
    pub dir: PathBuf,
}

/// Runs `report`.
pub fn run(a: ReportArgs) -> CmdResult {
    let text = render(&a.dir)?;
    let path = a.dir.join("report.md");
    runfs::write_atomic(&path, text.as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}

/// The report's Markdown for a run folder.
pub fn render(dir: &std::path::Path) -> Result<String, Failure> {
    if !dir.is_dir() {
        return Err(Failure::input(format!(
            "error: {} is not a run folder",
            dir.display()
        )));
    }
    let config_path = dir.join("config.json");
    let config: serde_json::Value = std::fs::read_to_string(&config_path)
        .map_err(|e| Failure::input(format!("error: cannot read {}: {e}", config_path.display())))
        .and_then(|t| {
            serde_json::from_str(&t)
                .map_err(|e| Failure::input(format!("error: {}: {e}", config_path.display())))
        })?;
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
    if let Ok(s) = std::fs::read_to_string(dir.join("summary.json"))
        && let Ok(v) = serde_json::from_str::<serde_json::Value>(&s)
        && let Some(w) = v.get("wall_seconds").and_then(|w| w.as_f64())
    {
        md.push_str(&format!("- wall time: {w:.0} s\n"));
    }
    md.push('\n');
    for name in ["metrics.csv", "training-metrics.csv"] {
        let metrics = dir.join(name);
        if metrics.exists() {
            let rows = runner::read_metrics(&metrics)?;
            md.push_str(&format!("## Final scores (`{name}`)\n\n"));
            md.push_str("| agent | step | specs | mean normalised | median normalised | mean exact | mean sampled | mean optimum | mean random |\n");
            md.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
            for s in runner::summarise(&rows) {
                md.push_str(&format!(
                    "| {} | {} | {} | {:.3} | {:.3} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
                    s.agent,
                    s.step,
                    s.n,
                    s.mean_normalised,
                    s.median_normalised,
                    s.mean_exact,
                    s.mean_sampled,
                    s.mean_optimum,
                    s.mean_random
                ));
            }
            md.push('\n');
        }
    }
    let mut figures: Vec<String> = std::fs::read_dir(dir)?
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
