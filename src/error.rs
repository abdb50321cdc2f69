//! Typed errors of the library. Scene errors name the file, line and field;
//! run errors name the step and the phase.

use std::path::PathBuf;

/// Where in a scene a problem was found.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneLocation {
    pub file: PathBuf,
    /// 1-based line and column, when known.
    pub line: Option<usize>,
    pub column: Option<usize>,
    /// Dotted field path, e.g. `materials.sample.viscosity`.
    pub field: Option<String>,
}

impl std::fmt::Display for SceneLocation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.column {
                write!(f, ":{c}")?;
            }
        }
        if let Some(field) = &self.field {
            write!(f, " (field `{field}`)")?;
        }
        Ok(())
    }
}

/// A phase of a time step, for error messages and timing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Assembly,
    Solve,
    Energy,
    Advection,
    Population,
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Phase::Assembly => "assembly",
            Phase::Solve => "Stokes solve",
            Phase::Energy => "energy equation",
            Phase::Advection => "advection",
            Phase::Population => "population control",
        })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The scene is malformed or asks for something impossible.
    #[error("{location}: {message}")]
    Scene { location: SceneLocation, message: String },
    /// Reading a file failed.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An output file cannot be created (a missing folder, no permission).
    #[error("cannot create {path}: {source}")]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Writing to an output file failed (a full disk).
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Output paths that would destroy an input or each other.
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
    /// A parameter changed on a running model is out of range or names a
    /// term the model does not have.
    #[error("{0}")]
    Parameter(String),
    /// An output sink failed in a way of its own (the Rerun recorder,
    /// `record::RecordError`, feature `rerun`): its message, which names the file,
    /// and whether it is the user's input (a path, an option). Carried as
    /// text so this bottom layer does not depend on the sinks above it.
    #[error("{message}")]
    Sink { message: String, input: bool },
    /// A step failed.
    #[error("step {step} (t = {time:.6e}), {phase}: {message}")]
    Run {
        step: u64,
        time: f64,
        phase: Phase,
        message: String,
    },
}

impl Error {
    /// Whether the error is the user's input (exit status 2) rather than a failed run (1).
    pub fn is_input_error(&self) -> bool {
        match self {
            Error::Scene { .. }
            | Error::Io { .. }
            | Error::Create { .. }
            | Error::Output { .. }
            | Error::Parameter(_) => true,
            Error::Sink { input, .. } => *input,
            Error::Write { .. } | Error::Run { .. } => false,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// A number for a message: as Rust writes it where that is short (`0.5`,
/// `1200`, `-3`), else in exponent form (`-1.2246467991473532e-18`, not
/// eighteen zeros after the point).
pub fn number(v: f64) -> String {
    let plain = format!("{v}");
    if plain.len() <= 12 { plain } else { format!("{v:e}") }
}
