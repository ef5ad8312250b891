//! A port's map (four-room, resource-gathering), whose states are not cells, as panels: a
//! policy's most likely path on it (how often the path is in each cell, darker is more; the
//! action it takes there first) and what each objective counts, with the walls and what there is
//! to collect or avoid.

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

/// A port's map as the panels draw it: its side, each cell's mark, the cells where each
/// objective's reward comes from, and how a model state and an action are drawn (also the
/// playground's port map, `serve`).
pub(crate) struct PortMap<'a> {
    /// Its side (rows and columns; the cell of row `r`, column `c` is `r * size + c`).
    pub(crate) size: usize,
    /// Each cell's mark: a wall, an item, an enemy or nothing.
    pub(crate) marks: Vec<Mark>,
    /// Per objective, the cells of what it counts (four-room's shapes of one kind;
    /// resource-gathering's enemies, gold, gem).
    pub(crate) objective_cells: Vec<Vec<usize>>,
    /// A model state's `(row, column)`.
    cell_of: Box<dyn Fn(usize) -> (usize, usize) + 'a>,
    /// An action's panel direction (0 up, 1 down, 2 left, 3 right).
    direction: fn(usize) -> usize,
}

impl PortMap<'_> {
    /// The cell of a model state and the panel direction of an action taken there.
    pub(crate) fn step(&self, state: usize, action: usize) -> (usize, usize) {
        let (r, c) = (self.cell_of)(state);
        (r * self.size + c, (self.direction)(action))
    }
}

/// The map of the port `world` (`None` for a navigation grid, which is drawn cell by cell).
pub(crate) fn port_map(world: &World) -> Option<PortMap<'_>> {
    match world {
        World::Nav(_) => None,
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
            let mut objective_cells = vec![Vec::new(); e.objective_names().len()];
            for (r, c, kind) in e.shape_cells() {
                marks[r * cols + c] = Mark::Item;
                objective_cells[kind].push(r * cols + c);
            }
            let (gr, gc) = e.goal();
            marks[gr * cols + gc] = Mark::Item;
            Some(PortMap {
                size: rows,
                marks,
                objective_cells,
                cell_of: Box::new(|s| e.cell_of(s)),
                direction: four_room_direction,
            })
        }
        World::ResourceGathering(e) => {
            let (rows, cols) = e.grid_size();
            let label = |i: usize| e.map_label(i / cols, i % cols);
            let marks = (0..rows * cols)
                .map(|i| match label(i) {
                    "E1" | "E2" => Mark::Hazard,
                    "" => Mark::None,
                    _ => Mark::Item,
                })
                .collect();
            let cells_of = |labels: &[&str]| -> Vec<usize> {
                (0..rows * cols)
                    .filter(|&i| labels.contains(&label(i)))
                    .collect()
            };
            // Its objectives: enemy, gold, gem (paid on the way home).
            let objective_cells = vec![
                cells_of(&["E1", "E2"]),
                cells_of(&["R1"]),
                cells_of(&["R2"]),
            ];
            Some(PortMap {
                size: rows,
                marks,
                objective_cells,
                cell_of: Box::new(|s| e.cell_of(s)),
                // Its actions are the grid's: 0 up, 1 down, 2 left, 3 right.
                direction: |a| a,
            })
        }
    }
}

/// The panel of `path` on the map of the port `world` (`None` for a navigation grid, which is
/// drawn cell by cell instead).
pub fn port_path(world: &World, title: impl Into<String>, path: &[PathStep]) -> Option<GridPanel> {
    let map = port_map(world)?;
    let size = map.size;
    let mut visits = vec![0.0; size * size];
    let mut arrows = vec![NO_ARROW; size * size];
    for p in path {
        let (cell, direction) = map.step(p.state, p.action);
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
        marks: Some(map.marks),
        range: None,
    })
}

/// One panel per objective of the port `world`: its map with the cells of what the objective
/// counts shaded (`None` for a navigation grid, whose objectives are reward maps).
pub fn port_objectives(world: &World) -> Option<Vec<GridPanel>> {
    let map = port_map(world)?;
    let names = world.objective_names();
    Some(
        map.objective_cells
            .iter()
            .zip(&names)
            .enumerate()
            .map(|(i, (cells, name))| {
                let mut values = vec![0.0; map.size * map.size];
                for &c in cells {
                    values[c] = 1.0;
                }
                GridPanel {
                    title: format!("o{}: {name}", i + 1),
                    size: map.size,
                    values,
                    arrows: None,
                    marks: Some(map.marks.clone()),
                    range: Some((0.0, 1.0)),
                }
            })
            .collect(),
    )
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
        let nav = World::by_name("nav-5x5", None, morl_env::ObsKind::OneHot).unwrap();
        assert!(port_path(&nav, "t", &[]).is_none() && port_objectives(&nav).is_none());
        // Each objective's panel shades its own cells: four-room's shapes of one kind, and
        // resource-gathering's two enemies, its gold and its gem.
        let shapes = port_objectives(&fr).unwrap();
        assert_eq!(shapes.len(), 3);
        let shaded = |p: &GridPanel| p.values.iter().filter(|&&v| v > 0.0).count();
        let counts: Vec<usize> = shapes.iter().map(shaded).collect();
        assert_eq!(counts.iter().sum::<usize>(), f.shape_cells().len());
        let rg: Vec<usize> = port_objectives(&world)
            .unwrap()
            .iter()
            .map(shaded)
            .collect();
        assert_eq!(rg, vec![2, 1, 1]);
    }
}
