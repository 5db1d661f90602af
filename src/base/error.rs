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
        fault: RemoteFault,
        message: String,
    },
    /// A remote grasp generator could not be reached or answered badly; `fault` says how. A run error:
    /// the episode is never scored on it.
    #[error("remote grasp generator {url}: {}: {message}", fault.as_str())]
    RemoteGrasp {
        url: String,
        fault: RemoteFault,
        message: String,
    },
    /// The physics engine produced non-finite state or refused the scene.
    #[error("physics: {message}")]
    Physics { message: String },
    /// A run directory cannot be used as asked: it already holds a run, its manifest is not one, or
    /// its inputs changed since the run started.
    #[error("{path}: {message}")]
    RunDir { path: PathBuf, message: String },
    /// An environment variable the run reads (an array job's task index) is not usable.
    #[error("environment variable {variable}: {message}")]
    Environment { variable: String, message: String },
    /// Run directories that cannot be merged into one run: `field` of the manifest (or the records)
    /// of `path` disagrees with the others, repeats them, or leaves episodes missing.
    #[error("{path}: {field}: {message}")]
    Merge {
        path: PathBuf,
        field: String,
        message: String,
    },
    /// Something this build was compiled without (a cargo feature) was asked for.
    #[error("{message}")]
    NotInThisBuild { message: String },
    /// An episode stopped before what was asked of it (a render that never reached its capture).
    #[error("{episode}: {reason} ({detail})")]
    EpisodeStopped {
        episode: String,
        reason: String,
        detail: String,
    },
    /// An input could be read more than one way and nothing says which (`objects import`: a mesh's
    /// unit or up axis); `flag` is how to say.
    #[error("{path}: the {what} is ambiguous: {choices}; pass {flag}")]
    Ambiguous {
        path: PathBuf,
        what: String,
        choices: String,
        flag: String,
    },
    /// Writing results failed.
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// What went wrong talking to a remote segmenter or grasp generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum RemoteFault {
    /// Nothing listens at the URL.
    ConnectionRefused,
    /// No complete answer within `timeout_s`.
    Timeout,
    /// Any other transport failure (DNS, reset, protocol).
    Transport,
    /// The server answered with an HTTP error status.
    HttpStatus,
    /// The body is not the protocol's JSON.
    MalformedResponse,
    /// Scores for a different number of points or prompts than were sent.
    WrongPointCount,
    /// A score is NaN, infinite or outside [0, 1].
    InvalidScores,
    /// A grasp is not finite, its rotation no unit quaternion, its width outside the gripper's, or its
    /// hand's joint vectors or pre-shape not the robot's.
    InvalidGrasp,
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// The physics engine misbehaved (non-finite state, a refused scene): an episode ending in it is
    /// scored `sim_fault`. Every other error is a fault of the run and stops it.
    pub fn is_physics_fault(&self) -> bool {
        matches!(self, Error::Physics { .. })
    }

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

/// Reads an input file (TOML, URDF) as [`read_text`] does, refusing one over
/// [`super::bounds::MAX_TEXT_BYTES`] before reading it.
pub(crate) fn read_input(path: &std::path::Path) -> Result<String> {
    let len = std::fs::metadata(path)
        .map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    if len > super::bounds::MAX_TEXT_BYTES {
        return Err(Error::invalid(
            path,
            "(file)",
            format!(
                "an input file of at most {} MiB, not {len} bytes",
                super::bounds::MAX_TEXT_BYTES >> 20
            ),
        ));
    }
    read_text(path)
}

/// [`read_toml`], with every number of the file held to `rules` first ([`super::bounds`]).
pub(crate) fn read_toml_bounded<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
    rules: &[super::bounds::Rule],
) -> Result<T> {
    parse_toml_bounded(path, &read_input(path)?, &[("", rules)])
}

/// [`read_toml_bounded`] of text already read from `path`.
pub fn parse_toml_bounded<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
    text: &str,
    sections: &super::bounds::Sections,
) -> Result<T> {
    let toml_err = |e: toml::de::Error| Error::Toml {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    };
    // The bounds first: they name the field and its range (`seed = -1` as a u64 would only say
    // "expected u64" with a line); the typed parse then names unknown keys and wrong types.
    let doc: toml::Value = toml::from_str(text).map_err(toml_err)?;
    super::bounds::check_sections(path, &doc, sections)?;
    toml::from_str(text).map_err(toml_err)
}

/// Parses a TOML file into `T`; the error names the file and (from `toml`) the offending key and line.
pub(crate) fn read_toml<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Result<T> {
    let text = read_input(path)?;
    toml::from_str(&text).map_err(|e| Error::Toml {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}
