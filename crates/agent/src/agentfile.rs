//! Trained-agent files (`*.ckpt`): a [`Checkpoint`] plus what is needed to use the agent on its
//! own — the environment (map rows, objectives), the vocabulary and the training configuration.
//! A file holds an agent of one of the [`KINDS`] (a logic agent, or a successor-feature GPI
//! agent). [`to_bytes`] makes a file's bytes and [`load_read`] rebuilds the model ready to act
//! from them ([`AgentModel`], by kind); the caller does the file I/O (`experiments` writes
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
use crate::learn::train::{Conditioning, Logic, SfGpi};
use crate::nets::model::LogicQ;
use crate::nets::successor::SfModel;
use crate::nets::successor_compact;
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

/// The kinds of agent a file may hold ([`AgentMeta::kind`]): the checkpoint kinds of the
/// trainers that write agent files.
pub const KINDS: [&str; 2] = [Logic::KIND, SfGpi::KIND];

/// Metadata stored beside the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentMeta {
    /// Which agent: one of [`KINDS`] (`"logic"`, `"sf-gpi"`).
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

/// The model of a loaded agent, by its kind.
pub enum AgentModel {
    /// A logic agent's spec encoder and Q-network (no autodiff).
    Logic(LogicQ),
    /// A successor-feature GPI agent's features.
    SfGpi(SfModel),
}

/// A loaded agent, ready to act: any kind ([`AgentModel`]), or with `M` = [`LogicQ`] a logic
/// agent ([`LoadedAgent::into_logic`]).
pub struct LoadedAgent<M = AgentModel> {
    /// Its metadata.
    pub meta: AgentMeta,
    /// Its training configuration.
    pub config: TrainConfig,
    /// The world it was trained in (a navigation grid, or a built-in port named by `meta.env`).
    pub env: World,
    /// The model.
    pub model: M,
}

/// The error of `what`, which only a logic agent has (`encodings`; `into_logic`), asked of an
/// agent of `kind` that `who` names (its file, or `this`).
pub fn needs_logic(what: &str, who: &str, kind: &str) -> Error {
    Error::Input(format!(
        "{what} needs a logic agent; {who} is an {kind} agent"
    ))
}

impl AgentModel {
    /// Its kind, one of [`KINDS`].
    pub fn kind(&self) -> &'static str {
        match self {
            AgentModel::Logic(_) => Logic::KIND,
            AgentModel::SfGpi(_) => SfGpi::KIND,
        }
    }

    /// The logic model.
    ///
    /// # Errors
    /// [`needs_logic`] for `what` if the agent is of another kind.
    pub fn logic(&self, what: &str) -> Result<&LogicQ> {
        match self {
            AgentModel::Logic(m) => Ok(m),
            other => Err(needs_logic(what, "this", other.kind())),
        }
    }
}

impl LoadedAgent {
    /// The logic agent this is, for `what` (which only a logic agent has); `who` names it.
    ///
    /// # Errors
    /// [`needs_logic`] if the agent is of another kind.
    pub fn into_logic(self, what: &str, who: &str) -> Result<LoadedAgent<LogicQ>> {
        match self.model {
            AgentModel::Logic(model) => Ok(LoadedAgent {
                meta: self.meta,
                config: self.config,
                env: self.env,
                model,
            }),
            other => Err(needs_logic(what, who, other.kind())),
        }
    }
}

impl AgentMeta {
    /// The metadata of a logic agent trained in `world`.
    pub fn logic(label: &str, world: &morl_env::World, vocab: &Vocab) -> AgentMeta {
        Self::of_kind("logic", label, world, vocab.clone())
    }

    /// The metadata of a successor-feature GPI agent trained in `world` (its vocabulary is the
    /// world's objectives' and the constants', as every agent's: it reads no tokens).
    pub fn sf_gpi(label: &str, world: &morl_env::World) -> AgentMeta {
        let k = morl_env::MoEnv::n_objectives(world);
        Self::of_kind("sf-gpi", label, world, Vocab::new(k))
    }

    fn of_kind(kind: &str, label: &str, world: &morl_env::World, vocab: Vocab) -> AgentMeta {
        let (env, map) = match world.as_nav() {
            Some(nav) => (None, nav.map().rows()),
            None => (Some(morl_env::MoEnv::name(world)), Vec::new()),
        };
        AgentMeta {
            kind: kind.into(),
            label: label.into(),
            env,
            map,
            objectives: morl_env::MoEnv::n_objectives(world),
            vocab,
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

/// The world an agent was trained in: the built-in world `meta.env`, else the navigation grid of
/// `meta.map`.
fn world_of(meta: &AgentMeta, config: &TrainConfig) -> Result<World> {
    match &meta.env {
        Some(name) => World::by_name(name, Some(meta.objectives), config.obs)
            .map_err(|e| bad(format!("bad environment: {e}"))),
        None => {
            let text: String = meta.map.iter().map(|r| format!("{r}\n")).collect();
            let map = GridMap::parse(&text).map_err(|e| bad(format!("bad map: {e}")))?;
            Ok(World::Nav(
                NavEnv::new(map, meta.objectives, config.obs)
                    .map_err(|e| bad(format!("bad environment: {e}")))?,
            ))
        }
    }
}

/// A successor-feature model's bytes, checked against the world it acts in.
fn sf_model(bytes: &[u8], env: &World) -> Result<SfModel> {
    let m = if successor_compact::is_compact(bytes) {
        successor_compact::decode(bytes)
    } else {
        SfModel::from_bytes(bytes)
    }
    .map_err(|e| bad(format!("cannot load the model: {e}")))?;
    m.check_fits(
        &format!("the file's world `{}`", env.name()),
        (env.n_objectives(), env.n_actions(), env.obs_dim()),
    )
    .map_err(bad)?;
    Ok(m)
}

/// Builds the agent of an agent file's bytes on `device`, by its kind.
pub fn load_bytes(bytes: &[u8], device: &Device) -> Result<LoadedAgent> {
    let (meta, checkpoint) = from_bytes(bytes)?;
    if !KINDS.contains(&meta.kind.as_str()) {
        return Err(bad(format!(
            "unknown agent kind `{}` (known: {})",
            meta.kind,
            KINDS.join(", ")
        )));
    }
    if checkpoint.header.kind != meta.kind {
        return Err(bad(format!(
            "a `{}` agent holding the checkpoint of a `{}` run",
            meta.kind, checkpoint.header.kind
        )));
    }
    let config = checkpoint.config()?;
    let env = world_of(&meta, &config)?;
    let model = if meta.kind == SfGpi::KIND {
        AgentModel::SfGpi(sf_model(&checkpoint.model, &env)?)
    } else {
        let fresh = config
            .logic_model(meta.vocab.len(), env.obs_dim(), env.n_actions())
            .init(device);
        let model = crate::learn::train::load_module(fresh, &checkpoint.model)
            .map_err(|e| bad(format!("cannot load the model: {e}")))?;
        AgentModel::Logic(model)
    };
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
/// it gives the same logic model; a fine-tuning run from it starts a fresh optimiser, as from any
/// agent. A successor-feature model is kept in its compact form (`nets::successor_compact`): its
/// experience and greedy policies, its features rebuilt from them on loading (the exact
/// evaluation of those policies on the counts, not the learned table itself).
///
/// # Errors
/// [`Error::Checkpoint`] if a successor-feature checkpoint's model or configuration cannot be
/// read.
pub fn slim(ck: &Checkpoint) -> Result<Checkpoint> {
    let model = if ck.header.kind == SfGpi::KIND && !successor_compact::is_compact(&ck.model) {
        let m = SfModel::from_bytes(&ck.model)?;
        successor_compact::encode(&m, ck.config()?.gamma as f32)?
    } else {
        ck.model.clone()
    };
    Ok(Checkpoint {
        header: ck.header.clone(),
        model,
        target: Vec::new(),
        optimizer: Vec::new(),
        replays: None,
        encodings: Default::default(),
    })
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
        let s = slim(&ck).unwrap();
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

    /// An agent file of kind `kind` holding `model` in a checkpoint of kind `header`.
    fn file_of(kind: &str, header: &str, model: Vec<u8>) -> Vec<u8> {
        let mut ck = small_checkpoint();
        ck.header.kind = header.into();
        ck.model = model;
        let m = AgentMeta {
            kind: kind.into(),
            ..meta()
        };
        to_bytes(&m, &ck).unwrap()
    }

    /// A successor-feature model of `o1`'s policy, one observation met, in a world of
    /// `obs_dim`-long observations and the metadata's two objectives.
    fn sf_bytes(obs_dim: usize) -> Vec<u8> {
        let policy = [spec_lang::parse("o1").unwrap()];
        let mut m = SfModel::new(2, 4, obs_dim, &policy, 8).unwrap();
        m.symbol(&[1.0, 0.0]).unwrap();
        m.row_or_insert(&vec![0.5; obs_dim]);
        m.to_bytes()
    }

    #[test]
    fn each_kind_loads_its_model_and_others_are_refused_by_name() {
        let device = Device::flex();
        let env = world_of(&meta(), &TrainConfig::default()).unwrap();
        let sf = sf_bytes(env.obs_dim());
        let ag = load_bytes(&file_of("sf-gpi", "sf-gpi", sf.clone()), &device).unwrap();
        let AgentModel::SfGpi(m) = &ag.model else {
            panic!("an sf-gpi model expected")
        };
        assert_eq!((m.to_bytes(), ag.model.kind()), (sf.clone(), "sf-gpi"));
        assert_eq!(ag.env.name(), env.name());
        let e = ag.model.logic("`encodings`").err().unwrap().to_string();
        assert!(
            e.contains("`encodings` needs a logic agent; this is an sf-gpi agent"),
            "{e}"
        );
        let e = ag.into_logic("fine-tuning", "`a.ckpt`").err().unwrap();
        assert!(e.to_string().contains("`a.ckpt` is an sf-gpi agent"), "{e}");
        let err = |bytes: Vec<u8>| load_bytes(&bytes, &device).err().unwrap().to_string();
        let e = err(file_of("banana", "logic", sf.clone()));
        assert!(
            e.contains("unknown agent kind `banana` (known: logic, sf-gpi)"),
            "{e}"
        );
        let e = err(file_of("sf-gpi", "logic", sf.clone()));
        assert!(
            e.contains("`sf-gpi` agent") && e.contains("`logic` run"),
            "{e}"
        );
        let e = err(file_of("logic", "sf-gpi", sf));
        assert!(
            e.contains("`logic` agent") && e.contains("`sf-gpi` run"),
            "{e}"
        );
        let e = err(file_of("sf-gpi", "sf-gpi", sf_bytes(env.obs_dim() + 1)));
        assert!(
            e.contains("another world") && e.contains("does not fit the file's world `nav-"),
            "{e}"
        );
        let e = err(file_of("sf-gpi", "sf-gpi", vec![1, 2, 3]));
        assert!(e.contains("cannot load the model"), "{e}");
    }

    /// `slim` keeps an sf-gpi model in its compact form, which loads as the same alphabet,
    /// observations, policies and counts; a logic model is kept as it is.
    #[test]
    fn slim_keeps_a_successor_feature_model_compact() {
        let device = Device::flex();
        let env = world_of(&meta(), &TrainConfig::default()).unwrap();
        let mut ck = small_checkpoint();
        ck.header.kind = SfGpi::KIND.into();
        let mut m = SfModel::from_bytes(&sf_bytes(env.obs_dim())).unwrap();
        let (o, next) = (vec![0.5; env.obs_dim()], vec![0.25; env.obs_dim()]);
        m.experience(&o, 1, &[1.0, 0.0], &next, false).unwrap();
        m.experience(&next, 0, &[0.0, 1.0], &o, true).unwrap();
        ck.model = m.to_bytes();
        let slimmed = slim(&ck).unwrap();
        assert!(successor_compact::is_compact(&slimmed.model));
        let file = to_bytes(
            &AgentMeta {
                kind: SfGpi::KIND.into(),
                ..meta()
            },
            &slimmed,
        )
        .unwrap();
        let AgentModel::SfGpi(back) = load_bytes(&file, &device).unwrap().model else {
            panic!("an sf-gpi model expected")
        };
        assert_eq!(back.alphabet().rows(), m.alphabet().rows());
        assert_eq!(back.observations(), m.observations());
        assert_eq!(back.policy_specs(), m.policy_specs());
        for row in 0..m.n_observations() {
            for a in 0..m.n_actions() {
                assert_eq!(back.seen(row, a), m.seen(row, a));
            }
        }
        assert_eq!(
            slim(&small_checkpoint()).unwrap().model,
            small_checkpoint().model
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
