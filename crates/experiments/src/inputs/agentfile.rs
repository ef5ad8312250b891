//! Trained-agent files (`*.ckpt`) as the commands use them: the format is `agent::agentfile`;
//! here its errors become [`Failure`]s (a bad, corrupt or foreign file is bad input, exit 2), and
//! an agent may be named by the short name of a shipped agent (`assets/agents/<name>.ckpt`).
//! Every command takes an agent of any kind ([`load_any`]); `encodings` checks that it is a
//! logic agent ([`needs_logic`]).

use std::path::{Path, PathBuf};

use agent::learn::checkpoint::Checkpoint;
use burn::tensor::Device;

use agent::agentfile::shipped;
pub use agent::agentfile::{AgentMeta, AgentModel};

use crate::Failure;
use crate::files;
use crate::inputs::specs;

/// Writes an agent file atomically (a temporary file, then a rename).
pub fn save(path: &Path, meta: &AgentMeta, ck: &Checkpoint) -> Result<(), Failure> {
    files::write_file(path, &agent::agentfile::to_bytes(meta, ck)?)
}

/// A loaded agent of any kind.
pub type AnyAgent = agent::agentfile::LoadedAgent;

/// Reads an agent file of any kind, given by path or by the name of a shipped agent; a bad or
/// foreign file, or a name that is neither, is an input error naming it.
pub fn load_any(path: &Path, device: &Device) -> Result<AnyAgent, Failure> {
    let path = resolve(path)?;
    Ok(agent::agentfile::load_read(
        &path,
        std::fs::read(&path),
        device,
    )?)
}

/// Checks that `ag`, read from `path`, is a logic agent, which `what` needs (`encodings`).
///
/// # Errors
/// An input error naming `what`, the file and its kind.
pub fn needs_logic(what: &str, path: &Path, ag: &AnyAgent) -> Result<(), Failure> {
    if let AgentModel::Logic(_) = ag.model {
        return Ok(());
    }
    let who = format!("`{}`", path.display());
    Err(agent::agentfile::needs_logic(what, &who, ag.model.kind()).into())
}

/// The folder of the shipped trained agents.
pub fn shipped_dir() -> PathBuf {
    specs::assets_dir().join("agents")
}

/// The names of the shipped agents (`<name>.ckpt` in [`shipped_dir`]), sorted.
pub fn shipped_names() -> Vec<String> {
    shipped::names(&shipped_dir())
}

/// The file an `--agent` argument names: the path itself when it exists, else the shipped agent
/// of that name.
///
/// # Errors
/// A bare name that is not a shipped agent, with the list of those that are.
pub fn resolve(arg: &Path) -> Result<PathBuf, Failure> {
    shipped::resolve(arg, &shipped_dir()).map_err(|e| Failure::input(format!("error: {e}")))
}

/// The help text of an `--agent` argument, listing the shipped agents.
pub fn agent_help() -> String {
    let names = shipped_names();
    let list = if names.is_empty() {
        "none found".to_string()
    } else {
        names.join(", ")
    };
    format!(
        "A trained agent: an agent file (`checkpoints/*.ckpt` of a zero-shot or grid run), or the \
         name of a shipped agent in assets/agents ({list}; see `experiments agents list`)"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_pass_and_bare_names_are_looked_up() {
        let tmp = tempfile::tempdir().unwrap();
        let f = tmp.path().join("a.ckpt");
        std::fs::write(&f, b"x").unwrap();
        assert_eq!(resolve(&f).unwrap(), f);
        // A path that does not exist stays a path (the loader names it).
        let missing = tmp.path().join("missing.ckpt");
        assert_eq!(resolve(&missing).unwrap(), missing);
        let Failure::Input(e) = resolve(Path::new("no-such-agent")).unwrap_err() else {
            panic!("an input error expected");
        };
        assert!(e.contains("no-such-agent") && e.contains("shipped"), "{e}");
        for name in shipped_names() {
            assert!(resolve(Path::new(&name)).unwrap().is_file(), "{name}");
        }
    }
}
