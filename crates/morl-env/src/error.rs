//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong in `morl-env`.
///
/// Map errors carry the 1-based `line` and `column` (columns count characters, not bytes) of the
/// place in the map text where the problem was found; [`Error::location`] returns them.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// A character other than `.`, `#` or `H` in a map.
    #[error(
        "map line {line}, column {column}: unknown cell character {found:?} (expected '.' plain, '#' road or 'H' hazard)"
    )]
    UnknownCell {
        /// 1-based line.
        line: usize,
        /// 1-based column (in characters).
        column: usize,
        /// The offending character.
        found: char,
    },
    /// A map row whose length differs from the first row's.
    #[error(
        "map line {line}, column {column}: row has {found} cells but the first row has {expected}{}",
        match .extra { Some(c) => format!(" (unexpected {c:?})"), None => String::new() }
    )]
    RaggedRow {
        /// 1-based line of the offending row.
        line: usize,
        /// 1-based column where the row deviates: one past the expected width when the row is too
        /// long, one past its last cell when it is too short.
        column: usize,
        /// Width of the first row.
        expected: usize,
        /// Width of this row.
        found: usize,
        /// The first character beyond the expected width, when the row is too long.
        extra: Option<char>,
    },
    /// An empty line between map rows (only trailing empty lines are ignored).
    #[error("map line {line}, column 1: empty line inside the map")]
    BlankLine {
        /// 1-based line of the empty line.
        line: usize,
    },
    /// The map has a different number of rows and columns.
    #[error(
        "map line {line}, column {column}: map must be square, but it has {rows} rows of {cols} cells"
    )]
    NotSquare {
        /// 1-based line: the first extra row when there are too many rows, or the line after the
        /// last row when there are too few.
        line: usize,
        /// Always 1.
        column: usize,
        /// Number of rows.
        rows: usize,
        /// Number of columns.
        cols: usize,
    },
    /// The map has more rows or columns than [`crate::grid::map::MAX_SIDE`].
    #[error(
        "map line {line}, column {column}: map is at least {found} cells on a side, more than the {limit} allowed"
    )]
    MapTooLarge {
        /// 1-based line where the limit is passed.
        line: usize,
        /// 1-based column where the limit is passed.
        column: usize,
        /// Rows or columns seen.
        found: usize,
        /// The limit.
        limit: usize,
    },
    /// The map text has no rows.
    #[error("map is empty (line 1, column 1)")]
    EmptyMap,
    /// A 1×1 map: the `right`, `up` and centre rewards divide by `N − 1` or `(N − 1)/2`.
    #[error("map line 1, column 1: map is {size}x{size}, but the side must be at least 2")]
    MapTooSmall {
        /// The side of the map.
        size: usize,
    },
    /// No `#` cell: the road reward (distance to the nearest road cell) is undefined.
    #[error("map has no road cell '#' (line 1, column 1): the road reward would be undefined")]
    NoRoad,
    /// No `H` cell: the hazard reward (distance to the nearest hazard) is undefined.
    #[error("map has no hazard cell 'H' (line 1, column 1): the hazard reward would be undefined")]
    NoHazard,
    /// A cell vector of the wrong length was given to [`crate::GridMap::from_cells`].
    #[error("map of side {size} needs {expected} cells, got {found}")]
    CellCount {
        /// The side.
        size: usize,
        /// `size²`.
        expected: usize,
        /// The number given.
        found: usize,
    },
    /// [`crate::GridMap::builtin`] was asked for a size that is not shipped.
    #[error("no built-in map of size {size} (built-in sizes: 5, 12, 20)")]
    NoBuiltinMap {
        /// The size asked for.
        size: usize,
    },
    /// An objective count outside `1..=6`.
    #[error("number of objectives must be between 1 and 6 (the paper uses 2, 3, 4, 6), got {0}")]
    ObjectiveCount(usize),
    /// A slip probability outside `[0, 1]` (or NaN).
    #[error("slip probability must be in [0, 1], got {0}")]
    InvalidSlip(f64),
    /// A horizon of zero steps.
    #[error("horizon must be at least one step")]
    InvalidHorizon,
    /// A specification refers to an objective the environment does not have.
    #[error(
        "specification refers to objective o{objective}, but the environment has {n_objectives} objectives"
    )]
    SpecObjective {
        /// The (1-based) objective in the specification.
        objective: usize,
        /// The environment's number of objectives.
        n_objectives: usize,
    },
    /// A discount factor outside `[0, 1)` (or NaN).
    #[error("discount factor must be in [0, 1) for the infinite-horizon Q-table, got {0}")]
    InvalidGamma(f64),
    /// A table (policy or cell rewards) of the wrong length.
    #[error("{what} has {found} entries, expected {expected} (one per cell)")]
    TableLength {
        /// Which table: `"policy"` or `"cell rewards"`.
        what: &'static str,
        /// The number of cells.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// An action outside `0..4`.
    #[error("invalid action {action} at cell {cell} (actions are 0 up, 1 down, 2 left, 3 right)")]
    InvalidAction {
        /// The cell (index `row * N + col`) whose action is invalid.
        cell: usize,
        /// The action.
        action: usize,
    },
    /// An environment returned a reward outside `[0, 1]` (or NaN).
    #[error(
        "environment `{env}` returned {value} for objective {objective}; rewards must lie in [0, 1] (normalise them, e.g. min-max from the reward range)"
    )]
    RewardRange {
        /// The environment's name ([`crate::MoEnv::name`]).
        env: String,
        /// The 1-based objective.
        objective: usize,
        /// The value returned.
        value: f32,
    },
    /// An objective count asked of a world whose count is fixed.
    #[error("environment `{env}` has {fixed} objectives, not {asked}")]
    FixedObjectives {
        /// The world.
        env: String,
        /// Its number of objectives.
        fixed: usize,
        /// The number asked for.
        asked: usize,
    },
    /// A world name that is not one of the built-in worlds.
    #[error(
        "unknown environment `{0}` (expected nav-5x5, nav-12x12, nav-20x20, four-room or resource-gathering)"
    )]
    UnknownWorld(String),
    /// A tabular model that contradicts itself (a state out of range, probabilities that do not
    /// sum to one, a reward vector of the wrong length).
    #[error("tabular model of `{env}`: {problem}")]
    Model {
        /// The environment's name.
        env: String,
        /// What is wrong, and where.
        problem: String,
    },
    /// A policy chose an action the environment does not have.
    #[error("`{env}`: the policy chose action {action} {at}, but the actions are 0..{n_actions}")]
    PolicyAction {
        /// The environment's name.
        env: String,
        /// Where: the state and the policy, or the episode and the step.
        at: String,
        /// The action chosen.
        action: usize,
        /// The environment's number of actions.
        n_actions: usize,
    },
    /// A policy query answered with the wrong number of actions.
    #[error("policy query returned {found} actions for {expected} states")]
    QueryLength {
        /// The number of `(policy, state)` pairs asked about.
        expected: usize,
        /// The number of actions returned.
        found: usize,
    },
}

impl Error {
    /// The 1-based `(line, column)` in the map text where a map error was found, if it is one.
    ///
    /// Errors that concern the whole map (empty, too small, no road, no hazard) report `(1, 1)`.
    pub fn location(&self) -> Option<(usize, usize)> {
        match *self {
            Error::UnknownCell { line, column, .. }
            | Error::RaggedRow { line, column, .. }
            | Error::NotSquare { line, column, .. } => Some((line, column)),
            Error::BlankLine { line } => Some((line, 1)),
            Error::MapTooLarge { line, column, .. } => Some((line, column)),
            Error::EmptyMap | Error::MapTooSmall { .. } | Error::NoRoad | Error::NoHazard => {
                Some((1, 1))
            }
            _ => None,
        }
    }
}

/// `std::result::Result` with this crate's [`enum@Error`].
pub type Result<T> = std::result::Result<T, Error>;
