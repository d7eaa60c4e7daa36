//! Legacy VTK, ASCII and binary (one reader; the header says which), then validation.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(raw) = renderers::io::vtk::read(data, "fuzz.vtk") {
        let _ = renderers::mesh::Mesh::build(raw, None);
    }
});
