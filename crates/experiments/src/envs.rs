//! Which environment a command runs in: [`EnvArgs`] (a built-in map by size, or a map file) and
//! map files read with errors naming the file, line and column.

use std::path::{Path, PathBuf};

use clap::Args;
use morl_env::{GridMap, NavEnv, ObsKind};
use serde::{Deserialize, Serialize};

use crate::Failure;

/// Which environment: a built-in map by size, or a user's map file.
#[derive(Args, Clone, Debug, Serialize, Deserialize)]
pub struct EnvArgs {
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
            None => GridMap::builtin(self.size).map_err(|e| {
                Failure::input(format!(
                    "error: no built-in map of size {}: {e} (built-in sizes: 5, 12, 20; or pass --map FILE)",
                    self.size
                ))
            }),
        }
    }

    /// The environment with one-hot observations.
    pub fn load(&self) -> Result<NavEnv, Failure> {
        self.load_with_obs(ObsKind::OneHot)
    }

    /// The environment with the given observation kind.
    pub fn load_with_obs(&self, obs: ObsKind) -> Result<NavEnv, Failure> {
        let map = self.load_map()?;
        NavEnv::new(map, self.objectives, obs).map_err(|e| Failure::input(format!("error: {e}")))
    }
}

/// Reads and parses a map file; errors name the file, line and column.
pub fn load_map_file(path: &Path) -> Result<GridMap, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::input(format!("error: cannot read map {}: {e}", path.display())))?;
    GridMap::parse(&text).map_err(|e| Failure::input(format!("error: {}: {e}", path.display())))
}
