//! The one head or camera pose of the suite, in MPEG's conventions, and its one pair of
//! conversions to and from Bevy's frame.
//!
//! # Conventions
//!
//! A [`Pose`] is what a row of an RVS pose trace, a `--pose` on the command line and an MPEG
//! camera's `Position`/`Rotation` hold: OMAF axes (`x` forward, `y` left, `z` up, metres) and
//! `[yaw, pitch, roll]` in degrees with the camera-to-world rotation
//! `R = Rz(yaw) Ry(pitch) Rx(roll)` ([`crate::mpeg::rotation_from_ypr_deg`]): positive yaw turns
//! left, positive pitch looks down, positive roll turns the head's up towards its right.
//!
//! Bevy's frame (and the [`crate::panorama`] panorama convention) is `x` right, `y` up, `-z`
//! forward. [`omaf_to_bevy`] maps a vector, [`Pose::to_bevy`] a pose (a translation and the
//! rotation of a Bevy `Transform`), and [`Pose::from_bevy`] maps one back. Nothing else in the
//! suite converts between the two frames.

use crate::mpeg::rotation_from_ypr_deg;
use glam::{DMat3, DQuat, DVec3};

/// A position and orientation in MPEG's conventions (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct Pose {
    /// Position in metres (OMAF axes).
    pub position: DVec3,
    /// Yaw in degrees (about `+z`; positive turns left, towards `+y`).
    pub yaw_deg: f64,
    /// Pitch in degrees (about `+y`; positive looks down, as in RVS).
    pub pitch_deg: f64,
    /// Roll in degrees (about `+x`; positive turns the head's up towards its right).
    pub roll_deg: f64,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// An OMAF vector (`x` forward, `y` left, `z` up) in the Bevy frame (`x` right, `y` up,
/// `-z` forward): `(-y, z, -x)`. Lengths are unchanged (metres stay metres).
#[inline]
pub fn omaf_to_bevy(v: DVec3) -> DVec3 {
    DVec3::new(-v.y, v.z, -v.x)
}

/// The inverse of [`omaf_to_bevy`]: a Bevy-frame vector in OMAF axes, `(-z, -x, y)`.
#[inline]
pub fn bevy_to_omaf(v: DVec3) -> DVec3 {
    DVec3::new(-v.z, -v.x, v.y)
}

/// The matrix `M` of [`omaf_to_bevy`] (`omaf_to_bevy(v) = M v`); a proper rotation.
pub fn omaf_to_bevy_matrix() -> DMat3 {
    DMat3::from_cols(
        omaf_to_bevy(DVec3::X),
        omaf_to_bevy(DVec3::Y),
        omaf_to_bevy(DVec3::Z),
    )
}

/// An OMAF-frame rotation (e.g. a camera-to-world [`crate::mpeg::Camera::rotation`]) expressed
/// in the Bevy frame: `M R M^T`, so that `omaf_to_bevy(R v) = (M R M^T) omaf_to_bevy(v)`.
pub fn omaf_rotation_to_bevy(r: DMat3) -> DMat3 {
    let m = omaf_to_bevy_matrix();
    m * r * m.transpose()
}

/// The inverse of [`omaf_rotation_to_bevy`].
pub fn bevy_rotation_to_omaf(r: DMat3) -> DMat3 {
    let m = omaf_to_bevy_matrix();
    m.transpose() * r * m
}

impl Pose {
    /// At the origin, looking along `+x`.
    pub const IDENTITY: Self = Self {
        position: DVec3::ZERO,
        yaw_deg: 0.0,
        pitch_deg: 0.0,
        roll_deg: 0.0,
    };

    /// A pose from a position and a `[yaw, pitch, roll]` triple in degrees.
    pub fn new(position: DVec3, ypr_deg: [f64; 3]) -> Self {
        Self {
            position,
            yaw_deg: ypr_deg[0],
            pitch_deg: ypr_deg[1],
            roll_deg: ypr_deg[2],
        }
    }

    /// A pose from `[x, y, z, yaw, pitch, roll]`, the order of a pose-trace row and of `--pose`.
    pub fn from_array(v: [f64; 6]) -> Self {
        Self::new(DVec3::new(v[0], v[1], v[2]), [v[3], v[4], v[5]])
    }

    /// `[x, y, z, yaw, pitch, roll]`.
    pub fn to_array(&self) -> [f64; 6] {
        let p = self.position;
        [p.x, p.y, p.z, self.yaw_deg, self.pitch_deg, self.roll_deg]
    }

    /// `[yaw, pitch, roll]` in degrees: an MPEG camera's `Rotation`.
    pub fn ypr_deg(&self) -> [f64; 3] {
        [self.yaw_deg, self.pitch_deg, self.roll_deg]
    }

    /// The camera-to-world rotation in OMAF axes.
    pub fn rotation(&self) -> DMat3 {
        rotation_from_ypr_deg(self.ypr_deg())
    }

    /// The translation and rotation of a Bevy `Transform` for this pose: head space (Bevy's
    /// `-z` forward, `+y` up) to world space, both in Bevy's frame.
    pub fn to_bevy(&self) -> (DVec3, DQuat) {
        let r = omaf_rotation_to_bevy(self.rotation());
        (
            omaf_to_bevy(self.position),
            DQuat::from_mat3(&r).normalize(),
        )
    }

    /// The pose of a Bevy translation and rotation: the inverse of [`Pose::to_bevy`]. Angles come
    /// back with yaw and roll in `(-180, 180]` and pitch in `[-90, 90]`.
    pub fn from_bevy(translation: DVec3, rotation: DQuat) -> Self {
        let r = bevy_rotation_to_omaf(DMat3::from_quat(rotation.normalize()));
        // R = Rz(yaw) Ry(pitch) Rx(roll): R e_x = (cy cp, sy cp, -sp), rows 2 of R e_y and
        // R e_z are cp sr and cp cr.
        let (fwd, up, side) = (r.x_axis, r.z_axis, r.y_axis);
        let pitch = (-fwd.z).clamp(-1.0, 1.0).asin();
        let (yaw, roll) = if fwd.z.abs() < 1.0 - 1e-12 {
            (fwd.y.atan2(fwd.x), side.z.atan2(up.z))
        } else {
            // Looking straight up or down: yaw and roll turn about one axis; put it all in yaw.
            ((-side.x).atan2(side.y), 0.0)
        };
        Self {
            position: bevy_to_omaf(translation),
            yaw_deg: yaw.to_degrees(),
            pitch_deg: pitch.to_degrees(),
            roll_deg: roll.to_degrees(),
        }
    }

    /// The Bevy head rotation of this pose (see [`Pose::to_bevy`]).
    pub fn head_rotation(&self) -> DQuat {
        self.to_bevy().1
    }

    /// The pose of one eye of a head at this pose whose eyes are `ipd_m` metres apart: the
    /// head's position moved by half of it along the head's own left axis (`+y` of the head,
    /// turned with it) for [`Eye::Left`], or its right axis; the orientation is the head's.
    pub fn eye(&self, eye: Eye, ipd_m: f64) -> Self {
        let side = match eye {
            Eye::Left => 0.5,
            Eye::Right => -0.5,
        };
        Self {
            position: self.position + self.rotation() * DVec3::new(0.0, side * ipd_m, 0.0),
            ..*self
        }
    }
}

/// One of the viewer's two eyes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum Eye {
    /// The left eye (OpenXR's view 0), and the one eye of a single view (a desktop window),
    /// which sees the mono view.
    #[default]
    Left,
    /// The right eye (OpenXR's view 1).
    Right,
}

impl Eye {
    /// The eye of an OpenXR view index (0 left, 1 right).
    pub fn of_view(index: u32) -> Self {
        if index == 1 { Self::Right } else { Self::Left }
    }
}

/// The default distance between the eyes, metres: the adult mean interpupillary distance
/// (about 63 mm).
pub const DEFAULT_IPD_M: f64 = 0.063;

impl std::str::FromStr for Pose {
    type Err = String;

    /// `X,Y,Z,YAW,PITCH,ROLL`: metres and degrees in MPEG's conventions (as a row of an RVS
    /// pose trace and `--pose` on every command line of the suite); six finite numbers.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|t| {
                t.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("`{t}` is not a number"))
            })
            .collect::<std::result::Result<_, _>>()?;
        match <[f64; 6]>::try_from(v) {
            Ok(a) if a.iter().all(|x| x.is_finite()) => Ok(Self::from_array(a)),
            _ => Err(format!(
                "expected 6 finite numbers X,Y,Z,YAW,PITCH,ROLL, got `{s}`"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panorama::head_from_lonlat_deg;
    use crate::stats::seeded_rng;
    use rand::RngExt;

    #[test]
    fn eyes_sit_half_the_distance_to_either_side_of_the_head() {
        let head = Pose::from_array([0.1, 0.2, 1.6, 0.0, 0.0, 0.0]);
        // Looking along +x, the left eye is towards +y.
        let l = head.eye(Eye::Left, 0.064);
        assert!(close(l.position, DVec3::new(0.1, 0.232, 1.6)), "{l:?}");
        assert_eq!(l.ypr_deg(), head.ypr_deg());
        // Turned 90 degrees left (facing +y), the left eye is towards -x; rolled 90 degrees
        // (the head's up towards its right), the left eye is up.
        let turned = Pose::from_array([0.0, 0.0, 0.0, 90.0, 0.0, 0.0]);
        assert!(close(
            turned.eye(Eye::Left, 0.064).position,
            DVec3::new(-0.032, 0.0, 0.0)
        ));
        let rolled = Pose::from_array([0.0, 0.0, 0.0, 0.0, 0.0, 90.0]);
        assert!(close(
            rolled.eye(Eye::Right, 0.064).position,
            DVec3::new(0.0, 0.0, -0.032)
        ));
        // In Bevy's frame the eyes lie along the head's x axis (right is +x), IPD apart.
        let any = Pose::from_array([0.3, -0.1, 1.2, 37.0, -12.0, 8.0]);
        let (lt, rot) = any.eye(Eye::Left, 0.07).to_bevy();
        let (rt, _) = any.eye(Eye::Right, 0.07).to_bevy();
        let local = rot.inverse() * (rt - lt);
        assert!(close(local, DVec3::new(0.07, 0.0, 0.0)), "{local:?}");
    }

    #[test]
    fn poses_parse_from_six_numbers() {
        let p: Pose = "0.1, -0.2,0.3,90,-10,5".parse().unwrap();
        assert_eq!(p.to_array(), [0.1, -0.2, 0.3, 90.0, -10.0, 5.0]);
        for bad in ["1,2,3", "1,2,3,4,5,x", "1,2,3,4,5,inf", "1,2,3,4,5,6,7", ""] {
            assert!(bad.parse::<Pose>().is_err(), "{bad}");
        }
    }

    fn close(a: DVec3, b: DVec3) -> bool {
        crate::test_support::close(a, b, 1e-9)
    }

    #[test]
    fn frame_conversion() {
        // OMAF forward x -> Bevy -z; left y -> Bevy -x; up z -> Bevy y.
        assert_eq!(omaf_to_bevy(DVec3::X), DVec3::NEG_Z);
        assert_eq!(omaf_to_bevy(DVec3::Y), DVec3::NEG_X);
        assert_eq!(omaf_to_bevy(DVec3::Z), DVec3::Y);
        let v = DVec3::new(0.3, -1.2, 2.5);
        assert_eq!(bevy_to_omaf(omaf_to_bevy(v)), v);
        assert_eq!(omaf_to_bevy(bevy_to_omaf(v)), v);
        let m = omaf_to_bevy_matrix();
        assert!((m.determinant() - 1.0).abs() < 1e-15);
        assert!((m * v - omaf_to_bevy(v)).length() < 1e-15);
        let r = crate::mpeg::rotation_from_ypr_deg([33.0, -12.0, 70.0]);
        assert!(close(
            omaf_rotation_to_bevy(r) * omaf_to_bevy(v),
            omaf_to_bevy(r * v)
        ));
        assert!(
            (bevy_rotation_to_omaf(omaf_rotation_to_bevy(r)) - r).abs_diff_eq(DMat3::ZERO, 1e-12)
        );
    }

    #[test]
    fn known_poses_look_where_mpeg_says() {
        let fwd = |p: Pose| p.head_rotation() * DVec3::NEG_Z;
        let up = |p: Pose| p.head_rotation() * DVec3::Y;
        let ypr = |y, p, r| Pose::new(DVec3::ZERO, [y, p, r]);
        // Identity: OMAF forward (+x) is Bevy -z.
        assert!(close(fwd(Pose::IDENTITY), DVec3::NEG_Z));
        // Yaw +90 turns left (Bevy -x); pitch +30 looks down; roll +90 turns up to the right.
        assert!(close(fwd(ypr(90.0, 0.0, 0.0)), DVec3::NEG_X));
        let down = fwd(ypr(0.0, 30.0, 0.0));
        assert!((down.y - (-30f64).to_radians().sin()).abs() < 1e-12);
        assert!(close(up(ypr(0.0, 0.0, 90.0)), DVec3::X));
        // Positions change axes: OMAF (1, 2, 3) is Bevy (-2, 3, -1).
        let (t, _) = Pose::from_array([1.0, 2.0, 3.0, 0.0, 0.0, 0.0]).to_bevy();
        assert!(close(t, DVec3::new(-2.0, 3.0, -1.0)));
        // The Bevy rotation is the OMAF rotation seen in Bevy's frame.
        let p = ypr(20.0, -10.0, 5.0);
        let v = DVec3::new(0.3, -0.5, 0.8);
        assert!(close(
            p.head_rotation() * omaf_to_bevy(v),
            omaf_to_bevy(p.rotation() * v)
        ));
        // The panorama convention's yaw right and pitch up are MPEG's yaw and pitch negated.
        let q = head_from_lonlat_deg(-20.0, 10.0, 5.0);
        assert!(close(q * DVec3::NEG_Z, fwd(p)));
        assert!(close(q * DVec3::Y, up(p)));
    }

    #[test]
    fn bevy_round_trips_keep_the_pose() {
        let mut rng = seeded_rng(3);
        for _ in 0..500 {
            let p = Pose::from_array([
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-179.0..179.0),
                rng.random_range(-89.0..89.0),
                rng.random_range(-179.0..179.0),
            ]);
            let (t, q) = p.to_bevy();
            let back = Pose::from_bevy(t, q);
            for (a, b) in p.to_array().iter().zip(back.to_array()) {
                assert!((a - b).abs() < 1e-7, "{p:?} came back as {back:?}");
            }
            // And Bevy -> pose -> Bevy keeps the transform.
            let (t2, q2) = back.to_bevy();
            assert!(close(t, t2) && q.dot(q2).abs() > 1.0 - 1e-12);
        }
        // Straight down: yaw and roll share an axis, the rotation still comes back.
        let p = Pose::new(DVec3::ZERO, [30.0, 90.0, 0.0]);
        let (t, q) = p.to_bevy();
        let (_, q2) = Pose::from_bevy(t, q).to_bevy();
        assert!(q.dot(q2).abs() > 1.0 - 1e-9);
    }
}
