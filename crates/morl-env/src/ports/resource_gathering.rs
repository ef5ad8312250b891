//! MO-Gymnasium's `resource-gathering-v0`, ported exactly, with its exact model.
//!
//! A port of `mo_gymnasium.envs.resource_gathering.resource_gathering.ResourceGathering` from
//! MO-Gymnasium 1.3.2 (after Barrett & Narayanan, "Learning all optimal policies with multiple
//! criteria", ICML 2008), registered there as `resource-gathering-v0` with
//! `max_episode_steps=100`. Written from reading that source; the behaviour is the same step for
//! step (checked against recorded MO-Gymnasium episodes in `tests/mo_gymnasium.rs`), except that
//! the random stream is a seeded [`ChaCha8Rng`] instead of numpy's.
//!
//! # Rules
//! A 5×5 grid (row 0 at the top): gold `R1` at (0, 2), gem `R2` at (1, 4), enemies `E2` at
//! (0, 3) and `E1` at (1, 2), home `H` at (4, 2):
//!
//! ```text
//! . . R1 E2 .
//! . . E1 .  R2
//! . . .  .  .
//! . . .  .  .
//! . . H  .  .
//! ```
//!
//! Episodes start at home without gold or gem. Actions: 0 up, 1 down, 2 left, 3 right; a move
//! off the grid leaves the agent in place. Then the cell the agent is in *after* the move
//! decides, even if it did not move:
//! - gold / gem: it is picked up (a flag; it stays on the map), reward 0;
//! - an enemy: with probability [`ENEMY_KILL_PROB`] (0.1) the agent is killed, raw reward
//!   `[-1, 0, 0]` and the episode terminates; otherwise nothing happens;
//! - home: the episode terminates with raw reward `[0, has_gold, has_gem]`.
//!
//! Episodes are truncated on the 100th step. Because the cell after the move counts, bumping into
//! the bottom edge at home (action 1 on the first step) terminates at once with `[0, 0, 0]`, and
//! bumping into the top edge on `E2` rolls the enemy again.
//!
//! # Rewards
//! MO-Gymnasium's `reward_space` is the box `low = [-1, 0, 0]`, `high = [0, 1, 1]` (objectives
//! enemy, gold, gem). [`MoEnv::step`] and [`TabularModel::outcomes`] give the min–max normalised
//! reward `(raw − low) / (high − low)` ([`normalise_reward`]): the enemy objective maps −1 (killed)
//! → 0 and 0 (every other step) → 1; gold and gem are unchanged. [`ResourceGathering::last_raw_reward`]
//! and [`raw_reward`] give MO-Gymnasium's values back.
//!
//! # States
//! State id `(pos * 2 + has_gold) * 2 + has_gem` with `pos = row * 5 + col`: 100 ids.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::mo_env::{MoEnv, ObsKind};
use crate::model::{Outcome, TabularModel};
use crate::ports::episode::{self, Episode, Port};

/// Side of the grid (5 rows, 5 columns).
pub const SIZE: usize = 5;
/// The registered time limit (`max_episode_steps` of `resource-gathering-v0`).
pub const HORIZON: usize = 100;
/// The probability that entering (or staying on) an enemy cell kills the agent.
pub const ENEMY_KILL_PROB: f64 = 0.1;
/// The lower corner of MO-Gymnasium's `reward_space` (enemy, gold, gem).
pub const REWARD_LOW: [f32; 3] = [-1.0, 0.0, 0.0];
/// The upper corner of MO-Gymnasium's `reward_space` (enemy, gold, gem).
pub const REWARD_HIGH: [f32; 3] = [0.0, 1.0, 1.0];
/// Action 0: one row up (towards row 0).
pub const UP: usize = 0;
/// Action 1: one row down.
pub const DOWN: usize = 1;
/// Action 2: one column left.
pub const LEFT: usize = 2;
/// Action 3: one column right.
pub const RIGHT: usize = 3;

const N_POS: usize = SIZE * SIZE;
const N_STATES: usize = N_POS * 4;
const HOME: usize = 4 * SIZE + 2;
const GOLD: usize = 2;
const GEM: usize = SIZE + 4;
const ENEMY_1: usize = SIZE + 2;
const ENEMY_2: usize = 3;
const GOLD_BIT: usize = 2;
const GEM_BIT: usize = 1;

/// One outcome with its raw MO-Gymnasium reward: `(next state, probability, raw reward,
/// terminated)`.
pub type RawOutcome = (usize, f64, [f32; 3], bool);

/// Min–max normalises a raw MO-Gymnasium reward into `[0, 1]`: `(raw − low) / (high − low)` with
/// [`REWARD_LOW`] and [`REWARD_HIGH`] (enemy −1..0 → 0..1, gold and gem unchanged).
pub fn normalise_reward(raw: [f32; 3]) -> [f32; 3] {
    std::array::from_fn(|i| (raw[i] - REWARD_LOW[i]) / (REWARD_HIGH[i] - REWARD_LOW[i]))
}

/// The inverse of [`normalise_reward`]: MO-Gymnasium's raw reward of a normalised one.
pub fn raw_reward(normalised: [f32; 3]) -> [f32; 3] {
    std::array::from_fn(|i| REWARD_LOW[i] + normalised[i] * (REWARD_HIGH[i] - REWARD_LOW[i]))
}

/// MO-Gymnasium's `resource-gathering-v0` (see the module docs for the rules and the reward
/// normalisation).
///
/// The random stream (one `f64` draw per step that ends on an enemy cell) is a [`ChaCha8Rng`];
/// `reset(Some(seed))` makes everything that follows deterministic. A new environment is seeded
/// with 0 and not yet reset: stepping it first does `reset(None)`. Stepping on after a
/// termination without a reset follows the same rules from where the agent is (as MO-Gymnasium
/// does); every step from the horizon-th on reports `truncated`.
#[derive(Clone, Debug)]
pub struct ResourceGathering {
    obs: ObsKind,
    rng: ChaCha8Rng,
    episode: Episode,
}

impl Default for ResourceGathering {
    /// One-hot observations.
    fn default() -> ResourceGathering {
        ResourceGathering::new(ObsKind::OneHot)
    }
}

/// Where a move from `pos` goes (itself off the grid).
#[inline]
fn moved(pos: usize, action: usize) -> usize {
    let (row, col) = (pos / SIZE, pos % SIZE);
    match action {
        UP if row > 0 => pos - SIZE,
        DOWN if row + 1 < SIZE => pos + SIZE,
        LEFT if col > 0 => pos - 1,
        RIGHT if col + 1 < SIZE => pos + 1,
        UP | DOWN | LEFT | RIGHT => pos,
        _ => {
            panic!("invalid action {action} (resource-gathering has 0 up, 1 down, 2 left, 3 right)")
        }
    }
}

impl ResourceGathering {
    /// The environment with observations of kind `obs`: [`ObsKind::OneHot`] gives the one-hot
    /// position (25 values, index `row * 5 + col`) followed by the flags `has_gold`, `has_gem`
    /// (27 values); [`ObsKind::Coords`] gives `[row / 4, col / 4, has_gold, has_gem]`.
    pub fn new(obs: ObsKind) -> ResourceGathering {
        ResourceGathering {
            obs,
            rng: ChaCha8Rng::seed_from_u64(0),
            episode: Episode::new(HOME * 4),
        }
    }

    /// The observation kind.
    pub fn obs_kind(&self) -> ObsKind {
        self.obs
    }

    /// The objective names as MO-Gymnasium's source names them: `enemy`, `gold`, `gem`.
    pub fn objective_names(&self) -> Vec<String> {
        ["enemy", "gold", "gem"].map(String::from).to_vec()
    }

    /// The grid size `(rows, cols)`, `(5, 5)`.
    pub fn grid_size(&self) -> (usize, usize) {
        (SIZE, SIZE)
    }

    /// The cell `(row, col)` of the agent in `state`.
    pub fn cell_of(&self, state: usize) -> (usize, usize) {
        let pos = state / 4;
        (pos / SIZE, pos % SIZE)
    }

    /// `(has_gold, has_gem)` in `state`.
    pub fn flags(&self, state: usize) -> (bool, bool) {
        (state & GOLD_BIT != 0, state & GEM_BIT != 0)
    }

    /// The state id of the agent at `(row, col)` with the given flags.
    ///
    /// # Panics
    /// If the cell is off the grid.
    pub fn state_id(&self, row: usize, col: usize, has_gold: bool, has_gem: bool) -> usize {
        assert!(row < SIZE && col < SIZE, "cell ({row}, {col}) off the grid");
        ((row * SIZE + col) * 2 + has_gold as usize) * 2 + has_gem as usize
    }

    /// MO-Gymnasium's map entry of a cell: `R1` gold, `R2` gem, `E1`, `E2` enemies, `H` home,
    /// `""` empty (for drawing maps).
    ///
    /// # Panics
    /// If the cell is off the grid.
    pub fn map_label(&self, row: usize, col: usize) -> &'static str {
        assert!(row < SIZE && col < SIZE, "cell ({row}, {col}) off the grid");
        match row * SIZE + col {
            GOLD => "R1",
            GEM => "R2",
            ENEMY_1 => "E1",
            ENEMY_2 => "E2",
            HOME => "H",
            _ => "",
        }
    }

    /// The start state: home, no gold, no gem.
    pub fn start_state(&self) -> usize {
        HOME * 4
    }

    /// The outcomes of `action` in `state` with their RAW rewards: one `(next, probability,
    /// raw reward, terminated)`, or two on an enemy cell (killed first). No allocation.
    ///
    /// # Panics
    /// If `action >= 4`.
    #[inline]
    pub fn raw_outcomes(&self, state: usize, action: usize) -> ([RawOutcome; 2], usize) {
        let flags = state & 3;
        let to = moved(state / 4, action);
        let zero = [0.0; 3];
        let stay = (to * 4 + flags, 1.0, zero, false);
        match to {
            GOLD => ([(to * 4 + (flags | GOLD_BIT), 1.0, zero, false), stay], 1),
            GEM => ([(to * 4 + (flags | GEM_BIT), 1.0, zero, false), stay], 1),
            ENEMY_1 | ENEMY_2 => (
                [
                    (to * 4 + flags, ENEMY_KILL_PROB, [-1.0, 0.0, 0.0], true),
                    (to * 4 + flags, 1.0 - ENEMY_KILL_PROB, zero, false),
                ],
                2,
            ),
            HOME => {
                let reward = [
                    0.0,
                    (flags & GOLD_BIT != 0) as u8 as f32,
                    (flags & GEM_BIT != 0) as u8 as f32,
                ];
                ([(to * 4 + flags, 1.0, reward, true), stay], 1)
            }
            _ => ([stay, stay], 1),
        }
    }

    /// MO-Gymnasium's observation of `state`: `[row, col, has_gold, has_gem]`.
    pub fn gym_observation_of(&self, state: usize) -> Vec<i64> {
        let (row, col) = self.cell_of(state);
        let (gold, gem) = self.flags(state);
        vec![row as i64, col as i64, gold as i64, gem as i64]
    }

    /// MO-Gymnasium's observation of the current state.
    pub fn gym_observation(&self) -> Vec<i64> {
        self.gym_observation_of(self.episode.state)
    }

    /// The state whose MO-Gymnasium observation is `obs`, or `None` if `obs` is not one.
    pub fn state_from_gym_observation(&self, obs: &[i64]) -> Option<usize> {
        let [row, col, gold, gem] = *obs else {
            return None;
        };
        let row = usize::try_from(row).ok().filter(|&r| r < SIZE)?;
        let col = usize::try_from(col).ok().filter(|&c| c < SIZE)?;
        let flag = |f: i64| match f {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        };
        Some(self.state_id(row, col, flag(gold)?, flag(gem)?))
    }

    /// Puts the environment into `state`, leaving the step count and the random stream as they
    /// are (for tests and for replaying recorded episodes).
    ///
    /// # Panics
    /// If `state >= n_states()`.
    pub fn set_state(&mut self, state: usize) {
        self.episode.set_state(state, N_STATES);
    }

    /// The number of steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.episode.t
    }

    /// The reward of the last step as MO-Gymnasium gives it (before normalisation).
    pub fn last_raw_reward(&self) -> [f32; 3] {
        self.episode.last_raw
    }
}

impl MoEnv for ResourceGathering {
    fn name(&self) -> String {
        "resource-gathering".into()
    }
    fn obs_dim(&self) -> usize {
        self.obs.obs_size(SIZE) + 2
    }
    fn n_actions(&self) -> usize {
        4
    }
    fn n_objectives(&self) -> usize {
        3
    }
    fn horizon(&self) -> usize {
        HORIZON
    }
    fn step(&mut self, action: usize, reward: &mut [f32], obs: &mut [f32]) -> (bool, bool) {
        episode::step(self, action, reward, obs)
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        episode::reset(self, obs);
    }
}

impl Port for ResourceGathering {
    fn draw(&mut self, action: usize) -> (usize, [f32; 3], bool) {
        let (outs, n) = self.raw_outcomes(self.episode.state, action);
        // As MO-Gymnasium: one uniform draw, only on an enemy cell; below 0.1 kills.
        let pick = if n == 2 && self.rng.random::<f64>() >= ENEMY_KILL_PROB {
            1
        } else {
            0
        };
        let (next, _, raw, terminated) = outs[pick];
        (next, raw, terminated)
    }
    fn reward_of(raw: [f32; 3]) -> [f32; 3] {
        normalise_reward(raw)
    }
    fn episode(&mut self) -> &mut Episode {
        &mut self.episode
    }
}

impl TabularModel for ResourceGathering {
    fn n_states(&self) -> usize {
        N_STATES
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
        let (outs, n) = self.raw_outcomes(state, action);
        for &(next, prob, raw, terminated) in &outs[..n] {
            outcomes.push(Outcome {
                next,
                prob,
                terminated,
            });
            rewards.extend_from_slice(&normalise_reward(raw));
        }
    }
    fn observe_state(&self, state: usize, obs: &mut [f32]) {
        let pos = state / 4;
        let (gold, gem) = self.flags(state);
        let at = self.obs.observe_position(pos, SIZE, SIZE, obs);
        obs[at] = gold as u8 as f32;
        obs[at + 1] = gem as u8 as f32;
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
    fn outcome_probabilities_sum_to_one() {
        let e = ResourceGathering::default();
        each_outcome(&e, |s, a, out, rew| {
            let total: f64 = out.iter().map(|o| o.prob).sum();
            assert!((total - 1.0).abs() < 1e-12, "state {s} action {a}");
            assert_eq!(rew.len(), 3 * out.len());
            assert!(check_reward("resource-gathering", rew).is_ok());
            assert!(out.iter().all(|o| o.next < e.n_states() && o.prob > 0.0));
        });
    }

    #[test]
    fn rules() {
        let e = ResourceGathering::default();
        let (mut out, mut rew) = (Vec::new(), Vec::new());
        let start = e.start_state();
        assert_eq!(e.cell_of(start), (4, 2));
        // Bumping the bottom edge at home terminates at once.
        e.outcomes(start, DOWN, &mut out, &mut rew);
        assert_eq!(
            out,
            [Outcome {
                next: start,
                prob: 1.0,
                terminated: true
            }]
        );
        assert_eq!(rew, [1.0, 0.0, 0.0]);
        // Entering E1 (1, 2) from below: killed with 0.1.
        out.clear();
        rew.clear();
        let below = e.state_id(2, 2, false, true);
        e.outcomes(below, UP, &mut out, &mut rew);
        let on_enemy = e.state_id(1, 2, false, true);
        assert_eq!(out.len(), 2);
        assert_eq!(
            (out[0].next, out[0].prob, out[0].terminated),
            (on_enemy, 0.1, true)
        );
        assert_eq!(
            (out[1].next, out[1].prob, out[1].terminated),
            (on_enemy, 0.9, false)
        );
        assert_eq!(rew, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        // Bumping the top edge on E2 rolls again.
        let (outs, n) = e.raw_outcomes(e.state_id(0, 3, true, false), UP);
        assert_eq!((n, outs[0].0), (2, e.state_id(0, 3, true, false)));
        // Gold, gem, and home with both.
        let (outs, n) = e.raw_outcomes(e.state_id(0, 1, false, false), RIGHT);
        assert_eq!(
            (n, outs[0]),
            (1, (e.state_id(0, 2, true, false), 1.0, [0.0; 3], false))
        );
        let (outs, _) = e.raw_outcomes(e.state_id(0, 4, true, false), DOWN);
        assert_eq!(outs[0].0, e.state_id(1, 4, true, true));
        let (outs, _) = e.raw_outcomes(e.state_id(3, 2, true, true), DOWN);
        assert_eq!(
            outs[0],
            (e.state_id(4, 2, true, true), 1.0, [0.0, 1.0, 1.0], true)
        );
        assert_eq!(e.map_label(1, 4), "R2");
        assert_eq!(e.objective_names(), ["enemy", "gold", "gem"]);
    }

    #[test]
    fn normalisation() {
        assert_eq!(normalise_reward([-1.0, 0.0, 0.0]), [0.0, 0.0, 0.0]);
        assert_eq!(normalise_reward([0.0, 1.0, 1.0]), [1.0, 1.0, 1.0]);
        assert_eq!(normalise_reward([0.0, 0.0, 1.0]), [1.0, 0.0, 1.0]);
        for raw in [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]] {
            assert_eq!(raw_reward(normalise_reward(raw)), raw);
        }
    }

    #[test]
    fn step_observations_and_truncation() {
        // Up from home onto row 3, then left and right along it: nothing ever terminates.
        let action_at = |t| if t == 1 { UP } else { [LEFT, RIGHT][t % 2] };
        check_steps(ResourceGathering::new, [27, 4, 29], action_at, |e, _, r| {
            assert_eq!(*r, normalise_reward(e.last_raw_reward()));
            assert_eq!(*r, [1.0, 0.0, 0.0]);
        });
    }

    #[test]
    fn seeded_determinism_and_kill_rate() {
        let run = |seed| {
            let mut e = ResourceGathering::default();
            let (mut obs, mut r) = (vec![0.0; 27], [0.0; 3]);
            MoEnv::reset(&mut e, Some(seed), &mut obs);
            let mut kills = 0;
            let mut trace = Vec::new();
            for _ in 0..20_000 {
                // Step up from (2, 2) onto E1, again and again.
                e.set_state(e.state_id(2, 2, false, false));
                let (term, _) = e.step(UP, &mut r, &mut obs);
                kills += term as usize;
                trace.push((term, r));
            }
            (kills, trace)
        };
        let (kills, trace) = run(5);
        assert_eq!(run(5).1, trace);
        assert_ne!(run(6).1, trace);
        // Binomial(20 000, 0.1): mean 2 000, sd ~42.
        assert!(kills.abs_diff(2_000) < 250, "{kills}");
    }
}
