//! Cameras: pinhole perspective, equirectangular panorama, light-field arrays of either, and a
//! thin lens with a square aperture.

use crate::error::{LfError, Result};
use crate::lightfield::{AngularGrid, Calibration, Projection};
use crate::panorama;
use glam::{DMat3, DQuat, DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// A pinhole camera, perspective or equirectangular. Geometry is `f64`; positions in metres.
///
/// The camera looks along its local `-z` with `+y` up (Bevy's camera convention);
/// `orientation` rotates camera space into world space (it is normalised before use).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Camera {
    /// A perspective camera. Pixel `(x, y)` (centre `(x + 0.5, y + 0.5)`) looks along the local
    /// direction `((x + 0.5 - cx) / fx, -(y + 0.5 - cy) / fy, -1)`. Depth is the forward distance
    /// along the camera's `-z` axis, in metres.
    Perspective {
        /// Centre of projection in metres.
        position: DVec3,
        /// Camera-to-world rotation.
        orientation: DQuat,
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// Focal lengths `[fx, fy]` in pixels.
        focal_px: [f64; 2],
        /// Principal point `[cx, cy]` in pixels.
        principal_px: [f64; 2],
    },
    /// An equirectangular panorama: continuous pixel `p` looks along
    /// [`panorama::Equirect::pixel_to_direction`]`(p)` in camera space. Depth is the radial distance
    /// in metres.
    Equirect {
        /// Centre of projection in metres.
        position: DVec3,
        /// Camera-to-world rotation.
        orientation: DQuat,
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// Longitude range `[min, max]` in degrees (left edge, right edge).
        hor_range_deg: [f64; 2],
        /// Latitude range `[min, max]` in degrees (bottom edge, top edge).
        ver_range_deg: [f64; 2],
    },
}

impl Camera {
    /// A perspective camera at the origin looking along `-z`, square pixels, principal point at
    /// the image centre, horizontal field of view `hfov_deg` degrees.
    pub fn perspective(width: usize, height: usize, hfov_deg: f64) -> Self {
        let f = width as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        Self::Perspective {
            position: DVec3::ZERO,
            orientation: DQuat::IDENTITY,
            width,
            height,
            focal_px: [f, f],
            principal_px: [width as f64 / 2.0, height as f64 / 2.0],
        }
    }

    /// A full 360 x 180 degree panorama at the origin, forward (`-z`) at the image centre.
    pub fn full_equirect(width: usize, height: usize) -> Self {
        Self::Equirect {
            position: DVec3::ZERO,
            orientation: DQuat::IDENTITY,
            width,
            height,
            hor_range_deg: [-180.0, 180.0],
            ver_range_deg: [-90.0, 90.0],
        }
    }

    /// The same camera at another position (metres) and orientation.
    pub fn with_pose(mut self, new_position: DVec3, new_orientation: DQuat) -> Self {
        match &mut self {
            Self::Perspective {
                position,
                orientation,
                ..
            }
            | Self::Equirect {
                position,
                orientation,
                ..
            } => {
                *position = new_position;
                *orientation = new_orientation;
            }
        }
        self
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        match self {
            Self::Perspective { width, .. } | Self::Equirect { width, .. } => *width,
        }
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        match self {
            Self::Perspective { height, .. } | Self::Equirect { height, .. } => *height,
        }
    }

    /// Centre of projection in metres.
    pub fn position(&self) -> DVec3 {
        match self {
            Self::Perspective { position, .. } | Self::Equirect { position, .. } => *position,
        }
    }

    /// Camera-to-world rotation.
    pub fn orientation(&self) -> DQuat {
        match self {
            Self::Perspective { orientation, .. } | Self::Equirect { orientation, .. } => {
                *orientation
            }
        }
    }

    /// The light-field projection of this camera's images.
    pub fn projection(&self) -> Projection {
        match *self {
            Self::Perspective {
                focal_px,
                principal_px,
                ..
            } => Projection::Perspective {
                focal_px,
                principal_px,
            },
            Self::Equirect {
                hor_range_deg,
                ver_range_deg,
                ..
            } => Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            },
        }
    }

    /// The world ray through continuous pixel coordinates `(px, py)` (pixel centres at `+0.5`):
    /// origin (metres) and unit direction.
    pub fn pixel_ray(&self, px: f64, py: f64) -> (DVec3, DVec3) {
        let rig = Rig::new(self);
        (rig.position, rig.primary(px, py, false).dir)
    }

    /// Progress units of [`super::render`] with this camera (one per image row).
    pub fn progress_total(&self) -> u64 {
        self.height() as u64
    }

    /// Checks that sizes are non-zero and every number is finite (focal lengths non-zero,
    /// ranges non-empty, orientation non-zero).
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str| Err(LfError::Invalid(format!("camera: {what}")));
        if self.width() == 0 || self.height() == 0 {
            return bad(&format!(
                "size must be non-zero, got {}x{}",
                self.width(),
                self.height()
            ));
        }
        if !self.position().is_finite() {
            return bad("position must be finite");
        }
        let q = self.orientation();
        if !q.is_finite() || q.length() < 1e-9 {
            return bad("orientation must be a finite, non-zero quaternion");
        }
        match self {
            Self::Perspective {
                focal_px,
                principal_px,
                ..
            } => {
                if !focal_px.iter().all(|f| f.is_finite() && *f != 0.0) {
                    return bad("focal_px must be finite and non-zero");
                }
                if !principal_px.iter().all(|c| c.is_finite()) {
                    return bad("principal_px must be finite");
                }
            }
            Self::Equirect {
                hor_range_deg,
                ver_range_deg,
                ..
            } => {
                let ok = |r: &[f64; 2], max: f64| {
                    r.iter().all(|v| v.is_finite()) && r[1] > r[0] && r[1] - r[0] <= max + 1e-9
                };
                if !ok(hor_range_deg, 360.0) || !ok(ver_range_deg, 180.0) {
                    return bad(
                        "hor_range_deg / ver_range_deg must be increasing, finite and at most \
                         360 / 180 degrees wide",
                    );
                }
            }
        }
        Ok(())
    }
}

/// A `U x V` light-field camera: views of `base` whose centres of projection are offset on a grid
/// with spacing `baseline_m`.
///
/// View `(u, v)` has the aperture offset `a = ((u - (U - 1) / 2) b, (v - (V - 1) / 2) b)` metres
/// (`u` grows to the image's right, `v` downwards):
///
/// - perspective: the camera moves by `a.x` along its local `+x` and `a.y` along its local `-y`,
///   keeping its orientation (parallel axes, like the HCI benchmark), so a point at forward depth
///   `Z` moves by exactly `-f_px b / Z` pixels per angular step;
/// - equirectangular: each ray of pixel direction `(lon, lat)` (camera space) starts at
///   `position + a.x cos(lat) east + a.y south` with `(east, south)` =
///   [`panorama::tangent_frame`]`(lon, lat)` (rotated by the orientation): tangential offsets, so a
///   point at radial distance `Z` moves by about `-b / Z` radians per step in every direction,
///   `-b / Z * W / hor_span` pixels horizontally.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightFieldCamera {
    /// The centre (zero-offset, virtual for even grids) camera.
    pub base: Camera,
    /// Number of views `U x V`.
    pub grid: AngularGrid,
    /// Distance between neighbouring views in metres.
    pub baseline_m: f64,
}

impl LightFieldCamera {
    /// The baseline of the lab panorama at 3840 pixels wide, metres.
    pub const LAB_BASELINE_M_AT_3840: f64 = 0.004;

    /// The lab panorama of the benchmarks, the experiments and the examples (thesis 3.3.1's
    /// testbed): a full equirectangular light field of `grid` views of `width x height`, with
    /// the 4 mm baseline of 3840-pixel views scaled with the width, so that disparities in
    /// degrees are the same at every size. Render it of the built-in `lab` scene.
    pub fn lab_panorama(grid: AngularGrid, width: usize, height: usize) -> Self {
        Self {
            base: Camera::full_equirect(width, height),
            grid,
            baseline_m: Self::LAB_BASELINE_M_AT_3840 * 3840.0 / width.max(1) as f64,
        }
    }

    /// Aperture offset `(a.x, a.y)` of view `(u, v)` in metres (right, down).
    pub fn view_offset(&self, u: usize, v: usize) -> DVec2 {
        DVec2::new(
            (u as f64 - (self.grid.u as f64 - 1.0) / 2.0) * self.baseline_m,
            (v as f64 - (self.grid.v as f64 - 1.0) / 2.0) * self.baseline_m,
        )
    }

    /// The ray of view `(u, v)` through continuous pixel `(px, py)`: origin (metres) and unit
    /// direction.
    pub fn view_ray(&self, u: usize, v: usize, px: f64, py: f64) -> (DVec3, DVec3) {
        let rig = Rig::new(&self.base);
        let a = self.view_offset(u, v);
        let p = rig.primary(px, py, true);
        (rig.position + p.ex * a.x + p.ey * a.y, p.dir)
    }

    /// The per-step disparity calibration: `InverseDepth { scale_px_m, offset_px: 0 }` with
    /// `scale_px_m = -fx b` (perspective) or `-b W / hor_span_rad` (equirectangular).
    pub fn calibration(&self) -> Calibration {
        let b = self.baseline_m;
        let scale_px_m = match self.base {
            Camera::Perspective { focal_px, .. } => -focal_px[0] * b,
            Camera::Equirect {
                width,
                hor_range_deg,
                ..
            } => -b * width as f64 / (hor_range_deg[1] - hor_range_deg[0]).to_radians(),
        };
        Calibration::InverseDepth {
            scale_px_m,
            offset_px: 0.0,
        }
    }

    /// Progress units of [`super::render_light_field`]: one per row of every view plus one per
    /// row of the centre depth pass, `(U V + 1) H`.
    pub fn progress_total(&self) -> u64 {
        (self.grid.len() as u64 + 1) * self.base.height() as u64
    }

    /// Checks the base camera, the grid and the baseline (finite, not negative).
    pub fn validate(&self) -> Result<()> {
        self.base.validate()?;
        if self.grid.is_empty() {
            return Err(LfError::Invalid(format!(
                "light-field camera: grid must be non-empty, got {}x{}",
                self.grid.u, self.grid.v
            )));
        }
        if !(self.baseline_m.is_finite() && self.baseline_m >= 0.0) {
            return Err(LfError::Invalid(format!(
                "light-field camera: baseline_m must be a finite, non-negative number of \
                 metres, got {}",
                self.baseline_m
            )));
        }
        Ok(())
    }
}

/// A thin-lens camera: a truly defocused image of `base` with a square aperture.
///
/// For each pixel sample the primary ray `d` of `base` defines the focus point (perspective: on
/// the plane at forward depth `focus_distance_m`; equirectangular: at radial distance
/// `focus_distance_m` along `d`). The colour is the mean over `samples x samples` stratified
/// aperture points `(ox, oy) = ((i + 0.5) / n 2A - A, (j + 0.5) / n 2A - A)`, `A =
/// aperture_half_m`, placed exactly as [`LightFieldCamera`] places its views (perspective: along
/// local `+x` and local `-y`; equirectangular: `cos(lat) east` and `south`), each ray aimed at the
/// focus point.
///
/// With `samples = U` and `A = U b / 2` ([`ThinLens::for_light_field`]) the aperture points are
/// exactly the view positions of a `U x U` light field with baseline `b`, so the image is the
/// shift-sum refocus of that light field at `focus_distance_m` (up to its pixel interpolation);
/// with more samples it is the continuous square aperture `[-U b / 2, U b / 2]^2` that shift-sum
/// refocusing approaches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThinLens {
    /// The pinhole camera at the aperture centre.
    pub base: Camera,
    /// Distance in focus, metres (forward depth for perspective, radial for equirectangular).
    pub focus_distance_m: f64,
    /// Half side `A` of the square aperture, metres (`0` gives the pinhole image).
    pub aperture_half_m: f64,
    /// Aperture samples per axis (`n`, at least 1).
    pub samples: usize,
}

impl ThinLens {
    /// The thin lens whose aperture points are the view positions of `lf`'s horizontal axis,
    /// `samples = U`, `A = U b / 2`, focused at `focus_distance_m` metres.
    pub fn for_light_field(lf: &LightFieldCamera, focus_distance_m: f64) -> Self {
        Self {
            base: lf.base.clone(),
            focus_distance_m,
            aperture_half_m: lf.grid.u as f64 * lf.baseline_m / 2.0,
            samples: lf.grid.u,
        }
    }

    /// The aperture offsets `(ox, oy)` in metres (right, down), row-major over `(j, i)`.
    pub fn aperture_offsets(&self) -> Vec<DVec2> {
        let n = self.samples.max(1);
        let a = self.aperture_half_m;
        let o = |i: usize| (i as f64 + 0.5) / n as f64 * 2.0 * a - a;
        (0..n)
            .flat_map(|j| (0..n).map(move |i| DVec2::new(o(i), o(j))))
            .collect()
    }

    /// Progress units of [`super::render_thin_lens`] (one per image row).
    pub fn progress_total(&self) -> u64 {
        self.base.height() as u64
    }
}

/// A camera prepared for ray generation.
#[derive(Clone, Debug)]
pub(crate) struct Rig {
    pub position: DVec3,
    rot: DMat3,
    model: Model,
    /// World direction of a positive horizontal aperture offset (perspective).
    ex: DVec3,
    /// World direction of a positive vertical (downward) aperture offset (perspective).
    ey: DVec3,
    pub width: usize,
    pub height: usize,
}

#[derive(Clone, Debug)]
enum Model {
    Perspective { fx: f64, fy: f64, cx: f64, cy: f64 },
    Equirect(panorama::Equirect),
}

/// A primary ray: unit world direction, metres of depth per metre along it, and the world
/// directions of unit aperture offsets (right and down).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Primary {
    pub dir: DVec3,
    pub depth_per_t: f64,
    pub ex: DVec3,
    pub ey: DVec3,
}

impl Rig {
    pub fn new(camera: &Camera) -> Self {
        let q = camera.orientation().normalize();
        let rot = DMat3::from_quat(q);
        let model = match *camera {
            Camera::Perspective {
                focal_px,
                principal_px,
                ..
            } => Model::Perspective {
                fx: focal_px[0],
                fy: focal_px[1],
                cx: principal_px[0],
                cy: principal_px[1],
            },
            Camera::Equirect {
                width,
                height,
                hor_range_deg,
                ver_range_deg,
                ..
            } => Model::Equirect(panorama::Equirect {
                width,
                height,
                hor_range_deg,
                ver_range_deg,
            }),
        };
        Self {
            position: camera.position(),
            rot,
            model,
            ex: rot * DVec3::X,
            ey: rot * DVec3::NEG_Y,
            width: camera.width(),
            height: camera.height(),
        }
    }

    /// The primary ray through continuous pixel `(px, py)`; the aperture frame is only computed
    /// for panoramas when `frame` is set (otherwise `ex`, `ey` are zero there).
    #[inline]
    pub fn primary(&self, px: f64, py: f64, frame: bool) -> Primary {
        match self.model {
            Model::Perspective { fx, fy, cx, cy } => {
                let local = DVec3::new((px - cx) / fx, -(py - cy) / fy, -1.0);
                let inv_len = 1.0 / local.length();
                Primary {
                    dir: self.rot * (local * inv_len),
                    depth_per_t: inv_len,
                    ex: self.ex,
                    ey: self.ey,
                }
            }
            Model::Equirect(erp) => {
                let (lon, lat) = erp.pixel_to_lonlat(DVec2::new(px, py));
                let local = panorama::lonlat_to_direction(lon, lat);
                let (ex, ey) = if frame {
                    let (east, south) = panorama::tangent_frame(lon, lat);
                    (self.rot * (east * lat.cos()), self.rot * south)
                } else {
                    (DVec3::ZERO, DVec3::ZERO)
                };
                Primary {
                    dir: self.rot * local,
                    depth_per_t: 1.0,
                    ex,
                    ey,
                }
            }
        }
    }
}
