//! Statistics of evaluations: mean, quantile, interquartile mean, stratified-bootstrap
//! confidence intervals over seeds, and each agent's final-step summary.

use std::collections::BTreeMap;

use agent::score::record::EvalRecord;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::results::metrics::Row;
use crate::run::seeds;

/// Resamples of the bootstrap confidence intervals.
const BOOTSTRAP_REPS: usize = 2000;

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

/// Interquartile mean of a sorted slice: the mean of what remains when a quarter of the values
/// (rounded down) is dropped at each end, as `rliable`'s IQM (`scipy.stats.trim_mean(x, 0.25)`).
pub fn iqm(sorted: &[f64]) -> f64 {
    let k = sorted.len() / 4;
    mean(sorted[k..sorted.len() - k].iter().copied())
}

/// One stratified resample of `table` (`[task][run]`) into `sample`: for every task, as many runs
/// as it has, drawn with replacement from its runs.
fn resample(table: &[Vec<f64>], rng: &mut ChaCha8Rng, sample: &mut Vec<f64>) {
    sample.clear();
    for runs in table.iter().filter(|r| !r.is_empty()) {
        for _ in 0..runs.len() {
            sample.push(runs[rng.random_range(0..runs.len())]);
        }
    }
}

/// 95% percentile confidence intervals `[lo, hi]` of the mean and of the IQM of a table of scores
/// `[task][run]`, by the stratified bootstrap of `rliable`: each resample draws, for every task,
/// as many runs as it has, with replacement, from that task's runs. `None` when no task has two
/// runs (nothing to resample).
pub fn bootstrap_ci95(table: &[Vec<f64>], seed: u64) -> Option<([f64; 2], [f64; 2])> {
    if !table.iter().any(|runs| runs.len() > 1) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut means, mut iqms) = (Vec::with_capacity(BOOTSTRAP_REPS), Vec::new());
    let mut sample = Vec::new();
    for _ in 0..BOOTSTRAP_REPS {
        resample(table, &mut rng, &mut sample);
        means.push(mean(sample.iter().copied()));
        sample.sort_by(f64::total_cmp);
        iqms.push(iqm(&sample));
    }
    means.sort_by(f64::total_cmp);
    iqms.sort_by(f64::total_cmp);
    let ci = |v: &[f64]| [quantile(v, 0.025), quantile(v, 0.975)];
    Some((ci(&means), ci(&iqms)))
}

/// 95% percentile confidence interval `[lo, hi]` of `mean(a) − mean(b)` for two tables of scores
/// `[task][run]` over the same tasks from independent runs (two agents): each resample draws every
/// task's runs with replacement from `a` and, independently, from `b`, as [`bootstrap_ci95`] does
/// for one table. `None` when no task has two runs in either table.
pub fn bootstrap_diff_ci95(a: &[Vec<f64>], b: &[Vec<f64>], seed: u64) -> Option<[f64; 2]> {
    if !a.iter().chain(b).any(|runs| runs.len() > 1) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    let mut diffs: Vec<f64> = (0..BOOTSTRAP_REPS)
        .map(|_| {
            resample(a, &mut rng, &mut sa);
            resample(b, &mut rng, &mut sb);
            mean(sa.iter().copied()) - mean(sb.iter().copied())
        })
        .collect();
    diffs.sort_by(f64::total_cmp);
    Some([quantile(&diffs, 0.025), quantile(&diffs, 0.975)])
}

/// The difference of two agents' final mean normalised scores on the specs both were evaluated
/// on (every seed of each), with its 95% stratified-bootstrap interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Difference {
    /// The agent whose mean comes first.
    pub a: String,
    /// The agent subtracted.
    pub b: String,
    /// Specs both were evaluated on at their last steps.
    pub specs: usize,
    /// `mean(a) − mean(b)` over those specs (and each agent's seeds).
    pub diff: f64,
    /// Its 95% interval ([`bootstrap_diff_ci95`]); `None` with one seed each.
    pub ci95: Option<[f64; 2]>,
}

/// An agent's normalised scores at its last step, by spec (one per seed), and its first seed.
fn final_by_spec<'a>(rows: &'a [Row], agent: &str) -> (BTreeMap<&'a str, Vec<f64>>, Option<u64>) {
    let (last, _) = final_records(rows, agent);
    let mut by_spec: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    let mut first = None;
    for r in rows
        .iter()
        .filter(|r| r.agent == agent && r.rec.step == last)
    {
        by_spec
            .entry(&r.rec.spec)
            .or_default()
            .push(r.rec.normalised);
        first = Some(first.map_or(r.seed, |f: u64| f.min(r.seed)));
    }
    (by_spec, first)
}

/// `a − b` ([`Difference`]) at each agent's last step; `None` when either agent is missing or
/// they share no spec.
pub fn difference(rows: &[Row], a: &str, b: &str) -> Option<Difference> {
    let ((ta, fa), (tb, fb)) = (final_by_spec(rows, a), final_by_spec(rows, b));
    let common: Vec<&str> = ta.keys().filter(|s| tb.contains_key(*s)).copied().collect();
    if common.is_empty() {
        return None;
    }
    let pick = |t: &BTreeMap<&str, Vec<f64>>| -> Vec<Vec<f64>> {
        common.iter().map(|s| t[s].clone()).collect()
    };
    let (xa, xb) = (pick(&ta), pick(&tb));
    let all_mean = |x: &[Vec<f64>]| mean(x.iter().flatten().copied());
    let first_seed = fa.into_iter().chain(fb).min().unwrap_or(0);
    Some(Difference {
        a: a.to_string(),
        b: b.to_string(),
        specs: common.len(),
        diff: all_mean(&xa) - all_mean(&xb),
        ci95: bootstrap_diff_ci95(&xa, &xb, seeds::BOOTSTRAP.seed(first_seed, 1)),
    })
}

/// The comparisons a run's agents invite, by agent-name prefix (a `grid` panel's `20x20/6obj/`,
/// or none): curriculum − no curriculum on every test spec, and baseline − curriculum on the
/// specs the baselines were trained on.
pub fn differences(rows: &[Row]) -> Vec<Difference> {
    let names = agents(rows);
    let mut out = Vec::new();
    for name in names.iter().filter(|n| n.ends_with("no-curriculum")) {
        let prefix = &name[..name.len() - "no-curriculum".len()];
        let (cur, base) = (format!("{prefix}curriculum"), format!("{prefix}baseline"));
        if names.contains(&cur.as_str()) {
            out.extend(difference(rows, &cur, name));
        }
        if names.contains(&base.as_str()) && names.contains(&cur.as_str()) {
            out.extend(difference(rows, &base, &cur));
        }
    }
    out
}

/// Prints each difference on a line (nothing when there is none).
pub fn print_differences(diffs: &[Difference]) {
    for d in diffs {
        let ci = d.ci95.map_or(String::new(), |[lo, hi]| {
            format!(", 95% CI [{lo:+.3}, {hi:+.3}]")
        });
        println!(
            "  {} − {}: {:+.3} on {} specs{ci}",
            d.a, d.b, d.diff, d.specs
        );
    }
}

/// One seed's final mean normalised score.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedScore {
    /// The seed.
    pub seed: u64,
    /// Mean normalised score over the specs at the agent's last step.
    pub mean_normalised: f64,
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
    /// Interquartile mean of the normalised scores (over specs × seeds).
    #[serde(default)]
    pub iqm_normalised: f64,
    /// Each seed's mean normalised score.
    #[serde(default)]
    pub seeds: Vec<SeedScore>,
    /// 95% stratified-bootstrap confidence interval of the mean normalised score (seeds resampled
    /// within each spec); `None` with one seed.
    #[serde(default)]
    pub ci95_mean_normalised: Option<[f64; 2]>,
    /// The same for the interquartile mean.
    #[serde(default)]
    pub ci95_iqm_normalised: Option<[f64; 2]>,
}

impl AgentSummary {
    /// This agent's row of the final-score tables (printed, and in `report.md`): the agent, its
    /// step, specs × seeds, the mean, median and IQM normalised scores (3 decimals), then the
    /// mean exact, sampled, optimum and random scores (2 decimals).
    pub fn cells(&self) -> [String; 10] {
        [
            self.agent.clone(),
            self.step.to_string(),
            self.n.to_string(),
            format!("{:.3}", self.mean_normalised),
            format!("{:.3}", self.median_normalised),
            format!("{:.3}", self.iqm_normalised),
            format!("{:.2}", self.mean_exact),
            format!("{:.2}", self.mean_sampled),
            format!("{:.2}", self.mean_optimum),
            format!("{:.2}", self.mean_random),
        ]
    }
}

/// The final-step summary of every agent in `rows`.
pub fn summarise(rows: &[Row]) -> Vec<AgentSummary> {
    agents(rows)
        .into_iter()
        .map(|a| {
            let (last, at) = final_records(rows, a);
            let mut norm: Vec<f64> = at.iter().map(|r| r.normalised).collect();
            norm.sort_by(f64::total_cmp);
            let finals: Vec<&Row> = rows
                .iter()
                .filter(|r| r.agent == a && r.rec.step == last)
                .collect();
            let mut seed_list: Vec<u64> = finals.iter().map(|r| r.seed).collect();
            seed_list.sort_unstable();
            seed_list.dedup();
            let seeds: Vec<SeedScore> = seed_list
                .iter()
                .map(|&seed| SeedScore {
                    seed,
                    mean_normalised: mean(
                        finals
                            .iter()
                            .filter(|r| r.seed == seed)
                            .map(|r| r.rec.normalised),
                    ),
                })
                .collect();
            // Tasks are the specs; each spec's runs are its seeds.
            let (by_spec, first) = final_by_spec(rows, a);
            let table: Vec<Vec<f64>> = by_spec.into_values().collect();
            let first_seed = first.unwrap_or(0);
            let ci = bootstrap_ci95(&table, seeds::BOOTSTRAP.seed(first_seed, 0));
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
                iqm_normalised: iqm(&norm),
                seeds,
                ci95_mean_normalised: ci.map(|c| c.0),
                ci95_iqm_normalised: ci.map(|c| c.1),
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
        "  {:<w$} {:>8} {:>5} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "agent", "step", "n", "norm.mean", "norm.med", "norm.IQM", "exact", "optimum", "random"
    );
    for s in summary {
        // The printed table leaves out the mean sampled score.
        let [agent, step, n, mean, med, iqm, exact, _, opt, rand] = s.cells();
        println!(
            "  {agent:<w$} {step:>8} {n:>5} {mean:>10} {med:>10} {iqm:>10} {exact:>10} {opt:>10} \
             {rand:>10}"
        );
    }
    for s in summary.iter().filter(|s| s.seeds.len() > 1) {
        let per: Vec<String> = s
            .seeds
            .iter()
            .map(|x| format!("{:.3}", x.mean_normalised))
            .collect();
        if let (Some(m), Some(q)) = (s.ci95_mean_normalised, s.ci95_iqm_normalised) {
            println!(
                "  {:<w$} per seed {}; mean 95% CI [{:.3}, {:.3}], IQM 95% CI [{:.3}, {:.3}]",
                s.agent,
                per.join(" "),
                m[0],
                m[1],
                q[0],
                q[1]
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iqm_drops_a_quarter_at_each_end() {
        assert_eq!(iqm(&[0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0]), 3.5);
        assert_eq!(iqm(&[2.0, 4.0]), 3.0);
    }

    #[test]
    fn bootstrap_intervals_cover_the_mean_and_need_two_runs() {
        let table = vec![
            vec![0.8, 0.9, 1.0],
            vec![0.5, 0.6, 0.7],
            vec![0.9, 0.9, 0.95],
        ];
        let (m, q) = bootstrap_ci95(&table, 1).unwrap();
        let all: Vec<f64> = table.iter().flatten().copied().collect();
        let mu = mean(all.iter().copied());
        assert!(m[0] < mu && mu < m[1], "{m:?} {mu}");
        assert!(m[1] - m[0] < 0.2 && q[0] <= q[1]);
        // Seeded: the same intervals again.
        assert_eq!(bootstrap_ci95(&table, 1).unwrap(), (m, q));
        assert!(bootstrap_ci95(&[vec![0.5], vec![0.7]], 1).is_none());
    }

    #[test]
    fn differences_pair_agents_on_their_common_specs() {
        let rec = |spec: &str, v: f64| EvalRecord {
            spec: spec.to_string(),
            step: 10,
            sampled: 0.0,
            exact: 0.0,
            normalised: v,
            optimum: 1.0,
            random: 0.0,
        };
        let row = |agent: &str, seed: u64, spec: &str, v: f64| Row {
            agent: agent.to_string(),
            seed,
            rec: rec(spec, v),
        };
        let mut rows = Vec::new();
        for seed in 0..3 {
            let s = seed as f64 * 0.01;
            for (i, spec) in ["a", "b", "c"].iter().enumerate() {
                rows.push(row("p/curriculum", seed, spec, 0.9 + s + i as f64 * 0.01));
                rows.push(row("p/no-curriculum", seed, spec, 0.7 + s));
            }
            rows.push(row("p/baseline", seed, "a", 1.0));
        }
        let d = differences(&rows);
        assert_eq!(d.len(), 2);
        assert_eq!(
            (d[0].a.as_str(), d[0].b.as_str(), d[0].specs),
            ("p/curriculum", "p/no-curriculum", 3)
        );
        assert!((d[0].diff - 0.21).abs() < 1e-12, "{:?}", d[0]);
        let [lo, hi] = d[0].ci95.unwrap();
        assert!(
            lo <= d[0].diff && d[0].diff <= hi && lo > 0.15 && hi < 0.27,
            "{lo} {hi}"
        );
        // The baseline trained on spec `a` only: compared there (curriculum 0.90, 0.91, 0.92).
        assert_eq!(
            (d[1].a.as_str(), d[1].b.as_str(), d[1].specs),
            ("p/baseline", "p/curriculum", 1)
        );
        assert!((d[1].diff - 0.09).abs() < 1e-12);
        // One seed: the difference, no interval.
        let one: Vec<Row> = rows.iter().filter(|r| r.seed == 0).cloned().collect();
        assert!(differences(&one).iter().all(|d| d.ci95.is_none()));
        assert!(difference(&rows, "p/curriculum", "missing").is_none());
    }

    #[test]
    fn quantiles_interpolate() {
        let v = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(quantile(&v, 0.5), 1.5);
        assert_eq!(quantile(&v, 0.0), 0.0);
        assert_eq!(quantile(&v, 1.0), 3.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
