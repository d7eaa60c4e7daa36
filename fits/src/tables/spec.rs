//! Options of the table methods: sizes, thickness range, fit, precision, build.
//! Every option has a `NAMES` list and a parser so that `ptbench list`, the command line and
//! the sweep all read the same set.

use std::fmt;
use std::str::FromStr;

macro_rules! named_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $var:ident = $s:literal : $about:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vm])* $var),+ }
        impl $name {
            /// Every variant, in registry order.
            pub const ALL: &'static [$name] = &[$($name::$var),+];
            /// The command-line name.
            pub const fn name(self) -> &'static str { match self { $($name::$var => $s),+ } }
            /// One line for `ptbench list`.
            pub const fn about(self) -> &'static str { match self { $($name::$var => $about),+ } }
        }
        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.name()) }
        }
        impl FromStr for $name {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                $name::ALL.iter().copied().find(|v| v.name() == s).ok_or_else(|| {
                    format!("unknown {} '{s}'; expected one of: {}", stringify!($name).to_lowercase(),
                        $name::ALL.iter().map(|v| v.name()).collect::<Vec<_>>().join(", "))
                })
            }
        }
    };
}

named_enum! {
    /// How the polynomial colour coefficients `C_i(Sf, Sb)` are fitted (SPEC §2).
    Fit {
        /// Vandermonde system through `n+1` thickness slices (the paper's way).
        Slice = "slice": "interpolate n+1 thickness slices of the exact C/α (the paper's way)",
        /// Weighted least squares over many thicknesses in `[0, l_max]`.
        Lsq = "lsq": "weighted least squares over many thicknesses, minimising the error in C",
        /// Interpolation at Chebyshev nodes of `[0, l_max]`.
        Cheb = "cheb": "interpolate at the n+1 Chebyshev nodes of [0, l_max]",
    }
}

named_enum! {
    /// Storage format of every table, as a texture of that format would hold it.
    Precision {
        /// 32-bit float.
        F32 = "f32": "32-bit float texels (exact to f32 rounding)",
        /// 16-bit float (IEEE half).
        F16 = "f16": "16-bit half-float texels (11-bit mantissa)",
        /// 16-bit unsigned normalised.
        U16 = "u16": "16-bit unsigned normalised texels, scale/bias per coefficient",
        /// 12-bit unsigned normalised (the Radeon 8500 pixel shader's internal precision).
        U12 = "u12": "12-bit unsigned normalised texels, scale/bias per coefficient",
        /// 8-bit unsigned normalised.
        U8 = "u8": "8-bit unsigned normalised texels, scale/bias per coefficient",
    }
}

named_enum! {
    /// How a table of `(Sf, Sb, l)` entries is computed (SPEC §2).
    Build {
        /// Every entry by the reference quadrature.
        Direct = "direct": "every entry by the exact integral (slow, the reference build)",
        /// Engel et al. 2001: running sums over the sampled TF.
        Incremental = "incremental": "Engel et al. 2001 style running sums over a sampled TF",
        /// Slice 2l from slice l by the composition rule.
        Doubling = "doubling": "slice 2l composed from two slices of l (midpoint scalar interpolated)",
        /// The paper's blending build with every blend rounded to 8 bits.
        HwU8 = "hw-u8": "the paper's blending build, slice by slice, every blend rounded to 8 bits",
        /// The paper's blending build with every blend rounded to 12 bits.
        HwU12 = "hw-u12": "the paper's blending build, every blend rounded to 12 bits (two 8-bit values)",
        /// The doubling recurrence on the GPU, composed by blending into textures of the
        /// table's precision (`renderers::gpu::build`); `fits` alone refuses it.
        Gpu = "gpu": "the doubling build on the GPU: slices composed by blending into textures of the table's precision (--device gpu)",
    }
}

named_enum! {
    /// Spacing of the thickness axis of the 3D pre-integration table.
    LAxis {
        /// Uniform in `l`.
        Linear = "linear": "uniform slices in l over [0, l_max]",
        /// Logarithmic in `l` (Kraus, Qiao, Ebert 2004).
        Log = "log": "logarithmic slices in l (Kraus, Qiao & Ebert 2004)",
    }
}

named_enum! {
    /// How `stein` reads its 1D table of the TF (`--stein-filter`): as a 1D texture is
    /// sampled, linearly or at the nearest texel.
    SteinFilter {
        /// `v_i + f·(v_{i+1} − v_i)` at the texel coordinate (a LINEAR sampler).
        Linear = "linear": "linear interpolation between the two texels around each end (a LINEAR sampler)",
        /// The texel nearest the coordinate (a NEAREST sampler): no fraction, one read an end.
        Nearest = "nearest": "the texel nearest each end (a NEAREST sampler): one read an end, no interpolation; errs by up to half a texel's step of the TF",
    }
}

/// Everything a table method needs besides the TF.
#[derive(Clone, Debug, PartialEq)]
pub struct TableSpec {
    /// Texels per scalar axis of every 2D table (and of the 3D table's two scalar axes).
    pub n_scalar: usize,
    /// Slices along the thickness axis of the 3D table.
    pub n_thickness: usize,
    /// Largest thickness the tables cover (world units).
    pub l_max: f64,
    /// Polynomial fit.
    pub fit: Fit,
    /// Table storage precision.
    pub precision: Precision,
    /// How the tables' exact entries are computed.
    pub build: Build,
    /// Thickness axis of the 3D table.
    pub l_axis: LAxis,
    /// Blending operations per thickness slice in the `hw-*` builds.
    pub blend_steps: usize,
    /// Store coefficients normalised (scale and bias per order); off only to measure
    /// claim 5 of the slides.
    pub normalize: bool,
    /// Texels of `stein`'s 1D table of the TF (a power of two in
    /// [`crate::stein::STEIN_TEXELS`]; only `stein` reads it).
    pub stein_texels: usize,
    /// How `stein` reads its 1D table (only `stein` reads it).
    pub stein_filter: SteinFilter,
}

impl Default for TableSpec {
    fn default() -> Self {
        TableSpec {
            n_scalar: 256,
            n_thickness: 64,
            l_max: 1.0,
            fit: Fit::Slice,
            precision: Precision::F32,
            build: Build::Direct,
            l_axis: LAxis::Linear,
            // 16: the measured optimum of hw-u12 on the smooth TF (more blends add more
            // rounding than they remove quadrature error; see tests/tables_build.rs).
            blend_steps: 16,
            normalize: true,
            stein_texels: crate::stein::STEIN_SAMPLES,
            stein_filter: SteinFilter::Linear,
        }
    }
}
