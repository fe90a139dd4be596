//! Round trips over every writer: whatever the core writes, it reads back as written.
//!
//! Each property draws its inputs from a seeded generator (sizes, grids, projections,
//! calibrations, sample values, bit depths, poses), writes them with the core's writer and
//! reads them with the core's reader. Lossless formats must give the same values bit for bit;
//! the quantized ones (8-bit PNG colour, 16-bit PNG depth) within half a step.

use lightfield::io::{self, Format};
use lightfield::lightfield::{
    AngularGrid, Calibration, DepthKind, DepthMap, LightField, Projection, ViewData,
};
use lightfield::mpeg::yuv::{Chroma, YuvFormat, YuvFrame, read_frame, write_frames};
use lightfield::stats::{SeededRng, seeded_rng};
use lightfield::test_support::{TempDir, same_samples};
use rand::RngExt;

/// A projection every reader accepts, with random parameters.
fn projection(rng: &mut SeededRng, w: usize, h: usize) -> Projection {
    match rng.random_range(0..3) {
        0 => Projection::Planar,
        1 => Projection::Perspective {
            focal_px: [rng.random_range(0.5..1e4), rng.random_range(0.5..1e4)],
            principal_px: [
                rng.random_range(0.0..w as f64),
                rng.random_range(0.0..h as f64),
            ],
        },
        _ => {
            let hw = rng.random_range(1.0..=360.0);
            let h0 = rng.random_range(-180.0..=180.0 - hw * 0.5);
            let vw = rng.random_range(1.0..=180.0);
            let v0 = rng.random_range(-90.0..=90.0 - vw);
            Projection::Equirect {
                hor_range_deg: [h0, h0 + hw],
                ver_range_deg: [v0, v0 + vw],
            }
        }
    }
}

fn calibration(rng: &mut SeededRng) -> Calibration {
    match rng.random_range(0..3) {
        0 => Calibration::Uncalibrated,
        1 => Calibration::InverseDepth {
            scale_px_m: rng.random_range(-1e4..1e4),
            offset_px: rng.random_range(-100.0..100.0),
        },
        _ => Calibration::EpipolarSlope {
            focal_length: rng.random_range(0.01..100.0) * if rng.random() { 1.0 } else { -1.0 },
        },
    }
}

fn random_field(rng: &mut SeededRng) -> LightField {
    let grid = AngularGrid::new(rng.random_range(1..=4), rng.random_range(1..=4));
    let (w, h) = (rng.random_range(1..=24), rng.random_range(1..=16));
    let n = grid.len() * w * h * 3;
    let views = if rng.random() {
        ViewData::U8((0..n).map(|_| rng.random()).collect::<Vec<u8>>().into())
    } else {
        ViewData::F32(
            (0..n)
                .map(|_| rng.random_range(-2.0f32..4.0))
                .collect::<Vec<f32>>()
                .into(),
        )
    };
    let depth = rng.random::<bool>().then(|| {
        let kind = if rng.random() {
            DepthKind::Distance
        } else {
            DepthKind::Disparity
        };
        let values = (0..w * h)
            .map(|_| match kind {
                DepthKind::Distance => rng.random_range(0.01f32..1e4),
                DepthKind::Disparity => rng.random_range(-8.0f32..8.0),
            })
            .collect();
        DepthMap::new(w, h, values, kind).unwrap()
    });
    let projection = projection(rng, w, h);
    LightField::new(grid, w, h, projection, calibration(rng), views, depth).unwrap()
}

fn assert_same_field(a: &LightField, b: &LightField, what: &str) {
    assert_eq!(a.projection(), b.projection(), "{what}: projection");
    assert_eq!(a.calibration(), b.calibration(), "{what}: calibration");
    assert!(
        same_samples(a, b),
        "{what}: the grid, size, samples or depth map differ"
    );
}

#[test]
fn light_fields_round_trip_through_both_formats() {
    let dir = TempDir::new("round-trip-lf");
    let mut rng = seeded_rng(11);
    for case in 0..40 {
        let lf = random_field(&mut rng);
        for (format, name) in [(Format::Manifest, "m"), (Format::Packed, "p.lfvr")] {
            let path = dir.join(format!("{case}-{name}"));
            io::write_light_field(&path, &lf, format, false).unwrap();
            let back = io::read_light_field(&path).unwrap();
            assert_same_field(&lf, &back, &format!("case {case} as {format}"));
            if format == Format::Packed {
                io::verify_packed(&path).unwrap();
            }
        }
    }
}

#[test]
fn depth_maps_round_trip_through_exr_pfm_and_png() {
    let dir = TempDir::new("round-trip-depth");
    let mut rng = seeded_rng(12);
    for case in 0..30 {
        let (w, h) = (rng.random_range(1..=40), rng.random_range(1..=30));
        let scale = [0.001, 0.0001, 0.01][case % 3];
        let kind = if case % 2 == 0 {
            DepthKind::Distance
        } else {
            DepthKind::Disparity
        };
        let values: Vec<f32> = (0..w * h)
            .map(|_| rng.random_range(0.0..65535.0 * scale as f32))
            .collect();
        let depth = DepthMap::new(w, h, values, kind).unwrap();
        for ext in ["exr", "pfm", "png"] {
            let path = dir.join(format!("{case}.{ext}"));
            io::depth::write_depth(&path, &depth, scale).unwrap();
            let back = io::depth::read_depth(&path, kind, scale).unwrap();
            assert_eq!((back.width, back.height, back.kind), (w, h, kind));
            for (i, (a, b)) in depth.values.iter().zip(&back.values).enumerate() {
                if ext == "png" {
                    // 16-bit levels of `scale` each: within half a level (and an f32 step
                    // of the value, which the difference is computed in).
                    let tol = scale as f32 * 0.5 + a.abs() * f32::EPSILON * 2.0;
                    assert!((a - b).abs() <= tol, "case {case} {ext} [{i}]: {a} vs {b}");
                } else {
                    assert_eq!(a.to_bits(), b.to_bits(), "case {case} {ext} [{i}]");
                }
            }
        }
    }
}

#[test]
fn rgb_images_round_trip_through_png_and_exr() {
    let dir = TempDir::new("round-trip-rgb");
    let mut rng = seeded_rng(13);
    for case in 0..20 {
        let (w, h) = (rng.random_range(1..=33), rng.random_range(1..=17));
        let mut img = lightfield::RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                img.set_pixel(x, y, [rng.random(), rng.random(), rng.random()]);
            }
        }
        let png = dir.join(format!("{case}.png"));
        img.save_png(&png).unwrap();
        let back = io::read_rgb_image(&png).unwrap();
        assert_eq!((back.width, back.height), (w, h));
        for y in 0..h {
            for x in 0..w {
                for (a, b) in img.pixel(x, y).iter().zip(back.pixel(x, y)) {
                    assert!(
                        (a - b).abs() <= 0.5 / 255.0 + 1e-6,
                        "case {case}: {a} vs {b}"
                    );
                }
            }
        }
        let exr = dir.join(format!("{case}.exr"));
        io::write_rgb_exr(&exr, &img).unwrap();
        let back = io::read_rgb_image(&exr).unwrap();
        for y in 0..h {
            for x in 0..w {
                assert_eq!(img.pixel(x, y), back.pixel(x, y), "case {case} exr");
            }
        }
    }
}

#[test]
fn yuv_frames_round_trip_at_every_bit_depth() {
    let dir = TempDir::new("round-trip-yuv");
    let mut rng = seeded_rng(14);
    for case in 0..24 {
        let bits = [8, 10, 16][case % 3];
        let chroma = if case % 2 == 0 {
            Chroma::Yuv420
        } else {
            Chroma::Yuv400
        };
        let format = YuvFormat {
            width: 2 * rng.random_range(1..=12),
            height: 2 * rng.random_range(1..=9),
            bits,
            chroma,
        };
        let max = ((1u32 << bits) - 1) as u16;
        let frames: Vec<YuvFrame> = (0..rng.random_range(1..=3))
            .map(|_| {
                let mut f = YuvFrame::filled(format, 0);
                for plane in [&mut f.y, &mut f.u, &mut f.v] {
                    for s in plane.iter_mut() {
                        *s = rng.random_range(0..=max);
                    }
                }
                f
            })
            .collect();
        let path = dir.join(format!("{case}.yuv"));
        write_frames(&path, &frames).unwrap();
        for (i, f) in frames.iter().enumerate() {
            let back = read_frame(&path, format, i).unwrap();
            assert_eq!(
                (&back.y, &back.u, &back.v),
                (&f.y, &f.u, &f.v),
                "case {case} frame {i}"
            );
        }
    }
}

#[test]
fn camera_files_traces_tables_and_scenes_round_trip() {
    use lightfield::mpeg::{CameraFile, ClassroomRig, MuseumRig};
    let dir = TempDir::new("round-trip-text");
    let mut rng = seeded_rng(15);
    // Camera files of random rigs.
    for case in 0..12 {
        let file = if case % 2 == 0 {
            MuseumRig {
                views: rng.random_range(2..=40),
                radius_m: rng.random_range(0.05..2.0),
                cap_deg: rng.random_range(10.0..80.0),
                ..MuseumRig::default()
            }
            .camera_file()
            .unwrap()
        } else {
            ClassroomRig {
                spacing_m: rng.random_range(0.01..1.0),
                ..ClassroomRig::default()
            }
            .camera_file()
            .unwrap()
        };
        let path = dir.join(format!("cameras-{case}.json"));
        file.write(&path).unwrap();
        assert_eq!(
            CameraFile::from_json_file(&path).unwrap(),
            file,
            "rig {case}"
        );
    }
    // Pose traces: shortest round-trip decimal text, so exact.
    let poses: Vec<lightfield::trace::Pose> = (0..200)
        .map(|_| {
            lightfield::trace::Pose::from_array([
                rng.random_range(-1e3..1e3),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1e-6..1e-6),
                rng.random_range(-180.0..180.0),
                rng.random_range(-90.0..90.0),
                rng.random_range(-180.0..180.0),
            ])
        })
        .collect();
    let trace = dir.join("trace.csv");
    lightfield::trace::write_pose_trace(&trace, &poses).unwrap();
    assert_eq!(lightfield::trace::read_pose_trace(&trace).unwrap(), poses);
    // Offline tables, whole and sharded.
    use lightfield::select::offline::{OfflineGrid, OfflineTable};
    for shards in [1, 3] {
        let views: Vec<String> = (0..9).map(|i| format!("v{i}")).collect();
        let mut draw = seeded_rng(16 + shards as u64);
        let table = OfflineTable::precompute(
            OfflineGrid::table_4_4(),
            "greedy",
            3,
            4,
            views,
            (shards - 1, shards),
            |_| {
                let mut set: Vec<usize> = (0..9).filter(|_| draw.random_bool(0.4)).collect();
                set.truncate(3);
                if set.is_empty() {
                    set.push(draw.random_range(0..9));
                }
                Ok(set)
            },
            &mut |_, _| {},
        )
        .unwrap();
        let path = dir.join(format!("table-{shards}.json"));
        table.write(&path).unwrap();
        assert_eq!(OfflineTable::read(&path).unwrap(), table, "{shards} shards");
    }
    // Scene descriptions.
    for name in lightfield::render::Scene::builtin_names() {
        let scene = lightfield::render::Scene::by_name(name).unwrap();
        let path = dir.join(format!("{name}.json"));
        std::fs::write(&path, scene.to_json()).unwrap();
        assert_eq!(
            lightfield::render::Scene::from_json_file(&path).unwrap(),
            scene,
            "{name}"
        );
    }
}
