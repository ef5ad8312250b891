//! `spec check`, `spec eval`, `specs generate`, `specs verify`.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use serde_json::json;
use spec_lang::{Spec, Vocab};

use crate::inputs::specs::{self, SPEC_SETS, SpecSetDef};
use crate::{CmdResult, Failure, files};

/// Largest objective index the CLI's vocabulary knows when `--objectives` is not given.
const DEFAULT_MAX_OBJECTIVES: usize = 6;

/// Work on one specification.
#[derive(Subcommand, Debug)]
pub enum SpecCmd {
    /// Parse a spec; print its canonical form and its tokens.
    Check(CheckArgs),
    /// Evaluate a spec on one reward vector (the paper's quantitative semantics).
    Eval(EvalArgs),
}

/// `spec check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// The specification, e.g. "o2 >= 1 & (o1 | !o3)" (a leading `-` is negation: `-o3`).
    #[arg(allow_hyphen_values = true)]
    pub spec: String,
    /// Number of objectives of the environment: objectives beyond it are errors.
    #[arg(long)]
    pub objectives: Option<usize>,
    /// Print one JSON object `{"spec": ..., "tokens": [...]}` on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `spec eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The specification (a leading `-` is negation: `-o3`).
    #[arg(allow_hyphen_values = true)]
    pub spec: String,
    /// The reward vector, comma-separated, each component in [0, 1]: `--reward 0.2,0.9,1`.
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_hyphen_values = true
    )]
    pub reward: Vec<f32>,
    /// Print one JSON object `{"spec": ..., "value": x}` on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The shipped spec sets.
#[derive(Subcommand, Debug)]
pub enum SpecsCmd {
    /// Generate spec sets (default: all four shipped sets into `assets/specs`).
    Generate(GenerateArgs),
    /// Regenerate the shipped sets in memory and check they match the files.
    Verify(VerifyArgs),
}

/// `specs generate`.
#[derive(Args, Debug)]
pub struct GenerateArgs {
    /// Only the set over this many objectives (with its shipped count and seed unless overridden).
    #[arg(long)]
    pub objectives: Option<usize>,
    /// Number of specs (train + test, split 80:20); needs --objectives.
    #[arg(long, requires = "objectives")]
    pub count: Option<usize>,
    /// Generator seed; needs --objectives.
    #[arg(long, requires = "objectives")]
    pub seed: Option<u64>,
    /// Constants k / N (default 10, tenths); needs --objectives.
    #[arg(long, requires = "objectives")]
    pub constant_steps: Option<u32>,
    /// Output folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `specs verify`.
#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// Folder holding the sets (default: the shipped `assets/specs`).
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

/// Runs a `spec` subcommand.
pub fn run_spec(cmd: SpecCmd) -> CmdResult {
    match cmd {
        SpecCmd::Check(a) => check(a),
        SpecCmd::Eval(a) => eval(a),
    }
}

fn check(a: CheckArgs) -> CmdResult {
    let spec = specs::parse_spec(&a.spec, a.objectives)?;
    let vocab = Vocab::new(a.objectives.unwrap_or(DEFAULT_MAX_OBJECTIVES));
    // Tokens of the text as typed (redundant parentheses are tokens the encoder sees).
    let ids = vocab
        .encode(&a.spec)
        .map_err(|e| Failure::Input(crate::inputs::diag::render(&a.spec, &e)))?;
    let tokens = vocab.token_strings(&ids);
    if a.json {
        println!(
            "{}",
            json!({ "spec": spec.to_string(), "tokens": tokens, "ids": ids })
        );
    } else {
        println!("canonical: {spec}");
        println!("tokens:    {}", tokens.join(" "));
        println!("ids:       {ids:?}");
    }
    Ok(())
}

fn eval(a: EvalArgs) -> CmdResult {
    if let Some((i, v)) = a
        .reward
        .iter()
        .enumerate()
        .find(|(_, v)| !(0.0..=1.0).contains(*v))
    {
        return Err(Failure::input(format!(
            "error: reward component {} is {v}; every component must be in [0, 1]",
            i + 1
        )));
    }
    let n = a.reward.len();
    specs::check_spec_len(&a.spec).map_err(Failure::Input)?;
    let spec = spec_lang::parse_for(&a.spec, n).map_err(|e| {
        // The objectives available are the reward vector's components, not an environment's.
        let env_has = format!("the environment has {n} objective");
        let reward_has = format!("the reward vector has {n} value");
        let fix = |ds: &[spec_lang::Diagnostic]| -> Vec<spec_lang::Diagnostic> {
            ds.iter()
                .map(|d| spec_lang::Diagnostic {
                    message: d.message.replace(&env_has, &reward_has),
                    ..d.clone()
                })
                .collect()
        };
        let e = match e {
            spec_lang::Error::Syntax(d) => spec_lang::Error::Syntax(fix(&d)),
            spec_lang::Error::Unencodable(d) => spec_lang::Error::Unencodable(fix(&d)),
        };
        Failure::Input(crate::inputs::diag::render(&a.spec, &e))
    })?;
    let value = spec_lang::eval(&spec, &a.reward);
    if a.json {
        println!("{}", json!({ "spec": spec.to_string(), "value": value }));
    } else {
        println!("{value}");
    }
    Ok(())
}

/// Runs a `specs` subcommand.
pub fn run_specs(cmd: SpecsCmd) -> CmdResult {
    match cmd {
        SpecsCmd::Generate(a) => generate(a),
        SpecsCmd::Verify(a) => verify(a),
    }
}

/// Most specs `specs generate --count` makes (the generator keeps them all in memory).
pub const MAX_GENERATE: usize = 10_000_000;

fn selected(a: &GenerateArgs) -> Result<Vec<SpecSetDef>, Failure> {
    if let Some(n) = a.count
        && !(1..=MAX_GENERATE).contains(&n)
    {
        return Err(Failure::input(format!(
            "error: --count {n}: between 1 and {MAX_GENERATE} specs"
        )));
    }
    match a.objectives {
        None => Ok(SPEC_SETS.to_vec()),
        Some(n) => {
            let steps = a.constant_steps.unwrap_or(specs::TENTHS);
            if !(1..=1_000_000).contains(&steps) {
                return Err(Failure::input(format!(
                    "error: --constant-steps {steps}: between 1 and 1000000"
                )));
            }
            let base = SpecSetDef::find(n, steps).unwrap_or(SpecSetDef {
                objectives: n,
                count: 10_000,
                seed: n as u64,
                constant_steps: steps,
            });
            if !(1..=6).contains(&n) {
                return Err(Failure::input(format!(
                    "error: --objectives {n}: the environments have 1 to 6 objectives"
                )));
            }
            Ok(vec![SpecSetDef {
                objectives: n,
                count: a.count.unwrap_or(base.count),
                seed: a.seed.unwrap_or(base.seed),
                constant_steps: steps,
            }])
        }
    }
}

/// The text of a split file: one canonical spec per line.
pub fn split_text(specs: &[Spec]) -> String {
    let mut s = String::with_capacity(specs.len() * 40);
    for spec in specs {
        s.push_str(&spec.to_string());
        s.push('\n');
    }
    s
}

fn generate(a: GenerateArgs) -> CmdResult {
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| specs::assets_dir().join("specs"));
    for def in selected(&a)? {
        let set = spec_lang::spec_set_with(&def.generator(), def.count, def.seed);
        if set.train.len() + set.test.len() < def.count {
            return Err(Failure::other(format!(
                "the generator found only {} unique specs over {} objectives (asked for {})",
                set.train.len() + set.test.len(),
                def.objectives,
                def.count
            )));
        }
        for (split, specs) in [("train", &set.train), ("test", &set.test)] {
            let path = out.join(def.file_name(split));
            files::write_file(&path, split_text(specs).as_bytes())?;
            println!("wrote {} ({} specs)", path.display(), specs.len());
        }
    }
    Ok(())
}

fn verify(a: VerifyArgs) -> CmdResult {
    let dir = a.dir.unwrap_or_else(|| specs::assets_dir().join("specs"));
    let mut bad = Vec::new();
    for def in SPEC_SETS {
        let set = spec_lang::spec_set_with(&def.generator(), def.count, def.seed);
        for (split, specs) in [("train", &set.train), ("test", &set.test)] {
            let path = dir.join(def.file_name(split));
            let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
            if on_disk != split_text(specs) {
                bad.push(path.display().to_string());
            } else {
                println!("ok {} ({} specs)", path.display(), specs.len());
            }
        }
    }
    if bad.is_empty() {
        Ok(())
    } else {
        Err(Failure::other(format!(
            "these files differ from a regeneration (run `experiments specs generate`): {}",
            bad.join(", ")
        )))
    }
}
