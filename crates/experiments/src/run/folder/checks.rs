//! When a run folder is accepted, and the content hashes those checks compare: `--resume`
//! continues only a run of the same experiment and configuration that has not finished; `job`
//! and `merge` run only in a planned run folder whose record names their experiment and this
//! build's backend and whose `jobs.jsonl` lists the jobs its configuration has now; `merge` only
//! once every job's done marker is there. (Each job's own files are checked against its identity
//! by [`super::JobDir`].)

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{CONFIG, Claim, JOBS_JSONL, RunDir, SUMMARY, is_finished, job};
use crate::Failure;
use crate::files;
use crate::run::plan::PlannedJob;
use crate::run::settings::ExperimentConfig;

impl Claim {
    /// With `--resume`: the run recorded in the folder's `config.json` (if any) must be of
    /// `experiment` with the same configuration (otherwise an input error names the differing
    /// fields), and must not have finished (then there is nothing to resume).
    pub fn check_resume<C: Serialize>(&self, experiment: &str, config: &C) -> Result<(), Failure> {
        check_resumable(&self.root, experiment, config)?;
        if is_finished(&self.root) {
            return Err(Failure::Finished(format!(
                "the run in {} is finished (its {SUMMARY} is there): nothing to resume, nothing \
                 written",
                self.root.display()
            )));
        }
        Ok(())
    }
}

/// The run recorded in `out/config.json` (if any) must be the same experiment with the same
/// configuration; otherwise an input error names the differing fields.
fn check_resumable<C: Serialize>(out: &Path, name: &str, config: &C) -> Result<(), Failure> {
    let path = out.join(CONFIG);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(Failure::input(format!(
                "error: cannot read {}: {e}",
                path.display()
            )));
        }
    };
    let old: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))?;
    let new = serde_json::to_value(config).map_err(Failure::other)?;
    let was = old["experiment"].as_str().unwrap_or("?");
    if was != name {
        return Err(Failure::input(format!(
            "error: --resume: {} holds a `{was}` run, not `{name}`",
            out.display()
        )));
    }
    let mut diffs = Vec::new();
    differing_fields(&old["config"], &new, "", &mut diffs);
    if !diffs.is_empty() {
        return Err(Failure::input(format!(
            "error: --resume: the run in {} has another configuration (differing: {}); resume it with the same flags and --config, or choose another --out",
            out.display(),
            diffs.join(", ")
        )));
    }
    Ok(())
}

/// The dotted paths at which two JSON values differ.
fn differing_fields(a: &serde_json::Value, b: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => differing_fields(p, q, &path, out),
                    _ => out.push(path),
                }
            }
        }
        _ if a != b => out.push(if at.is_empty() {
            "config".into()
        } else {
            at.into()
        }),
        _ => {}
    }
}

/// One line of `jobs.jsonl`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobLine {
    /// Its index (`--index`, the array task id, the completion index).
    pub index: usize,
    /// A content hash of the experiment, its configuration and the job's name ([`content_id`]).
    pub id: String,
    /// The job's name.
    pub name: String,
    /// Its state folder relative to the run folder.
    pub dir: String,
    /// The command line that runs it (for a POSIX shell).
    pub command: String,
}

/// 64-bit FNV-1a: a small, fixed (platform- and version-independent) content hash.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The content hash of a run's configuration (its JSON, [`config_json`]; `job` is `None`) or of
/// one of its jobs.
pub fn content_id(experiment: &str, config: &str, job: Option<&str>) -> String {
    let text = format!("{experiment}\n{config}\n{}", job.unwrap_or(""));
    format!("{:016x}", fnv1a(text.as_bytes()))
}

/// A configuration's JSON, as [`content_id`] hashes it.
pub fn config_json<C: Serialize>(config: &C) -> Result<String, Failure> {
    serde_json::to_string(config).map_err(Failure::other)
}

/// A planned run's `config.json`, of the experiment that runs its stage (see
/// [`RunDir::planned`]).
pub struct PlannedRecord {
    path: PathBuf,
    record: serde_json::Value,
}

impl PlannedRecord {
    /// The configuration recorded, refused if the run was planned with a backend other than
    /// `backend` (this executable's) or if it is not a valid configuration of `C`.
    pub fn config<C: ExperimentConfig>(&self, backend: &str) -> Result<C, Failure> {
        let path = &self.path;
        if let Some(b) = self.record["backend"].as_str()
            && b != backend
        {
            return Err(Failure::input(format!(
                "error: {}: the run was planned with the {b} backend, but this executable uses {backend}: \
                 run its jobs with the same build",
                path.display()
            )));
        }
        let config: C = serde_json::from_value(self.record["config"].clone())
            .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))?;
        config.validate().map_err(|e| {
            Failure::input(format!(
                "error: {}: invalid {} configuration: {e}",
                path.display(),
                C::NAME
            ))
        })?;
        Ok(config)
    }
}

impl RunDir {
    /// The run record in `config.json`, as JSON; an input error names the folder if there is
    /// none, or the file if it is not JSON.
    fn record(&self) -> Result<serde_json::Value, Failure> {
        let path = self.path(CONFIG);
        if !path.is_file() {
            return Err(Failure::input(format!(
                "error: {} is not a planned run folder (no {CONFIG}); write one with \
                 `experiments plan <experiment> … --out {}`",
                self.root.display(),
                self.root.display()
            )));
        }
        let text = files::read_text(&path)?;
        serde_json::from_str(&text)
            .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))
    }

    /// The experiment recorded in the folder's `config.json`.
    ///
    /// # Errors
    /// An input error naming the folder if it has no readable run record.
    pub fn experiment(&self) -> Result<String, Failure> {
        let record = self.record()?;
        record["experiment"]
            .as_str()
            .map(str::to_string)
            .ok_or_else(|| {
                Failure::input(format!(
                    "error: {}: no experiment recorded",
                    self.path(CONFIG).display()
                ))
            })
    }

    /// The record of the planned run of `experiment` in the folder, refused if it records
    /// another experiment; [`PlannedRecord::config`] then checks its backend and configuration.
    pub fn planned(&self, experiment: &str) -> Result<PlannedRecord, Failure> {
        let record = self.record()?;
        let path = self.path(CONFIG);
        let was = record["experiment"].as_str().unwrap_or("?");
        if was != experiment {
            return Err(Failure::input(format!(
                "error: {} is a `{was}` run, not `{experiment}`",
                path.display()
            )));
        }
        Ok(PlannedRecord { path, record })
    }

    /// The folder's `jobs.jsonl`, refused unless it lists exactly `jobs`, the jobs of `config`
    /// (their order, ids and folders).
    pub fn listed_jobs<C: ExperimentConfig>(
        &self,
        config: &C,
        jobs: &[PlannedJob],
    ) -> Result<Vec<JobLine>, Failure> {
        let path = self.path(JOBS_JSONL);
        if !path.is_file() {
            return Err(Failure::input(format!(
                "error: {} is not a planned run folder (no {JOBS_JSONL}); write one with \
                 `experiments plan {} … --out {}`",
                self.root.display(),
                C::NAME,
                self.root.display()
            )));
        }
        let text = files::read_text(&path)?;
        let mut lines = Vec::new();
        for (i, l) in text.lines().enumerate() {
            let line: JobLine = serde_json::from_str(l)
                .map_err(|e| Failure::input(format!("error: {}:{}: {e}", path.display(), i + 1)))?;
            lines.push(line);
        }
        let config = config_json(config)?;
        let expected: Vec<(usize, String, &str)> = jobs
            .iter()
            .enumerate()
            .map(|(i, j)| {
                (
                    i,
                    content_id(C::NAME, &config, Some(&j.name)),
                    j.dir.as_str(),
                )
            })
            .collect();
        let found: Vec<(usize, String, &str)> = lines
            .iter()
            .map(|l| (l.index, l.id.clone(), l.dir.as_str()))
            .collect();
        if expected != found {
            return Err(Failure::input(format!(
                "error: {} does not list the jobs of the configuration in {} ({} jobs listed, {} \
                 expected, or their ids differ): plan the run again into a new folder",
                path.display(),
                self.path(CONFIG).display(),
                found.len(),
                expected.len()
            )));
        }
        Ok(lines)
    }

    /// The folder of the job `line` names.
    pub fn job_dir(&self, line: &JobLine) -> PathBuf {
        self.path(&line.dir)
    }

    /// Whether the job `line` names has finished: its done marker is there and whole.
    ///
    /// # Errors
    /// An input error naming the file if it is unreadable, truncated or corrupt.
    pub fn is_done(&self, line: &JobLine) -> Result<bool, Failure> {
        job::is_done(&self.job_dir(line))
    }

    /// Checks that every job of `lines` has finished, so that the run may be merged; the error
    /// lists those that have not.
    pub fn check_merge(&self, lines: &[JobLine]) -> Result<(), Failure> {
        let mut missing = Vec::new();
        for l in lines {
            if !self.is_done(l)? {
                missing.push(format!("{} ({})", l.index, l.name));
            }
        }
        if missing.is_empty() {
            return Ok(());
        }
        Err(Failure::input(format!(
            "error: cannot merge {}: {} of {} jobs have not finished: {}; run them with \
             `experiments job {} --index I`",
            self.root.display(),
            missing.len(),
            lines.len(),
            missing.join(", "),
            self.root.display()
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_is_the_standard_one() {
        // The 64-bit FNV-1a of "" and of "a" (the reference values of its authors).
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        let a = content_id("grid", "{}", Some("curriculum s0"));
        assert_eq!(a, content_id("grid", "{}", Some("curriculum s0")));
        assert_ne!(a, content_id("grid", "{}", Some("curriculum s1")));
        assert_ne!(a, content_id("grid", "{\"a\":1}", Some("curriculum s0")));
    }

    #[test]
    fn differing_fields_are_named_by_their_dotted_paths() {
        let old = serde_json::json!({"steps": 600, "train": {"lr": 1, "gamma": 2}});
        let new = serde_json::json!({"steps": 600, "train": {"lr": 3}, "seed": 1});
        let mut diffs = Vec::new();
        differing_fields(&old, &new, "", &mut diffs);
        assert_eq!(diffs, ["seed", "train.gamma", "train.lr"]);
    }
}
