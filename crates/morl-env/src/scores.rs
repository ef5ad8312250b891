//! What a policy is scored by: its exact value beside the optimum and the random policy's,
//! and the normalised score between them.

use serde::{Deserialize, Serialize};

/// The measures reported for a policy and a specification.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// The best expected score (of a spec, over uniformly random starts).
    pub optimum: f64,
    /// The uniform-random policy's expected score (over the same starts).
    pub random: f64,
    /// The policy's exact expected score (its exact expected return).
    pub value: f64,
    /// `(value − random) / (optimum − random)` ([`normalise`]).
    pub normalised: f64,
}

/// `(value − random) / (optimum − random)`, or 1.0 when `optimum − random < 1e-9`.
pub fn normalise(value: f64, optimum: f64, random: f64) -> f64 {
    let span = optimum - random;
    if span < 1e-9 {
        1.0
    } else {
        (value - random) / span
    }
}
