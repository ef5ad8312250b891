//! TensorBoard event files: a small writer of TensorFlow's record format (length, masked CRC-32C,
//! serialized `Event` protobuf, masked CRC-32C) holding scalar summaries, so a run's curves can be
//! watched live with `tensorboard --logdir <run folder>`. `metrics.csv` stays the source of truth;
//! these files are a view of the same numbers plus the training signals (loss, ε, …).
//!
//! Only the few protobuf fields a scalar event needs are encoded (`Event.wall_time` = 1,
//! `Event.step` = 2, `Event.file_version` = 3, `Event.summary` = 5; `Summary.value` = 1;
//! `Summary.Value.tag` = 1, `Summary.Value.simple_value` = 2), as TensorBoard's own
//! `event_pb2` defines them.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::Failure;

/// Appends scalar events to one `events.out.tfevents.*` file.
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

fn io_error(path: &Path, what: &str, e: std::io::Error) -> Failure {
    Failure::other(format!("cannot {what} {}: {e}", path.display()))
}

/// TensorFlow's CRC mask (`tensorflow/core/lib/hash/crc32c.h`): rotate right by 15, add a
/// constant.
fn masked_crc(data: &[u8]) -> u32 {
    let crc = crc32c::crc32c(data);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// A length-delimited field (wire type 2).
fn bytes_field(field: u32, data: &[u8], out: &mut Vec<u8>) {
    varint(u64::from(field << 3 | 2), out);
    varint(data.len() as u64, out);
    out.extend_from_slice(data);
}

/// An `Event` with its wall time, step and either a file version or one scalar summary.
fn event(wall_time: f64, step: i64, body: EventBody<'_>) -> Vec<u8> {
    let mut e = Vec::with_capacity(64);
    e.push(1 << 3 | 1); // wall_time: double (wire type 1)
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(2 << 3); // step: int64 (varint; a negative step is its two's complement)
    varint(step as u64, &mut e);
    match body {
        EventBody::FileVersion(v) => bytes_field(3, v.as_bytes(), &mut e),
        EventBody::Scalar(tag, value) => {
            let mut v = Vec::with_capacity(tag.len() + 8);
            bytes_field(1, tag.as_bytes(), &mut v);
            v.push(2 << 3 | 5); // simple_value: float (wire type 5)
            v.extend_from_slice(&value.to_le_bytes());
            let mut summary = Vec::with_capacity(v.len() + 2);
            bytes_field(1, &v, &mut summary);
            bytes_field(5, &summary, &mut e);
        }
    }
    e
}

enum EventBody<'a> {
    FileVersion(&'a str),
    Scalar(&'a str, f32),
}

/// One record of the TFRecord framing around `data`.
fn record(data: &[u8], out: &mut Vec<u8>) {
    let len = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
}

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

impl EventWriter {
    /// Creates `dir` (and its parents) and a new event file in it, starting with the
    /// `brain.Event:2` version record TensorBoard expects.
    ///
    /// # Errors
    /// An I/O failure naming the path.
    pub fn create(dir: &Path) -> Result<EventWriter, Failure> {
        std::fs::create_dir_all(dir).map_err(|e| io_error(dir, "create", e))?;
        let wall = now();
        // Unique within the process (the counter) and across processes (the pid).
        static FILES: AtomicUsize = AtomicUsize::new(0);
        let path = dir.join(format!(
            "events.out.tfevents.{}.morl-logic.{}.{}",
            wall as u64,
            std::process::id(),
            FILES.fetch_add(1, Ordering::Relaxed)
        ));
        let file = File::create(&path).map_err(|e| io_error(&path, "create", e))?;
        let mut w = EventWriter {
            path,
            out: BufWriter::new(file),
        };
        w.append(&event(wall, 0, EventBody::FileVersion("brain.Event:2")))?;
        Ok(w)
    }

    fn append(&mut self, data: &[u8]) -> Result<(), Failure> {
        let mut rec = Vec::with_capacity(data.len() + 16);
        record(data, &mut rec);
        self.out
            .write_all(&rec)
            .map_err(|e| io_error(&self.path, "write", e))
    }

    /// Appends one scalar (buffered; see [`EventWriter::flush`]). Non-finite values are skipped.
    ///
    /// # Errors
    /// An I/O failure naming the path.
    pub fn scalar(&mut self, tag: &str, step: usize, value: f64) -> Result<(), Failure> {
        if !value.is_finite() {
            return Ok(());
        }
        let step = i64::try_from(step).unwrap_or(i64::MAX);
        self.append(&event(now(), step, EventBody::Scalar(tag, value as f32)))
    }

    /// Writes the buffered events to the file, so a running TensorBoard sees them.
    ///
    /// # Errors
    /// An I/O failure naming the path.
    pub fn flush(&mut self) -> Result<(), Failure> {
        self.out
            .flush()
            .map_err(|e| io_error(&self.path, "write", e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads the records back, checking both CRCs of each, and decodes the scalar events as
    /// `(step, tag, value)`.
    fn read_scalars(bytes: &[u8]) -> (String, Vec<(i64, String, f32)>) {
        let mut at = 0;
        let mut version = String::new();
        let mut out = Vec::new();
        while at < bytes.len() {
            let len_bytes = &bytes[at..at + 8];
            let len = u64::from_le_bytes(len_bytes.try_into().unwrap()) as usize;
            let crc = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().unwrap());
            assert_eq!(crc, masked_crc(len_bytes));
            let data = &bytes[at + 12..at + 12 + len];
            let crc = u32::from_le_bytes(bytes[at + 12 + len..at + 16 + len].try_into().unwrap());
            assert_eq!(crc, masked_crc(data));
            at += 16 + len;
            // Decode: wall_time, step, then field 3 or 5.
            assert_eq!(data[0], 0x09);
            let mut i = 9;
            assert_eq!(data[i], 0x10);
            i += 1;
            let (mut step, mut shift) = (0u64, 0);
            loop {
                let b = data[i];
                i += 1;
                step |= u64::from(b & 0x7f) << shift;
                shift += 7;
                if b < 0x80 {
                    break;
                }
            }
            let field = data[i] >> 3;
            let body = &data[i + 2..];
            if field == 3 {
                version = String::from_utf8(body.to_vec()).unwrap();
                continue;
            }
            assert_eq!(field, 5);
            // summary { value { tag, simple_value } }
            assert_eq!(body[0], 0x0a);
            let v = &body[2..];
            assert_eq!(v[0], 0x0a);
            let tag_len = v[1] as usize;
            let tag = String::from_utf8(v[2..2 + tag_len].to_vec()).unwrap();
            assert_eq!(v[2 + tag_len], 0x15);
            let value = f32::from_le_bytes(v[3 + tag_len..7 + tag_len].try_into().unwrap());
            out.push((step as i64, tag, value));
        }
        (version, out)
    }

    #[test]
    fn records_round_trip_with_valid_crcs() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("events/curriculum");
        let mut w = EventWriter::create(&dir).unwrap();
        w.scalar("losses/td_loss", 250, 0.125).unwrap();
        w.scalar("eval/normalised_mean", 300_000, 0.9).unwrap();
        w.scalar("charts/epsilon", 1, f64::NAN).unwrap();
        w.flush().unwrap();
        let name = w.path.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with("events.out.tfevents."), "{name}");
        let (version, scalars) = read_scalars(&std::fs::read(&w.path).unwrap());
        assert_eq!(version, "brain.Event:2");
        assert_eq!(
            scalars,
            vec![
                (250, "losses/td_loss".to_string(), 0.125),
                (300_000, "eval/normalised_mean".to_string(), 0.9),
            ]
        );
    }

    #[test]
    fn crc32c_and_varints_are_the_standard_ones() {
        // The CRC-32C check value of "123456789" (RFC 3720); protobuf's varint of 300.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        let mut v = Vec::new();
        varint(300, &mut v);
        assert_eq!(v, [0xac, 0x02]);
    }
}
