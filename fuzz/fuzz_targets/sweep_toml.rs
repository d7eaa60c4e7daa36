//! The sweep TOML (`harness::sweep_spec`): read, then expanded into cases. The reader takes
//! a path, so each input is written to a file in a per-process temporary folder.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("ptbench-fuzz-sweep-{}.toml", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    if let Ok(f) = harness::sweep_spec::SweepFile::read(&path) {
        let _ = f.expand();
    }
});
