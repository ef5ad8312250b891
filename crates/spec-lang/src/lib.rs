//! The specification language of the paper: `ψ := o_n | ¬o_n | o_n >= c | o_n <= c | ψ ∧ ψ | ψ ∨ ψ`
//! with quantitative semantics in [0, 1].
//!
//! - [`lexer`]: source text to tokens with byte spans (ASCII, Unicode and word aliases);
//! - [`parser`]: tokens to a [`Spec`] ([`parse`], [`parse_for`]), with [`Diagnostic`]s;
//! - [`ast`]: the [`Spec`] tree; [`printer`]: its canonical text (`Display`);
//! - [`eval`](mod@eval): the semantics ([`eval()`], [`CompiledSpec`], [`eval_many`]);
//! - [`vocab`]: the encoder's token vocabulary ([`Vocab`]);
//! - [`generate`]: seeded random specs ([`generate_unique`], [`spec_set`]);
//! - [`rewrite`]: equivalent variants ([`equivalent_variants`], [`agree`]);
//! - [`render`](mod@render): errors as caret diagnostics ([`render::render`]), as the CLI prints them.
//!
//! ```
//! use spec_lang::{parse, eval};
//! let spec = parse("o2 ≥ 1.0 and (o1 or ¬o3)").unwrap();
//! assert_eq!(spec.to_string(), "o2 >= 1 & (o1 | !o3)");
//! assert_eq!(eval(&spec, &[0.2, 1.0, 0.25]), 0.75);
//! ```

pub mod ast;
pub mod error;
pub mod eval;
pub mod generate;
pub mod lexer;
pub mod parser;
pub mod printer;
pub mod render;
pub mod rewrite;
pub mod vocab;

pub use ast::Spec;
pub use error::{Diagnostic, Error, Result};
pub use eval::{CompiledSpec, eval, eval_many};
pub use generate::{GeneratorConfig, SpecSet, generate_unique, spec_set, spec_set_with};
pub use parser::{parse, parse_for};
pub use rewrite::{agree, equivalent_variants};
pub use vocab::Vocab;
