//! Planned runs: `plan` a `--quick` experiment, run every job as a separate process (some at
//! once, one twice at the same time, one again once done, indices from the flag and from the
//! Slurm and Kubernetes variables), `merge`, and compare with the single-process run (the same
//! `config.json`, `metrics.csv` byte for byte, `summary.json` but for its wall time, the same
//! figures); and the refusals: a job index out of range or missing, a merge with unfinished jobs,
//! a plan into a non-empty folder.

mod common;

use std::path::Path;
use std::process::{Child, Command, Stdio};

use common::{bin, refused, run, succeeded};

fn summary_without_wall(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_seconds");
    // warm-start names the agent file it started from, inside its own run folder.
    if let Some(d) = v.get_mut("details").and_then(|d| d.as_object_mut()) {
        let from = d.remove("from");
        if let Some(f) = from {
            let f = f.as_str().unwrap().to_string();
            assert!(f.ends_with("checkpoints/curriculum.ckpt"), "{f}");
        }
    }
    v
}

/// The figures at the top of a run folder.
fn figures(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png") || n.ends_with(".svg"))
        .collect();
    names.sort();
    names
}

/// Starts `command` with its output captured.
fn started(command: &mut Command) -> Child {
    command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Starts job `index` of the planned run in `dir`, the index given by the flag.
fn job(dir: &Path, index: usize) -> Child {
    started(bin().args(["job", dir.to_str().unwrap(), "--index", &index.to_string()]))
}

/// Starts job `index` of the planned run in `dir`, the index given by the scheduler's
/// variable `var`.
fn job_by_variable(dir: &Path, var: &str, index: usize) -> Child {
    started(
        bin()
            .args(["job", dir.to_str().unwrap()])
            .env(var, index.to_string()),
    )
}

/// Plans `experiment --quick` (with `extra` flags) into `planned`, runs its jobs, merges, and
/// compares with the single-process run in `whole`; both are in the temporary folder returned.
fn plan_run_merge(experiment: &str, extra: &[&str]) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join(format!("{experiment}-whole"));
    let planned = tmp.path().join(format!("{experiment}-planned"));
    let flags = |out: &Path| {
        let mut v = vec![experiment, "--quick", "--threads", "1"];
        v.extend_from_slice(extra);
        v.push("--out");
        v.push(out.to_str().unwrap());
        v.into_iter().map(String::from).collect::<Vec<_>>()
    };
    succeeded(
        bin().args(flags(&whole)).output().unwrap(),
        "single-process run",
    );
    let said = succeeded(
        bin()
            .arg("plan")
            .args(flags(&planned))
            .args(["--slurm", "--k8s", "--pvc", "test-runs"])
            .output()
            .unwrap(),
        "plan",
    );
    assert!(said.contains("planned "), "{said}");
    // The run folder's record is the one the experiment itself writes.
    assert_eq!(
        std::fs::read_to_string(whole.join("config.json")).unwrap(),
        std::fs::read_to_string(planned.join("config.json")).unwrap()
    );
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(planned.join("jobs.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let n = lines.len();
    assert!(n >= 2, "{n} jobs");
    let mut ids = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["index"], i);
        let id = l["id"].as_str().unwrap();
        assert!(
            id.len() == 16 && id.chars().all(|c| c.is_ascii_hexdigit()),
            "{id}"
        );
        ids.push(id.to_string());
        let cmd = l["command"].as_str().unwrap();
        assert!(cmd.ends_with(&format!(" --index {i}")), "{cmd}");
        assert!(l["name"].as_str().is_some_and(|s| !s.is_empty()));
    }
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), n, "job ids are unique");
    let commands = std::fs::read_to_string(planned.join("commands.txt")).unwrap();
    assert_eq!(commands.lines().count(), n);
    let sbatch = std::fs::read_to_string(planned.join("slurm.sbatch")).unwrap();
    assert!(
        sbatch.contains(&format!("#SBATCH --array=0-{}\n", n - 1)),
        "{sbatch}"
    );
    let submit = std::fs::read_to_string(planned.join("submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterok:"), "{submit}");
    let yaml = std::fs::read_to_string(planned.join("job.yaml")).unwrap();
    assert!(
        yaml.contains(&format!("completions: {n}\n")) && yaml.contains("completionMode: Indexed"),
        "{yaml}"
    );
    assert!(yaml.contains("claimName: \"test-runs\""), "{yaml}");
    assert!(planned.join("merge.yaml").is_file());

    // Refusals before any job ran.
    let dir = planned.to_str().unwrap();
    let err = refused(run(&["merge", dir]), "early merge");
    assert!(
        err.contains(&format!("{n} of {n} jobs have not finished")),
        "{err}"
    );
    assert!(
        err.contains(lines[0]["name"].as_str().unwrap()),
        "the missing jobs are named: {err}"
    );
    let err = refused(run(&["job", dir, "--index", &n.to_string()]), "index n");
    assert!(
        err.contains("out of range") && err.contains(&format!("{n} jobs")),
        "{err}"
    );
    let err = refused(run(&["job", dir]), "no index");
    assert!(err.contains("no job index"), "{err}");
    let err = refused(
        bin()
            .args(["job", dir])
            .env("SLURM_ARRAY_TASK_ID", "x1")
            .output()
            .unwrap(),
        "bad index",
    );
    assert!(err.contains("SLURM_ARRAY_TASK_ID"), "{err}");
    let err = refused(
        bin().arg("plan").args(flags(&planned)).output().unwrap(),
        "plan into a non-empty folder",
    );
    assert!(err.contains("already holds"), "{err}");

    // Job 0 twice at the same time, then the others two at a time; the last two take their
    // index from the Slurm and the Kubernetes variable.
    let (first, second) = (job(&planned, 0), job(&planned, 0));
    for c in [first, second] {
        succeeded(c.wait_with_output().unwrap(), "job 0 (twice at once)");
    }
    let rest: Vec<usize> = (1..n).collect();
    for pair in rest.chunks(2) {
        let children: Vec<Child> = pair
            .iter()
            .map(|&i| {
                if i == n - 1 && n > 2 {
                    job_by_variable(&planned, "SLURM_ARRAY_TASK_ID", i)
                } else if i == n - 2 && n > 3 {
                    job_by_variable(&planned, "JOB_COMPLETION_INDEX", i)
                } else {
                    job(&planned, i)
                }
            })
            .collect();
        for (c, &i) in children.into_iter().zip(pair) {
            let said = succeeded(c.wait_with_output().unwrap(), &format!("job {i}"));
            assert!(said.contains(&format!("job {i} (")), "{said}");
        }
    }
    // A finished job run again does nothing.
    let said = succeeded(job(&planned, 0).wait_with_output().unwrap(), "job 0 again");
    assert!(said.contains("done already"), "{said}");

    succeeded(run(&["merge", dir]), "merge");
    let a = std::fs::read(whole.join("metrics.csv")).unwrap();
    let b = std::fs::read(planned.join("metrics.csv")).unwrap();
    assert!(!a.is_empty() && a == b, "metrics.csv differs after merging");
    assert_eq!(summary_without_wall(&whole), summary_without_wall(&planned));
    let figs = figures(&whole);
    assert!(!figs.is_empty());
    assert_eq!(figs, figures(&planned));
    // The merged run is a finished run: `report` reads it.
    succeeded(run(&["report", dir]), "report");
    tmp
}

#[test]
fn a_planned_grid_merges_to_the_single_process_run() {
    plan_run_merge("grid", &[]);
}

/// Two seeds: each seed's agents and baseline chunks are jobs of their own.
#[test]
fn a_planned_zero_shot_run_of_two_seeds_merges_to_the_single_process_run() {
    let tmp = plan_run_merge("zero-shot", &["--seeds", "2"]);
    // The summary gives each seed's score, the IQM and bootstrap intervals around the mean.
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tmp.path().join("zero-shot-whole/summary.json")).unwrap(),
    )
    .unwrap();
    for a in summary["agents"].as_array().unwrap() {
        assert_eq!(a["seeds"].as_array().unwrap().len(), 2, "{a}");
        let mean = a["mean_normalised"].as_f64().unwrap();
        let ci: Vec<f64> = a["ci95_mean_normalised"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!(ci[0] <= mean + 1e-12 && mean <= ci[1] + 1e-12, "{a}");
        assert!(a["iqm_normalised"].as_f64().unwrap().is_finite(), "{a}");
    }
}

#[test]
fn a_planned_linear_run_merges_to_the_single_process_run() {
    plan_run_merge("linear", &[]);
}

/// Its pretraining runs inside `plan`; the fine-tuned agents and the baselines are the jobs.
#[test]
fn a_planned_warm_start_merges_to_the_single_process_run() {
    plan_run_merge("warm-start", &[]);
}

#[test]
fn a_folder_that_is_not_planned_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let unplanned = tmp.path().join("run");
    succeeded(
        bin()
            .args(["zero-shot", "--quick", "--steps", "200", "--baselines", "0"])
            .args(["--out", unplanned.to_str().unwrap()])
            .output()
            .unwrap(),
        "zero-shot",
    );
    let err = refused(
        run(&["merge", unplanned.to_str().unwrap()]),
        "merge of an unplanned run",
    );
    assert!(err.contains("no jobs.jsonl"), "{err}");
    let err = refused(
        run(&[
            "job",
            tmp.path().join("none").to_str().unwrap(),
            "--index",
            "0",
        ]),
        "job of no folder",
    );
    assert!(err.contains("no config.json"), "{err}");
    // A run of a command that is not split into jobs.
    let other = tmp.path().join("policies");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(
        other.join("config.json"),
        r#"{"experiment": "policies", "config": {}}"#,
    )
    .unwrap();
    let err = refused(
        run(&["merge", other.to_str().unwrap()]),
        "merge of a policies run",
    );
    assert!(err.contains("not split into jobs"), "{err}");
}
