//! The one error type of the CLI: a message and its exit code (see the crate doc for the codes).

/// A failure with its exit code; the message is printed as `error: …`.
#[derive(Debug)]
pub struct Failure {
    /// Exit code (see the crate doc).
    pub code: u8,
    /// What went wrong.
    pub message: String,
}

impl Failure {
    /// Bad input (exit code 2).
    pub fn input(message: impl Into<String>) -> Self {
        Self {
            code: 2,
            message: message.into(),
        }
    }
    /// Run failure (exit code 3).
    pub fn run(message: impl Into<String>) -> Self {
        Self {
            code: 3,
            message: message.into(),
        }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::run(format!("{e:#}"))
    }
}
