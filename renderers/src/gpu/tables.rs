//! The methods' tables as textures of the `--precision` format (f32 → Rgba32Float, f16 →
//! Rgba16Float, u16 → Rgba16Unorm, u12 → Rgba16Unorm holding `q·16` for the 12-bit value
//! `q`, u8 → Rgba8Unorm), in the CPU tables' own texel layout, with the uniform parameters
//! each method shader reads. The shaders fetch texels with `textureLoad` and filter with
//! the CPU's own coordinates and weights (`shaders/*.wgsl`), so at every format the GPU
//! lookup is the CPU lookup, up to f32 rounding order.

use bytemuck::{Pod, Zeroable};
use fits::tables::precision::{ScaleBias, unorm_levels};
use fits::{LAxis, Method, Precision};

use super::GpuError;
use super::device::Gpu;
use super::uploads::{Uploads, cached_buffer, content_hash};

/// Which method shader a pipeline uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ShaderKind {
    /// `stein.wgsl`, filtered in the shader with the CPU's fraction.
    Stein,
    /// `stein.wgsl` with the 1D table (an `n × 1` 2D texture) filtered by the sampler.
    SteinHw,
    /// `stein.wgsl` reading the nearest texel (`--stein-filter nearest`; under either
    /// `--gpu-filter`: a nearest read has nothing to filter).
    SteinNearest,
    /// `poly.wgsl` (any order), filtered in the shader with the CPU's weights.
    Poly,
    /// `poly.wgsl` filtered by the sampler (hardware linear filtering).
    PolyHw,
    /// `preint3d.wgsl`, filtered in the shader with the CPU's fractions.
    Preint3d,
    /// `preint3d.wgsl` filtered by the sampler (hardware trilinear filtering).
    Preint3dHw,
    /// `constant.wgsl` (the speed of light; also bound by vertex-linear).
    Constant,
    /// `analytic.wgsl` (f32 closed form / quadrature, the TF's cells in storage buffers).
    Analytic,
    /// `partial.wgsl` (analytic's split, Ψ from the TF-independent table texture),
    /// filtered in the shader with the CPU's weights.
    Partial,
    /// `partial.wgsl` with the Ψ table filtered by the sampler (hardware bilinear
    /// filtering).
    PartialHw,
}

impl ShaderKind {
    /// The method's WGSL.
    pub fn source(self) -> &'static str {
        match self {
            ShaderKind::Stein | ShaderKind::SteinHw | ShaderKind::SteinNearest => {
                include_str!("shaders/stein.wgsl")
            }
            ShaderKind::Poly | ShaderKind::PolyHw => include_str!("shaders/poly.wgsl"),
            ShaderKind::Preint3d | ShaderKind::Preint3dHw => {
                include_str!("shaders/preint3d.wgsl")
            }
            ShaderKind::Constant => include_str!("shaders/constant.wgsl"),
            ShaderKind::Analytic => include_str!("shaders/analytic.wgsl"),
            ShaderKind::Partial | ShaderKind::PartialHw => include_str!("shaders/partial.wgsl"),
        }
    }

    /// WGSL appended after the method's: the cut at the domain's ends (`outside.wgsl`) for
    /// the table methods, which name their lookup `integrate_inside`; the split into pieces
    /// and their composition (`pieces.wgsl`) for `analytic` and `partial`, which define the
    /// per-piece weights.
    pub fn epilogue(self) -> &'static str {
        match self {
            ShaderKind::Poly
            | ShaderKind::PolyHw
            | ShaderKind::Preint3d
            | ShaderKind::Preint3dHw => include_str!("shaders/outside.wgsl"),
            ShaderKind::Analytic | ShaderKind::Partial | ShaderKind::PartialHw => {
                include_str!("shaders/pieces.wgsl")
            }
            _ => "",
        }
    }

    /// Constants the method's WGSL expects to be prepended (the analytic quadrature rule,
    /// from its CPU twin).
    pub fn prelude(self) -> String {
        match self {
            ShaderKind::Analytic => {
                let (u, w) = fits::tables::fit::gauss_legendre01(super::analytic::GL_NODES);
                let list = |v: &[f64]| {
                    v.iter()
                        .map(|&x| format!("{:e}", x as f32))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                format!(
                    "const QUADRATURE_DEPTH: f32 = {:e};\nconst GL_U = array<f32, {n}>({});\nconst GL_W = array<f32, {n}>({});\n",
                    super::analytic::QUADRATURE_DEPTH,
                    list(&u),
                    list(&w),
                    n = super::analytic::GL_NODES,
                )
            }
            ShaderKind::Stein => include_str!("shaders/stein_fetch_shader.wgsl").into(),
            ShaderKind::SteinHw => include_str!("shaders/stein_fetch_hardware.wgsl").into(),
            ShaderKind::SteinNearest => include_str!("shaders/stein_fetch_nearest.wgsl").into(),
            ShaderKind::Poly => include_str!("shaders/poly_fetch_shader.wgsl").into(),
            ShaderKind::PolyHw => include_str!("shaders/poly_fetch_hardware.wgsl").into(),
            ShaderKind::Preint3d => include_str!("shaders/preint3d_fetch_shader.wgsl").into(),
            ShaderKind::Preint3dHw => include_str!("shaders/preint3d_fetch_hardware.wgsl").into(),
            ShaderKind::Partial => include_str!("shaders/partial_fetch_shader.wgsl").into(),
            ShaderKind::PartialHw => include_str!("shaders/partial_fetch_hardware.wgsl").into(),
            _ => String::new(),
        }
    }

    /// Storage buffers after the uniform at binding 0 (before any texture).
    fn storage_buffers(self) -> u32 {
        match self {
            ShaderKind::Analytic | ShaderKind::Partial | ShaderKind::PartialHw => 2,
            _ => 0,
        }
    }

    /// Texture bindings after the uniform at binding 0.
    fn textures(self) -> &'static [wgpu::TextureViewDimension] {
        use wgpu::TextureViewDimension as D;
        match self {
            ShaderKind::Stein | ShaderKind::SteinNearest => &[D::D1],
            ShaderKind::SteinHw => &[D::D2],
            ShaderKind::Poly => &[D::D2Array, D::D1],
            ShaderKind::PolyHw => &[D::D2Array, D::D2],
            ShaderKind::Preint3d | ShaderKind::Preint3dHw => &[D::D3],
            ShaderKind::Partial | ShaderKind::PartialHw => &[D::D2],
            ShaderKind::Constant | ShaderKind::Analytic => &[],
        }
    }

    /// True for the shaders whose first texture the sampler filters.
    pub fn hardware(self) -> bool {
        matches!(
            self,
            ShaderKind::SteinHw
                | ShaderKind::PolyHw
                | ShaderKind::Preint3dHw
                | ShaderKind::PartialHw
        )
    }

    /// The sampler's binding of a [`ShaderKind::hardware`] shader: after its textures (as
    /// the `*_fetch_hardware.wgsl` declare it).
    fn sampler_binding(self) -> u32 {
        self.storage_buffers() + self.textures().len() as u32 + 1
    }

    /// The bind group layout of group 1.
    pub fn layout(self, device: &wgpu::Device) -> wgpu::BindGroupLayout {
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }];
        for k in 0..self.storage_buffers() {
            entries.push(wgpu::BindGroupLayoutEntry {
                binding: k + 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Storage { read_only: true },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            });
        }
        for (k, &dim) in self.textures().iter().enumerate() {
            entries.push(wgpu::BindGroupLayoutEntry {
                binding: self.storage_buffers() + k as u32 + 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float {
                        // The sampled ones: the first (the table), and `poly*`'s `1 − exp`
                        // table too.
                        filterable: self.hardware() && (k == 0 || self == ShaderKind::PolyHw),
                    },
                    view_dimension: dim,
                    multisampled: false,
                },
                count: None,
            });
        }
        if self.hardware() {
            entries.push(wgpu::BindGroupLayoutEntry {
                binding: self.sampler_binding(),
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            });
        }
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ptbench method"),
            entries: &entries,
        })
    }
}

/// Uniforms of `stein.wgsl`. Must be kept in sync with `SteinParams` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct SteinParams {
    s0: f32,
    inv_ds: f32,
    top: f32,
    n: u32,
}

/// Uniforms of `poly.wgsl`. Must be kept in sync with `PolyParams` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct PolyParams {
    s0: f32,
    inv_ds: f32,
    inv_lmax: f32,
    top: f32,
    n: u32,
    order: u32,
    exp_table: u32,
    decode12: u32,
    exp_inv_dx: f32,
    exp_last: f32,
    exp_len: u32,
    exp_decode12: u32,
    scale: [[f32; 4]; 5],
    bias: [[f32; 4]; 5],
    outside: OutsideParams,
}

/// Uniforms of `preint3d.wgsl`. Must be kept in sync with `PreParams` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct Preint3dParams {
    s_lo: f32,
    inv_ds: f32,
    l_max: f32,
    z_scale: f32,
    inv_knee: f32,
    top_s: f32,
    top_z: f32,
    log_axis: u32,
    n: u32,
    nl: u32,
    decode12: u32,
    max_parts: u32,
    scale: [f32; 4],
    bias: [f32; 4],
    outside: OutsideParams,
}

/// The table's domain and the TF's constant values beyond it, for `outside.wgsl` (the
/// last field of the `poly` and `preint3d` uniforms). Must be kept in sync with
/// `OutsideParams` there; mirrors [`fits::tables::outside::Outside`].
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct OutsideParams {
    lo: f32,
    hi: f32,
    pad: [f32; 2],
    below: [f32; 4],
    above: [f32; 4],
}

impl OutsideParams {
    /// The parameters of `o`.
    pub fn new(o: &fits::tables::outside::Outside) -> Self {
        let ((lo, hi), (below, above)) = (o.domain(), o.ends());
        OutsideParams {
            lo,
            hi,
            pad: [0.0; 2],
            below,
            above,
        }
    }
}

/// Uniforms of `constant.wgsl`. Must be kept in sync with `ConstParams` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct ConstParams {
    /// The constant premultiplied RGBA.
    pub color: [f32; 4],
}

/// Uniforms of `analytic.wgsl`. Must be kept in sync with `AnalyticParams` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct AnalyticParams {
    n_knots: u32,
    pad: [u32; 3],
}

/// Uniforms of `partial.wgsl`. Must be kept in sync with `PartialParams` there.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct PartialParams {
    n_knots: u32,
    n: u32,
    scale: f32,
    decode12: u32,
}

/// A method's resources on the device, each with the hash of the bytes it was made from
/// (so that the next method's upload keeps what is unchanged: [`upload`]).
pub struct GpuTables {
    /// Its shader.
    pub kind: ShaderKind,
    /// Group 1.
    pub bind_group: wgpu::BindGroup,
    /// Bytes of the method's textures and storage buffers on the device.
    pub bytes: u64,
    textures: Vec<(u64, wgpu::Texture)>,
    buffers: Vec<(u64, wgpu::Buffer)>,
    uniform: (u64, wgpu::Buffer),
}

/// The texture format of `p`'s RGBA tables, and whether it needs the 16-bit-norm feature.
pub fn rgba_format(p: Precision) -> wgpu::TextureFormat {
    match p {
        Precision::F32 => wgpu::TextureFormat::Rgba32Float,
        Precision::F16 => wgpu::TextureFormat::Rgba16Float,
        Precision::U16 | Precision::U12 => wgpu::TextureFormat::Rgba16Unorm,
        Precision::U8 => wgpu::TextureFormat::Rgba8Unorm,
    }
}

fn r_format(p: Precision) -> wgpu::TextureFormat {
    match p {
        Precision::F32 => wgpu::TextureFormat::R32Float,
        Precision::F16 => wgpu::TextureFormat::R16Float,
        Precision::U16 | Precision::U12 => wgpu::TextureFormat::R16Unorm,
        Precision::U8 => wgpu::TextureFormat::R8Unorm,
    }
}

/// Encodes dequantised values (each `bias + scale·q` of a representable `q`) as the bytes
/// of a texture of precision `p`: the float formats store the value, the unorm formats the
/// level `round((v − bias)/scale · levels)` (times 16 for u12 in 16-bit storage).
fn encode(values: &[f32], sb: &[ScaleBias], p: Precision, out: &mut Vec<u8>) {
    let c = sb.len();
    match p {
        Precision::F32 => out.extend_from_slice(bytemuck::cast_slice(values)),
        Precision::F16 => {
            for &v in values {
                out.extend_from_slice(&half::f16::from_f32(v).to_bits().to_le_bytes());
            }
        }
        _ => {
            let levels = unorm_levels(p).expect("unorm precision");
            for (k, &v) in values.iter().enumerate() {
                let s = sb[k % c];
                let q = (((v - s.bias) / s.scale).clamp(0.0, 1.0) * levels).round() as u32;
                match p {
                    Precision::U8 => out.push(q as u8),
                    Precision::U12 => out.extend_from_slice(&((q * 16) as u16).to_le_bytes()),
                    _ => out.extend_from_slice(&(q as u16).to_le_bytes()),
                }
            }
        }
    }
}

fn bytes_per_channel(p: Precision) -> u32 {
    fits::methods::precision_bytes(p) as u32
}

/// What [`upload_texture`] needs.
struct TexDesc<'a> {
    what: &'static str,
    dim: wgpu::TextureDimension,
    size: [u32; 3],
    format: wgpu::TextureFormat,
    channels: u32,
    precision: Precision,
    data: &'a [u8],
}

/// The resources of a [`GpuTables`] being made, slot by slot: each is taken from the
/// previous tables of the same shader where its contents are unchanged, else made and
/// uploaded (recorded in `up`).
struct Slots<'a> {
    prev: Option<&'a GpuTables>,
    up: &'a mut Uploads,
    textures: Vec<(u64, wgpu::Texture)>,
    buffers: Vec<(u64, wgpu::Buffer)>,
}

impl Slots<'_> {
    /// The next texture slot.
    fn texture(&mut self, gpu: &Gpu, d: TexDesc) -> Result<(), GpuError> {
        let mut key = Vec::with_capacity(40);
        key.extend_from_slice(d.what.as_bytes());
        key.extend(d.size.iter().flat_map(|v| v.to_le_bytes()));
        key.extend_from_slice(format!("{:?}{:?}", d.dim, d.format).as_bytes());
        let h = content_hash(d.data) ^ content_hash(&key).rotate_left(17);
        let k = self.textures.len();
        if let Some((ph, t)) = self.prev.and_then(|p| p.textures.get(k))
            && *ph == h
        {
            self.textures.push((h, t.clone()));
            return Ok(());
        }
        let t = upload_texture(gpu, &d)?;
        self.up.add(d.what, d.data.len() as u64);
        self.textures.push((h, t));
        Ok(())
    }

    /// The next storage buffer slot.
    fn storage(&mut self, gpu: &Gpu, label: &'static str, contents: &[u8]) {
        let k = self.buffers.len();
        let mut slot = self.prev.and_then(|p| p.buffers.get(k)).cloned();
        let b = cached_buffer(
            &gpu.device,
            &mut slot,
            label,
            contents,
            wgpu::BufferUsages::STORAGE,
            self.up,
        );
        self.buffers.push((slot.expect("filled").0, b));
    }
}

fn upload_texture(gpu: &Gpu, d: &TexDesc) -> Result<wgpu::Texture, GpuError> {
    gpu.check_texture(d.what, d.dim, d.size)?;
    if matches!(d.precision, Precision::U16 | Precision::U12)
        && !gpu
            .features
            .contains(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM)
    {
        return Err(GpuError::MissingFeature {
            adapter: gpu.info.name.clone(),
            feature: "TEXTURE_FORMAT_16BIT_NORM",
            why: "u16 and u12 tables live in 16-bit unorm textures",
        });
    }
    let size = wgpu::Extent3d {
        width: d.size[0],
        height: d.size[1],
        depth_or_array_layers: d.size[2],
    };
    let tex = gpu.device.create_texture(&wgpu::TextureDescriptor {
        label: Some(d.what),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: d.dim,
        format: d.format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let row = d.size[0] * d.channels * bytes_per_channel(d.precision);
    gpu.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &tex,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        d.data,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(row),
            rows_per_image: Some(d.size[1]),
        },
        size,
    );
    Ok(tex)
}

/// Hardware filtering of f32 tables samples Rgba32Float (R32Float for `partial`'s Ψ)
/// textures, filterable only with FLOAT32_FILTERABLE: an error naming it where `p` is f32
/// and the adapter lacks it.
fn require_f32_filtering(gpu: &Gpu, p: Precision) -> Result<(), GpuError> {
    if p == Precision::F32 && !gpu.features.contains(wgpu::Features::FLOAT32_FILTERABLE) {
        return Err(GpuError::MissingFeature {
            adapter: gpu.info.name.clone(),
            feature: "FLOAT32_FILTERABLE",
            why: "hardware filtering of f32 tables samples Rgba32Float textures",
        });
    }
    Ok(())
}

const IDENTITY4: [ScaleBias; 4] = [ScaleBias::IDENTITY; 4];

fn sb_arrays(sb: &[ScaleBias; 4]) -> ([f32; 4], [f32; 4]) {
    (sb.map(|s| s.scale), sb.map(|s| s.bias))
}

/// The TF's knots and cells of `a` as the storage buffers of `pieces.wgsl` (bindings 1
/// and 2); returns their bytes.
fn cell_buffers(gpu: &Gpu, a: &super::analytic::AnalyticF32, sl: &mut Slots) -> u64 {
    // Storage buffers may not be empty; a TF has at least one knot.
    let k: &[u8] = bytemuck::cast_slice(&a.knots);
    let c: &[u8] = bytemuck::cast_slice(&a.cells);
    sl.storage(gpu, TF_KNOTS, k);
    sl.storage(gpu, TF_CELLS, c);
    (k.len() + c.len()) as u64
}

/// Labels of the method resources (as [`Uploads`] records them): the TF's knots and cells
/// of `analytic` and `partial`.
pub const TF_KNOTS: &str = "ptbench TF knots";
/// See [`TF_KNOTS`].
pub const TF_CELLS: &str = "ptbench TF cells";
/// See [`TF_KNOTS`]: the method's uniform parameters.
pub const METHOD_PARAMS: &str = "ptbench method params";

/// The Ψ table is stored without scale and bias (its range is `[0, 1]`, which
/// normalisation maps onto itself): checks that every unorm texel of the CPU's table is a
/// level `q/levels` of the format, so that the texture holds exactly the CPU's values.
fn check_levels(texels: &[f32], p: Precision) -> Result<(), GpuError> {
    let Some(levels) = unorm_levels(p) else {
        return Ok(());
    };
    match texels
        .iter()
        .find(|&&v| ((v * levels).round() / levels) != v)
    {
        Some(v) => Err(GpuError::Internal(format!(
            "the Ψ table's texel {v} is not a {p} level; its quantisation used a scale and bias"
        ))),
        None => Ok(()),
    }
}

/// Uploads the tables of `method` (`None`: the constant/vertex-linear shader with `color`),
/// keeping each resource of `prev` (the tables of the last render with the same shader)
/// whose contents are unchanged: after a TF change only the TF-dependent textures, buffers
/// and uniforms are uploaded (the `partial` Ψ table and the `poly*` `1 − exp` table are
/// not). What is uploaded is recorded in `up`.
pub fn upload(
    gpu: &Gpu,
    layout: &wgpu::BindGroupLayout,
    kind: ShaderKind,
    method: Option<&Method>,
    color: [f32; 4],
    prev: Option<&GpuTables>,
    up: &mut Uploads,
) -> Result<GpuTables, GpuError> {
    let prev = prev.filter(|p| p.kind == kind);
    let mut sl = Slots {
        prev,
        up,
        textures: Vec::new(),
        buffers: Vec::new(),
    };
    let mut bytes = 0u64;
    let uniform: Vec<u8> = match (kind, method) {
        (
            ShaderKind::Stein | ShaderKind::SteinHw | ShaderKind::SteinNearest,
            Some(Method::Stein(m)),
        ) => {
            let texels = m.texels();
            let n = texels.len() as u32;
            let data: &[u8] = bytemuck::cast_slice(&texels);
            bytes += data.len() as u64;
            let hw = kind == ShaderKind::SteinHw;
            if hw {
                require_f32_filtering(gpu, Precision::F32)?;
            }
            sl.texture(
                gpu,
                TexDesc {
                    what: "stein 1D table",
                    dim: if hw {
                        wgpu::TextureDimension::D2
                    } else {
                        wgpu::TextureDimension::D1
                    },
                    size: [n, 1, 1],
                    format: wgpu::TextureFormat::Rgba32Float,
                    channels: 4,
                    precision: Precision::F32,
                    data,
                },
            )?;
            let (s0, inv_ds) = m.axis();
            bytemuck::bytes_of(&SteinParams {
                s0,
                inv_ds,
                top: (n - 1) as f32,
                n,
            })
            .to_vec()
        }
        (ShaderKind::Poly | ShaderKind::PolyHw, Some(Method::Poly(m))) => {
            let p = m.precision();
            if kind == ShaderKind::PolyHw {
                require_f32_filtering(gpu, p)?;
            }
            let (n, order) = (m.n_scalar() as u32, m.order());
            let mut scale = [[1.0f32; 4]; 5];
            let mut bias = [[0.0f32; 4]; 5];
            let mut data = Vec::new();
            let unorm = unorm_levels(p).is_some();
            for unit in 0..=order {
                let c = m.coefficient_scale_bias(order - unit);
                let a = if unit == 0 {
                    m.rho_scale_bias()
                } else {
                    ScaleBias::IDENTITY
                };
                let sb = [c[0], c[1], c[2], a];
                if unorm {
                    (scale[unit], bias[unit]) = sb_arrays(&sb);
                }
                let flat: Vec<f32> = m.texture(unit).into_iter().flatten().collect();
                encode(&flat, if unorm { &sb } else { &IDENTITY4 }, p, &mut data);
            }
            bytes += data.len() as u64;
            sl.texture(
                gpu,
                TexDesc {
                    what: "poly coefficient tables (2D array, one layer per unit)",
                    dim: wgpu::TextureDimension::D2,
                    size: [n, n, order as u32 + 1],
                    format: rgba_format(p),
                    channels: 4,
                    precision: p,
                    data: &data,
                },
            )?;
            let e = m.exp_table();
            let mut edata = Vec::new();
            encode(e.data(), &[ScaleBias::IDENTITY], p, &mut edata);
            bytes += edata.len() as u64;
            let elen = e.data().len() as u32;
            sl.texture(
                gpu,
                TexDesc {
                    what: "poly 1 - exp table",
                    // An `n × 1` 2D texture for the sampler (`poly_fetch_hardware.wgsl`).
                    dim: if kind == ShaderKind::PolyHw {
                        wgpu::TextureDimension::D2
                    } else {
                        wgpu::TextureDimension::D1
                    },
                    size: [elen, 1, 1],
                    format: r_format(p),
                    channels: 1,
                    precision: p,
                    data: &edata,
                },
            )?;
            let (s0, inv_ds, inv_lmax) = m.axis();
            let d12 = u32::from(p == Precision::U12);
            bytemuck::bytes_of(&PolyParams {
                s0,
                inv_ds,
                inv_lmax,
                top: (n - 1) as f32,
                n,
                order: order as u32,
                exp_table: u32::from(m.uses_exp_table()),
                decode12: d12,
                exp_inv_dx: e.inv_dx(),
                exp_last: (elen - 1) as f32,
                exp_len: elen,
                exp_decode12: d12,
                scale,
                bias,
                outside: OutsideParams::new(m.outside()),
            })
            .to_vec()
        }
        (ShaderKind::Preint3d | ShaderKind::Preint3dHw, Some(Method::Preint3d(m))) => {
            let p = m.precision();
            if kind == ShaderKind::Preint3dHw {
                require_f32_filtering(gpu, p)?;
            }
            let (n, nl) = m.dims();
            let sb = m.scale_bias();
            let unorm = unorm_levels(p).is_some();
            let flat: &[f32] = bytemuck::cast_slice(m.texels());
            let mut data = Vec::new();
            encode(flat, if unorm { &sb } else { &IDENTITY4 }, p, &mut data);
            bytes += data.len() as u64;
            sl.texture(
                gpu,
                TexDesc {
                    what: "preint3d 3D table",
                    dim: wgpu::TextureDimension::D3,
                    size: [n as u32, n as u32, nl as u32],
                    format: rgba_format(p),
                    channels: 4,
                    precision: p,
                    data: &data,
                },
            )?;
            let q = m.lookup_params();
            let (scale, bias) = if unorm {
                sb_arrays(&sb)
            } else {
                ([1.0; 4], [0.0; 4])
            };
            bytemuck::bytes_of(&Preint3dParams {
                s_lo: q.s_lo,
                inv_ds: q.inv_ds,
                l_max: q.l_max,
                z_scale: q.z_scale,
                inv_knee: q.inv_knee,
                top_s: (n - 1) as f32,
                top_z: (nl - 1) as f32,
                log_axis: u32::from(q.axis == LAxis::Log),
                n: n as u32,
                nl: nl as u32,
                decode12: u32::from(p == Precision::U12),
                max_parts: fits::tables::preint3d::MAX_COMPOSE_PARTS as u32,
                scale,
                bias,
                outside: OutsideParams::new(m.outside()),
            })
            .to_vec()
        }
        (ShaderKind::Constant, _) => bytemuck::bytes_of(&ConstParams { color }).to_vec(),
        (ShaderKind::Analytic, Some(Method::Analytic(m))) => {
            let a = super::analytic::AnalyticF32::new(m.tf());
            bytes += cell_buffers(gpu, &a, &mut sl);
            bytemuck::bytes_of(&AnalyticParams {
                n_knots: a.knots.len() as u32,
                pad: [0; 3],
            })
            .to_vec()
        }
        (ShaderKind::Partial | ShaderKind::PartialHw, Some(Method::Partial(m))) => {
            let a = super::analytic::AnalyticF32::new(m.tf());
            bytes += cell_buffers(gpu, &a, &mut sl);
            let t = m.table();
            let (n, p) = (t.size(), t.precision());
            if kind == ShaderKind::PartialHw {
                require_f32_filtering(gpu, p)?;
            }
            let mut data = Vec::new();
            encode(t.texels(), &[ScaleBias::IDENTITY], p, &mut data);
            check_levels(t.texels(), p)?;
            bytes += data.len() as u64;
            sl.texture(
                gpu,
                TexDesc {
                    what: "partial Ψ table",
                    dim: wgpu::TextureDimension::D2,
                    size: [n as u32, n as u32, 1],
                    format: r_format(p),
                    channels: 1,
                    precision: p,
                    data: &data,
                },
            )?;
            bytemuck::bytes_of(&PartialParams {
                n_knots: a.knots.len() as u32,
                n: n as u32,
                scale: (n - 1) as f32,
                decode12: u32::from(p == Precision::U12),
            })
            .to_vec()
        }
        _ => {
            return Err(GpuError::Internal(format!(
                "shader {kind:?} does not match the method's tables"
            )));
        }
    };
    let mut uslot = prev.map(|p| p.uniform.clone());
    let ubuf = cached_buffer(
        &gpu.device,
        &mut uslot,
        METHOD_PARAMS,
        &uniform,
        wgpu::BufferUsages::UNIFORM,
        sl.up,
    );
    let Slots {
        textures, buffers, ..
    } = sl;
    let views: Vec<wgpu::TextureView> = textures
        .iter()
        .map(|(_, t)| t)
        .zip(kind.textures())
        .map(|(t, &dim)| {
            t.create_view(&wgpu::TextureViewDescriptor {
                dimension: Some(dim),
                ..Default::default()
            })
        })
        .collect();
    let mut entries = vec![wgpu::BindGroupEntry {
        binding: 0,
        resource: ubuf.as_entire_binding(),
    }];
    for (k, (_, b)) in buffers.iter().enumerate() {
        entries.push(wgpu::BindGroupEntry {
            binding: k as u32 + 1,
            resource: b.as_entire_binding(),
        });
    }
    for (k, v) in views.iter().enumerate() {
        entries.push(wgpu::BindGroupEntry {
            binding: (buffers.len() + k) as u32 + 1,
            resource: wgpu::BindingResource::TextureView(v),
        });
    }
    let sampler = kind.hardware().then(|| {
        gpu.device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("ptbench table sampler"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            address_mode_w: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        })
    });
    if let Some(s) = &sampler {
        entries.push(wgpu::BindGroupEntry {
            binding: kind.sampler_binding(),
            resource: wgpu::BindingResource::Sampler(s),
        });
    }
    let bind_group = gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("ptbench method"),
        layout,
        entries: &entries,
    });
    Ok(GpuTables {
        kind,
        bind_group,
        bytes,
        textures,
        buffers,
        uniform: (uslot.expect("filled").0, ubuf),
    })
}
