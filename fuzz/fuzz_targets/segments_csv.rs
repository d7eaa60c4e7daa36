//! The segment CSV that `ptbench integrate --segments` reads. The reader takes a path, so
//! each input is written to a file in the temporary folder.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("ptbench-fuzz-seg-{}.csv", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let _ = harness::integrate::read_segments(&path);
});
