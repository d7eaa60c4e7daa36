//! Legacy VTK (`# vtk DataFile Version 2.0 … 5.1`), `UNSTRUCTURED_GRID`, ASCII or
//! BINARY (big-endian, as the format prescribes).
//!
//! Reads POINTS; CELLS in the count-prefixed layout (≤ 4.2) and the OFFSETS/CONNECTIVITY
//! layout (5.x); CELL_TYPES; POINT_DATA `SCALARS` (any component count), `VECTORS` and
//! `FIELD` arrays (one- and multi-component) as named point scalars (a 3-component array
//! `v` gives `v-magnitude`, `v-x`, `v-y`, `v-z`). Dataset-level FIELD data, CELL_DATA,
//! lookup tables, normals, tensors, texture coordinates and METADATA are skipped.
//!
//! Cells: tetrahedra (10) are used as they are; hexahedra (12), voxels (11), wedges (13)
//! and pyramids (14) are split into 6, 6, 3 and 2 tetrahedra conformingly
//! ([`split_cone`]); vertices, lines, polygons and other 0-D
//! to 2-D cells (1–9) are skipped with a note; every other type is an error.
//!
//! Why not the `vtkio` crate: version 0.7.0-rc2 rejects `post.vtk` (a file that VTK reads)
//! with `Parse(Tag)` because of its dataset-level `FIELD FieldData 1` block before POINTS,
//! and its errors carry no offset or line.

use super::cursor::Cursor;
use crate::mesh::{MeshError, RawMesh, Records, ScalarField};

const FIX_HEADER: &str = "a legacy VTK file starts with '# vtk DataFile Version x.y', a title \
                          line, then ASCII or BINARY";

/// The VTK name of a cell type.
pub fn cell_type_name(t: i64) -> &'static str {
    match t {
        1 => "vertex",
        2 => "poly-vertex",
        3 => "line",
        4 => "poly-line",
        5 => "triangle",
        6 => "triangle strip",
        7 => "polygon",
        8 => "pixel",
        9 => "quad",
        10 => "tetra",
        11 => "voxel",
        12 => "hexahedron",
        13 => "wedge",
        14 => "pyramid",
        15 => "pentagonal prism",
        16 => "hexagonal prism",
        21..=37 => "quadratic or higher-order cell",
        42 => "polyhedron",
        _ => "unknown cell type",
    }
}

/// The hexahedron's six quads in VTK order (0-1-2-3 bottom, 4-5-6-7 top).
pub const HEX_FACES: &[&[usize]] = &[
    &[0, 1, 2, 3],
    &[4, 5, 6, 7],
    &[0, 1, 5, 4],
    &[1, 2, 6, 5],
    &[2, 3, 7, 6],
    &[3, 0, 4, 7],
];

/// The wedge's faces in VTK order (0-1-2 bottom triangle, 3-4-5 top, 3 above 0).
pub const WEDGE_FACES: &[&[usize]] = &[
    &[0, 1, 2],
    &[3, 4, 5],
    &[0, 1, 4, 3],
    &[1, 2, 5, 4],
    &[2, 0, 3, 5],
];

/// The pyramid's faces in VTK order (0-1-2-3 base, 4 apex).
pub const PYRAMID_FACES: &[&[usize]] = &[
    &[0, 1, 2, 3],
    &[0, 1, 4],
    &[1, 2, 4],
    &[2, 3, 4],
    &[3, 0, 4],
];

/// Splits a convex cell with triangle and quad faces into tetrahedra so that neighbouring
/// cells agree on every shared quad, whatever their local numbering: each quad is cut
/// along the diagonal through its smallest global point index. The cell's smallest-index
/// point `v` therefore lies on the diagonals of all its own quads, and the tetrahedra are
/// the cone from `v` over the triangles of every face that does not contain `v`
/// (a hexahedron gives 6, a wedge 3, a pyramid 2; no Steiner points). Orientation is left
/// to validation.
pub fn split_cone(ids: &[u32], faces: &[&[usize]], out: &mut Vec<[u32; 4]>) {
    let vmin = (0..ids.len()).min_by_key(|&i| ids[i]).unwrap_or(0);
    let v = ids[vmin];
    for f in faces.iter().filter(|f| !f.contains(&vmin)) {
        match **f {
            [a, b, c] => out.push([v, ids[a], ids[b], ids[c]]),
            [a, b, c, d] => {
                let g = [ids[a], ids[b], ids[c], ids[d]];
                let m = (0..4).min_by_key(|&i| g[i]).unwrap_or(0);
                if m % 2 == 0 {
                    out.push([v, g[0], g[1], g[2]]);
                    out.push([v, g[0], g[2], g[3]]);
                } else {
                    out.push([v, g[0], g[1], g[3]]);
                    out.push([v, g[1], g[2], g[3]]);
                }
            }
            _ => {}
        }
    }
}

/// [`split_cone`] for a hexahedron (VTK point order): always 6 tetrahedra.
pub fn split_hex(h: [u32; 8]) -> [[u32; 4]; 6] {
    let mut v = Vec::with_capacity(6);
    split_cone(&h, HEX_FACES, &mut v);
    std::array::from_fn(|i| v[i])
}

#[derive(Clone, Copy, PartialEq)]
enum Ty {
    U8,
    I8,
    U16,
    I16,
    U32,
    I32,
    U64,
    I64,
    F32,
    F64,
}

impl Ty {
    fn parse(s: &str) -> Option<Ty> {
        Some(match s.to_ascii_lowercase().as_str() {
            "unsigned_char" => Ty::U8,
            "char" => Ty::I8,
            "unsigned_short" => Ty::U16,
            "short" => Ty::I16,
            "unsigned_int" => Ty::U32,
            "int" | "vtktypeint32" => Ty::I32,
            "unsigned_long" | "vtktypeuint64" => Ty::U64,
            "long" | "vtktypeint64" | "vtkidtype" => Ty::I64,
            "float" => Ty::F32,
            "double" => Ty::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Ty::U8 | Ty::I8 => 1,
            Ty::U16 | Ty::I16 => 2,
            Ty::U32 | Ty::I32 | Ty::F32 => 4,
            Ty::U64 | Ty::I64 | Ty::F64 => 8,
        }
    }
    fn is_float(self) -> bool {
        matches!(self, Ty::F32 | Ty::F64)
    }
}

/// A numeric array as read: integers exactly, floats as f64.
enum Arr {
    Int(Vec<i64>),
    Float(Vec<f64>),
}

impl Arr {
    fn into_f64(self) -> Vec<f64> {
        match self {
            Arr::Int(v) => v.into_iter().map(|x| x as f64).collect(),
            Arr::Float(v) => v,
        }
    }
}

struct Reader<'a> {
    c: Cursor<'a>,
}

impl<'a> Reader<'a> {
    fn ty(&self, off: usize, s: Option<&str>) -> Result<Ty, MeshError> {
        let s = s.unwrap_or("");
        Ty::parse(s).ok_or_else(|| {
            self.c.syntax(
                off,
                "a VTK data type (float, double, int, long, unsigned_char, ...)",
                s,
                "'bit' and unknown types are not supported",
            )
        })
    }

    fn array(&mut self, ty: Ty, count: usize, what: &str) -> Result<Arr, MeshError> {
        // A count can never exceed the bytes left (each value takes at least one byte):
        // this bounds allocations for corrupt headers.
        let left = self.c.raw.len().saturating_sub(self.c.pos);
        if count > left {
            return Err(MeshError::Truncated {
                file: self.c.file.into(),
                what: format!("{what} ({count} values)"),
                offset: self.c.pos as u64,
                needed: count.saturating_mul(if self.c.binary { ty.size() } else { 2 }) as u64,
                len: self.c.raw.len() as u64,
            });
        }
        if self.c.binary {
            let b = self.c.take(count * ty.size(), what)?;
            let v = match ty {
                Ty::F32 => Arr::Float(
                    b.chunks_exact(4)
                        .map(|c| f32::from_be_bytes([c[0], c[1], c[2], c[3]]) as f64)
                        .collect(),
                ),
                Ty::F64 => Arr::Float(
                    b.chunks_exact(8)
                        .map(|c| f64::from_be_bytes(c.try_into().unwrap_or([0; 8])))
                        .collect(),
                ),
                Ty::U8 => Arr::Int(b.iter().map(|&x| x as i64).collect()),
                Ty::I8 => Arr::Int(b.iter().map(|&x| x as i8 as i64).collect()),
                Ty::U16 => Arr::Int(
                    b.chunks_exact(2)
                        .map(|c| u16::from_be_bytes([c[0], c[1]]) as i64)
                        .collect(),
                ),
                Ty::I16 => Arr::Int(
                    b.chunks_exact(2)
                        .map(|c| i16::from_be_bytes([c[0], c[1]]) as i64)
                        .collect(),
                ),
                Ty::U32 => Arr::Int(
                    b.chunks_exact(4)
                        .map(|c| u32::from_be_bytes([c[0], c[1], c[2], c[3]]) as i64)
                        .collect(),
                ),
                Ty::I32 => Arr::Int(
                    b.chunks_exact(4)
                        .map(|c| i32::from_be_bytes([c[0], c[1], c[2], c[3]]) as i64)
                        .collect(),
                ),
                Ty::U64 | Ty::I64 => Arr::Int(
                    b.chunks_exact(8)
                        .map(|c| i64::from_be_bytes(c.try_into().unwrap_or([0; 8])))
                        .collect(),
                ),
            };
            Ok(v)
        } else if ty.is_float() {
            let mut v = Vec::with_capacity(count);
            for k in 0..count {
                let (off, w) = self.word(k, count, what)?;
                v.push(w.parse::<f64>().map_err(|_| {
                    self.c.syntax(
                        off,
                        format!("a number (value {k} of {count} of {what})"),
                        w,
                        FIX_VALUE,
                    )
                })?);
            }
            Ok(Arr::Float(v))
        } else {
            let mut v = Vec::with_capacity(count);
            for k in 0..count {
                let (off, w) = self.word(k, count, what)?;
                v.push(w.parse::<i64>().map_err(|_| {
                    self.c.syntax(
                        off,
                        format!("an integer (value {k} of {count} of {what})"),
                        w,
                        FIX_VALUE,
                    )
                })?);
            }
            Ok(Arr::Int(v))
        }
    }

    fn word(&mut self, k: usize, count: usize, what: &str) -> Result<(usize, &'a str), MeshError> {
        let end = self.c.raw.len();
        self.c.word().ok_or_else(|| {
            self.c.syntax(
                end,
                format!("value {k} of {count} of {what}"),
                "end of file",
                "the file is truncated, or the count in its header line is wrong",
            )
        })
    }

    fn ints(
        &mut self,
        ty: Ty,
        count: usize,
        what: &str,
        off: usize,
    ) -> Result<Vec<i64>, MeshError> {
        match self.array(ty, count, what)? {
            Arr::Int(v) => Ok(v),
            Arr::Float(_) => Err(self.c.syntax(
                off,
                format!("an integer type for {what}"),
                "a float type",
                "write it with an integer type (int, long or vtkIdType)",
            )),
        }
    }
}

fn num(c: &Cursor, off: usize, w: Option<&str>, what: &str) -> Result<usize, MeshError> {
    let w = w.unwrap_or("");
    // Counts above 2^40 cannot belong to a file that fits in memory; refusing them here
    // keeps every `count * components` product far from overflow.
    w.parse::<usize>()
        .ok()
        .filter(|&n| n < 1 << 40)
        .ok_or_else(|| {
            c.syntax(
                off,
                format!("a non-negative count ({what})"),
                w,
                "write a whole number of at most 2^40 there, as in `POINTS 4 float` or \
                 `CELLS 1 5`",
            )
        })
}

/// The fix for a value that is not a number where the header line's count says one is (the
/// count too large, or a value misspelt). Every such message had an empty fix.
const FIX_VALUE: &str = "the count on the section's header line is larger than the values \
                         that follow, or this value is misspelt; make them agree";

/// Most components an array may have. VTK's SCALARS take 1 to 4; FIELD arrays any number,
/// but a mesh array with more than 2^16 components per point is not a scalar field, and the
/// cap keeps `components × tuples` (each count below 2^40) far from overflow.
const MAX_COMPONENTS: usize = 1 << 16;

/// Parses a component count: 1 to [`MAX_COMPONENTS`] (0 components would make an array of
/// no values per point, and once divided the point count by zero: found by fuzzing).
fn components(c: &Cursor, off: usize, w: Option<&str>) -> Result<usize, MeshError> {
    let w = w.unwrap_or("");
    w.parse::<usize>()
        .ok()
        .filter(|n| (1..=MAX_COMPONENTS).contains(n))
        .ok_or_else(|| {
            c.syntax(
                off,
                format!("a number of components from 1 to {MAX_COMPONENTS}"),
                w,
                "give each array at least one component",
            )
        })
}

/// Parses a legacy VTK unstructured grid. `file` names it in messages.
pub fn read(raw: &[u8], file: &str) -> Result<RawMesh, MeshError> {
    let mut r = Reader {
        c: Cursor::new(raw, file),
    };
    let (o, l1) = r.c.line().unwrap_or((0, String::new()));
    let version = l1
        .trim()
        .strip_prefix("# vtk DataFile Version")
        .map(|s| s.trim().to_string())
        .ok_or_else(|| {
            r.c.syntax(o, "'# vtk DataFile Version x.y'", &l1, FIX_HEADER)
        })?;
    let v5 = version.starts_with('5');
    let _title = r.c.line();
    let (o, fmt) = r.c.nonempty_line().ok_or_else(|| {
        r.c.syntax(raw.len(), "ASCII or BINARY", "end of file", FIX_HEADER)
    })?;
    match fmt.trim().to_ascii_uppercase().as_str() {
        "ASCII" => {}
        "BINARY" => r.c.binary = true,
        _ => return Err(r.c.syntax(o, "ASCII or BINARY", &fmt, FIX_HEADER)),
    }

    let mut points: Option<Vec<f64>> = None;
    let mut conn: Option<(Vec<i64>, Vec<i64>)> = None; // (offsets with n+1 entries, connectivity)
    let mut types: Option<Vec<i64>> = None;
    let mut fields: Vec<ScalarField> = Vec::new();
    let mut notes: Vec<String> = Vec::new();
    // Which attribute section we are in: None (dataset), Some(true) point, Some(false) cell.
    let mut section: Option<(bool, usize)> = None;
    let mut saw_dataset = false;

    // The first one-component point array is the natural default scalar.
    let mut natural: Option<usize> = None;
    let mut push_field = |fields: &mut Vec<ScalarField>, name: &str, nc: usize, v: Vec<f64>| {
        if nc == 1 {
            natural.get_or_insert(fields.len());
            fields.push(ScalarField::new(name, v));
            return;
        }
        let n = v.len() / nc;
        let mag = (0..n)
            .map(|i| {
                (0..nc)
                    .map(|c| v[i * nc + c] * v[i * nc + c])
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        fields.push(ScalarField::new(format!("{name}-magnitude"), mag));
        for c in 0..nc {
            let suffix = if nc == 3 {
                ["x", "y", "z"][c].to_string()
            } else {
                c.to_string()
            };
            fields.push(ScalarField::new(
                format!("{name}-{suffix}"),
                (0..n).map(|i| v[i * nc + c]).collect(),
            ));
        }
    };

    while let Some((off, line)) = r.c.nonempty_line() {
        let mut w = line.split_whitespace();
        let key = w.next().unwrap_or("").to_ascii_uppercase();
        match key.as_str() {
            "DATASET" => {
                let kind = w.next().unwrap_or("");
                if !kind.eq_ignore_ascii_case("UNSTRUCTURED_GRID") {
                    return Err(r.c.syntax(
                        off,
                        "DATASET UNSTRUCTURED_GRID",
                        &line,
                        "only unstructured grids hold tetrahedra; convert the data set \
                         (e.g. ParaView's Tetrahedralize filter) and save it as legacy VTK",
                    ));
                }
                saw_dataset = true;
            }
            "POINTS" => {
                let n = num(&r.c, off, w.next(), "number of points")?;
                let ty = r.ty(off, w.next())?;
                points = Some(r.array(ty, 3 * n, "POINTS")?.into_f64());
            }
            "CELLS" => {
                let a = num(&r.c, off, w.next(), "number of cells")?;
                let b = num(&r.c, off, w.next(), "size of the cell list")?;
                if v5 {
                    let (o2, l) = r.c.nonempty_line().unwrap_or((raw.len(), String::new()));
                    let mut ww = l.split_whitespace();
                    if !ww.next().unwrap_or("").eq_ignore_ascii_case("OFFSETS") {
                        return Err(r.c.syntax(
                            o2,
                            "OFFSETS <type>",
                            &l,
                            "VTK 5.x cells are OFFSETS then CONNECTIVITY",
                        ));
                    }
                    let ty = r.ty(o2, ww.next())?;
                    let offs = r.ints(ty, a, "OFFSETS", o2)?;
                    let (o3, l) = r.c.nonempty_line().unwrap_or((raw.len(), String::new()));
                    let mut ww = l.split_whitespace();
                    if !ww.next().unwrap_or("").eq_ignore_ascii_case("CONNECTIVITY") {
                        return Err(r.c.syntax(
                            o3,
                            "CONNECTIVITY <type>",
                            &l,
                            "VTK 5.x cells are OFFSETS then CONNECTIVITY",
                        ));
                    }
                    let ty = r.ty(o3, ww.next())?;
                    let cv = r.ints(ty, b, "CONNECTIVITY", o3)?;
                    conn = Some((offs, cv));
                } else {
                    let flat = r.ints(Ty::I32, b, "CELLS", off)?;
                    let mut offs = Vec::with_capacity(a.min(flat.len()) + 1);
                    let mut cv = Vec::with_capacity(b.saturating_sub(a));
                    offs.push(0);
                    let mut i = 0usize;
                    for cell in 0..a {
                        let m = *flat.get(i).ok_or_else(|| {
                            r.c.syntax(off, format!("the point count of cell {cell} within the {b} values of CELLS"), "end of the cell list", "the CELLS line's size must equal the sum over cells of (1 + points)")
                        })?;
                        if m < 0 || i + 1 + m as usize > flat.len() {
                            return Err(r.c.syntax(off, format!("cell {cell}: {m} point indices within the {b} values of CELLS"), "end of the cell list", "the CELLS line's size must equal the sum over cells of (1 + points)"));
                        }
                        cv.extend_from_slice(&flat[i + 1..i + 1 + m as usize]);
                        offs.push(cv.len() as i64);
                        i += 1 + m as usize;
                    }
                    if i != flat.len() {
                        return Err(r.c.syntax(
                            off,
                            format!("{b} values for {a} cells"),
                            &format!("{} values left over", flat.len() - i),
                            "the CELLS line's size must equal the sum over cells of (1 + points)",
                        ));
                    }
                    conn = Some((offs, cv));
                }
            }
            "CELL_TYPES" => {
                let n = num(&r.c, off, w.next(), "number of cell types")?;
                types = Some(r.ints(Ty::I32, n, "CELL_TYPES", off)?);
            }
            "POINT_DATA" | "CELL_DATA" => {
                let n = num(&r.c, off, w.next(), "number of values")?;
                section = Some((key == "POINT_DATA", n));
            }
            "SCALARS"
            | "VECTORS"
            | "NORMALS"
            | "TENSORS"
            | "TEXTURE_COORDINATES"
            | "COLOR_SCALARS"
            | "FIELD"
            | "LOOKUP_TABLE"
            | "METADATA"
            | "INFORMATION" => {
                let name = w.next().unwrap_or("").to_string();
                let n_sec = section.map_or(0, |s| s.1);
                let is_point = matches!(section, Some((true, _)));
                match key.as_str() {
                    "SCALARS" => {
                        let ty = r.ty(off, w.next())?;
                        let nc = match w.next() {
                            Some(s) => components(&r.c, off, Some(s))?,
                            None => 1,
                        };
                        // LOOKUP_TABLE line (optional in practice).
                        let save = r.c.pos;
                        match r.c.nonempty_line() {
                            Some((_, l))
                                if l.trim_start()
                                    .to_ascii_uppercase()
                                    .starts_with("LOOKUP_TABLE") => {}
                            _ => r.c.pos = save,
                        }
                        let v = r
                            .array(ty, n_sec * nc, &format!("SCALARS {name}"))?
                            .into_f64();
                        if is_point {
                            push_field(&mut fields, &name, nc, v);
                        }
                    }
                    "VECTORS" | "NORMALS" => {
                        let ty = r.ty(off, w.next())?;
                        let v = r.array(ty, 3 * n_sec, &format!("{key} {name}"))?.into_f64();
                        if is_point && key == "VECTORS" {
                            push_field(&mut fields, &name, 3, v);
                        }
                    }
                    "TENSORS" => {
                        let ty = r.ty(off, w.next())?;
                        r.array(ty, 9 * n_sec, &format!("TENSORS {name}"))?;
                    }
                    "TEXTURE_COORDINATES" => {
                        let nc = components(&r.c, off, w.next())?;
                        let ty = r.ty(off, w.next())?;
                        r.array(ty, nc * n_sec, &format!("TEXTURE_COORDINATES {name}"))?;
                    }
                    "COLOR_SCALARS" => {
                        let nc = components(&r.c, off, w.next())?;
                        let ty = if r.c.binary { Ty::U8 } else { Ty::F32 };
                        r.array(ty, nc * n_sec, &format!("COLOR_SCALARS {name}"))?;
                    }
                    "LOOKUP_TABLE" => {
                        let n = num(&r.c, off, w.next(), "table size")?;
                        let ty = if r.c.binary { Ty::U8 } else { Ty::F32 };
                        r.array(ty, 4 * n, &format!("LOOKUP_TABLE {name}"))?;
                    }
                    "METADATA" | "INFORMATION" => {
                        // Skip to the next blank line.
                        while let Some((_, l)) = r.c.line() {
                            if l.trim().is_empty() {
                                break;
                            }
                        }
                    }
                    _ => {
                        // FIELD name n_arrays
                        let narr = num(&r.c, off, w.next(), "number of arrays")?;
                        for _ in 0..narr {
                            let (o2, l) = r.c.nonempty_line().ok_or_else(|| {
                                r.c.syntax(
                                    raw.len(),
                                    format!("an array of FIELD {name}"),
                                    "end of file",
                                    "the file is truncated",
                                )
                            })?;
                            let mut ww = l.split_whitespace();
                            let an = ww.next().unwrap_or("").to_string();
                            if an.eq_ignore_ascii_case("METADATA") {
                                while let Some((_, l)) = r.c.line() {
                                    if l.trim().is_empty() {
                                        break;
                                    }
                                }
                                continue;
                            }
                            let nc = components(&r.c, o2, ww.next())?;
                            let nt = num(&r.c, o2, ww.next(), "tuples")?;
                            let ty = r.ty(o2, ww.next())?;
                            let v = r
                                .array(ty, nc * nt, &format!("FIELD array {an}"))?
                                .into_f64();
                            if is_point {
                                if nt != n_sec {
                                    return Err(r.c.syntax(
                                        o2,
                                        format!("{n_sec} tuples (POINT_DATA {n_sec})"),
                                        &l,
                                        "a point array needs one tuple per point",
                                    ));
                                }
                                push_field(&mut fields, &an, nc, v);
                            }
                        }
                        if section.is_none() {
                            notes.push(format!("dataset-level FIELD {name} skipped"));
                        }
                    }
                }
            }
            _ => {
                return Err(r.c.syntax(
                    off,
                    "a legacy VTK keyword (DATASET, POINTS, CELLS, CELL_TYPES, POINT_DATA, ...)",
                    &line,
                    "the file is corrupt or a count before this point is wrong",
                ));
            }
        }
    }
    if !saw_dataset {
        return Err(r.c.syntax(
            raw.len(),
            "DATASET UNSTRUCTURED_GRID",
            "end of file",
            FIX_HEADER,
        ));
    }
    let pts = points.ok_or_else(|| {
        r.c.syntax(
            raw.len(),
            "a POINTS section",
            "end of file",
            "the file is truncated or not a volume mesh",
        )
    })?;
    let (offs, cv) = conn.ok_or_else(|| {
        r.c.syntax(
            raw.len(),
            "a CELLS section",
            "end of file",
            "the file is truncated or not a volume mesh",
        )
    })?;
    let types = types.ok_or_else(|| {
        r.c.syntax(
            raw.len(),
            "a CELL_TYPES section",
            "end of file",
            "the file is truncated",
        )
    })?;
    let n_cells = offs.len().saturating_sub(1);
    if types.len() != n_cells {
        return Err(MeshError::Inconsistent {
            file: file.into(),
            what: format!("CELL_TYPES has {} entries for {n_cells} cells", types.len()),
            fix: "give one type per cell".into(),
        });
    }
    let n = pts.len() / 3;
    let positions: Vec<[f64; 3]> = pts.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let mut tets = Vec::with_capacity(n_cells);
    let mut origin = Vec::with_capacity(n_cells);
    let mut skipped = 0usize;
    for (cell, &ty) in types.iter().enumerate() {
        let (a, b) = (offs[cell], offs[cell + 1]);
        if a < 0 || b < a || b as usize > cv.len() {
            return Err(MeshError::Inconsistent {
                file: file.into(),
                what: format!(
                    "cell {cell}: offsets {a}..{b} outside the {} connectivity entries",
                    cv.len()
                ),
                fix: "the OFFSETS array must be non-decreasing and end at the connectivity size"
                    .into(),
            });
        }
        let ids = &cv[a as usize..b as usize];
        let want = match ty {
            10 => 4,
            11 | 12 => 8,
            13 => 6,
            14 => 5,
            1..=9 => {
                skipped += 1;
                continue;
            }
            _ => {
                return Err(MeshError::UnsupportedCell {
                    file: file.into(),
                    cell,
                    cell_type: ty,
                    name: cell_type_name(ty),
                });
            }
        };
        if ids.len() != want {
            return Err(MeshError::Inconsistent {
                file: file.into(),
                what: format!(
                    "cell {cell} ({}) has {} points, expected {want}",
                    cell_type_name(ty),
                    ids.len()
                ),
                fix: "fix the cell list".into(),
            });
        }
        let mut g = [0u32; 8];
        for (k, &id) in ids.iter().enumerate() {
            g[k] = RawMesh::check_index(file, n, id, || format!("cell {cell}"))?;
        }
        match ty {
            10 => {
                tets.push([g[0], g[1], g[2], g[3]]);
                origin.push(cell as u32);
            }
            _ => {
                let before = tets.len();
                match ty {
                    11 => split_cone(
                        &[g[0], g[1], g[3], g[2], g[4], g[5], g[7], g[6]],
                        HEX_FACES,
                        &mut tets,
                    ),
                    12 => split_cone(&g, HEX_FACES, &mut tets),
                    13 => split_cone(&g[..6], WEDGE_FACES, &mut tets),
                    _ => split_cone(&g[..5], PYRAMID_FACES, &mut tets),
                }
                origin.extend(std::iter::repeat_n(cell as u32, tets.len() - before));
            }
        }
    }
    if skipped > 0 {
        notes.push(format!(
            "{skipped} 0-D/1-D/2-D cells (vertices, lines, polygons) skipped"
        ));
    }
    let default_field = natural.or(if fields.is_empty() { None } else { Some(0) });
    Ok(RawMesh {
        source: file.into(),
        positions,
        tets,
        fields,
        default_field,
        withheld: Vec::new(),
        records: Records::Cells {
            origin,
            noun: "cell",
        },
        notes,
    })
}
