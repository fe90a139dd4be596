//! The focal cache (thesis 3.2.1): pre-rendered slices at the depths where the scene is.
//!
//! The depth map's values are turned into refocus slopes and normalised to `0..=1` over the map's
//! slope range (*normalised depth*; it is linear in the slope and so in inverse distance, which is
//! what defocus depends on). It grows with the slope, so which end is near depends on the
//! calibration's sign: with the ground-truth renderer's (negative `scale_px_m`: nearer points
//! move further left in views further right) `0` is the nearest point and `1` the farthest; with
//! a positive scale it is the reverse. One-dimensional k-means on these values picks
//! `N` slice depths (thesis: "apply clustering on the depth map", N = 20). A request whose
//! normalised depth is within `eps` (default 0.005) of a slice is a *hit* and shows that slice;
//! anything else is a *miss* and is rendered.

use super::fast::refocus;
use super::reference::Edge;
use crate::error::{LfError, Result};
use crate::image::RgbImage;
use crate::lightfield::LightField;

/// Thesis 3.3.2 default cache size N.
pub const DEFAULT_CACHE_SIZE: usize = 20;
/// Thesis 3.3.2 default depth tolerance eps, in normalised depth.
pub const DEFAULT_TOLERANCE: f64 = 0.005;

/// Per-pixel refocus slopes of a light field's depth map (`NaN` where the depth is invalid).
pub fn slope_map(lf: &LightField) -> Result<Vec<f32>> {
    let depth = lf
        .depth()
        .ok_or_else(|| LfError::Invalid("the light field has no depth map".into()))?;
    let mut out = Vec::with_capacity(depth.values.len());
    for &d in &depth.values {
        let s = if depth.is_valid(d) {
            lf.slope_for_depth_value(d as f64, depth.kind)
                .ok_or_else(|| {
                    LfError::Invalid(
                        "the light field is uncalibrated: its depth map cannot be turned into refocus slopes"
                            .into(),
                    )
                })? as f32
        } else {
            f32::NAN
        };
        out.push(s);
    }
    Ok(out)
}

/// The map from slope to normalised depth: `n = (s - min) / (max - min)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlopeRange {
    /// Smallest slope of the depth map (normalised depth 0).
    pub min: f64,
    /// Largest slope of the depth map (normalised depth 1).
    pub max: f64,
}

impl SlopeRange {
    /// The range of the finite values.
    pub fn of(slopes: &[f32]) -> Result<Self> {
        let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
        for &s in slopes.iter().filter(|s| s.is_finite()) {
            min = min.min(s as f64);
            max = max.max(s as f64);
        }
        if !min.is_finite() {
            return Err(LfError::Invalid("the depth map has no valid pixel".into()));
        }
        Ok(Self { min, max })
    }
    /// Normalised depth of a slope.
    pub fn normalize(&self, s: f64) -> f64 {
        if self.max > self.min {
            (s - self.min) / (self.max - self.min)
        } else {
            0.5
        }
    }
    /// Slope of a normalised depth.
    pub fn slope(&self, n: f64) -> f64 {
        if self.max > self.min {
            self.min + n * (self.max - self.min)
        } else {
            self.min
        }
    }
}

/// Lloyd's k-means in one dimension on `values` in `0..=1` (non-finite values ignored), via a
/// 16384-bin histogram; centres start at the `(i + 1/2) / k` quantiles. Returns at most `k`
/// sorted, distinct centres.
pub fn kmeans_1d(values: &[f64], k: usize) -> Vec<f64> {
    const BINS: usize = 1 << 14;
    let mut hist = vec![0u64; BINS];
    let mut total = 0u64;
    for &v in values.iter().filter(|v| v.is_finite()) {
        hist[((v.clamp(0.0, 1.0) * BINS as f64) as usize).min(BINS - 1)] += 1;
        total += 1;
    }
    if total == 0 || k == 0 {
        return Vec::new();
    }
    let centre = |b: usize| (b as f64 + 0.5) / BINS as f64;
    // Quantile initialisation.
    let mut centres = Vec::with_capacity(k);
    let mut cum = 0u64;
    let mut next = 0usize;
    for (b, &c) in hist.iter().enumerate() {
        cum += c;
        while next < k && (cum as f64) >= (next as f64 + 0.5) / k as f64 * total as f64 {
            centres.push(centre(b));
            next += 1;
        }
    }
    centres.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    for _ in 0..200 {
        let mut sum = vec![0.0f64; centres.len()];
        let mut cnt = vec![0u64; centres.len()];
        let mut j = 0usize;
        for (b, &c) in hist.iter().enumerate() {
            if c == 0 {
                continue;
            }
            let x = centre(b);
            while j + 1 < centres.len() && (centres[j + 1] - x).abs() < (centres[j] - x).abs() {
                j += 1;
            }
            sum[j] += x * c as f64;
            cnt[j] += c;
        }
        let mut moved = 0.0f64;
        for i in 0..centres.len() {
            if cnt[i] > 0 {
                let c = sum[i] / cnt[i] as f64;
                moved = moved.max((c - centres[i]).abs());
                centres[i] = c;
            }
        }
        centres.sort_by(f64::total_cmp);
        if moved < 1e-9 {
            break;
        }
    }
    centres.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    centres
}

/// The median of the valid values in the `(2 r + 1)^2` neighbourhood of `(x, y)`: a gaze depth
/// that one noisy or invalid pixel cannot throw off. Wraps horizontally for full panoramas.
pub fn robust_value(
    map: &[f32],
    width: usize,
    height: usize,
    x: usize,
    y: usize,
    r: usize,
    edge_x: Edge,
) -> Option<f64> {
    let mut vals: Vec<f32> = Vec::with_capacity((2 * r + 1).pow(2));
    for dy in -(r as i64)..=r as i64 {
        let yy = y as i64 + dy;
        if yy < 0 || yy >= height as i64 {
            continue;
        }
        for dx in -(r as i64)..=r as i64 {
            let xx = x as i64 + dx;
            if edge_x == Edge::Clamp && (xx < 0 || xx >= width as i64) {
                continue;
            }
            let v = map[yy as usize * width + edge_x.index(xx, width)];
            if v.is_finite() {
                vals.push(v);
            }
        }
    }
    if vals.is_empty() {
        return None;
    }
    vals.sort_by(f32::total_cmp);
    let m = vals.len() / 2;
    Some(if vals.len() % 2 == 1 {
        vals[m] as f64
    } else {
        (vals[m - 1] as f64 + vals[m] as f64) / 2.0
    })
}

/// One slice of the focal cache as the policy sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct SliceState {
    /// Its normalised depth (a k-means centre).
    pub normalized_depth: f64,
    /// Its slope (Eq. 2.4 units).
    pub slope: f64,
    /// Whether it has been rendered and can be shown.
    pub ready: bool,
}

/// The slices of a slope map: the k-means centres (at most `n`) of its normalised depths
/// (thesis 3.2.1), sorted, none ready yet.
pub fn plan_slices(slopes: &[f32], range: SlopeRange, n: usize) -> Vec<SliceState> {
    kmeans_1d(&normalized_depths(slopes, range), n)
        .into_iter()
        .map(|n| SliceState {
            normalized_depth: n,
            slope: range.slope(n),
            ready: false,
        })
        .collect()
}

/// Pre-rendered focal slices: their [`SliceState`]s for the policy (all ready) and their
/// images, in the same order.
#[derive(Clone, Debug)]
pub struct FocalCache {
    states: Vec<SliceState>,
    images: Vec<RgbImage>,
}

impl FocalCache {
    /// Plans up to `size` slices of the slope map ([`plan_slices`]: k-means on its normalised
    /// depths) and renders each with the fast path, calling `progress` after every slice.
    pub fn build(
        lf: &LightField,
        slopes: &[f32],
        range: SlopeRange,
        size: usize,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self> {
        let mut states = if size > 0 {
            plan_slices(slopes, range, size)
        } else {
            Vec::new()
        };
        let mut images = Vec::with_capacity(states.len());
        let total = states.len();
        for (i, st) in states.iter_mut().enumerate() {
            images.push(refocus(lf, st.slope)?);
            st.ready = true;
            progress(i + 1, total);
        }
        Ok(Self { states, images })
    }

    /// The slices (normalised depth, slope), sorted by normalised depth.
    pub fn states(&self) -> &[SliceState] {
        &self.states
    }

    /// The refocused panorama of each slice, in the order of [`FocalCache::states`].
    pub fn images(&self) -> &[RgbImage] {
        &self.images
    }
}

/// Normalised depths of every valid pixel of a slope map.
pub fn normalized_depths(slopes: &[f32], range: SlopeRange) -> Vec<f64> {
    slopes
        .iter()
        .filter(|s| s.is_finite())
        .map(|&s| range.normalize(s as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kmeans_finds_separated_clusters() {
        let mut vals = Vec::new();
        for (c, n) in [(0.1, 500), (0.45, 300), (0.9, 200)] {
            for i in 0..n {
                vals.push(c + (i % 11) as f64 * 1e-4 - 5e-4);
            }
        }
        let centres = kmeans_1d(&vals, 3);
        assert_eq!(centres.len(), 3);
        for (got, want) in centres.iter().zip([0.1, 0.45, 0.9]) {
            assert!((got - want).abs() < 2e-4, "{centres:?}");
        }
        // More clusters than distinct values: at most the distinct values come back.
        assert!(kmeans_1d(&[0.5; 100], 20).len() == 1);
        assert!(kmeans_1d(&[], 5).is_empty());
    }

    #[test]
    fn robust_value_ignores_outliers_and_invalid_pixels() {
        let (w, h) = (7, 5);
        let mut map = vec![2.0f32; w * h];
        map[2 * w + 3] = 100.0; // a spike at the gaze pixel
        map[2 * w + 4] = f32::NAN;
        assert_eq!(robust_value(&map, w, h, 3, 2, 2, Edge::Clamp), Some(2.0));
        // Wrap: the left edge sees the right edge's values.
        let mut map = vec![f32::NAN; w * h];
        map[w - 1] = 5.0;
        assert_eq!(robust_value(&map, w, h, 0, 0, 1, Edge::Wrap), Some(5.0));
        assert_eq!(robust_value(&map, w, h, 0, 0, 1, Edge::Clamp), None);
    }
}
