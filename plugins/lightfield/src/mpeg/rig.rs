//! Built-in camera rigs: MPEG camera files generated in code from a rig's description, so that
//! every 3DoF+ command and test has a rig without any third-party file.
//!
//! Two layouts, each of the kind of a well-known MPEG immersive-video capture:
//!
//! - [`MuseumRig`], like *TechnicolorMuseum*: `N` outward-facing 180 x 180-degree
//!   equirectangular cameras spread evenly (a Fibonacci lattice, equal area per camera) over a
//!   spherical cap of radius `r` around the rig centre. The default is the whole sphere, 24
//!   cameras of 2048 x 2048 at 0.3 m around `(0, 0, 1.65)` (a standing viewer's eye height),
//!   depth range 0.5-25 m, 10-bit texture and depth.
//! - [`ClassroomRig`], like *ClassroomVideo*: 15 full 360 x 180-degree equirectangular cameras
//!   of 4096 x 2048, all facing forward, on a small grid: one at the centre, a hexagonal ring of
//!   six at the spacing `s`, the six next lattice points of the same hexagonal lattice at
//!   `s sqrt(3)`, and one above and one below the centre at `s`. Default `s` = 6 cm, depth
//!   range 0.8-1000 m (RVS writes an infinite far plane as 1000).
//!
//! Both files also carry the usual non-source cameras: `viewport` (a 90-degree perspective view
//! of 2048 x 2048 at the centre) and `center` (a 4096 x 2048 360-degree panorama at the centre),
//! which experiments use as target projections. Source cameras are named `v0`, `v1`, ... so that
//! [`CameraFile::source_cameras`] finds them, and the files are written in the RVS 3.0 layout
//! that MPEG's RVS reads.
//!
//! `lfvr generate rig --layout museum|classroom -o cameras.json` writes them; every command that
//! takes `--cameras` uses the Museum-like rig when none is given.

use super::camera::{Camera, Projection};
use super::json::CameraFile;
use crate::error::{LfError, Result};
use glam::DVec3;
use serde_json::{Value, json};

/// The largest number of source cameras a generated rig may have.
pub const MAX_RIG_VIEWS: usize = 1024;

/// A built-in rig layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RigLayout {
    /// Outward-facing 180-degree ERP cameras on a spherical cap ([`MuseumRig`]).
    Museum,
    /// 360-degree ERP cameras on a small hexagonal grid ([`ClassroomRig`]).
    Classroom,
}

impl RigLayout {
    /// The layout's name as the command line spells it (`museum`, `classroom`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Museum => "museum",
            Self::Classroom => "classroom",
        }
    }

    /// The layout's camera file with its default parameters.
    pub fn default_file(self) -> CameraFile {
        match self {
            Self::Museum => MuseumRig::default()
                .camera_file()
                .expect("the default Museum-like rig is valid"),
            Self::Classroom => ClassroomRig::default()
                .camera_file()
                .expect("the default Classroom-like rig is valid"),
        }
    }
}

impl std::str::FromStr for RigLayout {
    type Err = LfError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "museum" => Ok(Self::Museum),
            "classroom" => Ok(Self::Classroom),
            _ => Err(LfError::Invalid(format!(
                "unknown rig layout `{s}`: expected `museum` or `classroom`"
            ))),
        }
    }
}

/// A rig of outward-facing 180 x 180-degree equirectangular cameras on a spherical cap, of the
/// kind of the Technicolor Museum rig. Positions and directions are in OMAF axes (`x`
/// forward, `y` left, `z` up), lengths in metres, angles in degrees.
#[derive(Clone, Debug, PartialEq)]
pub struct MuseumRig {
    /// Number of source cameras `N` (1..=[`MAX_RIG_VIEWS`]); default 24.
    pub views: usize,
    /// Distance of every camera from the rig centre, metres; default 0.3.
    pub radius_m: f64,
    /// Half-angle of the spherical cap around the forward axis (`+x`), degrees, in (0, 180];
    /// 180 (the default) is the whole sphere, 90 the front hemisphere.
    pub cap_deg: f64,
    /// The rig centre (`BoundingBox_center`), metres; default `(0, 0, 1.65)`.
    pub centre: DVec3,
    /// Width and height of each source camera, pixels; default 2048.
    pub resolution: u32,
    /// `Depth_range` `[near, far]`, metres; default `[0.5, 25]`.
    pub depth_range: [f64; 2],
    /// `BitDepthColor` and `BitDepthDepth`; default 10 and 10.
    pub bit_depths: [u32; 2],
}

impl Default for MuseumRig {
    fn default() -> Self {
        Self {
            views: 24,
            radius_m: 0.3,
            cap_deg: 180.0,
            centre: DVec3::new(0.0, 0.0, 1.65),
            resolution: 2048,
            depth_range: [0.5, 25.0],
            bit_depths: [10, 10],
        }
    }
}

/// A rig of 360 x 180-degree equirectangular cameras on a small hexagonal grid, of the kind of
/// the ClassroomVideo rig. OMAF axes, metres.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassroomRig {
    /// Spacing `s` of the hexagonal lattice (and of the vertical pair), metres; default 0.06.
    pub spacing_m: f64,
    /// The rig centre (`BoundingBox_center`), metres; default the origin.
    pub centre: DVec3,
    /// `[width, height]` of each source camera, pixels; default `[4096, 2048]`.
    pub resolution: [u32; 2],
    /// `Depth_range` `[near, far]`, metres; default `[0.8, 1000]` (far >= 1000 is infinite).
    pub depth_range: [f64; 2],
    /// `BitDepthColor` and `BitDepthDepth`; default 10 and 10.
    pub bit_depths: [u32; 2],
}

impl Default for ClassroomRig {
    fn default() -> Self {
        Self {
            spacing_m: 0.06,
            centre: DVec3::ZERO,
            resolution: [4096, 2048],
            depth_range: [0.8, 1000.0],
            bit_depths: [10, 10],
        }
    }
}

/// The golden angle, radians: successive Fibonacci-lattice points turn by it.
fn golden_angle() -> f64 {
    std::f64::consts::PI * (3.0 - 5f64.sqrt())
}

/// Rounds a coordinate to 0.1 micrometre (angles to 0.1 micro-degree): the files stay short and
/// the written numbers are exactly the ones the cameras use.
fn round7(x: f64) -> f64 {
    let r = (x * 1e7).round() / 1e7;
    if r == 0.0 { 0.0 } else { r }
}

fn check_common(centre: DVec3, depth_range: [f64; 2], bit_depths: [u32; 2]) -> Result<()> {
    if !centre.is_finite() {
        return Err(LfError::Invalid(format!(
            "rig centre must be finite, got {centre}"
        )));
    }
    let [near, far] = depth_range;
    if !(near.is_finite() && near > 0.0 && far > near) {
        return Err(LfError::Invalid(format!(
            "rig depth range must be 0 < near < far, got [{near}, {far}]"
        )));
    }
    for (b, what) in bit_depths
        .into_iter()
        .zip(["BitDepthColor", "BitDepthDepth"])
    {
        if !(8..=16).contains(&b) {
            return Err(LfError::Invalid(format!(
                "rig {what} must be in 8..=16, got {b}"
            )));
        }
    }
    Ok(())
}

/// The `viewport` and `center` cameras of a rig centred at `centre`.
fn target_cameras(centre: DVec3, depth_range: [f64; 2], bit_depths: [u32; 2]) -> [Camera; 2] {
    let viewport = rig_camera(
        "viewport",
        centre,
        [0.0; 3],
        [2048, 2048],
        Projection::Perspective {
            focal: [1024.0, 1024.0],
            principal: [1024.0, 1024.0],
        },
        depth_range,
        bit_depths,
    );
    let center = rig_camera(
        "center",
        centre,
        [0.0; 3],
        [4096, 2048],
        Projection::Equirect {
            hor_range_deg: [-180.0, 180.0],
            ver_range_deg: [-90.0, 90.0],
        },
        depth_range,
        bit_depths,
    );
    [viewport, center]
}

/// A camera of a rig: [`Camera::new`] with the rig's bit depths and the per-camera keys the
/// RVS-era files carry.
fn rig_camera(
    name: impl Into<String>,
    position: DVec3,
    rotation_deg: [f64; 3],
    resolution: [u32; 2],
    projection: Projection,
    depth_range: [f64; 2],
    bit_depths: [u32; 2],
) -> Camera {
    let mut c = Camera::new(
        name,
        position,
        rotation_deg,
        resolution,
        projection,
        depth_range,
    );
    c.bit_depth_color = bit_depths[0];
    c.bit_depth_depth = bit_depths[1];
    c.extra.insert("Depthmap".into(), Value::from(1));
    c.extra.insert("Background".into(), Value::from(1));
    c
}

fn file(content_name: &str, centre: DVec3, informative: Value, cameras: Vec<Camera>) -> CameraFile {
    CameraFile {
        version: "3.0".into(),
        content_name: Some(content_name.into()),
        bounding_box_center: Some(centre),
        fps: Some(30.0),
        frames_number: Some(1),
        informative,
        cameras,
        extra: Default::default(),
    }
}

impl MuseumRig {
    /// The outward unit directions (OMAF axes) of the `N` cameras: a Fibonacci lattice on the
    /// cap, `cos(polar)` uniform in `[cos(cap), 1]` (equal area per camera), the azimuth
    /// advancing by the golden angle.
    pub fn directions(&self) -> Vec<DVec3> {
        let n = self.views as f64;
        let cos_cap = self.cap_deg.to_radians().cos();
        (0..self.views)
            .map(|i| {
                let c = 1.0 - (1.0 - cos_cap) * (i as f64 + 0.5) / n;
                let s = (1.0 - c * c).max(0.0).sqrt();
                let a = golden_angle() * i as f64;
                DVec3::new(c, s * a.cos(), s * a.sin())
            })
            .collect()
    }

    /// The rig's camera file: `viewport`, `center`, then `v0 .. v{N-1}`, each `vi` at
    /// `centre + radius * direction_i` looking along `direction_i` (yaw `atan2(y, x)`, pitch
    /// `-asin(z)`: positive pitch looks down, as in MPEG's files; roll 0).
    pub fn camera_file(&self) -> Result<CameraFile> {
        check_common(self.centre, self.depth_range, self.bit_depths)?;
        if !(1..=MAX_RIG_VIEWS).contains(&self.views) {
            return Err(LfError::Invalid(format!(
                "a Museum-like rig has 1..={MAX_RIG_VIEWS} views, got {}",
                self.views
            )));
        }
        if !(self.radius_m.is_finite() && self.radius_m > 0.0 && self.radius_m <= 100.0) {
            return Err(LfError::Invalid(format!(
                "rig radius must be in (0, 100] m, got {}",
                self.radius_m
            )));
        }
        if !(self.cap_deg.is_finite() && self.cap_deg > 0.0 && self.cap_deg <= 180.0) {
            return Err(LfError::Invalid(format!(
                "rig cap half-angle must be in (0, 180] degrees, got {}",
                self.cap_deg
            )));
        }
        let max = crate::lightfield::MAX_SIDE as u32;
        if !((2..=max).contains(&self.resolution) && self.resolution.is_multiple_of(2)) {
            return Err(LfError::Invalid(format!(
                "rig resolution must be even and in 2..={}, got {}",
                crate::lightfield::MAX_SIDE,
                self.resolution
            )));
        }
        let mut cameras = target_cameras(self.centre, self.depth_range, self.bit_depths).to_vec();
        for (i, d) in self.directions().into_iter().enumerate() {
            let p = self.centre + self.radius_m * d;
            let yaw = d.y.atan2(d.x).to_degrees();
            let pitch = -d.z.clamp(-1.0, 1.0).asin().to_degrees();
            cameras.push(rig_camera(
                format!("v{i}"),
                DVec3::new(round7(p.x), round7(p.y), round7(p.z)),
                [round7(yaw), round7(pitch), 0.0],
                [self.resolution, self.resolution],
                Projection::Equirect {
                    hor_range_deg: [-90.0, 90.0],
                    ver_range_deg: [-90.0, 90.0],
                },
                self.depth_range,
                self.bit_depths,
            ));
        }
        let info = json!({
            "Cameras_number": self.views,
            "RigRadius": self.radius_m,
            "CapHalfAngle": self.cap_deg,
            "Layout": "lfvr built-in museum rig: outward-facing 180x180 ERP cameras on a Fibonacci lattice",
        });
        Ok(file("MuseumRig", self.centre, info, cameras))
    }
}

impl ClassroomRig {
    /// The offsets (OMAF axes, metres) of the 15 cameras from the centre, in file order: the
    /// centre; the ring of six at `s` (azimuths 30, 90, ..., 330 degrees); below and above the
    /// centre at `s`; the six lattice points at `s sqrt(3)` (azimuths 0, 60, ..., 300 degrees).
    pub fn offsets(&self) -> Vec<DVec3> {
        let s = self.spacing_m;
        let ring = |r: f64, start_deg: f64| {
            (0..6).map(move |k| {
                let a = (start_deg + 60.0 * k as f64).to_radians();
                DVec3::new(r * a.cos(), r * a.sin(), 0.0)
            })
        };
        std::iter::once(DVec3::ZERO)
            .chain(ring(s, 30.0))
            .chain([DVec3::new(0.0, 0.0, -s), DVec3::new(0.0, 0.0, s)])
            .chain(ring(s * 3f64.sqrt(), 0.0))
            .collect()
    }

    /// The rig's camera file: `viewport`, `center`, then `v0 .. v14` at [`Self::offsets`] from
    /// the centre, every camera facing forward (rotation 0).
    pub fn camera_file(&self) -> Result<CameraFile> {
        check_common(self.centre, self.depth_range, self.bit_depths)?;
        if !(self.spacing_m.is_finite() && self.spacing_m > 0.0 && self.spacing_m <= 10.0) {
            return Err(LfError::Invalid(format!(
                "rig spacing must be in (0, 10] m, got {}",
                self.spacing_m
            )));
        }
        let [w, h] = self.resolution;
        let max = crate::lightfield::MAX_SIDE as u32;
        let side_ok = |v: u32| (2..=max).contains(&v) && v.is_multiple_of(2);
        if !(side_ok(w) && side_ok(h)) {
            return Err(LfError::Invalid(format!(
                "rig resolution must be even and in 2..={max} on both axes, got {w}x{h}"
            )));
        }
        let mut cameras = target_cameras(self.centre, self.depth_range, self.bit_depths).to_vec();
        for (i, o) in self.offsets().into_iter().enumerate() {
            let p = self.centre + o;
            cameras.push(rig_camera(
                format!("v{i}"),
                DVec3::new(round7(p.x), round7(p.y), round7(p.z)),
                [0.0; 3],
                self.resolution,
                Projection::Equirect {
                    hor_range_deg: [-180.0, 180.0],
                    ver_range_deg: [-90.0, 90.0],
                },
                self.depth_range,
                self.bit_depths,
            ));
        }
        let info = json!({
            "Cameras_number": cameras.len() - 2,
            "Spacing": self.spacing_m,
            "Layout": "lfvr built-in classroom rig: 360x180 ERP cameras on a hexagonal grid",
        });
        Ok(file("ClassroomRig", self.centre, info, cameras))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    #[test]
    fn museum_rig_looks_outward_from_a_sphere_and_covers_it_evenly() {
        let rig = MuseumRig::default();
        let file = rig.camera_file().unwrap();
        let src = file.source_cameras();
        assert_eq!(src.len(), 24);
        assert_eq!(file.cameras.len(), 26);
        let centre = file.bounding_box_center.unwrap();
        assert_eq!(centre, DVec3::new(0.0, 0.0, 1.65));
        for c in &src {
            assert_eq!(c.resolution, [2048, 2048]);
            assert_eq!((c.bit_depth_color, c.bit_depth_depth), (10, 10));
            let out = c.position - centre;
            assert!((out.length() - 0.3).abs() < 1e-6, "{}: {}", c.name, out);
            // The optical axis (from Yaw/Pitch through the MPEG rotation convention) is the
            // outward direction.
            assert!(c.forward().dot(out.normalize()) > 1.0 - 1e-9, "{}", c.name);
            // The centre pixel looks along it too.
            let dir = c.rotation() * c.ray(DVec2::new(1024.0, 1024.0));
            assert!((dir.normalize() - c.forward()).length() < 1e-12);
        }
        // Even spread: every direction of the sphere is within 40 degrees of some camera (24
        // equal-area cells of a sphere have a circumradius of about 28 degrees), and no two
        // cameras are closer than 25 degrees.
        let dirs = rig.directions();
        let mut worst = 1.0f64;
        for i in 0..2000 {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / 2000.0;
            let a = 2.399963 * i as f64;
            let s = (1.0 - z * z).sqrt();
            let p = DVec3::new(s * a.cos(), s * a.sin(), z);
            let best = dirs.iter().map(|d| d.dot(p)).fold(-1.0, f64::max);
            worst = worst.min(best);
        }
        assert!(
            worst > 40f64.to_radians().cos(),
            "{}",
            worst.acos().to_degrees()
        );
        for (i, a) in dirs.iter().enumerate() {
            for b in &dirs[i + 1..] {
                assert!(a.dot(*b) < 25f64.to_radians().cos());
            }
        }
        // Both hemispheres (up/down, front/back, left/right) hold cameras.
        for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
            let n = dirs.iter().filter(|d| d.dot(axis) > 0.0).count();
            assert!((8..=16).contains(&n), "{axis}: {n}");
        }
    }

    #[test]
    fn museum_cap_keeps_cameras_inside_it() {
        let rig = MuseumRig {
            views: 9,
            cap_deg: 60.0,
            radius_m: 0.5,
            ..Default::default()
        };
        let file = rig.camera_file().unwrap();
        assert_eq!(file.source_cameras().len(), 9);
        for d in rig.directions() {
            assert!(d.x >= 60f64.to_radians().cos() - 1e-12, "{d}");
            assert!((d.length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn classroom_rig_is_a_hexagonal_grid_of_360_cameras() {
        let file = ClassroomRig::default().camera_file().unwrap();
        let src = file.source_cameras();
        assert_eq!(src.len(), 15);
        assert_eq!(src[0].position, DVec3::ZERO);
        let mut radii: Vec<f64> = src.iter().map(|c| c.position.length()).collect();
        radii.sort_by(f64::total_cmp);
        assert_eq!(radii[0], 0.0);
        for r in &radii[1..9] {
            assert!((r - 0.06).abs() < 1e-6, "{r}");
        }
        for r in &radii[9..] {
            assert!((r - 0.06 * 3f64.sqrt()).abs() < 1e-6, "{r}");
        }
        // Nearest neighbours in the horizontal plane are one spacing apart (a lattice).
        for c in &src {
            if c.position.z != 0.0 {
                continue;
            }
            let nearest = src
                .iter()
                .filter(|o| o.name != c.name && o.position.z == 0.0)
                .map(|o| (o.position - c.position).length())
                .fold(f64::INFINITY, f64::min);
            assert!((nearest - 0.06).abs() < 1e-6, "{}: {nearest}", c.name);
        }
        for c in &src {
            assert_eq!(c.rotation_deg, [0.0; 3]);
            assert_eq!(c.resolution, [4096, 2048]);
            assert!(c.is_equirect() && c.far_is_infinite());
        }
    }

    #[test]
    fn rig_files_round_trip_and_carry_the_target_cameras() {
        for layout in [RigLayout::Museum, RigLayout::Classroom] {
            let file = layout.default_file();
            let back = CameraFile::from_json_str(&file.to_json_string(), "rig.json").unwrap();
            assert_eq!(back, file, "{}", layout.name());
            assert_eq!(layout.name().parse::<RigLayout>().unwrap(), layout);
            let vp = file.camera("viewport").unwrap();
            assert!(!vp.is_equirect() && vp.resolution == [2048, 2048]);
            let c = file.camera("center").unwrap();
            assert!(c.is_equirect() && c.resolution == [4096, 2048]);
            assert_eq!(Some(c.position), file.bounding_box_center);
        }
        assert!("dome".parse::<RigLayout>().is_err());
    }

    #[test]
    fn bad_rig_parameters_are_errors() {
        let bad = [
            MuseumRig {
                views: 0,
                ..Default::default()
            },
            MuseumRig {
                views: MAX_RIG_VIEWS + 1,
                ..Default::default()
            },
            MuseumRig {
                radius_m: f64::NAN,
                ..Default::default()
            },
            MuseumRig {
                cap_deg: 0.0,
                ..Default::default()
            },
            MuseumRig {
                resolution: 1001,
                ..Default::default()
            },
            MuseumRig {
                depth_range: [2.0, 1.0],
                ..Default::default()
            },
        ];
        for rig in bad {
            assert!(rig.camera_file().is_err(), "{rig:?}");
        }
        let c = ClassroomRig {
            spacing_m: -1.0,
            ..Default::default()
        };
        assert!(c.camera_file().is_err());
    }
}
