//! `morl_logic._core`, the Rust half of the `morl_logic` Python package: the spec language
//! ([`spec`]), the worlds ([`world`]) and trained agents ([`agent`]). The Python half
//! (`python/morl_logic/`) adds the Gymnasium environment, the `SpecReward` wrapper and the
//! registration of the worlds.

use pyo3::prelude::*;

mod agent;
mod spec;
mod world;

/// The Rust core of morl_logic (import `morl_logic`, not this module).
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<spec::PySpec>()?;
    m.add("SpecError", m.py().get_type::<spec::SpecError>())?;
    m.add_class::<world::PyWorld>()?;
    m.add_class::<agent::PyAgent>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
