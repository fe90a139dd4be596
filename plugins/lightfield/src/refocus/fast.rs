//! The fast shift-sum: the same result as [`refocus_reference`](super::refocus_reference) at the
//! speed of the memory bus.
//!
//! The shift of one view is constant over the image, so for view `(u, v)` every output pixel
//! reads the same 2 x 2 bilinear kernel at the same integer offset `(ox, oy)`. The image is cut
//! into bands of rows processed in parallel, and within a band every view's rows stream through
//! in order, so the light field is read about once per refocus.
//!
//! 8-bit views take a separable fixed-point path when the CPU has AVX2. The shifts are
//! separable too ([`AngularGrid::shift`](crate::AngularGrid::shift): the horizontal one depends
//! on `u`, the vertical one on `v`), so the views of one grid row share their vertical kernel:
//! each view is blended horizontally only (16-bit lanes, `vpmulhrsw`, shift in Q15), the row's
//! views are summed in registers, and that sum is blended vertically once. A 7 x 7 grid costs
//! 49 + 7 blends a sample instead of 49 x 3. Sums stay in `u16`, converted to `f32` once per
//! pixel; the worst-case error is planned per grid ([`fast_error_bound`]: 0.089 level for 7 x 7,
//! at most half a level for any grid that takes the path).
//!
//! Every grid up to 32 x 32 views takes this path (larger ones where their bound allows).
//!
//! Float views (and 8-bit views without AVX2, or grids whose bound would pass half a level) take
//! the `f32` path: four multiply-adds per view and sample over contiguous row slices
//! (auto-vectorised, with AVX2 + FMA when the CPU has them) into a band accumulator that stays
//! in cache. In both paths only the pixels at the seam or the border (where the kernel leaves
//! the image) read wrapped or clamped taps.
//!
//! Measured on the 2-core development machine (see the README): the separable path is 2.2x the
//! speed of the previous fixed-point path, which blended every view in both directions; whole
//! rows beat 512-column tiles by 25 % (longer runs for the prefetcher); non-temporal stores of
//! the output did not help. Slower `f32` variants: converting each view's tile to `f32` once
//! before the four taps, and summing two to four views per accumulator pass.

use super::reference::{Edge, check_output, check_slope, clip, horizontal_edge};
use crate::error::Result;
use crate::gaze::PixelRect;
use crate::image::RgbImage;
use crate::lightfield::{LightField, ViewData};
use rayon::prelude::*;

/// Rows per parallel task: a 3840-pixel band's accumulator is 8 x 45 KiB, inside L2.
const BAND_ROWS: usize = 8;

/// A sample type of the views.
trait Sample: Copy + Send + Sync {
    /// Factor that maps the stored value to `0..=1`.
    const SCALE: f32;
    fn get(self) -> f32;
}

impl Sample for u8 {
    const SCALE: f32 = 1.0 / 255.0;
    #[inline(always)]
    fn get(self) -> f32 {
        self as f32
    }
}

impl Sample for f32 {
    const SCALE: f32 = 1.0;
    #[inline(always)]
    fn get(self) -> f32 {
        self
    }
}

/// The fixed bilinear kernel of one view at one slope.
#[derive(Clone, Copy, Debug)]
struct Kernel {
    layer: usize,
    ox: i64,
    oy: i64,
    w: [f32; 4],
}

fn kernels(lf: &LightField, slope: f64, scale: f32) -> Vec<Kernel> {
    let grid = lf.grid();
    let norm = scale as f64 / grid.len() as f64;
    let mut out = Vec::with_capacity(grid.len());
    for v in 0..grid.v {
        for u in 0..grid.u {
            let (su, sv) = grid.shift(u, v, slope);
            // Output pixel x reads the view at x + su = (x + ox) + fx.
            let (ox, oy) = (su.floor(), sv.floor());
            let (fx, fy) = (su - ox, sv - oy);
            out.push(Kernel {
                layer: grid.index(u, v),
                ox: ox as i64,
                oy: oy as i64,
                w: [
                    ((1.0 - fx) * (1.0 - fy) * norm) as f32,
                    (fx * (1.0 - fy) * norm) as f32,
                    ((1.0 - fx) * fy * norm) as f32,
                    (fx * fy * norm) as f32,
                ],
            });
        }
    }
    out
}

#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// `acc[i] += w0 a0[i] + w1 a1[i] + w2 b0[i] + w3 b1[i]` over equal-length slices.
#[inline(always)]
fn kernel_row<T: Sample, const FMA: bool>(
    acc: &mut [f32],
    a0: &[T],
    a1: &[T],
    b0: &[T],
    b1: &[T],
    w: [f32; 4],
) {
    let n = acc.len();
    let (a0, a1, b0, b1) = (&a0[..n], &a1[..n], &b0[..n], &b1[..n]);
    for i in 0..n {
        let mut s = madd::<FMA>(w[0], a0[i].get(), acc[i]);
        s = madd::<FMA>(w[1], a1[i].get(), s);
        s = madd::<FMA>(w[2], b0[i].get(), s);
        acc[i] = madd::<FMA>(w[3], b1[i].get(), s);
    }
}

/// Walks every view over rows `y_start..` of a band accumulator (full-width rows of the output),
/// for the columns of each rect that intersects the band: zeroes the rect's part, then per view
/// and row calls `inner(k, acc, a0, a1, b0, b1)` on the run of columns whose two taps are both
/// inside the row, and `edge(k, acc_sample, row_a, row_b, xa, xb)` for each other column (taps
/// wrapped or clamped).
#[inline(always)]
fn walk<T: Copy>(
    views: &[T],
    width: usize,
    height: usize,
    edge_x: Edge,
    kernels: &[Kernel],
    rects: &[PixelRect],
    y_start: usize,
    band: &mut [f32],
    mut inner: impl FnMut(&Kernel, &mut [f32], &[T], &[T], &[T], &[T]),
    mut edge: impl FnMut(&Kernel, &mut [f32], &[T], &[T], usize, usize),
) {
    let row_len = width * 3;
    let per_view = row_len * height;
    let rows = band.len() / row_len;
    for r in rects {
        let ya = r.y0.max(y_start);
        let yb = r.y1.min(y_start + rows);
        if ya >= yb || r.x0 >= r.x1 {
            continue;
        }
        for y in ya..yb {
            let o = (y - y_start) * row_len;
            band[o + r.x0 * 3..o + r.x1 * 3].fill(0.0);
        }
        for k in kernels {
            let (ox, oy) = (k.ox, k.oy);
            let view = &views[k.layer * per_view..(k.layer + 1) * per_view];
            // Columns whose two taps x + ox and x + ox + 1 are both inside the row.
            let xs = (r.x0 as i64).max(-ox).min(r.x1 as i64) as usize;
            let xe = (r.x1 as i64).min(width as i64 - 1 - ox).max(xs as i64) as usize;
            for y in ya..yb {
                let ra = Edge::Clamp.index(y as i64 + oy, height);
                let rb = Edge::Clamp.index(y as i64 + oy + 1, height);
                let row_a = &view[ra * row_len..(ra + 1) * row_len];
                let row_b = &view[rb * row_len..(rb + 1) * row_len];
                let acc_row = &mut band[(y - y_start) * row_len..(y - y_start + 1) * row_len];
                if xs < xe {
                    let s0 = ((xs as i64 + ox) * 3) as usize;
                    let len = (xe - xs) * 3;
                    inner(
                        k,
                        &mut acc_row[xs * 3..xe * 3],
                        &row_a[s0..s0 + len],
                        &row_a[s0 + 3..s0 + 3 + len],
                        &row_b[s0..s0 + len],
                        &row_b[s0 + 3..s0 + 3 + len],
                    );
                }
                for x in (r.x0..xs).chain(xe.max(r.x0)..r.x1) {
                    let xa = edge_x.index(x as i64 + ox, width) * 3;
                    let xb = edge_x.index(x as i64 + ox + 1, width) * 3;
                    edge(k, &mut acc_row[x * 3..x * 3 + 3], row_a, row_b, xa, xb);
                }
            }
        }
    }
}

/// Accumulates every view into rows `y_start..` of `band` (full-width rows of the output),
/// for the columns of each rect that intersects the band.
#[inline(always)]
fn band<T: Sample, const FMA: bool>(
    views: &[T],
    width: usize,
    height: usize,
    edge_x: Edge,
    kernels: &[Kernel],
    rects: &[PixelRect],
    y_start: usize,
    band: &mut [f32],
) {
    walk(
        views,
        width,
        height,
        edge_x,
        kernels,
        rects,
        y_start,
        band,
        |k, acc, a0, a1, b0, b1| kernel_row::<T, FMA>(acc, a0, a1, b0, b1, k.w),
        |k, acc, row_a, row_b, xa, xb| {
            for c in 0..3 {
                let mut s = acc[c];
                s += k.w[0] * row_a[xa + c].get() + k.w[1] * row_a[xb + c].get();
                s += k.w[2] * row_b[xa + c].get() + k.w[3] * row_b[xb + c].get();
                acc[c] = s;
            }
        },
    );
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn band_avx2<T: Sample>(
    views: &[T],
    width: usize,
    height: usize,
    edge_x: Edge,
    kernels: &[Kernel],
    rects: &[PixelRect],
    y_start: usize,
    out: &mut [f32],
) {
    band::<T, true>(views, width, height, edge_x, kernels, rects, y_start, out)
}

fn run<T: Sample>(
    lf: &LightField,
    views: &[T],
    slope: f64,
    rects: &[PixelRect],
    out: &mut RgbImage,
) {
    let (w, h) = (lf.width(), lf.height());
    let ks = kernels(lf, slope, T::SCALE);
    let edge_x = horizontal_edge(lf);
    let y_min = rects.iter().map(|r| r.y0).min().unwrap_or(0);
    let y_max = rects.iter().map(|r| r.y1).max().unwrap_or(0);
    if y_min >= y_max {
        return;
    }
    let row_len = w * 3;
    #[cfg(target_arch = "x86_64")]
    let simd =
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
    out.data[y_min * row_len..y_max * row_len]
        .par_chunks_mut(BAND_ROWS * row_len)
        .enumerate()
        .for_each(|(i, chunk)| {
            let y_start = y_min + i * BAND_ROWS;
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: the CPU supports AVX2 and FMA (checked above).
                unsafe { band_avx2::<T>(views, w, h, edge_x, &ks, rects, y_start, chunk) };
                return;
            }
            band::<T, false>(views, w, h, edge_x, &ks, rects, y_start, chunk);
        });
}

/// Rows per parallel task of the fixed-point path. Each task streams every view's rows once
/// (plus one row a grid row), so taller bands read less twice; whole rows (no column tiles) keep
/// the hardware prefetcher on long runs, which measured 25 % faster than 512-column tiles.
const FIXED_BAND_ROWS: usize = 32;
/// Most views in one grid row (the grid's limit per axis).
const MAX_ROW_VIEWS: usize = crate::lightfield::MAX_GRID;

/// Largest value of one row group's horizontal sum (`i16`, the operand range of `vpmulhrsw`).
const GROUP_SUM_MAX: usize = i16::MAX as usize;

/// One view of a row group: its layer, integer horizontal offset and fractional shift in Q15.
#[derive(Clone, Copy, Debug)]
struct Tap {
    layer: usize,
    ox: i64,
    fx: i16,
}

/// The views that share one vertical shift (a row `v` of the grid, [`AngularGrid::shift`]):
/// blended horizontally and summed, then blended vertically once, with weights `w0 + w1 = W`.
///
/// [`AngularGrid::shift`]: crate::AngularGrid::shift
#[derive(Clone, Debug)]
struct RowGroup {
    oy: i64,
    w0: i16,
    w1: i16,
    taps: Vec<Tap>,
}

/// The fixed-point plan of one refocus: the row groups, the scale `2^shift` of the horizontal
/// sums and the factor from the `u16` accumulator to `0..=1`.
#[derive(Clone, Debug)]
struct FixedPlan {
    groups: Vec<RowGroup>,
    shift: u32,
    scale: f32,
    /// Worst-case error against the exact mean, in levels (1/255).
    bound_levels: f64,
}

/// Plans the fixed-point path for `lf` at `slope`, or `None` where its worst-case error would
/// pass half a level (grids of many rows of many views, such as 64 x 64; never up to 32 x 32)
/// and the `f32` loop runs instead.
///
/// Stage 1 sums a grid row's horizontally blended samples at scale `2^shift` (the largest with
/// `U * 255 * 2^shift <= 32767`): one `vpmulhrsw` rounding per view, `0.5 / 2^shift` level.
/// Stage 2 blends each row group's sum vertically into the accumulator with weights of total `W`
/// (Q15), the largest power of two with which a full-white accumulator fits `u16` (1 unit =
/// 1/129 to 1/257 level): two roundings and the weight's quantisation, at most 1.5 units a
/// group. Integer shifts (zero slope included) are exact up to the final `f32` scaling.
fn fixed_plan(lf: &LightField, slope: f64) -> Option<FixedPlan> {
    let grid = lf.grid();
    let n = grid.len();
    if n == 0 {
        return None;
    }
    let shift = (0..8u32)
        .rev()
        .find(|&s| grid.u * (255usize << s) <= GROUP_SUM_MAX)?;
    let ngroups = grid.v;
    let full = (n * (255usize << shift)) as f64;
    // The largest power of two that fits: then a whole vertical shift (w1 = 0) divides the
    // scaled sums exactly for grids of up to 256 views, and so do zero and integer slopes.
    let w_max = (((65535 - 2 * ngroups) as f64 * 32768.0 / full).floor() as i64).min(32767);
    if w_max < 1 {
        return None;
    }
    let w_total = 1i64 << w_max.ilog2();
    // One accumulator unit in levels, and the worst case of both stages plus Q15 shifts.
    let unit = 32768.0 / (n as f64 * (1u64 << shift) as f64 * w_total as f64);
    let bound_levels = 0.5 / (1u64 << shift) as f64 + 1.5 * ngroups as f64 * unit + 255.0 / 65536.0;
    if shift < 1 || bound_levels > 0.5 {
        return None;
    }
    let q15 = |f: f64| ((f * 32768.0).round() as i32).clamp(0, 32767) as i16;
    let groups = (0..grid.v)
        .map(|v| {
            let sv = grid.shift(0, v, slope).1;
            let oy = sv.floor();
            let w1 = ((sv - oy) * w_total as f64).round() as i64;
            RowGroup {
                oy: oy as i64,
                w0: (w_total - w1) as i16,
                w1: w1 as i16,
                taps: (0..grid.u)
                    .map(|u| {
                        let su = grid.shift(u, v, slope).0;
                        let ox = su.floor();
                        Tap {
                            layer: grid.index(u, v),
                            ox: ox as i64,
                            fx: q15(su - ox),
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    Some(FixedPlan {
        groups,
        shift,
        scale: (32768.0 / (full * w_total as f64)) as f32,
        bound_levels,
    })
}

/// Bound on the float rounding of the `f32` path against the `f64` reference (`0..=1` units).
pub const FLOAT_ERROR_BOUND: f32 = 1e-5;

/// The worst-case error of the fast path ([`refocus`], [`refocus_rects`]) against
/// [`refocus_reference`](super::refocus_reference) for `lf`, in `0..=1` units (1/255 is one
/// level of an 8-bit view): the planned bound of the fixed-point path where it runs (it does
/// not depend on the slope), [`FLOAT_ERROR_BOUND`] where the `f32` path runs.
pub fn fast_error_bound(lf: &LightField) -> f32 {
    fixed_point_bound(lf).unwrap_or(FLOAT_ERROR_BOUND)
}

/// The worst-case error of the fixed-point path for `lf` (in `0..=1` units), `None` where the
/// `f32` path runs.
pub(crate) fn fixed_point_bound(lf: &LightField) -> Option<f32> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && matches!(lf.views(), ViewData::U8(_)) {
        return fixed_plan(lf, 0.0).map(|p| (p.bound_levels / 255.0) as f32);
    }
    None
}

/// `(a * b + 2^14) >> 15`, the rounding of `_mm256_mulhrs_epi16`.
#[inline(always)]
fn mulhrs(a: i16, b: i16) -> i16 {
    ((a as i32 * b as i32 + (1 << 14)) >> 15) as i16
}

/// One view's horizontal blend of `a` (left tap) and `b` at scale `2^shift`, in two parts:
/// `a` and `round((b - a) 2^shift fx / 2^15)`; the blend is `(a << shift) + part`.
#[inline(always)]
fn blend_parts(a: u8, b: u8, fx: i16, shift: u32) -> (i16, i16) {
    (a as i16, mulhrs((b as i16 - a as i16) << shift, fx))
}

/// A row group's horizontal sum over `out.len()` samples: `out[i] = sum over taps of the blend
/// of a[i] and a[i + 3]` (the next pixel's sample), 32 then 16 samples a step with AVX2; every
/// tap's slice holds `out.len() + 3` samples.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn group_row_avx2(out: &mut [i16], taps: &[(&[u8], i16)], shift: u32) {
    use std::arch::x86_64::*;
    let n = out.len();
    assert!(taps.iter().all(|(a, _)| a.len() >= n + 3));
    let sh = _mm_cvtsi32_si128(shift as i32);
    let load = |a: &[u8], i: usize| {
        // SAFETY: callers keep `i + 3 + 16 <= n + 3 <= a.len()`.
        unsafe { _mm256_cvtepu8_epi16(_mm_loadu_si128(a.as_ptr().add(i).cast())) }
    };
    let part = |x0: __m256i, x1: __m256i, f: __m256i| {
        _mm256_mulhrs_epi16(_mm256_sll_epi16(_mm256_sub_epi16(x1, x0), sh), f)
    };
    let store = |out: &mut [i16], i: usize, sa: __m256i, sm: __m256i| {
        let v = _mm256_add_epi16(_mm256_sll_epi16(sa, sh), sm);
        // SAFETY: `i + 16 <= n == out.len()`.
        unsafe { _mm256_storeu_si256(out.as_mut_ptr().add(i).cast(), v) }
    };
    let mut i = 0;
    while i + 32 <= n {
        let z = _mm256_setzero_si256();
        let (mut sa0, mut sm0, mut sa1, mut sm1) = (z, z, z, z);
        for &(a, fx) in taps {
            let f = _mm256_set1_epi16(fx);
            let (x0, x1) = (load(a, i), load(a, i + 3));
            let (y0, y1) = (load(a, i + 16), load(a, i + 19));
            sa0 = _mm256_add_epi16(sa0, x0);
            sm0 = _mm256_add_epi16(sm0, part(x0, x1, f));
            sa1 = _mm256_add_epi16(sa1, y0);
            sm1 = _mm256_add_epi16(sm1, part(y0, y1, f));
        }
        store(out, i, sa0, sm0);
        store(out, i + 16, sa1, sm1);
        i += 32;
    }
    if i + 16 <= n {
        let z = _mm256_setzero_si256();
        let (mut sa, mut sm) = (z, z);
        for &(a, fx) in taps {
            let (x0, x1) = (load(a, i), load(a, i + 3));
            sa = _mm256_add_epi16(sa, x0);
            sm = _mm256_add_epi16(sm, part(x0, x1, _mm256_set1_epi16(fx)));
        }
        store(out, i, sa, sm);
        i += 16;
    }
    for (j, o) in out.iter_mut().enumerate().skip(i) {
        let (mut sa, mut sm) = (0i16, 0i16);
        for &(a, fx) in taps {
            let (pa, pm) = blend_parts(a[j], a[j + 3], fx, shift);
            sa = sa.wrapping_add(pa);
            sm = sm.wrapping_add(pm);
        }
        *o = (sa << shift).wrapping_add(sm);
    }
}

/// `acc[i] += round(h0[i] w0 / 2^15) + round(h1[i] w1 / 2^15)` (wrapping `u16`; the plan keeps
/// the true sums below 2^16), 16 samples a step with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn vertical_avx2(acc: &mut [u16], h0: &[i16], h1: &[i16], w0: i16, w1: i16) {
    use std::arch::x86_64::*;
    let n = acc.len();
    let (h0, h1) = (&h0[..n], &h1[..n]);
    let (v0, v1) = (_mm256_set1_epi16(w0), _mm256_set1_epi16(w1));
    let mut i = 0;
    while i + 16 <= n {
        // SAFETY: `i + 16 <= n`, the length of all three slices.
        unsafe {
            let a = _mm256_loadu_si256(h0.as_ptr().add(i).cast());
            let b = _mm256_loadu_si256(h1.as_ptr().add(i).cast());
            let p = acc.as_mut_ptr().add(i).cast::<__m256i>();
            let s = _mm256_add_epi16(_mm256_mulhrs_epi16(a, v0), _mm256_mulhrs_epi16(b, v1));
            _mm256_storeu_si256(p, _mm256_add_epi16(_mm256_loadu_si256(p), s));
        }
        i += 16;
    }
    for j in i..n {
        let s = mulhrs(h0[j], w0).wrapping_add(mulhrs(h1[j], w1));
        acc[j] = acc[j].wrapping_add(s as u16);
    }
}

/// A band's accumulator, the ring of two row-group sums and the wrapped or clamped taps of edge
/// columns, reused across the bands of one thread.
#[derive(Default)]
struct FixedScratch {
    sums: Vec<i16>,
    acc: Vec<u16>,
    edge: Vec<u8>,
}

/// One row group's horizontal sum of source row `sr` over output columns `x0..x1` into `out`
/// (`(x1 - x0) * 3` samples) with the AVX2 loop: the columns whose taps are inside the row for
/// every view read the rows in place; the others (seam, borders) read copies of their wrapped
/// or clamped taps.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn group_row(
    views: &[u8],
    width: usize,
    height: usize,
    edge_x: Edge,
    group: &RowGroup,
    shift: u32,
    sr: usize,
    (x0, x1): (usize, usize),
    edge: &mut Vec<u8>,
    out: &mut [i16],
) {
    let row_len = width * 3;
    let per_view = row_len * height;
    let row = |t: &Tap| &views[t.layer * per_view + sr * row_len..][..row_len];
    // Columns whose two taps x + ox and x + ox + 1 are inside the row for every view.
    let mut cs = x0 as i64;
    let mut ce = x1 as i64;
    for t in &group.taps {
        cs = cs.max(-t.ox);
        ce = ce.min(width as i64 - 1 - t.ox);
    }
    let (cs, ce) = if cs < ce {
        (cs as usize, ce as usize)
    } else {
        (x1, x1)
    };
    let mut slices: [(&[u8], i16); MAX_ROW_VIEWS] = [(&[], 0); MAX_ROW_VIEWS];
    let taps = &mut slices[..group.taps.len()];
    if cs < ce {
        for (s, t) in taps.iter_mut().zip(&group.taps) {
            let a = ((cs as i64 + t.ox) * 3) as usize;
            *s = (&row(t)[a..a + (ce - cs) * 3 + 3], t.fx);
        }
        group_row_avx2(&mut out[(cs - x0) * 3..(ce - x0) * 3], taps, shift);
    }
    for (ea, eb) in [(x0, cs.min(x1)), (ce.max(x0), x1)] {
        if ea >= eb {
            continue;
        }
        // Each tap's samples for columns ea..=eb, wrapped or clamped, side by side in `edge`.
        let len = (eb - ea + 1) * 3;
        edge.clear();
        for t in &group.taps {
            let r = row(t);
            for x in ea..=eb {
                let i = edge_x.index(x as i64 + t.ox, width) * 3;
                edge.extend_from_slice(&r[i..i + 3]);
            }
        }
        let mut copies: [(&[u8], i16); MAX_ROW_VIEWS] = [(&[], 0); MAX_ROW_VIEWS];
        let copies = &mut copies[..group.taps.len()];
        for ((s, t), e) in copies
            .iter_mut()
            .zip(&group.taps)
            .zip(edge.chunks_exact(len))
        {
            *s = (e, t.fx);
        }
        group_row_avx2(&mut out[(ea - x0) * 3..(eb - x0) * 3], copies, shift);
    }
}

/// The fixed-point path over rows `y_start..` of `band` (full-width rows of the output), for
/// the columns of each rect that intersects the band.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn fixed_band(
    views: &[u8],
    width: usize,
    height: usize,
    edge_x: Edge,
    plan: &FixedPlan,
    rects: &[PixelRect],
    y_start: usize,
    band: &mut [f32],
    scratch: &mut FixedScratch,
) {
    let row_len = width * 3;
    let rows = band.len() / row_len;
    let clamp_row = |y: i64| Edge::Clamp.index(y, height);
    for r in rects {
        let ya = r.y0.max(y_start);
        let yb = r.y1.min(y_start + rows);
        if ya >= yb {
            continue;
        }
        let n = (r.x1 - r.x0) * 3;
        scratch.acc.clear();
        scratch.acc.resize((yb - ya) * n, 0);
        scratch.sums.resize(2 * n, 0);
        for g in &plan.groups {
            // Output row y blends the group's sums of source rows clamp(y + oy) and
            // clamp(y + oy + 1) (clamped at the poles). The sums live in a ring of two: once
            // row `sr` is summed, every output row whose lower tap is `sr` has both rows.
            let lo = clamp_row(ya as i64 + g.oy);
            let hi = clamp_row(yb as i64 + g.oy);
            let mut y = ya;
            for sr in lo..=hi {
                let out = &mut scratch.sums[(sr % 2) * n..][..n];
                group_row(
                    views,
                    width,
                    height,
                    edge_x,
                    g,
                    plan.shift,
                    sr,
                    (r.x0, r.x1),
                    &mut scratch.edge,
                    out,
                );
                while y < yb && clamp_row(y as i64 + g.oy + 1) == sr {
                    let a = clamp_row(y as i64 + g.oy);
                    let acc = &mut scratch.acc[(y - ya) * n..][..n];
                    let h0 = &scratch.sums[(a % 2) * n..][..n];
                    let h1 = &scratch.sums[(sr % 2) * n..][..n];
                    vertical_avx2(acc, h0, h1, g.w0, g.w1);
                    y += 1;
                }
            }
            debug_assert_eq!(y, yb);
        }
        for y in ya..yb {
            let o = (y - y_start) * row_len + r.x0 * 3;
            let acc = &scratch.acc[(y - ya) * n..][..n];
            for (d, &s) in band[o..o + n].iter_mut().zip(acc) {
                *d = s as f32 * plan.scale;
            }
        }
    }
}

/// The fixed-point fast path for 8-bit views (AVX2), separable by grid rows: the views of one
/// grid row share their vertical shift, so each is blended horizontally only and the row's sum
/// is blended vertically once (49 + 7 blends a sample for a 7 x 7 grid instead of 49 x 3); the
/// rows' blends add up in `u16`, converted once per pixel. Its worst-case error is planned
/// ([`fixed_plan`]; 0.089 level for 7 x 7). `false` (nothing done) without AVX2 or where the
/// bound passes half a level, where the `f32` path runs.
fn run_fixed(
    lf: &LightField,
    views: &[u8],
    slope: f64,
    rects: &[PixelRect],
    out: &mut RgbImage,
) -> bool {
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (lf, views, slope, rects, out);
        false
    }
    #[cfg(target_arch = "x86_64")]
    {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return false;
        }
        let Some(plan) = fixed_plan(lf, slope) else {
            return false;
        };
        let (w, h) = (lf.width(), lf.height());
        let edge_x = horizontal_edge(lf);
        let y_min = rects.iter().map(|r| r.y0).min().unwrap_or(0);
        let y_max = rects.iter().map(|r| r.y1).max().unwrap_or(0);
        if y_min >= y_max {
            return true;
        }
        let row_len = w * 3;
        out.data[y_min * row_len..y_max * row_len]
            .par_chunks_mut(FIXED_BAND_ROWS * row_len)
            .enumerate()
            .for_each_init(FixedScratch::default, |scratch, (bi, chunk)| {
                let y_start = y_min + bi * FIXED_BAND_ROWS;
                // SAFETY: the CPU has AVX2 (checked above).
                unsafe { fixed_band(views, w, h, edge_x, &plan, rects, y_start, chunk, scratch) };
            });
        true
    }
}

/// Refocuses the whole image at `slope` (Eq. 2.4 units); equal to
/// [`refocus_reference`](super::refocus_reference) within [`fast_error_bound`] (float rounding,
/// about `1e-6`, for float views; the planned fixed-point bound for 8-bit views, `3.5e-4` for a
/// 7 x 7 grid, at most half a level). Allocates the image; [`refocus_rects`] renders into one.
pub fn refocus(lf: &LightField, slope: f64) -> Result<RgbImage> {
    let mut out = RgbImage::new(lf.width(), lf.height());
    refocus_rects(
        lf,
        slope,
        &[PixelRect::full(lf.width(), lf.height())],
        &mut out,
    )?;
    Ok(out)
}

/// Refocuses only the pixels inside `rects` into `out` (a `W x H` image; other pixels keep their
/// values): viewport-specific rendering (thesis 3.2.2). Overlapping rects are rendered once per
/// rect (same result).
pub fn refocus_rects(
    lf: &LightField,
    slope: f64,
    rects: &[PixelRect],
    out: &mut RgbImage,
) -> Result<()> {
    check_slope(slope)?;
    check_output(lf, out)?;
    let clipped: Vec<PixelRect> = rects
        .iter()
        .map(|r| clip(*r, lf.width(), lf.height()))
        .filter(|r| r.x0 < r.x1 && r.y0 < r.y1)
        .collect();
    match lf.views() {
        ViewData::U8(s) => {
            if !run_fixed(lf, s.as_slice(), slope, &clipped, out) {
                run(lf, s.as_slice(), slope, &clipped, out)
            }
        }
        ViewData::F32(s) => run(lf, s.as_slice(), slope, &clipped, out),
    }
    Ok(())
}
