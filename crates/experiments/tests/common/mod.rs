//! What the `experiments` binary's newer integration tests share: running it, the two outcomes
//! they expect (success, or exit 2 without a panic), and the arguments of a quick run from a
//! configuration file.
#![allow(dead_code)]

use std::path::Path;
use std::process::{Command, Output};

/// The `experiments` binary, with no scheduler's job index in its environment.
pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_experiments"));
    c.env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX");
    c
}

/// Runs the binary with `args`.
pub fn run(args: &[&str]) -> Output {
    bin()
        .args(args)
        .output()
        .expect("the experiments binary runs")
}

/// The stderr of a finished command.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Expects the finished command `what` to have succeeded, and returns its stdout.
pub fn succeeded(out: Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        stderr(&out)
    );
    String::from_utf8(out.stdout).expect("stdout is UTF-8")
}

/// Runs `args`, expects success, and returns stdout.
pub fn ok(args: &[&str]) -> String {
    succeeded(run(args), &format!("{args:?} failed"))
}

/// Expects the finished command `what` to have exited with code 2, and returns its stderr.
pub fn refused(out: Output, what: &str) -> String {
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{what}: {err}");
    err
}

/// Runs `args`, expects exit code 2 without a panic, and returns stderr.
pub fn input_error(args: &[&str]) -> String {
    let err = refused(run(args), &format!("{args:?}"));
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    err
}

/// The arguments of a `zero-shot --quick` run with the configuration file `config`, into `out`.
pub fn quick_with_config<'a>(config: &'a Path, out: &'a Path) -> [&'a str; 6] {
    [
        "zero-shot",
        "--quick",
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]
}
