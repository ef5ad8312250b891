//! The subcommands, one file each; they never import each other (what several need lives in a
//! module named for the one thing it holds, outside this folder).

pub mod agent;
pub mod agents;
pub mod bench;
pub mod compare;
pub mod env;
pub mod report;
pub mod serve;
pub mod spec;
pub mod zero_shot;
