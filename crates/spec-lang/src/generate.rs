//! Seeded random generation of grammar-conforming specs, unique by canonical form.
//!
//! # Distribution (defaults of [`GeneratorConfig::new`])
//!
//! One draw:
//! 1. the number of atomic predicates `L` from `atom_weights` (weight `i` is for `L = i + 1`):
//!    weights 1, 12, 16, 17, 15, 12, 8, 5, 3, 2, 1.5, 1 for 1 … 12 atoms (78 % of draws have 1–6);
//! 2. a random binary tree with `L` leaves: the left subtree gets `k` leaves, `k` uniform in
//!    `1..L`, recursively, so nesting happens on both sides; every inner node is `&` with
//!    probability `p_and`, else `|`;
//! 3. every leaf: with probability `p_hard` a hard constraint `oN >= c` or `oN <= c` (equally
//!    likely, `c` uniform in {0, 1/s, 2/s, …, 1} for `constant_steps` = s, by default 10, so
//!    {0, .1, …, 1}), else a soft atom `oN` or (probability `p_negated`)
//!    `!oN`; `N` uniform in `1..=n_objectives`.
//!
//! A draw whose canonical text is longer than `max_len` (90) characters, or that was drawn
//! before (same canonical text), is discarded. [`generate_unique`] returns the specs in the
//! order they were first drawn.
//!
//! Canonical lengths (characters) of 50,000 specs over 3 objectives, seed 0, as measured by
//! this module's `distribution` test (which checks the bounds):
//!
//! | min | p10 | p25 | median | p75 | p90 | max | share ≤ 25 |
//! |---|---|---|---|---|---|---|---|
//! | 2 | 19 | 26 | 36 | 50 | 65 | 90 | 24.9 % |
//!
//! So the paper's curriculum (start at 25 characters, 20 increments up to the longest spec)
//! starts with a quarter of the set. There are only 72 single atoms over 3 objectives
//! (3 × (2 soft + 2 × 11 hard)), so 1-atom draws are rare on purpose. 50,000 specs over 3
//! objectives, or 40k / 60k / 80k over 2 / 4 / 6, take well under a second in release.

use std::collections::HashSet;

use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::ast::Spec;

/// Parameters of the spec generator (see the module docs for how they are used).
#[derive(Clone, Debug, PartialEq)]
pub struct GeneratorConfig {
    /// Objectives `o1` … `o{n_objectives}` appear in the specs (0 is treated as 1).
    pub n_objectives: usize,
    /// Relative weight of each number of atoms: entry `i` is for `i + 1` atoms.
    pub atom_weights: Vec<f64>,
    /// Probability that an atom is a hard constraint (`>=` / `<=`).
    pub p_hard: f64,
    /// Probability that a soft atom is negated (`!oN`).
    pub p_negated: f64,
    /// Probability that a binary operator is `&` (else `|`).
    pub p_and: f64,
    /// Longest canonical text kept, in characters.
    pub max_len: usize,
    /// Constants are `k / constant_steps`, `k` uniform in `0..=constant_steps` (clamped to
    /// `1..=1_000_000`): 10 gives the vocabulary's tenths, 100 hundredths.
    pub constant_steps: u32,
}

impl GeneratorConfig {
    /// The default distribution over `n_objectives` objectives.
    pub fn new(n_objectives: usize) -> GeneratorConfig {
        GeneratorConfig {
            n_objectives,
            atom_weights: vec![
                1.0, 12.0, 16.0, 17.0, 15.0, 12.0, 8.0, 5.0, 3.0, 2.0, 1.5, 1.0,
            ],
            p_hard: 0.4,
            p_negated: 0.4,
            p_and: 0.5,
            max_len: 90,
            constant_steps: 10,
        }
    }

    /// The default distribution with constants `k / constant_steps`.
    pub fn with_constant_steps(mut self, constant_steps: u32) -> GeneratorConfig {
        self.constant_steps = constant_steps;
        self
    }

    /// Draws one spec (not checked for length or uniqueness).
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> Spec {
        let total: f64 = self.atom_weights.iter().sum();
        let mut x = rng.random_range(0.0..total.max(f64::MIN_POSITIVE));
        let mut atoms = self.atom_weights.len().max(1);
        for (i, w) in self.atom_weights.iter().enumerate() {
            if x < *w {
                atoms = i + 1;
                break;
            }
            x -= w;
        }
        self.tree(rng, atoms)
    }

    fn tree(&self, rng: &mut ChaCha8Rng, atoms: usize) -> Spec {
        if atoms <= 1 {
            return self.atom(rng);
        }
        let k = rng.random_range(1..atoms);
        let and = rng.random_bool(self.p_and);
        let l = Box::new(self.tree(rng, k));
        let r = Box::new(self.tree(rng, atoms - k));
        if and { Spec::And(l, r) } else { Spec::Or(l, r) }
    }

    /// Draws one atomic predicate.
    pub fn atom(&self, rng: &mut ChaCha8Rng) -> Spec {
        let n = rng.random_range(1..=self.n_objectives.max(1));
        if rng.random_bool(self.p_hard) {
            let steps = self.constant_steps.clamp(1, 1_000_000);
            // `0..steps + 1`, not `0..=steps`: the two draw differently, and the shipped sets
            // were drawn with the former.
            let c = rng.random_range(0..steps + 1) as f32 / steps as f32;
            if rng.random_bool(0.5) {
                Spec::Ge(n, c)
            } else {
                Spec::Le(n, c)
            }
        } else if rng.random_bool(self.p_negated) {
            Spec::NotObj(n)
        } else {
            Spec::Obj(n)
        }
    }
}

/// `count` distinct specs (by canonical text) drawn from `cfg` with `ChaCha8Rng` seeded by
/// `seed`, in draw order. Deterministic for a seed. Returns fewer if `count` distinct specs are
/// not found within `100 * count + 100_000` draws (the space of short specs is finite).
pub fn generate_unique(cfg: &GeneratorConfig, count: usize, seed: u64) -> Vec<Spec> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut seen: HashSet<String> = HashSet::with_capacity(count);
    let mut out = Vec::with_capacity(count);
    let mut draws = 0usize;
    let max_draws = count.saturating_mul(100).saturating_add(100_000);
    while out.len() < count && draws < max_draws {
        draws += 1;
        let spec = cfg.sample(&mut rng);
        let text = spec.to_string();
        if text.chars().count() <= cfg.max_len && seen.insert(text) {
            out.push(spec);
        }
    }
    out
}

/// A train/test split of generated specs.
#[derive(Clone, Debug, PartialEq)]
pub struct SpecSet {
    /// The first 80 % (rounded down) of the shuffled specs.
    pub train: Vec<Spec>,
    /// The remaining 20 %.
    pub test: Vec<Spec>,
}

/// `count` unique specs over `n_objectives` objectives ([`GeneratorConfig::new`]), shuffled and
/// split 80:20 (train first: `count * 4 / 5` specs). Deterministic for a seed: generation uses
/// `seed`, the shuffle a `ChaCha8Rng` seeded with `seed ^ 0x5EED_5B11_7000_0000`.
pub fn spec_set(n_objectives: usize, count: usize, seed: u64) -> SpecSet {
    spec_set_with(&GeneratorConfig::new(n_objectives), count, seed)
}

/// [`spec_set`] with the generator `cfg`.
pub fn spec_set_with(cfg: &GeneratorConfig, count: usize, seed: u64) -> SpecSet {
    let mut specs = generate_unique(cfg, count, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_5B11_7000_0000);
    specs.shuffle(&mut rng);
    let test = specs.split_off(specs.len() * 4 / 5);
    SpecSet { train: specs, test }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse_for;

    fn lengths(specs: &[Spec]) -> Vec<usize> {
        let mut l: Vec<usize> = specs.iter().map(|s| s.to_string().len()).collect();
        l.sort_unstable();
        l
    }

    #[test]
    fn distribution() {
        let specs = generate_unique(&GeneratorConfig::new(3), 50_000, 0);
        assert_eq!(specs.len(), 50_000);
        let l = lengths(&specs);
        let short = l.iter().filter(|&&x| x <= 25).count() as f64 / l.len() as f64;
        let (min, median, max) = (l[0], l[l.len() / 2], l[l.len() - 1]);
        let pct = |p: usize| l[l.len() * p / 100];
        println!(
            "min {min} p10 {} p25 {} median {median} p75 {} p90 {} max {max} share<=25 {short:.3}",
            pct(10),
            pct(25),
            pct(75),
            pct(90)
        );
        assert!(min <= 3 && (85..=90).contains(&max), "{min} {max}");
        assert!((30..=50).contains(&median), "{median}");
        assert!((0.15..=0.30).contains(&short), "{short}");
        let mut seen = HashSet::new();
        for s in &specs {
            let text = s.to_string();
            assert_eq!(parse_for(&text, 3).as_ref(), Ok(s));
            assert!(seen.insert(text));
        }
    }

    #[test]
    fn environment_grid_sizes_are_reachable() {
        for (n, count) in [(2, 40_000), (4, 60_000), (6, 80_000)] {
            let specs = generate_unique(&GeneratorConfig::new(n), count, 7);
            assert_eq!(specs.len(), count, "{n} objectives");
            assert!(specs.iter().all(|s| s.max_objective() <= n));
            let l = lengths(&specs);
            let short = l.iter().filter(|&&x| x <= 25).count() as f64 / l.len() as f64;
            println!(
                "{n} objectives: min {} median {} max {} share<=25 {short:.3}",
                l[0],
                l[l.len() / 2],
                l[l.len() - 1]
            );
        }
    }

    #[test]
    fn constants_off_the_grid() {
        let cfg = GeneratorConfig::new(3).with_constant_steps(100);
        let specs = generate_unique(&cfg, 2000, 1);
        let mut consts = Vec::new();
        fn walk(s: &Spec, out: &mut Vec<f32>) {
            match s {
                Spec::Ge(_, c) | Spec::Le(_, c) => out.push(*c),
                Spec::And(a, b) | Spec::Or(a, b) => {
                    walk(a, out);
                    walk(b, out);
                }
                _ => {}
            }
        }
        for s in &specs {
            walk(s, &mut consts);
            assert_eq!(parse_for(&s.to_string(), 3).as_ref(), Ok(s));
        }
        let off = consts
            .iter()
            .filter(|&&c| crate::vocab::grid_index(c).is_none())
            .count();
        assert!(consts.iter().all(|c| (0.0..=1.0).contains(c)));
        assert!(
            (off as f64 / consts.len() as f64) > 0.8,
            "{off} of {}",
            consts.len()
        );
        // Tenths by default.
        let mut tenths = Vec::new();
        for s in generate_unique(&GeneratorConfig::new(3), 500, 1) {
            walk(&s, &mut tenths);
        }
        assert!(
            tenths
                .iter()
                .all(|&c| crate::vocab::grid_index(c).is_some())
        );
    }

    #[test]
    fn deterministic_and_split() {
        let a = spec_set(3, 1000, 42);
        let b = spec_set(3, 1000, 42);
        assert_eq!(a, b);
        assert_eq!((a.train.len(), a.test.len()), (800, 200));
        assert_ne!(spec_set(3, 1000, 43), a);
        // Nesting on both sides: some left operands are binary, some right ones are.
        let all: Vec<_> = a.train.iter().chain(&a.test).collect();
        let left = all
            .iter()
            .any(|s| matches!(s, Spec::And(l, _) | Spec::Or(l, _) if !l.is_atom()));
        let right = all
            .iter()
            .any(|s| matches!(s, Spec::And(_, r) | Spec::Or(_, r) if !r.is_atom()));
        assert!(left && right);
    }
}
