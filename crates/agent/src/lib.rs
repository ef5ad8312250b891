//! The logic-conditioned DQN agent of the paper, in Burn.
//!
//! Model (backend-agnostic Burn modules): [`encoder`] (3-layer bidirectional GRU over spec tokens),
//! [`qnet`] (the UVFA Q-network), [`model`] (the three conditionings), [`update`] (one DQN learning step).
//! Training: [`config`], [`replay`] (over [`obs_table`]), [`schedule`], [`curriculum`] (with
//! [`priority`]), [`train`] (the one loop, over any `morl_env::MoEnv` and any conditioning),
//! [`eval`] (navigation worlds),
//! [`scoring`] (exact scores in any tabular world), [`checkpoint`], [`agentfile`] (trained-agent files),
//! [`adam`] (a fused Adam for CPU backends); `simd` (run-time SIMD dispatch of the host loops).

pub mod encoder;
pub mod model;
pub mod qnet;
pub mod update;

pub mod adam;
pub mod agentfile;
pub mod checkpoint;
pub mod config;
pub mod curriculum;
pub mod error;
pub mod eval;
pub mod obs_table;
pub mod priority;
pub mod replay;
pub mod schedule;
pub mod scoring;
mod simd;
pub mod train;

pub use error::{Error, Result};
