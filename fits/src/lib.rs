//! # fits — the mathematics of ptbench
//!
//! Transfer functions ([`tf`]), the ray integral of one segment ([`exact`], [`analytic`]),
//! the approximations the 2002 slides and later work use ([`stein`], [`tables`],
//! [`partial`]), all behind one small trait ([`SegmentMethod`]) and one registry
//! ([`methods::METHODS`]). This crate never depends on a renderer or on wgpu.
//!
//! # Brief overview
//!
//! ```
//! use fits::{Method, SegmentMethod, TableSpec, tf};
//! let tf = tf::builtin("smooth").unwrap();
//! let exact = Method::build("exact", &tf, &TableSpec::default()).unwrap();
//! let rgba = exact.integrate(0.2, 0.7, 0.5);
//! assert!(rgba.a > 0.0 && rgba.a < 1.0);
//! ```

pub mod adaptive;
pub mod analytic;
pub mod exact;
pub mod fastmath;
pub mod methods;
pub mod partial;
pub mod segment;
pub mod simd;
pub mod special;
pub mod stein;
pub mod streams;
pub mod tables;
pub mod tf;

pub use methods::{
    METHODS, Method, MethodDesc, MethodError, MethodKind, MethodVisitor, method_desc,
};
pub use segment::{Rgba, Segment, SegmentMethod};
pub use tables::{Build, Fit, LAxis, Precision, SteinFilter, TableSpec};
pub use tf::TransferFunction;
