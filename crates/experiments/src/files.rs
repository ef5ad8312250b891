//! File output: atomic writes (temporary file in the same folder, then rename), I/O errors that
//! name the path, and CSV tables.
//!
//! Nothing is ever left half-written: a crash or an error leaves either the old file or the new
//! one, never a truncated mix.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::Failure;

/// An I/O error that names the path and the cause (an input error for a file the user gave that
/// cannot be read, otherwise a failure of this machine).
pub fn io_failure(action: &str, path: &Path, e: &io::Error) -> Failure {
    Failure::other(format!("cannot {action} {}: {}", path.display(), cause(e)))
}

/// The cause of an I/O error in words, without Rust's "(os error N)" suffix.
pub fn cause(e: &io::Error) -> String {
    let text = e.to_string();
    match text.find(" (os error ") {
        Some(i) => text[..i].to_string(),
        None => text,
    }
}

/// The text of a file the user pointed at; a failure is an input error naming the path and the
/// cause.
pub fn read_text(path: &Path) -> Result<String, Failure> {
    read_text_of("", path)
}

/// [`read_text`] of a file the error calls `what` (`cannot read config <path>`; `""`: the path
/// alone).
pub fn read_text_of(what: &str, path: &Path) -> Result<String, Failure> {
    fs::read_to_string(path).map_err(|e| {
        let what = if what.is_empty() {
            String::new()
        } else {
            format!("{what} ")
        };
        Failure::input(format!(
            "error: cannot read {what}{}: {}",
            path.display(),
            cause(&e)
        ))
    })
}

/// Writes `bytes` to `path` atomically; an error names the path and the cause.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    write_atomic(path, bytes).map_err(|e| {
        // "File exists" from creating the folder means a file stands where a folder is needed.
        if let Some(file) = path.ancestors().skip(1).find(|a| a.is_file()) {
            return Failure::other(format!(
                "cannot write {}: {} is a file, not a folder",
                path.display(),
                file.display()
            ));
        }
        io_failure("write", path, &e)
    })
}

/// Writes `bytes` to `path` atomically: a sibling temporary file, fsync, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    fs::create_dir_all(&dir)?;
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "path has no file name"))?
        .to_string_lossy()
        .into_owned();
    // Unique across threads (the counter), processes (the pid) and hosts sharing a folder (the
    // clock), so two copies of one cluster job never write the same temporary file.
    static TEMPS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let tmp = dir.join(format!(
        ".{name}.{}-{nanos:x}-{}.tmp",
        std::process::id(),
        TEMPS.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Writes a value as pretty JSON, atomically.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> io::Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(io::Error::other)?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// A CSV table built in memory and written atomically (rewritten whole on each flush, so the
/// file on disk is always complete).
#[derive(Clone, Debug)]
pub struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Csv {
    /// A table with these column names.
    pub fn new(header: &[&str]) -> Csv {
        Csv {
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row (must have as many cells as the header).
    pub fn push(&mut self, row: Vec<String>) {
        debug_assert_eq!(row.len(), self.header.len());
        self.rows.push(row);
    }

    /// The CSV text (RFC 4180 quoting where needed).
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let line = |cells: &[String], s: &mut String| {
            let quoted: Vec<String> = cells.iter().map(|c| quote(c)).collect();
            s.push_str(&quoted.join(","));
            s.push('\n');
        };
        line(&self.header, &mut s);
        for r in &self.rows {
            line(r, &mut s);
        }
        s
    }

    /// Writes the table atomically; an error names the file.
    pub fn write(&self, path: &Path) -> Result<(), Failure> {
        write_file(path, self.to_text().as_bytes())
    }
}

fn quote(cell: &str) -> String {
    if cell.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", cell.replace('"', "\"\""))
    } else {
        cell.to_string()
    }
}

/// The cells of one line of CSV text written by [`Csv`] (the inverse of its quoting).
pub fn csv_cells(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Formats a float for CSV with enough digits to be exact-reproducible and readable.
pub fn f(v: f64) -> String {
    format!("{v:.6}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn io_errors_name_the_path_and_the_cause() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("plain");
        fs::write(&file, "x").unwrap();
        let inside = file.join("a.json");
        let Err(Failure::Other(m)) = write_file(&inside, b"{}") else {
            panic!("writing under a file fails")
        };
        assert!(m.contains(inside.to_str().unwrap()), "{m}");
        assert!(m.contains("is a file, not a folder"), "{m}");
        let e = io::Error::from_raw_os_error(13);
        let Failure::Other(m) = io_failure("write", &inside, &e) else {
            panic!("an I/O failure is not an input error")
        };
        assert!(m.ends_with("a.json: Permission denied"), "{m}");
    }

    #[test]
    fn csv_quotes_commas_and_quotes() {
        let mut c = Csv::new(&["step", "spec"]);
        c.push(vec!["1".into(), "o1 | o2, \"x\"".into()]);
        assert_eq!(c.to_text(), "step,spec\n1,\"o1 | o2, \"\"x\"\"\"\n");
        let line = c.to_text().lines().nth(1).unwrap().to_string();
        assert_eq!(csv_cells(&line), ["1", "o1 | o2, \"x\""]);
    }
}
