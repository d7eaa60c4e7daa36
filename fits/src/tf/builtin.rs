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

/// Every built-in TF.
pub const BUILTINS: &[BuiltinTf] = &[BuiltinTf {
    name: "smooth",
    about: "smooth colour ramp and gentle extinction over [0, 1]; the easy case",
    color: &[
        (0.0, 0.1, 0.2, 0.9),
        (0.5, 0.2, 0.9, 0.3),
        (1.0, 0.95, 0.3, 0.1),
    ],
    extinction: &[(0.0, 0.2), (0.5, 2.0), (1.0, 4.0)],
}];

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
