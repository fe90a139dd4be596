//! Light-field algorithm core of the light-field VR suite: no Bevy, testable everywhere.
//!
//! - [`lightfield`]: the data model (`U x V` sub-aperture views, projection, calibration, depth).
//! - [`io`]: readers and writers (manifest folders, HCI 4D benchmark, Lytro folders, packed
//!   memory-mapped files, depth maps in EXR/PFM/16-bit PNG).
//! - [`depth`]: disparity estimated from the views (plane sweep, guided cost filtering), the
//!   HCI benchmark's metrics, and the cached estimate that gives a capture without depth one.
//! - [`resample`]: integer down-scaling of light fields (views, depth, calibration).
//! - [`render`]: a deterministic ground-truth ray tracer for analytic scenes with exact depth.
//! - [`builtin`]: the built-in data by name (`lab`, `museum`), and the cache of rendered light
//!   fields and datasets it and the CLI share ([`builtin::cached`]).
//! - [`panorama`]: the one panorama convention: directions, equirectangular and pinhole display
//!   mappings ([`panorama::Display`]), gaze to pixel (thesis Eq. 3.1-3.3) and viewports.
//! - [`metrics`]: image quality of synthesized views (PSNR, luma PSNR, WS-PSNR, SSIM).
//! - [`mpeg`]: MPEG (RVS/TMIV) camera files, depth coding and 3D warping (thesis 4.2.1).
//! - [`mvd`]: multi-view + depth datasets in the MPEG format, rendered by [`render`].
//! - [`refocus`]: shift-sum refocusing (thesis Eq. 2.4), its fast path, viewport rendering, the
//!   focal cache (thesis 3.2.1) and the [`refocus::RefocusEngine`].
//! - [`select`]: 3DoF+ view selection on coverage masks: hole filtering (thesis Alg. 1), greedy
//!   maximum coverage (Alg. 2) with temporal coherence, brute-force optimal, pixel importance.
//! - [`synth`]: RVS-style view synthesis from reference views with depth (triangle warp,
//!   soft depth test, blending, inpainting).
//! - [`pose`]: the one pose type (MPEG axes and angles) and its conversions to Bevy's frame.
//! - [`simd`]: CPU capability tokens, the proof an AVX2 kernel needs to be called safely.
//! - [`stats`]: the one mean, median, quantile and summary, run timing, and the seeded RNG.
//! - [`trace`]: head-pose traces (the RVS pose-trace CSV) and a seeded trace generator.
//! - `test_support` (feature `test-support`, for tests): scratch folders, approximate equality
//!   and fixtures.
//! - [`test_data`]: where tests find third-party data (`LFVR_TEST_DATA`); none is needed.
//!
//! The Bevy plugins and the `lfvr` CLI call this crate; every GPU pass has its CPU reference here.

pub mod atomic;
pub mod builtin;
pub mod depth;
pub mod error;
pub mod image;
pub mod io;
pub mod lightfield;
pub mod memory;
pub mod metrics;
pub mod mpeg;
pub mod mvd;
pub mod panorama;
pub mod pose;
pub mod refocus;
pub mod render;
pub mod resample;
pub mod select;
pub mod simd;
pub mod stats;
pub mod synth;
pub mod test_data;
#[cfg(any(test, feature = "test-support"))]
pub mod test_support;
pub mod trace;

pub use error::{LfError, RefocusError, Result, SelectionError, SynthError};
pub use image::RgbImage;
pub use lightfield::{
    AngularGrid, Calibration, DepthKind, DepthMap, LightField, Projection, Store, ViewData,
};
