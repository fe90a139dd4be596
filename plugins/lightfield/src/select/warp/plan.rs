//! The fast warp: a cloud's ray tables folded with one target's transform (`WarpPlan`), rows of
//! points formed and projected in `f32` loops that vectorize (`RowProjection`, `Projector`).

use super::angles::*;
use super::*;

/// One cloud's warp into one target, in `f32`: the transformed ray tables and the target's
/// projection ([`Camera::project`]) to the bit index of the mask pixel.
pub(super) struct WarpPlan {
    /// `A c(x)` per column, by coordinate.
    pub(super) col: [Vec<f32>; 3],
    /// `s(y)` and `t(y) A e_z` per row.
    pub(super) row_scale: Vec<f32>,
    pub(super) row_add: Vec<[f32; 3]>,
    /// `b`.
    pub(super) offset: [f32; 3],
    pub(super) proj: Projector,
}

impl WarpPlan {
    /// The plan of the rays `rays` of `camera` (sampled every `d` pixels) into `target`.
    pub(super) fn new(
        camera: &Camera,
        rays: &Rays,
        d: usize,
        target: &Camera,
        words_per_row: usize,
        miss: u32,
    ) -> Self {
        let (a, b) = relative_transform(camera, target);
        let cols: Vec<DVec3> = rays.col_dir.iter().map(|&c| a * c).collect();
        let f32s = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32];
        Self {
            col: [0, 1, 2].map(|k| cols.iter().map(|c| c[k] as f32).collect()),
            row_scale: rays.row_scale.iter().map(|&s| s as f32).collect(),
            row_add: rays.row_z.iter().map(|&t| f32s(a.z_axis * t)).collect(),
            offset: f32s(b),
            proj: Projector::new(target, d, words_per_row, miss),
        }
    }

    /// Sampled row `by`, of depths `depth` (`NaN` where invalid), with the plan's tables.
    pub(super) fn input<'a>(&'a self, depth: &'a [f32], by: usize) -> RowInput<'a> {
        let n = depth.len();
        RowInput {
            depth,
            col: [&self.col[0][..n], &self.col[1][..n], &self.col[2][..n]],
            scale: self.row_scale[by],
            add: self.row_add[by],
            offset: self.offset,
        }
    }

    /// The mask bit index of each point of row `by`, the plan's `miss` index for points that
    /// miss.
    pub(super) fn row(&self, cloud: &PointCloud, by: usize, out: &mut [u32], scratch: &mut [f32]) {
        let n = cloud.cols;
        let row = self.input(&cloud.depth[by * n..(by + 1) * n], by);
        self.proj
            .indices(&row, &mut out[..n], &mut scratch[..3 * n]);
    }
}

/// A view's rows projected to continuous pixel coordinates of a camera, in `f32`: the fast
/// path of [`Camera::project`] for whole rows (the same tables and `atan2` as
/// [`PointCloud::warp`]), used by the synthesizer's fast path on every pixel of a view. It
/// reads the view's depth map row by row, so no cloud (a copy of the depth map) is built.
pub(crate) struct RowProjection {
    plan: WarpPlan,
    erp: bool,
    cols: usize,
}

impl RowProjection {
    /// The projection of the pixels of `view` (a reference camera) into `camera`.
    pub(crate) fn new(view: &Camera, camera: &Camera) -> Self {
        Self {
            plan: WarpPlan::new(view, &Rays::new(view, 1), 1, camera, 0, u32::MAX),
            erp: matches!(camera.projection, Projection::Equirect { .. }),
            cols: view.width(),
        }
    }

    /// For each pixel of row `by`, whose depths (metres, as [`Camera::unproject`] takes them;
    /// invalid where not finite and positive) are `depth_row`: its continuous pixel
    /// coordinates `(u, v)` (`u` is `NaN` where [`Camera::project`] gives `None` or the depth
    /// is invalid; equirectangular `u` is not range-checked, `v` is not checked at all) and
    /// its depth in the camera's convention (radial for equirectangular, forward for
    /// perspective). `scratch` holds three times a row.
    pub(crate) fn row(
        &self,
        depth_row: &[f32],
        by: usize,
        u: &mut [f32],
        v: &mut [f32],
        depth: &mut [f32],
        scratch: &mut [f32],
    ) {
        let n = self.cols;
        let (clean, rest) = scratch[..3 * n].split_at_mut(n);
        for (c, &z) in clean.iter_mut().zip(&depth_row[..n]) {
            *c = valid_or_nan(z);
        }
        let row = self.plan.input(clean, by);
        row.depths(&mut depth[..n], self.erp);
        let (s2, flags) = rest.split_at_mut(n);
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
pub(super) struct RowInput<'a> {
    depth: &'a [f32],
    col: [&'a [f32]; 3],
    scale: f32,
    add: [f32; 3],
    offset: [f32; 3],
}

/// A target camera's camera-space-to-mask-pixel map in `f32`.
pub(super) struct Projector {
    pub(super) kind: Kind,
    /// Image size, pixels.
    pub(super) w: f32,
    pub(super) h: f32,
    /// `1 / d`, and the mask's last column / row and its row stride in bits.
    pub(super) inv_d: f32,
    pub(super) last_x: u32,
    pub(super) last_y: u32,
    pub(super) stride_bits: u32,
    /// The index given to points that miss.
    pub(super) miss: u32,
}

#[derive(Clone, Copy)]
pub(super) enum Kind {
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
    pub(super) fn new(target: &Camera, d: usize, words_per_row: usize, miss: u32) -> Self {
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
    pub(super) fn indices(&self, row: &RowInput, out: &mut [u32], scratch: &mut [f32]) {
        let n = out.len();
        let (s1, rest) = scratch[..3 * n].split_at_mut(n);
        let (s2, flags) = rest.split_at_mut(n);
        self.dispatch::<true>(row, out, s1, s2, flags);
    }

    /// The continuous pixel coordinates of each point: `u` (as `f32` bits) in `u_bits`, `NaN`
    /// for points that miss, and `v` in `v`; `s2` and `flags` are scratch, as long as `v`.
    pub(super) fn pixels(
        &self,
        row: &RowInput,
        u_bits: &mut [u32],
        v: &mut [f32],
        s2: &mut [f32],
        flags: &mut [f32],
    ) {
        self.dispatch::<false>(row, u_bits, v, s2, flags);
    }

    pub(super) fn dispatch<const INDEX: bool>(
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
    pub(super) fn project_with<const INDEX: bool>(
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
    pub(super) fn project_avx2<const INDEX: bool>(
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
    pub(super) fn project_generic<const INDEX: bool>(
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
    pub(super) fn each<const INDEX: bool>(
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
    pub(super) fn index(&self, u: f32, v: f32, ok: bool) -> u32 {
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
    pub(super) fn point(&self, i: usize) -> (f32, f32, f32) {
        let z = self.depth[i];
        let (s, [ax, ay, az], [bx, by, bz]) = (self.scale, self.add, self.offset);
        (
            z * (s * self.col[0][i] + ax) + bx,
            z * (s * self.col[1][i] + ay) + by,
            z * (s * self.col[2][i] + az) + bz,
        )
    }

    /// Each point's depth in the target: its distance from the centre (`radial`, as
    /// equirectangular cameras measure it) or its forward coordinate `x`. Compiled for AVX2
    /// where the CPU has it.
    pub(super) fn depths(&self, out: &mut [f32], radial: bool) {
        #[cfg(target_arch = "x86_64")]
        if let Some(cpu) = crate::simd::Avx2::detect() {
            #[target_feature(enable = "avx2")]
            fn run(row: &RowInput<'_>, out: &mut [f32], radial: bool) {
                row.depths_lanes(out, radial);
            }
            let _ = cpu;
            // SAFETY: the token exists only where the CPU has AVX2.
            return unsafe { run(self, out, radial) };
        }
        self.depths_lanes(out, radial);
    }

    /// [`Self::depths`] over zipped slices, a loop without bounds checks that vectorizes (an
    /// indexed loop over [`Self::point`] ran scalar, its square roots one at a time).
    #[inline(always)]
    fn depths_lanes(&self, out: &mut [f32], radial: bool) {
        let (s, [ax, ay, az], [bx, by, bz]) = (self.scale, self.add, self.offset);
        let [cx, cy, cz] = self.col;
        let it = out
            .iter_mut()
            .zip(self.depth)
            .zip(cx.iter().zip(cy).zip(cz));
        if radial {
            for ((o, &z), ((&cx, &cy), &cz)) in it {
                let (x, y, w) = (
                    z * (s * cx + ax) + bx,
                    z * (s * cy + ay) + by,
                    z * (s * cz + az) + bz,
                );
                *o = (x * x + y * y + w * w).sqrt();
            }
        } else {
            for ((o, &z), ((&cx, _), _)) in it {
                *o = z * (s * cx + ax) + bx;
            }
        }
    }
}
