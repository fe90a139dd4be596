//! The fast shift-sum: the same result as [`refocus_reference`](super::refocus_reference) at the
//! speed of the memory bus.
//!
//! The shift of one view is constant over the image, so for view `(u, v)` every output pixel
//! reads the same 2 x 2 bilinear kernel at the same integer offset `(ox, oy)`. The shifts are
//! separable too ([`AngularGrid::shift`](crate::AngularGrid::shift): the horizontal one depends
//! on `u`, the vertical one on `v`), so the views of one grid row share their vertical kernel:
//! each view is blended horizontally only, the row's views are summed, and that sum is blended
//! vertically once. A 7 x 7 grid costs 49 + 7 blends a sample instead of 49 x 3.
//!
//! The image is cut into bands of rows processed in parallel. Within a band, grid row by grid
//! row, every view's rows stream through in order (the light field is read about once per
//! refocus); the row sums live in a ring of two rows and each output row takes its vertical
//! blend as soon as both of its source rows are summed. Only the columns at the seam or the
//! border (where a tap leaves the image) read copies of their wrapped or clamped taps, through
//! the same loops.
//!
//! Two kernels do the arithmetic ([`Separable`]):
//! - 8-bit views with AVX2: fixed point in 16-bit lanes (`vpmulhrsw`, shifts in Q15), the views
//!   of a grid row summed in registers, the rows' blends summed in `u16` and converted to `f32`
//!   once per pixel. The worst-case error is planned per grid ([`fast_error_bound`]: 0.089
//!   level for 7 x 7, at most half a level for any grid that takes the path, which every grid
//!   up to 32 x 32 does); whole-pixel shifts (the zero slope) are exact up to 256 views.
//! - Float views, and 8-bit views without AVX2 (other CPUs) or on grids whose bound would pass
//!   half a level: `f32` with two multiply-adds per view and sample (auto-vectorised, AVX2 +
//!   FMA when the CPU has them); float rounding only.
//!
//! Measured on the 2-core development machine (see the README): the separable fixed-point
//! kernel is 2.2x the speed of the previous one, which blended every view in both directions;
//! whole rows beat 512-column tiles by 25 % (longer runs for the prefetcher); non-temporal
//! stores of the output did not help.

use super::reference::{Edge, check_output, check_slope, clip, horizontal_edge};
use crate::error::Result;
use crate::image::RgbImage;
use crate::lightfield::{LightField, ViewData};
use crate::panorama::PixelRect;
use crate::simd::{Avx2, Avx2Fma};
use rayon::prelude::*;

/// Rows per parallel task. Each task streams every view's rows once (plus one row a grid row),
/// so taller bands read less twice: 32 rows measured about 5 % faster than 8 for both kernels,
/// though the accumulator leaves L2 (720 KiB in `u16`, 1.4 MiB in `f32` at 3840 pixels).
const BAND_ROWS: usize = 32;

/// Most views in one grid row (the grid's limit per axis).
const MAX_ROW_VIEWS: usize = crate::lightfield::MAX_GRID;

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

/// The arithmetic of one separable path: a grid row's horizontal sum, the vertical blend of two
/// such sums into the accumulator, and the accumulator's conversion to `0..=1`.
trait Separable: Sync {
    /// Sample type of the views.
    type In: Copy + Send + Sync;
    /// A grid row's horizontal sum of one sample.
    type Sum: Copy + Default + Send;
    /// The accumulator of one output sample.
    type Acc: Copy + Default + Send;
    /// A view's horizontal weight.
    type TapW: Copy + Send + Sync;
    /// A grid row's vertical weights.
    type RowW: Copy + Send + Sync;
    /// `out[i] = sum over taps (a, w) of the blend of a[i] and a[i + 3]` (the next pixel's
    /// sample); every tap's slice holds `out.len() + 3` samples.
    fn row(&self, out: &mut [Self::Sum], taps: &[(&[Self::In], Self::TapW)]);
    /// `acc[i] += blend of h0[i] (upper row) and h1[i]` with a grid row's weights.
    fn vertical(&self, acc: &mut [Self::Acc], h0: &[Self::Sum], h1: &[Self::Sum], w: Self::RowW);
    /// `dst[i] = acc[i]` in `0..=1` units.
    fn finish(&self, dst: &mut [f32], acc: &[Self::Acc]);
}

/// One view of a grid row: its layer, integer horizontal offset and horizontal weight.
#[derive(Clone, Copy, Debug)]
struct Tap<W> {
    layer: usize,
    ox: i64,
    w: W,
}

/// The views of one grid row `v`, which share their vertical shift: integer offset `oy` and
/// vertical weights.
#[derive(Clone, Debug)]
struct RowGroup<K: Separable> {
    oy: i64,
    w: K::RowW,
    taps: Vec<Tap<K::TapW>>,
}

/// A refocus planned for one kernel: the grid rows with their offsets and weights.
struct Plan<K: Separable> {
    kernel: K,
    groups: Vec<RowGroup<K>>,
}

/// Plans the grid rows of `lf` at `slope` for `kernel`. `split_x` maps a view's horizontal
/// shift to its integer offset and weight, `split_y` a grid row's vertical shift likewise.
fn plan<K: Separable>(
    lf: &LightField,
    slope: f64,
    kernel: K,
    split_x: impl Fn(f64) -> (i64, K::TapW),
    split_y: impl Fn(f64) -> (i64, K::RowW),
) -> Plan<K> {
    let grid = lf.grid();
    let groups = (0..grid.v)
        .map(|v| {
            // Output pixel (x, y) reads the view at (x + su, y + sv) = (x + ox + fx, y + oy + fy).
            let (oy, w) = split_y(grid.shift(0, v, slope).1);
            RowGroup {
                oy,
                w,
                taps: (0..grid.u)
                    .map(|u| {
                        let (ox, w) = split_x(grid.shift(u, v, slope).0);
                        Tap {
                            layer: grid.index(u, v),
                            ox,
                            w,
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    Plan { kernel, groups }
}

/// A shift split into its integer part and its fraction in `0..1`.
fn floor_split(s: f64) -> (i64, f64) {
    let i = s.floor();
    (i as i64, s - i)
}

/// A band's accumulator, the ring of two row sums and the wrapped or clamped taps of edge
/// columns, reused across the bands of one thread.
struct Scratch<K: Separable> {
    sums: Vec<K::Sum>,
    acc: Vec<K::Acc>,
    edge: Vec<K::In>,
}

impl<K: Separable> Default for Scratch<K> {
    fn default() -> Self {
        Self {
            sums: Vec::new(),
            acc: Vec::new(),
            edge: Vec::new(),
        }
    }
}

/// One grid row's horizontal sum of source row `sr` over output columns `x0..x1` into `out`
/// (`(x1 - x0) * 3` samples): the columns whose taps are inside the row for every view read
/// the rows in place, the others (seam, borders) copies of their wrapped or clamped taps.
#[allow(clippy::too_many_arguments)]
fn group_row<K: Separable>(
    kernel: &K,
    views: &[K::In],
    (width, height): (usize, usize),
    edge_x: Edge,
    group: &RowGroup<K>,
    sr: usize,
    (x0, x1): (usize, usize),
    edge: &mut Vec<K::In>,
    out: &mut [K::Sum],
) {
    let row_len = width * 3;
    let per_view = row_len * height;
    let row = |t: &Tap<K::TapW>| &views[t.layer * per_view + sr * row_len..][..row_len];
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
    let n_taps = group.taps.len();
    if cs < ce {
        let mut slices: [(&[K::In], K::TapW); MAX_ROW_VIEWS] =
            [(&[], group.taps[0].w); MAX_ROW_VIEWS];
        for (s, t) in slices.iter_mut().zip(&group.taps) {
            let a = ((cs as i64 + t.ox) * 3) as usize;
            *s = (&row(t)[a..a + (ce - cs) * 3 + 3], t.w);
        }
        kernel.row(&mut out[(cs - x0) * 3..(ce - x0) * 3], &slices[..n_taps]);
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
        let mut copies: [(&[K::In], K::TapW); MAX_ROW_VIEWS] =
            [(&[], group.taps[0].w); MAX_ROW_VIEWS];
        for ((s, t), e) in copies
            .iter_mut()
            .zip(&group.taps)
            .zip(edge.chunks_exact(len))
        {
            *s = (e, t.w);
        }
        kernel.row(&mut out[(ea - x0) * 3..(eb - x0) * 3], &copies[..n_taps]);
    }
}

/// Refocuses rows `y_start..` of `band` (full-width rows of the output), for the columns of
/// each rect that intersects the band.
fn separable_band<K: Separable>(
    plan: &Plan<K>,
    views: &[K::In],
    (width, height): (usize, usize),
    edge_x: Edge,
    rects: &[PixelRect],
    y_start: usize,
    band: &mut [f32],
    scratch: &mut Scratch<K>,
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
        scratch.acc.resize((yb - ya) * n, K::Acc::default());
        scratch.sums.resize(2 * n, K::Sum::default());
        for g in &plan.groups {
            // Output row y blends the grid row's sums of source rows clamp(y + oy) and
            // clamp(y + oy + 1) (clamped at the poles). The sums live in a ring of two: once
            // row `sr` is summed, every output row whose lower tap is `sr` has both rows.
            let lo = clamp_row(ya as i64 + g.oy);
            let hi = clamp_row(yb as i64 + g.oy);
            let mut y = ya;
            for sr in lo..=hi {
                group_row(
                    &plan.kernel,
                    views,
                    (width, height),
                    edge_x,
                    g,
                    sr,
                    (r.x0, r.x1),
                    &mut scratch.edge,
                    &mut scratch.sums[(sr % 2) * n..][..n],
                );
                while y < yb && clamp_row(y as i64 + g.oy + 1) == sr {
                    let a = clamp_row(y as i64 + g.oy);
                    let acc = &mut scratch.acc[(y - ya) * n..][..n];
                    let h0 = &scratch.sums[(a % 2) * n..][..n];
                    let h1 = &scratch.sums[(sr % 2) * n..][..n];
                    plan.kernel.vertical(acc, h0, h1, g.w);
                    y += 1;
                }
            }
            debug_assert_eq!(y, yb);
        }
        for y in ya..yb {
            let o = (y - y_start) * row_len + r.x0 * 3;
            plan.kernel
                .finish(&mut band[o..o + n], &scratch.acc[(y - ya) * n..][..n]);
        }
    }
}

/// Runs `plan` over the rows of `rects`, band by band in parallel.
fn run<K: Separable>(
    lf: &LightField,
    views: &[K::In],
    plan: &Plan<K>,
    rects: &[PixelRect],
    out: &mut RgbImage,
) {
    let (w, h) = (lf.width(), lf.height());
    let edge_x = horizontal_edge(lf);
    let y_min = rects.iter().map(|r| r.y0).min().unwrap_or(0);
    let y_max = rects.iter().map(|r| r.y1).max().unwrap_or(0);
    if y_min >= y_max {
        return;
    }
    let row_len = w * 3;
    out.data[y_min * row_len..y_max * row_len]
        .par_chunks_mut(BAND_ROWS * row_len)
        .enumerate()
        .for_each_init(Scratch::default, |scratch, (bi, chunk)| {
            let y_start = y_min + bi * BAND_ROWS;
            separable_band(plan, views, (w, h), edge_x, rects, y_start, chunk, scratch);
        });
}

/// The `f32` kernel: `w = (1 - fx, fx)` per view, `((1 - fy) s, fy s)` per grid row with
/// `s = SCALE / (U V)`, sums and accumulator in `f32`.
struct FloatKernel<T> {
    /// The proof that the CPU has AVX2 and FMA, if it has.
    simd: Option<Avx2Fma>,
    _sample: std::marker::PhantomData<T>,
}

/// Plans the `f32` kernel for `lf` at `slope`.
fn float_plan<T: Sample>(lf: &LightField, slope: f64) -> Plan<FloatKernel<T>> {
    let simd = Avx2Fma::detect();
    let s = T::SCALE as f64 / lf.grid().len() as f64;
    plan(
        lf,
        slope,
        FloatKernel {
            simd,
            _sample: std::marker::PhantomData,
        },
        |su| {
            let (ox, fx) = floor_split(su);
            (ox, ((1.0 - fx) as f32, fx as f32))
        },
        |sv| {
            let (oy, fy) = floor_split(sv);
            (oy, (((1.0 - fy) * s) as f32, (fy * s) as f32))
        },
    )
}

#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// [`Separable::row`] of the `f32` kernel, one view at a time over the row.
#[inline(always)]
fn float_row<T: Sample, const FMA: bool>(out: &mut [f32], taps: &[(&[T], (f32, f32))]) {
    let n = out.len();
    out.fill(0.0);
    for &(a, (w0, w1)) in taps {
        let (a0, a1) = (&a[..n], &a[3..n + 3]);
        for i in 0..n {
            out[i] = madd::<FMA>(w1, a1[i].get(), madd::<FMA>(w0, a0[i].get(), out[i]));
        }
    }
}

/// [`Separable::vertical`] of the `f32` kernel.
#[inline(always)]
fn float_vertical<const FMA: bool>(acc: &mut [f32], h0: &[f32], h1: &[f32], (w0, w1): (f32, f32)) {
    let n = acc.len();
    let (h0, h1) = (&h0[..n], &h1[..n]);
    for i in 0..n {
        acc[i] = madd::<FMA>(w1, h1[i], madd::<FMA>(w0, h0[i], acc[i]));
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn float_row_avx2<T: Sample>(out: &mut [f32], taps: &[(&[T], (f32, f32))]) {
    float_row::<T, true>(out, taps)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn float_vertical_avx2(acc: &mut [f32], h0: &[f32], h1: &[f32], w: (f32, f32)) {
    float_vertical::<true>(acc, h0, h1, w)
}

/// [`float_row`] compiled for AVX2 and FMA, which `_cpu` proves the CPU has.
fn float_row_fma<T: Sample>(_cpu: Avx2Fma, out: &mut [f32], taps: &[(&[T], (f32, f32))]) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the token exists only where the CPU has AVX2 and FMA.
    unsafe {
        float_row_avx2(out, taps)
    }
    #[cfg(not(target_arch = "x86_64"))]
    float_row::<T, true>(out, taps)
}

/// [`float_vertical`] compiled for AVX2 and FMA, which `_cpu` proves the CPU has.
fn float_vertical_fma(_cpu: Avx2Fma, acc: &mut [f32], h0: &[f32], h1: &[f32], w: (f32, f32)) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the token exists only where the CPU has AVX2 and FMA.
    unsafe {
        float_vertical_avx2(acc, h0, h1, w)
    }
    #[cfg(not(target_arch = "x86_64"))]
    float_vertical::<true>(acc, h0, h1, w)
}

impl<T: Sample> Separable for FloatKernel<T> {
    type In = T;
    type Sum = f32;
    type Acc = f32;
    type TapW = (f32, f32);
    type RowW = (f32, f32);

    fn row(&self, out: &mut [f32], taps: &[(&[T], (f32, f32))]) {
        match self.simd {
            Some(cpu) => float_row_fma(cpu, out, taps),
            None => float_row::<T, false>(out, taps),
        }
    }

    fn vertical(&self, acc: &mut [f32], h0: &[f32], h1: &[f32], w: (f32, f32)) {
        match self.simd {
            Some(cpu) => float_vertical_fma(cpu, acc, h0, h1, w),
            None => float_vertical::<false>(acc, h0, h1, w),
        }
    }

    fn finish(&self, dst: &mut [f32], acc: &[f32]) {
        dst.copy_from_slice(acc);
    }
}

/// The fixed-point kernel for 8-bit views (AVX2): per view `fx` in Q15, per grid row vertical
/// weights `(w0, w1)` with `w0 + w1 = W`; row sums in `i16` at scale `2^shift`, accumulator in
/// `u16`, `scale` from the accumulator to `0..=1`. Made only by [`fixed_plan`], which checks
/// for AVX2.
struct FixedKernel {
    /// The proof that the CPU has AVX2 (the kernel exists only where it has).
    cpu: Avx2,
    shift: u32,
    scale: f32,
}

/// The fixed-point parameters of a `U x V` grid: the scale `2^shift` of the row sums, the total
/// `W` of the vertical weights and the worst-case error in levels; `None` where that error would
/// pass half a level (grids of many rows of many views, such as 64 x 64; never up to 32 x 32).
///
/// Stage 1 sums a grid row's horizontally blended samples at scale `2^shift` (the largest with
/// `U * 255 * 2^shift <= 32767`, the operands of `vpmulhrsw`): one rounding per view, at most
/// `0.5 / 2^shift` level, plus the Q15 rounding of the shift (`255 / 65536` level). Stage 2
/// blends each grid row's sum vertically into the accumulator with weights of total `W`
/// (Q15), the largest power of two up to 2^14 with which a full-white accumulator fits `u16`
/// (1 unit = 1/33 to 1/257 level): two roundings and the weight's quantisation, at most 1.5
/// units a grid row. The final `f32` scaling adds at most `2^-23` of full scale. Whole-pixel
/// shifts (the zero slope, whole disparities on odd grids) are exact for grids of up to 256
/// views, where `2^shift W >= 2^15`.
fn fixed_params(u: usize, v: usize) -> Option<(u32, i64, f64)> {
    let n = u * v;
    if n == 0 {
        return None;
    }
    let shift = (1..8u32)
        .rev()
        .find(|&s| u * (255usize << s) <= i16::MAX as usize)?;
    let full = (n * (255usize << shift)) as f64;
    // Room for the half-unit round-ups of two blends a grid row.
    let w_max = (((65535 - 2 * v) as f64 * 32768.0 / full).floor() as i64).min(1 << 14);
    if w_max < 1 {
        return None;
    }
    let w_total = 1i64 << w_max.ilog2();
    let unit = 32768.0 / (n as f64 * (1u64 << shift) as f64 * w_total as f64);
    let bound = 0.5 / (1u64 << shift) as f64
        + 255.0 / 65536.0
        + 1.5 * v as f64 * unit
        + 255.0 * f32::EPSILON as f64;
    (bound <= 0.5).then_some((shift, w_total, bound))
}

/// Plans the fixed-point kernel for `lf` at `slope` ([`fixed_params`]), or `None` without AVX2,
/// for float views, or where the bound would pass half a level; the `f32` kernel runs there.
fn fixed_plan(lf: &LightField, slope: f64) -> Option<Plan<FixedKernel>> {
    let cpu = fixed_kernel_cpu(lf)?;
    let grid = lf.grid();
    let (shift, w_total, _) = fixed_params(grid.u, grid.v)?;
    let kernel = FixedKernel {
        cpu,
        shift,
        scale: (32768.0 / ((grid.len() * (255usize << shift)) as f64 * w_total as f64)) as f32,
    };
    Some(plan(
        lf,
        slope,
        kernel,
        |su| {
            // The shift rounded to Q15 first, so the fraction is a whole 0..=32767.
            let q = (su * 32768.0).round() as i64;
            (q.div_euclid(32768), q.rem_euclid(32768) as i16)
        },
        |sv| {
            let (oy, fy) = floor_split(sv);
            let w1 = (fy * w_total as f64).round() as i64;
            (oy, ((w_total - w1) as i16, w1 as i16))
        },
    ))
}

/// The proof that the fixed-point kernel can run for `lf`: 8-bit views on a CPU with AVX2.
fn fixed_kernel_cpu(lf: &LightField) -> Option<Avx2> {
    if matches!(lf.views(), ViewData::U8(_)) {
        Avx2::detect()
    } else {
        None
    }
}

impl Separable for FixedKernel {
    type In = u8;
    type Sum = i16;
    type Acc = u16;
    type TapW = i16;
    type RowW = (i16, i16);

    fn row(&self, out: &mut [i16], taps: &[(&[u8], i16)]) {
        fixed_row(self.cpu, out, taps, self.shift);
    }

    fn vertical(&self, acc: &mut [u16], h0: &[i16], h1: &[i16], (w0, w1): (i16, i16)) {
        fixed_vertical(self.cpu, acc, h0, h1, w0, w1);
    }

    fn finish(&self, dst: &mut [f32], acc: &[u16]) {
        for (d, &s) in dst.iter_mut().zip(acc) {
            *d = s as f32 * self.scale;
        }
    }
}

/// Bound on the float rounding of the `f32` kernel against the `f64` reference (`0..=1` units).
pub const FLOAT_ERROR_BOUND: f32 = 1e-5;

/// The worst-case error of the fast path ([`refocus`], [`refocus_rects`]) against
/// [`refocus_reference`](super::refocus_reference) for `lf`, in `0..=1` units (1/255 is one
/// level of an 8-bit view): the planned bound of the fixed-point kernel where it runs (it does
/// not depend on the slope), [`FLOAT_ERROR_BOUND`] where the `f32` kernel runs.
pub fn fast_error_bound(lf: &LightField) -> f32 {
    fixed_point_bound(lf).unwrap_or(FLOAT_ERROR_BOUND)
}

/// The worst-case error of the fixed-point kernel for `lf` (in `0..=1` units), `None` where the
/// `f32` kernel runs.
pub(crate) fn fixed_point_bound(lf: &LightField) -> Option<f32> {
    fixed_kernel_cpu(lf)?;
    fixed_params(lf.grid().u, lf.grid().v).map(|(_, _, bound)| (bound / 255.0) as f32)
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

/// [`Separable::row`] of the fixed-point kernel: a grid row's horizontal sum over `out.len()` samples: `out[i] = sum over taps of the blend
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
    group_row_scalar(out, taps, shift, i);
}

/// [`group_row_avx2`], which `_cpu` proves the CPU can run (the scalar arm off x86-64, where
/// no token exists).
fn fixed_row(_cpu: Avx2, out: &mut [i16], taps: &[(&[u8], i16)], shift: u32) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the token exists only where the CPU has AVX2.
    unsafe {
        group_row_avx2(out, taps, shift)
    }
    #[cfg(not(target_arch = "x86_64"))]
    group_row_scalar(out, taps, shift, 0)
}

/// [`group_row_avx2`] from sample `from` on, one sample at a time (the same integers).
fn group_row_scalar(out: &mut [i16], taps: &[(&[u8], i16)], shift: u32, from: usize) {
    for (j, o) in out.iter_mut().enumerate().skip(from) {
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
    vertical_scalar(acc, h0, h1, w0, w1, i);
}

/// [`vertical_avx2`], which `_cpu` proves the CPU can run (the scalar arm off x86-64).
fn fixed_vertical(_cpu: Avx2, acc: &mut [u16], h0: &[i16], h1: &[i16], w0: i16, w1: i16) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the token exists only where the CPU has AVX2.
    unsafe {
        vertical_avx2(acc, h0, h1, w0, w1)
    }
    #[cfg(not(target_arch = "x86_64"))]
    vertical_scalar(acc, h0, h1, w0, w1, 0)
}

/// [`vertical_avx2`] from sample `from` on, one sample at a time (the same integers).
fn vertical_scalar(acc: &mut [u16], h0: &[i16], h1: &[i16], w0: i16, w1: i16, from: usize) {
    let n = acc.len();
    for j in from..n {
        let s = mulhrs(h0[j], w0).wrapping_add(mulhrs(h1[j], w1));
        acc[j] = acc[j].wrapping_add(s as u16);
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
    render(lf, slope, rects, out, true)
}

/// [`refocus_rects`] with the portable `f32` kernel whatever the views and the CPU: what CPUs
/// without AVX2 run for 8-bit views, within [`FLOAT_ERROR_BOUND`] of the reference; for
/// comparisons (`lfvr bench refocus` reports it as `full_f32_ms`).
pub fn refocus_rects_f32(
    lf: &LightField,
    slope: f64,
    rects: &[PixelRect],
    out: &mut RgbImage,
) -> Result<()> {
    render(lf, slope, rects, out, false)
}

/// Checks the slope and the output image, clips `rects` to the image and renders them with the
/// fixed-point kernel where `fixed` allows and it is planned, the `f32` kernel otherwise.
fn render(
    lf: &LightField,
    slope: f64,
    rects: &[PixelRect],
    out: &mut RgbImage,
    fixed: bool,
) -> Result<()> {
    check_slope(slope)?;
    check_output(lf, out)?;
    let clipped: Vec<PixelRect> = rects
        .iter()
        .map(|r| clip(*r, lf.width(), lf.height()))
        .filter(|r| r.x0 < r.x1 && r.y0 < r.y1)
        .collect();
    match lf.views() {
        ViewData::U8(s) => match fixed_plan(lf, slope).filter(|_| fixed) {
            Some(plan) => run(lf, s.as_slice(), &plan, &clipped, out),
            None => run(
                lf,
                s.as_slice(),
                &float_plan::<u8>(lf, slope),
                &clipped,
                out,
            ),
        },
        ViewData::F32(s) => run(
            lf,
            s.as_slice(),
            &float_plan::<f32>(lf, slope),
            &clipped,
            out,
        ),
    }
    Ok(())
}

#[cfg(test)]
mod kernel_tests {
    use super::*;
    use crate::stats::seeded_rng;
    use rand::RngExt;

    /// The integer AVX2 kernels give exactly the integers of their scalar arms, on full rows of
    /// every length class (the 32- and 16-sample steps and the scalar tail) and every grid width.
    #[test]
    fn the_integer_avx2_kernels_equal_their_scalar_arms_bit_for_bit() {
        let Some(cpu) = Avx2::detect() else {
            eprintln!("no AVX2 on this CPU: the scalar arms are the kernels, nothing to compare");
            return;
        };
        let mut rng = seeded_rng(11);
        for n in [1, 15, 16, 17, 31, 32, 33, 47, 3 * 1000 + 7, 3 * 3840] {
            for u in [2usize, 3, 7, 9, 17] {
                let (shift, _, _) = fixed_params(u, u).unwrap();
                let rows: Vec<Vec<u8>> = (0..u)
                    .map(|_| (0..n + 3).map(|_| rng.random::<u8>()).collect())
                    .collect();
                let taps: Vec<(&[u8], i16)> = rows
                    .iter()
                    .map(|r| (r.as_slice(), rng.random_range(0..32768) as i16))
                    .collect();
                let (mut simd, mut scalar) = (vec![0i16; n], vec![0i16; n]);
                fixed_row(cpu, &mut simd, &taps, shift);
                group_row_scalar(&mut scalar, &taps, shift, 0);
                assert_eq!(simd, scalar, "row of {n} samples, {u} views, shift {shift}");
            }
            let h: Vec<i16> = (0..2 * n).map(|_| rng.random_range(0..i16::MAX)).collect();
            let (h0, h1) = h.split_at(n);
            let w0 = rng.random_range(0..=16384i16);
            let w1 = 16384 - w0;
            let acc0: Vec<u16> = (0..n).map(|_| rng.random()).collect();
            let (mut simd, mut scalar) = (acc0.clone(), acc0);
            fixed_vertical(cpu, &mut simd, h0, h1, w0, w1);
            vertical_scalar(&mut scalar, h0, h1, w0, w1, 0);
            assert_eq!(simd, scalar, "vertical blend of {n} samples");
        }
    }
}
