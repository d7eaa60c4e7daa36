//! The registry of segment methods ([`METHODS`]) and the closed enum [`Method`] that
//! dispatches once, outside the inner loop, to monomorphised code (STYLE.md: ripgrep's
//! `PatternMatcher`). `ptbench list`, the sweep, the renderers and the tests all read
//! [`METHODS`], so a method added here is added everywhere.

use crate::adaptive::Adaptive;
use crate::analytic::Analytic;
use crate::exact::Exact;
use crate::partial::Partial;
use crate::segment::{Rgba, Segment, SegmentMethod};
use crate::stein::Stein;
use crate::tables::{PolyMethod, Precision, Preint3dMethod, TableError, TableSpec};
use crate::tf::TransferFunction;

/// What a method is, for dispatch and for `ptbench list`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MethodKind {
    /// The adaptive-quadrature reference.
    Exact,
    /// The closed form for piecewise-linear TFs.
    Analytic,
    /// Stein et al.'s average extinction and colour.
    Stein,
    /// Opacity from the 2D `ρ̄` table, colour polynomial of this order in `l`.
    Poly(u8),
    /// The 3D pre-integration table.
    Preint3d,
    /// Moreland & Angel's partial pre-integration.
    Partial,
    /// Shirley–Tuchman: exact RGBA at the thick vertex, interpolated (PT only).
    VertexLinear,
    /// Per segment the cheapest path with a bounded error: skip, `stein` when thin,
    /// `partial` otherwise.
    Adaptive,
}

/// One entry of the registry.
#[derive(Clone, Copy, Debug)]
pub struct MethodDesc {
    /// The `--method` name (SPEC §2).
    pub name: &'static str,
    /// What it is.
    pub about: &'static str,
    /// Where it comes from.
    pub source: &'static str,
    /// Dispatch kind.
    pub kind: MethodKind,
}

impl MethodDesc {
    /// True for methods that are functions of a segment (all but `vertex-linear`).
    pub const fn is_segment_method(&self) -> bool {
        !matches!(self.kind, MethodKind::VertexLinear)
    }

    /// True for methods whose result depends on the `--fit` option.
    pub const fn uses_fit(&self) -> bool {
        matches!(self.kind, MethodKind::Poly(_))
    }

    /// True for methods that look up tables (and so depend on precision and build).
    pub const fn uses_tables(&self) -> bool {
        matches!(
            self.kind,
            MethodKind::Poly(_) | MethodKind::Preint3d | MethodKind::Partial | MethodKind::Adaptive
        )
    }

    /// True for methods whose tables are built from the TF with `--build` (partial's table
    /// is TF-independent, and closed-form).
    pub const fn uses_build(&self) -> bool {
        matches!(self.kind, MethodKind::Poly(_) | MethodKind::Preint3d)
    }

    /// Table memory in bytes under `spec` (0 for table-free methods), as texture storage.
    pub fn memory_bytes(&self, spec: &TableSpec) -> usize {
        let texel = precision_bytes(spec.precision);
        let n2 = spec.n_scalar * spec.n_scalar;
        match self.kind {
            MethodKind::Exact | MethodKind::Analytic | MethodKind::VertexLinear => 0,
            MethodKind::Stein => spec.stein_texels * 32,
            // n+1 RGBA 2D textures (RGB: C_i; A of the first: ρ̄) + the 1D exp table.
            MethodKind::Poly(n) => {
                (n as usize + 1) * n2 * 4 * texel + crate::tables::EXP_TABLE_SIZE * texel
            }
            MethodKind::Preint3d => n2 * spec.n_thickness * 4 * texel,
            MethodKind::Partial => n2 * texel,
            MethodKind::Adaptive => crate::stein::STEIN_SAMPLES * 32 + n2 * texel,
        }
    }
}

/// Bytes per channel of a texel at `p` (12-bit values live in 16-bit storage).
pub const fn precision_bytes(p: Precision) -> usize {
    match p {
        Precision::F32 => 4,
        Precision::F16 | Precision::U16 | Precision::U12 => 2,
        Precision::U8 => 1,
    }
}

/// Every method, in the order `ptbench list` prints them.
pub const METHODS: &[MethodDesc] = &[
    MethodDesc {
        name: "exact",
        about: "adaptive Gauss-Kronrod quadrature in f64, split at every knot (the reference)",
        source: "ground truth",
        kind: MethodKind::Exact,
    },
    MethodDesc {
        name: "analytic",
        about: "closed form for piecewise-linear TFs (erf/erfcx/Dawson), split at every knot",
        source: "Williams, Max & Stein 1998 (HIAC)",
        kind: MethodKind::Analytic,
    },
    MethodDesc {
        name: "vertex-linear",
        about: "PT only: exact RGBA at the thick vertex, interpolated linearly to the silhouette",
        source: "Shirley & Tuchman 1990",
        kind: MethodKind::VertexLinear,
    },
    MethodDesc {
        name: "stein",
        about: "average extinction and colour of the two ends, 1-exp",
        source: "Stein, Becker & Max 1994",
        kind: MethodKind::Stein,
    },
    MethodDesc {
        name: "poly0",
        about: "2D rho-bar table + 1-exp; average-colour 2D table",
        source: "Guthe et al. 2002",
        kind: MethodKind::Poly(0),
    },
    MethodDesc {
        name: "poly1",
        about: "2D rho-bar table + 1-exp; colour linear in l (2 coefficient tables)",
        source: "Guthe et al. 2002",
        kind: MethodKind::Poly(1),
    },
    MethodDesc {
        name: "poly2",
        about: "2D rho-bar table + 1-exp; colour quadratic in l (GeForce 4, 3 slices)",
        source: "Guthe et al. 2002",
        kind: MethodKind::Poly(2),
    },
    MethodDesc {
        name: "poly3",
        about: "2D rho-bar table + 1-exp; colour cubic in l (4 slices)",
        source: "Guthe et al. 2002",
        kind: MethodKind::Poly(3),
    },
    MethodDesc {
        name: "poly4",
        about: "2D rho-bar table + 1-exp; colour quartic in l (Radeon 8500, 5 slices)",
        source: "Guthe et al. 2002",
        kind: MethodKind::Poly(4),
    },
    MethodDesc {
        name: "preint3d",
        about: "RGBA 3D table over (Sf, Sb, l), trilinear lookup; --l-axis linear|log",
        source: "Roettger, Kraus & Ertl 2000; log axis Kraus, Qiao & Ebert 2004",
        kind: MethodKind::Preint3d,
    },
    MethodDesc {
        name: "partial",
        about: "TF-independent 2D table of Psi over the pieces' optical depths, per piece as analytic",
        source: "Moreland & Angel 2004",
        kind: MethodKind::Partial,
    },
    MethodDesc {
        name: "adaptive",
        about: "per tetrahedron (in PT; per segment alone) the cheapest bounded path: zero extinction culled, stein where l*max(rho) <= 1e-4 (error <= 1e-4, proven), one piece without split where no knot is inside the scalar range, partial elsewhere",
        source: "ptbench (skip what a scene does not need)",
        kind: MethodKind::Adaptive,
    },
];

/// The registry entry of `name`, or an error listing the names.
pub fn method_desc(name: &str) -> Result<&'static MethodDesc, MethodError> {
    METHODS
        .iter()
        .find(|m| m.name == name)
        .ok_or_else(|| MethodError::Unknown {
            name: name.to_string(),
            known: METHODS
                .iter()
                .map(|m| m.name)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// Why a method could not be built.
#[derive(thiserror::Error, Debug)]
#[non_exhaustive]
pub enum MethodError {
    /// No method of that name.
    #[error("unknown method '{name}'; known methods: {known}")]
    Unknown {
        /// What was asked for.
        name: String,
        /// The registry's names.
        known: String,
    },
    /// A PT-only method was asked for where a segment method is needed.
    #[error(
        "'{0}' is a projected-tetrahedra method (it interpolates across a triangle), not a function of one segment; use it with `ptbench render`"
    )]
    NotSegmentMethod(&'static str),
    /// A table could not be built.
    #[error(transparent)]
    Table(#[from] TableError),
}

/// A built segment method, one variant per kind.
#[derive(Debug)]
pub enum Method {
    /// `exact`.
    Exact(Exact),
    /// `analytic`.
    Analytic(Analytic),
    /// `stein`.
    Stein(Stein),
    /// `poly0` … `poly4`.
    Poly(PolyMethod),
    /// `preint3d`.
    Preint3d(Preint3dMethod),
    /// `partial`.
    Partial(Partial),
    /// `adaptive`.
    Adaptive(Box<Adaptive>),
}

/// Code that is generic over a segment method: [`Method::visit`] calls it once with the
/// concrete type, so the loop inside is monomorphised.
pub trait MethodVisitor {
    /// What the visit returns.
    type Output;
    /// Called with the concrete method.
    fn visit<M: SegmentMethod>(self, m: &M) -> Self::Output;
}

impl Method {
    /// Builds method `name` for `tf` with the table options `spec` (ignored by methods that
    /// have no tables).
    pub fn build(
        name: &str,
        tf: &TransferFunction,
        spec: &TableSpec,
    ) -> Result<Method, MethodError> {
        let desc = method_desc(name)?;
        if let Some(why) = f32_scalar_problem(desc, tf) {
            return Err(MethodError::Table(TableError::BadOption(why)));
        }
        Ok(match desc.kind {
            MethodKind::Exact => Method::Exact(Exact::new(tf)),
            MethodKind::Analytic => Method::Analytic(Analytic::new(tf)),
            MethodKind::Stein => {
                if let Some(why) = crate::stein::stein_texels_problem(spec.stein_texels) {
                    return Err(MethodError::Table(TableError::BadOption(format!(
                        "--stein-texels {why}"
                    ))));
                }
                Method::Stein(
                    Stein::with_texels(tf, spec.stein_texels).with_filter(spec.stein_filter),
                )
            }
            MethodKind::Poly(n) => Method::Poly(PolyMethod::build(tf, n as usize, spec)?),
            MethodKind::Preint3d => Method::Preint3d(Preint3dMethod::build(tf, spec)?),
            MethodKind::Partial => Method::Partial(Partial::new(tf, spec)?),
            MethodKind::Adaptive => Method::Adaptive(Box::new(Adaptive::new(tf, spec)?)),
            MethodKind::VertexLinear => return Err(MethodError::NotSegmentMethod(desc.name)),
        })
    }

    /// [`Method::build`] with the thickness slices of the table methods (`poly*`,
    /// `preint3d`) from `slices` instead of [`crate::tables::build_slices`]: how
    /// `renderers::gpu` makes `--build gpu` tables (wgpu stays out of `fits`). The other
    /// methods are built as by [`Method::build`].
    pub fn build_with_slices(
        name: &str,
        tf: &TransferFunction,
        spec: &TableSpec,
        slices: &mut crate::tables::SliceSource,
    ) -> Result<Method, MethodError> {
        if let Some(why) = f32_scalar_problem(method_desc(name)?, tf) {
            return Err(MethodError::Table(TableError::BadOption(why)));
        }
        Ok(match method_desc(name)?.kind {
            MethodKind::Poly(n) => {
                Method::Poly(PolyMethod::build_with(tf, n as usize, spec, slices)?)
            }
            MethodKind::Preint3d => Method::Preint3d(Preint3dMethod::build_with(tf, spec, slices)?),
            _ => Method::build(name, tf, spec)?,
        })
    }

    /// Calls `v` with the concrete method.
    pub fn visit<V: MethodVisitor>(&self, v: V) -> V::Output {
        match self {
            Method::Exact(m) => v.visit(m),
            Method::Analytic(m) => v.visit(m),
            Method::Stein(m) => v.visit(m),
            Method::Poly(m) => v.visit(m),
            Method::Preint3d(m) => v.visit(m),
            Method::Partial(m) => v.visit(m),
            Method::Adaptive(m) => v.visit(&**m),
        }
    }

    /// Bytes of table memory actually held.
    pub fn memory_bytes(&self) -> usize {
        match self {
            Method::Exact(_) | Method::Analytic(_) => 0,
            Method::Stein(m) => m.memory_bytes(),
            Method::Poly(m) => m.memory_bytes(),
            Method::Preint3d(m) => m.memory_bytes(),
            Method::Partial(m) => m.memory_bytes(),
            Method::Adaptive(m) => m.memory_bytes(),
        }
    }
}

/// Convenience dispatch per call (a `match` per segment): fine outside hot loops; hot loops
/// use [`Method::visit`].
impl SegmentMethod for Method {
    fn integrate(&self, sf: f64, sb: f64, l: f64) -> Rgba {
        struct V(f64, f64, f64);
        impl MethodVisitor for V {
            type Output = Rgba;
            fn visit<M: SegmentMethod>(self, m: &M) -> Rgba {
                m.integrate(self.0, self.1, self.2)
            }
        }
        self.visit(V(sf, sb, l))
    }

    fn integrate_f32(&self, sf: f32, sb: f32, l: f32) -> [f32; 4] {
        struct V(f32, f32, f32);
        impl MethodVisitor for V {
            type Output = [f32; 4];
            fn visit<M: SegmentMethod>(self, m: &M) -> [f32; 4] {
                m.integrate_f32(self.0, self.1, self.2)
            }
        }
        self.visit(V(sf, sb, l))
    }

    fn integrate_batch(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        struct V<'a>(&'a [Segment], &'a mut [[f32; 4]]);
        impl MethodVisitor for V<'_> {
            type Output = ();
            fn visit<M: SegmentMethod>(self, m: &M) {
                m.integrate_batch(self.0, self.1)
            }
        }
        self.visit(V(segs, out))
    }

    fn integrate_batch_f64(&self, segs: &[[f64; 3]], out: &mut [Rgba]) {
        struct V<'a>(&'a [[f64; 3]], &'a mut [Rgba]);
        impl MethodVisitor for V<'_> {
            type Output = ();
            fn visit<M: SegmentMethod>(self, m: &M) {
                m.integrate_batch_f64(self.0, self.1)
            }
        }
        self.visit(V(segs, out))
    }
}

/// Why the tables of `desc` cannot hold the scalars of `tf`: the `poly*` and `preint3d`
/// tables index the scalar in f32, and a TF whose knots lie or span beyond f32 (±3.4e38)
/// gave wrong RGBA without a word (knots at ±1e40: α 0.8647, red 0, against 0.7769 and
/// 0.3884). `None` where they can.
pub fn f32_scalar_problem(desc: &MethodDesc, tf: &TransferFunction) -> Option<String> {
    // (`uses_build`: the poly* and preint3d tables, the ones that index the scalar.)
    if !desc.uses_build() {
        return None;
    }
    let (lo, hi) = tf.domain();
    let max = f32::MAX as f64;
    (lo.abs() > max || hi.abs() > max || hi - lo > max).then(|| {
        format!(
            "TF '{}': its knots span from {lo:e} to {hi:e}, beyond the f32 scalars that {}'s \
             tables hold (±3.4e38); scale the scalars (and the mesh's) into a smaller range, \
             or use analytic or partial",
            tf.name, desc.name
        )
    })
}
