//! The scalar shift-sum reference (thesis Eq. 2.4): the correctness oracle of every fast path.
//!
//! `refocused(x, y) = 1/(U V) * sum_{u,v} view_{u,v}(x + u_shift, y + v_shift)` with the shifts of
//! [`AngularGrid::shift`](crate::AngularGrid::shift) and bilinear interpolation. A full
//! 360-degree panorama wraps horizontally; everything else clamps at the edges (vertically a
//! panorama clamps at the poles), like LFToolbox's `LFFiltShiftSum`.

use crate::error::{LfError, Result};
use crate::image::RgbImage;
use crate::lightfield::{LightField, Projection, ViewData};
use crate::panorama::PixelRect;

/// How a sample coordinate outside the image is brought back in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edge {
    /// Wrap around (the horizontal axis of a full panorama).
    Wrap,
    /// Repeat the border pixel.
    Clamp,
}

impl Edge {
    /// The in-range index for `i` on an axis of `n` pixels.
    #[inline]
    pub fn index(self, i: i64, n: usize) -> usize {
        match self {
            Edge::Wrap => i.rem_euclid(n as i64) as usize,
            Edge::Clamp => i.clamp(0, n as i64 - 1) as usize,
        }
    }
}

/// The horizontal edge rule of a projection: wrap for a full panorama, clamp otherwise.
pub fn edge_rule(projection: &Projection) -> Edge {
    if projection.wraps_horizontally() {
        Edge::Wrap
    } else {
        Edge::Clamp
    }
}

/// The horizontal edge rule of a light field ([`edge_rule`] of its projection).
pub fn horizontal_edge(lf: &LightField) -> Edge {
    edge_rule(lf.projection())
}

/// Largest accepted `|slope|`: a shift of this many pixels per view is far beyond any image.
pub const MAX_SLOPE: f64 = 1.0e4;

/// Rejects non-finite or absurd slopes before they reach integer pixel offsets.
pub fn check_slope(slope: f64) -> Result<()> {
    if slope.is_finite() && slope.abs() <= MAX_SLOPE {
        Ok(())
    } else {
        Err(LfError::Invalid(format!(
            "refocus slope must be a finite number within +-{MAX_SLOPE}, got {}",
            crate::error::Num(slope)
        )))
    }
}

/// Refocuses the whole image at `slope`, one pixel and one view at a time, in `f64`.
pub fn refocus_reference(lf: &LightField, slope: f64) -> Result<RgbImage> {
    let mut out = RgbImage::new(lf.width(), lf.height());
    refocus_reference_rect(
        lf,
        slope,
        PixelRect::full(lf.width(), lf.height()),
        &mut out,
    )?;
    Ok(out)
}

/// Refocuses the pixels of `rect` into `out` (a `W x H` image), leaving the rest untouched.
pub fn refocus_reference_rect(
    lf: &LightField,
    slope: f64,
    rect: PixelRect,
    out: &mut RgbImage,
) -> Result<()> {
    refocus_reference_aperture_rect(lf, slope, f64::INFINITY, rect, out)
}

/// Whether view `(u, v)` lies within a synthetic aperture of `radius` angular steps around the
/// grid's centre (Chebyshev distance: a square aperture, like the grid).
pub fn in_aperture(grid: crate::AngularGrid, u: usize, v: usize, radius: f64) -> bool {
    let du = (u as f64 - (grid.u as f64 - 1.0) / 2.0).abs();
    let dv = (v as f64 - (grid.v as f64 - 1.0) / 2.0).abs();
    du.max(dv) <= radius + 1e-9
}

/// Refocuses with a smaller synthetic aperture: only the views within `radius` angular steps
/// of the centre ([`in_aperture`]) are averaged, each at its Eq. 2.4 shift in the full grid, so
/// the focal plane stays where `slope` puts it and the depth of field grows as the aperture
/// shrinks. `radius = inf` is [`refocus_reference`].
pub fn refocus_reference_aperture(lf: &LightField, slope: f64, radius: f64) -> Result<RgbImage> {
    let mut out = RgbImage::new(lf.width(), lf.height());
    refocus_reference_aperture_rect(
        lf,
        slope,
        radius,
        PixelRect::full(lf.width(), lf.height()),
        &mut out,
    )?;
    Ok(out)
}

/// [`refocus_reference_aperture`] for the pixels of `rect`.
pub fn refocus_reference_aperture_rect(
    lf: &LightField,
    slope: f64,
    radius: f64,
    rect: PixelRect,
    out: &mut RgbImage,
) -> Result<()> {
    if radius.is_nan() || radius < 0.0 {
        return Err(LfError::Invalid(format!(
            "aperture radius must be at least 0 angular steps, got {radius}"
        )));
    }
    check_slope(slope)?;
    check_output(lf, out)?;
    let rect = clip(rect, lf.width(), lf.height());
    let (w, h) = (lf.width(), lf.height());
    let grid = lf.grid();
    let ex = horizontal_edge(lf);
    let n = lf.samples_per_view();
    let sample = |layer: usize, x: usize, y: usize, c: usize| -> f64 {
        let i = layer * n + (y * w + x) * 3 + c;
        match lf.views() {
            ViewData::U8(s) => s.as_slice()[i] as f64 / 255.0,
            ViewData::F32(s) => s.as_slice()[i] as f64,
        }
    };
    let used = (0..grid.v)
        .flat_map(|v| (0..grid.u).map(move |u| (u, v)))
        .filter(|&(u, v)| in_aperture(grid, u, v, radius))
        .count();
    let inv = 1.0 / used as f64;
    for y in rect.y0..rect.y1 {
        for x in rect.x0..rect.x1 {
            let mut acc = [0.0f64; 3];
            for v in 0..grid.v {
                for u in 0..grid.u {
                    if !in_aperture(grid, u, v, radius) {
                        continue;
                    }
                    let (su, sv) = grid.shift(u, v, slope);
                    let sx = x as f64 + su;
                    let sy = y as f64 + sv;
                    let (x0, y0) = (sx.floor(), sy.floor());
                    let (fx, fy) = (sx - x0, sy - y0);
                    let xa = ex.index(x0 as i64, w);
                    let xb = ex.index(x0 as i64 + 1, w);
                    let ya = Edge::Clamp.index(y0 as i64, h);
                    let yb = Edge::Clamp.index(y0 as i64 + 1, h);
                    let layer = grid.index(u, v);
                    for (c, a) in acc.iter_mut().enumerate() {
                        let top =
                            (1.0 - fx) * sample(layer, xa, ya, c) + fx * sample(layer, xb, ya, c);
                        let bottom =
                            (1.0 - fx) * sample(layer, xa, yb, c) + fx * sample(layer, xb, yb, c);
                        *a += (1.0 - fy) * top + fy * bottom;
                    }
                }
            }
            out.set_pixel(
                x,
                y,
                [
                    (acc[0] * inv) as f32,
                    (acc[1] * inv) as f32,
                    (acc[2] * inv) as f32,
                ],
            );
        }
    }
    Ok(())
}

/// Fails unless `out` has the light field's size.
pub(crate) fn check_output(lf: &LightField, out: &RgbImage) -> Result<()> {
    if (out.width, out.height) != (lf.width(), lf.height()) {
        return Err(LfError::Invalid(format!(
            "output image is {}x{}, the light field's views are {}x{}",
            out.width,
            out.height,
            lf.width(),
            lf.height()
        )));
    }
    Ok(())
}

/// A rect clipped to a `w x h` image.
pub(crate) fn clip(r: PixelRect, w: usize, h: usize) -> PixelRect {
    PixelRect {
        x0: r.x0.min(w),
        y0: r.y0.min(h),
        x1: r.x1.min(w),
        y1: r.y1.min(h),
    }
}
