//! ASCII grid maps: parsing, the built-in maps, and rendering.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The sides of the built-in maps (`assets/maps/{5x5,12x12,20x20}.txt`).
pub const BUILTIN_SIZES: [usize; 3] = [5, 12, 20];

const MAP_5: &str = include_str!("../../../../assets/maps/5x5.txt");
const MAP_12: &str = include_str!("../../../../assets/maps/12x12.txt");
const MAP_20: &str = include_str!("../../../../assets/maps/20x20.txt");

/// The kind of a grid cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CellKind {
    /// An ordinary cell, `.` in a map file.
    Plain,
    /// A road cell, `#`.
    Road,
    /// A hazard cell, `H`.
    Hazard,
}

impl CellKind {
    /// The map-file character of this kind: `.`, `#` or `H`.
    pub fn symbol(self) -> char {
        match self {
            CellKind::Plain => '.',
            CellKind::Road => '#',
            CellKind::Hazard => 'H',
        }
    }

    /// The kind written as `c` in a map file, if any.
    pub fn from_symbol(c: char) -> Option<CellKind> {
        match c {
            '.' => Some(CellKind::Plain),
            '#' => Some(CellKind::Road),
            'H' => Some(CellKind::Hazard),
            _ => None,
        }
    }
}

/// The most rows (and columns) of a map: far above the paper's 20x20, low enough that the
/// exact oracle solves it in memory.
pub const MAX_SIDE: usize = 256;

/// A square grid of cells; row 0 is the top, column 0 the left. Cell index = `row * N + col`.
///
/// Every `GridMap` is valid: square, side at least 2, with at least one road and one hazard cell.
///
/// # Map files
/// One line per row, one character per cell: `.` plain, `#` road, `H` hazard. A trailing `\r` on
/// a line is ignored (CRLF files work), as are empty lines at the end of the file. These are
/// errors, reported with their 1-based line and column ([`Error::location`]):
/// - any other character, including spaces and tabs ([`Error::UnknownCell`]);
/// - a row of a different length than the first row ([`Error::RaggedRow`]);
/// - an empty line before the last row ([`Error::BlankLine`]);
/// - a number of rows different from the number of columns ([`Error::NotSquare`]);
/// - no rows at all ([`Error::EmptyMap`]), a 1×1 map ([`Error::MapTooSmall`]);
/// - no road cell ([`Error::NoRoad`]) or no hazard cell ([`Error::NoHazard`]), since the road and
///   hazard rewards are distances to the nearest such cell.
///
/// Serialised (serde) as `{"size": N, "rows": ["....", ...]}`; deserialising validates the same way.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "MapRepr", into = "MapRepr")]
pub struct GridMap {
    size: usize,
    cells: Vec<CellKind>,
}

/// The serde form of a [`GridMap`].
#[derive(Clone, Serialize, Deserialize)]
struct MapRepr {
    size: usize,
    rows: Vec<String>,
}

impl From<GridMap> for MapRepr {
    fn from(map: GridMap) -> MapRepr {
        MapRepr {
            size: map.size,
            rows: map.rows(),
        }
    }
}

impl TryFrom<MapRepr> for GridMap {
    type Error = Error;
    fn try_from(repr: MapRepr) -> Result<GridMap> {
        let mut text = String::new();
        for row in &repr.rows {
            text.push_str(row);
            text.push('\n');
        }
        let map = GridMap::parse(&text)?;
        if map.size != repr.size {
            return Err(Error::NotSquare {
                line: 1,
                column: 1,
                rows: repr.rows.len(),
                cols: repr.size,
            });
        }
        Ok(map)
    }
}

impl GridMap {
    /// Parses an ASCII map (see the type's docs for the format and the errors).
    pub fn parse(text: &str) -> Result<GridMap> {
        // The first line longer than the limit, or the first line past it, is refused before
        // any cell is read (a 3000x3000 map would take gigabytes to solve).
        let too_large = |line: usize, column: usize, found: usize| Error::MapTooLarge {
            line,
            column,
            found,
            limit: MAX_SIDE,
        };
        for (i, l) in text.split('\n').enumerate() {
            let len = l.strip_suffix('\r').unwrap_or(l).chars().count();
            if len > MAX_SIDE {
                return Err(too_large(i + 1, MAX_SIDE + 1, len));
            }
            if i >= MAX_SIDE && !l.trim().is_empty() {
                let rows = text.split('\n').filter(|l| !l.trim().is_empty()).count();
                return Err(too_large(i + 1, 1, rows));
            }
        }
        let mut lines: Vec<&str> = text
            .split('\n')
            .map(|l| l.strip_suffix('\r').unwrap_or(l))
            .collect();
        while lines.last().is_some_and(|l| l.is_empty()) {
            lines.pop();
        }
        if lines.is_empty() {
            return Err(Error::EmptyMap);
        }
        let mut width = None;
        let mut cells = Vec::new();
        for (i, line) in lines.iter().enumerate() {
            let line_no = i + 1;
            if line.is_empty() {
                return Err(Error::BlankLine { line: line_no });
            }
            let mut count = 0;
            for (j, c) in line.chars().enumerate() {
                let kind = CellKind::from_symbol(c).ok_or(Error::UnknownCell {
                    line: line_no,
                    column: j + 1,
                    found: c,
                })?;
                cells.push(kind);
                count += 1;
            }
            match width {
                None => width = Some(count),
                Some(w) if w != count => {
                    return Err(Error::RaggedRow {
                        line: line_no,
                        column: w.min(count) + 1,
                        expected: w,
                        found: count,
                        extra: line.chars().nth(w),
                    });
                }
                Some(_) => {}
            }
        }
        let cols = width.unwrap_or(0);
        let rows = lines.len();
        if rows != cols {
            return Err(Error::NotSquare {
                line: rows.min(cols) + 1,
                column: 1,
                rows,
                cols,
            });
        }
        GridMap::from_cells(rows, cells)
    }

    /// Builds a map from its side and its cells in row-major order (index `row * size + col`),
    /// with the same validity checks as [`GridMap::parse`] (size, road, hazard).
    pub fn from_cells(size: usize, cells: Vec<CellKind>) -> Result<GridMap> {
        if size == 0 {
            return Err(Error::EmptyMap);
        }
        if cells.len() != size * size {
            return Err(Error::CellCount {
                size,
                expected: size * size,
                found: cells.len(),
            });
        }
        if size < 2 {
            return Err(Error::MapTooSmall { size });
        }
        if !cells.contains(&CellKind::Road) {
            return Err(Error::NoRoad);
        }
        if !cells.contains(&CellKind::Hazard) {
            return Err(Error::NoHazard);
        }
        Ok(GridMap { size, cells })
    }

    /// The built-in map of side `size` (5, 12 or 20; see [`BUILTIN_SIZES`]), compiled in from
    /// `assets/maps/`. The 12×12 map is the paper's navigation environment.
    pub fn builtin(size: usize) -> Result<GridMap> {
        let text = match size {
            5 => MAP_5,
            12 => MAP_12,
            20 => MAP_20,
            _ => return Err(Error::NoBuiltinMap { size }),
        };
        GridMap::parse(text)
    }

    /// The ASCII text of the built-in map of side `size`, if there is one.
    pub fn builtin_text(size: usize) -> Option<&'static str> {
        match size {
            5 => Some(MAP_5),
            12 => Some(MAP_12),
            20 => Some(MAP_20),
            _ => None,
        }
    }

    /// The side `N` of the square map.
    pub fn size(&self) -> usize {
        self.size
    }

    /// The number of cells, `N²`.
    pub fn n_cells(&self) -> usize {
        self.cells.len()
    }

    /// The kind of the cell at `(row, col)`.
    ///
    /// # Panics
    /// If `row` or `col` is not below [`GridMap::size`].
    pub fn cell(&self, row: usize, col: usize) -> CellKind {
        assert!(
            row < self.size && col < self.size,
            "cell ({row}, {col}) outside a {0}x{0} map",
            self.size
        );
        self.cells[row * self.size + col]
    }

    /// All cells in row-major order (index `row * N + col`).
    pub fn cells(&self) -> &[CellKind] {
        &self.cells
    }

    /// `(row, col)` of a cell index.
    pub fn coords(&self, cell: usize) -> (usize, usize) {
        (cell / self.size, cell % self.size)
    }

    /// The cell index `row * N + col`.
    pub fn index(&self, row: usize, col: usize) -> usize {
        row * self.size + col
    }

    /// Indices of all cells of a kind, in increasing order.
    pub fn cells_of(&self, kind: CellKind) -> Vec<usize> {
        (0..self.cells.len())
            .filter(|&i| self.cells[i] == kind)
            .collect()
    }

    /// The rows as strings of `.`, `#`, `H`.
    pub fn rows(&self) -> Vec<String> {
        self.cells
            .chunks(self.size)
            .map(|r| r.iter().map(|c| c.symbol()).collect())
            .collect()
    }

    /// Manhattan distance from every cell to the nearest cell of `kind` (row-major), or `None`
    /// if the map has no such cell.
    pub fn distances_to(&self, kind: CellKind) -> Option<Vec<usize>> {
        let targets: Vec<(usize, usize)> = self
            .cells_of(kind)
            .into_iter()
            .map(|i| self.coords(i))
            .collect();
        if targets.is_empty() {
            return None;
        }
        Some(
            (0..self.cells.len())
                .map(|i| {
                    let (r, c) = self.coords(i);
                    targets
                        .iter()
                        .map(|&(tr, tc)| r.abs_diff(tr) + c.abs_diff(tc))
                        .min()
                        .unwrap_or(0)
                })
                .collect(),
        )
    }

    /// Draws a policy (one action per cell, row-major) as arrows `↑ ↓ ← →`, one line per row,
    /// cells separated by a space; an invalid action is drawn as `?`.
    ///
    /// # Errors
    /// [`Error::TableLength`] if `policy` does not have one entry per cell.
    pub fn render_policy(&self, policy: &[usize]) -> Result<String> {
        if policy.len() != self.n_cells() {
            return Err(Error::TableLength {
                what: "policy",
                expected: self.n_cells(),
                found: policy.len(),
            });
        }
        let mut out = String::new();
        for row in policy.chunks(self.size) {
            let line: Vec<String> = row
                .iter()
                .map(|&a| crate::grid::actions::action_arrow(a).to_string())
                .collect();
            out.push_str(&line.join(" "));
            out.push('\n');
        }
        Ok(out)
    }
}

impl fmt::Display for GridMap {
    /// The map-file text: one line per row, each ended by `\n` (so `parse(&map.to_string())`
    /// gives the map back).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for row in self.rows() {
            writeln!(f, "{row}")?;
        }
        Ok(())
    }
}

impl std::str::FromStr for GridMap {
    type Err = Error;
    fn from_str(s: &str) -> Result<GridMap> {
        GridMap::parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_wider_or_taller_than_the_limit_is_refused() {
        let wide = format!("{}\n", ".".repeat(MAX_SIDE + 1));
        assert!(matches!(
            GridMap::parse(&wide),
            Err(Error::MapTooLarge { line: 1, column, found, .. }) if column == MAX_SIDE + 1 && found == MAX_SIDE + 1
        ));
        let tall = "..\n".repeat(MAX_SIDE + 5);
        assert!(matches!(
            GridMap::parse(&tall),
            Err(Error::MapTooLarge { line, found, .. }) if line == MAX_SIDE + 1 && found == MAX_SIDE + 5
        ));
        // At the limit the side is fine (the map is refused only for its missing road).
        let at = format!("{}\n", ".".repeat(MAX_SIDE)).repeat(MAX_SIDE);
        assert!(matches!(GridMap::parse(&at), Err(Error::NoRoad)));
    }

    const PAPER_12: &str = "............\n..H.........\n............\n.........H..\n............\n#####.......\n....#.......\n....########\n............\n.......H....\n.H..........\n............\n";

    #[test]
    fn builtin_maps_parse() {
        for &n in &BUILTIN_SIZES {
            let m = GridMap::builtin(n).unwrap();
            assert_eq!(m.size(), n);
            assert_eq!(m.n_cells(), n * n);
        }
        assert_eq!(GridMap::builtin(12).unwrap().to_string(), PAPER_12);
        assert_eq!(GridMap::builtin_text(12), Some(PAPER_12));
        assert!(matches!(
            GridMap::builtin(7),
            Err(Error::NoBuiltinMap { size: 7 })
        ));
    }

    #[test]
    fn builtin_hazard_counts_and_road_spans() {
        for (n, hazards) in [(5, 2), (12, 4), (20, 7)] {
            let m = GridMap::builtin(n).unwrap();
            assert_eq!(m.cells_of(CellKind::Hazard).len(), hazards, "{n}x{n}");
            // The road touches the left and the right edge and is 4-connected.
            let road = m.cells_of(CellKind::Road);
            assert!(road.iter().any(|&i| m.coords(i).1 == 0));
            assert!(road.iter().any(|&i| m.coords(i).1 == n - 1));
            let mut seen = vec![road[0]];
            let mut stack = vec![road[0]];
            while let Some(i) = stack.pop() {
                for &j in &road {
                    let (a, b) = (m.coords(i), m.coords(j));
                    if a.0.abs_diff(b.0) + a.1.abs_diff(b.1) == 1 && !seen.contains(&j) {
                        seen.push(j);
                        stack.push(j);
                    }
                }
            }
            assert_eq!(seen.len(), road.len(), "road of {n}x{n} is connected");
        }
    }

    #[test]
    fn cell_access() {
        let m = GridMap::builtin(12).unwrap();
        assert_eq!(m.cell(1, 2), CellKind::Hazard);
        assert_eq!(m.cell(5, 0), CellKind::Road);
        assert_eq!(m.cell(0, 0), CellKind::Plain);
        assert_eq!(m.index(7, 11), 7 * 12 + 11);
        assert_eq!(m.coords(7 * 12 + 11), (7, 11));
    }

    #[test]
    fn crlf_and_trailing_blank_lines() {
        let m = GridMap::parse("#.\r\n.H\r\n\r\n\n").unwrap();
        assert_eq!(m.size(), 2);
        assert_eq!(m.cell(1, 1), CellKind::Hazard);
        let m2 = GridMap::parse("#.\n.H").unwrap();
        assert_eq!(m, m2);
    }

    #[test]
    fn unknown_character_location() {
        let e = GridMap::parse("...\n.x#\n..H\n").unwrap_err();
        assert_eq!(
            e,
            Error::UnknownCell {
                line: 2,
                column: 2,
                found: 'x'
            }
        );
        assert_eq!(e.location(), Some((2, 2)));
        assert!(e.to_string().contains("line 2, column 2"));
        // Columns count characters, not bytes.
        let e = GridMap::parse("H#.\n.é.\n...\n").unwrap_err();
        assert_eq!(e.location(), Some((2, 2)));
        // A space is not a cell.
        let e = GridMap::parse("H#. \n...\n...\n").unwrap_err();
        assert_eq!(
            e,
            Error::UnknownCell {
                line: 1,
                column: 4,
                found: ' '
            }
        );
    }

    #[test]
    fn ragged_rows_location() {
        let e = GridMap::parse("H#.\n....\n...\n").unwrap_err();
        assert_eq!(
            e,
            Error::RaggedRow {
                line: 2,
                column: 4,
                expected: 3,
                found: 4,
                extra: Some('.')
            }
        );
        let e = GridMap::parse("H#.\n...\n..\n").unwrap_err();
        assert_eq!(
            e,
            Error::RaggedRow {
                line: 3,
                column: 3,
                expected: 3,
                found: 2,
                extra: None
            }
        );
    }

    #[test]
    fn blank_line_inside() {
        let e = GridMap::parse("H#.\n\n...\n...\n").unwrap_err();
        assert_eq!(e, Error::BlankLine { line: 2 });
        assert_eq!(e.location(), Some((2, 1)));
        let e = GridMap::parse("\nH#.\n...\n...\n").unwrap_err();
        assert_eq!(e, Error::BlankLine { line: 1 });
    }

    #[test]
    fn not_square() {
        let e = GridMap::parse("H#.\n...\n").unwrap_err();
        assert_eq!(
            e,
            Error::NotSquare {
                line: 3,
                column: 1,
                rows: 2,
                cols: 3
            }
        );
        let e = GridMap::parse("H#\n..\n..\n").unwrap_err();
        assert_eq!(
            e,
            Error::NotSquare {
                line: 3,
                column: 1,
                rows: 3,
                cols: 2
            }
        );
    }

    #[test]
    fn whole_map_errors() {
        assert_eq!(GridMap::parse("").unwrap_err(), Error::EmptyMap);
        assert_eq!(GridMap::parse("\n\n").unwrap_err(), Error::EmptyMap);
        assert_eq!(
            GridMap::parse("#\n").unwrap_err(),
            Error::MapTooSmall { size: 1 }
        );
        assert_eq!(GridMap::parse("..\n.H\n").unwrap_err(), Error::NoRoad);
        assert_eq!(GridMap::parse("..\n.#\n").unwrap_err(), Error::NoHazard);
        assert_eq!(Error::NoRoad.location(), Some((1, 1)));
        assert!(matches!(
            GridMap::from_cells(2, vec![CellKind::Road; 3]),
            Err(Error::CellCount { .. })
        ));
    }

    #[test]
    fn display_round_trip_and_from_str() {
        for &n in &BUILTIN_SIZES {
            let m = GridMap::builtin(n).unwrap();
            let back: GridMap = m.to_string().parse().unwrap();
            assert_eq!(back, m);
        }
    }

    #[test]
    fn serde_round_trip() {
        let m = GridMap::builtin(5).unwrap();
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(
            json,
            r####"{"size":5,"rows":[".....","...H.","###..","..###",".H..."]}"####
        );
        let back: GridMap = serde_json::from_str(&json).unwrap();
        assert_eq!(back, m);
        assert!(serde_json::from_str::<GridMap>(r#"{"size":2,"rows":["..",".."]}"#).is_err());
    }

    #[test]
    fn distances() {
        let m = GridMap::parse("#..\n...\n..H\n").unwrap();
        let d = m.distances_to(CellKind::Road).unwrap();
        assert_eq!(d, vec![0, 1, 2, 1, 2, 3, 2, 3, 4]);
        let d = m.distances_to(CellKind::Hazard).unwrap();
        assert_eq!(d, vec![4, 3, 2, 3, 2, 1, 2, 1, 0]);
    }

    #[test]
    fn policy_rendering() {
        let m = GridMap::parse("#.\n.H\n").unwrap();
        assert_eq!(m.render_policy(&[0, 1, 2, 3]).unwrap(), "↑ ↓\n← →\n");
        assert!(m.render_policy(&[0]).is_err());
    }
}
