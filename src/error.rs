//! The library's error type: one `#[non_exhaustive]` enum with structured fields, so a caller can tell
//! *which file*, *which field* and *what was expected* without parsing a message.

use std::path::PathBuf;

/// Everything that can go wrong while loading inputs or running an episode.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read at all.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A TOML file did not parse, or a field had the wrong type.
    #[error("{path}: {message}")]
    Toml { path: PathBuf, message: String },
    /// A file parsed but a field's value is not acceptable.
    #[error("{path}: field `{field}`: {expected}")]
    InvalidField {
        path: PathBuf,
        field: String,
        expected: String,
    },
    /// A URDF did not parse, or describes something we cannot simulate.
    #[error("{path}: URDF element `{element}`: {message}")]
    Urdf {
        path: PathBuf,
        element: String,
        message: String,
    },
    /// A mesh file parsed badly or has nothing we can simulate.
    #[error("{path}: {message}")]
    Mesh { path: PathBuf, message: String },
    /// Inverse kinematics found no configuration reaching the target.
    #[error("IK did not converge after {tries} tries (best position error {position_error:.5} m, rotation error {rotation_error:.5} rad)")]
    NotConverged {
        tries: usize,
        position_error: f64,
        rotation_error: f64,
    },
    /// A kinematic chain does not have the structure a solver needs (e.g. closed-form UR IK).
    #[error("kinematics: {message}")]
    Kinematics { message: String },
    /// The prompt could not be understood by the segmenter.
    #[error("prompt {prompt:?}: {message}")]
    Prompt { prompt: String, message: String },
    /// A segmenter's weights or model card could not be used.
    #[error("{path}: {message}")]
    Model { path: PathBuf, message: String },
    /// The text encoder could not be installed, loaded or run.
    #[error("text encoder {encoder}: {message}")]
    TextEncoder { encoder: String, message: String },
    /// A segmenter failed while running (tensor error, bad output).
    #[error("segmenter {segmenter}: {message}")]
    Segmenter { segmenter: String, message: String },
    /// A remote segmenter could not be reached or answered badly; `fault` says how.
    #[error("remote segmenter {url}: {}: {message}", fault.as_str())]
    RemoteSegmenter {
        url: String,
        fault: crate::segment::remote::RemoteFault,
        message: String,
    },
    /// The physics engine produced non-finite state or refused the scene.
    #[error("physics: {message}")]
    Physics { message: String },
    /// Writing results failed.
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn invalid(
        path: impl Into<PathBuf>,
        field: impl Into<String>,
        expected: impl Into<String>,
    ) -> Self {
        Error::InvalidField {
            path: path.into(),
            field: field.into(),
            expected: expected.into(),
        }
    }
}

/// Reads a text file, naming it in the error.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses a TOML file into `T`; the error names the file and (from `toml`) the offending key and line.
pub(crate) fn read_toml<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Result<T> {
    let text = read_text(path)?;
    toml::from_str(&text).map_err(|e| Error::Toml {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}
