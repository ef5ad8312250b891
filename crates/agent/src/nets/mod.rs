//! The networks: Burn modules (the reference, differentiable by autodiff) and the host passes
//! that training and acting run, with hand-written backward passes checked against autodiff.

pub mod encoder;
pub mod host;
pub mod model;
pub mod qnet;
pub(crate) mod simd;
pub mod successor;
pub mod successor_compact;
