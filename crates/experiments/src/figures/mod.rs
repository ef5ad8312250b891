//! Figures: the plotting primitives (PNG + SVG, embedded font), score curves, each kind of run's
//! figures, heat-map panels of a map, and t-SNE.

pub mod curves;
pub mod heatmaps;
pub mod paths;
pub mod plot;
pub mod runs;
pub mod tsne;
