//! ptbench integration tests: one binary, one module per area.

/// `exact` against the independent golden values.
mod segment_exact;

/// `poly0`…`poly4` (fits, the `ρ̄` and `1 − exp` tables) against `exact`; SPEC §1 invariants.
mod tables_poly;

/// Limited-precision tables: quantisation helpers, format ordering, coefficient normalisation.
mod precision;
