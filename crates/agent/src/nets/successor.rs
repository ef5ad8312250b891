//! The successor-feature agent's model: a reward alphabet, K policies' successor features per
//! observation (a table over the observations met), and GPI over them for any specification.
//!
//! In every world here a spec's reward at a step is a function of the step's reward vector, and a
//! world emits few distinct vectors: its *reward alphabet*, indexed in the order the learner meets
//! them. A spec is then a linear task over the one-hot of the vector's index, its weights the
//! spec's values on the alphabet (its *fingerprint*). Policy `k` (greedy for training spec `k`)
//! has successor features `ψ_k(s, a)`, the expected discounted count of each symbol from `(s, a)`
//! on; any spec `w` is answered with no retraining by generalised policy improvement,
//! `π(s) = argmax_a max_k ψ_k(s, a) · w` (Barreto et al. 2017).
//!
//! The features are a table over the distinct observations met (bit-exact rows): on the grids the
//! observation is the one-hot cell, so the table is the successor representation of each policy;
//! on the ports it is the position and the collected items. A row's symbols are those the alphabet
//! held when it was last written; later symbols read as 0 there (nothing was counted yet).

use std::collections::HashMap;

use morl_env::successor::{AlphabetFull, RewardAlphabet};
use spec_lang::{CompiledSpec, Spec};

use crate::{Error, Result};

/// The magic of [`SfModel::to_bytes`].
const MAGIC: &[u8; 8] = b"MORLSF02";

/// The most feature values (and own values) a model read from bytes may hold: 2^28 `f32`, 1 GiB
/// (a 20x20 model of 50 policies has 3.2·10⁷).
pub(crate) const MAX_VALUES: usize = 1 << 28;

/// The most actions a model read from bytes may have.
pub(crate) const MAX_ACTIONS: usize = 1 << 16;

/// One outcome experienced from an observation and action, with how often it came.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeenOutcome {
    /// The symbol of its reward vector.
    pub symbol: u32,
    /// The next observation's row, or [`SeenOutcome::END`] when the step terminated.
    pub next: u32,
    /// How many times it was experienced.
    pub count: u32,
}

impl SeenOutcome {
    /// The `next` of a terminating outcome (nothing is bootstrapped after it).
    pub const END: u32 = u32::MAX;
}

/// The successor-feature model: the alphabet, the policies' specifications and their
/// fingerprints, and per observation met the features `ψ[symbol][action][policy]`, the policies'
/// own values `Q_k(s, a) = ψ_k(s, a) · w_k` and the outcomes experienced from each action.
#[derive(Clone, Debug)]
pub struct SfModel {
    pub(crate) n_actions: usize,
    obs_dim: usize,
    pub(crate) alphabet: RewardAlphabet,
    policy_specs: Vec<Spec>,
    pub(crate) compiled: Vec<CompiledSpec>,
    /// The policies' fingerprints, `[K][alphabet]`.
    pub(crate) weights: Vec<Vec<f32>>,
    /// The same, symbol-major: `[alphabet × K]`.
    pub(crate) weights_t: Vec<f32>,
    index: HashMap<Vec<u32>, usize>,
    /// The observations met, row-major `[N × obs_dim]`.
    obs: Vec<f32>,
    /// Per observation, `[symbols × A × K]` (symbol-major, so a new symbol appends; the policies
    /// of one action contiguous, as a TD step writes them).
    pub(crate) psi: Vec<Vec<f32>>,
    /// `[N × K × A]`.
    pub(crate) q: Vec<f32>,
    /// The outcomes experienced from each `(observation, action)`, `[N × A]`, in the order
    /// first met, and their total counts.
    pub(crate) outcomes: Vec<Vec<SeenOutcome>>,
    pub(crate) totals: Vec<u32>,
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

impl SfModel {
    /// An empty model of `policy_specs`' policies in a world of `n_objectives` objectives,
    /// `n_actions` actions and observations of `obs_dim` values, its alphabet capped at `cap`.
    ///
    /// # Errors
    /// [`Error::Input`] with no policies, or a policy reading an objective the world lacks.
    pub fn new(
        n_objectives: usize,
        n_actions: usize,
        obs_dim: usize,
        policy_specs: &[Spec],
        cap: usize,
    ) -> Result<Self> {
        if policy_specs.is_empty() {
            return Err(Error::Input(
                "the successor-feature agent needs at least one policy".into(),
            ));
        }
        let compiled: Vec<CompiledSpec> = policy_specs.iter().map(CompiledSpec::new).collect();
        if let Some((s, _)) = policy_specs
            .iter()
            .zip(&compiled)
            .find(|(_, c)| c.max_objective() > n_objectives)
        {
            return Err(Error::Input(format!(
                "policy spec `{s}` uses an objective beyond the environment's {n_objectives}"
            )));
        }
        Ok(Self {
            n_actions,
            obs_dim,
            alphabet: RewardAlphabet::new(n_objectives, cap),
            weights: vec![Vec::new(); policy_specs.len()],
            weights_t: Vec::new(),
            policy_specs: policy_specs.to_vec(),
            compiled,
            index: HashMap::new(),
            obs: Vec::new(),
            psi: Vec::new(),
            q: Vec::new(),
            outcomes: Vec::new(),
            totals: Vec::new(),
        })
    }

    /// The number `K` of policies.
    pub fn n_policies(&self) -> usize {
        self.policy_specs.len()
    }

    /// The policies' specifications, in order.
    pub fn policy_specs(&self) -> &[Spec] {
        &self.policy_specs
    }

    /// The number of actions.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The length of an observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The number of objectives.
    pub fn n_objectives(&self) -> usize {
        self.alphabet.n_objectives()
    }

    /// Whether the model fits a world of `world` = (objectives, actions, observation length),
    /// called `name` in the message, which names both shapes when it does not.
    ///
    /// # Errors
    /// The message, when the shapes differ.
    pub fn check_fits(
        &self,
        name: &str,
        world: (usize, usize, usize),
    ) -> std::result::Result<(), String> {
        let model = (self.n_objectives(), self.n_actions, self.obs_dim);
        if model == world {
            return Ok(());
        }
        let of = |(k, a, d): (usize, usize, usize)| {
            format!("{k} objectives, {a} actions, observations of {d} values")
        };
        Err(format!(
            "the successor-feature model was learned in another world ({}) and does not fit \
             {name} ({})",
            of(model),
            of(world)
        ))
    }

    /// The reward alphabet met so far.
    pub fn alphabet(&self) -> &RewardAlphabet {
        &self.alphabet
    }

    /// The number of distinct observations met.
    pub fn n_observations(&self) -> usize {
        self.index.len()
    }

    /// The symbol of a reward vector, added to the alphabet (and to every policy's fingerprint)
    /// if new.
    ///
    /// # Errors
    /// [`Error::Input`] naming the cap and the count when the alphabet is full.
    pub fn symbol(&mut self, reward: &[f32]) -> Result<usize> {
        let before = self.alphabet.len();
        let j = self.alphabet.insert(reward).map_err(full)?;
        if j == before {
            for (w, c) in self.weights.iter_mut().zip(&self.compiled) {
                let v = c.eval(reward);
                w.push(v);
                self.weights_t.push(v);
            }
        }
        Ok(j)
    }

    /// The row of an observation, if it was met.
    pub fn row(&self, obs: &[f32]) -> Option<usize> {
        self.index.get(&bits(obs)).copied()
    }

    /// The row of an observation, added (with zero features) if new.
    pub fn row_or_insert(&mut self, obs: &[f32]) -> usize {
        let next = self.index.len();
        let (k, a) = (self.n_policies(), self.n_actions);
        *self.index.entry(bits(obs)).or_insert_with(|| {
            self.obs.extend_from_slice(obs);
            self.psi.push(Vec::new());
            self.q.extend(std::iter::repeat_n(0.0, k * a));
            self.outcomes.extend(std::iter::repeat_n(Vec::new(), a));
            self.totals.extend(std::iter::repeat_n(0, a));
            next
        })
    }

    /// A spec's fingerprint: its value on each symbol of the alphabet.
    pub fn fingerprint(&self, spec: &CompiledSpec) -> Vec<f32> {
        self.alphabet.vectors().map(|r| spec.eval(r)).collect()
    }

    /// Policy `k`'s fingerprint.
    pub fn policy_weights(&self, k: usize) -> &[f32] {
        &self.weights[k]
    }

    /// The features of a row, `[symbols × A × K]` (fewer symbols than the alphabet when the row
    /// was last written before the later ones were met).
    pub fn psi(&self, row: usize) -> &[f32] {
        &self.psi[row]
    }

    /// The policies' own values of a row, `[K × A]`.
    pub fn own_q(&self, row: usize) -> &[f32] {
        let ka = self.n_policies() * self.n_actions;
        &self.q[row * ka..(row + 1) * ka]
    }

    /// The outcomes experienced from a row's action, and their total count.
    pub fn seen(&self, row: usize, action: usize) -> (&[SeenOutcome], u32) {
        let i = row * self.n_actions + action;
        (&self.outcomes[i], self.totals[i])
    }

    /// Counts one experienced transition: the symbol of its reward (added to the alphabet if
    /// new), the rows of both observations (added if new).
    ///
    /// # Errors
    /// As [`SfModel::symbol`].
    pub fn experience(
        &mut self,
        obs: &[f32],
        action: usize,
        reward: &[f32],
        next_obs: &[f32],
        terminated: bool,
    ) -> Result<()> {
        let symbol = self.symbol(reward)? as u32;
        let row = self.row_or_insert(obs);
        let next = if terminated {
            SeenOutcome::END
        } else {
            self.row_or_insert(next_obs) as u32
        };
        let i = row * self.n_actions + action;
        let list = &mut self.outcomes[i];
        match list
            .iter_mut()
            .find(|o| o.symbol == symbol && o.next == next)
        {
            Some(o) => o.count = o.count.saturating_add(1),
            None => list.push(SeenOutcome {
                symbol,
                next,
                count: 1,
            }),
        }
        self.totals[i] = self.totals[i].saturating_add(1);
        Ok(())
    }

    /// This model with one more policy, greedy for `spec`, after the others (a warm start's):
    /// the alphabet, the observations, the counted outcomes and every other policy's features
    /// and values unchanged, the new policy's features and values zero, to be learned from the
    /// counts and new experience.
    ///
    /// # Errors
    /// [`Error::Input`] if `spec` reads an objective the world lacks.
    pub fn with_policy(&self, spec: &Spec) -> Result<SfModel> {
        let compiled = CompiledSpec::new(spec);
        if compiled.max_objective() > self.n_objectives() {
            return Err(Error::Input(format!(
                "policy spec `{spec}` uses an objective beyond the environment's {}",
                self.n_objectives()
            )));
        }
        let (k, a) = (self.n_policies(), self.n_actions);
        let w = self.fingerprint(&compiled);
        // Every `[K]` block (per symbol and action, per row and action) gains one entry.
        let grow = |v: &[f32], new: &mut dyn FnMut() -> f32| -> Vec<f32> {
            v.chunks_exact(k)
                .flat_map(|c| c.iter().copied().chain(std::iter::once(new())))
                .collect()
        };
        debug_assert_eq!(self.weights_t.len(), w.len() * k);
        let mut m = self.clone();
        let mut next = w.iter().copied();
        m.weights_t = grow(&self.weights_t, &mut || {
            next.next().expect("one per symbol")
        });
        m.weights.push(w);
        m.policy_specs.push(spec.clone());
        m.compiled.push(compiled);
        m.psi = self.psi.iter().map(|p| grow(p, &mut || 0.0)).collect();
        m.q = self
            .q
            .chunks_exact(k * a)
            .flat_map(|row| row.iter().copied().chain(std::iter::repeat_n(0.0, a)))
            .collect();
        Ok(m)
    }

    /// The observations met, row-major `[N × obs_dim]`, in row order.
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    /// Replaces the counted outcomes, `[N × A]` lists (a compact model's, see
    /// `nets::successor_compact`), and their totals.
    pub(crate) fn set_outcomes(&mut self, outcomes: Vec<Vec<SeenOutcome>>) {
        debug_assert_eq!(outcomes.len(), self.outcomes.len());
        // Each list's counts sum within 32 bits (checked by the compact reader).
        self.totals = outcomes
            .iter()
            .map(|l| l.iter().fold(0u32, |t, o| t.saturating_add(o.count)))
            .collect();
        self.outcomes = outcomes;
    }

    /// Replaces every row's features, `[N][d × A × K]` over the whole alphabet, and sets the
    /// own values to `ψ_k · w_k` from them.
    pub(crate) fn set_features(&mut self, psi: Vec<Vec<f32>>) {
        let (k, a) = (self.n_policies(), self.n_actions);
        debug_assert_eq!(psi.len(), self.psi.len());
        for (row, features) in psi.iter().enumerate() {
            let q = &mut self.q[row * k * a..(row + 1) * k * a];
            q.fill(0.0);
            for (block, wj) in features
                .chunks_exact(k * a)
                .zip(self.weights_t.chunks_exact(k))
            {
                for (act, per_policy) in block.chunks_exact(k).enumerate() {
                    for (p, (&f, &w)) in per_policy.iter().zip(wj).enumerate() {
                        q[p * a + act] += f * w;
                    }
                }
            }
        }
        self.psi = psi;
    }

    /// Mutable access (tests): the features (grown to the whole alphabet) and the own values of
    /// a row.
    #[cfg(test)]
    pub(crate) fn row_mut(&mut self, row: usize) -> (&mut [f32], &mut [f32]) {
        let ka = self.n_policies() * self.n_actions;
        let want = self.alphabet.len() * ka;
        let psi = &mut self.psi[row];
        if psi.len() < want {
            psi.resize(want, 0.0);
        }
        (psi, &mut self.q[row * ka..(row + 1) * ka])
    }

    /// GPI's values `max_k ψ_k(s, a) · w` of the actions at a row, for a fingerprint `w` (of
    /// the whole alphabet or a prefix of it); all zero at an observation never met.
    pub fn gpi_q(&self, row: Option<usize>, w: &[f32], out: &mut [f32], scratch: &mut Vec<f32>) {
        let (k, a) = (self.n_policies(), self.n_actions);
        out.fill(0.0);
        let Some(row) = row else { return };
        let psi = &self.psi[row];
        scratch.clear();
        scratch.resize(k * a, 0.0);
        for (block, &wj) in psi.chunks_exact(k * a).zip(w) {
            if wj != 0.0 {
                for (acc, &p) in scratch.iter_mut().zip(block) {
                    *acc += p * wj;
                }
            }
        }
        for (o, per_action) in out.iter_mut().zip(scratch.chunks_exact(k)) {
            *o = per_action.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        }
    }

    /// GPI's values `[P × U × A]` of `P` fingerprints on `U` observations (row-major
    /// `[U × obs_dim]`): what an exact scorer reads greedy policies from.
    pub fn gpi_values(&self, fingerprints: &[Vec<f32>], rows: &[f32]) -> Vec<f32> {
        let a = self.n_actions;
        let ids: Vec<Option<usize>> = rows
            .chunks_exact(self.obs_dim.max(1))
            .map(|o| self.row(o))
            .collect();
        let mut out = vec![0.0; fingerprints.len() * ids.len() * a];
        let mut scratch = Vec::new();
        for (w, block) in fingerprints.iter().zip(out.chunks_exact_mut(ids.len() * a)) {
            for (&id, o) in ids.iter().zip(block.chunks_exact_mut(a)) {
                self.gpi_q(id, w, o, &mut scratch);
            }
        }
        out
    }

    /// The model as bytes (every field, in order, little-endian).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        let (put, floats) = (put_num, put_floats);
        put(&mut out, self.n_objectives());
        put(&mut out, self.n_actions);
        put(&mut out, self.obs_dim);
        put(&mut out, self.alphabet.cap());
        put(&mut out, self.policy_specs.len());
        for s in &self.policy_specs {
            let t = s.to_string();
            put(&mut out, t.len());
            out.extend_from_slice(t.as_bytes());
        }
        floats(&mut out, self.alphabet.rows());
        floats(&mut out, &self.obs);
        for p in &self.psi {
            floats(&mut out, p);
        }
        floats(&mut out, &self.q);
        for list in &self.outcomes {
            put(&mut out, list.len());
            for o in list {
                for x in [o.symbol, o.next, o.count] {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
        }
        out
    }

    /// Reads [`SfModel::to_bytes`].
    ///
    /// # Errors
    /// [`Error::Checkpoint`] if the bytes are not such a model.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let bad = |what: &str| Error::Checkpoint(format!("successor-feature model: {what}"));
        let mut r = Reader::new(bytes);
        if r.take(8).ok_or_else(|| bad("truncated"))? != MAGIC {
            return Err(bad("not a successor-feature model (bad magic)"));
        }
        let mut num = || r.num().ok_or_else(|| bad("truncated"));
        let (k_obj, n_actions, obs_dim, cap, n_pol) = (num()?, num()?, num()?, num()?, num()?);
        let mut specs = Vec::with_capacity(n_pol.min(1 << 16));
        for _ in 0..n_pol {
            let len = r.num().ok_or_else(|| bad("truncated"))?;
            let text = r.take(len).ok_or_else(|| bad("truncated"))?;
            let text = std::str::from_utf8(text).map_err(|_| bad("a policy spec is not UTF-8"))?;
            specs.push(spec_lang::parse(text).map_err(|e| bad(&format!("policy spec: {e}")))?);
        }
        let mut m = SfModel::new(k_obj, n_actions, obs_dim, &specs, cap)
            .map_err(|e| bad(&e.to_string()))?;
        let alphabet = r.floats().ok_or_else(|| bad("truncated"))?;
        for v in alphabet.chunks_exact(k_obj.max(1)) {
            m.symbol(v).map_err(|e| bad(&e.to_string()))?;
        }
        let obs = r.floats().ok_or_else(|| bad("truncated"))?;
        if obs_dim == 0 || !obs.len().is_multiple_of(obs_dim) {
            return Err(bad("observation rows do not fit the observation length"));
        }
        // Each row holds `K × A` own values and `A` outcome lists (a length each in the bytes):
        // refused before they are allocated if they cannot fit.
        let rows = obs.len() / obs_dim;
        let fits = n_actions <= MAX_ACTIONS
            && rows
                .checked_mul(n_pol)
                .and_then(|x| x.checked_mul(n_actions))
                .is_some_and(|x| x <= MAX_VALUES)
            && rows
                .checked_mul(n_actions)
                .and_then(|x| x.checked_mul(8))
                .is_some_and(|x| x <= r.remaining());
        if !fits {
            return Err(bad(
                "the rows do not fit the actions, the policies or the bytes",
            ));
        }
        for o in obs.chunks_exact(obs_dim) {
            m.row_or_insert(o);
        }
        let ka = n_pol * n_actions;
        for i in 0..m.index.len() {
            let p = r.floats().ok_or_else(|| bad("truncated"))?;
            if !p.len().is_multiple_of(ka.max(1)) || p.len() > m.alphabet.len() * ka {
                return Err(bad("a feature row does not fit the alphabet"));
            }
            m.psi[i] = p;
        }
        let q = r.floats().ok_or_else(|| bad("truncated"))?;
        if q.len() != m.q.len() {
            return Err(bad("own values do not fit"));
        }
        m.q = q;
        let (rows, symbols) = (m.index.len() as u32, m.alphabet.len() as u32);
        for (list, total) in m.outcomes.iter_mut().zip(m.totals.iter_mut()) {
            let n = r.num().ok_or_else(|| bad("truncated"))?;
            for _ in 0..n {
                let mut x = [0u32; 3];
                for v in &mut x {
                    let b = r.take(4).ok_or_else(|| bad("truncated"))?;
                    *v = u32::from_le_bytes(b.try_into().expect("4 bytes"));
                }
                let [symbol, next, count] = x;
                if symbol >= symbols || (next >= rows && next != SeenOutcome::END) || count == 0 {
                    return Err(bad("an outcome does not fit the alphabet or the rows"));
                }
                list.push(SeenOutcome {
                    symbol,
                    next,
                    count,
                });
                *total = total.saturating_add(count);
            }
        }
        if r.remaining() != 0 {
            return Err(bad("trailing bytes"));
        }
        Ok(m)
    }
}

fn full(e: AlphabetFull) -> Error {
    Error::Input(format!(
        "the world emitted {} distinct reward vectors, more than the successor-feature agent's alphabet cap of {} (raise `alphabet_cap`)",
        e.count, e.cap
    ))
}

/// Writes a `u64` length or count (what [`Reader::num`] reads).
pub(crate) fn put_num(out: &mut Vec<u8>, x: usize) {
    out.extend_from_slice(&(x as u64).to_le_bytes());
}

/// Writes a length, then that many `f32`s (what [`Reader::floats`] reads).
pub(crate) fn put_floats(out: &mut Vec<u8>, v: &[f32]) {
    put_num(out, v.len());
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// Little-endian fields read in order from bytes (the model formats' reader); `None` past the
/// end.
pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, at: 0 }
    }

    /// The next `n` bytes.
    pub(crate) fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.at.checked_add(n)?;
        let out = self.bytes.get(self.at..end)?;
        self.at = end;
        Some(out)
    }

    /// A `u64` length or count.
    pub(crate) fn num(&mut self) -> Option<usize> {
        usize::try_from(u64::from_le_bytes(self.take(8)?.try_into().ok()?)).ok()
    }

    /// A length, then that many `f32`s.
    pub(crate) fn floats(&mut self) -> Option<Vec<f32>> {
        let n = self.num()?;
        let b = self.take(n.checked_mul(4)?)?;
        Some(
            b.chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
                .collect(),
        )
    }

    /// The bytes not read yet.
    pub(crate) fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(s: &str) -> Spec {
        spec_lang::parse(s).unwrap()
    }

    #[test]
    fn symbols_extend_every_fingerprint_and_rows_round_trip() {
        let mut m = SfModel::new(2, 3, 2, &[spec("o1"), spec("!o2")], 3).unwrap();
        assert_eq!(m.symbol(&[1.0, 0.0]).unwrap(), 0);
        assert_eq!(m.symbol(&[0.0, 1.0]).unwrap(), 1);
        assert_eq!(m.symbol(&[1.0, 0.0]).unwrap(), 0);
        assert_eq!(m.policy_weights(0), &[1.0, 0.0]);
        assert_eq!(m.policy_weights(1), &[1.0, 0.0]);
        m.symbol(&[0.5, 0.5]).unwrap();
        let e = m.symbol(&[0.25, 0.5]).unwrap_err().to_string();
        assert!(e.contains("4 distinct") && e.contains("cap of 3"), "{e}");
        let r = m.row_or_insert(&[0.0, 1.0]);
        assert_eq!(m.row_or_insert(&[0.0, 1.0]), r);
        let (psi, q) = m.row_mut(r);
        psi[1] = 2.0; // symbol 0, action 0, policy 1
        q[3] = 2.0; // policy 1, action 0
        m.experience(&[0.0, 1.0], 1, &[0.5, 0.5], &[1.0, 1.0], false)
            .unwrap();
        m.experience(&[0.0, 1.0], 1, &[0.5, 0.5], &[1.0, 1.0], false)
            .unwrap();
        m.experience(&[0.0, 1.0], 1, &[1.0, 0.0], &[0.0, 0.0], true)
            .unwrap();
        let (seen, total) = m.seen(r, 1);
        assert_eq!(total, 3);
        assert_eq!(seen.len(), 2);
        assert_eq!((seen[0].count, seen[1].next), (2, SeenOutcome::END));
        let back = SfModel::from_bytes(&m.to_bytes()).unwrap();
        assert_eq!(back.to_bytes(), m.to_bytes());
        assert_eq!(back.psi(r), m.psi(r));
        assert!(SfModel::from_bytes(&m.to_bytes()[..20]).is_err());
        // GPI: policy 1's feature on action 0 under w = [1, 0, 0].
        let mut out = vec![0.0; 3];
        m.gpi_q(Some(r), &[1.0, 0.0, 0.0], &mut out, &mut Vec::new());
        assert_eq!(out, vec![2.0, 0.0, 0.0]);
        m.gpi_q(None, &[1.0, 0.0, 0.0], &mut out, &mut Vec::new());
        assert_eq!(out, vec![0.0; 3]);
    }

    #[test]
    fn a_policy_beyond_the_objectives_is_refused() {
        let e = SfModel::new(2, 4, 1, &[spec("o3")], 8).unwrap_err();
        assert!(e.to_string().contains("beyond the environment's 2"));
        assert!(SfModel::new(2, 4, 1, &[], 8).is_err());
    }
}
