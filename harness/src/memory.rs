//! Memory checked before allocating (issue 9, defect 2): `--size 32768x32768` and
//! `--table-size 1024 --l-slices 1024` passed their range checks and then aborted
//! allocating 17 and 34 GB. Every large allocation is estimated first and refused, naming
//! the bytes, when it exceeds the budget: `--max-memory`, else `$PTBENCH_MAX_MEMORY`, else
//! the available memory (`MemAvailable` of `/proc/meminfo`; no check where that is
//! unknown).

use anyhow::bail;
use fits::{MethodDesc, MethodKind, TableSpec};

/// `--max-memory`, for commands that allocate images or tables.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct MemoryArgs {
    /// Memory budget for images and tables, in bytes (suffixes K, M, G, T: powers of 1024);
    /// default `$PTBENCH_MAX_MEMORY`, else the available memory.
    #[arg(long, value_name = "BYTES", value_parser = parse_bytes, allow_hyphen_values = true)]
    pub max_memory: Option<u64>,
}

/// The environment variable that sets the default budget.
pub const MAX_MEMORY_ENV: &str = "PTBENCH_MAX_MEMORY";

/// Parses `123`, `1.5e9`, `512M`, `8G`.
pub fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, mul) = match t.char_indices().last() {
        Some((i, c)) if c.is_ascii_alphabetic() => {
            let m = match c.to_ascii_uppercase() {
                'K' => 1u64 << 10,
                'M' => 1 << 20,
                'G' => 1 << 30,
                'T' => 1 << 40,
                _ => {
                    return Err(format!(
                        "'{s}': unknown size suffix '{c}'; use K, M, G or T"
                    ));
                }
            };
            (&t[..i], m)
        }
        _ => (t, 1),
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("'{s}' is not a size in bytes; write e.g. 8G or 500000000"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("memory budget '{s}' must be a positive size"));
    }
    Ok((v * mul as f64).min(u64::MAX as f64) as u64)
}

impl MemoryArgs {
    /// The budget in bytes, or `None` where none is set and the available memory is unknown.
    pub fn budget(&self) -> anyhow::Result<Option<u64>> {
        if let Some(b) = self.max_memory {
            return Ok(Some(b));
        }
        if let Ok(v) = std::env::var(MAX_MEMORY_ENV) {
            return parse_bytes(&v)
                .map(Some)
                .map_err(|e| anyhow::anyhow!("${MAX_MEMORY_ENV}: {e}"));
        }
        Ok(available_bytes())
    }
}

/// `MemAvailable` of `/proc/meminfo`, in bytes.
pub fn available_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

fn gib(b: u128) -> String {
    format!("{:.2} GiB", b as f64 / (1u64 << 30) as f64)
}

/// Refuses `bytes` for `what` above `budget` (`None`: no check), naming both and the fix.
pub fn check(what: &str, bytes: u128, budget: Option<u64>) -> anyhow::Result<()> {
    if let Some(b) = budget
        && bytes > b as u128
    {
        bail!(
            "{what} would take about {bytes} bytes ({}), more than the memory budget of {b} bytes ({}); \
             choose smaller sizes, or raise the budget with --max-memory (or ${MAX_MEMORY_ENV})",
            gib(bytes),
            gib(b as u128)
        );
    }
    Ok(())
}

/// Bytes an image of `w × h` pixels takes while rendered and written: RGBA f32 and
/// coverage (20 B/px), the renderer's working copy and the written channels (another
/// 20 B/px each).
pub fn image_bytes(w: u32, h: u32) -> u128 {
    w as u128 * h as u128 * 60
}

/// Bytes that reading an OpenEXR image of `w × h` pixels and `channels` channels takes:
/// the decoded channels (up to 4 B a sample), the four channels copied out (16 B/px), the
/// RGBA pixels (16 B/px) and the coverage (4 B/px).
pub fn exr_read_bytes(w: usize, h: usize, channels: usize) -> u128 {
    w as u128 * h as u128 * (channels as u128 * 4 + 36)
}

/// [`check`] of reading the OpenEXR images `paths` (held at once) under `budget`, from their
/// headers, before a pixel is read, with `extra_per_px` bytes a pixel of the largest for the
/// work that follows (a comparison's errors and diff image): `compare` of an image whose
/// header declared 100000 × 100000 pixels went straight to allocating hundreds of GB.
/// Returns each image's `(w, h)`.
pub fn check_exr_reads(
    paths: &[&std::path::Path],
    extra_per_px: u128,
    budget: Option<u64>,
) -> anyhow::Result<Vec<(usize, usize)>> {
    let mut total = 0u128;
    let mut largest = 0u128;
    let mut sizes = Vec::new();
    let mut what = Vec::new();
    for p in paths {
        let (w, h, c) = renderers::image::Image::exr_extent(p)?;
        let bytes = exr_read_bytes(w, h, c);
        if let Some(b) = budget
            && bytes > b as u128
        {
            bail!(
                "{}: its header declares {w}x{h} pixels of {c} channels, which would take about \
                 {bytes} bytes ({}) to read, more than the memory budget of {b} bytes ({}); give \
                 an image that `ptbench render` or `ptbench reference` wrote, or raise the \
                 budget with --max-memory (or ${MAX_MEMORY_ENV})",
                p.display(),
                gib(bytes),
                gib(b as u128)
            );
        }
        total += bytes;
        largest = largest.max(w as u128 * h as u128);
        sizes.push((w, h));
        what.push(format!("{} ({w}x{h})", p.display()));
    }
    check(
        &format!("reading {}", what.join(" and ")),
        total + largest * extra_per_px,
        budget,
    )?;
    Ok(sizes)
}

/// Bytes the tables of `desc` under `spec` take while built: the host texels (f32 RGBA)
/// and the f64 thickness slices of the build, beside the stored texture.
pub fn table_bytes(desc: &MethodDesc, spec: &TableSpec) -> u128 {
    let n2 = spec.n_scalar as u128 * spec.n_scalar as u128;
    let texture = desc.memory_bytes(spec) as u128;
    let build = match desc.kind {
        // f32 texels + f64 RGBA slices (32 B per texel and slice).
        MethodKind::Preint3d => n2 * spec.n_thickness as u128 * (16 + 32),
        // Up to `order` slices of f64 RGBA, f64 coefficients and f32 texels per order.
        MethodKind::Poly(o) => {
            let k1 = o as u128 + 1;
            n2 * (o as u128 * 32 + k1 * 24 + k1 * 16)
        }
        _ => 0,
    };
    texture + build
}

/// [`check`] of the tables of method `name` under `spec`.
pub fn check_table(name: &str, spec: &TableSpec, budget: Option<u64>) -> anyhow::Result<()> {
    let desc = fits::method_desc(name)?;
    check(
        &format!(
            "the {name} tables ({}² scalar texels, {} slices)",
            spec.n_scalar, spec.n_thickness
        ),
        table_bytes(desc, spec),
        budget,
    )
}
