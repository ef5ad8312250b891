//! Statistics of evaluations: mean, quantile, and each agent's final-step summary.

use agent::eval::EvalRecord;
use serde::{Deserialize, Serialize};

use crate::metrics::Row;

/// Mean of an iterator (NaN when empty).
pub fn mean(it: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = it.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Quantile (linear interpolation) of a sorted slice.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Final-step summary per agent: mean/median normalised, mean exact and sampled scores.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AgentSummary {
    /// The agent.
    pub agent: String,
    /// Its last evaluated step.
    pub step: usize,
    /// Specs × seeds evaluated there.
    pub n: usize,
    /// Mean normalised score.
    pub mean_normalised: f64,
    /// Median normalised score.
    pub median_normalised: f64,
    /// Mean exact score.
    pub mean_exact: f64,
    /// Mean sampled score.
    pub mean_sampled: f64,
    /// Mean optimum of the specs.
    pub mean_optimum: f64,
    /// Mean random-policy value of the specs.
    pub mean_random: f64,
}

/// The final-step summary of every agent in `rows`.
pub fn summarise(rows: &[Row]) -> Vec<AgentSummary> {
    agents(rows)
        .into_iter()
        .map(|a| {
            let (last, at) = final_records(rows, a);
            let mut norm: Vec<f64> = at.iter().map(|r| r.normalised).collect();
            norm.sort_by(f64::total_cmp);
            AgentSummary {
                agent: a.to_string(),
                step: last,
                n: at.len(),
                mean_normalised: mean(norm.iter().copied()),
                median_normalised: quantile(&norm, 0.5),
                mean_exact: mean(at.iter().map(|r| r.exact)),
                mean_sampled: mean(at.iter().map(|r| r.sampled)),
                mean_optimum: mean(at.iter().map(|r| r.optimum)),
                mean_random: mean(at.iter().map(|r| r.random)),
            }
        })
        .collect()
}

/// The agents of some rows, in order of first appearance.
pub fn agents(rows: &[Row]) -> Vec<&str> {
    let mut agents: Vec<&str> = Vec::new();
    for r in rows {
        if !agents.contains(&r.agent.as_str()) {
            agents.push(&r.agent);
        }
    }
    agents
}

/// An agent's last evaluated step and its evaluations there (every spec and seed).
pub fn final_records<'a>(rows: &'a [Row], agent: &str) -> (usize, Vec<&'a EvalRecord>) {
    let last = rows
        .iter()
        .filter(|r| r.agent == agent)
        .map(|r| r.rec.step)
        .max()
        .unwrap_or(0);
    let at = rows
        .iter()
        .filter(|r| r.agent == agent && r.rec.step == last)
        .map(|r| &r.rec)
        .collect();
    (last, at)
}

/// Prints the final-step summary as a table.
pub fn print_summary(title: &str, summary: &[AgentSummary]) {
    println!("{title}");
    let w = summary
        .iter()
        .map(|s| s.agent.chars().count())
        .max()
        .unwrap_or(0)
        .max(16);
    println!(
        "  {:<w$} {:>8} {:>5} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "agent", "step", "n", "norm.mean", "norm.med", "exact", "optimum", "random"
    );
    for s in summary {
        println!(
            "  {:<w$} {:>8} {:>5} {:>10.3} {:>10.3} {:>10.2} {:>10.2} {:>10.2}",
            s.agent,
            s.step,
            s.n,
            s.mean_normalised,
            s.median_normalised,
            s.mean_exact,
            s.mean_optimum,
            s.mean_random
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        let v = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(quantile(&v, 0.5), 1.5);
        assert_eq!(quantile(&v, 0.0), 0.0);
        assert_eq!(quantile(&v, 1.0), 3.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
