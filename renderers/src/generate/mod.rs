//! Generated meshes: analytic fields on jittered, five-split grids over `[-1, 1]³`, in the
//! sizes of the paper's table (SPEC §5), plus non-convex and degenerate-stress shapes.
//! Everything is deterministic from the seed (PCG64).
//!
//! A preset is named `NAME` or `NAME:TETS` (the size knob: a target tetrahedron count,
//! for scaling sweeps). [`PRESETS`] lists them.

pub mod fields;
pub mod grid;

pub use fields::Field;

use crate::mesh::{MeshError, RawMesh, Records, ScalarField};
use grid::five_split;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// The default seed of generated meshes.
pub const DEFAULT_SEED: u64 = 2002;

/// Largest jitter of an interior grid point, per axis, as a fraction of the cell size.
/// With ±0.12 per axis a point moves at most 0.21 cells; two points of a five-split
/// tetrahedron approaching each other close at most 0.42 of the smallest height (1/√3 ≈
/// 0.577 of a cell), so no tetrahedron can invert.
pub const JITTER: f64 = 0.12;

/// The region of the grid that is kept.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    /// The whole cube (convex).
    Box,
    /// The cube minus a sphere of radius 0.45 at the centre (a closed internal cavity: rays
    /// leave and re-enter the mesh).
    Cavity,
    /// The cube minus the quarter `x > 0, y > 0` (an L-shaped prism: non-convex outside).
    LShape,
    /// The cube with three very thin layers (thickness ratios 1e-2, 1e-4, 1e-6 of a cell
    /// at `z` ≈ −0.5, 0, 0.5): slivers (the central tetrahedra of those cells, no short
    /// edge, `6V/L³ ≈ 0.7 × ratio`) and flat needle/cap tetrahedra.
    Slivers,
}

/// Thin layer ratios of [`Shape::Slivers`].
pub const SLIVER_RATIOS: [f64; 3] = [1e-2, 1e-4, 1e-6];

impl Shape {
    fn keep(&self, c: [f64; 3]) -> bool {
        match self {
            Shape::Box | Shape::Slivers => true,
            Shape::Cavity => c[0] * c[0] + c[1] * c[1] + c[2] * c[2] > 0.45 * 0.45,
            Shape::LShape => !(c[0] > 0.0 && c[1] > 0.0),
        }
    }
}

/// A generated-mesh preset.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    /// `--mesh` name.
    pub name: &'static str,
    /// One line for `--help` and `list`.
    pub about: &'static str,
    /// The field.
    pub field: Field,
    /// The region.
    pub shape: Shape,
    /// Tetrahedron count at the default size (before removing cells for `Cavity`/`LShape`).
    pub tets: usize,
    /// Exact cells per axis at the default size, where the paper's grid is known.
    pub cells: Option<[usize; 3]>,
}

/// Every preset.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "prototype",
        about: "smooth lobed field, the paper's Prototype size (12,936 tets)",
        field: Field::Prototype,
        shape: Shape::Box,
        tets: 12_936,
        cells: None,
    },
    Preset {
        name: "buckyball",
        about: "C60-like Gaussians on a truncated icosahedron, the paper's Buckyball size (176,856 tets)",
        field: Field::Buckyball,
        shape: Shape::Box,
        tets: 176_856,
        cells: None,
    },
    Preset {
        name: "bluntfin-size",
        about: "Marschner-Lobb on the blunt fin's 39x31x31 cells (187,395 tets)",
        field: Field::MarschnerLobb,
        shape: Shape::Box,
        tets: 187_395,
        cells: Some([39, 31, 31]),
    },
    Preset {
        name: "bonsai-size",
        about: "Marschner-Lobb at the paper's Bonsai size (538,937 tets)",
        field: Field::MarschnerLobb,
        shape: Shape::Box,
        tets: 538_937,
        cells: None,
    },
    Preset {
        name: "trumpet-size",
        about: "Marschner-Lobb at the paper's Trumpet size (1,567,755 tets)",
        field: Field::MarschnerLobb,
        shape: Shape::Box,
        tets: 1_567_755,
        cells: None,
    },
    Preset {
        name: "marschner-lobb",
        about: "Marschner-Lobb test field (100,000 tets; use NAME:TETS to scale)",
        field: Field::MarschnerLobb,
        shape: Shape::Box,
        tets: 100_000,
        cells: None,
    },
    Preset {
        name: "cavity",
        about: "prototype field on a cube with a spherical internal cavity (non-convex)",
        field: Field::Prototype,
        shape: Shape::Cavity,
        tets: 40_000,
        cells: None,
    },
    Preset {
        name: "lshape",
        about: "prototype field on an L-shaped prism (non-convex)",
        field: Field::Prototype,
        shape: Shape::LShape,
        tets: 40_000,
        cells: None,
    },
    Preset {
        name: "slivers",
        about: "prototype field with three ultra-thin layers: slivers and near-degenerate tets",
        field: Field::Prototype,
        shape: Shape::Slivers,
        tets: 20_000,
        cells: None,
    },
];

/// The preset names, comma-separated.
pub fn preset_names() -> String {
    PRESETS
        .iter()
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Cells per axis whose five-split count `5·a·b·c` is closest to `target`, with aspect
/// ratio at most 1.5 (ties: the most cube-like).
pub fn cells_for(target: usize) -> [usize; 3] {
    let base = ((target as f64 / 5.0).cbrt()).max(1.0);
    let lo = ((base * 0.75).floor() as usize).max(1);
    let hi = (base * 1.25).ceil() as usize + 1;
    let mut best = ([1, 1, 1], f64::INFINITY, f64::INFINITY);
    for a in lo..=hi {
        for b in a..=((a as f64 * 1.5) as usize).max(a) {
            let c = ((target as f64 / (5.0 * (a * b) as f64)).round() as usize).max(b);
            if (c as f64) > 1.5 * a as f64 {
                continue;
            }
            let err = (5.0 * (a * b * c) as f64 - target as f64).abs();
            let aspect = c as f64 / a as f64;
            if err < best.1 || (err == best.1 && aspect < best.2) {
                best = ([a, b, c], err, aspect);
            }
        }
    }
    best.0
}

/// A parsed `--mesh` preset: which preset and at what size.
#[derive(Clone, Copy, Debug)]
pub struct PresetSpec {
    /// The preset.
    pub preset: Preset,
    /// Cells per axis.
    pub cells: [usize; 3],
}

impl PresetSpec {
    /// Parses `NAME` or `NAME:TETS`; `None` when `NAME` is no preset.
    pub fn parse(spec: &str) -> Option<Result<PresetSpec, MeshError>> {
        let (name, size) = match spec.split_once(':') {
            Some((n, s)) => (n, Some(s)),
            None => (spec, None),
        };
        let preset = *PRESETS.iter().find(|p| p.name == name)?;
        Some(match size {
            None => Ok(PresetSpec {
                preset,
                cells: preset.cells.unwrap_or_else(|| cells_for(preset.tets)),
            }),
            Some(s) => match count(s) {
                Some(t) if (5..=500_000_000).contains(&t) => Ok(PresetSpec {
                    preset,
                    cells: cells_for(t),
                }),
                _ => Err(MeshError::BadPreset {
                    name: name.into(),
                    msg: format!(
                        "size '{s}' must be a tetrahedron count between 5 and 500000000 (e.g. \
                         20000 or 2e4)"
                    ),
                }),
            },
        })
    }

    /// Grid points per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.cells.map(|c| c + 1)
    }

    fn cell_center(&self, i: usize, j: usize, k: usize) -> [f64; 3] {
        let c = self.cells;
        [
            -1.0 + 2.0 * (i as f64 + 0.5) / c[0] as f64,
            -1.0 + 2.0 * (j as f64 + 0.5) / c[1] as f64,
            -1.0 + 2.0 * (k as f64 + 0.5) / c[2] as f64,
        ]
    }

    /// The tetrahedron count, from the grid without building it.
    pub fn tet_count(&self) -> usize {
        let c = self.cells;
        if matches!(self.preset.shape, Shape::Box | Shape::Slivers) {
            return 5 * c[0] * c[1] * c[2];
        }
        let mut n = 0;
        for k in 0..c[2] {
            for j in 0..c[1] {
                for i in 0..c[0] {
                    if self.preset.shape.keep(self.cell_center(i, j, k)) {
                        n += 5;
                    }
                }
            }
        }
        n
    }

    /// The z coordinate of grid level `k` (uniform, except the thin layers of `Slivers`).
    fn z_levels(&self) -> Vec<f64> {
        let nk = self.cells[2];
        if self.preset.shape != Shape::Slivers || nk < 8 {
            return (0..=nk)
                .map(|k| -1.0 + 2.0 * k as f64 / nk as f64)
                .collect();
        }
        let thin: Vec<usize> = [nk / 4, nk / 2, 3 * nk / 4].to_vec();
        let w: Vec<f64> = (0..nk)
            .map(|k| match thin.iter().position(|&t| t == k) {
                Some(r) => SLIVER_RATIOS[r],
                None => 1.0,
            })
            .collect();
        let total: f64 = w.iter().sum();
        let mut z = vec![-1.0];
        let mut acc = 0.0;
        for wk in w {
            acc += wk;
            z.push(-1.0 + 2.0 * acc / total);
        }
        z
    }

    /// Builds the mesh with `seed`: grid points jittered by up to [`JITTER`] cells (interior
    /// points in every axis, boundary points only along their boundary face; `Slivers` only
    /// in x and y), cells outside the shape removed, unused points dropped, and the field
    /// sampled at the jittered points.
    pub fn generate(&self, seed: u64) -> RawMesh {
        let d = self.dims();
        let c = self.cells;
        let mut rng = Pcg64::seed_from_u64(seed);
        let zl = self.z_levels();
        let h = [2.0 / c[0] as f64, 2.0 / c[1] as f64];
        let mut pos = Vec::with_capacity(d[0] * d[1] * d[2]);
        for (k, &z) in zl.iter().enumerate() {
            for j in 0..d[1] {
                for i in 0..d[0] {
                    let idx = [i, j, k];
                    let mut p = [-1.0 + h[0] * i as f64, -1.0 + h[1] * j as f64, z];
                    for a in 0..3 {
                        let r: f64 = rng.random_range(-1.0..1.0);
                        let interior = idx[a] > 0 && idx[a] < c[a];
                        let free = interior && !(a == 2 && self.preset.shape == Shape::Slivers);
                        if free {
                            let ha = if a < 2 { h[a] } else { 2.0 / c[2] as f64 };
                            p[a] += JITTER * ha * r;
                        }
                    }
                    pos.push(p);
                }
            }
        }
        let shape = self.preset.shape;
        let (tets, origin) = five_split(d, |i, j, k| shape.keep(self.cell_center(i, j, k)));
        // Drop unused points.
        let mut map = vec![u32::MAX; pos.len()];
        let mut positions = Vec::new();
        let mut tets = tets;
        for t in &mut tets {
            for v in t.iter_mut() {
                if map[*v as usize] == u32::MAX {
                    map[*v as usize] = positions.len() as u32;
                    positions.push(pos[*v as usize]);
                }
                *v = map[*v as usize];
            }
        }
        let atoms = self.preset.field.atoms();
        let values = positions
            .iter()
            .map(|&p| self.preset.field.eval(p, &atoms))
            .collect();
        RawMesh {
            source: format!("preset:{}", self.preset.name),
            positions,
            tets,
            fields: vec![ScalarField::new(self.preset.field.name(), values)],
            default_field: Some(0),
            withheld: Vec::new(),
            records: Records::Structured {
                dims: d,
                per_hex: 5,
                origin,
            },
            notes: Vec::new(),
        }
    }
}

/// A preset's tetrahedron count: a whole number written plainly, with underscores, or in
/// exponent notation (`prototype:2e4`, as the command's other counts take it).
fn count(s: &str) -> Option<usize> {
    let t = s.trim().replace('_', "");
    t.parse::<usize>().ok().or_else(|| {
        t.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0 && v.fract() == 0.0 && *v <= 1e15)
            .map(|v| v as usize)
    })
}
