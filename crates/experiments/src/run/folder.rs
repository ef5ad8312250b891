//! Run folders, as one type ([`RunDir`]): the name of every file and folder a run writes in its
//! folder (its records, its plan and engine files, its figures, its jobs' folders and files),
//! the record `config.json` holds ([`RunRecord`]), claiming a folder for a new run or a resume,
//! and writing into it (atomically, through [`crate::files`]). When a folder is accepted — to
//! resume, to run a planned job, to merge — is in `folder/checks.rs`; a job's folder, its saved
//! state and done marker, their identity and checksum, in `folder/job.rs`.

use std::fs;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::Failure;
use crate::files::{io_failure, write_file, write_json};

mod checks;
mod job;

pub use checks::{JobLine, config_json, content_id};
pub use job::{JobDir, config_digest};
use job::{JobIdentity, safe_name};

/// `config.json`: the experiment, how it was run, and its full configuration (written first).
pub const CONFIG: &str = "config.json";
/// `metrics.csv`: every evaluation of every agent.
pub const METRICS: &str = "metrics.csv";
/// `summary.json`: the final scores, written last: a run folder that holds it is finished.
pub const SUMMARY: &str = "summary.json";
/// `training-metrics.csv`: the evaluations of an agent a study trained first.
pub const TRAINING_METRICS: &str = "training-metrics.csv";

/// `report.md` (`report`).
pub const REPORT: &str = "report.md";
/// `policies.json` (`policies`: each spec's scores and policy).
pub const POLICIES_JSON: &str = "policies.json";
/// `tsne.csv` (`encodings`: the t-SNE points).
pub const TSNE_CSV: &str = "tsne.csv";
/// `jobs.jsonl` (a planned run: one job per line).
pub const JOBS_JSONL: &str = "jobs.jsonl";
/// `commands.txt` (a planned run: one command line per job, for GNU parallel).
pub const COMMANDS: &str = "commands.txt";
/// `slurm.sbatch` (a planned run's Slurm job array).
pub const SLURM_SCRIPT: &str = "slurm.sbatch";
/// `submit.sh` (submits the Slurm array, then the merge after it).
pub const SLURM_SUBMIT: &str = "submit.sh";
/// `job.yaml` (a planned run's Kubernetes indexed Job).
pub const K8S_JOB: &str = "job.yaml";
/// `merge.yaml` (the Kubernetes Job that merges).
pub const K8S_MERGE: &str = "merge.yaml";

/// `jobs/`: each job's folder (of a run, or of a grid panel), see [`job_folder`].
pub const JOBS: &str = "jobs";
/// `jobs/<job>/state.bin`: an unfinished job's saved state.
pub const JOB_STATE: &str = "state.bin";
/// `jobs/<job>/done.bin`: a finished job's done marker, with all its rows.
pub const JOB_DONE: &str = "done.bin";
/// `events/`: each job's TensorBoard event files.
pub const EVENTS: &str = "events";
/// `checkpoints/`: the run's agent files.
pub const CHECKPOINTS: &str = "checkpoints";
/// `logs/`: a planned run's job logs.
pub const LOGS: &str = "logs";

/// The files a run of some experiment writes at the top of its folder (besides figures).
const RUN_FILES: [&str; 13] = [
    CONFIG,
    METRICS,
    SUMMARY,
    TRAINING_METRICS,
    REPORT,
    POLICIES_JSON,
    TSNE_CSV,
    JOBS_JSONL,
    COMMANDS,
    SLURM_SCRIPT,
    SLURM_SUBMIT,
    K8S_JOB,
    K8S_MERGE,
];

/// The folders a run writes at the top of its folder (a grid's panel folders besides, see
/// [`is_panel_folder`]).
const RUN_FOLDERS: [&str; 4] = [JOBS, EVENTS, CHECKPOINTS, LOGS];

/// The stems of the figures (each a `.png` and an `.svg`) a run draws at the top of its
/// folder, besides the score curves ([`curve_figure`]).
pub mod figure {
    /// `linear`'s final scores as bars.
    pub const LINEAR_FINAL: &str = "linear-final";
    /// `grid`'s sampled scores, a panel per world.
    pub const GRID_SAMPLED: &str = "grid-sampled";
    /// `grid`'s normalised scores, a panel per world.
    pub const GRID_NORMALISED: &str = "grid-normalised";
    /// `policies`: each spec's policy beside the optimal one.
    pub const POLICIES: &str = "policies";
    /// `encodings`: value maps along an interpolation of encodings.
    pub const INTERPOLATION: &str = "interpolation";
    /// `encodings`: the t-SNE of equivalent specs.
    pub const TSNE: &str = "tsne";
    /// `encodings`: value maps of equivalent (or given) specs.
    pub const EQUIVALENT: &str = "equivalent";
    /// `oracle --plot` (drawn into its own folder, not a run's).
    pub const ORACLE: &str = "oracle";
    /// `query --plot` (drawn into its own folder, not a run's).
    pub const QUERY: &str = "query";
    /// Those a run draws into its folder.
    pub(super) const IN_RUN: [&str; 7] = [
        LINEAR_FINAL,
        GRID_SAMPLED,
        GRID_NORMALISED,
        POLICIES,
        INTERPOLATION,
        TSNE,
        EQUIVALENT,
    ];
}

/// The measures each run's score curves are drawn for, one figure each.
pub const CURVE_MEASURES: [&str; 3] = ["sampled", "exact", "normalised"];

/// The experiments that draw score curves (`<experiment>-<measure>`).
const CURVE_EXPERIMENTS: [&str; 3] = ["zero-shot", "warm-start", "linear"];

/// The stem of `experiment`'s score-curve figure of `measure` (one of [`CURVE_MEASURES`]).
pub fn curve_figure(experiment: &str, measure: &str) -> String {
    format!("{experiment}-{measure}")
}

/// Whether `stem` is the stem of a figure a run draws into its folder.
fn is_figure(stem: &str) -> bool {
    figure::IN_RUN.contains(&stem)
        || stem
            .rsplit_once('-')
            .is_some_and(|(e, m)| CURVE_EXPERIMENTS.contains(&e) && CURVE_MEASURES.contains(&m))
}

/// The sub-folder of a `grid` panel: `<n>x<n>-<k>obj`.
pub fn panel_folder(size: usize, objectives: usize) -> String {
    format!("{size}x{size}-{objectives}obj")
}

/// The folder of the job `label`, relative to the run folder: `jobs/<job>`, or
/// `<sub>/jobs/<job>` in the panel folder `sub` (`""`: none), `<job>` being `label` made a file
/// name ([`safe_name`]).
pub fn job_folder(sub: &str, label: &str) -> String {
    let folder = format!("{JOBS}/{}", safe_name(label));
    if sub.is_empty() {
        folder
    } else {
        format!("{sub}/{folder}")
    }
}

/// Whether `name` is a `grid` panel's folder ([`panel_folder`]).
fn is_panel_folder(name: &str) -> bool {
    let Some((n, rest)) = name.split_once('x') else {
        return false;
    };
    let Some((m, k)) = rest.split_once('-') else {
        return false;
    };
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    digits(n) && n == m && k.strip_suffix("obj").is_some_and(digits)
}

/// Whether the entry `name` at the top of a run folder is one a run writes (so `--force` may
/// remove it); every other entry is the user's and is kept.
pub fn is_run_entry(name: &str, is_dir: bool) -> bool {
    if is_dir {
        return RUN_FOLDERS.contains(&name) || is_panel_folder(name);
    }
    if RUN_FILES.contains(&name) {
        return true;
    }
    // An atomic write killed between its write and its rename leaves `.<name>.<pid>-….tmp`.
    if let Some(inner) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp"))
        && let Some((file, _)) = inner.rsplit_once('.')
    {
        return is_run_entry(file, false);
    }
    let stem = name
        .strip_suffix(".png")
        .or_else(|| name.strip_suffix(".svg"));
    stem.is_some_and(is_figure)
}

/// What every run folder's `config.json` holds: the experiment, the resolved configuration, and
/// how it was run.
#[derive(Serialize)]
pub struct RunRecord<'a, C: Serialize> {
    /// The experiment (subcommand).
    pub experiment: &'a str,
    /// The crate version.
    pub version: &'a str,
    /// The compute backend.
    pub backend: &'a str,
    /// Worker threads used.
    pub threads: usize,
    /// Whether `--quick` was given.
    pub quick: bool,
    /// The full configuration (feed it back with `--config`).
    pub config: &'a C,
}

/// The keys of a [`RunRecord`]: the experiment, how it was run (descriptions of that run, not
/// settings), and its `config`.
pub const RECORD_KEYS: [&str; 6] = [
    "experiment",
    "version",
    "backend",
    "threads",
    "quick",
    "config",
];

/// A run folder (or a `grid` panel's folder in one): its records, plan, jobs, checkpoints and
/// figures, each named above; what it is accepted for is checked by its methods in
/// `folder/checks.rs`.
#[derive(Clone, Debug)]
pub struct RunDir {
    root: PathBuf,
}

/// What is at a run's `--out` before it starts.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Existing {
    /// Nothing, or an empty folder.
    Empty,
    /// A run folder: its `config.json` names this experiment.
    Run(String),
    /// A folder whose `config.json` cannot be read as a run's record (why).
    Corrupt(String),
    /// A non-empty folder (or a file) that is not a run folder.
    Other,
}

/// What is at `root`: nothing, a run folder (and its experiment), or something else.
fn existing(root: &Path) -> Result<Existing, Failure> {
    if !root.exists() {
        return Ok(Existing::Empty);
    }
    if !root.is_dir() {
        return Ok(Existing::Other);
    }
    let mut entries = fs::read_dir(root).map_err(|e| io_failure("read", root, &e))?;
    if entries.next().is_none() {
        return Ok(Existing::Empty);
    }
    let path = root.join(CONFIG);
    let text = match fs::read(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Existing::Other),
        Err(e) => return Err(io_failure("read", &path, &e)),
    };
    let record = match serde_json::from_slice::<serde_json::Value>(&text) {
        Ok(v) => v,
        Err(e) => return Ok(Existing::Corrupt(format!("not JSON: {e}"))),
    };
    match (
        record.get("experiment").and_then(|e| e.as_str()),
        record.get("config"),
    ) {
        (Some(experiment), Some(_)) => Ok(Existing::Run(experiment.to_string())),
        _ => Ok(Existing::Corrupt(
            "no `experiment` and `config` in it".to_string(),
        )),
    }
}

/// Whether the run in `root` finished: its `summary.json`, written last, is there.
fn is_finished(root: &Path) -> bool {
    root.join(SUMMARY).is_file()
}

/// The refusal of a folder whose `config.json` is corrupt.
fn corrupt_record(root: &Path, why: &str) -> Failure {
    Failure::input(format!(
        "error: --out {}: its {CONFIG} is corrupt ({why}), so the run in it can be neither resumed \
         nor checked; pass --force to replace that run (only the files a run writes are removed) \
         or choose another folder",
        root.display()
    ))
}

/// The permission to write a run into a folder, checked before anything is written (see
/// [`claim`]); [`Claim::create`] then writes it.
#[derive(Debug)]
pub struct Claim {
    root: PathBuf,
    /// The folder holds an earlier run that `--force` replaces: its entries are removed first.
    replace: bool,
}

/// Checks that a run may write into `root`, writing nothing: a new or empty folder is fine; a
/// non-empty one is refused unless `force` and it is a run folder (then [`Claim::create`]
/// empties it); a non-empty folder that is not a run folder is never emptied.
/// `--resume` claims a run folder with [`claim_to_resume`] instead.
pub fn claim(root: &Path, experiment: &str, force: bool) -> Result<Claim, Failure> {
    let replace = match existing(root)? {
        Existing::Empty => false,
        Existing::Run(_) | Existing::Corrupt(_) if force => true,
        Existing::Corrupt(why) => return Err(corrupt_record(root, &why)),
        Existing::Run(other) => {
            let same = if other == experiment {
                format!("an earlier `{experiment}` run")
            } else {
                format!("a `{other}` run")
            };
            let how = if is_finished(root) {
                "pass --force to replace it (the files it wrote are deleted first; yours are kept)"
            } else {
                "it has no summary.json, so it stopped or is still running: pass --resume to \
                 continue it with the same configuration, or --force to replace it (the files it \
                 wrote are deleted first; yours are kept)"
            };
            return Err(Failure::input(format!(
                "error: --out {} already holds {same}; {how}; or choose another folder",
                root.display()
            )));
        }
        Existing::Other if root.is_file() => {
            return Err(Failure::input(format!(
                "error: --out {} is a file; choose a folder",
                root.display()
            )));
        }
        Existing::Other => {
            return Err(Failure::input(format!(
                "error: --out {} is not empty and is not a run folder (no config.json of a run); \
                 choose a new or empty folder",
                root.display()
            )));
        }
    };
    Ok(Claim {
        root: root.to_path_buf(),
        replace,
    })
}

/// Claims `root` to continue the run in it (`--resume`): nothing is removed; the caller has
/// checked that the recorded configuration is the new one. A folder that is neither empty nor a
/// run folder is refused as by [`claim`].
pub fn claim_to_resume(root: &Path) -> Result<Claim, Failure> {
    match existing(root)? {
        Existing::Empty | Existing::Run(_) => Ok(Claim {
            root: root.to_path_buf(),
            replace: false,
        }),
        Existing::Corrupt(why) => Err(corrupt_record(root, &why)),
        Existing::Other => claim(root, "", false),
    }
}

impl Claim {
    /// Creates the folder (and parents), removes the earlier run's entries when replacing one
    /// (only those a run writes, [`is_run_entry`]: the user's own files and folders are kept),
    /// and records the run in `config.json`.
    pub fn create<C: Serialize>(self, record: &RunRecord<'_, C>) -> Result<RunDir, Failure> {
        fs::create_dir_all(&self.root).map_err(|e| io_failure("create", &self.root, &e))?;
        if self.replace {
            let entries =
                fs::read_dir(&self.root).map_err(|e| io_failure("read", &self.root, &e))?;
            for entry in entries {
                let p = entry
                    .map_err(|e| io_failure("read", &self.root, &e))?
                    .path();
                let is_dir = p.is_dir() && !p.is_symlink();
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
                if !is_run_entry(name, is_dir) {
                    continue;
                }
                let removed = if is_dir {
                    fs::remove_dir_all(&p)
                } else {
                    fs::remove_file(&p)
                };
                removed.map_err(|e| io_failure("remove", &p, &e))?;
            }
        }
        let dir = RunDir { root: self.root };
        dir.write_json(CONFIG, record)?;
        Ok(dir)
    }
}

impl RunDir {
    /// An existing run folder, as it is (nothing is written): a planned run that `job` and
    /// `merge` continue.
    pub fn open(root: &Path) -> RunDir {
        RunDir {
            root: root.to_path_buf(),
        }
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// A path inside the folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// Writes JSON inside the folder atomically; an error names the file.
    pub fn write_json<T: Serialize + ?Sized>(
        &self,
        name: &str,
        value: &T,
    ) -> Result<PathBuf, Failure> {
        let p = self.path(name);
        write_json(&p, value).map_err(|e| io_failure("write", &p, &e))?;
        Ok(p)
    }

    /// Writes `text` inside the folder atomically; an error names the file.
    pub fn write(&self, name: &str, text: &str) -> Result<PathBuf, Failure> {
        let p = self.path(name);
        write_file(&p, text.as_bytes())?;
        Ok(p)
    }

    /// Creates the folder `name` inside the folder (and the folder itself if need be).
    pub fn create_folder(&self, name: &str) -> Result<PathBuf, Failure> {
        let p = self.path(name);
        fs::create_dir_all(&p).map_err(|e| io_failure("create", &p, &e))?;
        Ok(p)
    }

    /// Where the job `label` keeps its state (checkpointing every `every` steps), its files
    /// naming the job and `config`, the digest of the configuration it runs under
    /// ([`config_digest`]).
    pub fn job(&self, label: &str, config: &str, every: usize) -> JobDir {
        JobDir::new(
            self.path(&job_folder("", label)),
            JobIdentity::new(label, config),
            every,
        )
    }

    /// The folder of the job `label`'s TensorBoard event files.
    pub fn job_events(&self, label: &str) -> PathBuf {
        self.path(EVENTS).join(safe_name(label))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::files::write_atomic;

    #[test]
    fn a_runs_entries_are_told_from_the_users() {
        for (name, dir) in [
            ("config.json", false),
            ("grid-normalised.svg", false),
            ("linear-final.png", false),
            ("jobs", true),
            ("5x5-2obj", true),
            ("20x20-6obj", true),
            (".metrics.csv.12-ab-0.tmp", false),
        ] {
            assert!(is_run_entry(name, dir), "{name}");
        }
        for (name, dir) in [
            ("notes.txt", false),
            ("mine.png", false),
            ("config.json", true),
            ("jobs", false),
            ("mydata", true),
            ("5x12-2obj", true),
            ("5x5-obj", true),
            ("x-2obj", true),
        ] {
            assert!(!is_run_entry(name, dir), "{name}");
        }
        assert_eq!(panel_folder(12, 4), "12x12-4obj");
        assert!(is_panel_folder(&panel_folder(12, 4)));
    }

    /// The record of a run of `experiment` with an empty configuration.
    fn record<'a>(
        experiment: &'a str,
        config: &'a serde_json::Value,
    ) -> RunRecord<'a, serde_json::Value> {
        RunRecord {
            experiment,
            version: "0",
            backend: "flex",
            threads: 1,
            quick: true,
            config,
        }
    }

    #[test]
    fn a_non_empty_folder_is_claimed_only_with_force_and_only_if_a_run() {
        let empty = serde_json::json!({});
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("run");
        let c = claim(&root, "zero-shot", false).unwrap();
        let run = c.create(&record("zero-shot", &empty)).unwrap();
        write_atomic(&run.path("zero-shot-exact.png"), b"x").unwrap();
        write_atomic(&run.path("notes.txt"), b"mine").unwrap();
        let Err(Failure::Input(m)) = claim(&root, "zero-shot", false) else {
            panic!("a second run into the same folder is refused")
        };
        assert!(
            m.contains("earlier `zero-shot` run") && m.contains("--force"),
            "{m}"
        );
        let Err(Failure::Input(m)) = claim(&root, "linear", false) else {
            panic!("another experiment's folder is refused")
        };
        assert!(m.contains("a `zero-shot` run"), "{m}");
        // Refusing wrote nothing.
        assert!(run.path("zero-shot-exact.png").exists());
        let run = claim(&root, "linear", true)
            .unwrap()
            .create(&record("linear", &empty))
            .unwrap();
        assert!(
            !run.path("zero-shot-exact.png").exists(),
            "--force replaces the old run"
        );
        assert!(run.path("notes.txt").exists(), "and keeps the user's files");
        assert_eq!(existing(&root).unwrap(), Existing::Run("linear".into()));
        // A folder that is not a run folder is never emptied.
        let other = dir.path().join("mine");
        fs::create_dir_all(&other).unwrap();
        fs::write(other.join("notes.txt"), "keep").unwrap();
        assert!(
            matches!(claim(&other, "linear", true), Err(Failure::Input(m)) if m.contains("not a run folder"))
        );
        assert!(other.join("notes.txt").exists());
    }
}
