//! The rules both synthesizers follow, in one place: the input checks, the projection
//! camera of a partial equirectangular target, the vertex snapping and warp of a point, the
//! pole vertices of a full-sphere reference, the triangle quality, the canonical view order,
//! the blending weight and the inpainting's fill of one pixel (the module docs of
//! [`crate::synth`] state the method). The reference ([`super::reference`]) and the fast path
//! ([`super::fast`]) call these and never restate them.

use super::{Inpaint, SourceView, SynthSettings};
use crate::error::{Result, SynthError};
use crate::image::RgbImage;
use crate::mpeg::{Camera, Projection};
use glam::{DVec2, DVec3};

/// Sub-pixel precision of rasterized vertices: 1/256 pixel.
pub(super) const SUBPIXEL: f64 = 256.0;

/// A pole of a full-sphere reference: the camera-space point straight up (or down) at the mean
/// depth of the first (last) row's valid pixels, with their mean colour. Stitching it to that
/// row (a fan of triangles) closes the cap above the first row's pixel centres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Pole {
    pub(super) point: DVec3,
    pub(super) color: [f32; 3],
}

/// The two poles (top, bottom) of a full-sphere reference; `None` for other cameras, or for a
/// pole whose row has no valid depth.
pub(super) fn poles(view: &SourceView<'_>) -> Option<[Option<Pole>; 2]> {
    let c = view.camera;
    if !c.is_full_sphere() {
        return None;
    }
    let (w, h) = (c.width(), c.height());
    let pole = |y: usize, up: f64| {
        let (mut z, mut col, mut n) = (0f64, [0f64; 3], 0usize);
        for x in 0..w {
            let d = view.depth[y * w + x] as f64;
            if d.is_finite() && d > 0.0 {
                z += d;
                let p = view.color.pixel(x, y);
                for k in 0..3 {
                    col[k] += p[k] as f64;
                }
                n += 1;
            }
        }
        (n > 0).then(|| Pole {
            point: DVec3::new(0.0, 0.0, up * z / n as f64),
            color: col.map(|v| (v / n as f64) as f32),
        })
    };
    Some([pole(0, 1.0), pole(h - 1, -1.0)])
}

/// Checks a view against its camera; errors name the view and the field.
pub(super) fn check_view(v: &SourceView<'_>) -> Result<()> {
    let c = v.camera;
    let name = &c.name;
    let (w, h) = (c.width(), c.height());
    if (v.color.width, v.color.height) != (w, h) {
        return Err(SynthError::ColourSize {
            view: name.clone(),
            found_w: v.color.width,
            found_h: v.color.height,
            width: w,
            height: h,
        }
        .into());
    }
    if v.depth.len() != w * h {
        return Err(SynthError::DepthSize {
            view: name.clone(),
            found: v.depth.len(),
            width: w,
            height: h,
        }
        .into());
    }
    check_depth_range(c)
}

pub(super) fn check_depth_range(c: &Camera) -> Result<()> {
    let [near, far] = c.depth_range;
    if !(near.is_finite() && near > 0.0 && far > near) {
        return Err(SynthError::DepthRange {
            camera: c.name.clone(),
            near,
            far,
        }
        .into());
    }
    Ok(())
}

/// A warped vertex: target pixel coordinates (snapped to 1/256 pixel, as integers) and depth.
#[derive(Clone, Copy, Debug)]
pub(super) struct Vertex {
    pub(super) x: i64,
    pub(super) y: i64,
    pub(super) z: f64,
}

/// Pixels beyond each edge of a partial equirectangular target that vertices may still project
/// to, so that triangles across the edge of its field of view are drawn up to the edge.
pub(super) const ERP_MARGIN_PX: f64 = 4.0;

/// The camera vertices are projected with: the target itself, or for an equirectangular target
/// that does not span 360 x 180 degrees the same mapping over a range [`ERP_MARGIN_PX`] wider
/// on each open side, with the offset `(dx, dy)` of its pixels from the target's.
pub(super) fn projection_camera(target: &Camera) -> (Camera, DVec2) {
    let Projection::Equirect {
        hor_range_deg: [h0, h1],
        ver_range_deg: [v0, v1],
    } = target.projection
    else {
        return (target.clone(), DVec2::ZERO);
    };
    let (w, h) = (target.width() as f64, target.height() as f64);
    let (per_x, per_y) = ((h1 - h0) / w, (v1 - v0) / h);
    // Whole pixels, so the extended image keeps the target's degrees per pixel exactly; at most
    // 360 degrees in all, latitudes within +-90 degrees.
    let mx = if target.is_full_360() {
        0.0
    } else {
        ERP_MARGIN_PX
            .min((360.0 - (h1 - h0)) / (2.0 * per_x))
            .max(0.0)
            .floor()
    };
    let top = ERP_MARGIN_PX.min((90.0 - v1) / per_y).max(0.0).floor();
    let bottom = ERP_MARGIN_PX.min((v0 + 90.0) / per_y).max(0.0).floor();
    let mut ext = target.clone();
    ext.projection = Projection::Equirect {
        hor_range_deg: [h0 - mx * per_x, h1 + mx * per_x],
        ver_range_deg: [v0 - bottom * per_y, v1 + top * per_y],
    };
    ext.resolution = [(w + 2.0 * mx) as u32, (h + top + bottom) as u32];
    (ext, DVec2::new(mx, top))
}

/// The warped vertex of a point in the target's camera space, if the target can see it.
pub(super) fn warp_point(
    target: &Camera,
    (proj, offset): (&Camera, DVec2),
    q: DVec3,
) -> Option<Vertex> {
    let (px, depth) = proj.project(q)?;
    let px = px - offset;
    // Far outside the image (a perspective target's near-plane blow-up): no useful triangle,
    // and the integer edge functions stay far from overflow.
    let (tw, th) = (target.width() as f64, target.height() as f64);
    if !((-2.0 * tw..=3.0 * tw).contains(&px.x) && (-2.0 * th..=3.0 * th).contains(&px.y)) {
        return None;
    }
    Some(Vertex {
        x: (px.x * SUBPIXEL).round() as i64,
        y: (px.y * SUBPIXEL).round() as i64,
        z: depth,
    })
}

/// A triangle whose longest edge is more than this many times the view's median is stretched
/// across a depth discontinuity (or seen at a far more grazing angle than in the reference):
/// it is not drawn, and what it would have covered is a hole for the other views or the
/// inpainting to fill.
pub const MAX_STRETCH: f64 = 4.0;

/// Triangle quality from its stretch, RVS's `clamp(10000 - 1000 L, 1, 10000)` with the longest
/// edge `L` measured in units of the view's median triangle scaled to RVS's same-resolution
/// diagonal (sqrt 2 pixels), so that a target of another resolution than the reference does
/// not lower every triangle's quality alike.
pub(super) fn quality(longest: f64, median: f64) -> f64 {
    let l = longest / median * std::f64::consts::SQRT_2;
    (10000.0 - 1000.0 * l).clamp(1.0, 10000.0)
}

/// [`quality`] in `f32`, for the fast path's lanes.
#[inline(always)]
pub(super) fn quality_f32(longest: f32, median: f32) -> f32 {
    let l = longest / median * std::f32::consts::SQRT_2;
    (10000.0 - 1000.0 * l).clamp(1.0, 10000.0)
}

/// A canonical order of the views (name, then position and rotation bits) so the blend does not
/// depend on the order they were given in.
pub(super) fn canonical_order(views: &[SourceView<'_>]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..views.len()).collect();
    let key = |v: &SourceView<'_>| {
        let c = v.camera;
        (
            c.name.clone(),
            c.position.to_array().map(f64::to_bits),
            c.rotation_deg.map(f64::to_bits),
        )
    };
    order.sort_by_key(|&i| key(&views[i]));
    order
}

/// The blending weight of a fragment of quality `q` at depth `z` (step 4 of the module docs):
/// `(q / z)^f`, with `q` scaled by 1e-4 into (0, 1] so that 1e-4^5 stays far from underflow,
/// and never zero.
#[derive(Clone, Copy, Debug)]
pub(super) enum BlendWeight {
    /// A whole exponent up to 64 (RVS's default 5): square and multiply over its 7 bits, in a
    /// loop of fixed length without branches (it vectorizes; `powi` with a run-time exponent
    /// is a libm call).
    Whole(u32),
    Real(f64),
}

impl BlendWeight {
    pub(super) fn of(f: f64) -> Self {
        if f.fract() == 0.0 && (0.0..=64.0).contains(&f) {
            Self::Whole(f as u32)
        } else {
            Self::Real(f)
        }
    }

    #[inline(always)]
    pub(super) fn at(self, q: f64, z: f64) -> f64 {
        let b = q * 1e-4 / z;
        let w = match self {
            Self::Whole(n) => pow_whole(b, 1.0, n),
            Self::Real(f) => b.powf(f),
        };
        w.max(f64::MIN_POSITIVE)
    }
}

/// `b^n` for a whole `n` up to 127 (`one` is 1 in `T`): square and multiply over its 7 bits,
/// in a loop of fixed length without branches.
#[inline(always)]
pub(super) fn pow_whole<T: Copy + std::ops::Mul<Output = T>>(b: T, one: T, n: u32) -> T {
    let (mut r, mut p) = (one, b);
    for bit in 0..7 {
        let m = if n >> bit & 1 == 1 { p } else { one };
        r = r * m;
        p = p * p;
    }
    r
}

/// The checks both synthesizers make before drawing anything.
pub(super) fn check_inputs(
    views: &[SourceView<'_>],
    target: &Camera,
    settings: &SynthSettings,
) -> Result<()> {
    if views.is_empty() {
        return Err(SynthError::NoViews.into());
    }
    for v in views {
        check_view(v)?;
    }
    check_depth_range(target)?;
    let f = settings.blending_factor;
    if !(f.is_finite() && f >= 0.0) {
        return Err(SynthError::Setting {
            what: "view synthesis",
            field: "`BlendingFactor`",
            expected: "a number >= 0".into(),
            found: f.to_string(),
        }
        .into());
    }
    Ok(())
}

/// The fill of one uncovered pixel (step 5 of the module docs) from its candidates: the nearest
/// covered pixel in each direction (left, right, up, down) as `(index, distance in pixels)`.
/// `Nearest` takes the closest (the first of equals); `Background` averages those whose depth
/// is within 5 % of the farthest, weighted by inverse distance. `None` without candidates.
pub(super) fn fill(
    cand: &[Option<(usize, u32)>; 4],
    how: Inpaint,
    color: &RgbImage,
    depth: &[f32],
) -> Option<([f32; 3], f32)> {
    let cands = || cand.iter().flatten().copied();
    let best = cands().min_by_key(|c| c.1)?;
    let far = cands()
        .map(|(i, _)| depth[i])
        .fold(f32::NEG_INFINITY, f32::max);
    let (mut c, mut z, mut sw) = ([0f64; 3], 0f64, 0f64);
    let mut add = |(i, dist): (usize, u32)| {
        let wgt = 1.0 / dist as f64;
        let px = &color.data[3 * i..3 * i + 3];
        for k in 0..3 {
            c[k] += wgt * px[k] as f64;
        }
        z += wgt * depth[i] as f64;
        sw += wgt;
    };
    match how {
        Inpaint::None => return None,
        Inpaint::Nearest => add(best),
        Inpaint::Background => cands()
            .filter(|&(i, _)| depth[i] >= 0.95 * far)
            .for_each(&mut add),
    }
    Some((c.map(|v| (v / sw) as f32), (z / sw) as f32))
}
