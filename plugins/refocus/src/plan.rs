//! The plugin's side of the refocus policy: the core's [`lightfield::refocus::policy`] fed with
//! the ECS's gaze, settings and slice textures. Free of GPU work so it can be tested directly.

use crate::{FocusControl, RefocusSettings};
use bevy::prelude::*;
use lfvr_assets::{LightFieldPanorama, PanoramaInfo};
use lfvr_gaze::Gaze;
use lightfield::panorama::{FieldOfView, PixelRect};
use lightfield::refocus::cache::SliceState;
use lightfield::refocus::policy::{self, Decision};

/// One focal slice of the cache: its policy state and the texture it is rendered into.
#[derive(Clone, Debug, PartialEq, Reflect)]
#[reflect(Clone, Debug, PartialEq)]
pub struct CacheSlice {
    /// Normalised depth, slope and readiness.
    pub state: SliceState,
    /// The texture it is rendered into.
    pub image: Handle<Image>,
}

/// The normalised depth under the gaze ([`policy::gaze_depth`] on the panorama's slope map).
pub fn gaze_depth(pano: &LightFieldPanorama, pixel: Vec2, radius: usize) -> Option<f64> {
    let depth = pano.depth.as_ref()?;
    policy::gaze_depth(
        &depth.slopes,
        (pano.info.width as usize, pano.info.height as usize),
        depth.range,
        pixel.as_dvec2(),
        radius,
        lightfield::refocus::edge_rule(&pano.info.projection),
    )
}

/// What the gaze focuses on, as (normalised depth, slope; the normalised depth where the
/// panorama has a depth map): the app's own geometry under the gaze
/// ([`Gaze::scene_distance_m`]) at its distance on a calibrated field
/// ([`lightfield::Calibration::slope_for_depth`]), else the panorama's depth under the gaze
/// pixel ([`gaze_depth`]). A field without a depth map is focused at slope 0 (the mean of the
/// views). `None` when nothing under the gaze has a depth (no gaze pixel, or no valid depth
/// under it).
pub fn gaze_target(
    gaze: &Gaze,
    pano: &LightFieldPanorama,
    radius: usize,
) -> Option<(Option<f64>, f64)> {
    let range = pano.depth.as_ref().map(|d| d.range);
    // The app's geometry under the gaze, at its distance (needs a metric calibration).
    let scene = gaze
        .scene_distance_m()
        .and_then(|d| pano.info.calibration.slope_for_depth(pano.info.grid, d))
        .filter(|s| s.is_finite());
    match (scene, range) {
        (Some(s), _) => Some((range.map(|r| r.normalize(s)), s)),
        (None, Some(r)) => {
            let n = gaze_depth(pano, gaze.pixel?, radius)?;
            Some((Some(n), r.slope(n)))
        }
        (None, None) => Some((None, 0.0)),
    }
}

/// Decides how to serve the current gaze (or fixed focus) with [`policy::decide`]; `None` when
/// there is nothing to focus on. Under gaze control the focus is [`gaze_target`]'s.
pub fn plan_request(
    settings: &RefocusSettings,
    gaze: &Gaze,
    pano: &LightFieldPanorama,
    slices: &[CacheSlice],
) -> Option<Decision> {
    let range = pano.depth.as_ref().map(|d| d.range);
    let (n, slope) = match (settings.focus, range) {
        (FocusControl::Gaze, _) => gaze_target(gaze, pano, settings.depth_radius)?,
        (FocusControl::Slope(s), _) => (range.map(|r| r.normalize(s)), s),
        (FocusControl::Depth(n), Some(r)) => (Some(n), r.slope(n)),
        (FocusControl::Depth(_), None) => (None, 0.0),
    };
    if !slope.is_finite() {
        return None;
    }
    let states: Vec<SliceState> = slices.iter().map(|s| s.state).collect();
    Some(policy::decide(&settings.policy(), n, slope, &states))
}

/// The panorama rectangles the viewport of `fov` around `head` covers (thesis 3.2.2; the
/// display's [`lightfield::panorama::Display::viewport_rects`]).
pub fn viewport_rects(info: &PanoramaInfo, head: Quat, fov: FieldOfView) -> Vec<PixelRect> {
    info.display_projection()
        .viewport_rects(head.as_dquat(), fov)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RefocusMode;
    use lfvr_assets::{GpuLimits, LightFieldLoaderSettings, panorama_from_field};
    use lightfield::refocus::policy::Background;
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
        lightfield::refocus::cache::plan_slices(&d.slopes, d.range, 20)
            .into_iter()
            .map(|mut state| {
                state.ready = ready;
                CacheSlice {
                    state,
                    image: Handle::default(),
                }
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

    /// The app's geometry under the gaze is focused at its distance: on a field calibrated
    /// as disparity = 1 / z per step, geometry at 2 m is the near plane's slice (disparity 0.5)
    /// wherever the panorama's own depth under the gaze is; without a metric calibration, or
    /// with no geometry hit, the panorama's depth focuses.
    #[test]
    fn the_apps_geometry_under_the_gaze_is_focused_at_its_distance() {
        let mut pano = panorama();
        let uncalibrated = pano.info.calibration.clone();
        pano.info.calibration = Calibration::InverseDepth {
            scale_px_m: 1.0,
            offset_px: 0.0,
        };
        let cache = slices(&pano, true);
        let settings = RefocusSettings::default();
        // The gaze is on the far half (slice 0); the app's cube 2 m away is in front of it.
        let mut gaze = gaze_at(50.0, 3.0);
        gaze.scene_depth_m = Some(2.0);
        let d = plan_request(&settings, &gaze, &pano, &cache).unwrap();
        let want = pano
            .info
            .calibration
            .slope_for_depth(pano.info.grid, 2.0)
            .unwrap();
        assert!((want - 0.5 * 2.0 / 3.0).abs() < 1e-12);
        match d {
            Decision::Hit { slice, slope, .. } => {
                assert_eq!(slice, 1);
                assert!((slope - want).abs() < 1e-4, "{slope}");
            }
            other => panic!("expected the near slice, got {other:?}"),
        }
        // The focus filters take the normalised depth: the app's geometry's where it is hit
        // (the near plane's, 1), the panorama's under the gaze pixel where not (0).
        let (n, slope) = gaze_target(&gaze, &pano, settings.depth_radius).unwrap();
        assert!(
            (n.unwrap() - 1.0).abs() < 1e-6 && (slope - want).abs() < 1e-12,
            "{n:?}"
        );
        let no_hit = gaze_at(50.0, 3.0);
        let (n, _) = gaze_target(&no_hit, &pano, settings.depth_radius).unwrap();
        assert!(n.unwrap().abs() < 1e-6, "{n:?}");
        // At 4 m (disparity 0.25, between the planes): rendered at that slope.
        gaze.scene_depth_m = Some(4.0);
        let d = plan_request(&settings, &gaze, &pano, &cache).unwrap();
        assert!(
            matches!(d, Decision::Render { slope, .. } if (slope - 0.25 * 2.0 / 3.0).abs() < 1e-12),
            "{d:?}"
        );
        // No hit, a bad distance, or no metric calibration: the panorama's depth (slice 0).
        for (depth, calibration) in [
            (None, pano.info.calibration.clone()),
            (Some(f32::NAN), pano.info.calibration.clone()),
            (Some(-1.0), pano.info.calibration.clone()),
            (Some(2.0), uncalibrated),
        ] {
            gaze.scene_depth_m = depth;
            let mut p = panorama();
            p.info.calibration = calibration;
            let d = plan_request(&settings, &gaze, &p, &cache).unwrap();
            assert!(
                matches!(d, Decision::Hit { slice: 0, .. }),
                "{depth:?}: {d:?}"
            );
        }
        // A fixed focus is not the gaze's: the app's geometry does not change it.
        gaze.scene_depth_m = Some(2.0);
        let fixed = RefocusSettings {
            focus: FocusControl::Depth(0.0),
            ..RefocusSettings::default()
        };
        let d = plan_request(&fixed, &gaze, &pano, &cache).unwrap();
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
                background: Background::Slice(0),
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
        // Slices still rendering: the viewport over the centre background.
        let pending = slices(&pano, false);
        let d = plan_request(&settings, &Gaze::default(), &pano, &pending).unwrap();
        assert!(matches!(
            d,
            Decision::Render {
                background: Background::Centre,
                viewport: true,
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
                background: Background::None,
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
                background: Background::Centre,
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
                background: Background::None,
                viewport: false
            })
        );
        // Under gaze control a field without depth is focused at slope 0, the settings
        // untouched.
        let d = plan_request(
            &RefocusSettings::default(),
            &gaze_at(3.0, 3.0),
            &no_depth,
            &[],
        );
        assert_eq!(d.map(|d| d.slope()), Some(0.0));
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

    /// The CPU engine and the plugin serve one request sequence the same way: same outcome,
    /// same slope, same rendered rectangles, in every mode.
    #[test]
    fn the_engine_and_the_plugin_make_the_same_decisions() {
        use lightfield::refocus::{PolicySettings, RefocusEngine, RefocusRequest};
        let pano = panorama();
        let lf = LightField::clone(pano.field.as_ref().expect("the CPU copy"));
        let head = |yaw: f64| lightfield::panorama::head_from_lonlat_deg(yaw, 0.0, 0.0);
        // Pixels on both planes, at the seam and off the image.
        let requests = [
            (10.0, 16.0, 0.0),
            (50.0, 3.0, 90.0),
            (0.2, 20.0, 180.0),
            (63.9, 20.0, -170.0),
            (31.9, 31.9, 10.0),
            (10.0, 16.0, -45.0),
        ];
        for mode in [
            RefocusMode::Proposed,
            RefocusMode::ViewportOnly,
            RefocusMode::Baseline,
        ] {
            for tolerance in [0.005, 0.0] {
                let policy = PolicySettings {
                    mode,
                    tolerance,
                    ..Default::default()
                };
                let mut engine = RefocusEngine::new(lf.clone(), policy).unwrap();
                let settings = RefocusSettings {
                    mode,
                    tolerance,
                    ..Default::default()
                };
                assert_eq!(settings.policy(), policy);
                let mut cache = slices(&pano, true);
                if mode != RefocusMode::Proposed {
                    cache.clear();
                }
                let engine_states: Vec<_> = engine.cache().states().to_vec();
                let plugin_states: Vec<_> = cache.iter().map(|s| s.state).collect();
                assert_eq!(engine_states, plugin_states, "{mode:?}: the same slices");
                for &(x, y, yaw) in &requests {
                    let q = head(yaw);
                    let gaze = Gaze {
                        pixel: Some(Vec2::new(x as f32, y as f32)),
                        head_rotation: q.as_quat(),
                        ..Gaze::default()
                    };
                    let want = engine
                        .request(&RefocusRequest::at_pixel(x, y, q))
                        .map(|r| (r.outcome, r.slope, r.viewport));
                    let got = plan_request(&settings, &gaze, &pano, &cache).map(|d| {
                        let rects = match d {
                            Decision::Render { viewport: true, .. } => {
                                viewport_rects(&pano.info, q.as_quat(), settings.fov)
                            }
                            Decision::Render { .. } => vec![PixelRect::full(64, 32)],
                            Decision::Hit { .. } => Vec::new(),
                        };
                        (d.outcome(mode), d.slope(), rects)
                    });
                    match (want, got) {
                        (Ok((o, s, r)), Some((o2, s2, r2))) => {
                            assert_eq!(o, o2, "{mode:?} eps {tolerance} at ({x}, {y})");
                            assert!((s - s2).abs() < 1e-12, "{mode:?} at ({x}, {y})");
                            assert_eq!(r, r2, "{mode:?} at ({x}, {y})");
                        }
                        (Err(e), None) => panic!("both refused ({x}, {y}): {e}"),
                        (want, got) => panic!("({x}, {y}): engine {want:?}, plugin {got:?}"),
                    }
                }
            }
        }
    }
}
