//! Mask generation by 3D warping (thesis 4.2.1): which target pixels a reference view covers.
//!
//! 1. *Unprojection*: every `d`-th pixel of the reference view (down-sampling ratio `d`, thesis
//!    Fig. 4.11), at its depth, becomes a 3D point ([`PointCloud::from_depth`]). The cloud is in
//!    world space, so it is built once per reference view and reused for every target pose, as
//!    the thesis suggests.
//! 2. *Affine transform* and 3. *projection* into the target camera ([`PointCloud::warp`]):
//!    each point that lands inside the target image sets its pixel in a mask of
//!    `ceil(W / d) x ceil(H / d)` target pixels.
//! 4. *Hole filtering* ([`Mask::hole_filter`], thesis Alg. 1) closes the holes that the sparse
//!    point cloud leaves inside covered areas ([`coverage_mask`]).

use super::{HoleFilter, Mask};
use crate::error::{LfError, Result};
use crate::mpeg::{Camera, Projection};
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// A reference view's pixels as points in world space (metres, OMAF axes).
#[derive(Clone, Debug, PartialEq)]
pub struct PointCloud {
    /// The points; pixels with invalid depth are left out.
    pub points: Vec<DVec3>,
    /// The down-sampling ratio it was built with.
    pub d: usize,
}

impl PointCloud {
    /// Unprojects every `d`-th pixel (the centre pixel of each `d x d` block) of a reference
    /// view with depth map `depth` (metres as [`Camera::unproject`] takes them, row-major
    /// `W x H`; non-finite or non-positive values are invalid).
    pub fn from_depth(camera: &Camera, depth: &[f32], d: usize) -> Result<Self> {
        let (w, h) = (camera.width(), camera.height());
        if depth.len() != w * h {
            return Err(LfError::Invalid(format!(
                "depth map of camera {} has {} values, its resolution {w}x{h} needs {}",
                camera.name,
                depth.len(),
                w * h
            )));
        }
        if d == 0 {
            return Err(LfError::Invalid(
                "down-sampling ratio d must be at least 1".into(),
            ));
        }
        let points = (0..h.div_ceil(d))
            .into_par_iter()
            .flat_map_iter(|by| {
                let y = (by * d + d / 2).min(h - 1);
                (0..w.div_ceil(d)).filter_map(move |bx| {
                    let x = (bx * d + d / 2).min(w - 1);
                    let z = depth[y * w + x];
                    (z.is_finite() && z > 0.0).then(|| {
                        camera.to_world(
                            camera.unproject(DVec2::new(x as f64 + 0.5, y as f64 + 0.5), z as f64),
                        )
                    })
                })
            })
            .collect();
        Ok(Self { points, d })
    }

    /// The raw warped mask in `target` (no hole filtering): a `ceil(W / d) x ceil(H / d)` mask
    /// of the target pixels that some point projects into.
    pub fn warp(&self, target: &Camera) -> Mask {
        let d = self.d;
        let (mw, mh) = (target.width().div_ceil(d), target.height().div_ceil(d));
        // World to target camera space, built once (not per point).
        let (rt, origin) = (target.rotation().transpose(), target.position);
        let erp = ErpProjector::new(target);
        let (w, h) = (target.width() as f32, target.height() as f32);
        self.points
            .par_chunks(1 << 14)
            .fold(
                || Mask::new(mw, mh),
                |mut m, chunk| {
                    for &p in chunk {
                        let q = rt * (p - origin);
                        let px = match &erp {
                            Some(e) => e.project(q),
                            None => target.project(q).map(|(px, _)| (px.x as f32, px.y as f32)),
                        };
                        if let Some((x, y)) = px
                            && (0.0..w).contains(&x)
                            && (0.0..h).contains(&y)
                        {
                            m.set(
                                ((x as usize) / d).min(mw - 1),
                                ((y as usize) / d).min(mh - 1),
                            );
                        }
                    }
                    m
                },
            )
            .reduce(
                || Mask::new(mw, mh),
                |mut a, b| {
                    a.union_with(&b);
                    a
                },
            )
    }
}

/// `atan2(y, x)` to within about 1e-5 rad (0.01 pixel on a 2048-pixel 180-degree image):
/// a minimax polynomial for `atan` on `[0, 1]` and octant folding. Mask generation calls it
/// twice per point; `f64::atan2` made it several times slower.
#[inline(always)]
fn fast_atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let a = ax.min(ay) / ax.max(ay).max(f32::MIN_POSITIVE);
    let s = a * a;
    // Abramowitz & Stegun 4.4.49: |error| <= 1e-5 rad on [0, 1].
    let mut r =
        a * (0.999_866 + s * (-0.330_299_5 + s * (0.180_141 + s * (-0.085_133 + s * 0.020_835_1))));
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 { -r } else { r }
}

/// [`Camera::project`] for an equirectangular target with [`fast_atan2`], in `f32`.
struct ErpProjector {
    h1: f32,
    centre: f32,
    full: bool,
    sx: f32,
    v1: f32,
    sy: f32,
}

impl ErpProjector {
    fn new(target: &Camera) -> Option<Self> {
        let Projection::Equirect {
            hor_range_deg,
            ver_range_deg,
        } = target.projection
        else {
            return None;
        };
        let [h0, h1] = hor_range_deg.map(|v| v.to_radians() as f32);
        let [v0, v1] = ver_range_deg.map(|v| v.to_radians() as f32);
        let span = h1 - h0;
        Some(Self {
            h1,
            centre: (h0 + h1) / 2.0,
            full: (span - std::f32::consts::TAU).abs() < 1e-6,
            sx: target.width() as f32 / span,
            v1,
            sy: target.height() as f32 / (v1 - v0),
        })
    }

    /// Continuous pixel coordinates of a camera-space point (OMAF axes); may lie outside.
    #[inline(always)]
    fn project(&self, q: DVec3) -> Option<(f32, f32)> {
        use std::f32::consts::{PI, TAU};
        let (x, y, z) = (q.x as f32, q.y as f32, q.z as f32);
        let rxy = (x * x + y * y).sqrt();
        if rxy == 0.0 && z == 0.0 {
            return None;
        }
        let phi = fast_atan2(y, x);
        let theta = fast_atan2(z, rxy);
        // Wrapping by compare-and-add: `rem_euclid` is a libm call, as slow as the rest here.
        let wrap = |mut v: f32, lo: f32| {
            while v < lo {
                v += TAU;
            }
            while v >= lo + TAU {
                v -= TAU;
            }
            v
        };
        let u = if self.full {
            wrap(self.h1 - phi, 0.0) * self.sx
        } else {
            (self.h1 - (self.centre + wrap(phi - self.centre, -PI))) * self.sx
        };
        Some((u, (self.v1 - theta) * self.sy))
    }
}

/// The coverage mask of a reference view in a target camera: the warped mask, hole filtered.
pub fn coverage_mask(cloud: &PointCloud, target: &Camera, filter: HoleFilter) -> Mask {
    cloud.warp(target).hole_filter(filter)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpeg::Projection;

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
    fn fast_projection_matches_the_exact_camera_projection() {
        let mut seed = 3u64;
        let mut r = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for hor in [[-90.0, 90.0], [-180.0, 180.0], [100.0, 260.0]] {
            let cam = erp("t", DVec3::ZERO, [0.0; 3], hor, [2048, 2048]);
            let fast = ErpProjector::new(&cam).unwrap();
            for _ in 0..20_000 {
                let q = DVec3::new(r(), r(), r()) * 5.0;
                let exact = cam.project(q).filter(|(p, _)| cam.in_image(*p));
                let (x, y) = fast.project(q).unwrap();
                match exact {
                    Some((p, _)) => {
                        assert!(
                            (p.x - x as f64).abs() < 0.02 && (p.y - y as f64).abs() < 0.02,
                            "{q}: {p} vs ({x}, {y})"
                        );
                    }
                    // Outside the range: the fast path lands outside the image too (or on its edge).
                    None => assert!(
                        !(0.01..2047.99).contains(&x) || !(0.01..2047.99).contains(&y),
                        "{q}: ({x}, {y})"
                    ),
                }
            }
        }
        assert!((fast_atan2(1.0, -1.0) - 3.0 * std::f32::consts::FRAC_PI_4).abs() < 2e-5);
        assert!((fast_atan2(-1e-3, -1.0) + std::f32::consts::PI).abs() < 2e-3);
    }

    #[test]
    fn bad_depth_maps_are_errors() {
        let cam = erp("v0", DVec3::ZERO, [0.0; 3], [-90.0, 90.0], [16, 16]);
        assert!(PointCloud::from_depth(&cam, &[1.0; 10], 1).is_err());
        assert!(PointCloud::from_depth(&cam, &[1.0; 256], 0).is_err());
        let mut depth = vec![2.0f32; 256];
        depth[5] = f32::NAN;
        depth[6] = 0.0;
        assert_eq!(
            PointCloud::from_depth(&cam, &depth, 1)
                .unwrap()
                .points
                .len(),
            254
        );
    }
}
