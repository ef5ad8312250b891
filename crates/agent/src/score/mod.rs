//! Greedy policies and their exact scores: in the navigation worlds ([`eval`]) and in any
//! tabular world ([`scoring`]).

pub mod eval;
pub mod scoring;
