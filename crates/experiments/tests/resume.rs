//! Runs that survive being killed: a small run is started as a child process, killed with
//! SIGKILL at several moments, resumed with `--resume` each time, and must end with the same
//! `metrics.csv` (byte for byte) and `summary.json` (but for its wall time) as an uninterrupted
//! run; `--resume` refuses a folder of another configuration, naming the differing field.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_experiments"))
}

/// A `--quick` zero-shot run (two logic agents, two baseline chunks) that saves its state every
/// 50 steps, one job at a time, into `out`.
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

/// The configuration file (600 steps, state saved every 50) in `tmp`, and the uninterrupted run
/// of it in `tmp/whole` with its wall time.
fn uninterrupted(tmp: &Path) -> (String, std::path::PathBuf, Duration) {
    let config = tmp.join("c.toml");
    std::fs::write(&config, "steps = 600\n[train]\ncheckpoint_every = 50\n").unwrap();
    let config = config.to_str().unwrap().to_string();
    let whole = tmp.join("whole");
    let t0 = Instant::now();
    let out = bin()
        .args(args(whole.to_str().unwrap(), &config))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (config, whole, t0.elapsed())
}

#[test]
fn a_run_killed_at_any_moment_resumes_to_the_identical_result() {
    let tmp = tempfile::tempdir().unwrap();
    let (config, whole, wall) = uninterrupted(tmp.path());
    let config = config.as_str();

    // The same run, killed at several moments and resumed each time.
    let cut = tmp.path().join("cut");
    let cut_s = cut.to_str().unwrap();
    let mut kills = 0;
    let mut saw_saved_state = false;
    for fraction in [0.15, 0.3, 0.45, 0.6, 0.75, 0.9] {
        let mut child = bin()
            .args(args(cut_s, config))
            .arg("--resume")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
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
    let out = bin()
        .args(args(cut_s, config))
        .arg("--resume")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(kills >= 2, "only {kills} runs were killed before finishing");
    assert!(saw_saved_state, "no job state was ever saved before a kill");

    let a = std::fs::read(whole.join("metrics.csv")).unwrap();
    let b = std::fs::read(cut.join("metrics.csv")).unwrap();
    assert!(a == b, "metrics.csv differs after resuming");
    assert_eq!(summary_without_wall(&whole), summary_without_wall(&cut));

    // Resuming a finished run redoes nothing and changes nothing.
    let t1 = Instant::now();
    let out = bin()
        .args(args(cut_s, config))
        .arg("--resume")
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(t1.elapsed() < wall.max(Duration::from_secs(1)) * 2);
    assert_eq!(std::fs::read(cut.join("metrics.csv")).unwrap(), a);

    // Another configuration is refused, naming the field.
    let other = tmp.path().join("other.toml");
    std::fs::write(&other, "steps = 900\n[train]\ncheckpoint_every = 50\n").unwrap();
    let out = bin()
        .args(args(cut_s, other.to_str().unwrap()))
        .arg("--resume")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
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
    let tmp = tempfile::tempdir().unwrap();
    let (config, whole, _) = uninterrupted(tmp.path());
    let config = config.as_str();

    // Each time, the child is killed the moment a job's files change: while a checkpoint's
    // temporary file exists (a write in progress) or just after one was renamed into place.
    let cut = tmp.path().join("cut");
    let cut_s = cut.to_str().unwrap();
    let jobs = cut.join("jobs");
    let (mut kills, mut mid_write) = (0, 0);
    for round in 0..8 {
        let before = job_files(&jobs);
        let mut child = bin()
            .args(args(cut_s, config))
            .arg("--resume")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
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
    let out = bin()
        .args(args(cut_s, config))
        .arg("--resume")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        kills >= 4,
        "only {kills} runs were killed at a checkpoint write"
    );
    eprintln!("{kills} kills at a checkpoint write, {mid_write} with the write in progress");
    let a = std::fs::read(whole.join("metrics.csv")).unwrap();
    let b = std::fs::read(cut.join("metrics.csv")).unwrap();
    assert!(a == b, "metrics.csv differs after resuming");
    assert_eq!(summary_without_wall(&whole), summary_without_wall(&cut));
}
