//! Reading specifications: typed by the user (errors with a caret under the offending text), spec
//! files, and the shipped spec sets of `assets/specs`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use spec_lang::Spec;

use crate::Failure;
use crate::inputs::diag;

/// The longest spec the commands read, in bytes (typed, or one line of a spec file): the shipped
/// specs are under 200 bytes; parsing and encoding a spec take memory in proportion to it.
pub const MAX_SPEC_BYTES: usize = 65_536;

/// Checks a spec's length against [`MAX_SPEC_BYTES`]; the message names both.
pub fn check_spec_len(src: &str) -> Result<(), String> {
    if src.len() > MAX_SPEC_BYTES {
        return Err(format!(
            "error: the spec is {} bytes long, more than the {MAX_SPEC_BYTES} allowed",
            src.len()
        ));
    }
    Ok(())
}

/// Parses a spec typed by the user; on error, the message with a caret under the offending text.
pub fn parse_spec(src: &str, n_objectives: Option<usize>) -> Result<Spec, Failure> {
    check_spec_len(src).map_err(Failure::Input)?;
    let parsed = match n_objectives {
        Some(n) => spec_lang::parse_for(src, n),
        None => spec_lang::parse(src),
    };
    parsed.map_err(|e| Failure::Input(diag::render(src, &e)))
}

/// One of the shipped spec sets: `assets/specs/o{N}-{count}.{train,test}.txt`, or
/// `o{N}-{count}-c{S}.…` for constants `k / S` other than tenths.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SpecSetDef {
    /// Number of objectives.
    pub objectives: usize,
    /// Number of specs, train and test together.
    pub count: usize,
    /// The generator's seed.
    pub seed: u64,
    /// Constants are `k / constant_steps` (10: tenths, the paper's).
    pub constant_steps: u32,
}

/// Most specs one command scores at once (`agents score --count`).
pub const MAX_SCORED: usize = 100_000;

/// The paper's constants: tenths.
pub const TENTHS: u32 = 10;

/// Parses a user's spec for `objectives` and `vocab`: syntax and objectives, then the
/// vocabulary, each error with a caret under the offending text.
pub fn parse_for_vocab(
    src: &str,
    objectives: usize,
    vocab: &spec_lang::Vocab,
) -> Result<Spec, Failure> {
    let spec = parse_spec(src, Some(objectives))?;
    vocab
        .encode(src)
        .map_err(|e| Failure::Input(diag::render(src, &e)))?;
    Ok(spec)
}

/// Parses a user's spec for a trained agent (its objectives and vocabulary), as
/// [`parse_for_vocab`].
pub fn parse_for_agent(src: &str, agent: &agent::agentfile::LoadedAgent) -> Result<Spec, Failure> {
    parse_for_vocab(src, agent.meta.objectives, &agent.meta.vocab)
}

/// Whether `constant_steps` is [`TENTHS`] (serde's `skip_serializing_if`).
pub fn is_tenths(constant_steps: &u32) -> bool {
    *constant_steps == TENTHS
}

/// The shipped sets: 50,000 over 3 objectives (zero-shot), 40k / 60k / 80k over 2 / 4 / 6
/// (the environment grid), all with tenths; and 50,000 over 3 objectives with hundredths.
pub const SPEC_SETS: [SpecSetDef; 5] = [
    SpecSetDef {
        objectives: 3,
        count: 50_000,
        seed: 3,
        constant_steps: TENTHS,
    },
    SpecSetDef {
        objectives: 2,
        count: 40_000,
        seed: 2,
        constant_steps: TENTHS,
    },
    SpecSetDef {
        objectives: 4,
        count: 60_000,
        seed: 4,
        constant_steps: TENTHS,
    },
    SpecSetDef {
        objectives: 6,
        count: 80_000,
        seed: 6,
        constant_steps: TENTHS,
    },
    SpecSetDef {
        objectives: 3,
        count: 50_000,
        seed: 103,
        constant_steps: 100,
    },
];

impl SpecSetDef {
    /// The shipped set for `objectives` with constants `k / constant_steps`, if any.
    pub fn find(objectives: usize, constant_steps: u32) -> Option<SpecSetDef> {
        SPEC_SETS
            .iter()
            .copied()
            .find(|d| d.objectives == objectives && d.constant_steps == constant_steps)
    }

    /// The sets' error text when [`Self::find`] finds none.
    pub fn missing(objectives: usize, constant_steps: u32) -> String {
        let have: Vec<String> = SPEC_SETS
            .iter()
            .map(|d| match d.constant_steps {
                TENTHS => format!("{} objectives", d.objectives),
                s => format!("{} objectives with constants k/{s}", d.objectives),
            })
            .collect();
        let what = match constant_steps {
            TENTHS => format!("{objectives} objectives"),
            s => format!("{objectives} objectives with constants k/{s}"),
        };
        format!(
            "no shipped spec set for {what} (there are sets for {})",
            have.join(", ")
        )
    }

    /// The generator of this set.
    pub fn generator(&self) -> spec_lang::GeneratorConfig {
        spec_lang::GeneratorConfig::new(self.objectives).with_constant_steps(self.constant_steps)
    }

    /// Number of training specs (the first 80 %, as [`spec_lang::spec_set`] splits them).
    pub fn train_count(&self) -> usize {
        self.count * 4 / 5
    }

    /// Number of test specs (the last 20 %).
    pub fn test_count(&self) -> usize {
        self.count - self.train_count()
    }

    /// File name of a split (`"train"` or `"test"`).
    pub fn file_name(&self, split: &str) -> String {
        match self.constant_steps {
            TENTHS => format!("o{}-{}.{split}.txt", self.objectives, self.count),
            s => format!("o{}-{}-c{s}.{split}.txt", self.objectives, self.count),
        }
    }
}

/// The folder of the shipped assets (`assets/` at the workspace root).
pub fn assets_dir() -> PathBuf {
    std::env::var_os("MORL_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
            manifest
                .ancestors()
                .nth(2)
                .unwrap_or(manifest)
                .join("assets")
        })
}

/// Reads a spec file (one spec per line; blank lines and `#` comments skipped), checking every
/// line against `n_objectives`; an error names the file and line and shows the caret.
pub fn read_spec_file(path: &Path, n_objectives: usize) -> Result<Vec<Spec>, Failure> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Failure::input(format!(
            "error: cannot read spec file {}: {e} (generate it with `experiments specs generate`)",
            path.display()
        ))
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        check_spec_len(line)
            .map_err(|e| Failure::Input(format!("{}:{}: {e}", path.display(), i + 1)))?;
        let spec = spec_lang::parse_for(line, n_objectives).map_err(|e| {
            Failure::Input(format!(
                "{}:{}: invalid spec\n{}",
                path.display(),
                i + 1,
                diag::render(line, &e)
            ))
        })?;
        out.push(spec);
    }
    Ok(out)
}

/// The train and test splits of the shipped set for `objectives` with constants
/// `k / constant_steps` ([`TENTHS`]: the paper's sets).
pub fn load_spec_set(
    objectives: usize,
    constant_steps: u32,
) -> Result<(Vec<Spec>, Vec<Spec>), Failure> {
    let def = SpecSetDef::find(objectives, constant_steps).ok_or_else(|| {
        Failure::input(format!(
            "error: {}",
            SpecSetDef::missing(objectives, constant_steps)
        ))
    })?;
    let dir = assets_dir().join("specs");
    let train = read_spec_file(&dir.join(def.file_name("train")), objectives)?;
    let test = read_spec_file(&dir.join(def.file_name("test")), objectives)?;
    Ok((train, test))
}
