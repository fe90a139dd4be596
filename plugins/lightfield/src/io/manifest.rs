//! The manifest folder: the suite's own, human-readable light-field format.
//!
//! A light field is a folder holding a JSON manifest named `lightfield.json` and one image per
//! view (plus an optional depth map):
//!
//! ```text
//! scene/
//!   lightfield.json
//!   views/r00_c00.png  views/r00_c01.png  ...  views/r06_c06.png
//!   depth.exr
//! ```
//!
//! # `lightfield.json`
//!
//! ```json
//! {
//!   "format": "lfvr-lightfield",
//!   "version": 1,
//!   "grid": [7, 7],
//!   "size": [3840, 1920],
//!   "sample": "u8",
//!   "projection": { "type": "equirect", "hor_range_deg": [-180, 180], "ver_range_deg": [-90, 90] },
//!   "calibration": { "type": "inverse_depth", "scale_px_m": -12.5, "offset_px": 0.0 },
//!   "views": ["views/r00_c00.png", "views/r00_c01.png", "..."],
//!   "depth": { "file": "depth.exr", "kind": "distance" }
//! }
//! ```
//!
//! | Field | Required | Meaning |
//! |---|---|---|
//! | `format` | yes | always `"lfvr-lightfield"` |
//! | `version` | yes | `1` (this reader knows version 1 only) |
//! | `grid` | yes | `[U, V]`: `U` views per row (horizontal angular axis), `V` rows; each 1..=64 |
//! | `size` | yes | `[W, H]`: every view's width and height in pixels; each 1..=65536 |
//! | `sample` | yes | `"u8"` (8-bit) or `"f32"` (float): how the views are held in memory |
//! | `projection` | no (default `{"type": "planar"}`) | a [`Projection`]: `{"type": "perspective", "focal_px": [fx, fy], "principal_px": [cx, cy]}`, `{"type": "planar"}` or `{"type": "equirect", "hor_range_deg": [min, max], "ver_range_deg": [min, max]}` |
//! | `calibration` | no (default `{"type": "uncalibrated"}`) | a [`Calibration`]: `{"type": "uncalibrated"}`, `{"type": "inverse_depth", "scale_px_m": s, "offset_px": o}` or `{"type": "epipolar_slope", "focal_length": f}` |
//! | `views` | yes | exactly `U * V` image paths, `V` rows of `U` (row-major): entry `v * U + u` is view `(u, v)`, `u` left to right, `v` top to bottom |
//! | `depth` | no | the centre view's depth map: `{"file": path, "kind": "distance" \| "disparity", "png_scale": 0.001}` (`kind` defaults to `"distance"`, `png_scale` is only used for 16-bit PNG depth maps and defaults to 0.001; see [`super::depth`]) |
//!
//! `projection` and `calibration` are validated: every number finite; `focal_px` positive;
//! each equirect range `[min, max]` with `min < max`, both ends in `[-360, 360]`, at most 360
//! degrees wide (`hor_range_deg`) or 180 (`ver_range_deg`); an `epipolar_slope` `focal_length`
//! non-zero. A bad value is an error naming the field, e.g. `projection.hor_range_deg`.
//!
//! The payload `U * V * W * H * 3` samples of `sample` (1 or 4 bytes) must not exceed
//! [`crate::lightfield::MAX_BYTES`], and the first view must be `W x H` pixels, before the
//! light field's buffer is reserved.
//!
//! Paths are relative to the folder, use `/` as separator and must stay inside it (absolute paths
//! and `..` are rejected). Any other top-level field is an error, so a misspelt field name is
//! reported rather than silently ignored.
//!
//! View files may be 8-bit PNG (RGB, RGBA, grey; alpha is dropped), 16-bit PNG (`level / 65535`)
//! or OpenEXR (see [the io docs](super#view-images)); every view must be `W x H` pixels. They are
//! converted to `sample`: to `"u8"` by rounding (floats clamped to `0..=1`), to `"f32"` by
//! `level / 255` or `level / 65535`.
//!
//! # Writing
//!
//! [`write_manifest_dir`] writes `"u8"` views as 8-bit RGB PNG and `"f32"` views as OpenEXR with
//! float `R`, `G`, `B` channels (lossless), named `views/rVV_cUU.png` / `.exr` (`VV` = row `v`,
//! `UU` = column `u`, zero-based, two digits), and the depth map as `depth.exr` (float `Z`,
//! NaN kept). The folder is assembled in a temporary sibling and renamed into place. Replacing an
//! existing folder (only with `overwrite`) is two renames: the old folder is moved aside, then
//! the new one is moved in. For an instant between them the path does not exist, but a reader
//! never sees a half-written folder (see
//! [the io docs](super#replacing-an-existing-output)).

use super::{
    SampleType, check_projection_and_calibration, decode_views, read_small_file,
    safe_relative_path, views,
};
use crate::atomic;
use crate::error::{LfError, Result};
use crate::lightfield::{
    AngularGrid, Calibration, DepthKind, LightField, Projection, ViewData, check_dimensions,
    check_payload,
};
use rayon::prelude::*;
use serde::Serialize;
use serde_json::{Map, Value};
use std::path::{Path, PathBuf};

/// The manifest's file name inside a manifest folder.
pub const MANIFEST_FILE: &str = "lightfield.json";
/// The value of the manifest's `format` field.
pub const MANIFEST_FORMAT: &str = "lfvr-lightfield";
/// The manifest version this code reads and writes.
pub const MANIFEST_VERSION: u64 = 1;

/// Largest accepted manifest file.
const MAX_MANIFEST_BYTES: u64 = 16 << 20;

const KNOWN_FIELDS: [&str; 9] = [
    "format",
    "version",
    "grid",
    "size",
    "sample",
    "projection",
    "calibration",
    "views",
    "depth",
];

/// Where the depth map is and what it holds.
#[derive(Clone, Debug, PartialEq)]
struct DepthRef {
    file: PathBuf,
    kind: DepthKind,
    png_scale: f64,
}

/// A validated manifest.
#[derive(Clone, Debug)]
struct Manifest {
    grid: AngularGrid,
    width: usize,
    height: usize,
    sample: SampleType,
    projection: Projection,
    calibration: Calibration,
    views: Vec<PathBuf>,
    depth: Option<DepthRef>,
}

/// Reads a manifest folder (see the [module docs](self)): `dir/lightfield.json` and its views,
/// decoded in parallel.
pub fn read_manifest_dir(dir: &Path) -> Result<LightField> {
    let mpath = dir.join(MANIFEST_FILE);
    let bytes = read_small_file(&mpath, "manifest bytes", MAX_MANIFEST_BYTES)?;
    let m = parse_manifest(&mpath, &bytes)?;

    let files: Vec<PathBuf> = m.views.iter().map(|rel| dir.join(rel)).collect();
    for (rel, file) in m.views.iter().zip(&files) {
        if file.exists() && !file.is_file() {
            // A folder, a FIFO or a device where a view should be: say what it is.
            drop(super::fs::open_regular(file)?);
        }
        if !file.is_file() {
            return Err(LfError::MissingView {
                path: dir.to_path_buf(),
                view: rel.display().to_string(),
            });
        }
    }
    let views = decode_views(&files, m.width, m.height, m.sample, &mpath)?;

    let depth = match &m.depth {
        None => None,
        Some(d) => {
            let file = dir.join(&d.file);
            let map = super::read_depth(&file, d.kind, d.png_scale)?;
            if (map.width, map.height) != (m.width, m.height) {
                return Err(LfError::SizeMismatch {
                    path: file,
                    expected_w: m.width,
                    expected_h: m.height,
                    found_w: map.width,
                    found_h: map.height,
                });
            }
            Some(map)
        }
    };
    LightField::new(
        m.grid,
        m.width,
        m.height,
        m.projection,
        m.calibration,
        views,
        depth,
    )
}

/// The file name of view `(u, v)` as written by [`write_manifest_dir`].
pub fn view_file_name(u: usize, v: usize, sample: SampleType) -> String {
    let ext = match sample {
        SampleType::U8 => "png",
        SampleType::F32 => "exr",
    };
    format!("views/r{v:02}_c{u:02}.{ext}")
}

/// Writes `lf` as a manifest folder `dir` (see the [module docs](self)), views in parallel.
///
/// The folder is built in a temporary sibling and renamed into place, so `dir` never holds a
/// half-written light field. An existing `dir` is replaced only when `overwrite` is set, by two
/// renames (the old folder moved aside, the new one moved in): between them, for an instant,
/// `dir` does not exist.
pub fn write_manifest_dir(dir: &Path, lf: &LightField, overwrite: bool) -> Result<()> {
    let grid = lf.grid();
    let (w, h) = (lf.width(), lf.height());
    let sample = SampleType::of(lf.views());
    let names: Vec<String> = (0..grid.v)
        .flat_map(|v| (0..grid.u).map(move |u| view_file_name(u, v, sample)))
        .collect();
    let n = lf.samples_per_view();

    #[derive(Serialize)]
    struct DepthOut {
        file: &'static str,
        kind: DepthKind,
    }
    #[derive(Serialize)]
    struct Out<'a> {
        format: &'static str,
        version: u64,
        grid: [usize; 2],
        size: [usize; 2],
        sample: SampleType,
        projection: &'a Projection,
        calibration: &'a Calibration,
        views: &'a [String],
        #[serde(skip_serializing_if = "Option::is_none")]
        depth: Option<DepthOut>,
    }
    let manifest = Out {
        format: MANIFEST_FORMAT,
        version: MANIFEST_VERSION,
        grid: [grid.u, grid.v],
        size: [w, h],
        sample,
        projection: lf.projection(),
        calibration: lf.calibration(),
        views: &names,
        depth: lf.depth().map(|d| DepthOut {
            file: "depth.exr",
            kind: d.kind,
        }),
    };
    let mut json = serde_json::to_vec_pretty(&manifest)
        .map_err(|e| LfError::io(dir, std::io::Error::other(e)))?;
    json.push(b'\n');

    atomic::write_dir_with(dir, overwrite, |tmp| {
        let vdir = tmp.join("views");
        std::fs::create_dir_all(&vdir).map_err(|e| LfError::io(&vdir, e))?;
        let results: Vec<Result<()>> = match lf.views() {
            ViewData::U8(s) => s
                .as_slice()
                .par_chunks_exact(n)
                .zip(names.par_iter())
                .map(|(view, name)| crate::image::save_rgb8_png(&tmp.join(name), w, h, view))
                .collect(),
            ViewData::F32(s) => s
                .as_slice()
                .par_chunks_exact(n)
                .zip(names.par_iter())
                .map(|(view, name)| views::write_exr_rgb(&tmp.join(name), w, h, view))
                .collect(),
        };
        if let Some(e) = results.into_iter().find_map(|r| r.err()) {
            return Err(e);
        }
        if let Some(d) = lf.depth() {
            super::write_depth(&tmp.join("depth.exr"), d, super::DEFAULT_PNG_SCALE)?;
        }
        atomic::write_file(&tmp.join(MANIFEST_FILE), &json)
    })
}

// ---------------------------------------------------------------------------------------------
// Parsing and validation.

fn describe(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

fn get<'a>(path: &Path, obj: &'a Map<String, Value>, field: &str, what: &str) -> Result<&'a Value> {
    obj.get(field)
        .ok_or_else(|| LfError::field(path, field, format!("{what} (the field is missing)")))
}

fn pair(path: &Path, obj: &Map<String, Value>, field: &str, what: &str) -> Result<[usize; 2]> {
    let v = get(path, obj, field, what)?;
    let bad = || LfError::field(path, field, format!("{what}, found {}", describe(v)));
    let arr = v.as_array().ok_or_else(bad)?;
    if arr.len() != 2 {
        return Err(bad());
    }
    let mut out = [0usize; 2];
    for (o, x) in out.iter_mut().zip(arr) {
        let n = x.as_u64().ok_or_else(bad)?;
        // Larger than any limit: saturate so check_dimensions reports TooLarge.
        *o = usize::try_from(n).unwrap_or(usize::MAX);
    }
    Ok(out)
}

fn parse_manifest(path: &Path, bytes: &[u8]) -> Result<Manifest> {
    let root: Value = serde_json::from_slice(bytes)
        .map_err(|e| LfError::decode(path, format!("invalid JSON: {e}")))?;
    let obj = root.as_object().ok_or_else(|| {
        LfError::field(
            path,
            "(root)",
            format!("a JSON object, found {}", describe(&root)),
        )
    })?;
    for key in obj.keys() {
        if !KNOWN_FIELDS.contains(&key.as_str()) {
            return Err(LfError::field(
                path,
                key.as_str(),
                format!("one of the known fields {KNOWN_FIELDS:?} (unknown field)"),
            ));
        }
    }

    let format = get(path, obj, "format", &format!("{MANIFEST_FORMAT:?}"))?;
    if format.as_str() != Some(MANIFEST_FORMAT) {
        return Err(LfError::field(
            path,
            "format",
            format!("{MANIFEST_FORMAT:?}, found {}", describe(format)),
        ));
    }
    let version = get(path, obj, "version", "1")?;
    if version.as_u64() != Some(MANIFEST_VERSION) {
        return Err(LfError::field(
            path,
            "version",
            format!(
                "{MANIFEST_VERSION} (the only version this reader knows), found {}",
                describe(version)
            ),
        ));
    }

    let [gu, gv] = pair(path, obj, "grid", "[U, V]: two positive integers")?;
    let [width, height] = pair(path, obj, "size", "[W, H]: two positive integers (pixels)")?;
    let grid = AngularGrid::new(gu, gv);
    check_dimensions(path, grid, width, height)?;

    let sample_v = get(path, obj, "sample", "\"u8\" or \"f32\"")?;
    let sample = match sample_v.as_str() {
        Some("u8") => SampleType::U8,
        Some("f32") => SampleType::F32,
        _ => {
            return Err(LfError::field(
                path,
                "sample",
                format!("\"u8\" or \"f32\", found {}", describe(sample_v)),
            ));
        }
    };
    // The samples are held as `sample`: 4 bytes each for f32.
    check_payload(path, grid, width, height, sample.bytes())?;

    let projection = match obj.get("projection") {
        None => Projection::Planar,
        Some(v) => serde_json::from_value(v.clone()).map_err(|e| {
            LfError::field(
                path,
                "projection",
                format!(
                    "{{\"type\": \"perspective\" | \"planar\" | \"equirect\", ...}} ({e}), found {}",
                    describe(v)
                ),
            )
        })?,
    };
    let calibration = match obj.get("calibration") {
        None => Calibration::Uncalibrated,
        Some(v) => serde_json::from_value(v.clone()).map_err(|e| {
            LfError::field(
                path,
                "calibration",
                format!(
                    "{{\"type\": \"uncalibrated\" | \"inverse_depth\" | \"epipolar_slope\", ...}} \
                     ({e}), found {}",
                    describe(v)
                ),
            )
        })?,
    };

    check_projection_and_calibration(path, &projection, &calibration)?;

    let expected_views = grid.len();
    let views_v = get(path, obj, "views", "a list of view image paths")?;
    let list = views_v.as_array().ok_or_else(|| {
        LfError::field(
            path,
            "views",
            format!("a list of view image paths, found {}", describe(views_v)),
        )
    })?;
    if list.len() != expected_views {
        return Err(LfError::field(
            path,
            "views",
            format!(
                "U * V = {gu} * {gv} = {expected_views} view paths ({gv} rows of {gu}, as `grid` \
                 says), found {}",
                list.len()
            ),
        ));
    }
    let mut views = Vec::with_capacity(list.len());
    for (i, entry) in list.iter().enumerate() {
        let field = format!("views[{i}]");
        let rel = entry.as_str().ok_or_else(|| {
            LfError::field(
                path,
                &field,
                format!("a path string, found {}", describe(entry)),
            )
        })?;
        views.push(safe_relative_path(path, &field, rel)?);
    }

    let depth = match obj.get("depth") {
        None | Some(Value::Null) => None,
        Some(v) => Some(parse_depth(path, v)?),
    };

    Ok(Manifest {
        grid,
        width,
        height,
        sample,
        projection,
        calibration,
        views,
        depth,
    })
}

fn parse_depth(path: &Path, v: &Value) -> Result<DepthRef> {
    let obj = v.as_object().ok_or_else(|| {
        LfError::field(
            path,
            "depth",
            format!(
                "{{\"file\": path, \"kind\": \"distance\" | \"disparity\"}}, found {}",
                describe(v)
            ),
        )
    })?;
    for key in obj.keys() {
        if !["file", "kind", "png_scale"].contains(&key.as_str()) {
            return Err(LfError::field(
                path,
                format!("depth.{key}"),
                "one of `file`, `kind`, `png_scale` (unknown field)",
            ));
        }
    }
    let file_v = obj.get("file").ok_or_else(|| {
        LfError::field(
            path,
            "depth.file",
            "the depth map's path (the field is missing)",
        )
    })?;
    let rel = file_v.as_str().ok_or_else(|| {
        LfError::field(
            path,
            "depth.file",
            format!("a path string, found {}", describe(file_v)),
        )
    })?;
    let file = safe_relative_path(path, "depth.file", rel)?;
    let kind = match obj.get("kind") {
        None => DepthKind::Distance,
        Some(k) => match k.as_str() {
            Some("distance") => DepthKind::Distance,
            Some("disparity") => DepthKind::Disparity,
            _ => {
                return Err(LfError::field(
                    path,
                    "depth.kind",
                    format!("\"distance\" or \"disparity\", found {}", describe(k)),
                ));
            }
        },
    };
    let png_scale = match obj.get("png_scale") {
        None => super::DEFAULT_PNG_SCALE,
        Some(s) => s
            .as_f64()
            .filter(|x| x.is_finite() && *x > 0.0)
            .ok_or_else(|| {
                LfError::field(
                    path,
                    "depth.png_scale",
                    format!(
                        "a positive number (value of one 16-bit level), found {}",
                        describe(s)
                    ),
                )
            })?,
    };
    Ok(DepthRef {
        file,
        kind,
        png_scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::*;
    use crate::lightfield::DepthMap;

    fn manifest_json(extra: &str) -> String {
        format!(
            r#"{{"format": "lfvr-lightfield", "version": 1, "grid": [2, 1], "size": [3, 2],
               "sample": "u8", "views": ["a.png", "b.png"]{extra}}}"#
        )
    }

    fn folder_with(t: &TempDir, name: &str, json: &str) -> PathBuf {
        let dir = t.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(MANIFEST_FILE), json).unwrap();
        write_png_rgb(&dir.join("a.png"), 3, 2, &[10; 18]);
        write_png_rgb(&dir.join("b.png"), 3, 2, &[20; 18]);
        dir
    }

    #[test]
    fn u8_round_trip_with_depth_and_calibration() {
        let t = TempDir::new("man-u8");
        let mut lf = u8_field(AngularGrid::new(3, 2), 5, 4);
        lf.set_depth(Some(depth_with_specials(5, 4, DepthKind::Distance)))
            .unwrap();
        let dir = t.join("scene");
        write_manifest_dir(&dir, &lf, false).unwrap();
        assert!(dir.join("views/r01_c02.png").is_file());
        let back = read_manifest_dir(&dir).unwrap();
        assert_same_views(&back, &lf);
        assert_eq!(back.projection(), lf.projection());
        assert_eq!(back.calibration(), lf.calibration());
        let (d, e) = (back.depth().unwrap(), lf.depth().unwrap());
        assert_eq!(d.kind, DepthKind::Distance);
        assert!(same_f32(&d.values, &e.values));
        // The view at (u=2, v=1) is the file r01_c02.
        let (w, h, s) = crate::io::read_view_image(&dir.join("views/r01_c02.png")).unwrap();
        assert_eq!((w, h), (5, 4));
        match s {
            crate::io::ViewSamples::U8(b) => assert_eq!(
                b[..3],
                [
                    pattern(2, 1, 0, 0, 0),
                    pattern(2, 1, 0, 0, 1),
                    pattern(2, 1, 0, 0, 2)
                ]
            ),
            other => panic!("{other:?}"),
        }
        // Not overwritten without permission.
        let e = write_manifest_dir(&dir, &lf, false).unwrap_err();
        assert!(matches!(e, LfError::Io { .. }));
        assert_msg(&e, "scene");
        write_manifest_dir(&dir, &lf, true).unwrap();
    }

    #[test]
    fn f32_round_trip_is_exact() {
        let t = TempDir::new("man-f32");
        let mut lf = f32_field(AngularGrid::new(2, 3), 4, 3);
        let values = (0..12).map(|i| i as f32 - 5.5).collect();
        lf.set_depth(Some(
            DepthMap::new(4, 3, values, DepthKind::Disparity).unwrap(),
        ))
        .unwrap();
        let dir = t.join("scene");
        write_manifest_dir(&dir, &lf, false).unwrap();
        assert!(dir.join("views/r02_c01.exr").is_file());
        let back = read_manifest_dir(&dir).unwrap();
        assert_same_views(&back, &lf);
        assert_eq!(back.projection(), &Projection::full_equirect());
        assert_eq!(back.calibration(), lf.calibration());
        assert_eq!(back.depth(), lf.depth());
    }

    #[test]
    fn hand_written_manifest_with_mixed_view_files() {
        let t = TempDir::new("man-hand");
        let dir = folder_with(
            &t,
            "hand",
            &manifest_json(r#", "depth": {"file": "d.pfm", "kind": "disparity"}"#),
        );
        crate::io::write_depth(
            &dir.join("d.pfm"),
            &DepthMap::new(3, 2, vec![1.0; 6], DepthKind::Disparity).unwrap(),
            1.0,
        )
        .unwrap();
        // b.png as EXR content (signature decides), in a u8 manifest: rounded.
        views::write_exr_rgb(&dir.join("b.png"), 3, 2, &[0.5; 18]).unwrap();
        let lf = read_manifest_dir(&dir).unwrap();
        assert_eq!(lf.projection(), &Projection::Planar);
        assert_eq!(lf.calibration(), &Calibration::Uncalibrated);
        assert_eq!(lf.depth().unwrap().kind, DepthKind::Disparity);
        match lf.views() {
            ViewData::U8(s) => {
                assert_eq!(s.as_slice()[0], 10);
                assert_eq!(s.as_slice()[18], 128);
            }
            _ => panic!("expected u8"),
        }
    }

    #[test]
    fn missing_view_is_reported() {
        let t = TempDir::new("man-missing");
        let dir = folder_with(&t, "m", &manifest_json(""));
        std::fs::remove_file(dir.join("b.png")).unwrap();
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::MissingView { .. }), "{e:?}");
        assert_msg(&e, "b.png");
    }

    #[test]
    fn mismatched_view_size_names_the_view() {
        let t = TempDir::new("man-size");
        let dir = folder_with(&t, "m", &manifest_json(""));
        write_png_rgb(&dir.join("b.png"), 2, 2, &[20; 12]);
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(
            matches!(
                e,
                LfError::SizeMismatch {
                    expected_w: 3,
                    expected_h: 2,
                    found_w: 2,
                    found_h: 2,
                    ..
                }
            ),
            "{e:?}"
        );
        assert_msg(&e, "b.png");
    }

    #[test]
    fn corrupt_view_names_the_view() {
        let t = TempDir::new("man-corrupt");
        let dir = folder_with(&t, "m", &manifest_json(""));
        let mut bytes = std::fs::read(dir.join("a.png")).unwrap();
        let n = bytes.len();
        bytes.truncate(n - 16);
        std::fs::write(dir.join("a.png"), &bytes).unwrap();
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "a.png");
    }

    #[test]
    fn depth_of_wrong_size_names_the_depth_file() {
        let t = TempDir::new("man-depth");
        let dir = folder_with(&t, "m", &manifest_json(r#", "depth": {"file": "z.exr"}"#));
        crate::io::write_depth(
            &dir.join("z.exr"),
            &DepthMap::new(2, 2, vec![1.0; 4], DepthKind::Distance).unwrap(),
            1.0,
        )
        .unwrap();
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::SizeMismatch { .. }), "{e:?}");
        assert_msg(&e, "z.exr");
    }

    #[test]
    fn bad_manifests_name_the_file_and_field() {
        let t = TempDir::new("man-bad");
        let cases: Vec<(&str, String, &str)> = vec![
            (
                "grid",
                r#"{"format": "lfvr-lightfield", "version": 1, "grid": [3, 1], "size": [3, 2],
                    "sample": "u8", "views": ["a.png", "b.png"]}"#
                    .into(),
                "views",
            ),
            (
                "format",
                manifest_json("").replace("lfvr-lightfield", "lfvr-other"),
                "format",
            ),
            (
                "version",
                manifest_json("").replace("\"version\": 1", "\"version\": 2"),
                "version",
            ),
            (
                "sample",
                manifest_json("").replace("\"u8\"", "\"u16\""),
                "sample",
            ),
            (
                "unknown",
                manifest_json(r#", "calibraton": {}"#),
                "calibraton",
            ),
            (
                "projection",
                manifest_json(r#", "projection": {"type": "fisheye"}"#),
                "projection",
            ),
            (
                "calibration",
                manifest_json(r#", "calibration": {"type": "inverse_depth", "scale_px_m": "x"}"#),
                "calibration",
            ),
            (
                "projection-key",
                manifest_json(
                    r#", "projection": {"type": "equirect", "hor_range_deg": [-180, 180], "ver_range_deg": [-90, 90], "hor_rnage_deg": [0, 1]}"#,
                ),
                "hor_rnage_deg",
            ),
            (
                "calibration-key",
                manifest_json(
                    r#", "calibration": {"type": "inverse_depth", "scale_px_m": -1, "offset_px": 0, "ofset_px": 2}"#,
                ),
                "ofset_px",
            ),
            (
                "depthkind",
                manifest_json(r#", "depth": {"file": "d.exr", "kind": "z"}"#),
                "depth.kind",
            ),
            (
                "dotdot",
                manifest_json("").replace("\"b.png\"", "\"../b.png\""),
                "views[1]",
            ),
            (
                "absolute",
                manifest_json("").replace("\"b.png\"", "\"/etc/passwd\""),
                "views[1]",
            ),
            (
                "depthdotdot",
                manifest_json(r#", "depth": {"file": "../d.exr"}"#),
                "depth.file",
            ),
            (
                "size",
                manifest_json("").replace("[3, 2]", "[3, -2]"),
                "size",
            ),
            (
                "missing",
                manifest_json("").replace("\"sample\": \"u8\",", ""),
                "sample",
            ),
            (
                "zero",
                manifest_json("").replace("[3, 2]", "[0, 2]"),
                "grid/size",
            ),
            (
                "reversed",
                manifest_json(
                    r#", "projection": {"type": "equirect", "hor_range_deg": [180, -180],
                        "ver_range_deg": [-90, 90]}"#,
                ),
                "projection.hor_range_deg",
            ),
            (
                "wide",
                manifest_json(
                    r#", "projection": {"type": "equirect", "hor_range_deg": [-180, 180],
                        "ver_range_deg": [-120, 120]}"#,
                ),
                "projection.ver_range_deg",
            ),
            (
                "outside",
                manifest_json(
                    r#", "projection": {"type": "equirect", "hor_range_deg": [-500, -400],
                        "ver_range_deg": [-90, 90]}"#,
                ),
                "projection.hor_range_deg",
            ),
            (
                "focal",
                manifest_json(
                    r#", "projection": {"type": "perspective", "focal_px": [0, 10],
                        "principal_px": [1.5, 1]}"#,
                ),
                "projection.focal_px",
            ),
            (
                "epipolar",
                manifest_json(r#", "calibration": {"type": "epipolar_slope", "focal_length": 0}"#),
                "calibration.focal_length",
            ),
        ];
        for (name, json, field) in cases {
            let dir = folder_with(&t, name, &json);
            let e = read_manifest_dir(&dir).unwrap_err();
            assert!(matches!(e, LfError::Field { .. }), "{name}: {e:?}");
            assert_msg(&e, "lightfield.json");
            assert_msg(&e, field);
        }
        let dir = folder_with(&t, "json", "{ not json");
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "lightfield.json");

        let dir = t.join("nomanifest");
        std::fs::create_dir_all(&dir).unwrap();
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::Io { .. }), "{e:?}");
        assert_msg(&e, "lightfield.json");
    }

    #[test]
    fn tiny_manifest_claiming_a_huge_size_fails_on_the_first_view_before_allocating() {
        let t = TempDir::new("man-huge");
        // 2 views of 65536 x 65536 RGB bytes: 25.8 GB, under the 48 GiB limit, in 200 bytes.
        let json = manifest_json("").replace("[3, 2]", "[65536, 65536]");
        assert!(json.len() < 200);
        let dir = folder_with(&t, "m", &json);
        take_largest_reservation();
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(
            matches!(
                e,
                LfError::SizeMismatch {
                    expected_w: 65536,
                    expected_h: 65536,
                    found_w: 3,
                    found_h: 2,
                    ..
                }
            ),
            "{e:?}"
        );
        assert_msg(&e, "a.png");
        assert!(
            take_largest_reservation() < 1 << 20,
            "the light-field buffer was reserved before the first view was checked"
        );
        // As f32 samples the same size is 103 GB: rejected from the manifest alone.
        let dir = folder_with(&t, "f", &json.replace("\"u8\"", "\"f32\""));
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::TooLarge { .. }), "{e:?}");
        assert_msg(&e, "lightfield.json");
        assert_msg(&e, "sample bytes");
        assert!(take_largest_reservation() < 1 << 20);
    }

    #[test]
    fn views_are_reserved_once_and_filled_view_by_view() {
        let t = TempDir::new("man-lazy");
        let lf = u8_field(AngularGrid::new(5, 3), 7, 4);
        let dir = t.join("scene");
        write_manifest_dir(&dir, &lf, false).unwrap();
        take_largest_reservation();
        let back = read_manifest_dir(&dir).unwrap();
        assert_same_views(&back, &lf);
        // The whole buffer, once, and nothing larger.
        assert_eq!(take_largest_reservation(), 15 * 7 * 4 * 3);
        // A corrupt view in a later batch is still reported by name.
        std::fs::write(dir.join("views/r02_c04.png"), b"not a png").unwrap();
        let e = read_manifest_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "r02_c04.png");
    }

    #[test]
    fn absurd_dimensions_fail_before_allocating() {
        let t = TempDir::new("man-absurd");
        for (name, grid, size, what) in [
            ("side", "[2, 1]", "[4000000000, 2]", "width"),
            ("grid", "[1000, 1]", "[3, 2]", "grid.u"),
            ("bytes", "[64, 64]", "[65536, 65536]", "sample bytes"),
            ("overflow", "[2, 1]", "[18446744073709551615, 2]", "width"),
        ] {
            let json = manifest_json("")
                .replace("[2, 1]", grid)
                .replace("[3, 2]", size);
            let dir = folder_with(&t, name, &json);
            let e = read_manifest_dir(&dir).unwrap_err();
            assert!(matches!(e, LfError::TooLarge { .. }), "{name}: {e:?}");
            assert_msg(&e, "lightfield.json");
            assert_msg(&e, what);
        }
    }
}
