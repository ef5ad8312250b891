//! Results: the metric rows of `metrics.csv` and the statistics over them.

pub mod metrics;
pub mod stats;
