//! Which environment a command runs in: [`EnvArgs`] (a built-in world by name, a built-in map by
//! size, or a map file) and map files read with errors naming the file, line and column.

use std::path::{Path, PathBuf};

use clap::Args;
use morl_env::{GridMap, NavEnv, ObsKind, World};
use serde::{Deserialize, Serialize};

use crate::Failure;

/// Which environment: a built-in world by name, a built-in map by size, or a user's map file.
#[derive(Args, Clone, Debug, Serialize, Deserialize)]
pub struct EnvArgs {
    /// A built-in world by name: nav-5x5, nav-12x12, nav-20x20 (as --size), four-room or
    /// resource-gathering (MO-Gymnasium's, 3 objectives); overrides --size.
    #[arg(long)]
    pub env: Option<String>,
    /// Side of the built-in grid: 5, 12 or 20.
    #[arg(long, default_value_t = 12)]
    pub size: usize,
    /// Number of objectives (the first k of road, hazard, right, up, centre row, centre column).
    #[arg(long, default_value_t = 3)]
    pub objectives: usize,
    /// A map file of your own (`.` plain, `#` road, `H` hazard; row 0 is the top); overrides --size.
    #[arg(long)]
    pub map: Option<PathBuf>,
}

impl EnvArgs {
    /// The map: the user's file or the built-in one of `size`.
    pub fn load_map(&self) -> Result<GridMap, Failure> {
        match &self.map {
            Some(path) => load_map_file(path),
            // The error names the size and the built-in sizes itself.
            None => GridMap::builtin(self.size)
                .map_err(|e| Failure::input(format!("error: --size: {e}; or pass --map FILE"))),
        }
    }

    /// The world named by `--env` (or the navigation world of `--size` / `--map`).
    pub fn load_world(&self, obs: ObsKind) -> Result<World, Failure> {
        world(
            self.env.as_deref(),
            self.objectives,
            self.map.is_some(),
            obs,
            || self.load_with_obs(obs),
        )
    }

    /// The environment with one-hot observations (a navigation world: `--env` must name one).
    pub fn load(&self) -> Result<NavEnv, Failure> {
        self.load_with_obs(ObsKind::OneHot)
    }

    /// The navigation environment with the given observation kind.
    pub fn load_with_obs(&self, obs: ObsKind) -> Result<NavEnv, Failure> {
        if let Some(name) = &self.env {
            return match World::by_name(name, Some(self.objectives), obs) {
                Ok(World::Nav(e)) => Ok(e),
                Ok(_) => Err(not_nav(name)),
                Err(e) => Err(Failure::input(format!("error: --env: {e}"))),
            };
        }
        let map = self.load_map()?;
        NavEnv::new(map, self.objectives, obs).map_err(|e| Failure::input(format!("error: {e}")))
    }
}

/// Reads and parses a map file; errors name the file, line and column.
pub fn load_map_file(path: &Path) -> Result<GridMap, Failure> {
    let text = crate::files::read_text_of("map", path)?;
    GridMap::parse(&text).map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))
}

/// Checks, before a run folder is written, that the navigation world a configuration names can
/// be built (its map file reads and parses, its size is a built-in one); an error names the
/// configuration's field (`size = 7`), not a flag.
pub fn check_nav(
    size: usize,
    objectives: usize,
    map: &Option<PathBuf>,
    obs: ObsKind,
) -> Result<(), Failure> {
    let grid = match map {
        Some(path) => load_map_file(path)?,
        None => GridMap::builtin(size).map_err(|e| {
            Failure::input(format!(
                "error: size = {size}: {e}; or give a map file (`map`, or --map)"
            ))
        })?,
    };
    NavEnv::new(grid, objectives, obs)
        .map(|_| ())
        .map_err(|e| Failure::input(format!("error: {e}")))
}

/// The failure of a command that needs a navigation grid given another world.
pub fn not_nav(name: &str) -> Failure {
    Failure::input(format!(
        "error: --env {name}: this command works on the navigation grids only (nav-5x5, nav-12x12, nav-20x20 or --map)"
    ))
}

/// The world of a configuration: `name` (a built-in world) if given, else `nav()` (the
/// navigation world of a size or map file); a name together with a map file is an error.
pub fn world(
    name: Option<&str>,
    objectives: usize,
    has_map: bool,
    obs: ObsKind,
    nav: impl FnOnce() -> Result<NavEnv, Failure>,
) -> Result<World, Failure> {
    match name {
        None => Ok(World::Nav(nav()?)),
        Some(_) if has_map => Err(Failure::input(
            "error: give either --env or --map, not both".to_string(),
        )),
        Some(n) => World::by_name(n, Some(objectives), obs)
            .map_err(|e| Failure::input(format!("error: --env: {e}"))),
    }
}
