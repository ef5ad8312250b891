//! Many copies of a navigation environment stepped together, with flat buffers.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::grid::actions::N_ACTIONS;
use crate::grid::nav::{NavEnv, sample_next, sample_start};

/// The seed of copy `index` of a [`VecNavEnv`] created with `seed` (a SplitMix64 mix, so the
/// copies' streams are unrelated). `VecNavEnv::new(env, n, seed)` followed by `reset_all()`
/// behaves, copy by copy, exactly like `NavEnv::reset(Some(sub_seed(seed, i)))` followed by
/// `reset(None)` after every truncation.
pub fn sub_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed
        ^ (index as u64)
            .wrapping_add(1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The outcome of [`VecNavEnv::step_all`]: flat buffers, one entry (or row) per copy.
#[derive(Clone, Copy, Debug)]
pub struct VecStep<'a> {
    /// The cell each copy entered (before any auto-reset).
    pub cells: &'a [usize],
    /// The reward vectors, row-major `[n × k]`.
    pub rewards: &'a [f32],
    /// Whether each copy reached a terminal state (always false here).
    pub terminated: &'a [bool],
    /// Whether each copy's episode was cut off by the time limit at this step.
    pub truncated: &'a [bool],
    /// The cell each copy is in now: equal to `cells` except for copies whose episode ended,
    /// which have been reset to a new start cell. Choose the next actions from these.
    pub current: &'a [usize],
}

/// `n` copies of a [`NavEnv`] with independent seeded streams, stepped together. A copy whose
/// episode ends is reset automatically (see [`VecStep`]).
#[derive(Clone, Debug)]
pub struct VecNavEnv {
    env: NavEnv,
    rngs: Vec<ChaCha8Rng>,
    current: Vec<usize>,
    t: Vec<usize>,
    next: Vec<usize>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    started: bool,
}

impl VecNavEnv {
    /// `n` copies of `env` (map, objectives, slip, horizon, observation kind); copy `i` is
    /// seeded with [`sub_seed`]`(seed, i)`. Call [`VecNavEnv::reset_all`] to draw the start
    /// cells (stepping first does it implicitly).
    pub fn new(env: &NavEnv, n: usize, seed: u64) -> VecNavEnv {
        let k = env.n_objectives();
        VecNavEnv {
            env: env.clone(),
            rngs: (0..n)
                .map(|i| ChaCha8Rng::seed_from_u64(sub_seed(seed, i)))
                .collect(),
            current: vec![0; n],
            t: vec![0; n],
            next: vec![0; n],
            rewards: vec![0.0; n * k],
            terminated: vec![false; n],
            truncated: vec![false; n],
            started: false,
        }
    }

    /// The number of copies.
    pub fn len(&self) -> usize {
        self.rngs.len()
    }

    /// Whether there are no copies.
    pub fn is_empty(&self) -> bool {
        self.rngs.is_empty()
    }

    /// The environment the copies were made from (its tables; its own state is not used).
    pub fn env(&self) -> &NavEnv {
        &self.env
    }

    /// The number of objectives `k`.
    pub fn n_objectives(&self) -> usize {
        self.env.n_objectives()
    }

    /// The observation length of one copy.
    pub fn obs_size(&self) -> usize {
        self.env.obs_size()
    }

    /// Starts a new episode in every copy (a uniform start cell drawn from each copy's stream)
    /// and returns the start cells.
    pub fn reset_all(&mut self) -> &[usize] {
        let n_cells = self.env.n_cells();
        for (i, rng) in self.rngs.iter_mut().enumerate() {
            self.current[i] = sample_start(n_cells, rng);
            self.t[i] = 0;
        }
        self.started = true;
        &self.current
    }

    /// Reseeds every copy (copy `i` with [`sub_seed`]`(seed, i)`) and starts new episodes.
    pub fn reset_all_seeded(&mut self, seed: u64) -> &[usize] {
        for (i, rng) in self.rngs.iter_mut().enumerate() {
            *rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, i));
        }
        self.reset_all()
    }

    /// The cells the copies are in now.
    pub fn cells(&self) -> &[usize] {
        &self.current
    }

    /// The number of steps each copy has taken in its current episode.
    pub fn elapsed(&self) -> &[usize] {
        &self.t
    }

    /// Writes the observations of the current cells into `out`, row-major `[n × obs_size]`.
    ///
    /// # Panics
    /// If `out` is shorter than `len() * obs_size()`.
    pub fn observe_all(&self, out: &mut [f32]) {
        self.env.observe_cells(&self.current, out);
    }

    /// Steps every copy with its action (`actions[i]` for copy `i`). Copies whose episode ends
    /// (truncation after `horizon` steps) are reset to a new start cell, reported in
    /// [`VecStep::current`]; [`VecStep::cells`] holds the cell entered before the reset.
    ///
    /// # Panics
    /// If `actions.len() != len()` or an action is `>= 4`.
    pub fn step_all(&mut self, actions: &[usize]) -> VecStep<'_> {
        assert_eq!(actions.len(), self.len(), "one action per copy");
        if !self.started {
            self.reset_all();
        }
        let k = self.env.n_objectives;
        let n_cells = self.env.n_cells();
        let horizon = self.env.horizon;
        let slip = self.env.slip;
        let moves = &self.env.moves;
        let table = &self.env.rewards;
        for (i, &a) in actions.iter().enumerate() {
            assert!(a < N_ACTIONS, "invalid action {a} for copy {i}");
            let rng = &mut self.rngs[i];
            let next = sample_next(moves, self.current[i], a, slip, rng);
            self.next[i] = next;
            self.rewards[i * k..(i + 1) * k].copy_from_slice(&table[next * k..(next + 1) * k]);
            self.t[i] += 1;
            let done = self.t[i] >= horizon;
            self.terminated[i] = false;
            self.truncated[i] = done;
            if done {
                self.current[i] = sample_start(n_cells, rng);
                self.t[i] = 0;
            } else {
                self.current[i] = next;
            }
        }
        VecStep {
            cells: &self.next,
            rewards: &self.rewards,
            terminated: &self.terminated,
            truncated: &self.truncated,
            current: &self.current,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GridMap, ObsKind};

    #[test]
    fn matches_single_envs_step_for_step() {
        for (size, k) in [(5, 2), (12, 3), (20, 6)] {
            let env = NavEnv::new(GridMap::builtin(size).unwrap(), k, ObsKind::OneHot).unwrap();
            let n = 7;
            let seed = 99;
            let mut v = VecNavEnv::new(&env, n, seed);
            let mut singles: Vec<NavEnv> = (0..n).map(|_| env.clone()).collect();
            let starts = v.reset_all().to_vec();
            for (i, s) in singles.iter_mut().enumerate() {
                assert_eq!(s.reset(Some(sub_seed(seed, i))), starts[i]);
            }
            for t in 0..(3 * size * 3 + 5) {
                let actions: Vec<usize> = (0..n).map(|i| (i * 7 + t * 3) % 4).collect();
                let step = v.step_all(&actions);
                for (i, s) in singles.iter_mut().enumerate() {
                    let one = s.step(actions[i]);
                    assert_eq!(step.cells[i], one.cell);
                    assert_eq!(&step.rewards[i * k..(i + 1) * k], one.reward.as_slice());
                    assert_eq!(step.terminated[i], one.terminated);
                    assert_eq!(step.truncated[i], one.truncated);
                    if one.truncated {
                        assert_eq!(step.current[i], s.reset(None));
                    } else {
                        assert_eq!(step.current[i], one.cell);
                    }
                }
            }
        }
    }

    #[test]
    fn auto_reset_and_observations() {
        let env = NavEnv::new(GridMap::builtin(5).unwrap(), 2, ObsKind::Coords).unwrap();
        let mut v = VecNavEnv::new(&env, 3, 1);
        assert_eq!(v.len(), 3);
        assert!(!v.is_empty());
        // Stepping before reset_all resets implicitly.
        let mut truncations = 0;
        for t in 1..=45 {
            let step = v.step_all(&[0, 1, 2]);
            assert!(step.terminated.iter().all(|&d| !d));
            if t % 15 == 0 {
                assert!(step.truncated.iter().all(|&d| d));
                truncations += 1;
            } else {
                assert!(step.truncated.iter().all(|&d| !d));
                assert_eq!(step.cells, step.current);
            }
        }
        assert_eq!(truncations, 3);
        assert_eq!(v.elapsed(), &[0, 0, 0]);
        let mut obs = vec![0.0; 6];
        v.observe_all(&mut obs);
        for (i, &c) in v.cells().iter().enumerate() {
            let mut one = [0.0; 2];
            env.observe_cell(c, &mut one);
            assert_eq!(&obs[i * 2..i * 2 + 2], &one);
        }
    }

    #[test]
    fn seeds_determine_everything() {
        let env = NavEnv::new(GridMap::builtin(12).unwrap(), 3, ObsKind::OneHot).unwrap();
        let mut a = VecNavEnv::new(&env, 16, 5);
        let mut b = VecNavEnv::new(&env, 16, 5);
        assert_eq!(a.reset_all(), b.reset_all());
        let acts = vec![3; 16];
        for _ in 0..100 {
            let sa = a.step_all(&acts);
            let (ca, ra) = (sa.cells.to_vec(), sa.rewards.to_vec());
            let sb = b.step_all(&acts);
            assert_eq!(ca, sb.cells);
            assert_eq!(ra, sb.rewards);
        }
        let again = a.reset_all_seeded(5).to_vec();
        let mut c = VecNavEnv::new(&env, 16, 5);
        assert_eq!(again, c.reset_all());
        // Different copies get different streams.
        let starts = c.reset_all_seeded(123).to_vec();
        assert!(starts.iter().any(|&s| s != starts[0]));
        assert_ne!(sub_seed(1, 0), sub_seed(1, 1));
        assert_ne!(sub_seed(1, 0), sub_seed(2, 0));
    }
}
