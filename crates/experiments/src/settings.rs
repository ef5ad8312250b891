//! The flags every experiment takes (`--seed`, `--out`, `--steps`, `--config`, `--quick`,
//! `--threads`) and how a run's configuration is resolved: defaults (the paper's scale), then
//! `--quick`, then the `--config` file (TOML or JSON, any subset of the fields), then the flags.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::Failure;

/// Flags shared by every experiment.
#[derive(Args, Clone, Debug, Default)]
pub struct CommonArgs {
    /// Seed of every random draw (networks, environments, exploration, replay, spec sampling).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run folder (default `runs/<experiment>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Environment steps per agent (default: the paper's scale).
    #[arg(long)]
    pub steps: Option<usize>,
    /// A TOML or JSON file with any fields of the run's configuration (see its `config.json`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A tiny scale that finishes in seconds (smoke tests).
    #[arg(long)]
    pub quick: bool,
    /// Worker threads for independent agents (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Continue the run in `--out` (killed or interrupted) with the same configuration: finished
    /// jobs are kept, unfinished ones continue from their last saved state, and the result is the
    /// one an uninterrupted run gives. On an empty folder it starts a new run.
    #[arg(long)]
    pub resume: bool,
}

/// An experiment's configuration: its defaults, its quick scale, and the common flags.
pub trait ExperimentConfig: Serialize + DeserializeOwned + Default + Clone {
    /// The experiment's name (its subcommand).
    const NAME: &'static str;
    /// The tiny scale of `--quick`.
    fn quick() -> Self;
    /// Applies `--seed` and `--steps`.
    fn apply(&mut self, seed: Option<u64>, steps: Option<usize>);
    /// Checks the values; an error names the field.
    fn validate(&self) -> Result<(), String>;
}

/// Merges a TOML/JSON document over `base`: fields present in the file replace those of `base`.
fn merge<T: Serialize + DeserializeOwned>(base: &T, path: &Path) -> Result<T, Failure> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Failure::input(format!("error: cannot read config {}: {e}", path.display()))
    })?;
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let overlay: serde_json::Value = if is_toml {
        let v: toml::Value = toml::from_str(&text)
            .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))?;
        serde_json::to_value(v).map_err(Failure::other)?
    } else {
        serde_json::from_str(&text).map_err(|e| {
            Failure::input(format!(
                "error: {}:{}:{}: {e}",
                path.display(),
                e.line(),
                e.column()
            ))
        })?
    };
    let mut merged = serde_json::to_value(base).map_err(Failure::other)?;
    overlay_json(&mut merged, overlay);
    serde_json::from_value(merged)
        .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))
}

fn overlay_json(base: &mut serde_json::Value, over: serde_json::Value) {
    match (base, over) {
        (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => overlay_json(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

/// Resolves a configuration from the common flags.
pub fn resolve<C: ExperimentConfig>(args: &CommonArgs) -> Result<C, Failure> {
    let mut cfg = if args.quick { C::quick() } else { C::default() };
    if let Some(path) = &args.config {
        cfg = merge(&cfg, path)?;
    }
    cfg.apply(args.seed, args.steps);
    cfg.validate()
        .map_err(|e| Failure::input(format!("error: invalid {} configuration: {e}", C::NAME)))?;
    Ok(cfg)
}

/// What every run folder's `config.json` holds: the experiment, the resolved configuration, and
/// how it was run.
#[derive(Serialize)]
pub struct RunRecord<'a, C: Serialize> {
    /// The experiment (subcommand).
    pub experiment: &'a str,
    /// The crate version.
    pub version: &'a str,
    /// The compute backend.
    pub backend: &'a str,
    /// Worker threads used.
    pub threads: usize,
    /// Whether `--quick` was given.
    pub quick: bool,
    /// The full configuration (feed it back with `--config`).
    pub config: &'a C,
}

/// Opens a run: the compute device, the worker-thread count, and the run folder with its
/// `config.json` (the experiment, the resolved configuration and how it was run).
pub fn start_run<C: Serialize>(
    args: &CommonArgs,
    name: &str,
    config: &C,
) -> Result<(crate::runfs::RunDir, burn::tensor::Device, usize), Failure> {
    let (device, backend_name) = crate::backend::device().map_err(Failure::other)?;
    let threads = crate::pool::threads(args.threads);
    let out = out_dir(&args.out, name);
    if args.resume {
        check_resumable(&out, name, config)?;
    } else {
        // Saved job states and event files of an earlier run in this folder are not this run's.
        for stale in ["jobs", "events"] {
            let p = out.join(stale);
            if p.exists() {
                std::fs::remove_dir_all(&p)
                    .map_err(|e| Failure::other(format!("cannot remove {}: {e}", p.display())))?;
            }
        }
    }
    let shown = out.display().to_string();
    // Every saved file is written atomically, so stopping at any moment loses at most the work
    // since each job's last saved state. A second handler (a nested run) is not needed.
    let _ = ctrlc::set_handler(move || {
        eprintln!(
            "\ninterrupted: finished jobs and the last saved state of each unfinished one are in {shown}; \
             run the same command with --resume to continue"
        );
        std::process::exit(130);
    });
    let dir = crate::runfs::RunDir::create(
        &out,
        &RunRecord {
            experiment: name,
            version: env!("CARGO_PKG_VERSION"),
            backend: backend_name,
            threads,
            quick: args.quick,
            config,
        },
    )?;
    Ok((dir, device, threads))
}

/// With `--resume`: the run recorded in `out/config.json` (if any) must be the same experiment
/// with the same configuration; otherwise an input error names the differing fields.
fn check_resumable<C: Serialize>(out: &Path, name: &str, config: &C) -> Result<(), Failure> {
    let path = out.join("config.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(Failure::input(format!(
                "error: cannot read {}: {e}",
                path.display()
            )));
        }
    };
    let old: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))?;
    let new = serde_json::to_value(config).map_err(Failure::other)?;
    let was = old["experiment"].as_str().unwrap_or("?");
    if was != name {
        return Err(Failure::input(format!(
            "error: --resume: {} holds a `{was}` run, not `{name}`",
            out.display()
        )));
    }
    let mut diffs = Vec::new();
    differing_fields(&old["config"], &new, "", &mut diffs);
    if !diffs.is_empty() {
        return Err(Failure::input(format!(
            "error: --resume: the run in {} has another configuration (differing: {}); resume it with the same flags and --config, or choose another --out",
            out.display(),
            diffs.join(", ")
        )));
    }
    Ok(())
}

/// The dotted paths at which two JSON values differ.
fn differing_fields(a: &serde_json::Value, b: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => differing_fields(p, q, &path, out),
                    _ => out.push(path),
                }
            }
        }
        _ if a != b => out.push(if at.is_empty() {
            "config".into()
        } else {
            at.into()
        }),
        _ => {}
    }
}

/// The run folder: `--out` if given, else `runs/<name>`.
pub fn out_dir(out: &Option<PathBuf>, name: &str) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| PathBuf::from("runs").join(name))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Serialize, Deserialize, Default, Clone, Debug, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Inner {
        a: u32,
        b: u32,
    }

    #[derive(Serialize, Deserialize, Default, Clone, Debug, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Cfg {
        seed: u64,
        inner: Inner,
    }

    #[test]
    fn a_partial_file_overrides_only_its_fields() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(&p, "seed = 4\n[inner]\nb = 9\n").unwrap();
        let base = Cfg {
            seed: 1,
            inner: Inner { a: 7, b: 8 },
        };
        let got: Cfg = merge(&base, &p).unwrap();
        assert_eq!(
            got,
            Cfg {
                seed: 4,
                inner: Inner { a: 7, b: 9 }
            }
        );
        let j = dir.path().join("c.json");
        std::fs::write(&j, r#"{"inner": {"a": 1}}"#).unwrap();
        let got: Cfg = merge(&base, &j).unwrap();
        assert_eq!(got.inner, Inner { a: 1, b: 8 });
    }

    #[test]
    fn unknown_fields_and_bad_syntax_are_input_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.json");
        std::fs::write(&p, r#"{"sead": 4}"#).unwrap();
        assert!(matches!(merge(&Cfg::default(), &p), Err(Failure::Input(m)) if m.contains("sead")));
        std::fs::write(&p, "{").unwrap();
        assert!(matches!(merge(&Cfg::default(), &p), Err(Failure::Input(_))));
    }
}
