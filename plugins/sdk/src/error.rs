//! The error type plugins return.

use thiserror::Error;

/// An error raised by a plugin while it is built or run.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PluginError {
    /// A parameter value that cannot work (for example a circle that leaves the area).
    #[error("{plugin}: invalid parameter `{param}`: {reason}")]
    InvalidParam {
        /// The plugin's tag.
        plugin: String,
        /// The parameter's name.
        param: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A scheduler returned something that is not a permutation of the queue.
    #[error("scheduler `{0}` returned an order that is not a permutation of its queue")]
    BadOrder(String),
    /// Training failed (a NaN loss, a libtorch error).
    #[error("training failed: {0}")]
    Training(String),
    /// Saving or loading parameters failed.
    #[error("{0}")]
    Io(String),
    /// A plugin that does not support the requested operation.
    #[error("{0}")]
    Unsupported(String),
}
