//! Reading trained-agent files (`*.ckpt`): the checkpoint bytes of [`crate::checkpoint`] plus what
//! is needed to use the agent on its own — the environment (map rows, objectives), the vocabulary
//! and the training configuration. Written by `experiments` (its `agentfile::save`); read here so
//! that the CLI and the Python package load agents through one function.
//!
//! Layout: the 8 magic bytes [`MAGIC`], a little-endian `u64` length, that many bytes of JSON
//! metadata ([`AgentMeta`]), then the checkpoint blob of [`crate::checkpoint::Checkpoint`].

use std::path::{Path, PathBuf};

use burn::tensor::Device;
use morl_env::{GridMap, NavEnv};
use serde::{Deserialize, Serialize};
use spec_lang::Vocab;

use crate::checkpoint::Checkpoint;
use crate::config::TrainConfig;
use crate::model::LogicQ;

/// The first 8 bytes of every agent file.
pub const MAGIC: &[u8; 8] = b"MORLAGNT";

/// Metadata stored beside the checkpoint.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AgentMeta {
    /// Which agent: `"logic"`.
    pub kind: String,
    /// A label such as `curriculum`.
    pub label: String,
    /// The built-in world it was trained in, when that is not a navigation grid (`four-room`,
    /// `resource-gathering`); `None` for a navigation world, whose map is `map`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub env: Option<String>,
    /// The map rows (`.`, `#`, `H`) of a navigation world.
    pub map: Vec<String>,
    /// Number of objectives.
    pub objectives: usize,
    /// The vocabulary the encoder was trained with.
    pub vocab: Vocab,
    /// Environment steps trained.
    pub step: usize,
}

/// A loaded logic agent, ready to act.
pub struct LoadedAgent {
    /// Its metadata.
    pub meta: AgentMeta,
    /// Its training configuration.
    pub config: TrainConfig,
    /// The environment it was trained in.
    pub env: NavEnv,
    /// The model (no autodiff).
    pub model: LogicQ,
}

impl AgentMeta {
    /// The metadata of a logic agent trained in `world`.
    pub fn logic(label: &str, world: &morl_env::World, vocab: &Vocab) -> AgentMeta {
        let (env, map) = match world.as_nav() {
            Some(nav) => (None, nav.map().rows()),
            None => (Some(morl_env::MoEnv::name(world)), Vec::new()),
        };
        AgentMeta {
            kind: "logic".into(),
            label: label.into(),
            env,
            map,
            objectives: morl_env::MoEnv::n_objectives(world),
            vocab: vocab.clone(),
            step: 0,
        }
    }
}

/// Why an agent file could not be loaded: the path and the reason (`{path}: {why}`).
#[derive(Clone, Debug, thiserror::Error)]
#[error("{}: {why}", path.display())]
pub struct LoadError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub why: String,
}

/// Reads an agent file; a missing, bad or foreign file is a [`LoadError`] naming the path.
pub fn load(path: &Path, device: &Device) -> Result<LoadedAgent, LoadError> {
    let bad = |why: String| LoadError {
        path: path.to_path_buf(),
        why,
    };
    let bytes = std::fs::read(path).map_err(|e| bad(format!("cannot read agent file: {e}")))?;
    if bytes.len() < 16 || &bytes[..8] != MAGIC {
        return Err(bad(
            "not a morl-logic agent file (expected a .ckpt written by zero-shot, grid, linear, policies or encodings)"
                .into(),
        ));
    }
    let n = u64::from_le_bytes(
        bytes[8..16]
            .try_into()
            .map_err(|_| bad("truncated".into()))?,
    ) as usize;
    let meta_end = 16usize
        .checked_add(n)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| bad("truncated metadata".into()))?;
    let meta: AgentMeta = serde_json::from_slice(&bytes[16..meta_end])
        .map_err(|e| bad(format!("bad metadata: {e}")))?;
    if meta.kind != "logic" {
        return Err(bad(format!("a `{}` agent, not a logic agent", meta.kind)));
    }
    if let Some(world) = &meta.env {
        return Err(bad(format!(
            "an agent trained in `{world}`; query, policies, encodings and warm-start load navigation-grid agents only"
        )));
    }
    let checkpoint = Checkpoint::from_bytes(&bytes[meta_end..]).map_err(|e| bad(format!("{e}")))?;
    let config = checkpoint.config().map_err(|e| bad(format!("{e}")))?;
    let text: String = meta.map.iter().map(|r| format!("{r}\n")).collect();
    let map = GridMap::parse(&text).map_err(|e| bad(format!("bad map: {e}")))?;
    let env = NavEnv::new(map, meta.objectives, config.obs)
        .map_err(|e| bad(format!("bad environment: {e}")))?;
    let fresh = config
        .logic_model(meta.vocab.len(), env.obs_size(), env.n_actions())
        .init(device);
    let model = crate::train::load_module(fresh, &checkpoint.model)
        .map_err(|e| bad(format!("cannot load the model: {e}")))?;
    Ok(LoadedAgent {
        meta,
        config,
        env,
        model,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_files_are_errors_naming_the_path() {
        let dir = std::env::temp_dir().join(format!("agentfile-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let device = Device::flex();
        let cases: [(&str, &[u8], &str); 4] = [
            (
                "foreign.ckpt",
                b"PK\x03\x04 not an agent at all",
                "not a morl-logic agent file",
            ),
            (
                "short-meta.ckpt",
                b"MORLAGNT\xff\x00\x00\x00\x00\x00\x00\x00{}",
                "truncated metadata",
            ),
            (
                "bad-meta.ckpt",
                b"MORLAGNT\x02\x00\x00\x00\x00\x00\x00\x00{]",
                "bad metadata",
            ),
            ("missing.ckpt", b"", "cannot read agent file"),
        ];
        for (name, bytes, why) in cases {
            let path = dir.join(name);
            if name != "missing.ckpt" {
                std::fs::write(&path, bytes).unwrap();
            }
            let e = load(&path, &device).err().expect("an error");
            let text = e.to_string();
            assert!(text.starts_with(&path.display().to_string()), "{text}");
            assert!(text.contains(why), "{text}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
