//! View synthesis from reference views with depth, in the manner of MPEG's Reference View
//! Synthesizer (RVS 4; thesis 2.3.1 and 4.1.2): the selected views of a 3DoF+ capture become
//! the image the viewer sees at their head pose.
//!
//! [`synthesize_reference`] is the straightforward reference (one thread, clear code, `f64`);
//! [`synthesize`] and [`Synthesizer`] are the fast path (all cores, bands of target rows that
//! stay in the cache, buffers kept between frames; see [`Synthesizer::synthesize_into`]), held
//! to the reference by the tests. The method, as both implement it:
//!
//! 1. **Warp** each reference view as a triangle mesh: every pixel centre with a valid depth is
//!    a vertex, unprojected with the reference camera and projected with the target's
//!    ([`Camera::unproject`], [`Camera::project`], MPEG conventions); each 2 x 2 quad of
//!    vertices gives two triangles. A full 360-degree reference also joins its last column to
//!    its first (the seam stitch; the poles of a full sphere are stitched too, see below), and a
//!    triangle that straddles a 360-degree target's seam is
//!    drawn on both sides. Triangles with a vertex the target cannot see (behind a perspective
//!    camera, more than a few pixels outside an equirectangular range) or whose winding flips
//!    (seen from behind) are dropped; triangles across the edge of a partial equirectangular
//!    target are drawn up to the edge.
//! 2. **Rasterize** at pixel centres with barycentric interpolation of colour and depth.
//!    Vertices are snapped to 1/256 pixel and edge functions are exact integers with the
//!    top-left fill rule, so a pixel centre on an edge shared by two triangles is drawn once
//!    and never missed.
//! 3. **Triangle quality** from stretch, as RVS: `q = clamp(10000 - 1000 L, 1, 10000)` with `L`
//!    the longest edge, measured against the view's median triangle (scaled to RVS's
//!    same-resolution diagonal of sqrt 2 pixels, so a target of another resolution keeps the
//!    formula's meaning; on equirectangular targets horizontal steps count times the cosine
//!    of the latitude, so triangles near a pole are not taken for stretched), so the long
//!    triangles that span a depth discontinuity lose to real
//!    surfaces. A triangle more than [`MAX_STRETCH`] times the median is not drawn at all:
//!    where RVS would smear foreground and background colours across a disocclusion, this
//!    leaves a hole for the other views or the inpainting. Within one view a soft depth test
//!    keeps a new fragment when `(z_new / z_old)^3 q_old < q_new` (the nearer wins unless it is
//!    much worse).
//! 4. **Blend** the warped views with weights `(q / z)^BlendingFactor` (RVS's default
//!    factor 5): near, well-sampled surfaces dominate. Views are processed in a canonical order
//!    (by name, then pose), so the result does not depend on the order of the inputs.
//! 5. **Inpaint** what no view covers ([`Inpaint`]): by default from the background side of each
//!    hole (the nearest covered pixels left, right, above and below; of those, the ones whose
//!    depth is within 5 % of the farthest are averaged, inverse-distance weighted), because a
//!    disocclusion hole uncovers what lies behind the foreground that caused it; RVS's own fill
//!    from the nearest covered pixel is [`Inpaint::Nearest`].
//!
//! Outputs ([`Synthesis`]): colour, depth (metres, the target camera's convention: radial for
//! equirectangular, forward for perspective) and the coverage mask before inpainting.
//!
//! The poles of a full-sphere (360 x 180 degree) reference are stitched too: above the first
//! row's pixel centres and below the last's there is no sample, so each pole is a vertex
//! straight up (down) at the mean depth of that row, coloured with its mean colour, joined to
//! the row by a fan of triangles; a target looking up or down at the rig's poles has no hole
//! there. Known limit: a triangle around a 360 x 180-degree *target's* own pole is no triangle
//! in its equirectangular image, so part of the target's first and last pixel rows can be left
//! to the inpainting (a target pitched 70 degrees inside a Classroom-like rig: 0.47 % of its
//! pixels, all in those two rows).

use crate::image::RgbImage;
use crate::mpeg::Camera;

/// RVS's default `BlendingFactor`.
pub const DEFAULT_BLENDING_FACTOR: f64 = 5.0;

/// One reference view: its camera, colour and depth.
#[derive(Clone, Copy, Debug)]
pub struct SourceView<'a> {
    /// The camera (its resolution must be the images' size).
    pub camera: &'a Camera,
    /// Colour, `W x H` RGB in 0..1.
    pub color: &'a RgbImage,
    /// Depth in metres, row-major `W x H`, in the camera's convention (radial for ERP, forward
    /// for perspective); NaN, infinite or non-positive samples are invalid (no geometry there).
    pub depth: &'a [f32],
}

/// How pixels that no view covers are filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Inpaint {
    /// Left as they are: black, depth `+inf`.
    None,
    /// RVS's fill: the colour and depth of the nearest covered pixel along the row or column.
    Nearest,
    /// From the background side of the hole (the default; see the module docs).
    #[default]
    Background,
}

/// Settings of the synthesizer.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct SynthSettings {
    /// RVS's `BlendingFactor`: the exponent of the blending weight `(q / z)^f`; default 5.
    pub blending_factor: f64,
    /// Hole filling.
    pub inpaint: Inpaint,
}

impl Default for SynthSettings {
    fn default() -> Self {
        Self {
            blending_factor: DEFAULT_BLENDING_FACTOR,
            inpaint: Inpaint::default(),
        }
    }
}

/// A synthesized view.
#[derive(Clone, Debug, PartialEq)]
pub struct Synthesis {
    /// Colour after blending and inpainting.
    pub color: RgbImage,
    /// Depth in metres (the target's convention), blended with the colour's weights; inpainted
    /// pixels take the depth of the pixels they were filled from; `+inf` where nothing is known.
    pub depth: Vec<f32>,
    /// Whether a view covered the pixel (before inpainting), row-major.
    pub covered: Vec<bool>,
}

impl Default for Synthesis {
    /// An empty synthesis (0 x 0), to be filled by [`Synthesizer::synthesize_into`].
    fn default() -> Self {
        Self {
            color: RgbImage::new(0, 0),
            depth: Vec::new(),
            covered: Vec::new(),
        }
    }
}

impl Synthesis {
    /// The fraction of target pixels some view covered (before inpainting), in 0..=1.
    pub fn coverage(&self) -> f64 {
        let n = self.covered.iter().filter(|&&c| c).count();
        n as f64 / self.covered.len().max(1) as f64
    }
}

mod fast;
pub mod focus;
mod method;
mod reference;
pub use fast::{BAND, Lanes, MEDIAN_ROWS, SEGMENT, SynthTimings, Synthesizer, synthesize};
pub use method::MAX_STRETCH;
pub use reference::synthesize_reference;

#[cfg(test)]
mod tests;
