//! The optional exact model of an environment, [`TabularModel`]: its start states and the
//! outcomes of every action, which the exact oracle ([`crate::TabularOracle`]) solves.

use crate::mo_env::MoEnv;

/// One outcome of taking an action in a state of a [`TabularModel`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// The next state.
    pub next: usize,
    /// Its probability (the outcomes of one state-action pair sum to one).
    pub prob: f64,
    /// Whether this transition ends the episode in a terminal state (no bootstrap after it).
    pub terminated: bool,
}

/// The exact model of a finite multi-objective MDP with a time limit: states `0..n_states()`, a
/// start distribution, per state-action outcome distributions with a reward vector per outcome,
/// terminal transitions, the horizon, and the observation of each state (the one its
/// [`MoEnv`] gives in that state). Any environment that provides one gets the exact oracle
/// (optimum, uniform-random value, exact value of a policy, normalised score).
pub trait TabularModel: MoEnv {
    /// The number of states (ids `0..n_states()`; not all need be reachable).
    fn n_states(&self) -> usize;
    /// The start distribution: pushes `(state, probability)` pairs onto `out` (cleared first by
    /// the caller), summing to one.
    fn start_distribution(&self, out: &mut Vec<(usize, f64)>);
    /// The outcomes of `action` in `state`: pushes each [`Outcome`] onto `outcomes` and its reward
    /// vector (`n_objectives()` values in `[0, 1]`) onto `rewards`, in the same order. The
    /// caller clears both first.
    fn outcomes(
        &self,
        state: usize,
        action: usize,
        outcomes: &mut Vec<Outcome>,
        rewards: &mut Vec<f32>,
    );
    /// Writes the observation of `state` into `obs[..obs_dim()]`.
    fn observe_state(&self, state: usize, obs: &mut [f32]);
    /// The current state of the environment (for sampled scoring beside the exact one).
    fn state(&self) -> usize;
}
