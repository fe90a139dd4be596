//! Step 3 of the fast path: the raster and the blend, band by band of target rows: the band
//! buffers and sums, the segments of quads prepared in lanes (AVX-512, AVX2 or plain), the
//! scalar walk in the reference's order with the soft depth test, and the blend into the sums.

use super::*;

/// A band's buffers: one view's warp (colour, depth, quality; quality 0 is no fragment) and
/// the blend's sums.
#[derive(Debug)]
pub(super) struct Band {
    /// Per colour channel.
    pub(super) color: [Vec<f32>; 3],
    pub(super) depth: Vec<f32>,
    pub(super) quality: Vec<f32>,
    pub(super) sums: Sums,
    /// The sums hold no view yet: the next view's sums overwrite them (no pass that clears
    /// them first).
    pub(super) empty: bool,
}

/// How a frame blends (step 4 of the synthesizer's docs): in `f32` sums where every weight
/// provably fits `f32`'s range, else in `f64` (the reference's precision).
#[derive(Clone, Copy, Debug)]
pub(super) enum Blend {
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
    pub(super) fn of(weight: BlendWeight, [z_min, z_max]: [f32; 2]) -> Self {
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
pub(super) trait Sum:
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
pub(super) struct SumsOf<T> {
    pub(super) c: [Vec<T>; 3],
    pub(super) z: Vec<T>,
    pub(super) w: Vec<T>,
}

impl<T: Sum> SumsOf<T> {
    pub(super) fn new(n: usize) -> Self {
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
    pub(super) fn add<const FIRST: bool>(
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
    pub(super) fn resolve(&self, color: &mut [f32], depth: &mut [f32], covered: &mut [bool]) {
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
pub(super) enum Sums {
    F32(SumsOf<f32>),
    F64(SumsOf<f64>),
}

impl Band {
    pub(super) fn new(n: usize) -> Self {
        Self {
            color: std::array::from_fn(|_| vec![0.0; n]),
            depth: vec![0.0; n],
            quality: vec![0.0; n],
            sums: Sums::F32(SumsOf::new(n)),
            empty: true,
        }
    }

    /// Empties the sums (see [`Band::empty`]), in the precision of `blend`.
    pub(super) fn clear_sums(&mut self, blend: Blend) {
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
    pub(super) fn accumulate(&mut self, cpu: Option<crate::simd::Avx2>, m: usize, blend: Blend) {
        #[cfg(target_arch = "x86_64")]
        if let Some(cpu) = cpu {
            return avx2::accumulate(cpu, self, m, blend);
        }
        let _ = cpu;
        self.accumulate_lanes(m, blend);
    }

    #[inline(always)]
    pub(super) fn accumulate_lanes(&mut self, m: usize, blend: Blend) {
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
    pub(super) fn resolve(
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
    pub(super) fn resolve_lanes(&self, color: &mut [f32], depth: &mut [f32], covered: &mut [bool]) {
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
pub(super) struct Setup {
    pub(super) inv_area: f32,
    pub(super) z: [f32; 3],
    pub(super) col: [[f32; 3]; 3],
    pub(super) q: f32,
}

/// What is known of a quad's triangle: not yet looked at, not drawn, or set up.
pub(super) const UNKNOWN: u8 = 0;
pub(super) const SKIP: u8 = 1;
pub(super) const READY: u8 = 2;

/// A quad's two triangles: their states and setups.
pub(super) struct Tris {
    pub(super) state: [u8; 2],
    pub(super) setup: [Setup; 2],
}

/// A band's warp buffers as slices of one length, so that a fragment's write checks its
/// pixel's index once (not once per buffer).
pub(super) struct Warp<'a> {
    pub(super) color: [&'a mut [f32]; 3],
    pub(super) depth: &'a mut [f32],
    pub(super) quality: &'a mut [f32],
}

impl Band {
    pub(super) fn warp(&mut self) -> Warp<'_> {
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
pub(super) fn fragment(band: &mut Warp<'_>, i: usize, e: [i64; 3], s: &Setup) {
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
pub(super) fn write(band: &mut Warp<'_>, i: usize, z: f32, q: f32, c: [f32; 3]) {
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
pub(super) struct Rows {
    pub(super) x: [[i32; SEGMENT + 1]; 2],
    pub(super) y: [[i32; SEGMENT + 1]; 2],
    pub(super) z: [[f32; SEGMENT + 1]; 2],
    /// Per colour channel, top and bottom.
    pub(super) c: [[[f32; SEGMENT + 1]; 2]; 3],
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
    pub(super) fn load(&mut self, m: &Mesh, img: &[f32], (qx0, qy, n): (usize, usize, usize)) {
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
pub(super) fn corners(
    w: usize,
    row: usize,
    qx0: usize,
    n: usize,
) -> (std::ops::Range<usize>, usize) {
    let base = row * w;
    let (a, b) = (base + qx0, base + qx0 + n);
    (a..b, if qx0 + n == w { base } else { b })
}

/// Copies a vertex attribute `src` at the corners `(span, last)` ([`corners`]) into lanes.
#[inline(always)]
pub(super) fn copy_corners<T: Copy>(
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
pub(super) fn copy_lanes<T: Copy>(dst: &mut [T; SEGMENT + 1], src: &[T]) {
    match <&[T; SEGMENT]>::try_from(src) {
        Ok(src) => dst[..SEGMENT].copy_from_slice(src),
        Err(_) => dst[..src.len()].copy_from_slice(src),
    }
}

/// The lanes as the bits of a word (lane `k`, bit `k`), eight at a time: a word of eight 0/1
/// bytes times `0x0102_0408_1020_4080` collects them in its top byte.
#[inline(always)]
pub(super) fn bits(lanes: &[bool; SEGMENT]) -> u64 {
    let mut out = 0;
    for (i, chunk) in lanes.chunks_exact(8).enumerate() {
        let b = u64::from_le_bytes(std::array::from_fn(|j| u8::from(chunk[j])));
        out |= (b.wrapping_mul(0x0102_0408_1020_4080) >> 56) << (8 * i);
    }
    out
}

/// What [`prepare`] needs of the band, the target and the view.
pub(super) struct Limits<'a> {
    /// The band's first and past-the-last target rows.
    pub(super) r0: i32,
    pub(super) r1: i32,
    /// The target's width in pixels.
    pub(super) tw: i32,
    /// Half a 360-degree target's width in sub-pixels (`i32::MAX` for other targets): a quad
    /// wider than this crosses the seam.
    pub(super) half_seam: i32,
    /// The edge metric's cosines ([`EdgeMetric::cos`]; empty: none).
    pub(super) cos: &'a [f32],
    /// [`MAX_STRETCH`] medians, and the median, in target pixels.
    pub(super) cutoff: f32,
    pub(super) median: f32,
}

/// A segment's quads, prepared by [`prepare`]: their corners and bounds ([`Geometry`]), both
/// triangles' setups ([`Setups`]), and the fragments of the small quads ([`Candidates`], one
/// per candidate pixel centre). Each stage is a function of its own, so that the compiler knows
/// its inputs and outputs apart and vectorizes its loop.
pub(super) struct Prep {
    pub(super) rows: Rows,
    pub(super) geo: Geometry,
    pub(super) cos: Cosines,
    pub(super) setups: Setups,
    /// The box's first centre, and its second (right or below) if it has one.
    pub(super) cand: [Candidates; 2],
}

/// Per quad lane: the corners (a missing `a` or `d` replaced by `b`, as the bounds need) and
/// which path draws the quad.
#[derive(bytemuck::Zeroable)]
pub(super) struct Geometry {
    pub(super) x: [[i32; SEGMENT]; 4],
    pub(super) y: [[i32; SEGMENT]; 4],
    pub(super) valid_a: [bool; SEGMENT],
    pub(super) valid_d: [bool; SEGMENT],
    /// Boxes of more than two centres, or across the seam: [`Drawer::quad`].
    pub(super) many: [bool; SEGMENT],
    /// Across a 360-degree target's seam (its corners' lengths are not the triangles').
    pub(super) wide: [bool; SEGMENT],
    /// Not wide, and under 128 pixels wide and tall: the lanes' `i32` areas are exact, so
    /// [`Setups`] serve the general path too.
    pub(super) fits: [bool; SEGMENT],
    /// The others with a centre in the band and the target: drawn from [`Candidates`].
    pub(super) small: [bool; SEGMENT],
    /// The box's first centre, and whether it has a second column and row.
    pub(super) x0: [i32; SEGMENT],
    pub(super) y0: [i32; SEGMENT],
    pub(super) more_x: [bool; SEGMENT],
    pub(super) more_y: [bool; SEGMENT],
    /// The edge metric's cosine index of edges ab, bc, ca, dc, bd.
    pub(super) cos_at: [[i32; SEGMENT]; 5],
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
    pub(super) fn corners(&self, k: usize) -> [V; 4] {
        [0, 1, 2, 3].map(|j| V {
            x: self.x[j][k] as i64,
            y: self.y[j][k] as i64,
        })
    }
}

/// The edge metric's cosines at [`Geometry::cos_at`] (1 on perspective targets).
pub(super) struct Cosines(pub(super) [[f32; SEGMENT]; 5]);

impl Default for Cosines {
    fn default() -> Self {
        Self([[1.0; SEGMENT]; 5])
    }
}

/// Per quad lane and triangle (abc, bdc): drawn at all, `1 / area2`, quality.
#[derive(bytemuck::Zeroable)]
pub(super) struct Setups {
    pub(super) drawn: [[bool; SEGMENT]; 2],
    /// Of any quad: the triangle has its corners and, if the quad [`Geometry::fits`], is not
    /// stretched beyond the cutoff (the others are measured by [`Drawer::setup`]). A large
    /// quad with neither is not drawn at all: such quads span depth discontinuities, and their
    /// boxes held about half the centres the general path tested.
    pub(super) live: [[bool; SEGMENT]; 2],
    pub(super) inv_area: [[f32; SEGMENT]; 2],
    pub(super) q: [[f32; SEGMENT]; 2],
}

/// One candidate pixel centre per quad lane: whether it is a fragment, and its band pixel,
/// depth, quality and colour.
#[derive(bytemuck::Zeroable)]
pub(super) struct Candidates {
    pub(super) frag: [bool; SEGMENT],
    pub(super) at: [u32; SEGMENT],
    pub(super) z: [f32; SEGMENT],
    pub(super) q: [f32; SEGMENT],
    pub(super) c: [[f32; SEGMENT]; 3],
}

/// [`prepare_lanes`], compiled for AVX-512 or AVX2 where `cpu` has it.
#[inline(always)]
pub(super) fn prepare(cpu: Kernels, src: &Source<'_>, l: &Limits<'_>, out: &mut Prep) {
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
pub(super) struct Kernels {
    pub(super) avx2: Option<crate::simd::Avx2>,
    pub(super) avx512: Option<crate::simd::Avx512>,
}

/// The edge metric's cosines `cos` at the indices `at` (each within `cos`), in a scalar
/// loop (AVX2's gathers were slower).
#[inline(always)]
pub(super) fn cosines(cos: &[f32], at: &[[i32; SEGMENT]; 5], out: &mut Cosines) {
    for (c, at) in out.0.iter_mut().zip(at) {
        for (c, &i) in c.iter_mut().zip(at) {
            *c = cos[i as usize];
        }
    }
}

/// A segment of a view's mesh: the `n` quads from `(qx0, qy)`, and the segment drawn after
/// it, if any (the AVX2 build fetches its rows into the cache meanwhile).
pub(super) struct Source<'a> {
    pub(super) mesh: &'a Mesh,
    pub(super) img: &'a [f32],
    pub(super) qx0: usize,
    pub(super) qy: usize,
    pub(super) n: usize,
    pub(super) next: Option<(usize, usize)>,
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
pub(super) mod avx2 {
    use super::*;

    prepare_kernels!(crate::simd::Avx2, "avx2");

    /// Asks the cache for the rows of the segment at `(qx0, qy)`: the mesh is streamed from
    /// memory, a segment's rows are too short for the hardware prefetcher, and without this
    /// the loads of a segment's first vertices wait on memory.
    #[target_feature(enable = "avx2")]
    pub(in crate::synth::fast) fn prefetch(m: &Mesh, img: &[f32], (qx0, qy): (usize, usize)) {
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
    pub(in crate::synth::fast) fn accumulate(
        _cpu: crate::simd::Avx2,
        band: &mut Band,
        m: usize,
        blend: Blend,
    ) {
        #[target_feature(enable = "avx2")]
        fn run(band: &mut Band, m: usize, blend: Blend) {
            band.accumulate_lanes(m, blend);
        }
        // SAFETY: the token exists only where the CPU has AVX2.
        unsafe { run(band, m, blend) }
    }

    /// [`Band::resolve`] in AVX2, which `_cpu` proves the CPU can run.
    pub(in crate::synth::fast) fn resolve(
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
    pub(in crate::synth::fast) fn row_edges(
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
pub(super) mod avx512 {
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
pub(super) fn area2_i32(ax: i32, ay: i32, bx: i32, by: i32, cx: i32, cy: i32) -> i32 {
    (bx.wrapping_sub(ax))
        .wrapping_mul(cy.wrapping_sub(ay))
        .wrapping_sub((by.wrapping_sub(ay)).wrapping_mul(cx.wrapping_sub(ax)))
}

/// [`first_centre`] in `i32`.
#[inline(always)]
pub(super) fn first_centre_i32(m: i32) -> i32 {
    (m - HALF as i32 + S as i32 - 1) >> SHIFT
}

/// [`last_centre`] in `i32`.
#[inline(always)]
pub(super) fn last_centre_i32(m: i32) -> i32 {
    (m - HALF as i32) >> SHIFT
}

/// [`top_left`] in `i32`.
#[inline(always)]
pub(super) fn top_left_i32(px: i32, py: i32, qx: i32, qy: i32) -> bool {
    let (dx, dy) = (qx.wrapping_sub(px), qy.wrapping_sub(py));
    ((dy == 0) & (dx > 0)) | (dy < 0)
}

/// The segment's quads in branch-free loops over their lanes (they vectorize), so that scalar
/// code only writes fragments: the bounds of [`Drawer::quad`]; for the small quads, both
/// triangles' setups (stretch, quality, area) and, per candidate pixel centre, the inside test
/// of [`Drawer::draw`] with its fill rule and the interpolated depth and colour.
#[inline(always)]
pub(super) fn prepare_lanes(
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
pub(super) fn geometry(rows: &Rows, l: &Limits<'_>, out: &mut Geometry) {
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
pub(super) fn setups(g: &Geometry, cos: &Cosines, l: &Limits<'_>, out: &mut Setups) {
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
pub(super) fn candidates(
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
pub(super) fn interpolate(rows: &[[f32; SEGMENT + 1]; 2], k: usize, t1: bool, l: [f32; 3]) -> f32 {
    let [top, bottom] = rows;
    let (w0, w1) = if t1 {
        (top[k + 1], bottom[k + 1])
    } else {
        (top[k], top[k + 1])
    };
    l[0] * w0 + l[1] * w1 + l[2] * bottom[k]
}

/// One band's view of the target and one view's mesh: what a quad needs to draw itself.
pub(super) struct Drawer<'a> {
    pub(super) mesh: &'a Mesh,
    /// The CPU features its lanes run with.
    pub(super) cpu: Kernels,
    pub(super) img: &'a [f32],
    pub(super) metric: &'a EdgeMetric,
    /// Target width in pixels.
    pub(super) tw: i64,
    /// The target's width in sub-pixels when it spans 360 degrees.
    pub(super) seam: Option<i64>,
    pub(super) r0: i64,
    pub(super) r1: i64,
    pub(super) cutoff: f32,
    pub(super) median: f32,
}

impl Drawer<'_> {
    /// Draws the quads of the segments `segs`, in order.
    #[inline(never)]
    pub(super) fn segments(&self, band: &mut Band, segs: &[u32]) {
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
    pub(super) fn quad(&self, band: &mut Warp<'_>, v: &[V; 4], idx: &[usize; 4], mut tris: Tris) {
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
    pub(super) fn draw(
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
    pub(super) fn setup(&self, pts: [V; 3], idx: &[usize; 4], t: usize, out: &mut Setup) -> bool {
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
