//! `morl_logic.Agent`: a trained agent of any kind (a logic agent, a successor-feature GPI agent)
//! loaded from an agent file (`agent::agentfile`), in any world (a navigation grid or a port),
//! asked for actions, Q-values, policies and the exact scores that `experiments query` prints
//! (both through `agent::query`).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use agent::agentfile::{self, shipped};
use agent::nets::host::argmax_rows;
use agent::query::QueryAgent;
use burn::tensor::Device;
use morl_env::{MoEnv, NavEnv, TabularModel};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use spec_lang::Spec;

use crate::spec::{PySpec, spec_error};

/// A trained agent: `Agent.load("runs/zs/checkpoints/curriculum.ckpt")` (a logic agent) or
/// `Agent.load("runs/zs/checkpoints/sf-gpi.ckpt")` (a successor-feature GPI agent, whose
/// Q-values are its GPI values `max_k ψ_k(s, a) · w`).
///
/// Specs are given as `Spec` or text; each must parse for the agent's objective count and fit
/// its encoder's vocabulary (else `SpecError`). Observations are `float32` vectors as the
/// agent's environment gives them (`observation(state)`), or a state index (a navigation grid's
/// cell `row * N + col`; a port's model state, its environment's `info["state"]`).
#[pyclass(frozen, module = "morl_logic", name = "Agent")]
pub struct PyAgent {
    inner: Mutex<QueryAgent>,
    path: PathBuf,
}

/// A panic inside the Rust core, as a ValueError about `what` (a corrupt file must never take
/// the interpreter down).
fn panic_message(what: &str, payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let msg = payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "internal error".into());
    PyValueError::new_err(format!("{what}: {msg}"))
}

/// The folder of the shipped agents: `$MORL_ASSETS/agents`, else `assets/agents` of the source
/// tree this package was built from (`pip install ./python` in a clone), as the CLI finds them.
fn shipped_dir() -> PathBuf {
    std::env::var_os("MORL_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets"))
        .join("agents")
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

impl PyAgent {
    fn lock(&self) -> PyResult<MutexGuard<'_, QueryAgent>> {
        self.inner
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the agent is unusable after an earlier error"))
    }

    /// `spec` parsed for the agent: its objective count, then its vocabulary.
    fn spec_for(&self, py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<Spec> {
        let (objectives, vocab) = {
            let g = self.lock()?;
            (g.agent().meta.objectives, g.agent().meta.vocab.clone())
        };
        let s = PySpec::from_any(py, spec, Some(objectives))?;
        vocab
            .encode(s.source())
            .map_err(|e| spec_error(py, s.source(), &e))?;
        Ok(s.spec().clone())
    }

    /// The observation vector of `observation` (an int state or a float vector).
    fn observation_of(&self, g: &QueryAgent, observation: &Bound<'_, PyAny>) -> PyResult<Vec<f32>> {
        if let Ok(state) = observation.extract::<i64>() {
            let n = g.agent().env.n_states();
            let s = usize::try_from(state)
                .ok()
                .filter(|&s| s < n)
                .ok_or_else(|| {
                    PyValueError::new_err(format!(
                        "{} {state} is outside the world's {n} {}s",
                        self.state_word(g),
                        self.state_word(g)
                    ))
                })?;
            return g.observation(s).map_err(value_error);
        }
        let d = g.agent().env.obs_dim();
        let arr: PyArrayLike1<'_, f32, AllowTypeChange> = observation.extract().map_err(|_| {
            PyValueError::new_err(format!(
                "an observation is a {} index or a float vector of {d} values",
                self.state_word(g)
            ))
        })?;
        Ok(arr.as_array().to_vec())
    }

    /// What a state index means: a navigation grid's `cell`, a port's `state`.
    fn state_word(&self, g: &QueryAgent) -> &'static str {
        if g.agent().env.as_nav().is_some() {
            "cell"
        } else {
            "state"
        }
    }

    fn q_of(
        &self,
        py: Python<'_>,
        observation: &Bound<'_, PyAny>,
        spec: &Bound<'_, PyAny>,
    ) -> PyResult<Vec<f32>> {
        let spec = self.spec_for(py, spec)?;
        let g = self.lock()?;
        let obs = self.observation_of(&g, observation)?;
        g.q_values(&obs, &spec).map_err(value_error)
    }

    /// The navigation world, or a ValueError saying that `what` needs one.
    fn nav<'a>(&self, g: &'a QueryAgent, what: &str) -> PyResult<&'a NavEnv> {
        g.agent().env.as_nav().ok_or_else(|| {
            PyValueError::new_err(format!(
                "{what} needs a navigation grid; this agent's world, `{}`, is a port whose \
                 states are not cells (see `n_states`, and `score(spec)[\"likely_path\"]`)",
                g.agent().env.name()
            ))
        })
    }
}

#[pymethods]
impl PyAgent {
    /// Loads an agent file (the `.ckpt` files of `experiments zero-shot` and `grid` runs), or a
    /// shipped agent by name (`Agent.load("12x12-o3")`, see `Agent.shipped()`). A missing,
    /// corrupt or foreign file raises ValueError naming the path and the problem.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyAgent> {
        let path = shipped::resolve(&path, &shipped_dir()).map_err(PyValueError::new_err)?;
        let p = path.clone();
        let loaded = py.detach(move || {
            catch_unwind(AssertUnwindSafe(|| {
                let device = Device::flex();
                let agent = agentfile::load_read(&p, std::fs::read(&p), &device)
                    .map_err(|e| e.to_string())?;
                QueryAgent::new(agent, device).map_err(|e| format!("{}: {e}", p.display()))
            }))
        });
        match loaded {
            Ok(Ok(inner)) => Ok(PyAgent {
                inner: Mutex::new(inner),
                path,
            }),
            Ok(Err(msg)) => Err(PyValueError::new_err(msg)),
            Err(payload) => Err(panic_message(
                &format!("{}: not a usable agent file", path.display()),
                payload,
            )),
        }
    }

    /// The names of the shipped agents that `Agent.load` takes (`experiments agents list`
    /// describes them).
    #[staticmethod]
    fn shipped() -> Vec<String> {
        shipped::names(&shipped_dir())
    }

    /// The agent's kind: `logic` or `sf-gpi`.
    #[getter]
    fn kind(&self) -> PyResult<String> {
        Ok(self.lock()?.agent().meta.kind.clone())
    }

    /// The agent's label (`curriculum`, `no-curriculum`, `sf-gpi`, …).
    #[getter]
    fn label(&self) -> PyResult<String> {
        Ok(self.lock()?.agent().meta.label.clone())
    }

    /// Environment steps trained.
    #[getter]
    fn step(&self) -> PyResult<usize> {
        Ok(self.lock()?.agent().meta.step)
    }

    /// The world it was trained in: `nav-NxN`, `four-room` or `resource-gathering` (its
    /// Gymnasium id is `morl_logic/<world>-v0`).
    #[getter]
    fn world(&self) -> PyResult<String> {
        Ok(self.lock()?.agent().env.name())
    }

    /// Number of objectives.
    #[getter]
    fn objectives(&self) -> PyResult<usize> {
        Ok(self.lock()?.agent().meta.objectives)
    }

    /// Number of actions (a navigation grid's: 0 up, 1 down, 2 left, 3 right).
    #[getter]
    fn n_actions(&self) -> PyResult<usize> {
        Ok(self.lock()?.agent().env.n_actions())
    }

    /// Number of states of its world's exact model (the length of `policy`; a navigation
    /// grid's cells).
    #[getter]
    fn n_states(&self) -> PyResult<usize> {
        Ok(self.lock()?.agent().env.n_states())
    }

    /// Number of cells of the map of a navigation grid (ValueError in a port).
    #[getter]
    fn n_cells(&self) -> PyResult<usize> {
        let g = self.lock()?;
        Ok(self.nav(&g, "n_cells")?.n_cells())
    }

    /// Length of an observation vector.
    #[getter]
    fn obs_dim(&self) -> PyResult<usize> {
        Ok(self.lock()?.agent().env.obs_dim())
    }

    /// The kind of its observations (`one-hot`, `coords` or `one-hot+coords`): make its world with
    /// `gymnasium.make(f"morl_logic/{agent.world}-v0", objectives=agent.objectives, obs=agent.obs)`.
    #[getter]
    fn obs(&self) -> PyResult<String> {
        Ok(self.lock()?.agent().config.obs.to_string())
    }

    /// The map rows of a navigation grid (`.` plain, `#` road, `H` hazard; ValueError in a port).
    #[getter]
    fn map_rows(&self) -> PyResult<Vec<String>> {
        let g = self.lock()?;
        Ok(self.nav(&g, "map_rows")?.map().rows())
    }

    /// The observation of `state` (a navigation grid's cell `row * N + col`, a port's model
    /// state) as the agent's environment gives it.
    fn observation<'py>(&self, py: Python<'py>, state: i64) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let g = self.lock()?;
        let state = state.into_pyobject(py)?;
        Ok(PyArray1::from_vec(
            py,
            self.observation_of(&g, state.as_any())?,
        ))
    }

    /// Q-values of every action at `observation` (a float vector or a state index) under `spec`:
    /// `float32`, shape `(n_actions,)` (a successor-feature agent's GPI values; 0 at an
    /// observation it never met).
    fn q_values<'py>(
        &self,
        py: Python<'py>,
        observation: &Bound<'py, PyAny>,
        spec: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(PyArray1::from_vec(py, self.q_of(py, observation, spec)?))
    }

    /// The greedy action at `observation` (a float vector or a state index) under `spec` (the
    /// first of equal Q-values, as in `policy`).
    fn act(
        &self,
        py: Python<'_>,
        observation: &Bound<'_, PyAny>,
        spec: &Bound<'_, PyAny>,
    ) -> PyResult<usize> {
        let q = self.q_of(py, observation, spec)?;
        Ok(argmax_rows(&q, q.len())[0])
    }

    /// The greedy policy under `spec`: the action of every state it reaches from the start
    /// (`int64`, shape `(n_states,)`, -1 where it never is; a navigation grid starts anywhere,
    /// so there every cell has its action), as `experiments query` computes it.
    fn policy<'py>(
        &self,
        py: Python<'py>,
        spec: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let spec = self.spec_for(py, spec)?;
        let g = self.lock()?;
        let p = g
            .policies(std::slice::from_ref(&spec))
            .map_err(value_error)?
            .remove(0);
        let mut table = vec![-1i64; g.agent().env.n_states()];
        for (s, a) in p.iter() {
            table[s] = a as i64;
        }
        Ok(PyArray1::from_vec(py, table))
    }

    /// The greedy policy under `spec` drawn on a navigation grid's map with arrows, one line per
    /// row (as `experiments query` prints it; ValueError in a port).
    fn policy_arrows(&self, py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<String> {
        let spec = self.spec_for(py, spec)?;
        let g = self.lock()?;
        let nav = self.nav(&g, "policy_arrows")?;
        let p = g
            .policies(std::slice::from_ref(&spec))
            .map_err(value_error)?
            .remove(0);
        let cells: Vec<usize> = (0..nav.n_cells())
            .map(|c| p.action(c).unwrap_or(0))
            .collect();
        nav.map().render_policy(&cells).map_err(value_error)
    }

    /// The greedy policy's scores under `spec`, the object `experiments query --json` prints:
    /// `spec` (canonical), `agent_step`, `exact` (expected episode score, from the exact model),
    /// `normalised` (`(exact - random) / (optimum - random)`: 1 optimal, 0 random), `sampled`
    /// (mean of `episodes` seeded episodes), `optimum`, `random`; then on a navigation grid
    /// `policy` and `policy_arrows`, in a port `env`, `reached_states` and `likely_path` (each
    /// step's `observation`, `action`, `reward`, `terminated`).
    #[pyo3(signature = (spec, episodes = 100, seed = 0))]
    fn score<'py>(
        &self,
        py: Python<'py>,
        spec: &Bound<'py, PyAny>,
        episodes: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let spec = self.spec_for(py, spec)?;
        let json = {
            let g = self.lock()?;
            let ans = g.answer(&spec, episodes, seed).map_err(value_error)?;
            g.answer_json(&spec, &ans).map_err(value_error)?
        };
        // Through JSON text, so that the numbers are those `query --json` prints, to the bit.
        py.import("json")?
            .call_method1("loads", (json.to_string(),))
    }

    fn __repr__(&self) -> PyResult<String> {
        let g = self.lock()?;
        let ag = g.agent();
        Ok(format!(
            "Agent({:?}: {} after {} steps, {} with {} objectives)",
            self.path.display().to_string(),
            ag.meta.label,
            ag.meta.step,
            ag.env.name(),
            ag.meta.objectives
        ))
    }
}
