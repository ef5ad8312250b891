//! The paper's grid worlds: the four moves, ASCII maps, the six objectives' per-cell rewards,
//! the navigation environment [`nav::NavEnv`] (one copy and many in lockstep) and its fast,
//! specialised exact oracle.

pub mod actions;
pub mod map;
pub mod nav;
pub mod oracle;
pub mod rewards;
pub mod vec_env;
