//! Errors of the light-field core.
//!
//! One enum for every failure of reading, writing or validating data. Each message names the file
//! (when there is one), the field or element at fault and what was expected, so that a user can fix
//! the input without reading the code.

use std::path::{Path, PathBuf};

/// `PATH: ` before a message, or nothing when there is no file (an empty path: the value came
/// from an argument or was computed).
struct At<'a>(&'a Path);

impl std::fmt::Display for At<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.as_os_str().is_empty() {
            Ok(())
        } else {
            write!(f, "{}: ", self.0.display())
        }
    }
}

/// A number as messages show it: plainly when it is ordinary (`0.25`, `1650`), in scientific
/// notation when it is tiny or huge (`2.7e-299`, not 300 digits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let x = self.0;
        if !x.is_finite() || x == 0.0 || (1e-4..1e12).contains(&x.abs()) {
            write!(f, "{x}")
        } else {
            write!(f, "{x:e}")
        }
    }
}

/// Result alias of the core.
pub type Result<T, E = LfError> = std::result::Result<T, E>;

/// Every error the light-field core reports.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LfError {
    /// An operating-system I/O error on a file or folder.
    #[error("{}{source}", At(.path))]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An image or depth file that could not be decoded.
    #[error("{}cannot decode: {reason}", At(.path))]
    Decode {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        reason: String,
    },
    /// A field of a manifest, header or configuration file that is missing or has a wrong value.
    #[error("{}field `{field}`: expected {expected}", At(.path))]
    Field {
        /// The file.
        path: PathBuf,
        /// The field (dotted path in JSON, `section.key` in INI files).
        field: String,
        /// What a valid value looks like (and what was found, where useful).
        expected: String,
    },
    /// A sub-aperture view that a layout requires but that is not there.
    #[error("{}missing view {view}", At(.path))]
    MissingView {
        /// The folder or file that should contain it.
        path: PathBuf,
        /// Which view (file name or `(u, v)` index).
        view: String,
    },
    /// An image whose size differs from the rest of the light field.
    #[error("{}image is {found_w}x{found_h} pixels, expected {expected_w}x{expected_h}", At(.path))]
    SizeMismatch {
        /// The file.
        path: PathBuf,
        /// Expected width in pixels.
        expected_w: usize,
        /// Expected height in pixels.
        expected_h: usize,
        /// Found width in pixels.
        found_w: usize,
        /// Found height in pixels.
        found_h: usize,
    },
    /// A file shorter than its header says.
    #[error("{}truncated: expected {expected} bytes, found {found}", At(.path))]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Expected length in bytes.
        expected: u64,
        /// Actual length in bytes.
        found: u64,
    },
    /// Dimensions beyond what the core accepts (guards against corrupt headers and absurd sizes).
    #[error("{}{what} = {value} exceeds the limit of {limit}", At(.path))]
    TooLarge {
        /// The file (empty when the value comes from an argument).
        path: PathBuf,
        /// The quantity.
        what: String,
        /// The value found.
        value: u64,
        /// The largest accepted value.
        limit: u64,
    },
    /// An invalid argument or state that is not tied to a file.
    #[error("{0}")]
    Invalid(String),
    /// A refocus request that cannot be served.
    #[error(transparent)]
    Refocus(#[from] RefocusError),
    /// View selection that cannot run on its inputs.
    #[error(transparent)]
    Selection(#[from] SelectionError),
    /// View synthesis (or its depth of field or synthetic aperture) that cannot run on its
    /// inputs.
    #[error(transparent)]
    Synthesis(#[from] SynthError),
}

/// Why view synthesis, its depth of field or its synthetic aperture cannot run on its inputs:
/// each names the view, camera or setting, and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SynthError {
    /// No reference view was given.
    #[error("view synthesis needs at least one reference view")]
    NoViews,
    /// A view's colour image whose size is not its camera's `Resolution`.
    #[error(
        "view `{view}`: the colour image is {found_w}x{found_h} pixels, but its camera's \
         `Resolution` is {width}x{height}"
    )]
    ColourSize {
        /// The view's camera name.
        view: String,
        /// The image's width in pixels.
        found_w: usize,
        /// The image's height in pixels.
        found_h: usize,
        /// The camera's width in pixels.
        width: usize,
        /// The camera's height in pixels.
        height: usize,
    },
    /// A view's depth map whose sample count is not its camera's `Resolution`.
    #[error(
        "view `{view}`: the depth map has {found} samples, but its camera's `Resolution` \
         {width}x{height} needs {}", .width * .height
    )]
    DepthSize {
        /// The view's camera name.
        view: String,
        /// Depth samples found.
        found: usize,
        /// The camera's width in pixels.
        width: usize,
        /// The camera's height in pixels.
        height: usize,
    },
    /// A camera's `Depth_range` that is not `0 < near < far`.
    #[error("camera `{camera}`: `Depth_range` must be 0 < near < far, got [{near}, {far}]")]
    DepthRange {
        /// The camera.
        camera: String,
        /// The near depth found, metres.
        near: f64,
        /// The far depth found, metres.
        far: f64,
    },
    /// A setting out of its range.
    #[error("{what}: {field} must be {expected}, got {found}")]
    Setting {
        /// What the setting belongs to (`depth of field`, `synthetic aperture`, RVS's
        /// `BlendingFactor` of the synthesizer).
        what: &'static str,
        /// The setting.
        field: &'static str,
        /// Its valid range.
        expected: String,
        /// The value given.
        found: String,
    },
    /// An image (and depth map) to blur whose size is not its camera's.
    #[error(
        "depth of field: the image is {found_w}x{found_h} with {found_depth} depth samples, \
         camera `{camera}` is {width}x{height}"
    )]
    ImageSize {
        /// The camera.
        camera: String,
        /// The image's width in pixels.
        found_w: usize,
        /// The image's height in pixels.
        found_h: usize,
        /// Depth samples found.
        found_depth: usize,
        /// The camera's width in pixels.
        width: usize,
        /// The camera's height in pixels.
        height: usize,
    },
    /// A synthetic aperture on an equirectangular camera: its views are offset on a plane.
    #[error(
        "synthetic aperture: camera `{camera}` is equirectangular; the aperture's views are \
         offset on a plane, so they need a perspective camera"
    )]
    ApertureProjection {
        /// The camera.
        camera: String,
    },
    /// A synthetic aperture given other than one image of the camera's size per view.
    #[error(
        "synthetic aperture: {needed} images of {width}x{height} are needed for camera `{camera}`"
    )]
    ApertureImages {
        /// The camera.
        camera: String,
        /// Images needed (the aperture's views).
        needed: usize,
        /// The camera's width in pixels.
        width: usize,
        /// The camera's height in pixels.
        height: usize,
    },
    /// A synthetic aperture refocused on a light field without a metric calibration.
    #[error("synthetic aperture: the light field has no calibration")]
    Uncalibrated,
}

/// Why view selection cannot run on its inputs (the dataset, the ratio, the offline shards).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SelectionError {
    /// A mask down-sampling ratio the selector does not take.
    #[error("mask down-sampling d must be one of {allowed:?}, got {d}")]
    Ratio {
        /// The ratio given.
        d: usize,
        /// The ratios accepted.
        allowed: Vec<usize>,
    },
    /// A dataset folder without any usable source view.
    #[error("{}: no source view has both its texture and depth file", .dir.display())]
    NoSourceViews {
        /// The folder.
        dir: PathBuf,
    },
    /// A depth map whose size is not its camera's.
    #[error("depth map of camera {camera} has {found} values, its resolution needs {expected}")]
    DepthSize {
        /// The camera.
        camera: String,
        /// Values found.
        found: usize,
        /// Width times height.
        expected: usize,
    },
    /// A shard index outside its count.
    #[error("shard {shard} of {shards}: expected 0 <= shard < shards")]
    Shard {
        /// The shard.
        shard: usize,
        /// The number of shards.
        shards: usize,
    },
    /// An offline table's viewpoint whose selection chose no view (every mask empty there).
    #[error("offline viewpoint {viewpoint}: the selection chose no view")]
    EmptySet {
        /// The grid viewpoint index.
        viewpoint: usize,
    },
    /// Offline shards that cannot be joined.
    #[error("cannot merge the shards: {0}")]
    Merge(String),
}

/// Why a refocus request cannot be served (the gaze is elsewhere, or there is nothing to focus
/// on there): the callers that skip such requests tell these from real failures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RefocusError {
    /// The gaze direction falls outside the image.
    #[error("gaze direction ({x:.4}, {y:.4}, {z:.4}) is outside the panorama")]
    GazeOutside {
        /// Direction `x` (Bevy frame).
        x: f64,
        /// Direction `y`.
        y: f64,
        /// Direction `z`.
        z: f64,
    },
    /// A gaze pixel outside the image.
    #[error("gaze pixel ({x}, {y}) is outside the {width}x{height} image")]
    PixelOutside {
        /// Column (continuous).
        x: f64,
        /// Row (continuous).
        y: f64,
        /// Image width in pixels.
        width: usize,
        /// Image height in pixels.
        height: usize,
    },
    /// No valid depth in the neighbourhood of the gaze pixel.
    #[error("no valid depth around gaze pixel ({x}, {y})")]
    NoDepth {
        /// Column.
        x: usize,
        /// Row.
        y: usize,
    },
    /// A requested normalised depth that is not a number.
    #[error("normalised depth must be finite, got {0}")]
    NonFiniteDepth(f64),
}

impl LfError {
    /// An [`LfError::Io`] for `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// An [`LfError::Field`] for `path`.
    pub fn field(
        path: impl AsRef<Path>,
        field: impl Into<String>,
        expected: impl Into<String>,
    ) -> Self {
        Self::Field {
            path: path.as_ref().to_path_buf(),
            field: field.into(),
            expected: expected.into(),
        }
    }

    /// An [`LfError::Decode`] for `path`.
    pub fn decode(path: impl AsRef<Path>, reason: impl std::fmt::Display) -> Self {
        Self::Decode {
            path: path.as_ref().to_path_buf(),
            reason: reason.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_messages_stay_short() {
        assert_eq!(Num(0.25).to_string(), "0.25");
        assert_eq!(Num(1650.0).to_string(), "1650");
        assert_eq!(Num(-0.0).to_string(), "-0");
        assert_eq!(Num(1e308).to_string(), "1e308");
        assert_eq!(Num(-2.5e-299).to_string(), "-2.5e-299");
        assert_eq!(Num(f64::NAN).to_string(), "NaN");
    }

    #[test]
    fn errors_without_a_file_do_not_start_with_a_colon() {
        let e = LfError::TooLarge {
            path: PathBuf::new(),
            what: "grid.u".into(),
            value: 100,
            limit: 64,
        };
        assert_eq!(e.to_string(), "grid.u = 100 exceeds the limit of 64");
        let e = LfError::field(Path::new("a.json"), "k", "a number");
        assert_eq!(e.to_string(), "a.json: field `k`: expected a number");
    }
}
