//! The shipped spec sets in `assets/specs` are exactly what the seeded generator produces, and
//! every shipped spec is valid and encodable for its environment.

use std::path::PathBuf;

use spec_lang::{Spec, Vocab};

/// (objectives, count, seed, constant steps) of each shipped set, as `experiments specs
/// generate` makes them.
const SETS: [(usize, usize, u64, u32); 5] = [
    (3, 50_000, 3, 10),
    (2, 40_000, 2, 10),
    (4, 60_000, 4, 10),
    (6, 80_000, 6, 10),
    (3, 50_000, 103, 100),
];

fn file(n: usize, count: usize, steps: u32, split: &str) -> PathBuf {
    let name = match steps {
        10 => format!("o{n}-{count}.{split}.txt"),
        s => format!("o{n}-{count}-c{s}.{split}.txt"),
    };
    specs_dir().join(name)
}

fn specs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/specs")
}

fn text(specs: &[Spec]) -> String {
    specs.iter().map(|s| format!("{s}\n")).collect()
}

#[test]
fn shipped_sets_match_a_regeneration() {
    for (n, count, seed, steps) in SETS {
        let cfg = spec_lang::GeneratorConfig::new(n).with_constant_steps(steps);
        let set = spec_lang::spec_set_with(&cfg, count, seed);
        assert_eq!(
            set.train.len(),
            count * 4 / 5,
            "train size for {n} objectives"
        );
        assert_eq!(set.train.len() + set.test.len(), count);
        for (split, specs) in [("train", &set.train), ("test", &set.test)] {
            let path = file(n, count, steps, split);
            let on_disk = std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(
                on_disk == text(specs),
                "{} differs from a regeneration: run `experiments specs generate`",
                path.display()
            );
        }
    }
}

#[test]
fn shipped_specs_parse_are_unique_and_encodable() {
    for (n, count, _, steps) in SETS {
        let vocab = Vocab::new(n);
        let mut seen = std::collections::HashSet::new();
        for split in ["train", "test"] {
            let path = file(n, count, steps, split);
            let body = std::fs::read_to_string(&path).unwrap();
            for (i, line) in body.lines().enumerate() {
                let spec = spec_lang::parse_for(line, n)
                    .unwrap_or_else(|e| panic!("{}:{}: {e}", path.display(), i + 1));
                assert_eq!(spec.to_string(), line, "lines are canonical");
                vocab.encode_spec(&spec).unwrap();
                assert!(seen.insert(line.to_string()), "duplicate {line}");
            }
        }
        assert_eq!(seen.len(), count);
    }
}

#[test]
fn the_curriculum_has_short_specs_to_start_from() {
    // The paper's curriculum starts at 25 characters: the 3-objective training split must have
    // a fair share of specs that short, and some much longer.
    let set = spec_lang::spec_set(3, 50_000, 3);
    let short = set
        .train
        .iter()
        .filter(|s| s.to_string().len() <= 25)
        .count();
    let longest = set.train.iter().map(|s| s.to_string().len()).max().unwrap();
    assert!(short as f64 / set.train.len() as f64 > 0.1, "{short}");
    assert!(longest > 60, "{longest}");
}
