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
    // Knots each finite but spanning more than f64 holds (-1e308 and 1e308): every
    // interpolation divides by the span, inf; `exact` and `stein` clamped to the first knot,
    // `analytic` and `partial` gave NaN colours and α = 0, and the table builds panicked.
    let (lo, hi) = (
        color[0].0.min(extinction[0].0),
        color[color.len() - 1]
            .0
            .max(extinction[extinction.len() - 1].0),
    );
    if !(hi - lo).is_finite() {
        let (key, index) = if color[color.len() - 1].0 >= extinction[extinction.len() - 1].0 {
            ("color_points", color.len() - 1)
        } else {
            ("extinction_points", extinction.len() - 1)
        };
        return Err(bad(
            key,
            index,
            format!(
                "the knots span from {lo:e} to {hi:e}, a range beyond f64 (±1.8e308); scale \
                 the scalars (and the mesh's) into a smaller range"
            ),
        ));
    }
    Ok(())
}

impl TransferFunction {
    /// Reads a TF from a file: native JSON (`{"name", "color_points", "extinction_points"}`)
    /// or ParaView colour-map JSON (an array of objects with `RGBPoints` and `Points`), which
    /// needs `extinction_scale` K (ρ = K · opacity).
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
        let perr = |msg: String| TfError::Parse {
            source_name: source.clone(),
            msg,
        };
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            perr(format!(
                "not valid JSON at line {}, column {}: {e}{}",
                e.line(),
                e.column(),
                json_number_hint(text, &e)
            ))
        })?;
        let is_paraview = match &v {
            serde_json::Value::Array(_) => true,
            serde_json::Value::Object(o) => o.contains_key("RGBPoints"),
            _ => false,
        };
        if is_paraview {
            return from_paraview(&v, source, extinction_scale);
        }
        if extinction_scale.is_some() {
            return Err(perr(
                "--extinction-scale applies only to ParaView colour maps; this is a native TF \
                 whose extinction_points are already per world unit: drop the option"
                    .into(),
            ));
        }
        let obj = v.as_object().ok_or_else(|| {
            perr(
                "expected a JSON object {\"name\": ..., \"color_points\": [[s, r, g, b], ...], \
                  \"extinction_points\": [[s, rho], ...]} or a ParaView colour-map array"
                    .into(),
            )
        })?;
        for key in obj.keys() {
            if !matches!(key.as_str(), "name" | "color_points" | "extinction_points") {
                return Err(perr(format!(
                    "unknown key \"{key}\"; a native TF has only \"name\", \"color_points\" and \
                     \"extinction_points\""
                )));
            }
        }
        let name = match obj.get("name") {
            None => tf_name(None, source),
            Some(serde_json::Value::String(n)) => tf_name(Some(n), source),
            Some(other) => return Err(perr(format!("\"name\" must be a string, found {other}"))),
        };
        let color = knot_rows(obj.get("color_points"), "color_points", 4, source)?
            .into_iter()
            .map(|r| (r[0], [r[1], r[2], r[3]]))
            .collect();
        let ext = knot_rows(obj.get("extinction_points"), "extinction_points", 2, source)?
            .into_iter()
            .map(|r| (r[0], r[1]))
            .collect();
        TransferFunction::new(name, color, ext, source)
    }
}

/// The rows of a knot array: each an array of `width` numbers.
fn knot_rows(
    v: Option<&serde_json::Value>,
    key: &'static str,
    width: usize,
    source: &TfSource,
) -> Result<Vec<Vec<f64>>, TfError> {
    let shape = if width == 4 {
        "[[s, r, g, b], ...]"
    } else {
        "[[s, rho], ...]"
    };
    let a = v.and_then(|a| a.as_array()).ok_or_else(|| TfError::Parse {
        source_name: source.clone(),
        msg: format!("missing array \"{key}\": give it as {shape}"),
    })?;
    a.iter()
        .enumerate()
        .map(|(i, k)| {
            let bad = |msg: String| TfError::BadKnot {
                source_name: source.clone(),
                key,
                index: i,
                msg,
            };
            let row = k.as_array().filter(|r| r.len() == width).ok_or_else(|| {
                bad(format!(
                    "expected an array of {width} numbers {shape}, found {k}"
                ))
            })?;
            row.iter()
                .map(|x| {
                    x.as_f64()
                        .ok_or_else(|| bad(format!("{x} is not a number")))
                })
                .collect()
        })
        .collect()
}

/// ParaView colour-map JSON: `[{"RGBPoints": [x, r, g, b, ...], "Points": [x, o, mid, sharp,
/// ...], ...}]` (the first map of the array is used). Only the linear default of each
/// opacity node (midpoint 0.5, sharpness 0) is piecewise linear; anything else is refused.
fn from_paraview(
    v: &serde_json::Value,
    source: &TfSource,
    extinction_scale: Option<f64>,
) -> Result<TransferFunction, TfError> {
    let perr = |msg: String| TfError::Parse {
        source_name: source.clone(),
        msg,
    };
    let map = match v {
        // A preset library holds many maps: taking the first without a word chose for the
        // user (found trying a two-map file as a user would).
        serde_json::Value::Array(a) if a.len() > 1 => {
            let names: Vec<String> = a
                .iter()
                .map(|m| match m.get("Name").and_then(|n| n.as_str()) {
                    Some(n) => format!("'{n}'"),
                    None => "(unnamed)".to_string(),
                })
                .collect();
            return Err(perr(format!(
                "the file holds {} ParaView colour maps ({}); ptbench reads one: save the one \
                 you want in a file of its own (in ParaView, export that preset alone)",
                a.len(),
                names.join(", ")
            )));
        }
        serde_json::Value::Array(a) => a
            .first()
            .ok_or_else(|| perr("empty ParaView colour-map array".into()))?,
        other => other,
    };
    let obj = map
        .as_object()
        .ok_or_else(|| perr("ParaView colour map: expected an object".into()))?;
    let k = extinction_scale.ok_or_else(|| {
        perr(
            "a ParaView colour map has opacities, not extinctions: give --extinction-scale K \
              (extinction per world unit = K * opacity)"
                .into(),
        )
    })?;
    if !(k.is_finite() && k > 0.0) {
        return Err(perr(format!(
            "--extinction-scale {k} must be a positive finite number"
        )));
    }
    let flat = |key: &'static str, stride: usize| -> Result<Vec<f64>, TfError> {
        let a = obj.get(key).and_then(|a| a.as_array()).ok_or_else(|| {
            perr(format!(
                "ParaView colour map has no \"{key}\" array (flat list of {stride}-tuples)"
            ))
        })?;
        if a.len() % stride != 0 {
            return Err(perr(format!(
                "\"{key}\" has {} numbers, not a multiple of {stride}",
                a.len()
            )));
        }
        a.iter()
            .enumerate()
            .map(|(i, x)| {
                x.as_f64().ok_or_else(|| TfError::BadKnot {
                    source_name: source.clone(),
                    key: if stride == 4 && key == "RGBPoints" {
                        "RGBPoints"
                    } else {
                        "Points"
                    },
                    index: i / stride,
                    msg: format!("{x} is not a number"),
                })
            })
            .collect()
    };
    let rgb = flat("RGBPoints", 4)?;
    let pts = flat("Points", 4)?;
    let mut ext = Vec::with_capacity(pts.len() / 4);
    for (i, p) in pts.chunks_exact(4).enumerate() {
        let (mid, sharp) = (p[2], p[3]);
        if (mid - 0.5).abs() > 1e-12 || sharp.abs() > 1e-12 {
            return Err(TfError::BadKnot {
                source_name: source.clone(),
                key: "Points",
                index: i,
                msg: format!(
                    "midpoint {mid} / sharpness {sharp} is not the linear default (0.5 / 0); \
                     ptbench's TFs are piecewise linear: reset the node's midpoint and sharpness in ParaView"
                ),
            });
        }
        if !(0.0..=1.0).contains(&p[1]) {
            return Err(TfError::BadKnot {
                source_name: source.clone(),
                key: "Points",
                index: i,
                msg: format!("opacity {} is outside [0, 1]", p[1]),
            });
        }
        ext.push((p[0], k * p[1]));
    }
    let color = rgb
        .chunks_exact(4)
        .map(|c| (c[0], [c[1], c[2], c[3]]))
        .collect();
    let name = tf_name(obj.get("Name").and_then(|n| n.as_str()), source);
    // A bad knot is named by the ParaView array it came from (point i of RGBPoints or
    // Points), not by the native keys this file does not have ("color_points"[1]).
    TransferFunction::new(name, color, ext, source).map_err(|e| match e {
        TfError::BadKnot {
            source_name,
            key,
            index,
            msg,
        } => TfError::BadKnot {
            source_name,
            key: match key {
                "color_points" => "RGBPoints",
                "extinction_points" => "Points",
                other => other,
            },
            index,
            msg,
        },
        other => other,
    })
}

/// The TF's name: the one given, or where it is missing or blank the file's stem (results
/// are filed under the TF's name, and an empty one named the output folder itself).
fn tf_name(given: Option<&str>, source: &TfSource) -> String {
    if let Some(n) = given.filter(|n| !n.trim().is_empty()) {
        return n.to_string();
    }
    match source {
        TfSource::File(p) => p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .filter(|s| !s.trim().is_empty())
            .unwrap_or_else(|| "unnamed".to_string()),
        _ => "unnamed".to_string(),
    }
}

/// The fix for a JSON error at a number that JSON or f64 cannot hold: a value beyond the
/// f64 range (`1e999`, "number out of range") or a `NaN`/`Infinity` token (some writers
/// emit them; "expected value"). Those messages named the place but not what to write.
fn json_number_hint(text: &str, e: &serde_json::Error) -> &'static str {
    if e.to_string().starts_with("number out of range") {
        return "; that number is beyond the f64 range (±1.8e308): write a finite value \
                (an extinction of 1e300 per world unit is opaque)";
    }
    let at = text
        .lines()
        .nth(e.line().saturating_sub(1))
        .and_then(|l| l.get(e.column().saturating_sub(1)..))
        .unwrap_or("");
    let at = at.trim_start_matches('-');
    if ["NaN", "nan", "Infinity", "inf"]
        .iter()
        .any(|t| at.starts_with(t))
    {
        return "; JSON has no NaN or Infinity: write a finite number";
    }
    ""
}
