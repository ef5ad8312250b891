//! Trained-agent files (`*.ckpt`): a [`Checkpoint`] plus what is needed to use the agent on its
//! own — the environment (map rows, objectives), the vocabulary and the training configuration.
//! Only logic agents are written. [`to_bytes`] makes a file's bytes and [`load_read`] rebuilds
//! the model ready to act from them; the caller does the file I/O (`experiments` writes
//! atomically: temporary file, then rename).
//!
//! Format v2 (little endian): the 8 magic bytes `MORLAGNT`, a `u32` version (2), a `u64` length
//! and that many bytes of JSON metadata ([`AgentMeta`]), a `u64` length and that many bytes of
//! checkpoint blob ([`Checkpoint::to_bytes`], itself checksummed), then a `u32` CRC-32 (IEEE) of
//! every byte before it. Short files are refused as "truncated", checksum mismatches as "corrupt",
//! bytes past the checksum as trailing bytes. Format v1 (no version, no checksum: the magic, then
//! the metadata length directly) is refused by name.

use std::path::Path;

use burn::tensor::Device;
use morl_env::{GridMap, MoEnv, NavEnv, World};
use serde::{Deserialize, Serialize};
use spec_lang::Vocab;

use crate::learn::checkpoint::Checkpoint;
use crate::learn::config::TrainConfig;
use crate::nets::model::LogicQ;
use crate::{Error, Result};

const MAGIC: &[u8; 8] = b"MORLAGNT";
/// The format version written and read.
pub const VERSION: u32 = 2;
/// Magic and version.
const PREAMBLE: usize = 8 + 4;
const CRC_LEN: usize = 4;
/// A v1 file has the metadata length where v2 has its version; v1 metadata (kind, label, map,
/// vocabulary) is always longer than this, and no v2 successor will reach it.
const V1_MIN_META: u32 = 64;

/// Metadata stored beside the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// The world it was trained in (a navigation grid, or a built-in port named by `meta.env`).
    pub env: World,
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

fn bad(why: impl std::fmt::Display) -> Error {
    Error::AgentFile(why.to_string())
}

fn put(out: &mut Vec<u8>, bytes: &[u8]) {
    out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    out.extend_from_slice(bytes);
}

fn take<'a>(bytes: &mut &'a [u8], what: &str) -> Result<&'a [u8]> {
    if bytes.len() < 8 {
        return Err(bad(format!("truncated {what} length")));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
    let rest = &bytes[8..];
    if (rest.len() as u64) < n {
        return Err(bad(format!(
            "truncated {what}: {n} bytes announced, {} left",
            rest.len()
        )));
    }
    let (a, b) = rest.split_at(n as usize);
    *bytes = b;
    Ok(a)
}

/// The bytes of an agent file.
pub fn to_bytes(meta: &AgentMeta, ck: &Checkpoint) -> Result<Vec<u8>> {
    let meta_json = serde_json::to_vec(meta).map_err(|e| Error::AgentFile(e.to_string()))?;
    let body = ck.to_bytes()?;
    let mut out = Vec::with_capacity(PREAMBLE + 16 + meta_json.len() + body.len() + CRC_LEN);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    put(&mut out, &meta_json);
    put(&mut out, &body);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// Reads the bytes of an agent file: framing, checksum, metadata and checkpoint, each checked.
/// The model record itself is only checked by [`load_bytes`].
pub fn from_bytes(bytes: &[u8]) -> Result<(AgentMeta, Checkpoint)> {
    if bytes.len() < PREAMBLE || &bytes[..8] != MAGIC {
        if bytes.len() < PREAMBLE && MAGIC.starts_with(&bytes[..bytes.len().min(8)]) {
            return Err(bad(format!(
                "truncated: {} bytes, shorter than the header",
                bytes.len()
            )));
        }
        return Err(bad(
            "not a morl-logic agent file (expected a .ckpt written by zero-shot, grid, linear, \
             policies or encodings)",
        ));
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != VERSION {
        let (v, why) = if version >= V1_MIN_META || version == 0 {
            (1, "unversioned, without a checksum")
        } else if version < VERSION {
            (version, "an older format")
        } else {
            (version, "a newer format")
        };
        return Err(bad(format!(
            "agent file format v{v} ({why}); this build reads format v{VERSION} only (retrain, \
             or use the build that wrote it)"
        )));
    }
    if bytes.len() < PREAMBLE + 16 + CRC_LEN {
        return Err(bad(format!(
            "truncated: {} bytes, shorter than the format v{VERSION} framing",
            bytes.len()
        )));
    }
    let content = &bytes[..bytes.len() - CRC_LEN];
    let mut rest = &content[PREAMBLE..];
    // Lengths first: a short file is "truncated", even though its checksum cannot match either.
    // A length that runs past the end is a cut file or a corrupt length field; the checksum of
    // the whole file cannot tell which (a cut file lost its checksum), so the message names both.
    let lengths = (|| -> Result<(&[u8], &[u8])> {
        let meta_json = take(&mut rest, "metadata")?;
        let blob = take(&mut rest, "checkpoint")?;
        Ok((meta_json, blob))
    })();
    let (meta_json, blob) = match lengths {
        Ok(parts) => parts,
        Err(e) => {
            let stored = u32::from_le_bytes(bytes[content.len()..].try_into().expect("4 bytes"));
            return Err(if stored == crc32fast::hash(content) {
                bad(format!("malformed (its checksum matches): {e}"))
            } else {
                bad(format!("{e} (or a length field is corrupt)"))
            });
        }
    };
    let end = bytes.len() - rest.len() - CRC_LEN;
    let stored = u32::from_le_bytes(bytes[end..end + CRC_LEN].try_into().expect("4 bytes"));
    let actual = crc32fast::hash(&bytes[..end]);
    if !rest.is_empty() {
        return Err(bad(if stored == actual {
            format!("{} trailing bytes after the checksum", rest.len())
        } else {
            "corrupt: a length field or the checksum does not match the content".into()
        }));
    }
    if stored != actual {
        return Err(bad(format!(
            "corrupt: checksum mismatch (stored {stored:08x}, content {actual:08x})"
        )));
    }
    let meta: AgentMeta =
        serde_json::from_slice(meta_json).map_err(|e| bad(format!("bad metadata: {e}")))?;
    let checkpoint = Checkpoint::from_bytes(blob)?;
    Ok((meta, checkpoint))
}

/// Builds the agent of an agent file's bytes on `device`.
pub fn load_bytes(bytes: &[u8], device: &Device) -> Result<LoadedAgent> {
    let (meta, checkpoint) = from_bytes(bytes)?;
    if meta.kind != "logic" {
        return Err(bad(format!("a `{}` agent, not a logic agent", meta.kind)));
    }
    let config = checkpoint.config()?;
    let env = match &meta.env {
        Some(name) => World::by_name(name, Some(meta.objectives), config.obs)
            .map_err(|e| bad(format!("bad environment: {e}")))?,
        None => {
            let text: String = meta.map.iter().map(|r| format!("{r}\n")).collect();
            let map = GridMap::parse(&text).map_err(|e| bad(format!("bad map: {e}")))?;
            World::Nav(
                NavEnv::new(map, meta.objectives, config.obs)
                    .map_err(|e| bad(format!("bad environment: {e}")))?,
            )
        }
    };
    let fresh = config
        .logic_model(meta.vocab.len(), env.obs_dim(), env.n_actions())
        .init(device);
    let model = crate::learn::train::load_module(fresh, &checkpoint.model)
        .map_err(|e| bad(format!("cannot load the model: {e}")))?;
    Ok(LoadedAgent {
        meta,
        config,
        env,
        model,
    })
}

/// The part of a checkpoint an agent needs to act and to be fine-tuned: its header (counters,
/// configuration) and online model, without the target network, optimiser state, replay buffers
/// and cached encodings that only an exact resume needs (about a quarter of the bytes). Loading
/// it gives the same model; a fine-tuning run from it starts a fresh optimiser, as from any agent.
pub fn slim(ck: &Checkpoint) -> Checkpoint {
    Checkpoint {
        header: ck.header.clone(),
        model: ck.model.clone(),
        target: Vec::new(),
        optimizer: Vec::new(),
        replays: None,
        encodings: Default::default(),
    }
}

/// Loads an agent from the `bytes` read from `path` (or the error reading them); the caller does
/// the reading (this crate does no I/O), `path` only names the file in errors: any failure is an
/// [`Error::AgentFile`] naming it, a read error in words without Rust's "(os error N)".
pub fn load_read(
    path: &Path,
    bytes: std::io::Result<Vec<u8>>,
    device: &Device,
) -> Result<LoadedAgent> {
    let named = |e: Error| {
        let why = match e {
            Error::AgentFile(m) => m,
            other => other.to_string(),
        };
        Error::AgentFile(format!("{}: {why}", path.display()))
    };
    let bytes = bytes.map_err(|e| {
        let cause = e.to_string();
        let cause = cause.split(" (os error ").next().unwrap_or_default();
        named(bad(format!("cannot read agent file: {cause}")))
    })?;
    load_bytes(&bytes, device).map_err(named)
}

/// The shipped agents: the `<name>.ckpt` files of one folder, found by name. The only place this
/// crate touches the file system (it lists and probes that folder, read-only), so that the CLI and
/// the Python package find shipped agents the same way.
pub mod shipped {
    use std::path::{Path, PathBuf};

    /// The names of the agents in `dir` (`<name>.ckpt`), sorted; none if it cannot be read.
    pub fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().into_string().ok()?;
                name.strip_suffix(".ckpt").map(str::to_string)
            })
            .collect();
        names.sort();
        names
    }

    /// The file an agent argument names: `arg` itself when it exists or is not a bare name (one
    /// path component, no extension: the loader then names a missing file), else the shipped
    /// agent `dir/<arg>.ckpt`.
    ///
    /// # Errors
    /// A bare name that is no shipped agent, in words that list those that are.
    pub fn resolve(arg: &Path, dir: &Path) -> Result<PathBuf, String> {
        let bare = arg.components().count() == 1 && arg.extension().is_none();
        if arg.exists() || !bare {
            return Ok(arg.to_path_buf());
        }
        let shipped = dir.join(format!("{}.ckpt", arg.display()));
        if shipped.is_file() {
            return Ok(shipped);
        }
        let names = names(dir);
        Err(format!(
            "`{}` is neither an agent file nor a shipped agent (shipped: {})",
            arg.display(),
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            }
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::checkpoint::tests::small_checkpoint;

    fn meta() -> AgentMeta {
        AgentMeta {
            kind: "logic".into(),
            label: "curriculum".into(),
            env: None,
            map: vec!["..#".into(), ".H.".into(), "...".into()],
            objectives: 2,
            vocab: Vocab::new(2),
            step: 7,
        }
    }

    fn err(b: &[u8]) -> String {
        from_bytes(b).unwrap_err().to_string()
    }

    #[test]
    fn round_trips_and_names_each_failure() {
        let (m, ck) = (meta(), small_checkpoint());
        let bytes = to_bytes(&m, &ck).unwrap();
        assert_eq!(from_bytes(&bytes).unwrap(), (m.clone(), ck.clone()));
        let mut ff = bytes.clone();
        let mid = bytes.len() / 2;
        ff[mid..mid + 16].fill(0xFF);
        assert!(err(&ff).contains("corrupt"), "{}", err(&ff));
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(err(&longer).contains("trailing"), "{}", err(&longer));
        assert!(err(&bytes[..bytes.len() - 1]).contains("truncated"));
        assert!(err(&bytes[..bytes.len() / 2]).contains("truncated"));
        assert!(err(&bytes[..5]).contains("truncated"));
        assert!(err(b"hello, world").contains("not a morl-logic agent file"));
        // An edited step count in the metadata.
        let at = bytes.windows(8).position(|w| w == b"\"step\":7").unwrap();
        let mut edited = bytes.clone();
        edited[at + 7] = b'8';
        assert!(err(&edited).contains("corrupt"), "{}", err(&edited));
        // Format v1: the metadata length where the version now is.
        let json = serde_json::to_vec(&m).unwrap();
        let mut v1 = MAGIC.to_vec();
        v1.extend_from_slice(&(json.len() as u64).to_le_bytes());
        v1.extend_from_slice(&json);
        v1.extend_from_slice(&ck.to_bytes().unwrap());
        assert!(err(&v1).contains("format v1"), "{}", err(&v1));
        let mut v9 = bytes.clone();
        v9[8..12].copy_from_slice(&9u32.to_le_bytes());
        assert!(err(&v9).contains("format v9"), "{}", err(&v9));
    }

    #[test]
    fn a_slim_agent_keeps_its_header_and_model_only() {
        let ck = small_checkpoint();
        let s = slim(&ck);
        assert_eq!((&s.header, &s.model), (&ck.header, &ck.model));
        assert!(s.target.is_empty() && s.optimizer.is_empty() && s.replays.is_none());
        let bytes = to_bytes(&meta(), &s).unwrap();
        assert_eq!(from_bytes(&bytes).unwrap(), (meta(), s));
    }

    #[test]
    fn a_read_error_names_the_path_in_words() {
        let device = Device::flex();
        let missing = Path::new("some/none.ckpt");
        let read = Err(std::io::Error::from(std::io::ErrorKind::NotFound));
        let e = load_read(missing, read, &device).err().unwrap().to_string();
        assert!(e.contains("none.ckpt") && e.contains("cannot read"), "{e}");
        assert!(!e.contains("os error"), "{e}");
        let e = load_read(missing, Ok(b"hello".to_vec()), &device)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.starts_with("some/none.ckpt: ") && e.contains("not a morl-logic agent file"),
            "{e}"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// Any truncation or bit flip of an agent file is an error, never a panic.
        #[test]
        fn truncations_and_flips_are_errors(cut in 0.0f64..1.0, at in 0.0f64..1.0, bit in 0u8..8) {
            let bytes = to_bytes(&meta(), &small_checkpoint()).unwrap();
            let n = ((bytes.len() as f64) * cut) as usize;
            proptest::prop_assert!(from_bytes(&bytes[..n]).is_err());
            let mut bad = bytes.clone();
            let i = ((bytes.len() as f64) * at) as usize;
            bad[i] ^= 1 << bit;
            proptest::prop_assert!(from_bytes(&bad).is_err());
            proptest::prop_assert!(load_bytes(&bad, &Device::flex()).is_err());
        }
    }
}
