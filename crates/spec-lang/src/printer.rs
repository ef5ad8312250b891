//! The printer: one canonical text per [`Spec`] (its `Display`).
//!
//! Canonical form: binary operators surrounded by single spaces (`o1 & o2 | o3`), comparisons as
//! `o1 >= .5`, negation as `!o3`, only the parentheses the precedence rules need (`&` tighter than
//! `|`, both left-associative, so a right operand of the same operator gets parentheses:
//! `o1 & (o2 & o3)`). Constants use the shortest text that reads back as the same `f32`, with the
//! leading zero dropped: `0`, `.5`, `.85`, `1`. For every spec with constants in [0, 1],
//! `parse(&spec.to_string()) == Ok(spec)`.

use std::fmt::{self, Write};

use crate::ast::Spec;

/// The canonical text of a constant: `0`, `.5`, `.85`, `1` (shortest round-trip `f32` text).
pub fn format_constant(c: f32) -> String {
    if c == 0.0 {
        return "0".to_string();
    }
    let s = c.to_string();
    match s.strip_prefix("0.") {
        Some(rest) => format!(".{rest}"),
        None => s,
    }
}

/// Precedence of the node's top operator: 1 for `|`, 2 for `&`, 3 for atoms.
pub(crate) fn precedence(spec: &Spec) -> u8 {
    match spec {
        Spec::Or(..) => 1,
        Spec::And(..) => 2,
        _ => 3,
    }
}

/// Whether a child with precedence `child` needs parentheses under an operator of precedence
/// `parent` (left-associative operators: the right child needs them at equal precedence).
pub(crate) fn needs_parens(parent: u8, child: u8, right: bool) -> bool {
    child < parent || (right && child == parent)
}

/// Writes the atom `spec` (not `And`/`Or`).
pub(crate) fn write_atom(f: &mut impl Write, spec: &Spec) -> fmt::Result {
    match spec {
        Spec::Obj(n) => write!(f, "o{n}"),
        Spec::NotObj(n) => write!(f, "!o{n}"),
        Spec::Ge(n, c) => write!(f, "o{n} >= {}", format_constant(*c)),
        Spec::Le(n, c) => write!(f, "o{n} <= {}", format_constant(*c)),
        Spec::And(..) | Spec::Or(..) => unreachable!("write_atom on a binary node"),
    }
}

fn write_spec(f: &mut impl Write, spec: &Spec) -> fmt::Result {
    let (l, r, op) = match spec {
        Spec::And(l, r) => (l, r, " & "),
        Spec::Or(l, r) => (l, r, " | "),
        atom => return write_atom(f, atom),
    };
    let p = precedence(spec);
    for (child, right) in [(l, false), (r, true)] {
        if right {
            f.write_str(op)?;
        }
        if needs_parens(p, precedence(child), right) {
            f.write_char('(')?;
            write_spec(f, child)?;
            f.write_char(')')?;
        } else {
            write_spec(f, child)?;
        }
    }
    Ok(())
}

impl fmt::Display for Spec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_spec(f, self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse;

    #[test]
    fn constants() {
        assert_eq!(format_constant(0.0), "0");
        assert_eq!(format_constant(-0.0), "0");
        assert_eq!(format_constant(0.5), ".5");
        assert_eq!(format_constant(0.85), ".85");
        assert_eq!(format_constant(1.0), "1");
        assert_eq!(format_constant(0.1), ".1");
        assert_eq!(format_constant(1e-7), ".0000001");
    }

    #[test]
    fn canonical_forms() {
        for (src, canon) in [
            ("o2>=1.0 and (o1 or not o3)", "o2 >= 1 & (o1 | !o3)"),
            ("((o1))", "o1"),
            ("(o1 & o2) & o3", "o1 & o2 & o3"),
            ("o1 & (o2 & o3)", "o1 & (o2 & o3)"),
            ("o1 | (o2 & o3)", "o1 | o2 & o3"),
            ("(o1 | o2) & o3", "(o1 | o2) & o3"),
            ("o1 | (o2 | o3)", "o1 | (o2 | o3)"),
            ("(o1 | o2) | o3", "o1 | o2 | o3"),
            ("o1 >= 0.50 | -o2 & o3 <= 0", "o1 >= .5 | !o2 & o3 <= 0"),
        ] {
            assert_eq!(parse(src).unwrap().to_string(), canon, "{src}");
        }
    }
}
