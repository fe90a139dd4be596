use super::cache::DEFAULT_TOLERANCE;
use super::*;
use crate::lightfield::*;
use crate::panorama::PixelRect;
use crate::{LfError, RefocusError, RgbImage};

/// A deterministic pseudo-random light field with fine detail.
pub(crate) fn noise_lf(
    grid: AngularGrid,
    w: usize,
    h: usize,
    projection: Projection,
) -> LightField {
    let mut rng = crate::stats::seeded_rng(0x9e37);
    LightField::from_u8_views(grid, w, h, projection, Calibration::Uncalibrated, |_, _| {
        (0..w * h * 3)
            .map(|_| rand::RngExt::random::<u8>(&mut rng))
            .collect()
    })
    .unwrap()
}

#[test]
fn zero_slope_is_the_mean_of_the_views() {
    let lf = noise_lf(AngularGrid::new(3, 2), 17, 9, Projection::Planar);
    let out = refocus_reference(&lf, 0.0).unwrap();
    for y in 0..9 {
        for x in 0..17 {
            for c in 0..3 {
                let mut mean = 0.0;
                for v in 0..2 {
                    for u in 0..3 {
                        mean += lf.view_image(u, v).pixel(x, y)[c] as f64;
                    }
                }
                mean /= 6.0;
                assert!((out.pixel(x, y)[c] as f64 - mean).abs() < 1e-6);
            }
        }
    }
    assert!(refocus(&lf, 0.0).unwrap().max_abs_diff(&out) < 1e-6);
}

/// The fast path's error bound for `lf`: the planned worst case of the fixed-point path for
/// 8-bit views (`fast::fixed_plan`), float rounding otherwise.
fn fast_bound(lf: &LightField) -> f32 {
    let bound = fast_error_bound(lf) + 1e-6;
    // The fast path promises 1/255 at most; the plan keeps it within half a level.
    assert!(
        bound <= 0.5 / 255.0 + 1e-6,
        "{:?}: bound {bound}",
        lf.grid()
    );
    bound
}

#[test]
fn fast_equals_reference() {
    for projection in [Projection::Planar, Projection::full_equirect()] {
        for grid in [
            AngularGrid::new(7, 7),
            AngularGrid::new(5, 3),
            AngularGrid::new(1, 1),
            AngularGrid::new(9, 9),
            AngularGrid::new(1, 6),
        ] {
            let lf = noise_lf(grid, 61, 30, projection.clone());
            let bound = fast_bound(&lf);
            // Tiny slopes put fractions just below 1 (rounded up to the next whole pixel).
            for slope in [0.0, 0.37, -1.3, 2.9, -7.6, 25.0, 1e-6, -3e-7] {
                let r = refocus_reference(&lf, slope).unwrap();
                let f = refocus(&lf, slope).unwrap();
                let err = f.max_abs_diff(&r);
                assert!(
                    err <= bound,
                    "{projection:?} {grid:?} slope {slope}: {err} > {bound}"
                );
                // Whole-pixel shifts are exact (float rounding only).
                if slope == 0.0 {
                    assert!(err < 1e-6, "{grid:?} zero slope: {err}");
                }
            }
        }
    }
}

#[test]
fn fast_long_rows_bands_and_seams_match_the_reference() {
    // Long rows (32- and 16-sample AVX2 steps and scalar tails), more than two bands of 32
    // rows, the seam (wrapped tap copies) and the pole rows (clamped) all take part.
    let lf = noise_lf(
        AngularGrid::new(7, 7),
        1100,
        70,
        Projection::full_equirect(),
    );
    let bound = fast_bound(&lf);
    for slope in [0.0, 1.45, -3.3, 40.0] {
        let err = refocus(&lf, slope)
            .unwrap()
            .max_abs_diff(&refocus_reference(&lf, slope).unwrap());
        assert!(err <= bound, "slope {slope}: {err} > {bound}");
    }
}

#[test]
fn float_kernel_on_8_bit_views_equals_the_reference() {
    // What CPUs without AVX2 run for 8-bit views: float rounding only, on every edge case.
    for projection in [Projection::Planar, Projection::full_equirect()] {
        for (grid, w, h) in [
            (AngularGrid::new(7, 7), 75, 40),
            (AngularGrid::new(2, 5), 3, 2),
            (AngularGrid::new(1, 1), 9, 4),
        ] {
            let lf = noise_lf(grid, w, h, projection.clone());
            for slope in [0.0, 0.37, -2.9, 25.0] {
                let mut out = RgbImage::new(w, h);
                refocus_rects_f32(&lf, slope, &[PixelRect::full(w, h)], &mut out).unwrap();
                let err = out.max_abs_diff(&refocus_reference(&lf, slope).unwrap());
                assert!(
                    err < FLOAT_ERROR_BOUND,
                    "{projection:?} {grid:?} slope {slope}: {err}"
                );
            }
        }
    }
}

#[test]
fn fast_equals_reference_on_tiny_images_and_rects() {
    // Images narrower than one AVX2 step or the taps' spread, and rects that touch every edge.
    for (w, h) in [(1, 1), (2, 1), (1, 3), (5, 2), (17, 4)] {
        for projection in [Projection::Planar, Projection::full_equirect()] {
            let lf = noise_lf(AngularGrid::new(3, 5), w, h, projection.clone());
            let bound = fast_bound(&lf);
            for slope in [0.0, 0.49, -1.7, 6.2] {
                let exact = refocus_reference(&lf, slope).unwrap();
                let err = refocus(&lf, slope).unwrap().max_abs_diff(&exact);
                assert!(err <= bound, "{w}x{h} {projection:?} slope {slope}: {err}");
                let rects = [
                    PixelRect {
                        x0: 0,
                        y0: 0,
                        x1: 1,
                        y1: h,
                    },
                    PixelRect {
                        x0: w - 1,
                        y0: h - 1,
                        x1: w,
                        y1: h,
                    },
                ];
                let mut out = RgbImage::new(w, h);
                refocus_rects(&lf, slope, &rects, &mut out).unwrap();
                for r in rects {
                    for y in r.y0..r.y1 {
                        for x in r.x0..r.x1 {
                            for c in 0..3 {
                                let d = (out.pixel(x, y)[c] - exact.pixel(x, y)[c]).abs();
                                assert!(d <= bound, "{w}x{h} rect {r:?} ({x}, {y}): {d}");
                            }
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn fixed_point_sums_do_not_overflow_and_huge_grids_take_the_float_path() {
    // Full white: the largest row sums (64 x 255 x 2 = 32640 for rows of 64 views) and
    // accumulators the plan allows, for grids of 64 to 4096 views.
    for (u, v) in [
        (8, 8),
        (9, 9),
        (16, 16),
        (1, 64),
        (64, 1),
        (64, 8),
        (64, 64),
    ] {
        let (w, h) = (37, 5);
        let white = LightField::from_u8_views(
            AngularGrid::new(u, v),
            w,
            h,
            Projection::full_equirect(),
            Calibration::Uncalibrated,
            |_, _| vec![255; w * h * 3],
        )
        .unwrap();
        for slope in [0.0, 0.37, -2.2] {
            let out = refocus(&white, slope).unwrap();
            let worst = out
                .data
                .iter()
                .map(|&v| (v - 1.0).abs())
                .fold(0.0, f32::max);
            assert!(
                worst <= fast_bound(&white),
                "{u}x{v} slope {slope}: {worst}"
            );
        }
    }
    // 64 x 64 views: 64 row groups of 64 views would pass half a level, the f32 loop runs
    // (float rounding only).
    let lf = noise_lf(AngularGrid::new(64, 64), 7, 3, Projection::Planar);
    assert_eq!(fast::fixed_point_bound(&lf), None);
    assert_eq!(fast_error_bound(&lf), FLOAT_ERROR_BOUND);
    for slope in [0.0, 0.061, -0.14] {
        let err = refocus(&lf, slope)
            .unwrap()
            .max_abs_diff(&refocus_reference(&lf, slope).unwrap());
        assert!(err < FLOAT_ERROR_BOUND, "slope {slope}: {err}");
    }
    // Every grid up to 32 x 32 takes the fixed-point path (where the CPU has AVX2).
    if fast::fixed_point_bound(&noise_lf(AngularGrid::new(1, 1), 1, 1, Projection::Planar))
        .is_some()
    {
        for u in 1..=32 {
            for v in 1..=32 {
                let lf = noise_lf(AngularGrid::new(u, v), 1, 1, Projection::Planar);
                assert!(fast::fixed_point_bound(&lf).is_some(), "{u}x{v}");
            }
        }
    }
}

#[test]
fn fast_equals_reference_for_float_views() {
    let lf8 = noise_lf(AngularGrid::new(4, 4), 40, 20, Projection::full_equirect());
    let data: Vec<f32> = match lf8.views() {
        ViewData::U8(s) => s.as_slice().iter().map(|&b| b as f32 / 255.0).collect(),
        ViewData::F32(_) => unreachable!(),
    };
    let lf = LightField::new(
        lf8.grid(),
        40,
        20,
        Projection::full_equirect(),
        Calibration::Uncalibrated,
        ViewData::F32(data.into()),
        None,
    )
    .unwrap();
    for slope in [0.0, 1.7, -3.2] {
        assert!(
            refocus(&lf, slope)
                .unwrap()
                .max_abs_diff(&refocus_reference(&lf, slope).unwrap())
                < 1e-5
        );
        assert!(
            refocus(&lf, slope)
                .unwrap()
                .max_abs_diff(&refocus(&lf8, slope).unwrap())
                <= fast_bound(&lf8) + 1e-5
        );
    }
}

#[test]
fn equirect_wraps_and_planar_clamps() {
    // A shift of exactly one pixel per step: the wrapped column must come from the far edge.
    let grid = AngularGrid::new(2, 1);
    let (w, h) = (8, 2);
    let make = |projection| {
        LightField::from_u8_views(grid, w, h, projection, Calibration::Uncalibrated, |u, _| {
            (0..w * h * 3)
                .map(|i| if u == 1 { ((i / 3) % w * 30) as u8 } else { 0 })
                .collect()
        })
        .unwrap()
    };
    // slope -1 on U = 2: shifts +1 and -1 pixel; view 1 is read at x - 1.
    let erp = refocus_reference(&make(Projection::full_equirect()), -1.0).unwrap();
    assert!((erp.pixel(0, 0)[0] - (7.0 * 30.0 / 255.0) / 2.0).abs() < 1e-6);
    let planar = refocus_reference(&make(Projection::Planar), -1.0).unwrap();
    assert!(planar.pixel(0, 0)[0].abs() < 1e-6);
    for lf in [make(Projection::full_equirect()), make(Projection::Planar)] {
        for s in [-1.0, 1.0, 0.4] {
            let err = refocus(&lf, s)
                .unwrap()
                .max_abs_diff(&refocus_reference(&lf, s).unwrap());
            assert!(err < 1e-6);
        }
    }
}

#[test]
fn slope_sign_is_lftoolbox_s() {
    // LFFiltShiftSum with 3 views and Slope = 1: UVec = linspace(-0.5, 0.5, 3) * 1 * 3 =
    // [-1.5, 0, 1.5], and view s is resampled at uu + UVec(s). So with a ramp 10 x in one view
    // and zeros in the others, the output at x = 5 is 10 (5 -+ 1.5) / 3.
    let (w, h) = (16, 1);
    for (ramp_view, expected) in [(0usize, 10.0 * 3.5 / 3.0), (2, 10.0 * 6.5 / 3.0)] {
        let lf = LightField::from_u8_views(
            AngularGrid::new(3, 1),
            w,
            h,
            Projection::Planar,
            Calibration::Uncalibrated,
            |u, _| {
                (0..w * h * 3)
                    .map(|i| {
                        if u == ramp_view {
                            (i / 3 * 10) as u8
                        } else {
                            0
                        }
                    })
                    .collect()
            },
        )
        .unwrap();
        for out in [
            refocus_reference(&lf, 1.0).unwrap(),
            refocus(&lf, 1.0).unwrap(),
        ] {
            let got = out.pixel(5, 0)[0] as f64 * 255.0;
            assert!(
                (got - expected).abs() < 1e-3,
                "view {ramp_view}: {got} vs {expected}"
            );
        }
    }
}

#[test]
fn bad_slopes_are_errors_not_panics() {
    let lf = noise_lf(AngularGrid::new(3, 3), 8, 4, Projection::full_equirect());
    for s in [f64::NAN, f64::INFINITY, -1e30] {
        assert!(refocus(&lf, s).is_err());
        assert!(refocus_reference(&lf, s).is_err());
    }
    let mut small = RgbImage::new(3, 3);
    assert!(refocus_rects(&lf, 0.0, &[], &mut small).is_err());
}

#[test]
fn viewport_pixels_equal_the_full_refocus() {
    let lf = noise_lf(AngularGrid::new(5, 5), 96, 48, Projection::full_equirect());
    let full = refocus(&lf, 1.3).unwrap();
    let rects = [
        PixelRect {
            x0: 80,
            y0: 10,
            x1: 96,
            y1: 30,
        },
        PixelRect {
            x0: 0,
            y0: 10,
            x1: 12,
            y1: 30,
        },
    ];
    let mut out = RgbImage::new(96, 48);
    out.data.fill(0.25);
    refocus_rects(&lf, 1.3, &rects, &mut out).unwrap();
    for y in 0..48 {
        for x in 0..96 {
            let inside = rects.iter().any(|r| r.contains(x, y));
            let p = out.pixel(x, y);
            if inside {
                let q = full.pixel(x, y);
                for c in 0..3 {
                    assert!((p[c] - q[c]).abs() < 1e-6);
                }
            } else {
                assert_eq!(p, [0.25; 3]);
            }
        }
    }
}

/// A Lambertian fronto-parallel texture seen by a `U x V` grid with `disparity` pixels per step:
/// view `(u, v)` shows the texture at `x - disparity (u - c)` (and likewise in y).
fn shifted_texture_lf(grid: AngularGrid, w: usize, h: usize, disparity: i64) -> LightField {
    let tex = |x: i64, y: i64| -> [u8; 3] {
        let hsh = (x.wrapping_mul(73856093) ^ y.wrapping_mul(19349663)) as u64;
        let hsh = hsh.wrapping_mul(0x9e3779b97f4a7c15) >> 40;
        [
            (hsh & 255) as u8,
            ((hsh >> 8) & 255) as u8,
            ((hsh >> 16) & 255) as u8,
        ]
    };
    let (cu, cv) = ((grid.u as i64 - 1) / 2, (grid.v as i64 - 1) / 2);
    LightField::from_u8_views(
        grid,
        w,
        h,
        Projection::Planar,
        Calibration::Uncalibrated,
        |u, v| {
            let mut out = Vec::with_capacity(w * h * 3);
            for y in 0..h as i64 {
                for x in 0..w as i64 {
                    out.extend(tex(
                        x - disparity * (u as i64 - cu),
                        y - disparity * (v as i64 - cv),
                    ));
                }
            }
            out
        },
    )
    .unwrap()
}

#[test]
fn a_single_depth_refocused_at_its_depth_is_the_centre_view() {
    let grid = AngularGrid::new(5, 5);
    let (w, h, d) = (48, 40, 2);
    let lf = shifted_texture_lf(grid, w, h, d);
    let s = grid.slope_for_disparity(d as f64);
    let focused = refocus(&lf, s).unwrap();
    let centre = lf.centre_view();
    // Away from the clamped border the refocus reproduces the centre view exactly.
    let m = (d as usize) * 2 + 1;
    let (fc, cc) = (
        focused.crop(m, m, w - 2 * m, h - 2 * m),
        centre.crop(m, m, w - 2 * m, h - 2 * m),
    );
    assert!(fc.max_abs_diff(&cc) < 1e-5, "{}", fc.max_abs_diff(&cc));
    // Any other slope blurs: lower sharpness, lower PSNR.
    let off = refocus(&lf, s + 0.8)
        .unwrap()
        .crop(m, m, w - 2 * m, h - 2 * m);
    assert!(off.psnr(&cc) < 25.0);
    assert!(off.sharpness() < 0.8 * fc.sharpness());
}

/// A light field whose depth map has three layers (left, middle, right thirds), calibrated.
fn layered_lf() -> LightField {
    let (w, h) = (120, 60);
    let mut lf = noise_lf(AngularGrid::new(5, 5), w, h, Projection::full_equirect());
    let values = (0..w * h)
        .map(|i| match (i % w) * 3 / w {
            0 => 1.0,
            1 => 2.0,
            _ => 4.0,
        })
        .collect();
    lf.set_depth(Some(
        DepthMap::new(w, h, values, DepthKind::Distance).unwrap(),
    ))
    .unwrap();
    lf.set_calibration(Calibration::InverseDepth {
        scale_px_m: -4.0,
        offset_px: 0.0,
    });
    lf
}

#[test]
fn engine_hits_cached_depths_and_renders_misses() {
    let lf = layered_lf();
    let settings = PolicySettings {
        cache_size: 3,
        ..Default::default()
    };
    let mut engine = RefocusEngine::new(lf.clone(), settings).unwrap();
    assert_eq!(engine.cache().states().len(), 3);
    // Each third of the panorama sits exactly on a slice: hits.
    for x in [10.5, 60.5, 110.5] {
        let r = engine
            .request(&RefocusRequest::at_pixel(x, 30.5, glam::DQuat::IDENTITY))
            .unwrap();
        let CacheOutcome::Hit { slice } = r.outcome else {
            panic!("expected a hit at x = {x}")
        };
        let z = lf.depth().unwrap().get(x as usize, 30);
        let want = lf
            .calibration()
            .slope_for_depth(lf.grid(), z as f64)
            .unwrap();
        assert!((r.slope - want).abs() < 1e-3, "{} vs {want}", r.slope);
        assert!(r.depth_deviation <= DEFAULT_TOLERANCE);
        assert!(r.image.max_abs_diff(&refocus(&lf, r.slope).unwrap()) < 1e-6);
        assert!(r.viewport.is_empty());
        let _ = slice;
    }
    // A depth between the slices misses and renders the viewport at the exact slope.
    let n = 0.3;
    let head = crate::panorama::head_from_lonlat_deg(20.0, 5.0, 0.0);
    let (base, _) = policy::nearest_ready(engine.cache().states(), n).unwrap();
    let base_img = engine.cache().images()[base].clone();
    let exact = refocus(&lf, engine.slope_range().slope(n)).unwrap();
    let r = engine.request_depth(n, head).unwrap();
    assert_eq!(r.outcome, CacheOutcome::Miss);
    assert_viewport_over(&r, &exact, &base_img, "proposed");
}

#[test]
fn tolerance_decides_hit_or_miss() {
    let lf = layered_lf();
    let mut engine = RefocusEngine::new(
        lf,
        PolicySettings {
            cache_size: 3,
            ..Default::default()
        },
    )
    .unwrap();
    let n0 = engine.cache().states()[1].normalized_depth;
    let id = glam::DQuat::IDENTITY;
    assert!(matches!(
        engine.request_depth(n0 + 0.004, id).unwrap().outcome,
        CacheOutcome::Hit { slice: 1 }
    ));
    assert_eq!(
        engine.request_depth(n0 + 0.006, id).unwrap().outcome,
        CacheOutcome::Miss
    );
    engine.set_tolerance(0.01);
    assert!(matches!(
        engine.request_depth(n0 + 0.006, id).unwrap().outcome,
        CacheOutcome::Hit { slice: 1 }
    ));
}

#[test]
fn baseline_mode_refocuses_the_whole_panorama() {
    let lf = layered_lf();
    let settings = PolicySettings {
        mode: RefocusMode::Baseline,
        ..Default::default()
    };
    let mut engine = RefocusEngine::new(lf.clone(), settings).unwrap();
    assert!(engine.cache().states().is_empty());
    let r = engine
        .request(&RefocusRequest {
            target: GazeTarget::Head(glam::DVec3::NEG_Z),
            head: crate::panorama::head_from_lonlat_deg(-100.0, 0.0, 0.0),
        })
        .unwrap();
    assert_eq!(r.outcome, CacheOutcome::Uncached);
    // Yaw -100 looks left of centre: the left third (x < 40) at 1 m.
    assert!(r.pixel.0 < 40, "{:?}", r.pixel);
    let want = lf.calibration().slope_for_depth(lf.grid(), 1.0).unwrap();
    assert!((r.slope - want).abs() < 1e-6);
    assert!(r.image.max_abs_diff(&refocus(&lf, want).unwrap()) < 1e-6);
}

#[test]
fn uncalibrated_or_depthless_fields_are_refused_with_a_reason() {
    let lf = noise_lf(AngularGrid::new(3, 3), 8, 4, Projection::Planar);
    let err = RefocusEngine::new(lf, PolicySettings::default())
        .err()
        .unwrap();
    assert!(err.to_string().contains("no depth map"), "{err}");
}

#[test]
fn consecutive_misses_leave_no_stale_viewport() {
    let lf = layered_lf();
    for mode in [RefocusMode::Proposed, RefocusMode::ViewportOnly] {
        let settings = PolicySettings {
            cache_size: 3,
            mode,
            ..Default::default()
        };
        let mut engine = RefocusEngine::new(lf.clone(), settings).unwrap();
        let background = match policy::nearest_ready(engine.cache().states(), 0.3) {
            Some((i, _)) => engine.cache().images()[i].clone(),
            None => policy::centre_background(&lf).unwrap(),
        };
        let exact = refocus(&lf, engine.slope_range().slope(0.3)).unwrap();
        let left = crate::panorama::head_from_lonlat_deg(-90.0, 0.0, 0.0);
        let right = crate::panorama::head_from_lonlat_deg(90.0, 0.0, 0.0);
        engine.request_depth(0.31, left).unwrap();
        let r = engine.request_depth(0.3, right).unwrap();
        assert_ne!(r.outcome, CacheOutcome::Hit { slice: 0 });
        assert_viewport_over(&r, &exact, &background, &format!("{mode:?}"));
    }
}

#[test]
fn gaze_outside_the_image_is_an_error() {
    let settings = PolicySettings {
        cache_size: 3,
        ..Default::default()
    };
    let mut engine = RefocusEngine::new(layered_lf(), settings).unwrap();
    let id = glam::DQuat::IDENTITY;
    for (x, y) in [(-1.0, 5.0), (121.0, 5.0), (5.0, f64::NAN)] {
        let e = engine
            .request(&RefocusRequest::at_pixel(x, y, id))
            .unwrap_err();
        assert!(
            matches!(e, LfError::Refocus(RefocusError::PixelOutside { .. })),
            "({x}, {y}): {e}"
        );
    }
    assert!(
        engine
            .request(&RefocusRequest::at_pixel(119.9, 59.9, id))
            .is_ok()
    );
}

/// Inside the response's viewport the image is `exact`; everywhere else it is `background`.
fn assert_viewport_over(r: &Refocused<'_>, exact: &RgbImage, background: &RgbImage, label: &str) {
    for y in 0..exact.height {
        for x in 0..exact.width {
            let inside = r.viewport.iter().any(|v| v.contains(x, y));
            let want = if inside {
                exact.pixel(x, y)
            } else {
                background.pixel(x, y)
            };
            let got = r.image.pixel(x, y);
            for c in 0..3 {
                assert!(
                    (got[c] - want[c]).abs() < 1e-5,
                    "{label} ({x}, {y}) inside {inside}"
                );
            }
        }
    }
}

#[test]
fn aperture_zero_is_the_centre_view_shifted_and_inf_is_the_full_refocus() {
    let grid = AngularGrid::new(5, 5);
    let lf = noise_lf(grid, 23, 11, Projection::full_equirect());
    // Radius 0: only the centre view, whose Eq. 2.4 shift is zero at any slope.
    let centre = refocus_reference_aperture(&lf, 1.7, 0.0).unwrap();
    assert!(centre.max_abs_diff(&lf.centre_view()) < 1e-6);
    // Radius >= 2 covers the whole 5x5 grid.
    let full = refocus_reference(&lf, -0.8).unwrap();
    assert!(
        refocus_reference_aperture(&lf, -0.8, 2.0)
            .unwrap()
            .max_abs_diff(&full)
            < 1e-7
    );
    // Radius 1 at slope 0: the mean of the 3x3 central views.
    let inner = refocus_reference_aperture(&lf, 0.0, 1.0).unwrap();
    let (x, y, c) = (7, 4, 1);
    let mean = (1..4)
        .flat_map(|v| (1..4).map(move |u| (u, v)))
        .map(|(u, v)| lf.view_image(u, v).pixel(x, y)[c] as f64)
        .sum::<f64>()
        / 9.0;
    assert!((inner.pixel(x, y)[c] as f64 - mean).abs() < 1e-6);
    assert!(in_aperture(grid, 1, 3, 1.0) && !in_aperture(grid, 0, 2, 1.0));
    assert!(refocus_reference_aperture(&lf, 0.0, -1.0).is_err());
    assert!(refocus_reference_aperture(&lf, 0.0, f64::NAN).is_err());
}
