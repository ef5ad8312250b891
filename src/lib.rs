//! morl-logic: tell a trained multi-objective RL agent what to care about with a logical formula.
//!
//! This umbrella crate re-exports the workspace's library crates; the cross-crate integration
//! tests live in `tests/`. See `ARCHITECTURE.md` for the code map.

pub use agent;
pub use morl_env;
pub use spec_lang;
