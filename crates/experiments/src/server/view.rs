//! What the playground's page draws beside the numbers of a query (`POST /api/view`'s `map`): on
//! a navigation grid the spec's reward per cell, the agent's and the optimal action per cell and
//! the cells where they differ; in a port its map (walls, items, enemies, each objective's
//! cells) and the cell and direction of each step of the greedy policy's most likely path.

use agent::query::{Answer, QueryAgent};
use morl_env::{NavEnv, Oracle};
use serde_json::{Value, json};
use spec_lang::Spec;

use crate::Failure;
use crate::figures::paths;
use crate::figures::plot::Mark;

/// The map of `ans`, the answer of `q` under `spec`.
pub fn map(q: &QueryAgent, spec: &Spec, ans: &Answer) -> Result<Value, Failure> {
    let world = &q.agent().env;
    match (world.as_nav(), &ans.cells) {
        (Some(nav), Some(cells)) => grid(nav, spec, cells),
        _ => port(world, ans),
    }
}

/// A navigation grid: `size`, the map's `rows` (`.` plain, `#` road, `H` hazard), the spec's
/// `rewards` per cell (`row * size + col`), the `agent`'s and the `optimal` action per cell
/// (0 up, 1 down, 2 left, 3 right; the optimum's at t = 0) and the cells where they `differ`.
fn grid(nav: &NavEnv, spec: &Spec, cells: &[usize]) -> Result<Value, Failure> {
    let oracle = Oracle::new(nav);
    let rewards = oracle
        .try_spec_rewards(spec)
        .map_err(|e| Failure::input(format!("error: {e}")))?;
    let optimal = oracle.optimum(&rewards).policy;
    let differ: Vec<usize> = (0..cells.len())
        .filter(|&c| cells[c] != optimal[c])
        .collect();
    Ok(json!({
        "kind": "grid",
        "size": nav.size(),
        "rows": nav.map().rows(),
        "rewards": rewards,
        "agent": cells,
        "optimal": optimal,
        "differ": differ,
    }))
}

/// The name of a mark on the page.
fn mark_name(m: &Mark) -> &'static str {
    match m {
        Mark::None => "none",
        Mark::Road => "road",
        Mark::Hazard => "enemy",
        Mark::Wall => "wall",
        Mark::Item => "item",
    }
}

/// A port: its `size`, each cell's mark (`none`, `wall`, `item`, `enemy`), each objective's
/// `name` and `cells`, and per step of the most likely path (as `likely_path` of the query) its
/// `cell` and `direction` (0 up, 1 down, 2 left, 3 right).
fn port(world: &morl_env::World, ans: &Answer) -> Result<Value, Failure> {
    let map = paths::port_map(world)
        .ok_or_else(|| Failure::other("a navigation grid's answer without its cells"))?;
    let objectives: Vec<Value> = map
        .objective_cells
        .iter()
        .zip(world.objective_names())
        .map(|(cells, name)| json!({ "name": name, "cells": cells }))
        .collect();
    let path: Vec<Value> = ans
        .path
        .iter()
        .map(|p| {
            let (cell, direction) = map.step(p.state, p.action);
            json!({ "cell": cell, "direction": direction })
        })
        .collect();
    Ok(json!({
        "kind": "port",
        "size": map.size,
        "marks": map.marks.iter().map(mark_name).collect::<Vec<_>>(),
        "objectives": objectives,
        "path": path,
    }))
}
