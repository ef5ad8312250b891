//! Heat-map panels of a grid map: one value per cell (darker is higher) with the map's road and
//! hazard marks, and optionally a policy's arrows.

use morl_env::{CellKind, GridMap};

use crate::figures::plot::{GridPanel, Mark};

/// Road and hazard marks of a map, for heat maps.
pub fn marks(map: &GridMap) -> Vec<Mark> {
    map.cells()
        .iter()
        .map(|c| match c {
            CellKind::Road => Mark::Road,
            CellKind::Hazard => Mark::Hazard,
            CellKind::Plain => Mark::None,
        })
        .collect()
}

/// A panel of `values` (one per cell) over `map`, with its marks and optional policy arrows,
/// coloured over the panel's own range.
pub fn panel(
    title: impl Into<String>,
    map: &GridMap,
    values: &[f32],
    arrows: Option<Vec<usize>>,
) -> GridPanel {
    GridPanel {
        title: title.into(),
        size: map.size(),
        values: values.iter().map(|&v| f64::from(v)).collect(),
        arrows,
        marks: Some(marks(map)),
        range: None,
    }
}
