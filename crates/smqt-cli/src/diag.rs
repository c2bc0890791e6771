//! Input diagnostics: TOML errors with `file:line:column`, the key path and a hint. The
//! implementation is the library's ([`smqt_sim::scenario::diagnostic`]), so that the CLI and
//! Python's `ConfigError` say the same for the same file.

pub use smqt_sim::scenario::diagnostic::*;
