//! Replay buffer of multi-objective transitions with n-step relabelling.
//!
//! Each transition stores `(s, a, s', terminated, truncated, r)` where `s`, `s'` are observations
//! (interned in an [`ObsTable`], so a tabular world stores each distinct one once) and `r` is the
//! reward VECTOR, so that any specification (or weight vector) can relabel any transition.
//! n-step returns are computed per (transition, specification) at sampling time: a window starts at
//! the sampled transition and follows the next stored ones of the same episode for up to `n` steps. It
//! stops at the end of an episode: after a termination nothing is bootstrapped; after a truncation
//! (time limit) the target bootstraps from the last next state, as after any other window. Transitions
//! must be pushed in the order they happen, one environment per buffer.

use rand::RngExt;
use spec_lang::CompiledSpec;

use crate::learn::obs_table::ObsTable;

/// Ring buffer of transitions (struct of arrays).
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    capacity: usize,
    n_obj: usize,
    /// The distinct observations; `obs` and `next_obs` hold their ids.
    table: ObsTable,
    obs: Vec<u32>,
    actions: Vec<u8>,
    next_obs: Vec<u32>,
    terminated: Vec<bool>,
    /// Episode ended after this transition (terminated or truncated).
    ended: Vec<bool>,
    rewards: Vec<f32>,
    len: usize,
    head: usize,
}

/// A sampled batch with its n-step windows, ready to be relabelled by any specifications.
#[derive(Clone, Debug, PartialEq)]
pub struct NStepBatch {
    /// Observation of the first state of each tuple, row-major `[B × obs_dim]`.
    pub states: Vec<f32>,
    /// Action taken in it `[B]`.
    pub actions: Vec<usize>,
    /// Observation of the state the target bootstraps from (the next state of the window's last
    /// step), row-major `[B × obs_dim]`.
    pub next_states: Vec<f32>,
    /// `γ^k · (1 − terminated)` per tuple `[B]`, `k` its window length.
    pub bootstrap: Vec<f32>,
    /// Window length `k` per tuple (1 ≤ k ≤ n).
    pub steps: Vec<usize>,
    /// The reward vectors of every window step, row-major `[V × n_obj]`.
    pub step_rewards: Vec<f32>,
    /// Tuple of each window step `[V]`.
    pub owner: Vec<usize>,
    /// Discount `γ^j` of each window step `[V]`.
    pub discount: Vec<f32>,
    /// Number of objectives.
    pub n_obj: usize,
}

impl NStepBatch {
    /// Number of tuples.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Number of window steps (reward vectors) over all tuples.
    pub fn n_vectors(&self) -> usize {
        self.owner.len()
    }

    /// n-step scalar returns from per-step scalar rewards `values` (row-major `[M × V]`, one row per
    /// conditioning): `out[m·B + b] = Σ_j γ^j · values[m·V + v_j(b)]`.
    pub fn returns_from_values(&self, m: usize, values: &[f32]) -> Vec<f32> {
        let b = self.len();
        let v = self.n_vectors();
        let mut out = vec![0.0f32; m * b];
        for mi in 0..m {
            let row = &values[mi * v..(mi + 1) * v];
            let dst = &mut out[mi * b..(mi + 1) * b];
            for (j, &x) in row.iter().enumerate() {
                dst[self.owner[j]] += self.discount[j] * x;
            }
        }
        out
    }

    /// n-step returns of every (specification, tuple) pair, row-major `[M × B]`, with spec-lang's batched
    /// evaluator.
    pub fn relabel_specs(&self, specs: &[CompiledSpec]) -> Vec<f32> {
        let values = spec_lang::eval_many(specs, &self.step_rewards, self.n_obj);
        self.returns_from_values(specs.len(), &values)
    }

    /// n-step returns of every (weight vector, tuple) pair, row-major `[M × B]`, reward `w · r`.
    pub fn relabel_weights(&self, weights: &[Vec<f32>]) -> Vec<f32> {
        let v = self.n_vectors();
        let mut values = Vec::with_capacity(weights.len() * v);
        for w in weights {
            for r in self.step_rewards.chunks_exact(self.n_obj) {
                values.push(w.iter().zip(r).map(|(a, b)| a * b).sum());
            }
        }
        self.returns_from_values(weights.len(), &values)
    }
}

impl Replay {
    /// An empty buffer of `capacity` transitions with observations of `obs_dim` values and
    /// `n_obj` objectives.
    pub fn new(capacity: usize, obs_dim: usize, n_obj: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            capacity,
            n_obj,
            table: ObsTable::new(obs_dim),
            obs: Vec::with_capacity(capacity.min(1 << 20)),
            actions: Vec::new(),
            next_obs: Vec::new(),
            terminated: Vec::new(),
            ended: Vec::new(),
            rewards: Vec::new(),
            len: 0,
            head: 0,
        }
    }

    /// Capacity in transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Number of objectives of the stored reward vectors.
    pub fn n_objectives(&self) -> usize {
        self.n_obj
    }

    /// The observation size.
    pub fn obs_dim(&self) -> usize {
        self.table.dim()
    }

    /// Number of distinct observations held.
    pub fn distinct_observations(&self) -> usize {
        self.table.len()
    }

    /// Stores one transition (overwriting the oldest when full). `obs` and `next_obs` have
    /// `obs_dim` values and `reward` `n_obj` values (extra values are ignored, missing rewards
    /// read as 0).
    pub fn push(
        &mut self,
        obs: &[f32],
        action: usize,
        next_obs: &[f32],
        reward: &[f32],
        terminated: bool,
        truncated: bool,
    ) {
        let cell = self.table.intern(obs);
        let next_cell = self.table.intern(next_obs);
        let ended = terminated || truncated;
        let mut r = [0.0f32; 16];
        let k = self.n_obj;
        let rv: Vec<f32>;
        let row: &[f32] = if k <= 16 {
            for (d, s) in r.iter_mut().zip(reward.iter()).take(k) {
                *d = *s;
            }
            &r[..k]
        } else {
            rv = (0..k)
                .map(|i| reward.get(i).copied().unwrap_or(0.0))
                .collect();
            &rv
        };
        if self.obs.len() < self.capacity {
            self.obs.push(cell);
            self.actions.push(action as u8);
            self.next_obs.push(next_cell);
            self.terminated.push(terminated);
            self.ended.push(ended);
            self.rewards.extend_from_slice(row);
        } else {
            let h = self.head;
            self.obs[h] = cell;
            self.actions[h] = action as u8;
            self.next_obs[h] = next_cell;
            self.terminated[h] = terminated;
            self.ended[h] = ended;
            self.rewards[h * k..(h + 1) * k].copy_from_slice(row);
        }
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        // Observations that no stored transition uses any more are dropped once they could
        // outnumber the live ones (never, in a tabular world).
        if self.table.len() > 2 * self.capacity + 64 {
            self.table
                .compact(self.obs.iter_mut().chain(self.next_obs.iter_mut()));
        }
    }

    /// The buffer as bytes (little endian; used inside checkpoints): five `u64` (capacity,
    /// objectives, length, head, stored), the observation table, then the transitions.
    pub fn to_bytes(&self) -> Vec<u8> {
        let stored = self.obs.len();
        let mut out = Vec::with_capacity(
            56 + 4 * self.table.len() * self.table.dim() + stored * (11 + 4 * self.n_obj),
        );
        for x in [self.capacity, self.n_obj, self.len, self.head, stored] {
            out.extend_from_slice(&(x as u64).to_le_bytes());
        }
        self.table.to_bytes(&mut out);
        for i in 0..stored {
            out.extend_from_slice(&self.obs[i].to_le_bytes());
            out.extend_from_slice(&self.next_obs[i].to_le_bytes());
            out.push(self.actions[i]);
            out.push(self.terminated[i] as u8 | ((self.ended[i] as u8) << 1));
        }
        for r in &self.rewards {
            out.extend_from_slice(&r.to_le_bytes());
        }
        out
    }

    /// Reads a buffer written by [`Replay::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> crate::Result<Self> {
        let bad = || crate::Error::Checkpoint("malformed replay buffer".into());
        let u64_at = |i: usize| -> crate::Result<usize> {
            let b = bytes.get(i * 8..i * 8 + 8).ok_or_else(bad)?;
            Ok(u64::from_le_bytes(b.try_into().map_err(|_| bad())?) as usize)
        };
        let (capacity, n_obj, len, head, stored) =
            (u64_at(0)?, u64_at(1)?, u64_at(2)?, u64_at(3)?, u64_at(4)?);
        if capacity == 0 || stored > capacity || len != stored || head >= capacity || n_obj > 1024 {
            return Err(bad());
        }
        let (table, body) = ObsTable::from_bytes(&bytes[40..]).ok_or_else(bad)?;
        if body.len() != stored * 10 + stored * n_obj * 4 {
            return Err(bad());
        }
        let n_rows = table.len() as u32;
        let mut rb = Replay::new(capacity, table.dim(), n_obj);
        rb.table = table;
        for i in 0..stored {
            let t = &body[i * 10..i * 10 + 10];
            let (a, b) = (
                u32::from_le_bytes(t[0..4].try_into().map_err(|_| bad())?),
                u32::from_le_bytes(t[4..8].try_into().map_err(|_| bad())?),
            );
            if a >= n_rows || b >= n_rows {
                return Err(bad());
            }
            rb.obs.push(a);
            rb.next_obs.push(b);
            rb.actions.push(t[8]);
            rb.terminated.push(t[9] & 1 == 1);
            rb.ended.push(t[9] & 2 == 2);
        }
        rb.rewards = body[stored * 10..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        rb.len = len;
        rb.head = head;
        Ok(rb)
    }

    /// `batch` transition positions sampled uniformly with replacement.
    pub fn sample<R: rand::Rng + ?Sized>(&self, batch: usize, rng: &mut R) -> Vec<usize> {
        if self.len == 0 {
            return Vec::new();
        }
        (0..batch).map(|_| rng.random_range(0..self.len)).collect()
    }

    /// The reward vector stored at a position.
    pub fn reward(&self, pos: usize) -> &[f32] {
        &self.rewards[pos * self.n_obj..(pos + 1) * self.n_obj]
    }

    /// Age rank of a position: 0 for the oldest stored transition.
    fn rank(&self, pos: usize) -> usize {
        let oldest = if self.len < self.capacity {
            0
        } else {
            self.head
        };
        (pos + self.capacity - oldest) % self.capacity
    }

    /// The n-step windows of the transitions at `positions`, with discount `gamma`.
    pub fn nstep(&self, positions: &[usize], n: usize, gamma: f64) -> NStepBatch {
        let n = n.max(1);
        let b = positions.len();
        let d = self.table.dim();
        let mut out = NStepBatch {
            states: Vec::with_capacity(b * d),
            actions: Vec::with_capacity(b),
            next_states: Vec::with_capacity(b * d),
            bootstrap: Vec::with_capacity(b),
            steps: Vec::with_capacity(b),
            step_rewards: Vec::with_capacity(b * n * self.n_obj),
            owner: Vec::with_capacity(b * n),
            discount: Vec::with_capacity(b * n),
            n_obj: self.n_obj,
        };
        for (t, &p) in positions.iter().enumerate() {
            let rank = self.rank(p);
            let mut k = 0;
            let mut last = p;
            let mut disc = 1.0f64;
            while k < n && rank + k < self.len {
                let q = (p + k) % self.capacity;
                out.step_rewards.extend_from_slice(self.reward(q));
                out.owner.push(t);
                out.discount.push(disc as f32);
                disc *= gamma;
                last = q;
                k += 1;
                if self.ended[q] {
                    break;
                }
            }
            out.states.extend_from_slice(self.table.get(self.obs[p]));
            out.actions.push(self.actions[p] as usize);
            out.next_states
                .extend_from_slice(self.table.get(self.next_obs[last]));
            out.bootstrap.push(if self.terminated[last] {
                0.0
            } else {
                disc as f32
            });
            out.steps.push(k);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Pushes an episode of `len` steps with rewards `[t, 1]` and observations `[base + t]`.
    fn episode(rb: &mut Replay, base: usize, len: usize, terminate: bool) {
        for t in 0..len {
            let end = t + 1 == len;
            rb.push(
                &[(base + t) as f32],
                t % 4,
                &[(base + t + 1) as f32],
                &[t as f32, 1.0],
                end && terminate,
                end && !terminate,
            );
        }
    }

    #[test]
    fn one_step_matches_stored_tuple() {
        let mut rb = Replay::new(10, 1, 2);
        episode(&mut rb, 0, 5, false);
        let b = rb.nstep(&[2], 1, 0.9);
        assert_eq!(b.states, vec![2.0]);
        assert_eq!(b.actions, vec![2]);
        assert_eq!(b.next_states, vec![3.0]);
        assert!((b.bootstrap[0] - 0.9).abs() < 1e-6);
        assert_eq!(b.step_rewards, vec![2.0, 1.0]);
    }

    #[test]
    fn nstep_stops_at_truncation_and_bootstraps() {
        let mut rb = Replay::new(100, 1, 2);
        episode(&mut rb, 0, 5, false); // truncated after 5 steps
        episode(&mut rb, 10, 5, true); // terminated after 5 steps
        let b = rb.nstep(&[3, 4, 0, 8, 9], 3, 0.5);
        assert_eq!(b.steps, vec![2, 1, 3, 2, 1]);
        assert_eq!(b.next_states, vec![5.0, 5.0, 3.0, 15.0, 15.0]);
        assert!((b.bootstrap[0] - 0.25).abs() < 1e-6); // truncated: bootstrap γ²
        assert!((b.bootstrap[2] - 0.125).abs() < 1e-6);
        assert_eq!(b.bootstrap[3], 0.0); // terminated: no bootstrap
        assert_eq!(b.bootstrap[4], 0.0);
        // Linear relabel with w = (1, 0): reward t, discounted.
        let r = b.relabel_weights(&[vec![1.0, 0.0], vec![0.0, 1.0]]);
        assert_eq!(r.len(), 10);
        assert!((r[0] - (3.0 + 0.5 * 4.0)).abs() < 1e-6);
        assert!((r[2] - (0.0 + 0.5 * 1.0 + 0.25 * 2.0)).abs() < 1e-6);
        assert!((r[5] - 1.5).abs() < 1e-6); // second weight, tuple 0: 1 + .5
        assert!((r[7] - 1.75).abs() < 1e-6);
    }

    #[test]
    fn window_stops_at_newest_and_ring_wraps() {
        let mut rb = Replay::new(4, 1, 2);
        for t in 0..6 {
            rb.push(
                &[t as f32],
                0,
                &[(t + 1) as f32],
                &[t as f32, 0.0],
                false,
                false,
            );
        }
        assert_eq!(rb.len(), 4);
        // Stored: positions 0..4 hold t = 4, 5, 2, 3 (head = 2); the newest is t = 5 at position 1.
        let b = rb.nstep(&[1, 2], 3, 1.0);
        assert_eq!(b.steps, vec![1, 3]); // t=5 is the newest; t=2 → 2,3,4 wraps around
        assert_eq!(b.states, vec![5.0, 2.0]);
        assert_eq!(b.next_states, vec![6.0, 5.0]);
        let r = b.relabel_weights(&[vec![1.0, 0.0]]);
        assert_eq!(r, vec![5.0, 2.0 + 3.0 + 4.0]);
    }

    #[test]
    fn bytes_round_trip() {
        let mut rb = Replay::new(4, 1, 2);
        for t in 0..6 {
            rb.push(
                &[t as f32, 1.0],
                t % 4,
                &[(t + 1) as f32, 1.0],
                &[t as f32, 0.5],
                t == 3,
                t == 4,
            );
        }
        let back = Replay::from_bytes(&rb.to_bytes()).unwrap();
        assert_eq!(back, rb);
        assert!(Replay::from_bytes(&rb.to_bytes()[..30]).is_err());
    }

    #[test]
    fn distinct_observations_are_stored_once_and_stay_bounded() {
        // A tabular stream: 3 distinct observations however many transitions.
        let mut rb = Replay::new(100, 2, 1);
        for t in 0..1000 {
            let (a, b) = ([(t % 3) as f32, 1.0], [((t + 1) % 3) as f32, 1.0]);
            rb.push(&a, 0, &b, &[0.5], false, t % 10 == 9);
        }
        assert_eq!(rb.distinct_observations(), 3);
        // A continuous stream: every observation new, the table stays bounded by the capacity.
        let mut rb = Replay::new(50, 1, 1);
        for t in 0..2000 {
            rb.push(&[t as f32], 0, &[t as f32 + 0.5], &[0.5], false, false);
            assert!(rb.distinct_observations() <= 2 * 50 + 64 + 2);
        }
        // What is left is exactly the newest 50 transitions.
        let positions: Vec<usize> = (0..50).collect();
        let b = rb.nstep(&positions, 1, 1.0);
        let mut firsts = b.states.clone();
        firsts.sort_by(f32::total_cmp);
        assert_eq!(firsts, (1950..2000).map(|t| t as f32).collect::<Vec<_>>());
        for (s, n) in b.states.iter().zip(&b.next_states) {
            assert_eq!(*n, s + 0.5);
        }
    }

    #[test]
    fn seeded_sampling_is_reproducible() {
        let mut rb = Replay::new(50, 1, 2);
        episode(&mut rb, 0, 30, false);
        let a = rb.sample(32, &mut ChaCha8Rng::seed_from_u64(9));
        let b = rb.sample(32, &mut ChaCha8Rng::seed_from_u64(9));
        assert_eq!(a, b);
        assert!(a.iter().all(|&i| i < 30));
        assert!(
            Replay::new(5, 1, 2)
                .sample(3, &mut ChaCha8Rng::seed_from_u64(0))
                .is_empty()
        );
    }
}
