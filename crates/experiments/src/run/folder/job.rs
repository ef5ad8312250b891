//! A job's folder in a run folder (`jobs/<job>/`, see [`super::JOBS`]) and its two files: its
//! saved state ([`super::JOB_STATE`]: the trainer's checkpoint with its replay buffers and the
//! evaluation rows so far, replaced atomically every `checkpoint_every` steps) and, once it
//! finished, its done marker ([`super::JOB_DONE`]: all its rows), so that `--resume`, `job` and
//! `merge` continue a killed run to the identical result: finished jobs are not redone,
//! unfinished ones continue from their last checkpoint.
//!
//! Both files: the 8 magic bytes `MORLJOB2`, the CRC-32C of everything after these 12 bytes
//! (little-endian `u32`), a little-endian `u64` length and that many bytes of text — first the
//! job's identity (`job <TAB> <its name> <TAB> config <TAB> <CRC-32C of its configuration's
//! JSON>`), then its rows (one per line, [`Durable`]) — then (in the saved state) the
//! checkpoint's own bytes. A file of another job, or of the same job in a run of another
//! configuration (copied by hand or by a script), is refused, naming both. Files of the first
//! format (`MORLJOB1`, no identity) are still read, unchecked, so older runs resume.

use std::path::{Path, PathBuf};

use agent::learn::checkpoint::Checkpoint;

use super::{JOB_DONE, JOB_STATE};
use crate::Failure;
use crate::files;
use crate::run::jobs::Durable;

const MAGIC: &[u8; 8] = b"MORLJOB2";
/// The first format, without the job's identity (read, never written).
const MAGIC_V1: &[u8; 8] = b"MORLJOB1";

/// Which job of which run a job file belongs to: the job's name and a checksum of the
/// configuration it runs under.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JobIdentity {
    name: String,
    config: String,
}

impl JobIdentity {
    /// The job `name` of a run whose configuration has the digest `config` ([`config_digest`]).
    pub fn new(name: &str, config: &str) -> JobIdentity {
        JobIdentity {
            name: name.to_string(),
            config: config.to_string(),
        }
    }

    fn line(&self) -> String {
        format!("job\t{}\tconfig\t{}", self.name, self.config)
    }

    fn parse(line: &str) -> Option<JobIdentity> {
        let mut f = line.split('\t');
        let (Some("job"), Some(name), Some("config"), Some(config), None) =
            (f.next(), f.next(), f.next(), f.next(), f.next())
        else {
            return None;
        };
        Some(JobIdentity {
            name: name.to_string(),
            config: config.to_string(),
        })
    }

    /// The refusal of a file of `found` read as one of `self`.
    fn check(&self, path: &Path, found: &JobIdentity) -> Result<(), Failure> {
        if found.name != self.name {
            return Err(Failure::input(format!(
                "error: {}: the saved state of another job (`{}`, not `{}`): it was copied from \
                 that job's folder; delete it to run this job again",
                path.display(),
                found.name,
                self.name
            )));
        }
        if found.config != self.config {
            return Err(Failure::input(format!(
                "error: {}: the saved state of job `{}` in a run of another configuration \
                 (configuration {}, this run's {}): it was copied from another run's folder; \
                 delete it to run this job again",
                path.display(),
                self.name,
                found.config,
                self.config
            )));
        }
        Ok(())
    }
}

/// The digest that names a run's configuration in its jobs' files: the CRC-32C of its JSON, in
/// hex.
pub fn config_digest<C: serde::Serialize + ?Sized>(config: &C) -> String {
    let json = serde_json::to_vec(config).unwrap_or_default();
    format!("{:08x}", crc32c::crc32c(&json))
}

/// Where one job keeps its state, and how often.
#[derive(Clone, Debug)]
pub struct JobDir {
    dir: PathBuf,
    every: usize,
    identity: JobIdentity,
}

/// The saved state of an unfinished job.
pub struct Saved<R> {
    /// The trainer's checkpoint (with replay buffers).
    pub checkpoint: Checkpoint,
    /// The evaluation rows up to the checkpoint's step.
    pub rows: Vec<R>,
}

impl JobDir {
    /// The folder `dir` of the job `identity` names, checkpointing every `every` steps (0: only
    /// the done marker is written); see [`super::RunDir::job`].
    pub(super) fn new(dir: PathBuf, identity: JobIdentity, every: usize) -> JobDir {
        JobDir {
            dir,
            every,
            identity,
        }
    }

    /// The steps in `(from, total)` at which to checkpoint.
    pub fn stops(&self, from: usize, total: usize) -> Vec<usize> {
        if self.every == 0 {
            return Vec::new();
        }
        (from / self.every + 1..)
            .map(|i| i * self.every)
            .take_while(|&s| s < total)
            .collect()
    }

    /// Whether `step` is one of the checkpoint steps.
    pub fn due(&self, step: usize) -> bool {
        self.every > 0 && step > 0 && step.is_multiple_of(self.every)
    }

    fn state_path(&self) -> PathBuf {
        self.dir.join(JOB_STATE)
    }

    fn done_path(&self) -> PathBuf {
        self.dir.join(JOB_DONE)
    }

    /// The rows of the job if it finished.
    ///
    /// # Errors
    /// An input error naming the file if it is unreadable, truncated or corrupt.
    pub fn done<R: Durable>(&self) -> Result<Option<Vec<R>>, Failure> {
        let path = self.done_path();
        let Some(bytes) = read_if_exists(&path)? else {
            return Ok(None);
        };
        let (rows, rest) = unpack(&path, &bytes, Some(&self.identity))?;
        if !rest.is_empty() {
            return Err(corrupt(&path, "trailing bytes after the rows"));
        }
        Ok(Some(rows))
    }

    /// The saved state of the job if it was checkpointed and has not finished.
    ///
    /// # Errors
    /// An input error naming the file if it is unreadable, truncated or corrupt.
    pub fn saved<R: Durable>(&self) -> Result<Option<Saved<R>>, Failure> {
        let path = self.state_path();
        let Some(bytes) = read_if_exists(&path)? else {
            return Ok(None);
        };
        let (rows, rest) = unpack(&path, &bytes, Some(&self.identity))?;
        let checkpoint = Checkpoint::from_bytes(rest)
            .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))?;
        Ok(Some(Saved { checkpoint, rows }))
    }

    /// Replaces the saved state atomically.
    ///
    /// # Errors
    /// An I/O failure naming the path.
    pub fn save<R: Durable>(&self, checkpoint: &Checkpoint, rows: &[R]) -> Result<(), Failure> {
        let body = checkpoint.to_bytes().map_err(Failure::from)?;
        write(&self.state_path(), &pack(&self.identity, rows, &body))
    }

    /// Marks the job finished with all its rows (atomically), then drops its saved state.
    ///
    /// # Errors
    /// An I/O failure naming the path.
    pub fn finish<R: Durable>(&self, rows: &[R]) -> Result<(), Failure> {
        write(&self.done_path(), &pack(&self.identity, rows, &[]))?;
        match std::fs::remove_file(self.state_path()) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Failure::other(format!(
                "cannot remove {}: {e}",
                self.state_path().display()
            ))),
            _ => Ok(()),
        }
    }
}

/// A row read only as a whole line: checks a job file without knowing its row type.
struct AnyRow;

impl Durable for AnyRow {
    fn encode(&self) -> String {
        String::new()
    }

    fn decode(_: &str) -> Option<Self> {
        Some(AnyRow)
    }
}

/// Whether the job kept in `dir` finished: its `done.bin` exists and is whole.
///
/// # Errors
/// An input error naming the file if it is unreadable, truncated or corrupt.
pub fn is_done(dir: &Path) -> Result<bool, Failure> {
    let path = dir.join(JOB_DONE);
    let Some(bytes) = read_if_exists(&path)? else {
        return Ok(false);
    };
    let (_, rest) = unpack::<AnyRow>(&path, &bytes, None)?;
    if !rest.is_empty() {
        return Err(corrupt(&path, "trailing bytes after the rows"));
    }
    Ok(true)
}

/// `name` with every character outside `[A-Za-z0-9._-]` replaced by `-` (a file name).
pub fn safe_name(name: &str) -> String {
    name.trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect()
}

fn read_if_exists(path: &Path) -> Result<Option<Vec<u8>>, Failure> {
    match std::fs::read(path) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(Failure::input(format!(
            "error: cannot read {}: {e}",
            path.display()
        ))),
    }
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    files::write_atomic(path, bytes)
        .map_err(|e| Failure::other(format!("cannot write {}: {e}", path.display())))
}

fn corrupt(path: &Path, why: &str) -> Failure {
    Failure::input(format!(
        "error: {}: corrupt job state ({why}); delete the file to redo that job",
        path.display()
    ))
}

fn pack<R: Durable>(identity: &JobIdentity, rows: &[R], tail: &[u8]) -> Vec<u8> {
    let text: String = std::iter::once(identity.line() + "\n")
        .chain(rows.iter().map(|r| r.encode() + "\n"))
        .collect();
    let mut body = Vec::with_capacity(8 + text.len() + tail.len());
    body.extend_from_slice(&(text.len() as u64).to_le_bytes());
    body.extend_from_slice(text.as_bytes());
    body.extend_from_slice(tail);
    let mut out = Vec::with_capacity(12 + body.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&crc32c::crc32c(&body).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// The rows and the bytes after them, the file's identity checked against `expected` (if
/// given; files of the first format have none to check).
fn unpack<'a, R: Durable>(
    path: &Path,
    bytes: &'a [u8],
    expected: Option<&JobIdentity>,
) -> Result<(Vec<R>, &'a [u8]), Failure> {
    if bytes.len() < 20 || (&bytes[..8] != MAGIC && &bytes[..8] != MAGIC_V1) {
        return Err(corrupt(path, "truncated or not a job file"));
    }
    let has_identity = &bytes[..8] == MAGIC;
    let crc = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    let body = &bytes[12..];
    if crc32c::crc32c(body) != crc {
        return Err(corrupt(path, "checksum mismatch"));
    }
    let n = u64::from_le_bytes(body[..8].try_into().expect("8 bytes"));
    let end = usize::try_from(n)
        .ok()
        .and_then(|n| n.checked_add(8))
        .filter(|&e| e <= body.len())
        .ok_or_else(|| corrupt(path, "truncated rows"))?;
    let text = std::str::from_utf8(&body[8..end]).map_err(|_| corrupt(path, "rows not UTF-8"))?;
    let mut lines = text.lines();
    if has_identity {
        let found = lines
            .next()
            .and_then(JobIdentity::parse)
            .ok_or_else(|| corrupt(path, "no job identity"))?;
        if let Some(expected) = expected {
            expected.check(path, &found)?;
        }
    }
    let rows = lines
        .enumerate()
        .map(|(i, l)| R::decode(l).ok_or_else(|| corrupt(path, &format!("bad row {}", i + 1))))
        .collect::<Result<Vec<R>, Failure>>()?;
    Ok((rows, &body[end..]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::results::metrics::Row;
    use crate::run::folder::RunDir;
    use agent::score::record::EvalRecord;

    fn rec(step: usize, x: f64) -> Row {
        Row {
            agent: "baseline".into(),
            seed: 7,
            rec: EvalRecord {
                step,
                spec: "o1 & !o2 | o3 >= .5".into(),
                sampled: f64::NAN,
                exact: x,
                normalised: x / 3.0,
                optimum: 1.0 / 3.0,
                random: -0.0,
            },
        }
    }

    #[test]
    fn a_job_file_holds_its_identity_its_rows_and_a_tail() {
        let rows = vec![rec(0, 0.1), rec(5000, 2.0 / 7.0)];
        let id = JobIdentity::new("curriculum s0", &config_digest(&[1, 2]));
        let bytes = pack(&id, &rows, b"tail");
        let (back, rest): (Vec<Row>, _) = unpack(Path::new("x"), &bytes, Some(&id)).unwrap();
        assert_eq!(rest, b"tail");
        for (a, b) in rows.iter().zip(&back) {
            assert_eq!(a.encode(), b.encode());
            assert_eq!(a.rec.exact.to_bits(), b.rec.exact.to_bits());
            assert!(b.rec.sampled.is_nan());
            assert_eq!(b.rec.random.to_bits(), (-0.0f64).to_bits());
        }
    }

    #[test]
    fn damaged_job_files_are_refused() {
        let id = JobIdentity::new("x", "c");
        let bytes = pack(&id, &[rec(0, 0.5)], &[]);
        for cut in [0, 5, 12, 19, bytes.len() - 1] {
            assert!(
                unpack::<Row>(Path::new("x"), &bytes[..cut], Some(&id)).is_err(),
                "{cut}"
            );
        }
        for i in 8..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(
                unpack::<Row>(Path::new("x"), &b, Some(&id)).is_err(),
                "flip at {i}"
            );
        }
    }

    #[test]
    fn checkpoint_stops_fall_on_multiples() {
        let run = RunDir::open(Path::new("/tmp"));
        let j = run.job("curriculum s0", "c", 3000);
        assert_eq!(j.stops(0, 10_000), vec![3000, 6000, 9000]);
        assert_eq!(j.stops(6000, 10_000), vec![9000]);
        assert_eq!(j.stops(0, 9000), vec![3000, 6000]);
        assert!(j.due(6000) && !j.due(0) && !j.due(6001));
        assert!(run.job("x", "c", 0).stops(0, 100).is_empty());
        assert!(j.dir.ends_with("jobs/curriculum-s0"));
    }

    #[test]
    fn a_done_marker_is_checked_whole() {
        let tmp = tempfile::tempdir().unwrap();
        let j = RunDir::open(tmp.path()).job("baselines 1 s0", "c", 0);
        assert!(!is_done(&j.dir).unwrap());
        j.finish(&[rec(0, 0.5)]).unwrap();
        assert!(is_done(&j.dir).unwrap());
        let p = j.done_path();
        let mut b = std::fs::read(&p).unwrap();
        b.push(0);
        std::fs::write(&p, &b).unwrap();
        assert!(matches!(is_done(&j.dir), Err(Failure::Input(m)) if m.contains("done.bin")));
    }

    #[test]
    fn a_file_of_another_job_or_configuration_is_refused_and_the_first_format_read() {
        let tmp = tempfile::tempdir().unwrap();
        let run = RunDir::open(tmp.path());
        let ours = config_digest(&serde_json::json!({"steps": 400}));
        let j = run.job("baselines 1 s0", &ours, 0);
        j.finish(&[rec(0, 0.5)]).unwrap();
        let marker = std::fs::read(j.done_path()).unwrap();
        let other_job = run.job("baselines 2 s0", &ours, 0);
        std::fs::create_dir_all(&other_job.dir).unwrap();
        std::fs::write(other_job.done_path(), &marker).unwrap();
        assert!(
            matches!(other_job.done::<Row>(), Err(Failure::Input(m)) if m.contains("another job (`baselines 1 s0`"))
        );
        let other_run = config_digest(&serde_json::json!({"steps": 600}));
        assert_ne!(other_run, ours);
        let moved = run.job("baselines 1 s0", &other_run, 0);
        assert!(
            matches!(moved.done::<Row>(), Err(Failure::Input(m)) if m.contains("another configuration"))
        );
        // A marker of the first format: no identity, read as it is.
        let text = rec(0, 0.5).encode() + "\n";
        let mut body = (text.len() as u64).to_le_bytes().to_vec();
        body.extend_from_slice(text.as_bytes());
        let mut v1 = MAGIC_V1.to_vec();
        v1.extend_from_slice(&crc32c::crc32c(&body).to_le_bytes());
        v1.extend_from_slice(&body);
        std::fs::write(j.done_path(), &v1).unwrap();
        let rows = j.done::<Row>().unwrap().unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].encode(), rec(0, 0.5).encode());
    }
}
