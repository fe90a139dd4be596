//! A deterministic CPU ground-truth ray tracer for analytic scenes, with exact depth.
//!
//! - [`Scene`]: objects ([`Shape`]: planes/rectangles, yawed boxes, spheres) with procedural
//!   [`Texture`]s, as JSON data ([`Scene::from_json_file`], [`Scene::to_json`]) or built in
//!   ([`Scene::lab`], a closed lab room like the thesis's Fig. 3.4 panorama; [`Scene::by_name`]).
//! - [`Camera`]: pinhole perspective or equirectangular; [`render`] gives colour and exact depth.
//! - [`LightFieldCamera`]: `U x V` views with parallel (perspective) or tangential
//!   (equirectangular) offsets; [`render_light_field`] gives a [`LightField`] with its
//!   [`Calibration::InverseDepth`] and the centre camera's depth map.
//! - [`ThinLens`]: a truly defocused image with a square aperture ([`render_thin_lens`]), the
//!   ground truth that shift-sum refocusing approaches.
//!
//! Coordinates are Bevy's world frame (right-handed, `+x` right, `+y` up, `-z` forward), metres;
//! the viewer sits at the origin. Shading is view-independent (Lambertian, fixed light), so the
//! views of a light field are photo-consistent.
//!
//! Rendering is parallel over image rows (rayon) and deterministic: every pixel is computed on
//! its own with a fixed sample order and jitter from an integer hash, so the output is
//! bit-identical for every thread count.

mod camera;
mod lab;
mod scene;
mod texture;

#[cfg(test)]
mod tests;

pub use camera::{Camera, LightFieldCamera, ThinLens};
pub use scene::{
    AMBIENT, DIFFUSE, Hit, Object, Prepared, Rgb, Scene, Shape, T_MIN, light_direction,
};
pub use texture::{MAX_OCTAVES, Texture, fbm, value_noise};

use crate::error::Result;
use crate::image::RgbImage;
use crate::lightfield::{Calibration, DepthKind, DepthMap, LightField, ViewData};
use camera::Rig;
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// Options of the renderers.
#[derive(Clone, Copy)]
pub struct RenderOptions<'a> {
    /// Pixel supersampling: `n x n` stratified samples per pixel, each jittered inside its
    /// stratum by an integer hash of the pixel and sample index (deterministic). `1` (the default)
    /// samples the pixel centre only. Depth always comes from the pixel-centre ray.
    pub samples_per_axis: usize,
    /// Light fields only: store `f32` samples ([`ViewData::F32`]) instead of 8-bit ones.
    pub f32_views: bool,
    /// Called with progress increments (one per finished image row, from worker threads); the
    /// totals are [`Camera::progress_total`], [`LightFieldCamera::progress_total`] and
    /// [`ThinLens::progress_total`].
    pub progress: Option<&'a (dyn Fn(u64) + Sync)>,
}

impl Default for RenderOptions<'_> {
    fn default() -> Self {
        Self {
            samples_per_axis: 1,
            f32_views: false,
            progress: None,
        }
    }
}

impl std::fmt::Debug for RenderOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RenderOptions")
            .field("samples_per_axis", &self.samples_per_axis)
            .field("f32_views", &self.f32_views)
            .field("progress", &self.progress.map(|_| "callback"))
            .finish()
    }
}

impl RenderOptions<'_> {
    fn tick(&self) {
        if let Some(p) = self.progress {
            p(1);
        }
    }
}

/// A rendered image with its exact depth.
#[derive(Clone, Debug, PartialEq)]
pub struct Render {
    /// Colour, display-encoded `0..=1` (mean over the pixel's supersamples).
    pub image: RgbImage,
    /// Depth of the pixel-centre ray in metres ([`DepthKind::Distance`]: forward depth for
    /// perspective cameras, radial distance for panoramas); `+inf` where the ray hits nothing.
    pub depth: DepthMap,
}

/// Continuous pixel coordinates of supersample `(i, j)` of `n x n` in pixel `(x, y)`.
#[inline]
fn sample_position(x: usize, y: usize, i: usize, j: usize, n: usize) -> DVec2 {
    if n <= 1 {
        return DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
    }
    let key = (x as u64) | ((y as u64) << 24) | ((i as u64) << 48) | ((j as u64) << 56);
    let h = texture::mix64(key ^ 0x5851_f42d_4c95_7f2d);
    let jx = texture::unit_f64(h);
    let jy = texture::unit_f64(texture::mix64(h ^ 0x2545_f491_4f6c_dd1d));
    DVec2::new(
        x as f64 + (i as f64 + jx) / n as f64,
        y as f64 + (j as f64 + jy) / n as f64,
    )
}

/// Mean colour of pixel `(x, y)` of a (light-field) view with aperture offset `a` (metres).
#[inline]
fn pixel_colour(scene: &Prepared, rig: &Rig, x: usize, y: usize, n: usize, a: DVec2) -> [f32; 3] {
    let frame = a != DVec2::ZERO;
    let mut sum = [0.0f64; 3];
    for j in 0..n {
        for i in 0..n {
            let p = sample_position(x, y, i, j, n);
            let pr = rig.primary(p.x, p.y, frame);
            let o = if frame {
                rig.position + pr.ex * a.x + pr.ey * a.y
            } else {
                rig.position
            };
            let c = scene.colour_unit(o, pr.dir);
            for k in 0..3 {
                sum[k] += c[k] as f64;
            }
        }
    }
    let inv = 1.0 / (n * n) as f64;
    [
        (sum[0] * inv) as f32,
        (sum[1] * inv) as f32,
        (sum[2] * inv) as f32,
    ]
}

/// Depth (metres) of the pixel-centre ray of `(x, y)` from the zero-offset camera.
#[inline]
fn pixel_depth(scene: &Prepared, rig: &Rig, x: usize, y: usize) -> f32 {
    let pr = rig.primary(x as f64 + 0.5, y as f64 + 0.5, false);
    (scene.distance_unit(rig.position, pr.dir) * pr.depth_per_t) as f32
}

/// Renders colour and exact depth of `camera`.
pub fn render(scene: &Scene, camera: &Camera, opts: &RenderOptions) -> Render {
    let rig = Rig::new(camera);
    let prepared = scene.prepare();
    let (w, h) = (rig.width, rig.height);
    let n = opts.samples_per_axis.max(1);
    let mut rgb = vec![0.0f32; w * h * 3];
    let mut depth = vec![0.0f32; w * h];
    if w > 0 {
        rgb.par_chunks_mut(w * 3)
            .zip(depth.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (row, drow))| {
                for x in 0..w {
                    let pr = rig.primary(x as f64 + 0.5, y as f64 + 0.5, false);
                    let c = if n == 1 {
                        match prepared.intersect_unit(rig.position, pr.dir) {
                            Some(hit) => {
                                drow[x] = (hit.t * pr.depth_per_t) as f32;
                                hit.colour
                            }
                            None => {
                                drow[x] = f32::INFINITY;
                                scene.background
                            }
                        }
                    } else {
                        drow[x] =
                            (prepared.distance_unit(rig.position, pr.dir) * pr.depth_per_t) as f32;
                        pixel_colour(&prepared, &rig, x, y, n, DVec2::ZERO)
                    };
                    row[x * 3..x * 3 + 3].copy_from_slice(&c);
                }
                opts.tick();
            });
    }
    Render {
        image: RgbImage {
            width: w,
            height: h,
            data: rgb,
        },
        depth: DepthMap {
            width: w,
            height: h,
            values: depth,
            kind: DepthKind::Distance,
        },
    }
}

/// Renders only the exact depth of `camera` (metres, `+inf` on a miss), no progress reports.
pub fn render_depth(scene: &Scene, camera: &Camera) -> DepthMap {
    depth_pass(
        &scene.prepare(),
        &Rig::new(camera),
        &RenderOptions::default(),
        false,
    )
}

fn depth_pass(prepared: &Prepared, rig: &Rig, opts: &RenderOptions, report: bool) -> DepthMap {
    let (w, h) = (rig.width, rig.height);
    let mut values = vec![0.0f32; w * h];
    if w > 0 {
        values.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, d) in row.iter_mut().enumerate() {
                *d = pixel_depth(prepared, rig, x, y);
            }
            if report {
                opts.tick();
            }
        });
    }
    DepthMap {
        width: w,
        height: h,
        values,
        kind: DepthKind::Distance,
    }
}

/// Renders every view of `lf` (see [`LightFieldCamera`] for the view geometry) into a
/// [`LightField`]: 8-bit samples (`(v.clamp(0, 1) * 255 + 0.5) as u8`) or, with
/// [`RenderOptions::f32_views`], `f32` ones; the base camera's projection;
/// [`LightFieldCamera::calibration`]; and the depth map ([`DepthKind::Distance`]) of the centre,
/// zero-offset camera (virtual when `U` or `V` is even).
///
/// Fails when the camera is invalid or the light field too large ([`crate::lightfield`] limits).
pub fn render_light_field(
    scene: &Scene,
    lf: &LightFieldCamera,
    opts: &RenderOptions,
) -> Result<LightField> {
    lf.validate()?;
    let rig = Rig::new(&lf.base);
    let (w, h) = (rig.width, rig.height);
    crate::lightfield::check_dimensions(std::path::Path::new(""), lf.grid, w, h)?;
    // The views (3 samples per pixel, 1 or 4 bytes each) and the f32 depth map.
    let sample_bytes = if opts.f32_views { 4 } else { 1 };
    let pixels = (w * h) as u64;
    crate::memory::ensure_available(
        &format!("rendering {}x{} views of {w}x{h}", lf.grid.u, lf.grid.v),
        pixels * (lf.grid.len() as u64 * 3 * sample_bytes + 4),
    )?;
    let prepared = scene.prepare();
    let views = if opts.f32_views {
        ViewData::F32(render_views(&prepared, &rig, lf, opts, |v| v).into())
    } else {
        ViewData::U8(
            render_views(&prepared, &rig, lf, opts, |v| {
                (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
            })
            .into(),
        )
    };
    let depth = depth_pass(&prepared, &rig, opts, true);
    let calibration: Calibration = lf.calibration();
    LightField::new(
        lf.grid,
        w,
        h,
        lf.base.projection(),
        calibration,
        views,
        Some(depth),
    )
}

/// All views, layer-major (`v * U + u`), rows in parallel across every view.
fn render_views<T: Copy + Default + Send>(
    prepared: &Prepared,
    rig: &Rig,
    lf: &LightFieldCamera,
    opts: &RenderOptions,
    convert: impl Fn(f32) -> T + Sync,
) -> Vec<T> {
    let (w, h) = (rig.width, rig.height);
    let n = opts.samples_per_axis.max(1);
    let mut data = vec![T::default(); lf.grid.len() * w * h * 3];
    data.par_chunks_mut(w * 3).enumerate().for_each(|(r, row)| {
        let (view, y) = (r / h, r % h);
        let a = lf.view_offset(view % lf.grid.u, view / lf.grid.u);
        for x in 0..w {
            let c = pixel_colour(prepared, rig, x, y, n, a);
            for k in 0..3 {
                row[x * 3 + k] = convert(c[k]);
            }
        }
        opts.tick();
    });
    data
}

/// Renders the defocused image of a [`ThinLens`] (mean over `samples_per_axis^2` pixel samples
/// times `samples^2` aperture samples per pixel), with the exact depth of the aperture centre's
/// pinhole rays.
pub fn render_thin_lens(scene: &Scene, lens: &ThinLens, opts: &RenderOptions) -> Render {
    let rig = Rig::new(&lens.base);
    let prepared = scene.prepare();
    let (w, h) = (rig.width, rig.height);
    let n = opts.samples_per_axis.max(1);
    let offsets = lens.aperture_offsets();
    let focus = lens.focus_distance_m;
    let mut rgb = vec![0.0f32; w * h * 3];
    if w > 0 {
        rgb.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| {
            for x in 0..w {
                let mut sum = [0.0f64; 3];
                for j in 0..n {
                    for i in 0..n {
                        let p = sample_position(x, y, i, j, n);
                        let pr = rig.primary(p.x, p.y, true);
                        let target = rig.position + pr.dir * (focus / pr.depth_per_t);
                        for a in &offsets {
                            let o: DVec3 = rig.position + pr.ex * a.x + pr.ey * a.y;
                            let d = (target - o).normalize();
                            let c = prepared.colour_unit(o, d);
                            for k in 0..3 {
                                sum[k] += c[k] as f64;
                            }
                        }
                    }
                }
                let inv = 1.0 / (n * n * offsets.len()) as f64;
                for k in 0..3 {
                    row[x * 3 + k] = (sum[k] * inv) as f32;
                }
            }
            opts.tick();
        });
    }
    Render {
        image: RgbImage {
            width: w,
            height: h,
            data: rgb,
        },
        depth: render_depth(scene, &lens.base),
    }
}
