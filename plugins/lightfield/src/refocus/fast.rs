//! The fast shift-sum: the same result as [`refocus_reference`](super::refocus_reference) at the
//! speed of the memory bus.
//!
//! The shift of one view is constant over the image, so for view `(u, v)` every output pixel
//! reads the same 2 x 2 bilinear kernel at the same integer offset `(ox, oy)`. The image is cut
//! into bands of rows processed in parallel, and bands into tiles of columns; within a tile the
//! views are summed one after the other: the view's source block is converted to `f32` once
//! (wrapping or clamping at the edges), then accumulated with four multiply-adds per sample over
//! contiguous slices (auto-vectorised, with AVX2 + FMA when the CPU has them). A tile's
//! accumulator stays in cache while every view streams through it, so the light field is read
//! about once per refocus.

use super::reference::{Edge, check_output, check_slope, clip, horizontal_edge};
use crate::error::Result;
use crate::gaze::PixelRect;
use crate::image::RgbImage;
use crate::lightfield::{LightField, ViewData};
use rayon::prelude::*;

/// Rows per parallel task.
const BAND_ROWS: usize = 8;
/// Columns per tile: a tile's accumulator (8 x 512 RGB `f32`, 48 KiB) and its converted source
/// rows (9 x 513, 54 KiB) stay in L2 while all views stream through.
const TILE_PX: usize = 512;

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
///
/// The band is processed in tiles of [`TILE_PX`] columns. For each view, the tile's source
/// samples (one extra row and column for the 2 x 2 kernel, edges wrapped or clamped) are first
/// converted to `f32` into `scratch`, once; the kernel then runs branch-free on contiguous
/// slices. Converting once instead of at each of the four taps halves the arithmetic.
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
    scratch: &mut Vec<f32>,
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
        let mut tx0 = r.x0;
        while tx0 < r.x1 {
            let tw = TILE_PX.min(r.x1 - tx0);
            let stride = (tw + 1) * 3;
            let nrows = yb - ya + 1;
            scratch.resize(stride * nrows, 0.0);
            for k in kernels {
                let view = &views[k.layer * per_view..(k.layer + 1) * per_view];
                // Source columns tx0 + ox ..= tx0 + ox + tw, rows ya + oy ..= yb + oy.
                let cs = tx0 as i64 + k.ox;
                let contiguous = cs >= 0 && cs + (tw as i64) < width as i64;
                for (i, dst) in scratch.chunks_exact_mut(stride).enumerate() {
                    let sy = Edge::Clamp.index((ya + i) as i64 + k.oy, height);
                    let row = &view[sy * row_len..(sy + 1) * row_len];
                    if contiguous {
                        let src = &row[cs as usize * 3..cs as usize * 3 + stride];
                        for (d, s) in dst.iter_mut().zip(src) {
                            *d = s.get();
                        }
                    } else {
                        for (j, d) in dst.chunks_exact_mut(3).enumerate() {
                            let sx = edge_x.index(cs + j as i64, width) * 3;
                            d[0] = row[sx].get();
                            d[1] = row[sx + 1].get();
                            d[2] = row[sx + 2].get();
                        }
                    }
                }
                for y in ya..yb {
                    let i = y - ya;
                    let a = &scratch[i * stride..(i + 1) * stride];
                    let b = &scratch[(i + 1) * stride..(i + 2) * stride];
                    let o = (y - y_start) * row_len + tx0 * 3;
                    let n = tw * 3;
                    kernel_row::<f32, FMA>(
                        &mut band[o..o + n],
                        &a[..n],
                        &a[3..3 + n],
                        &b[..n],
                        &b[3..3 + n],
                        k.w,
                    );
                }
            }
            tx0 += tw;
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
    scratch: &mut Vec<f32>,
) {
    band::<T, true>(
        views, width, height, edge_x, kernels, rects, y_start, out, scratch,
    )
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
        .for_each_init(Vec::new, |scratch, (i, chunk)| {
            let y_start = y_min + i * BAND_ROWS;
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: the CPU supports AVX2 and FMA (checked above).
                unsafe { band_avx2::<T>(views, w, h, edge_x, &ks, rects, y_start, chunk, scratch) };
                return;
            }
            band::<T, false>(views, w, h, edge_x, &ks, rects, y_start, chunk, scratch);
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
