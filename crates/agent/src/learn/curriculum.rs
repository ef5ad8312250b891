//! The length curriculum over specifications (paper, "Learning Curriculum").
//!
//! Only specifications whose canonical text has at most `L` characters are sampled, for episodes and
//! for relabelling. `L` starts at `base_len` and grows `increments` times, once every `period`
//! environment steps, in equal steps up to the longest specification of the set. With the curriculum
//! off, every specification is available from the start. Among the available ones a draw is
//! uniform, or (with [`SpecPriorityConfig`]) weighted by each one's last TD error
//! ([`crate::learn::priority`]).

use rand::RngExt;
use rand::seq::index;
use spec_lang::Spec;

use crate::learn::config::{CurriculumConfig, SpecPriorityConfig};
use crate::learn::priority::SpecWeights;
use crate::learn::schedule::staircase;

/// Specification sampling under the length curriculum.
///
/// Indices returned refer to the slice of specifications the curriculum was built from.
#[derive(Clone, Debug)]
pub struct Curriculum {
    cfg: CurriculumConfig,
    /// Indices of the specifications sorted by canonical text length (ties by index).
    order: Vec<usize>,
    /// Length of `order[i]`'s canonical text.
    sorted_lens: Vec<usize>,
    /// Weights by position in `order`, when sampling is by TD error.
    weights: Option<SpecWeights>,
    /// Whether episodes draw by weight too (else uniformly).
    weighted_episodes: bool,
    /// Position in `order` of each specification (for [`Curriculum::observe`]).
    position: Vec<usize>,
}

impl Curriculum {
    /// Builds the curriculum over `specs` (lengths of their canonical `Display` texts).
    pub fn new(specs: &[Spec], cfg: &CurriculumConfig) -> Self {
        let lens: Vec<usize> = specs
            .iter()
            .map(|s| s.to_string().chars().count())
            .collect();
        Self::from_lengths(&lens, cfg)
    }

    /// Builds the curriculum from the text length of every specification.
    pub fn from_lengths(lens: &[usize], cfg: &CurriculumConfig) -> Self {
        let mut order: Vec<usize> = (0..lens.len()).collect();
        order.sort_by_key(|&i| (lens[i], i));
        let sorted_lens = order.iter().map(|&i| lens[i]).collect();
        let mut position = vec![0; lens.len()];
        for (p, &i) in order.iter().enumerate() {
            position[i] = p;
        }
        Self {
            cfg: cfg.clone(),
            order,
            sorted_lens,
            weights: None,
            weighted_episodes: false,
            position,
        }
    }

    /// The same curriculum drawing by TD error (`Some`) or uniformly (`None`).
    pub fn with_priority(mut self, priority: Option<&SpecPriorityConfig>) -> Self {
        self.weights = priority.map(|p| SpecWeights::new(self.len(), p.alpha, p.uniform));
        self.weighted_episodes = priority.is_some_and(|p| p.episodes);
        self
    }

    /// Whether draws are weighted by TD error.
    pub fn is_weighted(&self) -> bool {
        self.weights.is_some()
    }

    /// Records the mean |TD error| of specification `spec`'s rows in an update (no-op when
    /// sampling is uniform).
    pub fn observe(&mut self, spec: usize, td_error: f32) {
        if let Some(w) = &mut self.weights {
            w.observe(self.position[spec], td_error);
        }
    }

    /// The weights by specification index (empty when sampling is uniform), for a checkpoint.
    pub fn spec_weights(&self) -> Vec<u64> {
        match &self.weights {
            Some(w) => {
                let mut by_spec = vec![0; self.len()];
                for (p, &i) in self.order.iter().enumerate() {
                    by_spec[i] = w.weights()[p];
                }
                by_spec
            }
            None => Vec::new(),
        }
    }

    /// Restores [`Curriculum::spec_weights`].
    ///
    /// # Errors
    /// A message when the saved weights do not fit this curriculum (their count, or weights saved
    /// for uniform sampling or none saved for weighted).
    pub fn restore_spec_weights(&mut self, by_spec: &[u64]) -> Result<(), String> {
        match &mut self.weights {
            None if by_spec.is_empty() => Ok(()),
            None => {
                Err("the checkpoint has specification weights; this run samples uniformly".into())
            }
            Some(w) if by_spec.len() == self.order.len() => {
                w.rebuild(self.order.iter().map(|&i| by_spec[i]).collect());
                Ok(())
            }
            Some(_) => Err(format!(
                "the checkpoint has {} specification weights; this run has {} specifications \
                 sampled by weight",
                by_spec.len(),
                self.order.len()
            )),
        }
    }

    /// Number of specifications in the set.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Length of the longest specification of the set.
    pub fn longest(&self) -> usize {
        self.sorted_lens.last().copied().unwrap_or(0)
    }

    /// The maximum text length `L` at an environment step (the longest spec when the curriculum is off).
    pub fn max_len(&self, step: usize) -> usize {
        if !self.cfg.enabled {
            return self.longest();
        }
        staircase(
            self.cfg.base_len,
            self.longest(),
            self.cfg.increments,
            self.cfg.period,
            step,
        )
    }

    /// How many specifications are available at a step: those of length ≤ `L`, but at least `min_count`
    /// (the shortest ones) so that sampling never runs dry.
    pub fn available(&self, step: usize, min_count: usize) -> usize {
        let l = self.max_len(step);
        let n = self.sorted_lens.partition_point(|&x| x <= l);
        n.max(min_count.min(self.len()))
    }

    /// One specification index for an episode among those available at `step`: uniform, or by
    /// weight when episodes draw by TD error.
    ///
    /// Returns `None` only for an empty set.
    pub fn sample<R: rand::Rng + ?Sized>(&mut self, step: usize, rng: &mut R) -> Option<usize> {
        let n = self.available(step, 1);
        if n == 0 {
            return None;
        }
        match &mut self.weights {
            Some(w) if self.weighted_episodes => Some(self.order[w.sample_distinct(n, 1, rng)[0]]),
            _ => Some(self.order[rng.random_range(0..n)]),
        }
    }

    /// `k` distinct specification indices among those available at `step` (fewer only when the
    /// whole set has fewer than `k`): uniform, or by weight when sampling is by TD error.
    pub fn sample_distinct<R: rand::Rng + ?Sized>(
        &mut self,
        step: usize,
        k: usize,
        rng: &mut R,
    ) -> Vec<usize> {
        let n = self.available(step, k);
        let k = k.min(n);
        let positions = match &mut self.weights {
            Some(w) => w.sample_distinct(n, k, rng),
            None => index::sample(rng, n, k).into_vec(),
        };
        positions.into_iter().map(|i| self.order[i]).collect()
    }

    /// Indices of all specifications available at `step` (for tests and reports).
    pub fn available_indices(&self, step: usize) -> Vec<usize> {
        self.order[..self.available(step, 1)].to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn lens() -> Vec<usize> {
        // 100 specs of lengths 2..=101.
        (0..100).map(|i| 2 + (i * 37) % 100).collect()
    }

    #[test]
    fn only_short_specs_early_then_all() {
        let lens = lens();
        let mut c = Curriculum::from_lengths(&lens, &CurriculumConfig::default());
        assert_eq!(c.longest(), 101);
        assert_eq!(c.max_len(0), 25);
        assert_eq!(c.max_len(100_000), 101);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..500 {
            let i = c.sample(0, &mut rng).unwrap();
            assert!(lens[i] <= 25);
            for j in c.sample_distinct(0, 8, &mut rng) {
                assert!(lens[j] <= 25);
            }
        }
        assert_eq!(c.available_indices(0).len(), 24); // lengths 2..=25
        assert_eq!(c.available_indices(100_000).len(), 100);
        // Grows monotonically.
        let mut last = 0;
        for step in (0..120_000).step_by(5_000) {
            let n = c.available(step, 1);
            assert!(n >= last);
            last = n;
        }
    }

    #[test]
    fn off_switch_gives_all_specs() {
        let lens = lens();
        let cfg = CurriculumConfig {
            enabled: false,
            ..Default::default()
        };
        let mut c = Curriculum::from_lengths(&lens, &cfg);
        assert_eq!(c.available_indices(0).len(), 100);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let long = (0..2000)
            .filter(|_| lens[c.sample(0, &mut rng).unwrap()] > 25)
            .count();
        assert!(long > 1000);
    }

    #[test]
    fn distinct_and_never_dry() {
        // All specs longer than the base length: the shortest ones are still available.
        let lens = vec![40, 50, 60, 70, 80, 90, 100, 110, 120, 130];
        let mut c = Curriculum::from_lengths(&lens, &CurriculumConfig::default());
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = c.sample_distinct(0, 8, &mut rng);
        let mut u = s.clone();
        u.sort();
        u.dedup();
        assert_eq!(u.len(), 8);
        assert!(c.sample(0, &mut rng).is_some());
        assert!(
            Curriculum::from_lengths(&[], &CurriculumConfig::default())
                .sample(0, &mut rng)
                .is_none()
        );
        assert_eq!(c.sample_distinct(0, 20, &mut rng).len(), 10);
    }

    #[test]
    fn weighted_draws_stay_under_the_curriculum_and_follow_the_td_errors() {
        let lens = lens();
        let prio = SpecPriorityConfig {
            alpha: 1.0,
            uniform: 0.0,
            episodes: true,
        };
        let mut c = Curriculum::from_lengths(&lens, &CurriculumConfig::default())
            .with_priority(Some(&prio));
        assert!(c.is_weighted());
        // The spec of length 10 (index 8) has a far larger TD error than the others.
        let hard = lens.iter().position(|&l| l == 10).unwrap();
        for i in 0..lens.len() {
            c.observe(i, if i == hard { 100.0 } else { 0.01 });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut hits = 0;
        for _ in 0..300 {
            let s = c.sample_distinct(0, 4, &mut rng);
            assert!(s.iter().all(|&j| lens[j] <= 25));
            hits += usize::from(s.contains(&hard));
            assert_eq!(c.sample(0, &mut rng).map(|j| lens[j] <= 25), Some(true));
        }
        assert!(hits > 290, "{hits}");
        // The weights survive a round trip by specification index, and refuse a misfit.
        let saved = c.spec_weights();
        assert_eq!(saved.len(), lens.len());
        let mut d = Curriculum::from_lengths(&lens, &CurriculumConfig::default())
            .with_priority(Some(&prio));
        d.restore_spec_weights(&saved).unwrap();
        assert_eq!(d.spec_weights(), saved);
        let (mut r1, mut r2) = (rng.clone(), rng.clone());
        assert_eq!(
            c.sample_distinct(90_000, 16, &mut r1),
            d.sample_distinct(90_000, 16, &mut r2)
        );
        assert!(d.restore_spec_weights(&saved[1..]).is_err());
        let mut uniform = Curriculum::from_lengths(&lens, &CurriculumConfig::default());
        assert!(uniform.spec_weights().is_empty());
        assert!(uniform.restore_spec_weights(&saved).is_err());
        assert!(uniform.restore_spec_weights(&[]).is_ok());
    }

    #[test]
    fn spec_lengths_from_canonical_text() {
        let specs = vec![
            Spec::Obj(1),
            Spec::And(Box::new(Spec::Obj(1)), Box::new(Spec::NotObj(2))),
        ];
        let c = Curriculum::new(&specs, &CurriculumConfig::default());
        assert_eq!(c.longest(), specs[1].to_string().len());
    }
}
