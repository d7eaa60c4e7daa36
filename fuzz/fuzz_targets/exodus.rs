//! Exodus II (netCDF-3 classic / 64-bit offset), then validation.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(raw) = renderers::io::exodus::read(data, "fuzz.ex2") {
        let _ = renderers::mesh::Mesh::build(raw, None);
    }
});
