//! The light-field data model: U x V sub-aperture views, their projection, calibration and depth.
//!
//! A light field `L(u, v, s, t)` (thesis Eq. 2.2) is stored as `U x V` sub-aperture images of
//! `W x H` RGB pixels. The angular index `u` runs over columns (left to right, `0..U`) and `v` over
//! rows (top to bottom, `0..V`); view `(u, v)` is layer `v * U + u`. Each view is `H` rows of `W`
//! interleaved RGB pixels. Samples are 8-bit or 32-bit float.
//!
//! The [`Calibration`] says how scene depth maps to the per-step disparity of the views, and so to
//! the refocus slope of Eq. 2.4 (see [`AngularGrid::slope_for_disparity`]).

use crate::error::{LfError, Result};
use crate::image::RgbImage;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Arc;

/// Largest accepted image side, in pixels.
pub const MAX_SIDE: usize = 1 << 16;
/// Largest accepted number of views per axis.
pub const MAX_GRID: usize = 64;
/// Largest accepted total sample payload, in bytes (48 GiB).
pub const MAX_BYTES: u64 = 48 << 30;

/// The angular resolution: `u` views per row (horizontal), `v` rows of views (vertical).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AngularGrid {
    /// Number of views along the horizontal angular axis (U).
    pub u: usize,
    /// Number of views along the vertical angular axis (V).
    pub v: usize,
}

impl AngularGrid {
    /// A `u x v` grid.
    pub const fn new(u: usize, v: usize) -> Self {
        Self { u, v }
    }

    /// Number of views.
    pub const fn len(&self) -> usize {
        self.u * self.v
    }

    /// Whether the grid has no views.
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Layer index of view `(u, v)`.
    pub const fn index(&self, u: usize, v: usize) -> usize {
        v * self.u + u
    }

    /// The pixel shift of view `(u, v)` for refocus slope `s`, exactly Eq. 2.4:
    /// `u_shift = U s (u / (U - 1) - 1/2)`, `v_shift = V s (v / (V - 1) - 1/2)` (pixels).
    ///
    /// This is LFToolbox's `LFFiltShiftSum` `Slope` exactly: the toolbox resamples each view at
    /// `interpn(view, vv + VOffset, uu + UOffset)`, so the refocused image at `x` reads the view at
    /// `x + shift`. A single-view axis has no shift.
    pub fn shift(&self, u: usize, v: usize, slope: f64) -> (f64, f64) {
        let axis = |n: usize, i: usize| {
            if n <= 1 {
                0.0
            } else {
                n as f64 * slope * (i as f64 / (n - 1) as f64 - 0.5)
            }
        };
        (axis(self.u, u), axis(self.v, v))
    }

    /// The slope that focuses a point whose image moves by `disparity` pixels per angular step
    /// (`x(u) = x(centre) + disparity * (u - (U - 1) / 2)`): `s = disparity (U - 1) / U`, so that
    /// the view at `x + shift(u)` shows the point for every `u`.
    ///
    /// Eq. 2.4 shifts by `s U / (U - 1)` per step horizontally and `s V / (V - 1)` vertically, so
    /// for `U != V` one slope cannot align both axes; the horizontal axis sets the slope (it is the
    /// axis of a panorama's dominant parallax).
    pub fn slope_for_disparity(&self, disparity: f64) -> f64 {
        let n = self.u.max(2) as f64;
        disparity * (n - 1.0) / n
    }

    /// Inverse of [`Self::slope_for_disparity`].
    pub fn disparity_for_slope(&self, slope: f64) -> f64 {
        let n = self.u.max(2) as f64;
        slope * n / (n - 1.0)
    }
}

/// How pixels map to directions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Projection {
    /// A pinhole camera. Pixel `(x, y)` (its centre is at `x + 0.5, y + 0.5`) looks along
    /// `((x + 0.5 - cx) / fx, -(y + 0.5 - cy) / fy, -1)` in camera space (Bevy's axes: x right,
    /// y up, looking along -z). Depth is the forward distance along -z.
    Perspective {
        /// Focal lengths `[fx, fy]` in pixels.
        focal_px: [f64; 2],
        /// Principal point `[cx, cy]` in pixels.
        principal_px: [f64; 2],
    },
    /// A planar light field whose intrinsics are unknown (e.g. a decoded Lytro capture).
    Planar,
    /// An equirectangular panorama covering the given longitude and latitude ranges (degrees);
    /// see [`crate::panorama`] for the direction convention. Full panoramas are `[-180, 180] x [-90, 90]`.
    Equirect {
        /// Longitude range `[min, max]` in degrees, left edge to right edge.
        hor_range_deg: [f64; 2],
        /// Latitude range `[min, max]` in degrees, bottom edge to top edge.
        ver_range_deg: [f64; 2],
    },
}

impl Projection {
    /// A full 360 x 180 degree equirectangular panorama.
    pub const fn full_equirect() -> Self {
        Self::Equirect {
            hor_range_deg: [-180.0, 180.0],
            ver_range_deg: [-90.0, 90.0],
        }
    }

    /// Whether refocusing wraps horizontally (a full 360 degree panorama) instead of clamping.
    pub fn wraps_horizontally(&self) -> bool {
        matches!(self, Self::Equirect { hor_range_deg, .. }
            if ((hor_range_deg[1] - hor_range_deg[0]).abs() - 360.0).abs() < 1e-9)
    }

    /// Whether this is an equirectangular projection.
    pub fn is_equirect(&self) -> bool {
        matches!(self, Self::Equirect { .. })
    }
}

/// How scene depth relates to the disparity between neighbouring views, and so to the slope.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Calibration {
    /// Unknown: refocus by slope only, or from a depth map given as disparity.
    #[default]
    Uncalibrated,
    /// Per-step disparity `d(Z) = offset_px + scale_px_m / Z` pixels, `Z` in metres (radial
    /// distance for panoramas, forward depth for planar views). For a pinhole array with focal
    /// length `f` pixels and baseline `b` metres whose view index grows with the camera's `+x`,
    /// `scale_px_m = -f b` (nearer points move further left in views further right); for a
    /// panorama with tangential offsets `b`, `scale_px_m = -b W / (2 pi)`.
    InverseDepth {
        /// Disparity times distance, in pixel-metres per angular step.
        scale_px_m: f64,
        /// Disparity of points at infinity, in pixels per angular step.
        offset_px: f64,
    },
    /// The thesis's Eq. 2.3 for a micro-lens camera: epipolar slope `s_Z = Z / (Z - f)`, used
    /// directly as the Eq. 2.4 slope.
    EpipolarSlope {
        /// Focal length `f` in the units of the depth map.
        focal_length: f64,
    },
}

impl Calibration {
    /// The Eq. 2.4 slope that focuses at distance `z`, if the calibration knows it.
    pub fn slope_for_depth(&self, grid: AngularGrid, z: f64) -> Option<f64> {
        match *self {
            Self::Uncalibrated => None,
            Self::InverseDepth {
                scale_px_m,
                offset_px,
            } => Some(grid.slope_for_disparity(offset_px + scale_px_m / z)),
            Self::EpipolarSlope { focal_length } => Some(z / (z - focal_length)),
        }
    }

    /// The distance focused by slope `s` (inverse of [`Self::slope_for_depth`]).
    pub fn depth_for_slope(&self, grid: AngularGrid, s: f64) -> Option<f64> {
        match *self {
            Self::Uncalibrated => None,
            Self::InverseDepth {
                scale_px_m,
                offset_px,
            } => Some(scale_px_m / (grid.disparity_for_slope(s) - offset_px)),
            Self::EpipolarSlope { focal_length } => Some(s * focal_length / (s - 1.0)),
        }
    }
}

/// What the values of a [`DepthMap`] measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DepthKind {
    /// Distance in metres: radial for equirectangular maps, forward (z) for perspective ones.
    #[default]
    Distance,
    /// Disparity in pixels per angular step (e.g. the HCI benchmark's `gt_disp_lowres.pfm`).
    Disparity,
}

/// A per-pixel depth map of the light field's centre view.
///
/// Non-finite values (and non-positive distances) are invalid pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMap {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major values, `width * height`.
    pub values: Vec<f32>,
    /// What the values mean.
    pub kind: DepthKind,
}

impl DepthMap {
    /// Wraps values; fails when the length is not `width * height`.
    pub fn new(width: usize, height: usize, values: Vec<f32>, kind: DepthKind) -> Result<Self> {
        if values.len() != width * height {
            return Err(LfError::Invalid(format!(
                "depth map {width}x{height} needs {} values, got {}",
                width * height,
                values.len()
            )));
        }
        Ok(Self {
            width,
            height,
            values,
            kind,
        })
    }

    /// The value at `(x, y)`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> f32 {
        self.values[y * self.width + x]
    }

    /// Whether a value is a usable measurement.
    #[inline]
    pub fn is_valid(&self, value: f32) -> bool {
        value.is_finite() && (self.kind == DepthKind::Disparity || value > 0.0)
    }
}

/// Backing storage of samples: owned, or a read-only memory map of a packed file.
#[derive(Clone, Debug)]
pub enum Store<T: bytemuck::Pod> {
    /// Samples in memory.
    Owned(Arc<Vec<T>>),
    /// Samples in a memory-mapped file, `len` elements from byte `offset` (aligned for `T`).
    Mapped {
        /// The map.
        map: Arc<memmap2::Mmap>,
        /// Byte offset of the first sample.
        offset: usize,
        /// Number of samples.
        len: usize,
    },
}

impl<T: bytemuck::Pod> Store<T> {
    /// The samples.
    #[inline]
    pub fn as_slice(&self) -> &[T] {
        match self {
            Self::Owned(v) => v,
            Self::Mapped { map, offset, len } => {
                let bytes = &map[*offset..*offset + len * std::mem::size_of::<T>()];
                bytemuck::cast_slice(bytes)
            }
        }
    }
}

impl<T: bytemuck::Pod> From<Vec<T>> for Store<T> {
    fn from(v: Vec<T>) -> Self {
        Self::Owned(Arc::new(v))
    }
}

/// The sub-aperture samples of every view, layer-major.
#[derive(Clone, Debug)]
pub enum ViewData {
    /// 8-bit samples (`0..=255` is `0..=1`).
    U8(Store<u8>),
    /// 32-bit float samples.
    F32(Store<f32>),
}

impl ViewData {
    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            Self::U8(s) => s.as_slice().len(),
            Self::F32(s) => s.as_slice().len(),
        }
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes per sample.
    pub fn sample_bytes(&self) -> usize {
        match self {
            Self::U8(_) => 1,
            Self::F32(_) => 4,
        }
    }
}

/// A light field: `U x V` RGB sub-aperture views with projection, calibration and optional depth.
#[derive(Clone, Debug)]
pub struct LightField {
    grid: AngularGrid,
    width: usize,
    height: usize,
    projection: Projection,
    calibration: Calibration,
    views: ViewData,
    depth: Option<DepthMap>,
}

impl LightField {
    /// Builds a light field, checking every size against the others.
    pub fn new(
        grid: AngularGrid,
        width: usize,
        height: usize,
        projection: Projection,
        calibration: Calibration,
        views: ViewData,
        depth: Option<DepthMap>,
    ) -> Result<Self> {
        check_dimensions(std::path::Path::new(""), grid, width, height)?;
        let expected = grid.len() * width * height * 3;
        if views.len() != expected {
            return Err(LfError::Invalid(format!(
                "{}x{} views of {width}x{height} RGB need {expected} samples, got {}",
                grid.u,
                grid.v,
                views.len()
            )));
        }
        if let Some(d) = &depth
            && (d.width, d.height) != (width, height)
        {
            return Err(LfError::Invalid(format!(
                "depth map is {}x{}, views are {width}x{height}",
                d.width, d.height
            )));
        }
        Ok(Self {
            grid,
            width,
            height,
            projection,
            calibration,
            views,
            depth,
        })
    }

    /// The angular grid.
    pub fn grid(&self) -> AngularGrid {
        self.grid
    }
    /// View width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// View height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// The projection of every view.
    pub fn projection(&self) -> &Projection {
        &self.projection
    }
    /// The depth-to-slope calibration.
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }
    /// All samples.
    pub fn views(&self) -> &ViewData {
        &self.views
    }
    /// The centre view's depth map, if any.
    pub fn depth(&self) -> Option<&DepthMap> {
        self.depth.as_ref()
    }
    /// Replaces the depth map (must match the view size).
    pub fn set_depth(&mut self, depth: Option<DepthMap>) -> Result<()> {
        if let Some(d) = &depth
            && (d.width, d.height) != (self.width, self.height)
        {
            return Err(LfError::Invalid(format!(
                "depth map is {}x{}, views are {}x{}",
                d.width, d.height, self.width, self.height
            )));
        }
        self.depth = depth;
        Ok(())
    }
    /// Replaces the calibration.
    pub fn set_calibration(&mut self, calibration: Calibration) {
        self.calibration = calibration;
    }

    /// Samples per view (`W * H * 3`).
    pub fn samples_per_view(&self) -> usize {
        self.width * self.height * 3
    }

    /// View `(u, v)` as a float image.
    pub fn view_image(&self, u: usize, v: usize) -> RgbImage {
        let n = self.samples_per_view();
        let start = self.grid.index(u, v) * n;
        let data = match &self.views {
            ViewData::U8(s) => s.as_slice()[start..start + n]
                .iter()
                .map(|&b| b as f32 / 255.0)
                .collect(),
            ViewData::F32(s) => s.as_slice()[start..start + n].to_vec(),
        };
        RgbImage {
            width: self.width,
            height: self.height,
            data,
        }
    }

    /// The centre view (for even grids, the view just left/above the centre).
    pub fn centre_view(&self) -> RgbImage {
        self.view_image((self.grid.u - 1) / 2, (self.grid.v - 1) / 2)
    }

    /// The Eq. 2.4 slope that focuses on a depth-map value, if the calibration allows it.
    pub fn slope_for_depth_value(&self, value: f64, kind: DepthKind) -> Option<f64> {
        match kind {
            DepthKind::Disparity => Some(self.grid.slope_for_disparity(value)),
            DepthKind::Distance => self.calibration.slope_for_depth(self.grid, value),
        }
    }

    /// Builds an 8-bit light field from a function giving each view's interleaved RGB bytes.
    pub fn from_u8_views(
        grid: AngularGrid,
        width: usize,
        height: usize,
        projection: Projection,
        calibration: Calibration,
        mut view: impl FnMut(usize, usize) -> Vec<u8>,
    ) -> Result<Self> {
        check_dimensions(std::path::Path::new(""), grid, width, height)?;
        let n = width * height * 3;
        let mut data = Vec::with_capacity(grid.len() * n);
        for v in 0..grid.v {
            for u in 0..grid.u {
                let bytes = view(u, v);
                if bytes.len() != n {
                    return Err(LfError::Invalid(format!(
                        "view ({u}, {v}) has {} samples, expected {n}",
                        bytes.len()
                    )));
                }
                data.extend_from_slice(&bytes);
            }
        }
        Self::new(
            grid,
            width,
            height,
            projection,
            calibration,
            ViewData::U8(data.into()),
            None,
        )
    }
}

/// Rejects empty or absurd light-field dimensions before anything is allocated.
pub fn check_dimensions(
    path: &std::path::Path,
    grid: AngularGrid,
    width: usize,
    height: usize,
) -> Result<()> {
    let too_large = |what: &str, value: u64, limit: u64| LfError::TooLarge {
        path: path.to_path_buf(),
        what: what.into(),
        value,
        limit,
    };
    if grid.u == 0 || grid.v == 0 || width == 0 || height == 0 {
        return Err(LfError::field(
            path,
            "grid/size",
            format!(
                "non-zero grid and size, got grid {}x{} and size {width}x{height}",
                grid.u, grid.v
            ),
        ));
    }
    for (what, value, limit) in [
        ("grid.u", grid.u, MAX_GRID),
        ("grid.v", grid.v, MAX_GRID),
        ("width", width, MAX_SIDE),
        ("height", height, MAX_SIDE),
    ] {
        if value > limit {
            return Err(too_large(what, value as u64, limit as u64));
        }
    }
    check_payload(path, grid, width, height, 1)
}

/// Rejects a light field whose samples of `sample_bytes` bytes each would exceed [`MAX_BYTES`]
/// (after [`check_dimensions`] has bounded every factor, so the product cannot overflow).
pub fn check_payload(
    path: &std::path::Path,
    grid: AngularGrid,
    width: usize,
    height: usize,
    sample_bytes: usize,
) -> Result<()> {
    let bytes = (grid.len() as u64)
        .saturating_mul(width as u64)
        .saturating_mul(height as u64)
        .saturating_mul(3 * sample_bytes as u64);
    if bytes > MAX_BYTES {
        return Err(LfError::TooLarge {
            path: path.to_path_buf(),
            what: format!(
                "the sample bytes of {}x{} views of {width}x{height} RGB at {sample_bytes} byte(s) \
                 per sample ({})",
                grid.u,
                grid.v,
                crate::memory::format_bytes(bytes)
            ),
            value: bytes,
            limit: MAX_BYTES,
        });
    }
    Ok(())
}

/// Largest accepted focal length or principal-point coordinate, in pixels.
pub const MAX_FOCAL_PX: f64 = 1e8;
/// Largest accepted magnitude of a calibration number (`scale_px_m`, `offset_px`,
/// `focal_length`).
pub const MAX_CALIBRATION: f64 = 1e9;

/// Rejects a projection or calibration read from `path` (a manifest or packed header; used by the readers in `crate::io`) that no
/// renderer can use, as a [`LfError::Field`] naming the field (`projection.hor_range_deg`,
/// `calibration.focal_length`, ...):
///
/// - every number must be finite and below its plausible magnitude ([`MAX_FOCAL_PX`],
///   [`MAX_CALIBRATION`]): absurd values make every slope infinite;
/// - [`Projection::Perspective`]: both focal lengths positive;
/// - [`Projection::Equirect`]: each range `[min, max]` with `min < max` (not reversed, not empty),
///   both ends in `[-360, 360]`, at most 360 degrees wide horizontally and 180 vertically;
/// - [`Calibration::EpipolarSlope`]: a non-zero focal length (the slope `Z / (Z - f)` is 1 for
///   every depth when `f = 0`).
pub(crate) fn check_projection_and_calibration(
    path: &Path,
    projection: &Projection,
    calibration: &Calibration,
) -> Result<()> {
    let bad = |field: &str, expected: String| Err(LfError::field(path, field, expected));
    let all_finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    match projection {
        Projection::Planar => {}
        Projection::Perspective {
            focal_px,
            principal_px,
        } => {
            if !(all_finite(focal_px) && focal_px.iter().all(|&f| f > 0.0 && f <= MAX_FOCAL_PX)) {
                return bad(
                    "projection.focal_px",
                    format!(
                        "two positive focal lengths of at most {MAX_FOCAL_PX:e} pixels, found \
                         {focal_px:?}"
                    ),
                );
            }
            if !(all_finite(principal_px) && principal_px.iter().all(|c| c.abs() <= MAX_FOCAL_PX)) {
                return bad(
                    "projection.principal_px",
                    format!(
                        "two pixel coordinates of magnitude at most {MAX_FOCAL_PX:e}, found \
                         {principal_px:?}"
                    ),
                );
            }
        }
        Projection::Equirect {
            hor_range_deg,
            ver_range_deg,
        } => {
            for (field, range, widest) in [
                ("projection.hor_range_deg", hor_range_deg, 360.0),
                ("projection.ver_range_deg", ver_range_deg, 180.0),
            ] {
                let [lo, hi] = *range;
                let ok = all_finite(range)
                    && lo < hi
                    && (-360.0..=360.0).contains(&lo)
                    && (-360.0..=360.0).contains(&hi)
                    && hi - lo <= widest;
                if !ok {
                    return bad(
                        field,
                        format!(
                            "[min, max] in degrees with min < max, both in [-360, 360] and at \
                             most {widest} degrees apart, found {range:?}"
                        ),
                    );
                }
            }
        }
    }
    match *calibration {
        Calibration::Uncalibrated => {}
        Calibration::InverseDepth {
            scale_px_m,
            offset_px,
        } => {
            for (field, value) in [
                ("calibration.scale_px_m", scale_px_m),
                ("calibration.offset_px", offset_px),
            ] {
                if !(value.is_finite() && value.abs() <= MAX_CALIBRATION) {
                    return bad(
                        field,
                        format!(
                            "a number of magnitude at most {MAX_CALIBRATION:e}, found {}",
                            crate::error::Num(value)
                        ),
                    );
                }
            }
        }
        Calibration::EpipolarSlope { focal_length } => {
            if !(focal_length.is_finite()
                && focal_length != 0.0
                && focal_length.abs() <= MAX_CALIBRATION)
            {
                return bad(
                    "calibration.focal_length",
                    format!(
                        "a non-zero focal length of magnitude at most {MAX_CALIBRATION:e}, found \
                         {}",
                        crate::error::Num(focal_length)
                    ),
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_matches_eq_2_4() {
        let g = AngularGrid::new(7, 7);
        let s = 0.5;
        // u = 0: 7 * 0.5 * (0 - 0.5) = -1.75; centre: 0; u = 6: +1.75.
        assert_eq!(g.shift(0, 3, s), (-1.75, 0.0));
        assert_eq!(g.shift(3, 3, s), (0.0, 0.0));
        assert_eq!(g.shift(6, 6, s), (1.75, 1.75));
        // Per-step shift is s U / (U - 1).
        let (a, _) = g.shift(1, 0, s);
        let (b, _) = g.shift(2, 0, s);
        assert!((b - a - s * 7.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn slope_cancels_disparity() {
        let g = AngularGrid::new(9, 9);
        let d = -0.8;
        let s = g.slope_for_disparity(d);
        // The refocused pixel x_c reads view u at x_c + shift(u), where the point is.
        for u in 0..9 {
            let pos = d * (u as f64 - 4.0);
            let (sh, _) = g.shift(u, 0, s);
            assert!((pos - sh).abs() < 1e-12);
        }
        assert!((g.disparity_for_slope(s) - d).abs() < 1e-12);
    }

    #[test]
    fn calibration_round_trips() {
        let g = AngularGrid::new(7, 7);
        for cal in [
            Calibration::InverseDepth {
                scale_px_m: -12.0,
                offset_px: 0.1,
            },
            Calibration::EpipolarSlope { focal_length: 0.05 },
        ] {
            for z in [0.7, 1.5, 4.0, 20.0] {
                let s = cal.slope_for_depth(g, z).unwrap();
                let back = cal.depth_for_slope(g, s).unwrap();
                assert!((back - z).abs() < 1e-9 * z, "{cal:?} {z} -> {s} -> {back}");
            }
        }
        assert!(Calibration::Uncalibrated.slope_for_depth(g, 1.0).is_none());
    }

    #[test]
    fn absurd_dimensions_are_rejected() {
        let p = std::path::Path::new("x.json");
        assert!(check_dimensions(p, AngularGrid::new(0, 7), 10, 10).is_err());
        assert!(matches!(
            check_dimensions(p, AngularGrid::new(7, 7), 1 << 20, 10),
            Err(LfError::TooLarge { .. })
        ));
        assert!(check_dimensions(p, AngularGrid::new(7, 7), 3840, 1920).is_ok());
    }

    #[test]
    fn mismatched_sizes_are_rejected() {
        let g = AngularGrid::new(2, 2);
        let views = ViewData::U8(vec![0u8; 2 * 2 * 4 * 4 * 3 - 1].into());
        assert!(
            LightField::new(
                g,
                4,
                4,
                Projection::Planar,
                Calibration::Uncalibrated,
                views,
                None
            )
            .is_err()
        );
    }
}
