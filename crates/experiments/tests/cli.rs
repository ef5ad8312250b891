//! The `experiments` binary end to end: the language and oracle commands, their errors, a smoke
//! test of every subcommand at `--quick` scale (checking the files each promises), and
//! reproducibility of a run from its seed.

mod common;

use std::path::{Path, PathBuf};

use common::{input_error, ok, quick_with_config, run};

fn json(args: &[&str]) -> serde_json::Value {
    let text = ok(args);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{args:?}: {e}: {text}"))
}

/// `query --agent AGENT SPEC --json`.
fn query(agent: &str, spec: &str) -> serde_json::Value {
    json(&["query", "--agent", agent, spec, "--json"])
}

#[test]
fn spec_check_prints_canonical_form_and_tokens() {
    let v = json(&["spec", "check", "o2 ≥ 1 ∧ (o1 ∨ -o3)", "--json"]);
    assert_eq!(v["spec"], "o2 >= 1 & (o1 | !o3)");
    let tokens: Vec<&str> = v["tokens"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    assert_eq!(
        tokens,
        ["o2", ">=", "1", "&", "(", "o1", "|", "!", "o3", ")"]
    );
}

#[test]
fn spec_eval_follows_the_papers_semantics() {
    for (spec, reward, want) in [
        ("o1 >= .8 & o3 <= .6", "0.9,0.2,0.5", 1.0),
        ("o1 >= .8 & o3 <= .6", "0.7,0.2,0.5", 0.0),
        ("o1 | !o2", "0.2,0.9", 0.2),
        ("o1 & o2", "0.2,0.9", 0.2),
        ("not o2 or o1 <= .3", "0.5,0.25", 0.75),
        ("o3", "0,0,1", 1.0),
    ] {
        let v = json(&["spec", "eval", spec, "--reward", reward, "--json"]);
        let got = v["value"].as_f64().unwrap();
        assert!((got - want).abs() < 1e-6, "{spec} on {reward}: {got}");
    }
}

#[test]
fn bad_specs_exit_2_with_a_caret_and_distinct_messages() {
    let cases: &[&[&str]] = &[
        &["spec", "check", ""],
        &["spec", "check", "o0"],
        &["spec", "check", "o7", "--objectives", "3"],
        &["spec", "check", "o1 >= 1.5"],
        &["spec", "check", "o1 >="],
        &["spec", "check", "o1 & & o2"],
        &["spec", "check", "(o1 | o2"],
        &["spec", "check", "o1 o2"],
        &["spec", "check", "!(o1 & o2)"],
        &["spec", "check", "o1 $ o2"],
        &["spec", "eval", "o4", "--reward", "0.1,0.2,0.3"],
    ];
    let mut first_lines = Vec::new();
    for args in cases {
        let err = input_error(args);
        assert!(
            err.contains('^') || err.contains('|'),
            "{args:?}: no caret in\n{err}"
        );
        first_lines.push(err.lines().next().unwrap_or_default().to_string());
    }
    let mut unique = first_lines.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), first_lines.len(), "{first_lines:#?}");
}

#[test]
fn huge_and_deep_inputs_do_not_crash() {
    let deep = format!("{}o1{}", "(".repeat(10_000), ")".repeat(10_000));
    let out = run(&["spec", "check", &deep, "--json"]);
    assert!(out.status.code() == Some(0) || out.status.code() == Some(2));
    let long = "o1 & ".repeat(20_000) + "o2";
    let out = run(&["spec", "check", &long]);
    assert!(out.status.code() == Some(0) || out.status.code() == Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.len() < 5_000,
        "error output is bounded: {} bytes",
        err.len()
    );
}

#[test]
fn bad_rewards_and_maps_are_input_errors() {
    input_error(&["spec", "eval", "o1", "--reward", "1.5"]);
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("bad.txt");
    std::fs::write(&map, "...\n.x.\n..H\n").unwrap();
    let map = map.to_str().unwrap();
    let err = input_error(&["oracle", "--map", map, "--objectives", "2", "--spec", "o1"]);
    assert!(err.contains("line 2") && err.contains("column 2"), "{err}");
}

#[test]
fn oracle_gives_the_reference_figures() {
    let v = json(&[
        "oracle",
        "--size",
        "12",
        "--objectives",
        "3",
        "--spec",
        "o3",
        "--json",
    ]);
    assert!((v["optimum"].as_f64().unwrap() - 33.88).abs() < 0.005);
    assert!((v["random"].as_f64().unwrap() - 18.00).abs() < 0.005);
    assert_eq!(v["policy"].as_array().unwrap().len(), 144);
    let v = json(&["oracle", "--spec", "o1 >= .8 & o3 <= .6", "--json"]);
    assert!((v["optimum"].as_f64().unwrap() - 32.90).abs() < 0.005);
    assert!((v["random"].as_f64().unwrap() - 6.25).abs() < 0.005);
}

fn is_png(p: &Path) -> bool {
    std::fs::read(p).is_ok_and(|b| b.starts_with(&[0x89, b'P', b'N', b'G']))
}

fn is_svg(p: &Path) -> bool {
    std::fs::read_to_string(p).is_ok_and(|s| s.contains("<svg"))
}

fn assert_figure(dir: &Path, stem: &str) {
    assert!(
        is_png(&dir.join(format!("{stem}.png"))),
        "{stem}.png in {}",
        dir.display()
    );
    assert!(
        is_svg(&dir.join(format!("{stem}.svg"))),
        "{stem}.svg in {}",
        dir.display()
    );
}

fn assert_run_folder(dir: &Path) {
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).unwrap()).unwrap();
    assert!(
        cfg["config"].is_object(),
        "config.json records the configuration"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["experiment"].is_string());
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let mut lines = metrics.lines();
    assert_eq!(
        lines.next().unwrap(),
        "agent,seed,step,spec,sampled,exact,normalised,optimum,random"
    );
    assert!(lines.count() > 0, "metrics.csv has rows");
    let leftovers: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn env_show_and_dump() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    ok(&[
        "env",
        "show",
        "--size",
        "12",
        "--objectives",
        "3",
        "--out",
        out,
    ]);
    assert_figure(dir.path(), "env-12x12-3obj");
    let v = json(&["env", "dump", "--size", "5", "--objectives", "2", "--json"]);
    assert_eq!(v["cells"].as_array().unwrap().len(), 25);
    assert_eq!(v["objectives"].as_array().unwrap().len(), 2);
}

#[test]
fn every_experiment_runs_at_quick_scale() {
    let root = tempfile::tempdir().unwrap();
    let p = |name: &str| root.path().join(name);
    let s = |name: &str| p(name).to_str().unwrap().to_string();

    ok(&["zero-shot", "--quick", "--out", &s("zs")]);
    assert_run_folder(&p("zs"));
    for m in ["sampled", "exact", "normalised"] {
        assert_figure(&p("zs"), &format!("zero-shot-{m}"));
    }
    let ckpt = p("zs").join("checkpoints/curriculum.ckpt");
    assert!(ckpt.exists());
    assert!(p("zs").join("checkpoints/no-curriculum.ckpt").exists());

    let q = json(&[
        "query",
        "--agent",
        ckpt.to_str().unwrap(),
        "o1 >= .8 & o3 <= .6",
        "--json",
        "--plot",
        &s("q"),
    ]);
    assert_eq!(q["spec"], "o1 >= .8 & o3 <= .6");
    assert!(q["optimum"].as_f64().unwrap() > q["random"].as_f64().unwrap());
    assert_figure(&p("q"), "query");
    // Any constant in [0, 1] is read by value, off the tenths grid too.
    let q = query(ckpt.to_str().unwrap(), "o1 >= .55");
    assert_eq!(q["spec"], "o1 >= .55");
    assert!(q["normalised"].as_f64().unwrap().is_finite());
    // A spec the agent cannot take: the spec-lang error with a caret, exit code 2.
    let err = input_error(&["query", "--agent", ckpt.to_str().unwrap(), "o1 >= 1.5"]);
    assert!(err.contains('^'));
    input_error(&["query", "--agent", s("zs/config.json").as_str(), "o1"]);
    // A corrupt agent file (cut short, 16 bytes of 0xFF in the middle, one bit flipped in the
    // weights, a trailing byte, an edited step count) is bad input: exit code 2 with a message
    // naming the file and the problem, never a panic.
    let bytes = std::fs::read(&ckpt).unwrap();
    let mid = bytes.len() / 2;
    let mut ff = bytes.clone();
    ff[mid..mid + 16].fill(0xFF);
    let mut flipped = bytes.clone();
    flipped[mid] ^= 0x10;
    let mut longer = bytes.clone();
    longer.push(0);
    let (mut meta, ck) = agent::agentfile::from_bytes(&bytes).unwrap();
    let step = format!("\"step\":{}", meta.step);
    let at = bytes
        .windows(step.len())
        .position(|w| w == step.as_bytes())
        .unwrap();
    let mut edited = bytes.clone();
    edited[at + step.len() - 1] = if edited[at + step.len() - 1] == b'1' {
        b'2'
    } else {
        b'1'
    };
    for (name, body, why) in [
        ("truncated.ckpt", bytes[..mid].to_vec(), "truncated"),
        ("ff.ckpt", ff, "corrupt"),
        ("flipped.ckpt", flipped, "corrupt"),
        ("longer.ckpt", longer, "trailing"),
        ("edited.ckpt", edited, "corrupt"),
    ] {
        let path = p("zs").join(name);
        std::fs::write(&path, body).unwrap();
        let err = input_error(&["query", "--agent", path.to_str().unwrap(), "o1"]);
        assert!(err.contains(path.to_str().unwrap()), "{name}: {err}");
        assert!(err.contains(why), "{name}: {err}");
    }
    // An agent file of an unknown kind, well formed, is refused by name, listing the kinds; so
    // is one of a known kind holding another kind's checkpoint.
    let foreign_ckpt = p("zs").join("foreign.ckpt");
    for (kind, why) in [
        (
            "banana",
            "unknown agent kind `banana` (known: logic, sf-gpi)",
        ),
        (
            "sf-gpi",
            "a `sf-gpi` agent holding the checkpoint of a `logic` run",
        ),
    ] {
        meta.kind = kind.into();
        let bytes = agent::agentfile::to_bytes(&meta, &ck).unwrap();
        std::fs::write(&foreign_ckpt, bytes).unwrap();
        let err = input_error(&["query", "--agent", foreign_ckpt.to_str().unwrap(), "o1"]);
        assert!(err.contains(why), "{err}");
    }
    // The commands that read the agent file: `CMD --quick FLAG <agent file> --out <folder OUT>`.
    let agent_file = ckpt.to_str().unwrap();
    let with_agent = |cmd: &str, flag: &str, out: &str| {
        ok(&[cmd, "--quick", flag, agent_file, "--out", &s(out)]);
    };

    with_agent("warm-start", "--from", "ws");
    assert_run_folder(&p("ws"));
    assert_figure(&p("ws"), "warm-start-normalised");

    ok(&["linear", "--quick", "--out", &s("lin")]);
    assert_run_folder(&p("lin"));
    assert_figure(&p("lin"), "linear-normalised");
    assert_figure(&p("lin"), "linear-final");
    let metrics = std::fs::read_to_string(p("lin").join("metrics.csv")).unwrap();
    for agent in [
        "logic (scored by logic)",
        "logic (scored by weights)",
        "linear (scored by logic)",
        "linear (scored by weights)",
    ] {
        assert!(metrics.contains(agent), "{agent}");
    }
    // Only the logic agent is saved (an agent file holds a logic agent).
    let logic_ckpt = p("lin").join("checkpoints/logic.ckpt");
    assert!(logic_ckpt.is_file());
    assert!(!p("lin").join("checkpoints/linear.ckpt").exists());

    ok(&["grid", "--quick", "--out", &s("grid")]);
    assert_run_folder(&p("grid"));
    assert_figure(&p("grid"), "grid-sampled");
    assert_figure(&p("grid"), "grid-normalised");

    with_agent("policies", "--agent", "pol");
    assert_run_folder(&p("pol"));
    assert_figure(&p("pol"), "policies");
    let pol: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p("pol").join("policies.json")).unwrap())
            .unwrap();
    assert_eq!(
        pol.as_array().unwrap().len(),
        3,
        "the paper's three specs by default"
    );

    with_agent("encodings", "--agent", "enc");
    for f in ["interpolation", "tsne", "equivalent"] {
        assert_figure(&p("enc"), f);
    }
    let tsne = std::fs::read_to_string(p("enc").join("tsne.csv")).unwrap();
    assert_eq!(
        tsne.lines().count(),
        1 + 8 * 12,
        "8 buckets of 12 in --quick"
    );

    ok(&["report", &s("zs")]);
    let report = std::fs::read_to_string(p("zs").join("report.md")).unwrap();
    assert!(report.contains("zero-shot-normalised.png") && report.contains("| curriculum |"));
    // The comparisons the run invites: one seed gives the differences without intervals.
    assert!(
        report.contains("| curriculum − no-curriculum | ")
            && report.contains("| baseline − curriculum | "),
        "{report}"
    );

    // `--replot` redraws the curves of every kind of run from its metrics.csv.
    for (run_dir, stems) in [
        (
            "zs",
            &[
                "zero-shot-sampled",
                "zero-shot-exact",
                "zero-shot-normalised",
            ][..],
        ),
        ("ws", &["warm-start-normalised"][..]),
        ("lin", &["linear-normalised", "linear-final"][..]),
        ("grid", &["grid-sampled", "grid-normalised"][..]),
    ] {
        for stem in stems {
            for ext in ["png", "svg"] {
                std::fs::remove_file(p(run_dir).join(format!("{stem}.{ext}"))).unwrap();
            }
        }
        ok(&["report", "--replot", &s(run_dir)]);
        for stem in stems {
            assert_figure(&p(run_dir), stem);
        }
    }
    // A run whose figures do not come from metrics.csv is refused by name, nothing written.
    let err = input_error(&["report", "--replot", &s("pol")]);
    assert!(err.contains("not `policies`"), "{err}");
    assert!(!p("pol").join("report.md").exists());

    let b = json(&["bench", "--quick", "--json"]);
    assert!(b["train_updates_per_s"].as_f64().unwrap() > 0.0);
    assert!(b["baseline_updates_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(b["baseline_networks"], 25, "zero-shot's baseline chunk");

    ok(&["specs", "verify"]);
}

#[test]
fn the_same_seed_gives_the_same_metrics() {
    let root = tempfile::tempdir().unwrap();
    let go = |name: &str, seed: &str| {
        let out = root.path().join(name);
        ok(&[
            "zero-shot",
            "--quick",
            "--seed",
            seed,
            "--out",
            out.to_str().unwrap(),
        ]);
        std::fs::read_to_string(out.join("metrics.csv")).unwrap()
    };
    let a = go("a", "7");
    let b = go("b", "7");
    assert_eq!(a, b, "same seed, same metrics.csv");
    let c = go("c", "8");
    assert_ne!(a, c, "another seed gives other numbers");
    // The thread count does not change the numbers either.
    let out = root.path().join("d");
    ok(&[
        "zero-shot",
        "--quick",
        "--seed",
        "7",
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(a, std::fs::read_to_string(out.join("metrics.csv")).unwrap());
}

#[test]
fn a_config_file_sets_fields_and_typos_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("c.toml");
    std::fs::write(
        &cfg,
        "test_specs = 2\nbaselines = 1\n[train]\ngamma = 0.9\n",
    )
    .unwrap();
    let out = dir.path().join("run");
    ok(&quick_with_config(&cfg, &out));
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(rec["config"]["test_specs"], 2);
    assert_eq!(rec["config"]["train"]["gamma"], 0.9);
    std::fs::write(&cfg, "tset_specs = 2\n").unwrap();
    let err = input_error(&quick_with_config(&cfg, &out));
    assert!(err.contains("tset_specs"));
}

#[test]
fn the_mo_gymnasium_worlds_run_by_name() {
    // The exact oracle of the ports.
    let v = json(&[
        "oracle",
        "--env",
        "resource-gathering",
        "--spec",
        "o2 & o3",
        "--json",
    ]);
    assert_eq!(v["env"], "resource-gathering");
    assert_eq!(v["objectives"], 3);
    assert_eq!(v["horizon"], 100);
    let (opt, rnd) = (
        v["optimum"].as_f64().unwrap(),
        v["random"].as_f64().unwrap(),
    );
    assert!(opt > rnd && rnd > 0.0 && opt <= 1.0, "{v}");
    // A zero-shot run end to end, with exact scores and figures.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("zs-rg");
    let d = dir.to_str().unwrap();
    quick_zero_shot("resource-gathering", d);
    assert_run_folder(&dir);
    let rows = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert!(rows.lines().count() > 3, "{rows}");
    let cfg = std::fs::read_to_string(dir.join("config.json")).unwrap();
    assert!(cfg.contains("\"resource-gathering\""), "{cfg}");
    // Its agent answers `query` with exact scores, and warm-starts in its own world.
    let ckpt = dir.join("checkpoints/curriculum.ckpt");
    let c = ckpt.to_str().unwrap();
    let q = query(c, "o2 & -o3");
    assert_eq!(q["env"], "resource-gathering", "{q}");
    let norm = q["normalised"].as_f64().unwrap();
    assert!(norm.is_finite() && norm <= 1.0 + 1e-9, "{q}");
    assert!(q["reached_states"].as_u64().unwrap() > 0, "{q}");
    let ws = tmp.path().join("ws-rg");
    ok(&[
        "warm-start",
        "--quick",
        "--from",
        c,
        "--out",
        ws.to_str().unwrap(),
    ]);
    assert_run_folder(&ws);
    // `query --plot`, `policies` and `encodings` draw the agent's most likely paths on the
    // port's map.
    let drawn = tmp.path().join("drawn");
    ok(&[
        "query",
        "--agent",
        c,
        "o1",
        "--plot",
        drawn.to_str().unwrap(),
    ]);
    assert!(drawn.join("query.png").is_file());
    let pol = tmp.path().join("pol-rg");
    ok(&[
        "policies",
        "--agent",
        c,
        "--spec",
        "o1",
        "--spec",
        "o2 & o3",
        "--out",
        pol.to_str().unwrap(),
    ]);
    assert!(pol.join("policies.png").is_file() && pol.join("metrics.csv").is_file());
    let drawn: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(pol.join("policies.json")).unwrap()).unwrap();
    assert_eq!(drawn.as_array().unwrap().len(), 2);
    assert!(
        !drawn[0]["likely_path"].as_array().unwrap().is_empty(),
        "{drawn}"
    );
    let enc = tmp.path().join("enc-rg");
    ok(&[
        "encodings",
        "--agent",
        c,
        "--quick",
        "--out",
        enc.to_str().unwrap(),
    ]);
    for figure in ["interpolation.png", "tsne.png", "equivalent.png"] {
        assert!(enc.join(figure).is_file(), "encodings drew no {figure}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(enc.join("summary.json")).unwrap()).unwrap();
    let diff = summary["equivalent_value_max_abs_diff"].as_f64().unwrap();
    assert!(diff.is_finite() && diff >= 0.0, "{summary}");
    // `env show` draws a port's map, one panel per objective.
    let shown = tmp.path().join("shown");
    ok(&[
        "env",
        "show",
        "--env",
        "four-room",
        "--out",
        shown.to_str().unwrap(),
    ]);
    assert!(shown.join("env-four-room.png").is_file() && shown.join("env-four-room.svg").is_file());
    // The linear agent against the logic agent, both scored exactly by the tabular oracle.
    let lin = tmp.path().join("lin-rg");
    ok(&[
        "linear",
        "--quick",
        "--env",
        "resource-gathering",
        "--out",
        lin.to_str().unwrap(),
    ]);
    assert_run_folder(&lin);
    let rows = std::fs::read_to_string(lin.join("metrics.csv")).unwrap();
    assert!(rows.contains("linear (scored by weights)"), "{rows}");
    assert!(rows.contains("logic (scored by logic)"), "{rows}");
    // Bad names and missing files are input errors naming the problem.
    for args in [
        &["oracle", "--env", "mars", "--spec", "o1"][..],
        &[
            "zero-shot",
            "--quick",
            "--env",
            "four-room",
            "--config",
            "/nonexistent",
        ],
    ] {
        let err = input_error(args);
        assert!(err.contains("error"), "{args:?}: {err}");
    }
    let out = run(&["oracle", "--env", "mars", "--spec", "o1"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("mars"));
}

/// `zero-shot --quick` in the built-in world `env`, into the folder `out`.
fn quick_zero_shot(env: &str, out: &str) {
    ok(&["zero-shot", "--quick", "--env", env, "--out", out]);
}

/// The keys of a JSON object, in order.
fn keys(v: &serde_json::Value) -> Vec<String> {
    v.as_object().unwrap().keys().cloned().collect()
}

#[test]
fn sf_gpi_agents_answer_on_grids_and_ports_and_refuse_what_only_logic_agents_have() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path();
    let s = |name: &str| dir.join(name).display().to_string();
    ok(&["zero-shot", "--quick", "--out", &s("zs")]);
    let (sf, logic) = (
        s("zs/checkpoints/sf-gpi.ckpt"),
        s("zs/checkpoints/curriculum.ckpt"),
    );
    // A grid: the fields of a logic agent's answer, a policy on every cell, text and plot.
    let spec = "o1 >= .8 & o3 <= .6";
    let q = json(&["query", "--agent", &sf, spec, "--json", "--plot", &s("q")]);
    assert_eq!(keys(&q), keys(&query(&logic, spec)));
    assert_eq!(q["policy"].as_array().unwrap().len(), 25);
    assert!(q["normalised"].as_f64().unwrap().is_finite());
    assert_figure(&dir.join("q"), "query");
    let text = ok(&["query", "--agent", &sf, spec]);
    assert!(
        text.contains("greedy policy:") && text.contains("sf-gpi"),
        "{text}"
    );
    // A port: its most likely path.
    quick_zero_shot("resource-gathering", &s("rg"));
    let port = s("rg/checkpoints/sf-gpi.ckpt");
    let q = query(&port, "o2 & !o1");
    let like = query(&s("rg/checkpoints/curriculum.ckpt"), "o2 & !o1");
    assert_eq!(keys(&q), keys(&like));
    assert_eq!(q["env"], "resource-gathering");
    assert!(!q["likely_path"].as_array().unwrap().is_empty());
    assert!(ok(&["query", "--agent", &port, "o2"]).contains("most likely path"));
    // `agents score`, `export` and `check` score it as `query` does.
    let sc = json(&["agents", "score", &sf, "--count", "2", "--json"]);
    let first = &sc["scores"][0];
    let q = query(&sf, first["spec"].as_str().unwrap());
    assert_eq!(q["normalised"], first["normalised"]);
    let ship = s("ship");
    ok(&[
        "agents", "export", &sf, "--name", "sf", "--specs", "2", "--to", &ship,
    ]);
    ok(&["agents", "check", "--dir", &ship]);
    // The exported file is the compact form (experience and greedy policies, features rebuilt
    // on loading): smaller, and it answers as agents.json records.
    let shipped = format!("{ship}/sf.ckpt");
    let size = |p: &str| std::fs::metadata(p).unwrap().len();
    assert!(
        size(&shipped) * 4 < size(&sf),
        "{} vs {}",
        size(&shipped),
        size(&sf)
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{ship}/agents.json")).unwrap())
            .unwrap();
    let recorded = &manifest["agents"][0]["test_specs"][0];
    let q = query(&shipped, recorded["spec"].as_str().unwrap());
    assert_eq!(q["normalised"], recorded["normalised"]);
    assert_eq!(keys(&q), keys(&query(&sf, spec)));
    // Encodings need a logic agent: exit 2 naming the file and its kind.
    let err = input_error(&["encodings", "--quick", "--agent", &sf, "--out", &s("enc")]);
    assert!(
        err.contains(&format!(
            "`encodings` needs a logic agent; `{sf}` is an sf-gpi agent"
        )),
        "{err}"
    );
    assert!(
        !dir.join("enc").exists(),
        "refused before the run folder is made"
    );
    // A warm start from it (the spec as one more policy) beside the baselines, from the shipped
    // compact file too.
    for (from, out) in [(&sf, "ws"), (&shipped, "ws-shipped")] {
        ok(&["warm-start", "--quick", "--from", from, "--out", &s(out)]);
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(out).join("summary.json")).unwrap(),
        )
        .unwrap();
        let agents: Vec<&str> = summary["agents"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a["agent"].as_str().unwrap())
            .collect();
        assert_eq!(agents, ["warm start", "baseline"], "{summary}");
        assert_figure(&dir.join(out), "warm-start-normalised");
    }
    // `policies` draws an agent of any kind.
    ok(&["policies", "--quick", "--agent", &sf, "--out", &s("pol")]);
    assert_figure(&dir.join("pol"), "policies");
}

#[test]
fn shipped_agents_answer_by_name_with_their_recorded_scores() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/agents");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("agents.json")).unwrap()).unwrap();
    let agents = manifest["agents"].as_array().unwrap();
    assert!(
        agents.iter().any(|a| a["name"] == "12x12-o3"),
        "zero-shot's agent is shipped"
    );
    // Every shipped agent scores as recorded (by the scorer that recorded it).
    ok(&["agents", "check"]);
    // The README's table of shipped agents lists each one with its recorded test mean.
    let readme = std::fs::read_to_string(root.join("../../README.md")).unwrap();
    for a in agents {
        let name = a["name"].as_str().unwrap();
        let row = readme
            .lines()
            .find(|l| l.starts_with(&format!("| `{name}` |")))
            .unwrap_or_else(|| panic!("README has no row for the shipped agent {name}"));
        if let Some(mean) = a["test_mean"].as_f64() {
            assert!(
                row.contains(&format!("{mean:.3}")),
                "{name}: {row} lacks {mean:.3}"
            );
        }
    }
    // `query` by short name, scored by the world's scorer.
    for a in agents.iter().filter(|a| a["env"] == "nav-12x12") {
        let name = a["name"].as_str().unwrap();
        for s in a["test_specs"].as_array().unwrap().iter().take(2) {
            let q = query(name, s["spec"].as_str().unwrap());
            let (now, was) = (
                q["normalised"].as_f64().unwrap(),
                s["normalised"].as_f64().unwrap(),
            );
            assert!((now - was).abs() < 1e-6, "{name} {s}: {now} vs {was}");
        }
    }
    let err = input_error(&["query", "--agent", "no-such-agent", "o1"]);
    assert!(err.contains("12x12-o3"));
    // `agents score`: exact scores on the first specs of a shipped test split, any constants;
    // the same spec scores as `query` scores it.
    let sc = json(&[
        "agents",
        "score",
        "12x12-o3",
        "--count",
        "3",
        "--constant-steps",
        "100",
        "--json",
    ]);
    assert_eq!(sc["count"], 3);
    assert_eq!(sc["specs"], "o3-50000-c100.test.txt");
    let first = &sc["scores"][0];
    let q = query("12x12-o3", first["spec"].as_str().unwrap());
    assert!(
        (q["normalised"].as_f64().unwrap() - first["normalised"].as_f64().unwrap()).abs() < 1e-9
    );
    let mean = sc["mean"].as_f64().unwrap();
    let by_hand: f64 = (0..3)
        .map(|i| sc["scores"][i]["normalised"].as_f64().unwrap())
        .sum::<f64>()
        / 3.0;
    assert!((mean - by_hand).abs() < 1e-12);
    for args in [
        &["agents", "score", "12x12-o3", "--constant-steps", "7"][..],
        &[
            "zero-shot",
            "--quick",
            "--constant-steps",
            "7",
            "--out",
            "/nonexistent/x",
        ],
    ] {
        assert!(input_error(args).contains("constants k/7"));
    }
}

#[test]
fn several_seeds_are_the_single_seed_runs_side_by_side() {
    // `--seeds 2` on linear and warm-start: one run folder whose seed 1 scores exactly what a
    // run with `--seed 1` alone scores, with each seed's agent saved.
    let root = tempfile::tempdir().unwrap();
    let s = |name: &str| root.path().join(name).to_str().unwrap().to_string();
    let seeds_of = |dir: &str| -> Vec<(String, u64, f64)> {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(format!("{dir}/summary.json")).unwrap())
                .unwrap();
        let mut out = Vec::new();
        for a in v["agents"].as_array().unwrap() {
            for x in a["seeds"].as_array().unwrap() {
                out.push((
                    a["agent"].as_str().unwrap().to_string(),
                    x["seed"].as_u64().unwrap(),
                    x["mean_normalised"].as_f64().unwrap(),
                ));
            }
        }
        out
    };
    for (cmd, ckpt) in [("linear", "logic"), ("warm-start", "curriculum")] {
        ok(&[
            cmd,
            "--quick",
            "--seeds",
            "2",
            "--out",
            &s(&format!("{cmd}-2")),
        ]);
        ok(&[
            cmd,
            "--quick",
            "--seed",
            "1",
            "--out",
            &s(&format!("{cmd}-1")),
        ]);
        let both = seeds_of(&s(&format!("{cmd}-2")));
        let one = seeds_of(&s(&format!("{cmd}-1")));
        assert_eq!(both.iter().filter(|x| x.1 == 0).count(), one.len(), "{cmd}");
        for x in &one {
            assert!(both.contains(x), "{cmd}: {x:?} not in {both:?}");
        }
        let dir = root.path().join(format!("{cmd}-2/checkpoints"));
        assert!(dir.join(format!("{ckpt}.ckpt")).exists(), "{cmd}");
        assert!(dir.join(format!("{ckpt}-seed1.ckpt")).exists(), "{cmd}");
    }
}
