//! Exact successor features and generalised policy improvement over a world's reward alphabet.
//!
//! Every world here emits its reward vectors from a small finite set, its *reward alphabet*
//! ([`RewardAlphabet`]). A spec's reward at a step depends on that step's reward vector only, so
//! a spec is a linear task over the one-hot of the vector's alphabet index, with weights its
//! values on the alphabet: its [`fingerprint`]. [`DiscountedModel`] holds the states reachable
//! from the start distribution (ignoring the horizon) with their outcomes as alphabet indices,
//! and solves the discounted problems exactly: value iteration for a weight vector
//! ([`DiscountedModel::optimal_policy`]), the successor features of a stationary policy
//! ([`DiscountedModel::successor_features`], stored as `f32`, swept in `f64`), and the GPI policy
//! of a set of them for any weights ([`DiscountedModel::gpi_policy`], Barreto et al. 2017).
//! [`DiscountedModel::reached_policies`] hands such policies to [`TabularOracle`], which scores
//! them as the project scores every policy (finite horizon, undiscounted).
//!
//! ```
//! use morl_env::{DiscountedModel, GridMap, NavEnv, ObsKind, TabularOracle, fingerprint, normalise};
//! use spec_lang::{CompiledSpec, parse};
//!
//! let env = NavEnv::new(GridMap::builtin(5)?, 2, ObsKind::OneHot)?;
//! let model = DiscountedModel::new(&env, 64)?;
//! let spec = CompiledSpec::new(&parse("o1 & !o2").unwrap());
//! let w = fingerprint(&spec, model.alphabet());
//! let sf = model.successor_features(&model.optimal_policy(&w, 0.95, 1e-9)?, 0.95, 1e-9)?;
//! let gpi = model.gpi_policy(&[sf], &w);
//! let oracle = TabularOracle::new(&env)?;
//! let policy = model.reached_policies(&oracle, &[gpi])?.remove(0);
//! let (best, random) = oracle.optimum_and_random(&spec);
//! assert!(normalise(oracle.evaluate(&spec, &policy), best, random) > 0.9);
//! # Ok::<(), morl_env::Error>(())
//! ```

use std::collections::HashMap;

use crate::error::{Error, Result};
use crate::grid::oracle::TIE_TOLERANCE;
use crate::model::{Outcome, TabularModel};
use crate::tabular::{ReachedPolicy, Scalarisation, TabularOracle};

/// [`RewardAlphabet::insert`] met one distinct reward vector more than the alphabet's cap.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{count} distinct reward vectors, more than the alphabet cap of {cap}")]
pub struct AlphabetFull {
    /// The configured cap.
    pub cap: usize,
    /// The number of distinct vectors met (from [`RewardAlphabet::insert`]: `cap + 1`; from
    /// [`DiscountedModel::new`]: all that the reachable states emit).
    pub count: usize,
}

/// The distinct reward vectors of a world, indexed in the order of first appearance (bit-exact
/// `f32` equality), at most a configured cap of them.
#[derive(Clone, Debug, PartialEq)]
pub struct RewardAlphabet {
    n_objectives: usize,
    cap: usize,
    /// Row-major `[len × n_objectives]`.
    rows: Vec<f32>,
    index: HashMap<Vec<u32>, usize>,
}

impl RewardAlphabet {
    /// An empty alphabet of `n_objectives`-vectors holding at most `cap` of them.
    pub fn new(n_objectives: usize, cap: usize) -> RewardAlphabet {
        RewardAlphabet {
            n_objectives,
            cap,
            rows: Vec::new(),
            index: HashMap::new(),
        }
    }

    /// The alphabet of every outcome of non-zero probability of the states reachable from
    /// `model`'s start distribution (breadth-first over all actions, ignoring the horizon; a
    /// terminated outcome's next state is not explored), as [`DiscountedModel::new`] finds it.
    ///
    /// # Errors
    /// As [`DiscountedModel::new`].
    pub fn of_model<M: TabularModel + ?Sized>(model: &M, cap: usize) -> Result<RewardAlphabet> {
        Ok(DiscountedModel::new(model, cap)?.alphabet)
    }

    /// The number of objectives of its vectors.
    pub fn n_objectives(&self) -> usize {
        self.n_objectives
    }

    /// The configured cap.
    pub fn cap(&self) -> usize {
        self.cap
    }

    /// The number of distinct vectors.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether it holds no vector.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The vectors, by index.
    pub fn vectors(&self) -> std::slice::ChunksExact<'_, f32> {
        self.rows.chunks_exact(self.n_objectives.max(1))
    }

    /// The vectors, by index, row-major (`n_objectives` values each).
    pub fn rows(&self) -> &[f32] {
        &self.rows
    }

    /// The index of `reward`, if it is in the alphabet.
    pub fn index_of(&self, reward: &[f32]) -> Option<usize> {
        self.index.get(&bits(reward)).copied()
    }

    /// The index of `reward`, added as the next index if new.
    ///
    /// # Errors
    /// [`AlphabetFull`] if it is new and the alphabet already holds `cap` vectors.
    ///
    /// # Panics
    /// If `reward` does not have `n_objectives` values.
    pub fn insert(&mut self, reward: &[f32]) -> std::result::Result<usize, AlphabetFull> {
        match self.index_of(reward) {
            Some(i) => Ok(i),
            None if self.len() >= self.cap => Err(AlphabetFull {
                cap: self.cap,
                count: self.len() + 1,
            }),
            None => Ok(self.intern(reward)),
        }
    }

    /// [`RewardAlphabet::insert`] without the cap (checked once at the end by
    /// [`RewardAlphabet::check_cap`], to count everything a model emits).
    fn intern(&mut self, reward: &[f32]) -> usize {
        assert_eq!(
            reward.len(),
            self.n_objectives,
            "a reward vector of {} values for an alphabet of {}-vectors",
            reward.len(),
            self.n_objectives
        );
        let next = self.index.len();
        *self.index.entry(bits(reward)).or_insert_with(|| {
            self.rows.extend_from_slice(reward);
            next
        })
    }

    fn check_cap(&self) -> std::result::Result<(), AlphabetFull> {
        if self.len() > self.cap {
            return Err(AlphabetFull {
                cap: self.cap,
                count: self.len(),
            });
        }
        Ok(())
    }
}

/// The bit patterns of a vector: the key of bit-exact equality.
fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// A spec's value on each vector of `alphabet`: its weights as a linear task over the one-hot of
/// the alphabet index.
///
/// # Panics
/// If `spec` reads an objective the alphabet's vectors do not have.
pub fn fingerprint<S: Scalarisation + ?Sized>(spec: &S, alphabet: &RewardAlphabet) -> Vec<f64> {
    let k = alphabet.n_objectives();
    assert!(
        spec.max_objective() <= k,
        "the spec reads o{}, but the alphabet's vectors have {k} objectives",
        spec.max_objective()
    );
    let mut out = vec![0f32; alphabet.len()];
    spec.scalarise(alphabet.rows(), k, &mut out);
    out.into_iter().map(f64::from).collect()
}

/// One stored outcome of a [`DiscountedModel`]'s state-action pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// Its probability (non-zero).
    pub prob: f64,
    /// The next state's reachable index, or [`Transition::END`] when the outcome terminates.
    pub next: u32,
    /// The alphabet index of its reward vector.
    pub symbol: u32,
}

impl Transition {
    /// The `next` of a terminated outcome: no bootstrap after it.
    pub const END: u32 = u32::MAX;

    /// Whether the outcome terminates the episode.
    pub fn terminated(&self) -> bool {
        self.next == Transition::END
    }
}

/// The successor features `ψ^π(s)` of a stationary policy on a [`DiscountedModel`]'s reachable
/// states: the expected discounted count of each alphabet symbol from `s` on, stored as `f32`
/// (`len()` values per state; computed in `f64`, within `tol` of the exact ones before rounding).
#[derive(Clone, Debug, PartialEq)]
pub struct SuccessorFeatures {
    dim: usize,
    gamma: f64,
    /// Row-major `[n_states × dim]`.
    psi: Vec<f32>,
}

impl SuccessorFeatures {
    /// The number of features per state (the alphabet's size).
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The discount they were computed for.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// `ψ^π(s)` of reachable state `s`.
    pub fn psi(&self, s: usize) -> &[f32] {
        &self.psi[s * self.dim..(s + 1) * self.dim]
    }

    /// The policy's discounted value `ψ^π(s) · w` of every reachable state for weights `w`.
    ///
    /// # Panics
    /// If `w` does not have `dim()` values.
    pub fn values(&self, w: &[f64]) -> Vec<f64> {
        assert_eq!(w.len(), self.dim, "weights of the wrong length");
        self.psi
            .chunks_exact(self.dim)
            .map(|p| p.iter().zip(w).map(|(&x, &y)| f64::from(x) * y).sum())
            .collect()
    }
}

/// The reachable part of a [`TabularModel`] with its outcomes over its reward alphabet, and the
/// exact discounted solves on it.
///
/// [`DiscountedModel::new`] enumerates once, breadth-first over all actions from the start
/// distribution and ignoring the horizon, the reachable states (numbered `0..` in the order
/// found; [`DiscountedModel::states`] gives their model ids) and stores per (state, action) its
/// outcomes of non-zero probability as [`Transition`]s. Policies are one action per reachable
/// state. The sweeps are in place (Gauss–Seidel, last state first) and stop when the values are
/// within a tolerance `tol` of the fixed point (`γ/(1−γ)·‖ΔV‖∞ ≤ tol`, or the number of sweeps
/// after which a γ-contraction from zero is within `tol`).
#[derive(Clone, Debug)]
pub struct DiscountedModel {
    name: String,
    n_actions: usize,
    /// Model ids of the reachable states, by reachable index.
    states: Vec<usize>,
    index: HashMap<usize, u32>,
    /// `offsets[s * n_actions + a]..offsets[s * n_actions + a + 1]`: the outcomes of `(s, a)`.
    offsets: Vec<u32>,
    transitions: Vec<Transition>,
    alphabet: RewardAlphabet,
}

fn model_error(env: &str, problem: String) -> Error {
    Error::Model {
        env: env.to_string(),
        problem,
    }
}

/// The reachable index of model state `s`, numbered next if new.
fn intern_state(index: &mut HashMap<usize, u32>, states: &mut Vec<usize>, s: usize) -> u32 {
    *index.entry(s).or_insert_with(|| {
        states.push(s);
        (states.len() - 1) as u32
    })
}

impl DiscountedModel {
    /// Enumerates the reachable part of `model` and its reward alphabet (see the type's docs).
    ///
    /// # Errors
    /// [`Error::Model`] naming the environment: no actions, an empty start distribution, a state
    /// `>= n_states()`, a state-action pair with no outcomes or a reward vector of the wrong
    /// length (naming the state and the action), more than `2^32 − 2` states or outcomes, or more
    /// distinct reward vectors than `cap` (naming the cap and the count, [`AlphabetFull`]).
    /// Probabilities and reward ranges are [`TabularOracle::new`]'s to check.
    pub fn new<M: TabularModel + ?Sized>(model: &M, cap: usize) -> Result<DiscountedModel> {
        let name = model.name();
        let (n_actions, k, n_states) = (model.n_actions(), model.n_objectives(), model.n_states());
        if n_actions == 0 {
            return Err(model_error(&name, "no actions".into()));
        }
        let mut alphabet = RewardAlphabet::new(k, cap);
        let (mut index, mut states) = (HashMap::new(), Vec::new());
        let mut starts = Vec::new();
        model.start_distribution(&mut starts);
        for &(s, p) in &starts {
            if s >= n_states {
                return Err(model_error(
                    &name,
                    format!("start state {s} is not below n_states() = {n_states}"),
                ));
            }
            if p > 0.0 {
                intern_state(&mut index, &mut states, s);
            }
        }
        if states.is_empty() {
            return Err(model_error(&name, "empty start distribution".into()));
        }
        let mut offsets = vec![0u32];
        let mut transitions = Vec::new();
        let (mut outs, mut rews): (Vec<Outcome>, Vec<f32>) = (Vec::new(), Vec::new());
        let mut i = 0;
        while i < states.len() {
            let s = states[i];
            for a in 0..n_actions {
                outs.clear();
                rews.clear();
                model.outcomes(s, a, &mut outs, &mut rews);
                if outs.is_empty() || rews.len() != outs.len() * k {
                    return Err(model_error(
                        &name,
                        format!(
                            "state {s}, action {a}: {} outcomes with {} reward values ({k} objectives each)",
                            outs.len(),
                            rews.len()
                        ),
                    ));
                }
                for (o, r) in outs.iter().zip(rews.chunks_exact(k)) {
                    if o.next >= n_states {
                        return Err(model_error(
                            &name,
                            format!(
                                "state {s}, action {a}: next state {} is not below n_states() = {n_states}",
                                o.next
                            ),
                        ));
                    }
                    if o.prob == 0.0 {
                        continue;
                    }
                    let next = if o.terminated {
                        Transition::END
                    } else {
                        intern_state(&mut index, &mut states, o.next)
                    };
                    transitions.push(Transition {
                        prob: o.prob,
                        next,
                        symbol: alphabet.intern(r) as u32,
                    });
                }
                if states.len() >= Transition::END as usize
                    || transitions.len() >= u32::MAX as usize
                {
                    return Err(model_error(
                        &name,
                        "more than 2^32 − 2 states or outcomes".into(),
                    ));
                }
                offsets.push(transitions.len() as u32);
            }
            i += 1;
        }
        alphabet
            .check_cap()
            .map_err(|e| model_error(&name, e.to_string()))?;
        Ok(DiscountedModel {
            name,
            n_actions,
            states,
            index,
            offsets,
            transitions,
            alphabet,
        })
    }

    /// The environment's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The number of actions.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The number of reachable states.
    pub fn n_reached(&self) -> usize {
        self.states.len()
    }

    /// The model ids of the reachable states, by reachable index.
    pub fn states(&self) -> &[usize] {
        &self.states
    }

    /// The reachable index of model state `state`, if it is reachable.
    pub fn index_of(&self, state: usize) -> Option<usize> {
        self.index.get(&state).map(|&i| i as usize)
    }

    /// The reward alphabet of the reachable states' outcomes.
    pub fn alphabet(&self) -> &RewardAlphabet {
        &self.alphabet
    }

    /// The outcomes of action `a` in reachable state `s`.
    pub fn outcomes(&self, s: usize, a: usize) -> &[Transition] {
        let sa = s * self.n_actions + a;
        &self.transitions[self.offsets[sa] as usize..self.offsets[sa + 1] as usize]
    }

    /// `Q(s, a) = Σ p (w[symbol] + γ·[not terminated]·v(next))`: one step of lookahead from the
    /// state values `v`.
    pub fn lookahead(&self, s: usize, a: usize, w: &[f64], v: &[f64], gamma: f64) -> f64 {
        self.outcomes(s, a)
            .iter()
            .map(|t| {
                let after = if t.terminated() {
                    0.0
                } else {
                    gamma * v[t.next as usize]
                };
                t.prob * (w[t.symbol as usize] + after)
            })
            .sum()
    }

    /// The optimal discounted state values `V*` for weights `w` over the alphabet (the reward of
    /// an outcome is `w[symbol]`), by in-place value iteration to within `tol`.
    ///
    /// # Errors
    /// [`Error::InvalidGamma`] if `gamma` is not in `[0, 1)`.
    ///
    /// # Panics
    /// If `w` does not have one value per alphabet vector, or `tol` is not positive.
    pub fn optimal_values(&self, w: &[f64], gamma: f64, tol: f64) -> Result<Vec<f64>> {
        self.check_weights(w);
        let mut v = vec![0.0; self.n_reached()];
        let bound = w.iter().fold(0f64, |m, x| m.max(x.abs()));
        sweep_to_fixed_point(gamma, tol, bound, || {
            let mut delta = 0f64;
            for s in (0..v.len()).rev() {
                let best = (0..self.n_actions)
                    .map(|a| self.lookahead(s, a, w, &v, gamma))
                    .fold(f64::NEG_INFINITY, f64::max);
                delta = delta.max((best - v[s]).abs());
                v[s] = best;
            }
            delta
        })?;
        Ok(v)
    }

    /// A discount-`gamma`-optimal stationary policy for weights `w`: greedy on
    /// [`DiscountedModel::optimal_values`] (ties as [`crate::TIE_TOLERANCE`] says: to the lowest
    /// action).
    ///
    /// # Errors
    /// As [`DiscountedModel::optimal_values`].
    ///
    /// # Panics
    /// As [`DiscountedModel::optimal_values`].
    pub fn optimal_policy(&self, w: &[f64], gamma: f64, tol: f64) -> Result<Vec<usize>> {
        let v = self.optimal_values(w, gamma, tol)?;
        Ok(self.improve(w, std::iter::once((v, gamma))))
    }

    /// The successor features of the stationary `policy` (one action per reachable state) for
    /// discount `gamma`, by in-place sweeps to within `tol` per feature:
    /// `ψ(s) = Σ p (onehot(symbol) + γ·[not terminated]·ψ(next))` with the policy's action.
    ///
    /// # Errors
    /// [`Error::InvalidGamma`] if `gamma` is not in `[0, 1)`.
    ///
    /// # Panics
    /// If `policy` does not have one action below `n_actions()` per reachable state, or `tol` is
    /// not positive.
    pub fn successor_features(
        &self,
        policy: &[usize],
        gamma: f64,
        tol: f64,
    ) -> Result<SuccessorFeatures> {
        self.check_policy(policy);
        let d = self.alphabet.len();
        let mut psi = vec![0f64; self.n_reached() * d];
        let mut row = vec![0f64; d];
        sweep_to_fixed_point(gamma, tol, 1.0, || {
            let mut delta = 0f64;
            for s in (0..policy.len()).rev() {
                self.psi_lookahead(s, policy[s], gamma, &psi, &mut row);
                for (old, &new) in psi[s * d..(s + 1) * d].iter_mut().zip(&row) {
                    delta = delta.max((new - *old).abs());
                    *old = new;
                }
            }
            delta
        })?;
        Ok(SuccessorFeatures {
            dim: d,
            gamma,
            psi: psi.into_iter().map(|x| x as f32).collect(),
        })
    }

    /// `ψ(s, a) · w`: the action value for weights `w` of taking `a` in `s`, then following the
    /// policy of `sf` (one step of lookahead on its features).
    ///
    /// # Panics
    /// If `sf` is not of this model's size or `w` not of the alphabet's.
    pub fn sf_q(&self, sf: &SuccessorFeatures, s: usize, a: usize, w: &[f64]) -> f64 {
        self.check_weights(w);
        let mut row = vec![0f64; sf.dim];
        self.psi_lookahead(s, a, sf.gamma, &sf.psi, &mut row);
        row.iter().zip(w).map(|(x, y)| x * y).sum()
    }

    /// The GPI policy of `sfs` for weights `w`: in each reachable state the action maximising
    /// `max_k ψ_k(s, a) · w` (ties as [`crate::TIE_TOLERANCE`] says: to the lowest action; the
    /// `f32` features decide closer calls by their rounding). Its discounted value is at least
    /// every `π_k`'s in every state, up to the features' tolerance and rounding.
    ///
    /// # Panics
    /// If `sfs` is empty or of another model's size, or `w` not of the alphabet's size.
    pub fn gpi_policy(&self, sfs: &[SuccessorFeatures], w: &[f64]) -> Vec<usize> {
        assert!(!sfs.is_empty(), "GPI over no successor features");
        self.check_weights(w);
        self.improve(w, sfs.iter().map(|sf| (sf.values(w), sf.gamma)))
    }

    /// The model's reached policies of `policies` (one action per reachable state each), for
    /// scoring with `oracle` (which must be of the same model).
    ///
    /// # Errors
    /// As [`TabularOracle::reach`].
    ///
    /// # Panics
    /// If `oracle` reaches a state this model does not (another model's oracle).
    pub fn reached_policies(
        &self,
        oracle: &TabularOracle,
        policies: &[Vec<usize>],
    ) -> Result<Vec<ReachedPolicy>> {
        oracle.reach(policies.len(), &mut |pairs| {
            pairs
                .iter()
                .map(|&(p, s)| {
                    let i = self
                        .index_of(s)
                        .expect("the oracle reaches a state the discounted model does not");
                    policies[p][i]
                })
                .collect()
        })
    }

    /// `Σ p (onehot(symbol) + γ·[not terminated]·ψ(next))` over the outcomes of `(s, a)` into
    /// `out`, from features `psi` (row-major, one row per reachable state).
    fn psi_lookahead<T: Copy + Into<f64>>(
        &self,
        s: usize,
        a: usize,
        gamma: f64,
        psi: &[T],
        out: &mut [f64],
    ) {
        let d = out.len();
        assert_eq!(psi.len(), self.n_reached() * d, "features of another model");
        out.fill(0.0);
        for t in self.outcomes(s, a) {
            out[t.symbol as usize] += t.prob;
            if !t.terminated() {
                let g = t.prob * gamma;
                let next = &psi[t.next as usize * d..(t.next as usize + 1) * d];
                for (o, &x) in out.iter_mut().zip(next) {
                    *o += g * x.into();
                }
            }
        }
    }

    /// The greedy policy on the best of several value functions `(v, γ)`: per state the action
    /// maximising `max_k lookahead(s, a, w, v_k, γ_k)`; actions within [`TIE_TOLERANCE`] (relative
    /// to `max(1, |best|)`) of the best count as tied, and ties go to the lowest action, as in the
    /// project's oracles. The functions are consumed one at a time.
    fn improve<V: AsRef<[f64]>>(
        &self,
        w: &[f64],
        functions: impl Iterator<Item = (V, f64)>,
    ) -> Vec<usize> {
        let na = self.n_actions;
        let mut q = vec![f64::NEG_INFINITY; self.n_reached() * na];
        for (v, gamma) in functions {
            let v = v.as_ref();
            assert_eq!(v.len(), self.n_reached(), "values of another model");
            for (s, qs) in q.chunks_exact_mut(na).enumerate() {
                for (a, x) in qs.iter_mut().enumerate() {
                    *x = x.max(self.lookahead(s, a, w, v, gamma));
                }
            }
        }
        q.chunks_exact(na)
            .map(|qs| {
                let best = qs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let tie = TIE_TOLERANCE * best.abs().max(1.0);
                qs.iter().position(|&x| x >= best - tie).unwrap_or(0)
            })
            .collect()
    }

    fn check_weights(&self, w: &[f64]) {
        assert_eq!(
            w.len(),
            self.alphabet.len(),
            "{} weights for an alphabet of {} vectors",
            w.len(),
            self.alphabet.len()
        );
    }

    fn check_policy(&self, policy: &[usize]) {
        assert_eq!(
            policy.len(),
            self.n_reached(),
            "a policy of {} actions for {} reachable states",
            policy.len(),
            self.n_reached()
        );
        if let Some(s) = policy.iter().position(|&a| a >= self.n_actions) {
            panic!(
                "action {} in reachable state {s}, but the actions are 0..{}",
                policy[s], self.n_actions
            );
        }
    }
}

/// Runs in-place sweeps of a γ-contraction started from zero (`sweep` does one and returns its
/// largest change) until the values are within `tol` of the fixed point: the change `Δ` of the
/// last sweep has `γ/(1−γ)·Δ ≤ tol`, or as many sweeps have run as take an initial error of
/// `bound/(1−γ)` (`bound`: the largest reward) below `tol` (which rounding may need).
///
/// # Errors
/// [`Error::InvalidGamma`] if `gamma` is not in `[0, 1)`.
///
/// # Panics
/// If `tol` is not positive.
fn sweep_to_fixed_point(
    gamma: f64,
    tol: f64,
    bound: f64,
    mut sweep: impl FnMut() -> f64,
) -> Result<()> {
    if !(0.0..1.0).contains(&gamma) {
        return Err(Error::InvalidGamma(gamma));
    }
    assert!(tol > 0.0, "the tolerance must be positive, got {tol}");
    let initial = bound / (1.0 - gamma);
    let most = if gamma == 0.0 || initial <= tol {
        1
    } else {
        ((tol / initial).ln() / gamma.ln()).ceil() as usize + 1
    };
    for _ in 0..most {
        if sweep() * gamma <= tol * (1.0 - gamma) {
            break;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GridMap, MoEnv, NavEnv, ObsKind, Oracle, ResourceGathering, Weighted};
    use proptest::prelude::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use spec_lang::CompiledSpec;

    fn nav5() -> NavEnv {
        NavEnv::new(GridMap::builtin(5).unwrap(), 2, ObsKind::OneHot).unwrap()
    }

    fn random_weights(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
        (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
    }

    #[test]
    fn an_alphabet_indexes_vectors_in_order_of_first_appearance_up_to_its_cap() {
        let mut a = RewardAlphabet::new(2, 3);
        assert!(a.is_empty());
        assert_eq!(a.insert(&[0.5, 1.0]), Ok(0));
        assert_eq!(a.insert(&[0.0, 0.0]), Ok(1));
        assert_eq!(a.insert(&[0.5, 1.0]), Ok(0));
        // Bit-exact: −0 is not 0.
        assert_eq!(a.insert(&[-0.0, 0.0]), Ok(2));
        let full = a.insert(&[1.0, 1.0]).unwrap_err();
        assert_eq!(full, AlphabetFull { cap: 3, count: 4 });
        assert_eq!(
            full.to_string(),
            "4 distinct reward vectors, more than the alphabet cap of 3"
        );
        // A known vector is still found when full.
        assert_eq!(a.insert(&[0.0, 0.0]), Ok(1));
        assert_eq!((a.len(), a.cap(), a.n_objectives()), (3, 3, 2));
        assert_eq!(a.index_of(&[-0.0, 0.0]), Some(2));
        assert_eq!(a.index_of(&[1.0, 1.0]), None);
        let v: Vec<&[f32]> = a.vectors().collect();
        assert_eq!(v, [&[0.5, 1.0][..], &[0.0, 0.0], &[-0.0, 0.0]]);
        assert_eq!(a.rows().len(), 6);
    }

    #[test]
    fn a_model_over_the_cap_is_refused_naming_the_cap_and_the_count() {
        let env = nav5();
        let all = RewardAlphabet::of_model(&env, 1000).unwrap();
        assert!(all.len() > 3 && all.len() <= 25, "{}", all.len());
        let e = RewardAlphabet::of_model(&env, 3).unwrap_err();
        let want = format!(
            "{} distinct reward vectors, more than the alphabet cap of 3",
            all.len()
        );
        assert!(
            matches!(&e, Error::Model { env, problem } if env == "nav-5x5" && *problem == want),
            "{e}"
        );
        // The alphabet is the set of the cells' vectors, first the start cell's neighbours'.
        let cells: Vec<Vec<f32>> = (0..25).map(|c| env.reward(c).to_vec()).collect();
        for v in all.vectors() {
            assert!(cells.iter().any(|c| c == v));
        }
        for c in &cells {
            assert!(all.index_of(c).is_some());
        }
    }

    #[test]
    fn resource_gathering_has_a_small_alphabet() {
        let env = ResourceGathering::default();
        let m = DiscountedModel::new(&env, 16).unwrap();
        let a = m.alphabet();
        // Each step [1, 0, 0] (enemy 0 raw → 1), killed [0, 0, 0], home [1, gold, gem].
        assert_eq!(a.vectors().next(), Some(&[1.0, 0.0, 0.0][..]));
        let mut found: Vec<Vec<f32>> = a.vectors().map(<[f32]>::to_vec).collect();
        found.sort_by(|x, y| x.partial_cmp(y).unwrap());
        let want: Vec<Vec<f32>> = vec![
            vec![0.0, 0.0, 0.0],
            vec![1.0, 0.0, 0.0],
            vec![1.0, 0.0, 1.0],
            vec![1.0, 1.0, 0.0],
            vec![1.0, 1.0, 1.0],
        ];
        assert_eq!(found, want);
        assert!(m.n_reached() <= env.n_states());
        assert_eq!(m.index_of(env.start_state()), Some(0));
        assert_eq!(m.states()[0], env.start_state());
    }

    #[test]
    fn equivalent_specs_have_equal_fingerprints() {
        let env = NavEnv::new(GridMap::builtin(12).unwrap(), 3, ObsKind::OneHot).unwrap();
        let alphabet = RewardAlphabet::of_model(&env, 1000).unwrap();
        let specs = spec_lang::generate_unique(&spec_lang::GeneratorConfig::new(3), 40, 5);
        for (i, spec) in specs.iter().enumerate() {
            let want = fingerprint(&CompiledSpec::new(spec), &alphabet);
            let variants = spec_lang::equivalent_variants(spec, 8, i as u64);
            assert!(!variants.is_empty(), "{spec}");
            for text in variants {
                let v = CompiledSpec::new(&spec_lang::parse(&text).unwrap());
                assert_eq!(fingerprint(&v, &alphabet), want, "{spec} vs {text}");
            }
        }
        // A weight vector's fingerprint is its weighted sums.
        let w = [0.5f32, -1.0, 2.0];
        let f = fingerprint(&Weighted(&w), &alphabet);
        for (x, r) in f.iter().zip(alphabet.vectors()) {
            let dot: f32 = r.iter().zip(&w).map(|(a, b)| a * b).sum();
            assert_eq!(*x, f64::from(dot));
        }
    }

    #[test]
    fn value_iteration_equals_the_nav_oracle_and_sf_q_equals_its_q() {
        let env = nav5();
        let m = DiscountedModel::new(&env, 64).unwrap();
        let oracle = Oracle::new(&env);
        let (gamma, tol) = (0.9, 1e-10);
        for src in ["o1", "o1 & !o2", "o2 >= .5 | o1 <= .3"] {
            let ast = spec_lang::parse(src).unwrap();
            let w = fingerprint(&CompiledSpec::new(&ast), m.alphabet());
            let v = m.optimal_values(&w, gamma, tol).unwrap();
            let q = oracle.q_discounted(&oracle.spec_rewards(&ast), gamma);
            let policy = m.optimal_policy(&w, gamma, tol).unwrap();
            let sf = m.successor_features(&policy, gamma, tol).unwrap();
            let sf_v = sf.values(&w);
            for s in 0..m.n_reached() {
                let cell = m.states()[s];
                for (a, &want) in q[cell].iter().enumerate() {
                    let vi = m.lookahead(s, a, &w, &v, gamma);
                    assert!((vi - want).abs() < 1e-8, "{src} {cell} {a}: {vi} vs {want}");
                    let by_sf = m.sf_q(&sf, s, a, &w);
                    assert!(
                        (by_sf - vi).abs() < 1e-5,
                        "{src} {cell} {a}: {by_sf} vs {vi}"
                    );
                }
                let best = q[cell].iter().copied().fold(f64::NEG_INFINITY, f64::max);
                assert!(q[cell][policy[s]] >= best - 1e-8);
                assert!((sf_v[s] - v[s]).abs() < 1e-5);
            }
        }
    }

    /// Three states in a line, one objective: action 0 stays (reward 0), action 1 moves on
    /// (reward 0.5), and from the last state ends the episode (reward 1); the start is state 0.
    struct Line;

    impl MoEnv for Line {
        fn name(&self) -> String {
            "line".into()
        }
        fn obs_dim(&self) -> usize {
            3
        }
        fn n_actions(&self) -> usize {
            2
        }
        fn n_objectives(&self) -> usize {
            1
        }
        fn horizon(&self) -> usize {
            5
        }
        fn reset(&mut self, _: Option<u64>, _: &mut [f32]) {}
        fn step(&mut self, _: usize, _: &mut [f32], _: &mut [f32]) -> (bool, bool) {
            unreachable!("only the model is used")
        }
    }

    impl TabularModel for Line {
        fn n_states(&self) -> usize {
            3
        }
        fn start_distribution(&self, out: &mut Vec<(usize, f64)>) {
            out.push((0, 1.0));
        }
        fn outcomes(&self, s: usize, a: usize, out: &mut Vec<Outcome>, rewards: &mut Vec<f32>) {
            let (next, r, end) = match (s, a) {
                (_, 0) => (s, 0.0, false),
                (2, _) => (2, 1.0, true),
                _ => (s + 1, 0.5, false),
            };
            out.push(Outcome::certain(next, end));
            rewards.push(r);
        }
        fn observe_state(&self, s: usize, obs: &mut [f32]) {
            obs.fill(0.0);
            obs[s] = 1.0;
        }
        fn state(&self) -> usize {
            0
        }
    }

    #[test]
    fn successor_features_of_a_hand_made_line_are_exact() {
        let m = DiscountedModel::new(&Line, 8).unwrap();
        let v: Vec<&[f32]> = m.alphabet().vectors().collect();
        assert_eq!(v, [&[0.0f32][..], &[0.5], &[1.0]]);
        assert_eq!(m.states(), &[0, 1, 2]);
        assert!(m.outcomes(2, 1)[0].terminated() && !m.outcomes(2, 0)[0].terminated());
        // Always on, γ = 0.5: ψ(2) = e2 (no bootstrap after the end), ψ(1) = e1 + ψ(2)/2, ...
        let sf = m.successor_features(&[1, 1, 1], 0.5, 1e-12).unwrap();
        assert_eq!(sf.psi(2), &[0.0, 0.0, 1.0]);
        assert_eq!(sf.psi(1), &[0.0, 1.0, 0.5]);
        assert_eq!(sf.psi(0), &[0.0, 1.5, 0.25]);
        assert_eq!(
            m.optimal_policy(&[0.0, 0.5, 1.0], 0.5, 1e-12).unwrap(),
            [1, 1, 1]
        );
        // Weights against the end: move on to the last state, then stay there.
        assert_eq!(
            m.optimal_policy(&[0.0, 0.5, -4.0], 0.5, 1e-12).unwrap(),
            [1, 1, 0]
        );
        assert!(matches!(
            m.successor_features(&[1, 1, 1], 1.0, 1e-9),
            Err(Error::InvalidGamma(_))
        ));
    }

    #[test]
    fn gpi_is_never_below_the_best_policy_of_its_set() {
        let env = nav5();
        let m = DiscountedModel::new(&env, 64).unwrap();
        let (gamma, tol) = (0.95, 1e-9);
        let mut rng = ChaCha8Rng::seed_from_u64(27);
        for _ in 0..8 {
            let sfs: Vec<SuccessorFeatures> = (0..4)
                .map(|_| {
                    let w = random_weights(&mut rng, m.alphabet().len());
                    let p = m.optimal_policy(&w, gamma, tol).unwrap();
                    m.successor_features(&p, gamma, tol).unwrap()
                })
                .collect();
            for _ in 0..4 {
                let w = random_weights(&mut rng, m.alphabet().len());
                let gpi = m.gpi_policy(&sfs, &w);
                let v = m.successor_features(&gpi, gamma, tol).unwrap().values(&w);
                for sf in &sfs {
                    for (g, x) in v.iter().zip(sf.values(&w)) {
                        assert!(*g >= x - 1e-4, "{g} < {x}");
                    }
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        #[test]
        fn gpi_value_dominates_each_policy_for_any_weights(
            seeds in prop::collection::vec(any::<u64>(), 1..5),
            test_seed in any::<u64>(),
        ) {
            let env = nav5().with_slip(0.3).unwrap();
            let m = DiscountedModel::new(&env, 64).unwrap();
            let (gamma, tol) = (0.9, 1e-9);
            let n = m.alphabet().len();
            let sfs: Vec<SuccessorFeatures> = seeds
                .iter()
                .map(|&seed| {
                    let w = random_weights(&mut ChaCha8Rng::seed_from_u64(seed), n);
                    m.successor_features(&m.optimal_policy(&w, gamma, tol).unwrap(), gamma, tol).unwrap()
                })
                .collect();
            let w = random_weights(&mut ChaCha8Rng::seed_from_u64(test_seed), n);
            let gpi = m.gpi_policy(&sfs, &w);
            let v = m.successor_features(&gpi, gamma, tol).unwrap().values(&w);
            let best = m.optimal_values(&w, gamma, tol).unwrap();
            for sf in &sfs {
                for ((g, x), b) in v.iter().zip(sf.values(&w)).zip(&best) {
                    prop_assert!(*g >= x - 1e-4, "{} < {}", g, x);
                    prop_assert!(*g <= b + 1e-4, "{} > optimum {}", g, b);
                }
            }
        }
    }

    #[test]
    fn gpi_policies_score_with_the_tabular_oracle() {
        let env = nav5();
        let m = DiscountedModel::new(&env, 64).unwrap();
        let oracle = TabularOracle::new(&env).unwrap();
        let spec = CompiledSpec::new(&spec_lang::parse("o1 & !o2").unwrap());
        let w = fingerprint(&spec, m.alphabet());
        let own = m.optimal_policy(&w, 0.95, 1e-9).unwrap();
        let sf = m.successor_features(&own, 0.95, 1e-9).unwrap();
        let gpi = m.gpi_policy(std::slice::from_ref(&sf), &w);
        let ps = m.reached_policies(&oracle, &[own.clone(), gpi]).unwrap();
        for (p, table) in ps.iter().zip([&own, &own]) {
            for (state, action) in p.iter() {
                assert_eq!(action, table[m.index_of(state).unwrap()]);
            }
        }
        let (best, random) = oracle.optimum_and_random(&spec);
        let score = crate::normalise(oracle.evaluate(&spec, &ps[0]), best, random);
        assert!(score > 0.9 && score <= 1.0 + 1e-9, "{score}");
    }
}
