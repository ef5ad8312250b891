//! Specification weights for sampling toward what the agent learns worst: each training spec's last TD error.
//!
//! In the spirit of prioritised level replay (Jiang et al., 2021), every training specification
//! keeps a score — the mean `|Q(s, a) − y|` over its rows in the last update that drew it, `1`
//! before its first — and a draw picks a specification with probability
//! `(1 − uniform) · w_i / Σ w + uniform / n` among the `n` available, where `w_i = score_i^alpha`.
//! Weights are held as integers (`score^alpha` in units of `2^-20`, at least 1) in a Fenwick tree,
//! so that its sums are exact: the weights a checkpoint saves rebuild the very tree the run had,
//! and a resumed run draws what the uninterrupted one would have.
//!
//! Positions here are those of the caller's order (the curriculum's, by text length), so that
//! the available specifications are always a prefix `0..n`.

use rand::RngExt;

/// One unit of score in integer weight: `2^20`.
const UNIT: f64 = (1u64 << 20) as f64;
/// The largest integer weight (`2^40`, a score of about `10^6` at `alpha` 1): sums of 50,000
/// of them stay far below `u64::MAX`.
const MAX_WEIGHT: u64 = 1 << 40;

/// Integer weights by position, and their Fenwick tree.
#[derive(Clone, Debug, PartialEq)]
pub struct SpecWeights {
    alpha: f64,
    uniform: f64,
    /// Weight of each position.
    weights: Vec<u64>,
    /// Fenwick tree over `weights` (1-based: `tree[i]` sums `weights[i − lsb(i) .. i]`).
    tree: Vec<u64>,
}

impl SpecWeights {
    /// `n` positions, every one at the weight of score 1; draws uniform with probability
    /// `uniform`, else proportional to `score^alpha`.
    pub fn new(n: usize, alpha: f64, uniform: f64) -> Self {
        let mut w = Self {
            alpha,
            uniform,
            weights: Vec::new(),
            tree: Vec::new(),
        };
        let one = w.weight_of(1.0);
        w.rebuild(vec![one; n]);
        w
    }

    /// The integer weight of a score.
    pub fn weight_of(&self, score: f32) -> u64 {
        let s = f64::from(score);
        if !s.is_finite() || s <= 0.0 {
            return 1;
        }
        let w = (s.powf(self.alpha) * UNIT).round();
        if w >= MAX_WEIGHT as f64 {
            MAX_WEIGHT
        } else {
            (w as u64).max(1)
        }
    }

    /// Number of positions.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Whether there are no positions.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// The weights by position (what a checkpoint keeps).
    pub fn weights(&self) -> &[u64] {
        &self.weights
    }

    /// Replaces every weight (from a checkpoint), rebuilding the tree.
    pub fn rebuild(&mut self, weights: Vec<u64>) {
        let n = weights.len();
        let mut tree = vec![0u64; n + 1];
        // Each node takes its own weight, then (complete: its children come before it) passes
        // its sum up to its parent.
        for (i, &w) in weights.iter().enumerate() {
            let j = i + 1;
            tree[j] += w;
            let parent = j + (j & j.wrapping_neg());
            if parent <= n {
                tree[parent] += tree[j];
            }
        }
        self.weights = weights;
        self.tree = tree;
    }

    /// Sets the score of position `pos`.
    pub fn observe(&mut self, pos: usize, score: f32) {
        let w = self.weight_of(score);
        self.set(pos, w);
    }

    fn set(&mut self, pos: usize, w: u64) {
        let old = self.weights[pos];
        self.weights[pos] = w;
        let mut j = pos + 1;
        while j < self.tree.len() {
            self.tree[j] = self.tree[j] - old + w;
            j += j & j.wrapping_neg();
        }
    }

    /// Sum of the weights of positions `0..n`.
    fn prefix(&self, n: usize) -> u64 {
        let mut j = n.min(self.weights.len());
        let mut s = 0;
        while j > 0 {
            s += self.tree[j];
            j &= j - 1;
        }
        s
    }

    /// The position `p` with `prefix(p) ≤ u < prefix(p + 1)`.
    fn find(&self, mut u: u64) -> usize {
        let n = self.weights.len();
        let mut pos = 0;
        let mut step = n.next_power_of_two();
        while step > 0 {
            let next = pos + step;
            if next <= n && self.tree[next] <= u {
                pos = next;
                u -= self.tree[next];
            }
            step >>= 1;
        }
        pos
    }

    /// `k` distinct positions among `0..n` (all of them when `k ≥ n`), drawn one at a time
    /// without replacement.
    pub fn sample_distinct<R: rand::Rng + ?Sized>(
        &mut self,
        n: usize,
        k: usize,
        rng: &mut R,
    ) -> Vec<usize> {
        let n = n.min(self.weights.len());
        let k = k.min(n);
        let mut chosen: Vec<usize> = Vec::with_capacity(k);
        // The chosen positions' weights, zeroed while the draw goes on.
        let mut saved: Vec<u64> = Vec::with_capacity(k);
        while chosen.len() < k {
            let total = self.prefix(n);
            let pos = if total == 0 || rng.random::<f64>() < self.uniform {
                // Uniform among the positions not chosen yet: the `i`-th of them.
                let mut i = rng.random_range(0..n - chosen.len());
                let mut sorted = chosen.clone();
                sorted.sort_unstable();
                for c in sorted {
                    if c <= i {
                        i += 1;
                    }
                }
                i
            } else {
                self.find(rng.random_range(0..total))
            };
            saved.push(self.weights[pos]);
            self.set(pos, 0);
            chosen.push(pos);
        }
        for (&pos, &w) in chosen.iter().zip(&saved) {
            self.set(pos, w);
        }
        chosen
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn brute_prefix(w: &SpecWeights, n: usize) -> u64 {
        w.weights[..n].iter().sum()
    }

    #[test]
    fn tree_sums_match_the_weights_after_updates_and_rebuilds() {
        let mut w = SpecWeights::new(37, 1.0, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for step in 0..500 {
            let pos = rng.random_range(0..37);
            w.observe(pos, rng.random::<f32>() * 3.0);
            let n = rng.random_range(0..=37);
            assert_eq!(w.prefix(n), brute_prefix(&w, n), "step {step}");
        }
        // A rebuild from the weights alone gives the same tree (what a resume relies on).
        let mut rebuilt = SpecWeights::new(0, 1.0, 0.0);
        rebuilt.rebuild(w.weights().to_vec());
        assert_eq!(rebuilt, w);
    }

    #[test]
    fn find_inverts_the_prefix_sums() {
        let mut w = SpecWeights::new(10, 1.0, 0.0);
        for (i, s) in [0.5f32, 0.0, 2.0, 1.0, 0.25, 4.0, 0.0, 1.0, 3.0, 0.125]
            .into_iter()
            .enumerate()
        {
            w.observe(i, s);
        }
        for u in [0, 1, 100_000, (1 << 20) * 3, brute_prefix(&w, 10) - 1] {
            let p = w.find(u);
            assert!(
                brute_prefix(&w, p) <= u && u < brute_prefix(&w, p + 1),
                "u {u} → {p}"
            );
        }
    }

    #[test]
    fn draws_follow_the_weights_and_stay_in_the_prefix() {
        // Position 3 has 8 times the score of the others; with `uniform` 0 it is drawn 8/(8+5)
        // of the time among the first 6, and positions 6.. never are.
        let mut w = SpecWeights::new(10, 1.0, 0.0);
        for i in 0..10 {
            w.observe(i, if i == 3 { 8.0 } else { 1.0 });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let draws = 20_000;
        let mut hits = 0;
        for _ in 0..draws {
            let p = w.sample_distinct(6, 1, &mut rng)[0];
            assert!(p < 6);
            hits += usize::from(p == 3);
        }
        let share = hits as f64 / draws as f64;
        assert!((share - 8.0 / 13.0).abs() < 0.02, "share {share}");
        // With `uniform` 1 the weights do not matter.
        let mut u = w.clone();
        u.uniform = 1.0;
        let hits = (0..draws)
            .filter(|_| u.sample_distinct(6, 1, &mut rng)[0] == 3)
            .count();
        assert!((hits as f64 / draws as f64 - 1.0 / 6.0).abs() < 0.02);
    }

    #[test]
    fn distinct_draws_restore_the_weights() {
        let mut w = SpecWeights::new(12, 2.0, 0.3);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for i in 0..12 {
            w.observe(i, 0.1 * i as f32);
        }
        let before = w.clone();
        for _ in 0..200 {
            let mut s = w.sample_distinct(9, 5, &mut rng);
            s.sort_unstable();
            s.dedup();
            assert_eq!(s.len(), 5);
            assert!(s.iter().all(|&p| p < 9));
            assert_eq!(w, before);
        }
        // Asking for more than are available gives all of them.
        let mut all = w.sample_distinct(4, 10, &mut rng);
        all.sort_unstable();
        assert_eq!(all, vec![0, 1, 2, 3]);
    }

    #[test]
    fn weights_are_positive_and_bounded() {
        let w = SpecWeights::new(1, 1.0, 0.0);
        assert_eq!(w.weight_of(0.0), 1);
        assert_eq!(w.weight_of(f32::NAN), 1);
        assert_eq!(w.weight_of(1.0), 1 << 20);
        assert_eq!(w.weight_of(f32::MAX), MAX_WEIGHT);
    }
}
