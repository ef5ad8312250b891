//! Results do not change under refactoring: `zero-shot`, `grid`, `warm-start` and `linear` at
//! `--quick` write the same `metrics.csv` and `summary.json` (all but its wall time) as the
//! build the fixtures in `tests/fixtures/quick/` were recorded with (commit 7a012b5, before the
//! layout of issue 26). A change that means to change results records them again:
//! `experiments <name> --quick --out DIR`, then copy both files.

use std::path::Path;
use std::process::Command;

/// `value` without its `wall_seconds` fields (the one thing that differs between runs), and with
/// warm-start's `from` (the agent file it started from, inside its own run folder) cut to its path
/// inside the run folder.
fn without_wall_time(mut value: serde_json::Value) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.remove("wall_seconds");
                if let Some(serde_json::Value::String(from)) = m.get_mut("from") {
                    let at = from.find("/checkpoints/").expect("inside the run folder");
                    *from = from[at + 1..].to_string();
                }
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    strip(&mut value);
    value
}

fn check(experiment: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join(experiment);
    let status = Command::new(env!("CARGO_BIN_EXE_experiments"))
        .args([experiment, "--quick", "--out", out.to_str().unwrap()])
        .output()
        .expect("the experiments binary runs");
    assert!(
        status.status.success(),
        "{experiment} --quick failed: {}",
        String::from_utf8_lossy(&status.stderr)
    );
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/quick")
        .join(experiment);
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let recorded = std::fs::read_to_string(fixtures.join("metrics.csv")).unwrap();
    assert!(
        metrics == recorded,
        "{experiment}: metrics.csv differs from the recorded one"
    );
    let read = |p: &Path| -> serde_json::Value {
        without_wall_time(serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap())
    };
    assert_eq!(
        read(&out.join("summary.json")),
        read(&fixtures.join("summary.json")),
        "{experiment}: summary.json differs from the recorded one"
    );
}

#[test]
fn zero_shot_quick_is_unchanged() {
    check("zero-shot");
}

#[test]
fn grid_quick_is_unchanged() {
    check("grid");
}

#[test]
fn warm_start_quick_is_unchanged() {
    check("warm-start");
}

#[test]
fn linear_quick_is_unchanged() {
    check("linear");
}

#[test]
fn the_wall_time_is_all_that_is_ignored() {
    let a = serde_json::json!({"wall_seconds": 1.0, "agents": [{"mean": 0.5, "wall_seconds": 2}]});
    let b = serde_json::json!({"wall_seconds": 9.0, "agents": [{"mean": 0.5}]});
    assert_eq!(without_wall_time(a.clone()), without_wall_time(b));
    let c = serde_json::json!({"agents": [{"mean": 0.6}]});
    assert_ne!(without_wall_time(a), c);
}
