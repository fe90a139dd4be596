//! Disparity from the light field itself (thesis 2.2.1, Eq. 2.3; 3.1.1), so that gaze refocus
//! works on captures that carry no depth map.
//!
//! # Convention
//!
//! The estimate is a [`DepthKind::Disparity`] map of the light field's centre (the continuous
//! centre `c = ((U - 1) / 2, (V - 1) / 2)` of the grid, as the ground-truth renderer's depth
//! pass): `d` pixels per angular step such that
//!
//! ```text
//! I_(u,v)(x + d (u - c_u), y + d (v - c_v)) = I_centre(x, y)
//! ```
//!
//! with `x` to the right and `y` down, the convention of
//! [`crate::lightfield::AngularGrid::slope_for_disparity`]. The HCI 4D benchmark's disparity
//! has the opposite sign (`I_view(y - (t - c) d, x - (s - c) d) = I_centre(y, x)`):
//! `d = -d_hci`, as [`crate::io::hci`] reads `gt_disp_lowres.pfm`.
//!
//! # Method
//!
//! A plane sweep over candidate disparities with cost-volume filtering:
//!
//! 1. **Views as luma.** Every view becomes a BT.709 luma plane. Pixels darker than
//!    [`BLACK_LEVEL`] in all three channels are *invalid* (the black vignette corners of a
//!    lenslet capture's outer views) and never take part in a cost. Each view's brightness is
//!    matched to the centre's by one gain (the ratio of their means over the pixels valid in
//!    both), which undoes the lenslet's vignetting of the outer views. Each plane is
//!    pre-filtered by a `[1, 2, 1] / 4` binomial along both axes: bilinear sampling at a
//!    fractional shift low-passes a view by an amount that depends on the fraction (most at
//!    half a pixel), which pulls a sharp sweep's minimum towards whole-pixel shifts; on views
//!    that are band-limited already, that loss is small. (On the renders of
//!    `lfvr reproduce depth` it took BadPix0.07 from 35.2 % to 1.3 % on the `planes` scene and
//!    BadPix0.03 from 65 % to 10 % on the lab.) A view with fewer than
//!    [`MIN_VIEW_COVERAGE`] of the centre's valid pixels, or whose gain is above
//!    [`MAX_VIEW_GAIN`] (or below its inverse), is dropped ([`ViewUse`] lists them).
//! 2. **The reference** is the centre view (odd grids) or, for an even axis, the mean of the two
//!    (or four) views around the centre shifted by the candidate, so it always sits at `c`.
//! 3. **Cost.** For each candidate `d`, the mean over the other views of the truncated
//!    absolute difference `min(|I_view(x + d (u - c_u), y + d (v - c_v)) - I_ref(x, y)|, tau)`,
//!    bilinear sampling, counting only valid samples inside the image (a full 360-degree
//!    panorama wraps horizontally, as shift-sum refocusing does).
//! 4. **Aggregation** of each cost slice by a guided filter (He et al.) with the centre view
//!    as the guide, radius [`DepthOptions::radius`]: costs are averaged over windows but not
//!    across the centre view's edges (Hosni et al.'s fast cost-volume filtering).
//! 5. **Winner-take-all** with a parabola through the best candidate and its two neighbours
//!    (sub-step refinement), and a confidence `(mean - best) / mean` of the filtered costs,
//!    `0..=1`: 0 where the cost curve is flat (no texture), near 1 where one depth stands out.
//!
//! The candidate range is given ([`DepthOptions::range`]) or estimated from the data: the same
//! sweep with the views of the central row and column only, on a copy down-scaled to at most
//! [`RANGE_PASS_WIDTH`] pixels across, over disparities up to a tenth of that width across the
//! whole baseline in steps of a quarter pixel (at most 129), then the 0.5 % and 99.5 % quantiles
//! of its confident half, widened by a tenth and by one coarse step on each side.
//!
//! The sweep runs in bands of rows in parallel (rayon), each band with its own rolling state,
//! so the cost volume is never held whole: memory is the luma planes plus, per band, the cost
//! slices of 16 candidates at a time and the guided filter's few slices.

use crate::builtin::cached::{CacheUse, cache_dir, fnv1a};
use crate::error::{LfError, Result};
use crate::lightfield::{AngularGrid, DepthKind, DepthMap, LightField, ViewData};
use crate::metrics::LUMA_709;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A sample at or below this value in all three channels is invalid (vignette black).
pub const BLACK_LEVEL: f32 = 1.5 / 255.0;
/// Smallest share of the reference's valid pixels a view must have to be used.
pub const MIN_VIEW_COVERAGE: f64 = 0.5;
/// Largest brightness gain a view may need to match the reference (else it is dropped).
pub const MAX_VIEW_GAIN: f64 = 3.0;
/// Default number of candidate disparities.
pub const DEFAULT_STEPS: usize = 48;
/// Largest accepted number of candidate disparities.
pub const MAX_STEPS: usize = 1024;
/// Default guided-filter radius in pixels (a 9 x 9 window).
pub const DEFAULT_RADIUS: usize = 4;
/// Largest accepted guided-filter radius in pixels.
pub const MAX_RADIUS: usize = 64;
/// Default guided-filter regularisation (in squared luma units).
pub const DEFAULT_EPSILON: f32 = 1e-4;
/// Default cost truncation `tau` (luma units, `0..=1`).
pub const DEFAULT_TRUNCATION: f32 = 0.08;
/// The range pass works on a copy at most this many pixels wide.
pub const RANGE_PASS_WIDTH: usize = 960;
/// Largest accepted `|disparity|` of a given range, pixels per step.
pub const MAX_DISPARITY: f32 = 1.0e3;

/// Settings of [`estimate_disparity`]; the defaults suit both lenslet captures and rendered
/// arrays.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DepthOptions {
    /// Candidate disparities `[min, max]` in pixels per angular step; `None`: estimated from
    /// the data.
    pub range: Option<[f32; 2]>,
    /// Number of candidates, evenly spaced over the range (at least 2, at most [`MAX_STEPS`]).
    pub steps: usize,
    /// Guided-filter radius in pixels (0: no aggregation).
    pub radius: usize,
    /// Guided-filter regularisation: larger values smooth across weaker edges.
    pub epsilon: f32,
    /// Cost truncation `tau` in luma units: occluded or specular samples cost at most this.
    pub truncation: f32,
}

impl Default for DepthOptions {
    fn default() -> Self {
        Self {
            range: None,
            steps: DEFAULT_STEPS,
            radius: DEFAULT_RADIUS,
            epsilon: DEFAULT_EPSILON,
            truncation: DEFAULT_TRUNCATION,
        }
    }
}

impl DepthOptions {
    /// Checks every field; the error names it and says what is accepted.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, what: String| {
            Err(LfError::Invalid(format!(
                "depth estimation `{field}`: {what}"
            )))
        };
        if !(2..=MAX_STEPS).contains(&self.steps) {
            return bad(
                "steps",
                format!("expected 2 ..= {MAX_STEPS} candidates, got {}", self.steps),
            );
        }
        if self.radius > MAX_RADIUS {
            return bad(
                "radius",
                format!("expected at most {MAX_RADIUS} pixels, got {}", self.radius),
            );
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad(
                "epsilon",
                format!("expected a positive number, got {}", self.epsilon),
            );
        }
        if !(self.truncation.is_finite() && self.truncation > 0.0) {
            return bad(
                "truncation",
                format!(
                    "expected a positive luma difference, got {}",
                    self.truncation
                ),
            );
        }
        if let Some([lo, hi]) = self.range
            && !(lo.is_finite()
                && hi.is_finite()
                && lo < hi
                && lo.abs() <= MAX_DISPARITY
                && hi.abs() <= MAX_DISPARITY)
        {
            return bad(
                "range",
                format!(
                    "expected MIN < MAX, both within +-{MAX_DISPARITY} pixels per step, got \
                     {lo} .. {hi}"
                ),
            );
        }
        Ok(())
    }
}

/// Which views an estimate used.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewUse {
    /// Number of views that took part.
    pub used: usize,
    /// Views `(u, v)` dropped, with the reason.
    pub dropped: Vec<((usize, usize), String)>,
    /// Each view's brightness gain (layer order; `NaN` for dropped views).
    pub gains: Vec<f32>,
}

/// A disparity estimate of a light field's centre.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthEstimate {
    /// Disparity in pixels per angular step ([`DepthKind::Disparity`]); `NaN` where the centre
    /// view is invalid (black).
    pub disparity: DepthMap,
    /// Confidence `0..=1` per pixel (0 where the disparity is `NaN`).
    pub confidence: Vec<f32>,
    /// The candidate range swept, pixels per step.
    pub range: [f32; 2],
    /// Whether the range was estimated from the data.
    pub range_estimated: bool,
    /// Number of candidates.
    pub steps: usize,
    /// The views used and dropped.
    pub views: ViewUse,
}

/// Progress callback: increments of [`progress_total`] units, from worker threads.
pub type Progress<'a> = Option<&'a (dyn Fn(u64) + Sync)>;

/// The progress units of [`estimate_disparity`]: one per image row and candidate.
pub fn progress_total(lf: &LightField, opts: &DepthOptions) -> u64 {
    lf.height() as u64 * opts.steps as u64
}

/// Estimates the disparity of `lf`'s centre (see the [module docs](self)).
pub fn estimate_disparity(
    lf: &LightField,
    opts: &DepthOptions,
    progress: Progress<'_>,
) -> Result<DepthEstimate> {
    opts.validate()?;
    let grid = lf.grid();
    if grid.len() < 2 {
        return Err(LfError::Invalid(format!(
            "depth estimation needs at least two views, the light field has {}x{}",
            grid.u, grid.v
        )));
    }
    let (range, range_estimated) = match opts.range {
        Some(r) => (r, false),
        None => (estimate_range(lf, opts)?, true),
    };
    let planes = Planes::new(lf, false)?;
    let candidates = candidates(range, opts.steps);
    let (disparity, confidence) = sweep(&planes, &candidates, opts, progress);
    Ok(DepthEstimate {
        disparity: DepthMap::new(lf.width(), lf.height(), disparity, DepthKind::Disparity)?,
        confidence,
        range,
        range_estimated,
        steps: opts.steps,
        views: planes.use_report(),
    })
}

/// `steps` evenly spaced disparities over `[lo, hi]`.
fn candidates([lo, hi]: [f32; 2], steps: usize) -> Vec<f32> {
    (0..steps)
        .map(|k| lo + (hi - lo) * k as f32 / (steps - 1) as f32)
        .collect()
}

/// The candidate range from a sweep of a down-scaled copy (see the [module docs](self)).
pub fn estimate_range(lf: &LightField, opts: &DepthOptions) -> Result<[f32; 2]> {
    let factor = lf.width().div_ceil(RANGE_PASS_WIDTH).max(1);
    let small;
    let field = if factor > 1 && lf.height() / factor >= 8 {
        small = crate::resample::downscale(lf, factor)?;
        &small
    } else {
        lf
    };
    let scale = lf.width() as f32 / field.width() as f32;
    let g = field.grid();
    let span = (g.u.max(g.v) - 1).max(1) as f32;
    let max = (0.1 * field.width() as f32 / span).max(1.0);
    let steps = ((2.0 * max / 0.25).ceil() as usize + 1).clamp(17, 129);
    let coarse_step = 2.0 * max / (steps - 1) as f32;
    let coarse = DepthOptions {
        range: Some([-max, max]),
        steps,
        radius: opts.radius.min(2),
        ..opts.clone()
    };
    let planes = Planes::new(field, true)?;
    let (disp, conf) = sweep(&planes, &candidates([-max, max], steps), &coarse, None);
    let mut confs: Vec<f64> = conf
        .iter()
        .zip(&disp)
        .filter(|(_, d)| d.is_finite())
        .map(|(&c, _)| c as f64)
        .collect();
    if confs.is_empty() {
        return Err(LfError::Invalid(
            "depth estimation: the centre view has no valid (non-black) pixel".into(),
        ));
    }
    let median_conf = crate::stats::median(confs.drain(..));
    let confident: Vec<f64> = disp
        .iter()
        .zip(&conf)
        .filter(|&(d, &c)| d.is_finite() && c as f64 >= median_conf)
        .map(|(&d, _)| d as f64)
        .collect();
    let lo = crate::stats::quantile(confident.iter().copied(), 0.005) as f32 * scale;
    let hi = crate::stats::quantile(confident.iter().copied(), 0.995) as f32 * scale;
    let margin = 0.1 * (hi - lo) + coarse_step * scale;
    let (mut lo, mut hi) = (lo - margin, hi + margin);
    if hi - lo < 0.5 {
        let mid = 0.5 * (lo + hi);
        (lo, hi) = (mid - 0.25, mid + 0.25);
    }
    Ok([lo, hi])
}

/// The luma planes of a light field, gain-matched, with invalid pixels as `NaN`.
struct Planes {
    w: usize,
    h: usize,
    grid: AngularGrid,
    wrap: bool,
    /// Per view (layer order); empty for dropped views.
    luma: Vec<Vec<f32>>,
    /// Views forming the reference (around the centre).
    reference_views: Vec<usize>,
    /// The reference at zero shift (the centre view, or the mean of the central views).
    reference: Vec<f32>,
    /// Whether the reference is the same for every candidate (an odd grid's centre view).
    fixed_reference: bool,
    gains: Vec<f32>,
    dropped: Vec<((usize, usize), String)>,
}

/// `(u - c_u, v - c_v)` of a view.
fn offset(grid: AngularGrid, i: usize) -> (f32, f32) {
    let (u, v) = (i % grid.u, i / grid.u);
    (
        u as f32 - (grid.u as f32 - 1.0) / 2.0,
        v as f32 - (grid.v as f32 - 1.0) / 2.0,
    )
}

impl Planes {
    /// The planes of every view (`cross_only`: only the views of the central row and column,
    /// as the range pass takes them).
    fn new(lf: &LightField, cross_only: bool) -> Result<Self> {
        let (w, h, grid) = (lf.width(), lf.height(), lf.grid());
        let n = w * h;
        let taken = |i: usize| {
            let (du, dv) = offset(grid, i);
            !cross_only || du.abs() <= 0.5 || dv.abs() <= 0.5
        };
        let mut luma: Vec<Vec<f32>> = (0..grid.len())
            .into_par_iter()
            .map(|i| {
                if taken(i) {
                    let mut p = luma_plane(lf.views(), i * n * 3, n);
                    blur_121(&mut p, w, h);
                    p
                } else {
                    Vec::new()
                }
            })
            .collect();
        let reference_views: Vec<usize> = (0..grid.len())
            .filter(|&i| {
                let (du, dv) = offset(grid, i);
                du.abs() <= 0.5 && dv.abs() <= 0.5
            })
            .collect();
        let mean_of = |planes: &[Vec<f32>], views: &[usize]| -> Vec<f32> {
            let k = 1.0 / views.len() as f32;
            (0..n)
                .map(|p| views.iter().map(|&i| planes[i][p]).sum::<f32>() * k)
                .collect()
        };
        let reference = mean_of(&luma, &reference_views);
        let ref_valid = reference.iter().filter(|v| v.is_finite()).count();
        if ref_valid == 0 {
            return Err(LfError::Invalid(
                "depth estimation: the centre view has no valid (non-black) pixel".into(),
            ));
        }
        let mut gains = vec![f32::NAN; grid.len()];
        let mut dropped = Vec::new();
        for (i, plane) in luma.iter_mut().enumerate() {
            if plane.is_empty() {
                continue;
            }
            let (mut sr, mut sv, mut count) = (0.0f64, 0.0f64, 0usize);
            for (&r, &v) in reference.iter().zip(plane.iter()) {
                if r.is_finite() && v.is_finite() {
                    sr += r as f64;
                    sv += v as f64;
                    count += 1;
                }
            }
            let coverage = plane.iter().filter(|v| v.is_finite()).count() as f64 / ref_valid as f64;
            let gain = if sv > 0.0 { sr / sv } else { f64::INFINITY };
            let central = reference_views.contains(&i);
            let why = if central {
                None
            } else if coverage < MIN_VIEW_COVERAGE {
                Some(format!(
                    "{:.0} % of the centre's valid pixels (at least {:.0} % needed)",
                    coverage * 100.0,
                    MIN_VIEW_COVERAGE * 100.0
                ))
            } else if count == 0 || !(1.0 / MAX_VIEW_GAIN..=MAX_VIEW_GAIN).contains(&gain) {
                Some(format!(
                    "brightness gain {gain:.2} to match the centre (at most {MAX_VIEW_GAIN})"
                ))
            } else {
                None
            };
            match why {
                Some(why) => {
                    dropped.push(((i % grid.u, i / grid.u), why));
                    plane.clear();
                }
                None => {
                    // The central views define the reference and keep their own brightness.
                    let g = if central { 1.0 } else { gain as f32 };
                    gains[i] = g;
                    if g != 1.0 {
                        plane.iter_mut().for_each(|v| *v *= g);
                    }
                }
            }
        }
        let fixed_reference = reference_views.len() == 1;
        Ok(Self {
            w,
            h,
            grid,
            wrap: lf.projection().wraps_horizontally(),
            luma,
            reference_views,
            reference,
            fixed_reference,
            gains,
            dropped,
        })
    }

    fn use_report(&self) -> ViewUse {
        ViewUse {
            used: self.luma.iter().filter(|p| !p.is_empty()).count(),
            dropped: self.dropped.clone(),
            gains: self.gains.clone(),
        }
    }

    /// Row `y + dy` of view `i` (vertically interpolated), borrowed from the plane when `dy` is
    /// whole, else interpolated into `col`; `None` when it lies outside the image.
    fn vertical<'a>(
        &'a self,
        k: Kernels,
        i: usize,
        y: usize,
        dy: f32,
        col: &'a mut [f32],
    ) -> Option<&'a [f32]> {
        let w = self.w;
        let plane = &self.luma[i];
        let sy = y as f32 + dy;
        let y0 = sy.floor();
        let fy = sy - y0;
        let y0 = y0 as i64;
        let row = |r: i64| &plane[r as usize * w..(r as usize + 1) * w];
        if !(0..self.h as i64).contains(&y0) {
            return None;
        }
        if fy == 0.0 {
            return Some(row(y0));
        }
        if y0 + 1 >= self.h as i64 {
            return None;
        }
        k.lerp(col, row(y0), row(y0 + 1), fy);
        Some(col)
    }

    /// The columns `x` of a row for which `x + ox` and `x + ox + 1` are both inside.
    fn inner_columns(&self, ox: i64) -> (usize, usize) {
        let w = self.w as i64;
        let lo = (-ox).clamp(0, w);
        let hi = (w - 1 - ox).clamp(lo, w);
        (lo as usize, hi as usize)
    }

    /// The sample of `col` at `x + ox + fx` outside the inner columns: wrapped for a full
    /// panorama, else `NaN` (outside the image) unless `fx` is 0 and `x + ox` is inside.
    fn edge_sample(&self, col: &[f32], x: usize, ox: i64, fx: f32) -> f32 {
        let w = self.w;
        if self.wrap {
            let i0 = (x as i64 + ox).rem_euclid(w as i64) as usize;
            let i1 = (i0 + 1) % w;
            col[i0] + fx * (col[i1] - col[i0])
        } else if fx == 0.0 && (0..w as i64).contains(&(x as i64 + ox)) {
            col[(x as i64 + ox) as usize]
        } else {
            f32::NAN
        }
    }

    /// Row `y` of view `i` sampled at `(x + dx, y + dy)` for every `x` into `out` (`NaN` where
    /// the sample is outside the image or invalid); `col` is scratch of the row's width.
    fn shifted_row(
        &self,
        k: Kernels,
        i: usize,
        y: usize,
        (dx, dy): (f32, f32),
        col: &mut [f32],
        out: &mut [f32],
    ) {
        let Some(src) = self.vertical(k, i, y, dy, col) else {
            out.fill(f32::NAN);
            return;
        };
        let ox = dx.floor();
        let fx = dx - ox;
        let ox = ox as i64;
        let (lo, hi) = self.inner_columns(ox);
        if hi > lo {
            let s = (lo as i64 + ox) as usize;
            let n = hi - lo;
            k.lerp(&mut out[lo..hi], &src[s..s + n], &src[s + 1..s + 1 + n], fx);
        }
        for x in (0..lo).chain(hi..self.w) {
            out[x] = self.edge_sample(src, x, ox, fx);
        }
    }

    /// Adds the truncated differences of row `y` of view `i` sampled at `(x + dx, y + dy)`
    /// against `reference` to `cost`, and the number of valid samples to `weight`.
    #[allow(clippy::too_many_arguments)]
    fn accumulate_row(
        &self,
        k: Kernels,
        i: usize,
        y: usize,
        (dx, dy): (f32, f32),
        col: &mut [f32],
        (cost, weight): (&mut [f32], &mut [f32]),
        reference: &[f32],
        tau: f32,
    ) {
        let Some(src) = self.vertical(k, i, y, dy, col) else {
            return;
        };
        let ox = dx.floor();
        let fx = dx - ox;
        let ox = ox as i64;
        let (lo, hi) = self.inner_columns(ox);
        if hi > lo {
            let s = (lo as i64 + ox) as usize;
            let n = hi - lo;
            k.accumulate(
                &mut cost[lo..hi],
                &mut weight[lo..hi],
                (&src[s..s + n], &src[s + 1..s + 1 + n], fx),
                &reference[lo..hi],
                tau,
            );
        }
        for x in (0..lo).chain(hi..self.w) {
            let ad = (self.edge_sample(src, x, ox, fx) - reference[x]).abs();
            if !ad.is_nan() {
                cost[x] += ad.min(tau);
                weight[x] += 1.0;
            }
        }
    }
}

/// The sweep's inner loops, compiled for AVX2 and FMA where the CPU has them (the token is
/// the proof), else portable.
#[derive(Clone, Copy, Debug)]
struct Kernels(Option<crate::simd::Avx2Fma>);

#[inline(always)]
fn lerp_impl(out: &mut [f32], a: &[f32], b: &[f32], f: f32) {
    let n = out.len();
    let (a, b) = (&a[..n], &b[..n]);
    for i in 0..n {
        out[i] = a[i] + f * (b[i] - a[i]);
    }
}

/// `cost += min(|s - r|, tau)` and `weight += 1` where the difference is a number, for the
/// samples `s = a + f (b - a)`.
#[inline(always)]
fn accumulate_impl(
    cost: &mut [f32],
    weight: &mut [f32],
    (a, b, f): (&[f32], &[f32], f32),
    r: &[f32],
    tau: f32,
) {
    let n = cost.len();
    let (weight, a, b, r) = (&mut weight[..n], &a[..n], &b[..n], &r[..n]);
    for i in 0..n {
        let s = a[i] + f * (b[i] - a[i]);
        let ad = (s - r[i]).abs();
        // 1 or 0, and a finite `t` (a NaN difference takes `tau`), so that both updates are
        // plain adds: a conditional add compiles to masked loads and stores.
        let ok = if ad.is_nan() { 0.0 } else { 1.0 };
        let t = if ad < tau { ad } else { tau };
        cost[i] += t * ok;
        weight[i] += ok;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn lerp_avx2(out: &mut [f32], a: &[f32], b: &[f32], f: f32) {
    lerp_impl(out, a, b, f)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn accumulate_avx2(
    cost: &mut [f32],
    weight: &mut [f32],
    s: (&[f32], &[f32], f32),
    r: &[f32],
    tau: f32,
) {
    accumulate_impl(cost, weight, s, r, tau)
}

impl Kernels {
    fn detect() -> Self {
        Self(crate::simd::Avx2Fma::detect())
    }

    /// `out = a + f (b - a)`, element-wise over `out`'s length.
    fn lerp(self, out: &mut [f32], a: &[f32], b: &[f32], f: f32) {
        #[cfg(target_arch = "x86_64")]
        if self.0.is_some() {
            // SAFETY: the token exists only where the CPU has AVX2 and FMA.
            unsafe { lerp_avx2(out, a, b, f) };
            return;
        }
        lerp_impl(out, a, b, f)
    }

    /// [`accumulate_impl`].
    fn accumulate(
        self,
        cost: &mut [f32],
        weight: &mut [f32],
        s: (&[f32], &[f32], f32),
        r: &[f32],
        tau: f32,
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.0.is_some() {
            // SAFETY: the token exists only where the CPU has AVX2 and FMA.
            unsafe { accumulate_avx2(cost, weight, s, r, tau) };
            return;
        }
        accumulate_impl(cost, weight, s, r, tau)
    }
}

/// The BT.709 luma of `n` pixels from sample `start`, `NaN` where all channels are black.
fn luma_plane(views: &ViewData, start: usize, n: usize) -> Vec<f32> {
    let [r, g, b] = LUMA_709.map(|c| c as f32);
    let px = |c: [f32; 3]| {
        if c[0] <= BLACK_LEVEL && c[1] <= BLACK_LEVEL && c[2] <= BLACK_LEVEL {
            f32::NAN
        } else {
            r * c[0] + g * c[1] + b * c[2]
        }
    };
    match views {
        ViewData::U8(s) => s.as_slice()[start..start + 3 * n]
            .chunks_exact(3)
            .map(|c| px([c[0], c[1], c[2]].map(|v| v as f32 / 255.0)))
            .collect(),
        ViewData::F32(s) => s.as_slice()[start..start + 3 * n]
            .chunks_exact(3)
            .map(|c| px([c[0], c[1], c[2]]))
            .collect(),
    }
}

/// A separable `[1, 2, 1] / 4` blur in place (edges clamped; `NaN` spreads to neighbours, so
/// samples next to invalid pixels become invalid too).
fn blur_121(p: &mut [f32], w: usize, h: usize) {
    let src = p.to_vec();
    let mut tmp = vec![0.0f32; w * h];
    for y in 0..h {
        let r = &src[y * w..(y + 1) * w];
        let t = &mut tmp[y * w..(y + 1) * w];
        for x in 0..w {
            let (a, b) = (r[x.saturating_sub(1)], r[(x + 1).min(w - 1)]);
            t[x] = 0.25 * (a + b) + 0.5 * r[x];
        }
    }
    for y in 0..h {
        let (ya, yb) = (y.saturating_sub(1), (y + 1).min(h - 1));
        for x in 0..w {
            p[y * w + x] = 0.25 * (tmp[ya * w + x] + tmp[yb * w + x]) + 0.5 * tmp[y * w + x];
        }
    }
}

/// Rows of image per band of the sweep.
fn band_rows(radius: usize) -> usize {
    (8 * radius).max(32)
}

/// The sweep over every band: disparity and confidence of every pixel.
fn sweep(
    planes: &Planes,
    candidates: &[f32],
    opts: &DepthOptions,
    progress: Progress<'_>,
) -> (Vec<f32>, Vec<f32>) {
    let rows = band_rows(opts.radius);
    let bands: Vec<(usize, usize)> = (0..planes.h)
        .step_by(rows)
        .map(|y0| (y0, (y0 + rows).min(planes.h)))
        .collect();
    let results: Vec<(Vec<f32>, Vec<f32>)> = bands
        .par_iter()
        .map(|&(y0, y1)| sweep_band(planes, candidates, opts, y0, y1, progress))
        .collect();
    let mut disparity = Vec::with_capacity(planes.w * planes.h);
    let mut confidence = Vec::with_capacity(planes.w * planes.h);
    for (d, c) in results {
        disparity.extend(d);
        confidence.extend(c);
    }
    (disparity, confidence)
}

/// Box means over `(2r + 1)^2` windows clipped to the `w x h` image.
struct BoxFilter {
    w: usize,
    h: usize,
    r: usize,
    tmp: Vec<f32>,
    /// `1 / window width` of each column (clipped at the edges).
    inv_cols: Vec<f32>,
}

impl BoxFilter {
    fn new(w: usize, h: usize, r: usize) -> Self {
        let inv_cols = (0..w)
            .map(|x| 1.0 / ((x + r + 1).min(w) - x.saturating_sub(r)) as f32)
            .collect();
        Self {
            w,
            h,
            r,
            tmp: vec![0.0; w * h],
            inv_cols,
        }
    }

    fn mean(&mut self, src: &[f32], out: &mut [f32]) {
        let (w, h, r) = (self.w, self.h, self.r);
        // Vertical sums of the clipped window, row by row (vectorised over x).
        for y in 0..h {
            let (a, b) = (y.saturating_sub(r), (y + r + 1).min(h));
            let row = &mut self.tmp[y * w..(y + 1) * w];
            row.copy_from_slice(&src[a * w..(a + 1) * w]);
            for yy in a + 1..b {
                for (t, &s) in row.iter_mut().zip(&src[yy * w..(yy + 1) * w]) {
                    *t += s;
                }
            }
            let k = 1.0 / (b - a) as f32;
            row.iter_mut().for_each(|t| *t *= k);
        }
        // Horizontal sums as 2r + 1 shifted slice adds (vectorised over x), then the clipped
        // window's width.
        for y in 0..h {
            let row = &self.tmp[y * w..(y + 1) * w];
            let o = &mut out[y * w..(y + 1) * w];
            o.copy_from_slice(row);
            for j in 1..=r.min(w - 1) {
                // o[x] += row[x + j] for x < w - j, and o[x] += row[x - j] for x >= j.
                for (t, &s) in o[..w - j].iter_mut().zip(&row[j..]) {
                    *t += s;
                }
                for (t, &s) in o[j..].iter_mut().zip(&row[..w - j]) {
                    *t += s;
                }
            }
            for (t, &k) in o.iter_mut().zip(&self.inv_cols) {
                *t *= k;
            }
        }
    }
}

/// The guided filter of cost slices with one guide (He et al. 2010, Alg. 1).
struct GuidedFilter {
    boxf: BoxFilter,
    guide: Vec<f32>,
    mean_i: Vec<f32>,
    var_i: Vec<f32>,
    epsilon: f32,
    t: [Vec<f32>; 4],
}

impl GuidedFilter {
    fn new(guide: Vec<f32>, w: usize, h: usize, r: usize, epsilon: f32) -> Self {
        let mut boxf = BoxFilter::new(w, h, r);
        let n = w * h;
        let mut mean_i = vec![0.0; n];
        let mut var_i = vec![0.0; n];
        boxf.mean(&guide, &mut mean_i);
        let sq: Vec<f32> = guide.iter().map(|g| g * g).collect();
        boxf.mean(&sq, &mut var_i);
        for (v, m) in var_i.iter_mut().zip(&mean_i) {
            *v = (*v - m * m).max(0.0);
        }
        Self {
            boxf,
            guide,
            mean_i,
            var_i,
            epsilon,
            t: std::array::from_fn(|_| vec![0.0; n]),
        }
    }

    /// Filters `p` in place.
    fn filter(&mut self, p: &mut [f32]) {
        let [mean_p, mean_ip, a, b] = &mut self.t;
        self.boxf.mean(p, mean_p);
        for ((t, &g), &c) in a.iter_mut().zip(&self.guide).zip(p.iter()) {
            *t = g * c;
        }
        self.boxf.mean(a, mean_ip);
        for i in 0..p.len() {
            let cov = mean_ip[i] - self.mean_i[i] * mean_p[i];
            let ai = cov / (self.var_i[i] + self.epsilon);
            a[i] = ai;
            b[i] = mean_p[i] - ai * self.mean_i[i];
        }
        // mean_a into mean_p, mean_b into mean_ip (their inputs are no longer needed).
        self.boxf.mean(a, mean_p);
        self.boxf.mean(b, mean_ip);
        for i in 0..p.len() {
            p[i] = mean_p[i] * self.guide[i] + mean_ip[i];
        }
    }
}

/// Candidates whose costs a band computes together (bounds the band's cost volume).
const CANDIDATE_CHUNK: usize = 16;

/// The sweep of rows `y0..y1`, with the rows the filter needs around them.
///
/// Candidates are taken in chunks of [`CANDIDATE_CHUNK`]: the chunk's raw costs are computed
/// row by row (each row's candidates and views together, so the few source rows they read stay
/// in cache), then each candidate's slice is filtered and enters the winner-take-all, whose
/// rolling state carries across chunks.
fn sweep_band(
    planes: &Planes,
    candidates: &[f32],
    opts: &DepthOptions,
    y0: usize,
    y1: usize,
    progress: Progress<'_>,
) -> (Vec<f32>, Vec<f32>) {
    let kernels = Kernels::detect();
    let w = planes.w;
    let r = opts.radius;
    let (e0, e1) = (y0.saturating_sub(2 * r), (y1 + 2 * r).min(planes.h));
    let eh = e1 - e0;
    let n_ext = eh * w;
    let out_off = (y0 - e0) * w;
    let n_out = (y1 - y0) * w;
    let tau = opts.truncation;

    let guide: Vec<f32> = planes.reference[e0 * w..e1 * w]
        .iter()
        .map(|&v| if v.is_finite() { v } else { 0.0 })
        .collect();
    let mut filter = (r > 0).then(|| GuidedFilter::new(guide, w, eh, r, opts.epsilon));

    let chunk = CANDIDATE_CHUNK.min(candidates.len());
    let mut volume = vec![0.0f32; chunk * n_ext];
    let mut cost = vec![0.0f32; w];
    let mut weight = vec![0.0f32; w];
    let mut reference = vec![0.0f32; w];
    let mut col = vec![0.0f32; w];
    let mut row = vec![0.0f32; w];

    let mut best = vec![f32::INFINITY; n_out];
    let mut best_k = vec![0u32; n_out];
    let mut left = vec![f32::NAN; n_out];
    let mut right = vec![f32::NAN; n_out];
    let mut sum = vec![0.0f32; n_out];
    let mut prev = vec![f32::NAN; n_out];

    let others: Vec<(usize, (f32, f32))> = (0..planes.grid.len())
        .filter(|&i| !planes.luma[i].is_empty() && offset(planes.grid, i) != (0.0, 0.0))
        .map(|i| (i, offset(planes.grid, i)))
        .collect();
    let central: Vec<(usize, (f32, f32))> = planes
        .reference_views
        .iter()
        .map(|&i| (i, offset(planes.grid, i)))
        .collect();
    let inv_central = 1.0 / central.len() as f32;

    for (c0, group) in candidates.chunks(chunk).enumerate() {
        let k0 = c0 * chunk;
        for y in e0..e1 {
            for (j, &d) in group.iter().enumerate() {
                // The reference row at this candidate.
                if planes.fixed_reference {
                    reference.copy_from_slice(&planes.reference[y * w..(y + 1) * w]);
                } else {
                    reference.fill(0.0);
                    for &(i, (du, dv)) in &central {
                        planes.shifted_row(kernels, i, y, (d * du, d * dv), &mut col, &mut row);
                        for (t, &s) in reference.iter_mut().zip(&row) {
                            *t += s * inv_central;
                        }
                    }
                }
                cost.fill(0.0);
                weight.fill(0.0);
                for &(i, (du, dv)) in &others {
                    planes.accumulate_row(
                        kernels,
                        i,
                        y,
                        (d * du, d * dv),
                        &mut col,
                        (&mut cost, &mut weight),
                        &reference,
                        tau,
                    );
                }
                let dst = &mut volume[j * n_ext + (y - e0) * w..][..w];
                for ((o, &c), &wt) in dst.iter_mut().zip(&cost).zip(&weight) {
                    *o = if wt > 0.0 { c / wt } else { tau };
                }
            }
        }
        for j in 0..group.len() {
            let k = (k0 + j) as u32;
            let slice = &mut volume[j * n_ext..(j + 1) * n_ext];
            if let Some(f) = filter.as_mut() {
                f.filter(slice);
            }
            let slice = &slice[out_off..out_off + n_out];
            for p in 0..n_out {
                let c = slice[p];
                sum[p] += c;
                if c < best[p] {
                    best[p] = c;
                    best_k[p] = k;
                    left[p] = prev[p];
                    right[p] = f32::NAN;
                } else if best_k[p] + 1 == k {
                    right[p] = c;
                }
                prev[p] = c;
            }
            if let Some(tick) = progress {
                tick((y1 - y0) as u64);
            }
        }
    }

    let steps = candidates.len();
    let step = if steps > 1 {
        candidates[1] - candidates[0]
    } else {
        0.0
    };
    let mut disparity = vec![f32::NAN; n_out];
    let mut confidence = vec![0.0f32; n_out];
    for p in 0..n_out {
        if !planes.reference[(y0 * w) + p].is_finite() {
            continue;
        }
        let k = best_k[p] as usize;
        let (l, c, rr) = (left[p], best[p], right[p]);
        let mut delta = 0.0;
        if l.is_finite() && rr.is_finite() {
            let denom = l - 2.0 * c + rr;
            if denom > 1e-12 {
                delta = (0.5 * (l - rr) / denom).clamp(-0.5, 0.5);
            }
        }
        disparity[p] = candidates[k] + delta * step;
        let mean = sum[p] / steps as f32;
        confidence[p] = if mean > 0.0 {
            ((mean - c) / mean).clamp(0.0, 1.0)
        } else {
            0.0
        };
    }
    (disparity, confidence)
}

/// The exact disparity of a light field's depth map (pixels per step, this module's
/// convention): disparity maps as they are, distances through the calibration. `None` when
/// the field has no depth map or its calibration cannot turn distances into disparities.
pub fn exact_disparity(lf: &LightField) -> Option<Vec<f32>> {
    let depth = lf.depth()?;
    if depth.kind == DepthKind::Disparity {
        return Some(depth.values.clone());
    }
    let grid = lf.grid();
    depth
        .values
        .iter()
        .map(|&z| {
            if depth.is_valid(z) {
                lf.slope_for_depth_value(z as f64, depth.kind)
                    .map(|s| grid.disparity_for_slope(s) as f32)
            } else {
                Some(f32::NAN)
            }
        })
        .collect()
}

/// The HCI 4D light-field benchmark's disparity metrics (Honauer et al. 2016).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DisparityErrors {
    /// Pixels compared (finite ground truth, in the mask).
    pub pixels: usize,
    /// Of those, pixels without a finite estimate (counted as bad, left out of the MSE).
    pub missing: usize,
    /// Percentage of pixels with `|error| > 0.07` px.
    pub badpix_007: f64,
    /// Percentage of pixels with `|error| > 0.03` px.
    pub badpix_003: f64,
    /// Percentage of pixels with `|error| > 0.01` px.
    pub badpix_001: f64,
    /// Mean squared error times 100 (px^2).
    pub mse_x100: f64,
}

/// [`DisparityErrors`] of `estimate` against `truth` (same convention, same size) over the
/// pixels of `mask` (all when `None`).
pub fn disparity_errors(
    estimate: &[f32],
    truth: &[f32],
    mask: Option<&[bool]>,
) -> Result<DisparityErrors> {
    if estimate.len() != truth.len() || mask.is_some_and(|m| m.len() != truth.len()) {
        return Err(LfError::Invalid(format!(
            "disparity maps differ in size: estimate {} pixels, truth {}{}",
            estimate.len(),
            truth.len(),
            mask.map(|m| format!(", mask {}", m.len()))
                .unwrap_or_default()
        )));
    }
    let (mut pixels, mut missing, mut bad) = (0usize, 0usize, [0usize; 3]);
    let mut se = 0.0f64;
    for (i, (&e, &t)) in estimate.iter().zip(truth).enumerate() {
        if !t.is_finite() || mask.is_some_and(|m| !m[i]) {
            continue;
        }
        pixels += 1;
        if !e.is_finite() {
            missing += 1;
            bad.iter_mut().for_each(|b| *b += 1);
            continue;
        }
        let err = (e - t).abs() as f64;
        se += err * err;
        for (b, th) in bad.iter_mut().zip([0.07, 0.03, 0.01]) {
            if err > th {
                *b += 1;
            }
        }
    }
    if pixels == 0 {
        return Err(LfError::Invalid(
            "no pixel to compare: the ground truth has no finite value in the mask".into(),
        ));
    }
    let pct = |b: usize| 100.0 * b as f64 / pixels as f64;
    let measured = (pixels - missing).max(1) as f64;
    Ok(DisparityErrors {
        pixels,
        missing,
        badpix_007: pct(bad[0]),
        badpix_003: pct(bad[1]),
        badpix_001: pct(bad[2]),
        mse_x100: 100.0 * se / measured,
    })
}

/// The pixels whose confidence is at least the median confidence (the "confident half").
pub fn confident_mask(confidence: &[f32]) -> Vec<bool> {
    let median = crate::stats::median(confidence.iter().map(|&c| c as f64));
    confidence.iter().map(|&c| c as f64 >= median).collect()
}

/// [`DisparityErrors`] of `estimate` against `truth` over all pixels and over the confident
/// half of `confidence` ([`confident_mask`]): the pair every report of an estimate gives.
pub fn errors_all_and_confident(
    estimate: &[f32],
    confidence: &[f32],
    truth: &[f32],
) -> Result<(DisparityErrors, DisparityErrors)> {
    let all = disparity_errors(estimate, truth, None)?;
    let mask = confident_mask(confidence);
    Ok((all, disparity_errors(estimate, truth, Some(&mask))?))
}

/// Where a light field's depth map came from ([`ensure_depth`]).
#[derive(Clone, Debug, PartialEq)]
pub enum DepthSource {
    /// The light field carried it.
    Given,
    /// Estimated from the views ([`estimate_disparity`]) and cached in the file named.
    Estimated {
        /// The cached disparity (PFM).
        cache: PathBuf,
        /// Whether the estimate was read from the cache instead of computed.
        reused: bool,
    },
}

impl std::fmt::Display for DepthSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Given => f.write_str("the light field's depth map"),
            Self::Estimated {
                cache,
                reused: true,
            } => write!(f, "estimated from the views (cached {})", cache.display()),
            Self::Estimated { cache, .. } => write!(
                f,
                "estimated from the views (computed now, cached in {})",
                cache.display()
            ),
        }
    }
}

/// Version of the cached estimates, part of every key: raise it when the estimator's output
/// changes.
pub const ESTIMATE_CACHE_VERSION: u32 = 1;

/// The cache files (disparity, confidence) of the estimate of `lf` with `opts` in `dir`: named
/// after the grid and size, keyed by a hash of every sample, the options and the version.
pub fn estimate_cache_paths(
    dir: &Path,
    lf: &LightField,
    opts: &DepthOptions,
) -> (PathBuf, PathBuf) {
    let mut h = fnv1a(
        format!(
            "lfvr-depth-v{ESTIMATE_CACHE_VERSION}|{}|{:?}|{}x{}|{}x{}",
            serde_json::to_string(opts).expect("options serialize"),
            lf.projection(),
            lf.grid().u,
            lf.grid().v,
            lf.width(),
            lf.height()
        )
        .as_bytes(),
    );
    let bytes: &[u8] = match lf.views() {
        ViewData::U8(s) => s.as_slice(),
        ViewData::F32(s) => bytemuck::cast_slice(s.as_slice()),
    };
    // Every sample counts, at memory speed.
    h = (h ^ crate::io::checksum(bytes)).wrapping_mul(0x100000001b3);
    let stem = format!(
        "depth-{}x{}-{}x{}-{h:016x}",
        lf.grid().u,
        lf.grid().v,
        lf.width(),
        lf.height()
    );
    (
        dir.join(format!("{stem}.pfm")),
        dir.join(format!("{stem}-confidence.pfm")),
    )
}

/// The estimate of `lf` with `opts`, read from the [`cache_dir`] when there, else computed
/// and written there (confidence first, so a present disparity file means a whole entry).
/// Returns the disparity map, the confidence and what the cache did. An unreadable entry is
/// computed again.
pub fn cached_estimate(
    lf: &LightField,
    opts: &DepthOptions,
    progress: Progress<'_>,
) -> Result<(DepthMap, Vec<f32>, CacheUse)> {
    cached_estimate_in(&cache_dir(), lf, opts, progress)
}

/// [`cached_estimate`] with the cache in `dir`.
pub fn cached_estimate_in(
    dir: &Path,
    lf: &LightField,
    opts: &DepthOptions,
    progress: Progress<'_>,
) -> Result<(DepthMap, Vec<f32>, CacheUse)> {
    let (disp_path, conf_path) = estimate_cache_paths(dir, lf, opts);
    if disp_path.is_file() && conf_path.is_file() {
        let read = || -> Result<(DepthMap, DepthMap)> {
            Ok((
                crate::io::read_depth(&disp_path, DepthKind::Disparity, 1.0)?,
                crate::io::read_depth(&conf_path, DepthKind::Disparity, 1.0)?,
            ))
        };
        if let Ok((d, c)) = read()
            && (d.width, d.height) == (lf.width(), lf.height())
            && (c.width, c.height) == (lf.width(), lf.height())
        {
            return Ok((d, c.values, CacheUse::Hit(disp_path)));
        }
    }
    let est = estimate_disparity(lf, opts, progress)?;
    std::fs::create_dir_all(dir).map_err(|e| LfError::io(dir, e))?;
    let conf = DepthMap::new(
        lf.width(),
        lf.height(),
        est.confidence,
        DepthKind::Disparity,
    )?;
    crate::io::write_depth(&conf_path, &conf, 1.0)?;
    crate::io::write_depth(&disp_path, &est.disparity, 1.0)?;
    Ok((est.disparity, conf.values, CacheUse::Rendered(disp_path)))
}

/// Gives `lf` a depth map when it has none: the [`cached_estimate`] with the default options.
/// Says where the depth map came from.
pub fn ensure_depth(lf: &mut LightField, progress: Progress<'_>) -> Result<DepthSource> {
    if lf.depth().is_some() {
        return Ok(DepthSource::Given);
    }
    let (disparity, _, used) = cached_estimate(lf, &DepthOptions::default(), progress)?;
    let reused = matches!(used, CacheUse::Hit(_));
    lf.set_depth(Some(disparity))?;
    Ok(DepthSource::Estimated {
        cache: used.path().clone(),
        reused,
    })
}

/// A grey preview of a disparity map: the 1 % .. 99 % range of the finite values to black ..
/// white (near points are the most negative disparities in the renderer's convention, so
/// they are dark), `NaN` red.
pub fn disparity_preview(map: &DepthMap) -> crate::image::RgbImage {
    let finite: Vec<f64> = map
        .values
        .iter()
        .filter(|v| v.is_finite())
        .map(|&v| v as f64)
        .collect();
    let lo = crate::stats::quantile(finite.iter().copied(), 0.01) as f32;
    let hi = crate::stats::quantile(finite.iter().copied(), 0.99) as f32;
    let span = (hi - lo).max(1e-6);
    let mut img = crate::image::RgbImage::new(map.width, map.height);
    for (p, &v) in map.values.iter().enumerate() {
        let px = if v.is_finite() {
            let g = ((v - lo) / span).clamp(0.0, 1.0);
            [g, g, g]
        } else {
            [1.0, 0.0, 0.0]
        };
        img.data[3 * p..3 * p + 3].copy_from_slice(&px);
    }
    img
}

#[cfg(test)]
mod tests;
