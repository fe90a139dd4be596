//! The request logic of the refocus plugin, free of GPU work so it can be tested directly.

use crate::{FocusControl, RefocusMode, RefocusSettings};
use bevy::prelude::*;
use lfvr_assets::{DisplayProjection, LightFieldPanorama, PanoramaInfo};
use lfvr_gaze::Gaze;
use lightfield::gaze::{FieldOfView, PixelRect};
use lightfield::refocus::Edge;
use lightfield::refocus::cache::{SlopeRange, kmeans_1d, normalized_depths, robust_value};

/// One focal slice of the cache.
#[derive(Clone, Debug, PartialEq)]
pub struct CacheSlice {
    /// Its normalised depth (a k-means centre).
    pub normalized_depth: f64,
    /// Its slope (Eq. 2.4 units).
    pub slope: f64,
    /// The texture it is rendered into.
    pub image: Handle<Image>,
    /// Whether the GPU has finished rendering it.
    pub ready: bool,
}

/// The slice depths of a slope map: the k-means centres (at most `n`) of its normalised depths,
/// exactly the core's [`lightfield::refocus::cache::FocalCache`] choice.
pub fn slice_depths(slopes: &[f32], range: SlopeRange, n: usize) -> Vec<f64> {
    kmeans_1d(&normalized_depths(slopes, range), n)
}

/// How to serve one request.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decision {
    /// Show a ready slice within eps.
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
        /// The requested normalised depth, if the field has depth.
        n: Option<f64>,
        /// The slope.
        slope: f64,
        /// The ready slice to copy underneath first (the nearest one), if any.
        background: Option<usize>,
        /// Only the viewport (`false`: the whole panorama).
        viewport: bool,
    },
}

impl Decision {
    /// The slope this decision shows.
    pub fn slope(&self) -> f64 {
        match *self {
            Self::Hit { slope, .. } | Self::Render { slope, .. } => slope,
        }
    }
}

/// The normalised depth under the gaze: the median slope of the `(2 r + 1)^2` neighbourhood,
/// normalised over the map's range.
pub fn gaze_depth(pano: &LightFieldPanorama, pixel: Vec2, radius: usize) -> Option<f64> {
    let depth = pano.depth.as_ref()?;
    let (w, h) = (pano.info.width as usize, pano.info.height as usize);
    if !(pixel.x.is_finite() && pixel.y.is_finite()) {
        return None;
    }
    let x = (pixel.x.floor().max(0.0) as usize).min(w - 1);
    let y = (pixel.y.floor().max(0.0) as usize).min(h - 1);
    let edge = if pano.info.projection.wraps_horizontally() {
        Edge::Wrap
    } else {
        Edge::Clamp
    };
    let s = robust_value(&depth.slopes, w, h, x, y, radius, edge)?;
    Some(depth.range.normalize(s))
}

/// Decides how to serve the current gaze (or fixed focus); `None` when there is nothing to
/// focus on (no gaze pixel, no valid depth there, or no depth map under gaze control).
pub fn plan_request(
    settings: &RefocusSettings,
    gaze: &Gaze,
    pano: &LightFieldPanorama,
    slices: &[CacheSlice],
) -> Option<Decision> {
    let range = pano.depth.as_ref().map(|d| d.range);
    let (n, slope) = match settings.focus {
        FocusControl::Slope(s) => (range.map(|r| r.normalize(s)), s),
        FocusControl::Depth(n) => (Some(n), range?.slope(n)),
        FocusControl::Gaze => {
            let n = gaze_depth(pano, gaze.pixel?, settings.depth_radius)?;
            (Some(n), range?.slope(n))
        }
    };
    if !slope.is_finite() {
        return None;
    }
    let nearest = |n: f64| {
        slices
            .iter()
            .enumerate()
            .filter(|(_, s)| s.ready)
            .map(|(i, s)| (i, (s.normalized_depth - n).abs()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    Some(match settings.mode {
        RefocusMode::Proposed => {
            let near = n.and_then(nearest);
            if let (Some(n), Some((i, d))) = (n, near)
                && d <= settings.tolerance
            {
                Decision::Hit {
                    slice: i,
                    n,
                    slope: slices[i].slope,
                }
            } else {
                // Without a ready slice there is no background: render everything once.
                let background = near.map(|(i, _)| i);
                Decision::Render {
                    n,
                    slope,
                    background,
                    viewport: background.is_some(),
                }
            }
        }
        RefocusMode::ViewportOnly => Decision::Render {
            n,
            slope,
            background: None,
            viewport: true,
        },
        RefocusMode::Baseline => Decision::Render {
            n,
            slope,
            background: None,
            viewport: false,
        },
    })
}

/// The panorama rectangles the viewport of `fov` around `head` covers (thesis 3.2.2): the
/// core's [`lightfield::gaze::viewport_rects`] for equirectangular fields, the whole image for
/// perspective ones (a planar capture is all in view).
pub fn viewport_rects(info: &PanoramaInfo, head: Quat, fov: FieldOfView) -> Vec<PixelRect> {
    match info.display_projection() {
        DisplayProjection::Equirect(e) => {
            lightfield::gaze::viewport_rects(&e, head.as_dquat(), fov)
        }
        DisplayProjection::Pinhole { .. } => {
            vec![PixelRect::full(info.width as usize, info.height as usize)]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lfvr_assets::{GpuLimits, LightFieldLoaderSettings, panorama_from_field};
    use lightfield::{AngularGrid, Calibration, DepthKind, DepthMap, LightField, Projection};
    use std::path::Path;

    /// A panorama whose left half is at disparity 0.5 and right half at -0.25 (per step).
    fn panorama() -> LightFieldPanorama {
        let (w, h) = (64, 32);
        let mut lf = LightField::from_u8_views(
            AngularGrid::new(3, 3),
            w,
            h,
            Projection::full_equirect(),
            Calibration::Uncalibrated,
            |_, _| vec![128; w * h * 3],
        )
        .unwrap();
        let values = (0..w * h)
            .map(|i| if i % w < w / 2 { 0.5 } else { -0.25 })
            .collect();
        lf.set_depth(Some(
            DepthMap::new(w, h, values, DepthKind::Disparity).unwrap(),
        ))
        .unwrap();
        let built = panorama_from_field(
            lf,
            Path::new("two_planes"),
            &LightFieldLoaderSettings::default(),
            GpuLimits::default(),
        )
        .unwrap();
        let (slopes, range, _) = built.depth.unwrap();
        LightFieldPanorama {
            info: built.info,
            views: Handle::default(),
            depth: Some(lfvr_assets::PanoramaDepth {
                slopes,
                range,
                preview: Handle::default(),
            }),
            field: built.field,
        }
    }

    fn slices(pano: &LightFieldPanorama, ready: bool) -> Vec<CacheSlice> {
        let d = pano.depth.as_ref().unwrap();
        slice_depths(&d.slopes, d.range, 20)
            .into_iter()
            .map(|n| CacheSlice {
                normalized_depth: n,
                slope: d.range.slope(n),
                image: Handle::default(),
                ready,
            })
            .collect()
    }

    fn gaze_at(x: f32, y: f32) -> Gaze {
        Gaze {
            pixel: Some(Vec2::new(x, y)),
            ..Gaze::default()
        }
    }

    #[test]
    fn two_depths_give_two_slices_and_gaze_hits_them() {
        let pano = panorama();
        let cache = slices(&pano, true);
        assert_eq!(cache.len(), 2, "k-means on a two-valued map");
        let settings = RefocusSettings::default();
        // Disparity 0.5 per step is slope 0.5 * 2/3 on a 3-view axis: the near plane, n = 1.
        let d = plan_request(&settings, &gaze_at(10.0, 16.0), &pano, &cache).unwrap();
        match d {
            Decision::Hit { slice, n, slope } => {
                assert_eq!(slice, 1);
                assert!((n - 1.0).abs() < 1e-9);
                assert!((slope - 0.5 * 2.0 / 3.0).abs() < 1e-4, "{slope}");
            }
            other => panic!("expected a hit, got {other:?}"),
        }
        let d = plan_request(&settings, &gaze_at(50.0, 3.0), &pano, &cache).unwrap();
        assert!(matches!(d, Decision::Hit { slice: 0, .. }), "{d:?}");
    }

    #[test]
    fn misses_render_the_viewport_over_the_nearest_ready_slice() {
        let pano = panorama();
        let cache = slices(&pano, true);
        let settings = RefocusSettings {
            focus: FocusControl::Depth(0.3),
            ..RefocusSettings::default()
        };
        let d = plan_request(&settings, &Gaze::default(), &pano, &cache).unwrap();
        assert_eq!(
            d,
            Decision::Render {
                n: Some(0.3),
                slope: pano.depth.as_ref().unwrap().range.slope(0.3),
                background: Some(0),
                viewport: true
            }
        );
        // Within eps of a slice is a hit; just outside is a miss.
        let at = |n: f64| {
            plan_request(
                &RefocusSettings {
                    focus: FocusControl::Depth(n),
                    ..RefocusSettings::default()
                },
                &Gaze::default(),
                &pano,
                &cache,
            )
            .unwrap()
        };
        assert!(matches!(at(0.004), Decision::Hit { slice: 0, .. }));
        assert!(matches!(at(0.0051), Decision::Render { .. }));
        // Slices still rendering: no background, the whole panorama is rendered.
        let pending = slices(&pano, false);
        let d = plan_request(&settings, &Gaze::default(), &pano, &pending).unwrap();
        assert!(matches!(
            d,
            Decision::Render {
                background: None,
                viewport: false,
                ..
            }
        ));
    }

    #[test]
    fn modes_and_missing_inputs() {
        let pano = panorama();
        let cache = slices(&pano, true);
        let baseline = RefocusSettings {
            mode: RefocusMode::Baseline,
            ..RefocusSettings::default()
        };
        assert!(matches!(
            plan_request(&baseline, &gaze_at(10.0, 16.0), &pano, &cache),
            Some(Decision::Render {
                viewport: false,
                background: None,
                ..
            })
        ));
        let vp = RefocusSettings {
            mode: RefocusMode::ViewportOnly,
            ..RefocusSettings::default()
        };
        assert!(matches!(
            plan_request(&vp, &gaze_at(10.0, 16.0), &pano, &cache),
            Some(Decision::Render {
                viewport: true,
                background: None,
                ..
            })
        ));
        // No gaze pixel: nothing to do. A slope works without any depth.
        assert_eq!(
            plan_request(&RefocusSettings::default(), &Gaze::default(), &pano, &cache),
            None
        );
        let no_depth = LightFieldPanorama {
            depth: None,
            ..pano.clone()
        };
        let by_slope = RefocusSettings {
            focus: FocusControl::Slope(-0.4),
            ..RefocusSettings::default()
        };
        assert_eq!(
            plan_request(&by_slope, &Gaze::default(), &no_depth, &[]),
            Some(Decision::Render {
                n: None,
                slope: -0.4,
                background: None,
                viewport: false
            })
        );
    }

    #[test]
    fn the_viewport_follows_the_head() {
        let pano = panorama();
        let rects = viewport_rects(&pano.info, Quat::IDENTITY, FieldOfView::default());
        // Looking forward covers the centre column, not the seam behind.
        assert!(rects.iter().any(|r| r.contains(32, 16)));
        assert!(!rects.iter().any(|r| r.contains(0, 16)));
        let behind = viewport_rects(
            &pano.info,
            Quat::from_rotation_y(std::f32::consts::PI),
            FieldOfView::default(),
        );
        assert!(behind.iter().any(|r| r.contains(0, 16)));
        assert!(behind.iter().any(|r| r.contains(63, 16)));
    }
}
