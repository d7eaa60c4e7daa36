//! Command-line options shared by several commands: the transfer function and the table
//! options of SPEC §2.

use clap::Args;
use fits::{Build, Fit, LAxis, Precision, SteinFilter, TableSpec, TransferFunction};

/// `--tf` and `--extinction-scale`.
#[derive(Args, Clone, Debug)]
pub struct TfArgs {
    /// Transfer function: a built-in name (`ptbench list`) or a JSON file (native
    /// `{"name", "color_points", "extinction_points"}` or a ParaView colour map).
    #[arg(long, default_value = "smooth")]
    pub tf: String,
    /// For ParaView colour maps: extinction per world unit = K × opacity.
    #[arg(long, allow_hyphen_values = true, value_name = "K")]
    pub extinction_scale: Option<f64>,
}

impl TfArgs {
    /// Loads the TF.
    pub fn load(&self) -> anyhow::Result<TransferFunction> {
        Ok(fits::tf::load(&self.tf, self.extinction_scale)?)
    }
}

pub use renderers::num;

/// Refuses a mesh whose scalars lie beyond f32 (`what` names it): the renderers' segments
/// hold the scalars in f32, so its image would be wrong (0 to 3e39 rendered with RMSE 0.29
/// against the ray caster, 1.5e-7 for the same mesh scaled to 0 to 3). `render` and
/// `sweep` check it before any work on the mesh.
pub fn check_f32_scalars(what: &str, mesh: &renderers::mesh::Mesh) -> anyhow::Result<()> {
    let (lo, hi) = mesh.scalar_range();
    let max = f32::MAX as f64;
    anyhow::ensure!(
        lo.abs() <= max && hi.abs() <= max,
        "{what}: scalar '{}' spans from {lo:e} to {hi:e}, beyond the f32 scalars that the \
         renderers' segments hold (±3.4e38): the image would be wrong; scale the scalars (and \
         the TF's knots) into a smaller range",
        mesh.scalar_name()
    );
    Ok(())
}

/// A note for when the data's scalars `[lo, hi]` reach beyond the TF's knots: the TF is
/// constant there (its end values), which every method now integrates as such, but the
/// user may have meant another TF or scalar. `None` when the data lie within the knots.
pub fn scalar_range_note(tf: &TransferFunction, what: &str, lo: f64, hi: f64) -> Option<String> {
    let (tlo, thi) = tf.domain();
    // A constant TF (one knot, say) is the same beyond its knots: nothing to note (the
    // knots named would include the one `TransferFunction::new` added to a one-knot TF).
    (!tf.is_constant() && (lo < tlo || hi > thi)).then(|| {
        format!(
            "note: {what} scalars span [{}, {}], beyond the TF '{}' knots [{}, {}]; \
             outside them the TF is constant at its end values",
            num(lo),
            num(hi),
            tf.name,
            num(tlo),
            num(thi)
        )
    })
}

/// A note naming the table options given (other than their defaults) that `desc` does not
/// use, and why, so that `--precision u8` with `stein` is not silently a no-op. `None` when
/// every option given applies.
pub fn unused_options_note(desc: &fits::MethodDesc, spec: &TableSpec) -> Option<String> {
    let d = TableSpec::default();
    let preint3d = matches!(desc.kind, fits::MethodKind::Preint3d);
    let mut unused = Vec::new();
    if spec.fit != d.fit && !desc.uses_fit() {
        unused.push(format!("--fit {}", spec.fit.name()));
    }
    if spec.precision != d.precision && !desc.uses_tables() {
        unused.push(format!("--precision {}", spec.precision.name()));
    }
    if spec.build != d.build && !desc.uses_build() {
        unused.push(format!("--build {}", spec.build.name()));
    }
    if spec.n_scalar != d.n_scalar && !desc.uses_tables() {
        unused.push(format!("--table-size {}", spec.n_scalar));
    }
    if spec.l_max != d.l_max && !desc.uses_build() {
        unused.push(format!("--l-max {}", num(spec.l_max)));
    }
    // Only the hw-* builds blend thin slabs; the others ignored --blend-steps silently.
    let hw = matches!(spec.build, fits::Build::HwU8 | fits::Build::HwU12);
    let blend_only = spec.blend_steps != d.blend_steps;
    if blend_only && !desc.uses_build() {
        unused.push(format!("--blend-steps {}", spec.blend_steps));
    }
    let blend_note = (blend_only && desc.uses_build() && !hw).then(|| {
        format!(
            "note: --build {} does not use --blend-steps {}: only the hw-u8 and hw-u12 builds \
             compose each slice from blended thin slabs",
            spec.build.name(),
            spec.blend_steps
        )
    });
    if !preint3d {
        if spec.n_thickness != d.n_thickness {
            unused.push(format!("--l-slices {}", spec.n_thickness));
        }
        if spec.l_axis != d.l_axis {
            unused.push(format!("--l-axis {}", spec.l_axis.name()));
        }
    }
    // Said apart: the reasons below are about the method's own tables.
    let stein_opts = stein_table_options(spec);
    let stein_only = (!stein_opts.is_empty() && !matches!(desc.kind, fits::MethodKind::Stein))
        .then(|| {
            format!(
                "note: {} does not use {}: only stein has a 1D table of the TF",
                desc.name,
                stein_opts.join(", ")
            )
        });
    let stein_only = match (stein_only, blend_note) {
        (Some(a), Some(b)) => Some(format!("{a}\n{b}")),
        (a, b) => a.or(b),
    };
    if unused.is_empty() {
        return stein_only;
    }
    let why = match desc.kind {
        fits::MethodKind::Stein => {
            ": its 1D table is the TF itself (f32 texels, in error only within a texel of a \
             knot; their count is --stein-texels), not a table of the integral to store at a \
             precision"
        }
        fits::MethodKind::Partial | fits::MethodKind::Adaptive => {
            ": its Ψ table is TF-independent and closed-form (no fit, build or thickness axis)"
        }
        fits::MethodKind::Poly(_) => ": it has 2D tables (no thickness axis)",
        _ => ": it has no tables",
    };
    let note = format!(
        "note: {} does not use {}{why}",
        desc.name,
        unused.join(", ")
    );
    Some(match stein_only {
        Some(s) => format!("{note}\n{s}"),
        None => note,
    })
}

/// The note for an `--l-max` given below the scene's thickest segment (`thickest`, of the
/// mesh or of the input CSV), for a method whose tables stop at `l_max`; `None` where
/// nothing is beyond it or the method's tables have no thickness range.
pub fn beyond_l_max_note(
    desc: &fits::MethodDesc,
    l_max: f64,
    thickest: f64,
    of_what: &str,
) -> Option<String> {
    let what = match desc.kind {
        fits::MethodKind::Poly(_) => {
            "its colour polynomial is extrapolated past the thicknesses it was fitted on, \
             where its error grows quickly"
        }
        fits::MethodKind::Preint3d => {
            "thicker segments are composed from parts no thicker than l_max (each part's \
             error adds)"
        }
        _ => return None,
    };
    (thickest > l_max).then(|| {
        format!(
            "note: {}: --l-max {} is below {of_what} ({}): {what}; leave --l-max out to cover it",
            desc.name,
            num(l_max),
            num(thickest)
        )
    })
}

/// Options of the table methods (ignored by the methods that have no tables).
#[derive(Args, Clone, Debug)]
pub struct TableArgs {
    /// Largest thickness the tables cover, in world units [default: `render`, the mesh's
    /// thickest cell; `integrate`, the thickest input segment (at least 1); otherwise 1].
    /// Thicker fragments fall outside the fit: `poly*` extrapolates its colour polynomial,
    /// `preint3d` composes them from thinner parts.
    #[arg(long, allow_hyphen_values = true, value_name = "L")]
    pub l_max: Option<f64>,
    /// Texels per scalar axis of the 2D tables and of the 3D table's scalar axes.
    #[arg(long, allow_hyphen_values = true, default_value_t = TableSpec::default().n_scalar, value_name = "N", value_parser = crate::options::parse_count::<usize>)]
    pub table_size: usize,
    /// Thickness slices of the 3D pre-integration table.
    #[arg(long, allow_hyphen_values = true, default_value_t = TableSpec::default().n_thickness, value_name = "N", value_parser = crate::options::parse_count::<usize>)]
    pub l_slices: usize,
    /// Thickness axis of the 3D table: linear | log.
    #[arg(long, default_value = "linear", value_parser = parse_enum::<LAxis>)]
    pub l_axis: LAxis,
    /// How table entries are computed: direct | incremental | doubling | hw-u8 | hw-u12 |
    /// gpu (the doubling build on the GPU; `ptbench render --device gpu` only).
    #[arg(long, default_value = "direct", value_parser = parse_enum::<Build>)]
    pub build: Build,
    /// Blending operations per thickness slice in the hw-* builds.
    #[arg(long, allow_hyphen_values = true, default_value_t = TableSpec::default().blend_steps, value_name = "N", value_parser = crate::options::parse_count::<usize>)]
    pub blend_steps: usize,
    /// Store polynomial coefficients without the per-order scale and bias (to measure what
    /// normalisation buys at limited precision).
    #[arg(long)]
    pub no_normalize: bool,
    /// Texels of `stein`'s 1D table of the TF, a power of two in 16..=65536 (fewer: an
    /// L1-resident table, the TF's spikes narrower than a few texels clipped).
    #[arg(long, allow_hyphen_values = true, default_value_t = TableSpec::default().stein_texels, value_name = "N", value_parser = crate::options::parse_count::<usize>)]
    pub stein_texels: usize,
    /// How `stein` reads its 1D table: linear | nearest (the texel nearest each end, as a
    /// NEAREST sampler: one read an end, no interpolation).
    #[arg(long, default_value = "linear", value_parser = parse_enum::<SteinFilter>)]
    pub stein_filter: SteinFilter,
}

impl TableArgs {
    /// `--l-max` where it was given, else [`TableSpec::default`]'s (1). Commands with a
    /// scene choose their own default instead where it is `None` (`render`: the mesh's
    /// thickest cell).
    pub fn l_max_or_default(&self) -> f64 {
        self.l_max.unwrap_or(TableSpec::default().l_max)
    }

    /// The table options as a command line repeats them: `--l-max` always (`integrate`
    /// would otherwise build its tables to the thickest input), the others where they are
    /// not the default (`--l-max 1.0 --table-size 16 --l-slices 4`).
    pub fn flags(&self) -> String {
        let d = TableSpec::default();
        let mut f = vec![format!("--l-max {:?}", self.l_max_or_default())];
        let mut opt = |differs: bool, s: String| {
            if differs {
                f.push(s);
            }
        };
        opt(
            self.table_size != d.n_scalar,
            format!("--table-size {}", self.table_size),
        );
        opt(
            self.l_slices != d.n_thickness,
            format!("--l-slices {}", self.l_slices),
        );
        opt(
            self.l_axis != d.l_axis,
            format!("--l-axis {}", self.l_axis.name()),
        );
        opt(
            self.build != d.build,
            format!("--build {}", self.build.name()),
        );
        opt(
            self.blend_steps != d.blend_steps,
            format!("--blend-steps {}", self.blend_steps),
        );
        opt(self.no_normalize, "--no-normalize".into());
        opt(
            self.stein_texels != d.stein_texels,
            format!("--stein-texels {}", self.stein_texels),
        );
        opt(
            self.stein_filter != d.stein_filter,
            format!("--stein-filter {}", self.stein_filter.name()),
        );
        f.join(" ")
    }

    /// The spec for one fit and precision, after checking the options are sane.
    pub fn spec(&self, fit: Fit, precision: Precision) -> anyhow::Result<TableSpec> {
        let l_max = self.l_max_or_default();
        anyhow::ensure!(
            l_max.is_finite() && l_max > 0.0,
            "--l-max {} must be a positive finite thickness in world units",
            num(l_max)
        );
        anyhow::ensure!(
            (2..=4096).contains(&self.table_size),
            "--table-size {} is out of range; use 2..=4096 texels per axis",
            self.table_size
        );
        anyhow::ensure!(
            (2..=4096).contains(&self.l_slices),
            "--l-slices {} is out of range; use 2..=4096 slices",
            self.l_slices
        );
        let max = fits::tables::slices::MAX_BLEND_STEPS;
        anyhow::ensure!(
            (1..=max).contains(&self.blend_steps),
            "--blend-steps {} is out of range; use 1..={max} (the table build's limit)",
            self.blend_steps
        );
        if let Some(why) = fits::stein::stein_texels_problem(self.stein_texels) {
            anyhow::bail!("--stein-texels {why}");
        }
        Ok(TableSpec {
            n_scalar: self.table_size,
            n_thickness: self.l_slices,
            l_max,
            fit,
            precision,
            build: self.build,
            l_axis: self.l_axis,
            blend_steps: self.blend_steps,
            normalize: !self.no_normalize,
            stein_texels: self.stein_texels,
            stein_filter: self.stein_filter,
        })
    }
}

/// The options of `stein`'s 1D table that `spec` sets to other than the default, as
/// written on the command line (`--stein-texels 512`, `--stein-filter nearest`).
pub fn stein_table_options(spec: &TableSpec) -> Vec<String> {
    let d = TableSpec::default();
    [
        (spec.stein_texels != d.stein_texels)
            .then(|| format!("--stein-texels {}", spec.stein_texels)),
        (spec.stein_filter != d.stein_filter)
            .then(|| format!("--stein-filter {}", spec.stein_filter.name())),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// A count option's value (`--segments`, `--samples`, `--table-size`, …): a whole number,
/// written plainly (`100000000`, `100_000_000`) or in exponent notation where that is a
/// whole number (`1e8`, `2.5e6`; the default of `stress --segments` is 1e8, and users write
/// it so). A negative, fractional or non-numeric value is refused with an example; each
/// command then checks its own range.
pub fn parse_count<T: TryFrom<u64>>(s: &str) -> Result<T, String> {
    let t = s.trim().replace('_', "");
    let n = match t.parse::<u64>() {
        Ok(n) => Some(n),
        Err(_) => t
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0 && v.fract() == 0.0 && *v <= u64::MAX as f64)
            .map(|v| v as u64),
    };
    // A whole number past u64 (`--segments 1e300`) was "not a count; give a whole number".
    let too_large = || format!("'{s}' is too large a count; give a whole number below 1.8e19");
    if n.is_none()
        && t.parse::<f64>()
            // 1e400 reads as inf, and is too large; the word inf is no count.
            .is_ok_and(|v| v > u64::MAX as f64 && t.chars().any(|c| c.is_ascii_digit()))
    {
        return Err(too_large());
    }
    let n = n.ok_or_else(|| {
        format!("'{s}' is not a count; give a whole number ≥ 0, e.g. 1000000 or 1e6")
    })?;
    T::try_from(n).map_err(|_| format!("'{s}' is too large a count"))
}

/// Refuses a comma-separated option (`option`) that lists a value twice: `segments
/// --methods stein,stein` measured stein twice and wrote each of its rows twice, and
/// `stress --methods stein,stein` ran and reported it twice (`integrate` refused it already).
pub fn check_no_repeats<T: PartialEq>(
    option: &str,
    values: &[T],
    name: impl Fn(&T) -> String,
) -> anyhow::Result<()> {
    for (i, v) in values.iter().enumerate() {
        anyhow::ensure!(
            !values[..i].contains(v),
            "{option} lists '{}' twice; give each value once",
            name(v)
        );
    }
    Ok(())
}

/// `--timing N`'s value: a frame count 1..=1000, refused with that range named (a negative,
/// zero, fractional or exponent-written count included: `-1` and `1e9` are values here, not
/// "unexpected arguments" or "invalid digits").
pub fn parse_frames(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=1000).contains(&n) => Ok(n),
        _ => Err(format!("{s} frames: give a whole number 1..=1000")),
    }
}

/// clap value parser for the option enums of `fits` (their `FromStr` lists the names).
pub fn parse_enum<T: std::str::FromStr<Err = String>>(s: &str) -> Result<T, String> {
    s.parse()
}

/// The label that names one configuration of a method in CSV rows, plots and file names:
/// `poly2-slice-f32`, `preint3d-u8-hw-u8`, `stein` (SPEC/STYLE: competing implementations
/// share a stem).
pub fn label(desc: &fits::MethodDesc, spec: &TableSpec) -> String {
    let mut s = desc.name.to_string();
    if desc.uses_fit() {
        s.push('-');
        s.push_str(spec.fit.name());
    }
    if desc.uses_tables() {
        s.push('-');
        s.push_str(spec.precision.name());
    }
    if desc.uses_build() && spec.build != Build::Direct {
        s.push('-');
        s.push_str(spec.build.name());
    }
    if matches!(desc.kind, fits::MethodKind::Stein) && spec.stein_filter != SteinFilter::Linear {
        s.push('-');
        s.push_str(spec.stein_filter.name());
    }
    s
}
