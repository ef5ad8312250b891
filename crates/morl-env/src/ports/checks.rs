//! The checks both ports' tests run: over every outcome of the model, and over the steps of an
//! episode to the horizon under each observation kind.

use crate::mo_env::{MoEnv, ObsKind};
use crate::model::{Outcome, TabularModel};

/// Calls `check(state, action, outcomes, rewards)` with the outcomes of every action in every
/// state of `model`.
pub(crate) fn each_outcome<M: TabularModel>(
    model: &M,
    mut check: impl FnMut(usize, usize, &[Outcome], &[f32]),
) {
    let (mut out, mut rew) = (Vec::new(), Vec::new());
    for s in 0..model.n_states() {
        for a in 0..model.n_actions() {
            out.clear();
            rew.clear();
            model.outcomes(s, a, &mut out, &mut rew);
            check(s, a, &out, &rew);
        }
    }
}

/// For each observation kind (one-hot, coords, both) with its observation length in `dims`:
/// resets `new(kind)` with seed 3 and takes `action_at(t)` on steps `t = 1..=horizon`, checking
/// that every observation is the one of the state and lies in `[0, 1]`, that no step terminates
/// and that exactly the horizon-th truncates; `check(env, t, reward)` checks the rest after each
/// step.
pub(crate) fn check_steps<E: TabularModel>(
    new: impl Fn(ObsKind) -> E,
    dims: [usize; 3],
    action_at: impl Fn(usize) -> usize,
    check: impl Fn(&E, usize, &[f32; 3]),
) {
    let kinds = [ObsKind::OneHot, ObsKind::Coords, ObsKind::OneHotCoords];
    for (kind, dim) in kinds.into_iter().zip(dims) {
        let mut e = new(kind);
        let d = e.obs_dim();
        assert_eq!(d, dim);
        let (mut obs, mut want, mut r) = (vec![0.0; d], vec![0.0; d], [0.0; 3]);
        MoEnv::reset(&mut e, Some(3), &mut obs);
        e.observe_state(e.state(), &mut want);
        assert_eq!(obs, want);
        for t in 1..=e.horizon() {
            let (term, trunc) = e.step(action_at(t), &mut r, &mut obs);
            e.observe_state(e.state(), &mut want);
            assert_eq!(obs, want);
            assert!(obs.iter().all(|v| (0.0..=1.0).contains(v)));
            check(&e, t, &r);
            assert!(!term);
            assert_eq!(trunc, t == e.horizon());
        }
    }
}
