//! Segment-method throughput (criterion). PLACEHOLDER: filled in by the benchmarks work.
fn main() {}
