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
//! The stages live in their own modules: `mesh` (steps 1 and 2), `raster` (step 3, with the
//! AVX2 and AVX-512 kernels) and `inpaint` (step 4); this module holds the [`Synthesizer`] that
//! runs them and owns their buffers.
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

mod inpaint;
mod mesh;
mod raster;
#[cfg(test)]
mod tests;

use inpaint::*;
use mesh::*;
use raster::*;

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
