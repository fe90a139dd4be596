//! Scenes as data: objects with analytic shapes and procedural textures, JSON loading with
//! validation, and exact ray intersection.

use super::texture::Texture;
use crate::error::{LfError, Result};
use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A display-encoded RGB colour, components in `0..=1`.
pub type Rgb = [f32; 3];

/// Smallest accepted hit distance in metres (hits closer to the ray origin are ignored).
pub const T_MIN: f64 = 1e-9;

/// Ambient part of the fixed, view-independent shading (`shade = AMBIENT + DIFFUSE * max(0, n.l)`).
pub const AMBIENT: f32 = 0.62;
/// Lambertian part of the fixed shading.
pub const DIFFUSE: f32 = 0.38;

/// Unit direction towards the fixed directional light (world frame: up, a little right and back).
pub fn light_direction() -> DVec3 {
    DVec3::new(0.35, 0.8, 0.48).normalize()
}

/// A scene: objects and the colour of rays that hit nothing.
///
/// Coordinates are Bevy's world frame (right-handed, `+x` right, `+y` up, `-z` forward) in metres;
/// the viewer sits at the origin. Shading is view-independent (texture times a fixed Lambertian
/// term from [`light_direction`] plus ambient, no specular, no shadows), so every view of a light
/// field sees the same colour at the same surface point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// The objects; a ray sees the nearest.
    pub objects: Vec<Object>,
    /// Colour of rays that hit nothing (depth `+inf`).
    #[serde(default)]
    pub background: Rgb,
}

/// One object: a shape with a texture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    /// A free-form name (for humans and error messages).
    #[serde(default)]
    pub name: String,
    /// The geometry.
    pub shape: Shape,
    /// The surface texture.
    pub texture: Texture,
}

/// An analytic shape. Each defines surface coordinates `(s, t)` in metres for its texture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// A plane through `point` with `normal`, infinite or (with `half_extents = [a, b]`) the
    /// rectangle `|s| <= a, |t| <= b` around `point`. `s` runs along `u_axis` (made orthogonal to
    /// the normal) and `t` along `normal x u_axis`, both in metres from `point`; seen from the side
    /// the normal points to, `u_axis` to the right gives `t` upwards.
    Plane {
        /// A point on the plane (the rectangle's centre), metres.
        point: DVec3,
        /// The plane normal (any length but zero).
        normal: DVec3,
        /// The texture's `s` direction (any length, not parallel to the normal).
        u_axis: DVec3,
        /// Half sizes `[a, b]` in metres along `s` and `t`; absent for an infinite plane.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        half_extents: Option<[f64; 2]>,
    },
    /// A box with half sizes `half_size` (metres, along its local axes) around `centre`, rotated
    /// by `yaw_deg` degrees about `+y` (right-handed: positive yaw turns its local `+x` towards
    /// `-z`, i.e. `DQuat::from_rotation_y(yaw)`). Each face has its own surface coordinates (the
    /// two local coordinates in the face, metres from the centre, plus a per-face offset).
    Box {
        /// Centre in metres.
        centre: DVec3,
        /// Half sizes along the local x, y, z axes, metres.
        half_size: DVec3,
        /// Rotation about `+y` in degrees.
        #[serde(default)]
        yaw_deg: f64,
    },
    /// A sphere. Surface coordinates are longitude and latitude (radians, the
    /// [`crate::panorama`] convention around the centre) times the radius: metres along the equator
    /// and the meridians.
    Sphere {
        /// Centre in metres.
        centre: DVec3,
        /// Radius in metres (positive).
        radius: f64,
    },
}

/// The nearest intersection of a ray with a scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance from the ray origin in metres (along the unit direction).
    pub t: f64,
    /// The hit point in metres.
    pub point: DVec3,
    /// Unit surface normal, facing the ray origin.
    pub normal: DVec3,
    /// Index of the object in [`Scene::objects`].
    pub object: usize,
    /// Shaded colour (texture times the fixed lighting), display-encoded `0..=1`.
    pub colour: Rgb,
    /// Surface coordinates `(s, t)` of the hit in metres (see [`Shape`]).
    pub surface_m: DVec2,
}

/// A shape in the form the intersection code wants (normalised axes, bounding spheres).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Prim {
    Plane {
        p0: DVec3,
        n: DVec3,
        u: DVec3,
        v: DVec3,
        /// Half extents (`+inf` for an infinite plane).
        half: DVec2,
        /// Bounding-sphere radius around `p0` (`+inf` for an infinite plane).
        bound: f64,
    },
    Box {
        c: DVec3,
        h: DVec3,
        cos: f64,
        sin: f64,
        bound: f64,
    },
    Sphere {
        c: DVec3,
        r: f64,
    },
}

impl Prim {
    pub(crate) fn new(shape: &Shape) -> Self {
        match *shape {
            Shape::Plane {
                point,
                normal,
                u_axis,
                half_extents,
            } => {
                let n = normal.normalize();
                let u = (u_axis - n * u_axis.dot(n)).normalize();
                let v = n.cross(u);
                let (half, bound) = match half_extents {
                    Some([a, b]) => (DVec2::new(a, b), (a * a + b * b).sqrt()),
                    None => (DVec2::splat(f64::INFINITY), f64::INFINITY),
                };
                Self::Plane {
                    p0: point,
                    n,
                    u,
                    v,
                    half,
                    bound,
                }
            }
            Shape::Box {
                centre,
                half_size,
                yaw_deg,
            } => {
                let (sin, cos) = yaw_deg.to_radians().sin_cos();
                Self::Box {
                    c: centre,
                    h: half_size,
                    cos,
                    sin,
                    bound: half_size.length(),
                }
            }
            Shape::Sphere { centre, radius } => Self::Sphere {
                c: centre,
                r: radius,
            },
        }
    }

    /// Distance to the hit along unit `d` in `(T_MIN, t_max)` and a face code, if any.
    #[inline]
    fn hit(&self, o: DVec3, d: DVec3, t_max: f64) -> Option<(f64, u8)> {
        match *self {
            Self::Plane {
                p0,
                n,
                u,
                v,
                half,
                bound,
            } => {
                if bound.is_finite() && misses_bound(o, d, p0, bound, t_max) {
                    return None;
                }
                let denom = n.dot(d);
                if denom == 0.0 {
                    return None;
                }
                let t = (p0 - o).dot(n) / denom;
                if !(T_MIN..t_max).contains(&t) {
                    return None;
                }
                if bound.is_finite() {
                    let q = o + d * t - p0;
                    if q.dot(u).abs() > half.x || q.dot(v).abs() > half.y {
                        return None;
                    }
                }
                Some((t, 0))
            }
            Self::Box {
                c,
                h,
                cos,
                sin,
                bound,
            } => {
                if misses_bound(o, d, c, bound, t_max) {
                    return None;
                }
                let ro = to_local(o - c, cos, sin);
                let rd = to_local(d, cos, sin);
                let inv = DVec3::ONE / rd;
                let t1 = (-h - ro) * inv;
                let t2 = (h - ro) * inv;
                let lo = t1.min(t2);
                let hi = t1.max(t2);
                let (near, near_axis) = max_axis(lo);
                let (far, far_axis) = min_axis(hi);
                if near > far || far <= T_MIN {
                    return None;
                }
                let (t, axis, sign) = if near > T_MIN {
                    (near, near_axis, -rd[near_axis].signum())
                } else {
                    (far, far_axis, rd[far_axis].signum())
                };
                if t >= t_max {
                    return None;
                }
                Some((t, (axis as u8) * 2 + u8::from(sign > 0.0)))
            }
            Self::Sphere { c, r } => {
                let oc = o - c;
                let b = oc.dot(d);
                let cc = oc.length_squared() - r * r;
                let disc = b * b - cc;
                if disc < 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                let t0 = -b - sq;
                let t = if t0 > T_MIN { t0 } else { -b + sq };
                (t > T_MIN && t < t_max).then_some((t, 0))
            }
        }
    }

    /// Outward unit normal and surface coordinates at the hit point `p` with face code `face`.
    fn surface(&self, p: DVec3, face: u8) -> (DVec3, DVec2) {
        match *self {
            Self::Plane { p0, n, u, v, .. } => {
                let q = p - p0;
                (n, DVec2::new(q.dot(u), q.dot(v)))
            }
            Self::Box { c, cos, sin, .. } => {
                let lp = to_local(p - c, cos, sin);
                let axis = (face / 2) as usize;
                let sign = if face & 1 == 1 { 1.0 } else { -1.0 };
                let mut ln = DVec3::ZERO;
                ln[axis] = sign;
                let st = match axis {
                    0 => DVec2::new(-sign * lp.z, lp.y),
                    1 => DVec2::new(lp.x, -sign * lp.z),
                    _ => DVec2::new(sign * lp.x, lp.y),
                };
                let offset = DVec2::new(5.37, 3.11) * face as f64;
                (to_world(ln, cos, sin), st + offset)
            }
            Self::Sphere { c, r } => {
                let q = ((p - c) / r).clamp(DVec3::splat(-1.0), DVec3::splat(1.0));
                let lon = q.x.atan2(-q.z);
                let lat = q.y.asin();
                (q.normalize(), DVec2::new(lon * r, lat * r))
            }
        }
    }
}

/// Whether a ray certainly misses the sphere (`c`, `r`) before `t_max` (`d` unit).
#[inline]
fn misses_bound(o: DVec3, d: DVec3, c: DVec3, r: f64, t_max: f64) -> bool {
    let oc = c - o;
    let tca = oc.dot(d);
    let d2 = oc.length_squared() - tca * tca;
    d2 > r * r || tca + r < T_MIN || tca - r > t_max
}

/// World offset to box-local (inverse of the yaw rotation about `+y`).
#[inline]
fn to_local(w: DVec3, cos: f64, sin: f64) -> DVec3 {
    DVec3::new(w.x * cos - w.z * sin, w.y, w.x * sin + w.z * cos)
}

/// Box-local vector to world (`DQuat::from_rotation_y(yaw) * l`).
#[inline]
fn to_world(l: DVec3, cos: f64, sin: f64) -> DVec3 {
    DVec3::new(l.x * cos + l.z * sin, l.y, -l.x * sin + l.z * cos)
}

#[inline]
fn max_axis(v: DVec3) -> (f64, usize) {
    let mut best = (v.x, 0);
    if v.y > best.0 {
        best = (v.y, 1);
    }
    if v.z > best.0 {
        best = (v.z, 2);
    }
    best
}

#[inline]
fn min_axis(v: DVec3) -> (f64, usize) {
    let mut best = (v.x, 0);
    if v.y < best.0 {
        best = (v.y, 1);
    }
    if v.z < best.0 {
        best = (v.z, 2);
    }
    best
}

/// The nearest hit among `prims`: `(t, object index, face)`.
#[inline]
fn nearest(
    prims: impl Iterator<Item = Prim>,
    o: DVec3,
    d: DVec3,
) -> Option<(f64, usize, u8, Prim)> {
    let mut best: Option<(f64, usize, u8, Prim)> = None;
    let mut t_max = f64::INFINITY;
    for (i, p) in prims.enumerate() {
        if let Some((t, face)) = p.hit(o, d, t_max) {
            t_max = t;
            best = Some((t, i, face, p));
        }
    }
    best
}

/// The shading factor of a (ray-facing) unit normal.
#[inline]
fn shade(normal: DVec3) -> f32 {
    AMBIENT + DIFFUSE * (normal.dot(light_direction()).max(0.0) as f32)
}

fn finish(scene: &Scene, o: DVec3, d: DVec3, hit: (f64, usize, u8, Prim)) -> Hit {
    let (t, object, face, prim) = hit;
    let point = o + d * t;
    let (mut normal, st) = prim.surface(point, face);
    if normal.dot(d) > 0.0 {
        normal = -normal;
    }
    let c = scene.objects[object].texture.eval(st.x, st.y);
    let k = shade(normal);
    Hit {
        t,
        point,
        normal,
        object,
        colour: [c[0] * k, c[1] * k, c[2] * k],
        surface_m: st,
    }
}

/// A scene prepared for tracing many rays (shapes converted once).
#[derive(Clone, Debug)]
pub struct Prepared<'a> {
    scene: &'a Scene,
    prims: Vec<Prim>,
}

impl Prepared<'_> {
    /// The nearest hit along the ray `origin + t dir` (`dir` need not be unit; `t` is metres).
    pub fn intersect(&self, origin: DVec3, dir: DVec3) -> Option<Hit> {
        let d = dir.normalize();
        self.intersect_unit(origin, d)
    }

    /// As [`Self::intersect`] for a unit `d`.
    #[inline]
    pub(crate) fn intersect_unit(&self, o: DVec3, d: DVec3) -> Option<Hit> {
        nearest(self.prims.iter().copied(), o, d).map(|h| finish(self.scene, o, d, h))
    }

    /// Only the distance (metres) to the nearest hit along unit `d`, `+inf` on a miss.
    #[inline]
    pub(crate) fn distance_unit(&self, o: DVec3, d: DVec3) -> f64 {
        nearest(self.prims.iter().copied(), o, d).map_or(f64::INFINITY, |h| h.0)
    }

    /// The colour seen along unit `d`: the shaded hit colour or the background.
    #[inline]
    pub(crate) fn colour_unit(&self, o: DVec3, d: DVec3) -> Rgb {
        self.intersect_unit(o, d)
            .map_or(self.scene.background, |h| h.colour)
    }
}

impl Scene {
    /// The nearest hit (distance `t > 1e-9` m) along the ray `origin + t dir`; `dir` need not be
    /// unit (it is normalised, so `t` is in metres). Convenient for single rays; the renderers use
    /// [`Scene::prepare`] once instead.
    pub fn intersect(&self, origin: DVec3, dir: DVec3) -> Option<Hit> {
        let d = dir.normalize();
        nearest(self.objects.iter().map(|o| Prim::new(&o.shape)), origin, d)
            .map(|h| finish(self, origin, d, h))
    }

    /// Converts the shapes once for tracing many rays.
    pub fn prepare(&self) -> Prepared<'_> {
        Prepared {
            scene: self,
            prims: self.objects.iter().map(|o| Prim::new(&o.shape)).collect(),
        }
    }

    /// Reads and validates a scene JSON file. Syntax errors are [`LfError::Decode`] with
    /// serde_json's line and column; wrong or missing fields and invalid values are
    /// [`LfError::Field`] naming the field, e.g. `objects[3].shape.radius`.
    pub fn from_json_file(path: impl AsRef<Path>) -> Result<Scene> {
        let path = path.as_ref();
        let text = crate::io::fs::read_regular_to_string(path)?;
        Self::from_json_str(&text, path)
    }

    /// Parses and validates scene JSON; `path` names the source in errors.
    pub fn from_json_str(text: &str, path: impl AsRef<Path>) -> Result<Scene> {
        let path = path.as_ref();
        match serde_json::from_str::<Scene>(text) {
            Ok(scene) => {
                scene.validate(path)?;
                Ok(scene)
            }
            Err(e) if e.is_data() => {
                let (field, what) = locate_data_error(text);
                Err(LfError::field(path, field, format!("{what} ({e})")))
            }
            Err(e) => Err(LfError::decode(path, format!("invalid scene JSON: {e}"))),
        }
    }

    /// The scene as pretty-printed JSON (the format [`Scene::from_json_file`] reads).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("scene serialises")
    }

    /// Checks every value: finite numbers, positive sizes, non-zero normals, colours in `0..=1`.
    /// Errors name `path` and the field (e.g. `objects[3].shape.radius`).
    pub fn validate(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        check_colour(path, "background", self.background)?;
        for (i, o) in self.objects.iter().enumerate() {
            let base = format!("objects[{i}]");
            o.shape.validate(path, &format!("{base}.shape"))?;
            o.texture.validate(path, &format!("{base}.texture"))?;
        }
        Ok(())
    }
}

impl Shape {
    fn validate(&self, path: &Path, field: &str) -> Result<()> {
        let f = |name: &str| format!("{field}.{name}");
        match self {
            Self::Plane {
                point,
                normal,
                u_axis,
                half_extents,
            } => {
                check_point(path, &f("point"), *point)?;
                check_point(path, &f("normal"), *normal)?;
                if normal.length_squared() < 1e-18 {
                    return Err(LfError::field(path, f("normal"), "a non-zero vector"));
                }
                check_point(path, &f("u_axis"), *u_axis)?;
                let n = normal.normalize();
                if (*u_axis - n * u_axis.dot(n)).length() < 1e-9 * u_axis.length().max(1e-300) {
                    return Err(LfError::field(
                        path,
                        f("u_axis"),
                        "a non-zero vector not parallel to the normal",
                    ));
                }
                if let Some([a, b]) = half_extents {
                    check_positive(path, &f("half_extents[0]"), *a)?;
                    check_positive(path, &f("half_extents[1]"), *b)?;
                }
                Ok(())
            }
            Self::Box {
                centre,
                half_size,
                yaw_deg,
            } => {
                check_point(path, &f("centre"), *centre)?;
                for (k, v) in half_size.to_array().into_iter().enumerate() {
                    check_positive(path, &format!("{field}.half_size[{k}]"), v)?;
                }
                if !yaw_deg.is_finite() {
                    return Err(LfError::field(
                        path,
                        f("yaw_deg"),
                        "a finite angle in degrees",
                    ));
                }
                Ok(())
            }
            Self::Sphere { centre, radius } => {
                check_point(path, &f("centre"), *centre)?;
                check_positive(path, &f("radius"), *radius)
            }
        }
    }
}

/// Fails unless `v` is finite and positive (a length in metres).
pub(crate) fn check_positive(path: &Path, field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(LfError::field(
            path,
            field,
            format!("a positive number of metres, found {v}"),
        ))
    }
}

/// Fails unless every component is finite.
pub(crate) fn check_point(path: &Path, field: &str, v: DVec3) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(LfError::field(
            path,
            field,
            format!("three finite numbers [x, y, z] in metres, found {v}"),
        ))
    }
}

/// Fails unless every component is in `0..=1`.
pub(crate) fn check_colour(path: &Path, field: &str, c: Rgb) -> Result<()> {
    if c.iter().all(|v| (0.0..=1.0).contains(v)) {
        Ok(())
    } else {
        Err(LfError::field(
            path,
            field,
            format!("a colour [r, g, b] with components in 0..1, found {c:?}"),
        ))
    }
}

const SHAPE_HINT: &str =
    "a shape {\"type\": \"plane\" | \"box\" | \"sphere\", ...} with all its fields";
const TEXTURE_HINT: &str = "a texture {\"type\": \"solid\" | \"checker\" | \"stripes\" | \"noise\" | \"grid\" | \"mix\" | \"multiply\" | \"detailed\", ...} with all its fields";

/// Finds the element of scene JSON that fails to deserialise (for error messages): the dotted
/// field path and a description of what is expected there.
fn locate_data_error(text: &str) -> (String, String) {
    let scene = || {
        (
            "scene".to_string(),
            "{\"objects\": [...], \"background\": [r, g, b]}".to_string(),
        )
    };
    let Ok(value) = serde_json::from_str::<serde_json::Value>(text) else {
        return scene();
    };
    let Some(top) = value.as_object() else {
        return scene();
    };
    match top.get("objects").map(|o| o.as_array()) {
        Some(Some(objects)) => {
            for (i, o) in objects.iter().enumerate() {
                if Object::deserialize(o).is_ok() {
                    continue;
                }
                let base = format!("objects[{i}]");
                if let Some(m) = o.as_object() {
                    if let Some(s) = m.get("shape")
                        && Shape::deserialize(s).is_err()
                    {
                        return (format!("{base}.shape"), SHAPE_HINT.into());
                    }
                    if let Some(t) = m.get("texture")
                        && Texture::deserialize(t).is_err()
                    {
                        return (
                            locate_texture(t, format!("{base}.texture")),
                            TEXTURE_HINT.into(),
                        );
                    }
                }
                return (
                    base,
                    "an object {\"name\": ..., \"shape\": {...}, \"texture\": {...}}".into(),
                );
            }
        }
        Some(None) => return ("objects".into(), "an array of objects".into()),
        None => {}
    }
    if let Some(b) = top.get("background")
        && Rgb::deserialize(b).is_err()
    {
        return ("background".into(), "a colour [r, g, b]".into());
    }
    scene()
}

/// The deepest nested texture under `value` that fails to deserialise.
fn locate_texture(value: &serde_json::Value, field: String) -> String {
    if let Some(m) = value.as_object() {
        for key in ["base", "a", "b"] {
            if let Some(sub) = m.get(key)
                && sub.is_object()
                && Texture::deserialize(sub).is_err()
            {
                return locate_texture(sub, format!("{field}.{key}"));
            }
        }
    }
    field
}
