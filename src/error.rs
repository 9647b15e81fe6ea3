//! Errors of wingstrike: every one names what was wrong and where.

use std::path::PathBuf;

/// An input that cannot be used: names the source (file or CLI option), the field and the reason.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{source_name}: field `{field}`: {reason}")]
    Invalid {
        source_name: String,
        field: String,
        reason: String,
    },
    #[error("{path}: {reason}")]
    File { path: PathBuf, reason: String },
    #[error("{0}")]
    Other(String),
    /// The reader of stdout went away (`… | head`): a quiet exit, as Unix tools make.
    #[error("stdout closed by its reader")]
    BrokenPipe,
    /// A run stopped by a signal (a Slurm time limit, preemption, Ctrl-C) after writing a
    /// checkpoint: it resumes with `wingstrike run --resume DIR`.
    #[error("the run was stopped at t = {t_s:e} s (step {step}) and checkpointed in {}: resume it with `wingstrike run --resume {}`", checkpoint.display(), out.display())]
    Interrupted {
        checkpoint: PathBuf,
        out: PathBuf,
        t_s: f64,
        step: usize,
    },
}

/// The exit status of a run stopped to be resumed (EX_TEMPFAIL of sysexits.h: try again).
pub const EXIT_INTERRUPTED: u8 = 75;

impl Error {
    pub fn invalid(
        source: impl Into<String>,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Error::Invalid {
            source_name: source.into(),
            field: field.into(),
            reason: reason.into(),
        }
    }
    pub fn file(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::File {
            path: path.into(),
            reason: reason.into(),
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// A finite v in [lo, hi] (the physically meaningful range, stated in the message).
pub fn within(source: &str, field: &str, v: f64, lo: f64, hi: f64) -> Result<()> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(Error::invalid(
            source,
            field,
            format!(
                "must be a finite number in [{lo:e}, {hi:e}], got {}",
                number(v)
            ),
        ))
    }
}

/// A number as a reader wants it: plain in [1e-3, 1e7), else in exponent form.
pub fn number(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-3..1e7).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A count n in [lo, hi]; the message says how to raise `hi` when there is a way (`raise`).
pub fn count_within(
    source: &str,
    field: &str,
    n: usize,
    (lo, hi): (usize, usize),
    raise: Option<&str>,
) -> Result<()> {
    if n < lo {
        Err(Error::invalid(
            source,
            field,
            format!("must be at least {lo}, got {n}"),
        ))
    } else if n > hi {
        let how = raise
            .map(|r| format!(" ({r} to run it)"))
            .unwrap_or_default();
        Err(Error::invalid(
            source,
            field,
            format!("{n} is more than {hi}, the limit for an ordinary run{how}"),
        ))
    } else {
        Ok(())
    }
}
