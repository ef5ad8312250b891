//! [`Failure`], the error of every subcommand, and the exit code each kind maps to: 2 for bad
//! input (the user's to fix), 1 for any other failure (and 0 for a run that is already finished).

use crate::figures::plot;

/// A failure, with the exit code it maps to.
#[derive(Debug)]
pub enum Failure {
    /// Bad input: exit code 2. The text is printed as is.
    Input(String),
    /// Anything else: exit code 1.
    Other(String),
    /// Not a failure: what was asked for is already done (`--resume` of a finished run), so
    /// nothing is written; exit code 0, the text printed on stdout.
    Finished(String),
}

impl Failure {
    /// Bad input.
    pub fn input(msg: impl std::fmt::Display) -> Failure {
        Failure::Input(msg.to_string())
    }
    /// Any other failure.
    pub fn other(msg: impl std::fmt::Display) -> Failure {
        Failure::Other(msg.to_string())
    }
    /// The text, without the `error: ` its input errors start with.
    pub fn message(&self) -> &str {
        match self {
            Failure::Input(m) | Failure::Other(m) | Failure::Finished(m) => {
                m.strip_prefix("error: ").unwrap_or(m)
            }
        }
    }

    /// The process exit code: 2 for bad input, 0 for a run already finished, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Input(_) => 2,
            Failure::Other(_) => 1,
            Failure::Finished(_) => 0,
        }
    }
}

impl From<plot::PlotError> for Failure {
    fn from(e: plot::PlotError) -> Self {
        Failure::Other(e.to_string())
    }
}

/// The agent crate's errors: a bad configuration, input, specification, environment, checkpoint
/// or agent file is the user's to fix (exit code 2); a model record that cannot be (de)serialised
/// or a file that cannot be written is another failure (exit code 1).
impl From<agent::Error> for Failure {
    fn from(e: agent::Error) -> Self {
        use agent::Error as E;
        match e {
            E::Config(_)
            | E::Input(_)
            | E::Spec(_)
            | E::Env(_)
            | E::Checkpoint(_)
            | E::AgentFile(_) => Failure::Input(format!("error: {e}")),
            E::Record(_) => Failure::Other(e.to_string()),
        }
    }
}

/// The result of a subcommand.
pub type CmdResult = Result<(), Failure>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agent_errors_map_to_exit_codes() {
        let input = [
            agent::Error::Config("gamma".into()),
            agent::Error::Input("no specs".into()),
            agent::Error::Checkpoint("truncated".into()),
            agent::Error::AgentFile("a.ckpt: corrupt".into()),
        ];
        for e in input {
            let f = Failure::from(e);
            assert_eq!(f.exit_code(), 2, "{f:?}");
            assert!(matches!(&f, Failure::Input(m) if m.starts_with("error: ")));
        }
        assert_eq!(
            Failure::from(agent::Error::Record("x".into())).exit_code(),
            1
        );
    }
}
