//! What a run folder owns: `--force` removes only the files a run writes (never the user's own),
//! a job's done marker names its job and configuration (a marker copied from another job or
//! another run is refused), `--resume` on a finished run changes nothing, a corrupt
//! `config.json` is called corrupt, and a stopped run's refusal says how to resume it.

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use common::{bin, input_error, ok};

/// The names at the top of a folder.
fn entries(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `--force` replacing a run of one experiment by another removes every file the first wrote
/// and none of the user's.
#[test]
fn force_removes_only_what_a_run_wrote() {
    let tmp = tempfile::tempdir().unwrap();
    // What each experiment writes into an empty folder.
    let clean = |experiment: &str| {
        let dir = tmp.path().join(format!("clean-{experiment}"));
        ok(&[experiment, "--quick", "--threads", "1", "--out", s(&dir)]);
        entries(&dir)
    };
    let linear = clean("linear");
    let dir = tmp.path().join("run");
    for (first, then, then_clean) in [
        ("zero-shot", "linear", &linear),
        ("grid", "linear", &linear),
    ] {
        if dir.exists() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
        ok(&[first, "--quick", "--threads", "1", "--out", s(&dir)]);
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        std::fs::create_dir_all(dir.join("mydata")).unwrap();
        std::fs::write(dir.join("mydata/x.csv"), "1,2\n").unwrap();
        std::fs::write(dir.join("mine.png"), "not a figure of the run").unwrap();
        ok(&[
            then,
            "--quick",
            "--threads",
            "1",
            "--force",
            "--out",
            s(&dir),
        ]);
        let mut expected = then_clean.clone();
        expected.extend(["notes.txt", "mydata", "mine.png"].map(String::from));
        assert_eq!(entries(&dir), expected, "{first} then {then} --force");
        assert_eq!(
            std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
            "mine"
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("mydata/x.csv")).unwrap(),
            "1,2\n"
        );
        assert_eq!(
            std::fs::read_to_string(dir.join("mine.png")).unwrap(),
            "not a figure of the run"
        );
    }
}

/// A planned `zero-shot --quick` run with every job done, in `dir`; its job folders.
fn planned_and_done(dir: &Path, extra: &[&str]) -> Vec<String> {
    let mut args = vec!["plan", "zero-shot", "--quick", "--out", s(dir)];
    args.extend_from_slice(extra);
    ok(&args);
    let jobs = std::fs::read_to_string(dir.join("jobs.jsonl")).unwrap();
    let dirs: Vec<String> = jobs
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["dir"].as_str().unwrap().to_string()
        })
        .collect();
    for i in 0..dirs.len() {
        ok(&["job", s(dir), "--index", &i.to_string()]);
    }
    dirs
}

#[test]
fn a_done_marker_from_another_job_or_configuration_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let a = tmp.path().join("a");
    let jobs = planned_and_done(&a, &[]);
    assert!(jobs.len() >= 2, "{jobs:?}");
    // Another job's marker in this job's folder.
    let copy = tmp.path().join("copied-job");
    ok(&["plan", "zero-shot", "--quick", "--out", s(&copy)]);
    for (i, j) in jobs.iter().enumerate() {
        let from = a.join(if i == 0 { &jobs[1] } else { j });
        std::fs::create_dir_all(copy.join(j)).unwrap();
        std::fs::copy(from.join("done.bin"), copy.join(j).join("done.bin")).unwrap();
    }
    let err = input_error(&["merge", s(&copy)]);
    assert!(
        err.contains("done.bin") && err.contains("another job"),
        "{err}"
    );
    assert!(!copy.join("metrics.csv").exists());
    // The same job's marker from a run of another configuration.
    let b = tmp.path().join("b");
    ok(&[
        "plan",
        "zero-shot",
        "--quick",
        "--steps",
        "600",
        "--out",
        s(&b),
    ]);
    for j in &jobs {
        std::fs::create_dir_all(b.join(j)).unwrap();
        std::fs::copy(a.join(j).join("done.bin"), b.join(j).join("done.bin")).unwrap();
    }
    let err = input_error(&["merge", s(&b)]);
    assert!(
        err.contains("done.bin") && err.contains("another configuration"),
        "{err}"
    );
    // The markers where they were written merge.
    ok(&["merge", s(&a)]);
}

#[test]
fn resume_of_a_finished_run_changes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    ok(&["zero-shot", "--quick", "--out", s(&dir)]);
    let before = std::fs::read(dir.join("summary.json")).unwrap();
    let out = ok(&["zero-shot", "--quick", "--resume", "--out", s(&dir)]);
    assert!(out.contains("finished"), "{out}");
    assert_eq!(std::fs::read(dir.join("summary.json")).unwrap(), before);
}

#[test]
fn a_corrupt_config_json_is_called_corrupt_not_foreign() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    ok(&["zero-shot", "--quick", "--out", s(&dir)]);
    std::fs::write(dir.join("config.json"), "{\"experiment\": \"zero-").unwrap();
    let err = input_error(&["zero-shot", "--quick", "--out", s(&dir)]);
    assert!(
        !err.contains("not a run folder") && err.contains("config.json") && err.contains("corrupt"),
        "{err}"
    );
    let err = input_error(&["zero-shot", "--quick", "--resume", "--out", s(&dir)]);
    assert!(err.contains("corrupt"), "{err}");
}

#[test]
fn rerunning_a_stopped_run_suggests_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    ok(&["zero-shot", "--quick", "--out", s(&dir)]);
    // A stopped run has no summary.json yet.
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    let err = input_error(&["zero-shot", "--quick", "--out", s(&dir)]);
    assert!(err.contains("--resume") && err.contains("--force"), "{err}");
}

#[test]
fn sigterm_says_how_to_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let child = bin()
        .args([
            "zero-shot",
            "--quick",
            "--steps",
            "1000000",
            "--out",
            s(&dir),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The handler is in place once the run folder is claimed (config.json written).
    let started = std::time::Instant::now();
    while !dir.join("config.json").exists() {
        assert!(started.elapsed().as_secs() < 60, "the run never started");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(err.contains("SIGTERM") && err.contains("--resume"), "{err}");
    assert!(!dir.join("summary.json").exists());
}
