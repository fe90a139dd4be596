//! Shift-sum refocusing (Ng et al. 2005; thesis Eq. 2.4) and the thesis's optimisations.
//!
//! - [`refocus_reference`]: the scalar oracle, exactly Eq. 2.4 with bilinear interpolation.
//! - [`refocus`] / [`refocus_rects`]: the fast path, full panorama or viewport rectangles only
//!   (thesis 3.2.2), matching the oracle within [`fast_error_bound`] (float rounding for float
//!   views, a planned bound of at most half a level for the fixed-point kernel of 8-bit views).
//! - [`cache`]: the focal cache of pre-rendered slices at k-means depths (thesis 3.2.1).
//! - [`policy`]: the one refocus policy (settings, gaze depth, slice table, hit/miss decision)
//!   that the CPU engine and the GPU plugin both execute.
//! - [`RefocusEngine`]: gaze in, refocused panorama out, with hit/miss and timings.
//! - [`protocol`]: the thesis's random-gaze protocol (3.3.2) of the benchmarks and experiments.
//! - [`focus_filter`]: optional saccade filter and smooth accommodation between gaze and focus.
//!
//! Slopes are in Eq. 2.4 / LFToolbox `Slope` units: the refocused pixel `(x, y)` averages view
//! `(u, v)` at `(x + U s (u / (U - 1) - 1/2), y + V s (v / (V - 1) - 1/2))`, exactly as
//! LFToolbox's `LFFiltShiftSum` resamples with `interpn(.., vv + VOffset, uu + UOffset)`.

pub mod cache;
mod engine;
mod fast;
pub mod focus_filter;
pub mod policy;
pub mod protocol;
mod reference;

pub use engine::*;
pub use fast::{FLOAT_ERROR_BOUND, fast_error_bound, refocus, refocus_rects, refocus_rects_f32};
pub use policy::{CacheOutcome, PolicySettings, RefocusMode};
pub use reference::{
    Edge, MAX_SLOPE, check_slope, edge_rule, horizontal_edge, in_aperture, refocus_reference,
    refocus_reference_aperture, refocus_reference_aperture_rect, refocus_reference_rect,
};

#[cfg(test)]
mod tests;
