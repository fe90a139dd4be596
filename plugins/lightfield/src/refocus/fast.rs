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
            band[(y - y_start) * row_len + r.x0 * 3..(y - y_start) * row_len + r.x1 * 3].fill(0.0);
        }
        for k in kernels {
            let view = &views[k.layer * per_view..(k.layer + 1) * per_view];
            // Columns whose two taps x + ox and x + ox + 1 are both inside the row.
            let xs = (r.x0 as i64).max(-k.ox).min(r.x1 as i64) as usize;
            let xe = (r.x1 as i64).min(width as i64 - 1 - k.ox).max(xs as i64) as usize;
            for y in ya..yb {
                let ra = Edge::Clamp.index(y as i64 + k.oy, height);
                let rb = Edge::Clamp.index(y as i64 + k.oy + 1, height);
                let row_a = &view[ra * row_len..(ra + 1) * row_len];
                let row_b = &view[rb * row_len..(rb + 1) * row_len];
                let acc_row = &mut band[(y - y_start) * row_len..(y - y_start + 1) * row_len];
                if xs < xe {
                    let s0 = ((xs as i64 + k.ox) * 3) as usize;
                    let len = (xe - xs) * 3;
                    kernel_row::<T, FMA>(
                        &mut acc_row[xs * 3..xe * 3],
                        &row_a[s0..s0 + len],
                        &row_a[s0 + 3..s0 + 3 + len],
                        &row_b[s0..s0 + len],
                        &row_b[s0 + 3..s0 + 3 + len],
                        k.w,
                    );
                }
                for x in (r.x0..xs).chain(xe.max(r.x0)..r.x1) {
                    let xa = edge_x.index(x as i64 + k.ox, width) * 3;
                    let xb = edge_x.index(x as i64 + k.ox + 1, width) * 3;
                    for c in 0..3 {
                        let mut s = acc_row[x * 3 + c];
                        s += k.w[0] * row_a[xa + c].get() + k.w[1] * row_a[xb + c].get();
                        s += k.w[2] * row_b[xa + c].get() + k.w[3] * row_b[xb + c].get();
                        acc_row[x * 3 + c] = s;
                    }
                }
            }
        }
    }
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

/// Refocuses the whole image at `slope` (Eq. 2.4 units); equal to
/// [`refocus_reference`](super::refocus_reference) within float rounding (about `1e-6`).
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
        ViewData::U8(s) => run(lf, s.as_slice(), slope, &clipped, out),
        ViewData::F32(s) => run(lf, s.as_slice(), slope, &clipped, out),
    }
    Ok(())
}
