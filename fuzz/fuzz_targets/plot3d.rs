//! PLOT3D grid and solution: the input is `len (u32 LE) | xyz[len] | q` (no `q` when the
//! rest is empty), then validation.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() < 4 {
        return;
    }
    let n = (u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize).min(data.len() - 4);
    let (xyz, q) = data[4..].split_at(n);
    let q = (!q.is_empty()).then_some((q, "fuzz.q"));
    if let Ok(raw) = renderers::io::plot3d::read(xyz, "fuzz.xyz", q) {
        let _ = renderers::mesh::Mesh::build(raw, None);
    }
});
