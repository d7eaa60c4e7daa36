//! The built-in sweeps (`ptbench sweep --preset NAME`): the TOML files of `harness/sweeps/`,
//! compiled in so that they work from any folder.

use std::path::Path;

use crate::sweep_spec::SweepFile;

/// `(name, TOML text)` of every built-in sweep.
pub const PRESETS: &[(&str, &str)] = &[
    ("tiny", include_str!("../sweeps/tiny.toml")),
    ("default", include_str!("../sweeps/default.toml")),
    ("paper-sizes", include_str!("../sweeps/paper_sizes.toml")),
    ("paper", include_str!("../sweeps/paper.toml")),
    ("full", include_str!("../sweeps/full.toml")),
];

/// The built-in sweep `name`.
pub fn preset(name: &str, _data_dir: Option<&Path>) -> anyhow::Result<SweepFile> {
    let (_, text) = PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
        anyhow::anyhow!(
            "no built-in sweep '{name}'; the built-in sweeps are {}",
            PRESETS.iter().map(|p| p.0).collect::<Vec<_>>().join(", ")
        )
    })?;
    toml::from_str(text).map_err(|e| anyhow::anyhow!("built-in sweep '{name}': {e}"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_preset_parses_and_expands() {
        for (name, _) in super::PRESETS {
            let f = super::preset(name, None).unwrap();
            let cases = f.expand().unwrap();
            assert!(!cases.is_empty(), "{name}");
        }
    }
}
