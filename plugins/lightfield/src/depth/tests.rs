use super::*;
use crate::lightfield::{Calibration, Projection};
use crate::render::{Camera, LightFieldCamera, RenderOptions, Scene, render_light_field};
use crate::test_support::TempDir;

/// A smooth texture with detail at several scales (luma-only structure in every channel).
fn texture(x: f64, y: f64) -> [f64; 3] {
    let t = 0.5
        + 0.18 * (0.9 * x).sin() * (0.7 * y).cos()
        + 0.12 * (0.31 * x + 0.17 * y).sin()
        + 0.08 * (1.7 * x - 1.3 * y).cos();
    [t, 0.8 * t + 0.1, 0.6 * t + 0.2]
}

/// A planar field of a fronto-parallel textured plane of disparity `d`: view `(u, v)` at
/// `(x, y)` shows the centre's `(x - d (u - c_u), y - d (v - c_v))`.
fn plane_field(
    grid: AngularGrid,
    w: usize,
    h: usize,
    d: f64,
    projection: Projection,
) -> LightField {
    let (cu, cv) = ((grid.u as f64 - 1.0) / 2.0, (grid.v as f64 - 1.0) / 2.0);
    LightField::from_u8_views(grid, w, h, projection, Calibration::Uncalibrated, |u, v| {
        let mut out = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let xs = x as f64 + 0.5 - d * (u as f64 - cu);
                let ys = y as f64 + 0.5 - d * (v as f64 - cv);
                out.extend(texture(xs, ys).map(|c| (c * 255.0).round().clamp(0.0, 255.0) as u8));
            }
        }
        out
    })
    .unwrap()
}

fn median_error(est: &DepthEstimate, truth: f32) -> f64 {
    crate::stats::median(
        est.disparity
            .values
            .iter()
            .map(|&e| (e - truth).abs() as f64),
    )
}

#[test]
fn a_fronto_parallel_plane_has_its_disparity_in_this_modules_sign() {
    for (grid, d) in [
        (AngularGrid::new(5, 5), -0.7f32),
        (AngularGrid::new(5, 5), 1.3),
        (AngularGrid::new(4, 4), 0.45),
        (AngularGrid::new(7, 1), -1.1),
    ] {
        let lf = plane_field(grid, 64, 48, d as f64, Projection::Planar);
        let opts = DepthOptions {
            range: Some([-2.0, 2.0]),
            ..Default::default()
        };
        let est = estimate_disparity(&lf, &opts, None).unwrap();
        let truth = vec![d; 64 * 48];
        let e = disparity_errors(&est.disparity.values, &truth, None).unwrap();
        assert!(
            median_error(&est, d) < 0.02 && e.badpix_007 < 2.0,
            "{grid:?} d = {d}: {e:?}"
        );
        assert_eq!(est.views.used, grid.len());
        assert!(!est.range_estimated);
    }
}

#[test]
fn the_estimated_range_holds_the_scene_and_the_estimate_is_as_good() {
    let lf = plane_field(AngularGrid::new(5, 5), 96, 64, -1.6, Projection::Planar);
    let est = estimate_disparity(&lf, &DepthOptions::default(), None).unwrap();
    assert!(est.range_estimated);
    let [lo, hi] = est.range;
    assert!(
        lo < -1.6 && hi > -1.6 && hi - lo < 3.0,
        "range {lo} .. {hi}"
    );
    assert!(median_error(&est, -1.6) < 0.02);
}

#[test]
fn a_full_panorama_wraps_at_its_seam() {
    // The texture is periodic over the width, so the plane is seamless across longitude 180.
    let (w, h) = (128usize, 48usize);
    let period = w as f64 / (2.0 * std::f64::consts::PI);
    let grid = AngularGrid::new(5, 3);
    let d = 1.2;
    let (cu, cv) = (2.0, 1.0);
    let lf = LightField::from_u8_views(
        grid,
        w,
        h,
        Projection::full_equirect(),
        Calibration::Uncalibrated,
        |u, v| {
            let mut out = Vec::with_capacity(w * h * 3);
            for y in 0..h {
                for x in 0..w {
                    let xs = (x as f64 + 0.5 - d * (u as f64 - cu)) / period;
                    let ys = y as f64 + 0.5 - d * (v as f64 - cv);
                    let t = 0.5
                        + 0.2 * (7.0 * xs).sin() * (0.6 * ys).cos()
                        + 0.15 * (13.0 * xs + 0.3 * ys).cos();
                    out.extend([t, t, t].map(|c| (c * 255.0).round() as u8));
                }
            }
            out
        },
    )
    .unwrap();
    let opts = DepthOptions {
        range: Some([-2.0, 2.0]),
        ..Default::default()
    };
    let est = estimate_disparity(&lf, &opts, None).unwrap();
    // Columns at the seam, where a clamped sweep would lose the outer views.
    let seam: Vec<f32> = (0..h)
        .flat_map(|y| [0usize, 1, w - 2, w - 1].map(|x| est.disparity.get(x, y)))
        .collect();
    let truth = vec![d as f32; seam.len()];
    let e = disparity_errors(&seam, &truth, None).unwrap();
    assert!(e.badpix_007 < 5.0, "seam columns: {e:?}");
}

#[test]
fn vignetted_and_black_corner_views_are_matched_or_dropped() {
    // A lenslet-like 7x7 field: outer views darker (vignetting), the corners' pixels black
    // outside a circle, and the four corner views nearly all black.
    let grid = AngularGrid::new(7, 7);
    let (w, h, d) = (64usize, 48usize, -0.8);
    let clean = plane_field(grid, w, h, d, Projection::Planar);
    let ViewData::U8(store) = clean.views() else {
        unreachable!()
    };
    let mut samples = store.as_slice().to_vec();
    let n = w * h * 3;
    for v in 0..7 {
        for u in 0..7 {
            let ring = ((u as f64 - 3.0).abs()).max((v as f64 - 3.0).abs());
            let gain = 1.0 - 0.12 * ring;
            let corner = (u == 0 || u == 6) && (v == 0 || v == 6);
            let view = &mut samples[grid.index(u, v) * n..][..n];
            for (p, px) in view.chunks_exact_mut(3).enumerate() {
                let (x, y) = (
                    (p % w) as f64 - w as f64 / 2.0,
                    (p / w) as f64 - h as f64 / 2.0,
                );
                let black = corner || x * x + y * y > (0.55 * w as f64).powi(2);
                for c in px {
                    *c = if black {
                        0
                    } else {
                        (*c as f64 * gain).round() as u8
                    };
                }
            }
        }
    }
    let lf = LightField::new(
        grid,
        w,
        h,
        Projection::Planar,
        Calibration::Uncalibrated,
        ViewData::U8(samples.into()),
        None,
    )
    .unwrap();
    let opts = DepthOptions {
        range: Some([-2.0, 2.0]),
        ..Default::default()
    };
    let est = estimate_disparity(&lf, &opts, None).unwrap();
    let dropped: Vec<(usize, usize)> = est.views.dropped.iter().map(|(uv, _)| *uv).collect();
    assert_eq!(dropped, vec![(0, 0), (6, 0), (0, 6), (6, 6)]);
    // Outer ring views needed a gain of 1 / (1 - 0.36).
    let g = est.views.gains[grid.index(6, 3)];
    assert!((g - 1.0 / 0.64).abs() < 0.03, "gain {g}");
    // The black image corners are invalid in the estimate, the rest is right.
    assert!(est.disparity.get(0, 0).is_nan() && est.confidence[0] == 0.0);
    let valid: Vec<f32> = est
        .disparity
        .values
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let e = disparity_errors(&valid, &vec![d as f32; valid.len()], None).unwrap();
    assert!(e.badpix_007 < 5.0, "{e:?}");
}

/// A render of `scene` by a `grid` array of `base` cameras `baseline_m` apart, `spp x spp`
/// samples per pixel (one sample aliases the scenes' fine textures, which real optics do not).
fn render(
    scene: &Scene,
    base: Camera,
    grid: AngularGrid,
    baseline_m: f64,
    spp: usize,
) -> LightField {
    let cam = LightFieldCamera {
        base,
        grid,
        baseline_m,
    };
    let opts = RenderOptions {
        samples_per_axis: spp,
        ..Default::default()
    };
    render_light_field(scene, &cam, &opts).unwrap()
}

/// HCI metrics of the default estimate of a render against its exact disparity, over all
/// pixels and over the confident half.
fn measured(lf: &LightField) -> (DisparityErrors, DisparityErrors) {
    let est = estimate_disparity(lf, &DepthOptions::default(), None).unwrap();
    let truth = exact_disparity(lf).unwrap();
    errors_all_and_confident(&est.disparity.values, &est.confidence, &truth).unwrap()
}

#[test]
fn rendered_scenes_are_estimated_within_the_stated_badpix() {
    // The lab through a 7x7 pinhole array (disparities -0.4 .. -2 px per step) and the lab
    // panorama (5x5, equirectangular, 1.9 degrees per pixel): BadPix0.07 against the
    // renderer's exact disparity. Measured: perspective 13.6 % of all pixels, 0.7 % of the
    // confident half; panorama (192 px across the whole sphere) 28.9 % and 15.9 %.
    let persp = render(
        &Scene::lab(),
        Camera::perspective(96, 64, 60.0),
        AngularGrid::new(7, 7),
        0.02,
        2,
    );
    let cam = LightFieldCamera::lab_panorama(AngularGrid::new(5, 5), 192, 96);
    let opts = RenderOptions {
        samples_per_axis: 3,
        ..Default::default()
    };
    let erp = render_light_field(&Scene::lab(), &cam, &opts).unwrap();
    for (name, lf, all_bound, confident_bound) in [
        ("perspective", &persp, 28.0, 10.0),
        ("panorama", &erp, 40.0, 20.0),
    ] {
        let (all, confident) = measured(lf);
        eprintln!("{name}: all {all:?}\n{name}: confident {confident:?}");
        assert!(
            all.badpix_007 < all_bound && confident.badpix_007 < confident_bound,
            "{name}: all {all:?}, confident {confident:?}"
        );
        assert!(confident.badpix_007 <= all.badpix_007);
    }
}

#[test]
fn exact_disparity_follows_the_calibration() {
    let lf = render(
        &Scene::planes(),
        Camera::perspective(32, 24, 60.0),
        AngularGrid::new(3, 3),
        0.05,
        1,
    );
    let Calibration::InverseDepth { scale_px_m, .. } = *lf.calibration() else {
        panic!("the renderer calibrates")
    };
    let z = lf.depth().unwrap();
    let d = exact_disparity(&lf).unwrap();
    for (dz, dd) in z.values.iter().zip(&d) {
        assert!((scale_px_m / *dz as f64 - *dd as f64).abs() < 1e-4);
    }
}

#[test]
fn hci_metrics_count_as_the_benchmark_does() {
    let truth = [0.0f32, 0.0, 0.0, 0.0, f32::NAN];
    let est = [0.005f32, 0.02, 0.05, f32::NAN, 3.0];
    let e = disparity_errors(&est, &truth, None).unwrap();
    assert_eq!((e.pixels, e.missing), (4, 1));
    assert_eq!(e.badpix_007, 25.0); // only the missing one
    assert_eq!(e.badpix_003, 50.0);
    assert_eq!(e.badpix_001, 75.0);
    let mse = (0.005f64.powi(2) + 0.02f64.powi(2) + 0.05f64.powi(2)) / 3.0 * 100.0;
    assert!((e.mse_x100 - mse).abs() < 1e-6);
    let mask = [true, false, false, false, true];
    assert_eq!(
        disparity_errors(&est, &truth, Some(&mask)).unwrap().pixels,
        1
    );
    assert!(disparity_errors(&est[..2], &truth, None).is_err());
}

#[test]
fn bad_options_and_fields_are_refused_with_the_field_named() {
    let lf = plane_field(AngularGrid::new(3, 3), 16, 12, 0.5, Projection::Planar);
    for (opts, field) in [
        (
            DepthOptions {
                steps: 1,
                ..Default::default()
            },
            "steps",
        ),
        (
            DepthOptions {
                radius: 1000,
                ..Default::default()
            },
            "radius",
        ),
        (
            DepthOptions {
                epsilon: 0.0,
                ..Default::default()
            },
            "epsilon",
        ),
        (
            DepthOptions {
                truncation: f32::NAN,
                ..Default::default()
            },
            "truncation",
        ),
        (
            DepthOptions {
                range: Some([1.0, -1.0]),
                ..Default::default()
            },
            "range",
        ),
    ] {
        let e = estimate_disparity(&lf, &opts, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("`{field}`")), "{e}");
    }
    let one = plane_field(AngularGrid::new(1, 1), 16, 12, 0.0, Projection::Planar);
    let e = estimate_disparity(&one, &DepthOptions::default(), None).unwrap_err();
    assert!(e.to_string().contains("at least two views"), "{e}");
}

#[test]
fn estimates_are_cached_and_given_depth_is_kept() {
    let dir = TempDir::new("depth-cache");
    let lf = plane_field(AngularGrid::new(3, 3), 32, 24, 0.6, Projection::Planar);
    let opts = DepthOptions::default();
    let ticks = std::sync::atomic::AtomicU64::new(0);
    let tick = |n: u64| {
        ticks.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    };
    let (a, ca, used) = cached_estimate_in(dir.path(), &lf, &opts, Some(&tick)).unwrap();
    assert!(matches!(used, CacheUse::Rendered(_)));
    assert_eq!(ticks.into_inner(), progress_total(&lf, &opts));
    let (b, cb, used) = cached_estimate_in(dir.path(), &lf, &opts, None).unwrap();
    assert!(matches!(used, CacheUse::Hit(_)));
    assert_eq!((a, ca), (b, cb));
    // Another field, another entry.
    let other = plane_field(AngularGrid::new(3, 3), 32, 24, -0.6, Projection::Planar);
    assert_ne!(
        estimate_cache_paths(dir.path(), &lf, &opts),
        estimate_cache_paths(dir.path(), &other, &opts)
    );
    // A field with a depth map keeps it.
    let mut given = crate::test_support::two_depth_field(AngularGrid::new(2, 2), 8, 4, 0.5, -0.5);
    let before = given.depth().cloned();
    assert_eq!(ensure_depth(&mut given, None).unwrap(), DepthSource::Given);
    assert_eq!(given.depth().cloned(), before);
}

/// Mean squared Laplacian of the luma in a `2r x 2r` window at `(cx, cy)`: local contrast,
/// which defocus lowers.
fn local_contrast(img: &crate::image::RgbImage, (cx, cy): (usize, usize), r: usize) -> f64 {
    let luma = crate::metrics::luma(img);
    let at = |x: usize, y: usize| luma[y * img.width + x];
    let mut sum = 0.0;
    let mut n = 0;
    for y in cy - r..cy + r {
        for x in cx - r..cx + r {
            let lap = 4.0 * at(x, y) - at(x - 1, y) - at(x + 1, y) - at(x, y - 1) - at(x, y + 1);
            sum += lap * lap;
            n += 1;
        }
    }
    sum / n as f64
}

#[test]
fn refocusing_the_real_capture_at_the_estimate_sharpens_each_region() {
    let Some(dir) = crate::test_data::real_data("lytro_2067") else {
        return;
    };
    let lf = crate::io::read_light_field(&dir).unwrap();
    let est = estimate_disparity(&lf, &DepthOptions::default(), None).unwrap();
    // The dinosaur's head (near), its back plates (middle), the fence behind (far).
    let regions = [(100usize, 200usize), (330, 90), (470, 40)];
    let mut slopes = Vec::new();
    for &(cx, cy) in &regions {
        let r = 12;
        let d = crate::stats::median(
            (cy - r..cy + r)
                .flat_map(|y| (cx - r..cx + r).map(move |x| (x, y)))
                .map(|(x, y)| est.disparity.get(x, y) as f64),
        );
        let slope = lf.grid().slope_for_disparity(d);
        let far = if slope < 0.0 {
            slope + 1.5
        } else {
            slope - 1.5
        };
        let sharp = local_contrast(&crate::refocus::refocus(&lf, slope).unwrap(), (cx, cy), r);
        let blurred = local_contrast(&crate::refocus::refocus(&lf, far).unwrap(), (cx, cy), r);
        eprintln!(
            "region ({cx}, {cy}): slope {slope:.3} contrast {sharp:.3e}, at {far:.3}: {blurred:.3e}"
        );
        assert!(
            sharp > 1.3 * blurred,
            "region ({cx}, {cy}): contrast {sharp:.3e} at the estimated slope {slope:.3}, \
             {blurred:.3e} at {far:.3}"
        );
        slopes.push(slope);
    }
    // The regions are at different depths.
    assert!(
        slopes[0] < slopes[1] - 0.2 && slopes[1] < slopes[2] - 0.2,
        "{slopes:?}"
    );
}
