//! The `ptbench` command.
fn main() {}
