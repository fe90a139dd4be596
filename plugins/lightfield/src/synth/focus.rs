//! Gaze-contingent depth of field on a synthesized view (thesis future work 1: the two systems
//! meet). The synthesized 3DoF+ view is sharp everywhere, as a pinhole sees it; an eye focused
//! at the depth under the gaze sees nearer and farther surfaces blurred. This module renders
//! what a thin lens focused at `focus_m` would see, in two ways (below).
//!
//! **Model.** A point at depth `z` seen through a pupil (aperture) of diameter `A` focused at
//! `z_f` is a disc (the circle of confusion) of angular diameter `A |1/z - 1/z_f|` radians
//! ([`coc_radius_px`] gives its radius in pixels of the image). Each pixel spreads its colour
//! uniformly over its disc, anti-aliased at its edge, with a total weight of 1; a pixel's
//! output is the normalised sum of the discs that cover it (scatter, computed as a gather over
//! a window of [`DepthOfField::max_radius_px`]). Occlusion:
//! a farther pixel's disc does not spread over a nearer pixel unless that nearer pixel is itself
//! blurred at least as far, so an in-focus foreground keeps its edge over a blurred background,
//! while a blurred foreground spreads over the background behind it, as in a real lens.
//!
//! **Two methods.** The thesis proposes depth of field on the synthesized view and leaves the
//! method open: "blur by the difference", or a small light field around the eye refocused by
//! shift-sum. Both are here.
//! - **A, [`depth_of_field`]:** one synthesis and one blur of it per gaze depth, on any
//!   projection. This is what the 3DoF+ scene runs.
//! - **B, [`SyntheticAperture`]:** the eye's camera moved to each point of an `n x n` square
//!   aperture, one synthesis per point, laid out as a [`LightField`] of the auto-refocus half
//!   ([`SyntheticAperture::synthesize`]). Then the refocus core's shift-sum (Eq. 2.4,
//!   [`crate::refocus::refocus`]) at the gaze depth's slope ([`SyntheticAperture::refocus`]).
//!   - It sees the parallax of a real pupil: a blurred foreground edge shows the background
//!     behind it. A cannot, because the single pinhole view never saw that background.
//!   - It costs `n^2` syntheses per head pose. Only a refocus per gaze depth, which the focal
//!     cache of chapter 3 could hold.
//!   - The views are offset on a plane, so it needs a perspective camera (an eye's view). On an
//!     equirectangular panorama, offsets along one plane give no parallax 90 degrees away.
//!
//! `lfvr bench focus` measures both against the ground-truth renderer's thin lens; the
//! README has the figures and the choice.

use super::{SourceView, SynthSettings, Synthesis, Synthesizer};
use crate::error::{Result, SynthError};
use crate::image::RgbImage;
use crate::lightfield::{AngularGrid, LightField, ViewData};
use crate::mpeg::{Camera, Projection};
use crate::render::LightFieldCamera;
use glam::DVec3;
use rayon::prelude::*;

/// Settings of the depth of field.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct DepthOfField {
    /// Aperture (pupil) diameter in metres (default 8 mm, a dilated pupil in a dim headset;
    /// larger values exaggerate the effect).
    pub aperture_m: f64,
    /// Largest blur radius in pixels (the gather window; default 6).
    pub max_radius_px: usize,
}

impl Default for DepthOfField {
    fn default() -> Self {
        Self {
            aperture_m: 0.008,
            max_radius_px: 6,
        }
    }
}

impl DepthOfField {
    /// The largest accepted [`DepthOfField::max_radius_px`]: the blur gathers `(2 r + 1)^2`
    /// pixels per pixel, twice.
    pub const MAX_RADIUS_PX: usize = 64;

    /// Checks the settings: a finite aperture of at least 0 m and a window of at most
    /// [`DepthOfField::MAX_RADIUS_PX`].
    pub fn validate(&self) -> Result<()> {
        if !(self.aperture_m.is_finite() && self.aperture_m >= 0.0) {
            return Err(SynthError::Setting {
                what: "depth of field",
                field: "aperture_m",
                expected: "a finite number >= 0 m".into(),
                found: self.aperture_m.to_string(),
            }
            .into());
        }
        if self.max_radius_px > Self::MAX_RADIUS_PX {
            return Err(SynthError::Setting {
                what: "depth of field",
                field: "max_radius_px",
                expected: format!("at most {} pixels", Self::MAX_RADIUS_PX),
                found: self.max_radius_px.to_string(),
            }
            .into());
        }
        Ok(())
    }
}

/// Radius in pixels of the circle of confusion of a point at `depth_m` with the eye focused at
/// `focus_m`: `A |1/z - 1/z_f| / 2` radians times `px_per_rad`. Infinite depths count as
/// `1/z = 0`; an invalid depth gives 0 (left sharp).
pub fn coc_radius_px(depth_m: f64, focus_m: f64, aperture_m: f64, px_per_rad: f64) -> f64 {
    if depth_m.is_nan() || depth_m <= 0.0 || focus_m.is_nan() || focus_m <= 0.0 {
        return 0.0;
    }
    0.5 * aperture_m * (1.0 / depth_m - 1.0 / focus_m).abs() * px_per_rad
}

/// Pixels per radian of a camera's image at its centre: `W / hor_range` for equirectangular
/// images, the focal length for perspective ones.
pub fn pixels_per_radian(camera: &Camera) -> f64 {
    match camera.projection {
        Projection::Equirect { hor_range_deg, .. } => {
            camera.width() as f64 / (hor_range_deg[1] - hor_range_deg[0]).abs().to_radians()
        }
        Projection::Perspective { focal, .. } => 0.5 * (focal[0] + focal[1]),
    }
}

/// The view `color` (of `camera`, with `depth` in metres) as an eye focused at `focus_m` sees it
/// (see the module docs). Equirectangular images widen their horizontal radius by `1 /
/// cos(latitude)` (up to the window) and wrap at the seam of a 360-degree image.
pub fn depth_of_field(
    color: &RgbImage,
    depth: &[f32],
    camera: &Camera,
    focus_m: f64,
    dof: &DepthOfField,
) -> Result<RgbImage> {
    blur(color, depth, camera, focus_m, dof, false)
}

/// [`depth_of_field`]; with `full_window` every sum runs over the whole window (the tests'
/// reference: the fast sums skip only terms that are 0, so the two are equal bit for bit).
fn blur(
    color: &RgbImage,
    depth: &[f32],
    camera: &Camera,
    focus_m: f64,
    dof: &DepthOfField,
    full_window: bool,
) -> Result<RgbImage> {
    let (w, h) = (color.width, color.height);
    if (w, h) != (camera.width(), camera.height()) || depth.len() != w * h {
        return Err(SynthError::ImageSize {
            camera: camera.name.clone(),
            found_w: w,
            found_h: h,
            found_depth: depth.len(),
            width: camera.width(),
            height: camera.height(),
        }
        .into());
    }
    dof.validate()?;
    if w == 0 || h == 0 {
        return Ok(color.clone());
    }
    let ppr = pixels_per_radian(camera);
    let max_r = dof.max_radius_px as f64;
    // Per pixel: (vertical radius, horizontal radius), both clamped to the window.
    let lat_scale: Vec<f64> = (0..h)
        .map(|y| match camera.projection {
            Projection::Equirect { ver_range_deg, .. } => {
                let t = (y as f64 + 0.5) / h as f64;
                let lat =
                    (ver_range_deg[1] + t * (ver_range_deg[0] - ver_range_deg[1])).to_radians();
                1.0 / lat.cos().max(1e-3)
            }
            Projection::Perspective { .. } => 1.0,
        })
        .collect();
    let radii: Vec<(f32, f32)> = (0..w * h)
        .map(|i| {
            let r = coc_radius_px(depth[i] as f64, focus_m, dof.aperture_m, ppr).min(max_r);
            (r as f32, (r * lat_scale[i / w]).min(max_r) as f32)
        })
        .collect();
    let wraps = camera.is_full_360();
    let win = dof.max_radius_px as i64;
    // The neighbour `(x + dx, y + dy)` of pixel `(x, y)` inside the image (wrapped at a
    // 360-degree seam), as an index.
    let neighbour = |x: usize, y: usize, dx: i64, dy: i64| -> Option<usize> {
        let qy = y as i64 + dy;
        let mut qx = x as i64 + dx;
        if wraps {
            qx = qx.rem_euclid(w as i64);
        }
        ((0..h as i64).contains(&qy) && (0..w as i64).contains(&qx))
            .then(|| qy as usize * w + qx as usize)
    };
    // How far each pixel's disc reaches, vertically and horizontally (its weights are 0
    // beyond), within the window.
    let reach: Vec<(i64, i64)> = radii
        .iter()
        .map(|&(r, rx)| {
            let side = |r: f32| {
                if full_window {
                    win
                } else {
                    ((r + 0.5).ceil() as i64).min(win)
                }
            };
            (side(r), side(rx))
        })
        .collect();
    // Each pixel spreads a total weight of 1: its disc's weights over the window, summed.
    let norms: Vec<f32> = (0..w * h)
        .into_par_iter()
        .map(|p| {
            let (x, y) = (p % w, p / w);
            let (r, rx) = radii[p];
            let (ry, rx_reach) = reach[p];
            let mut total = 0f32;
            for dy in -ry..=ry {
                for dx in -rx_reach..=rx_reach {
                    if neighbour(x, y, dx, dy).is_some() {
                        total += disc(dx, dy, r, rx);
                    }
                }
            }
            total
        })
        .collect();
    // The gather at a pixel reaches as far as the farthest-reaching disc in its window (the
    // others add nothing there): the window's maximum, in each direction.
    let gather = window_max(&reach, w, h, win, wraps);
    let mut out = RgbImage::new(w, h);
    out.data
        .par_chunks_mut(w * 3)
        .enumerate()
        .for_each(|(y, row)| {
            for x in 0..w {
                let p = y * w + x;
                let (zp, (rp, rpx)) = (depth[p], radii[p]);
                let (gy, gx) = gather[p];
                let mut sum = [0f32; 3];
                let mut total = 0f32;
                for dy in -gy..=gy {
                    for dx in -gx..=gx {
                        let Some(q) = neighbour(x, y, dx, dy) else {
                            continue;
                        };
                        let (rq, rqx) = radii[q];
                        let cover = disc(dx, dy, rq, rqx);
                        if cover == 0.0 {
                            continue;
                        }
                        // A farther pixel does not spread over a nearer, sharper one.
                        if q != p && depth[q] > zp * 1.02 && disc(dx, dy, rp, rpx) == 0.0 {
                            continue;
                        }
                        let wq = cover / norms[q];
                        let c = color.pixel(q % w, q / w);
                        for k in 0..3 {
                            sum[k] += wq * c[k];
                        }
                        total += wq;
                    }
                }
                for k in 0..3 {
                    row[x * 3 + k] = sum[k] / total;
                }
            }
        });
    Ok(out)
}

/// Per pixel of a `w x h` image, the largest of `values` (per component) over the pixels within
/// `win` of it in both directions (wrapping horizontally with `wraps`): a separable maximum
/// filter, rows then columns.
fn window_max(values: &[(i64, i64)], w: usize, h: usize, win: i64, wraps: bool) -> Vec<(i64, i64)> {
    let max2 = |a: (i64, i64), b: (i64, i64)| (a.0.max(b.0), a.1.max(b.1));
    let mut rows = vec![(0, 0); w * h];
    rows.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let row = &values[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            *o = (-win..=win)
                .filter_map(|dx| {
                    let qx = x as i64 + dx;
                    let qx = if wraps { qx.rem_euclid(w as i64) } else { qx };
                    (0..w as i64).contains(&qx).then(|| row[qx as usize])
                })
                .fold((0, 0), max2);
        }
    });
    let mut out = vec![(0, 0); w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, out)| {
        let (y0, y1) = (
            (y as i64 - win).max(0) as usize,
            (y as i64 + win).min(h as i64 - 1) as usize,
        );
        for (x, o) in out.iter_mut().enumerate() {
            *o = (y0..=y1).map(|qy| rows[qy * w + x]).fold((0, 0), max2);
        }
    });
    out
}

/// How much of the pixel at offset `(dx, dy)` an anti-aliased disc of radius `r` pixels
/// (vertically; `rx` horizontally, an ellipse on equirectangular rows) covers: 1 within `r -
/// 1/2` of its centre, 0 beyond `r + 1/2`, linear in between. A sharp pixel (`r = 0`) covers
/// only itself, and a disc that grows past half a pixel takes its neighbours in gradually
/// (a hard-edged disc jumps from one pixel to five, which blurs sub-pixel circles of
/// confusion far too much).
#[inline]
fn disc(dx: i64, dy: i64, r: f32, rx: f32) -> f32 {
    let (ex, ey) = (dx as f32 / (rx + 0.5), dy as f32 / (r + 0.5));
    ((r + 0.5) * (1.0 - (ex * ex + ey * ey).sqrt())).clamp(0.0, 1.0)
}

/// Method B of the module docs: a square synthetic aperture of `n x n` eye positions, whose
/// synthesized views form a light field that the refocus core refocuses.
///
/// The positions are those of [`LightFieldCamera`] with `U = V = n` and baseline `side_m /
/// n`: the eye camera moved along its own right and down axes (MPEG `-y` and `-z`), keeping
/// its orientation. The ground-truth renderer's [`ThinLens::for_light_field`] samples the same
/// points, so its image is what this light field refocuses to, up to the synthesis and the
/// shift-sum's bilinear interpolation. One slope focuses both axes where the pixels are
/// square (`fx = fy`, as in the rigs' and the players' cameras); the calibration takes `fx`.
///
/// [`ThinLens::for_light_field`]: crate::render::ThinLens::for_light_field
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SyntheticAperture {
    /// Side of the square aperture, in metres.
    pub side_m: f64,
    /// Eye positions per axis (`n`, 1 to [`SyntheticAperture::MAX_VIEWS_PER_AXIS`]).
    pub views_per_axis: usize,
}

impl SyntheticAperture {
    /// The most eye positions per axis (each is a synthesis).
    pub const MAX_VIEWS_PER_AXIS: usize = 9;

    /// The square aperture of the same area as a round pupil of `diameter_m` (the
    /// [`DepthOfField::aperture_m`] of method A): side `diameter_m sqrt(pi) / 2`.
    pub fn of_pupil(diameter_m: f64, views_per_axis: usize) -> Self {
        Self {
            side_m: diameter_m * std::f64::consts::PI.sqrt() / 2.0,
            views_per_axis,
        }
    }

    /// The light-field camera of the eye `target` (perspective): `n x n` views of baseline
    /// `side_m / n` around it. Errors name the field that is out of range.
    pub fn light_field_camera(&self, target: &Camera) -> Result<LightFieldCamera> {
        let n = self.views_per_axis;
        if !(1..=Self::MAX_VIEWS_PER_AXIS).contains(&n) {
            return Err(SynthError::Setting {
                what: "synthetic aperture",
                field: "views_per_axis",
                expected: format!("1 to {}", Self::MAX_VIEWS_PER_AXIS),
                found: n.to_string(),
            }
            .into());
        }
        if !(self.side_m.is_finite() && self.side_m >= 0.0) {
            return Err(SynthError::Setting {
                what: "synthetic aperture",
                field: "side_m",
                expected: "a finite number >= 0 m".into(),
                found: self.side_m.to_string(),
            }
            .into());
        }
        if !matches!(target.projection, Projection::Perspective { .. }) {
            return Err(SynthError::ApertureProjection {
                camera: target.name.clone(),
            }
            .into());
        }
        Ok(LightFieldCamera {
            base: target.to_render_camera(),
            grid: AngularGrid::new(n, n),
            baseline_m: self.side_m / n as f64,
        })
    }

    /// The eye cameras, layer-major (`v n + u`): `target` moved by
    /// [`LightFieldCamera::view_offset`] along its right (MPEG `-y`) and down (`-z`) axes.
    pub fn cameras(&self, target: &Camera) -> Result<Vec<Camera>> {
        let lf = self.light_field_camera(target)?;
        let r = target.rotation();
        let (right, down) = (r * DVec3::NEG_Y, r * DVec3::NEG_Z);
        let n = self.views_per_axis;
        Ok((0..n * n)
            .map(|i| {
                let a = lf.view_offset(i % n, i / n);
                let mut c = target.clone();
                c.name = format!("{}@aperture{i}", target.name);
                c.position += right * a.x + down * a.y;
                c
            })
            .collect())
    }

    /// Synthesizes the view of every eye camera ([`SyntheticAperture::cameras`]) from `views`
    /// with `synth`, into the light field of [`SyntheticAperture::light_field`].
    pub fn synthesize(
        &self,
        synth: &mut Synthesizer,
        views: &[SourceView<'_>],
        target: &Camera,
        settings: &SynthSettings,
    ) -> Result<LightField> {
        let cameras = self.cameras(target)?;
        // The views and their light field, float RGB.
        let pixels = (target.width() * target.height()) as u64;
        crate::memory::ensure_available(
            &format!(
                "synthesizing a {0}x{0} aperture of {1}x{2} views",
                self.views_per_axis,
                target.width(),
                target.height()
            ),
            2 * cameras.len() as u64 * pixels * 12,
        )?;
        let mut out = Synthesis::default();
        let images = cameras
            .iter()
            .map(|camera| {
                synth.synthesize_into(views, camera, settings, &mut out)?;
                Ok(std::mem::replace(&mut out.color, RgbImage::new(0, 0)))
            })
            .collect::<Result<Vec<_>>>()?;
        self.light_field(target, &images)
    }

    /// The light field of the eye cameras' `images` (layer-major, as
    /// [`SyntheticAperture::cameras`]), float views with the light-field camera's projection
    /// and calibration ([`LightFieldCamera::calibration`]).
    pub fn light_field(&self, target: &Camera, images: &[RgbImage]) -> Result<LightField> {
        let lf = self.light_field_camera(target)?;
        let (w, h) = (target.width(), target.height());
        if images.len() != lf.grid.len() || images.iter().any(|i| (i.width, i.height) != (w, h)) {
            return Err(SynthError::ApertureImages {
                camera: target.name.clone(),
                needed: lf.grid.len(),
                width: w,
                height: h,
            }
            .into());
        }
        let data: Vec<f32> = images.iter().flat_map(|i| i.data.iter().copied()).collect();
        LightField::new(
            lf.grid,
            w,
            h,
            lf.base.projection(),
            lf.calibration(),
            ViewData::F32(data.into()),
            None,
        )
    }

    /// The light field of [`SyntheticAperture::synthesize`] refocused at `focus_m` metres
    /// (forward depth): the shift-sum at the calibration's slope for that depth.
    pub fn refocus(lf: &LightField, focus_m: f64) -> Result<RgbImage> {
        if !(focus_m.is_finite() && focus_m > 0.0) {
            return Err(SynthError::Setting {
                what: "synthetic aperture",
                field: "focus_m",
                expected: "a finite distance > 0 m".into(),
                found: focus_m.to_string(),
            }
            .into());
        }
        let slope = lf
            .calibration()
            .slope_for_depth(lf.grid(), focus_m)
            .ok_or(SynthError::Uncalibrated)?;
        crate::refocus::refocus(lf, slope)
    }
}

/// The focus depth under a gaze pixel: the median of the finite depths within `radius` pixels
/// (robust at depth edges, as the refocus policy's gaze depth), `None` where there are none.
pub fn focus_depth(
    depth: &[f32],
    width: usize,
    pixel: (usize, usize),
    radius: usize,
) -> Option<f64> {
    let height = depth.len() / width.max(1);
    let (x0, y0) = (
        pixel.0.saturating_sub(radius),
        pixel.1.saturating_sub(radius),
    );
    let (x1, y1) = (
        (pixel.0 + radius).min(width.saturating_sub(1)),
        (pixel.1 + radius).min(height.saturating_sub(1)),
    );
    let v: Vec<f64> = (y0..=y1)
        .flat_map(|y| (x0..=x1).map(move |x| depth[y * width + x] as f64))
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    (!v.is_empty()).then(|| crate::stats::median(v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn persp(w: u32, h: u32, f: f64) -> Camera {
        Camera::new(
            "p",
            DVec3::ZERO,
            [0.0; 3],
            [w, h],
            Projection::Perspective {
                focal: [f, f],
                principal: [w as f64 / 2.0, h as f64 / 2.0],
            },
            [0.1, 100.0],
        )
    }

    fn stripes(w: usize, h: usize) -> RgbImage {
        let mut img = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let v = if x < w / 2 { 0.0 } else { 1.0 };
                img.set_pixel(x, y, [v, 0.5 * v, 1.0 - v]);
            }
        }
        img
    }

    #[test]
    fn the_circle_of_confusion_is_the_thin_lens_one() {
        // 8 mm pupil focused at 1 m, a point at 2 m: 4 mm * 0.5 /m = 2 mrad diameter, 1 mrad
        // radius; at 1000 px/rad, 1 pixel.
        assert!((coc_radius_px(2.0, 1.0, 0.008, 1000.0) - 2.0).abs() < 1e-12);
        assert!((coc_radius_px(0.5, 1.0, 0.008, 1000.0) - 4.0).abs() < 1e-12);
        assert_eq!(coc_radius_px(1.0, 1.0, 0.008, 1000.0), 0.0);
        assert_eq!(coc_radius_px(f64::NAN, 1.0, 0.008, 1000.0), 0.0);
        let far = coc_radius_px(f64::INFINITY, 1.0, 0.008, 1000.0);
        assert!((far - 4.0).abs() < 1e-12, "{far}");
    }

    #[test]
    fn in_focus_is_unchanged_and_out_of_focus_blurs_edges_only_within_the_radius() {
        let (w, h) = (40, 20);
        let cam = persp(w as u32, h as u32, 500.0);
        let img = stripes(w, h);
        let depth = vec![2.0f32; w * h];
        let dof = DepthOfField::default();
        let sharp = depth_of_field(&img, &depth, &cam, 2.0, &dof).unwrap();
        assert_eq!(sharp, img);
        // Focused at 0.5 m: radius 0.5 * 0.008 * 1.5 * 500 = 3 px.
        let r = coc_radius_px(2.0, 0.5, dof.aperture_m, 500.0);
        assert!((r - 3.0).abs() < 1e-9);
        let blurred = depth_of_field(&img, &depth, &cam, 0.5, &dof).unwrap();
        for y in 5..15 {
            for x in 0..w {
                let (a, b) = (blurred.pixel(x, y), img.pixel(x, y));
                let dist = (x as f64 + 0.5 - w as f64 / 2.0).abs();
                if dist > r + 1.0 {
                    assert!((a[0] - b[0]).abs() < 1e-6, "({x}, {y}) {a:?} {b:?}");
                } else if dist < 1.0 {
                    assert!((0.2..0.8).contains(&a[0]), "({x}, {y}) edge {a:?}");
                }
            }
        }
        // Colours stay a weighted mean of the input's.
        assert!(blurred.data.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn a_sharp_foreground_keeps_its_edge_over_a_blurred_background() {
        let (w, h) = (40, 20);
        let cam = persp(w as u32, h as u32, 500.0);
        let img = stripes(w, h);
        // Left half near (in focus), right half far.
        let depth: Vec<f32> = (0..w * h)
            .map(|i| if i % w < w / 2 { 1.0 } else { 4.0 })
            .collect();
        let out = depth_of_field(&img, &depth, &cam, 1.0, &DepthOfField::default()).unwrap();
        for y in 0..h {
            for x in 0..w / 2 {
                assert_eq!(out.pixel(x, y), img.pixel(x, y), "({x}, {y})");
            }
        }
        // Focused on the background instead, the blurred foreground spreads over it.
        let out = depth_of_field(&img, &depth, &cam, 4.0, &DepthOfField::default()).unwrap();
        assert!(out.pixel(w / 2, 10)[0] < 0.95, "{:?}", out.pixel(w / 2, 10));
        let (a, b) = (out.pixel(w - 3, 10), img.pixel(w - 3, 10));
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-6), "{a:?} {b:?}");
    }

    #[test]
    fn the_windows_cut_to_the_discs_change_no_bit() {
        // Depths from 0.5 to 8 m in blocks and ramps, focused at 1.5 m: radii from 0 to the
        // window, on a perspective view and on a 360-degree panorama (its seam wraps).
        let pano = Camera::new(
            "pano",
            DVec3::ZERO,
            [0.0; 3],
            [64, 32],
            Projection::Equirect {
                hor_range_deg: [-180.0, 180.0],
                ver_range_deg: [-90.0, 90.0],
            },
            [0.1, 100.0],
        );
        for cam in [persp(48, 32, 60.0), pano] {
            let (w, h) = (cam.width(), cam.height());
            let img = stripes(w, h);
            let depth: Vec<f32> = (0..w * h)
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    if (x / 7 + y / 5) % 3 == 0 {
                        0.5 + (x % 7) as f32 * 0.05
                    } else {
                        1.0 + (x * 3 + y) as f32 % 7.0
                    }
                })
                .collect();
            let dof = DepthOfField {
                aperture_m: 0.05,
                max_radius_px: 5,
            };
            let fast = blur(&img, &depth, &cam, 1.5, &dof, false).unwrap();
            let full = blur(&img, &depth, &cam, 1.5, &dof, true).unwrap();
            assert_eq!(fast, full, "{}", cam.name);
            assert_ne!(fast, img, "{}: the blur changed nothing", cam.name);
        }
    }

    #[test]
    fn focus_depth_is_the_median_under_the_gaze_and_bad_input_is_an_error() {
        let depth = [1.0, 1.0, 5.0, f32::NAN, 1.0, 5.0, 5.0, 5.0, 5.0];
        assert_eq!(focus_depth(&depth, 3, (0, 0), 1), Some(1.0));
        assert_eq!(focus_depth(&depth, 3, (2, 2), 0), Some(5.0));
        assert_eq!(focus_depth(&[f32::NAN; 4], 2, (0, 0), 1), None);
        let cam = persp(4, 4, 10.0);
        let img = RgbImage::new(4, 4);
        assert!(depth_of_field(&img, &[1.0; 3], &cam, 1.0, &DepthOfField::default()).is_err());
        let bad = DepthOfField {
            aperture_m: f64::NAN,
            ..DepthOfField::default()
        };
        assert!(depth_of_field(&img, &[1.0; 16], &cam, 1.0, &bad).is_err());
        let wide = DepthOfField {
            max_radius_px: DepthOfField::MAX_RADIUS_PX + 1,
            ..DepthOfField::default()
        };
        let e = depth_of_field(&img, &[1.0; 16], &cam, 1.0, &wide).unwrap_err();
        assert!(e.to_string().contains("max_radius_px"), "{e}");
        // An empty image stays empty.
        let empty = persp(0, 0, 10.0);
        let out = depth_of_field(
            &RgbImage::new(0, 0),
            &[],
            &empty,
            1.0,
            &DepthOfField::default(),
        );
        assert_eq!(out.unwrap(), RgbImage::new(0, 0));
    }
}
