//! The synthesizer's fast path ([`synthesize`]): the method of [`synthesize_reference`], on
//! all cores, in `f32` where the reference uses `f64`, and in bands of target rows that stay in
//! the cache.
//!
//! 1. **Vertices**, per view, row by row in parallel: the separable ray tables and the
//!    vectorized projection of view selection's masks ([`RowProjection`], a polynomial
//!    `atan2` good to 1e-5 rad), snapped to 1/256 pixel as the reference does, in loops that
//!    vectorize; the pole vertices of a full-sphere reference as the reference makes them, in
//!    rows of their own above and below. Each row also records, per segment of [`SEGMENT`]
//!    columns, the target rows its vertices reach, so each band of target rows knows which
//!    segments of quads to draw.
//! 2. **Median triangle** per view from at most [`MEDIAN_ROWS`] evenly spaced quad rows (all of
//!    them in views up to that height, where it is the reference's exact median): the edge
//!    lengths of a view are so alike that the sampled median differs from the full one by far
//!    less than the rounding of the qualities matters.
//! 3. **Raster and blend**, band by band of [`BAND`] target rows in parallel: each band draws,
//!    view after view in the canonical order, the quads of the segments that reach it, in the
//!    reference's row-major order (so the soft depth test sees fragments in the same order),
//!    into band-sized buffers, and blends them into band-sized sums. A quad's two triangles lie
//!    on opposite sides of its diagonal, so each pixel centre in the quad's bounding box needs
//!    one diagonal test to know its triangle; a triangle's setup (stretch, quality, colours) is
//!    computed only once a pixel centre falls in it, which most triangles of a mesh as fine as
//!    the target never have. Nothing is allocated per pixel or per triangle.
//! 4. **Inpainting** with the reference's rule, rows in parallel, only at uncovered pixels.
//!
//! It equals the reference up to the vertices' `f32` rounding (a few 1/256-pixel steps, which
//! can move a pixel centre on a triangle edge to the neighbouring triangle) and the sampled
//! median; the tests hold the two to a PSNR of 50 dB and the same coverage within 0.05 % of the
//! pixels (71 to 94 dB and no pixel's coverage differs, in the tests' cases).
//!
//! [`synthesize_reference`]: super::synthesize_reference

use super::{
    Inpaint, MAX_STRETCH, SUBPIXEL, SourceView, SynthSettings, Synthesis, blend_weight,
    canonical_order, check_inputs, fill, projection_camera, quality,
};
use crate::error::Result;
use crate::image::RgbImage;
use crate::mpeg::{Camera, Projection};
use crate::select::{PointCloud, RowProjection};
use rayon::prelude::*;

/// Target rows per band of the raster pass. A band's buffers (about 60 bytes a pixel, 4 MB at
/// 2048 columns) are drawn and blended view after view while they are warm; bands of 16, 32
/// and 64 rows (and segments of 16, 32 and 64 quads) measured alike at 2048 x 2048.
pub const BAND: usize = 32;

/// Quads per segment: the unit a band's list of work is made of.
pub const SEGMENT: usize = 64;

/// The most quad rows the median triangle is measured on.
pub const MEDIAN_ROWS: usize = 128;

/// A vertex with no valid warp.
const INVALID: i32 = i32::MIN;

const S: i64 = SUBPIXEL as i64;
const HALF: i64 = S / 2;
const SHIFT: u32 = 8;

/// A warped vertex in target sub-pixels.
#[derive(Clone, Copy, Debug)]
struct V {
    x: i64,
    y: i64,
}

#[inline(always)]
fn area2(a: V, b: V, c: V) -> i64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

#[inline(always)]
fn top_left(p: V, q: V) -> bool {
    let (dx, dy) = (q.x - p.x, q.y - p.y);
    (dy == 0 && dx > 0) || dy < 0
}

/// The first pixel whose centre is at or after sub-pixel coordinate `m`.
#[inline(always)]
fn first_centre(m: i64) -> i64 {
    (m - HALF + S - 1) >> SHIFT
}

/// The last pixel whose centre is at or before sub-pixel coordinate `m`.
#[inline(always)]
fn last_centre(m: i64) -> i64 {
    (m - HALF) >> SHIFT
}

/// One view's warped mesh in the target.
#[derive(Default)]
struct Mesh {
    /// Reference size.
    w: usize,
    /// Quads per row (`w` on a 360-degree reference, whose last quad joins the seam; else
    /// `w - 1`).
    quads_x: usize,
    /// Per vertex, target sub-pixel coordinates ([`INVALID`] `x`: no vertex) and depth.
    x: Vec<i32>,
    y: Vec<i32>,
    z: Vec<f32>,
    /// Vertex rows above the image's first row (1 on a full-sphere reference: its top pole),
    /// and the image's rows.
    row0: usize,
    h: usize,
    /// The colours of the top and bottom pole vertices, if any.
    pole_colors: [Option<[f32; 3]>; 2],
    /// Per vertex row and segment, the range of the target `y` (sub-pixels) its vertices reach.
    reach: Vec<[i32; 2]>,
    /// The view's median longest edge (at least 1/256 pixel).
    median: f32,
    /// Per band, the segments (`qy * segments_per_row + qx / SEGMENT`) that reach it, in order.
    bands: Vec<Vec<u32>>,
    segments_per_row: usize,
}

impl Mesh {
    /// The vertices of triangle `t` of quad `(qx, qy)` if all three exist and its winding is
    /// positive, unwrapped across a 360-degree target's seam (as the reference does).
    fn triangle(&self, qx: usize, qy: usize, t: usize, seam: Option<i64>) -> Option<[V; 3]> {
        let w = self.w;
        let x1 = if qx + 1 == w { 0 } else { qx + 1 };
        let (a, b, c, d) = (
            qy * w + qx,
            qy * w + x1,
            (qy + 1) * w + qx,
            (qy + 1) * w + x1,
        );
        let idx = if t == 0 { [a, b, c] } else { [b, d, c] };
        let mut v = [V { x: 0, y: 0 }; 3];
        for (k, &i) in idx.iter().enumerate() {
            if self.x[i] == INVALID {
                return None;
            }
            v[k] = V {
                x: self.x[i] as i64,
                y: self.y[i] as i64,
            };
        }
        if let Some(tw) = seam {
            let min_x = v[0].x.min(v[1].x).min(v[2].x);
            let max_x = v[0].x.max(v[1].x).max(v[2].x);
            if max_x - min_x > tw / 2 {
                for p in v.iter_mut() {
                    if p.x < tw / 2 {
                        p.x += tw;
                    }
                }
            }
        }
        (area2(v[0], v[1], v[2]) > 0).then_some(v)
    }
}

/// Edge lengths in the target, as the reference's `Metric`, in `f32` with a cosine table.
struct EdgeMetric {
    /// `cos(latitude)` per 1/8 target pixel row from `-COS_MARGIN` pixels; empty for
    /// perspective targets.
    cos: Vec<f32>,
}

const COS_STEPS: i64 = 8;
const COS_MARGIN: i64 = 8;

impl EdgeMetric {
    fn of(target: &Camera) -> Self {
        let cos = match target.projection {
            Projection::Perspective { .. } => Vec::new(),
            Projection::Equirect { ver_range_deg, .. } => {
                let top = ver_range_deg[1].to_radians();
                let per_px =
                    (ver_range_deg[1] - ver_range_deg[0]).to_radians() / target.height() as f64;
                let n = (target.height() as i64 + 2 * COS_MARGIN) * COS_STEPS;
                (0..n)
                    .map(|i| {
                        let y = (i as f64 + 0.5) / COS_STEPS as f64 - COS_MARGIN as f64;
                        (top - per_px * y).cos().abs() as f32
                    })
                    .collect()
            }
        };
        Self { cos }
    }

    #[inline(always)]
    fn longest(&self, v: &[V; 3]) -> f32 {
        let inv = 1.0 / SUBPIXEL as f32;
        let len2 = |a: V, b: V| {
            let (mut dx, dy) = ((a.x - b.x) as f32 * inv, (a.y - b.y) as f32 * inv);
            if !self.cos.is_empty() {
                // The midpoint's row in 1/8 pixels: (ya + yb) / 2 / 256 * 8.
                // (An arithmetic shift is the floor division by 2 S / COS_STEPS = 64.)
                let i = (((a.y + b.y) >> 6) + COS_MARGIN * COS_STEPS)
                    .clamp(0, self.cos.len() as i64 - 1);
                dx *= self.cos[i as usize];
            }
            dx * dx + dy * dy
        };
        len2(v[0], v[1])
            .max(len2(v[1], v[2]))
            .max(len2(v[2], v[0]))
            .sqrt()
    }
}

/// `round(x)` as an integer for `|x| < 2^22`, by the float-add trick (vectorizes, unlike
/// `f32::round`): adding `1.5 * 2^23` leaves the rounded integer in the low mantissa bits.
#[inline(always)]
fn round_small(x: f32) -> i32 {
    const MAGIC: f32 = 12_582_912.0;
    ((x + MAGIC).to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32)
}

/// Steps 1 and 2 of the module docs for one view.
fn build_mesh(
    view: &SourceView<'_>,
    target: &Camera,
    metric: &EdgeMetric,
    mesh: &mut Mesh,
) -> Result<()> {
    let c = view.camera;
    let (w, h) = (c.width(), c.height());
    let (tw, th) = (target.width(), target.height());
    let (proj, offset) = projection_camera(target);
    let cloud = PointCloud::from_depth(c, view.depth, 1)?;
    let rows = RowProjection::new(&cloud, &proj);
    // Camera::project's range checks of equirectangular coordinates, on the (extended)
    // projection camera; then the reference's bound on far-away vertices (which also keeps
    // every coordinate times 256 below 2^22).
    let (check_u, check_v) = match proj.projection {
        Projection::Equirect { .. } => (!proj.is_full_360(), true),
        Projection::Perspective { .. } => (false, false),
    };
    const EPS: f32 = 1e-3;
    let (pw, ph) = (proj.width() as f32, proj.height() as f32);
    let (u_lo, u_hi) = if check_u {
        (-EPS, pw + EPS)
    } else {
        (f32::NEG_INFINITY, f32::INFINITY)
    };
    let (v_lo, v_hi) = if check_v {
        (-EPS, ph + EPS)
    } else {
        (f32::NEG_INFINITY, f32::INFINITY)
    };
    let (ox, oy) = (offset.x as f32, offset.y as f32);
    let (twf, thf) = (tw as f32, th as f32);
    let quads_x = if c.is_full_360() {
        w
    } else {
        w.saturating_sub(1)
    };
    let segments_per_row = quads_x.div_ceil(SEGMENT).max(1);
    // A full-sphere reference gets a row of pole vertices above and below (its fans), as the
    // reference's grid.
    let poles = super::poles(view);
    let row0 = usize::from(poles.is_some());
    let grid_rows = h + 2 * row0;
    // Buffers of the previous call are reused (every value is written below).
    for buf in [&mut mesh.x, &mut mesh.y] {
        buf.resize(w * grid_rows, 0);
    }
    mesh.z.resize(w * grid_rows, 0.0);
    // Per vertex row and segment, the range of its vertices' target y (sub-pixels).
    mesh.reach.clear();
    mesh.reach
        .resize(grid_rows * segments_per_row, [i32::MAX, i32::MIN]);
    let image = row0 * w..(row0 + h) * w;
    mesh.x[image.clone()]
        .par_chunks_mut(w)
        .zip(mesh.y[image.clone()].par_chunks_mut(w))
        .zip(mesh.z[image].par_chunks_mut(w))
        .zip(
            mesh.reach[row0 * segments_per_row..(row0 + h) * segments_per_row]
                .par_chunks_mut(segments_per_row),
        )
        .enumerate()
        .for_each_init(
            || (vec![0f32; w], vec![0f32; w], vec![0f32; 2 * w]),
            |(u, v, scratch), (row, (((xr, yr), zr), rr))| {
                rows.row(&cloud, row, u, v, zr, scratch);
                // Zipped slices of one length: no bounds checks, no branches (`&`, not `&&`),
                // so the loop vectorizes.
                let it = xr
                    .iter_mut()
                    .zip(yr.iter_mut())
                    .zip(u.iter().zip(v.iter()).zip(zr.iter()));
                for ((xo, yo), ((&pu, &pv), &z)) in it {
                    let (qu, qv) = (pu - ox, pv - oy);
                    let ok = (z > 0.0)
                        & (z < f32::INFINITY)
                        & (pu >= u_lo)
                        & (pu <= u_hi)
                        & (pv >= v_lo)
                        & (pv <= v_hi)
                        & (qu >= -2.0 * twf)
                        & (qu <= 3.0 * twf)
                        & (qv >= -2.0 * thf)
                        & (qv <= 3.0 * thf);
                    let (qu, qv) = if ok { (qu, qv) } else { (0.0, 0.0) };
                    let xi = round_small(qu * SUBPIXEL as f32);
                    *xo = if ok { xi } else { INVALID };
                    *yo = round_small(qv * SUBPIXEL as f32);
                }
                for (s, r) in rr.iter_mut().enumerate() {
                    // Columns s*SEGMENT ..= s*SEGMENT + SEGMENT (the quads' right corners;
                    // column 0 again after the last on a 360-degree reference).
                    let (a, b) = (s * SEGMENT, (s * SEGMENT + SEGMENT).min(quads_x));
                    let extent = |lo: [i32; 2], (&x, &y): (&i32, &i32)| {
                        let ok = x != INVALID;
                        [
                            if ok { lo[0].min(y) } else { lo[0] },
                            if ok { lo[1].max(y) } else { lo[1] },
                        ]
                    };
                    let e = xr[a..b.min(w)]
                        .iter()
                        .zip(&yr[a..b.min(w)])
                        .fold(*r, extent);
                    let last = if b == w { 0 } else { b };
                    *r = extent(e, (&xr[last], &yr[last]));
                }
            },
        );
    mesh.pole_colors = [None, None];
    if let Some(poles) = poles {
        // The pole vertices in f64, as the reference warps them.
        let (a, b) = crate::mpeg::relative_transform(c, target);
        for (k, (pole, row)) in poles.iter().zip([0, grid_rows - 1]).enumerate() {
            let v = pole.and_then(|p| super::warp_point(target, (&proj, offset), a * p.point + b));
            mesh.pole_colors[k] = pole.map(|p| p.color);
            let r = row * w..(row + 1) * w;
            match v {
                Some(v) => {
                    mesh.x[r.clone()].fill(v.x as i32);
                    mesh.y[r.clone()].fill(v.y as i32);
                    mesh.z[r].fill(v.z as f32);
                    mesh.reach[row * segments_per_row..(row + 1) * segments_per_row]
                        .fill([v.y as i32; 2]);
                }
                None => mesh.x[r].fill(INVALID),
            }
        }
    }
    let quad_rows = grid_rows.saturating_sub(1);
    mesh.w = w;
    mesh.row0 = row0;
    mesh.h = h;
    mesh.quads_x = quads_x;
    mesh.segments_per_row = segments_per_row;
    mesh.median = 1.0;
    mesh.bands.resize_with(th.div_ceil(BAND), Vec::new);
    mesh.bands.truncate(th.div_ceil(BAND));
    mesh.bands.iter_mut().for_each(Vec::clear);
    // The median longest edge over the sampled quad rows.
    let seam = target.is_full_360().then_some(tw as i64 * S);
    let step = quad_rows.div_ceil(MEDIAN_ROWS).max(1);
    let mut edges: Vec<f32> = (0..quad_rows)
        .into_par_iter()
        .filter(|qy| qy % step == 0)
        .flat_map_iter(|qy| {
            let mesh = &*mesh;
            (0..2 * quads_x).filter_map(move |k| {
                mesh.triangle(k / 2, qy, k % 2, seam)
                    .map(|v| metric.longest(&v))
            })
        })
        .collect();
    if !edges.is_empty() {
        let mid = edges.len() / 2;
        let m = *edges.select_nth_unstable_by(mid, f32::total_cmp).1;
        mesh.median = m.max(1.0 / SUBPIXEL as f32);
    }
    // The bands each segment reaches: the target rows whose centres lie in its vertices'
    // vertical range.
    for qy in 0..quad_rows {
        for s in 0..segments_per_row {
            let (a, b) = (
                mesh.reach[qy * segments_per_row + s],
                mesh.reach[(qy + 1) * segments_per_row + s],
            );
            let (lo, hi) = (a[0].min(b[0]) as i64, a[1].max(b[1]) as i64);
            if lo > hi {
                continue;
            }
            let py0 = first_centre(lo).max(0);
            let py1 = last_centre(hi).min(th as i64 - 1);
            if py0 > py1 {
                continue;
            }
            let id = (qy * segments_per_row + s) as u32;
            for band in (py0 as usize / BAND)..=(py1 as usize / BAND) {
                mesh.bands[band].push(id);
            }
        }
    }

    Ok(())
}

/// A band's buffers: one view's warp (colour, depth, quality; quality 0 is no fragment) and
/// the blend's sums.
#[derive(Debug)]
struct Band {
    color: Vec<[f32; 3]>,
    depth: Vec<f32>,
    quality: Vec<f32>,
    sum_c: Vec<[f64; 3]>,
    sum_z: Vec<f64>,
    sum_w: Vec<f64>,
}

impl Band {
    fn new(n: usize) -> Self {
        Self {
            color: vec![[0.0; 3]; n],
            depth: vec![0.0; n],
            quality: vec![0.0; n],
            sum_c: vec![[0.0; 3]; n],
            sum_z: vec![0.0; n],
            sum_w: vec![0.0; n],
        }
    }
}

/// A triangle's setup, made when a pixel centre first falls inside it.
#[derive(Clone, Copy, Default)]
struct Setup {
    inv_area: f32,
    z: [f32; 3],
    col: [[f32; 3]; 3],
    q: f32,
}

/// What is known of a quad's triangle: not yet looked at, not drawn, or set up.
const UNKNOWN: u8 = 0;
const SKIP: u8 = 1;
const READY: u8 = 2;

/// A quad's two triangles: their states and setups.
struct Tris {
    state: [u8; 2],
    setup: [Setup; 2],
}

/// One band's view of the target and one view's mesh: what a quad needs to draw itself.
struct Drawer<'a> {
    mesh: &'a Mesh,
    img: &'a [f32],
    metric: &'a EdgeMetric,
    /// Target width in pixels.
    tw: i64,
    /// The target's width in sub-pixels when it spans 360 degrees.
    seam: Option<i64>,
    r0: i64,
    r1: i64,
    cutoff: f32,
    median: f32,
}

impl Drawer<'_> {
    /// Draws the quads of the segments `segs`, in order.
    #[inline(never)]
    fn segments(&self, band: &mut Band, segs: &[u32]) {
        let m = self.mesh;
        for &s in segs {
            let s = s as usize;
            let qy = s / m.segments_per_row;
            let qx0 = (s % m.segments_per_row) * SEGMENT;
            for qx in qx0..(qx0 + SEGMENT).min(m.quads_x) {
                self.quad(band, qx, qy);
            }
        }
    }

    /// Draws quad `(qx, qy)`: both triangles, as the reference draws them.
    #[inline(always)]
    fn quad(&self, band: &mut Band, qx: usize, qy: usize) {
        let m = self.mesh;
        let w = m.w;
        let x1 = if qx + 1 == w { 0 } else { qx + 1 };
        let idx = [
            qy * w + qx,
            qy * w + x1,
            (qy + 1) * w + qx,
            (qy + 1) * w + x1,
        ];
        let (xa, xb, xc, xd) = (m.x[idx[0]], m.x[idx[1]], m.x[idx[2]], m.x[idx[3]]);
        let (va, vd) = (xa != INVALID, xd != INVALID);
        // Triangle (a, b, c) needs a, b, c; (b, d, c) needs b, d, c.
        if xb == INVALID || xc == INVALID || !(va || vd) {
            return;
        }
        let (yb, yc) = (m.y[idx[1]] as i64, m.y[idx[2]] as i64);
        // A missing corner takes b's place: the bounds stay the other triangle's.
        let (xa, ya) = if va {
            (xa as i64, m.y[idx[0]] as i64)
        } else {
            (xb as i64, yb)
        };
        let (xd, yd) = if vd {
            (xd as i64, m.y[idx[3]] as i64)
        } else {
            (xb as i64, yb)
        };
        let min_y = ya.min(yb).min(yc).min(yd);
        let max_y = ya.max(yb).max(yc).max(yd);
        let y0 = first_centre(min_y).max(self.r0);
        let y1 = last_centre(max_y).min(self.r1 - 1);
        if y0 > y1 {
            return;
        }
        let mut v = [
            V { x: xa, y: ya },
            V {
                x: xb as i64,
                y: yb,
            },
            V {
                x: xc as i64,
                y: yc,
            },
            V { x: xd, y: yd },
        ];
        let mut seamed = false;
        if let Some(tws) = self.seam {
            let min_x = v[0].x.min(v[1].x).min(v[2].x).min(v[3].x);
            let max_x = v[0].x.max(v[1].x).max(v[2].x).max(v[3].x);
            if max_x - min_x > tws / 2 {
                for p in v.iter_mut() {
                    if p.x < tws / 2 {
                        p.x += tws;
                    }
                }
                seamed = true;
            }
        }
        let mut tris = Tris {
            state: [
                if va { UNKNOWN } else { SKIP },
                if vd { UNKNOWN } else { SKIP },
            ],
            setup: [Setup::default(); 2],
        };
        self.draw(band, &v, &idx, &mut tris, (y0, y1), 0);
        if seamed {
            self.draw(band, &v, &idx, &mut tris, (y0, y1), -self.tw * S);
        }
    }

    /// Draws the quad's pixel centres shifted by `dx` sub-pixels.
    #[inline(always)]
    fn draw(
        &self,
        band: &mut Band,
        v: &[V; 4],
        idx: &[usize; 4],
        tris: &mut Tris,
        (y0, y1): (i64, i64),
        dx: i64,
    ) {
        let min_x = v[0].x.min(v[1].x).min(v[2].x).min(v[3].x) + dx;
        let max_x = v[0].x.max(v[1].x).max(v[2].x).max(v[3].x) + dx;
        let x0 = first_centre(min_x).max(0);
        let x1 = last_centre(max_x).min(self.tw - 1);
        if x0 > x1 {
            return;
        }
        let shift = |p: V| V {
            x: p.x + dx,
            y: p.y,
        };
        let (a, b, c, d) = (shift(v[0]), shift(v[1]), shift(v[2]), shift(v[3]));
        // The triangles' edges in the order of their vertices' opposite corners:
        // t0 = (a, b, c): (b, c), (c, a), (a, b); t1 = (b, d, c): (d, c), (c, b), (b, d).
        let diag_t0 = top_left(b, c);
        let bias = |p: V, q: V| if top_left(p, q) { 0i64 } else { -1 };
        let biases = [
            [bias(b, c), bias(c, a), bias(a, b)],
            [bias(d, c), bias(c, b), bias(b, d)],
        ];
        for py in y0..=y1 {
            let p_y = py * S + HALF;
            let row = ((py - self.r0) * self.tw) as usize;
            for px in x0..=x1 {
                let p = V {
                    x: px * S + HALF,
                    y: p_y,
                };
                let e_diag = area2(b, c, p);
                // Which side of the diagonal (on it: the triangle the fill rule gives it to).
                let t = usize::from(!(e_diag > 0 || (e_diag == 0 && diag_t0)));
                let e = if t == 0 {
                    [e_diag, area2(c, a, p), area2(a, b, p)]
                } else {
                    [area2(d, c, p), -e_diag, area2(b, d, p)]
                };
                let bs = &biases[t];
                if (e[0] + bs[0]) | (e[1] + bs[1]) | (e[2] + bs[2]) < 0 {
                    continue;
                }
                match tris.state[t] {
                    SKIP => continue,
                    READY => {}
                    _ => {
                        let pts = if t == 0 { [a, b, c] } else { [b, d, c] };
                        if self.setup(pts, idx, t, &mut tris.setup[t]) {
                            tris.state[t] = READY;
                        } else {
                            tris.state[t] = SKIP;
                            continue;
                        }
                    }
                }
                let s = &tris.setup[t];
                let (l0, l1, l2) = (
                    e[0] as f32 * s.inv_area,
                    e[1] as f32 * s.inv_area,
                    e[2] as f32 * s.inv_area,
                );
                let z = l0 * s.z[0] + l1 * s.z[1] + l2 * s.z[2];
                let i = row + px as usize;
                let (z_old, q_old) = (band.depth[i], band.quality[i]);
                if q_old > 0.0 {
                    let r = z / z_old;
                    if r * r * r * q_old >= s.q {
                        continue;
                    }
                }
                let col = &s.col;
                band.color[i] = [
                    l0 * col[0][0] + l1 * col[1][0] + l2 * col[2][0],
                    l0 * col[0][1] + l1 * col[1][1] + l2 * col[2][1],
                    l0 * col[0][2] + l1 * col[1][2] + l2 * col[2][2],
                ];
                band.depth[i] = z;
                band.quality[i] = s.q;
            }
        }
    }

    /// Triangle `t`'s setup into `out`; `false` if it is not drawn (flipped, or stretched
    /// beyond [`MAX_STRETCH`] medians).
    #[inline(always)]
    fn setup(&self, pts: [V; 3], idx: &[usize; 4], t: usize, out: &mut Setup) -> bool {
        let area = area2(pts[0], pts[1], pts[2]);
        if area <= 0 {
            return false;
        }
        // Shifted, unwrapped coordinates give the same lengths.
        let st = self.metric.longest(&pts);
        if st.is_nan() || st > self.cutoff {
            return false;
        }
        let (i0, i1, i2) = if t == 0 {
            (idx[0], idx[1], idx[2])
        } else {
            (idx[1], idx[3], idx[2])
        };
        let (img, m) = (self.img, self.mesh);
        // Grid index to colour: the pole rows' colours, else the image's pixel.
        let (first, end) = (m.row0 * m.w, (m.row0 + m.h) * m.w);
        let px = |i: usize| {
            if i < first {
                m.pole_colors[0].unwrap_or_default()
            } else if i >= end {
                m.pole_colors[1].unwrap_or_default()
            } else {
                let j = i - first;
                [img[3 * j], img[3 * j + 1], img[3 * j + 2]]
            }
        };
        let z = &self.mesh.z;
        out.inv_area = 1.0 / area as f32;
        out.z = [z[i0], z[i1], z[i2]];
        out.col = [px(i0), px(i1), px(i2)];
        out.q = quality(st as f64, self.median as f64) as f32;
        true
    }
}

/// The fast synthesizer with its buffers: a frame loop that keeps one and calls
/// [`Synthesizer::synthesize_into`] allocates nothing after the first frame of a size (fresh
/// buffers of this size cost tens of milliseconds of page faults).
#[derive(Default)]
pub struct Synthesizer {
    meshes: Vec<Mesh>,
    /// Band buffers, lent to the raster pass's tasks and returned (fresh multi-megabyte
    /// buffers per task cost more in page faults than the drawing).
    bands: std::sync::Mutex<Vec<Band>>,
    timings: SynthTimings,
}

/// A band buffer lent from a pool, returned to it when dropped.
struct Lease<'a> {
    band: Option<Band>,
    pool: &'a std::sync::Mutex<Vec<Band>>,
}

impl Lease<'_> {
    fn band(&mut self) -> &mut Band {
        self.band.as_mut().expect("held until dropped")
    }
}

impl Drop for Lease<'_> {
    fn drop(&mut self) {
        if let (Some(b), Ok(mut pool)) = (self.band.take(), self.pool.lock()) {
            pool.push(b);
        }
    }
}

/// Where the last [`Synthesizer::synthesize_into`] spent its time, in milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SynthTimings {
    /// Vertices, median triangles and band lists of every view (steps 1-2).
    pub mesh_ms: f64,
    /// Rasterizing and blending (step 3).
    pub raster_ms: f64,
    /// Inpainting (step 4).
    pub inpaint_ms: f64,
}

impl Synthesizer {
    /// A synthesizer with no buffers yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The stage times of the last successful call.
    pub fn timings(&self) -> SynthTimings {
        self.timings
    }

    /// Synthesizes the view of `target` from `views` into `out` (resized to the target): the
    /// fast path of [`synthesize_reference`] (see this module's docs), on rayon's threads.
    /// Same errors; `out` is unchanged on error.
    ///
    /// [`synthesize_reference`]: super::synthesize_reference
    pub fn synthesize_into(
        &mut self,
        views: &[SourceView<'_>],
        target: &Camera,
        settings: &SynthSettings,
        out: &mut Synthesis,
    ) -> Result<()> {
        check_inputs(views, target, settings)?;
        let (tw, th) = (target.width(), target.height());
        let metric = EdgeMetric::of(target);
        let order = canonical_order(views);
        let ms = |t: std::time::Instant| t.elapsed().as_secs_f64() * 1e3;
        let t = std::time::Instant::now();
        self.meshes
            .resize_with(views.len().max(self.meshes.len()), Mesh::default);
        for (mesh, &i) in self.meshes.iter_mut().zip(&order) {
            build_mesh(&views[i], target, &metric, mesh)?;
        }
        let mesh_ms = ms(t);
        let t = std::time::Instant::now();
        let meshes = &self.meshes[..views.len()];
        let pool = &self.bands;
        let f = settings.blending_factor;
        let seam = target.is_full_360().then_some(tw as i64 * S);
        let n = tw * th;
        let Synthesis {
            color,
            depth,
            covered,
        } = out;
        color.width = tw;
        color.height = th;
        color.data.resize(3 * n, 0.0);
        depth.resize(n, 0.0);
        covered.resize(n, false);
        color
            .data
            .par_chunks_mut(BAND * tw * 3)
            .zip(depth.par_chunks_mut(BAND * tw))
            .zip(covered.par_chunks_mut(BAND * tw))
            .enumerate()
            .for_each_init(
                || {
                    let band = pool
                        .lock()
                        .ok()
                        .and_then(|mut p| p.pop())
                        .filter(|b| b.depth.len() == BAND * tw)
                        .unwrap_or_else(|| Band::new(BAND * tw));
                    Lease {
                        band: Some(band),
                        pool,
                    }
                },
                |lease, (b, ((out_c, out_z), out_cov))| {
                    let band = lease.band();
                    let m = out_z.len();
                    let (r0, r1) = ((b * BAND) as i64, (b * BAND + m / tw) as i64);
                    band.sum_c[..m].fill([0.0; 3]);
                    band.sum_z[..m].fill(0.0);
                    band.sum_w[..m].fill(0.0);
                    for (mesh, &vi) in meshes.iter().zip(&order) {
                        let segs = &mesh.bands[b];
                        if segs.is_empty() {
                            continue;
                        }
                        band.quality[..m].fill(0.0);
                        let drawer = Drawer {
                            mesh,
                            img: &views[vi].color.data,
                            metric: &metric,
                            tw: tw as i64,
                            seam,
                            r0,
                            r1,
                            cutoff: MAX_STRETCH as f32 * mesh.median,
                            median: mesh.median,
                        };
                        drawer.segments(band, segs);
                        for p in 0..m {
                            let q = band.quality[p];
                            if q > 0.0 {
                                let z = band.depth[p];
                                let wgt = blend_weight(q as f64, z as f64, f);
                                let c = band.color[p];
                                let sc = &mut band.sum_c[p];
                                for k in 0..3 {
                                    sc[k] += wgt * c[k] as f64;
                                }
                                band.sum_z[p] += wgt * z as f64;
                                band.sum_w[p] += wgt;
                            }
                        }
                    }
                    for p in 0..m {
                        let sw = band.sum_w[p];
                        let covered = sw > 0.0;
                        out_cov[p] = covered;
                        if covered {
                            let c = band.sum_c[p];
                            out_c[3 * p..3 * p + 3].copy_from_slice(&c.map(|s| (s / sw) as f32));
                            out_z[p] = (band.sum_z[p] / sw) as f32;
                        } else {
                            out_c[3 * p..3 * p + 3].fill(0.0);
                            out_z[p] = f32::INFINITY;
                        }
                    }
                },
            );
        let raster_ms = ms(t);
        let t = std::time::Instant::now();
        inpaint(
            color,
            depth,
            covered,
            target.is_full_360(),
            settings.inpaint,
        );
        self.timings = SynthTimings {
            mesh_ms,
            raster_ms,
            inpaint_ms: ms(t),
        };
        Ok(())
    }
}

/// Synthesizes the view of `target` from `views`: the fast path of [`synthesize_reference`]
/// (see this module's docs) with fresh buffers ([`Synthesizer`] keeps them between frames).
/// Same errors.
///
/// [`synthesize_reference`]: super::synthesize_reference
pub fn synthesize(
    views: &[SourceView<'_>],
    target: &Camera,
    settings: &SynthSettings,
) -> Result<Synthesis> {
    let mut out = Synthesis::default();
    Synthesizer::new().synthesize_into(views, target, settings, &mut out)?;
    Ok(out)
}

/// The reference's inpainting (step 5 of the synthesizer's docs) computed only where it is
/// needed: the nearest covered pixels above and below come from two column sweeps (one per
/// thread), left and right from a sweep of each row; the fills are gathered, rows in parallel,
/// and then written.
fn inpaint(color: &mut RgbImage, depth: &mut [f32], covered: &[bool], wrap: bool, how: Inpaint) {
    if how == Inpaint::None || !covered.contains(&true) || !covered.contains(&false) {
        return;
    }
    let (w, h) = (color.width, color.height);
    const NONE: u32 = u32::MAX;
    // Per pixel, the row of the nearest covered pixel above (below) in its column.
    let sweep = |down: bool| {
        let mut out = vec![NONE; w * h];
        let mut last = vec![NONE; w];
        for step in 0..h {
            let y = if down { h - 1 - step } else { step };
            let row = y * w;
            for x in 0..w {
                if covered[row + x] {
                    last[x] = y as u32;
                } else {
                    out[row + x] = last[x];
                }
            }
        }
        out
    };
    let (up, down) = rayon::join(|| sweep(false), || sweep(true));
    let (src_c, src_z) = (&*color, &*depth);
    let fills: Vec<(usize, [f32; 3], f32)> = (0..h)
        .into_par_iter()
        .flat_map_iter(|y| {
            let row = &covered[y * w..(y + 1) * w];
            let mut fills = Vec::new();
            if row.contains(&false) {
                fill_row(y, w, row, wrap, how, &up, &down, src_c, src_z, &mut fills);
            }
            fills
        })
        .collect();
    for (p, c, z) in fills {
        color.data[3 * p..3 * p + 3].copy_from_slice(&c);
        depth[p] = z;
    }
}

/// The fills of row `y`'s uncovered pixels.
#[allow(clippy::too_many_arguments)]
fn fill_row(
    y: usize,
    w: usize,
    row: &[bool],
    wrap: bool,
    how: Inpaint,
    up: &[u32],
    down: &[u32],
    color: &RgbImage,
    depth: &[f32],
    fills: &mut Vec<(usize, [f32; 3], f32)>,
) {
    let wi = w as i64;
    let first = row.iter().position(|&c| c).map(|x| x as i64);
    let last = row.iter().rposition(|&c| c).map(|x| x as i64);
    // Nearest covered column to the right of each pixel (a column past the row's end when it
    // wraps), from a backward sweep.
    let mut right = vec![None; w];
    let mut next = if wrap { first.map(|f| f + wi) } else { None };
    for x in (0..w).rev() {
        if row[x] {
            next = Some(x as i64);
        } else {
            right[x] = next;
        }
    }
    let mut prev = if wrap { last.map(|l| l - wi) } else { None };
    for x in 0..w {
        if row[x] {
            prev = Some(x as i64);
            continue;
        }
        let p = y * w + x;
        let xi = x as i64;
        let vert = |r: u32| {
            (r != u32::MAX).then(|| {
                (
                    r as usize * w + x,
                    (r as i64 - y as i64).unsigned_abs() as u32,
                )
            })
        };
        let cand: [Option<(usize, u32)>; 4] = [
            prev.map(|l| (y * w + l.rem_euclid(wi) as usize, (xi - l) as u32)),
            right[x].map(|r| (y * w + r.rem_euclid(wi) as usize, (r - xi) as u32)),
            vert(up[p]),
            vert(down[p]),
        ];
        if let Some((c, z)) = fill(&cand, how, color, depth) {
            fills.push((p, c, z));
        }
    }
}
