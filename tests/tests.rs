//! ptbench integration tests: one binary, one module per area.

/// `exact` against the independent golden values.
mod segment_exact;
/// Transfer functions: parsing, evaluation, error messages.
mod tf;
