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

use super::{HoleFilter, Mask};
use crate::error::{LfError, Result};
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
    /// Per sampled column, the ray's column factor `c(x)` (camera space).
    col_dir: Vec<DVec3>,
    /// Per sampled row, the ray's row scale `s(y)` and row term `t(y)` (camera space `z`).
    row_scale: Vec<f64>,
    row_z: Vec<f64>,
    valid: usize,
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
        let (cols, rows) = (w.div_ceil(d), h.div_ceil(d));
        let valid_or_nan = |z: f32| {
            if z.is_finite() && z > 0.0 {
                z
            } else {
                f32::NAN
            }
        };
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
        // The ray at (x, y) is s(y) c(x) + (0, 0, t(y)): ERP `(cos t cos p, cos t sin p, sin t)`,
        // perspective `(1, -(x - cx) / fx, -(y - cy) / fy)`.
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
        Ok(Self {
            camera: camera.clone(),
            d,
            cols,
            rows,
            depth: samples,
            col_dir,
            row_scale,
            row_z,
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
        let plan = WarpPlan::new(self, target, mask.words_per_row(), u32::MAX);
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
    let wrap = matches!(target.projection, Projection::Equirect { hor_range_deg, .. }
        if ((hor_range_deg[1] - hor_range_deg[0]) - 360.0).abs() < 1e-9);
    for (y, &n) in widths.iter().enumerate() {
        if n > 1 {
            let left = (n - 1) / 2;
            mask.dilate_row(y, left, n - 1 - left, wrap);
        }
    }
}

/// `atan2(y, x)` to within about 1e-5 rad (0.01 pixel on a 2048-pixel 180-degree image):
/// a minimax polynomial for `atan` on `[0, 1]` and octant folding, without branches so that
/// it vectorizes. `f64::atan2` made mask generation several times slower.
#[cfg(test)]
#[inline(always)]
fn fast_atan2(y: f32, x: f32) -> f32 {
    let (lo, hi) = fold(y, x);
    unfold(lo / hi, y, x)
}

/// [`fast_atan2`] of two points with one division (`a / b = a d / (b d)`): mask generation
/// needs both angles of every point, and division is the slowest vector operation. `NaN` when
/// either point is the origin (or a product underflows, within 1e-19 of it): such points are
/// the camera centre or on its vertical axis, and miss.
#[inline(always)]
fn fast_atan2_pair(y1: f32, x1: f32, y2: f32, x2: f32) -> (f32, f32) {
    let ((lo1, hi1), (lo2, hi2)) = (fold(y1, x1), fold(y2, x2));
    let inv = 1.0 / (hi1 * hi2);
    (
        unfold(lo1 * hi2 * inv, y1, x1),
        unfold(lo2 * hi1 * inv, y2, x2),
    )
}

/// The smaller and larger of `|x|`, `|y|`.
#[inline(always)]
fn fold(y: f32, x: f32) -> (f32, f32) {
    let (ax, ay) = (x.abs(), y.abs());
    if ax < ay { (ax, ay) } else { (ay, ax) }
}

/// `atan2(y, x)` from `a = min(|x|, |y|) / max(|x|, |y|)`.
#[inline(always)]
fn unfold(a: f32, y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let s = a * a;
    // Abramowitz & Stegun 4.4.49: |error| <= 1e-5 rad on [0, 1].
    let mut r =
        a * (0.999_866 + s * (-0.330_299_5 + s * (0.180_141 + s * (-0.085_133 + s * 0.020_835_1))));
    r = if y.abs() > x.abs() { FRAC_PI_2 - r } else { r };
    r = if x < 0.0 { PI - r } else { r };
    r.copysign(y)
}

/// One cloud's warp into one target, in `f32`: the transformed ray tables and the target's
/// projection ([`Camera::project`]) to the bit index of the mask pixel.
struct WarpPlan {
    /// `A c(x)` per column, by coordinate.
    col: [Vec<f32>; 3],
    /// `s(y)` and `t(y) A e_z` per row.
    row_scale: Vec<f32>,
    row_add: Vec<[f32; 3]>,
    /// `b`.
    offset: [f32; 3],
    proj: Projector,
}

impl WarpPlan {
    fn new(cloud: &PointCloud, target: &Camera, words_per_row: usize, miss: u32) -> Self {
        let (a, b) = relative_transform(&cloud.camera, target);
        let cols: Vec<DVec3> = cloud.col_dir.iter().map(|&c| a * c).collect();
        let f32s = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32];
        Self {
            col: [0, 1, 2].map(|k| cols.iter().map(|c| c[k] as f32).collect()),
            row_scale: cloud.row_scale.iter().map(|&s| s as f32).collect(),
            row_add: cloud.row_z.iter().map(|&t| f32s(a.z_axis * t)).collect(),
            offset: f32s(b),
            proj: Projector::new(target, cloud.d, words_per_row, miss),
        }
    }

    /// Row `by` of the cloud with the plan's tables.
    fn input<'a>(&'a self, cloud: &'a PointCloud, by: usize) -> RowInput<'a> {
        let n = cloud.cols;
        RowInput {
            depth: &cloud.depth[by * n..(by + 1) * n],
            col: [&self.col[0][..n], &self.col[1][..n], &self.col[2][..n]],
            scale: self.row_scale[by],
            add: self.row_add[by],
            offset: self.offset,
        }
    }

    /// The mask bit index of each point of row `by`, the plan's `miss` index for points that
    /// miss.
    fn row(&self, cloud: &PointCloud, by: usize, out: &mut [u32], scratch: &mut [f32]) {
        let n = cloud.cols;
        let row = self.input(cloud, by);
        self.proj
            .indices(&row, &mut out[..n], &mut scratch[..3 * n]);
    }
}

/// A cloud's rows projected to continuous pixel coordinates of a camera, in `f32`: the fast
/// path of [`Camera::project`] for whole rows (the same tables and `atan2` as
/// [`PointCloud::warp`]), used by the synthesizer's fast path. Build the cloud with `d = 1` to
/// project every pixel.
pub(crate) struct RowProjection {
    plan: WarpPlan,
    erp: bool,
}

impl RowProjection {
    /// The projection of `cloud`'s points into `camera`.
    pub(crate) fn new(cloud: &PointCloud, camera: &Camera) -> Self {
        Self {
            plan: WarpPlan::new(cloud, camera, 0, u32::MAX),
            erp: matches!(camera.projection, Projection::Equirect { .. }),
        }
    }

    /// For each point of row `by`: its continuous pixel coordinates `(u, v)` (`u` is `NaN`
    /// where [`Camera::project`] gives `None` or the point is invalid; equirectangular `u` is
    /// not range-checked, `v` is not checked at all) and its depth in the camera's convention
    /// (radial for equirectangular, forward for perspective). `scratch` holds twice a row.
    pub(crate) fn row(
        &self,
        cloud: &PointCloud,
        by: usize,
        u: &mut [f32],
        v: &mut [f32],
        depth: &mut [f32],
        scratch: &mut [f32],
    ) {
        let n = cloud.cols;
        let row = self.plan.input(cloud, by);
        for (i, d) in depth[..n].iter_mut().enumerate() {
            let (x, y, z) = row.point(i);
            *d = if self.erp {
                (x * x + y * y + z * z).sqrt()
            } else {
                x
            };
        }
        let (s2, flags) = scratch[..2 * n].split_at_mut(n);
        self.plan.proj.pixels(
            &row,
            bytemuck::cast_slice_mut(&mut u[..n]),
            &mut v[..n],
            s2,
            flags,
        );
    }
}

/// One row of points: `q = depth * (scale * col + add) + offset` in target camera space.
struct RowInput<'a> {
    depth: &'a [f32],
    col: [&'a [f32]; 3],
    scale: f32,
    add: [f32; 3],
    offset: [f32; 3],
}

/// The longitude `atan2(y, x)` and latitude `atan2(z, |(x, y)|)` of camera-space points, in
/// place: `x` (as `f32` bits) becomes the longitude, `y` the latitude ([`fast_atan2_pair`];
/// `NaN` for the origin and points on the vertical axis). With AVX2 and FMA, in explicit
/// 8-lane code: reciprocal estimate plus a Newton step for the one division, fused
/// multiply-adds for the polynomials.
#[inline(always)]
fn angles(x: &mut [u32], y: &mut [f32], z: &[f32]) {
    let n = x.len().min(y.len()).min(z.len());
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if let Some(cpu) = crate::simd::Avx2Fma::detect() {
        done = angles_fma(cpu, &mut x[..n], &mut y[..n], &z[..n]);
    }
    for i in done..n {
        let (qx, qy, qz) = (f32::from_bits(x[i]), y[i], z[i]);
        let rxy = (qx * qx + qy * qy).sqrt();
        let (phi, theta) = fast_atan2_pair(qy, qx, qz, rxy);
        x[i] = phi.to_bits();
        y[i] = theta;
    }
}

/// [`angles_avx2`], which `_cpu` proves the CPU can run.
#[cfg(target_arch = "x86_64")]
fn angles_fma(_cpu: crate::simd::Avx2Fma, x: &mut [u32], y: &mut [f32], z: &[f32]) -> usize {
    // SAFETY: the token exists only where the CPU has AVX2 and FMA.
    unsafe { angles_avx2(x, y, z) }
}

/// [`angles`] of the first multiple of 8 points; returns how many it did.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn angles_avx2(x: &mut [u32], y: &mut [f32], z: &[f32]) -> usize {
    use std::arch::x86_64::*;
    use std::f32::consts::{FRAC_PI_2, PI};
    let n = x.len().min(y.len()).min(z.len()) / 8 * 8;
    let abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
    let sign = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MIN));
    let (two, zero) = (_mm256_set1_ps(2.0), _mm256_setzero_ps());
    let (half_pi, pi) = (_mm256_set1_ps(FRAC_PI_2), _mm256_set1_ps(PI));
    let c = [
        _mm256_set1_ps(0.020_835_1),
        _mm256_set1_ps(-0.085_133),
        _mm256_set1_ps(0.180_141),
        _mm256_set1_ps(-0.330_299_5),
        _mm256_set1_ps(0.999_866),
    ];
    // Abramowitz & Stegun 4.4.49, as in `unfold`.
    let poly = |a: __m256| {
        let s = _mm256_mul_ps(a, a);
        let mut p = _mm256_fmadd_ps(s, c[0], c[1]);
        p = _mm256_fmadd_ps(s, p, c[2]);
        p = _mm256_fmadd_ps(s, p, c[3]);
        p = _mm256_fmadd_ps(s, p, c[4]);
        _mm256_mul_ps(a, p)
    };
    for i in (0..n).step_by(8) {
        // SAFETY: `i + 8 <= n` and every slice holds at least `n` values.
        unsafe {
            let qx = _mm256_loadu_ps(x.as_ptr().add(i).cast());
            let qy = _mm256_loadu_ps(y.as_ptr().add(i));
            let qz = _mm256_loadu_ps(z.as_ptr().add(i));
            let rxy = _mm256_sqrt_ps(_mm256_fmadd_ps(qx, qx, _mm256_mul_ps(qy, qy)));
            let (ax, ay, az) = (
                _mm256_and_ps(qx, abs),
                _mm256_and_ps(qy, abs),
                _mm256_and_ps(qz, abs),
            );
            let (lo1, hi1) = (_mm256_min_ps(ax, ay), _mm256_max_ps(ax, ay));
            let (lo2, hi2) = (_mm256_min_ps(az, rxy), _mm256_max_ps(az, rxy));
            // 1 / (hi1 hi2): the estimate and one Newton step (relative error ~1e-7).
            let den = _mm256_mul_ps(hi1, hi2);
            let r = _mm256_rcp_ps(den);
            let inv = _mm256_mul_ps(r, _mm256_fnmadd_ps(den, r, two));
            let a1 = _mm256_mul_ps(_mm256_mul_ps(lo1, hi2), inv);
            let a2 = _mm256_mul_ps(_mm256_mul_ps(lo2, hi1), inv);
            let mut phi = poly(a1);
            phi = _mm256_blendv_ps(
                phi,
                _mm256_sub_ps(half_pi, phi),
                _mm256_cmp_ps::<_CMP_GT_OQ>(ay, ax),
            );
            phi = _mm256_blendv_ps(
                phi,
                _mm256_sub_ps(pi, phi),
                _mm256_cmp_ps::<_CMP_LT_OQ>(qx, zero),
            );
            // The angle so far is non-negative: the sign is y's.
            phi = _mm256_or_ps(phi, _mm256_and_ps(qy, sign));
            // |(x, y)| >= 0: the latitude never needs the x < 0 fold.
            let mut theta = poly(a2);
            theta = _mm256_blendv_ps(
                theta,
                _mm256_sub_ps(half_pi, theta),
                _mm256_cmp_ps::<_CMP_GT_OQ>(az, rxy),
            );
            theta = _mm256_or_ps(theta, _mm256_and_ps(qz, sign));
            _mm256_storeu_ps(x.as_mut_ptr().add(i).cast(), phi);
            _mm256_storeu_ps(y.as_mut_ptr().add(i), theta);
        }
    }
    n
}

/// A target camera's camera-space-to-mask-pixel map in `f32`.
struct Projector {
    kind: Kind,
    /// Image size, pixels.
    w: f32,
    h: f32,
    /// `1 / d`, and the mask's last column / row and its row stride in bits.
    inv_d: f32,
    last_x: u32,
    last_y: u32,
    stride_bits: u32,
    /// The index given to points that miss.
    miss: u32,
}

#[derive(Clone, Copy)]
enum Kind {
    /// A full 360-degree panorama: `x = ((h1 - phi) mod 2 pi) * sx`, with `c = h1 mod 2 pi`.
    ErpFull { c: f32, sx: f32, v1: f32, sy: f32 },
    /// A partial range: `x = (half - wrap(phi - centre)) * sx`, `centre` reduced to `[-pi, pi)`.
    /// A range of at most 180 degrees holds only points with `ahead . (x, y) >= 0`, `ahead` the
    /// centre's direction (for wider ranges `ahead` is zero: no point is culled).
    ErpPart {
        centre: f32,
        half: f32,
        sx: f32,
        v1: f32,
        sy: f32,
        ahead: [f32; 2],
    },
    /// Perspective: `x = cx - fx y / x`, `y = cy - fy z / x`, for points ahead (`x > 0`).
    Persp { fx: f32, fy: f32, cx: f32, cy: f32 },
}

impl Projector {
    fn new(target: &Camera, d: usize, words_per_row: usize, miss: u32) -> Self {
        use std::f64::consts::{PI, TAU};
        let (w, h) = (target.width(), target.height());
        let kind = match target.projection {
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => {
                let erp = target.equirect_of(hor_range_deg, ver_range_deg);
                // The mapping of `Camera::project`: the panorama convention's `Equirect` seen in
                // OMAF axes (`phi = -longitude`), folded into constants for the row loops.
                let [h0, h1] = [-erp.hor_range_deg[1], -erp.hor_range_deg[0]].map(f64::to_radians);
                let v1 = erp.ver_range_deg[1].to_radians();
                let sx = erp.pixels_per_radian_x() as f32;
                let sy = erp.pixels_per_radian_y() as f32;
                if erp.wraps() {
                    Kind::ErpFull {
                        c: h1.rem_euclid(TAU) as f32,
                        sx,
                        v1: v1 as f32,
                        sy,
                    }
                } else {
                    let centre = ((h0 + h1) / 2.0 + PI).rem_euclid(TAU) - PI;
                    let half = (h1 - h0) / 2.0;
                    Kind::ErpPart {
                        centre: centre as f32,
                        half: half as f32,
                        sx,
                        v1: v1 as f32,
                        sy,
                        ahead: if half <= PI / 2.0 {
                            [centre.cos() as f32, centre.sin() as f32]
                        } else {
                            [0.0; 2]
                        },
                    }
                }
            }
            Projection::Perspective { focal, principal } => Kind::Persp {
                fx: focal[0] as f32,
                fy: focal[1] as f32,
                cx: principal[0] as f32,
                cy: principal[1] as f32,
            },
        };
        Self {
            kind,
            w: w as f32,
            h: h as f32,
            inv_d: 1.0 / d as f32,
            last_x: (w.div_ceil(d) - 1) as u32,
            last_y: (h.div_ceil(d) - 1) as u32,
            stride_bits: (words_per_row * 64) as u32,
            miss,
        }
    }

    /// The mask bit index of each point, `miss` for points that miss the target.
    /// `scratch` (three times as long as `out`) holds intermediate values.
    fn indices(&self, row: &RowInput, out: &mut [u32], scratch: &mut [f32]) {
        let n = out.len();
        let (s1, rest) = scratch[..3 * n].split_at_mut(n);
        let (s2, flags) = rest.split_at_mut(n);
        self.dispatch::<true>(row, out, s1, s2, flags);
    }

    /// The continuous pixel coordinates of each point: `u` (as `f32` bits) in `u_bits`, `NaN`
    /// for points that miss, and `v` in `v`; `s2` and `flags` are scratch, as long as `v`.
    fn pixels(
        &self,
        row: &RowInput,
        u_bits: &mut [u32],
        v: &mut [f32],
        s2: &mut [f32],
        flags: &mut [f32],
    ) {
        self.dispatch::<false>(row, u_bits, v, s2, flags);
    }

    fn dispatch<const INDEX: bool>(
        &self,
        row: &RowInput,
        out: &mut [u32],
        s1: &mut [f32],
        s2: &mut [f32],
        flags: &mut [f32],
    ) {
        #[cfg(target_arch = "x86_64")]
        if let Some(cpu) = crate::simd::Avx2::detect() {
            self.project_with::<INDEX>(cpu, row, out, s1, s2, flags);
            return;
        }
        self.project_generic::<INDEX>(row, out, s1, s2, flags);
    }

    /// [`Self::project_avx2`], which `_cpu` proves the CPU can run.
    #[cfg(target_arch = "x86_64")]
    fn project_with<const INDEX: bool>(
        &self,
        _cpu: crate::simd::Avx2,
        row: &RowInput,
        out: &mut [u32],
        s1: &mut [f32],
        s2: &mut [f32],
        flags: &mut [f32],
    ) {
        // SAFETY: the token exists only where the CPU has AVX2.
        unsafe { self.project_avx2::<INDEX>(row, out, s1, s2, flags) }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn project_avx2<const INDEX: bool>(
        &self,
        row: &RowInput,
        out: &mut [u32],
        s1: &mut [f32],
        s2: &mut [f32],
        flags: &mut [f32],
    ) {
        self.project_generic::<INDEX>(row, out, s1, s2, flags);
    }

    #[inline(always)]
    fn project_generic<const INDEX: bool>(
        &self,
        row: &RowInput,
        out: &mut [u32],
        s1: &mut [f32],
        s2: &mut [f32],
        flags: &mut [f32],
    ) {
        let bufs = (out, s1, s2, flags);
        match self.kind {
            Kind::ErpFull { c, sx, v1, sy } => self.each::<INDEX>(
                row,
                bufs,
                true,
                |_, _, _| true,
                |phi, theta, _| {
                    use std::f32::consts::TAU;
                    let mut u = c - phi;
                    u = if u < 0.0 { u + TAU } else { u };
                    u = if u >= TAU { u - TAU } else { u };
                    let v = (v1 - theta) * sy;
                    // The camera centre and its vertical axis give NaN: a miss.
                    (u * sx, v, true)
                },
            ),
            Kind::ErpPart {
                centre,
                half,
                sx,
                v1,
                sy,
                ahead: [dx, dy],
            } => self.each::<INDEX>(
                row,
                bufs,
                true,
                |qx, qy, _| dx * qx + dy * qy >= -1e-3 * (qx.abs() + qy.abs()),
                |phi, theta, _| {
                    use std::f32::consts::{PI, TAU};
                    let mut a = phi - centre;
                    a = if a < -PI { a + TAU } else { a };
                    a = if a >= PI { a - TAU } else { a };
                    let v = (v1 - theta) * sy;
                    ((half - a) * sx, v, true)
                },
            ),
            Kind::Persp { fx, fy, cx, cy } => self.each::<INDEX>(
                row,
                bufs,
                false,
                |qx, _, _| qx > 0.0,
                |qx, qy, qz| {
                    let inv = 1.0 / qx;
                    (cx - fx * qy * inv, cy - fy * qz * inv, qx > 0.0)
                },
            ),
        }
    }

    /// Forms each point `q` of the row, applies the projection `f` (continuous pixel and
    /// validity; given the angles `(phi, theta)` of [`angles`] instead of `q` when `erp`) and,
    /// with `INDEX`, the mask index (into `out`); without, `out` keeps `u`'s bits (`NaN` for
    /// misses) and `s1` keeps `v`. Blocks of 16 neighbouring points that all fail `ahead`
    /// (a cheap necessary condition for landing) skip the projection: about a third of a
    /// 180-degree reference's points are behind a 180-degree target.
    #[inline(always)]
    fn each<const INDEX: bool>(
        &self,
        row: &RowInput,
        (out, s1, s2, flags): (&mut [u32], &mut [f32], &mut [f32], &mut [f32]),
        erp: bool,
        ahead: impl Fn(f32, f32, f32) -> bool,
        f: impl Fn(f32, f32, f32) -> (f32, f32, bool),
    ) {
        const BLOCK: usize = 16;
        let n = out.len();
        let (s1, s2, flags) = (&mut s1[..n], &mut s2[..n], &mut flags[..n]);
        // Pass 1 forms every point (x in `out`'s bits, y and z in the scratch) and marks
        // those that may land; then the runs of blocks holding one are projected and indexed,
        // in loops of their own (one loop holding all their constants runs out of vector
        // registers). Every loop vectorizes.
        for i in 0..n {
            let (qx, qy, qz) = row.point(i);
            out[i] = qx.to_bits();
            s1[i] = qy;
            s2[i] = qz;
            flags[i] = if ahead(qx, qy, qz) { 1.0 } else { 0.0 };
        }
        // An OR of the flags' bits (0.0 is all zeros): a branch-free reduction.
        let live = |b: usize| {
            flags[b * BLOCK..((b + 1) * BLOCK).min(n)]
                .iter()
                .fold(0u32, |acc, a| acc | a.to_bits())
                != 0
        };
        let blocks = n.div_ceil(BLOCK);
        let mut b = 0;
        while b < blocks {
            let state = live(b);
            let mut e = b + 1;
            while e < blocks && live(e) == state {
                e += 1;
            }
            let (start, end) = (b * BLOCK, (e * BLOCK).min(n));
            if state {
                if erp {
                    angles(&mut out[start..end], &mut s1[start..end], &s2[start..end]);
                }
                for i in start..end {
                    let (u, v, ok) = f(f32::from_bits(out[i]), s1[i], s2[i]);
                    out[i] = if ok { u } else { f32::NAN }.to_bits();
                    s1[i] = v;
                }
                if INDEX {
                    for i in start..end {
                        out[i] = self.index(f32::from_bits(out[i]), s1[i], true);
                    }
                }
            } else if INDEX {
                out[start..end].fill(self.miss);
            } else {
                out[start..end].fill(f32::NAN.to_bits());
            }
            b = e;
        }
    }

    /// The mask bit index of continuous target pixel `(u, v)`, `miss` unless `ok` and inside.
    #[inline(always)]
    fn index(&self, u: f32, v: f32, ok: bool) -> u32 {
        let inside = ok && u >= 0.0 && u < self.w && v >= 0.0 && v < self.h;
        // Saturating `as` conversions do not vectorize; unchecked ones do, and the selects
        // make every converted value finite and within [0, 2^31).
        let (u, v) = if inside { (u, v) } else { (0.0, 0.0) };
        // SAFETY: `u` and `v` are finite and in `[0, W)` and `[0, H)` (or zero), so after the
        // scaling by `1 / d` they fit `i32`.
        let (mx, my) = unsafe {
            (
                (u * self.inv_d).to_int_unchecked::<i32>() as u32,
                (v * self.inv_d).to_int_unchecked::<i32>() as u32,
            )
        };
        let (mx, my) = (mx.min(self.last_x), my.min(self.last_y));
        if inside {
            my * self.stride_bits + mx
        } else {
            self.miss
        }
    }
}

impl RowInput<'_> {
    /// Point `i` in target camera space.
    #[inline(always)]
    fn point(&self, i: usize) -> (f32, f32, f32) {
        let z = self.depth[i];
        let (s, [ax, ay, az], [bx, by, bz]) = (self.scale, self.add, self.offset);
        (
            z * (s * self.col[0][i] + ax) + bx,
            z * (s * self.col[1][i] + ay) + by,
            z * (s * self.col[2][i] + az) + bz,
        )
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
        let plan = WarpPlan::new(cloud, target, m.words_per_row(), u32::MAX);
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
