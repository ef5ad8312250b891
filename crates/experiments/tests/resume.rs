//! Runs that survive being killed: a small run is started as a child process, killed with
//! SIGKILL at several moments (among them inside its successor-feature agent's job), resumed
//! with `--resume` each time, and must end with the same `metrics.csv` (byte for byte) and
//! `summary.json` (but for its wall time) as an uninterrupted run; `--resume` refuses a folder of
//! another configuration, naming the differing field.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{bin, refused, succeeded};

/// A `--quick` zero-shot run (two logic agents, two baseline chunks, the successor-feature
/// agent last) that saves its state every 50 steps, one job at a time, into `out`.
fn args<'a>(out: &'a str, config: &'a str) -> Vec<&'a str> {
    vec![
        "zero-shot",
        "--quick",
        "--threads",
        "1",
        "--config",
        config,
        "--out",
        out,
    ]
}

fn summary_without_wall(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_seconds");
    v
}

/// A run to cut: in a temporary folder, the configuration file (600 steps, state saved every
/// 50), the uninterrupted run of it in `whole` with its wall time, and the folder `cut` of the
/// same run, to be killed and resumed.
struct Cut {
    tmp: tempfile::TempDir,
    config: String,
    whole: PathBuf,
    wall: Duration,
    cut: PathBuf,
}

impl Cut {
    /// Writes the configuration and runs it uninterrupted.
    fn new() -> Cut {
        let tmp = tempfile::tempdir().unwrap();
        let config = tmp.path().join("c.toml");
        std::fs::write(&config, "steps = 600\n[train]\ncheckpoint_every = 50\n").unwrap();
        let config = config.to_str().unwrap().to_string();
        let whole = tmp.path().join("whole");
        let t0 = Instant::now();
        let out = bin()
            .args(args(whole.to_str().unwrap(), &config))
            .output()
            .unwrap();
        succeeded(out, "the uninterrupted run");
        let cut = tmp.path().join("cut");
        Cut {
            tmp,
            config,
            whole,
            wall: t0.elapsed(),
            cut,
        }
    }

    /// The run into `cut` with the configuration file `config`, resumed.
    fn resume(&self, config: &str) -> Command {
        let mut c = bin();
        c.args(args(self.cut.to_str().unwrap(), config))
            .arg("--resume");
        c
    }

    /// Starts the resumed run as a child, its output discarded.
    fn spawn(&self) -> Child {
        self.resume(&self.config)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    }

    /// Resumes the run to its end, which must succeed.
    fn finish(&self) {
        succeeded(
            self.resume(&self.config).output().unwrap(),
            "the resumed run",
        );
    }

    /// Checks that the cut run ended as the uninterrupted one did (`metrics.csv` byte for byte,
    /// `summary.json` but for its wall time), and returns its `metrics.csv`.
    fn assert_identical(&self) -> Vec<u8> {
        let a = std::fs::read(self.whole.join("metrics.csv")).unwrap();
        let b = std::fs::read(self.cut.join("metrics.csv")).unwrap();
        assert!(a == b, "metrics.csv differs after resuming");
        assert_eq!(
            summary_without_wall(&self.whole),
            summary_without_wall(&self.cut)
        );
        a
    }
}

#[test]
fn a_run_killed_at_any_moment_resumes_to_the_identical_result() {
    let run = Cut::new();
    let wall = run.wall;

    // The same run, killed at several moments and resumed each time.
    let cut = &run.cut;
    let mut kills = 0;
    let mut saw_saved_state = false;
    for fraction in [0.15, 0.3, 0.45, 0.6, 0.75, 0.9] {
        let mut child = run.spawn();
        std::thread::sleep(wall.mul_f64(fraction));
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        child.wait().unwrap();
        let jobs = cut.join("jobs");
        if jobs.exists() {
            for job in std::fs::read_dir(&jobs).unwrap() {
                let job = job.unwrap().path();
                saw_saved_state |= job.join("state.bin").exists() || job.join("done.bin").exists();
            }
        }
    }
    run.finish();
    assert!(kills >= 2, "only {kills} runs were killed before finishing");
    assert!(saw_saved_state, "no job state was ever saved before a kill");
    let a = run.assert_identical();

    // Resuming a finished run redoes nothing and changes nothing.
    let t1 = Instant::now();
    let out = run.resume(&run.config).output().unwrap();
    assert!(out.status.success());
    assert!(t1.elapsed() < wall.max(Duration::from_secs(1)) * 2);
    assert_eq!(std::fs::read(cut.join("metrics.csv")).unwrap(), a);

    // Another configuration is refused, naming the field.
    let other = run.tmp.path().join("other.toml");
    std::fs::write(&other, "steps = 900\n[train]\ncheckpoint_every = 50\n").unwrap();
    let out = run.resume(other.to_str().unwrap()).output().unwrap();
    let err = refused(out, "another configuration");
    assert!(err.contains("steps"), "{err}");
    assert_eq!(std::fs::read(cut.join("metrics.csv")).unwrap(), a);
}

/// Every job folder's files: name → (length, modification time).
fn job_files(jobs: &Path) -> Vec<(String, u64, std::time::SystemTime)> {
    let mut out = Vec::new();
    for job in std::fs::read_dir(jobs).into_iter().flatten().flatten() {
        for f in std::fs::read_dir(job.path())
            .into_iter()
            .flatten()
            .flatten()
        {
            if let Ok(m) = f.metadata() {
                let name = format!(
                    "{}/{}",
                    job.file_name().to_string_lossy(),
                    f.file_name().to_string_lossy()
                );
                out.push((name, m.len(), m.modified().unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_run_killed_while_writing_its_checkpoints_resumes_to_the_identical_result() {
    let run = Cut::new();

    // Each time, the child is killed the moment a job's files change: while a checkpoint's
    // temporary file exists (a write in progress) or just after one was renamed into place.
    let jobs = run.cut.join("jobs");
    let (mut kills, mut mid_write) = (0, 0);
    for round in 0..8 {
        let before = job_files(&jobs);
        let mut child = run.spawn();
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            if child.try_wait().unwrap().is_some() || Instant::now() > deadline {
                break;
            }
            let now = job_files(&jobs);
            let writing = now
                .iter()
                .any(|f| f.0.ends_with(".tmp") && !before.iter().any(|b| b.0 == f.0));
            let written = now
                .iter()
                .any(|f| f.0.ends_with("state.bin") && !before.contains(f));
            if writing || written {
                child.kill().unwrap(); // SIGKILL
                kills += 1;
                mid_write += usize::from(writing);
                break;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        child.wait().unwrap();
        // A write cut short leaves its temporary file behind; a resume must not care.
        if let Some(job) = std::fs::read_dir(&jobs).ok().and_then(|mut d| d.next()) {
            let job = job.unwrap().path();
            std::fs::write(job.join(format!(".state.bin.{round}.tmp")), b"cut short").unwrap();
        }
    }
    run.finish();
    assert!(
        kills >= 4,
        "only {kills} runs were killed at a checkpoint write"
    );
    eprintln!("{kills} kills at a checkpoint write, {mid_write} with the write in progress");
    run.assert_identical();
}

/// The successor-feature agent's job folder (the job `sf-gpi s0`, made a file name).
const SF_GPI_JOB: &str = "sf-gpi-s0";

/// When a file was last modified, if it exists.
fn modified(path: &Path) -> Option<std::time::SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

#[test]
fn a_run_killed_inside_its_sf_gpi_job_resumes_to_the_identical_result() {
    let run = Cut::new();

    // Each time, the child is killed the moment the successor-feature job has saved a new state
    // (its replay, counts and features mid-way through its training).
    let job = run.cut.join("jobs").join(SF_GPI_JOB);
    let state = job.join("state.bin");
    let (mut kills, mut inside) = (0, 0);
    for _ in 0..4 {
        let before = modified(&state);
        let mut child = run.spawn();
        let deadline = Instant::now() + Duration::from_secs(120);
        while child.try_wait().unwrap().is_none() && Instant::now() < deadline {
            let now = modified(&state);
            if now.is_some() && now != before {
                child.kill().unwrap(); // SIGKILL
                kills += 1;
                break;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        child.wait().unwrap();
        inside += usize::from(state.exists() && !job.join("done.bin").exists());
    }
    run.finish();
    assert!(
        kills >= 2,
        "only {kills} runs were killed in the sf-gpi job"
    );
    assert!(inside >= 1, "no kill left the sf-gpi job unfinished");
    let metrics = String::from_utf8(run.assert_identical()).unwrap();
    assert!(
        metrics.lines().any(|l| l.starts_with("sf-gpi,")),
        "the run has no sf-gpi rows"
    );
}
