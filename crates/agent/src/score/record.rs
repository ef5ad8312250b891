//! One evaluation's record ([`EvalRecord`]: the stable metric names of `metrics.csv`) and the
//! summary of a set of them; every scoring path builds its records with [`records`].

use morl_env::Scores;
use serde::{Deserialize, Serialize};
use spec_lang::Spec;

use crate::{Error, Result};

/// One evaluation of one specification. The field names are the stable metric names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// Environment step of the agent when evaluated.
    pub step: usize,
    /// The specification's canonical text.
    pub spec: String,
    /// Mean sampled episode score of the greedy policy (the paper's measure).
    pub sampled: f64,
    /// Exact expected episode score of the greedy policy.
    pub exact: f64,
    /// `(exact − random) / (optimum − random)`: 1 optimal, 0 random.
    pub normalised: f64,
    /// Best expected score (time-dependent optimal policy).
    pub optimum: f64,
    /// Expected score of the uniform-random policy.
    pub random: f64,
}

/// Mean, median and minimum of the normalised scores of a set of records.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of records.
    pub n: usize,
    /// Mean normalised score.
    pub mean: f64,
    /// Median normalised score.
    pub median: f64,
    /// Minimum normalised score.
    pub min: f64,
    /// Mean sampled score.
    pub sampled: f64,
}

/// Summary of the normalised scores of `records` (zeros for none).
pub fn summarise(records: &[EvalRecord]) -> Summary {
    let n = records.len();
    if n == 0 {
        return Summary {
            n,
            mean: 0.0,
            median: 0.0,
            min: 0.0,
            sampled: 0.0,
        };
    }
    let mut v: Vec<f64> = records.iter().map(|r| r.normalised).collect();
    v.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Summary {
        n,
        mean: v.iter().sum::<f64>() / n as f64,
        median,
        min: v[0],
        sampled: records.iter().map(|r| r.sampled).sum::<f64>() / n as f64,
    }
}

/// One record per (spec, policy) pair at `step`, from `score`, which gives the oracle's scores
/// and the sampled score of pair `i` (shared by every scoring path).
pub(crate) fn records<P>(
    specs: &[Spec],
    policies: &[P],
    step: usize,
    mut score: impl FnMut(usize, &Spec, &P) -> Result<(Scores, f64)>,
) -> Result<Vec<EvalRecord>> {
    if specs.len() != policies.len() {
        return Err(Error::Input("one policy per specification".into()));
    }
    specs
        .iter()
        .zip(policies)
        .enumerate()
        .map(|(i, (spec, policy))| {
            let (s, sampled) = score(i, spec, policy)?;
            Ok(EvalRecord {
                step,
                spec: spec.to_string(),
                sampled,
                exact: s.value,
                normalised: s.normalised,
                optimum: s.optimum,
                random: s.random,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(n: f64) -> EvalRecord {
        EvalRecord {
            step: 0,
            spec: "o1".into(),
            sampled: 1.0,
            exact: 1.0,
            normalised: n,
            optimum: 1.0,
            random: 0.0,
        }
    }

    #[test]
    fn summary_mean_median_min() {
        let s = summarise(&[rec(0.5), rec(1.0), rec(0.0), rec(0.9)]);
        assert_eq!(s.n, 4);
        assert!((s.mean - 0.6).abs() < 1e-12);
        assert!((s.median - 0.7).abs() < 1e-12);
        assert_eq!(s.min, 0.0);
        assert_eq!(summarise(&[]).n, 0);
    }
}
