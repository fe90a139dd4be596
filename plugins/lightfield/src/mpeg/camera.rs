//! One MPEG camera: intrinsics, pose, depth coding and the 3D-warping geometry.

use super::depth;
use crate::pose::{Pose, bevy_to_omaf, omaf_to_bevy};
use crate::render;
use glam::{DMat3, DVec2, DVec3};

/// How a camera maps directions to pixels (the JSON `Projection` key and its parameters).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// `"Perspective"`: a pinhole camera, `x_px = -fx y / x + px`, `y_px = -fy z / x + py`
    /// (continuous pixel coordinates, camera-space point `(x, y, z)` in OMAF axes).
    Perspective {
        /// `Focal`: focal lengths `[fx, fy]` in pixels.
        focal: [f64; 2],
        /// `Principle_point` (the files' spelling): principal point `[px, py]` in continuous
        /// pixel coordinates (the image centre of a `W x H` image is `[W / 2, H / 2]`).
        principal: [f64; 2],
    },
    /// `"Equirectangular"`: longitude `phi` (positive to the left) and latitude `theta`
    /// (positive up) map linearly to pixels, `phi = Hor_range[1]` at the left edge and
    /// `theta = Ver_range[1]` at the top edge.
    Equirect {
        /// `Hor_range`: longitude range `[min, max]` in degrees (right edge, left edge).
        hor_range_deg: [f64; 2],
        /// `Ver_range`: latitude range `[min, max]` in degrees (bottom edge, top edge).
        ver_range_deg: [f64; 2],
    },
}

/// One camera of an MPEG camera parameter file (one element of its `cameras` array).
///
/// Keys not modelled here (`Depthmap`, `Background`, `BitDepthEntities`, ...) are kept verbatim
/// in [`Camera::extra`] and written back unchanged.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// `Name`, e.g. `v0` (source views), `viewport`, `center`.
    pub name: String,
    /// `Position`: centre of projection in metres, OMAF world axes (`x` forward, `y` left,
    /// `z` up).
    pub position: DVec3,
    /// `Rotation`: `[yaw, pitch, roll]` in degrees; see [`rotation_from_ypr_deg`].
    pub rotation_deg: [f64; 3],
    /// `Resolution`: `[width, height]` in pixels.
    pub resolution: [u32; 2],
    /// `Projection` with its parameters.
    pub projection: Projection,
    /// `Depth_range`: `[near, far]` in metres (forward distance for perspective cameras,
    /// radial distance for equirectangular ones). `far` is `f64::INFINITY` for TMIV's `"inf"`;
    /// any `far >= 1000` also means infinity ([`crate::mpeg::is_infinite_far`]).
    pub depth_range: [f64; 2],
    /// `BitDepthColor`: bits per texture sample.
    pub bit_depth_color: u32,
    /// `BitDepthDepth`: bits per depth sample.
    pub bit_depth_depth: u32,
    /// `ColorSpace` of the texture, e.g. `YUV420` (`YUV420` when the key is absent).
    pub color_space: String,
    /// `DepthColorSpace` of the depth map, e.g. `YUV420` or `YUV400` (`YUV420` when absent).
    pub depth_color_space: String,
    /// `HasInvalidDepth` (TMIV): whether depth level 0 marks an invalid sample (`true` when the
    /// key is absent, as in the RVS-era files).
    pub has_invalid_depth: bool,
    /// Every other key of the camera object, verbatim.
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// The camera-to-world rotation `R = Rz(yaw) Ry(pitch) Rx(roll)` of a `Rotation` triple
/// `[yaw, pitch, roll]` in degrees (right-handed rotations about OMAF's `z` up, `y` left and
/// `x` forward axes). Positive yaw turns the optical axis `+x` to the left, positive pitch
/// turns it down, positive roll turns the camera's up (`+z`) towards its right (`-y`).
pub fn rotation_from_ypr_deg(ypr_deg: [f64; 3]) -> DMat3 {
    DMat3::from_rotation_z(ypr_deg[0].to_radians())
        * DMat3::from_rotation_y(ypr_deg[1].to_radians())
        * DMat3::from_rotation_x(ypr_deg[2].to_radians())
}

/// The affine transform of thesis 4.2.1 from `reference`'s camera space to `target`'s:
/// `y = a x + b` with `a = R2^T R1` and `b = -R2^T (P2 - P1)` (rotation matrix, translation in
/// metres), where `R1, P1` and `R2, P2` are the rotations and positions of `reference` and
/// `target`.
pub fn relative_transform(reference: &Camera, target: &Camera) -> (DMat3, DVec3) {
    let r1 = reference.rotation();
    let r2t = target.rotation().transpose();
    (r2t * r1, -(r2t * (target.position - reference.position)))
}

impl Camera {
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.resolution[0] as usize
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.resolution[1] as usize
    }

    /// Whether this is an equirectangular camera.
    pub fn is_equirect(&self) -> bool {
        matches!(self.projection, Projection::Equirect { .. })
    }

    /// Whether this is an equirectangular camera spanning the full 360 degrees horizontally
    /// (its image wraps at the seam).
    pub fn is_full_360(&self) -> bool {
        match self.projection {
            Projection::Equirect { hor_range_deg, .. } => {
                ((hor_range_deg[1] - hor_range_deg[0]).abs() - 360.0).abs() < 1e-9
            }
            Projection::Perspective { .. } => false,
        }
    }

    /// Whether this is an equirectangular camera seeing every direction (360 x 180 degrees):
    /// its first and last rows meet at the poles.
    pub fn is_full_sphere(&self) -> bool {
        match self.projection {
            Projection::Equirect { ver_range_deg, .. } => {
                self.is_full_360()
                    && (ver_range_deg[1] - 90.0).abs() < 1e-9
                    && (ver_range_deg[0] + 90.0).abs() < 1e-9
            }
            Projection::Perspective { .. } => false,
        }
    }

    /// The camera's position and rotation as a [`Pose`].
    pub fn pose(&self) -> Pose {
        Pose::new(self.position, self.rotation_deg)
    }

    /// The camera-to-world rotation matrix ([`rotation_from_ypr_deg`] of `rotation_deg`).
    pub fn rotation(&self) -> DMat3 {
        rotation_from_ypr_deg(self.rotation_deg)
    }

    /// The optical axis (camera `+x`) in world space: a unit OMAF vector.
    pub fn forward(&self) -> DVec3 {
        self.rotation() * DVec3::X
    }

    /// A camera-space point (metres) in world space: `R p + Position`.
    pub fn to_world(&self, p_cam: DVec3) -> DVec3 {
        self.rotation() * p_cam + self.position
    }

    /// A world-space point (metres) in camera space: `R^T (p - Position)`.
    pub fn to_camera(&self, p_world: DVec3) -> DVec3 {
        self.rotation().transpose() * (p_world - self.position)
    }

    /// Whether the far depth is infinite (`"inf"` or `far >= 1000`).
    pub fn far_is_infinite(&self) -> bool {
        depth::is_infinite_far(self.depth_range[1])
    }

    /// The depth in metres of a depth-map sample `level` of this camera
    /// ([`crate::mpeg::depth_from_level`] with its bit depth, depth range and `HasInvalidDepth`).
    pub fn depth_from_level(&self, level: u32) -> Option<f64> {
        depth::depth_from_level(
            level,
            self.bit_depth_depth,
            self.depth_range[0],
            self.depth_range[1],
            self.has_invalid_depth,
        )
    }

    /// The depth-map sample of a depth in metres ([`crate::mpeg::level_from_depth`] with this
    /// camera's parameters).
    pub fn level_from_depth(&self, depth_m: f64) -> Option<u32> {
        depth::level_from_depth(
            depth_m,
            self.bit_depth_depth,
            self.depth_range[0],
            self.depth_range[1],
            self.has_invalid_depth,
        )
    }

    /// The camera-space ray through continuous pixel coordinates `pixel` (centres at `+0.5`):
    /// a unit vector for equirectangular cameras, `(1, y, z)` (unit forward component) for
    /// perspective ones, so that [`Camera::unproject`] is `depth * ray`.
    pub fn ray(&self, pixel: DVec2) -> DVec3 {
        match self.projection {
            Projection::Perspective { focal, principal } => DVec3::new(
                1.0,
                -(pixel.x - principal[0]) / focal[0],
                -(pixel.y - principal[1]) / focal[1],
            ),
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => bevy_to_omaf(
                self.equirect_of(hor_range_deg, ver_range_deg)
                    .pixel_to_direction(pixel),
            ),
        }
    }

    /// The equirectangular geometry of this camera in the panorama convention
    /// ([`crate::panorama::Equirect`], Bevy's frame), `None` for a perspective camera. MPEG's
    /// `phi` grows to the left, so `Hor_range [a, b]` is the longitude range `[-b, -a]`;
    /// latitudes are equal. [`Camera::ray`] and [`Camera::project`] of an equirectangular
    /// camera are this mapping seen through [`crate::pose::omaf_to_bevy`].
    pub fn equirect(&self) -> Option<crate::panorama::Equirect> {
        match self.projection {
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => Some(self.equirect_of(hor_range_deg, ver_range_deg)),
            Projection::Perspective { .. } => None,
        }
    }

    /// How this camera's image maps to directions in its own frame, in the panorama
    /// convention ([`crate::panorama::Display`], Bevy axes: the camera looks along `-z`):
    /// what a player shows the image with, rotated by [`Camera::pose`]'s
    /// [`Pose::head_rotation`]. [`Camera::project`] is this mapping through
    /// [`crate::pose::omaf_to_bevy`].
    pub fn display(&self) -> crate::panorama::Display {
        match self.projection {
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => crate::panorama::Display::Equirect(self.equirect_of(hor_range_deg, ver_range_deg)),
            Projection::Perspective { focal, principal } => crate::panorama::Display::Pinhole {
                focal_px: focal,
                principal_px: principal,
                size: [self.width(), self.height()],
            },
        }
    }

    /// [`Camera::equirect`] of this camera's size with the MPEG ranges `hor` and `ver` (degrees).
    pub(crate) fn equirect_of(&self, hor: [f64; 2], ver: [f64; 2]) -> crate::panorama::Equirect {
        crate::panorama::Equirect {
            width: self.width(),
            height: self.height(),
            hor_range_deg: [-hor[1], -hor[0]],
            ver_range_deg: ver,
        }
    }

    /// Unprojection (thesis 4.2.1 step 1): the camera-space point (metres) seen at continuous
    /// pixel coordinates `pixel` (centres at `+0.5`) at `depth` metres: radial distance for
    /// equirectangular cameras, forward (`x`) distance for perspective ones.
    pub fn unproject(&self, pixel: DVec2, depth: f64) -> DVec3 {
        self.ray(pixel) * depth
    }

    /// Projection (thesis 4.2.1 step 3): continuous pixel coordinates and depth (metres, as in
    /// [`Camera::unproject`]) of a camera-space point.
    ///
    /// `None` for a point at or behind a perspective camera's image plane (`x <= 0`), at the
    /// centre of an equirectangular camera, or outside its `Hor_range` / `Ver_range`. A
    /// perspective camera returns pixels outside its image too: test them with
    /// [`Camera::in_image`]. A full 360 degree panorama wraps `x` into `[0, W)`.
    pub fn project(&self, p_cam: DVec3) -> Option<(DVec2, f64)> {
        match self.projection {
            Projection::Perspective { focal, principal } => {
                if p_cam.x.is_nan() || p_cam.x <= 0.0 {
                    return None;
                }
                let px = DVec2::new(
                    -focal[0] * p_cam.y / p_cam.x + principal[0],
                    -focal[1] * p_cam.z / p_cam.x + principal[1],
                );
                Some((px, p_cam.x))
            }
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => {
                let r = p_cam.length();
                if r.is_nan() || r <= 0.0 {
                    return None;
                }
                let px = self
                    .equirect_of(hor_range_deg, ver_range_deg)
                    .direction_to_pixel(omaf_to_bevy(p_cam))?;
                Some((px, r))
            }
        }
    }

    /// Whether continuous pixel coordinates lie inside the image, `[0, W) x [0, H)`.
    pub fn in_image(&self, pixel: DVec2) -> bool {
        (0.0..self.width() as f64).contains(&pixel.x)
            && (0.0..self.height() as f64).contains(&pixel.y)
    }

    /// 3D warping of one pixel (thesis 4.2.1): unproject `pixel` at `depth` metres, move the
    /// point into `target`'s camera space with [`relative_transform`] and project it there.
    /// Returns the target's continuous pixel coordinates and depth (metres), or `None` as
    /// [`Camera::project`] does.
    pub fn warp(&self, target: &Camera, pixel: DVec2, depth: f64) -> Option<(DVec2, f64)> {
        let (a, b) = relative_transform(self, target);
        target.project(a * self.unproject(pixel, depth) + b)
    }

    /// This camera as a [`render::Camera`] in the Bevy frame (position and orientation through
    /// [`crate::pose::omaf_to_bevy`]), so that [`render::Camera::pixel_ray`] at continuous pixel `p` points
    /// along `omaf_to_bevy(R * ray(p))`: rendering with [`crate::render`] puts a world direction
    /// on the same pixel as [`Camera::project`].
    ///
    /// Perspective: focal lengths and principal point are copied (our camera looks along `-z`
    /// with `y` up, which is OMAF's `+x` forward with `z` up). Equirectangular: our longitude is
    /// `-phi`, so `Hor_range [a, b]` becomes our longitude range `[-b, -a]`; latitudes are equal.
    pub fn to_render_camera(&self) -> render::Camera {
        let (position, orientation) = self.pose().to_bevy();
        let (width, height) = (self.width(), self.height());
        match self.projection {
            Projection::Perspective { focal, principal } => render::Camera::Perspective {
                position,
                orientation,
                width,
                height,
                focal_px: focal,
                principal_px: principal,
            },
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => {
                let e = self.equirect_of(hor_range_deg, ver_range_deg);
                render::Camera::Equirect {
                    position,
                    orientation,
                    width,
                    height,
                    hor_range_deg: e.hor_range_deg,
                    ver_range_deg: e.ver_range_deg,
                }
            }
        }
    }

    /// A camera with the given pose and projection and the usual defaults (10-bit colour and
    /// 16-bit depth, `YUV420`, `HasInvalidDepth` true, no extra keys). Position in metres,
    /// rotation `[yaw, pitch, roll]` in degrees, resolution `[width, height]` in pixels, depth
    /// range `[near, far]` in metres.
    pub fn new(
        name: impl Into<String>,
        position: DVec3,
        rotation_deg: [f64; 3],
        resolution: [u32; 2],
        projection: Projection,
        depth_range: [f64; 2],
    ) -> Self {
        Self {
            name: name.into(),
            position,
            rotation_deg,
            resolution,
            projection,
            depth_range,
            bit_depth_color: 10,
            bit_depth_depth: 16,
            color_space: "YUV420".into(),
            depth_color_space: "YUV420".into(),
            has_invalid_depth: true,
            extra: serde_json::Map::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::{bevy_to_omaf, omaf_to_bevy};

    use crate::test_support::close;

    fn erp(hor: [f64; 2], ver: [f64; 2], w: u32, h: u32) -> Camera {
        Camera::new(
            "e",
            DVec3::new(0.1, -0.2, 1.5),
            [20.0, -10.0, 5.0],
            [w, h],
            Projection::Equirect {
                hor_range_deg: hor,
                ver_range_deg: ver,
            },
            [0.5, 25.0],
        )
    }

    fn persp() -> Camera {
        Camera::new(
            "p",
            DVec3::new(-0.3, 0.4, 1.2),
            [-35.0, 12.0, -7.0],
            [1920, 1080],
            Projection::Perspective {
                focal: [1000.0, 1010.0],
                principal: [950.0, 530.0],
            },
            [0.5, 25.0],
        )
    }

    #[test]
    fn the_display_of_a_camera_shows_what_it_projects() {
        // A world point, seen by the camera at pixel p; the display, rotated by the camera's
        // Bevy rotation, maps the point's Bevy direction from the camera to the same pixel.
        for c in [erp([-90.0, 90.0], [-60.0, 60.0], 400, 300), persp()] {
            let display = c.display();
            let r = c.pose().head_rotation();
            let mut seen = 0;
            for p_world in [
                DVec3::new(3.0, 0.5, 1.0),
                DVec3::new(2.0, -1.0, 2.5),
                DVec3::new(4.0, 1.5, 0.5),
            ] {
                let Some((px, _)) = c
                    .project(c.to_camera(p_world))
                    .filter(|(px, _)| c.in_image(*px))
                else {
                    continue;
                };
                let world_dir = omaf_to_bevy(p_world - c.position).normalize();
                let shown = display
                    .direction_to_pixel(r.inverse() * world_dir)
                    .expect("the display covers what the camera sees");
                assert!((shown - px).length() < 1e-9, "{} {shown} {px}", c.name);
                seen += 1;
            }
            assert!(seen > 0, "{}: no test point in view", c.name);
        }
    }

    #[test]
    fn rotation_signs() {
        let look = |ypr| rotation_from_ypr_deg(ypr) * DVec3::X;
        // Pitch +30 looks down (negative z), by 30 degrees.
        let d = look([0.0, 30.0, 0.0]);
        assert!(d.z < 0.0, "{d}");
        assert!(close(
            d,
            DVec3::new(30f64.to_radians().cos(), 0.0, -0.5),
            1e-12
        ));
        // Yaw +90 looks left (+y), yaw -90 right.
        assert!(close(look([90.0, 0.0, 0.0]), DVec3::Y, 1e-12));
        assert!(close(look([-90.0, 0.0, 0.0]), DVec3::NEG_Y, 1e-12));
        // Roll keeps the optical axis; +90 turns the camera's up to its right (-y).
        let r = rotation_from_ypr_deg([0.0, 0.0, 90.0]);
        assert!(close(r * DVec3::X, DVec3::X, 1e-12));
        assert!(close(r * DVec3::Z, DVec3::NEG_Y, 1e-12));
        // Order: yaw is applied last (about world z), so yaw 90 + pitch 30 looks left and down.
        let d = look([90.0, 30.0, 0.0]);
        assert!(close(
            d,
            DVec3::new(0.0, 30f64.to_radians().cos(), -0.5),
            1e-12
        ));
        // A pitched camera's centre pixel looks down in the world.
        let mut c = persp();
        c.rotation_deg = [0.0, 30.0, 0.0];
        let centre = DVec2::new(950.0, 530.0);
        let w = c.to_world(c.unproject(centre, 2.0)) - c.position;
        assert!(w.z < 0.0 && (w.z + 1.0).abs() < 1e-12, "{w}");
        // And a point below the camera projects into the lower image half at zero pitch.
        c.rotation_deg = [0.0; 3];
        let (p, _) = c.project(DVec3::new(2.0, 0.0, -0.5)).unwrap();
        assert!(p.y > 530.0);
        let (p, _) = c.project(DVec3::new(2.0, 0.5, 0.0)).unwrap();
        assert!(p.x < 950.0, "left (+y) is the image's left");
    }

    #[test]
    fn erp_pixel_formula() {
        let c = erp([-180.0, 180.0], [-90.0, 90.0], 3600, 1800);
        // Pixel (u, v): phi = 180 - 360 (u + 0.5) / W, theta = 90 - 180 (v + 0.5) / H.
        let (u, v) = (899.0, 299.0);
        let d = c.ray(DVec2::new(u + 0.5, v + 0.5));
        let phi = (180.0 - 360.0 * (u + 0.5) / 3600.0f64).to_radians();
        let theta = (90.0 - 180.0 * (v + 0.5) / 1800.0f64).to_radians();
        let want = DVec3::new(
            theta.cos() * phi.cos(),
            theta.cos() * phi.sin(),
            theta.sin(),
        );
        assert!(close(d, want, 1e-12));
        // The image centre looks forward, the left quarter left (+y), the top row up.
        assert!(close(c.ray(DVec2::new(1800.0, 900.0)), DVec3::X, 1e-12));
        assert!(close(c.ray(DVec2::new(900.0, 900.0)), DVec3::Y, 1e-12));
        assert!(c.ray(DVec2::new(10.0, 0.0)).z > 0.999);
        // Full panorama wraps: straight behind is x = 0, never W.
        let (p, r) = c.project(DVec3::new(-3.0, 0.0, 0.0)).unwrap();
        assert!(p.x.abs() < 1e-9 && (p.y - 900.0).abs() < 1e-9 && (r - 3.0).abs() < 1e-12);
        assert!(c.project(DVec3::ZERO).is_none());
    }

    #[test]
    fn erp_ranges_and_none_outside() {
        let c = erp([-90.0, 90.0], [-45.0, 45.0], 2048, 1024);
        assert!(c.project(DVec3::new(-1.0, 0.0, 0.0)).is_none(), "behind");
        assert!(c.project(DVec3::new(1.0, 0.0, 1.5)).is_none(), "too high");
        let (p, _) = c.project(DVec3::new(1.0, 0.0, 0.0)).unwrap();
        assert!((p - DVec2::new(1024.0, 512.0)).length() < 1e-9);
        // A range across the seam (phi 90..270: the back half).
        let back = erp([90.0, 270.0], [-90.0, 90.0], 1800, 900);
        for i in [0.5, 450.0, 899.5, 1350.25, 1799.5] {
            let q = DVec2::new(i, 300.5);
            let (p, d) = back.project(back.unproject(q, 4.0)).unwrap();
            assert!(
                (p - q).length() < 1e-9 && (d - 4.0).abs() < 1e-12,
                "{q} -> {p}"
            );
        }
        assert!(back.project(DVec3::X).is_none());
    }

    #[test]
    fn perspective_formula_and_behind() {
        let c = persp();
        let p = DVec3::new(2.0, 0.3, -0.1);
        let (px, d) = c.project(p).unwrap();
        assert!((px.x - (-1000.0 * 0.3 / 2.0 + 950.0)).abs() < 1e-12);
        assert!((px.y - (-1010.0 * -0.1 / 2.0 + 530.0)).abs() < 1e-12);
        assert_eq!(d, 2.0);
        assert!(close(c.unproject(px, d), p, 1e-12));
        assert!(c.project(DVec3::new(-1.0, 0.0, 0.0)).is_none());
        assert!(c.project(DVec3::new(0.0, 1.0, 0.0)).is_none());
        // Far off to the side: returned, but outside the image.
        let (px, _) = c.project(DVec3::new(1.0, 5.0, 0.0)).unwrap();
        assert!(!c.in_image(px));
        assert!(c.in_image(DVec2::new(0.0, 0.0)) && !c.in_image(DVec2::new(1920.0, 5.0)));
    }

    #[test]
    fn world_camera_round_trip_and_relative_transform() {
        let (a, b) = (persp(), erp([-90.0, 90.0], [-90.0, 90.0], 2048, 2048));
        let x = DVec3::new(3.0, -0.7, 0.4);
        assert!(close(a.to_camera(a.to_world(x)), x, 1e-12));
        let (m, t) = relative_transform(&a, &b);
        let y = m * x + t;
        assert!(close(y, b.to_camera(a.to_world(x)), 1e-12));
        // a is a rotation, b the reference position seen from the target.
        assert!((m.determinant() - 1.0).abs() < 1e-12);
        assert!(close(m.transpose() * m * DVec3::ONE, DVec3::ONE, 1e-12));
        assert!(close(t, b.to_camera(a.position), 1e-12));
        // Identity on itself.
        let (m, t) = relative_transform(&a, &a);
        assert!(close(m * x + t, x, 1e-12));
        // Warping a pixel agrees with going through the world.
        let q = DVec2::new(700.5, 400.5);
        let world = a.to_world(a.unproject(q, 3.0));
        let (p, d) = a.warp(&b, q, 3.0).unwrap();
        let (p2, d2) = b.project(b.to_camera(world)).unwrap();
        assert!((p - p2).length() < 1e-9 && (d - d2).abs() < 1e-12);
    }

    /// `render::Camera::pixel_ray` and `mpeg::Camera` agree after the frame conversion.
    fn assert_render_agrees(c: &Camera) {
        let rc = c.to_render_camera();
        rc.validate().unwrap();
        assert_eq!((rc.width(), rc.height()), (c.width(), c.height()));
        let (w, h) = (c.width() as f64, c.height() as f64);
        for (fx, fy) in [
            (0.5, 0.5),
            (0.1, 0.2),
            (0.9, 0.35),
            (0.25, 0.8),
            (0.77, 0.93),
        ] {
            let p = DVec2::new((fx * w).floor() + 0.5, (fy * h).floor() + 0.5);
            let (origin, dir) = rc.pixel_ray(p.x, p.y);
            let want = omaf_to_bevy(c.rotation() * c.ray(p).normalize());
            assert!(close(dir, want, 1e-9), "{}: {p}: {dir} vs {want}", c.name);
            assert!(close(origin, omaf_to_bevy(c.position), 1e-12));
            // And back: the world point along the render ray projects to the same pixel.
            let world = bevy_to_omaf(origin + dir * 2.5);
            let (q, _) = c.project(c.to_camera(world)).unwrap();
            assert!((q - p).length() < 1e-6, "{}: {p} -> {q}", c.name);
        }
    }

    #[test]
    fn render_camera_agrees() {
        assert_render_agrees(&persp());
        assert_render_agrees(&erp([-180.0, 180.0], [-90.0, 90.0], 4096, 2048));
        assert_render_agrees(&erp([-90.0, 90.0], [-45.0, 45.0], 4096, 2048));
        // An asymmetric range: [a, b] becomes our [-b, -a].
        let c = erp([-30.0, 120.0], [-20.0, 70.0], 1500, 900);
        match c.to_render_camera() {
            render::Camera::Equirect {
                hor_range_deg,
                ver_range_deg,
                ..
            } => {
                assert_eq!(hor_range_deg, [-120.0, 30.0]);
                assert_eq!(ver_range_deg, [-20.0, 70.0]);
            }
            other => panic!("{other:?}"),
        }
        assert_render_agrees(&c);
    }
}
