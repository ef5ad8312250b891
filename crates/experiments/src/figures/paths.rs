//! A policy's most likely path drawn on a port's map (four-room, resource-gathering), whose
//! states are not cells: how often the path is in each cell (darker is more), the action it takes
//! there first, the walls and what there is to collect or avoid.

use morl_env::{PathStep, World, ports};

use crate::figures::plot::{GridPanel, Mark, NO_ARROW};

/// The panel direction (0 up, 1 down, 2 left, 3 right) of a four-room action (0 left, 1 up,
/// 2 right, 3 down).
fn four_room_direction(action: usize) -> usize {
    match action {
        ports::four_room::LEFT => 2,
        ports::four_room::UP => 0,
        ports::four_room::RIGHT => 3,
        _ => 1,
    }
}

/// The panel of `path` on the map of the port `world` (`None` for a navigation grid, which is
/// drawn cell by cell instead).
pub fn port_path(world: &World, title: impl Into<String>, path: &[PathStep]) -> Option<GridPanel> {
    // The map's side, its marks, and each step's cell and panel direction.
    let (size, marks, steps): (usize, Vec<Mark>, Vec<(usize, usize)>) = match world {
        World::Nav(_) => return None,
        World::FourRoom(e) => {
            let (rows, cols) = e.grid_size();
            let mut marks: Vec<Mark> = (0..rows * cols)
                .map(|i| {
                    if e.is_wall(i / cols, i % cols) {
                        Mark::Wall
                    } else {
                        Mark::None
                    }
                })
                .collect();
            for (r, c, _) in e.shape_cells() {
                marks[r * cols + c] = Mark::Item;
            }
            let (gr, gc) = e.goal();
            marks[gr * cols + gc] = Mark::Item;
            let steps = path
                .iter()
                .map(|p| {
                    let (r, c) = e.cell_of(p.state);
                    (r * cols + c, four_room_direction(p.action))
                })
                .collect();
            (rows, marks, steps)
        }
        World::ResourceGathering(e) => {
            let (rows, cols) = e.grid_size();
            let marks = (0..rows * cols)
                .map(|i| match e.map_label(i / cols, i % cols) {
                    "E1" | "E2" => Mark::Hazard,
                    "" => Mark::None,
                    _ => Mark::Item,
                })
                .collect();
            // Its actions are the grid's: 0 up, 1 down, 2 left, 3 right.
            let steps = path
                .iter()
                .map(|p| {
                    let (r, c) = e.cell_of(p.state);
                    (r * cols + c, p.action)
                })
                .collect();
            (rows, marks, steps)
        }
    };
    let mut visits = vec![0.0; size * size];
    let mut arrows = vec![NO_ARROW; size * size];
    for (cell, direction) in steps {
        visits[cell] += 1.0;
        if arrows[cell] == NO_ARROW {
            arrows[cell] = direction;
        }
    }
    Some(GridPanel {
        title: title.into(),
        size,
        values: visits,
        arrows: Some(arrows),
        marks: Some(marks),
        range: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_is_counted_per_cell_with_its_first_action() {
        let world = World::by_name("resource-gathering", None, morl_env::ObsKind::OneHot).unwrap();
        let World::ResourceGathering(e) = &world else {
            panic!("resource-gathering")
        };
        let here = e.state_id(4, 2, false, false);
        let up = e.state_id(3, 2, false, false);
        let step = |state, action| PathStep {
            state,
            action,
            next: up,
            reward: vec![0.0; 3],
            terminated: false,
        };
        let path = [step(here, 0), step(up, 3), step(up, 2)];
        let p = port_path(&world, "t", &path).unwrap();
        assert_eq!(p.size, 5);
        assert_eq!(p.values[4 * 5 + 2], 1.0);
        assert_eq!(p.values[3 * 5 + 2], 2.0);
        let arrows = p.arrows.unwrap();
        assert_eq!(arrows[3 * 5 + 2], 3, "the first action taken in the cell");
        assert_eq!(arrows[0], NO_ARROW, "no arrow where the path never is");
        assert!(matches!(p.marks.unwrap()[4 * 5 + 2], Mark::Item), "home");
        // Four-room's actions are turned into the panel's directions (its 1 is up, the panel's 0).
        let fr = World::by_name("four-room", None, morl_env::ObsKind::OneHot).unwrap();
        let World::FourRoom(f) = &fr else {
            panic!("four-room")
        };
        let start = f.start_state();
        let p = port_path(&fr, "t", &[step(start, ports::four_room::UP)]).unwrap();
        let (r, c) = f.cell_of(start);
        assert_eq!(p.arrows.unwrap()[r * 13 + c], 0);
        assert!(
            port_path(
                &World::by_name("nav-5x5", None, morl_env::ObsKind::OneHot).unwrap(),
                "t",
                &[]
            )
            .is_none()
        );
    }
}
