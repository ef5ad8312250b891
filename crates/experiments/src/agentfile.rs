//! Trained-agent files (`*.ckpt`): written here, atomically (only logic agents are written);
//! read by `agent::agentfile` (shared with the Python package), whose errors become input errors
//! (exit 2) naming the path. `query`, `policies`, `encodings` and `warm-start` load them.

use std::path::Path;

pub use agent::agentfile::{AgentMeta, LoadedAgent, MAGIC};
use agent::checkpoint::Checkpoint;
use burn::tensor::Device;

use crate::{Failure, runfs};

/// Writes an agent file atomically.
pub fn save(path: &Path, meta: &AgentMeta, ck: &Checkpoint) -> Result<(), Failure> {
    let meta_json = serde_json::to_vec(meta).map_err(Failure::other)?;
    let body = ck.to_bytes().map_err(Failure::other)?;
    let mut out = Vec::with_capacity(16 + meta_json.len() + body.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(meta_json.len() as u64).to_le_bytes());
    out.extend_from_slice(&meta_json);
    out.extend_from_slice(&body);
    runfs::write_atomic(path, &out)?;
    Ok(())
}

/// Reads an agent file; a bad or foreign file is an input error naming the path.
pub fn load(path: &Path, device: &Device) -> Result<LoadedAgent, Failure> {
    agent::agentfile::load(path, device).map_err(|e| Failure::input(format!("error: {e}")))
}
