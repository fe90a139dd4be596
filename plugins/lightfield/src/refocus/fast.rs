//! The fast shift-sum: the same result as [`refocus_reference`](super::refocus_reference) at the
//! speed of the memory bus.
//!
//! The shift of one view is constant over the image, so for view `(u, v)` every output pixel
//! reads the same 2 x 2 bilinear kernel at the same integer offset `(ox, oy)`. The image is cut
//! into bands of rows processed in parallel; within a band the views are summed one after the
//! other, each as four multiply-adds per sample over contiguous row slices (auto-vectorised, with
//! AVX2 + FMA when the CPU has them). A band's accumulator stays in cache while every view's rows
//! stream through it in order, so the light field is read about once per refocus. Only the
//! pixels at the seam or the border (where the kernel leaves the image) take a per-pixel path.
//!
//! 8-bit views (up to 64 of them) take a fixed-point variant when the CPU has AVX2: each
//! view's sample is blended horizontally then vertically in 16-bit lanes (`vpmulhrsw`, shifts
//! in Q15) at a scale of at least 4 and summed in `u16`, converted to `f32` once per pixel.
//! Its error against the reference is at most about 1/4 level (two roundings of a quarter
//! level and the Q15 shifts; 5e-4 measured on the 7 x 7 lab panorama), inside the 1/255 the
//! fast path promises, for 1.7x the speed of the `f32` loop on the development machine.
//!
//! Measured alternatives that were slower on the 2-core development machine (see the README):
//! converting each view's tile to `f32` once before the four taps (the scattered tile reads stall
//! on memory), and summing two to four views per accumulator pass (more streams, register
//! spills).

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

/// A view's integer offset and layer, shared by the `f32` and fixed-point kernels.
trait Offsets {
    fn layer(&self) -> usize;
    fn offset(&self) -> (i64, i64);
}

impl Offsets for Kernel {
    fn layer(&self) -> usize {
        self.layer
    }
    fn offset(&self) -> (i64, i64) {
        (self.ox, self.oy)
    }
}

/// Walks every view over rows `y_start..` of a band accumulator (full-width rows of the output),
/// for the columns of each rect that intersects the band: zeroes the rect's part, then per view
/// and row calls `inner(k, acc, a0, a1, b0, b1)` on the run of columns whose two taps are both
/// inside the row, and `edge(k, acc_sample, row_a, row_b, xa, xb)` for each other column (taps
/// wrapped or clamped).
#[inline(always)]
fn walk<T: Copy, A: Copy + Default, K: Offsets>(
    views: &[T],
    width: usize,
    height: usize,
    edge_x: Edge,
    kernels: &[K],
    rects: &[PixelRect],
    y_start: usize,
    band: &mut [A],
    mut inner: impl FnMut(&K, &mut [A], &[T], &[T], &[T], &[T]),
    mut edge: impl FnMut(&K, &mut [A], &[T], &[T], usize, usize),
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
            band[o + r.x0 * 3..o + r.x1 * 3].fill(A::default());
        }
        for k in kernels {
            let (ox, oy) = k.offset();
            let view = &views[k.layer() * per_view..(k.layer() + 1) * per_view];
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

/// The fixed-point kernel of one view: integer offset and the fractional shift in Q15.
#[derive(Clone, Copy, Debug)]
struct FixedKernel {
    layer: usize,
    ox: i64,
    oy: i64,
    fx: i16,
    fy: i16,
}

impl Offsets for FixedKernel {
    fn layer(&self) -> usize {
        self.layer
    }
    fn offset(&self) -> (i64, i64) {
        (self.ox, self.oy)
    }
}

/// `(a * b + 2^14) >> 15`, the rounding of `_mm256_mulhrs_epi16`.
#[inline(always)]
fn mulhrs(a: i16, b: i16) -> i16 {
    ((a as i32 * b as i32 + (1 << 14)) >> 15) as i16
}

/// One sample of one view in fixed point: the bilinear value at scale `1 << shift`, blended
/// horizontally then vertically (the same as the four-weight form, rounded twice).
#[inline(always)]
fn fixed_sample(a0: u8, a1: u8, b0: u8, b1: u8, fx: i16, fy: i16, shift: u32) -> u16 {
    let up = |v: u8| (v as i16) << shift;
    let (a0, a1, b0, b1) = (up(a0), up(a1), up(b0), up(b1));
    let ha = a0 + mulhrs(a1 - a0, fx);
    let hb = b0 + mulhrs(b1 - b0, fx);
    (ha + mulhrs(hb - ha, fy)) as u16
}

/// `acc[i] += fixed_sample(a0[i], a1[i], b0[i], b1[i])` over equal-length slices, 16 samples a
/// step with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn fixed_row_avx2(
    acc: &mut [u16],
    a0: &[u8],
    a1: &[u8],
    b0: &[u8],
    b1: &[u8],
    fx: i16,
    fy: i16,
    shift: u32,
) {
    use std::arch::x86_64::*;
    let n = acc
        .len()
        .min(a0.len())
        .min(a1.len())
        .min(b0.len())
        .min(b1.len());
    let (vfx, vfy) = (_mm256_set1_epi16(fx), _mm256_set1_epi16(fy));
    let sh = _mm_cvtsi32_si128(shift as i32);
    let load = |s: &[u8], i: usize| {
        // SAFETY: `i + 16 <= n <= s.len()`.
        unsafe {
            _mm256_sll_epi16(
                _mm256_cvtepu8_epi16(_mm_loadu_si128(s.as_ptr().add(i).cast())),
                sh,
            )
        }
    };
    let mut i = 0;
    while i + 16 <= n {
        let (x0, x1, y0, y1) = (load(a0, i), load(a1, i), load(b0, i), load(b1, i));
        let ha = _mm256_add_epi16(x0, _mm256_mulhrs_epi16(_mm256_sub_epi16(x1, x0), vfx));
        let hb = _mm256_add_epi16(y0, _mm256_mulhrs_epi16(_mm256_sub_epi16(y1, y0), vfx));
        let v = _mm256_add_epi16(ha, _mm256_mulhrs_epi16(_mm256_sub_epi16(hb, ha), vfy));
        // SAFETY: `i + 16 <= n <= acc.len()`.
        unsafe {
            let p = acc.as_mut_ptr().add(i).cast::<__m256i>();
            _mm256_storeu_si256(p, _mm256_add_epi16(_mm256_loadu_si256(p), v));
        }
        i += 16;
    }
    for j in i..n {
        acc[j] = acc[j].wrapping_add(fixed_sample(a0[j], a1[j], b0[j], b1[j], fx, fy, shift));
    }
}

/// The fixed-point fast path for 8-bit views: each view's bilinear sample in 16-bit fixed
/// point at scale `2^shift` (`shift` as large as lets every view's sum fit `u16`; at least 2,
/// so the two roundings of a view stay within 1/4 level and the mean within 1/255), summed in
/// `u16`, converted once per pixel. `false` (nothing done) without AVX2 or for more than 64
/// views, where the `f32` path runs.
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
        let n = lf.grid().len();
        if !std::arch::is_x86_feature_detected!("avx2") || n == 0 {
            return false;
        }
        // The largest shift with n * 255 << shift <= 65535.
        let Some(shift) = (0..8u32).rev().find(|&s| n * (255usize << s) <= 65535) else {
            return false;
        };
        if shift < 2 {
            return false;
        }
        let grid = lf.grid();
        let mut ks = Vec::with_capacity(n);
        for v in 0..grid.v {
            for u in 0..grid.u {
                let (su, sv) = grid.shift(u, v, slope);
                let (ox, oy) = (su.floor(), sv.floor());
                let q15 = |f: f64| ((f * 32768.0).round() as i32).clamp(0, 32767) as i16;
                ks.push(FixedKernel {
                    layer: grid.index(u, v),
                    ox: ox as i64,
                    oy: oy as i64,
                    fx: q15(su - ox),
                    fy: q15(sv - oy),
                });
            }
        }
        let (w, h) = (lf.width(), lf.height());
        let edge_x = horizontal_edge(lf);
        let y_min = rects.iter().map(|r| r.y0).min().unwrap_or(0);
        let y_max = rects.iter().map(|r| r.y1).max().unwrap_or(0);
        if y_min >= y_max {
            return true;
        }
        let row_len = w * 3;
        let scale = 1.0 / ((255usize << shift) * n) as f32;
        out.data[y_min * row_len..y_max * row_len]
            .par_chunks_mut(BAND_ROWS * row_len)
            .enumerate()
            .for_each(|(bi, chunk)| {
                let y_start = y_min + bi * BAND_ROWS;
                let rows = chunk.len() / row_len;
                let mut acc = vec![0u16; chunk.len()];
                walk(
                    views,
                    w,
                    h,
                    edge_x,
                    &ks,
                    rects,
                    y_start,
                    &mut acc,
                    // SAFETY: the CPU has AVX2 (checked above).
                    |k, acc, a0, a1, b0, b1| unsafe {
                        fixed_row_avx2(acc, a0, a1, b0, b1, k.fx, k.fy, shift)
                    },
                    |k, acc, row_a, row_b, xa, xb| {
                        for c in 0..3 {
                            let v = fixed_sample(
                                row_a[xa + c],
                                row_a[xb + c],
                                row_b[xa + c],
                                row_b[xb + c],
                                k.fx,
                                k.fy,
                                shift,
                            );
                            acc[c] = acc[c].wrapping_add(v);
                        }
                    },
                );
                for r in rects {
                    for y in r.y0.max(y_start)..r.y1.min(y_start + rows) {
                        let o = (y - y_start) * row_len;
                        for i in o + r.x0 * 3..o + r.x1 * 3 {
                            chunk[i] = acc[i] as f32 * scale;
                        }
                    }
                }
            });
        true
    }
}

/// Refocuses the whole image at `slope` (Eq. 2.4 units); equal to
/// [`refocus_reference`](super::refocus_reference) within float rounding (about `1e-6`) for
/// float views and within about 1/4 level (`1.1e-3`) for 8-bit views (fixed point).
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
