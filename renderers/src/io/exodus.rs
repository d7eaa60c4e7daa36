//! Exodus II meshes stored as netCDF-3 (classic `CDF\x01` or 64-bit-offset `CDF\x02`),
//! through a small netCDF-3 header reader (the format is public and fixed: Unidata's
//! "NetCDF Classic Format Specification"); no system library is needed. netCDF-4/HDF5
//! Exodus files are not read.
//!
//! Reads `coord` (or `coordx/y/z`), every element block `connectN` of type HEX8 (split
//! into 6 tetrahedra conformingly by [`split_hex`], whose rule, the
//! diagonal through the smallest global node id, makes neighbours agree) or TETRA/TET4,
//! and the nodal variables of the first time step (`vals_nod_var` or `vals_nod_varN`,
//! named by `name_nod_var`). The default scalar is the first nodal variable.

use super::vtk::split_hex;
use crate::mesh::{MeshError, RawMesh, Records, ScalarField};

#[derive(Clone, Debug)]
struct Var {
    name: String,
    dims: Vec<usize>,
    ty: u32,
    begin: u64,
    attrs: Vec<(String, Vec<u8>)>,
}

struct Nc<'a> {
    raw: &'a [u8],
    pos: usize,
    file: &'a str,
}

impl<'a> Nc<'a> {
    fn err(&self, what: &str) -> MeshError {
        MeshError::Syntax {
            file: self.file.into(),
            at: format!("byte {}", self.pos),
            expected: what.into(),
            found: "other bytes".into(),
            fix: "the netCDF header is corrupt".into(),
        }
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], MeshError> {
        // A position past the end (a variable's `begin` offset beyond the file) is an error
        // even for an empty read (found by fuzzing: `n = 0` there sliced out of range).
        if self.pos > self.raw.len() || self.raw.len() - self.pos < n {
            return Err(MeshError::Truncated {
                file: self.file.into(),
                what: what.into(),
                offset: self.pos as u64,
                needed: n as u64,
                len: self.raw.len() as u64,
            });
        }
        let s = &self.raw[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, MeshError> {
        let b = self.take(4, what)?;
        Ok(u32::from_be_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self, what: &str) -> Result<u64, MeshError> {
        let b = self.take(8, what)?;
        Ok(u64::from_be_bytes(b.try_into().unwrap_or([0; 8])))
    }
    fn name(&mut self) -> Result<String, MeshError> {
        let n = self.u32("name length")? as usize;
        let b = self.take(n, "name")?;
        let s = String::from_utf8_lossy(b).to_string();
        self.take((4 - n % 4) % 4, "name padding")?;
        Ok(s)
    }
    fn list_header(&mut self, tag: u32, what: &str) -> Result<usize, MeshError> {
        let t = self.u32(what)?;
        let n = self.u32(what)? as usize;
        if t == 0 && n == 0 {
            return Ok(0);
        }
        if t != tag {
            return Err(self.err(what));
        }
        Ok(n)
    }
    fn attrs(&mut self) -> Result<Vec<(String, Vec<u8>)>, MeshError> {
        let n = self.list_header(0x0C, "attribute list")?;
        let mut out = Vec::with_capacity(n.min(64));
        for _ in 0..n {
            let name = self.name()?;
            let ty = self.u32("attribute type")?;
            let cnt = self.u32("attribute length")? as usize;
            let sz = type_size(ty)
                .ok_or_else(|| self.err("a netCDF-3 type (1..6)"))?
                .saturating_mul(cnt);
            let v = self.take(sz, "attribute values")?.to_vec();
            self.take((4 - sz % 4) % 4, "attribute padding")?;
            out.push((name, v));
        }
        Ok(out)
    }
}

fn type_size(ty: u32) -> Option<usize> {
    Some(match ty {
        1 | 2 => 1,
        3 => 2,
        4 | 5 => 4,
        6 => 8,
        _ => return None,
    })
}

/// Reads an Exodus II (netCDF-3) mesh.
pub fn read(raw: &[u8], file: &str) -> Result<RawMesh, MeshError> {
    let mut c = Nc { raw, pos: 0, file };
    let magic = c.take(4, "netCDF magic")?;
    let v2 = magic[3] == 2;
    let _numrecs = c.u32("record count")?;
    let nd = c.list_header(0x0A, "dimension list")?;
    let mut dims: Vec<(String, usize)> = Vec::with_capacity(nd.min(raw.len() / 8));
    for _ in 0..nd {
        let n = c.name()?;
        let len = c.u32("dimension length")? as usize;
        dims.push((n, len));
    }
    let _gatts = c.attrs()?;
    let nv = c.list_header(0x0B, "variable list")?;
    let mut vars = Vec::with_capacity(nv.min(raw.len() / 8));
    for _ in 0..nv {
        let name = c.name()?;
        let k = c.u32("variable rank")? as usize;
        let mut vd = Vec::with_capacity(k.min(16));
        for _ in 0..k {
            let id = c.u32("dimension id")? as usize;
            vd.push(id);
        }
        let attrs = c.attrs()?;
        let ty = c.u32("variable type")?;
        let _vsize = c.u32("variable size")?;
        let begin = if v2 {
            c.u64("offset")?
        } else {
            c.u32("offset")? as u64
        };
        vars.push(Var {
            name,
            dims: vd,
            ty,
            begin,
            attrs,
        });
    }
    let bad = |what: String| MeshError::Inconsistent {
        file: file.into(),
        what,
        fix: "this does not look like an Exodus II mesh".into(),
    };
    let find = |n: &str| vars.iter().find(|v| v.name == n);
    // Shape of a variable; a leading record dimension (length 0) reads as one record.
    let shape = |v: &Var| -> Vec<usize> {
        v.dims
            .iter()
            .map(|&d| dims.get(d).map_or(0, |x| x.1).max(1))
            .collect()
    };
    let read_f64 = |v: &Var| -> Result<Vec<f64>, MeshError> {
        let n = shape(v)
            .iter()
            .try_fold(1usize, |a, &b| a.checked_mul(b))
            .unwrap_or(usize::MAX);
        let sz = type_size(v.ty).unwrap_or(0);
        let mut cc = Nc {
            raw,
            pos: v.begin as usize,
            file,
        };
        let b = cc.take(n.saturating_mul(sz), &format!("variable {}", v.name))?;
        Ok(match v.ty {
            5 => b
                .chunks_exact(4)
                .map(|x| f32::from_be_bytes([x[0], x[1], x[2], x[3]]) as f64)
                .collect(),
            6 => b
                .chunks_exact(8)
                .map(|x| f64::from_be_bytes(x.try_into().unwrap_or([0; 8])))
                .collect(),
            4 => b
                .chunks_exact(4)
                .map(|x| i32::from_be_bytes([x[0], x[1], x[2], x[3]]) as f64)
                .collect(),
            _ => {
                return Err(bad(format!(
                    "variable {} has an unexpected type {}",
                    v.name, v.ty
                )));
            }
        })
    };

    let coords: Vec<Vec<f64>> = if let Some(v) = find("coord") {
        let s = shape(v);
        let all = read_f64(v)?;
        if s.len() != 2 || s[0] != 3 {
            return Err(bad(format!(
                "coord has shape {s:?}; only 3-D meshes are read"
            )));
        }
        all.chunks_exact(s[1]).map(|x| x.to_vec()).collect()
    } else {
        let mut out = Vec::new();
        for n in ["coordx", "coordy", "coordz"] {
            out.push(read_f64(
                find(n).ok_or_else(|| bad(format!("no coord or {n} variable")))?,
            )?);
        }
        out
    };
    let n = coords[0].len();
    if n == 0 || coords.iter().any(|c| c.len() != n) {
        return Err(bad(
            "the coordinate arrays are empty or of different lengths".into(),
        ));
    }
    let positions: Vec<[f64; 3]> = (0..n)
        .map(|i| [coords[0][i], coords[1][i], coords[2][i]])
        .collect();

    let mut tets = Vec::new();
    let mut origin = Vec::new();
    let mut elem_base = 0usize;
    for b in 1.. {
        let Some(v) = find(&format!("connect{b}")) else {
            break;
        };
        let s = shape(v);
        let ids = read_f64(v)?;
        let ty = v
            .attrs
            .iter()
            .find(|a| a.0 == "elem_type")
            .map(|a| {
                String::from_utf8_lossy(&a.1)
                    .trim_end_matches('\0')
                    .to_ascii_uppercase()
            })
            .unwrap_or_default();
        let per = *s.get(1).unwrap_or(&0);
        let is_hex = ty.starts_with("HEX") && per == 8;
        let is_tet = ty.starts_with("TET") && per >= 4;
        if !is_hex && !is_tet {
            return Err(MeshError::Inconsistent {
                file: file.into(),
                what: format!(
                    "element block connect{b} has type '{ty}' with {per} nodes per element"
                ),
                fix: "only HEX8 and TETRA element blocks are read; tetrahedralise the mesh first"
                    .into(),
            });
        }
        for (e, el) in ids.chunks_exact(per).enumerate() {
            let ge = elem_base + e;
            let mut g = [0u32; 8];
            for k in 0..per.min(8) {
                // Exodus node ids are 1-based. (Saturating: an id of -1e300 saturates to
                // i64::MIN, and subtracting 1 overflowed; found by fuzzing.)
                g[k] = RawMesh::check_index(file, n, (el[k] as i64).saturating_sub(1), || {
                    format!("element {ge} (block connect{b}, 1-based node id {})", el[k])
                })?;
            }
            if is_hex {
                for t in split_hex(g) {
                    tets.push(t);
                    origin.push(ge as u32);
                }
            } else {
                tets.push([g[0], g[1], g[2], g[3]]);
                origin.push(ge as u32);
            }
        }
        elem_base += s[0];
    }
    let notes = Vec::new();

    // Nodal variable names.
    let mut names: Vec<String> = Vec::new();
    if let Some(v) = find("name_nod_var") {
        let s = shape(v);
        let mut cc = Nc {
            raw,
            pos: v.begin as usize,
            file,
        };
        let len = s
            .iter()
            .try_fold(1usize, |a, &b| a.checked_mul(b))
            .unwrap_or(usize::MAX);
        let b = cc.take(len, "name_nod_var")?;
        if s.len() == 2 && s[1] > 0 {
            names = b
                .chunks_exact(s[1])
                .map(|x| {
                    String::from_utf8_lossy(x)
                        .trim_end_matches('\0')
                        .trim()
                        .to_string()
                })
                .collect();
        }
    }
    let mut fields = Vec::new();
    if let Some(v) = find("vals_nod_var") {
        let all = read_f64(v)?;
        for (i, chunk) in all.chunks_exact(n).enumerate() {
            let nm = names
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("nodal{}", i + 1));
            fields.push(ScalarField::new(nm, chunk.to_vec()));
        }
    } else {
        for i in 1.. {
            let Some(v) = find(&format!("vals_nod_var{i}")) else {
                break;
            };
            let vals = read_f64(v)?;
            let nm = names
                .get(i - 1)
                .cloned()
                .unwrap_or_else(|| format!("nodal{i}"));
            fields.push(ScalarField::new(nm, vals[..n.min(vals.len())].to_vec()));
        }
    }
    let default_field = if fields.is_empty() { None } else { Some(0) };
    Ok(RawMesh {
        source: file.into(),
        positions,
        tets,
        fields,
        default_field,
        withheld: Vec::new(),
        records: Records::Cells {
            origin,
            noun: "element",
        },
        notes,
    })
}
