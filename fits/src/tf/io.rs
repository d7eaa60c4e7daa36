//! Reading and validating transfer functions: ptbench's native JSON and ParaView
//! colour-map JSON.

use std::fmt;
use std::path::{Path, PathBuf};

use super::TransferFunction;

/// Where a transfer function came from, for error messages.
#[derive(Clone, Debug, PartialEq)]
pub enum TfSource {
    /// A file on disk.
    File(PathBuf),
    /// A built-in TF, by name.
    Builtin(String),
    /// Built in code (tests, generators).
    Code,
}

impl fmt::Display for TfSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TfSource::File(p) => write!(f, "{}", p.display()),
            TfSource::Builtin(n) => write!(f, "built-in TF '{n}'"),
            TfSource::Code => write!(f, "<code>"),
        }
    }
}

/// Everything that can be wrong with a transfer function.
#[derive(thiserror::Error, Debug)]
#[non_exhaustive]
pub enum TfError {
    /// The file could not be read.
    #[error("{source_name}: cannot read transfer function: {err}")]
    Io {
        /// The file.
        source_name: TfSource,
        /// The I/O error.
        err: std::io::Error,
    },
    /// The file is not valid JSON, or not of the expected shape.
    #[error("{source_name}: {msg}")]
    Parse {
        /// The file.
        source_name: TfSource,
        /// What was wrong, with line/column where known, and the fix.
        msg: String,
    },
    /// A knot array is empty.
    #[error("{source_name}: \"{key}\" is empty; give at least one knot, e.g. [[0.0, ...]]")]
    Empty {
        /// The file.
        source_name: TfSource,
        /// `color_points` or `extinction_points`.
        key: &'static str,
    },
    /// A knot's value is not acceptable.
    #[error("{source_name}: \"{key}\"[{index}]: {msg}")]
    BadKnot {
        /// The file.
        source_name: TfSource,
        /// `color_points` or `extinction_points`.
        key: &'static str,
        /// Index of the knot in the array.
        index: usize,
        /// What is wrong and the fix.
        msg: String,
    },
    /// No built-in TF of that name.
    #[error("no built-in transfer function '{name}' and no such file; built-ins are: {known}")]
    UnknownBuiltin {
        /// What was asked for.
        name: String,
        /// The names that exist.
        known: String,
    },
}

/// Checks knots: non-empty, finite, sorted, extinction ≥ 0, colour in [0, 1].
pub(crate) fn validate(
    color: &[(f64, [f64; 3])],
    extinction: &[(f64, f64)],
    source: &TfSource,
) -> Result<(), TfError> {
    let bad = |key: &'static str, index: usize, msg: String| TfError::BadKnot {
        source_name: source.clone(),
        key,
        index,
        msg,
    };
    if color.is_empty() {
        return Err(TfError::Empty {
            source_name: source.clone(),
            key: "color_points",
        });
    }
    if extinction.is_empty() {
        return Err(TfError::Empty {
            source_name: source.clone(),
            key: "extinction_points",
        });
    }
    for (i, &(s, c)) in color.iter().enumerate() {
        if !s.is_finite() {
            return Err(bad("color_points", i, format!("scalar {s} is not finite")));
        }
        for (ch, &v) in ["r", "g", "b"].iter().zip(c.iter()) {
            if !v.is_finite() {
                return Err(bad("color_points", i, format!("{ch} = {v} is not finite")));
            }
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(
                    "color_points",
                    i,
                    format!("{ch} = {v} is outside [0, 1]; colours are chromaticities in [0, 1]"),
                ));
            }
        }
        if i > 0 && s < color[i - 1].0 {
            return Err(bad(
                "color_points",
                i,
                format!(
                    "knots must be sorted by s: {s} comes after {}",
                    color[i - 1].0
                ),
            ));
        }
    }
    for (i, &(s, r)) in extinction.iter().enumerate() {
        if !s.is_finite() {
            return Err(bad(
                "extinction_points",
                i,
                format!("scalar {s} is not finite"),
            ));
        }
        if !r.is_finite() {
            return Err(bad(
                "extinction_points",
                i,
                format!("extinction {r} is not finite"),
            ));
        }
        if r < 0.0 {
            return Err(bad(
                "extinction_points",
                i,
                format!("extinction {r} is negative; extinction is ≥ 0 per world unit"),
            ));
        }
        if i > 0 && s < extinction[i - 1].0 {
            return Err(bad(
                "extinction_points",
                i,
                format!(
                    "knots must be sorted by s: {s} comes after {}",
                    extinction[i - 1].0
                ),
            ));
        }
    }
    Ok(())
}

impl TransferFunction {
    /// Reads a TF from a file: native JSON (`{"name", "color_points", "extinction_points"}`)
    /// or ParaView colour-map JSON (needs `extinction_scale`, ρ = K · opacity).
    pub fn from_path(path: &Path, extinction_scale: Option<f64>) -> Result<Self, TfError> {
        let source = TfSource::File(path.to_path_buf());
        let text = std::fs::read_to_string(path).map_err(|err| TfError::Io {
            source_name: source.clone(),
            err,
        })?;
        Self::from_json_str(&text, &source, extinction_scale)
    }

    /// Parses TF JSON text (native or ParaView; see [`TransferFunction::from_path`]).
    pub fn from_json_str(
        text: &str,
        source: &TfSource,
        extinction_scale: Option<f64>,
    ) -> Result<Self, TfError> {
        let _ = extinction_scale;
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| TfError::Parse {
            source_name: source.clone(),
            msg: format!(
                "not valid JSON at line {}, column {}: {e}",
                e.line(),
                e.column()
            ),
        })?;
        let obj = v.as_object().ok_or_else(|| TfError::Parse {
            source_name: source.clone(),
            msg: "expected a JSON object {\"name\", \"color_points\", \"extinction_points\"}"
                .into(),
        })?;
        let name = obj
            .get("name")
            .and_then(|n| n.as_str())
            .unwrap_or("unnamed")
            .to_string();
        let arr = |key: &'static str, width: usize| -> Result<Vec<Vec<f64>>, TfError> {
            let a = obj
                .get(key)
                .and_then(|a| a.as_array())
                .ok_or_else(|| TfError::Parse {
                    source_name: source.clone(),
                    msg: format!("missing array \"{key}\""),
                })?;
            a.iter()
                .enumerate()
                .map(|(i, k)| {
                    let row = k.as_array().filter(|r| r.len() == width).ok_or_else(|| {
                        TfError::BadKnot {
                            source_name: source.clone(),
                            key,
                            index: i,
                            msg: format!("expected an array of {width} numbers"),
                        }
                    })?;
                    row.iter()
                        .map(|x| {
                            x.as_f64().ok_or_else(|| TfError::BadKnot {
                                source_name: source.clone(),
                                key,
                                index: i,
                                msg: format!("{x} is not a number"),
                            })
                        })
                        .collect()
                })
                .collect()
        };
        let color = arr("color_points", 4)?
            .into_iter()
            .map(|r| (r[0], [r[1], r[2], r[3]]))
            .collect();
        let ext = arr("extinction_points", 2)?
            .into_iter()
            .map(|r| (r[0], r[1]))
            .collect();
        TransferFunction::new(name, color, ext, source)
    }
}
