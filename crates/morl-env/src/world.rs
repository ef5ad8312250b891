//! The built-in worlds by name (`nav-12x12`, `four-room`, `resource-gathering`), as one type that
//! is a [`MoEnv`] and a [`TabularModel`], so that a binary can pick one at run time.

use crate::error::{Error, Result};
use crate::grid::map::GridMap;
use crate::grid::nav::NavEnv;
use crate::grid::rewards::objective_name;
use crate::mo_env::{MoEnv, ObsKind};
use crate::model::{Outcome, TabularModel};
use crate::ports::four_room::FourRoom;
use crate::ports::resource_gathering::ResourceGathering;

/// The names [`World::by_name`] accepts (a navigation world also by any `nav-NxN` of a built-in
/// size).
pub const WORLD_NAMES: [&str; 5] = [
    "nav-5x5",
    "nav-12x12",
    "nav-20x20",
    "four-room",
    "resource-gathering",
];

/// One of the built-in worlds.
#[derive(Clone, Debug)]
pub enum World {
    /// A navigation grid (built-in or a user's map).
    Nav(NavEnv),
    /// MO-Gymnasium's `four-room-v0`.
    FourRoom(FourRoom),
    /// MO-Gymnasium's `resource-gathering-v0`.
    ResourceGathering(ResourceGathering),
}

impl World {
    /// The world called `name` (see [`WORLD_NAMES`]). `objectives` applies to the navigation
    /// worlds (their first `objectives` objectives); the ports have a fixed count of 3, and a
    /// different `Some(k)` is an error.
    ///
    /// # Errors
    /// [`Error::UnknownWorld`] for another name; [`Error::ObjectiveCount`] or
    /// [`Error::FixedObjectives`] for a count the world does not have.
    pub fn by_name(name: &str, objectives: Option<usize>, obs: ObsKind) -> Result<World> {
        let fixed = |w: World| match objectives {
            Some(k) if k != w.n_objectives() => Err(Error::FixedObjectives {
                env: w.name(),
                fixed: w.n_objectives(),
                asked: k,
            }),
            _ => Ok(w),
        };
        match name {
            "four-room" => fixed(World::FourRoom(FourRoom::new(obs))),
            "resource-gathering" => fixed(World::ResourceGathering(ResourceGathering::new(obs))),
            _ => {
                let size = name
                    .strip_prefix("nav-")
                    .and_then(|s| s.split_once('x'))
                    .filter(|(a, b)| a == b)
                    .and_then(|(a, _)| a.parse::<usize>().ok())
                    .ok_or_else(|| Error::UnknownWorld(name.to_string()))?;
                let map =
                    GridMap::builtin(size).map_err(|_| Error::UnknownWorld(name.to_string()))?;
                Ok(World::Nav(NavEnv::new(map, objectives.unwrap_or(3), obs)?))
            }
        }
    }

    /// The navigation environment, if this is one.
    pub fn as_nav(&self) -> Option<&NavEnv> {
        match self {
            World::Nav(e) => Some(e),
            _ => None,
        }
    }

    /// A state as a person reads it: a grid's cell as `[row, col]`, a port's state as
    /// MO-Gymnasium's observation of it (`[row, col, flags…]`).
    pub fn describe_state(&self, state: usize) -> Vec<i64> {
        match self {
            World::Nav(e) => {
                let n = e.size();
                vec![(state / n) as i64, (state % n) as i64]
            }
            World::FourRoom(e) => e.gym_observation_of(state),
            World::ResourceGathering(e) => e.gym_observation_of(state),
        }
    }

    /// The objectives' names, in order.
    pub fn objective_names(&self) -> Vec<String> {
        match self {
            World::Nav(e) => (1..=e.n_objectives())
                .map(|i| objective_name(i).to_string())
                .collect(),
            World::FourRoom(e) => e.objective_names(),
            World::ResourceGathering(e) => e.objective_names(),
        }
    }
}

macro_rules! each {
    ($self:expr, $e:ident => $body:expr) => {
        match $self {
            World::Nav($e) => $body,
            World::FourRoom($e) => $body,
            World::ResourceGathering($e) => $body,
        }
    };
}

impl MoEnv for World {
    fn name(&self) -> String {
        each!(self, e => MoEnv::name(e))
    }
    fn obs_dim(&self) -> usize {
        each!(self, e => MoEnv::obs_dim(e))
    }
    fn n_actions(&self) -> usize {
        each!(self, e => MoEnv::n_actions(e))
    }
    fn n_objectives(&self) -> usize {
        each!(self, e => MoEnv::n_objectives(e))
    }
    fn horizon(&self) -> usize {
        each!(self, e => MoEnv::horizon(e))
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) {
        each!(self, e => MoEnv::reset(e, seed, obs))
    }
    fn step(&mut self, action: usize, reward: &mut [f32], obs: &mut [f32]) -> (bool, bool) {
        each!(self, e => MoEnv::step(e, action, reward, obs))
    }
}

impl TabularModel for World {
    fn n_states(&self) -> usize {
        each!(self, e => e.n_states())
    }
    fn start_distribution(&self, out: &mut Vec<(usize, f64)>) {
        each!(self, e => e.start_distribution(out))
    }
    fn outcomes(
        &self,
        state: usize,
        action: usize,
        outcomes: &mut Vec<Outcome>,
        rewards: &mut Vec<f32>,
    ) {
        each!(self, e => e.outcomes(state, action, outcomes, rewards))
    }
    fn observe_state(&self, state: usize, obs: &mut [f32]) {
        each!(self, e => e.observe_state(state, obs))
    }
    fn state(&self) -> usize {
        each!(self, e => e.state())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_makes_its_world() {
        for name in WORLD_NAMES {
            let w = World::by_name(name, None, ObsKind::OneHot).unwrap();
            assert_eq!(w.name(), name);
            assert_eq!(w.objective_names().len(), w.n_objectives());
        }
        let nav = World::by_name("nav-12x12", Some(6), ObsKind::Coords).unwrap();
        assert_eq!(nav.n_objectives(), 6);
        assert_eq!(nav.obs_dim(), 2);
        assert!(nav.as_nav().is_some());
        assert!(matches!(
            World::by_name("four-room", Some(2), ObsKind::OneHot),
            Err(Error::FixedObjectives {
                fixed: 3,
                asked: 2,
                ..
            })
        ));
        for bad in ["nav-7x7", "nav-12x5", "mountain-car", "nav-"] {
            let e = World::by_name(bad, None, ObsKind::OneHot).unwrap_err();
            assert!(e.to_string().contains(bad), "{e}");
        }
    }
}
