//! Score-versus-steps curves: one series per agent (mean over specs and seeds with an
//! interquartile band), reference levels, and a run's three standard curve figures.

use std::path::{Path, PathBuf};

use agent::score::record::EvalRecord;

use crate::Failure;
use crate::figures::plot::{self, LinePanel, RefLine, Series};
use crate::results::metrics::Row;
use crate::results::stats::{agents, mean, quantile};
use crate::run::folder;

/// Which score a figure shows.
#[derive(Clone, Copy, Debug)]
pub enum Measure {
    /// Mean sampled episode score (the paper's measure).
    Sampled,
    /// Exact expected score of the greedy policy.
    Exact,
    /// Normalised exact score.
    Normalised,
}

impl Measure {
    fn get(self, r: &EvalRecord) -> f64 {
        match self {
            Measure::Sampled => r.sampled,
            Measure::Exact => r.exact,
            Measure::Normalised => r.normalised,
        }
    }

    /// Axis label.
    pub fn label(self) -> &'static str {
        match self {
            Measure::Sampled => "mean sampled episode score",
            Measure::Exact => "exact expected score",
            Measure::Normalised => "normalised score (1 = optimal, 0 = random)",
        }
    }
}

/// One curve per agent: at each step the mean over specs (and seeds), with an interquartile band.
///
/// An agent evaluated on fewer specs than another (baselines on the first N test specs) is
/// labelled `agent (k of n specs)`: its raw scores average another set of specs.
pub fn curves(rows: &[Row], measure: Measure) -> Vec<Series> {
    let agents = agents(rows);
    let spec_count = |a: &str| {
        rows.iter()
            .filter(|r| r.agent == a)
            .map(|r| r.rec.spec.as_str())
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    };
    let counts: Vec<usize> = agents.iter().map(|a| spec_count(a)).collect();
    let most = counts.iter().copied().max().unwrap_or(0);
    agents
        .iter()
        .zip(&counts)
        .map(|(a, &k)| {
            let label = if k < most {
                format!("{a} ({k} of {most} specs)")
            } else {
                a.to_string()
            };
            (a, label)
        })
        .map(|(a, label)| {
            let mut steps: Vec<usize> = rows
                .iter()
                .filter(|r| r.agent == *a)
                .map(|r| r.rec.step)
                .collect();
            steps.sort_unstable();
            steps.dedup();
            let points = steps
                .iter()
                .map(|&s| {
                    let mut v: Vec<f64> = rows
                        .iter()
                        .filter(|r| r.agent == *a && r.rec.step == s)
                        .map(|r| measure.get(&r.rec))
                        .filter(|x| x.is_finite())
                        .collect();
                    v.sort_by(f64::total_cmp);
                    let m = mean(v.iter().copied());
                    (s as f64, m, quantile(&v, 0.25), quantile(&v, 0.75))
                })
                .collect();
            Series { label, points }
        })
        .collect()
}

/// Reference levels for a measure: the mean optimum and mean random value of the evaluated specs.
pub fn refs(rows: &[Row], measure: Measure) -> Vec<RefLine> {
    match measure {
        Measure::Normalised => vec![
            RefLine {
                label: "optimum (1)".into(),
                y: 1.0,
            },
            RefLine {
                label: "random (0)".into(),
                y: 0.0,
            },
        ],
        _ => {
            // Each spec once (the oracle's figures do not change over steps).
            let mut seen = std::collections::BTreeMap::new();
            for r in rows {
                seen.entry(r.rec.spec.clone())
                    .or_insert((r.rec.optimum, r.rec.random));
            }
            vec![
                RefLine {
                    label: "optimum (oracle)".into(),
                    y: mean(seen.values().map(|v| v.0)),
                },
                RefLine {
                    label: "random policy".into(),
                    y: mean(seen.values().map(|v| v.1)),
                },
            ]
        }
    }
}

/// A panel of `rows`' curves ([`curves`]) over environment steps, with their reference levels.
pub fn panel(title: String, y_label: &str, rows: &[Row], measure: Measure) -> LinePanel {
    LinePanel {
        title,
        x_label: "environment steps".into(),
        y_label: y_label.into(),
        series: curves(rows, measure),
        refs: refs(rows, measure),
    }
}

/// Draws the standard figures of a run: `<stem>-sampled`, `<stem>-exact`, `<stem>-normalised`.
pub fn curve_figures(
    dir: &Path,
    stem: &str,
    title: &str,
    rows: &[Row],
) -> Result<Vec<PathBuf>, Failure> {
    let mut files = Vec::new();
    let measures = [Measure::Sampled, Measure::Exact, Measure::Normalised];
    for (suffix, m) in folder::CURVE_MEASURES.into_iter().zip(measures) {
        let caption = "band: interquartile range over specs (and seeds)";
        let panel = panel(caption.into(), m.label(), rows, m);
        files.extend(plot::line_panels(
            &dir.join(folder::curve_figure(stem, suffix)),
            title,
            &[panel],
            1,
        )?);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_average_per_step_and_name_a_smaller_spec_set() {
        let row = |agent: &str, step: usize, spec: &str, sampled: f64| Row {
            agent: agent.into(),
            seed: 0,
            rec: EvalRecord {
                step,
                spec: spec.into(),
                sampled,
                exact: sampled,
                normalised: sampled / 10.0,
                optimum: 10.0,
                random: 0.0,
            },
        };
        let rows = vec![
            row("logic", 0, "o1", 2.0),
            row("logic", 0, "o2", 4.0),
            row("logic", 5, "o1", 6.0),
            row("logic", 5, "o2", 8.0),
            row("baseline", 5, "o1", 9.0),
        ];
        let c = curves(&rows, Measure::Sampled);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].label, "logic");
        assert_eq!(c[1].label, "baseline (1 of 2 specs)");
        assert_eq!(c[0].points.len(), 2);
        assert_eq!(c[0].points[0].0, 0.0);
        assert_eq!(c[0].points[0].1, 3.0);
        assert_eq!(c[0].points[1].1, 7.0);
        assert_eq!(c[1].points, vec![(5.0, 9.0, 9.0, 9.0)]);
        let n = curves(&rows, Measure::Normalised);
        assert!((n[0].points[1].1 - 0.7).abs() < 1e-12);
    }
}
