//! The abstract syntax tree of a specification.
//!
//! Objectives are numbered from 1, as written (`o1` is `Spec::Obj(1)` and reads `r[0]`).
//! Parentheses are not part of the tree: `(o1)` and `o1` parse to the same `Spec`; the token
//! sequence of the source text (see `vocab`) keeps them.

use serde::{Deserialize, Serialize};

/// A specification `ψ := o_n | ¬o_n | o_n >= c | o_n <= c | ψ ∧ ψ | ψ ∨ ψ`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Spec {
    /// `o_n`: the value of objective `n` (1-based).
    Obj(usize),
    /// `¬o_n`: one minus the value of objective `n`.
    NotObj(usize),
    /// `o_n >= c`: 1 if `r[n] >= c` else 0.
    Ge(usize, f32),
    /// `o_n <= c`: 1 if `r[n] <= c` else 0.
    Le(usize, f32),
    /// `ψ ∧ ψ`: the minimum.
    And(Box<Spec>, Box<Spec>),
    /// `ψ ∨ ψ`: the maximum.
    Or(Box<Spec>, Box<Spec>),
}
