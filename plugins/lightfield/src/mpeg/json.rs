//! Reading and writing MPEG camera parameter files (RVS `Version` 2.0 / 3.0, TMIV 4.0).
//!
//! Keys are the files' exact, case-sensitive spellings (`Principle_point`, `Depth_range`,
//! `HasInvalidDepth`, ...). Keys this module does not model are kept verbatim, at the top level
//! ([`CameraFile::extra`]: TMIV's `lengthsInMeters`, `sourceCameraIds`, `sourceCameraNames`) and
//! per camera ([`Camera::extra`]), so parse -> write -> parse keeps every camera equal.

use super::camera::{Camera, Projection};
use crate::error::{LfError, Result};
use crate::lightfield::MAX_SIDE;
use glam::DVec3;
use serde_json::{Map, Value};
use std::path::{Path, PathBuf};

/// A whole camera parameter file.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraFile {
    /// `Version`, e.g. `"3.0"` (RVS) or `"4.0"` (TMIV); a number in the file is kept as its text.
    pub version: String,
    /// `Content_name`, e.g. `TechnicolorMuseum`, if present.
    pub content_name: Option<String>,
    /// `BoundingBox_center` in metres (OMAF axes), if present.
    pub bounding_box_center: Option<DVec3>,
    /// `Fps`: frames per second, if present.
    pub fps: Option<f64>,
    /// `Frames_number`: number of frames of the sequence, if present.
    pub frames_number: Option<u32>,
    /// `Informative`: free-form information, verbatim (`Value::Null` when absent).
    pub informative: Value,
    /// `cameras`, in file order.
    pub cameras: Vec<Camera>,
    /// Every other top-level key, verbatim (TMIV: `lengthsInMeters`, `sourceCameraIds`,
    /// `sourceCameraNames`).
    pub extra: Map<String, Value>,
}

/// Top-level keys modelled by [`CameraFile`].
const TOP_KEYS: [&str; 7] = [
    "Version",
    "Content_name",
    "BoundingBox_center",
    "Fps",
    "Frames_number",
    "Informative",
    "cameras",
];

/// Camera keys modelled by [`Camera`] regardless of the projection.
const CAMERA_KEYS: [&str; 11] = [
    "Name",
    "Position",
    "Rotation",
    "Resolution",
    "Projection",
    "Depth_range",
    "BitDepthColor",
    "BitDepthDepth",
    "ColorSpace",
    "DepthColorSpace",
    "HasInvalidDepth",
];

/// Default `ColorSpace` / `DepthColorSpace`.
const DEFAULT_COLOR_SPACE: &str = "YUV420";

/// Field lookup with error messages naming the file and the field path.
struct Ctx<'a> {
    path: &'a Path,
}

/// A short rendering of a found value for error messages.
fn found(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

impl Ctx<'_> {
    fn err(&self, field: &str, expected: impl std::fmt::Display) -> LfError {
        LfError::field(self.path, field, expected.to_string())
    }

    fn bad(&self, field: &str, expected: &str, v: &Value) -> LfError {
        self.err(field, format_args!("{expected}, found {}", found(v)))
    }

    fn required<'v>(
        &self,
        obj: &'v Map<String, Value>,
        key: &str,
        field: &str,
    ) -> Result<&'v Value> {
        obj.get(key)
            .ok_or_else(|| self.err(field, "a value (the key is missing)"))
    }

    fn f64(&self, v: &Value, field: &str) -> Result<f64> {
        v.as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| self.bad(field, "a finite number", v))
    }

    fn u32(&self, v: &Value, field: &str) -> Result<u32> {
        v.as_u64()
            .or_else(|| {
                v.as_f64()
                    .filter(|x| x.fract() == 0.0 && *x >= 0.0 && *x <= f64::from(u32::MAX))
                    .map(|x| x as u64)
            })
            .and_then(|x| u32::try_from(x).ok())
            .ok_or_else(|| self.bad(field, "a non-negative integer", v))
    }

    fn string(&self, v: &Value, field: &str) -> Result<String> {
        v.as_str()
            .map(str::to_owned)
            .ok_or_else(|| self.bad(field, "a string", v))
    }

    fn array<'v>(&self, v: &'v Value, n: usize, field: &str, what: &str) -> Result<&'v [Value]> {
        match v.as_array() {
            Some(a) if a.len() == n => Ok(a),
            _ => Err(self.bad(field, &format!("an array of {n} {what}"), v)),
        }
    }

    fn f64s<const N: usize>(&self, v: &Value, field: &str) -> Result<[f64; N]> {
        let a = self.array(v, N, field, "finite numbers")?;
        let mut out = [0.0; N];
        for (o, x) in out.iter_mut().zip(a) {
            *o = x
                .as_f64()
                .filter(|x| x.is_finite())
                .ok_or_else(|| self.bad(field, &format!("an array of {N} finite numbers"), v))?;
        }
        Ok(out)
    }

    fn vec3(&self, v: &Value, field: &str) -> Result<DVec3> {
        Ok(DVec3::from_array(self.f64s::<3>(v, field)?))
    }
}

/// A number as JSON, integral values as integers (as the files write them).
fn num(x: f64) -> Value {
    if x.fract() == 0.0 && x.abs() < 9.0e15 {
        Value::from(x as i64)
    } else {
        Value::from(x)
    }
}

fn nums(xs: &[f64]) -> Value {
    Value::Array(xs.iter().map(|&x| num(x)).collect())
}

/// Whether `name` is a source-view name `v` followed by digits; returns the number.
fn source_index(name: &str) -> Option<u64> {
    let digits = name.strip_prefix('v')?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

impl Camera {
    /// Reads one camera object; `field` is its path in the file (e.g. `cameras[3]`), used in
    /// error messages as `cameras[3].Resolution`.
    fn from_json_value(value: &Value, cx: &Ctx<'_>, field: &str) -> Result<Self> {
        let obj = value
            .as_object()
            .ok_or_else(|| cx.bad(field, "a camera object", value))?;
        let f = |key: &str| format!("{field}.{key}");
        let req = |key: &str| cx.required(obj, key, &f(key));

        let name = cx.string(req("Name")?, &f("Name"))?;
        // A name becomes part of file names (`NAME_texture_WxH_FMT.yuv`, mask PNGs): it must not
        // lead out of the folder.
        if name.is_empty() || name.contains(['/', '\\', '\0']) || name.contains("..") {
            return Err(cx.err(
                &f("Name"),
                format_args!(
                    "a camera name usable in a file name (not empty, no `/`, `\\` or `..`), \
                     found {name:?}"
                ),
            ));
        }
        let position = cx.vec3(req("Position")?, &f("Position"))?;
        let rotation_deg = cx.f64s::<3>(req("Rotation")?, &f("Rotation"))?;

        let res = req("Resolution")?;
        let fr = f("Resolution");
        let a = cx.array(res, 2, &fr, "positive integers [width, height]")?;
        let mut resolution = [0u32; 2];
        for (r, x) in resolution.iter_mut().zip(a) {
            *r = cx
                .u32(x, &fr)
                .ok()
                .filter(|&r| r > 0 && r as usize <= MAX_SIDE)
                .ok_or_else(|| {
                    cx.bad(
                        &fr,
                        &format!("two integers [width, height] in 1..={MAX_SIDE}"),
                        res,
                    )
                })?;
        }

        let kind = cx.string(req("Projection")?, &f("Projection"))?;
        let mut used: Vec<&str> = CAMERA_KEYS.to_vec();
        let projection = match kind.as_str() {
            "Perspective" => {
                used.extend(["Focal", "Principle_point"]);
                let focal = cx.f64s::<2>(req("Focal")?, &f("Focal"))?;
                if focal.contains(&0.0) {
                    return Err(cx.bad(
                        &f("Focal"),
                        "two non-zero focal lengths in pixels",
                        req("Focal")?,
                    ));
                }
                let principal = cx.f64s::<2>(req("Principle_point")?, &f("Principle_point"))?;
                Projection::Perspective { focal, principal }
            }
            "Equirectangular" => {
                used.extend(["Hor_range", "Ver_range"]);
                let hor = cx.f64s::<2>(req("Hor_range")?, &f("Hor_range"))?;
                if !(hor[1] > hor[0] && hor[1] - hor[0] <= 360.0 + 1e-9) {
                    return Err(cx.bad(
                        &f("Hor_range"),
                        "[min, max] degrees with min < max and max - min <= 360",
                        req("Hor_range")?,
                    ));
                }
                let ver = cx.f64s::<2>(req("Ver_range")?, &f("Ver_range"))?;
                if !(ver[1] > ver[0] && ver[0] >= -90.0 && ver[1] <= 90.0) {
                    return Err(cx.bad(
                        &f("Ver_range"),
                        "[min, max] degrees with -90 <= min < max <= 90",
                        req("Ver_range")?,
                    ));
                }
                Projection::Equirect {
                    hor_range_deg: hor,
                    ver_range_deg: ver,
                }
            }
            _ => {
                return Err(cx.err(
                    &f("Projection"),
                    format_args!("\"Perspective\" or \"Equirectangular\", found {kind:?}"),
                ));
            }
        };

        let dr = req("Depth_range")?;
        let fd = f("Depth_range");
        let expected = "[near, far] metres with 0 < near < far (far a number or \"inf\")";
        let a = cx.array(dr, 2, &fd, "values [near, far]")?;
        let near = a[0].as_f64().filter(|x| x.is_finite() && *x > 0.0);
        let far = match &a[1] {
            Value::String(s) if s.eq_ignore_ascii_case("inf") => Some(f64::INFINITY),
            v => v.as_f64().filter(|x| x.is_finite()),
        };
        let depth_range = match (near, far) {
            (Some(n), Some(fa)) if fa > n => [n, fa],
            _ => return Err(cx.bad(&fd, expected, dr)),
        };

        let bits = |key: &str| -> Result<u32> {
            let v = req(key)?;
            cx.u32(v, &f(key))
                .ok()
                .filter(|b| (1..=16).contains(b))
                .ok_or_else(|| cx.bad(&f(key), "an integer number of bits in 1..=16", v))
        };
        let bit_depth_color = bits("BitDepthColor")?;
        let bit_depth_depth = bits("BitDepthDepth")?;
        let space = |key: &str| -> Result<String> {
            obj.get(key)
                .map_or(Ok(DEFAULT_COLOR_SPACE.to_owned()), |v| {
                    cx.string(v, &f(key))
                })
        };
        let color_space = space("ColorSpace")?;
        let depth_color_space = space("DepthColorSpace")?;
        let has_invalid_depth = match obj.get("HasInvalidDepth") {
            None => true,
            Some(v) => v
                .as_bool()
                .ok_or_else(|| cx.bad(&f("HasInvalidDepth"), "true or false", v))?,
        };

        let extra = obj
            .iter()
            .filter(|(k, _)| !used.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        Ok(Self {
            name,
            position,
            rotation_deg,
            resolution,
            projection,
            depth_range,
            bit_depth_color,
            bit_depth_depth,
            color_space,
            depth_color_space,
            has_invalid_depth,
            extra,
        })
    }

    /// This camera as a JSON object with the files' keys (`extra` keys included verbatim);
    /// an infinite far depth is written as 1000 (RVS's infinite far plane; `"inf"` is read but
    /// not written), `HasInvalidDepth` always.
    pub fn to_json_value(&self) -> Value {
        let mut o = self.extra.clone();
        let mut put = |k: &str, v: Value| {
            o.insert(k.to_owned(), v);
        };
        put("Name", Value::from(self.name.clone()));
        put("Position", nums(&self.position.to_array()));
        put("Rotation", nums(&self.rotation_deg));
        put(
            "Resolution",
            Value::from(
                self.resolution
                    .iter()
                    .map(|&r| Value::from(r))
                    .collect::<Vec<_>>(),
            ),
        );
        match self.projection {
            Projection::Perspective { focal, principal } => {
                put("Projection", Value::from("Perspective"));
                put("Focal", nums(&focal));
                put("Principle_point", nums(&principal));
            }
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => {
                put("Projection", Value::from("Equirectangular"));
                put("Hor_range", nums(&hor_range_deg));
                put("Ver_range", nums(&ver_range_deg));
            }
        }
        let [near, far] = self.depth_range;
        // RVS reads only numbers here (TMIV's "inf" aborts it) and takes any far plane of at
        // least 1000 m as infinite: an infinite far plane is written as that number.
        let far = if far.is_infinite() {
            num(super::depth::FAR_INFINITY_M)
        } else {
            num(far)
        };
        put("Depth_range", Value::Array(vec![num(near), far]));
        put("BitDepthColor", Value::from(self.bit_depth_color));
        put("BitDepthDepth", Value::from(self.bit_depth_depth));
        put("ColorSpace", Value::from(self.color_space.clone()));
        put(
            "DepthColorSpace",
            Value::from(self.depth_color_space.clone()),
        );
        put("HasInvalidDepth", Value::from(self.has_invalid_depth));
        Value::Object(o)
    }
}

impl CameraFile {
    /// Reads a camera parameter file.
    ///
    /// Errors: [`LfError::Io`] when it cannot be read, [`LfError::Decode`] for invalid JSON
    /// (with serde_json's line and column), [`LfError::Field`] naming the field at fault, e.g.
    /// `cameras[3].Resolution`.
    pub fn from_json_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::io::fs::read_regular_to_string(path)?;
        Self::from_json_str(&text, path)
    }

    /// Parses the text of a camera parameter file; `path` only names it in errors.
    pub fn from_json_str(text: &str, path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let value: Value = serde_json::from_str(text).map_err(|e| {
            LfError::decode(
                path,
                format_args!(
                    "invalid JSON at line {} column {}: {e}",
                    e.line(),
                    e.column()
                ),
            )
        })?;
        Self::from_json_value(&value, path)
    }

    /// Reads a camera parameter file already parsed as JSON; `path` only names it in errors.
    pub fn from_json_value(value: &Value, path: impl AsRef<Path>) -> Result<Self> {
        let path: PathBuf = path.as_ref().to_path_buf();
        let cx = Ctx { path: &path };
        let obj = value
            .as_object()
            .ok_or_else(|| cx.bad("(top level)", "a JSON object", value))?;
        let version = match cx.required(obj, "Version", "Version")? {
            Value::String(s) => s.clone(),
            Value::Number(n) => n.to_string(),
            v => return Err(cx.bad("Version", "a version string such as \"4.0\"", v)),
        };
        let opt = |key: &str| obj.get(key).filter(|v| !v.is_null());
        let content_name = opt("Content_name")
            .map(|v| cx.string(v, "Content_name"))
            .transpose()?;
        let bounding_box_center = opt("BoundingBox_center")
            .map(|v| cx.vec3(v, "BoundingBox_center"))
            .transpose()?;
        let fps = opt("Fps")
            .map(|v| {
                cx.f64(v, "Fps")
                    .ok()
                    .filter(|x| *x > 0.0)
                    .ok_or_else(|| cx.bad("Fps", "a positive number of frames per second", v))
            })
            .transpose()?;
        let frames_number = opt("Frames_number")
            .map(|v| cx.u32(v, "Frames_number"))
            .transpose()?;
        let informative = obj.get("Informative").cloned().unwrap_or(Value::Null);

        let list = cx.required(obj, "cameras", "cameras")?;
        let list = list
            .as_array()
            .ok_or_else(|| cx.bad("cameras", "an array of camera objects", list))?;
        let mut cameras: Vec<Camera> = Vec::with_capacity(list.len());
        for (i, c) in list.iter().enumerate() {
            let field = format!("cameras[{i}]");
            let cam = Camera::from_json_value(c, &cx, &field)?;
            if cameras.iter().any(|o| o.name == cam.name) {
                return Err(cx.err(
                    &format!("{field}.Name"),
                    format_args!(
                        "a camera name unique in the file, found {:?} twice",
                        cam.name
                    ),
                ));
            }
            cameras.push(cam);
        }

        let extra: Map<String, Value> = obj
            .iter()
            .filter(|(k, _)| !TOP_KEYS.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        if let Some(names) = extra.get("sourceCameraNames") {
            let expected = "an array of names of cameras in `cameras`";
            let arr = names
                .as_array()
                .ok_or_else(|| cx.bad("sourceCameraNames", expected, names))?;
            for (i, n) in arr.iter().enumerate() {
                let ok = n
                    .as_str()
                    .is_some_and(|n| cameras.iter().any(|c| c.name == n));
                if !ok {
                    return Err(cx.bad(&format!("sourceCameraNames[{i}]"), expected, n));
                }
            }
        }
        Ok(Self {
            version,
            content_name,
            bounding_box_center,
            fps,
            frames_number,
            informative,
            cameras,
            extra,
        })
    }

    /// The file as a JSON value (keys in alphabetical order, as serde_json's map keeps them).
    /// Absent optional fields stay absent.
    pub fn to_json_value(&self) -> Value {
        let mut o = self.extra.clone();
        o.insert("Version".into(), Value::from(self.version.clone()));
        if let Some(n) = &self.content_name {
            o.insert("Content_name".into(), Value::from(n.clone()));
        }
        if let Some(c) = self.bounding_box_center {
            o.insert("BoundingBox_center".into(), nums(&c.to_array()));
        }
        if let Some(f) = self.fps {
            o.insert("Fps".into(), num(f));
        }
        if let Some(n) = self.frames_number {
            o.insert("Frames_number".into(), Value::from(n));
        }
        if !self.informative.is_null() {
            o.insert("Informative".into(), self.informative.clone());
        }
        o.insert(
            "cameras".into(),
            Value::Array(self.cameras.iter().map(Camera::to_json_value).collect()),
        );
        Value::Object(o)
    }

    /// The file as pretty-printed JSON text (ends with a newline).
    pub fn to_json_string(&self) -> String {
        let mut s = serde_json::to_string_pretty(&self.to_json_value())
            .expect("a JSON value always serialises");
        s.push('\n');
        s
    }

    /// Writes the file atomically ([`crate::atomic::write_file`]).
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        crate::atomic::write_file(path.as_ref(), self.to_json_string().as_bytes())
    }

    /// The camera named `name`, if any.
    pub fn camera(&self, name: &str) -> Option<&Camera> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// The source views: the cameras listed in TMIV's `sourceCameraNames` (in its order) when
    /// the key is present, otherwise the cameras named `v` followed by digits (`v0`, `v1`, ...,
    /// `v00`, ...) in increasing numeric order.
    pub fn source_cameras(&self) -> Vec<&Camera> {
        if let Some(Value::Array(names)) = self.extra.get("sourceCameraNames") {
            return names
                .iter()
                .filter_map(Value::as_str)
                .filter_map(|n| self.camera(n))
                .collect();
        }
        let mut v: Vec<(u64, &Camera)> = self
            .cameras
            .iter()
            .filter_map(|c| source_index(&c.name).map(|i| (i, c)))
            .collect();
        v.sort_by_key(|(i, _)| *i);
        v.into_iter().map(|(_, c)| c).collect()
    }
}
