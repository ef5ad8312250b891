//! The six reward objectives and the per-cell reward table.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::grid::map::{CellKind, GridMap};

/// The largest number of objectives an environment can have.
pub const MAX_OBJECTIVES: usize = 6;

/// The objective counts the paper uses (3 for the 12×12 experiments, 2/4/6 for the variations).
pub const PAPER_OBJECTIVE_COUNTS: [usize; 4] = [2, 3, 4, 6];

/// Names of the objectives, in order (objective `i` is `OBJECTIVE_NAMES[i - 1]`).
pub const OBJECTIVE_NAMES: [&str; MAX_OBJECTIVES] = [
    "road",
    "hazard",
    "right",
    "up",
    "centre row",
    "centre column",
];

/// The name of objective `i` (1-based, as in `o1`): "road", "hazard", "right", "up",
/// "centre row", "centre column"; `"unknown"` outside `1..=6`.
pub fn objective_name(i: usize) -> &'static str {
    i.checked_sub(1)
        .and_then(|j| OBJECTIVE_NAMES.get(j))
        .copied()
        .unwrap_or("unknown")
}

/// The reward table of a map for its first `n_objectives` objectives: row-major
/// `[N² × n_objectives]`, entry `cell * n_objectives + (i − 1)` the reward of objective `i` for
/// entering `cell`. See the crate docs for the six definitions. Computed in f64, stored as f32.
///
/// # Errors
/// [`Error::ObjectiveCount`] unless `1 <= n_objectives <= 6`.
pub fn reward_table(map: &GridMap, n_objectives: usize) -> Result<Vec<f32>> {
    if !(1..=MAX_OBJECTIVES).contains(&n_objectives) {
        return Err(Error::ObjectiveCount(n_objectives));
    }
    let n = map.size();
    // A valid GridMap always has both, so these are never None.
    let d_road = map.distances_to(CellKind::Road).ok_or(Error::NoRoad)?;
    let d_haz = map.distances_to(CellKind::Hazard).ok_or(Error::NoHazard)?;
    let nf = n as f64;
    let half = nf / 2.0;
    let third = n.div_ceil(3) as f64;
    let last = (n - 1) as f64;
    let m = last / 2.0;
    let mut out = Vec::with_capacity(map.n_cells() * n_objectives);
    for cell in 0..map.n_cells() {
        let (row, col) = map.coords(cell);
        let (r, c) = (row as f64, col as f64);
        let all = [
            (1.0 - d_road[cell] as f64 / half).max(0.0),
            (d_haz[cell] as f64 / third).min(1.0),
            c / last,
            (last - r) / last,
            1.0 - (r - m).abs() / m,
            1.0 - (c - m).abs() / m,
        ];
        out.extend(all[..n_objectives].iter().map(|&v| v as f32));
    }
    Ok(out)
}

/// A serialisable reward table: the map, the objective names, and one reward vector per cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardTable {
    /// The side `N`.
    pub size: usize,
    /// The objective names, `objectives[i - 1]` for `o_i`.
    pub objectives: Vec<String>,
    /// The map rows (`.`, `#`, `H`).
    pub map: Vec<String>,
    /// One entry per cell, row-major.
    pub cells: Vec<CellRewards>,
}

/// One cell of a [`RewardTable`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellRewards {
    /// The cell index `row * N + col`.
    pub cell: usize,
    /// The row (0 is the top).
    pub row: usize,
    /// The column (0 is the left).
    pub col: usize,
    /// The cell's kind.
    pub kind: CellKind,
    /// The reward vector for entering the cell.
    pub reward: Vec<f32>,
}

impl RewardTable {
    /// Builds the table of a map for its first `n_objectives` objectives.
    ///
    /// # Errors
    /// [`Error::ObjectiveCount`] unless `1 <= n_objectives <= 6`.
    pub fn new(map: &GridMap, n_objectives: usize) -> Result<RewardTable> {
        let flat = reward_table(map, n_objectives)?;
        Ok(RewardTable::from_flat(map, n_objectives, &flat))
    }

    pub(crate) fn from_flat(map: &GridMap, n_objectives: usize, flat: &[f32]) -> RewardTable {
        RewardTable {
            size: map.size(),
            objectives: (1..=n_objectives)
                .map(|i| objective_name(i).to_string())
                .collect(),
            map: map.rows(),
            cells: flat
                .chunks(n_objectives)
                .enumerate()
                .map(|(cell, r)| {
                    let (row, col) = map.coords(cell);
                    CellRewards {
                        cell,
                        row,
                        col,
                        kind: map.cells()[cell],
                        reward: r.to_vec(),
                    }
                })
                .collect(),
        }
    }

    /// The rewards of objective `i` (1-based) for every cell, row-major, if it is in the table.
    pub fn objective(&self, i: usize) -> Option<Vec<f32>> {
        if i == 0 || i > self.objectives.len() {
            return None;
        }
        Some(self.cells.iter().map(|c| c.reward[i - 1]).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        let cases = [
            (1, "road"),
            (2, "hazard"),
            (3, "right"),
            (4, "up"),
            (5, "centre row"),
            (6, "centre column"),
            (0, "unknown"),
            (7, "unknown"),
        ];
        for (i, name) in cases {
            assert_eq!(objective_name(i), name);
        }
    }

    #[test]
    fn objective_count_checked() {
        let m = GridMap::builtin(12).unwrap();
        assert_eq!(reward_table(&m, 0), Err(Error::ObjectiveCount(0)));
        assert_eq!(reward_table(&m, 7), Err(Error::ObjectiveCount(7)));
        for k in 1..=6 {
            assert_eq!(reward_table(&m, k).unwrap().len(), 144 * k);
        }
    }

    #[test]
    fn all_rewards_in_unit_interval() {
        for n in [5, 12, 20] {
            let m = GridMap::builtin(n).unwrap();
            let t = reward_table(&m, 6).unwrap();
            assert!(t.iter().all(|&r| (0.0..=1.0).contains(&r)), "{n}x{n}");
        }
    }

    #[test]
    fn hand_checked_values_12() {
        let m = GridMap::builtin(12).unwrap();
        let t = reward_table(&m, 6).unwrap();
        let at = |row: usize, col: usize| &t[(row * 12 + col) * 6..(row * 12 + col + 1) * 6];
        // On the road: road 1; nearest hazard (1,2) from (5,0) is 4+2 = 6 -> min(1, 6/4) = 1.
        let r = at(5, 0);
        assert_eq!(r[0], 1.0);
        assert_eq!(r[1], 1.0);
        assert_eq!(r[2], 0.0);
        assert_eq!(r[3], (6.0 / 11.0) as f32);
        // On a hazard: hazard 0; (1,2) is 4 from road (5,2) -> 1 - 4/6.
        let r = at(1, 2);
        assert_eq!(r[1], 0.0);
        assert_eq!(r[0], (1.0 - 4.0 / 6.0) as f32);
        assert_eq!(r[2], (2.0 / 11.0) as f32);
        assert_eq!(r[3], (10.0 / 11.0) as f32);
        // Corner (0,0): road distance 5 -> 1/6; hazard (1,2) distance 3 -> 3/4.
        let r = at(0, 0);
        assert_eq!(r[0], (1.0 - 5.0 / 6.0) as f32);
        assert_eq!(r[1], 0.75);
        assert_eq!(r[3], 1.0);
        // Centre rows/cols: m = 5.5; row 5 and 6 -> 1 - .5/5.5; edges -> 0.
        assert_eq!(r[4], 0.0);
        assert_eq!(r[5], 0.0);
        assert_eq!(at(5, 6)[4], (1.0 - 0.5 / 5.5) as f32);
        assert_eq!(at(6, 5)[5], (1.0 - 0.5 / 5.5) as f32);
        // Far from the road: (11,11) is 4 below (7,11) -> 1 - 4/6; (0,11) is 7 away -> 0.
        assert_eq!(at(11, 11)[0], (1.0 - 4.0 / 6.0) as f32);
        assert_eq!(at(0, 11)[0], 0.0);
    }

    #[test]
    fn odd_side_uses_real_half_and_integer_ceil_third() {
        // 5x5: N/2 = 2.5, ceil(5/3) = 2, m = 2 (centre rewards reach exactly 1).
        let m = GridMap::builtin(5).unwrap();
        let t = reward_table(&m, 6).unwrap();
        let at = |row: usize, col: usize| &t[(row * 5 + col) * 6..(row * 5 + col + 1) * 6];
        assert_eq!(at(0, 0)[0], (1.0 - 2.0 / 2.5) as f32);
        assert_eq!(at(0, 0)[1], 1.0); // hazard (1,3) is 4 away, 4/2 capped at 1
        assert_eq!(at(0, 3)[1], 0.5);
        assert_eq!(at(2, 2)[4], 1.0);
        assert_eq!(at(2, 2)[5], 1.0);
    }

    #[test]
    fn table_serialises() {
        let m = GridMap::builtin(5).unwrap();
        let t = RewardTable::new(&m, 3).unwrap();
        assert_eq!(t.objectives, vec!["road", "hazard", "right"]);
        assert_eq!(t.cells.len(), 25);
        assert_eq!(t.cells[7].row, 1);
        assert_eq!(t.cells[7].col, 2);
        assert_eq!(t.objective(3).unwrap()[4], 1.0);
        assert!(t.objective(4).is_none());
        let json = serde_json::to_string(&t).unwrap();
        let back: RewardTable = serde_json::from_str(&json).unwrap();
        assert_eq!(back, t);
    }
}
