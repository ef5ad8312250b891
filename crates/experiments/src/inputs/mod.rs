//! What a user gives: worlds and map files, specs and spec files, caret diagnostics, agent files.

pub mod agentfile;
pub mod diag;
pub mod envs;
pub mod specs;
