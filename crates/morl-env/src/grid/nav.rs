//! The grid-world navigation environment, [`NavEnv`]: a [`MoEnv`] and a [`TabularModel`].

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::grid::actions::{DEFAULT_SLIP, N_ACTIONS};
use crate::grid::map::GridMap;
use crate::grid::rewards::{RewardTable, reward_table};
use crate::mo_env::{MoEnv, ObsKind};
use crate::model::{Outcome, TabularModel};

/// The outcome of one environment step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// The cell entered (`row * N + col`).
    pub cell: usize,
    /// The reward vector for entering it (one entry per objective).
    pub reward: Vec<f32>,
    /// Whether a terminal state was reached (never, in the navigation environments).
    pub terminated: bool,
    /// Whether the episode was cut off by the time limit (after `horizon` steps). The agent must
    /// bootstrap through a truncation.
    pub truncated: bool,
}

/// A grid-world navigation environment (see the crate docs for the rules).
///
/// The random stream is a [`ChaCha8Rng`]; `reset(Some(seed))` makes everything that follows
/// deterministic. A new environment is seeded with 0 and not yet reset: stepping it before any
/// `reset` first does `reset(None)`.
#[derive(Clone, Debug)]
pub struct NavEnv {
    pub(crate) map: GridMap,
    pub(crate) n_objectives: usize,
    pub(crate) obs: ObsKind,
    pub(crate) slip: f64,
    pub(crate) horizon: usize,
    pub(crate) rewards: Vec<f32>,
    /// `moves[cell * 4 + dir]`: the cell reached by moving in direction `dir` (itself at an edge).
    pub(crate) moves: Vec<u32>,
    rng: ChaCha8Rng,
    cell: usize,
    t: usize,
    started: bool,
}

/// Samples the next cell: with probability `1 − slip` the chosen direction, else one of the
/// other three uniformly. One `f64` draw per step.
#[inline]
pub(crate) fn sample_next(
    moves: &[u32],
    cell: usize,
    action: usize,
    slip: f64,
    rng: &mut ChaCha8Rng,
) -> usize {
    let u: f64 = rng.random();
    let keep = 1.0 - slip;
    let dir = if u < keep {
        action
    } else {
        let k = (((u - keep) / (slip / 3.0)) as usize).min(2);
        if k < action { k } else { k + 1 }
    };
    moves[cell * N_ACTIONS + dir] as usize
}

/// Draws a uniform start cell.
#[inline]
pub(crate) fn sample_start(n_cells: usize, rng: &mut ChaCha8Rng) -> usize {
    rng.random_range(0..n_cells)
}

fn move_table(size: usize) -> Vec<u32> {
    let mut moves = Vec::with_capacity(size * size * N_ACTIONS);
    for row in 0..size {
        for col in 0..size {
            let targets = [
                (row.saturating_sub(1), col),
                ((row + 1).min(size - 1), col),
                (row, col.saturating_sub(1)),
                (row, (col + 1).min(size - 1)),
            ];
            moves.extend(targets.iter().map(|&(r, c)| (r * size + c) as u32));
        }
    }
    moves
}

impl NavEnv {
    /// A navigation environment on `map` with its first `n_objectives` objectives (the paper
    /// uses 2, 3, 4 or 6; any of `1..=6` is accepted), slip 0.1 and horizon `3N`.
    ///
    /// # Errors
    /// [`Error::ObjectiveCount`] unless `1 <= n_objectives <= 6`.
    pub fn new(map: GridMap, n_objectives: usize, obs: ObsKind) -> Result<NavEnv> {
        let rewards = reward_table(&map, n_objectives)?;
        let size = map.size();
        Ok(NavEnv {
            moves: move_table(size),
            horizon: 3 * size,
            slip: DEFAULT_SLIP,
            map,
            n_objectives,
            obs,
            rewards,
            rng: ChaCha8Rng::seed_from_u64(0),
            cell: 0,
            t: 0,
            started: false,
        })
    }

    /// The same environment with another slip probability (the paper's is 0.1; 0 makes the
    /// moves deterministic, which is handy in tests).
    ///
    /// # Errors
    /// [`Error::InvalidSlip`] unless `0 <= slip <= 1`.
    pub fn with_slip(mut self, slip: f64) -> Result<NavEnv> {
        if !(0.0..=1.0).contains(&slip) {
            return Err(Error::InvalidSlip(slip));
        }
        self.slip = slip;
        Ok(self)
    }

    /// The same environment with another episode length (the paper's is `3N`).
    ///
    /// # Errors
    /// [`Error::InvalidHorizon`] if `horizon` is 0.
    pub fn with_horizon(mut self, horizon: usize) -> Result<NavEnv> {
        if horizon == 0 {
            return Err(Error::InvalidHorizon);
        }
        self.horizon = horizon;
        Ok(self)
    }

    /// The map.
    pub fn map(&self) -> &GridMap {
        &self.map
    }

    /// The side `N`.
    pub fn size(&self) -> usize {
        self.map.size()
    }

    /// The number of cells `N²` (cell index = `row * N + col`).
    pub fn n_cells(&self) -> usize {
        self.map.n_cells()
    }

    /// The number of objectives `k`.
    pub fn n_objectives(&self) -> usize {
        self.n_objectives
    }

    /// The number of actions, 4 (0 up, 1 down, 2 left, 3 right).
    pub fn n_actions(&self) -> usize {
        N_ACTIONS
    }

    /// The observation kind.
    pub fn obs_kind(&self) -> ObsKind {
        self.obs
    }

    /// The observation length (`N²` one-hot, 2 coordinates).
    pub fn obs_size(&self) -> usize {
        self.obs.obs_size(self.size())
    }

    /// The episode length in steps (`3N` unless changed with [`NavEnv::with_horizon`]).
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The probability that the move is not the chosen one (0.1 unless changed).
    pub fn slip(&self) -> f64 {
        self.slip
    }

    /// The reward table, row-major `[N² × k]`: the reward vector for ENTERING each cell.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// The reward vector for entering `cell`.
    ///
    /// # Panics
    /// If `cell >= n_cells()`.
    pub fn reward(&self, cell: usize) -> &[f32] {
        &self.rewards[cell * self.n_objectives..(cell + 1) * self.n_objectives]
    }

    /// The reward table in serialisable form (map, objective names, one vector per cell).
    pub fn reward_table(&self) -> RewardTable {
        RewardTable::from_flat(&self.map, self.n_objectives, &self.rewards)
    }

    /// Writes the observation of `cell` into `out[..obs_size()]`.
    ///
    /// # Panics
    /// If `out` is shorter than `obs_size()` or `cell >= n_cells()`.
    pub fn observe_cell(&self, cell: usize, out: &mut [f32]) {
        assert!(cell < self.n_cells(), "cell {cell} outside the map");
        let n = self.size();
        self.obs
            .observe_position(cell, n, n, &mut out[..self.obs_size()]);
    }

    /// Writes the observations of several cells into `out`, row-major `[cells.len() × obs_size()]`.
    ///
    /// # Panics
    /// If `out` is shorter than `cells.len() * obs_size()` or a cell is outside the map.
    pub fn observe_cells(&self, cells: &[usize], out: &mut [f32]) {
        let d = self.obs_size();
        for (i, &c) in cells.iter().enumerate() {
            self.observe_cell(c, &mut out[i * d..(i + 1) * d]);
        }
    }

    /// Writes the observation of the current cell into `out[..obs_size()]`.
    pub fn observe(&self, out: &mut [f32]) {
        self.observe_cell(self.cell, out);
    }

    /// The four possible outcomes of taking `action` in `cell`: `(next cell, probability)` for
    /// the moves up, down, left, right in that order. Cells may repeat (at an edge the move
    /// off the grid stays in `cell`); the probabilities sum to one.
    ///
    /// # Panics
    /// If `cell >= n_cells()` or `action >= 4`.
    pub fn transitions(&self, cell: usize, action: usize) -> [(usize, f64); 4] {
        assert!(action < N_ACTIONS, "invalid action {action}");
        let other = self.slip / 3.0;
        let base = cell * N_ACTIONS;
        std::array::from_fn(|dir| {
            let p = if dir == action {
                1.0 - self.slip
            } else {
                other
            };
            (self.moves[base + dir] as usize, p)
        })
    }

    /// The cell reached from `cell` by moving in direction `dir` without slipping.
    ///
    /// # Panics
    /// If `cell >= n_cells()` or `dir >= 4`.
    pub fn next_cell(&self, cell: usize, dir: usize) -> usize {
        assert!(dir < N_ACTIONS, "invalid action {dir}");
        self.moves[cell * N_ACTIONS + dir] as usize
    }

    /// The current cell.
    pub fn cell(&self) -> usize {
        self.cell
    }

    /// The number of steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.t
    }

    /// Starts an episode in a uniformly random cell and returns it; `Some(seed)` reseeds first.
    pub fn reset(&mut self, seed: Option<u64>) -> usize {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        self.cell = sample_start(self.n_cells(), &mut self.rng);
        self.t = 0;
        self.started = true;
        self.cell
    }

    /// Takes an action, writes the reward vector into `reward[..k]` and returns
    /// `(next cell, terminated, truncated)`; like [`NavEnv::step`] without allocating.
    ///
    /// # Panics
    /// If `action >= 4` or `reward` is shorter than `n_objectives()`.
    pub fn step_into(&mut self, action: usize, reward: &mut [f32]) -> (usize, bool, bool) {
        assert!(action < N_ACTIONS, "invalid action {action}");
        if !self.started {
            self.reset(None);
        }
        let next = sample_next(&self.moves, self.cell, action, self.slip, &mut self.rng);
        self.cell = next;
        self.t += 1;
        let k = self.n_objectives;
        reward[..k].copy_from_slice(&self.rewards[next * k..(next + 1) * k]);
        (next, false, self.t >= self.horizon)
    }

    /// Takes an action. `terminated` is always false (there are no terminal states);
    /// `truncated` is true on the `horizon`-th step of the episode. Stepping on after a
    /// truncation without a reset continues the walk, and every further step reports
    /// `truncated` again.
    ///
    /// # Panics
    /// If `action >= 4`.
    pub fn step(&mut self, action: usize) -> Step {
        let mut reward = vec![0.0; self.n_objectives];
        let (cell, terminated, truncated) = self.step_into(action, &mut reward);
        Step {
            cell,
            reward,
            terminated,
            truncated,
        }
    }
}

impl MoEnv for NavEnv {
    fn name(&self) -> String {
        format!("nav-{0}x{0}", self.size())
    }
    fn obs_dim(&self) -> usize {
        self.obs_size()
    }
    fn n_actions(&self) -> usize {
        N_ACTIONS
    }
    fn n_objectives(&self) -> usize {
        self.n_objectives
    }
    fn horizon(&self) -> usize {
        self.horizon
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) {
        NavEnv::reset(self, seed);
        self.observe(obs);
    }
    fn step(&mut self, action: usize, reward: &mut [f32], obs: &mut [f32]) -> (bool, bool) {
        let (_, terminated, truncated) = self.step_into(action, reward);
        self.observe(obs);
        (terminated, truncated)
    }
}

/// The navigation model: states are cells, the start is uniform over them, each action has the
/// four moves as outcomes (up, down, left, right, with the slip probabilities; cells repeat at
/// an edge and are not merged), the reward vector is that of the cell entered, and nothing
/// terminates.
impl TabularModel for NavEnv {
    fn n_states(&self) -> usize {
        self.n_cells()
    }
    fn start_distribution(&self, out: &mut Vec<(usize, f64)>) {
        let n = self.n_cells();
        let p = 1.0 / n as f64;
        out.extend((0..n).map(|c| (c, p)));
    }
    fn outcomes(
        &self,
        state: usize,
        action: usize,
        outcomes: &mut Vec<Outcome>,
        rewards: &mut Vec<f32>,
    ) {
        for (next, prob) in self.transitions(state, action) {
            outcomes.push(Outcome {
                next,
                prob,
                terminated: false,
            });
            rewards.extend_from_slice(self.reward(next));
        }
    }
    fn observe_state(&self, state: usize, obs: &mut [f32]) {
        self.observe_cell(state, obs);
    }
    fn state(&self) -> usize {
        self.cell
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::actions::{DOWN, LEFT, RIGHT, UP, action_arrow, action_name};
    use crate::mo_env::check_reward;

    fn env12(k: usize) -> NavEnv {
        NavEnv::new(GridMap::builtin(12).unwrap(), k, ObsKind::OneHot).unwrap()
    }

    #[test]
    fn sizes() {
        let e = env12(3);
        assert_eq!(e.size(), 12);
        assert_eq!(e.n_cells(), 144);
        assert_eq!(e.n_objectives(), 3);
        assert_eq!(e.n_actions(), 4);
        assert_eq!(e.obs_size(), 144);
        assert_eq!(e.horizon(), 36);
        assert_eq!(e.slip(), 0.1);
        assert_eq!(e.rewards().len(), 144 * 3);
        let c = NavEnv::new(GridMap::builtin(5).unwrap(), 2, ObsKind::Coords).unwrap();
        assert_eq!(c.obs_size(), 2);
        assert_eq!(c.horizon(), 15);
        assert!(matches!(
            NavEnv::new(GridMap::builtin(5).unwrap(), 0, ObsKind::Coords),
            Err(Error::ObjectiveCount(0))
        ));
        assert!(e.clone().with_slip(1.5).is_err());
        assert!(e.clone().with_slip(f64::NAN).is_err());
        assert!(e.clone().with_horizon(0).is_err());
        assert_eq!(e.with_horizon(7).unwrap().horizon(), 7);
    }

    #[test]
    fn transition_probabilities_sum_to_one() {
        for n in [5, 12, 20] {
            let e = NavEnv::new(GridMap::builtin(n).unwrap(), 2, ObsKind::OneHot).unwrap();
            for cell in 0..e.n_cells() {
                for a in 0..4 {
                    let t = e.transitions(cell, a);
                    let total: f64 = t.iter().map(|&(_, p)| p).sum();
                    assert!(
                        (total - 1.0).abs() < 1e-12,
                        "cell {cell} action {a}: {total}"
                    );
                    assert!(t.iter().all(|&(c, p)| c < e.n_cells() && p >= 0.0));
                    assert_eq!(t[a].1, 0.9);
                    // Every outcome is the cell itself or a 4-neighbour.
                    let (r, c) = e.map().coords(cell);
                    for &(nc, _) in &t {
                        let (nr, ncc) = e.map().coords(nc);
                        assert!(r.abs_diff(nr) + c.abs_diff(ncc) <= 1);
                    }
                }
            }
        }
    }

    #[test]
    fn moves_and_edges() {
        let e = env12(2);
        let c = e.map().index(5, 5);
        assert_eq!(e.next_cell(c, UP), e.map().index(4, 5));
        assert_eq!(e.next_cell(c, DOWN), e.map().index(6, 5));
        assert_eq!(e.next_cell(c, LEFT), e.map().index(5, 4));
        assert_eq!(e.next_cell(c, RIGHT), e.map().index(5, 6));
        assert_eq!(e.next_cell(0, UP), 0);
        assert_eq!(e.next_cell(0, LEFT), 0);
        assert_eq!(e.next_cell(143, DOWN), 143);
        assert_eq!(e.next_cell(143, RIGHT), 143);
        let t = e.transitions(0, RIGHT);
        assert_eq!(t[0], (0, 0.1 / 3.0));
        assert_eq!(t[2], (0, 0.1 / 3.0));
        assert_eq!(t[3], (1, 0.9));
    }

    #[test]
    fn observations() {
        let e = env12(3);
        let mut o = vec![9.0; 144];
        e.observe_cell(13, &mut o);
        assert_eq!(o.iter().sum::<f32>(), 1.0);
        assert_eq!(o[13], 1.0);
        let c = NavEnv::new(GridMap::builtin(12).unwrap(), 3, ObsKind::Coords).unwrap();
        let mut o = [0.0; 2];
        c.observe_cell(c.map().index(11, 0), &mut o);
        assert_eq!(o, [1.0, 0.0]);
        c.observe_cell(c.map().index(0, 11), &mut o);
        assert_eq!(o, [0.0, 1.0]);
        let mut many = [0.0; 4];
        c.observe_cells(&[0, 143], &mut many);
        assert_eq!(many, [0.0, 0.0, 1.0, 1.0]);
        // Both: the one-hot cell, then the coordinates.
        let b = NavEnv::new(GridMap::builtin(12).unwrap(), 3, ObsKind::OneHotCoords).unwrap();
        assert_eq!(b.obs_size(), 146);
        let mut o = vec![9.0; 146];
        b.observe_cell(b.map().index(11, 0), &mut o);
        assert_eq!(o[132], 1.0);
        assert_eq!(o[..144].iter().sum::<f32>(), 1.0);
        assert_eq!(o[144..], [1.0, 0.0]);
    }

    #[test]
    fn obs_kind_text() {
        assert_eq!("coords".parse::<ObsKind>(), Ok(ObsKind::Coords));
        assert_eq!("One-Hot".parse::<ObsKind>(), Ok(ObsKind::OneHot));
        assert_eq!("onehot".parse::<ObsKind>(), Ok(ObsKind::OneHot));
        assert!("pixels".parse::<ObsKind>().is_err());
        assert_eq!(ObsKind::OneHot.to_string(), "one-hot");
        assert_eq!(ObsKind::Coords.to_string(), "coords");
        for k in [ObsKind::OneHot, ObsKind::Coords, ObsKind::OneHotCoords] {
            assert_eq!(k.to_string().parse::<ObsKind>(), Ok(k));
        }
    }

    #[test]
    fn episodes_truncate_at_horizon_and_never_terminate() {
        let mut e = env12(3);
        e.reset(Some(3));
        for t in 1..=36 {
            let s = e.step(t % 4);
            assert!(!s.terminated);
            assert_eq!(s.truncated, t == 36, "step {t}");
            assert_eq!(s.reward.as_slice(), e.reward(s.cell));
            assert_eq!(e.cell(), s.cell);
            assert_eq!(e.elapsed(), t);
        }
        e.reset(None);
        assert_eq!(e.elapsed(), 0);
    }

    #[test]
    fn seeded_determinism() {
        let mut a = env12(3);
        let mut b = env12(3);
        assert_eq!(a.reset(Some(42)), b.reset(Some(42)));
        for t in 0..200 {
            assert_eq!(a.step(t % 4), b.step(t % 4));
            if t % 36 == 35 {
                assert_eq!(a.reset(None), b.reset(None));
            }
        }
        // Trait objects work, and observe the cell the inherent methods report.
        let mut obs = vec![0.0; 144];
        let mut reward = [0.0; 3];
        let env: &mut dyn MoEnv = &mut a;
        env.reset(Some(1), &mut obs);
        assert_eq!(env.n_objectives(), 3);
        assert_eq!(env.n_actions(), 4);
        assert_eq!(env.obs_dim(), 144);
        assert_eq!(env.horizon(), 36);
        assert_eq!(env.name(), "nav-12x12");
        let (term, trunc) = env.step(RIGHT, &mut reward, &mut obs);
        assert!(!term && !trunc);
        assert_eq!(obs[a.cell()], 1.0);
        assert_eq!(reward.as_slice(), a.reward(a.cell()));
    }

    #[test]
    fn starts_are_uniform_and_slips_match_probabilities() {
        let mut e = env12(2);
        e.reset(Some(7));
        let n = 144_000;
        let mut counts = vec![0usize; 144];
        for _ in 0..n {
            counts[e.reset(None)] += 1;
        }
        // Each count ~ Binomial(n, 1/144): mean 1000, sd ~31.5; allow 6 sd.
        assert!(counts.iter().all(|&c| c.abs_diff(1000) < 190), "{counts:?}");
        // From the centre, action right: 0.9 right, 1/30 each other direction.
        let centre = e.map().index(5, 5);
        let mut dirs = [0usize; 4];
        for _ in 0..90_000 {
            let next = sample_next(&e.moves, centre, RIGHT, 0.1, &mut e.rng);
            let d = (0..4).find(|&d| e.next_cell(centre, d) == next).unwrap();
            dirs[d] += 1;
        }
        assert!(dirs[3].abs_diff(81_000) < 600, "{dirs:?}");
        for &d in &dirs[..3] {
            assert!(d.abs_diff(3_000) < 330, "{dirs:?}");
        }
    }

    #[test]
    fn zero_and_full_slip() {
        let mut e = env12(3).with_slip(0.0).unwrap();
        e.reset(Some(0));
        for t in 0..36 {
            let from = e.cell();
            let s = e.step(t % 4);
            assert_eq!(s.cell, e.next_cell(from, t % 4));
        }
        let mut full = env12(3).with_slip(1.0).unwrap();
        full.reset(Some(0));
        for _ in 0..100 {
            let from = full.cell();
            let chosen = full.next_cell(from, RIGHT);
            let s = full.step(RIGHT);
            // Never the chosen move, unless that stays in place anyway.
            assert!(s.cell != chosen || chosen == from);
        }
    }

    #[test]
    fn rewards_outside_the_unit_interval_are_named() {
        assert!(check_reward("nav-5x5", &[0.0, 1.0, 0.5]).is_ok());
        let e = check_reward("mine", &[0.5, 1.5]).unwrap_err();
        assert_eq!(
            e,
            Error::RewardRange {
                env: "mine".into(),
                objective: 2,
                value: 1.5
            }
        );
        let text = e.to_string();
        assert!(text.contains("mine") && text.contains("objective 2") && text.contains("1.5"));
        assert!(check_reward("mine", &[f32::NAN]).is_err());
    }

    #[test]
    fn action_helpers() {
        assert_eq!(action_name(0), "up");
        assert_eq!(action_name(3), "right");
        assert_eq!(action_name(4), "unknown");
        assert_eq!(action_arrow(1), '↓');
        assert_eq!(action_arrow(2), '←');
        assert_eq!(action_arrow(9), '?');
    }
}
