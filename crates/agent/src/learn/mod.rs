//! Learning from experience: settings, replay, schedules, the curriculum, the optimiser, one
//! DQN step, one successor-feature TD step, the one training loop and its checkpoints.

pub mod adam;
pub mod checkpoint;
pub mod config;
pub mod curriculum;
pub mod obs_table;
pub mod priority;
pub mod replay;
pub mod schedule;
pub mod successor;
pub mod train;
pub mod update;
