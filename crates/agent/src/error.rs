//! The agent crate's error type.

/// Errors of the agent crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value is out of range.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// Bad input to a trainer or evaluator (empty spec set, wrong sizes, unknown token, ...).
    #[error("invalid input: {0}")]
    Input(String),
    /// A specification could not be tokenised or evaluated.
    #[error("specification: {0}")]
    Spec(#[from] spec_lang::Error),
    /// The environment rejected a request.
    #[error("environment: {0}")]
    Env(#[from] morl_env::Error),
    /// A checkpoint blob is malformed or does not match the trainer.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// An agent file is unreadable, malformed, corrupt or of another format (the message names
    /// the path when the file was read from one).
    #[error("{0}")]
    AgentFile(String),
    /// A Burn record could not be (de)serialised.
    #[error("model record: {0}")]
    Record(String),
}

/// Result with the agent crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
