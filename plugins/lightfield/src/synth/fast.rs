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
//!    less than the rounding of the qualities matters. The triangles' longest edges are
//!    measured in lanes too (the few across a 360-degree target's seam or over 128 pixels
//!    as the reference measures them), into a buffer the mesh keeps.
//! 3. **Raster and blend**, band by band of [`BAND`] target rows in parallel: each band draws,
//!    view after view in the canonical order, the segments of quads that reach it, into
//!    band-sized buffers, and blends them into band-sized sums. A segment's [`SEGMENT`] quads
//!    are prepared in lanes, in loops without branches that vectorize (compiled for AVX-512
//!    or AVX2 where the CPU has it, [`Lanes`]): the quads' corners and bounds; for each quad
//!    whose box holds one or two pixel centres (nine quads in ten when the mesh is about as
//!    fine as the target, and their edge functions then fit `i32`), both triangles' setups
//!    (stretch, quality, area) and, per candidate centre, the inside test with the fill rule
//!    and the interpolated depth and colour. A quad's two triangles lie on opposite sides of its
//!    diagonal, so a centre needs one diagonal test to know its triangle. Scalar code then
//!    only walks the quads in the reference's row-major order (so the soft depth test sees
//!    fragments in the same order) and writes their fragments; the few larger quads (and those
//!    across a 360-degree target's seam) take the general path, which sets a triangle up only
//!    once a pixel centre falls in it, and tests only the centres in the box of the triangles
//!    the lanes found not stretched past the cutoff (a quad with neither is skipped). The
//!    next segment's rows are fetched into the cache while one is drawn. Nothing is allocated
//!    per pixel or per triangle.
//! 4. **Inpainting** with the reference's rule, rows in parallel, only at uncovered pixels.
//!
//! It equals the reference up to the vertices' `f32` rounding (a few 1/256-pixel steps, which
//! can move a pixel centre on a triangle edge to the neighbouring triangle), the triangle
//! qualities' `f32` rounding and the sampled median; the AVX-512, AVX2 and plain builds of
//! the loops give identical results; the tests hold the fast path and the reference to a PSNR
//! of 50 dB and the same coverage within 0.05 % of the pixels (71 to 94 dB and no pixel's
//! coverage differs, in the tests' cases).
//!
//! [`synthesize_reference`]: super::synthesize_reference

use super::method::{
    BlendWeight, MAX_STRETCH, SUBPIXEL, canonical_order, check_inputs, fill, pow_whole,
    projection_camera, quality, quality_f32,
};
use super::{Inpaint, SourceView, SynthSettings, Synthesis};
use crate::error::Result;
use crate::image::RgbImage;
use crate::mpeg::{Camera, Projection};
use crate::select::RowProjection;
use rayon::prelude::*;

/// Target rows per band of the raster pass. A band's buffers (40 bytes a pixel with `f32`
/// sums, 5 MB at 2048 columns; 60 with `f64` sums) are drawn and blended view after view
/// while they are warm in the last-level cache. A segment that reaches several bands is
/// prepared in each, so fewer, taller bands win, up to a point: at 2048 x 2048 from 4 views
/// the raster took about 1.7x as long with bands of 8 rows as with 64, 1.15x with 32 and
/// 1.03-1.13x with 128 (and 1.08x with segments of 32 quads instead of 64).
pub const BAND: usize = 64;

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
    /// The smallest and largest depth of its vertices (metres; empty: none).
    z_range: [f32; 2],
    /// Per image row, the same.
    row_z_range: Vec<[f32; 2]>,
    /// The view's median longest edge (at least 1/256 pixel).
    median: f32,
    /// Per band, the segments (`qy * segments_per_row + qx / SEGMENT`) that reach it, in order.
    bands: Vec<Vec<u32>>,
    /// The longest edges of the triangles the median is taken of (a buffer kept between
    /// frames).
    edges: Vec<f32>,
    segments_per_row: usize,
}

impl Mesh {
    /// The colour of grid vertex `i` if it lies on a pole row (the pole's colour; black for a
    /// pole without one), `None` on the image's rows.
    #[inline(always)]
    fn pole_color(&self, i: usize) -> Option<[f32; 3]> {
        let (first, end) = (self.row0 * self.w, (self.row0 + self.h) * self.w);
        if i < first {
            Some(self.pole_colors[0].unwrap_or_default())
        } else if i >= end {
            Some(self.pole_colors[1].unwrap_or_default())
        } else {
            None
        }
    }

    /// The image pixel of grid vertex `i` on one of the image's rows.
    #[inline(always)]
    fn pixel(&self, i: usize) -> usize {
        i - self.row0 * self.w
    }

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

/// [`EdgeMetric::longest`]'s squared length of the edge `(px, py)`-`(qx, qy)` (sub-pixels) in
/// target pixels, with its cosine `cos` (1 on perspective targets), in `i32` for the lanes
/// (wrapping: the lanes of missing vertices are not used).
#[inline(always)]
fn len2(px: i32, py: i32, qx: i32, qy: i32, cos: f32) -> f32 {
    let inv = 1.0 / S as f32;
    let (dx, dy) = (
        px.wrapping_sub(qx) as f32 * inv * cos,
        py.wrapping_sub(qy) as f32 * inv,
    );
    dx * dx + dy * dy
}

/// [`EdgeMetric::longest`]'s cosine index of the edge between rows `ya` and `yb` (sub-pixels),
/// in `i32` for the lanes (wrapping: the lanes of missing vertices are not used), within
/// `0..=top`.
#[inline(always)]
fn cos_index(ya: i32, yb: i32, top: i32) -> i32 {
    ((ya.wrapping_add(yb) >> 6) + (COS_MARGIN * COS_STEPS) as i32).clamp(0, top)
}

/// The cosine indices ([`cos_index`]) of a quad's edges ab, bc, ca, dc and bd, from its
/// corners' rows `y` (a, b, c, d).
#[inline(always)]
fn edge_cos_at([ya, yb, yc, yd]: [i32; 4], top: i32) -> [i32; 5] {
    let at = |p: i32, q: i32| cos_index(p, q, top);
    [at(ya, yb), at(yb, yc), at(yc, ya), at(yd, yc), at(yb, yd)]
}

/// A quad's shape from its corners `x`, `y` (a, b, c, d) and its edges' cosines `cos`: the
/// squared lengths ([`len2`]) of its edges ab, bc, ca, dc and bd, and the doubled areas
/// ([`area2_i32`]) of its triangles abc and bdc.
#[inline(always)]
fn quad_shape(
    [xa, xb, xc, xd]: [i32; 4],
    [ya, yb, yc, yd]: [i32; 4],
    cos: [f32; 5],
) -> ([f32; 5], [i32; 2]) {
    (
        [
            len2(xa, ya, xb, yb, cos[0]),
            len2(xb, yb, xc, yc, cos[1]),
            len2(xc, yc, xa, ya, cos[2]),
            len2(xd, yd, xc, yc, cos[3]),
            len2(xb, yb, xd, yd, cos[4]),
        ],
        [
            area2_i32(xa, ya, xb, yb, xc, yc),
            area2_i32(xb, yb, xd, yd, xc, yc),
        ],
    )
}

/// `round(x)` as an integer for `|x| < 2^22`, by the float-add trick (vectorizes, unlike
/// `f32::round`): adding `1.5 * 2^23` leaves the rounded integer in the low mantissa bits.
#[inline(always)]
fn round_small(x: f32) -> i32 {
    const MAGIC: f32 = 12_582_912.0;
    ((x + MAGIC).to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32)
}

/// The smallest and largest depth `z` of the valid vertices (`x` not [`INVALID`]; their
/// depths are positive), for the blend's precision; `[inf, -inf]` for none. Over the depths'
/// bits (positive floats order as integers): a reduction that vectorizes (one over `f32::min`
/// does not), compiled for AVX2 where `cpu` says the CPU has it (`i32` min and max are
/// SSE4.1).
fn depth_range(cpu: Option<crate::simd::Avx2>, x: &[i32], z: &[f32]) -> [f32; 2] {
    #[inline(always)]
    fn lanes(x: &[i32], z: &[f32]) -> [f32; 2] {
        let (mut lo, mut hi) = (i32::MAX, i32::MIN);
        for (&x, &z) in x.iter().zip(z) {
            let (ok, bits) = (x != INVALID, z.to_bits() as i32);
            lo = lo.min(if ok { bits } else { i32::MAX });
            hi = hi.max(if ok { bits } else { i32::MIN });
        }
        if lo <= hi {
            [f32::from_bits(lo as u32), f32::from_bits(hi as u32)]
        } else {
            [f32::INFINITY, f32::NEG_INFINITY]
        }
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(_cpu) = cpu {
        #[target_feature(enable = "avx2")]
        fn run(x: &[i32], z: &[f32]) -> [f32; 2] {
            lanes(x, z)
        }
        // SAFETY: the token exists only where the CPU has AVX2.
        return unsafe { run(x, z) };
    }
    let _ = cpu;
    lanes(x, z)
}

/// Per segment of a vertex row (its vertices `x`, `y`), the range of the target `y`
/// (sub-pixels) of its valid vertices: columns `s SEGMENT ..= s SEGMENT + SEGMENT`, the
/// quads' corners (column 0 again after the last quad of a 360-degree reference's row);
/// `[i32::MAX, i32::MIN]` for none. Reductions that vectorize, compiled for AVX2 where `cpu`
/// says the CPU has it.
fn row_reach(
    cpu: Option<crate::simd::Avx2>,
    (x, y): (&[i32], &[i32]),
    quads_x: usize,
    out: &mut [[i32; 2]],
) {
    #[inline(always)]
    fn extent(x: &[i32], y: &[i32], mut r: [i32; 2]) -> [i32; 2] {
        for (&x, &y) in x.iter().zip(y) {
            let ok = x != INVALID;
            r[0] = r[0].min(if ok { y } else { i32::MAX });
            r[1] = r[1].max(if ok { y } else { i32::MIN });
        }
        r
    }
    #[inline(always)]
    fn lanes((x, y): (&[i32], &[i32]), quads_x: usize, out: &mut [[i32; 2]]) {
        let w = x.len();
        for (s, r) in out.iter_mut().enumerate() {
            let (a, b) = (s * SEGMENT, (s * SEGMENT + SEGMENT).min(quads_x));
            let (xs, ys) = (&x[a..b.min(w)], &y[a..b.min(w)]);
            let e = extent(xs, ys, [i32::MAX, i32::MIN]);
            let last = if b == w { 0 } else { b };
            *r = extent(&x[last..=last], &y[last..=last], e);
        }
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(_cpu) = cpu {
        #[target_feature(enable = "avx2")]
        fn run(xy: (&[i32], &[i32]), quads_x: usize, out: &mut [[i32; 2]]) {
            lanes(xy, quads_x, out)
        }
        // SAFETY: the token exists only where the CPU has AVX2.
        return unsafe { run((x, y), quads_x, out) };
    }
    let _ = cpu;
    lanes((x, y), quads_x, out)
}

/// How a row of projected vertices becomes target sub-pixels: the projection camera's
/// coordinate bounds `u` and `v`, the target's `offset` in it, and the target's `size`
/// (pixels), within two sizes of which a vertex stays (the reference's bound).
struct Snap {
    u: (f32, f32),
    v: (f32, f32),
    offset: (f32, f32),
    size: (f32, f32),
}

impl Snap {
    /// The sub-pixel coordinates `x`, `y` of a row's projected coordinates `u`, `v` and depths
    /// `z` ([`INVALID`] `x`: no vertex), compiled for AVX2 where the CPU has it.
    #[inline(always)]
    fn row(
        &self,
        cpu: Option<crate::simd::Avx2>,
        uvz: (&[f32], &[f32], &[f32]),
        xy: (&mut [i32], &mut [i32]),
    ) {
        #[cfg(target_arch = "x86_64")]
        if let Some(_cpu) = cpu {
            #[target_feature(enable = "avx2")]
            fn run(s: &Snap, uvz: (&[f32], &[f32], &[f32]), xy: (&mut [i32], &mut [i32])) {
                s.row_lanes(uvz, xy);
            }
            // SAFETY: the token exists only where the CPU has AVX2.
            return unsafe { run(self, uvz, xy) };
        }
        let _ = cpu;
        self.row_lanes(uvz, xy);
    }

    #[inline(always)]
    fn row_lanes(&self, (u, v, z): (&[f32], &[f32], &[f32]), (xr, yr): (&mut [i32], &mut [i32])) {
        let ((u_lo, u_hi), (v_lo, v_hi)) = (self.u, self.v);
        let ((ox, oy), (twf, thf)) = (self.offset, self.size);
        // Zipped slices of one length: no bounds checks, no branches (`&`, not `&&`), so the
        // loop vectorizes.
        let it = xr
            .iter_mut()
            .zip(yr.iter_mut())
            .zip(u.iter().zip(v.iter()).zip(z.iter()));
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
    }
}

/// Steps 1 and 2 of the module docs for one view.
fn build_mesh(
    view: &SourceView<'_>,
    target: &Camera,
    metric: &EdgeMetric,
    cpu: Option<crate::simd::Avx2>,
    mesh: &mut Mesh,
) {
    let c = view.camera;
    let (w, h) = (c.width(), c.height());
    let (tw, th) = (target.width(), target.height());
    let (proj, offset) = projection_camera(target);
    let rows = RowProjection::new(c, &proj);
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
    let snap = Snap {
        u: (u_lo, u_hi),
        v: (v_lo, v_hi),
        offset: (offset.x as f32, offset.y as f32),
        size: (tw as f32, th as f32),
    };
    let quads_x = if c.is_full_360() {
        w
    } else {
        w.saturating_sub(1)
    };
    let segments_per_row = quads_x.div_ceil(SEGMENT).max(1);
    // A full-sphere reference gets a row of pole vertices above and below (its fans), as the
    // reference's grid.
    let poles = super::method::poles(view);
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
    mesh.row_z_range.resize(h, [0.0; 2]);
    mesh.x[image.clone()]
        .par_chunks_mut(w)
        .zip(mesh.y[image.clone()].par_chunks_mut(w))
        .zip(mesh.z[image].par_chunks_mut(w))
        .zip(
            mesh.reach[row0 * segments_per_row..(row0 + h) * segments_per_row]
                .par_chunks_mut(segments_per_row),
        )
        .zip(mesh.row_z_range.par_iter_mut())
        .enumerate()
        .for_each_init(
            || (vec![0f32; w], vec![0f32; w], vec![0f32; 3 * w]),
            |(u, v, scratch), (row, ((((xr, yr), zr), rr), z_range))| {
                rows.row(&view.depth[row * w..(row + 1) * w], row, u, v, zr, scratch);
                snap.row(cpu, (u, v, zr), (xr, yr));
                *z_range = depth_range(cpu, xr, zr);
                row_reach(cpu, (xr, yr), quads_x, rr);
            },
        );
    mesh.z_range = mesh
        .row_z_range
        .iter()
        .fold([f32::INFINITY, f32::NEG_INFINITY], |r, z| {
            [r[0].min(z[0]), r[1].max(z[1])]
        });
    mesh.pole_colors = [None, None];
    if let Some(poles) = poles {
        // The pole vertices in f64, as the reference warps them.
        let (a, b) = crate::mpeg::relative_transform(c, target);
        for (k, (pole, row)) in poles.iter().zip([0, grid_rows - 1]).enumerate() {
            let v = pole
                .and_then(|p| super::method::warp_point(target, (&proj, offset), a * p.point + b));
            mesh.pole_colors[k] = pole.map(|p| p.color);
            let r = row * w..(row + 1) * w;
            match v {
                Some(v) => {
                    mesh.x[r.clone()].fill(v.x as i32);
                    mesh.y[r.clone()].fill(v.y as i32);
                    mesh.z[r].fill(v.z as f32);
                    let z = v.z as f32;
                    mesh.z_range = [mesh.z_range[0].min(z), mesh.z_range[1].max(z)];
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
    // The median longest edge over the sampled quad rows: each row's edges in a slot of its
    // own of the kept buffer (+inf where a triangle is not drawn, which ranks after every
    // edge, so the rank of the median among the drawn edges is unchanged).
    let seam = target.is_full_360().then_some(tw as i64 * S);
    let step = quad_rows.div_ceil(MEDIAN_ROWS).max(1);
    let per_row = 2 * quads_x;
    let mut edges = std::mem::take(&mut mesh.edges);
    edges.resize(quad_rows.div_ceil(step) * per_row, f32::INFINITY);
    let grid = &*mesh;
    edges
        .par_chunks_mut(per_row.max(1))
        .enumerate()
        .for_each(|(j, out)| row_edges(cpu, grid, metric, (j * step, seam), out));
    let drawn = edges.iter().filter(|e| e.is_finite()).count();
    if drawn > 0 {
        let m = *edges.select_nth_unstable_by(drawn / 2, f32::total_cmp).1;
        mesh.median = m.max(1.0 / SUBPIXEL as f32);
    }
    mesh.edges = edges;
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
}

/// The longest edge ([`EdgeMetric::longest`]) of both triangles of each quad of row `qy` into
/// `out` (quad `qx`'s at `2 qx` and `2 qx + 1`), `+inf` for a triangle [`Mesh::triangle`]
/// does not give: in lanes where the quad's triangles are not across a 360-degree target's
/// seam and its `i32` areas are exact, else as the reference measures them.
fn row_edges(
    cpu: Option<crate::simd::Avx2>,
    m: &Mesh,
    metric: &EdgeMetric,
    (qy, seam): (usize, Option<i64>),
    out: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    if let Some(cpu) = cpu {
        return avx2::row_edges(cpu, m, metric, (qy, seam), out);
    }
    let _ = cpu;
    row_edges_lanes(m, metric, (qy, seam), out);
}

/// [`row_edges`] in loops over lanes that vectorize.
#[inline(always)]
fn row_edges_lanes(
    m: &Mesh,
    metric: &EdgeMetric,
    (qy, seam): (usize, Option<i64>),
    out: &mut [f32],
) {
    let w = m.w;
    let half_seam = seam.map_or(i32::MAX, |s| (s / 2) as i32);
    let top_cos = (metric.cos.len() as i32 - 1).max(0);
    let mut x = [[INVALID; SEGMENT + 1]; 2];
    let mut y = [[0i32; SEGMENT + 1]; 2];
    let mut at = [[0i32; SEGMENT]; 5];
    let mut cos = Cosines::default();
    let mut e = [[f32::INFINITY; SEGMENT]; 2];
    let mut exact = [[true; SEGMENT]; 2];
    for qx0 in (0..m.quads_x).step_by(SEGMENT) {
        let n = SEGMENT.min(m.quads_x - qx0);
        for (r, row) in [qy, qy + 1].into_iter().enumerate() {
            let at = corners(w, row, qx0, n);
            copy_corners(&mut x[r], &m.x, &at);
            copy_corners(&mut y[r], &m.y, &at);
            x[r][n + 1..].fill(INVALID);
        }
        let [tx, bx] = &x;
        let [ty, by] = &y;
        for k in 0..SEGMENT {
            let e = edge_cos_at([ty[k], ty[k + 1], by[k], by[k + 1]], top_cos);
            for (at, e) in at.iter_mut().zip(e) {
                at[k] = e;
            }
        }
        if !metric.cos.is_empty() {
            cosines(&metric.cos, &at, &mut cos);
        }
        let c = &cos.0;
        // Whether a triangle's `i32` area is exact and its corners' lengths are its own (not
        // across the seam): its corners within 2^15 sub-pixels and half the seam.
        let span = |p: [i32; 3]| {
            let lo = p[0].min(p[1]).min(p[2]);
            let hi = p[0].max(p[1]).max(p[2]);
            hi.wrapping_sub(lo)
        };
        for k in 0..SEGMENT {
            let (xa, ya, xb, yb) = (tx[k], ty[k], tx[k + 1], ty[k + 1]);
            let (xc, yc, xd, yd) = (bx[k], by[k], bx[k + 1], by[k + 1]);
            let (va, vb, vc, vd) = (xa != INVALID, xb != INVALID, xc != INVALID, xd != INVALID);
            let ([ab, bc, ca, dc, bd], [area0, area1]) = quad_shape(
                [xa, xb, xc, xd],
                [ya, yb, yc, yd],
                std::array::from_fn(|e| c[e][k]),
            );
            let fits = |xs: [i32; 3], ys: [i32; 3]| {
                let (sx, sy) = (span(xs), span(ys));
                (0..(1 << 15).min(half_seam)).contains(&sx) & (0..1 << 15).contains(&sy)
            };
            let (ok0, ok1) = (va & vb & vc, vb & vd & vc);
            let (fit0, fit1) = (
                fits([xa, xb, xc], [ya, yb, yc]),
                fits([xb, xd, xc], [yb, yd, yc]),
            );
            exact[0][k] = !ok0 | fit0;
            exact[1][k] = !ok1 | fit1;
            e[0][k] = if ok0 & (area0 > 0) {
                ab.max(bc).max(ca).sqrt()
            } else {
                f32::INFINITY
            };
            e[1][k] = if ok1 & (area1 > 0) {
                bd.max(dc).max(bc).sqrt()
            } else {
                f32::INFINITY
            };
        }
        let out = &mut out[2 * qx0..2 * (qx0 + n)];
        for (k, pair) in out.chunks_exact_mut(2).enumerate() {
            pair.copy_from_slice(&[e[0][k], e[1][k]]);
        }
        for t in 0..2 {
            let mut todo = !bits(&exact[t]) & (u64::MAX >> (64 - n));
            while todo != 0 {
                let k = todo.trailing_zeros() as usize;
                todo &= todo - 1;
                out[2 * k + t] = m
                    .triangle(qx0 + k, qy, t, seam)
                    .map_or(f32::INFINITY, |v| metric.longest(&v));
            }
        }
    }
}

/// A band's buffers: one view's warp (colour, depth, quality; quality 0 is no fragment) and
/// the blend's sums.
#[derive(Debug)]
struct Band {
    /// Per colour channel.
    color: [Vec<f32>; 3],
    depth: Vec<f32>,
    quality: Vec<f32>,
    sums: Sums,
    /// The sums hold no view yet: the next view's sums overwrite them (no pass that clears
    /// them first).
    empty: bool,
}

/// How a frame blends (step 4 of the synthesizer's docs): in `f32` sums where every weight
/// provably fits `f32`'s range, else in `f64` (the reference's precision).
#[derive(Clone, Copy, Debug)]
enum Blend {
    /// Weights `(q k / z)^n`: the reference's `(1e-4 q / z)^n` times the frame's constant
    /// `(1e4 k)^n`, which cancels in the blend. `k = 0.01 sqrt(z_min z_max)` over the views'
    /// vertex depths puts the weights in `[r^-n, r^n]`, `r = sqrt(1e4 z_max / z_min)`, and
    /// this is chosen only where `n log2 r <= 100`: no weight or sum leaves `f32`'s range.
    /// Half the memory traffic of `f64` sums, which made the blend memory-bound.
    F32 {
        n: u32,
        k: f32,
    },
    F64(BlendWeight),
}

impl Blend {
    /// The blend of weights `weight` for fragments of depths in `z_range` (metres; empty or
    /// not positive: `f64`).
    fn of(weight: BlendWeight, [z_min, z_max]: [f32; 2]) -> Self {
        let (z_min, z_max) = (z_min as f64, z_max as f64);
        match weight {
            BlendWeight::Whole(n) if z_min > 0.0 && z_max >= z_min && z_max.is_finite() => {
                let r = (1e4 * z_max / z_min).sqrt();
                if n as f64 * r.log2() <= 100.0 {
                    return Self::F32 {
                        n,
                        k: (0.01 * (z_min * z_max).sqrt()) as f32,
                    };
                }
                Self::F64(weight)
            }
            _ => Self::F64(weight),
        }
    }
}

/// A precision of the blend's sums.
trait Sum:
    Copy
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
{
    const ZERO: Self;
    fn of(v: f32) -> Self;
    fn to_f32(self) -> f32;
}

impl Sum for f32 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn of(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
}

impl Sum for f64 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn of(v: f32) -> Self {
        v as f64
    }
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self as f32
    }
}

/// The blend's sums of a band: per colour channel, of depth, of weight.
#[derive(Debug)]
struct SumsOf<T> {
    c: [Vec<T>; 3],
    z: Vec<T>,
    w: Vec<T>,
}

impl<T: Sum> SumsOf<T> {
    fn new(n: usize) -> Self {
        Self {
            c: std::array::from_fn(|_| vec![T::ZERO; n]),
            z: vec![T::ZERO; n],
            w: vec![T::ZERO; n],
        }
    }

    /// Adds the first `m` pixels of a view's warp (its `color`, `depth` and `quality`;
    /// `FIRST`: writes them) with the weights `weight(q, z)`, in chunks: the weights first,
    /// then each sum in a loop of its own over planar slices (one loop over all eight streams
    /// ran scalar).
    #[inline(always)]
    fn add<const FIRST: bool>(
        &mut self,
        (color, depth, quality): (&[Vec<f32>; 3], &[f32], &[f32]),
        m: usize,
        weight: impl Fn(f32, f32) -> T,
    ) {
        const CHUNK: usize = 256;
        let mut ws = [T::ZERO; CHUNK];
        for a in (0..m).step_by(CHUNK) {
            let b = (a + CHUNK).min(m);
            let ws = &mut ws[..b - a];
            let depth = &depth[a..b];
            for ((w, &q), &z) in ws.iter_mut().zip(&quality[a..b]).zip(depth) {
                // Quality 0: no fragment (the other buffers hold an earlier one): weight 0.
                let wq = weight(q, z);
                *w = if q > 0.0 { wq } else { T::ZERO };
            }
            // Weights of fragments are positive (at least the precision's smallest normal).
            let add = |sum: &mut [T], values: &[f32]| {
                for ((s, &w), &v) in sum.iter_mut().zip(&*ws).zip(values) {
                    let base = if FIRST { T::ZERO } else { *s };
                    *s = base + w * if w > T::ZERO { T::of(v) } else { T::ZERO };
                }
            };
            for (sum, c) in self.c.iter_mut().zip(color) {
                add(&mut sum[a..b], &c[a..b]);
            }
            add(&mut self.z[a..b], depth);
            for (s, &w) in self.w[a..b].iter_mut().zip(&*ws) {
                *s = if FIRST { T::ZERO } else { *s } + w;
            }
        }
    }

    /// The blend: colour, depth (infinite where no view draws) and coverage, in a loop
    /// without branches that vectorizes.
    #[inline(always)]
    fn resolve(&self, color: &mut [f32], depth: &mut [f32], covered: &mut [bool]) {
        let n = depth.len();
        let (color, covered) = (&mut color[..3 * n], &mut covered[..n]);
        let (sw, sz) = (&self.w[..n], &self.z[..n]);
        let [sr, sg, sb] = self.c.each_ref().map(|c| &c[..n]);
        for p in 0..n {
            let w = sw[p];
            let cov = w > T::ZERO;
            covered[p] = cov;
            let c = [sr[p], sg[p], sb[p]].map(|s| if cov { (s / w).to_f32() } else { 0.0 });
            color[3 * p..3 * p + 3].copy_from_slice(&c);
            depth[p] = if cov {
                (sz[p] / w).to_f32()
            } else {
                f32::INFINITY
            };
        }
    }
}

/// A band's sums in the frame's precision ([`Blend`]).
#[derive(Debug)]
enum Sums {
    F32(SumsOf<f32>),
    F64(SumsOf<f64>),
}

impl Band {
    fn new(n: usize) -> Self {
        Self {
            color: std::array::from_fn(|_| vec![0.0; n]),
            depth: vec![0.0; n],
            quality: vec![0.0; n],
            sums: Sums::F32(SumsOf::new(n)),
            empty: true,
        }
    }

    /// Empties the sums (see [`Band::empty`]), in the precision of `blend`.
    fn clear_sums(&mut self, blend: Blend) {
        self.empty = true;
        let n = self.depth.len();
        match (&self.sums, blend) {
            (Sums::F32(_), Blend::F32 { .. }) | (Sums::F64(_), Blend::F64(_)) => {}
            (_, Blend::F32 { .. }) => self.sums = Sums::F32(SumsOf::new(n)),
            (_, Blend::F64(_)) => self.sums = Sums::F64(SumsOf::new(n)),
        }
    }

    /// Adds the first `m` pixels of the view just drawn to the blend's sums, in loops without
    /// branches (compiled for AVX2 where the CPU has it).
    fn accumulate(&mut self, cpu: Option<crate::simd::Avx2>, m: usize, blend: Blend) {
        #[cfg(target_arch = "x86_64")]
        if let Some(cpu) = cpu {
            return avx2::accumulate(cpu, self, m, blend);
        }
        let _ = cpu;
        self.accumulate_lanes(m, blend);
    }

    #[inline(always)]
    fn accumulate_lanes(&mut self, m: usize, blend: Blend) {
        let Self {
            color,
            depth,
            quality,
            sums,
            empty,
        } = self;
        let warp = (&*color, depth.as_slice(), quality.as_slice());
        match (sums, blend) {
            (Sums::F32(s), Blend::F32 { n, k }) => {
                let weight = |q: f32, z: f32| pow_whole(q * k / z, 1.0, n).max(f32::MIN_POSITIVE);
                if *empty {
                    s.add::<true>(warp, m, weight)
                } else {
                    s.add::<false>(warp, m, weight)
                }
            }
            (Sums::F64(s), Blend::F64(w)) => {
                let weight = |q: f32, z: f32| w.at(q as f64, z as f64);
                if *empty {
                    s.add::<true>(warp, m, weight)
                } else {
                    s.add::<false>(warp, m, weight)
                }
            }
            _ => unreachable!("clear_sums sets the frame's precision"),
        }
        *empty = false;
    }

    /// The blend of the band's views: colour, depth (infinite where no view draws) and
    /// coverage.
    fn resolve(
        &self,
        cpu: Option<crate::simd::Avx2>,
        color: &mut [f32],
        depth: &mut [f32],
        covered: &mut [bool],
    ) {
        #[cfg(target_arch = "x86_64")]
        if let Some(cpu) = cpu {
            return avx2::resolve(cpu, self, (color, depth, covered));
        }
        let _ = cpu;
        self.resolve_lanes(color, depth, covered);
    }

    #[inline(always)]
    fn resolve_lanes(&self, color: &mut [f32], depth: &mut [f32], covered: &mut [bool]) {
        if self.empty {
            color.fill(0.0);
            depth.fill(f32::INFINITY);
            covered.fill(false);
            return;
        }
        match &self.sums {
            Sums::F32(s) => s.resolve(color, depth, covered),
            Sums::F64(s) => s.resolve(color, depth, covered),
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

/// A band's warp buffers as slices of one length, so that a fragment's write checks its
/// pixel's index once (not once per buffer).
struct Warp<'a> {
    color: [&'a mut [f32]; 3],
    depth: &'a mut [f32],
    quality: &'a mut [f32],
}

impl Band {
    fn warp(&mut self) -> Warp<'_> {
        let n = self.quality.len();
        let [r, g, b] = &mut self.color;
        Warp {
            color: [&mut r[..n], &mut g[..n], &mut b[..n]],
            depth: &mut self.depth[..n],
            quality: &mut self.quality[..n],
        }
    }
}

/// Writes the fragment at band pixel `i` with edge functions `e` of its triangle `s`.
#[inline(always)]
fn fragment(band: &mut Warp<'_>, i: usize, e: [i64; 3], s: &Setup) {
    let (l0, l1, l2) = (
        e[0] as f32 * s.inv_area,
        e[1] as f32 * s.inv_area,
        e[2] as f32 * s.inv_area,
    );
    let z = l0 * s.z[0] + l1 * s.z[1] + l2 * s.z[2];
    let col = &s.col;
    let c = [
        l0 * col[0][0] + l1 * col[1][0] + l2 * col[2][0],
        l0 * col[0][1] + l1 * col[1][1] + l2 * col[2][1],
        l0 * col[0][2] + l1 * col[1][2] + l2 * col[2][2],
    ];
    write(band, i, z, s.q, c);
}

/// Writes a fragment of depth `z`, quality `q` and colour `c` at band pixel `i`, unless the
/// soft depth test keeps the fragment already there.
#[inline(always)]
fn write(band: &mut Warp<'_>, i: usize, z: f32, q: f32, c: [f32; 3]) {
    let (z_old, q_old) = (band.depth[i], band.quality[i]);
    if q_old > 0.0 {
        let r = z / z_old;
        if r * r * r * q_old >= q {
            return;
        }
    }
    for (ch, c) in band.color.iter_mut().zip(c) {
        ch[i] = c;
    }
    band.depth[i] = z;
    band.quality[i] = q;
}

/// A segment's two rows of vertices (`SEGMENT + 1` each, top then bottom; lanes past the
/// segment's end have no vertex) with their depths and colours, copied so that the quads'
/// loops read them in lanes without bounds checks.
struct Rows {
    x: [[i32; SEGMENT + 1]; 2],
    y: [[i32; SEGMENT + 1]; 2],
    z: [[f32; SEGMENT + 1]; 2],
    /// Per colour channel, top and bottom.
    c: [[[f32; SEGMENT + 1]; 2]; 3],
}

impl Default for Rows {
    fn default() -> Self {
        Self {
            x: [[INVALID; SEGMENT + 1]; 2],
            y: [[0; SEGMENT + 1]; 2],
            z: [[0.0; SEGMENT + 1]; 2],
            c: [[[0.0; SEGMENT + 1]; 2]; 3],
        }
    }
}

impl Rows {
    /// The corners of the `n` quads from `(qx0, qy)`: columns `qx0 ..= qx0 + n` of vertex
    /// rows `qy` and `qy + 1` (the last one is column 0 where a 360-degree reference's seam
    /// quad closes the row), with the view's colours `img` (a pole row's colour on the pole
    /// rows).
    #[inline(always)]
    fn load(&mut self, m: &Mesh, img: &[f32], (qx0, qy, n): (usize, usize, usize)) {
        let w = m.w;
        for (r, row) in [qy, qy + 1].into_iter().enumerate() {
            let base = row * w;
            let at = corners(w, row, qx0, n);
            let (a, b, last) = (at.0.start, at.0.end, at.1);
            copy_corners(&mut self.x[r], &m.x, &at);
            copy_corners(&mut self.y[r], &m.y, &at);
            copy_corners(&mut self.z[r], &m.z, &at);
            self.x[r][n + 1..].fill(INVALID);
            let [cr, cg, cb] = self.c.each_mut().map(|c| &mut c[r]);
            if let Some(p) = m.pole_color(base) {
                cr[..=n].fill(p[0]);
                cg[..=n].fill(p[1]);
                cb[..=n].fill(p[2]);
                continue;
            }
            let px = |i: usize| 3 * m.pixel(i);
            let src = &img[px(a)..px(b)];
            if let Ok(src) = <&[f32; 3 * SEGMENT]>::try_from(src) {
                // A whole segment: a loop of fixed length, which vectorizes.
                for k in 0..SEGMENT {
                    (cr[k], cg[k], cb[k]) = (src[3 * k], src[3 * k + 1], src[3 * k + 2]);
                }
            } else {
                for (k, p) in src.chunks_exact(3).enumerate() {
                    (cr[k], cg[k], cb[k]) = (p[0], p[1], p[2]);
                }
            }
            let p = &img[px(last)..px(last) + 3];
            (cr[n], cg[n], cb[n]) = (p[0], p[1], p[2]);
        }
    }
}

/// Where vertex row `row` holds the corners of the segment of `n` quads from column `qx0` of a
/// mesh `w` vertices wide: its quads' left corners, and their last right corner (column
/// `qx0 + n`, or column 0 again after the last quad of a 360-degree reference's row).
#[inline(always)]
fn corners(w: usize, row: usize, qx0: usize, n: usize) -> (std::ops::Range<usize>, usize) {
    let base = row * w;
    let (a, b) = (base + qx0, base + qx0 + n);
    (a..b, if qx0 + n == w { base } else { b })
}

/// Copies a vertex attribute `src` at the corners `(span, last)` ([`corners`]) into lanes.
#[inline(always)]
fn copy_corners<T: Copy>(
    dst: &mut [T; SEGMENT + 1],
    src: &[T],
    (span, last): &(std::ops::Range<usize>, usize),
) {
    let n = span.len();
    copy_lanes(dst, &src[span.clone()]);
    dst[n] = src[*last];
}

/// Copies `src` (at most [`SEGMENT`] values) to the start of `dst`; a whole segment as one
/// copy of fixed size.
#[inline(always)]
fn copy_lanes<T: Copy>(dst: &mut [T; SEGMENT + 1], src: &[T]) {
    match <&[T; SEGMENT]>::try_from(src) {
        Ok(src) => dst[..SEGMENT].copy_from_slice(src),
        Err(_) => dst[..src.len()].copy_from_slice(src),
    }
}

/// The lanes as the bits of a word (lane `k`, bit `k`), eight at a time: a word of eight 0/1
/// bytes times `0x0102_0408_1020_4080` collects them in its top byte.
#[inline(always)]
fn bits(lanes: &[bool; SEGMENT]) -> u64 {
    let mut out = 0;
    for (i, chunk) in lanes.chunks_exact(8).enumerate() {
        let b = u64::from_le_bytes(std::array::from_fn(|j| u8::from(chunk[j])));
        out |= (b.wrapping_mul(0x0102_0408_1020_4080) >> 56) << (8 * i);
    }
    out
}

/// What [`prepare`] needs of the band, the target and the view.
struct Limits<'a> {
    /// The band's first and past-the-last target rows.
    r0: i32,
    r1: i32,
    /// The target's width in pixels.
    tw: i32,
    /// Half a 360-degree target's width in sub-pixels (`i32::MAX` for other targets): a quad
    /// wider than this crosses the seam.
    half_seam: i32,
    /// The edge metric's cosines ([`EdgeMetric::cos`]; empty: none).
    cos: &'a [f32],
    /// [`MAX_STRETCH`] medians, and the median, in target pixels.
    cutoff: f32,
    median: f32,
}

/// A segment's quads, prepared by [`prepare`]: their corners and bounds ([`Geometry`]), both
/// triangles' setups ([`Setups`]), and the fragments of the small quads ([`Candidates`], one
/// per candidate pixel centre). Each stage is a function of its own, so that the compiler knows
/// its inputs and outputs apart and vectorizes its loop.
struct Prep {
    rows: Rows,
    geo: Geometry,
    cos: Cosines,
    setups: Setups,
    /// The box's first centre, and its second (right or below) if it has one.
    cand: [Candidates; 2],
}

/// Per quad lane: the corners (a missing `a` or `d` replaced by `b`, as the bounds need) and
/// which path draws the quad.
#[derive(bytemuck::Zeroable)]
struct Geometry {
    x: [[i32; SEGMENT]; 4],
    y: [[i32; SEGMENT]; 4],
    valid_a: [bool; SEGMENT],
    valid_d: [bool; SEGMENT],
    /// Boxes of more than two centres, or across the seam: [`Drawer::quad`].
    many: [bool; SEGMENT],
    /// Across a 360-degree target's seam (its corners' lengths are not the triangles').
    wide: [bool; SEGMENT],
    /// Not wide, and under 128 pixels wide and tall: the lanes' `i32` areas are exact, so
    /// [`Setups`] serve the general path too.
    fits: [bool; SEGMENT],
    /// The others with a centre in the band and the target: drawn from [`Candidates`].
    small: [bool; SEGMENT],
    /// The box's first centre, and whether it has a second column and row.
    x0: [i32; SEGMENT],
    y0: [i32; SEGMENT],
    more_x: [bool; SEGMENT],
    more_y: [bool; SEGMENT],
    /// The edge metric's cosine index of edges ab, bc, ca, dc, bd.
    cos_at: [[i32; SEGMENT]; 5],
}

impl Default for Prep {
    fn default() -> Self {
        use bytemuck::Zeroable;
        Self {
            rows: Rows::default(),
            geo: Geometry::zeroed(),
            cos: Cosines::default(),
            setups: Setups::zeroed(),
            cand: Zeroable::zeroed(),
        }
    }
}

impl Geometry {
    /// Quad lane `k`'s corners `a, b, c, d`.
    #[inline(always)]
    fn corners(&self, k: usize) -> [V; 4] {
        [0, 1, 2, 3].map(|j| V {
            x: self.x[j][k] as i64,
            y: self.y[j][k] as i64,
        })
    }
}

/// The edge metric's cosines at [`Geometry::cos_at`] (1 on perspective targets).
struct Cosines([[f32; SEGMENT]; 5]);

impl Default for Cosines {
    fn default() -> Self {
        Self([[1.0; SEGMENT]; 5])
    }
}

/// Per quad lane and triangle (abc, bdc): drawn at all, `1 / area2`, quality.
#[derive(bytemuck::Zeroable)]
struct Setups {
    drawn: [[bool; SEGMENT]; 2],
    /// Of any quad: the triangle has its corners and, if the quad [`Geometry::fits`], is not
    /// stretched beyond the cutoff (the others are measured by [`Drawer::setup`]). A large
    /// quad with neither is not drawn at all: such quads span depth discontinuities, and their
    /// boxes held about half the centres the general path tested.
    live: [[bool; SEGMENT]; 2],
    inv_area: [[f32; SEGMENT]; 2],
    q: [[f32; SEGMENT]; 2],
}

/// One candidate pixel centre per quad lane: whether it is a fragment, and its band pixel,
/// depth, quality and colour.
#[derive(bytemuck::Zeroable)]
struct Candidates {
    frag: [bool; SEGMENT],
    at: [u32; SEGMENT],
    z: [f32; SEGMENT],
    q: [f32; SEGMENT],
    c: [[f32; SEGMENT]; 3],
}

/// [`prepare_lanes`], compiled for AVX-512 or AVX2 where `cpu` has it.
#[inline(always)]
fn prepare(cpu: Kernels, src: &Source<'_>, l: &Limits<'_>, out: &mut Prep) {
    #[cfg(target_arch = "x86_64")]
    if let Some(wide) = cpu.avx512 {
        return avx512::prepare(wide, src, l, out);
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(cpu) = cpu.avx2 {
        return avx2::prepare(cpu, src, l, out);
    }
    let _ = cpu;
    prepare_lanes(src, l, out, candidates);
}

/// The CPU features the kernels run with: AVX-512 where the CPU has it and the synthesizer
/// uses it (the raster's lanes), AVX2 likewise (every kernel), else none (the CPU's
/// baseline vectors).
#[derive(Clone, Copy, Debug)]
struct Kernels {
    avx2: Option<crate::simd::Avx2>,
    avx512: Option<crate::simd::Avx512>,
}

/// The edge metric's cosines `cos` at the indices `at` (each within `cos`), in a scalar
/// loop (AVX2's gathers were slower).
#[inline(always)]
fn cosines(cos: &[f32], at: &[[i32; SEGMENT]; 5], out: &mut Cosines) {
    for (c, at) in out.0.iter_mut().zip(at) {
        for (c, &i) in c.iter_mut().zip(at) {
            *c = cos[i as usize];
        }
    }
}

/// A segment of a view's mesh: the `n` quads from `(qx0, qy)`, and the segment drawn after
/// it, if any (the AVX2 build fetches its rows into the cache meanwhile).
struct Source<'a> {
    mesh: &'a Mesh,
    img: &'a [f32],
    qx0: usize,
    qy: usize,
    n: usize,
    next: Option<(usize, usize)>,
}

/// The stages of [`prepare_lanes`] compiled for the CPU features `$features`, which a `$token`
/// proves the CPU has: `prepare`, and stage 3 on its own (inlined into the stages before it,
/// its loop no longer vectorizes).
macro_rules! prepare_kernels {
    ($token:ty, $features:literal) => {
        /// [`prepare_lanes`] in this build, which `_cpu` proves the CPU can run.
        pub(super) fn prepare(_cpu: $token, src: &Source<'_>, l: &Limits<'_>, out: &mut Prep) {
            // SAFETY: the token exists only where the CPU has the features `run` needs.
            unsafe { run(src, l, out) }
        }

        #[target_feature(enable = $features)]
        fn run(src: &Source<'_>, l: &Limits<'_>, out: &mut Prep) {
            if let Some(next) = src.next {
                super::avx2::prefetch(src.mesh, src.img, next);
            }
            prepare_lanes(src, l, out, |r, g, s, l, o, c| candidates(r, g, s, l, o, c));
        }

        #[target_feature(enable = $features)]
        #[inline(never)]
        fn candidates(
            rows: &Rows,
            g: &Geometry,
            setups: &Setups,
            l: &Limits<'_>,
            second: bool,
            out: &mut Candidates,
        ) {
            super::candidates(rows, g, setups, l, second, out);
        }
    };
}

/// The stages of [`prepare_lanes`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;

    prepare_kernels!(crate::simd::Avx2, "avx2");

    /// Asks the cache for the rows of the segment at `(qx0, qy)`: the mesh is streamed from
    /// memory, a segment's rows are too short for the hardware prefetcher, and without this
    /// the loads of a segment's first vertices wait on memory.
    #[target_feature(enable = "avx2")]
    pub(super) fn prefetch(m: &Mesh, img: &[f32], (qx0, qy): (usize, usize)) {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        const LINE: usize = 64;
        let fetch = |bytes: &[u8]| {
            for i in (0..bytes.len()).step_by(LINE) {
                _mm_prefetch::<_MM_HINT_T0>(bytes[i..].as_ptr().cast());
            }
        };
        let w = m.w;
        for row in [qy, qy + 1] {
            let a = row * w + qx0;
            let b = (a + SEGMENT + 1).min((row + 1) * w);
            fetch(bytemuck::cast_slice(&m.x[a..b]));
            fetch(bytemuck::cast_slice(&m.y[a..b]));
            fetch(bytemuck::cast_slice(&m.z[a..b]));
            if m.pole_color(a).is_none() {
                fetch(bytemuck::cast_slice(&img[3 * m.pixel(a)..3 * m.pixel(b)]));
            }
        }
    }

    /// [`Band::accumulate`] in AVX2, which `_cpu` proves the CPU can run.
    pub(super) fn accumulate(_cpu: crate::simd::Avx2, band: &mut Band, m: usize, blend: Blend) {
        #[target_feature(enable = "avx2")]
        fn run(band: &mut Band, m: usize, blend: Blend) {
            band.accumulate_lanes(m, blend);
        }
        // SAFETY: the token exists only where the CPU has AVX2.
        unsafe { run(band, m, blend) }
    }

    /// [`Band::resolve`] in AVX2, which `_cpu` proves the CPU can run.
    pub(super) fn resolve(
        _cpu: crate::simd::Avx2,
        band: &Band,
        out: (&mut [f32], &mut [f32], &mut [bool]),
    ) {
        #[target_feature(enable = "avx2")]
        fn run(band: &Band, (color, depth, covered): (&mut [f32], &mut [f32], &mut [bool])) {
            band.resolve_lanes(color, depth, covered);
        }
        // SAFETY: the token exists only where the CPU has AVX2.
        unsafe { run(band, out) }
    }

    /// [`row_edges`] in AVX2, which `_cpu` proves the CPU can run.
    pub(super) fn row_edges(
        _cpu: crate::simd::Avx2,
        m: &Mesh,
        metric: &EdgeMetric,
        row: (usize, Option<i64>),
        out: &mut [f32],
    ) {
        #[target_feature(enable = "avx2")]
        fn run(m: &Mesh, metric: &EdgeMetric, row: (usize, Option<i64>), out: &mut [f32]) {
            row_edges_lanes(m, metric, row, out);
        }
        // SAFETY: the token exists only where the CPU has AVX2.
        unsafe { run(m, metric, row, out) }
    }
}

/// The stages of [`prepare_lanes`] compiled for AVX-512 (its 256-bit and 512-bit vectors,
/// masks and 32 registers): the same operations in the same order as the other builds, so
/// the same results.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::*;

    prepare_kernels!(
        crate::simd::Avx512,
        "avx2,avx512f,avx512vl,avx512bw,avx512dq"
    );
}

/// `area2` in `i32`, wrapping: exact wherever the points lie within 2^15 sub-pixels of each
/// other (as in the small quads, whose boxes are under three pixels wide and tall); the other
/// lanes' values are not used.
#[inline(always)]
fn area2_i32(ax: i32, ay: i32, bx: i32, by: i32, cx: i32, cy: i32) -> i32 {
    (bx.wrapping_sub(ax))
        .wrapping_mul(cy.wrapping_sub(ay))
        .wrapping_sub((by.wrapping_sub(ay)).wrapping_mul(cx.wrapping_sub(ax)))
}

/// [`first_centre`] in `i32`.
#[inline(always)]
fn first_centre_i32(m: i32) -> i32 {
    (m - HALF as i32 + S as i32 - 1) >> SHIFT
}

/// [`last_centre`] in `i32`.
#[inline(always)]
fn last_centre_i32(m: i32) -> i32 {
    (m - HALF as i32) >> SHIFT
}

/// [`top_left`] in `i32`.
#[inline(always)]
fn top_left_i32(px: i32, py: i32, qx: i32, qy: i32) -> bool {
    let (dx, dy) = (qx.wrapping_sub(px), qy.wrapping_sub(py));
    ((dy == 0) & (dx > 0)) | (dy < 0)
}

/// The segment's quads in branch-free loops over their lanes (they vectorize), so that scalar
/// code only writes fragments: the bounds of [`Drawer::quad`]; for the small quads, both
/// triangles' setups (stretch, quality, area) and, per candidate pixel centre, the inside test
/// of [`Drawer::draw`] with its fill rule and the interpolated depth and colour.
#[inline(always)]
fn prepare_lanes(
    src: &Source<'_>,
    l: &Limits<'_>,
    out: &mut Prep,
    candidates: impl Fn(&Rows, &Geometry, &Setups, &Limits<'_>, bool, &mut Candidates),
) {
    out.rows.load(src.mesh, src.img, (src.qx0, src.qy, src.n));
    let rows = &out.rows;
    geometry(rows, l, &mut out.geo);
    if !l.cos.is_empty() {
        cosines(l.cos, &out.geo.cos_at, &mut out.cos);
    }
    setups(&out.geo, &out.cos, l, &mut out.setups);
    let g = &out.geo;
    // (As words of lane bits: a fold over the lanes through a function pointer cost 3 % of
    // the synthesis.)
    let second = bits(&g.small) & (bits(&g.more_x) | bits(&g.more_y)) != 0;
    let need = [true, second];
    for (second, cand) in out.cand.iter_mut().enumerate() {
        if need[second] {
            candidates(rows, g, &out.setups, l, second == 1, cand);
        } else {
            cand.frag = [false; SEGMENT];
        }
    }
}

/// Stage 1 of [`prepare_lanes`]: corners, bounds, paths, cosine indices.
#[inline(always)]
fn geometry(rows: &Rows, l: &Limits<'_>, out: &mut Geometry) {
    let (first, last) = (first_centre_i32, last_centre_i32);
    let top_cos = (l.cos.len() as i32 - 1).max(0);
    let [tx, bx] = &rows.x;
    let [ty, by] = &rows.y;
    for k in 0..SEGMENT {
        let (xa, ya, xb, yb) = (tx[k], ty[k], tx[k + 1], ty[k + 1]);
        let (xc, yc, xd, yd) = (bx[k], by[k], bx[k + 1], by[k + 1]);
        let (va, vb, vc, vd) = (xa != INVALID, xb != INVALID, xc != INVALID, xd != INVALID);
        // Triangle (a, b, c) needs a, b, c; (b, d, c) needs b, d, c. A missing corner takes
        // b's place, so the bounds stay the other triangle's.
        let ok = vb & vc & (va | vd);
        let (xb, xc) = (if vb { xb } else { 0 }, if vc { xc } else { 0 });
        let (xa, ya) = if va { (xa, ya) } else { (xb, yb) };
        let (xd, yd) = if vd { (xd, yd) } else { (xb, yb) };
        let (min_y, max_y) = (ya.min(yb).min(yc).min(yd), ya.max(yb).max(yc).max(yd));
        let (min_x, max_x) = (xa.min(xb).min(xc).min(xd), xa.max(xb).max(xc).max(xd));
        let (fx, lx, fy, ly) = (first(min_x), last(max_x), first(min_y), last(max_y));
        let rows_ok = ok & (fy.max(l.r0) <= ly.min(l.r1 - 1));
        let wide = max_x - min_x > l.half_seam;
        let cols_ok = fx.max(0) <= lx.min(l.tw - 1);
        // Small: one or two centres in the whole box (not only in its part inside the band and
        // the target), which is then under three pixels wide and two tall (or the other way
        // round), and the `i32` edge functions exact. These are all but a few per cent of the
        // quads when the mesh is about as fine as the target (2 x 2 boxes are another 5 %).
        let small = (lx - fx) + (ly - fy) <= 1;
        out.small[k] = rows_ok & !wide & cols_ok & small;
        out.many[k] = rows_ok & (wide | (cols_ok & !small));
        out.wide[k] = wide;
        out.fits[k] = !wide & (max_x - min_x < 1 << 15) & (max_y - min_y < 1 << 15);
        out.x0[k] = fx;
        out.y0[k] = fy;
        out.more_x[k] = lx > fx;
        out.more_y[k] = ly > fy;
        out.x[0][k] = xa;
        out.y[0][k] = ya;
        out.x[1][k] = xb;
        out.y[1][k] = yb;
        out.x[2][k] = xc;
        out.y[2][k] = yc;
        out.x[3][k] = xd;
        out.y[3][k] = yd;
        out.valid_a[k] = va;
        out.valid_d[k] = vd;
        // The metric's cosine at each edge's midpoint row, as `EdgeMetric::longest`.
        let e = edge_cos_at([ya, yb, yc, yd], top_cos);
        for (at, e) in out.cos_at.iter_mut().zip(e) {
            at[k] = e;
        }
    }
}

/// Stage 2 of [`prepare_lanes`]: both triangles' setups, as [`Drawer::setup`] makes them
/// (the quality in `f32`).
#[inline(always)]
fn setups(g: &Geometry, cos: &Cosines, l: &Limits<'_>, out: &mut Setups) {
    let quality = |st: f32| quality_f32(st, l.median);
    let cos = &cos.0;
    for k in 0..SEGMENT {
        let (xa, ya, xb, yb) = (g.x[0][k], g.y[0][k], g.x[1][k], g.y[1][k]);
        let (xc, yc, xd, yd) = (g.x[2][k], g.y[2][k], g.x[3][k], g.y[3][k]);
        let ([ab, bc, ca, dc, bd], [area0, area1]) = quad_shape(
            [xa, xb, xc, xd],
            [ya, yb, yc, yd],
            std::array::from_fn(|e| cos[e][k]),
        );
        let (st0, st1) = (ab.max(bc).max(ca).sqrt(), dc.max(bc).max(bd).sqrt());
        let small = g.small[k];
        let (live0, live1) = (
            g.valid_a[k] & ((st0 <= l.cutoff) | !g.fits[k]),
            g.valid_d[k] & ((st1 <= l.cutoff) | !g.fits[k]),
        );
        out.live[0][k] = live0;
        out.live[1][k] = live1;
        out.drawn[0][k] = small & live0 & (area0 > 0);
        out.drawn[1][k] = small & live1 & (area1 > 0);
        out.inv_area[0][k] = 1.0 / area0 as f32;
        out.inv_area[1][k] = 1.0 / area1 as f32;
        out.q[0][k] = quality(st0);
        out.q[1][k] = quality(st1);
    }
}

/// Stage 3 of [`prepare_lanes`]: the fragment of each small quad's first pixel centre, or of
/// its `second` (right or below) where it has one: the inside test of [`Drawer::draw`] with
/// its fill rule, and the interpolated depth and colour.
#[inline(always)]
fn candidates(
    rows: &Rows,
    g: &Geometry,
    setups: &Setups,
    l: &Limits<'_>,
    second: bool,
    out: &mut Candidates,
) {
    let (s, half) = (S as i32, HALF as i32);
    let bias = |inside: bool| -i32::from(!inside);

    for k in 0..SEGMENT {
        let (xa, ya, xb, yb) = (g.x[0][k], g.y[0][k], g.x[1][k], g.y[1][k]);
        let (xc, yc, xd, yd) = (g.x[2][k], g.y[2][k], g.x[3][k], g.y[3][k]);
        let (more_x, more_y) = (g.more_x[k], g.more_y[k]);
        let (ox, oy) = (
            i32::from(second & more_x),
            i32::from(second & !more_x & more_y),
        );
        let (cx, cy) = (g.x0[k] + ox, g.y0[k] + oy);
        let exists = !second | more_x | more_y;
        let in_range = (cx >= 0) & (cx < l.tw) & (cy >= l.r0) & (cy < l.r1);
        let (px, py) = (cx * s + half, cy * s + half);
        let e_diag = area2_i32(xb, yb, xc, yc, px, py);
        let t1 = !((e_diag > 0) | ((e_diag == 0) & top_left_i32(xb, yb, xc, yc)));
        // t0 = (a, b, c): (b, c), (c, a), (a, b); t1 = (b, d, c): (d, c), (c, b), (b, d).
        let (e0, e1, e2, b0, b1, b2) = if t1 {
            (
                area2_i32(xd, yd, xc, yc, px, py),
                e_diag.wrapping_neg(),
                area2_i32(xb, yb, xd, yd, px, py),
                bias(top_left_i32(xd, yd, xc, yc)),
                bias(top_left_i32(xc, yc, xb, yb)),
                bias(top_left_i32(xb, yb, xd, yd)),
            )
        } else {
            (
                e_diag,
                area2_i32(xc, yc, xa, ya, px, py),
                area2_i32(xa, ya, xb, yb, px, py),
                bias(top_left_i32(xb, yb, xc, yc)),
                bias(top_left_i32(xc, yc, xa, ya)),
                bias(top_left_i32(xa, ya, xb, yb)),
            )
        };
        let inside = (e0.wrapping_add(b0) | e1.wrapping_add(b1) | e2.wrapping_add(b2)) >= 0;
        let drawn = if t1 {
            setups.drawn[1][k]
        } else {
            setups.drawn[0][k]
        };
        out.frag[k] = exists & in_range & inside & drawn;
        out.at[k] = ((cy - l.r0) * l.tw + cx) as u32;
        let ia = if t1 {
            setups.inv_area[1][k]
        } else {
            setups.inv_area[0][k]
        };
        let l = [e0 as f32 * ia, e1 as f32 * ia, e2 as f32 * ia];
        out.z[k] = interpolate(&rows.z, k, t1, l);
        out.q[k] = if t1 { setups.q[1][k] } else { setups.q[0][k] };
        for (ch, c) in out.c.iter_mut().enumerate() {
            c[k] = interpolate(&rows.c[ch], k, t1, l);
        }
    }
}

/// The value at barycentric coordinates `l` in triangle `t1` (abc or bdc) of quad lane `k`
/// of a vertex attribute's two `rows`: `l` weighs the vertices opposite the edges, a, b, c
/// for abc and b, d, c for bdc.
#[inline(always)]
fn interpolate(rows: &[[f32; SEGMENT + 1]; 2], k: usize, t1: bool, l: [f32; 3]) -> f32 {
    let [top, bottom] = rows;
    let (w0, w1) = if t1 {
        (top[k + 1], bottom[k + 1])
    } else {
        (top[k], top[k + 1])
    };
    l[0] * w0 + l[1] * w1 + l[2] * bottom[k]
}

/// One band's view of the target and one view's mesh: what a quad needs to draw itself.
struct Drawer<'a> {
    mesh: &'a Mesh,
    /// The CPU features its lanes run with.
    cpu: Kernels,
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
        let band = &mut band.warp();
        let m = self.mesh;
        let w = m.w;
        let mut prep = Prep::default();
        let limits = Limits {
            r0: self.r0 as i32,
            r1: self.r1 as i32,
            tw: self.tw as i32,
            half_seam: self.seam.map_or(i32::MAX, |s| (s / 2) as i32),
            cos: &self.metric.cos,
            cutoff: self.cutoff,
            median: self.median,
        };
        let at = |s: u32| {
            let s = s as usize;
            ((s % m.segments_per_row) * SEGMENT, s / m.segments_per_row)
        };
        for (i, &s) in segs.iter().enumerate() {
            let (qx0, qy) = at(s);
            let n = SEGMENT.min(m.quads_x - qx0);
            let src = Source {
                mesh: m,
                img: self.img,
                qx0,
                qy,
                n,
                next: segs.get(i + 1).map(|&s| at(s)),
            };
            prepare(self.cpu, &src, &limits, &mut prep);
            let c = &prep.cand;
            let small = bits(&std::array::from_fn(|k| c[0].frag[k] | c[1].frag[k]));
            let [live0, live1] = prep.setups.live.each_ref().map(bits);
            let many = bits(&prep.geo.many) & (live0 | live1);
            let mut todo = small | many;
            while todo != 0 {
                let k = todo.trailing_zeros() as usize;
                todo &= todo - 1;
                if many >> k & 1 == 0 {
                    for c in prep.cand.iter().filter(|c| c.frag[k]) {
                        let col = [c.c[0][k], c.c[1][k], c.c[2][k]];
                        write(band, c.at[k] as usize, c.z[k], c.q[k], col);
                    }
                    continue;
                }
                let qx = qx0 + k;
                let x1 = if qx + 1 == w { 0 } else { qx + 1 };
                let idx = [
                    qy * w + qx,
                    qy * w + x1,
                    (qy + 1) * w + qx,
                    (qy + 1) * w + x1,
                ];
                let live = [live0 >> k & 1 == 1, live1 >> k & 1 == 1];
                let tris = if prep.geo.fits[k] {
                    // Set up from the lanes: a live triangle of positive area is drawn.
                    let (su, r) = (&prep.setups, &prep.rows);
                    // The vertices a, b, c (t = 0) or b, d, c (t = 1) in the rows' lanes.
                    let corners = |t: usize| {
                        if t == 0 {
                            [(0, k), (0, k + 1), (1, k)]
                        } else {
                            [(0, k + 1), (1, k + 1), (1, k)]
                        }
                    };
                    let setup = |t: usize| Setup {
                        inv_area: su.inv_area[t][k],
                        z: corners(t).map(|(row, i)| r.z[row][i]),
                        col: corners(t).map(|(row, i)| [0, 1, 2].map(|ch| r.c[ch][row][i])),
                        q: su.q[t][k],
                    };
                    let on = |t: usize| {
                        let ia = su.inv_area[t][k];
                        live[t] && ia > 0.0 && ia.is_finite()
                    };
                    Tris {
                        state: [0, 1].map(|t| if on(t) { READY } else { SKIP }),
                        setup: [setup(0), setup(1)],
                    }
                } else {
                    Tris {
                        state: live.map(|l| if l { UNKNOWN } else { SKIP }),
                        setup: [Setup::default(); 2],
                    }
                };
                self.quad(band, &prep.geo.corners(k), &idx, tris);
            }
        }
    }

    /// Draws a quad of many pixel centres (or one across a 360-degree target's seam): both
    /// triangles, as the reference draws them, from their states and setups `tris` (a triangle
    /// `UNKNOWN` there is set up when a centre first falls in it).
    #[inline(always)]
    fn quad(&self, band: &mut Warp<'_>, v: &[V; 4], idx: &[usize; 4], mut tris: Tris) {
        let live = tris.state.map(|s| s != SKIP);
        let mut v = *v;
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
        // The box of the live triangles only: where one triangle spans a depth edge, the
        // quad's box is mostly its (the other triangle's box is a few centres).
        let boxed = [
            if live[0] { v[0] } else { v[1] },
            v[1],
            v[2],
            if live[1] { v[3] } else { v[1] },
        ];
        let min_y = boxed.iter().map(|p| p.y).fold(i64::MAX, i64::min);
        let max_y = boxed.iter().map(|p| p.y).fold(i64::MIN, i64::max);
        let ys = (
            first_centre(min_y).max(self.r0),
            last_centre(max_y).min(self.r1 - 1),
        );
        let xs = (
            boxed.iter().map(|p| p.x).fold(i64::MAX, i64::min),
            boxed.iter().map(|p| p.x).fold(i64::MIN, i64::max),
        );
        self.draw(band, &v, idx, &mut tris, xs, ys, 0);
        if seamed {
            self.draw(band, &v, idx, &mut tris, xs, ys, -self.tw * S);
        }
    }

    /// Draws the quad's pixel centres in rows `y0..=y1` and sub-pixel columns
    /// `min_x..=max_x`, shifted by `dx` sub-pixels.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn draw(
        &self,
        band: &mut Warp<'_>,
        v: &[V; 4],
        idx: &[usize; 4],
        tris: &mut Tris,
        (min_x, max_x): (i64, i64),
        (y0, y1): (i64, i64),
        dx: i64,
    ) {
        let (min_x, max_x) = (min_x + dx, max_x + dx);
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
                fragment(band, row + px as usize, e, &tris.setup[t]);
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
        let px = |i: usize| {
            m.pole_color(i).unwrap_or_else(|| {
                let j = m.pixel(i);
                [img[3 * j], img[3 * j + 1], img[3 * j + 2]]
            })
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
/// [`Synthesizer::synthesize_into`] allocates no buffer of the frame's size after the first
/// frame of a size (fresh buffers of this size cost tens of milliseconds of page faults); what
/// it still allocates per frame is small: the inpainting's lists of fills.
#[derive(Default)]
pub struct Synthesizer {
    meshes: Vec<Mesh>,
    /// Band buffers, lent to the raster pass's tasks and returned (fresh multi-megabyte
    /// buffers per task cost more in page faults than the drawing).
    bands: std::sync::Mutex<Vec<Band>>,
    timings: SynthTimings,
    /// The inpainting's per-pixel rows of the nearest covered pixels above and below.
    near: [Vec<u32>; 2],
    /// The widest vectors its kernels may use (the CPU's widest if it has none wider).
    most: Lanes,
}

/// The vector instructions the synthesizer's kernels are compiled for, from the narrowest;
/// every build gives the same results (the same operations in the same order).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Lanes {
    /// The CPU's baseline vectors (SSE2 on x86-64).
    Baseline,
    /// AVX2, in every kernel.
    Avx2,
    /// AVX-512 (F, VL, BW and DQ) in the raster's lanes, AVX2 in the other kernels.
    #[default]
    Avx512,
}

impl Lanes {
    /// Its name, as `lfvr bench` reports it: `baseline`, `avx2`, `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }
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
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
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

    /// A synthesizer whose kernels use vectors no wider than `most` (to compare the builds:
    /// they give the same results).
    pub fn with_lanes(most: Lanes) -> Self {
        Self {
            most,
            ..Self::default()
        }
    }

    /// The CPU's AVX2, where the kernels run in it (see the module docs).
    fn avx2(&self) -> Option<crate::simd::Avx2> {
        crate::simd::Avx2::detect().filter(|_| self.most >= Lanes::Avx2)
    }

    /// The features each kernel runs with.
    fn kernels(&self) -> Kernels {
        Kernels {
            avx2: self.avx2(),
            avx512: crate::simd::Avx512::detect().filter(|_| self.most >= Lanes::Avx512),
        }
    }

    /// The vectors the raster's lanes run in: the widest that both this CPU and
    /// [`Synthesizer::with_lanes`] allow.
    pub fn lanes(&self) -> Lanes {
        let k = self.kernels();
        if k.avx512.is_some() {
            Lanes::Avx512
        } else if k.avx2.is_some() {
            Lanes::Avx2
        } else {
            Lanes::Baseline
        }
    }

    /// Whether the kernels run in AVX2 (or wider; else in the CPU's baseline vectors).
    pub fn lanes_in_avx2(&self) -> bool {
        self.avx2().is_some()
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
        let kernels = self.kernels();
        let cpu = kernels.avx2;
        let ms = |t: std::time::Instant| t.elapsed().as_secs_f64() * 1e3;
        let t = std::time::Instant::now();
        self.meshes
            .resize_with(views.len().max(self.meshes.len()), Mesh::default);
        // Views in parallel too (each mesh's ray tables and band lists are built on one
        // thread; `check_inputs` has checked the views).
        self.meshes
            .par_iter_mut()
            .zip(&order)
            .for_each(|(mesh, &i)| build_mesh(&views[i], target, &metric, cpu, mesh));
        let mesh_ms = ms(t);
        let t = std::time::Instant::now();
        let meshes = &self.meshes[..views.len()];
        let pool = &self.bands;
        let z_range = meshes
            .iter()
            .fold([f32::INFINITY, f32::NEG_INFINITY], |r, m| {
                [r[0].min(m.z_range[0]), r[1].max(m.z_range[1])]
            });
        let blend = Blend::of(BlendWeight::of(settings.blending_factor), z_range);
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
                    band.clear_sums(blend);
                    for (mesh, &vi) in meshes.iter().zip(&order) {
                        let segs = &mesh.bands[b];
                        if segs.is_empty() {
                            continue;
                        }
                        band.quality[..m].fill(0.0);
                        let drawer = Drawer {
                            mesh,
                            cpu: kernels,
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
                        band.accumulate(cpu, m, blend);
                    }
                    band.resolve(cpu, out_c, out_z, out_cov);
                },
            );
        let raster_ms = ms(t);
        let t = std::time::Instant::now();
        inpaint(
            color,
            depth,
            covered,
            (target.is_full_360(), settings.inpaint),
            &mut self.near,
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
fn inpaint(
    color: &mut RgbImage,
    depth: &mut [f32],
    covered: &[bool],
    (wrap, how): (bool, Inpaint),
    [up, down]: &mut [Vec<u32>; 2],
) {
    if how == Inpaint::None || !covered.contains(&true) || !covered.contains(&false) {
        return;
    }
    let (w, h) = (color.width, color.height);
    const NONE: u32 = u32::MAX;
    // Per uncovered pixel, the row of the nearest covered pixel above (below) in its column:
    // the row of the pixel above (below) if that one is covered, else that pixel's own
    // nearest. Only the uncovered pixels are visited, in rows with holes, and only they are
    // written and read, so the buffers are kept from frame to frame without clearing.
    up.resize(w * h, NONE);
    down.resize(w * h, NONE);
    // The rows with holes, found once for the two sweeps and the fills.
    let holed: Vec<usize> = (0..h)
        .filter(|&y| covered[y * w..(y + 1) * w].contains(&false))
        .collect();
    let nearest = |near: &mut [u32], rows: &mut dyn Iterator<Item = &usize>, below: bool| {
        for &y in rows {
            let edge = if below { y + 1 == h } else { y == 0 };
            for x in (0..w).filter(|&x| !covered[y * w + x]) {
                let p = y * w + x;
                near[p] = if edge {
                    NONE
                } else {
                    let q = if below { p + w } else { p - w };
                    if covered[q] { (q / w) as u32 } else { near[q] }
                };
            }
        }
    };
    rayon::join(
        || nearest(up, &mut holed.iter(), false),
        || nearest(down, &mut holed.iter().rev(), true),
    );
    let (up, down) = (&*up, &*down);
    let (src_c, src_z) = (&*color, &*depth);
    let fills: Vec<(usize, [f32; 3], f32)> = holed
        .par_iter()
        .flat_map_iter(|&y| {
            let row = &covered[y * w..(y + 1) * w];
            let mut fills = Vec::new();
            fill_row(y, w, row, wrap, how, up, down, src_c, src_z, &mut fills);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::seeded_rng;
    use rand::RngExt;

    #[test]
    fn the_blend_is_in_f32_only_where_its_weights_fit() {
        // Museum-like depths: f32, and the extreme weights (best quality nearest, worst
        // farthest) stay within 2^-100 ..= 2^100.
        let Blend::F32 { n, k } = Blend::of(BlendWeight::Whole(5), [0.5, 50.0]) else {
            panic!("museum depths blend in f64")
        };
        let weight = |q: f32, z: f32| pow_whole(q * k / z, 1.0, n);
        let (hi, lo) = (weight(1e4, 0.5), weight(1.0, 50.0));
        assert!(
            hi <= 2f32.powi(100) && lo >= 2f32.powi(-100),
            "{lo:e} {hi:e}"
        );
        // Their ratio is the f64 weights' ratio.
        let (hi64, lo64) = (
            BlendWeight::Whole(5).at(1e4, 0.5),
            BlendWeight::Whole(5).at(1.0, 50.0),
        );
        let ratio = (hi as f64 / lo as f64) / (hi64 / lo64);
        assert!((ratio - 1.0).abs() < 1e-5, "{ratio}");
        // A depth range of 1e12, a real exponent, a large exponent, no vertices: f64.
        for (w, z) in [
            (BlendWeight::Whole(5), [1e-6, 1e6]),
            (BlendWeight::Real(2.5), [0.5, 50.0]),
            (BlendWeight::Whole(40), [0.5, 50.0]),
            (BlendWeight::Whole(5), [f32::INFINITY, f32::NEG_INFINITY]),
            (BlendWeight::Whole(5), [0.0, 50.0]),
        ] {
            assert!(matches!(Blend::of(w, z), Blend::F64(_)), "{w:?} {z:?}");
        }
    }

    /// A mesh of `w x h` vertices at random target positions: mostly a grid about as fine as a
    /// 2048-pixel target, with missing vertices, far-flung ones (triangles over 128 pixels,
    /// whose `i32` areas are not exact) and, on a 360-degree reference, a last column across
    /// the target's seam.
    fn random_mesh(seed: u64, (w, h): (usize, usize), full_360: bool) -> Mesh {
        let mut rng = seeded_rng(seed);
        let (mut x, mut y) = (vec![0i32; w * h], vec![0i32; w * h]);
        for r in 0..h {
            for c in 0..w {
                let i = r * w + c;
                x[i] = (c as i32 * 256 + 100 + rng.random_range(-200..200)).rem_euclid(2048 * 256);
                y[i] = r as i32 * 256 + 300 + rng.random_range(-200..200);
                match rng.random_range(0..40) {
                    0 => x[i] = INVALID,
                    1 => x[i] = rng.random_range(0..2048 * 256),
                    2 => y[i] = rng.random_range(-512..2048 * 256),
                    _ => {}
                }
            }
            if full_360 {
                // The last vertex wraps to the target's other side.
                x[r * w + w - 1] = 2048 * 256 - 60 + rng.random_range(0..40);
                x[r * w] = rng.random_range(0..40);
            }
        }
        let quads_x = if full_360 { w } else { w - 1 };
        Mesh {
            w,
            quads_x,
            z: vec![1.0; w * h],
            x,
            y,
            h,
            segments_per_row: quads_x.div_ceil(SEGMENT),
            ..Mesh::default()
        }
    }

    #[test]
    fn the_sampled_edges_in_lanes_are_the_triangles_longest_edges() {
        let cos: Vec<f32> = (0..2048 * COS_STEPS as usize)
            .map(|i| (i as f32 / 3000.0).cos().abs())
            .collect();
        let metrics = [EdgeMetric { cos }, EdgeMetric { cos: Vec::new() }];
        for (seed, (w, full_360)) in [
            (150, false),
            (150, true),
            (64, true),
            (65, false),
            (3, false),
        ]
        .into_iter()
        .enumerate()
        {
            let mesh = random_mesh(seed as u64, (w, 6), full_360);
            let seam = full_360.then_some(2048 * S);
            for metric in &metrics {
                for qy in 0..5 {
                    let naive: Vec<f32> = (0..2 * mesh.quads_x)
                        .map(|k| {
                            mesh.triangle(k / 2, qy, k % 2, seam)
                                .map_or(f32::INFINITY, |v| metric.longest(&v))
                        })
                        .collect();
                    for cpu in [None, crate::simd::Avx2::detect()] {
                        let mut out = vec![-1.0; 2 * mesh.quads_x];
                        row_edges(cpu, &mesh, metric, (qy, seam), &mut out);
                        for (k, (a, b)) in out.iter().zip(&naive).enumerate() {
                            assert_eq!(
                                a.to_bits(),
                                b.to_bits(),
                                "w {w}, 360 {full_360}, row {qy}, triangle {k}: {a} against {b}"
                            );
                        }
                    }
                    let drawn = naive.iter().filter(|e| e.is_finite()).count();
                    assert!(drawn > mesh.quads_x, "{drawn} triangles drawn");
                }
            }
        }
    }

    #[test]
    fn a_rows_reach_is_the_range_of_its_segments_vertices() {
        for (seed, (w, full_360)) in [(200, false), (128, true), (129, true), (2, false)]
            .into_iter()
            .enumerate()
        {
            let mesh = random_mesh(10 + seed as u64, (w, 2), full_360);
            let (x, y) = (&mesh.x[..w], &mesh.y[..w]);
            for cpu in [None, crate::simd::Avx2::detect()] {
                let mut out = vec![[0; 2]; mesh.segments_per_row];
                row_reach(cpu, (x, y), mesh.quads_x, &mut out);
                for (s, r) in out.iter().enumerate() {
                    // The quads' corners: columns s SEGMENT ..= (s + 1) SEGMENT, wrapped.
                    let cols = s * SEGMENT..=((s + 1) * SEGMENT).min(mesh.quads_x);
                    let ys: Vec<i32> = cols
                        .map(|c| c % w)
                        .filter(|&c| x[c] != INVALID)
                        .map(|c| y[c])
                        .collect();
                    let want = [
                        ys.iter().copied().min().unwrap_or(i32::MAX),
                        ys.iter().copied().max().unwrap_or(i32::MIN),
                    ];
                    assert_eq!(*r, want, "w {w}, 360 {full_360}, segment {s}");
                }
            }
        }
    }

    #[test]
    fn lanes_pack_into_their_bits() {
        let mut rng = seeded_rng(7);
        for _ in 0..200 {
            let lanes: [bool; SEGMENT] = std::array::from_fn(|_| rng.random());
            let naive = (0..SEGMENT).fold(0u64, |a, k| a | u64::from(lanes[k]) << k);
            assert_eq!(bits(&lanes), naive);
        }
        assert_eq!(bits(&[true; SEGMENT]), u64::MAX);
        assert_eq!(bits(&[false; SEGMENT]), 0);
    }
}
