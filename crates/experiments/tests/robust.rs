//! The `experiments` binary on the inputs a new user gets wrong: run folders that already hold a
//! run, commands that fail on their inputs, cut or empty `metrics.csv` files, absurd counts, a
//! run's own `config.json` fed back, specs that start with `-`, and the wording of errors.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::{bin, input_error, ok, quick_with_config, run, stderr};

/// One `zero-shot --quick` run shared by the tests (in cargo's per-target scratch folder); tests
/// copy it before changing anything.
fn base_run() -> &'static Path {
    static BASE: OnceLock<PathBuf> = OnceLock::new();
    BASE.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("robust-base-run");
        ok(&[
            "zero-shot",
            "--quick",
            "--force",
            "--out",
            dir.to_str().unwrap(),
        ]);
        dir
    })
}

/// A copy of the base run in a fresh temporary folder: the folder (removed when dropped) and
/// the copy in it.
fn base_copy() -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let zs = tmp.path().join("zs");
    copy_dir(base_run(), &zs);
    (tmp, zs)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// Every file under `dir` with its bytes, sorted by path.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                out.push((p, bytes));
            }
        }
    }
    out.sort();
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_failing_command_never_touches_an_existing_run() {
    let (tmp, zs) = base_copy();
    let before = snapshot(&zs);
    let agent = zs.join("checkpoints/curriculum.ckpt");
    // A bad spec, with and without --force: refused before anything is written or deleted.
    for force in [false, true] {
        let mut args = vec!["policies", "--quick", "--spec", "o1 & &", "--out", s(&zs)];
        if force {
            args.push("--force");
        }
        input_error(&args);
        args.extend(["--agent", s(&agent)]);
        input_error(&args);
        assert_eq!(snapshot(&zs), before, "force = {force}");
    }
    // Other inputs that fail: a config typo, a missing agent file, a missing map, too many specs.
    let bad_cfg = tmp.path().join("bad.toml");
    std::fs::write(&bad_cfg, "[train]\nbatchsize = 64\n").unwrap();
    let missing = tmp.path().join("none.ckpt");
    let missing_map = tmp.path().join("none.txt");
    let cfg_arg = ["zero-shot", "--quick", "--force", "--config", s(&bad_cfg)];
    for args in [
        &[&cfg_arg[..], &["--out", s(&zs)]].concat()[..],
        &[
            "warm-start",
            "--quick",
            "--force",
            "--from",
            s(&missing),
            "--out",
            s(&zs),
        ],
        &["query", "--agent", s(&missing), "o1"],
        &[
            "zero-shot",
            "--quick",
            "--force",
            "--test-specs",
            "100000",
            "--out",
            s(&zs),
        ],
    ] {
        input_error(args);
        assert_eq!(snapshot(&zs), before, "{args:?}");
    }
    let map_cfg = tmp.path().join("map.toml");
    std::fs::write(&map_cfg, format!("[run]\nmap = {:?}\n", s(&missing_map))).unwrap();
    let err = input_error(&[
        "linear",
        "--quick",
        "--force",
        "--config",
        s(&map_cfg),
        "--out",
        s(&zs),
    ]);
    assert!(err.contains(s(&missing_map)), "{err}");
    assert_eq!(snapshot(&zs), before);
    // A new folder is not created by a failing command either.
    let fresh = tmp.path().join("fresh");
    input_error(&[
        "policies",
        "--quick",
        "--spec",
        "o1 & &",
        "--out",
        s(&fresh),
    ]);
    assert!(!fresh.exists());
}

#[test]
fn a_non_empty_out_is_refused_without_force() {
    let (tmp, zs) = base_copy();
    let before = snapshot(&zs);
    // Another experiment into a zero-shot run, and the same experiment twice.
    let err = input_error(&["linear", "--quick", "--out", s(&zs)]);
    assert!(
        err.contains("a `zero-shot` run") && err.contains("--force"),
        "{err}"
    );
    let err = input_error(&["zero-shot", "--quick", "--out", s(&zs)]);
    assert!(err.contains("an earlier `zero-shot` run"), "{err}");
    assert_eq!(snapshot(&zs), before);
    // A folder of other files is never used, even with --force.
    let mine = tmp.path().join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep me").unwrap();
    let err = input_error(&["linear", "--quick", "--force", "--out", s(&mine)]);
    assert!(err.contains("not a run folder"), "{err}");
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt")).unwrap(),
        "keep me"
    );
    // --force replaces the run: none of the old run's files remain beside the new ones.
    ok(&["linear", "--quick", "--force", "--out", s(&zs)]);
    assert!(zs.join("linear-normalised.png").is_file());
    assert!(!zs.join("zero-shot-normalised.png").exists());
    assert!(!zs.join("checkpoints/no-curriculum.ckpt").exists());
    let cfg = std::fs::read_to_string(zs.join("config.json")).unwrap();
    assert!(cfg.contains("\"experiment\": \"linear\""), "{cfg}");
    ok(&["report", s(&zs)]);
    let report = std::fs::read_to_string(zs.join("report.md")).unwrap();
    assert!(!report.contains("zero-shot-"), "{report}");
}

#[test]
fn report_refuses_cut_and_empty_metrics() {
    let (_tmp, zs) = base_copy();
    let metrics = zs.join("metrics.csv");
    let good = std::fs::read_to_string(&metrics).unwrap();
    let figure = zs.join("zero-shot-normalised.png");
    let good_figure = std::fs::read(&figure).unwrap();
    let n = good.lines().count();
    // Cut mid-row (inside the last number), then a short row, then a header only, then empty.
    for (text, want) in [
        (
            good[..good.len() - 3].to_string(),
            format!("metrics.csv:{n}:"),
        ),
        (
            format!("{good}curriculum,0,400,o1,0.5\n"),
            format!("metrics.csv:{}: malformed row", n + 1),
        ),
        (
            format!("{}\n", good.lines().next().unwrap()),
            "no rows".into(),
        ),
        (String::new(), "is empty".into()),
    ] {
        std::fs::write(&metrics, &text).unwrap();
        for replot in [false, true] {
            let mut args = vec!["report", s(&zs)];
            if replot {
                args.insert(1, "--replot");
            }
            let err = input_error(&args);
            assert!(err.contains(&want), "{want}: {err}");
            assert_eq!(std::fs::read(&figure).unwrap(), good_figure, "figure kept");
            assert!(!zs.join("report.md").exists());
        }
    }
    // A run without summary.json is reported as incomplete.
    std::fs::write(&metrics, &good).unwrap();
    std::fs::remove_file(zs.join("summary.json")).unwrap();
    let out = ok(&["report", s(&zs)]);
    assert!(out.contains("incomplete"), "{out}");
    let report = std::fs::read_to_string(zs.join("report.md")).unwrap();
    assert!(report.contains("**incomplete**"), "{report}");
    // A NaN score is not a score; a run with no metrics.csv at all has nothing to report.
    let header = good.lines().next().unwrap();
    std::fs::write(
        &metrics,
        format!("{header}\ncurriculum,0,400,o1,NaN,NaN,NaN,NaN,NaN\n"),
    )
    .unwrap();
    let err = input_error(&["report", s(&zs)]);
    assert!(err.contains("metrics.csv:2: malformed row"), "{err}");
    std::fs::remove_file(&metrics).unwrap();
    let err = input_error(&["report", s(&zs)]);
    assert!(err.contains("no metrics.csv"), "{err}");
}

#[test]
fn a_control_character_in_an_engine_option_is_refused_before_planning() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("planned");
    let err = input_error(&[
        "plan",
        "zero-shot",
        "--quick",
        "--slurm",
        "--sbatch=--time=01:00:00\nrm -rf /",
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("--sbatch") && err.contains("control character"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn absurd_counts_are_refused_up_front() {
    let agent = base_run().join("checkpoints/curriculum.ckpt");
    for (n, want) in [
        ("18446744073709551615", "more than the 1000000 allowed"),
        ("100000000000", "more than the 1000000 allowed"),
        ("0", "must be >= 1"),
    ] {
        let err = input_error(&["query", "--agent", s(&agent), "o1", "--episodes", n]);
        assert!(err.contains(want), "{n}: {err}");
    }
    let tmp = tempfile::tempdir().unwrap();
    let err = input_error(&[
        "specs",
        "generate",
        "--objectives",
        "3",
        "--count",
        "18446744073709551615",
        "--out",
        s(tmp.path()),
    ]);
    assert!(err.contains("--count"), "{err}");
    let cfg = tmp.path().join("c.json");
    std::fs::write(&cfg, r#"{"episodes": 100000000000}"#).unwrap();
    let out = tmp.path().join("run");
    let err = input_error(&quick_with_config(&cfg, &out));
    assert!(err.contains("episodes = 100000000000"), "{err}");
    std::fs::write(&cfg, r#"{"steps": 18446744073709551615}"#).unwrap();
    let err = input_error(&quick_with_config(&cfg, &out));
    assert!(err.contains("steps = 18446744073709551615"), "{err}");
    assert!(!out.exists());
}

#[test]
fn a_runs_config_json_is_accepted_back() {
    let tmp = tempfile::tempdir().unwrap();
    let again = tmp.path().join("again");
    let cfg = base_run().join("config.json");
    ok(&["zero-shot", "--config", s(&cfg), "--out", s(&again)]);
    assert_eq!(
        std::fs::read_to_string(again.join("metrics.csv")).unwrap(),
        std::fs::read_to_string(base_run().join("metrics.csv")).unwrap(),
        "the recorded configuration reproduces the run"
    );
    // Another experiment's record is refused by name.
    let err = input_error(&[
        "linear",
        "--config",
        s(&cfg),
        "--out",
        s(&tmp.path().join("l")),
    ]);
    assert!(err.contains("a `zero-shot` run"), "{err}");
    // Typos in nested tables and duplicate keys are errors, in TOML and JSON alike.
    let t = tmp.path().join("c.toml");
    let j = tmp.path().join("c.json");
    for (path, text, want) in [
        (&t, "[train]\nbatchsize = 64\n", "`train.batchsize`"),
        (&j, r#"{"train": {"batchsize": 64}}"#, "`train.batchsize`"),
        (&t, "seeds = 1\nseeds = 2\n", "duplicate"),
        (&j, r#"{"seeds": 1, "seeds": 2}"#, "duplicate key `seeds`"),
    ] {
        std::fs::write(path, text).unwrap();
        let err = input_error(&[
            "zero-shot",
            "--quick",
            "--config",
            s(path),
            "--out",
            s(&tmp.path().join("x")),
        ]);
        assert!(err.contains(want), "{text}: {err}");
    }
}

#[test]
fn hyphen_leading_specs_are_accepted() {
    let v = ok(&["spec", "check", "-o3", "--json"]);
    assert!(v.contains("\"!o3\""), "{v}");
    assert_eq!(
        ok(&["spec", "eval", "-o3", "--reward", "0.1,0.2,0.25"]).trim(),
        "0.75"
    );
    let err = input_error(&["spec", "eval", "o1", "--reward", "-0.1,0.2"]);
    assert!(err.contains("reward component 1 is -0.1"), "{err}");
    let v = ok(&["oracle", "--spec", "-o3", "--json"]);
    assert!(v.contains("\"spec\":\"!o3\""), "{v}");
    let agent = base_run().join("checkpoints/curriculum.ckpt");
    let v = ok(&["query", "--agent", s(&agent), "-o3", "--json"]);
    assert!(v.contains("\"spec\":\"!o3\""), "{v}");
    let tmp = tempfile::tempdir().unwrap();
    let pol = tmp.path().join("pol");
    ok(&[
        "policies",
        "--quick",
        "--agent",
        s(&agent),
        "--spec",
        "-o3",
        "--out",
        s(&pol),
    ]);
    let json = std::fs::read_to_string(pol.join("policies.json")).unwrap();
    assert!(json.contains("\"spec\": \"!o3\""), "{json}");
}

#[test]
fn messages_name_the_real_problem() {
    let err = input_error(&["oracle", "--size", "7", "--spec", "o1"]);
    assert_eq!(err.matches("no built-in map of size 7").count(), 1, "{err}");
    assert_eq!(err.matches("built-in sizes").count(), 1, "{err}");
    let err = input_error(&["spec", "eval", "o3", "--reward", "0.1,0.2"]);
    assert!(err.contains("the reward vector has 2 values"), "{err}");
    assert!(!err.contains("environment"), "{err}");
    let tmp = tempfile::tempdir().unwrap();
    let err = input_error(&[
        "zero-shot",
        "--quick",
        "--test-specs",
        "100000",
        "--out",
        s(&tmp.path().join("z")),
    ]);
    assert!(err.contains("has 10000 test specs"), "{err}");
    // I/O errors name the path and the cause.
    let file = tmp.path().join("plain");
    std::fs::write(&file, "x").unwrap();
    let target = file.join("dump.txt");
    let out = run(&["env", "dump", "--size", "5", "--out", s(&target)]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(s(&target)) && !err.contains("os error"),
        "{err}"
    );
    let err = input_error(&["query", "--agent", s(&tmp.path().join("no.ckpt")), "o1"]);
    assert!(
        err.contains("no.ckpt") && err.contains("No such file"),
        "{err}"
    );
    // A flat chain of 1002 terms: refused as too long, at the column of the input.
    let chain = vec!["o1"; 1002].join(" & ");
    let col = chain.match_indices('&').nth(1000).unwrap().0 + 1;
    let err = input_error(&["spec", "check", &chain]);
    assert!(err.contains("chain of more than 1000"), "{err}");
    assert!(err.contains(&format!("spec:1:{col}")), "{err}");
    ok(&["spec", "check", &vec!["o1"; 1001].join(" & ")]);
}

#[test]
fn agents_export_writes_where_told_and_never_replaces_silently() {
    let dir = tempfile::tempdir().unwrap();
    let to = dir.path().join("shipped");
    let export = |extra: &[&str], cwd: &Path| {
        let mut args = vec![
            "agents", "export", "5x5-o2", "--name", "mine", "--specs", "2",
        ];
        args.extend_from_slice(extra);
        bin().args(&args).current_dir(cwd).output().unwrap()
    };
    let out = export(&["--to", s(&to)], dir.path());
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(to.join("mine.ckpt").is_file());
    let manifest = std::fs::read_to_string(to.join("agents.json")).unwrap();
    assert!(manifest.contains("\"mine\""), "{manifest}");
    // The same name again: refused, the folder as it was; with --replace: replaced.
    let before = snapshot(&to);
    let out = export(&["--to", s(&to), "--test-mean", "0.5"], dir.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--replace"), "{}", stderr(&out));
    assert_eq!(snapshot(&to), before);
    let out = export(
        &["--to", s(&to), "--test-mean", "0.5", "--replace"],
        dir.path(),
    );
    assert!(out.status.success(), "{}", stderr(&out));
    let manifest = std::fs::read_to_string(to.join("agents.json")).unwrap();
    assert_eq!(manifest.matches("\"mine\"").count(), 1, "{manifest}");
    // A normalised mean above 1 is not one.
    let out = export(
        &["--to", s(&to), "--test-mean", "7", "--replace"],
        dir.path(),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--test-mean 7"), "{}", stderr(&out));
    // Without --to, outside a checkout: an error that says so, nothing written.
    let out = export(&[], dir.path());
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--to DIR"), "{}", stderr(&out));
    assert!(!dir.path().join("assets").exists());
}

#[test]
fn agents_check_reports_every_agent_past_a_corrupt_one() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/agents");
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("agents");
    std::fs::create_dir_all(&dir).unwrap();
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shipped.join("agents.json")).unwrap())
            .unwrap();
    let keep = ["5x5-o2", "5x5-o4"];
    manifest["agents"]
        .as_array_mut()
        .unwrap()
        .retain(|a| keep.contains(&a["name"].as_str().unwrap()));
    std::fs::write(dir.join("agents.json"), manifest.to_string()).unwrap();
    for name in keep {
        let file = format!("{name}.ckpt");
        std::fs::copy(shipped.join(&file), dir.join(&file)).unwrap();
    }
    ok(&["agents", "check", "--dir", s(&dir)]);
    // The first agent corrupt: the second is still checked, and the failure names the first.
    let first = dir.join("5x5-o2.ckpt");
    let mut bytes = std::fs::read(&first).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&first, bytes).unwrap();
    let out = run(&["agents", "check", "--dir", s(&dir)]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{stdout}\n{err}");
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("5x5-o4") && l.ends_with("ok")),
        "the second agent is checked: {stdout}"
    );
    assert!(
        err.contains("1 of 2 agents cannot be checked") && err.contains("5x5-o2"),
        "{err}"
    );
}

#[test]
fn studies_of_a_two_objective_agent_and_given_specs() {
    let tmp = tempfile::tempdir().unwrap();
    // The paper's default specs name o3: on 2 objectives their counterparts are drawn.
    let pol = tmp.path().join("pol");
    let out = ok(&["policies", "--quick", "--agent", "5x5-o2", "--out", s(&pol)]);
    assert!(out.contains("o1 >= 1 & o2"), "{out}");
    // encodings draws the value maps of the specs given with --spec.
    let enc = tmp.path().join("enc");
    ok(&[
        "encodings",
        "--quick",
        "--agent",
        "5x5-o2",
        "--spec",
        "o1",
        "--spec",
        "o1 & o2",
        "--out",
        s(&enc),
    ]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(enc.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["value_map_specs"],
        serde_json::json!(["o1", "o1 & o2"])
    );
}

#[test]
fn query_on_a_port_agent_shows_its_greedy_path() {
    let tmp = tempfile::tempdir().unwrap();
    let run_dir = tmp.path().join("fr");
    ok(&[
        "zero-shot",
        "--quick",
        "--env",
        "four-room",
        "--out",
        s(&run_dir),
    ]);
    let agent = run_dir.join("checkpoints/curriculum.ckpt");
    let out = ok(&["query", "--agent", s(&agent), "o1 | o2"]);
    let path: Vec<&str> = out
        .lines()
        .skip_while(|l| !l.contains("most likely path"))
        .collect();
    assert!(path.len() >= 2, "the path is listed: {out}");
    assert!(
        path[1].contains("action") && path[1].contains("reward"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&ok(&["query", "--agent", s(&agent), "o1 | o2", "--json"])).unwrap();
    let steps = v["likely_path"].as_array().unwrap();
    assert!(!steps.is_empty() && steps.len() <= 200, "{v}");
    assert_eq!(steps[0]["observation"].as_array().unwrap().len(), 14, "{v}");
    // --plot draws the path on the port's map.
    let plot_dir = tmp.path().join("plot");
    ok(&[
        "query",
        "--agent",
        s(&agent),
        "o1 | o2",
        "--plot",
        s(&plot_dir),
    ]);
    for f in ["query.png", "query.svg"] {
        assert!(plot_dir.join(f).is_file(), "{f}");
    }
}

#[test]
fn a_reader_that_stops_early_ends_the_command_quietly() {
    use std::io::{BufRead, BufReader};
    // A 256x256 map dumps 65,536 lines, far more than a pipe holds.
    let tmp = tempfile::tempdir().unwrap();
    let map = tmp.path().join("big.txt");
    let mut text = String::new();
    for r in 0..256 {
        let row: String = (0..256)
            .map(|c| match (r, c) {
                (0, 0) => '#',
                (255, 255) => 'H',
                _ => '.',
            })
            .collect();
        text.push_str(&row);
        text.push('\n');
    }
    std::fs::write(&map, text).unwrap();
    let mut child = bin()
        .args(["env", "dump", "--map", s(&map)])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(!first.is_empty());
    // stdout is closed here; the command must notice and stop without a panic.
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.code(), Some(141), "{err}");
}
