//! `morl_logic.Spec` and `morl_logic.SpecError`: parsing with the CLI's caret diagnostics, the
//! quantitative semantics on one reward vector or a NumPy batch, the canonical text and tokens.

use numpy::{AllowTypeChange, PyArray1, PyArrayLike2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyTuple, PyType};
use spec_lang::{CompiledSpec, Vocab};

/// Largest objective number the encoder vocabulary of `Spec.tokens` knows when the spec was given
/// no objective count (the CLI's `spec check` default).
const DEFAULT_MAX_OBJECTIVES: usize = 6;

pyo3::create_exception!(
    morl_logic,
    SpecError,
    PyValueError,
    "A specification that does not parse (or cannot be encoded).\n\n`str(err)` is the CLI's caret \
     diagnostic; `err.span` is the first problem's `(start, end)` byte offsets into `err.source`, \
     `err.spans` every problem's, `err.messages` their one-line messages."
);

/// The Python exception for a spec-language error on `src`: the CLI's rendering as its message,
/// with the spans, messages and source as attributes.
pub fn spec_error(py: Python<'_>, src: &str, err: &spec_lang::Error) -> PyErr {
    let e = SpecError::new_err(spec_lang::render::render(src, err));
    let diags = err.diagnostics();
    let spans: Vec<(usize, usize)> = diags.iter().map(|d| (d.span.start, d.span.end)).collect();
    let messages: Vec<String> = diags.iter().map(|d| d.message.clone()).collect();
    let value = e.value(py);
    let set = || -> PyResult<()> {
        value.setattr("span", spans.first().copied())?;
        value.setattr("spans", spans.clone())?;
        value.setattr("messages", messages.clone())?;
        value.setattr("source", src)?;
        Ok(())
    };
    match set() {
        Ok(()) => e,
        Err(other) => other,
    }
}

/// A specification over objectives `o1`, `o2`, …: `Spec("o2 >= 1 & o3", objectives=3)`.
///
/// Parses the text (ASCII, Unicode and word aliases: `!`/`¬`/`not`, `&`/`∧`/`and`, `|`/`∨`/`or`,
/// `>=`/`≥`, `<=`/`≤`); a bad text raises `SpecError` with the CLI's caret diagnostic. With
/// `objectives=k`, objectives beyond `o{k}` are errors too. The value of a spec on a reward
/// vector `r` in [0, 1]^k is: `r[n]` for `on`, `1 - r[n]` for `!on`, 1 or 0 for `on >= c` and
/// `on <= c`, `min` for `&` and `max` for `|`.
#[pyclass(frozen, module = "morl_logic", name = "Spec")]
pub struct PySpec {
    spec: spec_lang::Spec,
    compiled: CompiledSpec,
    source: String,
    objectives: Option<usize>,
}

impl PySpec {
    /// The parsed tree.
    pub fn spec(&self) -> &spec_lang::Spec {
        &self.spec
    }

    /// The text as the user typed it.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Parses `text` (for `objectives` objectives, when given).
    pub fn parse(py: Python<'_>, text: &str, objectives: Option<usize>) -> PyResult<PySpec> {
        let parsed = match objectives {
            Some(k) => spec_lang::parse_for(text, k),
            None => spec_lang::parse(text),
        };
        let spec = parsed.map_err(|e| spec_error(py, text, &e))?;
        Ok(PySpec {
            compiled: CompiledSpec::new(&spec),
            spec,
            source: text.to_string(),
            objectives,
        })
    }

    /// A spec given as a `Spec` or as text, parsed for `objectives` objectives when given.
    pub fn from_any(
        py: Python<'_>,
        obj: &Bound<'_, PyAny>,
        objectives: Option<usize>,
    ) -> PyResult<PySpec> {
        if let Ok(s) = obj.cast::<PySpec>() {
            let s = s.get();
            return PySpec::parse(py, &s.source, objectives.or(s.objectives));
        }
        match obj.extract::<String>() {
            Ok(text) => PySpec::parse(py, &text, objectives),
            Err(_) => Err(PyTypeError::new_err(format!(
                "a spec must be a morl_logic.Spec or a str, not {}",
                obj.get_type().name()?
            ))),
        }
    }

    /// Checks that `k` reward components suit this spec.
    fn check_width(&self, k: usize) -> PyResult<()> {
        if let Some(n) = self.objectives.filter(|&n| n != k) {
            return Err(PyValueError::new_err(format!(
                "the spec was parsed for {n} objectives but the reward vectors have {k} components"
            )));
        }
        let need = self.compiled.max_objective();
        if k < need {
            return Err(PyValueError::new_err(format!(
                "the spec reads o{need} but the reward vectors have {k} component{}",
                if k == 1 { "" } else { "s" }
            )));
        }
        Ok(())
    }
}

/// The first component of `values` (row-major, `k` per row) outside [0, 1], as a ValueError.
fn check_unit(values: &[f32], k: usize, batch: bool) -> PyResult<()> {
    match values.iter().position(|v| !(0.0..=1.0).contains(v)) {
        None => Ok(()),
        Some(i) => {
            let at = if batch {
                format!("row {}, component {}", i / k, i % k + 1)
            } else {
                format!("component {}", i + 1)
            };
            Err(PyValueError::new_err(format!(
                "reward {at} is {}; every component must be in [0, 1] (normalise the rewards first, \
                 e.g. with morl_logic.SpecReward)",
                values[i]
            )))
        }
    }
}

#[pymethods]
impl PySpec {
    #[new]
    #[pyo3(signature = (text, objectives = None))]
    fn py_new(py: Python<'_>, text: &str, objectives: Option<usize>) -> PyResult<PySpec> {
        PySpec::parse(py, text, objectives)
    }

    /// The value of the spec on one reward vector `r` (a sequence of floats in [0, 1]).
    fn eval(&self, r: Vec<f32>) -> PyResult<f32> {
        self.check_width(r.len())?;
        check_unit(&r, r.len(), false)?;
        Ok(self.compiled.eval(&r))
    }

    /// The value of the spec on every row of `rewards`, a float array of shape `(n, k)` with
    /// entries in [0, 1]; returns a `float32` array of shape `(n,)`. Evaluated in Rust (no Python
    /// loop); other float dtypes are converted to `float32` first.
    fn eval_batch<'py>(
        &self,
        py: Python<'py>,
        rewards: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let rewards: PyArrayLike2<'py, f32, AllowTypeChange> = rewards.extract().map_err(|e| {
            PyValueError::new_err(format!(
                "eval_batch takes a float array of shape (n, k), one reward vector per row ({e})"
            ))
        })?;
        let [n, k] = [rewards.shape()[0], rewards.shape()[1]];
        if n == 0 {
            return Ok(PyArray1::from_vec(py, Vec::new()));
        }
        self.check_width(k)?;
        let owned;
        let flat: &[f32] = match rewards.as_slice() {
            Ok(s) => s,
            Err(_) => {
                owned = rewards.as_array().iter().copied().collect::<Vec<f32>>();
                &owned
            }
        };
        check_unit(flat, k, true)?;
        let mut out = vec![0f32; n];
        py.detach(|| self.compiled.eval_batch(flat, k, &mut out));
        Ok(PyArray1::from_vec(py, out))
    }

    /// The canonical text (`Spec("o2 ≥ 1.0 and o3")` → `o2 >= 1 & o3`).
    fn __str__(&self) -> String {
        self.spec.to_string()
    }

    fn __repr__(&self) -> String {
        match self.objectives {
            Some(k) => format!("Spec({:?}, objectives={k})", self.spec.to_string()),
            None => format!("Spec({:?})", self.spec.to_string()),
        }
    }

    /// Specs are equal when their canonical texts are.
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PySpec>()
            .is_ok_and(|o| o.get().spec.to_string() == self.spec.to_string())
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.spec.to_string().hash(&mut h);
        h.finish()
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyType>, Bound<'py, PyTuple>)> {
        let s = slf.get();
        let args = (s.source.clone(), s.objectives).into_pyobject(slf.py())?;
        Ok((slf.get_type(), args))
    }

    /// The text as typed.
    #[getter]
    fn text(&self) -> &str {
        &self.source
    }

    /// The objective count the spec was parsed for, or None.
    #[getter]
    fn objectives(&self) -> Option<usize> {
        self.objectives
    }

    /// The highest objective number the spec reads (reward vectors need at least this many
    /// components).
    #[getter]
    fn max_objective(&self) -> usize {
        self.compiled.max_objective()
    }

    /// The tokens the agent's encoder reads, of the text as typed (redundant parentheses are
    /// tokens too), as `experiments spec check` prints them. The vocabulary has `objectives`
    /// objectives (6 when the spec was given none; others raise `SpecError`); a constant off the
    /// tenths grid is one token read by value.
    #[getter]
    fn tokens(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        let vocab = Vocab::new(self.objectives.unwrap_or(DEFAULT_MAX_OBJECTIVES));
        let ids = vocab
            .encode(&self.source)
            .map_err(|e| spec_error(py, &self.source, &e))?;
        Ok(vocab.token_strings(&ids))
    }
}
