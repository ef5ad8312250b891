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

impl Outcome {
    /// The one outcome of a deterministic step: `next`, with probability 1.
    pub fn certain(next: usize, terminated: bool) -> Outcome {
        Outcome {
            next,
            prob: 1.0,
            terminated,
        }
    }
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

/// One step of a [`likely_path`]: the state, the action taken, and the most likely outcome's
/// next state, reward vector and whether it ended the episode.
#[derive(Clone, Debug, PartialEq)]
pub struct PathStep {
    /// The state the action is taken in.
    pub state: usize,
    /// The action.
    pub action: usize,
    /// The next state (the most likely outcome; the first of equally likely ones).
    pub next: usize,
    /// Its reward vector.
    pub reward: Vec<f32>,
    /// Whether it ended the episode.
    pub terminated: bool,
}

/// The most likely path of a policy (`action_of`: its action in a state, `None` where it has
/// none) from the most likely start state: at each step its action and the most likely outcome
/// (ties to the first), until a terminal transition, a state without an action, or the horizon.
/// It shows what a policy does in a world whose states are not cells of one map.
pub fn likely_path<M: TabularModel + ?Sized>(
    model: &M,
    action_of: impl Fn(usize) -> Option<usize>,
) -> Vec<PathStep> {
    let mut starts = Vec::new();
    model.start_distribution(&mut starts);
    let Some(mut state) = first_most_likely(starts.iter().map(|&(s, p)| (s, p))) else {
        return Vec::new();
    };
    let k = model.n_objectives();
    let (mut outcomes, mut rewards) = (Vec::new(), Vec::new());
    let mut path = Vec::new();
    for _ in 0..model.horizon() {
        let Some(action) = action_of(state) else {
            break;
        };
        outcomes.clear();
        rewards.clear();
        model.outcomes(state, action, &mut outcomes, &mut rewards);
        let Some(i) = first_most_likely(outcomes.iter().enumerate().map(|(i, o)| (i, o.prob)))
        else {
            break;
        };
        let o = outcomes[i];
        path.push(PathStep {
            state,
            action,
            next: o.next,
            reward: rewards[i * k..(i + 1) * k].to_vec(),
            terminated: o.terminated,
        });
        if o.terminated {
            break;
        }
        state = o.next;
    }
    path
}

/// The item of highest probability, the first of equals.
fn first_most_likely(items: impl Iterator<Item = (usize, f64)>) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (x, p) in items {
        if best.is_none_or(|(_, q)| p > q) {
            best = Some((x, p));
        }
    }
    best.map(|(x, _)| x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FourRoom;

    #[test]
    fn a_likely_path_follows_the_policy_until_the_horizon_or_the_end() {
        let env = FourRoom::new(crate::ObsKind::OneHot);
        // Always action 0: the path starts at the start state and never exceeds the horizon.
        let path = likely_path(&env, |_| Some(0));
        assert!(!path.is_empty() && path.len() <= env.horizon());
        assert_eq!(path[0].state, env.start_state());
        for w in path.windows(2) {
            assert_eq!(
                w[0].next, w[1].state,
                "each step starts where the last ended"
            );
        }
        assert!(path.iter().all(|s| s.reward.len() == env.n_objectives()));
        // A policy with no action anywhere has an empty path.
        assert!(likely_path(&env, |_| None).is_empty());
    }
}
