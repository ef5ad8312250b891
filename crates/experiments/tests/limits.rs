//! The stated limits and the configuration's error messages: sizes that would exhaust memory
//! (networks, updates per round, seeds, maps, specs) are refused with exit 2 naming the field and
//! its limit, and a configuration file's mistakes name the field (and the file) they are in.

mod common;

use std::path::Path;

use common::{input_error, quick_with_config, run};

/// `zero-shot --quick` with the configuration file `text` (named `name`), into a fresh folder
/// that must stay unwritten: exit 2, and stderr.
fn refused_config(tmp: &Path, name: &str, text: &str) -> String {
    let cfg = tmp.join(name);
    std::fs::write(&cfg, text).unwrap();
    let out = tmp.join(format!("out-{name}"));
    let err = input_error(&quick_with_config(&cfg, &out));
    assert!(!out.exists(), "{name}: nothing is written: {err}");
    err
}

#[test]
fn network_sizes_and_updates_per_round_have_stated_limits() {
    let tmp = tempfile::tempdir().unwrap();
    for (field, value, limit) in [
        ("q_hidden", 100_000, "4096"),
        ("enc_hidden", 100_000, "1024"),
        ("enc_layers", 1_000, "8"),
        ("q_layers", 1_000, "16"),
        ("updates_per_round", 10_000, "64"),
        ("batch_size", 10_000_000, "65536"),
    ] {
        let err = refused_config(
            tmp.path(),
            &format!("{field}.toml"),
            &format!("[train]\n{field} = {value}\n"),
        );
        assert!(
            err.contains(&format!(
                "{field} = {value} is more than the {limit} allowed"
            )),
            "{field}: {err}"
        );
    }
}

#[test]
fn seeds_episodes_and_empty_counts_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let err = input_error(&[
        "zero-shot",
        "--quick",
        "--seeds",
        "1000",
        "--out",
        tmp.path().join("s").to_str().unwrap(),
    ]);
    assert!(err.contains("seeds = 1000") && err.contains("100"), "{err}");
    let err = refused_config(tmp.path(), "episodes.toml", "episodes = 0\n");
    assert!(err.contains("episodes must be >= 1"), "{err}");
}

#[test]
fn a_huge_map_is_refused_before_it_is_built() {
    let tmp = tempfile::tempdir().unwrap();
    let map = tmp.path().join("huge.txt");
    let row = ".".repeat(3000);
    let text: String = (0..3000).map(|_| format!("{row}\n")).collect();
    std::fs::write(&map, text).unwrap();
    let started = std::time::Instant::now();
    let err = input_error(&["env", "show", "--map", map.to_str().unwrap()]);
    assert!(
        err.contains("3000") && err.contains("256"),
        "names the size and the limit: {err}"
    );
    // Not a timing claim: a refusal that first built the world would take tens of seconds.
    assert!(started.elapsed().as_secs() < 20);
    let err = refused_config(
        tmp.path(),
        "map.json",
        &serde_json::json!({ "map": map }).to_string(),
    );
    assert!(err.contains("huge.txt") && err.contains("256"), "{err}");
}

#[test]
fn a_spec_longer_than_the_limit_is_refused() {
    // 100 kB: over the 64 KiB limit, under the kernel's 128 KiB limit of one argument.
    let long = vec!["(o1 & o2)"; 8_000].join(" | ");
    assert!(long.len() > 65_536 && long.len() < 131_072);
    let err = input_error(&["spec", "check", &long]);
    assert!(
        err.contains(&format!("{} bytes", long.len())) && err.contains("65536"),
        "{err}"
    );
    // A spec file's line is held to the same limit.
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("specs.txt");
    std::fs::write(&file, format!("o1\n{long}\n")).unwrap();
    let err = input_error(&[
        "agents",
        "score",
        "5x5-o2",
        "--specs",
        file.to_str().unwrap(),
    ]);
    assert!(err.contains(":2") && err.contains("65536"), "{err}");
}

#[test]
fn a_config_that_is_not_a_table_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    for text in ["[]", "[5]", "5", "\"quick\""] {
        let err = refused_config(tmp.path(), "c.json", text);
        assert!(err.contains("not a JSON object"), "{text}: {err}");
    }
}

#[test]
fn a_run_records_unknown_top_level_keys_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let err = refused_config(
        tmp.path(),
        "record.json",
        r#"{"experiment": "zero-shot", "config": {"steps": 300}, "bogus": 1}"#,
    );
    assert!(err.contains("`bogus`"), "{err}");
}

#[test]
fn a_value_of_the_wrong_type_names_its_field_and_file() {
    let tmp = tempfile::tempdir().unwrap();
    let err = refused_config(tmp.path(), "lr.toml", "[train]\nlr = \"fast\"\n");
    assert!(
        err.contains("lr.toml") && err.contains("train.lr") && err.contains("line 2"),
        "{err}"
    );
    let err = refused_config(
        tmp.path(),
        "lr.json",
        "{\n  \"train\": {\"lr\": \"fast\"}\n}\n",
    );
    assert!(
        err.contains("lr.json") && err.contains("train.lr") && err.contains("line 2"),
        "{err}"
    );
}

#[test]
fn a_config_files_size_is_not_called_a_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let err = refused_config(tmp.path(), "size.toml", "size = 7\n");
    assert!(!err.contains("--size"), "{err}");
    assert!(err.contains("size = 7"), "{err}");
}

#[test]
fn the_configuration_is_judged_once_with_the_flags_applied() {
    let tmp = tempfile::tempdir().unwrap();
    // The file alone is invalid (`seeds = 0`); the flag that the run will use makes it valid.
    let cfg = tmp.path().join("seeds0.toml");
    std::fs::write(&cfg, "seeds = 0\n").unwrap();
    let out = tmp.path().join("planned");
    let planned = run(&[
        "plan",
        "zero-shot",
        "--quick",
        "--config",
        cfg.to_str().unwrap(),
        "--seeds",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        planned.status.success(),
        "{}",
        String::from_utf8_lossy(&planned.stderr)
    );
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(record["config"]["seeds"], 2);
    // And a flag's own value is judged like the file's.
    let err = input_error(&[
        "plan",
        "zero-shot",
        "--quick",
        "--seeds",
        "0",
        "--out",
        tmp.path().join("zero").to_str().unwrap(),
    ]);
    assert!(err.contains("seeds must be >= 1"), "{err}");
}
