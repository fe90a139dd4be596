//! The straightforward reference synthesizer ([`synthesize_reference`]): one thread, clear
//! code, `f64`; the method of the module docs of [`crate::synth`], step by step, with the
//! shared rules of [`super::method`]. The fast path is held to it by the tests.

use super::method::{
    BlendWeight, MAX_STRETCH, Pole, SUBPIXEL, Vertex, canonical_order, check_inputs, fill, poles,
    projection_camera, quality, warp_point,
};
use super::{Inpaint, SourceView, SynthSettings, Synthesis};
use crate::error::Result;
use crate::image::RgbImage;
use crate::mpeg::{Camera, Projection, relative_transform};
use glam::{DVec2, DVec3};

/// One view warped into the target: per target pixel the winning fragment's colour, depth and
/// triangle quality (0: no fragment).
struct Warped {
    color: Vec<[f32; 3]>,
    depth: Vec<f64>,
    quality: Vec<f64>,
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
