//! RVS synthesis configuration files: the JSON that MPEG's Reference View Synthesizer takes
//! (`RVS config.json`), read so that `lfvr synth CONFIG.json` runs the same synthesis.
//!
//! Keys (RVS 4): `Version`, `InputCameraParameterFile`, `VirtualCameraParameterFile`,
//! `InputCameraNames`, `VirtualCameraNames`, `ViewImageNames`, `DepthMapNames`, `OutputFiles`,
//! `VirtualPoseTraceName`, `StartFrame`, `NumberOfFrames`, `BlendingFactor`, and `Precision`,
//! `BlendingMethod`, `ColorSpace`, `ViewSynthesisMethod`, which are read and reported but do
//! not change this synthesizer. Any other key is reported as unknown (a warning, not an
//! error: RVS ignores them too), never silently dropped.
//!
//! Relative paths are relative to the folder of the configuration file, as when RVS runs in
//! that folder. Names may hold a C-style frame pattern (`%d`, `%04d`), replaced by the frame
//! number; without one, a YUV file holds the frames one after the other.

use crate::error::{LfError, Result};
use serde_json::{Map, Value};
use std::path::{Path, PathBuf};

/// A parsed RVS synthesis configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthesisConfig {
    /// The configuration file.
    pub path: PathBuf,
    /// `Version`, as written.
    pub version: Option<String>,
    /// `InputCameraParameterFile` (resolved).
    pub input_cameras: PathBuf,
    /// `VirtualCameraParameterFile` (resolved).
    pub virtual_cameras: PathBuf,
    /// `InputCameraNames`.
    pub input_names: Vec<String>,
    /// `VirtualCameraNames`.
    pub virtual_names: Vec<String>,
    /// `ViewImageNames` (resolved), one per input camera.
    pub view_images: Vec<PathBuf>,
    /// `DepthMapNames` (resolved), one per input camera.
    pub depth_maps: Vec<PathBuf>,
    /// `OutputFiles` (resolved), one per virtual camera.
    pub outputs: Vec<PathBuf>,
    /// `VirtualPoseTraceName` (resolved).
    pub pose_trace: Option<PathBuf>,
    /// `StartFrame` (default 0).
    pub start_frame: usize,
    /// `NumberOfFrames` (default 1).
    pub frames: usize,
    /// `BlendingFactor` (default 5).
    pub blending_factor: f64,
    /// Keys read but not acted on (`Precision`, `BlendingMethod`, ...) and unknown keys, as
    /// messages for the log.
    pub warnings: Vec<String>,
}

/// Keys read and reported, with why they change nothing here.
const NOTED: [(&str, &str); 4] = [
    (
        "Precision",
        "this synthesizer rasterizes at 1/256 pixel whatever the precision",
    ),
    (
        "BlendingMethod",
        "this synthesizer blends by RVS's simple (q / z)^BlendingFactor weights",
    ),
    (
        "ColorSpace",
        "inputs are read in the colour space their camera files declare",
    ),
    (
        "ViewSynthesisMethod",
        "this synthesizer is RVS's triangle method",
    ),
];

const KNOWN: [&str; 13] = [
    "Version",
    "InputCameraParameterFile",
    "VirtualCameraParameterFile",
    "InputCameraNames",
    "VirtualCameraNames",
    "ViewImageNames",
    "DepthMapNames",
    "OutputFiles",
    "VirtualPoseTraceName",
    "StartFrame",
    "NumberOfFrames",
    "BlendingFactor",
    "Comment",
];

impl SynthesisConfig {
    /// Reads and checks a configuration file; errors name the file and the key.
    pub fn from_json_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::io::fs::read_regular_to_string(path)?;
        Self::from_json_str(&text, path)
    }

    /// Parses a configuration (`path` names it in errors and anchors relative paths).
    pub fn from_json_str(text: &str, path: &Path) -> Result<Self> {
        let bad = |key: &str, what: String| {
            LfError::Invalid(format!("{}: `{key}`: {what}", path.display()))
        };
        let value: Value = serde_json::from_str(text)
            .map_err(|e| LfError::Invalid(format!("{}: not JSON: {e}", path.display())))?;
        let Value::Object(obj) = value else {
            return Err(LfError::Invalid(format!(
                "{}: an RVS configuration is a JSON object",
                path.display()
            )));
        };
        let base = path.parent().unwrap_or(Path::new(""));
        let resolve = |p: &str| {
            let p = Path::new(p);
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            }
        };
        let string = |obj: &Map<String, Value>, key: &str| -> Result<Option<String>> {
            match obj.get(key) {
                None => Ok(None),
                Some(Value::String(s)) => Ok(Some(s.clone())),
                Some(v) => Err(bad(key, format!("expected a string, found {v}"))),
            }
        };
        let required = |key: &str| -> Result<String> {
            string(&obj, key)?.ok_or_else(|| bad(key, "missing".into()))
        };
        let list = |key: &str| -> Result<Vec<String>> {
            match obj.get(key) {
                None => Err(bad(key, "missing".into())),
                Some(Value::Array(a)) => a
                    .iter()
                    .map(|v| match v {
                        Value::String(s) => Ok(s.clone()),
                        v => Err(bad(key, format!("expected strings, found {v}"))),
                    })
                    .collect(),
                Some(v) => Err(bad(key, format!("expected a list of strings, found {v}"))),
            }
        };
        let count = |key: &str, default: usize, min: usize| -> Result<usize> {
            match obj.get(key) {
                None => Ok(default),
                Some(v) => v
                    .as_u64()
                    .filter(|&n| n >= min as u64 && n <= 1_000_000)
                    .map(|n| n as usize)
                    .ok_or_else(|| {
                        bad(
                            key,
                            format!("expected a whole number in {min}..=1000000, found {v}"),
                        )
                    }),
            }
        };
        let version = match obj.get("Version") {
            None => None,
            Some(Value::String(s)) => Some(s.clone()),
            Some(Value::Number(n)) => Some(n.to_string()),
            Some(v) => return Err(bad("Version", format!("expected a string, found {v}"))),
        };
        let input_names = list("InputCameraNames")?;
        let virtual_names = list("VirtualCameraNames")?;
        let view_images = list("ViewImageNames")?;
        let depth_maps = list("DepthMapNames")?;
        let outputs = list("OutputFiles")?;
        if input_names.is_empty() {
            return Err(bad("InputCameraNames", "no input cameras".into()));
        }
        for (key, n) in [
            ("ViewImageNames", view_images.len()),
            ("DepthMapNames", depth_maps.len()),
        ] {
            if n != input_names.len() {
                return Err(bad(
                    key,
                    format!(
                        "{n} names for {} input cameras (`InputCameraNames`)",
                        input_names.len()
                    ),
                ));
            }
        }
        if virtual_names.is_empty() {
            return Err(bad("VirtualCameraNames", "no virtual cameras".into()));
        }
        if outputs.len() != virtual_names.len() {
            return Err(bad(
                "OutputFiles",
                format!(
                    "{} names for {} virtual cameras (`VirtualCameraNames`)",
                    outputs.len(),
                    virtual_names.len()
                ),
            ));
        }
        let blending_factor = match obj.get("BlendingFactor") {
            None => crate::synth::DEFAULT_BLENDING_FACTOR,
            Some(v) => v
                .as_f64()
                .filter(|f| f.is_finite() && *f >= 0.0)
                .ok_or_else(|| {
                    bad(
                        "BlendingFactor",
                        format!("expected a number >= 0, found {v}"),
                    )
                })?,
        };
        let mut warnings = Vec::new();
        for (key, why) in NOTED {
            if let Some(v) = obj.get(key) {
                warnings.push(format!(
                    "{}: `{key}` ({v}) is not used: {why}",
                    path.display()
                ));
            }
        }
        for key in obj.keys() {
            if !KNOWN.contains(&key.as_str()) && !NOTED.iter().any(|(k, _)| k == key) {
                warnings.push(format!(
                    "{}: unknown key `{key}` (not an RVS 4 synthesis key): ignored",
                    path.display()
                ));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            version,
            input_cameras: resolve(&required("InputCameraParameterFile")?),
            virtual_cameras: resolve(&required("VirtualCameraParameterFile")?),
            input_names,
            virtual_names,
            view_images: view_images.iter().map(|p| resolve(p)).collect(),
            depth_maps: depth_maps.iter().map(|p| resolve(p)).collect(),
            outputs: outputs.iter().map(|p| resolve(p)).collect(),
            pose_trace: string(&obj, "VirtualPoseTraceName")?.map(|p| resolve(&p)),
            start_frame: count("StartFrame", 0, 0)?,
            frames: count("NumberOfFrames", 1, 1)?,
            blending_factor,
            warnings,
        })
    }
}

/// `name` with its C-style frame pattern (`%d`, `%04d`, ...) replaced by `frame`, or `None`
/// when it has none.
pub fn frame_file_name(name: &Path, frame: usize) -> Option<PathBuf> {
    let s = name.to_str()?;
    let start = s.find('%')?;
    let rest = &s[start + 1..];
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    if !rest[digits.len()..].starts_with('d') {
        return None;
    }
    let width: usize = digits.trim_start_matches('0').parse().unwrap_or(0);
    let zero = digits.starts_with('0');
    let n = if zero {
        format!("{frame:0width$}")
    } else {
        format!("{frame:width$}")
    };
    let end = start + 1 + digits.len() + 1;
    Some(PathBuf::from(format!("{}{n}{}", &s[..start], &s[end..])))
}

#[cfg(test)]
mod tests {
    use super::*;

    const CONFIG: &str = r#"{
        "Version": "3.0",
        "InputCameraParameterFile": "cameras.json",
        "VirtualCameraParameterFile": "/abs/virtual.json",
        "InputCameraNames": ["v0", "v1"],
        "VirtualCameraNames": ["viewport"],
        "ViewImageNames": ["v0_texture.yuv", "v1_texture.yuv"],
        "DepthMapNames": ["v0_depth.yuv", "v1_depth.yuv"],
        "OutputFiles": ["out_%03d.png"],
        "VirtualPoseTraceName": "trace.csv",
        "StartFrame": 2,
        "NumberOfFrames": 3,
        "BlendingFactor": 4,
        "Precision": 2.0,
        "Colour": "typo"
    }"#;

    #[test]
    fn an_rvs_config_is_read_with_its_paths_and_warnings() {
        let c = SynthesisConfig::from_json_str(CONFIG, Path::new("/data/run/config.json")).unwrap();
        assert_eq!(c.version.as_deref(), Some("3.0"));
        assert_eq!(c.input_cameras, Path::new("/data/run/cameras.json"));
        assert_eq!(c.virtual_cameras, Path::new("/abs/virtual.json"));
        assert_eq!(c.input_names, ["v0", "v1"]);
        assert_eq!(c.view_images[1], Path::new("/data/run/v1_texture.yuv"));
        assert_eq!(
            c.pose_trace.as_deref(),
            Some(Path::new("/data/run/trace.csv"))
        );
        assert_eq!((c.start_frame, c.frames, c.blending_factor), (2, 3, 4.0));
        assert_eq!(c.warnings.len(), 2, "{:?}", c.warnings);
        assert!(c.warnings.iter().any(|w| w.contains("`Precision`")));
        assert!(
            c.warnings
                .iter()
                .any(|w| w.contains("unknown key `Colour`"))
        );
    }

    #[test]
    fn bad_configs_name_the_file_and_the_key() {
        let p = Path::new("cfg.json");
        let with = |key: &str, value: &str| {
            let mut v: Value = serde_json::from_str(CONFIG).unwrap();
            if value.is_empty() {
                v.as_object_mut().unwrap().remove(key);
            } else {
                v[key] = serde_json::from_str(value).unwrap();
            }
            SynthesisConfig::from_json_str(&v.to_string(), p)
                .unwrap_err()
                .to_string()
        };
        for (key, value, says) in [
            ("InputCameraParameterFile", "", "missing"),
            (
                "DepthMapNames",
                r#"["a.yuv"]"#,
                "1 names for 2 input cameras",
            ),
            ("OutputFiles", "[]", "0 names for 1 virtual cameras"),
            ("NumberOfFrames", "0", "whole number"),
            ("BlendingFactor", "-1", "number >= 0"),
            ("InputCameraNames", r#""v0""#, "list of strings"),
        ] {
            let e = with(key, value);
            assert!(
                e.contains("cfg.json") && e.contains(key) && e.contains(says),
                "{key}: {e}"
            );
        }
        assert!(
            SynthesisConfig::from_json_str("[1]", p)
                .unwrap_err()
                .to_string()
                .contains("JSON object")
        );
    }

    #[test]
    fn frame_patterns_take_the_frame_number() {
        let f = |s: &str, n| frame_file_name(Path::new(s), n).map(|p| p.display().to_string());
        assert_eq!(f("out_%03d.png", 7).as_deref(), Some("out_007.png"));
        assert_eq!(f("dir/f%d.yuv", 12).as_deref(), Some("dir/f12.yuv"));
        assert_eq!(f("plain.yuv", 3), None);
        assert_eq!(f("100%.png", 3), None);
    }
}
