//! `morl_logic._core.World`: one of the project's worlds (`morl_env::World`) stepped from Python;
//! the Gymnasium environment `morl_logic.MorlLogicEnv` is a thin Python class over it.

use std::str::FromStr;

use morl_env::{MoEnv, ObsKind, TabularModel, WORLD_NAMES, World};
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// One of the built-in worlds, by name (`World.names()`): `World("nav-12x12", objectives=3)`.
///
/// Observations are `float32` vectors in [0, 1] (`obs="one-hot"`: the position one-hot, then
/// any item flags; `obs="coords"`: the normalised position, then the flags; `obs="one-hot+coords"`:
/// the one-hot position, the normalised position, then the flags), reward vectors
/// `float32` in [0, 1]^k. Episodes end with `terminated` (a terminal state) or `truncated` (the
/// time limit, `horizon` steps).
#[pyclass(module = "morl_logic._core", name = "World")]
pub struct PyWorld {
    world: World,
    obs: Vec<f32>,
    reward: Vec<f32>,
    /// Whether an episode is under way (reset called and not yet over).
    running: bool,
}

#[pymethods]
impl PyWorld {
    #[new]
    #[pyo3(signature = (name, objectives = None, obs = "one-hot"))]
    fn new(name: &str, objectives: Option<usize>, obs: &str) -> PyResult<PyWorld> {
        let kind = ObsKind::from_str(obs).map_err(PyValueError::new_err)?;
        let world = World::by_name(name, objectives, kind).map_err(|e| {
            PyValueError::new_err(format!("{e} (the worlds are {})", WORLD_NAMES.join(", ")))
        })?;
        Ok(PyWorld {
            obs: vec![0.0; world.obs_dim()],
            reward: vec![0.0; world.n_objectives()],
            world,
            running: false,
        })
    }

    /// The names of the built-in worlds.
    #[staticmethod]
    fn names() -> Vec<&'static str> {
        WORLD_NAMES.to_vec()
    }

    /// The world's name, e.g. `nav-12x12`.
    #[getter]
    fn name(&self) -> String {
        self.world.name()
    }

    /// Length of an observation vector.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.world.obs_dim()
    }

    /// Number of discrete actions.
    #[getter]
    fn n_actions(&self) -> usize {
        self.world.n_actions()
    }

    /// Number of objectives (reward components).
    #[getter]
    fn n_objectives(&self) -> usize {
        self.world.n_objectives()
    }

    /// The time limit in steps.
    #[getter]
    fn horizon(&self) -> usize {
        self.world.horizon()
    }

    /// The objectives' names, in order (`o1` first).
    #[getter]
    fn objective_names(&self) -> Vec<String> {
        self.world.objective_names()
    }

    /// The number of states of the world's exact model.
    #[getter]
    fn n_states(&self) -> usize {
        self.world.n_states()
    }

    /// The current state of the exact model (for a navigation world, the cell `row * N + col`).
    #[getter]
    fn state(&self) -> usize {
        self.world.state()
    }

    /// The map rows (`.` plain, `#` road, `H` hazard) of a navigation world, or None.
    #[getter]
    fn map_rows(&self) -> Option<Vec<String>> {
        self.world.as_nav().map(|n| n.map().rows())
    }

    /// Starts an episode; `seed` reseeds the world's random stream first. Returns the observation.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyArray1<f32>> {
        self.world.reset(seed, &mut self.obs);
        self.running = true;
        PyArray1::from_slice(py, &self.obs)
    }

    /// Takes `action`; returns `(observation, reward_vector, terminated, truncated)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: i64,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        Bound<'py, PyArray1<f32>>,
        bool,
        bool,
    )> {
        let n = self.world.n_actions();
        let a = usize::try_from(action)
            .ok()
            .filter(|&a| a < n)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "action {action} is not one of the {n} actions 0..{}",
                    n - 1
                ))
            })?;
        if !self.running {
            return Err(PyRuntimeError::new_err(
                "no episode under way: call reset() first (and again after terminated or truncated)",
            ));
        }
        let (terminated, truncated) = self.world.step(a, &mut self.reward, &mut self.obs);
        self.running = !(terminated || truncated);
        Ok((
            PyArray1::from_slice(py, &self.obs),
            PyArray1::from_slice(py, &self.reward),
            terminated,
            truncated,
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "World({:?}, objectives={})",
            self.world.name(),
            self.world.n_objectives()
        )
    }
}
