//! ptbench integration tests: one binary, one module per area.

/// `exact` against the independent golden values.
mod segment_exact;

/// `analytic` against `exact` and the golden values; knot-splitting cases.
mod segment_analytic;

/// `partial` against `exact` per Ψ-table size and precision; the table itself.
mod segment_partial;

/// Property tests of SPEC §1's invariants for exact, analytic, partial and stein.
mod segment_props;
