//! The exact oracle: dynamic programming on the known model.
//!
//! All solves work on a scalar reward per cell (the reward for entering it), usually
//! [`Oracle::spec_rewards`] of a specification. Because the four outcomes of every action are the
//! four moves (up, down, left, right) with probability `1 − slip` for the chosen one and
//! `slip / 3` for each other, a Bellman backup of a cell needs only the four values
//! `w_d = r(next_d) + V(next_d)`: `Q(a) = (1 − slip)·w_a + slip/3·(Σ_d w_d − w_a)`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use spec_lang::Spec;

use crate::error::{Error, Result};
use crate::grid::actions::N_ACTIONS;
use crate::grid::nav::{NavEnv, sample_next, sample_start};
use crate::scores::{Scores, normalise};

/// Two action values closer than this (relative to `max(1, |best|)`) count as tied; ties go to
/// the lowest action index.
pub const TIE_TOLERANCE: f64 = 1e-9;

/// The optimum of a finite-horizon problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// The best expected episode score from a uniformly random start (mean of `values`).
    pub value: f64,
    /// The best expected episode score from each start cell (at `t = 0`, `horizon` steps to go).
    pub values: Vec<f64>,
    /// A greedy optimal action per cell at `t = 0` (lowest index among ties). The optimal policy
    /// is time-dependent; see [`Oracle::time_policy`] for all steps.
    pub policy: Vec<usize>,
}

/// The exact dynamic-programming oracle of a [`NavEnv`] (its map, objectives, slip and horizon).
#[derive(Clone, Debug)]
pub struct Oracle {
    n_cells: usize,
    n_objectives: usize,
    horizon: usize,
    keep: f64,
    other: f64,
    moves: Vec<u32>,
    rewards: Vec<f32>,
}

#[inline]
fn max4(x: &[f64; 4]) -> f64 {
    let a = if x[0] > x[1] { x[0] } else { x[1] };
    let b = if x[2] > x[3] { x[2] } else { x[3] };
    if a > b { a } else { b }
}

#[inline]
fn argmax_tied(q: &[f64; 4]) -> (f64, usize) {
    let best = max4(q);
    let tol = TIE_TOLERANCE * best.abs().max(1.0);
    let a = (0..N_ACTIONS).find(|&a| q[a] >= best - tol).unwrap_or(0);
    (best, a)
}

impl Oracle {
    /// The oracle of `env`'s model.
    pub fn new(env: &NavEnv) -> Oracle {
        Oracle {
            n_cells: env.n_cells(),
            n_objectives: env.n_objectives(),
            horizon: env.horizon(),
            keep: 1.0 - env.slip(),
            other: env.slip() / 3.0,
            moves: env.moves.clone(),
            rewards: env.rewards().to_vec(),
        }
    }

    /// The number of cells.
    pub fn n_cells(&self) -> usize {
        self.n_cells
    }

    /// The episode length the oracle solves for.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The scalar reward `f(r(cell), spec)` of every cell, via `spec_lang::eval`.
    ///
    /// # Panics
    /// If `spec` refers to an objective the environment does not have (use
    /// [`Oracle::try_spec_rewards`] for specifications from users, or parse them with
    /// `spec_lang::parse_for`).
    pub fn spec_rewards(&self, spec: &Spec) -> Vec<f32> {
        match self.try_spec_rewards(spec) {
            Ok(r) => r,
            Err(e) => panic!("{e}"),
        }
    }

    /// [`Oracle::spec_rewards`], with an error instead of a panic.
    ///
    /// # Errors
    /// [`Error::SpecObjective`] if `spec` refers to objective 0 or one beyond `n_objectives`.
    pub fn try_spec_rewards(&self, spec: &Spec) -> Result<Vec<f32>> {
        check_objectives(spec, self.n_objectives)?;
        let k = self.n_objectives;
        Ok(self
            .rewards
            .chunks_exact(k)
            .map(|r| spec_lang::eval(spec, r))
            .collect())
    }

    /// Checks that `cell_rewards` has one entry per cell.
    ///
    /// # Errors
    /// [`Error::TableLength`].
    pub fn check_cell_rewards(&self, cell_rewards: &[f32]) -> Result<()> {
        self.check_length("cell rewards", cell_rewards.len())
    }

    /// Checks that the table `what` has one entry per cell (`found` entries).
    fn check_length(&self, what: &'static str, found: usize) -> Result<()> {
        if found != self.n_cells {
            return Err(Error::TableLength {
                what,
                expected: self.n_cells,
                found,
            });
        }
        Ok(())
    }

    /// Checks that `policy` has one valid action per cell.
    ///
    /// # Errors
    /// [`Error::TableLength`] or [`Error::InvalidAction`].
    pub fn check_policy(&self, policy: &[usize]) -> Result<()> {
        self.check_length("policy", policy.len())?;
        if let Some((cell, &action)) = policy.iter().enumerate().find(|&(_, &a)| a >= N_ACTIONS) {
            return Err(Error::InvalidAction { cell, action });
        }
        Ok(())
    }

    fn assert_rewards(&self, cell_rewards: &[f32]) -> Vec<f64> {
        if let Err(e) = self.check_cell_rewards(cell_rewards) {
            panic!("{e}");
        }
        cell_rewards.iter().map(|&r| r as f64).collect()
    }

    fn assert_policy(&self, policy: &[usize]) {
        if let Err(e) = self.check_policy(policy) {
            panic!("{e}");
        }
    }

    /// The four values `w_d = r(next_d) + v(next_d)` of a cell and their sum.
    #[inline]
    fn w(&self, r: &[f64], v: &[f64], cell: usize, scale: f64) -> ([f64; 4], f64) {
        let m = &self.moves[cell * N_ACTIONS..cell * N_ACTIONS + N_ACTIONS];
        let w: [f64; 4] = std::array::from_fn(|d| {
            let n = m[d] as usize;
            r[n] + scale * v[n]
        });
        (w, w[0] + w[1] + w[2] + w[3])
    }

    #[inline]
    fn q(&self, w: &[f64; 4], sum: f64) -> [f64; 4] {
        std::array::from_fn(|a| self.keep * w[a] + self.other * (sum - w[a]))
    }

    /// Backward induction; calls `record(t, cell, action)` for the greedy action of every step
    /// when `record` is given. Returns the t = 0 values and greedy actions.
    fn solve(&self, r: &[f64], mut record: Option<&mut Vec<Vec<usize>>>) -> (Vec<f64>, Vec<usize>) {
        let n = self.n_cells;
        let mut v = vec![0.0; n];
        let mut nv = vec![0.0; n];
        let mut policy = vec![0usize; n];
        for steps_to_go in 1..=self.horizon {
            // The greedy actions are only needed at t = 0, unless every step is recorded.
            if steps_to_go == self.horizon || record.is_some() {
                for s in 0..n {
                    let (w, sum) = self.w(r, &v, s, 1.0);
                    let (best, a) = argmax_tied(&self.q(&w, sum));
                    nv[s] = best;
                    policy[s] = a;
                }
            } else if self.keep >= self.other {
                // Q(a) = other·Σw + (keep − other)·w_a is largest for the largest w_a.
                let gain = self.keep - self.other;
                for (s, out) in nv.iter_mut().enumerate() {
                    let (w, sum) = self.w(r, &v, s, 1.0);
                    let wmax = max4(&w);
                    *out = self.other * sum + gain * wmax;
                }
            } else {
                for (s, out) in nv.iter_mut().enumerate() {
                    let (w, sum) = self.w(r, &v, s, 1.0);
                    *out = max4(&self.q(&w, sum));
                }
            }
            std::mem::swap(&mut v, &mut nv);
            if let Some(rec) = record.as_deref_mut() {
                rec[self.horizon - steps_to_go].clone_from(&policy);
            }
        }
        (v, policy)
    }

    /// The best expected episode score over `horizon` steps from a uniform start, by backward
    /// induction (the optimal policy may depend on the time step).
    ///
    /// # Panics
    /// If `cell_rewards.len() != n_cells()` (see [`Oracle::check_cell_rewards`]).
    pub fn optimum(&self, cell_rewards: &[f32]) -> Solution {
        let r = self.assert_rewards(cell_rewards);
        let (values, policy) = self.solve(&r, None);
        Solution {
            value: mean(&values),
            values,
            policy,
        }
    }

    /// The optimal time-dependent policy: `time_policy(r)[t][cell]` is the greedy action at step
    /// `t` (0-based, `horizon − t` steps to go); `[0]` is [`Solution::policy`].
    ///
    /// # Panics
    /// If `cell_rewards.len() != n_cells()`.
    pub fn time_policy(&self, cell_rewards: &[f32]) -> Vec<Vec<usize>> {
        let r = self.assert_rewards(cell_rewards);
        let mut rec = vec![Vec::new(); self.horizon];
        self.solve(&r, Some(&mut rec));
        rec
    }

    /// The expected episode score of the uniform-random policy from a uniform start.
    ///
    /// # Panics
    /// If `cell_rewards.len() != n_cells()`.
    pub fn random(&self, cell_rewards: &[f32]) -> f64 {
        let r = self.assert_rewards(cell_rewards);
        let n = self.n_cells;
        let mut v = vec![0.0; n];
        let mut nv = vec![0.0; n];
        // Mean over the four actions of Q(a) = (keep + 3·other)/4 · Σ_d w_d.
        let c = (self.keep + 3.0 * self.other) / N_ACTIONS as f64;
        for _ in 0..self.horizon {
            for (s, out) in nv.iter_mut().enumerate() {
                *out = c * self.w(&r, &v, s, 1.0).1;
            }
            std::mem::swap(&mut v, &mut nv);
        }
        mean(&v)
    }

    /// The exact expected episode score (undiscounted, `horizon` steps, uniform start) of a
    /// stationary policy (one action per cell).
    ///
    /// # Panics
    /// If the lengths are wrong or an action is `>= 4` (see [`Oracle::check_policy`]).
    pub fn evaluate(&self, cell_rewards: &[f32], policy: &[usize]) -> f64 {
        mean(&self.evaluate_values(cell_rewards, policy))
    }

    /// Like [`Oracle::evaluate`], per start cell.
    ///
    /// # Panics
    /// As [`Oracle::evaluate`].
    pub fn evaluate_values(&self, cell_rewards: &[f32], policy: &[usize]) -> Vec<f64> {
        let r = self.assert_rewards(cell_rewards);
        self.assert_policy(policy);
        let n = self.n_cells;
        let mut v = vec![0.0; n];
        let mut nv = vec![0.0; n];
        for _ in 0..self.horizon {
            for (s, out) in nv.iter_mut().enumerate() {
                let (w, sum) = self.w(&r, &v, s, 1.0);
                let a = policy[s];
                *out = self.keep * w[a] + self.other * (sum - w[a]);
            }
            std::mem::swap(&mut v, &mut nv);
        }
        v
    }

    /// `(evaluate − random) / (optimum − random)`: 1 is optimal, 0 is random (it can be
    /// negative). 1.0 when `optimum − random < 1e-9` (every policy is then as good as random).
    ///
    /// # Panics
    /// As [`Oracle::evaluate`].
    pub fn normalised(&self, cell_rewards: &[f32], policy: &[usize]) -> f64 {
        self.scores_for(cell_rewards, policy).normalised
    }

    fn scores_for(&self, cell_rewards: &[f32], policy: &[usize]) -> Scores {
        let optimum = self.optimum(cell_rewards).value;
        let random = self.random(cell_rewards);
        let value = self.evaluate(cell_rewards, policy);
        Scores {
            optimum,
            random,
            value,
            normalised: normalise(value, optimum, random),
        }
    }

    /// Optimum, random, the policy's value and its normalised score for a specification.
    ///
    /// # Panics
    /// If the spec refers to a missing objective or the policy is invalid (see
    /// [`Oracle::try_scores`]).
    pub fn scores(&self, spec: &Spec, policy: &[usize]) -> Scores {
        self.scores_for(&self.spec_rewards(spec), policy)
    }

    /// [`Oracle::scores`], with an error instead of a panic.
    ///
    /// # Errors
    /// [`Error::SpecObjective`], [`Error::TableLength`] or [`Error::InvalidAction`].
    pub fn try_scores(&self, spec: &Spec, policy: &[usize]) -> Result<Scores> {
        let r = self.try_spec_rewards(spec)?;
        self.check_policy(policy)?;
        Ok(self.scores_for(&r, policy))
    }

    /// The infinite-horizon optimal action values `Q*(cell, action)` for discount `gamma`,
    /// `Q(s, a) = Σ p(s' | s, a) (r(s') + γ max_a' Q(s', a'))`, by value iteration until the
    /// error bound `γ/(1−γ)·‖ΔV‖∞` is below `1e-12·max(1, ‖V‖∞)`.
    ///
    /// # Panics
    /// If `gamma` is not in `[0, 1)` or the length is wrong (see [`Oracle::try_q_discounted`]).
    pub fn q_discounted(&self, cell_rewards: &[f32], gamma: f64) -> Vec<[f64; 4]> {
        match self.try_q_discounted(cell_rewards, gamma) {
            Ok(q) => q,
            Err(e) => panic!("{e}"),
        }
    }

    /// [`Oracle::q_discounted`], with an error instead of a panic.
    ///
    /// # Errors
    /// [`Error::InvalidGamma`] or [`Error::TableLength`].
    pub fn try_q_discounted(&self, cell_rewards: &[f32], gamma: f64) -> Result<Vec<[f64; 4]>> {
        if !(0.0..1.0).contains(&gamma) {
            return Err(Error::InvalidGamma(gamma));
        }
        self.check_cell_rewards(cell_rewards)?;
        let r: Vec<f64> = cell_rewards.iter().map(|&x| x as f64).collect();
        let n = self.n_cells;
        let mut v = vec![0.0; n];
        let mut nv = vec![0.0; n];
        let bound = gamma / (1.0 - gamma);
        for _ in 0..100_000_000u64 {
            let mut delta: f64 = 0.0;
            let mut vmax: f64 = 0.0;
            for s in 0..n {
                let (w, sum) = self.w(&r, &v, s, gamma);
                let q = self.q(&w, sum);
                let best = max4(&q);
                delta = delta.max((best - v[s]).abs());
                vmax = vmax.max(best.abs());
                nv[s] = best;
            }
            std::mem::swap(&mut v, &mut nv);
            if delta * bound <= 1e-12 * vmax.max(1.0) {
                break;
            }
        }
        Ok((0..n)
            .map(|s| {
                let (w, sum) = self.w(&r, &v, s, gamma);
                self.q(&w, sum)
            })
            .collect())
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// Checks that every objective in `spec` is in `1..=n_objectives`.
fn check_objectives(spec: &Spec, n_objectives: usize) -> Result<()> {
    match spec {
        Spec::Obj(i) | Spec::NotObj(i) | Spec::Ge(i, _) | Spec::Le(i, _) => {
            if *i == 0 || *i > n_objectives {
                Err(Error::SpecObjective {
                    objective: *i,
                    n_objectives,
                })
            } else {
                Ok(())
            }
        }
        Spec::And(a, b) | Spec::Or(a, b) => {
            check_objectives(a, n_objectives)?;
            check_objectives(b, n_objectives)
        }
    }
}

fn sample_with(
    env: &NavEnv,
    cell_rewards: &[f32],
    episodes: usize,
    seed: u64,
    mut act: impl FnMut(usize, usize) -> usize,
) -> Vec<f64> {
    assert_eq!(
        cell_rewards.len(),
        env.n_cells(),
        "cell rewards: one entry per cell"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (moves, slip, horizon, n_cells) = (&env.moves, env.slip(), env.horizon(), env.n_cells());
    (0..episodes)
        .map(|_| {
            let mut cell = sample_start(n_cells, &mut rng);
            let mut score = 0.0f64;
            for t in 0..horizon {
                let a = act(t, cell);
                assert!(a < N_ACTIONS, "invalid action {a} at cell {cell}");
                cell = sample_next(moves, cell, a, slip, &mut rng);
                score += cell_rewards[cell] as f64;
            }
            score
        })
        .collect()
}

/// The score of each of `episodes` sampled episodes (uniform start, `horizon` steps, sum of
/// `cell_rewards` of the cells entered) under a stationary policy, from a [`ChaCha8Rng`] seeded
/// with `seed`.
///
/// # Panics
/// If `cell_rewards` or `policy` does not have one entry per cell, or an action is `>= 4`.
pub fn sample_scores(
    env: &NavEnv,
    cell_rewards: &[f32],
    policy: &[usize],
    episodes: usize,
    seed: u64,
) -> Vec<f64> {
    assert_eq!(policy.len(), env.n_cells(), "policy: one action per cell");
    sample_with(env, cell_rewards, episodes, seed, |_, c| policy[c])
}

/// The mean sampled episode score of a stationary policy (as the paper plots); see
/// [`sample_scores`]. NaN when `episodes` is 0.
///
/// # Panics
/// As [`sample_scores`].
pub fn sample_score(
    env: &NavEnv,
    cell_rewards: &[f32],
    policy: &[usize],
    episodes: usize,
    seed: u64,
) -> f64 {
    mean(&sample_scores(env, cell_rewards, policy, episodes, seed))
}

/// Sampled episode scores of a time-dependent policy, `policy[t][cell]` (as from
/// [`Oracle::time_policy`]).
///
/// # Panics
/// If `policy` has fewer than `horizon` steps, a step does not have one action per cell, or an
/// action is `>= 4`.
pub fn sample_scores_time_dependent(
    env: &NavEnv,
    cell_rewards: &[f32],
    policy: &[Vec<usize>],
    episodes: usize,
    seed: u64,
) -> Vec<f64> {
    assert!(policy.len() >= env.horizon(), "one policy per step");
    sample_with(env, cell_rewards, episodes, seed, |t, c| policy[t][c])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GridMap, ObsKind};

    fn env(size: usize, k: usize) -> NavEnv {
        NavEnv::new(GridMap::builtin(size).unwrap(), k, ObsKind::OneHot).unwrap()
    }

    fn o3() -> Spec {
        Spec::Obj(3)
    }

    fn road_not_right() -> Spec {
        // o1 >= .8 & o3 <= .6
        Spec::And(Box::new(Spec::Ge(1, 0.8)), Box::new(Spec::Le(3, 0.6)))
    }

    fn round2(x: f64) -> f64 {
        (x * 100.0).round() / 100.0
    }

    /// Checks that the optimum and the random value of `spec` (written `text`) on the 12×12 map
    /// with 3 objectives are `optimum` and `random` to two decimals.
    fn assert_done(spec: &Spec, text: &str, optimum: f64, random: f64) {
        let e = env(12, 3);
        let o = Oracle::new(&e);
        let r = o.spec_rewards(spec);
        let opt = o.optimum(&r).value;
        let rnd = o.random(&r);
        println!("{text}: optimum {opt:.6}, random {rnd:.6}");
        assert_eq!(round2(opt), optimum, "optimum {opt}");
        assert_eq!(round2(rnd), random, "random {rnd}");
    }

    #[test]
    fn done_when_o3() {
        assert_done(&o3(), "o3", 33.88, 18.00);
    }

    #[test]
    fn done_when_road_not_right() {
        assert_done(&road_not_right(), "o1 >= .8 & o3 <= .6", 32.90, 6.25);
    }

    #[test]
    fn parsed_specs_agree_with_ast() {
        let e = env(12, 3);
        let o = Oracle::new(&e);
        let parsed = spec_lang::parse("o1 >= .8 & o3 <= .6").unwrap();
        assert_eq!(o.spec_rewards(&parsed), o.spec_rewards(&road_not_right()));
    }

    #[test]
    fn spec_objectives_checked() {
        let o = Oracle::new(&env(12, 2));
        assert_eq!(
            o.try_spec_rewards(&Spec::Obj(3)),
            Err(Error::SpecObjective {
                objective: 3,
                n_objectives: 2
            })
        );
        assert!(o.try_spec_rewards(&Spec::NotObj(0)).is_err());
        let nested = Spec::Or(Box::new(Spec::Obj(1)), Box::new(Spec::Le(5, 0.5)));
        assert!(o.try_spec_rewards(&nested).is_err());
        assert!(o.try_scores(&nested, &[0; 144]).is_err());
        assert!(o.try_scores(&Spec::Obj(1), &[0; 143]).is_err());
        assert_eq!(
            o.try_scores(&Spec::Obj(1), &[4; 144]),
            Err(Error::InvalidAction { cell: 0, action: 4 })
        );
        assert_eq!(o.spec_rewards(&Spec::Obj(2)).len(), 144);
        assert!(o.check_cell_rewards(&[0.0; 3]).is_err());
        assert!(o.try_q_discounted(&[0.0; 144], 1.0).is_err());
        assert!(o.try_q_discounted(&[0.0; 144], f64::NAN).is_err());
    }

    #[test]
    fn optimum_bounds_every_stationary_policy() {
        let e = env(12, 3);
        let o = Oracle::new(&e);
        for spec in [
            o3(),
            road_not_right(),
            Spec::Obj(1),
            Spec::NotObj(2),
            Spec::Ge(2, 1.0),
        ] {
            let r = o.spec_rewards(&spec);
            let sol = o.optimum(&r);
            let v0 = o.evaluate(&r, &sol.policy);
            assert!(v0 <= sol.value + 1e-9, "{spec:?}: {v0} > {}", sol.value);
            // The t = 0 greedy policy is nearly optimal for these simple specs.
            assert!(v0 >= sol.value - 0.02 * sol.value.abs() - 1e-9, "{spec:?}");
            assert!(o.random(&r) <= sol.value + 1e-9);
            for a in 0..4 {
                assert!(o.evaluate(&r, &vec![a; 144]) <= sol.value + 1e-9);
            }
            // Optimal per cell too.
            let vals = o.evaluate_values(&r, &sol.policy);
            for (x, y) in vals.iter().zip(&sol.values) {
                assert!(x <= &(y + 1e-9));
            }
            assert!((o.normalised(&r, &sol.policy) - 1.0).abs() < 0.05);
        }
    }

    #[test]
    fn time_policy_attains_the_optimum_exactly_in_expectation() {
        let e = env(5, 2);
        let o = Oracle::new(&e);
        let r = o.spec_rewards(&Spec::Obj(1));
        let sol = o.optimum(&r);
        let tp = o.time_policy(&r);
        assert_eq!(tp.len(), 15);
        assert_eq!(tp[0], sol.policy);
        let s = sample_scores_time_dependent(&e, &r, &tp, 40_000, 3);
        let (m, se) = mean_se(&s);
        assert!(
            (m - sol.value).abs() < 5.0 * se + 1e-9,
            "{m} vs {}",
            sol.value
        );
    }

    #[test]
    fn random_equals_mean_over_constant_rewards_and_hand_values() {
        // With a constant reward c every policy scores c * horizon.
        let e = env(12, 3);
        let o = Oracle::new(&e);
        let r = vec![0.5f32; 144];
        assert!((o.random(&r) - 18.0).abs() < 1e-9);
        assert!((o.optimum(&r).value - 18.0).abs() < 1e-9);
        assert!((o.evaluate(&r, &[2; 144]) - 18.0).abs() < 1e-9);
        assert_eq!(o.normalised(&r, &[2; 144]), 1.0);
        // Ties go to the lowest action: everything is "up".
        assert!(o.optimum(&r).policy.iter().all(|&a| a == 0));
        // o3 policy mostly goes right.
        let r3 = o.spec_rewards(&o3());
        let p = o.optimum(&r3).policy;
        assert!(p.iter().filter(|&&a| a == 3).count() >= 132);
    }

    #[test]
    fn evaluate_matches_a_generic_backup_with_transitions() {
        // Cross-check the specialised backup against `NavEnv::transitions`.
        let e = env(5, 2).with_slip(0.3).unwrap().with_horizon(9).unwrap();
        let o = Oracle::new(&e);
        let r = o.spec_rewards(&Spec::NotObj(2));
        let policy: Vec<usize> = (0..25).map(|c| (c * 7) % 4).collect();
        let mut v = vec![0.0f64; 25];
        let mut vopt = vec![0.0f64; 25];
        for _ in 0..9 {
            v = (0..25)
                .map(|s| {
                    e.transitions(s, policy[s])
                        .iter()
                        .map(|&(n, p)| p * (r[n] as f64 + v[n]))
                        .sum()
                })
                .collect();
            vopt = (0..25)
                .map(|s| {
                    (0..4)
                        .map(|a| {
                            e.transitions(s, a)
                                .iter()
                                .map(|&(n, p)| p * (r[n] as f64 + vopt[n]))
                                .sum::<f64>()
                        })
                        .fold(f64::NEG_INFINITY, f64::max)
                })
                .collect();
        }
        assert!((o.evaluate(&r, &policy) - mean(&v)).abs() < 1e-12);
        assert!((o.optimum(&r).value - mean(&vopt)).abs() < 1e-12);
    }

    fn mean_se(s: &[f64]) -> (f64, f64) {
        let m = mean(s);
        let var = s.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (s.len() - 1) as f64;
        (m, (var / s.len() as f64).sqrt())
    }

    #[test]
    fn sampled_scores_converge_to_evaluate() {
        for (size, k, spec) in [
            (12, 3, o3()),
            (12, 3, road_not_right()),
            (20, 6, Spec::Obj(5)),
        ] {
            let e = env(size, k);
            let o = Oracle::new(&e);
            let r = o.spec_rewards(&spec);
            for policy in [o.optimum(&r).policy, vec![1; size * size]] {
                let exact = o.evaluate(&r, &policy);
                let s = sample_scores(&e, &r, &policy, 20_000, 11);
                let (m, se) = mean_se(&s);
                // 5 standard errors: a false failure has probability < 1e-6.
                assert!(
                    (m - exact).abs() < 5.0 * se + 1e-9,
                    "{size}x{size} {spec:?}: sampled {m} ± {se}, exact {exact}"
                );
                assert_eq!(sample_score(&e, &r, &policy, 20_000, 11), m);
            }
        }
    }

    #[test]
    fn q_discounted_satisfies_bellman() {
        let e = env(12, 3);
        let o = Oracle::new(&e);
        let r = o.spec_rewards(&road_not_right());
        for gamma in [0.0, 0.5, 0.9, 0.99] {
            let q = o.q_discounted(&r, gamma);
            assert_eq!(q.len(), 144);
            let v: Vec<f64> = q
                .iter()
                .map(|x| x.iter().copied().fold(f64::NEG_INFINITY, f64::max))
                .collect();
            for (s, qs) in q.iter().enumerate() {
                for (a, &qsa) in qs.iter().enumerate() {
                    let target: f64 = e
                        .transitions(s, a)
                        .iter()
                        .map(|&(n, p)| p * (r[n] as f64 + gamma * v[n]))
                        .sum();
                    assert!(
                        (qsa - target).abs() < 1e-9,
                        "γ={gamma} s={s} a={a}: {qsa} vs {target}"
                    );
                }
            }
            // Values are bounded by 1/(1-γ).
            assert!(
                v.iter()
                    .all(|&x| (0.0..=1.0 / (1.0 - gamma) + 1e-9).contains(&x))
            );
        }
        // γ = 0 is the expected immediate reward.
        let q0 = o.q_discounted(&r, 0.0);
        let t = e.transitions(40, 2);
        let want: f64 = t.iter().map(|&(n, p)| p * r[n] as f64).sum();
        assert!((q0[40][2] - want).abs() < 1e-15);
    }

    #[test]
    fn normalise_edge_cases() {
        assert_eq!(normalise(5.0, 10.0, 0.0), 0.5);
        assert_eq!(normalise(3.0, 3.0, 3.0), 1.0);
        assert_eq!(normalise(-1.0, 1.0, 0.0), -1.0);
    }

    #[test]
    fn scores_are_consistent_and_serialise() {
        let e = env(12, 3);
        let o = Oracle::new(&e);
        let sol = o.optimum(&o.spec_rewards(&o3()));
        let s = o.scores(&o3(), &sol.policy);
        assert!((s.optimum - 33.879).abs() < 1e-3);
        assert!((s.random - 18.0).abs() < 1e-5);
        assert!(s.value <= s.optimum && s.value > 33.0);
        assert!(s.normalised > 0.95 && s.normalised <= 1.0);
        let json = serde_json::to_string(&s).unwrap();
        assert!(json.contains("\"normalised\""));
        let sj = serde_json::to_string(&sol).unwrap();
        assert!(sj.contains("\"policy\""));
    }
}

#[cfg(test)]
mod proptests {
    use super::*;
    use crate::{CellKind, GridMap, ObsKind};
    use proptest::prelude::*;

    fn arb_map() -> impl Strategy<Value = GridMap> {
        (2usize..10).prop_flat_map(|n| {
            (proptest::collection::vec(0u8..3, n * n), 0..n * n, 0..n * n).prop_map(
                move |(kinds, road, hazard)| {
                    let mut cells: Vec<CellKind> = kinds
                        .into_iter()
                        .map(|k| [CellKind::Plain, CellKind::Road, CellKind::Hazard][k as usize])
                        .collect();
                    cells[road] = CellKind::Road;
                    if hazard != road {
                        cells[hazard] = CellKind::Hazard;
                    } else {
                        cells[(road + 1) % (n * n)] = CellKind::Hazard;
                    }
                    GridMap::from_cells(n, cells).unwrap()
                },
            )
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn any_map_round_trips_and_has_unit_rewards(map in arb_map(), k in 1usize..=6) {
            prop_assert_eq!(GridMap::parse(&map.to_string()).unwrap(), map.clone());
            let env = NavEnv::new(map, k, ObsKind::OneHot).unwrap();
            prop_assert!(env.rewards().iter().all(|&r| (0.0..=1.0).contains(&r)));
        }

        #[test]
        fn random_and_stationary_policies_never_beat_the_optimum(
            map in arb_map(),
            obj in 1usize..=6,
            seed in any::<u64>(),
        ) {
            let env = NavEnv::new(map, 6, ObsKind::Coords).unwrap();
            let o = Oracle::new(&env);
            let r = o.spec_rewards(&Spec::Obj(obj));
            let opt = o.optimum(&r);
            let rnd = o.random(&r);
            prop_assert!(rnd <= opt.value + 1e-9);
            let policy: Vec<usize> = (0..env.n_cells())
                .map(|c| (sub(seed, c) % 4) as usize)
                .collect();
            let v = o.evaluate(&r, &policy);
            prop_assert!(v <= opt.value + 1e-9);
            prop_assert!(o.evaluate(&r, &opt.policy) <= opt.value + 1e-9);
            prop_assert!(opt.value <= env.horizon() as f64 + 1e-9);
            prop_assert!(o.normalised(&r, &opt.policy) <= 1.0 + 1e-9);
        }
    }

    fn sub(seed: u64, c: usize) -> u64 {
        crate::sub_seed(seed, c)
    }
}
