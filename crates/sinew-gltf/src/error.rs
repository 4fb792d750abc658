//! The one error type of this crate: every failure names the file, the glTF object and its index.

use std::fmt;

/// What went wrong, coarsely, so callers (and tests) can branch on it without parsing messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The file or a buffer file could not be read.
    Io,
    /// The GLB container is malformed (header, chunk lengths, chunk types).
    Container,
    /// The JSON is not valid glTF (syntax, schema, out-of-range references).
    Json,
    /// A URI is absolute, escapes the model's folder, or is malformed.
    Uri,
    /// A file, buffer or accessor is larger than the configured limit, or the decoded-bytes
    /// budget ([`crate::LoadOptions::max_decoded_bytes`]) is spent: the resource-limit error.
    #[doc(alias = "ResourceLimit")]
    Limit,
    /// The data contradicts the glTF specification (bounds, counts, types, NaN, cycles...).
    Invalid,
    /// Valid glTF that Sinew does not support (e.g. a required compression extension).
    Unsupported,
    /// An export request that cannot be written (mismatched stream lengths...).
    Export,
}

/// A glTF import/export error: `"<file>: <object> <index>: <message>"`.
#[derive(Debug, Clone)]
pub struct GltfError {
    /// File name (or a caller-chosen label for in-memory data).
    pub file: String,
    /// The glTF object the error is about, e.g. `"accessor 12"`, `"glb header"`.
    pub context: String,
    /// Coarse classification.
    pub kind: ErrorKind,
    /// Human-readable detail.
    pub message: String,
}

impl GltfError {
    /// A new error without a file name yet (the loader fills it in with [`GltfError::in_file`]).
    pub fn new(kind: ErrorKind, context: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            file: String::new(),
            context: context.into(),
            kind,
            message: message.into(),
        }
    }

    /// Sets the file name if not set yet.
    pub fn in_file(mut self, file: &str) -> Self {
        if self.file.is_empty() {
            self.file = file.to_owned();
        }
        self
    }
}

impl fmt::Display for GltfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.file.is_empty() {
            write!(f, "{}: ", self.file)?;
        }
        if !self.context.is_empty() {
            write!(f, "{}: ", self.context)?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for GltfError {}

/// Shorthand for an [`ErrorKind::Invalid`] error about `object index`.
pub(crate) fn invalid(object: &str, index: usize, message: impl Into<String>) -> GltfError {
    GltfError::new(ErrorKind::Invalid, format!("{object} {index}"), message)
}

/// Crate-wide result type.
pub type Result<T> = std::result::Result<T, GltfError>;
