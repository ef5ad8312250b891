//! Results do not change under refactoring: `zero-shot`, `grid`, `warm-start` and `linear` at
//! `--quick` write the same `metrics.csv` and `summary.json` (all but its wall time) as the
//! build the fixtures in `tests/fixtures/quick/` were recorded with (commit 7a012b5, before the
//! layout of issue 26). A change that means to change results records them again:
//! `experiments <name> --quick --out DIR`, then copy both files.
//!
//! The successor-feature GPI agent (issue 27) came after the fixtures: `zero-shot` and `grid`
//! now also write its `sf-gpi` rows and summary entries. They are checked to be there and left
//! out of the comparison, so that every agent and baseline of the recording stays byte for byte
//! what it was.

use std::path::Path;
use std::process::Command;

/// The successor-feature agent's label, alone (`zero-shot`) or after a panel's prefix (`grid`).
const SF_GPI: &str = "sf-gpi";

/// Whether an agent label is the successor-feature agent's.
fn is_sf_gpi(agent: &str) -> bool {
    agent.rsplit('/').next() == Some(SF_GPI)
}

/// `metrics.csv` without the successor-feature agent's rows (its first field names the agent),
/// and how many there were.
fn without_sf_gpi_rows(csv: &str) -> (String, usize) {
    let mut kept = String::with_capacity(csv.len());
    let mut dropped = 0;
    for line in csv.split_inclusive('\n') {
        if line.split(',').next().is_some_and(is_sf_gpi) {
            dropped += 1;
        } else {
            kept.push_str(line);
        }
    }
    (kept, dropped)
}

/// `value` without its `wall_seconds` fields (the one thing that differs between runs), with
/// warm-start's `from` (the agent file it started from, inside its own run folder) cut to its path
/// inside the run folder, and without the successor-feature agent's entries (an object naming it
/// as `agent`, `a` or `b`, in any array); with how many such entries there were.
fn comparable(mut value: serde_json::Value) -> (serde_json::Value, usize) {
    fn names_sf_gpi(v: &serde_json::Value) -> bool {
        ["agent", "a", "b"]
            .iter()
            .any(|k| v.get(k).and_then(|x| x.as_str()).is_some_and(is_sf_gpi))
    }
    fn strip(v: &mut serde_json::Value, dropped: &mut usize) {
        match v {
            serde_json::Value::Object(m) => {
                m.remove("wall_seconds");
                if let Some(serde_json::Value::String(from)) = m.get_mut("from") {
                    let at = from.find("/checkpoints/").expect("inside the run folder");
                    *from = from[at + 1..].to_string();
                }
                m.values_mut().for_each(|x| strip(x, dropped));
            }
            serde_json::Value::Array(a) => {
                let before = a.len();
                a.retain(|x| !names_sf_gpi(x));
                *dropped += before - a.len();
                a.iter_mut().for_each(|x| strip(x, dropped));
            }
            _ => {}
        }
    }
    let mut dropped = 0;
    strip(&mut value, &mut dropped);
    (value, dropped)
}

/// Runs `experiment --quick` and compares its files with the fixtures, the successor-feature
/// agent's rows and entries left out; `sf_gpi` says whether the experiment must have written
/// some.
fn check(experiment: &str, sf_gpi: bool) {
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
    let (metrics, rows) =
        without_sf_gpi_rows(&std::fs::read_to_string(out.join("metrics.csv")).unwrap());
    let recorded = std::fs::read_to_string(fixtures.join("metrics.csv")).unwrap();
    assert!(
        metrics == recorded,
        "{experiment}: metrics.csv (but for its {SF_GPI} rows) differs from the recorded one"
    );
    let read = |p: &Path| -> (serde_json::Value, usize) {
        comparable(serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap())
    };
    let (summary, entries) = read(&out.join("summary.json"));
    let (recorded, none) = read(&fixtures.join("summary.json"));
    assert_eq!(none, 0, "the fixtures predate the {SF_GPI} agent");
    assert_eq!(
        summary, recorded,
        "{experiment}: summary.json (but for its {SF_GPI} entries) differs from the recorded one"
    );
    assert_eq!(
        (rows > 0, entries > 0),
        (sf_gpi, sf_gpi),
        "{experiment}: {rows} {SF_GPI} rows in metrics.csv and {entries} entries in summary.json"
    );
}

#[test]
fn zero_shot_quick_is_unchanged() {
    check("zero-shot", true);
}

#[test]
fn grid_quick_is_unchanged() {
    check("grid", true);
}

#[test]
fn warm_start_quick_is_unchanged() {
    check("warm-start", false);
}

#[test]
fn linear_quick_is_unchanged() {
    check("linear", false);
}

#[test]
fn the_wall_time_and_the_sf_gpi_agent_are_all_that_is_ignored() {
    let a = serde_json::json!({"wall_seconds": 1.0, "agents": [{"mean": 0.5, "wall_seconds": 2}]});
    let b = serde_json::json!({"wall_seconds": 9.0, "agents": [{"mean": 0.5}]});
    assert_eq!(comparable(a.clone()).0, comparable(b).0);
    let c = serde_json::json!({"agents": [{"mean": 0.6}]});
    assert_ne!(comparable(a).0, c);
    // Only the successor-feature agent's entries go, in a panel or not.
    let with = serde_json::json!({"panels": [{"agents": [
        {"agent": "baseline", "mean": 0.5},
        {"agent": "5x5/2obj/sf-gpi", "mean": 0.1},
        {"agent": "sf-gpi", "mean": 0.2},
        {"agent": "sf-gpi-like", "mean": 0.3},
    ]}], "differences": [{"a": "sf-gpi", "b": "curriculum"}]});
    let without = serde_json::json!({"panels": [{"agents": [
        {"agent": "baseline", "mean": 0.5},
        {"agent": "sf-gpi-like", "mean": 0.3},
    ]}], "differences": []});
    assert_eq!(comparable(with), (without, 3));
    let csv = "agent,seed\ncurriculum,0\nsf-gpi,0\n5x5/2obj/sf-gpi,0\n12x12/4obj/baseline,0\n";
    assert_eq!(
        without_sf_gpi_rows(csv),
        (
            "agent,seed\ncurriculum,0\n12x12/4obj/baseline,0\n".to_string(),
            2
        )
    );
}
