//! Pre-integration tables (SPEC §2): the 2D `ρ̄` table with its `1 − exp` lookup, the
//! polynomial colour coefficient tables of `poly0`…`poly4`, the 3D table of `preint3d`,
//! their precision emulation ([`precision`]) and their builds ([`slices`]).
//!
//! Layouts are texture layouts (row-major, `Sf` fastest, RGBA interleaved) so that the GPU
//! backend can upload them unchanged.

pub mod fit;
pub mod outside;
mod poly;
pub mod precision;
pub mod preint3d;
pub mod rhobar;
pub mod slices;
mod spec;

pub use poly::{
    LSQ_NODES, MAX_ORDER, PolyBuildReport, PolyFit, PolyMethod, chromaticity_limit,
    chromaticity_limit_grid,
};
pub use preint3d::{LOG_AXIS_KNEE, Preint3dMethod, Preint3dParams, slice_thickness};
pub use rhobar::{EXP_X_MAX, ExpTable, RhoBarTable, one_minus_exp_f32};
pub use slices::{
    BuildReport, GPU_BUILD_NEEDS_DEVICE, SliceCacheCounters, SliceError, Slices, build_slices,
    cold, compare_to_direct, slice_cache_counters,
};
pub use spec::{Build, Fit, LAxis, Precision, SteinFilter, TableSpec};

/// Entries of the 1D `1 − exp(−x)` table.
pub const EXP_TABLE_SIZE: usize = 4096;

/// Where a table method gets its thickness slices: `(tf, n, ls)` ↦ the slices of
/// thicknesses `ls` on the `n × n` scalar grid over the TF's domain (the layout of
/// [`Slices`]) and their build report. [`build_slices`] with the spec's build by default;
/// `renderers::gpu` passes its GPU build (`--build gpu`) through
/// [`crate::Method::build_with_slices`].
pub type SliceSource<'a> = dyn FnMut(
        &crate::TransferFunction,
        usize,
        &[f64],
    ) -> Result<(std::sync::Arc<Slices>, BuildReport), TableError>
    + 'a;

/// Why a table could not be built.
#[derive(thiserror::Error, Debug)]
#[non_exhaustive]
pub enum TableError {
    /// An option is out of range.
    #[error("invalid table option: {0}")]
    BadOption(String),
    /// A combination of options that this table does not support.
    #[error("unsupported table option: {0}")]
    Unsupported(String),
}
