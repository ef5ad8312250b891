//! The multi-objective environment interface every trainer works through: [`MoEnv`], its
//! observation kinds and the reward-range check.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// What an observation of a cell looks like.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ObsKind {
    /// One-hot cell: `N²` values, 1 at index `row * N + col`, 0 elsewhere.
    OneHot,
    /// Normalised coordinates: `[row / (N − 1), col / (N − 1)]`, 2 values in `[0, 1]`.
    Coords,
    /// Both: the one-hot cell followed by the normalised coordinates (`N² + 2` values), so that
    /// the network can share what it learns between neighbouring cells.
    OneHotCoords,
}

impl ObsKind {
    /// The observation length for a map of side `size`.
    pub fn obs_size(self, size: usize) -> usize {
        match self {
            ObsKind::OneHot => size * size,
            ObsKind::Coords => 2,
            ObsKind::OneHotCoords => size * size + 2,
        }
    }

    /// Writes the position part of an observation of this kind for cell `pos` (`row·cols + col`)
    /// of a `rows × cols` grid into `obs`: the one-hot cell, the normalised `[row, col]`, or both
    /// (one-hot first). Returns its length (where the world's further values start).
    pub(crate) fn observe_position(
        self,
        pos: usize,
        rows: usize,
        cols: usize,
        obs: &mut [f32],
    ) -> usize {
        let mut at = 0;
        if self != ObsKind::Coords {
            obs[..rows * cols].fill(0.0);
            obs[pos] = 1.0;
            at = rows * cols;
        }
        if self != ObsKind::OneHot {
            obs[at] = (pos / cols) as f32 / (rows - 1) as f32;
            obs[at + 1] = (pos % cols) as f32 / (cols - 1) as f32;
            at += 2;
        }
        at
    }
}

impl fmt::Display for ObsKind {
    /// `one-hot`, `coords` or `one-hot+coords`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ObsKind::OneHot => "one-hot",
            ObsKind::Coords => "coords",
            ObsKind::OneHotCoords => "one-hot+coords",
        })
    }
}

impl FromStr for ObsKind {
    type Err = String;
    /// Accepts `one-hot`, `onehot`, `one_hot`, `coords` and `one-hot+coords`
    /// (case-insensitive).
    fn from_str(s: &str) -> std::result::Result<ObsKind, String> {
        match s.to_ascii_lowercase().as_str() {
            "one-hot" | "onehot" | "one_hot" => Ok(ObsKind::OneHot),
            "coords" => Ok(ObsKind::Coords),
            "one-hot+coords" | "onehotcoords" => Ok(ObsKind::OneHotCoords),
            _ => Err(format!(
                "unknown observation kind {s:?} (expected one-hot, coords or one-hot+coords)"
            )),
        }
    }
}

/// A multi-objective environment in the spirit of Gymnasium / MO-Gymnasium: discrete actions,
/// observations as `f32` vectors written into the caller's buffers, reward VECTORS whose entries
/// must lie in `[0, 1]` (the spec language's semantics assume it; the training loop refuses
/// anything else with an error naming the environment, the objective and the value).
///
/// An episode starts with [`MoEnv::reset`] and ends when [`MoEnv::step`] reports `terminated`
/// (a terminal state: nothing is bootstrapped after it) or `truncated` (the time limit of
/// [`MoEnv::horizon`] steps: the value of the next state still counts).
pub trait MoEnv {
    /// A short name for messages and run folders (`nav-12x12`, `four-room`).
    fn name(&self) -> String;
    /// The length of an observation vector.
    fn obs_dim(&self) -> usize;
    /// The number of actions (`0..n_actions`).
    fn n_actions(&self) -> usize;
    /// The number of objectives (length of the reward vector).
    fn n_objectives(&self) -> usize;
    /// The time limit: an episode is truncated after this many steps.
    fn horizon(&self) -> usize;
    /// Starts a new episode and writes its first observation into `obs[..obs_dim()]`.
    /// `Some(seed)` reseeds the environment's random stream first; `None` continues it.
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]);
    /// Takes `action`, writes the reward vector into `reward[..n_objectives()]` and the next
    /// observation into `obs[..obs_dim()]`, and returns `(terminated, truncated)`.
    fn step(&mut self, action: usize, reward: &mut [f32], obs: &mut [f32]) -> (bool, bool);
}

/// Checks that a reward vector lies in `[0, 1]^k`.
///
/// # Errors
/// [`Error::RewardRange`] naming `env`, the 1-based objective and the value.
pub fn check_reward(env: &str, reward: &[f32]) -> Result<()> {
    match reward
        .iter()
        .enumerate()
        .find(|(_, r)| !(0.0..=1.0).contains(*r))
    {
        Some((i, &value)) => Err(Error::RewardRange {
            env: env.to_string(),
            objective: i + 1,
            value,
        }),
        None => Ok(()),
    }
}
