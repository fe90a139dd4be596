//! Shift-sum refocusing (Ng et al. 2005; thesis Eq. 2.4) and the thesis's optimisations.
//!
//! - [`refocus_reference`]: the scalar oracle, exactly Eq. 2.4 with bilinear interpolation.
//! - [`refocus`] / [`refocus_rects`]: the fast path, full panorama or viewport rectangles only
//!   (thesis 3.2.2), matching the oracle to float rounding.
//! - [`cache`]: the focal cache of pre-rendered slices at k-means depths (thesis 3.2.1).
//! - [`RefocusEngine`]: gaze in, refocused panorama out, with hit/miss and timings.
//!
//! Slopes are in Eq. 2.4 / LFToolbox `Slope` units: view `(u, v)` is shifted by
//! `U s (u / (U - 1) - 1/2)` pixels horizontally and `V s (v / (V - 1) - 1/2)` vertically.

pub mod cache;
mod engine;
mod fast;
mod reference;

pub use engine::*;
pub use fast::{refocus, refocus_rects};
pub use reference::{Edge, horizontal_edge, refocus_reference, refocus_reference_rect};

#[cfg(test)]
mod tests;
