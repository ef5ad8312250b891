//! The optional exact model of an environment ([`TabularModel`]) and the generic exact oracle
//! over it.

use std::collections::HashMap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spec_lang::CompiledSpec;

use crate::error::{Error, Result};
use crate::model::{Outcome, TabularModel};
use crate::scores::{Scores, normalise};

/// What turns a reward vector into the scalar reward the oracle solves for: a compiled
/// specification, or a weight vector ([`Weighted`], the linear scalarisation).
pub trait Scalarisation {
    /// The highest objective (1-based) it reads.
    fn max_objective(&self) -> usize;
    /// The scalar reward of each row of `rows` (row-major, `k` values per row) into `out`.
    fn scalarise(&self, rows: &[f32], k: usize, out: &mut [f32]);
}

impl Scalarisation for CompiledSpec {
    fn max_objective(&self) -> usize {
        CompiledSpec::max_objective(self)
    }

    fn scalarise(&self, rows: &[f32], k: usize, out: &mut [f32]) {
        self.eval_batch(rows, k, out);
    }
}

/// The weighted sum `w · r` of a reward vector (weight `i` for objective `i + 1`).
#[derive(Clone, Copy, Debug)]
pub struct Weighted<'a>(pub &'a [f32]);

impl Scalarisation for Weighted<'_> {
    fn max_objective(&self) -> usize {
        self.0.len()
    }

    fn scalarise(&self, rows: &[f32], k: usize, out: &mut [f32]) {
        for (o, r) in out.iter_mut().zip(rows.chunks_exact(k)) {
            *o = r.iter().zip(self.0).map(|(a, b)| a * b).sum();
        }
    }
}

/// How far the probabilities of a start distribution or of the outcomes of one state-action
/// pair may sum away from one.
pub const PROB_TOLERANCE: f64 = 1e-9;

/// Model state ids → reached indices: a dense table when the model's state space is small
/// enough, a hash map otherwise.
#[derive(Clone, Debug)]
enum StateIndex {
    Dense(Vec<u32>),
    Sparse(HashMap<usize, u32>),
}

/// The largest model state space indexed by a dense table (16 MiB of `u32`).
const DENSE_LIMIT: usize = 1 << 22;

impl StateIndex {
    fn new(n_states: usize) -> StateIndex {
        if n_states <= DENSE_LIMIT {
            StateIndex::Dense(vec![u32::MAX; n_states])
        } else {
            StateIndex::Sparse(HashMap::new())
        }
    }

    #[inline]
    fn get(&self, state: usize) -> Option<u32> {
        match self {
            StateIndex::Dense(t) => t.get(state).copied().filter(|&i| i != u32::MAX),
            StateIndex::Sparse(m) => m.get(&state).copied(),
        }
    }

    /// Inserts `state` with index `next` unless present; returns its index and whether it is new.
    #[inline]
    fn intern(&mut self, state: usize, next: u32) -> (u32, bool) {
        match self {
            StateIndex::Dense(t) => {
                if t[state] == u32::MAX {
                    t[state] = next;
                    (next, true)
                } else {
                    (t[state], false)
                }
            }
            StateIndex::Sparse(m) => match m.entry(state) {
                std::collections::hash_map::Entry::Occupied(e) => (*e.get(), false),
                std::collections::hash_map::Entry::Vacant(e) => {
                    e.insert(next);
                    (next, true)
                }
            },
        }
    }
}

/// The exact oracle of any [`TabularModel`]: finite-horizon, undiscounted expected episode
/// scores from the start distribution, for a specification's scalar reward.
///
/// [`TabularOracle::new`] enumerates once, breadth-first over all actions, the states in which
/// an action can be taken at some step `t < horizon` (the *reached* states, numbered `0..` in the
/// order found; [`TabularOracle::states`] gives their model ids), and stores a compact table of
/// their outcomes: per (reached state, action) the outcomes of non-zero probability (next
/// state as a reached index, probability, terminated) and their reward vectors. An outcome that
/// terminates, or that enters a state first reachable only at step `horizon` (where no action is
/// taken any more), points at an extra slot whose value is always 0: its reward counts and
/// nothing after it.
///
/// The solves ([`TabularOracle::optimum`], [`TabularOracle::random`],
/// [`TabularOracle::evaluate`]) take a [`Scalarisation`] (a [`CompiledSpec`] or [`Weighted`]), turn every stored reward vector they need
/// into its scalar reward once per solve, and run backward induction over the horizon with two
/// value buffers. Policies are stationary tables found with [`TabularOracle::reach`], defined
/// only on the states they reach.
#[derive(Clone, Debug)]
pub struct TabularOracle {
    name: String,
    n_actions: usize,
    n_objectives: usize,
    horizon: usize,
    /// Model ids of the reached states, by reached index (breadth-first: by first-reach step).
    states: Vec<usize>,
    /// `depth_ends[t]`: how many reached states are first reached at step `t` or earlier (so
    /// states `..depth_ends[t]` are all that can be occupied at step `t`); one entry per step of
    /// the horizon, the last ones repeating when the enumeration stops early.
    depth_ends: Vec<u32>,
    index: StateIndex,
    /// The start distribution over reached indices (entries of probability 0 dropped).
    start: Vec<(u32, f64)>,
    /// `offsets[s * n_actions + a]..offsets[s * n_actions + a + 1]`: the outcomes of `(s, a)`.
    offsets: Vec<u32>,
    /// The next state's reached index, or `states.len()` (the end slot).
    /// Per outcome: the next state's reached index, or `states.len()` (the end slot), and the
    /// probability.
    trans: Vec<Trans>,
    terminated: Vec<bool>,
    /// Row-major `[n_outcomes × n_objectives]`.
    rewards: Vec<f32>,
}

/// One stored outcome's transition.
#[derive(Clone, Copy, Debug)]
struct Trans {
    prob: f64,
    next: u32,
}

/// A stationary policy on the states it reaches, from [`TabularOracle::reach`]: one action per
/// reached model state, sorted by model state id.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ReachedPolicy {
    /// The oracle's reached count, to catch a policy used with another oracle.
    oracle_states: usize,
    /// Reached indices in the oracle, parallel to `states`.
    index: Vec<u32>,
    states: Vec<usize>,
    actions: Vec<usize>,
}

impl ReachedPolicy {
    /// The number of states the policy reaches.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether it reaches no state (only when the start distribution is empty, which
    /// [`TabularOracle::new`] refuses).
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// The model ids of the reached states, ascending.
    pub fn states(&self) -> &[usize] {
        &self.states
    }

    /// The action in each of [`ReachedPolicy::states`].
    pub fn actions(&self) -> &[usize] {
        &self.actions
    }

    /// The action in model state `state`, if the policy reaches it.
    pub fn action(&self, state: usize) -> Option<usize> {
        self.states
            .binary_search(&state)
            .ok()
            .map(|i| self.actions[i])
    }

    /// `(model state, action)` pairs, by ascending state.
    pub fn iter(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.states
            .iter()
            .copied()
            .zip(self.actions.iter().copied())
    }
}

fn model_error(env: &str, problem: String) -> Error {
    Error::Model {
        env: env.to_string(),
        problem,
    }
}

/// Checks one state-action pair's outcomes as the model returned them.
fn check_outcomes(
    env: &str,
    n_states: usize,
    k: usize,
    state: usize,
    action: usize,
    outcomes: &[Outcome],
    rewards: &[f32],
) -> Result<()> {
    let at = || format!("state {state}, action {action}");
    if outcomes.is_empty() {
        return Err(model_error(env, format!("{}: no outcomes", at())));
    }
    if rewards.len() != outcomes.len() * k {
        return Err(model_error(
            env,
            format!(
                "{}: {} reward values for {} outcomes of {k} objectives (expected {})",
                at(),
                rewards.len(),
                outcomes.len(),
                outcomes.len() * k
            ),
        ));
    }
    let mut total = 0.0;
    for (i, (o, r)) in outcomes.iter().zip(rewards.chunks_exact(k)).enumerate() {
        if o.next >= n_states {
            return Err(model_error(
                env,
                format!(
                    "{}, outcome {i}: next state {} is not below n_states() = {n_states}",
                    at(),
                    o.next
                ),
            ));
        }
        if !(0.0..=1.0).contains(&o.prob) {
            return Err(model_error(
                env,
                format!(
                    "{}, outcome {i}: probability {} is not in [0, 1]",
                    at(),
                    o.prob
                ),
            ));
        }
        if let Some((j, v)) = r
            .iter()
            .enumerate()
            .find(|(_, v)| !(0.0..=1.0).contains(*v))
        {
            return Err(model_error(
                env,
                format!(
                    "{}, outcome {i}: reward {v} for objective {} is not in [0, 1]",
                    at(),
                    j + 1
                ),
            ));
        }
        total += o.prob;
    }
    if (total - 1.0).abs() > PROB_TOLERANCE {
        return Err(model_error(
            env,
            format!("{}: outcome probabilities sum to {total}, not 1", at()),
        ));
    }
    Ok(())
}

impl TabularOracle {
    /// Enumerates and validates the reached part of `model` (see the type's docs).
    ///
    /// # Errors
    /// [`Error::Model`] naming the environment and the problem: no actions, objectives or
    /// steps; a start distribution that is empty, names a state `>= n_states()` or does not sum
    /// to one (within [`PROB_TOLERANCE`]); a state-action pair with no outcomes, a next state
    /// `>= n_states()`, a probability outside `[0, 1]`, probabilities that do not sum to one, a
    /// reward vector of the wrong length or a reward outside `[0, 1]` (naming the state and the
    /// action); or more than `u32::MAX − 1` reached states or outcomes.
    pub fn new<M: TabularModel + ?Sized>(model: &M) -> Result<TabularOracle> {
        let name = model.name();
        let n_actions = model.n_actions();
        let k = model.n_objectives();
        let horizon = model.horizon();
        let n_states = model.n_states();
        for (what, n) in [
            ("actions", n_actions),
            ("objectives", k),
            ("steps in the horizon", horizon),
            ("states", n_states),
        ] {
            if n == 0 {
                return Err(model_error(&name, format!("no {what}")));
            }
        }

        let mut start_raw = Vec::new();
        model.start_distribution(&mut start_raw);
        if start_raw.is_empty() {
            return Err(model_error(&name, "empty start distribution".into()));
        }
        let mut total = 0.0;
        for &(s, p) in &start_raw {
            if s >= n_states {
                return Err(model_error(
                    &name,
                    format!("start state {s} is not below n_states() = {n_states}"),
                ));
            }
            if !(0.0..=1.0).contains(&p) {
                return Err(model_error(
                    &name,
                    format!("start state {s}: probability {p} is not in [0, 1]"),
                ));
            }
            total += p;
        }
        if (total - 1.0).abs() > PROB_TOLERANCE {
            return Err(model_error(
                &name,
                format!("start probabilities sum to {total}, not 1"),
            ));
        }

        let too_many = |what: &str| model_error(&name, format!("more than 2^32 − 2 {what}"));
        let mut index = StateIndex::new(n_states);
        let mut states: Vec<usize> = Vec::new();
        let mut start = Vec::with_capacity(start_raw.len());
        for &(s, p) in &start_raw {
            if p > 0.0 {
                let (i, new) = index.intern(s, states.len() as u32);
                if new {
                    states.push(s);
                }
                start.push((i, p));
            }
        }

        const PENDING: u32 = u32::MAX;
        let mut offsets = vec![0u32];
        let (mut trans, mut terminated, mut rewards) = (Vec::new(), Vec::new(), Vec::new());
        let (mut outs, mut rews) = (Vec::new(), Vec::new());
        // States `..layer_end` are at depth <= `depth`; those after it one deeper.
        let mut depth = 0usize;
        let mut layer_end = states.len();
        let mut depth_ends = vec![layer_end as u32];
        let mut i = 0;
        while i < states.len() {
            if i == layer_end {
                depth += 1;
                layer_end = states.len();
                depth_ends.push(layer_end as u32);
            }
            let s = states[i];
            let expand = depth + 1 < horizon;
            for a in 0..n_actions {
                outs.clear();
                rews.clear();
                model.outcomes(s, a, &mut outs, &mut rews);
                check_outcomes(&name, n_states, k, s, a, &outs, &rews)?;
                for (o, r) in outs.iter().zip(rews.chunks_exact(k)) {
                    if o.prob == 0.0 {
                        continue;
                    }
                    let to = if o.terminated {
                        PENDING
                    } else if expand {
                        if states.len() >= PENDING as usize - 1 {
                            return Err(too_many("reached states"));
                        }
                        let (j, new) = index.intern(o.next, states.len() as u32);
                        if new {
                            states.push(o.next);
                        }
                        j
                    } else {
                        index.get(o.next).unwrap_or(PENDING)
                    };
                    trans.push(Trans {
                        prob: o.prob,
                        next: to,
                    });
                    terminated.push(o.terminated);
                    rewards.extend_from_slice(r);
                }
                if trans.len() >= u32::MAX as usize {
                    return Err(too_many("outcomes"));
                }
                offsets.push(trans.len() as u32);
            }
            i += 1;
        }
        let end = states.len() as u32;
        for t in &mut trans {
            if t.next == PENDING {
                t.next = end;
            }
        }
        depth_ends.resize(horizon, end);
        Ok(TabularOracle {
            name,
            n_actions,
            n_objectives: k,
            horizon,
            states,
            depth_ends,
            index,
            start,
            offsets,
            trans,
            terminated,
            rewards,
        })
    }

    /// The environment's name ([`crate::MoEnv::name`]).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The number of reached states (those in which an action can be taken at some step
    /// `t < horizon` from the start distribution, under some policy).
    pub fn n_reached(&self) -> usize {
        self.states.len()
    }

    /// The model ids of the reached states, by reached index.
    pub fn states(&self) -> &[usize] {
        &self.states
    }

    /// The reached index of model state `state`, if it is reached.
    pub fn index_of(&self, state: usize) -> Option<usize> {
        self.index.get(state).map(|i| i as usize)
    }

    /// The number of stored outcomes (of non-zero probability) over all reached state-action
    /// pairs.
    pub fn n_outcomes(&self) -> usize {
        self.trans.len()
    }

    /// The number of actions.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The number of objectives.
    pub fn n_objectives(&self) -> usize {
        self.n_objectives
    }

    /// The episode length the oracle solves for.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Checks that `spec` reads only objectives the model has.
    ///
    /// # Errors
    /// [`Error::SpecObjective`].
    pub fn check_spec<S: Scalarisation + ?Sized>(&self, spec: &S) -> Result<()> {
        if spec.max_objective() > self.n_objectives {
            return Err(Error::SpecObjective {
                objective: spec.max_objective(),
                n_objectives: self.n_objectives,
            });
        }
        Ok(())
    }

    fn assert_spec<S: Scalarisation + ?Sized>(&self, spec: &S) {
        if let Err(e) = self.check_spec(spec) {
            panic!("{e}");
        }
    }

    fn assert_policy(&self, policy: &ReachedPolicy) {
        assert_eq!(
            policy.oracle_states,
            self.states.len(),
            "the policy was reached by another oracle"
        );
    }

    #[inline]
    fn range(&self, sa: usize) -> std::ops::Range<usize> {
        self.offsets[sa] as usize..self.offsets[sa + 1] as usize
    }

    /// `Σ p(o) v(next(o))` over the outcomes of the state-action pair `sa`.
    #[inline]
    fn future(&self, sa: usize, v: &[f64]) -> f64 {
        let r = self.range(sa);
        let mut acc = 0.0;
        for t in &self.trans[r] {
            acc += t.prob * v[t.next as usize];
        }
        acc
    }

    /// The expected immediate scalar reward of every reached state-action pair.
    fn expected_rewards<S: Scalarisation + ?Sized>(&self, spec: &S) -> Vec<f64> {
        self.assert_spec(spec);
        let mut scalar = vec![0f32; self.trans.len()];
        spec.scalarise(&self.rewards, self.n_objectives, &mut scalar);
        (0..self.offsets.len() - 1)
            .map(|sa| {
                let r = self.range(sa);
                self.trans[r.clone()]
                    .iter()
                    .zip(&scalar[r])
                    .map(|(t, &x)| t.prob * x as f64)
                    .sum()
            })
            .collect()
    }

    fn start_value(&self, v: &[f64]) -> f64 {
        self.start.iter().map(|&(s, p)| p * v[s as usize]).sum()
    }

    /// Backward induction of `N` value functions at once: at step `t` (from `horizon − 1` down to
    /// 0) `value(state, v, out)` writes each function's new value of a state from the values at
    /// step `t + 1` (`v[f]` for function `f`). Only the states that can be occupied at step `t`
    /// (first reached by then) are computed; the others are never read at that step. Returns
    /// each function's expected value from the start distribution.
    fn induct<const N: usize>(
        &self,
        mut value: impl FnMut(usize, &[Vec<f64>; N], &mut [f64; N]),
    ) -> [f64; N] {
        let n = self.states.len();
        // One extra slot, always 0: the value after a terminated (or final) outcome.
        let mut v: [Vec<f64>; N] = std::array::from_fn(|_| vec![0.0; n + 1]);
        let mut nv: [Vec<f64>; N] = std::array::from_fn(|_| vec![0.0; n + 1]);
        let mut out = [0.0; N];
        for t in (0..self.horizon).rev() {
            for s in 0..self.depth_ends[t] as usize {
                value(s, &v, &mut out);
                for (column, &x) in nv.iter_mut().zip(&out) {
                    column[s] = x;
                }
            }
            std::mem::swap(&mut v, &mut nv);
        }
        std::array::from_fn(|f| self.start_value(&v[f]))
    }

    /// The best expected episode score from the start distribution over `horizon` steps, by
    /// backward induction (the optimal policy may depend on the time step).
    ///
    /// # Panics
    /// If `spec` reads an objective the model does not have (see
    /// [`TabularOracle::check_spec`]).
    pub fn optimum<S: Scalarisation + ?Sized>(&self, spec: &S) -> f64 {
        let er = self.expected_rewards(spec);
        let na = self.n_actions;
        let [best] = self.induct(|s, [v], [out]| {
            let base = s * na;
            *out = f64::NEG_INFINITY;
            for (a, &r) in er[base..base + na].iter().enumerate() {
                *out = out.max(r + self.future(base + a, v));
            }
        });
        best
    }

    /// The expected episode score of the uniform-random policy from the start distribution.
    ///
    /// # Panics
    /// As [`TabularOracle::optimum`].
    pub fn random<S: Scalarisation + ?Sized>(&self, spec: &S) -> f64 {
        let er = self.expected_rewards(spec);
        let na = self.n_actions;
        let w = 1.0 / na as f64;
        let [mean] = self.induct(|s, [v], [out]| {
            *out = w
                * (s * na..(s + 1) * na)
                    .map(|sa| er[sa] + self.future(sa, v))
                    .sum::<f64>();
        });
        mean
    }

    /// [`TabularOracle::optimum`] and [`TabularOracle::random`] in one sweep over the model
    /// (the same numbers, for about the cost of one of them on large models).
    ///
    /// # Panics
    /// As [`TabularOracle::optimum`].
    pub fn optimum_and_random<S: Scalarisation + ?Sized>(&self, spec: &S) -> (f64, f64) {
        let er = self.expected_rewards(spec);
        let na = self.n_actions;
        let w = 1.0 / na as f64;
        let [best, mean] = self.induct(|s, [vo, vr], [best, mean]| {
            let base = s * na;
            *best = f64::NEG_INFINITY;
            let mut sum = 0.0;
            for a in 0..na {
                let sa = base + a;
                let mut fo = 0.0;
                let mut fr = 0.0;
                for t in &self.trans[self.range(sa)] {
                    fo += t.prob * vo[t.next as usize];
                    fr += t.prob * vr[t.next as usize];
                }
                *best = best.max(er[sa] + fo);
                sum += er[sa] + fr;
            }
            *mean = w * sum;
        });
        (best, mean)
    }

    /// Breadth-first search from the start distribution under `n_policies` stationary policies
    /// at once. Per layer (states first reached at step `t`, for `t < horizon`) it calls `query`
    /// once with every `(policy index, model state)` pair of the layer and expects one action
    /// per pair, in order; each policy's pair is asked once. So one batched pass of a Q-network
    /// per layer serves all policies, and no state a policy cannot reach is ever asked about.
    ///
    /// # Errors
    /// [`Error::QueryLength`] if `query` returns the wrong number of actions;
    /// [`Error::PolicyAction`] naming the policy and the model state if an action is
    /// `>= n_actions()`.
    #[expect(
        clippy::type_complexity,
        reason = "the query's type is the whole contract; an alias would hide it"
    )]
    pub fn reach(
        &self,
        n_policies: usize,
        query: &mut dyn FnMut(&[(usize, usize)]) -> Vec<usize>,
    ) -> Result<Vec<ReachedPolicy>> {
        let n = self.states.len();
        let end = n as u32;
        let words = n.div_ceil(64);
        let mut seen = vec![0u64; n_policies * words];
        let mut mark = |p: usize, s: u32| -> bool {
            let (w, b) = (p * words + s as usize / 64, s % 64);
            let new = seen[w] & (1 << b) == 0;
            seen[w] |= 1 << b;
            new
        };
        let mut found: Vec<Vec<(u32, usize)>> = vec![Vec::new(); n_policies];
        let mut frontier: Vec<(usize, u32)> = Vec::new();
        for p in 0..n_policies {
            for &(s, _) in &self.start {
                if mark(p, s) {
                    frontier.push((p, s));
                }
            }
        }
        let mut pairs = Vec::new();
        let mut deeper = Vec::new();
        for t in 0..self.horizon {
            if frontier.is_empty() {
                break;
            }
            pairs.clear();
            pairs.extend(frontier.iter().map(|&(p, s)| (p, self.states[s as usize])));
            let actions = query(&pairs);
            if actions.len() != pairs.len() {
                return Err(Error::QueryLength {
                    expected: pairs.len(),
                    found: actions.len(),
                });
            }
            deeper.clear();
            for (&(p, s), &a) in frontier.iter().zip(&actions) {
                if a >= self.n_actions {
                    return Err(Error::PolicyAction {
                        env: self.name.clone(),
                        at: format!("in state {} (policy {p})", self.states[s as usize]),
                        action: a,
                        n_actions: self.n_actions,
                    });
                }
                found[p].push((s, a));
                if t + 1 < self.horizon {
                    for o in self.range(s as usize * self.n_actions + a) {
                        let g = self.trans[o].next;
                        if g != end && mark(p, g) {
                            deeper.push((p, g));
                        }
                    }
                }
            }
            std::mem::swap(&mut frontier, &mut deeper);
        }
        Ok(found
            .into_iter()
            .map(|mut f| {
                f.sort_unstable_by_key(|&(s, _)| self.states[s as usize]);
                ReachedPolicy {
                    oracle_states: n,
                    states: f.iter().map(|&(s, _)| self.states[s as usize]).collect(),
                    actions: f.iter().map(|&(_, a)| a).collect(),
                    index: f.into_iter().map(|(s, _)| s).collect(),
                }
            })
            .collect())
    }

    /// The scalar reward of every outcome of the policy's state-action pairs, concatenated in
    /// the policy's order, and the offset of each pair's first outcome in it.
    fn policy_rewards<S: Scalarisation + ?Sized>(
        &self,
        spec: &S,
        policy: &ReachedPolicy,
    ) -> (Vec<f32>, Vec<u32>) {
        self.assert_spec(spec);
        self.assert_policy(policy);
        let k = self.n_objectives;
        let mut rows = Vec::new();
        let mut starts = Vec::with_capacity(policy.len() + 1);
        for (&s, &a) in policy.index.iter().zip(&policy.actions) {
            starts.push((rows.len() / k) as u32);
            let r = self.range(s as usize * self.n_actions + a);
            rows.extend_from_slice(&self.rewards[r.start * k..r.end * k]);
        }
        starts.push((rows.len() / k) as u32);
        let mut scalar = vec![0f32; rows.len() / k];
        spec.scalarise(&rows, k, &mut scalar);
        (scalar, starts)
    }

    /// The exact expected episode score of a stationary policy from the start distribution, by
    /// backward induction over the states the policy reaches only.
    ///
    /// # Panics
    /// If `spec` reads an objective the model does not have, or `policy` was reached by
    /// another oracle.
    pub fn evaluate<S: Scalarisation + ?Sized>(&self, spec: &S, policy: &ReachedPolicy) -> f64 {
        let (scalar, starts) = self.policy_rewards(spec, policy);
        let na = self.n_actions;
        let pairs: Vec<(usize, usize, f64)> = policy
            .index
            .iter()
            .zip(&policy.actions)
            .enumerate()
            .map(|(i, (&s, &a))| {
                let sa = s as usize * na + a;
                let local = starts[i] as usize..starts[i + 1] as usize;
                let er = self.trans[self.range(sa)]
                    .iter()
                    .zip(&scalar[local])
                    .map(|(t, &x)| t.prob * x as f64)
                    .sum();
                (s as usize, sa, er)
            })
            .collect();
        let n = self.states.len();
        // States the policy does not reach keep the value 0: it enters them, if at all, only at
        // the final step.
        let mut v = vec![0.0; n + 1];
        let mut nv = vec![0.0; n + 1];
        for _ in 0..self.horizon {
            for &(s, sa, er) in &pairs {
                nv[s] = er + self.future(sa, &v);
            }
            std::mem::swap(&mut v, &mut nv);
        }
        self.start_value(&v)
    }

    /// Optimum, random, the policy's exact value and its normalised score
    /// ([`normalise`]).
    ///
    /// # Panics
    /// As [`TabularOracle::evaluate`].
    pub fn scores<S: Scalarisation + ?Sized>(&self, spec: &S, policy: &ReachedPolicy) -> Scores {
        let (optimum, random) = self.optimum_and_random(spec);
        let value = self.evaluate(spec, policy);
        Scores {
            optimum,
            random,
            value,
            normalised: normalise(value, optimum, random),
        }
    }

    /// The scores of `episodes` sampled episodes of a stationary policy: the start and every
    /// outcome drawn from the model with a [`ChaCha8Rng`] seeded with `seed`, until a terminated
    /// outcome or `horizon` steps, each episode's score the sum of the spec's values.
    ///
    /// # Panics
    /// As [`TabularOracle::evaluate`].
    pub fn sample_scores<S: Scalarisation + ?Sized>(
        &self,
        spec: &S,
        policy: &ReachedPolicy,
        episodes: usize,
        seed: u64,
    ) -> Vec<f64> {
        let (scalar, starts) = self.policy_rewards(spec, policy);
        let mut slot = vec![u32::MAX; self.states.len()];
        for (i, &s) in policy.index.iter().enumerate() {
            slot[s as usize] = i as u32;
        }
        let end = self.states.len() as u32;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let draw = |rng: &mut ChaCha8Rng, probs: &mut dyn Iterator<Item = f64>| -> usize {
            let u: f64 = rng.random();
            let mut c = 0.0;
            let mut last = 0;
            for (i, p) in probs.enumerate() {
                c += p;
                last = i;
                if u < c {
                    return i;
                }
            }
            last
        };
        (0..episodes)
            .map(|_| {
                let mut s = self.start[draw(&mut rng, &mut self.start.iter().map(|x| x.1))].0;
                let mut score = 0.0;
                for _ in 0..self.horizon {
                    let i = slot[s as usize] as usize;
                    let sa = s as usize * self.n_actions + policy.actions[i];
                    let r = self.range(sa);
                    let o = draw(&mut rng, &mut self.trans[r.clone()].iter().map(|t| t.prob));
                    score += scalar[starts[i] as usize + o] as f64;
                    let g = self.trans[r.start + o].next;
                    if self.terminated[r.start + o] || g == end {
                        break;
                    }
                    s = g;
                }
                score
            })
            .collect()
    }

    /// The mean of [`TabularOracle::sample_scores`]: the paper's sampled measure, beside the exact
    /// [`TabularOracle::evaluate`]. NaN when `episodes` is 0.
    ///
    /// # Panics
    /// As [`TabularOracle::evaluate`].
    pub fn sample<S: Scalarisation + ?Sized>(
        &self,
        spec: &S,
        policy: &ReachedPolicy,
        episodes: usize,
        seed: u64,
    ) -> f64 {
        let s = self.sample_scores(spec, policy, episodes, seed);
        s.iter().sum::<f64>() / s.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mo_env::MoEnv;
    use crate::{GridMap, NavEnv, ObsKind, Oracle, sample_env_scores};
    use proptest::prelude::*;

    /// What to break in a [`Chain`].
    #[derive(Clone, Copy, Debug, PartialEq)]
    enum Fault {
        None,
        Prob,
        Next,
        Reward,
        RewardLen,
        Start,
    }

    /// States 0 (start), 1, 2 (goal, entered only by terminating), 3 (trap), 4 (unreachable);
    /// two actions, one objective.
    /// - 0: action 0 → 1 (reward 0.5); action 1 → 2 terminated (1.0) or 3 (0.0), ½ each.
    /// - 1: action 0 → 1 (0.5); action 1 → 2 terminated (1.0).
    /// - 3: action 0 → 3 (0.25); action 1 → 3 (0.0).
    #[derive(Clone, Debug)]
    struct Chain {
        horizon: usize,
        fault: Fault,
        state: usize,
        t: usize,
        rng: ChaCha8Rng,
    }

    impl Chain {
        fn new(horizon: usize) -> Chain {
            Chain::faulty(horizon, Fault::None)
        }
        fn faulty(horizon: usize, fault: Fault) -> Chain {
            Chain {
                horizon,
                fault,
                state: 0,
                t: 0,
                rng: ChaCha8Rng::seed_from_u64(0),
            }
        }
        /// `(next, prob, terminated, reward)` of `action` in `state`.
        fn table(&self, state: usize, action: usize) -> Vec<(usize, f64, bool, f32)> {
            match (state, action) {
                (0, 0) => vec![(1, 1.0, false, 0.5)],
                (0, _) => vec![(2, 0.5, true, 1.0), (3, 0.5, false, 0.0)],
                (1, 0) => vec![(1, 1.0, false, 0.5)],
                (1, _) => vec![(2, 1.0, true, 1.0)],
                (3, 0) => vec![(3, 1.0, false, 0.25)],
                (3, _) => vec![(3, 1.0, false, 0.0)],
                _ => panic!("state {state} is never reached, yet was asked about"),
            }
        }
    }

    impl MoEnv for Chain {
        fn name(&self) -> String {
            "chain".into()
        }
        fn obs_dim(&self) -> usize {
            5
        }
        fn n_actions(&self) -> usize {
            2
        }
        fn n_objectives(&self) -> usize {
            1
        }
        fn horizon(&self) -> usize {
            self.horizon
        }
        fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) {
            if let Some(seed) = seed {
                self.rng = ChaCha8Rng::seed_from_u64(seed);
            }
            self.state = 0;
            self.t = 0;
            self.observe_state(0, obs);
        }
        fn step(&mut self, action: usize, reward: &mut [f32], obs: &mut [f32]) -> (bool, bool) {
            let table = self.table(self.state, action);
            let u: f64 = self.rng.random();
            let mut c = 0.0;
            let &(next, _, terminated, r) = table
                .iter()
                .find(|o| {
                    c += o.1;
                    u < c
                })
                .unwrap_or(table.last().unwrap());
            self.state = next;
            self.t += 1;
            reward[0] = r;
            self.observe_state(next, obs);
            (terminated, self.t >= self.horizon)
        }
    }

    impl TabularModel for Chain {
        fn n_states(&self) -> usize {
            5
        }
        fn start_distribution(&self, out: &mut Vec<(usize, f64)>) {
            out.push((0, if self.fault == Fault::Start { 0.9 } else { 1.0 }));
        }
        fn outcomes(&self, state: usize, action: usize, o: &mut Vec<Outcome>, r: &mut Vec<f32>) {
            for (i, (next, prob, terminated, reward)) in
                self.table(state, action).into_iter().enumerate()
            {
                let bad = i == 0 && state == 3 && action == 1;
                o.push(Outcome {
                    next: if bad && self.fault == Fault::Next {
                        7
                    } else {
                        next
                    },
                    prob: if bad && self.fault == Fault::Prob {
                        0.75
                    } else {
                        prob
                    },
                    terminated,
                });
                r.push(if bad && self.fault == Fault::Reward {
                    1.5
                } else {
                    reward
                });
                if bad && self.fault == Fault::RewardLen {
                    r.push(0.0);
                }
            }
        }
        fn observe_state(&self, state: usize, obs: &mut [f32]) {
            obs[..5].fill(0.0);
            obs[state] = 1.0;
        }
        fn state(&self) -> usize {
            self.state
        }
    }

    fn spec(src: &str) -> CompiledSpec {
        CompiledSpec::new(&spec_lang::parse(src).unwrap())
    }

    fn table_policy(o: &TabularOracle, table: &[usize]) -> ReachedPolicy {
        let mut q = |pairs: &[(usize, usize)]| pairs.iter().map(|&(_, s)| table[s]).collect();
        o.reach(1, &mut q).unwrap().pop().unwrap()
    }

    fn mean_se(s: &[f64]) -> (f64, f64) {
        let n = s.len() as f64;
        let m = s.iter().sum::<f64>() / n;
        let var = s.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
        (m, (var / n).sqrt())
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn chain_by_hand() {
        let chain = Chain::new(3);
        let o = TabularOracle::new(&chain).unwrap();
        assert_eq!(o.name(), "chain");
        // 2 (terminal) and 4 (unreachable) are never expanded.
        assert_eq!(o.states(), &[0, 1, 3]);
        assert_eq!(o.n_reached(), 3);
        assert_eq!(o.index_of(3), Some(2));
        assert_eq!(o.index_of(2), None);
        assert_eq!(o.n_outcomes(), 7);
        let s = spec("o1");
        // Time-dependent optimum: safe, stay, then terminate: 0.5 + 0.5 + 1.
        assert!(close(o.optimum(&s), 2.0), "{}", o.optimum(&s));
        assert!(close(o.random(&s), 1.125), "{}", o.random(&s));
        // Stationary policies (state 0, 1, -, 3).
        for (table, value, reached) in [
            ([0, 0, 0, 0], 1.5, vec![0, 1]),
            ([0, 1, 0, 0], 1.5, vec![0, 1]),
            ([1, 0, 0, 0], 0.75, vec![0, 3]),
            ([1, 0, 0, 1], 0.5, vec![0, 3]),
        ] {
            let p = table_policy(&o, &table);
            assert_eq!(p.states(), reached.as_slice(), "{table:?}");
            assert!(close(o.evaluate(&s, &p), value), "{table:?}");
            assert_eq!(p.action(0), Some(table[0]));
            assert_eq!(p.action(4), None);
            let sc = o.scores(&s, &p);
            assert!(close(sc.optimum, 2.0) && close(sc.random, 1.125));
            assert!(close(sc.normalised, (value - 1.125) / (2.0 - 1.125)));
        }
        // `!o1`: 1 − r per step while the episode lasts.
        let never = table_policy(&o, &[0, 0, 0, 0]);
        assert!(close(o.evaluate(&spec("!o1"), &never), 1.5));
        let gamble = table_policy(&o, &[1, 0, 0, 0]);
        assert!(close(
            o.evaluate(&spec("!o1"), &gamble),
            0.5 * (1.0 + 0.75 + 0.75)
        ));
    }

    /// Plain backward induction over every reached state at every step, for comparison with the
    /// layered, fused solves.
    fn full_induction(o: &TabularOracle, spec: &CompiledSpec, optimal: bool) -> f64 {
        let er = o.expected_rewards(spec);
        let (n, na) = (o.states.len(), o.n_actions);
        let mut v = vec![0.0; n + 1];
        for _ in 0..o.horizon {
            let nv: Vec<f64> = (0..n)
                .map(|s| {
                    let q = (0..na).map(|a| er[s * na + a] + o.future(s * na + a, &v));
                    if optimal {
                        q.fold(f64::NEG_INFINITY, f64::max)
                    } else {
                        q.sum::<f64>() / na as f64
                    }
                })
                .chain([0.0])
                .collect();
            v = nv;
        }
        o.start_value(&v)
    }

    #[test]
    fn layered_and_fused_solves_equal_full_induction() {
        let rg = crate::ResourceGathering::default();
        let o = TabularOracle::new(&rg).unwrap();
        assert!(o.depth_ends.windows(2).all(|w| w[0] <= w[1]));
        assert!((o.depth_ends[0] as usize) < o.n_reached());
        for src in ["o1", "o2 & !o1", "o3 >= 0.5 | o2", "o1 | o2 | o3"] {
            let s = spec(src);
            let (best, mean) = o.optimum_and_random(&s);
            assert_eq!(best, o.optimum(&s), "{src}");
            assert_eq!(mean, o.random(&s), "{src}");
            assert!((best - full_induction(&o, &s, true)).abs() < 1e-12, "{src}");
            assert!(
                (mean - full_induction(&o, &s, false)).abs() < 1e-12,
                "{src}"
            );
        }
        // A one-hot weight vector is the spec naming that objective; the weighted sum of two is
        // between their optima.
        for j in 0..3 {
            let mut w = [0.0f32; 3];
            w[j] = 1.0;
            let s = spec(&format!("o{}", j + 1));
            assert_eq!(
                o.optimum_and_random(&Weighted(&w)),
                o.optimum_and_random(&s)
            );
        }
        let half = o.optimum(&Weighted(&[0.5, 0.5, 0.0]));
        let (a, b) = (o.optimum(&spec("o1")), o.optimum(&spec("o2")));
        assert!(half <= 0.5 * (a + b) + 1e-9 && half >= 0.5 * a.min(b) - 1e-9);
        assert!(o.check_spec(&Weighted(&[0.25; 4])).is_err());
    }

    #[test]
    fn horizon_cuts_the_enumeration() {
        let o = TabularOracle::new(&Chain::new(1)).unwrap();
        // Only the start acts; its successors are entered at the last step.
        assert_eq!(o.states(), &[0]);
        assert!(close(o.optimum(&spec("o1")), 0.5));
        assert!(close(o.random(&spec("o1")), 0.5));
        let o2 = TabularOracle::new(&Chain::new(2)).unwrap();
        assert_eq!(o2.states(), &[0, 1, 3]);
        // safe then terminate: 0.5 + 1.
        assert!(close(o2.optimum(&spec("o1")), 1.5));
    }

    #[test]
    fn bad_models_are_named() {
        for (fault, needle) in [
            (
                Fault::Prob,
                "state 3, action 1: outcome probabilities sum to 0.75",
            ),
            (Fault::Next, "state 3, action 1, outcome 0: next state 7"),
            (
                Fault::Reward,
                "state 3, action 1, outcome 0: reward 1.5 for objective 1",
            ),
            (
                Fault::RewardLen,
                "state 3, action 1: 2 reward values for 1 outcomes",
            ),
            (Fault::Start, "start probabilities sum to 0.9"),
        ] {
            match TabularOracle::new(&Chain::faulty(3, fault)) {
                Err(Error::Model { env, problem }) => {
                    assert_eq!(env, "chain");
                    assert!(problem.contains(needle), "{fault:?}: {problem}");
                }
                other => panic!("{fault:?}: {other:?}"),
            }
        }
        // A fault in a state that is not reached within the horizon is not seen.
        assert!(TabularOracle::new(&Chain::faulty(1, Fault::Prob)).is_ok());
    }

    #[test]
    fn bad_actions_are_named() {
        let o = TabularOracle::new(&Chain::new(3)).unwrap();
        let mut q = |pairs: &[(usize, usize)]| {
            pairs
                .iter()
                .map(|&(p, s)| if p == 1 && s == 3 { 2 } else { p })
                .collect()
        };
        let e = o.reach(2, &mut q).unwrap_err();
        assert_eq!(
            e,
            Error::PolicyAction {
                env: "chain".into(),
                at: "in state 3 (policy 1)".into(),
                action: 2,
                n_actions: 2
            }
        );
        assert!(e.to_string().contains("state 3"));
        let mut short = |_: &[(usize, usize)]| vec![0];
        assert_eq!(
            o.reach(2, &mut short).unwrap_err(),
            Error::QueryLength {
                expected: 2,
                found: 1
            }
        );
    }

    #[test]
    fn reach_batches_layers_and_asks_only_reached_states() {
        let o = TabularOracle::new(&Chain::new(3)).unwrap();
        let mut calls: Vec<Vec<(usize, usize)>> = Vec::new();
        let mut q = |pairs: &[(usize, usize)]| {
            calls.push(pairs.to_vec());
            pairs.iter().map(|&(p, _)| p % 2).collect()
        };
        let ps = o.reach(3, &mut q).unwrap();
        assert!(o.reach(0, &mut q).unwrap().is_empty());
        // Layer 0: every policy's start; layer 1: where each policy went.
        assert_eq!(
            calls,
            vec![vec![(0, 0), (1, 0), (2, 0)], vec![(0, 1), (1, 3), (2, 1)]]
        );
        assert_eq!(ps[0].states(), &[0, 1]);
        assert_eq!(ps[1].states(), &[0, 3]);
        assert_eq!(ps[1].actions(), &[1, 1]);
        assert_eq!(ps[0], ps[2]);
        assert_eq!(ps[1].iter().collect::<Vec<_>>(), vec![(0, 1), (3, 1)]);
    }

    fn nav(size: usize, k: usize) -> NavEnv {
        NavEnv::new(GridMap::builtin(size).unwrap(), k, ObsKind::OneHot).unwrap()
    }

    /// The generic oracle equals the nav oracle on `env` for `specs` and a few fixed policies.
    fn agrees_with_nav_oracle(env: &NavEnv, specs: &[&str]) {
        let t = TabularOracle::new(env).unwrap();
        let n = env.n_cells();
        assert_eq!(t.n_reached(), n);
        assert_eq!(t.states(), (0..n).collect::<Vec<_>>().as_slice());
        let nav = Oracle::new(env);
        for src in specs {
            let ast = spec_lang::parse(src).unwrap();
            let c = CompiledSpec::new(&ast);
            let r = nav.spec_rewards(&ast);
            let opt = nav.optimum(&r);
            let (a, b) = (t.optimum(&c), opt.value);
            assert!(close(a, b), "{} {src}: optimum {a} vs {b}", env.name());
            let (a, b) = (t.random(&c), nav.random(&r));
            assert!(close(a, b), "{} {src}: random {a} vs {b}", env.name());
            let tables: Vec<Vec<usize>> = vec![
                opt.policy.clone(),
                vec![3; n],
                (0..n).map(|c| (c * 7 + c / 3) % 4).collect(),
            ];
            let mut q =
                |pairs: &[(usize, usize)]| pairs.iter().map(|&(p, s)| tables[p][s]).collect();
            let ps = t.reach(tables.len(), &mut q).unwrap();
            for (table, p) in tables.iter().zip(&ps) {
                assert_eq!(p.actions(), table.as_slice());
                let (a, b) = (t.evaluate(&c, p), nav.evaluate(&r, table));
                assert!(close(a, b), "{} {src}: evaluate {a} vs {b}", env.name());
                let s = t.scores(&c, p);
                let want = nav.scores(&ast, table);
                assert!(close(s.normalised, want.normalised), "{s:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn nav_generic_equals_nav_oracle() {
        let specs = ["o3", "o1 >= .8 & o3 <= .6", "!o2 | o1", "o2 >= 1 & o3"];
        agrees_with_nav_oracle(&nav(5, 3), &specs);
        agrees_with_nav_oracle(&nav(12, 3), &specs);
        agrees_with_nav_oracle(&nav(20, 6), &["o5", "o6 & !o4", "o1 >= .5 | o3 <= .2"]);
        let odd = nav(5, 2).with_slip(0.4).unwrap().with_horizon(7).unwrap();
        agrees_with_nav_oracle(&odd, &["o1", "!o2 & o1 >= .3"]);
        // Zero slip: outcomes of probability 0 are not stored.
        let exact = nav(12, 3).with_slip(0.0).unwrap();
        agrees_with_nav_oracle(&exact, &["o3", "o1 >= .8 & o3 <= .6"]);
        assert_eq!(TabularOracle::new(&exact).unwrap().n_outcomes(), 144 * 4);
        assert_eq!(
            TabularOracle::new(&nav(12, 3)).unwrap().n_outcomes(),
            144 * 16
        );
    }

    #[test]
    #[should_panic(expected = "objective o4")]
    fn missing_objectives_panic() {
        let t = TabularOracle::new(&nav(5, 3)).unwrap();
        assert!(t.check_spec(&spec("o4")).is_err());
        t.optimum(&spec("o4"));
    }

    #[test]
    fn sampled_scores_converge_to_evaluate() {
        let chain = Chain::new(3);
        let o = TabularOracle::new(&chain).unwrap();
        for table in [[1, 0, 0, 0], [0, 1, 0, 0], [1, 1, 0, 1]] {
            let p = table_policy(&o, &table);
            let s = spec("o1");
            let exact = o.evaluate(&s, &p);
            let (m, se) = mean_se(&o.sample_scores(&s, &p, 20_000, 5));
            assert!(
                (m - exact).abs() < 5.0 * se + 1e-9,
                "{table:?}: {m} ± {se} vs {exact}"
            );
            assert_eq!(o.sample(&s, &p, 20_000, 5), m);
            // The environment itself, without the model.
            let mut env = chain.clone();
            let mut act = |obs: &[f32]| table[obs.iter().position(|&x| x == 1.0).unwrap()];
            let (m, se) = mean_se(&sample_env_scores(&mut env, &s, 20_000, 9, &mut act).unwrap());
            assert!(
                (m - exact).abs() < 5.0 * se + 1e-9,
                "{table:?}: env {m} ± {se} vs {exact}"
            );
        }
        for (size, k, src) in [(12, 3, "o1 >= .8 & o3 <= .6"), (20, 6, "o5")] {
            let env = nav(size, k);
            let o = TabularOracle::new(&env).unwrap();
            let c = spec(src);
            let table: Vec<usize> = (0..size * size).map(|c| (c / 5) % 4).collect();
            let p = table_policy(&o, &table);
            let exact = o.evaluate(&c, &p);
            let (m, se) = mean_se(&o.sample_scores(&c, &p, 20_000, 11));
            assert!(
                (m - exact).abs() < 5.0 * se + 1e-9,
                "{src}: {m} ± {se} vs {exact}"
            );
            let mut env = env.clone();
            let mut act = |obs: &[f32]| table[obs.iter().position(|&x| x == 1.0).unwrap()];
            let (m, se) = mean_se(&sample_env_scores(&mut env, &c, 20_000, 3, &mut act).unwrap());
            assert!(
                (m - exact).abs() < 5.0 * se + 1e-9,
                "{src}: env {m} ± {se} vs {exact}"
            );
        }
    }

    #[test]
    fn sample_env_score_checks_its_inputs() {
        let mut env = nav(5, 2);
        let s = spec("o1");
        let mut bad = |_: &[f32]| 4;
        let e = crate::sample_env_score(&mut env, &s, 3, 0, &mut bad).unwrap_err();
        assert!(
            matches!(
                e,
                Error::PolicyAction {
                    action: 4,
                    n_actions: 4,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("step 0 of episode 0"));
        let mut ok = |_: &[f32]| 0;
        assert_eq!(
            crate::sample_env_score(&mut env, &spec("o3"), 3, 0, &mut ok),
            Err(Error::SpecObjective {
                objective: 3,
                n_objectives: 2
            })
        );
        // Seeded: the same seed gives the same mean.
        let a = crate::sample_env_score(&mut env, &s, 50, 7, &mut ok).unwrap();
        let b = crate::sample_env_score(&mut env, &s, 50, 7, &mut ok).unwrap();
        assert_eq!(a, b);
        assert!(
            crate::sample_env_score(&mut env, &s, 0, 7, &mut ok)
                .unwrap()
                .is_nan()
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn generic_equals_nav_on_any_slip_and_horizon(
            size in prop::sample::select(vec![5usize, 12]),
            k in 1usize..=6,
            obj in 1usize..=6,
            slip in 0.0f64..=1.0,
            horizon in 1usize..30,
            seed in any::<u64>(),
        ) {
            let obj = obj.min(k);
            let env = nav(size, k).with_slip(slip).unwrap().with_horizon(horizon).unwrap();
            let t = TabularOracle::new(&env).unwrap();
            let nav = Oracle::new(&env);
            let ast = spec_lang::Spec::Obj(obj);
            let c = CompiledSpec::new(&ast);
            let r = nav.spec_rewards(&ast);
            prop_assert!(close(t.optimum(&c), nav.optimum(&r).value));
            prop_assert!(close(t.random(&c), nav.random(&r)));
            let table: Vec<usize> = (0..env.n_cells())
                .map(|c| (crate::sub_seed(seed, c) % 4) as usize)
                .collect();
            let p = table_policy(&t, &table);
            prop_assert!(close(t.evaluate(&c, &p), nav.evaluate(&r, &table)));
            prop_assert!(t.evaluate(&c, &p) <= t.optimum(&c) + 1e-9);
        }
    }
}
