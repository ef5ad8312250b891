//! Ports of MO-Gymnasium worlds, step for step: `four-room-v0` and `resource-gathering-v0`.
//! Each is a [`crate::MoEnv`] and a [`crate::TabularModel`], so the generic exact oracle scores it.

#[cfg(test)]
mod checks;
mod episode;
pub mod four_room;
pub mod resource_gathering;
