//! Mask generation by 3D warping (thesis 4.2.1): which target pixels a reference view covers.
//!
//! 1. *Unprojection*: every `d`-th pixel of the reference view (down-sampling ratio `d`, thesis
//!    Fig. 4.11), at its depth, becomes a 3D point ([`PointCloud::from_depth`]). The camera ray
//!    of a pixel is separable, `s(y) c(x) + t(y)` (both projections), so a cloud keeps the
//!    sampled depths with per-column and per-row ray tables: built once per reference view and
//!    reused for every target pose, as the thesis suggests, at 4 bytes per point.
//! 2. *Affine transform* and 3. *projection* into the target camera ([`PointCloud::warp`]):
//!    the reference-to-target transform `q = A p + b` is folded into the tables once per target
//!    (`A c(x)` per column, `A t(y)` per row), then each point is `depth * (s A c + A t) + b`,
//!    projected; each point that lands inside the target image sets its pixel in a mask of
//!    `ceil(W / d) x ceil(H / d)` target pixels.
//!    In equirectangular targets each point covers one equatorial pixel's width of its row
//!    ([`pole_footprints`]), so the rows near the poles, whose pixels are narrower, are not
//!    left full of holes.
//! 4. *Hole filtering* ([`Mask::hole_filter`], thesis Alg. 1) closes the holes that the sparse
//!    point cloud leaves inside covered areas ([`coverage_mask`]).

mod angles;
mod plan;

pub(crate) use plan::RowProjection;
use plan::WarpPlan;

use super::{HoleFilter, Mask};
use crate::error::{Result, SelectionError};
use crate::mpeg::{Camera, Projection, relative_transform};
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// A reference view's pixels sampled every `d` pixels, with their depths: the point cloud of
/// thesis 4.2.1 step 1, kept as depths plus separable ray tables.
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloud {
    camera: Camera,
    /// The down-sampling ratio it was built with.
    pub d: usize,
    cols: usize,
    rows: usize,
    /// `rows x cols` depths (metres as [`Camera::unproject`] takes them); `NaN` where invalid.
    depth: Vec<f32>,
    rays: Rays,
    valid: usize,
}

/// A camera's rays at the pixels sampled every `d` pixels, as separable tables: the ray at
/// `(x, y)` is `s(y) c(x) + (0, 0, t(y))` (ERP `(cos t cos p, cos t sin p, sin t)`, perspective
/// `(1, -(x - cx) / fx, -(y - cy) / fy)`).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Rays {
    /// Per sampled column, the ray's column factor `c(x)` (camera space).
    pub(super) col_dir: Vec<DVec3>,
    /// Per sampled row, the ray's row scale `s(y)` and row term `t(y)` (camera space `z`).
    pub(super) row_scale: Vec<f64>,
    pub(super) row_z: Vec<f64>,
}

impl Rays {
    pub(super) fn new(camera: &Camera, d: usize) -> Self {
        let (w, h) = (camera.width(), camera.height());
        let (cols, rows) = (w.div_ceil(d), h.div_ceil(d));
        let ray = |x: usize, y: usize| camera.ray(DVec2::new(x as f64 + 0.5, y as f64 + 0.5));
        let (col_dir, row_scale, row_z) = match camera.projection {
            Projection::Equirect { .. } => {
                // Row 0's latitude may be a pole (cos = 0): take the longitude from the
                // image's middle row, the latitude from column 0.
                let mid = h / 2;
                let col_dir = (0..cols)
                    .map(|bx| {
                        let r = ray(sample(bx, d, w), mid);
                        DVec3::new(r.x, r.y, 0.0).normalize_or_zero()
                    })
                    .collect();
                let (scale, z) = (0..rows)
                    .map(|by| {
                        let r = ray(0, sample(by, d, h));
                        (r.x.hypot(r.y), r.z)
                    })
                    .unzip();
                (col_dir, scale, z)
            }
            Projection::Perspective { .. } => {
                let col_dir = (0..cols)
                    .map(|bx| {
                        let r = ray(sample(bx, d, w), 0);
                        DVec3::new(r.x, r.y, 0.0)
                    })
                    .collect();
                let z = (0..rows).map(|by| ray(0, sample(by, d, h)).z).collect();
                (col_dir, vec![1.0; rows], z)
            }
        };
        Self {
            col_dir,
            row_scale,
            row_z,
        }
    }
}

/// A depth map's value as a cloud keeps it: `NaN` where it is not finite and positive
/// (invalid).
#[inline(always)]
pub(super) fn valid_or_nan(z: f32) -> f32 {
    // `&`, not `&&`: no branch, so loops over it vectorize.
    if z.is_finite() & (z > 0.0) {
        z
    } else {
        f32::NAN
    }
}

/// Sets the mask bit of every index (indices past the mask are misses and skipped).
///
/// Misses come in runs (points behind the target, culled blocks): groups of 16 that all miss
/// are skipped with one vector test. In the others, neighbouring points mostly land in the
/// same word, and each bit set there is a read-modify-write that waits for the previous one:
/// four interleaved runs through the group keep four such chains in flight.
#[inline(never)]
fn scatter(words: &mut [u64], idx: &[u32]) {
    let mut set = |i: u32| {
        if let Some(w) = words.get_mut((i >> 6) as usize) {
            *w |= 1 << (i & 63);
        }
    };
    let mut groups = idx.chunks_exact(16);
    for g in &mut groups {
        if g.iter().fold(u32::MAX, |a, &i| a & i) == u32::MAX {
            continue;
        }
        for j in 0..4 {
            set(g[j]);
            set(g[j + 4]);
            set(g[j + 8]);
            set(g[j + 12]);
        }
    }
    groups.remainder().iter().for_each(|&i| set(i));
}

/// The pixel sampled for block `b` of size `d` in an image `n` pixels long: the block's centre
/// pixel, clamped to the image.
fn sample(b: usize, d: usize, n: usize) -> usize {
    (b * d + d / 2).min(n - 1)
}

impl PointCloud {
    /// Samples every `d`-th pixel (the centre pixel of each `d x d` block) of a reference view
    /// with depth map `depth` (metres as [`Camera::unproject`] takes them, row-major `W x H`;
    /// non-finite or non-positive values are invalid and left out).
    pub fn from_depth(camera: &Camera, depth: &[f32], d: usize) -> Result<Self> {
        let (w, h) = (camera.width(), camera.height());
        if depth.len() != w * h {
            return Err(SelectionError::DepthSize {
                camera: camera.name.clone(),
                found: depth.len(),
                expected: w * h,
            }
            .into());
        }
        if d == 0 {
            return Err(SelectionError::Ratio {
                d,
                allowed: super::MASK_RATIOS.to_vec(),
            }
            .into());
        }
        let (cols, rows) = (w.div_ceil(d), h.div_ceil(d));
        let mut samples = Vec::with_capacity(cols * rows);
        if d == 1 {
            // Every pixel: one pass that vectorizes.
            samples.extend(depth.iter().map(|&z| valid_or_nan(z)));
        }
        for by in (0..rows).filter(|_| d > 1) {
            let y = sample(by, d, h);
            samples.extend((0..cols).map(|bx| valid_or_nan(depth[y * w + sample(bx, d, w)])));
        }
        let valid = samples.iter().filter(|z| !z.is_nan()).count();
        Ok(Self {
            camera: camera.clone(),
            d,
            cols,
            rows,
            depth: samples,
            rays: Rays::new(camera, d),
            valid,
        })
    }

    /// Number of points (samples with a valid depth).
    pub fn len(&self) -> usize {
        self.valid
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.valid == 0
    }

    /// The reference camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The points in world space (metres, OMAF axes), row by row, by [`Camera::unproject`] in
    /// `f64`.
    pub fn points(&self) -> impl Iterator<Item = DVec3> + '_ {
        let (w, h) = (self.camera.width(), self.camera.height());
        (0..self.rows).flat_map(move |by| {
            (0..self.cols).filter_map(move |bx| {
                let z = self.depth[by * self.cols + bx];
                let px = DVec2::new(
                    sample(bx, self.d, w) as f64 + 0.5,
                    sample(by, self.d, h) as f64 + 0.5,
                );
                (!z.is_nan()).then(|| self.camera.to_world(self.camera.unproject(px, z as f64)))
            })
        })
    }

    /// The raw warped mask in `target` (no hole filtering): a `ceil(W / d) x ceil(H / d)` mask
    /// of the target pixels that some point projects into.
    ///
    /// Runs on the calling thread (one view is one task; [`coverage_masks`] runs the views in
    /// parallel). Rows of points are transformed and projected in `f32` loops that the compiler
    /// vectorizes (AVX2 where the CPU has it), the angles in explicit AVX2 + FMA
    /// code, with a polynomial `atan2` good to 0.01 pixel on a 2048-pixel 180-degree panorama;
    /// then their mask bits are set.
    pub fn warp(&self, target: &Camera) -> Mask {
        let d = self.d;
        let mut mask = Mask::new(target.width().div_ceil(d), target.height().div_ceil(d));
        if mask.words().len() * 64 >= (u32::MAX - 63) as usize {
            return self.warp_reference(target);
        }
        let plan = WarpPlan::new(
            &self.camera,
            &self.rays,
            d,
            target,
            mask.words_per_row(),
            u32::MAX,
        );
        let words = mask.words_mut();
        let (mut idx, mut scratch) = (vec![0u32; self.cols], vec![0f32; 3 * self.cols]);
        for by in 0..self.rows {
            plan.row(self, by, &mut idx, &mut scratch);
            scatter(words, &idx);
        }
        widen_near_poles(&mut mask, target, d);
        mask
    }

    /// [`PointCloud::warp`] point by point with [`Camera::unproject`] and [`Camera::project`]
    /// in `f64`: the reference the fast path is tested against.
    pub fn warp_reference(&self, target: &Camera) -> Mask {
        let d = self.d;
        let (mw, mh) = (target.width().div_ceil(d), target.height().div_ceil(d));
        let mut m = Mask::new(mw, mh);
        for p in self.points() {
            if let Some((px, _)) = target.project(target.to_camera(p))
                && target.in_image(px)
            {
                m.set(
                    ((px.x as usize) / d).min(mw - 1),
                    ((px.y as usize) / d).min(mh - 1),
                );
            }
        }
        widen_near_poles(&mut m, target, d);
        m
    }
}

/// The horizontal footprint, in mask pixels, of one point in each mask row of an
/// equirectangular target: `round(1 / cos(latitude))` at the row's centre, at most the row's
/// width. `None` for perspective targets (no such stretch).
///
/// An equirectangular row at latitude `t` spans the same longitudes as the equator in
/// `cos(t)` of its length, so its pixels are `1 / cos(t)` times narrower than the points that
/// land there are apart: near the poles the warped mask would be mostly holes that no `k x k`
/// hole filter can tell from uncovered space (a 2048-row target at 88 degrees gets one point
/// in 29 pixels). Each point therefore covers one equatorial pixel's width of its row. The
/// thesis's Alg. 1 is silent on this; without it even all 24 Museum views leave the top and
/// bottom rows of every target uncovered.
pub fn pole_footprints(target: &Camera, d: usize) -> Option<Vec<usize>> {
    let Projection::Equirect { ver_range_deg, .. } = target.projection else {
        return None;
    };
    let (mw, mh, h) = (
        target.width().div_ceil(d),
        target.height().div_ceil(d),
        target.height() as f64,
    );
    let [v0, v1] = ver_range_deg.map(f64::to_radians);
    Some(
        (0..mh)
            .map(|my| {
                let y = ((my as f64 + 0.5) * d as f64).min(h);
                let lat = v1 - y / h * (v1 - v0);
                let c = lat.cos().abs().max(1.0 / mw as f64);
                ((1.0 / c).round() as usize).clamp(1, mw)
            })
            .collect(),
    )
}

/// Applies [`pole_footprints`] to a raw warped mask (centred runs; wrapping on 360-degree
/// targets).
fn widen_near_poles(mask: &mut Mask, target: &Camera, d: usize) {
    let Some(widths) = pole_footprints(target, d) else {
        return;
    };
    let wrap = target.is_full_360();
    for (y, &n) in widths.iter().enumerate() {
        if n > 1 {
            let left = (n - 1) / 2;
            mask.dilate_row(y, left, n - 1 - left, wrap);
        }
    }
}

/// The coverage mask of a reference view in a target camera: the warped mask, hole filtered.
pub fn coverage_mask(cloud: &PointCloud, target: &Camera, filter: HoleFilter) -> Mask {
    cloud.warp(target).hole_filter(filter)
}

/// [`coverage_mask`] of every reference view's cloud in `target`, one view per task in
/// parallel (rayon).
pub fn coverage_masks(clouds: &[PointCloud], target: &Camera, filter: HoleFilter) -> Vec<Mask> {
    clouds
        .par_iter()
        .map(|c| coverage_mask(c, target, filter))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::angles::*;
    use super::plan::*;
    use super::*;
    use crate::mpeg::Projection;
    use rand::RngExt;

    fn erp(name: &str, position: DVec3, ypr: [f64; 3], hor: [f64; 2], res: [u32; 2]) -> Camera {
        Camera::new(
            name,
            position,
            ypr,
            res,
            Projection::Equirect {
                hor_range_deg: hor,
                ver_range_deg: [-90.0, 90.0],
            },
            [0.5, 25.0],
        )
    }

    /// Depth of a room: the distance from `camera`'s centre along each pixel's ray to a sphere
    /// of radius 4 m around the origin.
    fn room_depth(camera: &Camera) -> Vec<f32> {
        let (w, h) = (camera.width(), camera.height());
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let dir =
                    camera.rotation() * camera.ray(DVec2::new(x as f64 + 0.5, y as f64 + 0.5));
                let dir = dir.normalize();
                let o = camera.position;
                // |o + t dir| = 4
                let b = o.dot(dir);
                let t = -b + (b * b - o.length_squared() + 16.0).sqrt();
                let radial = t; // unit ray: radial distance
                out.push(match camera.projection {
                    Projection::Equirect { .. } => radial as f32,
                    Projection::Perspective { .. } => (radial * dir.dot(camera.forward())) as f32,
                });
            }
        }
        out
    }

    #[test]
    fn an_identical_camera_covers_everything() {
        let cam = erp(
            "v0",
            DVec3::new(0.1, -0.2, 0.0),
            [30.0, 10.0, 0.0],
            [-90.0, 90.0],
            [256, 256],
        );
        for d in [1, 2, 4, 8] {
            let cloud = PointCloud::from_depth(&cam, &room_depth(&cam), d).unwrap();
            let m = coverage_mask(&cloud, &cam, HoleFilter::default());
            assert_eq!((m.width(), m.height()), (256 / d, 256 / d));
            assert_eq!(m.count(), m.len(), "d = {d}");
        }
    }

    #[test]
    fn a_camera_facing_away_covers_nothing() {
        let reference = Camera::new(
            "front",
            DVec3::ZERO,
            [0.0, 0.0, 0.0],
            [128, 96],
            Projection::Perspective {
                focal: [80.0, 80.0],
                principal: [64.0, 48.0],
            },
            [0.5, 25.0],
        );
        let mut target = reference.clone();
        target.rotation_deg = [180.0, 0.0, 0.0];
        let cloud = PointCloud::from_depth(&reference, &room_depth(&reference), 1).unwrap();
        assert_eq!(
            coverage_mask(&cloud, &target, HoleFilter::default()).count(),
            0
        );
        assert_eq!(
            coverage_mask(&cloud, &reference, HoleFilter::default()).count(),
            128 * 96
        );
    }

    #[test]
    fn filtering_fills_warp_holes_but_keeps_the_coverage_boundary() {
        // A 180-degree reference looking forward; a full-panorama target 15 cm away (the
        // thesis's 3DoF+ head motion). The raw warp has holes; filtered, the front half is
        // covered and the back half stays empty.
        let reference = erp("v", DVec3::ZERO, [0.0; 3], [-90.0, 90.0], [256, 256]);
        let target = erp(
            "t",
            DVec3::new(-0.15, 0.1, 0.05),
            [0.0; 3],
            [-180.0, 180.0],
            [512, 256],
        );
        let cloud = PointCloud::from_depth(&reference, &room_depth(&reference), 1).unwrap();
        let raw = cloud.warp(&target);
        let filtered = raw.hole_filter(HoleFilter::default());
        assert!(filtered.count() > raw.count(), "no holes to fill");
        // Columns x in [128, 384) face forward (phi in (-90, 90)).
        let inside = |x: usize| (140..372).contains(&x);
        let outside = |x: usize| !(116..396).contains(&x);
        let (mut inside_covered, mut inside_total, mut outside_covered) = (0, 0, 0);
        // Latitudes within 45 degrees (near the poles the moved boundary bends).
        for y in 64..192 {
            for x in 0..512 {
                if inside(x) {
                    inside_total += 1;
                    inside_covered += filtered.get(x, y) as usize;
                } else if outside(x) {
                    outside_covered += filtered.get(x, y) as usize;
                }
            }
        }
        assert!(
            inside_covered as f64 / inside_total as f64 > 0.999,
            "{inside_covered}/{inside_total}"
        );
        assert_eq!(outside_covered, 0);
    }

    #[test]
    fn fast_warp_matches_the_exact_camera_projection() {
        let mut rng = crate::stats::seeded_rng(3);
        let mut r = || rng.random::<f64>();
        let perspective = |name: &str, position, ypr, res: [u32; 2]| {
            Camera::new(
                name,
                position,
                ypr,
                res,
                Projection::Perspective {
                    focal: [res[0] as f64 * 0.6, res[0] as f64 * 0.62],
                    principal: [res[0] as f64 / 2.0, res[1] as f64 / 2.0 + 3.0],
                },
                [0.5, 25.0],
            )
        };
        let references = [
            erp(
                "r180",
                DVec3::new(0.05, 0.0, 0.0),
                [10.0, 0.0, 0.0],
                [-90.0, 90.0],
                [300, 256],
            ),
            erp(
                "r360",
                DVec3::new(-0.1, 0.1, 0.02),
                [0.0, 5.0, 3.0],
                [-180.0, 180.0],
                [400, 200],
            ),
            perspective(
                "rp",
                DVec3::new(0.0, 0.2, 0.0),
                [-20.0, 0.0, 0.0],
                [320, 240],
            ),
        ];
        let targets = [
            erp("half", DVec3::ZERO, [0.0; 3], [-90.0, 90.0], [2048, 2048]),
            erp(
                "full",
                DVec3::new(0.1, 0.2, -0.1),
                [40.0, 20.0, -10.0],
                [-180.0, 180.0],
                [1024, 512],
            ),
            erp("seam", DVec3::ZERO, [0.0; 3], [100.0, 260.0], [512, 512]),
            erp(
                "odd",
                DVec3::new(-0.3, 0.0, 0.1),
                [-75.0, 5.0, 0.0],
                [-60.0, 50.0],
                [333, 211],
            ),
            perspective(
                "p",
                DVec3::new(0.2, -0.1, 0.3),
                [25.0, -10.0, 5.0],
                [640, 480],
            ),
        ];
        for reference in &references {
            let depth: Vec<f32> = (0..reference.width() * reference.height())
                .map(|_| match r() {
                    v if v < 0.01 => f32::NAN,
                    v if v < 0.02 => 0.0,
                    v => (0.3 + 8.0 * v) as f32,
                })
                .collect();
            for d in [1, 4, 16] {
                let cloud = PointCloud::from_depth(reference, &depth, d).unwrap();
                let landed: usize = targets.iter().map(|t| check_warp(&cloud, t)).sum();
                assert!(
                    landed > cloud.len(),
                    "{} d {d}: only {landed} points land",
                    reference.name
                );
            }
        }
        assert!((fast_atan2(1.0, -1.0) - 3.0 * std::f32::consts::FRAC_PI_4).abs() < 2e-5);
        assert!((fast_atan2(-1e-3, -1.0) + std::f32::consts::PI).abs() < 2e-3);
        assert!(fast_atan2(0.0, 0.0).is_nan());
    }

    /// Every point's fast mask pixel holds its exact projection (to 0.02 pixel), in/out
    /// disagreements are on the image's edge, and the warp sets exactly those pixels. Returns
    /// how many points land.
    fn check_warp(cloud: &PointCloud, target: &Camera) -> usize {
        let d = cloud.d;
        let name = format!("{} -> {} d {d}", cloud.camera.name, target.name);
        let m = Mask::new(target.width().div_ceil(d), target.height().div_ceil(d));
        let plan = WarpPlan::new(
            &cloud.camera,
            &cloud.rays,
            d,
            target,
            m.words_per_row(),
            u32::MAX,
        );
        let (w, h) = (target.width() as f64, target.height() as f64);
        let mut want = m.clone();
        let (mut landed, mut points) = (0, cloud.points());
        let (mut idx, mut scratch) = (vec![0u32; cloud.cols], vec![0f32; 3 * cloud.cols]);
        for by in 0..cloud.rows {
            plan.row(cloud, by, &mut idx, &mut scratch);
            for bx in 0..cloud.cols {
                let i = idx[bx];
                if cloud.depth[by * cloud.cols + bx].is_nan() {
                    assert_eq!(i, u32::MAX, "{name}: an invalid depth landed");
                    continue;
                }
                let p = points.next().unwrap();
                let exact = target.project(target.to_camera(p)).map(|(px, _)| px);
                let inside = exact.filter(|px| target.in_image(*px));
                match (i != u32::MAX, inside) {
                    (true, Some(px)) => {
                        landed += 1;
                        let s = plan.proj.stride_bits as usize;
                        let (mx, my) = (i as usize % s, i as usize / s);
                        let x1 = if mx as u32 == plan.proj.last_x {
                            w
                        } else {
                            ((mx + 1) * d) as f64
                        };
                        let y1 = if my as u32 == plan.proj.last_y {
                            h
                        } else {
                            ((my + 1) * d) as f64
                        };
                        assert!(
                            ((mx * d) as f64 - 0.02..=x1 + 0.02).contains(&px.x)
                                && ((my * d) as f64 - 0.02..=y1 + 0.02).contains(&px.y),
                            "{name}: {p} -> {px}, fast pixel ({mx}, {my})"
                        );
                        want.set(mx, my);
                    }
                    (false, None) => {}
                    (fast, _) => {
                        if fast {
                            want.words_mut()[(i >> 6) as usize] |= 1 << (i & 63);
                        }
                        if let Some(px) = exact {
                            let edge =
                                px.x.abs()
                                    .min((px.x - w).abs())
                                    .min(px.y.abs())
                                    .min((px.y - h).abs());
                            assert!(edge < 0.05, "{name}: {p} -> {px}: in/out disagree");
                        }
                    }
                }
            }
        }
        assert!(points.next().is_none());
        widen_near_poles(&mut want, target, d);
        assert_eq!(cloud.warp(target), want, "{name}");
        landed
    }

    #[test]
    fn a_convex_room_seen_from_nearby_covers_the_poles_too() {
        // Inside a sphere every direction is visible from every point: a full panorama 12 cm
        // away, pitched and rolled, must be covered everywhere, polar rows included.
        let reference = erp("r", DVec3::ZERO, [0.0; 3], [-180.0, 180.0], [512, 256]);
        let target = erp(
            "t",
            DVec3::new(0.1, 0.05, 0.05),
            [20.0, 15.0, 5.0],
            [-180.0, 180.0],
            [512, 256],
        );
        let cloud = PointCloud::from_depth(&reference, &room_depth(&reference), 1).unwrap();
        let m = coverage_mask(&cloud, &target, HoleFilter::default());
        let rows = |r: std::ops::Range<usize>| {
            let n = r.len() * 512;
            r.flat_map(|y| (0..512).map(move |x| (x, y)))
                .filter(|&(x, y)| m.get(x, y))
                .count() as f64
                / n as f64
        };
        assert!(rows(0..8) > 0.99, "north polar rows {}", rows(0..8));
        assert!(rows(248..256) > 0.99, "south polar rows {}", rows(248..256));
        assert!(m.coverage() > 0.999, "{}", m.coverage());
        assert_eq!(pole_footprints(&target, 1).unwrap()[128], 1);
        assert!(pole_footprints(&target, 1).unwrap()[0] > 50);
        assert!(
            pole_footprints(
                &Camera::new(
                    "p",
                    DVec3::ZERO,
                    [0.0; 3],
                    [8, 8],
                    Projection::Perspective {
                        focal: [4.0, 4.0],
                        principal: [4.0, 4.0]
                    },
                    [0.5, 25.0]
                ),
                1
            )
            .is_none()
        );
    }

    #[test]
    fn vector_angles_equal_the_scalar_ones() {
        let mut rng = crate::stats::seeded_rng(17);
        let mut r = || rng.random_range(-1.0f32..1.0);
        // Random points, points on the axes and planes, the origin, and a NaN.
        let mut pts: Vec<[f32; 3]> = (0..4000)
            .map(|_| [r() * 5.0, r() * 5.0, r() * 5.0])
            .collect();
        pts.extend([
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [-2.0, -1e-7, 0.5],
            [0.0, 0.0, 0.0],
            [f32::NAN, f32::NAN, f32::NAN],
            [3.0, -3.0, -3.0],
        ]);
        let mut x: Vec<u32> = pts.iter().map(|p| p[0].to_bits()).collect();
        let mut y: Vec<f32> = pts.iter().map(|p| p[1]).collect();
        let z: Vec<f32> = pts.iter().map(|p| p[2]).collect();
        angles(&mut x, &mut y, &z);
        for (i, p) in pts.iter().enumerate() {
            let rxy = (p[0] * p[0] + p[1] * p[1]).sqrt();
            let (phi, theta) = fast_atan2_pair(p[1], p[0], p[2], rxy);
            let (gp, gt) = (f32::from_bits(x[i]), y[i]);
            if phi.is_nan() || theta.is_nan() {
                assert!(gp.is_nan() || gt.is_nan(), "{p:?}: ({gp}, {gt})");
                continue;
            }
            assert!((gp - phi).abs() < 2e-6, "{p:?}: phi {gp} vs {phi}");
            assert!((gt - theta).abs() < 2e-6, "{p:?}: theta {gt} vs {theta}");
            // And both within the polynomial's 1e-5 of the exact angles.
            let exact = (
                (p[1] as f64).atan2(p[0] as f64),
                (p[2] as f64).atan2(rxy as f64),
            );
            assert!((gp as f64 - exact.0).abs() < 2e-5 && (gt as f64 - exact.1).abs() < 2e-5);
        }
    }

    #[test]
    fn bad_depth_maps_are_errors() {
        let cam = erp("v0", DVec3::ZERO, [0.0; 3], [-90.0, 90.0], [16, 16]);
        assert!(PointCloud::from_depth(&cam, &[1.0; 10], 1).is_err());
        assert!(PointCloud::from_depth(&cam, &[1.0; 256], 0).is_err());
        let mut depth = vec![2.0f32; 256];
        depth[5] = f32::NAN;
        depth[6] = 0.0;
        assert_eq!(PointCloud::from_depth(&cam, &depth, 1).unwrap().len(), 254);
    }
}
