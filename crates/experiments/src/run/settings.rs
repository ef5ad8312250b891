//! The flags every experiment takes (`--seed`, `--out`, `--steps`, `--config`, `--quick`,
//! `--threads`) and how a run's configuration is resolved: defaults (the paper's scale), then
//! `--quick`, then the `--config` file (TOML or JSON, any subset of the fields, or a run's own
//! `config.json`), then the flags. Unknown keys, at any depth, and duplicate keys are errors.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::Failure;
use crate::run::folder::{self, Claim, RECORD_KEYS, RunDir, RunRecord};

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
    /// Replace the run already in a non-empty `--out` folder (its files are deleted first, once
    /// every input has been checked).
    #[arg(long)]
    pub force: bool,
    /// Continue the run in `--out` (killed or interrupted) with the same configuration: finished
    /// jobs are kept, unfinished ones continue from their last saved state, and the result is the
    /// one an uninterrupted run gives. On an empty folder it starts a new run.
    #[arg(long, conflicts_with = "force")]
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
    /// Whether a run folder's `config.json` of `experiment` holds this configuration.
    fn reads_record_of(experiment: &str) -> bool {
        experiment == Self::NAME
    }
}

/// Largest count (of steps, specs, agents, buffer entries, ...) any configuration field may hold:
/// far above any real run, low enough that a size computed from it cannot overflow. Seeds are
/// exempt; counts whose memory grows faster have tighter bounds of their own.
pub const MAX_COUNT: usize = 1_000_000_000;

/// Most sampled episodes per spec and evaluation (`episodes` of every configuration).
pub const MAX_EPISODES: usize = 1_000_000;

/// Checks a count of sampled episodes: at least 1, at most [`MAX_EPISODES`].
pub fn check_episodes(name: &str, n: usize) -> Result<(), String> {
    if n == 0 {
        return Err(format!(
            "{name} must be >= 1 (the sampled score is a mean over episodes)"
        ));
    }
    if n > MAX_EPISODES {
        return Err(format!(
            "{name} = {n} is more than the {MAX_EPISODES} allowed"
        ));
    }
    Ok(())
}

/// Most seeds of one run (`seeds`, `--seeds`): each seed is a full set of agents.
pub const MAX_SEEDS: usize = 100;

/// Checks every integer of a configuration (as JSON) against [`MAX_COUNT`], and fields named
/// `episodes` against [`MAX_EPISODES`]; the error names the field by its dotted path.
pub fn check_counts(v: &serde_json::Value, prefix: &str) -> Result<(), String> {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                if k == "seed" {
                    continue;
                }
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                if k == "episodes"
                    && let Some(n) = x.as_u64()
                    && n > MAX_EPISODES as u64
                {
                    return Err(format!(
                        "{path} = {n} is more than the {MAX_EPISODES} allowed"
                    ));
                }
                check_counts(x, &path)?;
            }
            Ok(())
        }
        serde_json::Value::Array(a) => a.iter().try_for_each(|x| check_counts(x, prefix)),
        serde_json::Value::Number(n) => match n.as_u64() {
            Some(n) if n > MAX_COUNT as u64 => Err(format!(
                "{prefix} = {n} is more than the {MAX_COUNT} allowed"
            )),
            _ => Ok(()),
        },
        _ => Ok(()),
    }
}

/// Checks a count against [`MAX_COUNT`]; the error names the field.
pub fn bounded(name: &str, value: usize) -> Result<(), String> {
    if value > MAX_COUNT {
        return Err(format!(
            "{name} = {value} is more than the {MAX_COUNT} allowed"
        ));
    }
    Ok(())
}

/// A JSON document read with duplicate keys refused (serde_json's own `Value` keeps the last).
struct StrictJson(serde_json::Value);

impl<'de> serde::Deserialize<'de> for StrictJson {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(StrictVisitor).map(StrictJson)
    }
}

struct StrictVisitor;

impl<'de> serde::de::Visitor<'de> for StrictVisitor {
    type Value = serde_json::Value;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_i64<E>(self, v: i64) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_u64<E>(self, v: u64) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_f64<E>(self, v: f64) -> Result<Self::Value, E> {
        Ok(serde_json::Number::from_f64(v).map_or(serde_json::Value::Null, Into::into))
    }
    fn visit_str<E>(self, v: &str) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_string<E>(self, v: String) -> Result<Self::Value, E> {
        Ok(v.into())
    }
    fn visit_unit<E>(self) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_none<E>(self) -> Result<Self::Value, E> {
        Ok(serde_json::Value::Null)
    }
    fn visit_some<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        serde::Deserialize::deserialize(d).map(|StrictJson(v)| v)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = Vec::new();
        while let Some(StrictJson(v)) = seq.next_element()? {
            out.push(v);
        }
        Ok(serde_json::Value::Array(out))
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut out = serde_json::Map::new();
        while let Some(key) = map.next_key::<String>()? {
            if out.contains_key(&key) {
                return Err(serde::de::Error::custom(format!("duplicate key `{key}`")));
            }
            let StrictJson(v) = map.next_value()?;
            out.insert(key, v);
        }
        Ok(serde_json::Value::Object(out))
    }
}

/// A configuration file's text, and whether it is TOML (by its extension; else JSON).
fn read_config_text(path: &Path) -> Result<(String, bool), Failure> {
    let text = crate::files::read_text_of("config", path)?;
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    Ok((text, is_toml))
}

/// Reads a TOML or JSON configuration document as JSON; syntax errors and duplicate keys name
/// the file (and the line and column).
fn read_document(path: &Path, text: &str, is_toml: bool) -> Result<serde_json::Value, Failure> {
    if is_toml {
        // The toml crate refuses duplicate keys and tables itself.
        let v: toml::Value = toml::from_str(text)
            .map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))?;
        serde_json::to_value(v).map_err(Failure::other)
    } else {
        let mut de = serde_json::Deserializer::from_str(text);
        let parsed = <StrictJson as serde::Deserialize>::deserialize(&mut de).and_then(|v| {
            de.end()?;
            Ok(v.0)
        });
        parsed.map_err(|e| {
            Failure::input(format!(
                "error: {}:{}:{}: {e}",
                path.display(),
                e.line(),
                e.column()
            ))
        })
    }
}

/// What a JSON value is, in words (for a configuration that is not an object).
fn kind_of(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

/// A run folder's `config.json` ([`RunRecord`]) read for its `config` only (its other keys are checked apart).
#[derive(serde::Deserialize)]
#[serde(bound = "C: DeserializeOwned")]
struct RecordOf<C> {
    #[allow(dead_code)]
    config: C,
}

/// The first value of a configuration file that does not fit its field, located in the file
/// itself: `line L, column C: <field>: <why>` (the field as a dotted path), or `None` when the
/// file read alone holds no such value.
fn located<C: DeserializeOwned>(text: &str, is_toml: bool, record: bool) -> Option<String> {
    let (path, why, line, column) = if is_toml {
        let de = toml::Deserializer::parse(text).ok()?;
        let err = if record {
            serde_path_to_error::deserialize::<_, RecordOf<C>>(de).err()?
        } else {
            serde_path_to_error::deserialize::<_, C>(de).err()?
        };
        let start = err.inner().span()?.start.min(text.len());
        let before = &text[..start];
        let line = before.matches('\n').count() + 1;
        let column = start - before.rfind('\n').map_or(0, |i| i + 1) + 1;
        (
            err.path().to_string(),
            err.inner().message().to_string(),
            line,
            column,
        )
    } else {
        let mut de = serde_json::Deserializer::from_str(text);
        let err = if record {
            serde_path_to_error::deserialize::<_, RecordOf<C>>(&mut de).err()?
        } else {
            serde_path_to_error::deserialize::<_, C>(&mut de).err()?
        };
        let inner = err.inner();
        // serde_json's message ends with " at line L column C"; the location is given first.
        let why = inner.to_string();
        let why = why
            .rsplit_once(" at line ")
            .map_or(why.as_str(), |(w, _)| w)
            .to_string();
        (err.path().to_string(), why, inner.line(), inner.column())
    };
    let path = if record {
        path.strip_prefix("config.").unwrap_or(&path).to_string()
    } else {
        path
    };
    Some(format!("line {line}, column {column}: {path}: {why}"))
}

/// Keys of `over` (dotted paths) that `kept` lacks: fields a configuration ignored. Null values
/// are skipped (an absent optional field reads as null).
fn ignored_keys(
    over: &serde_json::Value,
    kept: &serde_json::Value,
    prefix: &str,
    out: &mut Vec<String>,
) {
    let (Some(o), Some(k)) = (over.as_object(), kept.as_object()) else {
        return;
    };
    for (key, v) in o {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match k.get(key) {
            None if !v.is_null() => out.push(path),
            Some(kv) => ignored_keys(v, kv, &path, out),
            None => {}
        }
    }
}

/// Merges a TOML/JSON document over `base`: fields present in the file replace those of `base`.
/// A run folder's `config.json` (the experiment, how it was run, and its `config`) gives its
/// `config`, if it is of this experiment. The document must be an object (a table of fields); a
/// key the configuration does not know, at any depth, is an error naming it; a value that does
/// not fit its field is an error naming the field and its line.
fn merge<C: ExperimentConfig>(base: &C, path: &Path) -> Result<C, Failure> {
    let (text, is_toml) = read_config_text(path)?;
    let mut overlay = read_document(path, &text, is_toml)?;
    let at = |why: String| Failure::input(format!("error: {}: {why}", path.display()));
    let Some(fields) = overlay.as_object() else {
        return Err(at(format!(
            "the configuration is {}, not a JSON object (a table of fields, e.g. {{\"seed\": 1}})",
            kind_of(&overlay)
        )));
    };
    let record = fields.get("experiment").is_some_and(|e| e.is_string())
        && fields.get("config").is_some_and(|c| c.is_object());
    if record {
        let experiment = fields["experiment"].as_str().unwrap_or_default();
        if !C::reads_record_of(experiment) {
            return Err(at(format!(
                "the configuration of a `{experiment}` run, not of {}",
                C::NAME
            )));
        }
        let unknown: Vec<String> = fields
            .keys()
            .filter(|k| !RECORD_KEYS.contains(&k.as_str()))
            .map(|k| format!("`{k}`"))
            .collect();
        if !unknown.is_empty() {
            return Err(at(format!(
                "unknown field{} {} (a run's config.json holds {}; its `config` is read)",
                if unknown.len() > 1 { "s" } else { "" },
                unknown.join(", "),
                RECORD_KEYS.join(", ")
            )));
        }
        overlay = overlay["config"].take();
    }
    overlaid(base, &overlay).map_err(|e| at(located::<C>(&text, is_toml, record).unwrap_or(e)))
}

/// `base` with the fields of the JSON object `overlay` replaced (at any depth). A key the
/// configuration does not know, at any depth, is an error naming it; so is a value that does not
/// fit its field.
pub fn overlaid<C: Serialize + DeserializeOwned>(
    base: &C,
    overlay: &serde_json::Value,
) -> Result<C, String> {
    let merged = merged_with(base, overlay);
    let cfg: C = serde_path_to_error::deserialize(merged).map_err(|e| {
        let path = e.path().to_string();
        if path == "." {
            e.inner().to_string()
        } else {
            format!("{path}: {}", e.inner())
        }
    })?;
    let kept = serde_json::to_value(&cfg).map_err(|e| e.to_string())?;
    let mut ignored = Vec::new();
    ignored_keys(overlay, &kept, "", &mut ignored);
    // A field left out of the record at its default (`skip_serializing_if`) is missing from
    // `kept` too, though it was read: it is known if a value of the wrong type there is refused.
    ignored.retain(|path| {
        let mut probe = merged_with(base, overlay);
        let slot = path
            .split('.')
            .try_fold(&mut probe, |v, key| v.get_mut(key));
        match slot {
            Some(slot) => {
                *slot = serde_json::json!({ "\u{0}probe": [] });
                serde_json::from_value::<C>(probe).is_ok()
            }
            None => true,
        }
    });
    if !ignored.is_empty() {
        return Err(format!(
            "unknown field{} {}",
            if ignored.len() > 1 { "s" } else { "" },
            ignored
                .iter()
                .map(|k| format!("`{k}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(cfg)
}

/// `base`'s JSON with `overlay`'s fields over it.
fn merged_with<C: Serialize>(base: &C, overlay: &serde_json::Value) -> serde_json::Value {
    let mut merged = serde_json::to_value(base).unwrap_or(serde_json::Value::Null);
    overlay_json(&mut merged, overlay.clone());
    merged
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
    resolve_with(args, |_| {})
}

/// Resolves a configuration once: defaults (or `--quick`), the `--config` file, `--seed` and
/// `--steps`, then the command's own flags (`flags`), and only then checks every count and value,
/// so that a value is judged as the run will use it.
pub fn resolve_with<C: ExperimentConfig>(
    args: &CommonArgs,
    flags: impl FnOnce(&mut C),
) -> Result<C, Failure> {
    let mut cfg = if args.quick { C::quick() } else { C::default() };
    if let Some(path) = &args.config {
        cfg = merge(&cfg, path)?;
    }
    cfg.apply(args.seed, args.steps);
    flags(&mut cfg);
    let value = serde_json::to_value(&cfg).map_err(Failure::other)?;
    check_counts(&value, "")
        .map_err(|e| Failure::input(format!("error: invalid {} configuration: {e}", C::NAME)))?;
    cfg.validate()
        .map_err(|e| Failure::input(format!("error: invalid {} configuration: {e}", C::NAME)))?;
    Ok(cfg)
}

/// Checks, writing nothing, that a run of `name` may use its `--out` folder (see
/// [`folder::claim`]). Call it before the checks of a run's other inputs, then [`start_run`]
/// once they all passed.
pub fn check_out(args: &CommonArgs, name: &str) -> Result<Claim, Failure> {
    let out = out_dir(&args.out, name);
    if args.resume {
        // The configuration is compared in `start_run`; the folder is kept as it is.
        return folder::claim_to_resume(&out);
    }
    folder::claim(&out, name, args.force)
}

/// Opens a run once every input has been checked: the compute device, the worker-thread count,
/// and the run folder (claimed by [`check_out`]: refused if it holds another run and `--force`
/// was not given) with its `config.json` (the experiment, the resolved configuration and how it
/// was run).
pub fn start_run<C: Serialize>(
    args: &CommonArgs,
    name: &str,
    config: &C,
) -> Result<(RunDir, burn::tensor::Device, usize), Failure> {
    let claim = check_out(args, name)?;
    let (device, backend_name) = crate::backend::device().map_err(Failure::other)?;
    if args.threads == Some(0) {
        return Err(Failure::input("error: --threads must be >= 1"));
    }
    let threads = crate::run::pool::threads(args.threads);
    if args.resume {
        claim.check_resume(name, config)?;
    }
    on_interrupt(format!(
        "finished jobs and the last saved state of each unfinished one are in {}; run the same \
         command with --resume to continue",
        out_dir(&args.out, name).display()
    ));
    let dir = claim.create(&RunRecord {
        experiment: name,
        version: env!("CARGO_PKG_VERSION"),
        backend: backend_name,
        threads,
        quick: args.quick,
        config,
    })?;
    Ok((dir, device, threads))
}

/// On Ctrl-C or SIGTERM (a cluster's time limit), says on stderr what is saved and how to go on
/// (`what`), then exits with code 130. Every saved file is written atomically, so stopping at any
/// moment loses at most the work since each job's last saved state. The first handler set stays
/// (a nested run does not need a second).
pub fn on_interrupt(what: String) {
    let _ = ctrlc::set_handler(move || {
        eprintln!("\ninterrupted (Ctrl-C or SIGTERM): {what}");
        std::process::exit(130);
    });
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

    /// A test configuration named `name`: its defaults at every scale, no flags, always valid.
    macro_rules! test_config {
        ($t:ty, $name:literal) => {
            impl ExperimentConfig for $t {
                const NAME: &'static str = $name;
                fn quick() -> Self {
                    Self::default()
                }
                fn apply(&mut self, _: Option<u64>, _: Option<usize>) {}
                fn validate(&self) -> Result<(), String> {
                    Ok(())
                }
            }
        };
    }

    test_config!(Cfg, "test");

    /// A field of a nested struct that does not deny unknown fields (as `train` does not).
    #[derive(Serialize, Deserialize, Default, Clone, Debug, PartialEq)]
    #[serde(default)]
    struct Lax {
        batch_size: u32,
    }

    #[derive(Serialize, Deserialize, Default, Clone, Debug, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Outer {
        train: Lax,
        #[serde(skip_serializing_if = "Option::is_none")]
        env: Option<String>,
    }

    test_config!(Outer, "outer");

    fn input_error<C: ExperimentConfig + std::fmt::Debug>(path: &Path) -> String {
        match merge(&C::default(), path) {
            Err(Failure::Input(m)) => m,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unknown_nested_keys_and_duplicate_keys_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let t = dir.path().join("c.toml");
        std::fs::write(&t, "[train]\nbatchsize = 64\n").unwrap();
        assert!(input_error::<Outer>(&t).contains("`train.batchsize`"));
        std::fs::write(&t, "[train]\nbatch_size = 64\nbatch_size = 32\n").unwrap();
        assert!(input_error::<Outer>(&t).contains("duplicate"));
        let j = dir.path().join("c.json");
        std::fs::write(&j, r#"{"train": {"batch_size": 1, "batch_size": 2}}"#).unwrap();
        let m = input_error::<Outer>(&j);
        assert!(
            m.contains("duplicate key `batch_size`") && m.contains(":1:"),
            "{m}"
        );
        std::fs::write(&j, r#"{"train": {"batchsize": 1}}"#).unwrap();
        assert!(input_error::<Outer>(&j).contains("`train.batchsize`"));
        // Known keys, an optional field set and one left null, pass.
        std::fs::write(&j, r#"{"train": {"batch_size": 3}, "env": "four-room"}"#).unwrap();
        let got: Outer = merge(&Outer::default(), &j).unwrap();
        assert_eq!(got.train.batch_size, 3);
        std::fs::write(&j, r#"{"env": null}"#).unwrap();
        assert!(merge(&Outer::default(), &j).is_ok());
    }

    #[test]
    fn counts_are_bounded_by_field() {
        let v = serde_json::json!({"seed": u64::MAX, "steps": 5, "train": {"episodes": 2, "buffer": [1, 2]}});
        assert!(check_counts(&v, "").is_ok());
        let v = serde_json::json!({"train": {"episodes": 100_000_000_000u64}});
        let e = check_counts(&v, "").unwrap_err();
        assert!(e.starts_with("train.episodes = 100000000000"), "{e}");
        let v = serde_json::json!({"steps": u64::MAX});
        assert!(check_counts(&v, "").unwrap_err().starts_with("steps = "));
    }

    /// A zero-shot check of the world and spec set, before any folder is written.
    #[test]
    fn zero_shot_inputs_are_checked_up_front() {
        let mut c = crate::run::config::ZeroShotConfig::quick();
        assert!(c.check_inputs().is_ok());
        c.test_specs = 100_000;
        let Err(Failure::Input(m)) = c.check_inputs() else {
            panic!("too many test specs")
        };
        assert!(
            m.contains("100000") && m.contains("10000 test specs"),
            "{m}"
        );
        c.test_specs = 2;
        c.map = Some("/nonexistent/map.txt".into());
        assert!(
            matches!(c.check_inputs(), Err(Failure::Input(m)) if m.contains("/nonexistent/map.txt"))
        );
    }

    #[test]
    fn a_run_record_gives_its_configuration() {
        let dir = tempfile::tempdir().unwrap();
        let j = dir.path().join(folder::CONFIG);
        let cfg = Cfg {
            seed: 5,
            inner: Inner { a: 2, b: 3 },
        };
        let rec = RunRecord {
            experiment: "test",
            version: "0",
            backend: "flex",
            threads: 2,
            quick: true,
            config: &cfg,
        };
        std::fs::write(&j, serde_json::to_string_pretty(&rec).unwrap()).unwrap();
        assert_eq!(merge(&Cfg::default(), &j).unwrap(), cfg);
        let rec = RunRecord {
            experiment: "grid",
            ..rec
        };
        std::fs::write(&j, serde_json::to_string_pretty(&rec).unwrap()).unwrap();
        assert!(input_error::<Cfg>(&j).contains("a `grid` run"));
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
