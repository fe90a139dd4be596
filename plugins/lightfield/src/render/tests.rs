use super::*;
use crate::lightfield::{AngularGrid, Projection};
use crate::panorama;
use crate::{LfError, RgbImage};
use glam::DQuat;
use std::f64::consts::{PI, TAU};
use std::sync::atomic::{AtomicU64, Ordering};

fn plane_scene(z: f64, texture: Texture) -> Scene {
    Scene {
        objects: vec![Object {
            name: "plane".into(),
            shape: Shape::Plane {
                point: DVec3::new(0.0, 0.0, -z),
                normal: DVec3::Z,
                u_axis: DVec3::X,
                half_extents: None,
            },
            texture,
        }],
        background: [0.0, 0.0, 0.0],
    }
}

fn sphere_scene(centre: DVec3, radius: f64, texture: Texture) -> Scene {
    Scene {
        objects: vec![Object {
            name: "sphere".into(),
            shape: Shape::Sphere { centre, radius },
            texture,
        }],
        background: [0.0, 0.0, 0.0],
    }
}

fn detailed(size_m: f64) -> Texture {
    Texture::Detailed {
        size_m,
        a: [0.9, 0.8, 0.3],
        b: [0.2, 0.3, 0.7],
        line: [0.05, 0.05, 0.05],
        seed: 3,
    }
}

/// Deterministic pseudo-random numbers in `[-1, 1)`.
fn lcg(rng: &mut crate::stats::SeededRng) -> f64 {
    rand::RngExt::random_range(rng, -1.0..1.0)
}

fn opts() -> RenderOptions<'static> {
    RenderOptions::default()
}

#[test]
fn perspective_depth_is_forward_and_equirect_depth_is_radial() {
    let z = 2.0;
    let scene = plane_scene(z, Texture::Solid { colour: [0.5; 3] });
    let cam = Camera::perspective(64, 48, 90.0);
    let r = render(&scene, &cam, &opts());
    assert!(r.depth.values.iter().all(|&d| (d as f64 - z).abs() < 1e-6));
    // Along a known oblique ray, the hit distance is radial.
    let (o, d) = cam.pixel_ray(0.5, 0.5);
    let hit = scene.intersect(o, d).unwrap();
    assert!((hit.point.z + z).abs() < 1e-12);
    assert!((hit.t - z / -d.z).abs() < 1e-12);
    assert!((hit.normal - DVec3::Z).length() < 1e-12);

    let erp = Camera::full_equirect(128, 64);
    let r = render(&scene, &erp, &opts());
    let geo = panorama::Equirect::full(128, 64);
    for (x, y) in [(64, 32), (70, 30), (50, 40), (80, 20)] {
        let dir = geo.pixel_to_direction(DVec2::new(x as f64 + 0.5, y as f64 + 0.5));
        let expected = z / -dir.z;
        let got = r.depth.get(x, y) as f64;
        assert!(
            (got - expected).abs() < 1e-5 * expected,
            "{x},{y}: {got} vs {expected}"
        );
    }
    // Looking backwards misses the plane: infinite depth and background colour.
    assert_eq!(r.depth.get(0, 32), f32::INFINITY);
    assert_eq!(r.image.pixel(0, 32), [0.0; 3]);

    // A sphere straight ahead: its near surface at centre distance minus radius.
    let s = sphere_scene(
        DVec3::new(0.0, 0.0, -3.0),
        1.0,
        Texture::Solid { colour: [1.0; 3] },
    );
    let hit = s
        .intersect(DVec3::ZERO, DVec3::new(0.0, 0.0, -5.0))
        .unwrap();
    assert!((hit.t - 2.0).abs() < 1e-12 && (hit.normal - DVec3::Z).length() < 1e-12);
    // Off axis, radial vs forward depth differ by the cosine.
    let d = DVec3::new(0.2, 0.1, -1.0).normalize();
    let hit = s.intersect(DVec3::ZERO, d).unwrap();
    let b = d.dot(DVec3::new(0.0, 0.0, -3.0));
    let t = b - (b * b - 9.0 + 1.0).sqrt();
    assert!((hit.t - t).abs() < 1e-12);
    assert!(((hit.point - DVec3::new(0.0, 0.0, -3.0)).length() - 1.0).abs() < 1e-12);
}

#[test]
fn equirect_camera_uses_the_gaze_convention() {
    let cam = Camera::full_equirect(96, 48);
    let geo = panorama::Equirect::full(96, 48);
    for y in 0..48 {
        for x in 0..96 {
            let p = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            let (o, d) = cam.pixel_ray(p.x, p.y);
            assert_eq!(o, DVec3::ZERO);
            assert!((d - geo.pixel_to_direction(p)).length() < 1e-15);
        }
    }
    // Rotated: the orientation maps camera directions to world directions.
    let q = panorama::head_from_lonlat_deg(30.0, 10.0, 0.0);
    let cam = cam.with_pose(DVec3::new(0.1, 0.0, 0.0), q);
    let (_, d) = cam.pixel_ray(48.0, 24.0);
    assert!((d - q * DVec3::NEG_Z).length() < 1e-12);
    assert_eq!(cam.projection(), Projection::full_equirect());
}

#[test]
fn sphere_silhouette_is_where_the_tangent_cone_says() {
    let (w, h, f) = (201, 101, 100.0);
    let cam = Camera::Perspective {
        position: DVec3::ZERO,
        orientation: DQuat::IDENTITY,
        width: w,
        height: h,
        focal_px: [f, f],
        principal_px: [w as f64 / 2.0, h as f64 / 2.0],
    };
    let scene = sphere_scene(DVec3::new(0.0, 0.0, -5.0), 1.0, detailed(0.1));
    let r = render(&scene, &cam, &opts());
    // Tangent cone half-angle asin(1/5): silhouette radius f tan(asin(0.2)) pixels.
    let radius_px = f * 0.2 / (1.0f64 - 0.04).sqrt();
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    let mut checked = 0;
    for y in 0..h {
        for x in 0..w {
            // Radius of the silhouette is not exact in pixel space for off-centre pixels of a
            // perspective image: use the exact cone test instead.
            let (_, d) = cam.pixel_ray(x as f64 + 0.5, y as f64 + 0.5);
            let cos = d.dot(DVec3::NEG_Z);
            let margin = (cos - (1.0f64 - 0.04).sqrt()).abs();
            if margin < 1e-4 {
                continue;
            }
            let inside = cos > (1.0f64 - 0.04).sqrt();
            assert_eq!(r.depth.get(x, y).is_finite(), inside, "pixel {x},{y}");
            checked += 1;
        }
    }
    assert!(checked > w * h - 20);
    // On the centre row the silhouette is at cx +- radius_px.
    let row = (cy - 0.5) as usize;
    let hits: Vec<usize> = (0..w)
        .filter(|&x| r.depth.get(x, row).is_finite())
        .collect();
    let left = *hits.first().unwrap() as f64;
    let right = *hits.last().unwrap() as f64 + 1.0;
    assert!((cx - left - radius_px).abs() < 1.0 && (right - cx - radius_px).abs() < 1.0);
    // The depth at the centre pixel is 4 m (forward).
    assert!((r.depth.get(100, 50) as f64 - 4.0).abs() < 1e-3);
}

#[test]
fn box_rotation_follows_from_rotation_y() {
    let make = |yaw_deg: f64, half: DVec3| Scene {
        objects: vec![Object {
            name: "box".into(),
            shape: Shape::Box {
                centre: DVec3::new(0.0, 0.0, -4.0),
                half_size: half,
                yaw_deg,
            },
            texture: Texture::Solid { colour: [1.0; 3] },
        }],
        background: [0.0; 3],
    };
    // A slab thin in z; rotated 90 degrees its long x side lies along z.
    let slab = DVec3::new(1.0, 1.0, 0.1);
    let hit = make(0.0, slab)
        .intersect(DVec3::ZERO, DVec3::NEG_Z)
        .unwrap();
    assert!((hit.t - 3.9).abs() < 1e-12);
    let hit = make(90.0, slab)
        .intersect(DVec3::ZERO, DVec3::NEG_Z)
        .unwrap();
    assert!((hit.t - 3.0).abs() < 1e-12);
    // A unit cube at 45 degrees shows its edge: distance 4 - sqrt(2) / 2.
    let cube = DVec3::splat(0.5);
    let hit = make(45.0, cube)
        .intersect(DVec3::ZERO, DVec3::NEG_Z)
        .unwrap();
    assert!((hit.t - (4.0 - 0.5 * 2f64.sqrt())).abs() < 1e-12);
    // At 30 degrees the ray meets the face whose outward normal is R_y(30) * +z.
    let yaw = 30f64.to_radians();
    let hit = make(30.0, cube)
        .intersect(DVec3::ZERO, DVec3::NEG_Z)
        .unwrap();
    let n = DQuat::from_rotation_y(yaw) * DVec3::Z;
    assert!((hit.normal - n).length() < 1e-12, "{}", hit.normal);
    assert!((hit.t - (4.0 - 0.5 / yaw.cos())).abs() < 1e-12);
    // A ray from the side hits the face whose normal is R_y(30) * (+x or -x), turned towards it.
    let d = DVec3::new(-1.0, 0.0, 0.0);
    let hit = make(30.0, cube)
        .intersect(DVec3::new(3.0, 0.0, -4.0), d)
        .unwrap();
    let nx = DQuat::from_rotation_y(yaw) * DVec3::X;
    assert!((hit.normal - nx).length() < 1e-12, "{}", hit.normal);
    assert!((hit.t - (3.0 - 0.5 / yaw.cos())).abs() < 1e-12);
    // From inside the box the exit face is hit.
    let hit = make(0.0, cube)
        .intersect(DVec3::new(0.0, 0.0, -4.0), DVec3::Y)
        .unwrap();
    assert!((hit.t - 0.5).abs() < 1e-12 && (hit.normal - DVec3::NEG_Y).length() < 1e-12);
}

#[test]
fn rectangles_are_bounded_and_textures_follow_the_axes() {
    let scene = Scene {
        objects: vec![Object {
            name: "rect".into(),
            shape: Shape::Plane {
                point: DVec3::new(0.0, 0.0, -2.0),
                normal: DVec3::new(0.0, 0.0, 3.0),
                u_axis: DVec3::new(2.0, 0.0, 0.5),
                half_extents: Some([0.5, 0.25]),
            },
            texture: Texture::Checker {
                size_m: 0.1,
                a: [1.0; 3],
                b: [0.0; 3],
            },
        }],
        background: [0.5; 3],
    };
    let hit = scene
        .intersect(DVec3::ZERO, DVec3::new(0.49, 0.0, -2.0))
        .unwrap();
    assert!((hit.surface_m - DVec2::new(0.49, 0.0)).length() < 1e-12);
    assert!(
        scene
            .intersect(DVec3::ZERO, DVec3::new(0.51, 0.0, -2.0))
            .is_none()
    );
    let hit = scene
        .intersect(DVec3::ZERO, DVec3::new(0.0, 0.24, -2.0))
        .unwrap();
    assert!(
        (hit.surface_m - DVec2::new(0.0, 0.24)).length() < 1e-12,
        "t axis is up"
    );
    assert!(
        scene
            .intersect(DVec3::ZERO, DVec3::new(0.0, 0.26, -2.0))
            .is_none()
    );
    // Checker squares: (0.05, 0.05) is square (0, 0) = a; (0.15, 0.05) is b. Shading: a facing
    // normal +z.
    let k = AMBIENT + DIFFUSE * light_direction().z as f32;
    let c = scene
        .intersect(DVec3::ZERO, DVec3::new(0.05, 0.05, -2.0))
        .unwrap()
        .colour;
    assert!((c[0] - k).abs() < 1e-6);
    let c = scene
        .intersect(DVec3::ZERO, DVec3::new(0.15, 0.05, -2.0))
        .unwrap()
        .colour;
    assert_eq!(c, [0.0; 3]);
}

#[test]
fn textures_are_deterministic_and_in_range() {
    let mut seed = crate::stats::seeded_rng(5);
    for _ in 0..2000 {
        let (x, y) = (lcg(&mut seed) * 100.0, lcg(&mut seed) * 100.0);
        let n = fbm(x, y, 5, 9);
        assert!((0.0..1.0).contains(&n));
        assert_eq!(n, fbm(x, y, 5, 9));
        let c = detailed(0.2).eval(x, y);
        assert!(c.iter().all(|v| (0.0..=1.0).contains(v)));
    }
    // Value noise is continuous across lattice lines and takes the hashed value on them.
    let a = value_noise(3.0 - 1e-9, 0.5, 1);
    let b = value_noise(3.0 + 1e-9, 0.5, 1);
    assert!((a - b).abs() < 1e-6);
    assert_ne!(value_noise(0.0, 0.0, 1), value_noise(0.0, 0.0, 2));
}

#[test]
fn renders_are_bit_identical_across_runs_and_thread_counts() {
    let scene = Scene::lab();
    let cam = Camera::full_equirect(96, 48);
    let o = RenderOptions {
        samples_per_axis: 2,
        ..Default::default()
    };
    let a = render(&scene, &cam, &o);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = one.install(|| render(&scene, &cam, &o));
    let three = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let c = three.install(|| render(&scene, &cam, &o));
    assert_eq!(a, b);
    assert_eq!(a, c);
    let bits = |r: &Render| r.image.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));

    let lf = LightFieldCamera {
        base: Camera::full_equirect(64, 32),
        grid: AngularGrid::new(3, 2),
        baseline_m: 0.02,
    };
    let x = render_light_field(&scene, &lf, &o).unwrap();
    let y = one.install(|| render_light_field(&scene, &lf, &o)).unwrap();
    let (ViewData::U8(x), ViewData::U8(y)) = (x.views(), y.views()) else {
        panic!("expected 8-bit views");
    };
    assert_eq!(x.as_slice(), y.as_slice());
}

#[test]
fn supersampling_keeps_depth_exact_and_averages_colour() {
    let scene = plane_scene(
        2.0,
        Texture::Checker {
            size_m: 0.05,
            a: [1.0; 3],
            b: [0.0; 3],
        },
    );
    let cam = Camera::perspective(32, 32, 60.0);
    let one = render(&scene, &cam, &opts());
    let four = render(
        &scene,
        &cam,
        &RenderOptions {
            samples_per_axis: 4,
            ..Default::default()
        },
    );
    assert_eq!(one.depth, four.depth);
    // Supersampled checker pixels straddling edges take intermediate values.
    assert!(four.image.data.iter().any(|&v| v > 0.1 && v < 0.5));
    assert!(one.image.data.iter().all(|&v| v == 0.0 || v > 0.6));
}

#[test]
fn perspective_light_field_disparity_is_minus_f_b_over_z() {
    // f = 64 px, Z = 2 m, b = 1/16 m: disparity exactly -2 px per step.
    let (w, h, f, z) = (64usize, 48usize, 64.0, 2.0);
    let b = 2.0 * z / f;
    let base = Camera::Perspective {
        position: DVec3::ZERO,
        orientation: DQuat::IDENTITY,
        width: w,
        height: h,
        focal_px: [f, f],
        principal_px: [w as f64 / 2.0, h as f64 / 2.0],
    };
    let lf_cam = LightFieldCamera {
        base,
        grid: AngularGrid::new(3, 3),
        baseline_m: b,
    };
    let scene = plane_scene(z, detailed(0.08));
    let lf = render_light_field(&scene, &lf_cam, &opts()).unwrap();
    assert_eq!(
        *lf.calibration(),
        Calibration::InverseDepth {
            scale_px_m: -f * b,
            offset_px: 0.0
        }
    );
    let depth = lf.depth().unwrap();
    assert!(depth.values.iter().all(|&d| (d as f64 - z).abs() < 1e-6));
    let disparity = -f * b / z;
    assert_eq!(disparity, -2.0);
    // A point at x in view (u, v) appears at x - 2 in view (u + 1, v) and at y - 2 in (u, v + 1).
    let mut equal = 0;
    let mut total = 0;
    for (du, dv) in [(1usize, 0usize), (0, 1)] {
        for v in 0..3 - dv {
            for u in 0..3 - du {
                let a = lf.view_image(u, v);
                let c = lf.view_image(u + du, v + dv);
                for y in 2..h {
                    for x in 2..w {
                        let (xs, ys) = (x - 2 * du, y - 2 * dv);
                        total += 1;
                        if a.pixel(x, y) == c.pixel(xs, ys) {
                            equal += 1;
                        }
                    }
                }
            }
        }
    }
    // Equal up to float rounding exactly at texture edges.
    assert!(equal as f64 > 0.995 * total as f64, "{equal} of {total}");
    // Analytic: the ray of view (2, 0) through the shifted pixel meets the same plane point.
    let (o0, d0) = lf_cam.view_ray(1, 1, 20.5, 10.5);
    let (o1, d1) = lf_cam.view_ray(2, 0, 20.5 + disparity, 10.5 - disparity);
    let p0 = o0 + d0 * (z / -d0.z);
    let p1 = o1 + d1 * (z / -d1.z);
    assert!((p0 - p1).length() < 1e-12);
}

#[test]
fn equirect_light_field_disparity_is_minus_b_over_z_in_every_direction() {
    // The viewer inside a textured sphere of radius R: every direction sees distance R.
    let (w, h, r) = (256usize, 128usize, 2.0);
    let step_px = 2.0;
    let b = step_px * r * TAU / w as f64;
    let lf_cam = LightFieldCamera {
        base: Camera::full_equirect(w, h),
        grid: AngularGrid::new(3, 3),
        baseline_m: b,
    };
    let texture = Texture::Mix {
        a: Box::new(Texture::Checker {
            size_m: 0.4,
            a: [0.9, 0.8, 0.3],
            b: [0.2, 0.3, 0.7],
        }),
        b: Box::new(Texture::Noise {
            scale_m: 0.15,
            octaves: 3,
            a: [0.0; 3],
            b: [1.0; 3],
            seed: 1,
        }),
        weight: 0.5,
    };
    let scene = sphere_scene(DVec3::ZERO, r, texture);
    let lf = render_light_field(
        &scene,
        &lf_cam,
        &RenderOptions {
            f32_views: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(matches!(lf.views(), ViewData::F32(_)));
    let Calibration::InverseDepth { scale_px_m, .. } = *lf.calibration() else {
        panic!("calibrated");
    };
    assert!((scale_px_m / r + step_px).abs() < 1e-12);
    assert!(
        lf.depth()
            .unwrap()
            .values
            .iter()
            .all(|&d| (d as f64 - r).abs() < 1e-5)
    );

    // Compare view (u + 1) shifted by the candidate disparity with view u, over latitudes
    // within 60 degrees of the equator (the 2 px step holds everywhere to first order).
    let score = |a: &RgbImage, c: &RgbImage, sx: i64, sy: i64| {
        let mut se = 0.0;
        let mut n = 0;
        for y in 22..(h - 22) {
            for x in 0..w {
                let xs = (x as i64 + sx).rem_euclid(w as i64) as usize;
                let ys = y as i64 + sy;
                let (p, q) = (a.pixel(x, y), c.pixel(xs, ys as usize));
                for k in 0..3 {
                    se += ((p[k] - q[k]) as f64).powi(2);
                }
                n += 3;
            }
        }
        10.0 * (n as f64 / se).log10()
    };
    let a = lf.view_image(1, 1);
    let right = lf.view_image(2, 1);
    let down = lf.view_image(1, 2);
    let best = score(&a, &right, -2, 0);
    assert!(best > 35.0, "{best} dB");
    for s in [-4, -3, -1, 0, 1, 2] {
        let other = score(&a, &right, s, 0);
        assert!(other < best - 3.0, "shift {s}: {other} vs {best} dB");
    }
    let best_v = score(&a, &down, 0, -2);
    assert!(best_v > 35.0, "{best_v} dB");
    for s in [-4, -3, -1, 0, 1] {
        let other = score(&a, &down, 0, s);
        assert!(other < best_v - 3.0, "shift {s}: {other} vs {best_v} dB");
    }

    // Analytic, at the equator: the ray of the view offset by a (metres east) that meets the
    // point at longitude lon0 and distance Z has longitude lon0 - asin(a / Z).
    let geo = panorama::Equirect::full(w, h);
    let lon0 = 0.7;
    let p = panorama::lonlat_to_direction(lon0, 0.0) * r;
    for u in 0..3 {
        let a = lf_cam.view_offset(u, 1).x;
        let lon = lon0 - (a / r).asin();
        let px = (lon + PI) / TAU * w as f64;
        let (o, d) = lf_cam.view_ray(u, 1, px, h as f64 / 2.0);
        let hit = scene.intersect(o, d).unwrap();
        assert!((hit.point - p).length() < 1e-9, "view {u}");
        // ... which is -b / Z W / (2 pi) px per step to first order.
        let centre_px = geo.direction_to_pixel(p).unwrap().x;
        let expect = (u as f64 - 1.0) * -b / r * w as f64 / TAU;
        assert!(
            (px - centre_px - expect).abs() < 0.01,
            "{} vs {expect}",
            px - centre_px
        );
    }
}

#[test]
fn light_field_depth_comes_from_the_virtual_centre_for_even_grids() {
    let scene = sphere_scene(DVec3::new(0.0, 0.0, -3.0), 1.0, detailed(0.1));
    let lf_cam = LightFieldCamera {
        base: Camera::perspective(40, 40, 50.0),
        grid: AngularGrid::new(2, 2),
        baseline_m: 0.05,
    };
    let lf = render_light_field(&scene, &lf_cam, &opts()).unwrap();
    assert_eq!(*lf.depth().unwrap(), render_depth(&scene, &lf_cam.base));
    assert_eq!(lf.projection(), &lf_cam.base.projection());
    // 8-bit views round like RgbImage::to_rgb8.
    let full = render(
        &scene,
        &lf_cam
            .base
            .clone()
            .with_pose(DVec3::new(-0.025, 0.025, 0.0), DQuat::IDENTITY),
        &opts(),
    );
    assert_eq!(
        lf.view_image(0, 0),
        RgbImage::from_rgb8(40, 40, &full.image.to_rgb8())
    );
}

#[test]
fn progress_adds_up_to_the_totals() {
    let scene = Scene::planes();
    let count = AtomicU64::new(0);
    let cb = |n: u64| {
        count.fetch_add(n, Ordering::Relaxed);
    };
    let o = RenderOptions {
        progress: Some(&cb),
        ..Default::default()
    };
    let cam = Camera::perspective(16, 12, 60.0);
    render(&scene, &cam, &o);
    assert_eq!(count.swap(0, Ordering::Relaxed), cam.progress_total());
    let lf = LightFieldCamera {
        base: cam.clone(),
        grid: AngularGrid::new(3, 2),
        baseline_m: 0.01,
    };
    render_light_field(&scene, &lf, &o).unwrap();
    assert_eq!(count.swap(0, Ordering::Relaxed), lf.progress_total());
    let lens = ThinLens::for_light_field(&lf, 2.0);
    let _ = render_thin_lens(&scene, &lens, &o);
    assert_eq!(count.swap(0, Ordering::Relaxed), lens.progress_total());
}

#[test]
fn thin_lens_is_sharp_at_focus_and_blurred_away_from_it() {
    let cam = Camera::perspective(128, 96, 60.0);
    let scene = plane_scene(2.0, detailed(0.1));
    let pinhole = render(&scene, &cam, &opts()).image;
    let lens = |focus: f64| ThinLens {
        base: cam.clone(),
        focus_distance_m: focus,
        aperture_half_m: 0.04,
        samples: 6,
    };
    let focused = render_thin_lens(&scene, &lens(2.0), &opts()).image;
    let psnr = focused.psnr(&pinhole);
    assert!(psnr > 35.0, "in focus: {psnr} dB");
    let blurred = render_thin_lens(&scene, &lens(1.0), &opts()).image;
    assert!(blurred.psnr(&pinhole) < psnr - 10.0);
    assert!(
        blurred.sharpness() < 0.6 * pinhole.sharpness(),
        "{} vs {}",
        blurred.sharpness(),
        pinhole.sharpness()
    );
    // Zero aperture is the pinhole image.
    let mut zero = lens(1.0);
    zero.aperture_half_m = 0.0;
    assert!(
        render_thin_lens(&scene, &zero, &opts())
            .image
            .psnr(&pinhole)
            > 50.0
    );

    // Panorama: focused on a sphere around the viewer, sharp; focused elsewhere, blurred.
    let erp = Camera::full_equirect(128, 64);
    let scene = sphere_scene(DVec3::ZERO, 2.0, detailed(0.2));
    let pinhole = render(&scene, &erp, &opts()).image;
    let mk = |focus: f64| ThinLens {
        base: erp.clone(),
        focus_distance_m: focus,
        aperture_half_m: 0.05,
        samples: 5,
    };
    let focused = render_thin_lens(&scene, &mk(2.0), &opts()).image;
    assert!(focused.psnr(&pinhole) > 35.0, "{}", focused.psnr(&pinhole));
    let blurred = render_thin_lens(&scene, &mk(0.7), &opts()).image;
    assert!(blurred.sharpness() < 0.7 * pinhole.sharpness());
}

#[test]
fn thin_lens_samples_the_light_field_view_positions() {
    let lf = LightFieldCamera {
        base: Camera::full_equirect(32, 16),
        grid: AngularGrid::new(5, 5),
        baseline_m: 0.01,
    };
    let lens = ThinLens::for_light_field(&lf, 1.5);
    let offsets = lens.aperture_offsets();
    assert_eq!(offsets.len(), 25);
    for v in 0..5 {
        for u in 0..5 {
            assert!((offsets[v * 5 + u] - lf.view_offset(u, v)).length() < 1e-15);
        }
    }
    // Each aperture ray of the lens is the matching view's ray through the point in focus.
    let scene = Scene::lab();
    let (px, py) = (9.5, 6.5);
    let (o, d) = lf.base.pixel_ray(px, py);
    let focus_point = o + d * 1.5;
    let (vo, vd) = lf.view_ray(4, 0, px, py);
    // The view ray starts at the same aperture point the lens uses.
    let a = lf.view_offset(4, 0);
    let (lon, lat) = panorama::direction_to_lonlat(d);
    let (east, south) = panorama::tangent_frame(lon, lat);
    assert!((vo - (east * lat.cos() * a.x + south * a.y)).length() < 1e-12);
    assert!((vd - d).length() < 1e-15);
    assert!(scene.intersect(vo, focus_point - vo).is_some());
}

#[test]
fn lab_is_closed_with_sane_depths() {
    let scene = Scene::lab();
    assert!(scene.objects.len() < 40);
    scene.validate("lab").unwrap();
    let prepared = scene.prepare();
    let mut seed = crate::stats::seeded_rng(42);
    let mut min_t = f64::INFINITY;
    let mut max_t = 0.0f64;
    let mut objects_seen = std::collections::BTreeSet::new();
    for k in 0..20000 {
        let d = DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed));
        if d.length() < 1e-3 {
            continue;
        }
        // From the eye and from points a light-field baseline away.
        let o = if k % 2 == 0 {
            DVec3::ZERO
        } else {
            DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)) * 0.15
        };
        let hit = prepared.intersect(o, d).expect("closed room");
        assert!((0.3..10.0).contains(&hit.t), "{d}: {}", hit.t);
        assert!(hit.colour.iter().all(|c| (0.0..=1.0).contains(c)));
        min_t = min_t.min(hit.t);
        max_t = max_t.max(hit.t);
        objects_seen.insert(hit.object);
    }
    assert!(min_t < 1.0 && max_t > 5.0, "{min_t}..{max_t}");
    assert!(
        objects_seen.len() > 25,
        "{} objects seen",
        objects_seen.len()
    );
    // Walls at their distances along the axes.
    let depth = |d: DVec3| scene.intersect(DVec3::new(0.0, 0.3, 0.0), d).unwrap();
    assert!((depth(DVec3::Y).t - 1.2).abs() < 0.02);
    // The rendered panorama has no background pixels and many depths.
    let r = render(&scene, &Camera::full_equirect(128, 64), &opts());
    assert!(
        r.depth
            .values
            .iter()
            .all(|d| d.is_finite() && *d > 0.3 && *d < 10.0)
    );
    assert!(r.image.data.chunks(3).all(|p| p != [1.0, 0.0, 1.0]));
}

#[test]
fn lab_depths_are_varied_around_the_equator() {
    // Along several gaze directions the depth differs (objects at several distances).
    let scene = Scene::lab();
    let mut depths: Vec<f64> = (0..36)
        .map(|k| {
            let d = panorama::lonlat_to_direction((k as f64 * 10.0).to_radians(), -0.3);
            scene.intersect(DVec3::ZERO, d).unwrap().t
        })
        .collect();
    depths.sort_by(f64::total_cmp);
    assert!(depths[0] < 1.5 && depths[35] > 3.0, "{depths:?}");
}

#[test]
fn builtin_scenes_by_name() {
    for name in Scene::builtin_names() {
        let s = Scene::by_name(name).unwrap();
        s.validate(name).unwrap();
    }
    assert!(Scene::by_name("nope").is_none());
}

#[test]
fn lab_json_round_trips() {
    let lab = Scene::lab();
    let json = lab.to_json();
    let back = Scene::from_json_str(&json, "lab.json").unwrap();
    assert_eq!(back, lab);
    // Through a file too.
    let dir_scratch = crate::test_support::TempDir::new("render");
    let dir = dir_scratch.path().to_path_buf();
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("lab.json");
    std::fs::write(&path, &json).unwrap();
    assert_eq!(Scene::from_json_file(&path).unwrap(), lab);
    let cam = Camera::full_equirect(64, 32);
    let a = serde_json::to_string(&cam).unwrap();
    assert_eq!(serde_json::from_str::<Camera>(&a).unwrap(), cam);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_json_names_the_file_and_field() {
    let p = "scenes/bad.json";
    let sphere = |radius: &str| {
        format!(
            r#"{{"objects": [
  {{"name": "a", "shape": {{"type": "sphere", "centre": [0, 0, -2], "radius": 1}},
    "texture": {{"type": "solid", "colour": [1, 1, 1]}}}},
  {{"name": "b", "shape": {{"type": "sphere", "centre": [0, 0, -2], "radius": {radius}}},
    "texture": {{"type": "solid", "colour": [1, 1, 1]}}}}
], "background": [0, 0, 0]}}"#
        )
    };
    assert!(Scene::from_json_str(&sphere("0.5"), p).is_ok());
    let e = Scene::from_json_str(&sphere("-1"), p).unwrap_err();
    match &e {
        LfError::Field { path, field, .. } => {
            assert_eq!(path.to_str(), Some(p));
            assert_eq!(field, "objects[1].shape.radius");
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("positive number of metres"), "{e}");
    // Wrong type: the field and serde_json's line/column.
    let e = Scene::from_json_str(&sphere("\"big\""), p).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(&e, LfError::Field { field, .. } if field == "objects[1].shape"),
        "{msg}"
    );
    assert!(msg.contains("bad.json") && msg.contains("line 4"), "{msg}");
    // Unknown fields are rejected.
    let typo = sphere("1").replace("\"radius\": 1}", "\"radius\": 1, \"radios\": 2}");
    assert!(Scene::from_json_str(&typo, p).is_err());
    // Nested textures are located.
    let nested = sphere("1").replace(
        "{\"type\": \"solid\", \"colour\": [1, 1, 1]}}\n]",
        r#"{"type": "grid", "spacing_m": 0.1, "line_m": 0.01, "line": [0, 0, 0],
    "base": {"type": "checker", "a": [1, 1, 1], "b": [0, 0, 0]}}}
]"#,
    );
    assert_ne!(nested, sphere("1"));
    let e = Scene::from_json_str(&nested, p).unwrap_err();
    assert!(
        matches!(&e, LfError::Field { field, .. } if field == "objects[1].texture.base"),
        "{e}"
    );
    // Syntax errors: Decode with line and column.
    let e = Scene::from_json_str("{\"objects\": [\n  {,]}", p).unwrap_err();
    assert!(matches!(e, LfError::Decode { .. }), "{e}");
    assert!(
        e.to_string().contains("bad.json") && e.to_string().contains("line 2"),
        "{e}"
    );
    // Missing files: Io naming the file.
    let e = Scene::from_json_file("/nonexistent/scene.json").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/scene.json"));
    // Validation of other fields.
    let mut s = Scene::lab();
    if let Shape::Plane { normal, .. } = &mut s.objects[2].shape {
        *normal = DVec3::ZERO;
    }
    let e = s.validate("x.json").unwrap_err();
    assert!(
        matches!(&e, LfError::Field { field, .. } if field == "objects[2].shape.normal"),
        "{e}"
    );
}

#[test]
fn invalid_cameras_are_rejected() {
    let scene = Scene::planes();
    let mut lf = LightFieldCamera {
        base: Camera::perspective(0, 10, 60.0),
        grid: AngularGrid::new(3, 3),
        baseline_m: 0.01,
    };
    assert!(render_light_field(&scene, &lf, &opts()).is_err());
    lf.base = Camera::perspective(10, 10, 60.0);
    lf.baseline_m = f64::NAN;
    assert!(render_light_field(&scene, &lf, &opts()).is_err());
    lf.baseline_m = 0.01;
    lf.grid = AngularGrid::new(0, 3);
    assert!(render_light_field(&scene, &lf, &opts()).is_err());
}

/// Timing of a 960x480 lab panorama; run with
/// `cargo test -p lightfield render::tests::timing -- --ignored --nocapture`.
#[test]
#[ignore]
fn timing() {
    let scene = Scene::lab();
    let cam = Camera::full_equirect(960, 480);
    let t = std::time::Instant::now();
    let r = render(&scene, &cam, &opts());
    let s = t.elapsed().as_secs_f64();
    println!(
        "960x480 equirect, 1 spp: {:.3} s, {:.2} Mpixel/s ({} threads)",
        s,
        960.0 * 480.0 / s / 1e6,
        rayon::current_num_threads()
    );
    let lf = LightFieldCamera {
        base: Camera::full_equirect(960, 480),
        grid: AngularGrid::new(3, 3),
        baseline_m: 0.01,
    };
    let t = std::time::Instant::now();
    render_light_field(&scene, &lf, &opts()).unwrap();
    let s2 = t.elapsed().as_secs_f64();
    println!(
        "3x3 x 960x480 light field: {:.3} s, {:.2} Mpixel/s",
        s2,
        9.0 * 960.0 * 480.0 / s2 / 1e6
    );
    r.image
        .save_png(&std::env::temp_dir().join("lf-lab-960.png"))
        .unwrap();
}

#[test]
fn museum_is_closed_with_occluders_at_many_depths() {
    let scene = Scene::museum();
    scene.validate("museum").unwrap();
    let json = scene.to_json();
    assert_eq!(Scene::from_json_str(&json, "museum.json").unwrap(), scene);
    let prepared = scene.prepare();
    let mut seed = crate::stats::seeded_rng(7);
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..20000 {
        let d = DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed));
        if d.length() < 1e-3 {
            continue;
        }
        // Rig cameras sit within about 0.5 m of the centre.
        let o = DVec3::new(lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)) * 0.5;
        let hit = prepared.intersect(o, d).expect("closed hall");
        assert!((0.05..15.0).contains(&hit.t), "{d}: {}", hit.t);
        seen.insert(hit.object);
    }
    assert!(seen.len() >= 18, "{} objects seen", seen.len());
    // Looking ahead from the centre: the nearer exhibits occlude the back wall.
    let ahead: Vec<f64> = (-30..=30)
        .step_by(5)
        .map(|deg| {
            let d = panorama::lonlat_to_direction((deg as f64).to_radians(), -0.15);
            scene.intersect(DVec3::ZERO, d).unwrap().t
        })
        .collect();
    let (lo, hi) = ahead
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &t| (a.min(t), b.max(t)));
    assert!(lo < 2.5 && hi > 5.0, "{ahead:?}");
    // Towards the left pillar the ray stops at it (2.8 m ahead, 1.9 m left), not at the wall.
    let to_pillar = DVec3::new(-1.9, 0.4, -2.8);
    let hit = scene
        .intersect(DVec3::ZERO, to_pillar.normalize())
        .unwrap()
        .t;
    assert!(hit < to_pillar.length(), "{hit}");
}

/// The synthesized view's depth of field (`synth::focus`) against the ground-truth renderer's
/// thin lens: blurring the pinhole image by its depth comes much closer to the truly defocused
/// image than the pinhole image itself (the lens's square aperture is matched by a disc of the
/// same area).
#[test]
fn depth_of_field_on_a_pinhole_view_approaches_the_thin_lens_render() {
    use crate::synth::focus::{DepthOfField, depth_of_field};
    let cam = Camera::perspective(128, 96, 60.0);
    let scene = plane_scene(2.0, detailed(0.1));
    let pinhole = render(&scene, &cam, &opts());
    let half = 0.04;
    let lens = ThinLens {
        base: cam.clone(),
        focus_distance_m: 1.0,
        aperture_half_m: half,
        samples: 8,
    };
    let truth = render_thin_lens(&scene, &lens, &opts()).image;
    let Camera::Perspective {
        focal_px,
        principal_px,
        ..
    } = cam
    else {
        unreachable!()
    };
    let mpeg = crate::mpeg::Camera::new(
        "lens",
        DVec3::ZERO,
        [0.0; 3],
        [128, 96],
        crate::mpeg::Projection::Perspective {
            focal: focal_px,
            principal: principal_px,
        },
        [0.1, 100.0],
    );
    let dof = DepthOfField {
        aperture_m: 2.0 * half * 2.0 / PI.sqrt(),
        max_radius_px: 8,
    };
    let ours = depth_of_field(&pinhole.image, &pinhole.depth.values, &mpeg, 1.0, &dof).unwrap();
    let (before, after) = (pinhole.image.psnr(&truth), ours.psnr(&truth));
    eprintln!("against the thin lens: pinhole {before:.2} dB, blurred {after:.2} dB");
    // Measured: 13.5 dB for the pinhole image, 22.3 dB after the blur.
    assert!(
        after > before + 6.0,
        "pinhole {before:.2} dB, ours {after:.2} dB"
    );
}
