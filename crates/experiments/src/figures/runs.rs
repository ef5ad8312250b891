//! The figures of each kind of training run, drawn from its `metrics.csv` rows: by the run as it
//! ends, and again by `report --replot`.

use std::path::{Path, PathBuf};

use crate::Failure;
use crate::figures::curves::{self, Measure};
use crate::figures::plot::{self, BarChart};
use crate::results::metrics::Row;
use crate::results::stats;
use crate::run::config::{GridConfig, ZeroShotConfig};
use crate::run::folder;

/// The title of `zero-shot`'s figures.
pub fn zero_shot_title(c: &ZeroShotConfig) -> String {
    let world = match &c.env {
        Some(name) => name.clone(),
        None => format!("{n}x{n}", n = c.size),
    };
    format!(
        "Zero-shot: {world}, {k} objectives, {t} unseen test specs",
        k = c.objectives,
        t = c.test_specs
    )
}

/// `zero-shot`'s figures: the three standard score curves.
pub fn zero_shot_figures(
    dir: &Path,
    c: &ZeroShotConfig,
    rows: &[Row],
) -> Result<Vec<PathBuf>, Failure> {
    curves::curve_figures(dir, "zero-shot", &zero_shot_title(c), rows)
}

/// Draws `grid-sampled` and `grid-normalised`: one panel per size (columns) and objective count
/// (rows), from the grid's rows (agents named `<n>x<n>/<k>obj/<agent>`).
pub fn grid_figures(dir: &Path, rows: &[Row], c: &GridConfig) -> Result<Vec<PathBuf>, Failure> {
    let mut files = Vec::new();
    for (stem, title, y_label, m) in [
        (
            folder::figure::GRID_SAMPLED,
            "Agents vs baselines: sizes (columns) x objectives (rows)",
            "mean sampled score",
            Measure::Sampled,
        ),
        (
            folder::figure::GRID_NORMALISED,
            "Normalised score: sizes (columns) x objectives (rows)",
            "normalised score",
            Measure::Normalised,
        ),
    ] {
        let mut panels = Vec::new();
        for &k in &c.objectives {
            for &n in &c.sizes {
                let prefix = format!("{n}x{n}/{k}obj/");
                let sub: Vec<Row> = rows
                    .iter()
                    .filter_map(|r| {
                        r.agent.strip_prefix(&prefix).map(|a| Row {
                            agent: a.to_string(),
                            ..r.clone()
                        })
                    })
                    .collect();
                panels.push(curves::panel(
                    format!("{n}x{n}, {k} objectives"),
                    y_label,
                    &sub,
                    m,
                ));
            }
        }
        files.extend(plot::line_panels(
            &dir.join(stem),
            title,
            &panels,
            c.sizes.len(),
        )?);
    }
    Ok(files)
}

/// The figures of a `warm-start` or `linear` run, drawn from its rows: the score curves
/// (`<name>-sampled`, `-exact`, `-normalised`) and, for `linear`, `linear-final`, the paper's
/// bars of each agent's final normalised score per combination under both scalarisations.
pub fn compare_figures(
    name: &str,
    dir: &Path,
    title: &str,
    rows: &[Row],
) -> Result<Vec<PathBuf>, Failure> {
    let mut files = curves::curve_figures(dir, name, title, rows)?;
    if name == "linear" {
        files.extend(plot::bars(
            &dir.join(folder::figure::LINEAR_FINAL),
            &final_bars(rows, title),
        )?);
    }
    Ok(files)
}

/// Bars of the mean (over seeds) normalised score at each agent's last step, per spec.
fn final_bars(rows: &[Row], title: &str) -> BarChart {
    let mut specs: Vec<&str> = Vec::new();
    for r in rows {
        if !specs.contains(&r.rec.spec.as_str()) {
            specs.push(&r.rec.spec);
        }
    }
    let series = stats::agents(rows)
        .into_iter()
        .map(|a| {
            let (_, at) = stats::final_records(rows, a);
            let vals = specs
                .iter()
                .map(|&s| stats::mean(at.iter().filter(|r| r.spec == s).map(|r| r.normalised)))
                .collect();
            (a.to_string(), vals)
        })
        .collect();
    BarChart {
        title: format!("{title}: final scores"),
        y_label: "normalised score (1 = optimal, 0 = random)".into(),
        categories: specs.iter().map(|s| s.to_string()).collect(),
        series,
    }
}
