//! Built-in transfer functions, selectable by name (`--tf NAME`).

use super::{TfError, TfSource, TransferFunction};

/// A built-in TF: its name, one line on what it is for, and its knots.
pub struct BuiltinTf {
    /// The `--tf` name.
    pub name: &'static str,
    /// One line for `ptbench list`.
    pub about: &'static str,
    /// Colour knots `(s, r, g, b)`.
    pub color: &'static [(f64, f64, f64, f64)],
    /// Extinction knots `(s, ρ)`.
    pub extinction: &'static [(f64, f64)],
}

/// Every built-in TF. Extinctions are per world unit; scenes are sized so that these give
/// optical depths of order one across a mesh of unit size.
pub const BUILTINS: &[BuiltinTf] = &[
    BuiltinTf {
        name: "smooth",
        about: "smooth colour ramp and gentle extinction on [0, 1]: the easy case",
        color: &[
            (0.0, 0.1, 0.2, 0.9),
            (0.5, 0.2, 0.9, 0.3),
            (1.0, 0.95, 0.3, 0.1),
        ],
        extinction: &[(0.0, 0.2), (0.5, 2.0), (1.0, 4.0)],
    },
    BuiltinTf {
        name: "spiky",
        about: "narrow high-extinction peaks on [0, 1] (width 0.02 and 0.01, rho up to 400): the case tables get wrong",
        color: &[
            (0.0, 0.2, 0.3, 0.8),
            (0.29, 0.2, 0.4, 0.9),
            (0.3, 1.0, 0.9, 0.2),
            (0.31, 0.3, 0.5, 0.9),
            (0.69, 0.4, 0.8, 0.4),
            (0.7, 1.0, 0.2, 0.1),
            (0.71, 0.5, 0.8, 0.3),
            (1.0, 0.9, 0.9, 0.9),
        ],
        extinction: &[
            (0.0, 0.1),
            (0.29, 0.1),
            (0.3, 150.0),
            (0.31, 0.1),
            (0.695, 0.1),
            (0.7, 400.0),
            (0.705, 0.1),
            (1.0, 0.5),
        ],
    },
    BuiltinTf {
        name: "bluntfin",
        about: "for the NASA blunt fin's density range [0.19, 4.98] (world units ~20): shock layers in warm colours",
        color: &[
            (0.19, 0.05, 0.1, 0.6),
            (0.8, 0.1, 0.5, 0.9),
            (1.2, 0.2, 0.9, 0.5),
            (2.0, 0.95, 0.85, 0.2),
            (3.5, 1.0, 0.4, 0.1),
            (4.98, 1.0, 1.0, 1.0),
        ],
        extinction: &[
            (0.19, 0.0),
            (0.7, 0.02),
            (1.0, 0.3),
            (1.3, 0.05),
            (2.0, 0.6),
            (3.5, 1.5),
            (4.98, 3.0),
        ],
    },
    BuiltinTf {
        name: "opaque",
        about: "nearly opaque everywhere on [0, 1] (rho 40 to 200): tests saturation and early termination",
        color: &[
            (0.0, 0.9, 0.1, 0.1),
            (0.5, 0.9, 0.9, 0.9),
            (1.0, 0.1, 0.1, 0.9),
        ],
        extinction: &[(0.0, 40.0), (0.5, 200.0), (1.0, 80.0)],
    },
    BuiltinTf {
        name: "steps",
        about: "steps in colour and extinction (equal-s knots) on [0, 1], zero-extinction gaps",
        color: &[
            (0.0, 1.0, 0.2, 0.1),
            (0.5, 0.1, 0.9, 0.3),
            (0.5, 0.2, 0.3, 1.0),
            (1.0, 0.8, 0.8, 0.8),
        ],
        extinction: &[
            (0.0, 0.5),
            (0.3, 0.5),
            (0.3, 0.0),
            (0.6, 0.0),
            (0.6, 6.0),
            (1.0, 2.0),
        ],
    },
];

/// The built-in names.
pub fn builtin_names() -> Vec<&'static str> {
    BUILTINS.iter().map(|b| b.name).collect()
}

/// A built-in TF by name.
pub fn builtin(name: &str) -> Result<TransferFunction, TfError> {
    let b = BUILTINS
        .iter()
        .find(|b| b.name == name)
        .ok_or_else(|| TfError::UnknownBuiltin {
            name: name.to_string(),
            known: builtin_names().join(", "),
        })?;
    TransferFunction::new(
        b.name,
        b.color
            .iter()
            .map(|&(s, r, g, bl)| (s, [r, g, bl]))
            .collect(),
        b.extinction.to_vec(),
        &TfSource::Builtin(b.name.to_string()),
    )
}

/// A TF from `--tf`: a built-in name, or a path to a JSON file (native or ParaView).
pub fn load(spec: &str, extinction_scale: Option<f64>) -> Result<TransferFunction, TfError> {
    let p = std::path::Path::new(spec);
    if p.exists() {
        return TransferFunction::from_path(p, extinction_scale);
    }
    if spec.ends_with(".json") || spec.contains('/') {
        return Err(TfError::Io {
            source_name: TfSource::File(p.to_path_buf()),
            err: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    }
    let tf = builtin(spec)?;
    if extinction_scale.is_some() {
        return Err(TfError::Parse {
            source_name: TfSource::Builtin(spec.to_string()),
            msg: format!(
                "--extinction-scale applies only to ParaView colour maps; '{spec}' is a built-in \
                 TF whose extinction is already per world unit: drop the option"
            ),
        });
    }
    Ok(tf)
}
