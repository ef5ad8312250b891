//! The four moves of the grid worlds and their names.

/// The number of actions: 0 up, 1 down, 2 left, 3 right.
pub const N_ACTIONS: usize = 4;
/// Action 0: move one row up (towards row 0).
pub const UP: usize = 0;
/// Action 1: move one row down.
pub const DOWN: usize = 1;
/// Action 2: move one column left (towards column 0).
pub const LEFT: usize = 2;
/// Action 3: move one column right.
pub const RIGHT: usize = 3;
/// The default probability that the move is not the chosen one (then each of the other three
/// moves happens with probability `slip / 3`).
pub const DEFAULT_SLIP: f64 = 0.1;

/// The name of an action: "up", "down", "left", "right"; `"unknown"` for any other number.
pub fn action_name(action: usize) -> &'static str {
    match action {
        UP => "up",
        DOWN => "down",
        LEFT => "left",
        RIGHT => "right",
        _ => "unknown",
    }
}

/// An arrow for an action: `↑ ↓ ← →`; `?` for any other number.
pub fn action_arrow(action: usize) -> char {
    match action {
        UP => '↑',
        DOWN => '↓',
        LEFT => '←',
        RIGHT => '→',
        _ => '?',
    }
}
