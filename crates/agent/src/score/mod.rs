//! Greedy policies and their exact scores in any tabular world: the records ([`record`]) and
//! the scorer ([`scoring`]).

pub mod record;
pub mod scoring;
