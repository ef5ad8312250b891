//! The logic-conditioned DQN agent of the paper, in Burn.
//!
//! - [`nets`]: the networks as backend-agnostic Burn modules and their host passes — the spec
//!   encoder (3-layer bidirectional GRU), the UVFA Q-network, the three conditionings, and the
//!   host maths they share (`nets::host`, `nets::simd`).
//! - [`learn`]: learning from experience — the settings ([`learn::config`]), the replay buffer,
//!   the schedules and the length curriculum, the host Adam, one DQN step ([`learn::update`]),
//!   THE training loop ([`learn::train`], over any `morl_env::MoEnv` and any conditioning) and
//!   its checkpoints.
//! - [`score`]: greedy policies and their exact scores in any tabular world
//!   ([`score::scoring`]; the records in [`score::record`]).
//! - [`agentfile`]: trained-agent files (metadata + checkpoint), shared by the CLI and Python.
//! - [`query`]: a loaded agent asked about any spec: scores, greedy policy, most likely path.

pub mod agentfile;
pub mod error;
pub mod learn;
pub mod nets;
pub mod query;
pub mod score;

pub use error::{Error, Result};
