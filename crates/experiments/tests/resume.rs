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

#[test]
fn a_run_killed_at_any_moment_resumes_to_the_identical_result() {
    let tmp = tempfile::tempdir().unwrap();
    let config = tmp.path().join("c.toml");
    std::fs::write(&config, "steps = 600\n[train]\ncheckpoint_every = 50\n").unwrap();
    let config = config.to_str().unwrap();

    // The uninterrupted run, timed.
    let whole = tmp.path().join("whole");
    let t0 = Instant::now();
    let out = bin()
        .args(args(whole.to_str().unwrap(), config))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let wall = t0.elapsed();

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
