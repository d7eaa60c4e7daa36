//! PLOT3D whole-grid files, binary big-endian float32, single 3-D grid (VTK's
//! `vtkMultiBlockPLOT3DReader` with BinaryFile on, MultiGrid off, ByteOrder BigEndian):
//! the grid `.xyz` (`ni nj nk`, X, Y, Z, and an optional int32 IBLANK array, told apart by
//! the file size) and the solution `.q` (`ni nj nk`, `mach alpha re time`, then ρ, ρu, ρv,
//! ρw, e₀). Files written by Fortran `unformatted sequential` I/O (each record framed by
//! its byte count before and after; VTK's HasByteCount on) are recognised by those frames
//! and read without them ([`strip_fortran_records`]), with a note.
//!
//! Hexahedra become five tetrahedra with the parity split of [`five_split`]; a hexahedron
//! with any blanked corner (IBLANK ≤ 0, VTK's rule) is dropped.
//!
//! Point scalars (from the `.q` file): `density`, `momentum-x|y|z`, `energy` (stagnation
//! energy per volume e₀), `velocity-magnitude` (|ρv|/ρ), `pressure` (γ = 1.4:
//! `(γ − 1)(e₀ − ½ρ|v|²)`, VTK scalar function 110). Default: `density`, unless it is
//! constant (incompressible solvers store ρ ≡ 1), then `velocity-magnitude`. A solution
//! whose energy is 0 at every point does not store it: `energy` and `pressure` are then
//! withheld ([`Withheld`]), so asking for them is an error that says why.

use super::cursor::Cursor;
use crate::generate::grid::five_split;
use crate::mesh::{MeshError, RawMesh, Records, ScalarField, Withheld};

/// The ratio of specific heats used for `pressure`.
pub const GAMMA: f64 = 1.4;

const FIX_FLAVOUR: &str = "supported: single-grid whole 3-D PLOT3D, binary, big-endian, float32, \
                           with or without Fortran record markers (VTK: MultiGrid off)";

/// The payloads of a file of Fortran sequential records (`n`, `n` bytes, `n`, with `n` a
/// big-endian int32), concatenated, when the whole file is such records (at least two, the
/// first one a 12-byte header); `None` otherwise. A plain PLOT3D file's first int32 is its
/// first dimension, so it reads as a record only if the frame after it matches too.
pub(crate) fn strip_fortran_records(raw: &[u8]) -> Option<Vec<u8>> {
    let be = |at: usize| -> Option<usize> {
        let b = raw.get(at..at + 4)?;
        usize::try_from(i32::from_be_bytes([b[0], b[1], b[2], b[3]])).ok()
    };
    if be(0)? != 12 {
        return None;
    }
    let mut out = Vec::with_capacity(raw.len());
    let (mut at, mut records) = (0usize, 0usize);
    while at < raw.len() {
        let n = be(at)?;
        let end = at.checked_add(4)?.checked_add(n)?;
        if be(end)? != n {
            return None;
        }
        out.extend_from_slice(&raw[at + 4..end]);
        at = end + 4;
        records += 1;
    }
    (records >= 2).then_some(out)
}

fn dims(c: &mut Cursor, what: &str) -> Result<[usize; 3], MeshError> {
    let d = [c.be_i32(what)?, c.be_i32(what)?, c.be_i32(what)?];
    let le = d.map(|x| x.swap_bytes());
    let hint = if le.iter().all(|&x| (2..100_000).contains(&x)) {
        format!(
            "; read little-endian they would be {le:?}: this file is little-endian, convert it to big-endian"
        )
    } else if d[0] == 12 {
        "; a leading 12 looks like a Fortran record marker, but the records do not frame the \
         whole file (truncated?)"
            .to_string()
    } else if d[0] == 4 {
        "; a leading 4 looks like a grid count (multi-grid files are not supported)".to_string()
    } else {
        String::new()
    };
    if d.iter().all(|&x| x >= 2) {
        // Each dimension is fine; a grid the file cannot hold is reported by the read of
        // its coordinates (truncated), one beyond what ptbench indexes here.
        let points = (d[0] as u128) * (d[1] as u128) * (d[2] as u128);
        if points < (u32::MAX as u128) / 5 {
            return Ok(d.map(|x| x as usize));
        }
        return Err(MeshError::Inconsistent {
            file: c.file.into(),
            what: format!(
                "{what}: the big-endian int32 grid dimensions {}×{}×{} make {points} points, \
                 more than ptbench indexes ({} at most); this {}-byte file holds at most {} points",
                d[0],
                d[1],
                d[2],
                u32::MAX / 5,
                c.raw.len(),
                c.raw.len().saturating_sub(12) / 12
            ),
            fix: format!(
                "the header is not a grid's, or the file is cut short; {FIX_FLAVOUR}{hint}"
            ),
        });
    }
    Err(c.syntax(
        0,
        format!("{what}: three big-endian int32 grid dimensions, each ≥ 2"),
        &format!("{d:?}"),
        &format!("{FIX_FLAVOUR}{hint}"),
    ))
}

/// Reads a grid and, optionally, its solution.
pub fn read(xyz: &[u8], xyz_name: &str, q: Option<(&[u8], &str)>) -> Result<RawMesh, MeshError> {
    // Fortran record frames, where present, are dropped first (a note says so).
    let mut framed = Vec::new();
    let xyz_plain = strip_fortran_records(xyz);
    if xyz_plain.is_some() {
        framed.push(xyz_name.to_string());
    }
    let xyz: &[u8] = xyz_plain.as_deref().unwrap_or(xyz);
    let q_plain = q.and_then(|(qb, _)| strip_fortran_records(qb));
    if let (Some(_), Some((_, qn))) = (&q_plain, q) {
        framed.push(qn.to_string());
    }
    let q = q.map(|(qb, qn)| (q_plain.as_deref().unwrap_or(qb), qn));
    let mut c = Cursor::new(xyz, xyz_name);
    c.binary = true;
    let d = dims(&mut c, "grid header")?;
    let n = d[0] * d[1] * d[2];
    let size = xyz.len();
    let (plain, blanked) = (12 + 12 * n, 12 + 16 * n);
    let tail_zero = |from: usize| xyz[from..].iter().all(|&b| b == 0);
    // A solution file given as the grid (`--mesh x.q`, or the two swapped) is longer than
    // an IBLANK grid and was read as one: its density, momenta as X, Y, Z and IBLANK, a
    // mesh of garbage rendered without a word. Its size is exactly a solution's.
    let solution = 12 + 16 + 20 * n;
    if size == solution && size != blanked {
        return Err(MeshError::Inconsistent {
            file: xyz_name.into(),
            what: format!(
                "this is a PLOT3D solution (Q) file, not a grid: its {size} bytes are exactly \
                 the header, mach/alpha/re/time and the five variables of a {}×{}×{} solution \
                 (a grid has {plain} bytes, or {blanked} with IBLANK)",
                d[0], d[1], d[2]
            ),
            fix: format!(
                "give the grid (XYZ) file as --mesh and this file as --q{}",
                if q.is_some() {
                    " (were they swapped?)"
                } else {
                    ""
                }
            ),
        });
    }
    let has_iblank = if size == plain {
        false
    } else if size >= blanked {
        true
    } else if size > plain && tail_zero(plain) {
        false
    } else if size < plain {
        // Let the read below report the truncation.
        false
    } else {
        return Err(MeshError::Inconsistent {
            file: xyz_name.into(),
            what: format!(
                "grid {}×{}×{} needs {plain} bytes (or {blanked} with IBLANK), the file has {size}",
                d[0], d[1], d[2]
            ),
            fix: FIX_FLAVOUR.into(),
        });
    };
    let x = c.be_f32s(n, "X coordinates")?;
    let y = c.be_f32s(n, "Y coordinates")?;
    let z = c.be_f32s(n, "Z coordinates")?;
    let iblank = if has_iblank {
        Some(c.be_i32s(n, "IBLANK")?)
    } else {
        None
    };
    let positions: Vec<[f64; 3]> = (0..n)
        .map(|i| [x[i] as f64, y[i] as f64, z[i] as f64])
        .collect();
    let mut notes = Vec::new();
    if !framed.is_empty() {
        notes.push(format!(
            "{}: Fortran record markers (byte counts around each record) found and skipped",
            framed.join(", ")
        ));
    }
    if c.pos < size {
        notes.push(format!(
            "{xyz_name}: {} trailing bytes after the grid ignored",
            size - c.pos
        ));
    }
    let (tets, origin) = match &iblank {
        None => five_split(d, |_, _, _| true),
        Some(ib) => {
            let blanked = ib.iter().filter(|&&b| b <= 0).count();
            let (t, o) = five_split(d, |i, j, k| {
                (0..8).all(|cr| {
                    let p = crate::generate::grid::point_index(
                        d,
                        i + (cr & 1),
                        j + ((cr >> 1) & 1),
                        k + ((cr >> 2) & 1),
                    );
                    ib[p] > 0
                })
            });
            let hexes = (d[0] - 1) * (d[1] - 1) * (d[2] - 1);
            notes.push(format!(
                "IBLANK: {blanked} of {n} points blanked; {} of {hexes} hexahedra dropped",
                hexes - t.len() / 5
            ));
            (t, o)
        }
    };

    let mut fields = Vec::new();
    let mut default_field = None;
    let mut withheld = Vec::new();
    if let Some((qb, qname)) = q {
        let mut qc = Cursor::new(qb, qname);
        qc.binary = true;
        let qd = dims(&mut qc, "solution header")?;
        if qd != d {
            return Err(MeshError::Inconsistent {
                file: qname.into(),
                what: format!(
                    "solution dimensions {qd:?} differ from the grid's {d:?} ({xyz_name})"
                ),
                fix: "give the solution file that belongs to this grid".into(),
            });
        }
        // The grid given as the solution (the two swapped, or the grid twice) was reported
        // as a truncated solution.
        let qsize = qb.len();
        if qsize < 12 + 16 + 20 * n && (qsize == plain || qsize == blanked) {
            return Err(MeshError::Inconsistent {
                file: qname.into(),
                what: format!(
                    "this is a PLOT3D grid (XYZ) file, not a solution: its {qsize} bytes are \
                     exactly those of a {}×{}×{} grid{} (a solution has {} bytes)",
                    d[0],
                    d[1],
                    d[2],
                    if qsize == blanked { " with IBLANK" } else { "" },
                    12 + 16 + 20 * n
                ),
                fix: format!(
                    "give the solution (Q) file as --q, with the grid {xyz_name} as --mesh"
                ),
            });
        }
        let _header = qc.be_f32s(4, "mach, alpha, re, time")?;
        let names = [
            "density",
            "momentum-x",
            "momentum-y",
            "momentum-z",
            "energy",
        ];
        let mut v: Vec<Vec<f64>> = Vec::with_capacity(5);
        for nm in names {
            v.push(
                qc.be_f32s(n, &format!("solution variable {nm}"))?
                    .into_iter()
                    .map(|x| x as f64)
                    .collect(),
            );
        }
        if qc.pos < qb.len() {
            let nonzero = qb[qc.pos..].iter().any(|&b| b != 0);
            if nonzero {
                notes.push(format!(
                    "{qname}: {} trailing bytes after the solution (not all zero) ignored",
                    qb.len() - qc.pos
                ));
            }
        }
        let vel: Vec<f64> = (0..n)
            .map(|i| (v[1][i].powi(2) + v[2][i].powi(2) + v[3][i].powi(2)).sqrt() / v[0][i])
            .collect();
        let pres: Vec<f64> = (0..n)
            .map(|i| {
                let m2 = v[1][i].powi(2) + v[2][i].powi(2) + v[3][i].powi(2);
                (GAMMA - 1.0) * (v[4][i] - 0.5 * m2 / v[0][i])
            })
            .collect();
        let (lo, hi) = v[0]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        // A solution whose stagnation energy is 0 at every point does not store it (VTK's
        // combustor): `energy` is then no field, and `pressure` from it would be
        // `−0.2·ρ|v|²`, negative everywhere. Both are withheld, with the reason.
        let no_energy = v[4].iter().all(|&e| e == 0.0);
        for (nm, vals) in names.iter().zip(v) {
            if !(no_energy && *nm == "energy") {
                fields.push(ScalarField::new(*nm, vals));
            }
        }
        fields.push(ScalarField::new("velocity-magnitude", vel));
        if no_energy {
            let reason = format!(
                "the stagnation energy is 0 at every point of {qname} (the solution does not \
                 store it), and pressure (γ − 1)(e₀ − ½ρ|v|²) from it would be negative \
                 everywhere"
            );
            notes.push(format!(
                "{qname}: the stagnation energy is 0 at every point (not stored): scalars \
                 energy and pressure are not offered"
            ));
            for nm in ["energy", "pressure"] {
                withheld.push(Withheld {
                    name: nm.into(),
                    reason: reason.clone(),
                });
            }
        } else {
            fields.push(ScalarField::new("pressure", pres));
        }
        default_field = Some(if lo == hi {
            notes.push(format!(
                "density is constant ({lo}) in {qname}: default scalar is velocity-magnitude"
            ));
            fields
                .iter()
                .position(|f| f.name == "velocity-magnitude")
                .expect("pushed above")
        } else {
            0
        });
    }
    Ok(RawMesh {
        source: xyz_name.into(),
        positions,
        tets,
        fields,
        default_field,
        withheld,
        records: Records::Structured {
            dims: d,
            per_hex: 5,
            origin,
        },
        notes,
    })
}
