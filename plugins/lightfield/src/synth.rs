//! View synthesis from reference views with depth, in the manner of MPEG's Reference View
//! Synthesizer (RVS 4; thesis 2.3.1 and 4.1.2): the selected views of a 3DoF+ capture become
//! the image the viewer sees at their head pose.
//!
//! [`synthesize_reference`] is the straightforward reference (one thread, clear code, `f64`);
//! [`synthesize`] and [`Synthesizer`] are the fast path (all cores, bands of target rows that
//! stay in the cache, buffers kept between frames; see [`Synthesizer::synthesize_into`]), held
//! to the reference by the tests. The method, as both implement it:
//!
//! 1. **Warp** each reference view as a triangle mesh: every pixel centre with a valid depth is
//!    a vertex, unprojected with the reference camera and projected with the target's
//!    ([`Camera::unproject`], [`Camera::project`], MPEG conventions); each 2 x 2 quad of
//!    vertices gives two triangles. A full 360-degree reference also joins its last column to
//!    its first (the seam stitch; the poles of a full sphere are stitched too, see below), and a
//!    triangle that straddles a 360-degree target's seam is
//!    drawn on both sides. Triangles with a vertex the target cannot see (behind a perspective
//!    camera, more than a few pixels outside an equirectangular range) or whose winding flips
//!    (seen from behind) are dropped; triangles across the edge of a partial equirectangular
//!    target are drawn up to the edge.
//! 2. **Rasterize** at pixel centres with barycentric interpolation of colour and depth.
//!    Vertices are snapped to 1/256 pixel and edge functions are exact integers with the
//!    top-left fill rule, so a pixel centre on an edge shared by two triangles is drawn once
//!    and never missed.
//! 3. **Triangle quality** from stretch, as RVS: `q = clamp(10000 - 1000 L, 1, 10000)` with `L`
//!    the longest edge, measured against the view's median triangle (scaled to RVS's
//!    same-resolution diagonal of sqrt 2 pixels, so a target of another resolution keeps the
//!    formula's meaning; on equirectangular targets horizontal steps count times the cosine
//!    of the latitude, so triangles near a pole are not taken for stretched), so the long
//!    triangles that span a depth discontinuity lose to real
//!    surfaces. A triangle more than [`MAX_STRETCH`] times the median is not drawn at all:
//!    where RVS would smear foreground and background colours across a disocclusion, this
//!    leaves a hole for the other views or the inpainting. Within one view a soft depth test
//!    keeps a new fragment when `(z_new / z_old)^3 q_old < q_new` (the nearer wins unless it is
//!    much worse).
//! 4. **Blend** the warped views with weights `(q / z)^BlendingFactor` (RVS's default
//!    factor 5): near, well-sampled surfaces dominate. Views are processed in a canonical order
//!    (by name, then pose), so the result does not depend on the order of the inputs.
//! 5. **Inpaint** what no view covers ([`Inpaint`]): by default from the background side of each
//!    hole (the nearest covered pixels left, right, above and below; of those, the ones whose
//!    depth is within 5 % of the farthest are averaged, inverse-distance weighted), because a
//!    disocclusion hole uncovers what lies behind the foreground that caused it; RVS's own fill
//!    from the nearest covered pixel is [`Inpaint::Nearest`].
//!
//! Outputs ([`Synthesis`]): colour, depth (metres, the target camera's convention: radial for
//! equirectangular, forward for perspective) and the coverage mask before inpainting.
//!
//! The poles of a full-sphere (360 x 180 degree) reference are stitched too: above the first
//! row's pixel centres and below the last's there is no sample, so each pole is a vertex
//! straight up (down) at the mean depth of that row, coloured with its mean colour, joined to
//! the row by a fan of triangles; a target looking up or down at the rig's poles has no hole
//! there. Known limit: a triangle around a 360 x 180-degree *target's* own pole is no triangle
//! in its equirectangular image, so part of the target's first and last pixel rows can be left
//! to the inpainting (a target pitched 70 degrees inside a Classroom-like rig: 0.47 % of its
//! pixels, all in those two rows).

use crate::error::{Result, SynthError};
use crate::image::RgbImage;
use crate::mpeg::{Camera, Projection, relative_transform};
use glam::{DVec2, DVec3};

/// Sub-pixel precision of rasterized vertices: 1/256 pixel.
const SUBPIXEL: f64 = 256.0;

/// RVS's default `BlendingFactor`.
pub const DEFAULT_BLENDING_FACTOR: f64 = 5.0;

/// One reference view: its camera, colour and depth.
#[derive(Clone, Copy, Debug)]
pub struct SourceView<'a> {
    /// The camera (its resolution must be the images' size).
    pub camera: &'a Camera,
    /// Colour, `W x H` RGB in 0..1.
    pub color: &'a RgbImage,
    /// Depth in metres, row-major `W x H`, in the camera's convention (radial for ERP, forward
    /// for perspective); NaN, infinite or non-positive samples are invalid (no geometry there).
    pub depth: &'a [f32],
}

/// How pixels that no view covers are filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Inpaint {
    /// Left as they are: black, depth `+inf`.
    None,
    /// RVS's fill: the colour and depth of the nearest covered pixel along the row or column.
    Nearest,
    /// From the background side of the hole (the default; see the module docs).
    #[default]
    Background,
}

/// Settings of the synthesizer.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct SynthSettings {
    /// RVS's `BlendingFactor`: the exponent of the blending weight `(q / z)^f`; default 5.
    pub blending_factor: f64,
    /// Hole filling.
    pub inpaint: Inpaint,
}

impl Default for SynthSettings {
    fn default() -> Self {
        Self {
            blending_factor: DEFAULT_BLENDING_FACTOR,
            inpaint: Inpaint::default(),
        }
    }
}

/// A synthesized view.
#[derive(Clone, Debug, PartialEq)]
pub struct Synthesis {
    /// Colour after blending and inpainting.
    pub color: RgbImage,
    /// Depth in metres (the target's convention), blended with the colour's weights; inpainted
    /// pixels take the depth of the pixels they were filled from; `+inf` where nothing is known.
    pub depth: Vec<f32>,
    /// Whether a view covered the pixel (before inpainting), row-major.
    pub covered: Vec<bool>,
}

impl Default for Synthesis {
    /// An empty synthesis (0 x 0), to be filled by [`Synthesizer::synthesize_into`].
    fn default() -> Self {
        Self {
            color: RgbImage::new(0, 0),
            depth: Vec::new(),
            covered: Vec::new(),
        }
    }
}

impl Synthesis {
    /// The fraction of target pixels some view covered (before inpainting), in 0..=1.
    pub fn coverage(&self) -> f64 {
        let n = self.covered.iter().filter(|&&c| c).count();
        n as f64 / self.covered.len().max(1) as f64
    }
}

/// A pole of a full-sphere reference: the camera-space point straight up (or down) at the mean
/// depth of the first (last) row's valid pixels, with their mean colour. Stitching it to that
/// row (a fan of triangles) closes the cap above the first row's pixel centres.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pole {
    point: DVec3,
    color: [f32; 3],
}

/// The two poles (top, bottom) of a full-sphere reference; `None` for other cameras, or for a
/// pole whose row has no valid depth.
fn poles(view: &SourceView<'_>) -> Option<[Option<Pole>; 2]> {
    let c = view.camera;
    if !c.is_full_sphere() {
        return None;
    }
    let (w, h) = (c.width(), c.height());
    let pole = |y: usize, up: f64| {
        let (mut z, mut col, mut n) = (0f64, [0f64; 3], 0usize);
        for x in 0..w {
            let d = view.depth[y * w + x] as f64;
            if d.is_finite() && d > 0.0 {
                z += d;
                let p = view.color.pixel(x, y);
                for k in 0..3 {
                    col[k] += p[k] as f64;
                }
                n += 1;
            }
        }
        (n > 0).then(|| Pole {
            point: DVec3::new(0.0, 0.0, up * z / n as f64),
            color: col.map(|v| (v / n as f64) as f32),
        })
    };
    Some([pole(0, 1.0), pole(h - 1, -1.0)])
}

/// Checks a view against its camera; errors name the view and the field.
fn check_view(v: &SourceView<'_>) -> Result<()> {
    let c = v.camera;
    let name = &c.name;
    let (w, h) = (c.width(), c.height());
    if (v.color.width, v.color.height) != (w, h) {
        return Err(SynthError::ColourSize {
            view: name.clone(),
            found_w: v.color.width,
            found_h: v.color.height,
            width: w,
            height: h,
        }
        .into());
    }
    if v.depth.len() != w * h {
        return Err(SynthError::DepthSize {
            view: name.clone(),
            found: v.depth.len(),
            width: w,
            height: h,
        }
        .into());
    }
    check_depth_range(c)
}

fn check_depth_range(c: &Camera) -> Result<()> {
    let [near, far] = c.depth_range;
    if !(near.is_finite() && near > 0.0 && far > near) {
        return Err(SynthError::DepthRange {
            camera: c.name.clone(),
            near,
            far,
        }
        .into());
    }
    Ok(())
}

/// A warped vertex: target pixel coordinates (snapped to 1/256 pixel, as integers) and depth.
#[derive(Clone, Copy, Debug)]
struct Vertex {
    x: i64,
    y: i64,
    z: f64,
}

/// One view warped into the target: per target pixel the winning fragment's colour, depth and
/// triangle quality (0: no fragment).
struct Warped {
    color: Vec<[f32; 3]>,
    depth: Vec<f64>,
    quality: Vec<f64>,
}

/// Pixels beyond each edge of a partial equirectangular target that vertices may still project
/// to, so that triangles across the edge of its field of view are drawn up to the edge.
const ERP_MARGIN_PX: f64 = 4.0;

/// The camera vertices are projected with: the target itself, or for an equirectangular target
/// that does not span 360 x 180 degrees the same mapping over a range [`ERP_MARGIN_PX`] wider
/// on each open side, with the offset `(dx, dy)` of its pixels from the target's.
fn projection_camera(target: &Camera) -> (Camera, DVec2) {
    let Projection::Equirect {
        hor_range_deg: [h0, h1],
        ver_range_deg: [v0, v1],
    } = target.projection
    else {
        return (target.clone(), DVec2::ZERO);
    };
    let (w, h) = (target.width() as f64, target.height() as f64);
    let (per_x, per_y) = ((h1 - h0) / w, (v1 - v0) / h);
    // Whole pixels, so the extended image keeps the target's degrees per pixel exactly; at most
    // 360 degrees in all, latitudes within +-90 degrees.
    let mx = if target.is_full_360() {
        0.0
    } else {
        ERP_MARGIN_PX
            .min((360.0 - (h1 - h0)) / (2.0 * per_x))
            .max(0.0)
            .floor()
    };
    let top = ERP_MARGIN_PX.min((90.0 - v1) / per_y).max(0.0).floor();
    let bottom = ERP_MARGIN_PX.min((v0 + 90.0) / per_y).max(0.0).floor();
    let mut ext = target.clone();
    ext.projection = Projection::Equirect {
        hor_range_deg: [h0 - mx * per_x, h1 + mx * per_x],
        ver_range_deg: [v0 - bottom * per_y, v1 + top * per_y],
    };
    ext.resolution = [(w + 2.0 * mx) as u32, (h + top + bottom) as u32];
    (ext, DVec2::new(mx, top))
}

/// The warped vertex of reference pixel `(x, y)`, if it has a valid depth the target can see.
fn warp_vertex(
    view: &SourceView<'_>,
    target: &Camera,
    (proj, offset): (&Camera, DVec2),
    a: glam::DMat3,
    b: DVec3,
    x: usize,
    y: usize,
) -> Option<Vertex> {
    let c = view.camera;
    let z = view.depth[y * c.width() + x] as f64;
    if !(z.is_finite() && z > 0.0) {
        return None;
    }
    let p = c.unproject(DVec2::new(x as f64 + 0.5, y as f64 + 0.5), z);
    warp_point(target, (proj, offset), a * p + b)
}

/// The warped vertex of a point in the target's camera space, if the target can see it.
fn warp_point(target: &Camera, (proj, offset): (&Camera, DVec2), q: DVec3) -> Option<Vertex> {
    let (px, depth) = proj.project(q)?;
    let px = px - offset;
    // Far outside the image (a perspective target's near-plane blow-up): no useful triangle,
    // and the integer edge functions stay far from overflow.
    let (tw, th) = (target.width() as f64, target.height() as f64);
    if !((-2.0 * tw..=3.0 * tw).contains(&px.x) && (-2.0 * th..=3.0 * th).contains(&px.y)) {
        return None;
    }
    Some(Vertex {
        x: (px.x * SUBPIXEL).round() as i64,
        y: (px.y * SUBPIXEL).round() as i64,
        z: depth,
    })
}

/// Twice the signed area of a triangle in sub-pixel units (positive: the reference's winding).
fn area2(a: Vertex, b: Vertex, c: Vertex) -> i64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// Whether a pixel centre exactly on the edge `p -> q` belongs to the triangle (top-left rule
/// for triangles of positive [`area2`] in y-down pixel coordinates: top edges run to the right,
/// left edges run up).
fn top_left(p: Vertex, q: Vertex) -> bool {
    let (dx, dy) = (q.x - p.x, q.y - p.y);
    (dy == 0 && dx > 0) || dy < 0
}

impl Warped {
    fn new(n: usize) -> Self {
        Self {
            color: vec![[0.0; 3]; n],
            depth: vec![f64::INFINITY; n],
            quality: vec![0.0; n],
        }
    }

    /// Rasterizes one triangle (positive area) with vertex colours `col`, quality `q`, shifted by
    /// `dx` pixels, with the soft depth test.
    fn raster(&mut self, target: &Camera, v: [Vertex; 3], col: [[f32; 3]; 3], q: f64, dx: i64) {
        let (w, h) = (target.width() as i64, target.height() as i64);
        let v = v.map(|p| Vertex {
            x: p.x + dx * SUBPIXEL as i64,
            ..p
        });
        let area = area2(v[0], v[1], v[2]);
        debug_assert!(area > 0);
        let s = SUBPIXEL as i64;
        let half = s / 2;
        // Pixels whose centre (i + 0.5) can lie inside the bounding box.
        let lo = |m: i64| (m - half).div_euclid(s).max(0);
        let hi = |m: i64, n: i64| ((m - half).div_euclid(s) + 1).min(n - 1);
        let (x0, x1) = (
            lo(v[0].x.min(v[1].x).min(v[2].x)),
            hi(v[0].x.max(v[1].x).max(v[2].x), w),
        );
        let (y0, y1) = (
            lo(v[0].y.min(v[1].y).min(v[2].y)),
            hi(v[0].y.max(v[1].y).max(v[2].y), h),
        );
        let edges = [(1, 2), (2, 0), (0, 1)];
        let bias: [i64; 3] = edges.map(|(i, j)| if top_left(v[i], v[j]) { 0 } else { -1 });
        for py in y0..=y1 {
            let cy = py * s + half;
            for px in x0..=x1 {
                let cx = px * s + half;
                let p = Vertex {
                    x: cx,
                    y: cy,
                    z: 0.0,
                };
                // e[k]: twice the area of the sub-triangle opposite vertex k.
                let e = edges.map(|(i, j)| area2(v[i], v[j], p));
                if (0..3).any(|k| e[k] + bias[k] < 0) {
                    continue;
                }
                let l = e.map(|e| e as f64 / area as f64);
                let z = l[0] * v[0].z + l[1] * v[1].z + l[2] * v[2].z;
                let i = (py * w + px) as usize;
                let (z_old, q_old) = (self.depth[i], self.quality[i]);
                if q_old > 0.0 && (z / z_old).powi(3) * q_old >= q {
                    continue;
                }
                let mut c = [0f32; 3];
                for (k, ck) in c.iter_mut().enumerate() {
                    *ck = (l[0] * col[0][k] as f64
                        + l[1] * col[1][k] as f64
                        + l[2] * col[2][k] as f64) as f32;
                }
                self.color[i] = c;
                self.depth[i] = z;
                self.quality[i] = q;
            }
        }
    }
}

/// How edge lengths are measured in a target: in pixels, except that on an equirectangular
/// target horizontal steps are scaled by the cosine of the latitude (an ERP pixel near a pole
/// spans a small angle), so that a triangle is long only where it spans a long arc.
#[derive(Clone, Copy, Debug)]
enum Metric {
    Pixels,
    /// Latitude `theta(y) = top - per_px * y` in radians.
    Equirect {
        top: f64,
        per_px: f64,
    },
}

impl Metric {
    fn of(target: &Camera) -> Self {
        match target.projection {
            Projection::Perspective { .. } => Self::Pixels,
            Projection::Equirect { ver_range_deg, .. } => Self::Equirect {
                top: ver_range_deg[1].to_radians(),
                per_px: (ver_range_deg[1] - ver_range_deg[0]).to_radians() / target.height() as f64,
            },
        }
    }

    /// The longest edge of a triangle, in (latitude-corrected) target pixels.
    fn longest_edge(self, v: &[Vertex; 3]) -> f64 {
        let len = |a: Vertex, b: Vertex| {
            let (mut dx, dy) = ((a.x - b.x) as f64 / SUBPIXEL, (a.y - b.y) as f64 / SUBPIXEL);
            if let Self::Equirect { top, per_px } = self {
                let y = (a.y + b.y) as f64 / (2.0 * SUBPIXEL);
                dx *= (top - per_px * y).cos().abs();
            }
            (dx * dx + dy * dy).sqrt()
        };
        len(v[0], v[1]).max(len(v[1], v[2])).max(len(v[2], v[0]))
    }
}

/// A triangle whose longest edge is more than this many times the view's median is stretched
/// across a depth discontinuity (or seen at a far more grazing angle than in the reference):
/// it is not drawn, and what it would have covered is a hole for the other views or the
/// inpainting to fill.
pub const MAX_STRETCH: f64 = 4.0;

/// Triangle quality from its stretch, RVS's `clamp(10000 - 1000 L, 1, 10000)` with the longest
/// edge `L` measured in units of the view's median triangle scaled to RVS's same-resolution
/// diagonal (sqrt 2 pixels), so that a target of another resolution than the reference does
/// not lower every triangle's quality alike.
fn quality(longest: f64, median: f64) -> f64 {
    let l = longest / median * std::f64::consts::SQRT_2;
    (10000.0 - 1000.0 * l).clamp(1.0, 10000.0)
}

/// [`quality`] in `f32`, for the fast path's lanes.
#[inline(always)]
fn quality_f32(longest: f32, median: f32) -> f32 {
    let l = longest / median * std::f32::consts::SQRT_2;
    (10000.0 - 1000.0 * l).clamp(1.0, 10000.0)
}

/// A view's warped vertex grid: its rows, with a row of copies of each pole vertex above and
/// below on a full-sphere reference (so the quads between a pole row and the image's first or
/// last row are the pole's fan: one of their two triangles is degenerate and dropped).
struct Grid {
    w: usize,
    rows: usize,
    /// Rows added above the image's first row (1 on a full-sphere reference, else 0).
    row0: usize,
    verts: Vec<Option<Vertex>>,
    poles: [Option<Pole>; 2],
}

impl Grid {
    fn new(view: &SourceView<'_>, target: &Camera) -> Self {
        let c = view.camera;
        let (w, h) = (c.width(), c.height());
        let (a, b) = relative_transform(c, target);
        let (proj, offset) = projection_camera(target);
        let image = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| warp_vertex(view, target, (&proj, offset), a, b, x, y));
        match poles(view) {
            None => Self {
                w,
                rows: h,
                row0: 0,
                verts: image.collect(),
                poles: [None, None],
            },
            Some(poles) => {
                let pole_row = |p: Option<Pole>| {
                    let v = p.and_then(|p| warp_point(target, (&proj, offset), a * p.point + b));
                    std::iter::repeat_n(v, w)
                };
                Self {
                    w,
                    rows: h + 2,
                    row0: 1,
                    verts: pole_row(poles[0])
                        .chain(image)
                        .chain(pole_row(poles[1]))
                        .collect(),
                    poles,
                }
            }
        }
    }

    /// The colour of grid vertex `(x, row)`.
    fn color(&self, view: &SourceView<'_>, x: usize, row: usize) -> [f32; 3] {
        let h = view.camera.height();
        if row < self.row0 {
            self.poles[0].map_or([0.0; 3], |p| p.color)
        } else if row >= self.row0 + h {
            self.poles[1].map_or([0.0; 3], |p| p.color)
        } else {
            view.color.pixel(x, row - self.row0)
        }
    }
}

/// Calls `f` with every drawable triangle of a warped mesh (steps 1 of the module docs): its
/// vertices (unwrapped across a 360-degree target's seam), the vertex colours and the
/// horizontal shifts (in target widths) to draw it at.
fn for_each_triangle(
    view: &SourceView<'_>,
    grid: &Grid,
    target: &Camera,
    mut f: impl FnMut([Vertex; 3], [[f32; 3]; 3], &[i64]),
) {
    let c = view.camera;
    let w = grid.w;
    let target_360 = target.is_full_360();
    let tw = target.width() as i64 * SUBPIXEL as i64;
    // Columns of quads: the last one joins column W-1 to column 0 on a 360-degree reference.
    let quads_x = if c.is_full_360() {
        w
    } else {
        w.saturating_sub(1)
    };
    for y in 0..grid.rows.saturating_sub(1) {
        for x in 0..quads_x {
            let x1 = (x + 1) % w;
            let idx = [(x, y), (x1, y), (x, y + 1), (x1, y + 1)];
            let vs = idx.map(|(x, y)| grid.verts[y * w + x]);
            // Triangles (a, b, c) and (b, d, c) of the quad a b / c d: positive winding.
            for tri in [[0usize, 1, 2], [1, 3, 2]] {
                let (Some(p0), Some(p1), Some(p2)) = (vs[tri[0]], vs[tri[1]], vs[tri[2]]) else {
                    continue;
                };
                let mut t = [p0, p1, p2];
                let mut shifts: &[i64] = &[0];
                if target_360 {
                    let (min_x, max_x) = (
                        t.iter().map(|p| p.x).min().unwrap_or(0),
                        t.iter().map(|p| p.x).max().unwrap_or(0),
                    );
                    if max_x - min_x > tw / 2 {
                        // Across the seam: unwrap the left vertices, draw on both sides.
                        for p in t.iter_mut() {
                            if p.x < tw / 2 {
                                p.x += tw;
                            }
                        }
                        shifts = &[0, -1];
                    }
                }
                if area2(t[0], t[1], t[2]) <= 0 {
                    continue;
                }
                let col = tri.map(|k| grid.color(view, idx[k].0, idx[k].1));
                f(t, col, shifts);
            }
        }
    }
}

/// Warps one view into the target (steps 1-3 of the module docs).
fn warp_view(view: &SourceView<'_>, target: &Camera) -> Warped {
    let grid = Grid::new(view, target);
    let mut out = Warped::new(target.width() * target.height());
    // The view's typical triangle size in the target: the median longest edge.
    let metric = Metric::of(target);
    let mut edges = Vec::new();
    for_each_triangle(view, &grid, target, |t, _, _| {
        edges.push(metric.longest_edge(&t))
    });
    if edges.is_empty() {
        return out;
    }
    let mid = edges.len() / 2;
    let median = *edges.select_nth_unstable_by(mid, f64::total_cmp).1;
    let median = median.max(1.0 / SUBPIXEL);
    drop(edges);
    for_each_triangle(view, &grid, target, |t, col, shifts| {
        let longest = metric.longest_edge(&t);
        if longest > MAX_STRETCH * median {
            return;
        }
        let q = quality(longest, median);
        for &s in shifts {
            out.raster(target, t, col, q, s * target.width() as i64);
        }
    });
    out
}

/// A canonical order of the views (name, then position and rotation bits) so the blend does not
/// depend on the order they were given in.
fn canonical_order(views: &[SourceView<'_>]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..views.len()).collect();
    let key = |v: &SourceView<'_>| {
        let c = v.camera;
        (
            c.name.clone(),
            c.position.to_array().map(f64::to_bits),
            c.rotation_deg.map(f64::to_bits),
        )
    };
    order.sort_by_key(|&i| key(&views[i]));
    order
}

/// The blending weight of a fragment of quality `q` at depth `z` (step 4 of the module docs):
/// `(q / z)^f`, with `q` scaled by 1e-4 into (0, 1] so that 1e-4^5 stays far from underflow,
/// and never zero.
#[derive(Clone, Copy, Debug)]
enum BlendWeight {
    /// A whole exponent up to 64 (RVS's default 5): square and multiply over its 7 bits, in a
    /// loop of fixed length without branches (it vectorizes; `powi` with a run-time exponent
    /// is a libm call).
    Whole(u32),
    Real(f64),
}

impl BlendWeight {
    fn of(f: f64) -> Self {
        if f.fract() == 0.0 && (0.0..=64.0).contains(&f) {
            Self::Whole(f as u32)
        } else {
            Self::Real(f)
        }
    }

    #[inline(always)]
    fn at(self, q: f64, z: f64) -> f64 {
        let b = q * 1e-4 / z;
        let w = match self {
            Self::Whole(n) => pow_whole(b, 1.0, n),
            Self::Real(f) => b.powf(f),
        };
        w.max(f64::MIN_POSITIVE)
    }
}

/// `b^n` for a whole `n` up to 127 (`one` is 1 in `T`): square and multiply over its 7 bits,
/// in a loop of fixed length without branches.
#[inline(always)]
fn pow_whole<T: Copy + std::ops::Mul<Output = T>>(b: T, one: T, n: u32) -> T {
    let (mut r, mut p) = (one, b);
    for bit in 0..7 {
        let m = if n >> bit & 1 == 1 { p } else { one };
        r = r * m;
        p = p * p;
    }
    r
}

/// The checks both synthesizers make before drawing anything.
fn check_inputs(views: &[SourceView<'_>], target: &Camera, settings: &SynthSettings) -> Result<()> {
    if views.is_empty() {
        return Err(SynthError::NoViews.into());
    }
    for v in views {
        check_view(v)?;
    }
    check_depth_range(target)?;
    let f = settings.blending_factor;
    if !(f.is_finite() && f >= 0.0) {
        return Err(SynthError::Setting {
            what: "view synthesis",
            field: "`BlendingFactor`",
            expected: "a number >= 0".into(),
            found: f.to_string(),
        }
        .into());
    }
    Ok(())
}

/// Synthesizes the view of `target` from `views` (the straightforward reference; see the module
/// docs for the method).
///
/// Errors: no views; a view whose colour or depth size differs from its camera's resolution; a
/// camera whose `Depth_range` is not `0 < near < far` (each naming the view and the field).
pub fn synthesize_reference(
    views: &[SourceView<'_>],
    target: &Camera,
    settings: &SynthSettings,
) -> Result<Synthesis> {
    check_inputs(views, target, settings)?;
    let weight = BlendWeight::of(settings.blending_factor);
    let n = target.width() * target.height();
    let mut sum_c = vec![[0f64; 3]; n];
    let mut sum_z = vec![0f64; n];
    let mut sum_w = vec![0f64; n];
    for i in canonical_order(views) {
        let warped = warp_view(&views[i], target);
        for p in 0..n {
            let q = warped.quality[p];
            if q <= 0.0 {
                continue;
            }
            let z = warped.depth[p];
            let wgt = weight.at(q, z);
            for k in 0..3 {
                sum_c[p][k] += wgt * warped.color[p][k] as f64;
            }
            sum_z[p] += wgt * z;
            sum_w[p] += wgt;
        }
    }
    let mut color = RgbImage::new(target.width(), target.height());
    let mut depth = vec![f32::INFINITY; n];
    let mut covered = vec![false; n];
    for p in 0..n {
        if sum_w[p] > 0.0 {
            let c = sum_c[p].map(|s| (s / sum_w[p]) as f32);
            color.data[3 * p..3 * p + 3].copy_from_slice(&c);
            depth[p] = (sum_z[p] / sum_w[p]) as f32;
            covered[p] = true;
        }
    }
    inpaint(
        &mut color,
        &mut depth,
        &covered,
        target.is_full_360(),
        settings.inpaint,
    );
    Ok(Synthesis {
        color,
        depth,
        covered,
    })
}

/// For every pixel, the nearest covered pixel in each of the four directions (left, right, up,
/// down) as `(index, distance in pixels)`, from four linear passes; a 360-degree image wraps
/// horizontally.
fn nearest_covered(
    covered: &[bool],
    w: usize,
    h: usize,
    wrap: bool,
) -> Vec<[Option<(usize, u32)>; 4]> {
    let mut out = vec![[None; 4]; w * h];
    // Rows, both ways; with wrap-around the pass runs twice across the row so the first pixels
    // see covered ones at the row's other end.
    for y in 0..h {
        let row = y * w;
        for (dir, forward) in [(0usize, true), (1, false)] {
            let mut last: Option<(usize, usize)> = None; // (index, step count when seen)
            let laps = if wrap { 2 } else { 1 };
            for step in 0..laps * w {
                let x = if forward { step % w } else { w - 1 - step % w };
                let i = row + x;
                if let Some((j, at)) = last
                    && !covered[i]
                    && (step - at) < w
                {
                    let d = (step - at) as u32;
                    if out[i][dir].is_none_or(|(_, od)| d < od) {
                        out[i][dir] = Some((j, d));
                    }
                }
                if covered[i] {
                    last = Some((i, step));
                }
            }
        }
    }
    for x in 0..w {
        for (dir, forward) in [(2usize, true), (3, false)] {
            let mut last: Option<(usize, usize)> = None;
            for step in 0..h {
                let y = if forward { step } else { h - 1 - step };
                let i = y * w + x;
                if let Some((j, at)) = last
                    && !covered[i]
                {
                    out[i][dir] = Some((j, (step - at) as u32));
                }
                if covered[i] {
                    last = Some((i, step));
                }
            }
        }
    }
    out
}

/// Fills the pixels no view covered (step 5 of the module docs).
fn inpaint(color: &mut RgbImage, depth: &mut [f32], covered: &[bool], wrap: bool, how: Inpaint) {
    if how == Inpaint::None || !covered.iter().any(|&c| c) {
        return;
    }
    let (w, h) = (color.width, color.height);
    let near = nearest_covered(covered, w, h, wrap);
    let src_color = color.clone();
    let src_depth = depth.to_vec();
    for p in 0..w * h {
        if covered[p] {
            continue;
        }
        if let Some((c, z)) = fill(&near[p], how, &src_color, &src_depth) {
            color.set_pixel(p % w, p / w, c);
            depth[p] = z;
        }
    }
}

/// The fill of one uncovered pixel (step 5 of the module docs) from its candidates: the nearest
/// covered pixel in each direction (left, right, up, down) as `(index, distance in pixels)`.
/// `Nearest` takes the closest (the first of equals); `Background` averages those whose depth
/// is within 5 % of the farthest, weighted by inverse distance. `None` without candidates.
fn fill(
    cand: &[Option<(usize, u32)>; 4],
    how: Inpaint,
    color: &RgbImage,
    depth: &[f32],
) -> Option<([f32; 3], f32)> {
    let cands = || cand.iter().flatten().copied();
    let best = cands().min_by_key(|c| c.1)?;
    let far = cands()
        .map(|(i, _)| depth[i])
        .fold(f32::NEG_INFINITY, f32::max);
    let (mut c, mut z, mut sw) = ([0f64; 3], 0f64, 0f64);
    let mut add = |(i, dist): (usize, u32)| {
        let wgt = 1.0 / dist as f64;
        let px = &color.data[3 * i..3 * i + 3];
        for k in 0..3 {
            c[k] += wgt * px[k] as f64;
        }
        z += wgt * depth[i] as f64;
        sw += wgt;
    };
    match how {
        Inpaint::None => return None,
        Inpaint::Nearest => add(best),
        Inpaint::Background => cands()
            .filter(|&(i, _)| depth[i] >= 0.95 * far)
            .for_each(&mut add),
    }
    Some((c.map(|v| (v / sw) as f32), (z / sw) as f32))
}

mod fast;
pub mod focus;
pub use fast::{BAND, Lanes, MEDIAN_ROWS, SEGMENT, SynthTimings, Synthesizer, synthesize};

#[cfg(test)]
mod tests;
