//! Semantics-preserving rewriting: many distinct source texts for one spec.
//!
//! The rules hold exactly for the quantitative semantics (min and max on `f32`, so the values
//! are bit-identical, not just close):
//!
//! - commutation: `a & b ≡ b & a`, `a | b ≡ b | a`;
//! - association: `(a & b) & c ≡ a & (b & c)`, likewise for `|`;
//! - idempotence: `a ≡ a & a ≡ a | a`;
//! - absorption: `a ≡ a & (a | φ) ≡ a | (a & φ)` for any `φ` (here a random atom, or two,
//!   over the spec's objectives with constants from {0, .1, …, 1});
//! - redundant parentheses: `a ≡ (a)`.
//!
//! A variant is the result of a few random rewrite steps (few first; more only once few stop
//! giving new texts), each at a uniformly chosen node, printed in ASCII with the parentheses the
//! tree needs plus the redundant ones the steps added. Variants longer than
//! [`MAX_VARIANT_LEN`] characters are discarded.

use std::collections::HashSet;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::ast::Spec;
use crate::eval::CompiledSpec;
use crate::generate::GeneratorConfig;
use crate::printer::{needs_parens, write_atom};

/// The longest variant text kept, in characters.
pub const MAX_VARIANT_LEN: usize = 120;

/// A source tree: a spec with its redundant parentheses.
#[derive(Clone, Debug, PartialEq)]
enum Src {
    Atom(Spec),
    Bin(bool, Box<Src>, Box<Src>),
    Paren(Box<Src>),
}

impl Src {
    fn of(spec: &Spec) -> Src {
        match spec {
            Spec::And(a, b) => Src::Bin(true, Box::new(Src::of(a)), Box::new(Src::of(b))),
            Spec::Or(a, b) => Src::Bin(false, Box::new(Src::of(a)), Box::new(Src::of(b))),
            atom => Src::Atom(atom.clone()),
        }
    }

    fn spec(&self) -> Spec {
        match self {
            Src::Atom(s) => s.clone(),
            Src::Bin(and, a, b) => {
                let (a, b) = (Box::new(a.spec()), Box::new(b.spec()));
                if *and {
                    Spec::And(a, b)
                } else {
                    Spec::Or(a, b)
                }
            }
            Src::Paren(x) => x.spec(),
        }
    }

    fn prec(&self) -> u8 {
        match self {
            Src::Bin(true, ..) => 2,
            Src::Bin(false, ..) => 1,
            _ => 3,
        }
    }

    fn write(&self, out: &mut String) {
        match self {
            Src::Atom(s) => write_atom(out, s).expect("writing to a String"),
            Src::Paren(x) => {
                out.push('(');
                x.write(out);
                out.push(')');
            }
            Src::Bin(and, a, b) => {
                let p = self.prec();
                for (child, right) in [(a, false), (b, true)] {
                    if right {
                        out.push_str(if *and { " & " } else { " | " });
                    }
                    if needs_parens(p, child.prec(), right) {
                        out.push('(');
                        child.write(out);
                        out.push(')');
                    } else {
                        child.write(out);
                    }
                }
            }
        }
    }

    fn text(&self) -> String {
        let mut s = String::new();
        self.write(&mut s);
        s
    }

    fn size(&self) -> usize {
        match self {
            Src::Atom(_) => 1,
            Src::Bin(_, a, b) => 1 + a.size() + b.size(),
            Src::Paren(x) => 1 + x.size(),
        }
    }

    /// The `idx`-th node in pre-order.
    fn node_mut(&mut self, idx: &mut usize) -> Option<&mut Src> {
        if *idx == 0 {
            return Some(self);
        }
        *idx -= 1;
        match self {
            Src::Atom(_) => None,
            Src::Paren(x) => x.node_mut(idx),
            Src::Bin(_, a, b) => match a.node_mut(idx) {
                Some(n) => Some(n),
                None => b.node_mut(idx),
            },
        }
    }

    fn unparen(&self) -> &Src {
        match self {
            Src::Paren(x) => x.unparen(),
            x => x,
        }
    }
}

fn bin(and: bool, a: Src, b: Src) -> Src {
    Src::Bin(and, Box::new(a), Box::new(b))
}

/// A random filler `φ` for absorption.
fn filler(atoms: &GeneratorConfig, rng: &mut ChaCha8Rng) -> Src {
    let a = Src::Atom(atoms.atom(rng));
    if rng.random_bool(0.25) {
        bin(rng.random_bool(0.5), a, Src::Atom(atoms.atom(rng)))
    } else {
        a
    }
}

/// One rewrite step at a random node.
fn step(tree: &mut Src, atoms: &GeneratorConfig, rng: &mut ChaCha8Rng) {
    let mut idx = rng.random_range(0..tree.size());
    let node = tree.node_mut(&mut idx).expect("index within size");
    let old = std::mem::replace(node, Src::Atom(Spec::Obj(1)));
    let is_bin = matches!(old, Src::Bin(..));
    // Rule weights: commute, associate, idempotence, absorption, parentheses, simplify.
    let weights = [
        if is_bin { 3.0 } else { 0.0 },
        if is_bin { 2.0 } else { 0.0 },
        1.5,
        1.5,
        if matches!(old, Src::Paren(_)) {
            0.2
        } else {
            1.5
        },
        0.5,
    ];
    let mut x = rng.random_range(0.0..weights.iter().sum::<f64>());
    let mut rule = 0;
    for (i, w) in weights.iter().enumerate() {
        if x < *w {
            rule = i;
            break;
        }
        x -= w;
    }
    let and = rng.random_bool(0.5);
    *node = match (rule, old) {
        (0, Src::Bin(op, a, b)) => Src::Bin(op, b, a),
        (1, Src::Bin(op, a, b)) => match (a.unparen().clone(), b.unparen().clone()) {
            (Src::Bin(op2, x, y), _) if op2 == op => bin(op, *x, Src::Bin(op, y, b)),
            (_, Src::Bin(op2, y, z)) if op2 == op => bin(op, Src::Bin(op, a, y), *z),
            _ => Src::Bin(op, b, a),
        },
        (2, old) => bin(and, old.clone(), old),
        (3, old) => {
            let phi = filler(atoms, rng);
            let inner = if rng.random_bool(0.5) {
                bin(!and, old.clone(), phi)
            } else {
                bin(!and, phi, old.clone())
            };
            if rng.random_bool(0.5) {
                bin(and, old, inner)
            } else {
                bin(and, inner, old)
            }
        }
        (4, old) => Src::Paren(Box::new(old)),
        // Simplify: drop parentheses, or undo idempotence.
        (_, Src::Paren(x)) => *x,
        (_, Src::Bin(_, a, b)) if a == b => *a,
        (_, old) => Src::Paren(Box::new(old)),
    };
}

/// Up to `count` distinct source texts, each parsing to a spec equivalent to `spec` (same value
/// on every reward vector) and different from `spec`'s canonical text; deterministic for a seed.
/// Texts are ASCII with canonical spacing, so distinct texts are distinct token sequences.
/// Variants with fewer rewrite steps come first. Returns fewer than `count` only if it cannot
/// find more within a bounded number of tries (even a single atom gives thousands).
pub fn equivalent_variants(spec: &Spec, count: usize, seed: u64) -> Vec<String> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let atoms = GeneratorConfig::new(spec.max_objective().max(1));
    let base = Src::of(spec);
    let mut seen: HashSet<String> = HashSet::new();
    seen.insert(spec.to_string());
    let mut out = Vec::with_capacity(count);
    let max_tries = count.saturating_mul(200).saturating_add(1000);
    let (mut max_steps, mut fruitless) = (1usize, 0usize);
    for _ in 0..max_tries {
        if out.len() >= count {
            break;
        }
        let mut tree = base.clone();
        for _ in 0..rng.random_range(1..=max_steps) {
            step(&mut tree, &atoms, &mut rng);
        }
        let text = tree.text();
        if text.len() <= MAX_VARIANT_LEN && !seen.contains(&text) {
            debug_assert_eq!(crate::parse(&text).as_ref(), Ok(&tree.spec()));
            seen.insert(text.clone());
            out.push(text);
            fruitless = 0;
        } else {
            fruitless += 1;
            if fruitless >= 20 && max_steps < 12 {
                max_steps += 1;
                fruitless = 0;
            }
        }
    }
    out
}

/// Whether `a` and `b` have the same value on every row of `rewards` (row-major
/// `[n_vectors × n_obj]`). False if either spec reads an objective beyond `n_obj`, or if the
/// shape is invalid (`n_obj == 0` or a partial last row).
pub fn agree(a: &Spec, b: &Spec, rewards: &[f32], n_obj: usize) -> bool {
    if n_obj == 0
        || !rewards.len().is_multiple_of(n_obj)
        || a.max_objective() > n_obj
        || b.max_objective() > n_obj
    {
        return false;
    }
    let (ca, cb) = (CompiledSpec::new(a), CompiledSpec::new(b));
    rewards
        .chunks_exact(n_obj)
        .all(|r| ca.eval(r) == cb.eval(r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse;

    fn rewards(n: usize, k: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n * k)
            .map(|i| {
                if i % 7 == 0 {
                    (rng.random_range(0..=10u32)) as f32 / 10.0
                } else {
                    rng.random_range(0.0..=1.0)
                }
            })
            .collect()
    }

    #[test]
    fn two_hundred_variants_of_the_paper_buckets() {
        let r = rewards(500, 3, 1);
        for src in [
            "o1 & o2 & o3",
            "!o3",
            "o1",
            "o1 >= .5 & o2",
            "o2 & (o1 | o3)",
            "o1 & !o2",
            "o1 <= 0 | !o2",
        ] {
            let spec = parse(src).unwrap();
            let vs = equivalent_variants(&spec, 200, 9);
            assert_eq!(vs.len(), 200, "{src}");
            let distinct: HashSet<_> = vs.iter().collect();
            assert_eq!(distinct.len(), 200);
            for v in &vs {
                assert!(v.len() <= MAX_VARIANT_LEN);
                let w = parse(v).unwrap_or_else(|e| panic!("{v}: {e}"));
                assert!(agree(&spec, &w, &r, 3), "{src} vs {v}");
                assert_ne!(v, src);
            }
            let mean = vs.iter().map(|v| v.len()).sum::<usize>() as f64 / 200.0;
            assert!(mean < 60.0, "{src}: mean variant length {mean}");
        }
    }

    #[test]
    fn long_specs_still_give_many_short_variants() {
        let mut specs = crate::generate_unique(&GeneratorConfig::new(3), 2000, 5);
        specs.sort_by_key(|s| std::cmp::Reverse(s.to_string().len()));
        let r = rewards(200, 3, 3);
        for s in &specs[..10] {
            let vs = equivalent_variants(s, 200, 1);
            assert_eq!(vs.len(), 200, "{s}");
            for v in &vs {
                assert!(v.len() <= MAX_VARIANT_LEN);
                assert!(agree(s, &parse(v).unwrap(), &r, 3), "{s} vs {v}");
            }
        }
        assert!(equivalent_variants(&specs[0], 0, 1).is_empty());
    }

    #[test]
    fn deterministic() {
        let s = parse("o1 | o2 >= .3").unwrap();
        assert_eq!(
            equivalent_variants(&s, 50, 3),
            equivalent_variants(&s, 50, 3)
        );
        assert_ne!(
            equivalent_variants(&s, 50, 3),
            equivalent_variants(&s, 50, 4)
        );
    }

    #[test]
    fn agree_detects_differences() {
        let r = rewards(100, 3, 2);
        let a = parse("o1 & o2").unwrap();
        assert!(agree(&a, &parse("o2 & o1").unwrap(), &r, 3));
        assert!(!agree(&a, &parse("o1 | o2").unwrap(), &r, 3));
        assert!(!agree(&a, &parse("o1 & o4").unwrap(), &r, 3));
        assert!(!agree(&a, &a, &r[..5], 3));
    }
}
