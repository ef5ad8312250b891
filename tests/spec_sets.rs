//! The shipped spec sets in `assets/specs` are exactly what the seeded generator produces, and
//! every shipped spec is valid and encodable for its environment.

use std::path::PathBuf;

use spec_lang::{Spec, Vocab};

/// (objectives, count, seed) of each shipped set, as `experiments specs generate` makes them.
const SETS: [(usize, usize, u64); 4] = [
    (3, 50_000, 3),
    (2, 40_000, 2),
    (4, 60_000, 4),
    (6, 80_000, 6),
];

fn specs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/specs")
}

fn text(specs: &[Spec]) -> String {
    specs.iter().map(|s| format!("{s}\n")).collect()
}

#[test]
fn shipped_sets_match_a_regeneration() {
    for (n, count, seed) in SETS {
        let set = spec_lang::spec_set(n, count, seed);
        assert_eq!(
            set.train.len(),
            count * 4 / 5,
            "train size for {n} objectives"
        );
        assert_eq!(set.train.len() + set.test.len(), count);
        for (split, specs) in [("train", &set.train), ("test", &set.test)] {
            let path = specs_dir().join(format!("o{n}-{count}.{split}.txt"));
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
    for (n, count, _) in SETS {
        let vocab = Vocab::new(n);
        let mut seen = std::collections::HashSet::new();
        for split in ["train", "test"] {
            let path = specs_dir().join(format!("o{n}-{count}.{split}.txt"));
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
