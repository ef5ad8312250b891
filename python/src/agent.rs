//! `morl_logic.Agent`: a trained logic agent loaded from an agent file (`agent::agentfile`), asked
//! for actions, Q-values, policies and the exact scores that `experiments query` prints.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use agent::agentfile::{self, LoadedAgent};
use agent::nets::host::argmax_rows;
use agent::score::eval::LogicEval;
use burn::tensor::{Device, Tensor, TensorData};
use morl_env::{MoEnv, NavEnv, Oracle};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spec_lang::Spec;

use crate::spec::{PySpec, spec_error};

/// What a loaded agent needs to answer queries.
struct Inner {
    agent: LoadedAgent,
    /// Its navigation world (the Python `Agent` takes navigation-grid agents).
    nav: NavEnv,
    eval: LogicEval,
    oracle: Oracle,
    device: Device,
}

/// A trained logic agent: `Agent.load("runs/zs/checkpoints/curriculum.ckpt")`.
///
/// Specs are given as `Spec` or text; each must parse for the agent's objective count and fit
/// its encoder's vocabulary (else `SpecError`). Observations are `float32` vectors as the
/// agent's environment gives them (`observation(cell)`), or a cell index `row * N + col`.
#[pyclass(frozen, module = "morl_logic", name = "Agent")]
pub struct PyAgent {
    inner: Mutex<Inner>,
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

/// The shipped agents' names (`<name>.ckpt` in [`shipped_dir`]), sorted.
fn shipped_names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(shipped_dir())
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            e.file_name()
                .into_string()
                .ok()?
                .strip_suffix(".ckpt")
                .map(str::to_string)
        })
        .collect();
    names.sort();
    names
}

/// `path` itself, or for a bare name that is not a file (`"12x12-o3"`) the shipped agent of
/// that name; an error lists the shipped agents.
fn resolve(path: &Path) -> Result<PathBuf, String> {
    let bare = path.components().count() == 1 && path.extension().is_none();
    if path.exists() || !bare {
        return Ok(path.to_path_buf());
    }
    let shipped = shipped_dir().join(format!("{}.ckpt", path.display()));
    if shipped.is_file() {
        return Ok(shipped);
    }
    Err(format!(
        "`{}` is neither an agent file nor a shipped agent (shipped: {})",
        path.display(),
        shipped_names().join(", ")
    ))
}

impl PyAgent {
    fn lock(&self) -> PyResult<MutexGuard<'_, Inner>> {
        self.inner
            .lock()
            .map_err(|_| PyRuntimeError::new_err("the agent is unusable after an earlier error"))
    }

    /// `spec` parsed for the agent: its objective count, then its vocabulary.
    fn spec_for(&self, py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<Spec> {
        let (objectives, vocab) = {
            let g = self.lock()?;
            (g.agent.meta.objectives, g.agent.meta.vocab.clone())
        };
        let s = PySpec::from_any(py, spec, Some(objectives))?;
        vocab
            .encode(s.source())
            .map_err(|e| spec_error(py, s.source(), &e))?;
        Ok(s.spec().clone())
    }

    /// The observation vector of `observation` (an int cell or a float vector).
    fn observation_of(&self, g: &Inner, observation: &Bound<'_, PyAny>) -> PyResult<Vec<f32>> {
        let env = g.eval.env();
        let d = env.obs_size();
        if let Ok(cell) = observation.extract::<i64>() {
            let n = env.n_cells();
            let c = usize::try_from(cell)
                .ok()
                .filter(|&c| c < n)
                .ok_or_else(|| {
                    PyValueError::new_err(format!("cell {cell} is outside the map's {n} cells"))
                })?;
            let mut v = vec![0.0; d];
            env.observe_cell(c, &mut v);
            return Ok(v);
        }
        let arr: PyArrayLike1<'_, f32, AllowTypeChange> = observation.extract().map_err(|_| {
            PyValueError::new_err(format!(
                "an observation is a cell index or a float vector of {d} values"
            ))
        })?;
        let v = arr.as_array().to_vec();
        if v.len() != d {
            return Err(PyValueError::new_err(format!(
                "the observation has {} values; this agent's observations have {d}",
                v.len()
            )));
        }
        Ok(v)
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
        let tokens = g
            .agent
            .meta
            .vocab
            .encode_spec(&spec)
            .map_err(|e| spec_error(py, &spec.to_string(), &e))?;
        let d = obs.len();
        let state = Tensor::<2>::from_data(TensorData::new(obs, [1, d]), &g.device);
        let enc = g.agent.model.encode_specs(&[tokens], &g.device);
        Ok(g.agent.model.q_values_pairs(state, enc))
    }
}

#[pymethods]
impl PyAgent {
    /// Loads an agent file (the `.ckpt` files of `experiments zero-shot` and `grid` runs), or a
    /// shipped agent by name (`Agent.load("12x12-o3")`, see `Agent.shipped()`). A missing,
    /// corrupt or foreign file raises ValueError naming the path and the problem.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<PyAgent> {
        let path = resolve(&path).map_err(PyValueError::new_err)?;
        let p = path.clone();
        let loaded = py.detach(move || {
            catch_unwind(AssertUnwindSafe(|| {
                let device = Device::flex();
                let agent = agentfile::load_read(&p, std::fs::read(&p), &device)
                    .map_err(|e| e.to_string())?;
                let nav = agent.env.as_nav().cloned().ok_or_else(|| {
                    format!(
                        "{}: an agent trained in `{}`; Agent loads navigation-grid agents \
                         (`experiments query` scores this one)",
                        p.display(),
                        agent.env.name()
                    )
                })?;
                let eval = LogicEval::new(agent.model.clone(), &nav, &agent.meta.vocab, &device)
                    .map_err(|e| format!("{}: {e}", p.display()))?;
                let oracle = Oracle::new(&nav);
                Ok::<_, String>(Inner {
                    agent,
                    nav,
                    eval,
                    oracle,
                    device,
                })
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
        shipped_names()
    }

    /// The agent's label (`curriculum`, `no-curriculum`, …).
    #[getter]
    fn label(&self) -> PyResult<String> {
        Ok(self.lock()?.agent.meta.label.clone())
    }

    /// Environment steps trained.
    #[getter]
    fn step(&self) -> PyResult<usize> {
        Ok(self.lock()?.agent.meta.step)
    }

    /// The world it was trained in, `nav-NxN`.
    #[getter]
    fn world(&self) -> PyResult<String> {
        let n = self.lock()?.nav.size();
        Ok(format!("nav-{n}x{n}"))
    }

    /// Number of objectives.
    #[getter]
    fn objectives(&self) -> PyResult<usize> {
        Ok(self.lock()?.agent.meta.objectives)
    }

    /// Number of actions (0 up, 1 down, 2 left, 3 right).
    #[getter]
    fn n_actions(&self) -> PyResult<usize> {
        Ok(self.lock()?.nav.n_actions())
    }

    /// Number of cells of the map (the length of `policy`).
    #[getter]
    fn n_cells(&self) -> PyResult<usize> {
        Ok(self.lock()?.nav.n_cells())
    }

    /// Length of an observation vector.
    #[getter]
    fn obs_dim(&self) -> PyResult<usize> {
        Ok(self.lock()?.eval.env().obs_size())
    }

    /// The kind of its observations (`one-hot`, `coords` or `one-hot+coords`): make its world with
    /// `gymnasium.make(f"morl_logic/{agent.world}-v0", objectives=agent.objectives, obs=agent.obs)`.
    #[getter]
    fn obs(&self) -> PyResult<String> {
        Ok(self.lock()?.eval.env().obs_kind().to_string())
    }

    /// The map rows it was trained on (`.` plain, `#` road, `H` hazard).
    #[getter]
    fn map_rows(&self) -> PyResult<Vec<String>> {
        Ok(self.lock()?.nav.map().rows())
    }

    /// The observation of `cell` (`row * N + col`) as the agent's environment gives it.
    fn observation<'py>(&self, py: Python<'py>, cell: i64) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let g = self.lock()?;
        let cell = cell.into_pyobject(py)?;
        Ok(PyArray1::from_vec(
            py,
            self.observation_of(&g, cell.as_any())?,
        ))
    }

    /// Q-values of every action at `observation` (a float vector or a cell index) under `spec`:
    /// `float32`, shape `(n_actions,)`.
    fn q_values<'py>(
        &self,
        py: Python<'py>,
        observation: &Bound<'py, PyAny>,
        spec: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(PyArray1::from_vec(py, self.q_of(py, observation, spec)?))
    }

    /// The greedy action at `observation` (a float vector or a cell index) under `spec` (the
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

    /// The greedy policy under `spec`: the action of every cell (`int64`, shape `(n_cells,)`;
    /// 0 up, 1 down, 2 left, 3 right), as `experiments query` computes it.
    fn policy<'py>(
        &self,
        py: Python<'py>,
        spec: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let spec = self.spec_for(py, spec)?;
        let g = self.lock()?;
        let p = g
            .eval
            .policies(std::slice::from_ref(&spec))
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .remove(0);
        Ok(PyArray1::from_vec(
            py,
            p.into_iter().map(|a| a as i64).collect(),
        ))
    }

    /// The greedy policy under `spec` drawn on the map with arrows, one line per row (as
    /// `experiments query` prints it).
    fn policy_arrows(&self, py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<String> {
        let spec = self.spec_for(py, spec)?;
        let g = self.lock()?;
        let p = g
            .eval
            .policies(std::slice::from_ref(&spec))
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .remove(0);
        g.nav
            .map()
            .render_policy(&p)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The greedy policy's scores under `spec`, as `experiments query --json` prints them: `spec`
    /// (canonical), `agent_step`, `exact` (expected episode score, from the exact model),
    /// `normalised` (`(exact - random) / (optimum - random)`: 1 optimal, 0 random), `sampled`
    /// (mean of `episodes` seeded episodes), `optimum`, `random`, `policy`, `policy_arrows`.
    #[pyo3(signature = (spec, episodes = 100, seed = 0))]
    fn score<'py>(
        &self,
        py: Python<'py>,
        spec: &Bound<'py, PyAny>,
        episodes: usize,
        seed: u64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let spec = self.spec_for(py, spec)?;
        let g = self.lock()?;
        let one = std::slice::from_ref(&spec);
        let rec = g
            .eval
            .evaluate(one, &g.oracle, g.agent.meta.step, episodes, seed)
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .remove(0);
        let policy = g
            .eval
            .policies(one)
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .remove(0);
        let arrows = g
            .nav
            .map()
            .render_policy(&policy)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("spec", spec.to_string())?;
        d.set_item("agent_step", g.agent.meta.step)?;
        d.set_item("exact", rec.exact)?;
        d.set_item("normalised", rec.normalised)?;
        d.set_item("sampled", rec.sampled)?;
        d.set_item("optimum", rec.optimum)?;
        d.set_item("random", rec.random)?;
        d.set_item("policy", policy)?;
        d.set_item("policy_arrows", arrows.lines().collect::<Vec<_>>())?;
        Ok(d)
    }

    fn __repr__(&self) -> PyResult<String> {
        let g = self.lock()?;
        let n = g.nav.size();
        Ok(format!(
            "Agent({:?}: {} after {} steps, nav-{n}x{n} with {} objectives)",
            self.path.display().to_string(),
            g.agent.meta.label,
            g.agent.meta.step,
            g.agent.meta.objectives
        ))
    }
}
