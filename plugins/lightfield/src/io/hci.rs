//! HCI 4D Light Field Benchmark scene folders (read only).
//!
//! A scene folder of the benchmark (Honauer et al., ACCV 2016) holds:
//!
//! - `input_Cam000.png` .. `input_Cam080.png`: the views, index `row * num_cams_x + col`
//!   (row-major, the row index growing downwards and the column index with the camera's `+x`,
//!   i.e. to the right). View `(u, v) = (col, row)`, so the file index is our layer index. The
//!   number of digits may be more than three.
//! - `parameters.cfg` (optional here): an INI file, see below.
//! - `gt_disp_lowres.pfm` (optional): the centre view's ground-truth disparity, loaded as a
//!   [`DepthKind::Disparity`] depth map **with its sign flipped** (see below).
//!
//! # Grid
//!
//! With `[extrinsics] num_cams_x` and `num_cams_y` the grid is `num_cams_x x num_cams_y`;
//! without them the number of views (highest index + 1) must be a square number `N * N` and the
//! grid is `N x N`. Every index below `U * V` must exist.
//!
//! # `parameters.cfg` keys used
//!
//! INI syntax: `[section]` lines, `key = value` (or `key: value`) lines, `#` / `;` comment lines;
//! names are case-insensitive; keys the benchmark's files do not have are ignored with a
//! warning (through the `log` crate) naming the line, as they are most likely misspelt; a key
//! that is used must
//! hold a number in its plausible range (focal length 0.01 mm to 10 m, sensor 1 um to 10 m,
//! baseline up to 100 m, focus distance up to 1000 km or 0). Keys come in sets: focal length
//! and sensor size together, and baseline or focus distance only with both of them and the
//! focal length; a set with a key missing is an error naming it (a misspelt key would
//! otherwise make the field planar or uncalibrated without a word).
//!
//! | Key | Use |
//! |---|---|
//! | `intrinsics.focal_length_mm`, `intrinsics.sensor_size_mm` | focal length in pixels `f = focal_length_mm / sensor_size_mm * max(W, H)` (`W x H` = the views' actual size) -> [`Projection::Perspective`] with `focal_px = [f, f]`, `principal_px = [W / 2, H / 2]`; without both, [`Projection::Planar`] |
//! | `extrinsics.baseline_mm` | camera spacing `b = baseline_mm / 1000` metres |
//! | `extrinsics.focus_distance_m` | the distance `F` the cameras converge on (0 = infinity) |
//! | `extrinsics.num_cams_x`, `extrinsics.num_cams_y` | the grid `U x V` |
//!
//! Other keys (`image_resolution_x_px`, `fstop`, `center_cam_*`, `[meta] disp_min`, `disp_max`,
//! `frustum_disp_*`, `depth_map_scale`, ...) are not needed and ignored. A missing
//! `parameters.cfg` gives a [`Projection::Planar`], [`Calibration::Uncalibrated`] light field.
//!
//! # Disparity sign and calibration
//!
//! The benchmark's toolkit converts depth `Z` to disparity as
//! `d_hci = b f (1 / Z - 1 / F)`: positive in front of the focus plane. Its Blender add-on places
//! camera `(row, col)` at `x = (col - c) b`, `y = -(row - c) b` and shifts each sensor by
//! `-x f / F` pixels, so a point's image in view `(u, v)` sits at
//! `x(u) = x(centre) - d_hci (u - c)` (and likewise `y(v)` with rows): a near point moves left
//! as the camera moves right. This crate's convention is `x(u) = x(centre) + d (u - c)`
//! ([`crate::lightfield::AngularGrid::slope_for_disparity`]), so **`d = -d_hci`**: the reader
//! negates `gt_disp_lowres.pfm`, and `slope_for_disparity(d)` of a depth-map value `d` focuses
//! exactly the region that has that value. The calibration is the same relation in this
//! convention: [`Calibration::InverseDepth`] with `scale_px_m = -b f` and
//! `offset_px = b f / F` (`0` when `F = 0`), i.e. `d(Z) = -b f / Z + b f / F = -d_hci(Z)`. It is
//! only set when focal length, sensor size, baseline and focus distance are all present.

use super::decode_folder_views;
use crate::error::{LfError, Num, Result};
use crate::lightfield::{
    AngularGrid, Calibration, DepthKind, DepthMap, LightField, MAX_GRID, Projection,
};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The first view of an HCI scene folder (used by format detection).
pub const FIRST_VIEW: &str = "input_Cam000.png";
/// The configuration file of an HCI scene folder.
pub const PARAMETERS_FILE: &str = "parameters.cfg";
/// The ground-truth disparity of the centre view.
pub const GT_DISPARITY_FILE: &str = "gt_disp_lowres.pfm";

const MAX_CFG_BYTES: u64 = 1 << 20;

/// A parsed INI file: `(section, key)` (lower case) to `(value, line number)`.
pub(crate) struct Ini {
    path: PathBuf,
    entries: HashMap<(String, String), (String, usize)>,
}

impl Ini {
    /// Parses INI text (see the [module docs](self#parameterscfg-keys-used)).
    pub(crate) fn parse(path: &Path, text: &str) -> Result<Self> {
        let mut entries = HashMap::new();
        let mut section = String::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            let line_no = i + 1;
            if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
                continue;
            }
            if let Some(rest) = line.strip_prefix('[') {
                let name = rest.strip_suffix(']').ok_or_else(|| {
                    LfError::field(
                        path,
                        format!("line {line_no}"),
                        format!("a `[section]` header, found {line:?}"),
                    )
                })?;
                section = name.trim().to_ascii_lowercase();
                continue;
            }
            let split = match (line.find('='), line.find(':')) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            let Some(at) = split else {
                return Err(LfError::field(
                    path,
                    format!("line {line_no}"),
                    format!("`[section]`, `key = value` or a `#` comment, found {line:?}"),
                ));
            };
            let key = line[..at].trim().to_ascii_lowercase();
            let value = line[at + 1..].trim().to_string();
            entries.insert((section.clone(), key), (value, line_no));
        }
        Ok(Self {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// The raw value of `section.key`.
    #[cfg(test)]
    pub(crate) fn get(&self, section: &str, key: &str) -> Option<&str> {
        self.entries
            .get(&(section.to_string(), key.to_string()))
            .map(|(v, _)| v.as_str())
    }

    /// `section.key` as a finite number, if present.
    pub(crate) fn number(&self, section: &str, key: &str) -> Result<Option<f64>> {
        let Some((value, line)) = self.entries.get(&(section.to_string(), key.to_string())) else {
            return Ok(None);
        };
        match value.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Some(x)),
            _ => Err(LfError::field(
                &self.path,
                format!("{section}.{key}"),
                format!("a number (line {line}), found {value:?}"),
            )),
        }
    }

    /// `section.key` as a number in `(min, max]` (`[0, max]` with `allow_zero`, or above
    /// `min`), the plausible range of the physical quantity it is.
    fn positive(
        &self,
        section: &str,
        key: &str,
        allow_zero: bool,
        (min, max): (f64, f64),
    ) -> Result<Option<f64>> {
        match self.number(section, key)? {
            Some(x) if (x >= min && x > 0.0 && x <= max) || (allow_zero && x == 0.0) => Ok(Some(x)),
            Some(x) => Err(LfError::field(
                &self.path,
                format!("{section}.{key}"),
                format!(
                    "{}a number from {min:e} to {max:e}, found {}",
                    if allow_zero { "0 or " } else { "" },
                    Num(x)
                ),
            )),
            None => Ok(None),
        }
    }

    /// `section.key` as a positive integer up to [`MAX_GRID`] (a camera count), if present.
    fn count(&self, section: &str, key: &str) -> Result<Option<usize>> {
        match self.number(section, key)? {
            Some(x) if x >= 1.0 && x <= MAX_GRID as f64 && x.fract() == 0.0 => Ok(Some(x as usize)),
            Some(_) => Err(LfError::field(
                &self.path,
                format!("{section}.{key}"),
                format!(
                    "a positive integer up to {MAX_GRID}, found {}",
                    self.entries[&(section.to_string(), key.to_string())].0
                ),
            )),
            None => Ok(None),
        }
    }

    /// The `section.key` names (with their line) that are not in `known`, in line order.
    fn unknown(&self, known: &[(&str, &str)]) -> Vec<(String, usize)> {
        let mut out: Vec<(String, usize)> = self
            .entries
            .iter()
            .filter(|((section, key), _)| {
                !known.iter().any(|(s, k)| {
                    s == section
                        && (k == key || (k.ends_with('*') && key.starts_with(&k[..k.len() - 1])))
                })
            })
            .map(|((section, key), (_, line))| (format!("{section}.{key}"), *line))
            .collect();
        out.sort_by_key(|(_, line)| *line);
        out
    }
}

/// Every key of the benchmark's `parameters.cfg` files, used or not (`*` ends a prefix); any
/// other key is most likely misspelt, and the reader warns about it.
const KNOWN_KEYS: &[(&str, &str)] = &[
    ("intrinsics", "focal_length_mm"),
    ("intrinsics", "sensor_size_mm"),
    ("intrinsics", "image_resolution_x_px"),
    ("intrinsics", "image_resolution_y_px"),
    ("intrinsics", "fstop"),
    ("extrinsics", "num_cams_x"),
    ("extrinsics", "num_cams_y"),
    ("extrinsics", "baseline_mm"),
    ("extrinsics", "focus_distance_m"),
    ("extrinsics", "center_cam_*"),
    ("meta", "*"),
];

/// The camera parameters an HCI reader uses (see the [module docs](self)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Params {
    focal_length_mm: Option<f64>,
    sensor_size_mm: Option<f64>,
    baseline_mm: Option<f64>,
    focus_distance_m: Option<f64>,
    num_cams: Option<(usize, usize)>,
}

fn read_params(path: &Path) -> Result<Params> {
    let bytes = super::read_small_file(path, "parameters.cfg bytes", MAX_CFG_BYTES)?;
    let text = String::from_utf8_lossy(&bytes);
    let ini = Ini::parse(path, &text)?;
    for (key, line) in ini.unknown(KNOWN_KEYS) {
        log::warn!(
            "{}: line {line}: unknown key `{key}`, ignored (check its spelling and its section's)",
            path.display()
        );
    }
    let num_x = ini.count("extrinsics", "num_cams_x")?;
    let num_y = ini.count("extrinsics", "num_cams_y")?;
    let num_cams = match (num_x, num_y) {
        (Some(x), Some(y)) => Some((x, y)),
        (None, None) => None,
        (Some(_), None) => {
            return Err(LfError::field(
                path,
                "extrinsics.num_cams_y",
                "a positive integer next to num_cams_x (the field is missing)",
            ));
        }
        (None, Some(_)) => {
            return Err(LfError::field(
                path,
                "extrinsics.num_cams_x",
                "a positive integer next to num_cams_y (the field is missing)",
            ));
        }
    };
    // Plausible ranges: lenses of 0.01 mm to 10 m focal length on sensors of 1 um to 10 m,
    // baselines up to 100 m, focus up to 1000 km (0 is infinity).
    let params = Params {
        focal_length_mm: ini.positive("intrinsics", "focal_length_mm", false, (1e-2, 1e4))?,
        sensor_size_mm: ini.positive("intrinsics", "sensor_size_mm", false, (1e-3, 1e4))?,
        baseline_mm: ini.positive("extrinsics", "baseline_mm", false, (1e-6, 1e5))?,
        focus_distance_m: ini.positive("extrinsics", "focus_distance_m", true, (1e-6, 1e6))?,
        num_cams,
    };
    // A key that belongs to a set is useless alone: its partner missing is most likely a
    // misspelt key, which must not silently make the light field planar or uncalibrated.
    let missing = |key: &str, needed_by: &str| {
        Err(LfError::field(
            path,
            key,
            format!("missing: {needed_by} needs it (check the key's and its section's spelling)"),
        ))
    };
    match (params.focal_length_mm, params.sensor_size_mm) {
        (Some(_), None) => {
            return missing("intrinsics.sensor_size_mm", "intrinsics.focal_length_mm");
        }
        (None, Some(_)) => {
            return missing("intrinsics.focal_length_mm", "intrinsics.sensor_size_mm");
        }
        _ => {}
    }
    let calibrating = [
        ("extrinsics.baseline_mm", params.baseline_mm.is_some()),
        (
            "extrinsics.focus_distance_m",
            params.focus_distance_m.is_some(),
        ),
        (
            "intrinsics.focal_length_mm",
            params.focal_length_mm.is_some(),
        ),
    ];
    if calibrating[..2].iter().any(|(_, present)| *present)
        && let Some((key, _)) = calibrating.iter().find(|(_, present)| !present)
    {
        let by = calibrating
            .iter()
            .find(|(_, present)| *present)
            .map_or("the calibration", |(k, _)| *k);
        return missing(key, by);
    }
    Ok(params)
}

/// The view index of an HCI file name `input_CamNNN.png`.
fn view_index(name: &str) -> Option<usize> {
    let digits = name.strip_prefix("input_Cam")?.strip_suffix(".png")?;
    if digits.is_empty() || digits.len() > 6 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

fn view_name(i: usize) -> String {
    format!("input_Cam{i:03}.png")
}

/// Reads an HCI 4D Light Field Benchmark scene folder (see the [module docs](self)).
pub fn read_hci_dir(dir: &Path) -> Result<LightField> {
    let entries = std::fs::read_dir(dir).map_err(|e| LfError::io(dir, e))?;
    let mut files: HashMap<usize, PathBuf> = HashMap::new();
    for entry in entries {
        let entry = entry.map_err(|e| LfError::io(dir, e))?;
        let name = entry.file_name();
        if let Some(i) = name.to_str().and_then(view_index)
            && let Some(previous) = files.insert(i, entry.path())
        {
            return Err(LfError::field(
                dir,
                "input_Cam*.png",
                format!(
                    "one file per view index, found {} and {}",
                    previous.display(),
                    entry.path().display()
                ),
            ));
        }
    }
    let count = files.keys().max().map_or(0, |m| m + 1);
    if count == 0 {
        return Err(LfError::MissingView {
            path: dir.to_path_buf(),
            view: FIRST_VIEW.into(),
        });
    }

    let cfg_path = dir.join(PARAMETERS_FILE);
    let params = if cfg_path.is_file() {
        read_params(&cfg_path)?
    } else {
        Params::default()
    };

    let grid = match params.num_cams {
        Some((x, y)) => {
            if count > x.saturating_mul(y) {
                return Err(LfError::field(
                    &cfg_path,
                    "extrinsics.num_cams_x",
                    format!(
                        "num_cams_x * num_cams_y = {x} * {y} views, but {} exists",
                        view_name(count - 1)
                    ),
                ));
            }
            AngularGrid::new(x, y)
        }
        None => {
            let n = (count as f64).sqrt().round() as usize;
            if n * n != count {
                return Err(LfError::field(
                    dir,
                    "input_Cam*.png",
                    format!(
                        "a square number of views N * N (index = row * N + col; or give \
                         [extrinsics] num_cams_x and num_cams_y in {PARAMETERS_FILE}), found \
                         {count} (input_Cam000.png .. {})",
                        view_name(count - 1)
                    ),
                ));
            }
            AngularGrid::new(n, n)
        }
    };
    // Checks the grid before the per-view list is built.
    crate::lightfield::check_dimensions(dir, grid, 1, 1)?;
    let mut paths = Vec::with_capacity(grid.len());
    for i in 0..grid.len() {
        match files.get(&i) {
            Some(p) => paths.push(p.clone()),
            None => {
                return Err(LfError::MissingView {
                    path: dir.to_path_buf(),
                    view: view_name(i),
                });
            }
        }
    }

    let (w, h, views) = decode_folder_views(&paths, grid, dir)?;

    let focal_px = match (params.focal_length_mm, params.sensor_size_mm) {
        (Some(f), Some(s)) => Some(f / s * w.max(h) as f64),
        _ => None,
    };
    let projection = match focal_px {
        Some(f) => Projection::Perspective {
            focal_px: [f, f],
            principal_px: [w as f64 / 2.0, h as f64 / 2.0],
        },
        None => Projection::Planar,
    };
    let calibration = match (focal_px, params.baseline_mm, params.focus_distance_m) {
        (Some(f), Some(b_mm), Some(focus)) => {
            let bf = b_mm / 1000.0 * f;
            Calibration::InverseDepth {
                scale_px_m: -bf,
                offset_px: if focus > 0.0 { bf / focus } else { 0.0 },
            }
        }
        _ => Calibration::Uncalibrated,
    };

    let gt = dir.join(GT_DISPARITY_FILE);
    let depth = if gt.is_file() {
        let (dw, dh, mut values) = super::depth::read_pfm(&gt)?;
        if (dw, dh) != (w, h) {
            return Err(LfError::SizeMismatch {
                path: gt,
                expected_w: w,
                expected_h: h,
                found_w: dw,
                found_h: dh,
            });
        }
        // HCI's disparity is positive for near points, which move against the camera index:
        // x(u) = x(c) - d_hci (u - c). Our convention is x(u) = x(c) + d (u - c).
        for v in &mut values {
            *v = -*v;
        }
        Some(DepthMap::new(w, h, values, DepthKind::Disparity)?)
    } else {
        None
    };

    LightField::new(grid, w, h, projection, calibration, views, depth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::*;
    use crate::lightfield::ViewData;

    const CFG: &str = "\
[intrinsics]
focal_length_mm = 100.0
image_resolution_x_px = 8
image_resolution_y_px = 6
sensor_size_mm = 35.0
fstop = 300.0

[extrinsics]
num_cams_x = 3
num_cams_y = 3
baseline_mm = 60.0
focus_distance_m = 6.900000095367432
center_cam_x_m = -1.4951000213623047

[meta]
; a comment
scene = synthetic
authors = Someone, Someone Else
disp_min = -1.9
disp_max = 1.9
";

    /// The HCI toolkit's `depth2disp`, verbatim in meaning.
    fn hci_depth2disp(
        z: f64,
        baseline_mm: f64,
        focal_mm: f64,
        max_res: f64,
        focus: f64,
        sensor: f64,
    ) -> f64 {
        let f = (baseline_mm / 1000.0) * focal_mm * max_res;
        (f * focus / z - f) / focus / sensor
    }

    /// A 3x3 HCI folder of 8x6 views: a bright pixel that moves as the Blender add-on's camera
    /// model says for a point of HCI disparity `d_hci = 1` (one pixel per step, against the
    /// camera index), on a dark background of disparity 0.
    fn synthetic(t: &TempDir, with_cfg: bool, with_gt: bool) -> PathBuf {
        let dir = t.join("scene");
        std::fs::create_dir_all(&dir).unwrap();
        let (w, h) = (8usize, 6usize);
        for row in 0..3 {
            for col in 0..3 {
                let mut rgb = vec![0u8; w * h * 3];
                for (i, px) in rgb.chunks_exact_mut(3).enumerate() {
                    px[2] = (i % 251) as u8;
                    px[1] = (row * 3 + col) as u8;
                }
                let x = 4 - (col as i64 - 1);
                let y = 3 - (row as i64 - 1);
                let i = (y as usize * w + x as usize) * 3;
                rgb[i] = 255;
                write_png_rgb(
                    &dir.join(format!("input_Cam{:03}.png", row * 3 + col)),
                    w,
                    h,
                    &rgb,
                );
            }
        }
        if with_cfg {
            std::fs::write(dir.join(PARAMETERS_FILE), CFG).unwrap();
        }
        if with_gt {
            // Row 0 is the top: write the PFM by hand, bottom row first, value = 10 * y + x,
            // except the moving point at (4, 3) with d_hci = 1.
            let mut bytes = b"Pf\n8 6\n-1\n".to_vec();
            for y in (0..h).rev() {
                for x in 0..w {
                    let v: f32 = if (x, y) == (4, 3) {
                        1.0
                    } else {
                        (10 * y + x) as f32 + 100.0
                    };
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
            }
            std::fs::write(dir.join(GT_DISPARITY_FILE), bytes).unwrap();
        }
        dir
    }

    #[test]
    fn reads_views_parameters_and_flipped_negated_disparity() {
        let t = TempDir::new("hci");
        let dir = synthetic(&t, true, true);
        let lf = read_hci_dir(&dir).unwrap();
        assert_eq!(lf.grid(), AngularGrid::new(3, 3));
        assert_eq!((lf.width(), lf.height()), (8, 6));
        assert!(matches!(lf.views(), ViewData::U8(_)));
        // Layer v * 3 + u is input_Cam(row * 3 + col) with (u, v) = (col, row).
        for v in 0..3 {
            for u in 0..3 {
                let img = lf.view_image(u, v);
                assert_eq!(img.pixel(0, 0)[1], (v * 3 + u) as f32 / 255.0);
            }
        }
        let f = 100.0 / 35.0 * 8.0;
        assert_eq!(
            lf.projection(),
            &Projection::Perspective {
                focal_px: [f, f],
                principal_px: [4.0, 3.0]
            }
        );
        let (scale, offset) = match *lf.calibration() {
            Calibration::InverseDepth {
                scale_px_m,
                offset_px,
            } => (scale_px_m, offset_px),
            ref other => panic!("{other:?}"),
        };
        let focus = 6.900000095367432;
        assert!((scale + 0.06 * f).abs() < 1e-12);
        assert!((offset - 0.06 * f / focus).abs() < 1e-12);
        // Our disparity is minus HCI's, for every depth.
        for z in [0.5, 2.0, focus, 40.0] {
            let ours = offset + scale / z;
            let hci = hci_depth2disp(z, 60.0, 100.0, 8.0, focus, 35.0);
            assert!((ours + hci).abs() < 1e-9, "{z}: {ours} vs {hci}");
        }
        // The depth map: rows flipped (row 0 is the top) and values negated.
        let d = lf.depth().unwrap();
        assert_eq!(d.kind, DepthKind::Disparity);
        assert_eq!(d.get(0, 0), -100.0);
        assert_eq!(d.get(7, 0), -107.0);
        assert_eq!(d.get(0, 5), -150.0);
        assert_eq!(d.get(4, 3), -1.0);
        // The sign is right: the bright point at (4, 3) of the centre view moves by the depth
        // map's value per angular step, x(u) = x(c) + d (u - c), in both axes.
        let dv = d.get(4, 3) as f64;
        for v in 0..3 {
            for u in 0..3 {
                let img = lf.view_image(u, v);
                let x = (4.0 + dv * (u as f64 - 1.0)) as usize;
                let y = (3.0 + dv * (v as f64 - 1.0)) as usize;
                assert_eq!(img.pixel(x, y)[0], 1.0, "view ({u}, {v})");
            }
        }
        // And the slope for that value follows the motion: the refocused pixel reads view u at
        // x + shift(u), where the point is (shift(u) = d (u - c)).
        let s = lf.grid().slope_for_disparity(dv);
        for u in 0..3 {
            let (sh, _) = lf.grid().shift(u, 1, s);
            assert!((dv * (u as f64 - 1.0) - sh).abs() < 1e-12);
        }
        // A depth-map value converted with the calibration gives the same slope as the disparity.
        let z_of = |d: f64| scale / (d - offset);
        let z = z_of(dv);
        let via_depth = lf.slope_for_depth_value(z, DepthKind::Distance).unwrap();
        assert!((via_depth - s).abs() < 1e-9);
    }

    #[test]
    fn missing_parameters_give_planar_uncalibrated() {
        let t = TempDir::new("hci-nocfg");
        let dir = synthetic(&t, false, false);
        let lf = read_hci_dir(&dir).unwrap();
        assert_eq!(lf.grid(), AngularGrid::new(3, 3));
        assert_eq!(lf.projection(), &Projection::Planar);
        assert_eq!(lf.calibration(), &Calibration::Uncalibrated);
        assert!(lf.depth().is_none());
    }

    #[test]
    fn grid_must_be_square_or_configured() {
        let t = TempDir::new("hci-square");
        let dir = synthetic(&t, false, false);
        std::fs::remove_file(dir.join("input_Cam008.png")).unwrap();
        let e = read_hci_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }), "{e:?}");
        assert_msg(&e, "input_Cam");
        assert_msg(&e, "square");
        assert_msg(&e, "scene");
        // With num_cams 4 x 2 the 8 views form a grid.
        std::fs::write(
            dir.join(PARAMETERS_FILE),
            "[extrinsics]\nnum_cams_x = 4\nnum_cams_y = 2\n",
        )
        .unwrap();
        let lf = read_hci_dir(&dir).unwrap();
        assert_eq!(lf.grid(), AngularGrid::new(4, 2));
        // Too few cameras in the configuration for the files.
        std::fs::write(
            dir.join(PARAMETERS_FILE),
            "[extrinsics]\nnum_cams_x = 2\nnum_cams_y = 2\n",
        )
        .unwrap();
        let e = read_hci_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }), "{e:?}");
        assert_msg(&e, "parameters.cfg");
        assert_msg(&e, "num_cams_x");
    }

    #[test]
    fn missing_view_is_named() {
        let t = TempDir::new("hci-missing");
        let dir = synthetic(&t, true, false);
        std::fs::remove_file(dir.join("input_Cam004.png")).unwrap();
        let e = read_hci_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::MissingView { .. }), "{e:?}");
        assert_msg(&e, "input_Cam004.png");
    }

    #[test]
    fn mismatched_view_and_disparity_sizes_are_named() {
        let t = TempDir::new("hci-size");
        let dir = synthetic(&t, true, true);
        write_png_rgb(&dir.join("input_Cam007.png"), 4, 6, &[0; 72]);
        let e = read_hci_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::SizeMismatch { .. }), "{e:?}");
        assert_msg(&e, "input_Cam007.png");
        // The first view the odd one out: it is named, with the size the others have.
        let dir = synthetic(&t, true, true);
        write_png_rgb(&dir.join("input_Cam000.png"), 4, 6, &[0; 72]);
        let e = read_hci_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::SizeMismatch { .. }), "{e:?}");
        assert_msg(&e, "input_Cam000.png: image is 4x6 pixels, expected 8x6");

        let dir = synthetic(&t, true, false);
        let mut bytes = b"Pf\n2 2\n-1\n".to_vec();
        bytes.extend_from_slice(&[0u8; 16]);
        std::fs::write(dir.join(GT_DISPARITY_FILE), bytes).unwrap();
        let e = read_hci_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::SizeMismatch { .. }), "{e:?}");
        assert_msg(&e, GT_DISPARITY_FILE);
    }

    #[test]
    fn bad_parameters_name_the_key() {
        let t = TempDir::new("hci-badcfg");
        let dir = synthetic(&t, false, false);
        for (cfg, field) in [
            (
                "[intrinsics]\nfocal_length_mm = wide\n",
                "intrinsics.focal_length_mm",
            ),
            (
                "[intrinsics]\nsensor_size_mm = -35\n",
                "intrinsics.sensor_size_mm",
            ),
            (
                "[extrinsics]\nnum_cams_x = 3.5\nnum_cams_y = 3\n",
                "extrinsics.num_cams_x",
            ),
            ("[extrinsics]\nnum_cams_x = 3\n", "extrinsics.num_cams_y"),
            // Absurd but finite values (an infinite calibration otherwise).
            (
                "[intrinsics]\nfocal_length_mm = 1e308\nsensor_size_mm = 35\n",
                "intrinsics.focal_length_mm",
            ),
            (
                "[intrinsics]\nfocal_length_mm = 100\nsensor_size_mm = 1e-320\n",
                "intrinsics.sensor_size_mm",
            ),
            // A misspelt partner key is missing, not silently ignored.
            (
                "[intrinsics]\nfocal_length_mm = 100\nsensor_size = 35\n",
                "intrinsics.sensor_size_mm",
            ),
            (
                "[intrinsic]\nfocal_length_mm = 100\nsensor_size_mm = 35\n\
                 [extrinsics]\nbaseline_mm = 60\nfocus_distance_m = 7\n",
                "intrinsics.focal_length_mm",
            ),
            (
                "[intrinsics]\nfocal_length_mm = 100\nsensor_size_mm = 35\n\
                 [extrinsics]\nbaseline_mm = 60\nfocus_distance = 7\n",
                "extrinsics.focus_distance_m",
            ),
            ("[intrinsics\n", "line 1"),
            ("[meta]\njust some words\n", "line 2"),
            // 2^64 cameras is named as written, not as a clamped count.
            (
                "[extrinsics]\nnum_cams_x = 18446744073709551616\nnum_cams_y = 3\n",
                "found 18446744073709551616",
            ),
        ] {
            std::fs::write(dir.join(PARAMETERS_FILE), cfg).unwrap();
            let e = read_hci_dir(&dir).unwrap_err();
            assert!(matches!(e, LfError::Field { .. }), "{cfg}: {e:?}");
            assert_msg(&e, "parameters.cfg");
            assert_msg(&e, field);
        }
    }

    /// The benchmark's keys, used or not, are known; anything else is reported (the reader
    /// warns about each), with its line.
    #[test]
    fn unknown_keys_are_found_with_their_line() {
        let ini = Ini::parse(Path::new("p.cfg"), CFG).unwrap();
        assert_eq!(ini.unknown(KNOWN_KEYS), vec![]);
        let text = format!("{CFG}\n[extrinsics]\nbaseline = 4\n[intrinsic]\nfstop = 2\n");
        let ini = Ini::parse(Path::new("p.cfg"), &text).unwrap();
        let unknown = ini.unknown(KNOWN_KEYS);
        let names: Vec<&str> = unknown.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(names, ["extrinsics.baseline", "intrinsic.fstop"]);
        let lines = CFG.lines().count();
        assert_eq!(unknown[0].1, lines + 3);
    }

    #[test]
    fn ini_parser_is_tolerant() {
        let ini = Ini::parse(
            Path::new("p.cfg"),
            "top = 1\n[ Intrinsics ]\n  Focal_Length_MM : 50\n# c\n\n[meta]\nurl = http://x\n",
        )
        .unwrap();
        assert_eq!(ini.get("", "top"), Some("1"));
        assert_eq!(
            ini.number("intrinsics", "focal_length_mm").unwrap(),
            Some(50.0)
        );
        assert_eq!(ini.get("meta", "url"), Some("http://x"));
        assert_eq!(ini.number("meta", "nothing").unwrap(), None);
    }

    #[test]
    fn view_names_parse() {
        assert_eq!(view_index("input_Cam000.png"), Some(0));
        assert_eq!(view_index("input_Cam080.png"), Some(80));
        assert_eq!(view_index("input_Cam1234.png"), Some(1234));
        assert_eq!(view_index("input_Cam.png"), None);
        assert_eq!(view_index("input_Cam01a.png"), None);
        assert_eq!(view_index("gt_disp_lowres.pfm"), None);
    }
}
