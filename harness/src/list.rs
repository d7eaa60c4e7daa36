//! `ptbench list`: methods, fits, precisions, builds, l axes and built-in TFs, one line each,
//! with each method's table memory at the default options.

use std::fmt::Write;

use fits::{Build, Fit, LAxis, METHODS, Precision, TableSpec};

/// The text `ptbench list` prints.
pub fn list_text() -> String {
    let spec = TableSpec::default();
    let mut o = String::new();
    let _ = writeln!(
        o,
        "methods (--method; memory at --table-size {} --l-slices {} --precision f32):",
        spec.n_scalar, spec.n_thickness
    );
    for m in METHODS {
        let mem = m.memory_bytes(&spec);
        let mem = if mem == 0 {
            "no table".to_string()
        } else {
            format!("{:.1} MiB", mem as f64 / (1 << 20) as f64)
        };
        let mut opts = Vec::new();
        if m.uses_fit() {
            opts.push("--fit");
        }
        if m.uses_tables() {
            opts.push("--precision --table-size");
        }
        if m.uses_build() {
            opts.push("--build --l-max");
        }
        if m.name == "preint3d" {
            opts.push("--l-slices --l-axis");
        }
        let opts = if opts.is_empty() {
            String::new()
        } else {
            format!(" [{}]", opts.join(" "))
        };
        // Why a table-backed method takes no table options.
        let opts = if m.kind == fits::MethodKind::Stein {
            format!(
                "{opts} [--stein-texels --stein-filter; no --precision: its 1D table is the TF itself, {} f32 texels by default, read linearly, not a table of the integral]",
                fits::stein::STEIN_SAMPLES
            )
        } else {
            opts
        };
        let _ = writeln!(
            o,
            "  {:<14} {:>10}  {}{} ({})",
            m.name, mem, m.about, opts, m.source
        );
    }
    let _ = writeln!(o, "fits (--fit, poly* only; default {}):", spec.fit);
    for f in Fit::ALL {
        let _ = writeln!(o, "  {:<14} {}", f.name(), f.about());
    }
    let _ = writeln!(
        o,
        "precisions (--precision, table methods; default {}):",
        spec.precision
    );
    for p in Precision::ALL {
        let _ = writeln!(o, "  {:<14} {}", p.name(), p.about());
    }
    let _ = writeln!(
        o,
        "builds (--build, poly* and preint3d; default {}; --blend-steps {} for hw-*):",
        spec.build, spec.blend_steps
    );
    for b in Build::ALL {
        let _ = writeln!(o, "  {:<14} {}", b.name(), b.about());
    }
    let _ = writeln!(
        o,
        "thickness axes (--l-axis, preint3d; default {}):",
        spec.l_axis
    );
    for a in LAxis::ALL {
        let _ = writeln!(o, "  {:<14} {}", a.name(), a.about());
    }
    let _ = writeln!(
        o,
        "stein lookups (--stein-filter, stein only; default {}):",
        spec.stein_filter
    );
    for f in fits::SteinFilter::ALL {
        let _ = writeln!(o, "  {:<14} {}", f.name(), f.about());
    }
    let _ = writeln!(
        o,
        "built-in transfer functions (--tf NAME, or --tf FILE.json):"
    );
    for t in fits::tf::BUILTINS {
        let _ = writeln!(o, "  {:<14} {}", t.name, t.about);
    }
    let _ = writeln!(
        o,
        "defaults: --l-max {} --table-size {} --l-slices {}",
        spec.l_max, spec.n_scalar, spec.n_thickness
    );
    o
}
