//! The named random streams an experiment derives from a run's seed. Stream `s`, index `i` is
//! `morl_env::sub_seed(seed, s.base + i)`: a SplitMix64 mix, so streams are unrelated to each
//! other and to the seed itself. Each stream has room for [`WIDTH`] indices.

/// Indices one stream may use (`0..WIDTH`); the streams' bases are this far apart.
pub const WIDTH: usize = 10_000;

/// A family of seeds derived from a run's seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stream {
    base: usize,
}

/// Per spec `i`: the fine-tuned agent of `warm-start`.
pub const WARM_START: Stream = Stream { base: 0 };
/// Per chunk `i`: a batched network of single-spec baselines.
pub const BASELINE_CHUNKS: Stream = Stream { base: WIDTH };
/// Index 0: the sampled episodes of every evaluation of a run.
pub const EVAL_EPISODES: Stream = Stream { base: 2 * WIDTH };
/// Index 0: the resamples of a summary's bootstrap confidence intervals (under the smallest seed).
pub const BOOTSTRAP: Stream = Stream { base: 3 * WIDTH };

impl Stream {
    /// The seed of index `i` of this stream under the run seed `seed`.
    pub fn seed(self, seed: u64, i: usize) -> u64 {
        debug_assert!(i < WIDTH, "stream index {i} out of range");
        morl_env::sub_seed(seed, self.base + i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_do_not_overlap() {
        let all = [WARM_START, BASELINE_CHUNKS, EVAL_EPISODES, BOOTSTRAP];
        let mut seeds: Vec<u64> = all
            .iter()
            .flat_map(|s| (0..100).map(move |i| s.seed(7, i)))
            .collect();
        seeds.sort_unstable();
        seeds.dedup();
        assert_eq!(seeds.len(), 400);
        // The baselines' chunks keep the seeds they always had.
        assert_eq!(BASELINE_CHUNKS.seed(7, 3), morl_env::sub_seed(7, 10_003));
    }
}
