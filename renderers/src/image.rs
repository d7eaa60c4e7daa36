//! Images: premultiplied RGBA f32 in memory (row 0 at the top), OpenEXR for exact values
//! (the `exr` crate; channels `R, G, B, A` and optionally `coverage`), PNG over a background
//! colour for viewing, a false-colour difference image, and the error metrics of issue 4.

use std::path::{Path, PathBuf};

/// A premultiplied RGBA f32 image with an optional coverage mask.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixels, row-major, row 0 at the top.
    pub data: Vec<[f32; 4]>,
    /// 1 where the pixel's ray meets the mesh (when known).
    pub coverage: Option<Vec<f32>>,
}

/// Image I/O errors.
#[derive(thiserror::Error, Debug)]
#[non_exhaustive]
pub enum ImageError {
    /// The EXR file could not be read or written.
    #[error("{path}: {msg}")]
    Exr {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
    /// The PNG could not be written.
    #[error("{path}: cannot write PNG: {msg}")]
    Png {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        msg: String,
    },
    /// Two images of different sizes were compared.
    #[error(
        "image sizes differ: {a} is {aw}x{ah}, {b} is {bw}x{bh}; render both at the same --size"
    )]
    SizeMismatch {
        /// First image name.
        a: String,
        /// Its width.
        aw: usize,
        /// Its height.
        ah: usize,
        /// Second image name.
        b: String,
        /// Its width.
        bw: usize,
        /// Its height.
        bh: usize,
    },
}

impl Image {
    /// A transparent image.
    pub fn new(width: usize, height: usize) -> Self {
        Image {
            width,
            height,
            data: vec![[0.0; 4]; width * height],
            coverage: None,
        }
    }

    /// Pixel `(i, j)`.
    pub fn at(&self, i: usize, j: usize) -> [f32; 4] {
        self.data[j * self.width + i]
    }

    /// Writes OpenEXR (f32 channels R, G, B, A, and coverage when present). `comment` goes
    /// into the header (camera, method, command) so the image says how it was made.
    pub fn write_exr(&self, path: &Path, comment: &str) -> Result<(), ImageError> {
        use exr::prelude::*;
        let ch = |c: usize| FlatSamples::F32(self.data.iter().map(|p| p[c]).collect());
        let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
        list.push(AnyChannel::new("R", ch(0)));
        list.push(AnyChannel::new("G", ch(1)));
        list.push(AnyChannel::new("B", ch(2)));
        list.push(AnyChannel::new("A", ch(3)));
        if let Some(c) = &self.coverage {
            list.push(AnyChannel::new("coverage", FlatSamples::F32(c.clone())));
        }
        let mut layer = Layer::new(
            (self.width, self.height),
            LayerAttributes::named("rgba"),
            Encoding::FAST_LOSSLESS,
            AnyChannels::sort(list),
        );
        layer.attributes.comments = Some(Text::new_or_panic(sanitize_text(comment)));
        let image = Image::from_layer(layer);
        crate::output::write_file(path, |w| Ok(image.write().to_buffered(w)?)).map_err(|e| {
            ImageError::Exr {
                path: path.to_path_buf(),
                msg: format!("cannot write OpenEXR: {}", e.msg),
            }
        })
    }

    /// The header comment of an OpenEXR file (what [`Image::write_exr`] stored: how the
    /// image was made), `None` where it has none.
    pub fn read_exr_comment(path: &Path) -> Result<Option<String>, ImageError> {
        let meta = exr_meta(path, "cannot read the OpenEXR header")?;
        Ok(meta
            .headers
            .first()
            .and_then(|h| h.own_attributes.comments.as_ref())
            .map(|t| t.to_string()))
    }

    /// The size an OpenEXR file declares in its header, read without its pixels: the width,
    /// height and channel count of its largest part (what [`Image::read_exr`] would
    /// allocate), so that a caller can check it against a memory budget first.
    pub fn exr_extent(path: &Path) -> Result<(usize, usize, usize), ImageError> {
        let meta = exr_meta(path, "cannot read OpenEXR")?;
        Ok(meta
            .headers
            .iter()
            .map(|h| (h.layer_size.x(), h.layer_size.y(), h.channels.list.len()))
            .max_by_key(|&(w, h, c)| w as u128 * h as u128 * c.max(1) as u128)
            .unwrap_or((0, 0, 0)))
    }

    /// Reads an OpenEXR file with channels R, G, B, A (and coverage, if present).
    pub fn read_exr(path: &Path) -> Result<Image, ImageError> {
        let err = |msg: String| ImageError::Exr {
            path: path.to_path_buf(),
            msg,
        };
        let img = exr::prelude::read_first_flat_layer_from_file(path)
            .map_err(|e| err(format!("cannot read OpenEXR: {e}{}", not_exr_hint(path))))?;
        let layer = img.layer_data;
        let (w, h) = (layer.size.x(), layer.size.y());
        let get = |name: &str| {
            layer
                .channel_data
                .list
                .iter()
                .find(|c| c.name.to_string() == name)
                .map(|c| c.sample_data.values_as_f32().collect::<Vec<f32>>())
        };
        let mut chans = Vec::new();
        for n in ["R", "G", "B", "A"] {
            chans.push(get(n).ok_or_else(|| {
                err(format!(
                    "no channel '{n}'; expected premultiplied R, G, B, A"
                ))
            })?);
        }
        let data = (0..w * h)
            .map(|k| [chans[0][k], chans[1][k], chans[2][k], chans[3][k]])
            .collect();
        Ok(Image {
            width: w,
            height: h,
            data,
            coverage: get("coverage"),
        })
    }

    /// Writes an 8-bit PNG of the image composited over `background` (linear values,
    /// clamped to [0, 1]).
    pub fn write_png(&self, path: &Path, background: [f32; 3]) -> Result<(), ImageError> {
        let bytes: Vec<u8> = self
            .data
            .iter()
            .flat_map(|p| {
                let t = 1.0 - p[3];
                [
                    p[0] + t * background[0],
                    p[1] + t * background[1],
                    p[2] + t * background[2],
                ]
            })
            .map(to_u8)
            .collect();
        write_png_rgb(path, self.width, self.height, &bytes)
    }
}

fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// `s` in the ASCII an OpenEXR text attribute holds: a character beyond it, or a control
/// character, written as `\u{…}` (they were dropped: `--out ünï.exr` was recorded as
/// `--out n.exr`, a command that made another file).
fn sanitize_text(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_ascii() && !c.is_ascii_control() {
            out.push(c);
        } else {
            out.push_str(&format!("\\u{{{:x}}}", c as u32));
        }
    }
    out
}

/// Writes an RGB8 PNG.
pub fn write_png_rgb(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[u8],
) -> Result<(), ImageError> {
    let err = |msg: String| ImageError::Png {
        path: path.to_path_buf(),
        msg,
    };
    crate::output::write_file(path, |f| {
        let mut enc = png::Encoder::new(f, width as u32, height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
        w.finish()?;
        Ok(())
    })
    .map_err(|e| err(e.msg))
}

/// Error metrics of one image against a reference, on premultiplied RGBA in [0, 1], pooled
/// over the four channels of the covered pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageMetrics {
    /// Root mean square error.
    pub rmse: f64,
    /// Mean absolute error.
    pub mean_abs: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// 99th percentile of the absolute error.
    pub p99_abs: f64,
    /// Peak signal-to-noise ratio, dB (peak 1); infinite for identical images.
    pub psnr: f64,
    /// Pixels compared: covered in either image (coverage channel, or α > 0).
    pub covered_pixels: usize,
}

impl ImageMetrics {
    /// The CSV header of [`ImageMetrics::csv_row`].
    pub const CSV_HEADER: &'static str = "rmse,mean_abs,max_abs,p99_abs,psnr,covered_pixels";

    /// One CSV row (full f64 round-trip precision).
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{},{},{},{}",
            self.rmse, self.mean_abs, self.max_abs, self.p99_abs, self.psnr, self.covered_pixels
        )
    }
}

fn covered(img: &Image, k: usize) -> bool {
    match &img.coverage {
        Some(c) => c[k] > 0.0,
        None => img.data[k][3] > 0.0,
    }
}

/// `[rmse, mean, p99, max]` of absolute errors (sorted in place; p99 is the smallest value
/// with at least 99 % of the errors at or below it). NaN for an empty slice. Shared by the
/// image metrics and the segment sweep, so both report the same statistics.
pub fn error_stats(e: &mut [f64]) -> [f64; 4] {
    if e.is_empty() {
        return [f64::NAN; 4];
    }
    let n = e.len() as f64;
    let rmse = (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    let mean = e.iter().sum::<f64>() / n;
    e.sort_by(f64::total_cmp);
    let p99 = e[((n * 0.99).ceil() as usize).clamp(1, e.len()) - 1];
    [rmse, mean, p99, e[e.len() - 1]]
}

/// Compares `a` with the reference `b` over the pixels covered in either; `mask`, when
/// given, excludes the pixels where it is false (e.g. pixel centres on projected edges).
pub fn compare(
    a: &Image,
    b: &Image,
    names: (&str, &str),
    mask: Option<&[bool]>,
) -> Result<ImageMetrics, ImageError> {
    if a.width != b.width || a.height != b.height {
        return Err(ImageError::SizeMismatch {
            a: names.0.into(),
            aw: a.width,
            ah: a.height,
            b: names.1.into(),
            bw: b.width,
            bh: b.height,
        });
    }
    let mut e: Vec<f64> = Vec::new();
    let mut n = 0usize;
    for k in 0..a.data.len() {
        if !(covered(a, k) || covered(b, k)) || mask.is_some_and(|m| !m[k]) {
            continue;
        }
        n += 1;
        for c in 0..4 {
            let d = (a.data[k][c] as f64 - b.data[k][c] as f64).abs();
            e.push(if d.is_finite() { d } else { 1.0 });
        }
    }
    if e.is_empty() {
        return Ok(ImageMetrics {
            rmse: 0.0,
            mean_abs: 0.0,
            max_abs: 0.0,
            p99_abs: 0.0,
            psnr: f64::INFINITY,
            covered_pixels: 0,
        });
    }
    let [rmse, mean_abs, p99_abs, max_abs] = error_stats(&mut e);
    let mse = rmse * rmse;
    let psnr = if mse > 0.0 {
        -10.0 * mse.log10()
    } else {
        f64::INFINITY
    };
    Ok(ImageMetrics {
        rmse,
        mean_abs,
        max_abs,
        p99_abs,
        psnr,
        covered_pixels: n,
    })
}

/// A false-colour image of the largest per-channel difference of `a` and `b`: black where
/// equal, then blue → green → yellow → red over log10 of the error from 1e-7 to 1 (white
/// for non-finite).
pub fn diff_image(a: &Image, b: &Image) -> Vec<u8> {
    let mut out = Vec::with_capacity(a.data.len() * 3);
    for (p, q) in a.data.iter().zip(&b.data) {
        let d = (0..4).map(|c| (p[c] - q[c]).abs()).fold(0.0f32, f32::max);
        let rgb = if !d.is_finite() {
            [255, 255, 255]
        } else if d == 0.0 {
            [0, 0, 0]
        } else {
            let t = ((d.log10() + 7.0) / 7.0).clamp(0.0, 1.0);
            ramp(t)
        };
        out.extend_from_slice(&rgb);
    }
    out
}

/// Blue → cyan → green → yellow → red.
fn ramp(t: f32) -> [u8; 3] {
    let stops = [
        [0.0, 0.0, 0.6],
        [0.0, 0.8, 0.9],
        [0.1, 0.8, 0.1],
        [1.0, 0.9, 0.0],
        [1.0, 0.0, 0.0],
    ];
    let x = t * 4.0;
    let i = (x as usize).min(3);
    let f = x - i as f32;
    let c = |k: usize| to_u8(stops[i][k] + (stops[i + 1][k] - stops[i][k]) * f);
    [c(0), c(1), c(2)]
}

/// Pixels where `a` and `b` differ by more than `threshold` in any channel (e.g. 1/255: a
/// visible change between two visibility orders).
pub fn pixels_differing(a: &Image, b: &Image, threshold: f32) -> usize {
    a.data
        .iter()
        .zip(&b.data)
        .filter(|(p, q)| {
            p.iter()
                .zip(q.iter())
                .any(|(x, y)| (x - y).abs() > threshold)
        })
        .count()
}

/// How two images differ in their bits (what the metrics cannot show: −0 against +0).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BitDiff {
    /// Pixels whose colour differs in any bit.
    pub pixels: usize,
    /// Of those, pixels that differ only in the sign of zero channels.
    pub signed_zero_only: usize,
    /// Pixels whose coverage differs in any bit (or that only one image has).
    pub coverage: usize,
}

impl BitDiff {
    /// The bit differences of two images of the same size.
    pub fn of(a: &Image, b: &Image) -> BitDiff {
        let mut d = BitDiff::default();
        for (p, q) in a.data.iter().zip(&b.data) {
            if p.map(f32::to_bits) != q.map(f32::to_bits) {
                d.pixels += 1;
                d.signed_zero_only += (p == q) as usize;
            }
        }
        let (ca, cb) = (a.coverage.as_deref(), b.coverage.as_deref());
        d.coverage = match (ca, cb) {
            (Some(x), Some(y)) => x
                .iter()
                .zip(y)
                .filter(|(u, v)| u.to_bits() != v.to_bits())
                .count(),
            (None, None) => 0,
            (Some(x), None) | (None, Some(x)) => x.len(),
        };
        d
    }

    /// One line for people: identical, or how many pixels differ.
    pub fn describe(&self) -> String {
        if *self == BitDiff::default() {
            return "bits: identical (colour and coverage)".to_string();
        }
        format!(
            "bits: {} pixels differ in colour ({} of them only in the sign of a zero), {} in \
             coverage",
            self.pixels, self.signed_zero_only, self.coverage
        )
    }
}

/// Pixels covered in one image and not in the other (coverage channel, or α > 0).
pub fn coverage_mismatch(a: &Image, b: &Image) -> usize {
    (0..a.data.len().min(b.data.len()))
        .filter(|&k| covered(a, k) != covered(b, k))
        .count()
}

/// The header of the OpenEXR file `path` (no pixels read); an error says `what` failed.
fn exr_meta(path: &Path, what: &str) -> Result<exr::meta::MetaData, ImageError> {
    exr::meta::MetaData::read_from_file(path, false).map_err(|e| ImageError::Exr {
        path: path.to_path_buf(),
        msg: format!("{what}: {e}{}", not_exr_hint(path)),
    })
}

/// What a file that is not OpenEXR is, where its first bytes say (`compare a.exr b.png`
/// said only "file identifier missing"), with the fix; empty for an OpenEXR file or one
/// that cannot be read.
fn not_exr_hint(path: &Path) -> String {
    use std::io::Read;
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .unwrap_or(0);
    let head = &head[..n];
    if n == 0 || head.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        return String::new();
    }
    let kind = if head.starts_with(b"\x89PNG") {
        "a PNG image"
    } else if head.starts_with(&[0xff, 0xd8, 0xff]) {
        "a JPEG image"
    } else if head.starts_with(b"II*\0") || head.starts_with(b"MM\0*") {
        "a TIFF image"
    } else {
        "not an OpenEXR file"
    };
    format!(
        " ({kind}: give the OpenEXR image that `ptbench render` or `ptbench reference` wrote \
         with --out; their --png is for viewing)"
    )
}
