//! Steps 1 and 2 of the fast path: each view's warped vertex grid (snapped to 1/256 pixel),
//! the band lists of the segments of quads that reach each band of target rows, and the
//! median triangle with the longest edges of every quad's triangles.

use super::*;

/// A vertex with no valid warp.
pub(super) const INVALID: i32 = i32::MIN;

pub(super) const S: i64 = SUBPIXEL as i64;
pub(super) const HALF: i64 = S / 2;
pub(super) const SHIFT: u32 = 8;

/// A warped vertex in target sub-pixels.
#[derive(Clone, Copy, Debug)]
pub(super) struct V {
    pub(super) x: i64,
    pub(super) y: i64,
}

#[inline(always)]
pub(super) fn area2(a: V, b: V, c: V) -> i64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

#[inline(always)]
pub(super) fn top_left(p: V, q: V) -> bool {
    let (dx, dy) = (q.x - p.x, q.y - p.y);
    (dy == 0 && dx > 0) || dy < 0
}

/// The first pixel whose centre is at or after sub-pixel coordinate `m`.
#[inline(always)]
pub(super) fn first_centre(m: i64) -> i64 {
    (m - HALF + S - 1) >> SHIFT
}

/// The last pixel whose centre is at or before sub-pixel coordinate `m`.
#[inline(always)]
pub(super) fn last_centre(m: i64) -> i64 {
    (m - HALF) >> SHIFT
}

/// One view's warped mesh in the target.
#[derive(Default)]
pub(super) struct Mesh {
    /// Reference size.
    pub(super) w: usize,
    /// Quads per row (`w` on a 360-degree reference, whose last quad joins the seam; else
    /// `w - 1`).
    pub(super) quads_x: usize,
    /// Per vertex, target sub-pixel coordinates ([`INVALID`] `x`: no vertex) and depth.
    pub(super) x: Vec<i32>,
    pub(super) y: Vec<i32>,
    pub(super) z: Vec<f32>,
    /// Vertex rows above the image's first row (1 on a full-sphere reference: its top pole),
    /// and the image's rows.
    pub(super) row0: usize,
    pub(super) h: usize,
    /// The colours of the top and bottom pole vertices, if any.
    pub(super) pole_colors: [Option<[f32; 3]>; 2],
    /// Per vertex row and segment, the range of the target `y` (sub-pixels) its vertices reach.
    pub(super) reach: Vec<[i32; 2]>,
    /// The smallest and largest depth of its vertices (metres; empty: none).
    pub(super) z_range: [f32; 2],
    /// Per image row, the same.
    pub(super) row_z_range: Vec<[f32; 2]>,
    /// The view's median longest edge (at least 1/256 pixel).
    pub(super) median: f32,
    /// Per band, the segments (`qy * segments_per_row + qx / SEGMENT`) that reach it, in order.
    pub(super) bands: Vec<Vec<u32>>,
    /// The longest edges of the triangles the median is taken of (a buffer kept between
    /// frames).
    pub(super) edges: Vec<f32>,
    pub(super) segments_per_row: usize,
}

impl Mesh {
    /// The colour of grid vertex `i` if it lies on a pole row (the pole's colour; black for a
    /// pole without one), `None` on the image's rows.
    #[inline(always)]
    pub(super) fn pole_color(&self, i: usize) -> Option<[f32; 3]> {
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
    pub(super) fn pixel(&self, i: usize) -> usize {
        i - self.row0 * self.w
    }

    /// The vertices of triangle `t` of quad `(qx, qy)` if all three exist and its winding is
    /// positive, unwrapped across a 360-degree target's seam (as the reference does).
    pub(super) fn triangle(
        &self,
        qx: usize,
        qy: usize,
        t: usize,
        seam: Option<i64>,
    ) -> Option<[V; 3]> {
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
pub(super) struct EdgeMetric {
    /// `cos(latitude)` per 1/8 target pixel row from `-COS_MARGIN` pixels; empty for
    /// perspective targets.
    pub(super) cos: Vec<f32>,
}

pub(super) const COS_STEPS: i64 = 8;
pub(super) const COS_MARGIN: i64 = 8;

impl EdgeMetric {
    pub(super) fn of(target: &Camera) -> Self {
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
    pub(super) fn longest(&self, v: &[V; 3]) -> f32 {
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
pub(super) fn len2(px: i32, py: i32, qx: i32, qy: i32, cos: f32) -> f32 {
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
pub(super) fn cos_index(ya: i32, yb: i32, top: i32) -> i32 {
    ((ya.wrapping_add(yb) >> 6) + (COS_MARGIN * COS_STEPS) as i32).clamp(0, top)
}

/// The cosine indices ([`cos_index`]) of a quad's edges ab, bc, ca, dc and bd, from its
/// corners' rows `y` (a, b, c, d).
#[inline(always)]
pub(super) fn edge_cos_at([ya, yb, yc, yd]: [i32; 4], top: i32) -> [i32; 5] {
    let at = |p: i32, q: i32| cos_index(p, q, top);
    [at(ya, yb), at(yb, yc), at(yc, ya), at(yd, yc), at(yb, yd)]
}

/// A quad's shape from its corners `x`, `y` (a, b, c, d) and its edges' cosines `cos`: the
/// squared lengths ([`len2`]) of its edges ab, bc, ca, dc and bd, and the doubled areas
/// ([`area2_i32`]) of its triangles abc and bdc.
#[inline(always)]
pub(super) fn quad_shape(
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
pub(super) fn round_small(x: f32) -> i32 {
    const MAGIC: f32 = 12_582_912.0;
    ((x + MAGIC).to_bits() as i32).wrapping_sub(MAGIC.to_bits() as i32)
}

/// The smallest and largest depth `z` of the valid vertices (`x` not [`INVALID`]; their
/// depths are positive), for the blend's precision; `[inf, -inf]` for none. Over the depths'
/// bits (positive floats order as integers): a reduction that vectorizes (one over `f32::min`
/// does not), compiled for AVX2 where `cpu` says the CPU has it (`i32` min and max are
/// SSE4.1).
pub(super) fn depth_range(cpu: Option<crate::simd::Avx2>, x: &[i32], z: &[f32]) -> [f32; 2] {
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
pub(super) fn row_reach(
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
pub(super) struct Snap {
    pub(super) u: (f32, f32),
    pub(super) v: (f32, f32),
    pub(super) offset: (f32, f32),
    pub(super) size: (f32, f32),
}

impl Snap {
    /// The sub-pixel coordinates `x`, `y` of a row's projected coordinates `u`, `v` and depths
    /// `z` ([`INVALID`] `x`: no vertex), compiled for AVX2 where the CPU has it.
    #[inline(always)]
    pub(super) fn row(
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
    pub(super) fn row_lanes(
        &self,
        (u, v, z): (&[f32], &[f32], &[f32]),
        (xr, yr): (&mut [i32], &mut [i32]),
    ) {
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
pub(super) fn build_mesh(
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
    let poles = crate::synth::method::poles(view);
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
            let v = pole.and_then(|p| {
                crate::synth::method::warp_point(target, (&proj, offset), a * p.point + b)
            });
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
pub(super) fn row_edges(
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
pub(super) fn row_edges_lanes(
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
