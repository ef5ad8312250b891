//! Checkpoints as one byte blob: model and optimiser records, step counters, RNG state, configuration,
//! and (optionally) the replay buffer and the running episode, so that training resumes identically.
//!
//! No file I/O here: the `experiments` binary writes the blob atomically (temporary file + rename).
//!
//! Format v4 (little endian): the magic `MORLCKPT`, a `u32` version (4), a `u64` body length, the
//! body, then a `u32` CRC-32 (IEEE) of every byte before it. The body is a sequence of sections,
//! each a `u64` length and its bytes: the JSON header ([`CheckpointHeader`]), the online model
//! record, the target model record, the optimiser record, the replay buffers (empty when not saved:
//! else a `u64` count and each buffer as a section), and the cached encodings ([`CachedEncodings`]).
//! A short file is refused as "truncated", a checksum mismatch as "corrupt", bytes past the
//! checksum as trailing bytes. Versions 1 to 3 are refused with a message naming their version:
//! v3 (the v4 body with no length or checksum) could be parsed, but a bit flip in its weights
//! would load silently, which is the failure the checksum exists to prevent.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::learn::replay::Replay;
use crate::{Error, Result};

const MAGIC: &[u8; 8] = b"MORLCKPT";
/// The format version written and read.
pub const VERSION: u32 = 4;
/// Magic, version and body length.
const PREAMBLE: usize = 8 + 4 + 8;
/// The trailing CRC-32.
const CRC_LEN: usize = 4;

/// The exact position of a ChaCha8 stream (seed, stream id, word position).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// The 32-byte seed.
    pub seed: [u8; 32],
    /// The stream id.
    pub stream: u64,
    /// The word position inside the stream (as a decimal string: JSON has no u128).
    pub word_pos: String,
}

impl RngState {
    /// Captures the state of a generator.
    pub fn capture(rng: &ChaCha8Rng) -> Self {
        Self {
            seed: rng.get_seed(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    /// Rebuilds the generator at exactly the captured position.
    pub fn restore(&self) -> Result<ChaCha8Rng> {
        use rand::SeedableRng;
        let pos: u128 = self
            .word_pos
            .parse()
            .map_err(|_| Error::Checkpoint("bad RNG word position".into()))?;
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(pos);
        Ok(rng)
    }
}

/// The episode running when a checkpoint was taken: replaying its actions from its seed restores the
/// environment exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeState {
    /// Seed the environment was reset with.
    pub seed: u64,
    /// Actions taken so far in the episode.
    pub actions: Vec<usize>,
    /// Index of the episode's specification in the training set (0 for a single-spec trainer,
    /// the network's index for batched baselines).
    pub spec: usize,
    /// Weight vector of the episode (linear agent only).
    pub weights: Vec<f32>,
    /// Score accumulated so far.
    pub score: f64,
}

/// What a checkpoint keeps of each actor (environment copy) of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActorState {
    /// Episodes finished.
    pub episodes: usize,
    /// Last finished episode's score.
    pub last_score: Option<f64>,
    /// The running episode, if any.
    pub episode: Option<EpisodeState>,
}

/// Everything but the large records.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointHeader {
    /// Which conditioning wrote it: `"logic"`, `"linear"`, `"dqn"` or `"baselines"`.
    pub kind: String,
    /// The run's [`crate::learn::config::TrainConfig`] as JSON.
    pub config_json: String,
    /// Environment steps done (per actor).
    pub step: usize,
    /// Gradient updates done.
    pub updates: usize,
    /// The trainer's random stream.
    pub rng: RngState,
    /// Each actor's counters and running episode.
    pub actors: Vec<ActorState>,
    /// Last training loss.
    pub last_loss: Option<f32>,
    /// Sampling weights of the training specifications by index, when the run samples them by
    /// TD error (`crate::learn::priority`); absent otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub spec_weights: Vec<u64>,
}

/// A training checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Counters, RNG, configuration and running episode.
    pub header: CheckpointHeader,
    /// Online model record bytes (Burn `into_record().into_bytes()`).
    pub model: Vec<u8>,
    /// Target model record bytes (may be empty: then the target is the online model).
    pub target: Vec<u8>,
    /// Optimiser record bytes (may be empty: a fresh optimiser).
    pub optimizer: Vec<u8>,
    /// The replay buffers (one per actor), if saved.
    pub replays: Option<Vec<Replay>>,
    /// Encodings the trainer had cached (logic agent; empty for the others).
    pub encodings: CachedEncodings,
}

/// Encodings a logic-agent run keeps between steps, saved as they are so that a resumed run is bit
/// for bit the uninterrupted one.
///
/// Recomputing them after a resume would not do: a target encoding computed in a different batch
/// of specs can differ in its last bits (matmul kernels block rows by batch size), and the running
/// episode's encoding was computed by the model of an earlier update.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CachedEncodings {
    /// Target-network encodings by token sequence, sorted by tokens.
    pub target: Vec<(Vec<u32>, Vec<f32>)>,
    /// The running episode's encoding by the acting network, if it has been computed.
    pub episode: Option<Vec<f32>>,
}

fn put_u32s(out: &mut Vec<u8>, values: impl ExactSizeIterator<Item = u32>) {
    out.extend_from_slice(&(values.len() as u64).to_le_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

fn take_u32s(bytes: &mut &[u8]) -> Result<Vec<u32>> {
    let n = take_len(bytes)?;
    if bytes.len() / 4 < n {
        return Err(Error::Checkpoint("truncated encoding cache".into()));
    }
    let (a, b) = bytes.split_at(4 * n);
    *bytes = b;
    Ok(a.chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect())
}

fn take_len(bytes: &mut &[u8]) -> Result<usize> {
    if bytes.len() < 8 {
        return Err(Error::Checkpoint("truncated encoding cache".into()));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
    *bytes = &bytes[8..];
    usize::try_from(n).map_err(|_| Error::Checkpoint("encoding cache too large".into()))
}

impl CachedEncodings {
    /// Binary form: entry count, then per entry its tokens and its values (`f32` bits), then the
    /// episode encoding (an empty list when there is none). Lists are a `u64` count and `u32`s.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(&(self.target.len() as u64).to_le_bytes());
        for (tokens, row) in &self.target {
            put_u32s(&mut out, tokens.iter().copied());
            put_u32s(&mut out, row.iter().map(|x| x.to_bits()));
        }
        let episode = self.episode.as_deref().unwrap_or(&[]);
        put_u32s(&mut out, episode.iter().map(|x| x.to_bits()));
        out
    }

    /// Reads [`Self::to_bytes`]; an empty slice is "nothing cached".
    pub fn from_bytes(mut bytes: &[u8]) -> Result<Self> {
        if bytes.is_empty() {
            return Ok(Self::default());
        }
        let floats = |v: Vec<u32>| v.into_iter().map(f32::from_bits).collect::<Vec<f32>>();
        let n = take_len(&mut bytes)?;
        let mut target = Vec::with_capacity(n.min(1 << 16));
        for _ in 0..n {
            let tokens = take_u32s(&mut bytes)?;
            target.push((tokens, floats(take_u32s(&mut bytes)?)));
        }
        let episode = floats(take_u32s(&mut bytes)?);
        if !bytes.is_empty() {
            return Err(Error::Checkpoint(
                "trailing bytes after the encoding cache".into(),
            ));
        }
        Ok(Self {
            target,
            episode: (!episode.is_empty()).then_some(episode),
        })
    }
}

fn put(out: &mut Vec<u8>, bytes: &[u8]) {
    out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    out.extend_from_slice(bytes);
}

fn take<'a>(bytes: &mut &'a [u8]) -> Result<&'a [u8]> {
    if bytes.len() < 8 {
        return Err(Error::Checkpoint("truncated section length".into()));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let rest = &bytes[8..];
    if rest.len() < n {
        return Err(Error::Checkpoint("truncated section".into()));
    }
    let (a, b) = rest.split_at(n);
    *bytes = b;
    Ok(a)
}

impl Checkpoint {
    /// The checkpoint as one byte blob.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let header =
            serde_json::to_vec(&self.header).map_err(|e| Error::Checkpoint(e.to_string()))?;
        let mut replay = Vec::new();
        if let Some(rs) = &self.replays {
            replay.extend_from_slice(&(rs.len() as u64).to_le_bytes());
            for r in rs {
                put(&mut replay, &r.to_bytes());
            }
        }
        let mut body = Vec::with_capacity(
            64 + header.len() + self.model.len() * 2 + self.optimizer.len() + replay.len(),
        );
        put(&mut body, &header);
        put(&mut body, &self.model);
        put(&mut body, &self.target);
        put(&mut body, &self.optimizer);
        put(&mut body, &replay);
        put(&mut body, &self.encodings.to_bytes());
        let mut out = Vec::with_capacity(PREAMBLE + body.len() + CRC_LEN);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&body);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        Ok(out)
    }

    /// Checks the framing of a blob (magic, version, length, checksum) and returns its body.
    fn verified_body(bytes: &[u8]) -> Result<&[u8]> {
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            if bytes.len() < 12 && MAGIC.starts_with(&bytes[..bytes.len().min(8)]) {
                return Err(Error::Checkpoint(format!(
                    "truncated: {} bytes, shorter than the header",
                    bytes.len()
                )));
            }
            return Err(Error::Checkpoint("not a checkpoint (bad magic)".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != VERSION {
            let why = if version < VERSION {
                "an older format without a checksum, which cannot be verified"
            } else {
                "a newer format"
            };
            return Err(Error::Checkpoint(format!(
                "checkpoint format v{version} ({why}); this build reads format v{VERSION} only \
                 (retrain, or use the build that wrote it)"
            )));
        }
        if bytes.len() < PREAMBLE + CRC_LEN {
            return Err(Error::Checkpoint(format!(
                "truncated: {} bytes, shorter than the format v{VERSION} framing",
                bytes.len()
            )));
        }
        let declared = u64::from_le_bytes(bytes[12..PREAMBLE].try_into().expect("8 bytes"));
        let available = (bytes.len() - PREAMBLE - CRC_LEN) as u64;
        if declared > available {
            return Err(Error::Checkpoint(format!(
                "truncated: the body should be {declared} bytes, the file holds {available} \
                 (or the length field is corrupt)"
            )));
        }
        let end = PREAMBLE + declared as usize;
        let stored = u32::from_le_bytes(bytes[end..end + CRC_LEN].try_into().expect("4 bytes"));
        let actual = crc32fast::hash(&bytes[..end]);
        if declared < available {
            // A checksum that matches with bytes after it: the file was appended to.
            return Err(Error::Checkpoint(if stored == actual {
                format!("{} trailing bytes after the checksum", available - declared)
            } else {
                "corrupt: the length field or the checksum does not match the content".into()
            }));
        }
        if stored != actual {
            return Err(Error::Checkpoint(format!(
                "corrupt: checksum mismatch (stored {stored:08x}, content {actual:08x})"
            )));
        }
        Ok(&bytes[PREAMBLE..end])
    }

    /// Reads a blob written by [`Checkpoint::to_bytes`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Checkpoint> {
        let mut rest = Self::verified_body(bytes)?;
        let header: CheckpointHeader = serde_json::from_slice(take(&mut rest)?)
            .map_err(|e| Error::Checkpoint(e.to_string()))?;
        let model = take(&mut rest)?.to_vec();
        let target = take(&mut rest)?.to_vec();
        let optimizer = take(&mut rest)?.to_vec();
        let mut replay_bytes = take(&mut rest)?;
        let replays = if replay_bytes.is_empty() {
            None
        } else {
            let n = take_len(&mut replay_bytes)?;
            let mut rs = Vec::with_capacity(n.min(1024));
            for _ in 0..n {
                rs.push(Replay::from_bytes(take(&mut replay_bytes)?)?);
            }
            if !replay_bytes.is_empty() {
                return Err(Error::Checkpoint(
                    "trailing bytes after the replay buffers".into(),
                ));
            }
            Some(rs)
        };
        let encodings = CachedEncodings::from_bytes(take(&mut rest)?)?;
        if !rest.is_empty() {
            return Err(Error::Checkpoint(
                "trailing bytes after the last section".into(),
            ));
        }
        Ok(Checkpoint {
            header,
            model,
            target,
            optimizer,
            replays,
            encodings,
        })
    }

    /// The configuration stored in the checkpoint.
    pub fn config(&self) -> Result<crate::learn::config::TrainConfig> {
        crate::learn::config::TrainConfig::from_json(&self.header.config_json)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A buffer of `capacity` after `steps` transitions `[t, 1] → [t + 1, 1]` (action `t % 4`,
    /// reward vector `reward(t)`, truncated where `cut(t)`).
    fn replay(
        capacity: usize,
        steps: usize,
        reward: impl Fn(usize) -> Vec<f32>,
        cut: impl Fn(usize) -> bool,
    ) -> Replay {
        let mut replay = Replay::new(capacity, 2, reward(0).len());
        for t in 0..steps {
            let (s, n) = ([t as f32, 1.0], [(t + 1) as f32, 1.0]);
            replay.push(&s, t % 4, &n, &reward(t), false, cut(t));
        }
        replay
    }

    #[test]
    fn rng_state_restores_exactly() {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        for _ in 0..17 {
            rng.next_u32();
        }
        let st = RngState::capture(&rng);
        let mut back = st.restore().unwrap();
        for _ in 0..100 {
            assert_eq!(rng.next_u64(), back.next_u64());
        }
    }

    #[test]
    fn blob_round_trips_and_rejects_garbage() {
        let replay = replay(8, 11, |t| vec![0.1, 0.2, t as f32], |t| t % 5 == 4);
        let ck = Checkpoint {
            header: CheckpointHeader {
                kind: "logic".into(),
                config_json: crate::learn::config::TrainConfig::default().to_json(),
                step: 123,
                updates: 20,
                rng: RngState::capture(&ChaCha8Rng::seed_from_u64(1)),
                actors: vec![
                    ActorState {
                        episodes: 4,
                        last_score: None,
                        episode: Some(EpisodeState {
                            seed: 9,
                            actions: vec![1, 2, 3],
                            spec: 5,
                            weights: vec![],
                            score: 1.5,
                        }),
                    },
                    ActorState {
                        episodes: 3,
                        last_score: Some(2.0),
                        episode: None,
                    },
                ],
                last_loss: Some(0.25),
                spec_weights: vec![3, 1 << 20, 7],
            },
            model: vec![1, 2, 3],
            target: vec![],
            optimizer: vec![9; 100],
            replays: Some(vec![replay.clone(), replay]),
            encodings: CachedEncodings {
                target: vec![
                    (vec![3, 1, 4], vec![0.5, -1.25e-7]),
                    (vec![], vec![f32::MAX]),
                ],
                episode: Some(vec![1.0, f32::MIN_POSITIVE, -0.0]),
            },
        };
        let bytes = ck.to_bytes().unwrap();
        let back = Checkpoint::from_bytes(&bytes).unwrap();
        assert_eq!(back, ck);
        assert_eq!(
            back.config().unwrap(),
            crate::learn::config::TrainConfig::default()
        );
        assert!(Checkpoint::from_bytes(b"nonsense").is_err());
        assert!(Checkpoint::from_bytes(&bytes[..bytes.len() - 3]).is_err());
        let no_cache = Checkpoint {
            encodings: CachedEncodings::default(),
            ..ck
        };
        let back = Checkpoint::from_bytes(&no_cache.to_bytes().unwrap()).unwrap();
        assert_eq!(back, no_cache);
    }

    /// A small checkpoint with every section filled.
    pub(crate) fn small_checkpoint() -> Checkpoint {
        let replay = replay(4, 5, |t| vec![0.5, t as f32], |t| t % 3 == 2);
        Checkpoint {
            header: CheckpointHeader {
                kind: "dqn".into(),
                config_json: crate::learn::config::TrainConfig::default().to_json(),
                step: 1,
                updates: 0,
                rng: RngState::capture(&ChaCha8Rng::seed_from_u64(2)),
                actors: vec![],
                last_loss: None,
                spec_weights: vec![],
            },
            model: (0..64).collect(),
            target: vec![],
            optimizer: vec![3; 16],
            replays: Some(vec![replay]),
            encodings: CachedEncodings {
                target: vec![(vec![1, 2], vec![0.5])],
                episode: None,
            },
        }
    }

    #[test]
    fn older_formats_and_trailing_bytes_are_refused_by_name() {
        for old in [2u32, 3] {
            let mut blob = Vec::new();
            blob.extend_from_slice(MAGIC);
            blob.extend_from_slice(&old.to_le_bytes());
            put(&mut blob, b"{}");
            let e = Checkpoint::from_bytes(&blob).unwrap_err().to_string();
            assert!(
                e.contains(&format!("format v{old}")) && e.contains("format v4"),
                "{e}"
            );
        }
        let ck = small_checkpoint();
        let mut bytes = ck.to_bytes().unwrap();
        assert_eq!(Checkpoint::from_bytes(&bytes).unwrap(), ck);
        bytes.push(0);
        let e = Checkpoint::from_bytes(&bytes).unwrap_err().to_string();
        assert!(e.contains("trailing bytes"), "{e}");
    }

    #[test]
    fn corruption_is_refused_by_name() {
        let ck = small_checkpoint();
        let bytes = ck.to_bytes().unwrap();
        let msg = |b: &[u8]| Checkpoint::from_bytes(b).unwrap_err().to_string();
        // 16 bytes of 0xFF in the middle.
        let mut ff = bytes.clone();
        let mid = bytes.len() / 2;
        ff[mid..mid + 16].fill(0xFF);
        assert!(msg(&ff).contains("corrupt"), "{}", msg(&ff));
        // One bit of the model record.
        let model_at = bytes
            .windows(64)
            .position(|w| w == ck.model.as_slice())
            .unwrap();
        let mut flip = bytes.clone();
        flip[model_at + 10] ^= 0x08;
        assert!(msg(&flip).contains("corrupt"), "{}", msg(&flip));
        // An edited step count, same length.
        let at = bytes.windows(9).position(|w| w == b"\"step\":1,").unwrap();
        let mut edited = bytes.clone();
        edited[at + 7] = b'9';
        assert!(msg(&edited).contains("corrupt"), "{}", msg(&edited));
        // Cut short, anywhere.
        for cut in [0, 5, 11, 12, 23, bytes.len() / 2, bytes.len() - 1] {
            let m = msg(&bytes[..cut]);
            assert!(m.contains("truncated") || cut == 0, "cut at {cut}: {m}");
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// Any truncation or bit flip of a checkpoint is an error, never a panic.
        #[test]
        fn truncations_and_flips_are_errors(cut in 0.0f64..1.0, at in 0.0f64..1.0, bit in 0u8..8, flips in 1usize..4) {
            let bytes = small_checkpoint().to_bytes().unwrap();
            let n = ((bytes.len() as f64) * cut) as usize;
            proptest::prop_assert!(Checkpoint::from_bytes(&bytes[..n]).is_err());
            let mut bad = bytes.clone();
            let i = ((bytes.len() as f64) * at) as usize;
            for k in 0..flips {
                bad[(i + 7 * k) % bytes.len()] ^= 1 << bit;
            }
            proptest::prop_assert!(Checkpoint::from_bytes(&bad).is_err());
            let mut longer = bytes.clone();
            longer.insert(i, bytes[i]);
            proptest::prop_assert!(Checkpoint::from_bytes(&longer).is_err());
        }
    }
}
