//! File output: atomic writes (temporary file in the same folder, then rename), run folders and
//! CSV tables.
//!
//! Nothing is ever left half-written: a crash or an error leaves either the old file or the new
//! one, never a truncated mix.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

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
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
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

/// A run folder: `config.json`, `metrics.csv`, `summary.json`, checkpoints and figures.
#[derive(Clone, Debug)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// Creates the folder (and parents) and records the run's full configuration in `config.json`.
    pub fn create<C: Serialize>(root: &Path, config: &C) -> io::Result<RunDir> {
        fs::create_dir_all(root)?;
        let dir = RunDir {
            root: root.to_path_buf(),
        };
        write_json(&dir.path("config.json"), config)?;
        Ok(dir)
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// A path inside the folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// Writes JSON inside the folder atomically.
    pub fn write_json<T: Serialize + ?Sized>(&self, name: &str, value: &T) -> io::Result<PathBuf> {
        let p = self.path(name);
        write_json(&p, value)?;
        Ok(p)
    }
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

    /// Writes the table atomically.
    pub fn write(&self, path: &Path) -> io::Result<()> {
        write_atomic(path, self.to_text().as_bytes())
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
    fn csv_quotes_commas_and_quotes() {
        let mut c = Csv::new(&["step", "spec"]);
        c.push(vec!["1".into(), "o1 | o2, \"x\"".into()]);
        assert_eq!(c.to_text(), "step,spec\n1,\"o1 | o2, \"\"x\"\"\"\n");
        let line = c.to_text().lines().nth(1).unwrap().to_string();
        assert_eq!(csv_cells(&line), ["1", "o1 | o2, \"x\""]);
    }
}
