//! Trained-agent files (`*.ckpt`) as the commands use them: the format is `agent::agentfile`;
//! here its errors become [`Failure`]s (a bad, corrupt or foreign file is bad input, exit 2).

use std::path::Path;

use agent::checkpoint::Checkpoint;
use burn::tensor::Device;

pub use agent::agentfile::{AgentMeta, LoadedAgent};

use crate::Failure;

/// Writes an agent file atomically.
pub fn save(path: &Path, meta: &AgentMeta, ck: &Checkpoint) -> Result<(), Failure> {
    Ok(agent::agentfile::save(path, meta, ck)?)
}

/// Reads an agent file; a bad or foreign file is an input error naming the path.
pub fn load(path: &Path, device: &Device) -> Result<LoadedAgent, Failure> {
    Ok(agent::agentfile::load(path, device)?)
}
