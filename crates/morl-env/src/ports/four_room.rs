//! MO-Gymnasium's `four-room-v0`, ported exactly, with its exact model.
//!
//! A port of `mo_gymnasium.envs.four_room.four_room.FourRoom` from MO-Gymnasium 1.3.2 (itself
//! after Barreto et al., "Successor Features for Transfer in Reinforcement Learning", 2017),
//! registered there as `four-room-v0` with `max_episode_steps=200`. Written from reading that
//! source; the behaviour is the same step for step (checked against recorded MO-Gymnasium
//! episodes in `tests/mo_gymnasium.rs`).
//!
//! # Rules
//! A 13×13 grid (row 0 at the top) with walls `X`, twelve shapes of three kinds, one start cell
//! `_` (row 12, column 0) and the goal `G` (row 0, column 12):
//!
//! ```text
//! 1    2X     G
//!       X
//!       1
//!
//!       X
//! 2    3X
//! XX3 XXXXX 1XX
//!       X2    3
//!       X
//!
//!       2
//!       X
//! _     X3    1
//! ```
//!
//! Actions (MO-Gymnasium's numbering, which differs from [`crate::NavEnv`]'s): 0 left, 1 up,
//! 2 right, 3 down; moves are deterministic. A move off the grid or into a wall leaves the agent
//! in place with reward `[0, 0, 0]`. Entering the goal gives `[1, 1, 1]` and terminates the
//! episode (the collected shapes stay as they were). Entering a shape not yet collected collects
//! it and gives 1 for its kind (`1` blue square, `2` green triangle, `3` red circle), 0 for the
//! others; entering a collected shape, or any other cell, gives `[0, 0, 0]`. Episodes are
//! truncated on the 200th step. Rewards are already in `[0, 1]`, so [`MoEnv::step`] gives them
//! unchanged (the raw reward is the normalised one).
//!
//! Shapes are numbered as MO-Gymnasium numbers them: column by column, top to bottom within a
//! column ([`FourRoom::shape_cells`]); bit `i` of the collected mask and entry `2 + i` of the gym
//! observation are shape `i`.
//!
//! # States
//! State id `pos * 4096 + mask`, with `pos = row * 13 + col` and `mask` the 12-bit set of
//! collected shapes: 169 × 4096 = 692 224 ids. Wall positions are ids too (never reached), so the
//! encoding is plain arithmetic.
//!
//! MO-Gymnasium draws the start with Python's global `random.choice` over the start cells; there is
//! one, so the start is deterministic and this environment makes no random draws at all.

use crate::mo_env::{MoEnv, ObsKind};
use crate::model::{Outcome, TabularModel};
use crate::ports::episode::{self, Episode, Port};

/// Rows of the grid.
pub const ROWS: usize = 13;
/// Columns of the grid.
pub const COLS: usize = 13;
/// The number of shapes (flags in the observation, bits of the collected mask).
pub const N_SHAPES: usize = 12;
/// The number of shape kinds, which is the number of objectives.
pub const N_KINDS: usize = 3;
/// The registered time limit (`max_episode_steps` of `four-room-v0`).
pub const HORIZON: usize = 200;
/// Action 0: one column left.
pub const LEFT: usize = 0;
/// Action 1: one row up (towards row 0).
pub const UP: usize = 1;
/// Action 2: one column right.
pub const RIGHT: usize = 2;
/// Action 3: one row down.
pub const DOWN: usize = 3;

const N_POS: usize = ROWS * COLS;
const N_MASKS: usize = 1 << N_SHAPES;
const MASK: usize = N_MASKS - 1;

/// MO-Gymnasium's `MAZE`: `X` wall, `G` goal, `_` start, `1`–`3` shape kinds, space empty.
const MAZE: [&str; ROWS] = [
    "1    2X     G",
    "      X      ",
    "      1      ",
    "             ",
    "      X      ",
    "2    3X      ",
    "XX3 XXXXX 1XX",
    "      X2    3",
    "      X      ",
    "             ",
    "      2      ",
    "      X      ",
    "_     X3    1",
];

/// What a grid cell holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Cell {
    Empty,
    Wall,
    Goal,
    /// A shape: its number (bit of the mask) and kind (objective).
    Shape {
        id: u8,
        kind: u8,
    },
}

/// MO-Gymnasium's `four-room-v0` (see the module docs for the rules).
///
/// A new environment is not yet reset: stepping it first does `reset(None)`. Stepping on after a
/// termination without a reset follows the same rules from the goal cell (as MO-Gymnasium does);
/// every step from the horizon-th on reports `truncated`.
#[derive(Clone, Debug)]
pub struct FourRoom {
    obs: ObsKind,
    cells: [Cell; N_POS],
    start_pos: usize,
    episode: Episode,
}

impl Default for FourRoom {
    /// One-hot observations.
    fn default() -> FourRoom {
        FourRoom::new(ObsKind::OneHot)
    }
}

impl FourRoom {
    /// The environment with observations of kind `obs`: [`ObsKind::OneHot`] gives the one-hot
    /// position (169 values, index `row * 13 + col`) followed by the 12 shape flags (181 values);
    /// [`ObsKind::Coords`] gives `[row / 12, col / 12]` followed by the flags (14 values).
    pub fn new(obs: ObsKind) -> FourRoom {
        let mut cells = [Cell::Empty; N_POS];
        let mut start_pos = 0;
        // MO-Gymnasium numbers the shapes column by column.
        let mut next_id = 0u8;
        for col in 0..COLS {
            for (row, line) in MAZE.iter().enumerate() {
                let pos = row * COLS + col;
                cells[pos] = match line.as_bytes()[col] {
                    b'X' => Cell::Wall,
                    b'G' => Cell::Goal,
                    b'_' => {
                        start_pos = pos;
                        Cell::Empty
                    }
                    c @ b'1'..=b'3' => {
                        next_id += 1;
                        Cell::Shape {
                            id: next_id - 1,
                            kind: c - b'1',
                        }
                    }
                    _ => Cell::Empty,
                };
            }
        }
        FourRoom {
            obs,
            cells,
            start_pos,
            episode: Episode::new(start_pos * N_MASKS),
        }
    }

    /// The observation kind.
    pub fn obs_kind(&self) -> ObsKind {
        self.obs
    }

    /// The objective names, MO-Gymnasium's reward components in order: `blue square` (shape
    /// `1`), `green triangle` (`2`), `red circle` (`3`).
    pub fn objective_names(&self) -> Vec<String> {
        ["blue square", "green triangle", "red circle"]
            .map(String::from)
            .to_vec()
    }

    /// The grid size `(rows, cols)`, `(13, 13)`.
    pub fn grid_size(&self) -> (usize, usize) {
        (ROWS, COLS)
    }

    /// The cell `(row, col)` of the agent in `state`.
    pub fn cell_of(&self, state: usize) -> (usize, usize) {
        let pos = state / N_MASKS;
        (pos / COLS, pos % COLS)
    }

    /// The set of collected shapes in `state` (bit `i` = shape `i`).
    pub fn collected(&self, state: usize) -> u16 {
        (state & MASK) as u16
    }

    /// The state id of the agent at `(row, col)` having collected the shapes in `mask`.
    ///
    /// # Panics
    /// If the cell is off the grid or `mask` has bits beyond the 12 shapes.
    pub fn state_id(&self, row: usize, col: usize, mask: u16) -> usize {
        assert!(row < ROWS && col < COLS, "cell ({row}, {col}) off the grid");
        assert!(
            (mask as usize) < N_MASKS,
            "mask {mask:#x} has too many bits"
        );
        (row * COLS + col) * N_MASKS + mask as usize
    }

    /// MO-Gymnasium's character for a cell: `X` wall, `G` goal, `_` start, `1`–`3` shapes, ` `
    /// empty (for drawing maps).
    ///
    /// # Panics
    /// If the cell is off the grid.
    pub fn map_char(&self, row: usize, col: usize) -> char {
        MAZE[row].as_bytes()[col] as char
    }

    /// Whether `(row, col)` is a wall.
    ///
    /// # Panics
    /// If the cell is off the grid.
    pub fn is_wall(&self, row: usize, col: usize) -> bool {
        assert!(row < ROWS && col < COLS, "cell ({row}, {col}) off the grid");
        self.cells[row * COLS + col] == Cell::Wall
    }

    /// The shapes in MO-Gymnasium's order: `(row, col, kind)` with kind 0 blue square, 1 green
    /// triangle, 2 red circle.
    pub fn shape_cells(&self) -> Vec<(usize, usize, usize)> {
        let mut shapes = vec![(0, 0, 0); N_SHAPES];
        for (pos, cell) in self.cells.iter().enumerate() {
            if let Cell::Shape { id, kind } = *cell {
                shapes[id as usize] = (pos / COLS, pos % COLS, kind as usize);
            }
        }
        shapes
    }

    /// The goal cell `(row, col)`, `(0, 12)`.
    pub fn goal(&self) -> (usize, usize) {
        (0, COLS - 1)
    }

    /// The start state (start cell `(12, 0)`, nothing collected).
    pub fn start_state(&self) -> usize {
        self.start_pos * N_MASKS
    }

    /// The deterministic transition: `(next state, reward, terminated)`.
    ///
    /// # Panics
    /// If `action >= 4` (MO-Gymnasium raises "bad action").
    #[inline]
    pub fn transition(&self, state: usize, action: usize) -> (usize, [f32; N_KINDS], bool) {
        let pos = state / N_MASKS;
        let mask = state & MASK;
        let (row, col) = (pos / COLS, pos % COLS);
        let (row, col) = match action {
            LEFT => (row, col.wrapping_sub(1)),
            UP => (row.wrapping_sub(1), col),
            RIGHT => (row, col + 1),
            DOWN => (row + 1, col),
            _ => panic!("invalid action {action} (four-room has 0 left, 1 up, 2 right, 3 down)"),
        };
        let zero = [0.0; N_KINDS];
        if row >= ROWS || col >= COLS {
            return (state, zero, false);
        }
        let to = row * COLS + col;
        match self.cells[to] {
            Cell::Wall => (state, zero, false),
            Cell::Goal => (to * N_MASKS + mask, [1.0; N_KINDS], true),
            Cell::Shape { id, kind } if mask & (1 << id) == 0 => {
                let mut reward = zero;
                reward[kind as usize] = 1.0;
                (to * N_MASKS + (mask | 1 << id), reward, false)
            }
            Cell::Shape { .. } | Cell::Empty => (to * N_MASKS + mask, zero, false),
        }
    }

    /// MO-Gymnasium's observation of `state`: `[row, col, flag_0, …, flag_11]`.
    pub fn gym_observation_of(&self, state: usize) -> Vec<i64> {
        let (row, col) = self.cell_of(state);
        let mask = state & MASK;
        let mut obs = vec![row as i64, col as i64];
        obs.extend((0..N_SHAPES).map(|i| ((mask >> i) & 1) as i64));
        obs
    }

    /// MO-Gymnasium's observation of the current state.
    pub fn gym_observation(&self) -> Vec<i64> {
        self.gym_observation_of(self.episode.state)
    }

    /// The state whose MO-Gymnasium observation is `obs`, or `None` if `obs` is not one.
    pub fn state_from_gym_observation(&self, obs: &[i64]) -> Option<usize> {
        if obs.len() != 2 + N_SHAPES {
            return None;
        }
        let row = usize::try_from(obs[0]).ok().filter(|&r| r < ROWS)?;
        let col = usize::try_from(obs[1]).ok().filter(|&c| c < COLS)?;
        let mut mask = 0;
        for (i, &f) in obs[2..].iter().enumerate() {
            match f {
                0 => {}
                1 => mask |= 1 << i,
                _ => return None,
            }
        }
        Some((row * COLS + col) * N_MASKS + mask)
    }

    /// Puts the environment into `state`, leaving the step count as it is (for tests and for
    /// replaying recorded episodes).
    ///
    /// # Panics
    /// If `state >= n_states()`.
    pub fn set_state(&mut self, state: usize) {
        self.episode.set_state(state, N_POS * N_MASKS);
    }

    /// The number of steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.episode.t
    }

    /// The reward of the last step as MO-Gymnasium gives it (the same as the one
    /// [`MoEnv::step`] wrote: four-room's rewards are already in `[0, 1]`).
    pub fn last_raw_reward(&self) -> [f32; N_KINDS] {
        self.episode.last_raw
    }
}

impl MoEnv for FourRoom {
    fn name(&self) -> String {
        "four-room".into()
    }
    fn obs_dim(&self) -> usize {
        self.obs.obs_size(ROWS) + N_SHAPES
    }
    fn n_actions(&self) -> usize {
        4
    }
    fn n_objectives(&self) -> usize {
        N_KINDS
    }
    fn horizon(&self) -> usize {
        HORIZON
    }
    fn step(&mut self, action: usize, reward: &mut [f32], obs: &mut [f32]) -> (bool, bool) {
        episode::step(self, action, reward, obs)
    }
    /// Starts in the start cell with nothing collected; the seed is accepted and unused (there
    /// are no random draws).
    fn reset(&mut self, _seed: Option<u64>, obs: &mut [f32]) {
        episode::reset(self, obs);
    }
}

impl Port for FourRoom {
    fn draw(&mut self, action: usize) -> (usize, [f32; N_KINDS], bool) {
        self.transition(self.episode.state, action)
    }
    /// Four-room's rewards are already in `[0, 1]`.
    fn reward_of(raw: [f32; N_KINDS]) -> [f32; N_KINDS] {
        raw
    }
    fn episode(&mut self) -> &mut Episode {
        &mut self.episode
    }
}

impl TabularModel for FourRoom {
    fn n_states(&self) -> usize {
        N_POS * N_MASKS
    }
    fn start_distribution(&self, out: &mut Vec<(usize, f64)>) {
        out.push((self.start_state(), 1.0));
    }
    fn outcomes(
        &self,
        state: usize,
        action: usize,
        outcomes: &mut Vec<Outcome>,
        rewards: &mut Vec<f32>,
    ) {
        let (next, r, terminated) = self.transition(state, action);
        outcomes.push(Outcome::certain(next, terminated));
        rewards.extend_from_slice(&r);
    }
    fn observe_state(&self, state: usize, obs: &mut [f32]) {
        let pos = state / N_MASKS;
        let mask = state & MASK;
        let flags_at = self.obs.observe_position(pos, ROWS, COLS, obs);
        for (i, o) in obs[flags_at..flags_at + N_SHAPES].iter_mut().enumerate() {
            *o = ((mask >> i) & 1) as f32;
        }
    }
    fn state(&self) -> usize {
        self.episode.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mo_env::check_reward;
    use crate::ports::checks::{check_steps, each_outcome};

    #[test]
    fn layout_matches_mo_gymnasium() {
        let e = FourRoom::default();
        assert_eq!(e.n_states(), 169 * 4096);
        assert_eq!(e.cell_of(e.start_state()), (12, 0));
        assert_eq!(e.map_char(0, 12), 'G');
        // MO-Gymnasium's shape_ids, in order (kind = shape character − 1).
        let expected = [
            (0, 0, 0),
            (5, 0, 1),
            (6, 2, 2),
            (0, 5, 1),
            (5, 5, 2),
            (2, 6, 0),
            (10, 6, 1),
            (7, 7, 1),
            (12, 7, 2),
            (6, 10, 0),
            (7, 12, 2),
            (12, 12, 0),
        ];
        assert_eq!(e.shape_cells(), expected);
        let walls = (0..13)
            .flat_map(|r| (0..13).map(move |c| (r, c)))
            .filter(|&(r, c)| e.is_wall(r, c))
            .count();
        assert_eq!(walls, 17);
        assert_eq!(e.objective_names().len(), 3);
    }

    #[test]
    fn outcomes_are_one_deterministic_step() {
        let e = FourRoom::default();
        each_outcome(&e, |s, _, out, rew| {
            assert_eq!(out.len(), 1);
            assert_eq!(out[0].prob, 1.0);
            assert!(out[0].next < e.n_states());
            assert_eq!(rew.len(), 3);
            assert!(check_reward("four-room", rew).is_ok());
            // Flags are never lost.
            assert_eq!(out[0].next & s & MASK, s & MASK);
        });
    }

    #[test]
    fn rules() {
        let e = FourRoom::default();
        let s = e.start_state();
        // Off the grid and into walls: stay, no reward.
        assert_eq!(e.transition(s, LEFT), (s, [0.0; 3], false));
        assert_eq!(e.transition(s, DOWN), (s, [0.0; 3], false));
        let next_to_wall = e.state_id(12, 5, 0);
        assert_eq!(
            e.transition(next_to_wall, RIGHT),
            (next_to_wall, [0.0; 3], false)
        );
        // Collect the red circle at (6, 2) (shape 2) from below, then again: nothing.
        let below = e.state_id(7, 2, 0);
        let (got, r, t) = e.transition(below, UP);
        assert_eq!(
            (got, r, t),
            (e.state_id(6, 2, 1 << 2), [0.0, 0.0, 1.0], false)
        );
        let back = e.state_id(7, 2, 1 << 2);
        assert_eq!(e.transition(back, UP), (got, [0.0; 3], false));
        // The goal: all ones, terminated, flags kept.
        let near = e.state_id(1, 12, 0b101);
        assert_eq!(
            e.transition(near, UP),
            (e.state_id(0, 12, 0b101), [1.0; 3], true)
        );
    }

    #[test]
    fn step_observations_and_truncation() {
        // Up and right alternately never reach the goal from the start (wall at column 6).
        check_steps(
            FourRoom::new,
            [181, 14, 183],
            |t| [UP, RIGHT][t % 2],
            |e, t, r| {
                assert!(check_reward("four-room", r).is_ok());
                assert_eq!(*r, e.last_raw_reward());
                assert_eq!(e.elapsed(), t);
            },
        );
    }

    #[test]
    fn gym_observations_round_trip() {
        let e = FourRoom::default();
        for s in [
            0,
            e.start_state(),
            e.state_id(3, 9, 0xabc),
            e.n_states() - 1,
        ] {
            let g = e.gym_observation_of(s);
            assert_eq!(g.len(), 14);
            assert_eq!(e.state_from_gym_observation(&g), Some(s));
        }
        assert_eq!(e.state_from_gym_observation(&[13, 0]), None);
        assert_eq!(e.state_from_gym_observation(&[0; 13]), None);
        let mut bad = e.gym_observation_of(0);
        bad[5] = 2;
        assert_eq!(e.state_from_gym_observation(&bad), None);
    }

    #[test]
    fn seeded_determinism() {
        let mut a = FourRoom::default();
        let mut b = FourRoom::default();
        let (mut oa, mut ob, mut ra, mut rb) = (vec![0.0; 181], vec![0.0; 181], [0.0; 3], [0.0; 3]);
        MoEnv::reset(&mut a, Some(9), &mut oa);
        MoEnv::reset(&mut b, Some(9), &mut ob);
        for t in 0..500 {
            let act = (t * 7 + t / 3) % 4;
            assert_eq!(a.step(act, &mut ra, &mut oa), b.step(act, &mut rb, &mut ob));
            assert_eq!((oa.as_slice(), ra), (ob.as_slice(), rb));
        }
    }
}
