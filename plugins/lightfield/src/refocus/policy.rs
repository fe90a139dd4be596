//! The refocus policy of the thesis's proposed system (Fig. 3.3), in one place: the settings and
//! their defaults, the gaze depth, the slice table with readiness, and the decision of how to
//! serve a request. The CPU [`super::RefocusEngine`] and the GPU refocus plugin both execute
//! these decisions; neither decides on its own.
//!
//! For one request at normalised depth `n` (or a fixed slope):
//!
//! - [`RefocusMode::Proposed`]: the nearest *ready* slice within `eps` is a **hit** and is shown
//!   as is. Anything else is a **miss**: the viewport is rendered at the exact slope over a
//!   background, the nearest ready slice, or the centre background ([`centre_background`]) while
//!   no slice is ready.
//! - [`RefocusMode::ViewportOnly`]: no cache; the viewport over the centre background.
//! - [`RefocusMode::Baseline`]: the whole panorama, every time.
//!
//! A fixed slope on a field without depth (no normalised depth) is rendered whole in every
//! mode: no slice can serve it, and no later gaze request would refresh the periphery.

use super::cache::{DEFAULT_CACHE_SIZE, DEFAULT_TOLERANCE, SliceState, SlopeRange, robust_value};
use super::reference::{Edge, refocus_reference_aperture};
use crate::error::Result;
use crate::image::RgbImage;
use crate::lightfield::LightField;
use crate::panorama::FieldOfView;
use glam::DVec2;

/// Which system answers requests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum RefocusMode {
    /// The thesis's proposed system: focal cache, and viewport-only rendering on a miss.
    #[default]
    Proposed,
    /// No cache, viewport-only rendering on every request.
    ViewportOnly,
    /// The thesis's baseline: the whole panorama refocused on every request.
    Baseline,
}

/// The policy's settings, with the thesis's defaults (3.3.2).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct PolicySettings {
    /// Number of pre-rendered slices N (thesis default 20).
    pub cache_size: usize,
    /// Depth tolerance eps in normalised depth (thesis default 0.005).
    pub tolerance: f64,
    /// Field of view of the viewport rendered on a miss (thesis: about 100 x 100 degrees).
    pub fov: FieldOfView,
    /// Radius in pixels of the neighbourhood whose median depth is the gaze depth (2: 5 x 5).
    pub depth_radius: usize,
    /// Which system runs.
    pub mode: RefocusMode,
}

impl Default for PolicySettings {
    fn default() -> Self {
        Self {
            cache_size: DEFAULT_CACHE_SIZE,
            tolerance: DEFAULT_TOLERANCE,
            fov: FieldOfView::default(),
            depth_radius: 2,
            mode: RefocusMode::Proposed,
        }
    }
}

impl PolicySettings {
    /// The number of slices to pre-render: `cache_size` in the proposed mode, none otherwise.
    pub fn slices_to_render(&self) -> usize {
        if self.mode == RefocusMode::Proposed {
            self.cache_size
        } else {
            0
        }
    }
}

/// The refocus slope under continuous pixel `p` of a `width x height` slope map: the median of
/// the valid slopes in the `(2 radius + 1)^2` neighbourhood of the pixel containing `p` (so one
/// noisy or invalid pixel cannot throw it off). `None` off the image or without valid depth.
pub fn gaze_slope(
    slopes: &[f32],
    (width, height): (usize, usize),
    p: DVec2,
    radius: usize,
    edge: Edge,
) -> Option<f64> {
    // Contains is false for NaN, so a non-finite pixel is refused here too.
    let on_image = width > 0
        && height > 0
        && (0.0..=width as f64).contains(&p.x)
        && (0.0..=height as f64).contains(&p.y);
    if !on_image {
        return None;
    }
    let x = (p.x.floor() as usize).min(width - 1);
    let y = (p.y.floor() as usize).min(height - 1);
    robust_value(slopes, width, height, x, y, radius, edge)
}

/// The normalised depth under continuous pixel `p` ([`gaze_slope`] normalised over `range`).
pub fn gaze_depth(
    slopes: &[f32],
    size: (usize, usize),
    range: SlopeRange,
    p: DVec2,
    radius: usize,
    edge: Edge,
) -> Option<f64> {
    gaze_slope(slopes, size, p, radius, edge).map(|s| range.normalize(s))
}

/// The ready slice nearest to normalised depth `n`, and its distance.
pub fn nearest_ready(slices: &[SliceState], n: f64) -> Option<(usize, f64)> {
    slices
        .iter()
        .enumerate()
        .filter(|(_, s)| s.ready)
        .map(|(i, s)| (i, (s.normalized_depth - n).abs()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// What a rendered request is drawn over.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Background {
    /// Nothing: the whole image is rendered.
    None,
    /// A ready cache slice.
    Slice(usize),
    /// The centre background ([`centre_background`]).
    Centre,
}

/// How a request is served.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decision {
    /// Show a ready slice within eps as it is.
    Hit {
        /// The slice.
        slice: usize,
        /// The requested normalised depth.
        n: f64,
        /// The slice's slope.
        slope: f64,
    },
    /// Render at the exact slope.
    Render {
        /// The requested normalised depth, if known.
        n: Option<f64>,
        /// The slope.
        slope: f64,
        /// What is shown outside the rendered rectangles.
        background: Background,
        /// Only the viewport (`false`: the whole image).
        viewport: bool,
    },
}

/// How a request was served, for statistics and logs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub enum CacheOutcome {
    /// A cached slice within eps was shown as is.
    Hit {
        /// Index into the slices.
        slice: usize,
    },
    /// No slice within eps: the viewport was rendered at the exact slope.
    Miss,
    /// The baseline or viewport-only modes (no cache involved).
    Uncached,
}

impl Decision {
    /// The slope this decision shows.
    pub fn slope(&self) -> f64 {
        match *self {
            Self::Hit { slope, .. } | Self::Render { slope, .. } => slope,
        }
    }

    /// The outcome of this decision in `mode`.
    pub fn outcome(&self, mode: RefocusMode) -> CacheOutcome {
        match *self {
            Self::Hit { slice, .. } => CacheOutcome::Hit { slice },
            Self::Render { .. } if mode == RefocusMode::Proposed => CacheOutcome::Miss,
            Self::Render { .. } => CacheOutcome::Uncached,
        }
    }
}

/// Decides how to serve a request for `slope` (at normalised depth `n`, when the field has
/// depth) with the cache `slices` (see the module docs).
pub fn decide(
    settings: &PolicySettings,
    n: Option<f64>,
    slope: f64,
    slices: &[SliceState],
) -> Decision {
    if n.is_none() && settings.mode != RefocusMode::Baseline {
        // A fixed slope on a field without depth: no slice can serve it and no gaze request
        // will refresh the periphery as the head turns, so the whole image is rendered once.
        return Decision::Render {
            n,
            slope,
            background: Background::None,
            viewport: false,
        };
    }
    match settings.mode {
        RefocusMode::Proposed => {
            let near = n.and_then(|n| nearest_ready(slices, n));
            match (n, near) {
                (Some(n), Some((i, d))) if d <= settings.tolerance => Decision::Hit {
                    slice: i,
                    n,
                    slope: slices[i].slope,
                },
                _ => Decision::Render {
                    n,
                    slope,
                    background: near.map_or(Background::Centre, |(i, _)| Background::Slice(i)),
                    viewport: true,
                },
            }
        }
        RefocusMode::ViewportOnly => Decision::Render {
            n,
            slope,
            background: Background::Centre,
            viewport: true,
        },
        RefocusMode::Baseline => Decision::Render {
            n,
            slope,
            background: Background::None,
            viewport: false,
        },
    }
}

/// The synthetic aperture of the centre background: half an angular step, so that it holds the
/// centre view of an odd grid axis and the two middle views of an even one.
pub const CENTRE_APERTURE: f64 = 0.5;

/// The centre background: the light field refocused at slope 0 with [`CENTRE_APERTURE`], the
/// all-in-focus centre view of an odd grid (the mean of the middle 2 or 4 views of an even one).
/// The GPU renders it with the same pass and aperture.
pub fn centre_background(lf: &LightField) -> Result<RgbImage> {
    let g = lf.grid();
    if g.u % 2 == 1 && g.v % 2 == 1 {
        Ok(lf.centre_view())
    } else {
        refocus_reference_aperture(lf, 0.0, CENTRE_APERTURE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lightfield::Projection;
    use crate::refocus::cache::plan_slices;
    use crate::refocus::reference::edge_rule;

    fn slices(ready: bool) -> Vec<SliceState> {
        [0.2, 0.5, 0.8]
            .iter()
            .map(|&n| SliceState {
                normalized_depth: n,
                slope: n - 0.5,
                ready,
            })
            .collect()
    }

    #[test]
    fn the_proposed_system_hits_within_eps_and_misses_over_the_nearest_ready_slice() {
        let s = PolicySettings::default();
        let cache = slices(true);
        assert_eq!(
            decide(&s, Some(0.504), 0.004, &cache),
            Decision::Hit {
                slice: 1,
                n: 0.504,
                slope: 0.0
            }
        );
        let miss = decide(&s, Some(0.6), 0.1, &cache);
        assert_eq!(
            miss,
            Decision::Render {
                n: Some(0.6),
                slope: 0.1,
                background: Background::Slice(1),
                viewport: true
            }
        );
        assert_eq!(miss.outcome(s.mode), CacheOutcome::Miss);
        // Only ready slices count: the middle one still rendering, 0.504 is a miss over 0.2's
        // or 0.8's neighbour, whichever is nearer.
        let mut partly = slices(true);
        partly[1].ready = false;
        assert!(matches!(
            decide(&s, Some(0.504), 0.0, &partly),
            Decision::Render {
                background: Background::Slice(2),
                ..
            }
        ));
        // Nothing ready yet: the viewport over the centre background, still a miss.
        let d = decide(&s, Some(0.5), 0.0, &slices(false));
        assert_eq!(
            d,
            Decision::Render {
                n: Some(0.5),
                slope: 0.0,
                background: Background::Centre,
                viewport: true
            }
        );
        // A fixed slope without depth is never a hit, and is rendered whole.
        assert_eq!(
            decide(&s, None, 0.3, &cache),
            Decision::Render {
                n: None,
                slope: 0.3,
                background: Background::None,
                viewport: false
            }
        );
    }

    #[test]
    fn the_comparison_modes_skip_the_cache() {
        let cache = slices(true);
        let vp = PolicySettings {
            mode: RefocusMode::ViewportOnly,
            ..Default::default()
        };
        let d = decide(&vp, Some(0.5), 0.0, &cache);
        assert_eq!(
            d,
            Decision::Render {
                n: Some(0.5),
                slope: 0.0,
                background: Background::Centre,
                viewport: true
            }
        );
        assert_eq!(d.outcome(vp.mode), CacheOutcome::Uncached);
        assert_eq!(vp.slices_to_render(), 0);
        let base = PolicySettings {
            mode: RefocusMode::Baseline,
            ..Default::default()
        };
        assert_eq!(
            decide(&base, Some(0.5), 0.0, &cache),
            Decision::Render {
                n: Some(0.5),
                slope: 0.0,
                background: Background::None,
                viewport: false
            }
        );
        assert_eq!(PolicySettings::default().slices_to_render(), 20);
    }

    #[test]
    fn gaze_depth_is_the_robust_median_under_the_pixel() {
        let (w, h) = (8, 4);
        let mut slopes = vec![1.0f32; w * h];
        slopes[w + 3] = 9.0; // one outlier under the gaze
        let range = SlopeRange { min: 0.0, max: 2.0 };
        let at = |x, y| gaze_depth(&slopes, (w, h), range, DVec2::new(x, y), 1, Edge::Clamp);
        assert_eq!(at(3.5, 1.5), Some(0.5));
        assert_eq!(
            at(8.0, 4.0),
            Some(0.5),
            "the far edge belongs to the last pixel"
        );
        assert_eq!(at(-0.1, 1.0), None);
        assert_eq!(at(3.0, f64::NAN), None);
        let none = vec![f32::NAN; w * h];
        assert_eq!(
            gaze_slope(&none, (w, h), DVec2::new(1.0, 1.0), 2, Edge::Wrap),
            None
        );
        assert_eq!(edge_rule(&Projection::full_equirect()), Edge::Wrap);
        assert_eq!(edge_rule(&Projection::Planar), Edge::Clamp);
    }

    #[test]
    fn planned_slices_are_the_kmeans_centres() {
        let slopes: Vec<f32> = (0..1000)
            .map(|i| if i % 2 == 0 { -1.0 } else { 1.0 })
            .collect();
        let range = SlopeRange::of(&slopes).unwrap();
        let s = plan_slices(&slopes, range, 20);
        assert_eq!(s.len(), 2);
        assert!(s.iter().all(|s| !s.ready));
        assert!((s[0].slope + 1.0).abs() < 1e-3 && (s[1].slope - 1.0).abs() < 1e-3);
        assert_eq!(nearest_ready(&s, 0.0), None);
    }
}
