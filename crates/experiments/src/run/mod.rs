//! A run, from its configuration to its files: the experiment trait every experiment implements
//! once, the settings and their resolution, the run configuration, the world it trains in, the
//! zero-shot run, evaluated training runs, jobs and their resumable state, planned runs for a
//! cluster, the job pool, progress, TensorBoard event files, the named random streams, and the
//! run folder.

pub mod config;
pub mod experiment;
pub mod folder;
pub mod jobs;
pub mod plan;
pub mod pool;
pub mod progress;
pub mod seeds;
pub mod settings;
pub mod tensorboard;
pub mod training;
pub mod world;
pub mod zero_shot;
