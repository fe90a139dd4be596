//! Gaze mapping: eye-gaze direction to panorama pixel (thesis Eq. 3.1-3.3), its inverse, and the
//! panorama rectangles that a head-mounted viewport covers (thesis 3.2.2).
//!
//! # The one equirectangular convention
//!
//! Directions are in Bevy's world frame: right-handed, `+x` right, `+y` up, `-z` forward. A
//! direction has longitude `lon` (radians, `0` straight ahead, positive to the right) and latitude
//! `lat` (radians, positive up):
//!
//! ```text
//! dir = (cos lat * sin lon,  sin lat,  -cos lat * cos lon)
//! ```
//!
//! A panorama covering longitudes `[lon_min, lon_max]` and latitudes `[lat_min, lat_max]` maps
//! them linearly to normalised coordinates `u = (lon - lon_min) / (lon_max - lon_min)` (left to
//! right) and `v = (lat_max - lat) / (lat_max - lat_min)` (top to bottom), and to continuous pixel
//! coordinates `P = (u W, v H)`; pixel `(i, j)` has its centre at `(i + 0.5, j + 0.5)`. For a full
//! panorama the forward direction is the image centre and the seam is straight behind.
//!
//! Thesis Eq. 3.1-3.3 (`r_theta = atan(D_z / D_x) + pi / 2`, `r_phi = acos(D_y)`,
//! `P = (r_theta / 2 pi W, r_phi / pi H)`) is written for Unity's left-handed frame (x right,
//! y up, z forward), i.e. Bevy's `(x, y, -z)`. Taken literally in that frame it puts the
//! viewer's right at `m = 0.25`, left of centre: a mirrored panorama, which the Unity player's
//! sphere UVs mirror back when seen from inside. Our convention shows the panorama un-mirrored
//! from inside and equals Eq. 3.1-3.3 applied to `D = (-x, y, -z)`. [`thesis_gaze_to_pixel`]
//! implements the equations literally (with `atan2`, so every quadrant is right) and a test checks
//! the relation.
//!
//! MPEG's ERP (OMAF axes) uses `phi = -lon` (its `phi` grows to the left), so an MPEG
//! `Hor_range` of `[a, b]` is our longitude range `[-b, -a]`; the symmetric ranges of the shared
//! camera files are the same in both.

use glam::{DQuat, DVec2, DVec3};
use std::f64::consts::{PI, TAU};

/// Unit direction of longitude `lon` and latitude `lat` (radians).
#[inline]
pub fn lonlat_to_direction(lon: f64, lat: f64) -> DVec3 {
    let (sl, cl) = lon.sin_cos();
    let (sa, ca) = lat.sin_cos();
    DVec3::new(ca * sl, sa, -ca * cl)
}

/// Longitude in `(-pi, pi]` and latitude in `[-pi/2, pi/2]` of a (not necessarily unit) direction.
#[inline]
pub fn direction_to_lonlat(dir: DVec3) -> (f64, f64) {
    let lon = dir.x.atan2(-dir.z);
    let lat = dir.y.atan2((dir.x * dir.x + dir.z * dir.z).sqrt());
    (lon, lat)
}

/// The local east (increasing longitude) and south (increasing image row) unit vectors at a
/// direction: the tangent frame in which panorama light fields offset their views.
pub fn tangent_frame(lon: f64, lat: f64) -> (DVec3, DVec3) {
    let (sl, cl) = lon.sin_cos();
    let (sa, ca) = lat.sin_cos();
    let east = DVec3::new(cl, 0.0, sl);
    let south = DVec3::new(sa * sl, -ca, -sa * cl);
    (east, south)
}

/// An angle wrapped to `[-pi, pi)`.
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

/// Thesis Eq. 3.1-3.3 verbatim, in the thesis's (Unity) frame: gaze vector `d` to panorama
/// pixel coordinates for a full `w x h` panorama. `atan(D_z / D_x)` is evaluated as
/// `atan2(D_z, D_x)` so that all four quadrants map correctly; the result is wrapped to `[0, w)`.
pub fn thesis_gaze_to_pixel(d: DVec3, w: f64, h: f64) -> DVec2 {
    let d = d.normalize();
    let r_theta = d.z.atan2(d.x) + PI / 2.0; // Eq. 3.1
    let r_phi = d.y.clamp(-1.0, 1.0).acos();
    let m = (r_theta / TAU).rem_euclid(1.0); // Eq. 3.2
    let n = r_phi / PI;
    DVec2::new(m * w, n * h) // Eq. 3.3
}

/// The thesis's (Unity) frame vector for a direction in our frame (see the module docs).
pub fn to_thesis_frame(dir: DVec3) -> DVec3 {
    DVec3::new(-dir.x, dir.y, -dir.z)
}

/// An equirectangular image geometry: size and covered longitude/latitude ranges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Equirect {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Longitude range `[min, max]` in degrees (left edge, right edge).
    pub hor_range_deg: [f64; 2],
    /// Latitude range `[min, max]` in degrees (bottom edge, top edge).
    pub ver_range_deg: [f64; 2],
}

impl Equirect {
    /// A full 360 x 180 degree panorama of `width x height` pixels.
    pub fn full(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            hor_range_deg: [-180.0, 180.0],
            ver_range_deg: [-90.0, 90.0],
        }
    }

    /// Whether the longitude range is a full turn (the image wraps at its seam).
    pub fn wraps(&self) -> bool {
        ((self.hor_range_deg[1] - self.hor_range_deg[0]).abs() - 360.0).abs() < 1e-9
    }

    fn lon_span(&self) -> f64 {
        (self.hor_range_deg[1] - self.hor_range_deg[0]).to_radians()
    }

    fn lat_span(&self) -> f64 {
        (self.ver_range_deg[1] - self.ver_range_deg[0]).to_radians()
    }

    /// Pixels per radian of longitude.
    pub fn pixels_per_radian_x(&self) -> f64 {
        self.width as f64 / self.lon_span()
    }

    /// Pixels per radian of latitude.
    pub fn pixels_per_radian_y(&self) -> f64 {
        self.height as f64 / self.lat_span()
    }

    /// Longitude and latitude (radians) of continuous pixel coordinates `p` (pixel centres at
    /// `+0.5`).
    pub fn pixel_to_lonlat(&self, p: DVec2) -> (f64, f64) {
        let lon = self.hor_range_deg[0].to_radians() + p.x / self.width as f64 * self.lon_span();
        let lat = self.ver_range_deg[1].to_radians() - p.y / self.height as f64 * self.lat_span();
        (lon, lat)
    }

    /// Unit direction through continuous pixel coordinates `p`.
    pub fn pixel_to_direction(&self, p: DVec2) -> DVec3 {
        let (lon, lat) = self.pixel_to_lonlat(p);
        lonlat_to_direction(lon, lat)
    }

    /// Continuous pixel coordinates of a direction; `None` when it falls outside the covered
    /// ranges. For a full panorama `x` is in `[0, W)` and `y` in `[0, H]`.
    pub fn direction_to_pixel(&self, dir: DVec3) -> Option<DVec2> {
        let (mut lon, lat) = direction_to_lonlat(dir);
        let lon_min = self.hor_range_deg[0].to_radians();
        if self.wraps() {
            lon = lon_min + (lon - lon_min).rem_euclid(TAU);
        } else {
            // The longitude nearest the range's centre (ranges may extend past +-180 degrees).
            let centre = lon_min + self.lon_span() / 2.0;
            lon = centre + wrap_pi(lon - centre);
        }
        let x = (lon - lon_min) / self.lon_span() * self.width as f64;
        let y = (self.ver_range_deg[1].to_radians() - lat) / self.lat_span() * self.height as f64;
        let eps = 1e-9;
        if !self.wraps() && !(-eps..=self.width as f64 + eps).contains(&x) {
            return None;
        }
        if !(-eps..=self.height as f64 + eps).contains(&y) {
            return None;
        }
        Some(DVec2::new(x, y))
    }

    /// The integer pixel containing a direction (clamped to the image), if covered.
    pub fn direction_to_pixel_index(&self, dir: DVec3) -> Option<(usize, usize)> {
        let p = self.direction_to_pixel(dir)?;
        let x = (p.x.floor().max(0.0) as usize).min(self.width - 1);
        let y = (p.y.floor().max(0.0) as usize).min(self.height - 1);
        Some((x, y))
    }
}

/// The horizontal field of view, degrees, at which a planar light field without intrinsics is
/// shown and looked at (a pinhole centred on `-z`).
pub const PLANAR_FOV_DEG: f64 = 60.0;

/// How view directions map to a light field's pixels: the one display mapping of the suite,
/// used by the refocus engine's gaze and viewport, the player's panorama shader (which mirrors
/// it), the refocus plugin and the random-gaze protocol. Directions are in the frame of the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Display {
    /// Equirectangular.
    Equirect(Equirect),
    /// A pinhole image looking along `-z`: pixel `(cx + fx x / -z, cy - fy y / -z)`.
    Pinhole {
        /// Focal lengths `[fx, fy]` in pixels.
        focal_px: [f64; 2],
        /// Principal point `[cx, cy]` in pixels.
        principal_px: [f64; 2],
        /// Image size in pixels.
        size: [usize; 2],
    },
}

impl Display {
    /// The display of a `width x height` light field of `projection`: equirectangular fields as
    /// they are, perspective fields by their intrinsics, planar fields without intrinsics as a
    /// pinhole of [`PLANAR_FOV_DEG`] horizontally with square pixels.
    pub fn new(projection: &crate::Projection, width: usize, height: usize) -> Self {
        use crate::Projection;
        match *projection {
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => Self::Equirect(Equirect {
                width,
                height,
                hor_range_deg,
                ver_range_deg,
            }),
            Projection::Perspective {
                focal_px,
                principal_px,
            } => Self::Pinhole {
                focal_px,
                principal_px,
                size: [width, height],
            },
            Projection::Planar => {
                let f = width as f64 / 2.0 / (PLANAR_FOV_DEG.to_radians() / 2.0).tan();
                Self::Pinhole {
                    focal_px: [f, f],
                    principal_px: [width as f64 / 2.0, height as f64 / 2.0],
                    size: [width, height],
                }
            }
        }
    }

    /// The display of a light field.
    pub fn of(lf: &crate::LightField) -> Self {
        Self::new(lf.projection(), lf.width(), lf.height())
    }

    /// Image size in pixels.
    pub fn size(&self) -> (usize, usize) {
        match *self {
            Self::Equirect(e) => (e.width, e.height),
            Self::Pinhole { size, .. } => (size[0], size[1]),
        }
    }

    /// Continuous pixel coordinates (pixel centres at `+0.5`) of a direction, if the image
    /// covers it.
    pub fn direction_to_pixel(&self, dir: DVec3) -> Option<DVec2> {
        match *self {
            Self::Equirect(e) => e.direction_to_pixel(dir),
            Self::Pinhole {
                focal_px,
                principal_px,
                size,
            } => {
                if dir.z.is_nan() || dir.z >= 0.0 {
                    return None;
                }
                let p = DVec2::new(
                    principal_px[0] + focal_px[0] * dir.x / -dir.z,
                    principal_px[1] - focal_px[1] * dir.y / -dir.z,
                );
                ((0.0..=size[0] as f64).contains(&p.x) && (0.0..=size[1] as f64).contains(&p.y))
                    .then_some(p)
            }
        }
    }

    /// Unit direction through continuous pixel coordinates.
    pub fn pixel_to_direction(&self, p: DVec2) -> DVec3 {
        match *self {
            Self::Equirect(e) => e.pixel_to_direction(p),
            Self::Pinhole {
                focal_px,
                principal_px,
                ..
            } => DVec3::new(
                (p.x - principal_px[0]) / focal_px[0],
                -(p.y - principal_px[1]) / focal_px[1],
                -1.0,
            )
            .normalize(),
        }
    }

    /// The pixel rectangles a head-mounted viewport of `fov` looking along `head` covers
    /// ([`viewport_rects`]; the whole image for a pinhole display, which a headset sees whole).
    pub fn viewport_rects(&self, head: DQuat, fov: FieldOfView) -> Vec<PixelRect> {
        match self {
            Self::Equirect(e) => viewport_rects(e, head, fov),
            Self::Pinhole { size, .. } => vec![PixelRect::full(size[0], size[1])],
        }
    }

    /// The head orientation that looks straight at continuous pixel `p`: yaw and pitch towards
    /// it, no roll.
    pub fn head_towards(&self, p: DVec2) -> DQuat {
        let (lon, lat) = direction_to_lonlat(self.pixel_to_direction(p));
        head_from_lonlat_deg(lon.to_degrees(), lat.to_degrees(), 0.0)
    }
}

/// Gaze in head space plus head orientation to a world direction. The head looks along its local
/// `-z` with `+y` up; `head` rotates head space into world space.
pub fn gaze_to_world(head: DQuat, gaze_in_head: DVec3) -> DVec3 {
    (head * gaze_in_head).normalize()
}

/// The head orientation looking at panorama longitude `lon_deg` (positive to the right) and
/// latitude `lat_deg` (positive up), rolled by `roll_deg` (clockwise as seen by the viewer):
/// yaw about world up, then pitch, then roll. In pose terms ([`crate::pose::Pose`], MPEG's
/// angles) this is yaw `-lon`, pitch `-lat`, roll `roll`; a test pins the two.
pub fn head_from_lonlat_deg(lon_deg: f64, lat_deg: f64, roll_deg: f64) -> DQuat {
    DQuat::from_rotation_y(-lon_deg.to_radians())
        * DQuat::from_rotation_x(lat_deg.to_radians())
        * DQuat::from_rotation_z(-roll_deg.to_radians())
}

/// A half-open rectangle of panorama pixels `[x0, x1) x [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct PixelRect {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl PixelRect {
    /// The whole `w x h` image.
    pub fn full(w: usize, h: usize) -> Self {
        Self {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        }
    }
    /// Number of pixels.
    pub fn area(&self) -> usize {
        (self.x1 - self.x0) * (self.y1 - self.y0)
    }
    /// Whether pixel `(x, y)` lies inside.
    pub fn contains(&self, x: usize, y: usize) -> bool {
        (self.x0..self.x1).contains(&x) && (self.y0..self.y1).contains(&y)
    }
}

/// The field of view of a head-mounted display; thesis 3.2.2 uses about 100 x 100 degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct FieldOfView {
    /// Horizontal field of view in degrees (`0 < h < 180`).
    pub horizontal_deg: f64,
    /// Vertical field of view in degrees (`0 < v < 180`).
    pub vertical_deg: f64,
}

impl Default for FieldOfView {
    fn default() -> Self {
        Self {
            horizontal_deg: 100.0,
            vertical_deg: 100.0,
        }
    }
}

/// Samples per viewport edge when tracing its outline onto the panorama.
const EDGE_SAMPLES: usize = 96;
/// Pixels added around the traced outline (covers the curve between samples).
const MARGIN_PX: f64 = 2.0;

/// The panorama pixel rectangles covered by a viewport of `fov` looking along `head`.
///
/// The outline of the viewport (a perspective frustum) is traced onto the panorama; its latitude
/// and longitude extents bound every direction inside (neither has an interior extremum on the
/// sphere except at a pole, which is tested separately and widens the box to the full width).
/// On a full panorama a box crossing the seam is split in two. The union of the returned
/// rectangles contains every pixel the viewport sees.
pub fn viewport_rects(erp: &Equirect, head: DQuat, fov: FieldOfView) -> Vec<PixelRect> {
    let tx = (fov.horizontal_deg.clamp(1e-3, 179.0).to_radians() / 2.0).tan();
    let ty = (fov.vertical_deg.clamp(1e-3, 179.0).to_radians() / 2.0).tan();
    let (w, h) = (erp.width as f64, erp.height as f64);

    let mut lons = Vec::with_capacity(4 * EDGE_SAMPLES);
    let mut lat_min = f64::INFINITY;
    let mut lat_max = f64::NEG_INFINITY;
    for i in 0..4 * EDGE_SAMPLES {
        let t = (i % EDGE_SAMPLES) as f64 / EDGE_SAMPLES as f64 * 2.0 - 1.0;
        let (a, b) = match i / EDGE_SAMPLES {
            0 => (t, 1.0),
            1 => (1.0, -t),
            2 => (-t, -1.0),
            _ => (-1.0, t),
        };
        let dir = head * DVec3::new(a * tx, b * ty, -1.0);
        let (lon, lat) = direction_to_lonlat(dir);
        lons.push(lon);
        lat_min = lat_min.min(lat);
        lat_max = lat_max.max(lat);
    }
    let inside = |world: DVec3| {
        let l = head.inverse() * world;
        l.z < 0.0 && (l.x / -l.z).abs() <= tx && (l.y / -l.z).abs() <= ty
    };
    let north = inside(DVec3::Y);
    let south = inside(DVec3::NEG_Y);
    if north {
        lat_max = PI / 2.0;
    }
    if south {
        lat_min = -PI / 2.0;
    }

    let y0 = (erp.ver_range_deg[1].to_radians() - lat_max) * erp.pixels_per_radian_y() - MARGIN_PX;
    let y1 = (erp.ver_range_deg[1].to_radians() - lat_min) * erp.pixels_per_radian_y() + MARGIN_PX;
    let y0 = y0.floor().clamp(0.0, h) as usize;
    let y1 = y1.ceil().clamp(0.0, h) as usize;
    if y0 >= y1 {
        return Vec::new();
    }

    // Longitude extent: the smallest arc holding every outline longitude (the complement of the
    // largest gap between consecutive sorted longitudes).
    let (arc_start, arc_len) = if north || south {
        (0.0, TAU)
    } else {
        lons.sort_by(f64::total_cmp);
        let mut best_gap = lons[0] + TAU - lons[lons.len() - 1];
        let mut start = lons[0];
        for pair in lons.windows(2) {
            let gap = pair[1] - pair[0];
            if gap > best_gap {
                best_gap = gap;
                start = pair[1];
            }
        }
        (start, TAU - best_gap)
    };
    let ppr = erp.pixels_per_radian_x();
    let lon_min = erp.hor_range_deg[0].to_radians();
    let full = |y0, y1| {
        vec![PixelRect {
            x0: 0,
            y0,
            x1: erp.width,
            y1,
        }]
    };
    if arc_len * ppr + 2.0 * MARGIN_PX >= w {
        return full(y0, y1);
    }
    if erp.wraps() {
        let x0 = ((arc_start - lon_min).rem_euclid(TAU) * ppr - MARGIN_PX).floor() as i64;
        let x1 = x0 + (arc_len * ppr + 2.0 * MARGIN_PX).ceil() as i64 + 1;
        let wi = erp.width as i64;
        let (x0, x1) = if x0 < 0 { (x0 + wi, x1 + wi) } else { (x0, x1) };
        if x1 <= wi {
            vec![PixelRect {
                x0: x0 as usize,
                y0,
                x1: x1 as usize,
                y1,
            }]
        } else {
            vec![
                PixelRect {
                    x0: x0 as usize,
                    y0,
                    x1: erp.width,
                    y1,
                },
                PixelRect {
                    x0: 0,
                    y0,
                    x1: (x1 - wi) as usize,
                    y1,
                },
            ]
        }
    } else {
        // Partial panorama: the arc may leave the covered range; clamp it.
        let centre = lon_min + erp.lon_span() / 2.0;
        let a = wrap_pi(arc_start - centre) + erp.lon_span() / 2.0;
        let x0 = (a * ppr - MARGIN_PX).floor().clamp(0.0, w) as usize;
        let x1 = ((a + arc_len) * ppr + MARGIN_PX).ceil().clamp(0.0, w) as usize;
        if x0 >= x1 {
            Vec::new()
        } else {
            vec![PixelRect { x0, y0, x1, y1 }]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    fn close(a: DVec3, b: DVec3) -> bool {
        crate::test_support::close(a, b, 1e-9)
    }

    #[test]
    fn axes_follow_the_convention() {
        let erp = Equirect::full(4000, 2000);
        let c = |d| erp.direction_to_pixel(d).unwrap();
        assert!((c(DVec3::NEG_Z) - DVec2::new(2000.0, 1000.0)).length() < 1e-9);
        assert!((c(DVec3::X) - DVec2::new(3000.0, 1000.0)).length() < 1e-9);
        assert!((c(DVec3::NEG_X) - DVec2::new(1000.0, 1000.0)).length() < 1e-9);
        assert!(c(DVec3::Y).y.abs() < 1e-9);
        assert!((c(DVec3::NEG_Y).y - 2000.0).abs() < 1e-9);
        // Straight behind is the seam: x = 0 (not W) after wrapping.
        assert!(c(DVec3::Z).x.abs() < 1e-9 || (c(DVec3::Z).x - 4000.0).abs() < 1e-9);
    }

    #[test]
    fn pixel_direction_round_trip_everywhere() {
        let erp = Equirect::full(360, 180);
        for j in 0..180 {
            for i in 0..360 {
                let p = DVec2::new(i as f64 + 0.5, j as f64 + 0.5);
                let d = erp.pixel_to_direction(p);
                assert!((d.length() - 1.0).abs() < 1e-12);
                let q = erp.direction_to_pixel(d).unwrap();
                assert!((p - q).length() < 1e-9, "{p} -> {d} -> {q}");
                assert_eq!(erp.direction_to_pixel_index(d), Some((i, j)));
            }
        }
    }

    #[test]
    fn round_trip_at_poles_and_seam() {
        let erp = Equirect::full(3840, 1920);
        // Poles: any longitude, y = 0 or H.
        for lon in [-3.0, 0.0, 1.0, 3.1] {
            let top = erp
                .direction_to_pixel(lonlat_to_direction(lon, PI / 2.0))
                .unwrap();
            assert!(top.y.abs() < 1e-6);
            let bottom = erp
                .direction_to_pixel(lonlat_to_direction(lon, -PI / 2.0))
                .unwrap();
            assert!((bottom.y - 1920.0).abs() < 1e-6);
        }
        // Just either side of the seam land at opposite image edges.
        let left = erp
            .direction_to_pixel(lonlat_to_direction(-PI + 1e-6, 0.0))
            .unwrap();
        let right = erp
            .direction_to_pixel(lonlat_to_direction(PI - 1e-6, 0.0))
            .unwrap();
        assert!(left.x < 0.01 && right.x > 3839.99);
        assert_eq!(
            erp.direction_to_pixel_index(lonlat_to_direction(PI, 0.0)),
            Some((0, 960))
        );
    }

    #[test]
    fn thesis_equations_agree_with_our_convention() {
        let (w, h) = (3840.0, 1920.0);
        let erp = Equirect::full(3840, 1920);
        let mut rng = crate::stats::seeded_rng(1);
        for _ in 0..1000 {
            let mut r = || rng.random_range(-1.0..1.0);
            let d = DVec3::new(r(), r(), r());
            if d.length() < 1e-3 {
                continue;
            }
            let ours = erp.direction_to_pixel(d).unwrap();
            let thesis = thesis_gaze_to_pixel(to_thesis_frame(d), w, h);
            let dx = (ours.x - thesis.x).abs();
            assert!(dx.min(w - dx) < 1e-6 && (ours.y - thesis.y).abs() < 1e-6);
        }
    }

    #[test]
    fn partial_ranges() {
        let erp = Equirect {
            width: 2048,
            height: 2048,
            hor_range_deg: [-90.0, 90.0],
            ver_range_deg: [-90.0, 90.0],
        };
        assert!(!erp.wraps());
        assert!(erp.direction_to_pixel(DVec3::Z).is_none());
        let p = erp.direction_to_pixel(DVec3::X).unwrap();
        assert!((p.x - 2048.0).abs() < 1e-9);
        let q = DVec2::new(100.5, 1700.5);
        assert!((erp.direction_to_pixel(erp.pixel_to_direction(q)).unwrap() - q).length() < 1e-9);
        // A range across the seam: longitudes 90..270 degrees (the back half).
        let back = Equirect {
            width: 1800,
            height: 900,
            hor_range_deg: [90.0, 270.0],
            ver_range_deg: [-90.0, 90.0],
        };
        for i in [0usize, 450, 900, 1350, 1799] {
            let p = DVec2::new(i as f64 + 0.5, 300.5);
            let d = back.pixel_to_direction(p);
            let q = back.direction_to_pixel(d).unwrap();
            assert!((p - q).length() < 1e-6, "{p} -> {q}");
        }
        assert!(back.direction_to_pixel(DVec3::NEG_Z).is_none());
        let rects = viewport_rects(
            &back,
            head_from_lonlat_deg(180.0, 0.0, 0.0),
            FieldOfView::default(),
        );
        assert_eq!(rects.len(), 1);
        let mid = (rects[0].x0 + rects[0].x1) / 2;
        assert!((mid as i64 - 900).abs() <= 2, "{rects:?}");
    }

    #[test]
    fn head_orientation_convention() {
        let f = head_from_lonlat_deg(90.0, 0.0, 0.0) * DVec3::NEG_Z;
        assert!(close(f, DVec3::X), "yaw 90 looks right: {f}");
        let f = head_from_lonlat_deg(0.0, 90.0, 0.0) * DVec3::NEG_Z;
        assert!(close(f, DVec3::Y), "pitch 90 looks up: {f}");
        let g = gaze_to_world(head_from_lonlat_deg(-90.0, 0.0, 0.0), DVec3::NEG_Z);
        assert!(close(g, DVec3::NEG_X));
    }

    fn inside_any(rects: &[PixelRect], erp: &Equirect, d: DVec3) -> bool {
        let (x, y) = erp.direction_to_pixel_index(d).unwrap();
        rects.iter().any(|r| r.contains(x, y))
    }

    fn random_views_inside(head: DQuat, fov: FieldOfView, n: usize) -> Vec<DVec3> {
        let tx = (fov.horizontal_deg.to_radians() / 2.0).tan();
        let ty = (fov.vertical_deg.to_radians() / 2.0).tan();
        let mut rng = crate::stats::seeded_rng(7);
        (0..n)
            .map(|_| {
                let mut r = || rng.random_range(-1.0..1.0);
                head * DVec3::new(r() * tx, r() * ty, -1.0)
            })
            .collect()
    }

    #[test]
    fn viewport_at_equator_is_about_fifteen_percent() {
        let erp = Equirect::full(3840, 1920);
        let rects = viewport_rects(&erp, DQuat::IDENTITY, FieldOfView::default());
        assert_eq!(rects.len(), 1);
        let frac = rects[0].area() as f64 / (3840.0 * 1920.0);
        // 100 deg of 360 by 100 deg of 180: 15.4 %, plus the margin.
        assert!((0.150..0.162).contains(&frac), "{frac}");
        for d in random_views_inside(DQuat::IDENTITY, FieldOfView::default(), 2000) {
            assert!(inside_any(&rects, &erp, d));
        }
    }

    #[test]
    fn viewport_splits_at_the_seam_and_covers_the_pole() {
        let erp = Equirect::full(1920, 960);
        let fov = FieldOfView::default();
        let behind = head_from_lonlat_deg(175.0, 10.0, 5.0);
        let rects = viewport_rects(&erp, behind, fov);
        assert_eq!(rects.len(), 2, "{rects:?}");
        assert!(rects.iter().any(|r| r.x0 == 0) && rects.iter().any(|r| r.x1 == 1920));
        for d in random_views_inside(behind, fov, 2000) {
            assert!(inside_any(&rects, &erp, d));
        }
        let up = head_from_lonlat_deg(30.0, 70.0, 0.0);
        let rects = viewport_rects(&erp, up, fov);
        assert_eq!(rects.len(), 1);
        assert_eq!((rects[0].x0, rects[0].x1, rects[0].y0), (0, 1920, 0));
        for d in random_views_inside(up, fov, 2000) {
            assert!(inside_any(&rects, &erp, d));
        }
        // Random orientations: always covered.
        for k in 0..50 {
            let head = head_from_lonlat_deg(
                k as f64 * 37.0,
                (k as f64 * 23.0) % 170.0 - 85.0,
                k as f64 * 11.0,
            );
            let rects = viewport_rects(&erp, head, fov);
            for d in random_views_inside(head, fov, 300) {
                assert!(inside_any(&rects, &erp, d), "head {k}");
            }
        }
    }

    #[test]
    fn displays_round_trip_and_planar_fields_span_their_field_of_view() {
        let planar = Display::new(&crate::Projection::Planar, 552, 383);
        let erp = Display::new(&crate::Projection::full_equirect(), 552, 383);
        let pinhole = Display::new(
            &crate::Projection::Perspective {
                focal_px: [400.0, 410.0],
                principal_px: [270.0, 200.0],
            },
            552,
            383,
        );
        for d in [planar, erp, pinhole] {
            assert_eq!(d.size(), (552, 383));
            for p in [
                DVec2::new(0.5, 0.5),
                DVec2::new(300.25, 100.0),
                DVec2::new(551.0, 382.5),
            ] {
                let q = d.direction_to_pixel(d.pixel_to_direction(p)).unwrap();
                assert!((q - p).length() < 1e-9, "{d:?}: {p} -> {q}");
                // The head turned towards a pixel looks straight at it.
                let ahead = gaze_to_world(d.head_towards(p), DVec3::NEG_Z);
                let seen = d.direction_to_pixel(ahead).unwrap();
                assert!((seen - p).length() < 1e-6, "{d:?}: {p} -> {seen}");
            }
        }
        // The planar field spans PLANAR_FOV_DEG horizontally, centred on -z.
        let half = (PLANAR_FOV_DEG / 2.0).to_radians();
        let right = DVec3::new(half.sin(), 0.0, -half.cos());
        let p = planar.direction_to_pixel(right).unwrap();
        assert!(
            (p.x - 552.0).abs() < 1e-9 && (p.y - 191.5).abs() < 1e-9,
            "{p}"
        );
        assert_eq!(planar.direction_to_pixel(DVec3::Z), None);
        assert_eq!(planar.direction_to_pixel(DVec3::NAN), None);
        // A headset sees a pinhole image whole.
        let rects = planar.viewport_rects(DQuat::IDENTITY, FieldOfView::default());
        assert_eq!(rects, vec![PixelRect::full(552, 383)]);
    }
}
