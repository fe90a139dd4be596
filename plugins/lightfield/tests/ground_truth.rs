//! Refocusing rendered light fields against the ground-truth renderer.

use glam::DVec3;
use lightfield::refocus::{refocus, refocus_reference};
use lightfield::render::*;
use lightfield::{AngularGrid, LightField, RgbImage};

fn plane_scene(distance: f64) -> Scene {
    Scene {
        objects: vec![Object {
            name: "plane".into(),
            shape: Shape::Plane {
                point: DVec3::new(0.0, 0.0, -distance),
                normal: DVec3::Z,
                u_axis: DVec3::X,
                half_extents: None,
            },
            texture: Texture::Noise {
                scale_m: 0.08,
                octaves: 5,
                a: [0.1, 0.2, 0.3],
                b: [0.9, 0.8, 0.6],
                seed: 3,
            },
        }],
        background: [0.0; 3],
    }
}

/// Fronto-parallel noise rectangles at 1, 2 and 3.5 m before a wall at 6 m, textured with detail
/// a few pixels wide (band-limited, so that bilinear resampling of the views is meaningful).
fn layered_planes() -> Scene {
    let rect = |name: &str, x: f64, z: f64, half: f64, seed: u32| Object {
        name: name.into(),
        shape: Shape::Plane {
            point: DVec3::new(x, 0.0, -z),
            normal: DVec3::Z,
            u_axis: DVec3::X,
            half_extents: Some([half, half * 1.5]),
        },
        texture: Texture::Noise {
            scale_m: 0.12 * z,
            octaves: 3,
            a: [0.05, 0.15, 0.3],
            b: [0.95, 0.85, 0.55],
            seed,
        },
    };
    Scene {
        objects: vec![
            rect("near", -0.45, 1.0, 0.3, 1),
            rect("middle", 0.1, 2.0, 0.6, 2),
            rect("far", 1.6, 3.5, 1.0, 3),
            rect("wall", 0.0, 6.0, 8.0, 4),
        ],
        background: [0.0; 3],
    }
}

fn crop_centre(img: &RgbImage, margin: usize) -> RgbImage {
    img.crop(
        margin,
        margin,
        img.width - 2 * margin,
        img.height - 2 * margin,
    )
}

fn slope(lf: &LightField, z: f64) -> f64 {
    lf.calibration().slope_for_depth(lf.grid(), z).unwrap()
}

#[test]
fn a_plane_refocused_at_its_depth_is_as_sharp_as_the_centre_view() {
    let cam = LightFieldCamera {
        base: Camera::perspective(96, 64, 50.0),
        grid: AngularGrid::new(5, 5),
        baseline_m: 0.01,
    };
    let scene = plane_scene(1.5);
    let lf = render_light_field(&scene, &cam, &RenderOptions::default()).unwrap();
    let centre = crop_centre(&lf.centre_view(), 8);
    let focused = crop_centre(&refocus(&lf, slope(&lf, 1.5)).unwrap(), 8);
    let near = crop_centre(&refocus(&lf, slope(&lf, 0.5)).unwrap(), 8);
    let (p_focus, p_near) = (focused.psnr(&centre), near.psnr(&centre));
    // Bilinear resampling at fractional shifts smooths a little; defocus smooths a lot.
    assert!(p_focus > 30.0, "in focus: {p_focus:.1} dB");
    assert!(
        p_focus > p_near + 8.0,
        "in focus {p_focus:.1} dB vs out of focus {p_near:.1} dB"
    );
    assert!(focused.sharpness() > 1.5 * near.sharpness());
}

/// Shift-sum refocusing of a U x U light field approaches a thin lens with the same square
/// aperture, and is closer to it when focused at the lens's focus distance than anywhere else.
fn approaches_thin_lens(base: Camera, scene: &Scene, focus: f64, others: &[f64], margin: usize) {
    let cam = LightFieldCamera {
        base,
        grid: AngularGrid::new(7, 7),
        baseline_m: 0.01,
    };
    let opts = RenderOptions {
        samples_per_axis: 2,
        ..Default::default()
    };
    let lf = render_light_field(scene, &cam, &opts).unwrap();
    let mut lens = ThinLens::for_light_field(&cam, focus);
    lens.samples = 14; // the continuous aperture, twice as dense as the light field
    let truth = crop_centre(&render_thin_lens(scene, &lens, &opts).image, margin);
    let at_focus = crop_centre(&refocus(&lf, slope(&lf, focus)).unwrap(), margin).psnr(&truth);
    let pinhole = crop_centre(&lf.centre_view(), margin).psnr(&truth);
    assert!(at_focus > 40.0, "shift-sum vs thin lens: {at_focus:.1} dB");
    assert!(
        at_focus > pinhole + 3.0,
        "{at_focus:.1} dB vs pinhole {pinhole:.1} dB"
    );
    for &z in others {
        let p = crop_centre(&refocus(&lf, slope(&lf, z)).unwrap(), margin).psnr(&truth);
        assert!(
            at_focus > p + 3.0,
            "focus {focus} m: {at_focus:.1} dB, at {z} m: {p:.1} dB"
        );
    }
}

#[test]
fn shift_sum_approaches_the_thin_lens_perspective() {
    approaches_thin_lens(
        Camera::perspective(128, 96, 60.0),
        &layered_planes(),
        2.0,
        &[1.0, 3.5, 6.0],
        6,
    );
}

#[test]
fn shift_sum_approaches_the_thin_lens_panorama() {
    approaches_thin_lens(
        Camera::full_equirect(384, 192),
        &layered_planes(),
        1.0,
        &[2.0, 3.5, 6.0],
        4,
    );
}

#[test]
fn rendered_panorama_fast_path_matches_reference() {
    let cam = LightFieldCamera {
        base: Camera::full_equirect(128, 64),
        grid: AngularGrid::new(7, 7),
        baseline_m: 0.02,
    };
    let lf = render_light_field(&Scene::lab(), &cam, &RenderOptions::default()).unwrap();
    for z in [0.9, 2.0, 4.0] {
        let s = slope(&lf, z);
        let err = refocus(&lf, s)
            .unwrap()
            .max_abs_diff(&refocus_reference(&lf, s).unwrap());
        assert!(err <= 1.0 / 255.0, "{z} m: {err}");
    }
}
