//! Trained-agent files (`*.ckpt`): the agent crate's checkpoint bytes plus what is needed to use the
//! agent on its own — the environment (map rows, objectives), the vocabulary and the training
//! configuration. Only logic agents are written. Written atomically; `query`, `policies`,
//! `encodings` and `warm-start` load them.
//!
//! Layout: the 8 magic bytes `MORLAGNT`, a little-endian `u64` length, that many bytes of JSON
//! metadata ([`AgentMeta`]), then the checkpoint blob of [`agent::checkpoint::Checkpoint`].

use std::path::Path;

use agent::checkpoint::Checkpoint;
use agent::config::TrainConfig;
use agent::model::LogicQ;
use burn::tensor::Device;
use morl_env::{GridMap, NavEnv};
use serde::{Deserialize, Serialize};
use spec_lang::Vocab;

use crate::{Failure, runfs};

const MAGIC: &[u8; 8] = b"MORLAGNT";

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
    let bad = |why: String| Failure::input(format!("error: {}: {why}", path.display()));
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
    let model = agent::train::load_module(fresh, &checkpoint.model)
        .map_err(|e| bad(format!("cannot load the model: {e}")))?;
    Ok(LoadedAgent {
        meta,
        config,
        env,
        model,
    })
}
