//! Tests of the camera-file reader, writer and geometry.
//!
//! The generic properties (round trips, pixel round trips, relative transforms, agreement with
//! the renderer, error messages) run on the built-in rigs always and also on MPEG's own camera
//! files when `LFVR_TEST_DATA` names the folder that holds `mpeg_cameras/`
//! ([`crate::test_data`]); the tests of those files' exact contents run only then.

use super::*;
use crate::error::LfError;
use crate::test_data::real_data;
use glam::{DVec2, DVec3};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The folder of MPEG's camera files, when `LFVR_TEST_DATA` is set.
fn data_dir() -> Option<PathBuf> {
    real_data("mpeg_cameras")
}

/// MPEG's eight camera files, when `LFVR_TEST_DATA` is set.
fn real_files() -> Vec<PathBuf> {
    let Some(dir) = data_dir() else {
        return Vec::new();
    };
    let mut files = Vec::new();
    for d in [dir.clone(), dir.join("tmiv_ctc")] {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "json") {
                files.push(p);
            }
        }
    }
    files.sort();
    assert_eq!(files.len(), 8, "{files:?}");
    files
}

/// Runs `test` on every camera file the generic tests cover: the built-in rigs (written into a
/// fresh folder named after `tag`, removed afterwards), then MPEG's files if available.
fn with_all_files(tag: &str, test: impl FnOnce(&[PathBuf])) {
    let dir = std::env::temp_dir().join(format!("lf-mpeg-rigs-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut files: Vec<PathBuf> = [RigLayout::Museum, RigLayout::Classroom]
        .into_iter()
        .map(|l| {
            let p = dir.join(format!("{}.json", l.name()));
            l.default_file().write(&p).unwrap();
            p
        })
        .collect();
    files.extend(real_files());
    test(&files);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The Museum rigs: the built-in one, and MPEG's TechnicolorMuseum when available.
fn museum_rigs() -> Vec<CameraFile> {
    let mut rigs = vec![RigLayout::Museum.default_file()];
    if let Some(dir) = data_dir() {
        rigs.push(CameraFile::from_json_file(dir.join("TechnicolorMuseum.json")).unwrap());
    }
    rigs
}

/// One of MPEG's files (only called after [`data_dir`] returned a folder).
fn load(dir: &Path, rel: &str) -> CameraFile {
    CameraFile::from_json_file(dir.join(rel)).unwrap()
}

fn raw(dir: &Path, rel: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(rel)).unwrap()).unwrap()
}

fn names(cams: &[&Camera]) -> Vec<String> {
    cams.iter().map(|c| c.name.clone()).collect()
}

fn vn(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("v{i}")).collect()
}

fn erp_ranges(c: &Camera) -> ([f64; 2], [f64; 2]) {
    match c.projection {
        Projection::Equirect {
            hor_range_deg,
            ver_range_deg,
        } => (hor_range_deg, ver_range_deg),
        Projection::Perspective { .. } => panic!("{} is not equirectangular", c.name),
    }
}

#[test]
fn every_file_parses() {
    with_all_files("parse", |files| {
        for f in files {
            let file = CameraFile::from_json_file(f).unwrap_or_else(|e| panic!("{e}"));
            assert!(!file.cameras.is_empty(), "{}", f.display());
            assert!(!file.source_cameras().is_empty(), "{}", f.display());
            assert!(file.camera("viewport").is_some(), "{}", f.display());
            let tmiv = f.parent().unwrap().ends_with("tmiv_ctc");
            assert_eq!(file.version, if tmiv { "4.0" } else { "3.0" });
            assert_eq!(file.extra.contains_key("sourceCameraNames"), tmiv);
            assert_eq!(file.extra.get("lengthsInMeters").is_some(), tmiv);
            // Every camera matches the raw JSON on its core numbers.
            let raw: Value = serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap();
            for (c, r) in file.cameras.iter().zip(raw["cameras"].as_array().unwrap()) {
                assert_eq!(c.name, r["Name"].as_str().unwrap());
                assert_eq!(c.resolution[0] as u64, r["Resolution"][0].as_u64().unwrap());
                assert_eq!(c.resolution[1] as u64, r["Resolution"][1].as_u64().unwrap());
                assert_eq!(c.position.y, r["Position"][1].as_f64().unwrap());
                assert_eq!(c.rotation_deg[1], r["Rotation"][1].as_f64().unwrap());
                assert_eq!(
                    c.bit_depth_depth as u64,
                    r["BitDepthDepth"].as_u64().unwrap()
                );
                let hid = r
                    .get("HasInvalidDepth")
                    .is_none_or(|v| v.as_bool().unwrap());
                assert_eq!(c.has_invalid_depth, hid);
            }
        }
    });
}

#[test]
fn technicolor_museum() {
    let Some(dir) = data_dir() else {
        return;
    };
    let file = load(&dir, "TechnicolorMuseum.json");
    let raw_json = raw(&dir, "TechnicolorMuseum.json");
    assert_eq!(file.content_name.as_deref(), Some("TechnicolorMuseum"));
    assert_eq!(file.bounding_box_center, Some(DVec3::new(0.0, 0.0, 1.65)));
    assert_eq!((file.fps, file.frames_number), (Some(30.0), Some(300)));
    assert_eq!(file.informative["Cameras_number"], 24);
    let src = file.source_cameras();
    assert_eq!(names(&src), vn(24));
    for c in &src {
        let r = raw_json["cameras"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["Name"] == c.name.as_str())
            .unwrap();
        let arr = |k: &str| -> Vec<f64> {
            r[k].as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        assert_eq!(r["Projection"], "Equirectangular");
        assert_eq!(c.resolution, [2048, 2048]);
        let (hor, ver) = erp_ranges(c);
        assert_eq!((hor, ver), ([-90.0, 90.0], [-90.0, 90.0]));
        assert_eq!(hor.to_vec(), arr("Hor_range"));
        assert_eq!(ver.to_vec(), arr("Ver_range"));
        assert_eq!(c.depth_range, [0.5, 25.0]);
        assert_eq!(c.depth_range.to_vec(), arr("Depth_range"));
        assert_eq!(c.position.to_array().to_vec(), arr("Position"));
        assert_eq!(c.rotation_deg.to_vec(), arr("Rotation"));
        assert_eq!((c.bit_depth_color, c.bit_depth_depth), (10, 10));
        assert!(
            c.has_invalid_depth,
            "absent HasInvalidDepth defaults to true"
        );
        assert_eq!(c.color_space, "YUV420");
        assert_eq!(c.extra["Depthmap"], 1);
        assert!(!c.far_is_infinite());
    }
    let v0 = file.camera("v0").unwrap();
    assert_eq!(v0.position, DVec3::new(0.0777, -0.1429, 1.3872));
    assert_eq!(v0.rotation_deg, [-61.4676, 40.3759, 0.0]);
    assert_eq!(file.cameras.len(), 46);
    assert_eq!(
        file.camera("center").map(|c| c.resolution),
        Some([4096, 2048])
    );
    let vp = file.camera("viewport").unwrap();
    assert_eq!(
        vp.projection,
        Projection::Perspective {
            focal: [1024.0, 1024.0],
            principal: [1024.0, 1024.0]
        }
    );
    // 10-bit depth: level 1023 is near.
    assert_eq!(v0.depth_from_level(1023), Some(0.5));
    assert_eq!(v0.depth_from_level(0), None);
}

#[test]
fn museum_optical_axis_and_pitch_sign() {
    let Some(data) = data_dir() else {
        return;
    };
    let file = load(&data, "TechnicolorMuseum.json");
    let v0 = file.camera("v0").unwrap();
    // The centre pixel of v0 looks along its optical axis R * (1, 0, 0).
    let centre = DVec2::new(1024.0, 1024.0);
    let dir = v0.rotation() * v0.ray(centre);
    assert!((dir - v0.rotation() * DVec3::X).length() < 1e-12);
    assert!((dir - v0.forward()).length() < 1e-12);
    // v0 has pitch +40.4 and sits below the rig centre: it looks down.
    assert!(v0.forward().z < -0.6, "{}", v0.forward());
    // The Museum rig looks outward: with positive pitch = down every source view's optical axis
    // points within 20 degrees of its offset from the rig centre (the opposite pitch sign would
    // turn the +-40 degree cameras by about 80 degrees).
    let centre = file.bounding_box_center.unwrap();
    for c in file.source_cameras() {
        let out = (c.position - centre).normalize();
        assert!(
            c.forward().dot(out) > 20f64.to_radians().cos(),
            "{}",
            c.name
        );
    }
    // And the TMIV version of the rig is the same.
    let b01 = load(&data, "tmiv_ctc/B01.json");
    for c in b01.source_cameras() {
        let r = file.camera(&c.name).unwrap();
        assert_eq!((c.position, c.rotation_deg), (r.position, r.rotation_deg));
    }
}

#[test]
fn tmiv_museum_b01() {
    let Some(dir) = data_dir() else {
        return;
    };
    let file = load(&dir, "tmiv_ctc/B01.json");
    assert_eq!(file.content_name.as_deref(), Some("Museum"));
    assert_eq!(file.extra["lengthsInMeters"], true);
    let src = file.source_cameras();
    assert_eq!(names(&src), vn(24));
    for c in &src {
        assert_eq!(c.bit_depth_depth, 16);
        assert!(!c.has_invalid_depth);
        assert_eq!(c.resolution, [2048, 2048]);
        assert_eq!(erp_ranges(c), ([-90.0, 90.0], [-90.0, 90.0]));
        assert_eq!(c.depth_range, [0.5, 25.0]);
        assert_eq!(c.extra["BitDepthEntities"], 8);
    }
    // 16-bit, no invalid level: level 0 is far.
    let z = src[0].depth_from_level(0).unwrap();
    assert!((z - 25.0).abs() < 1e-12);
    assert_eq!(src[0].depth_from_level(65535), Some(0.5));
    let vp = file.camera("viewport").unwrap();
    assert!(vp.has_invalid_depth);
    assert_eq!(vp.resolution, [1920, 1080]);
}

#[test]
fn hijack_classroom_and_tmiv_a01_c01() {
    let Some(dir) = data_dir() else {
        return;
    };
    let hijack = load(&dir, "TechnicolorHijack.json");
    assert_eq!(names(&hijack.source_cameras()), vn(10));
    let v0 = hijack.camera("v0").unwrap();
    assert_eq!(v0.position, DVec3::new(0.3, 0.0, 1.65));
    assert_eq!(v0.resolution, [4096, 4096]);
    assert_eq!(erp_ranges(v0), ([-90.0, 90.0], [-90.0, 90.0]));
    assert_eq!(
        hijack.camera("i3").unwrap().rotation_deg,
        [-6.9, 15.3, -10.5]
    );
    assert_eq!(hijack.cameras.len(), 27);

    let classroom = load(&dir, "ClassroomVideo.json");
    assert_eq!(names(&classroom.source_cameras()), vn(15));
    let v1 = classroom.camera("v1").unwrap();
    assert_eq!(v1.position, DVec3::new(-0.0519615242, 0.03, 0.0));
    assert_eq!(v1.resolution, [4096, 2048]);
    assert_eq!(erp_ranges(v1), ([-180.0, 180.0], [-90.0, 90.0]));
    assert_eq!(v1.depth_range, [0.8, 1000.0]);
    assert!(v1.far_is_infinite(), "far >= 1000 is infinity");
    assert_eq!(v1.depth_from_level(1023), Some(0.8));
    let z = v1.depth_from_level(1).unwrap();
    assert!((z - 0.8 * 1023.0).abs() < 1e-9);
    assert_eq!(classroom.informative["Document"], "MPEG2018/M42415");

    let a01 = load(&dir, "tmiv_ctc/A01.json");
    assert_eq!(a01.content_name.as_deref(), Some("ClassroomVideo"));
    assert_eq!(names(&a01.source_cameras()), vn(15));
    for c in &a01.cameras {
        assert_eq!(c.depth_range, [0.8, f64::INFINITY], "{}", c.name);
        assert_eq!(c.bit_depth_depth, 16);
    }
    let v14 = a01.camera("v14").unwrap();
    assert_eq!(v14.position, DVec3::new(0.1039230485, 0.0, 0.0));
    assert_eq!(v14.depth_from_level(65535), Some(0.8));
    assert_eq!(v14.depth_from_level(0), Some(f64::INFINITY));
    // "inf" is written as RVS's infinite far plane, 1000, which RVS reads (it aborts on
    // "inf") and which decodes to the same depths.
    let text = a01.to_json_string();
    assert!(!text.contains("inf"), "{text}");
    let back = CameraFile::from_json_str(&text, "A01.json").unwrap();
    let b14 = back.camera("v14").unwrap();
    assert_eq!(b14.depth_range[1], 1000.0);
    for level in [0, 1, 100, 40000, 65535] {
        assert_eq!(
            b14.depth_from_level(level),
            v14.depth_from_level(level),
            "{level}"
        );
    }

    let c01 = load(&dir, "tmiv_ctc/C01.json");
    assert_eq!(c01.content_name.as_deref(), Some("Hijack"));
    assert_eq!(names(&c01.source_cameras()), vn(10));
    for c in c01.source_cameras() {
        assert_eq!(c.resolution, [4096, 2048]);
        assert_eq!(erp_ranges(c), ([-90.0, 90.0], [-45.0, 45.0]));
    }
}

#[test]
fn perspective_d01_and_j01() {
    let Some(dir) = data_dir() else {
        return;
    };
    let d01 = load(&dir, "tmiv_ctc/D01.json");
    assert_eq!(d01.content_name.as_deref(), Some("Painter"));
    let src = d01.source_cameras();
    assert_eq!(names(&src), vn(16));
    let v0 = d01.camera("v0").unwrap();
    assert_eq!(
        v0.projection,
        Projection::Perspective {
            focal: [2410.34, 2410.34],
            principal: [1041.39, 478.78]
        }
    );
    assert_eq!(v0.resolution, [2048, 1088]);
    assert_eq!(v0.depth_range, [1.808811, 5.402476]);
    assert_eq!(v0.position, DVec3::new(0.0, 0.070822, 0.069605));
    assert!(!v0.has_invalid_depth);
    assert_eq!(d01.camera("viewport").unwrap().depth_range, [1.0, 10.0]);
    assert!(d01.cameras.iter().all(|c| !c.is_equirect()));
    // v0 sits left (+y) of v5 (the origin): a point straight ahead of v5 appears right of the
    // principal point in v0 (negative y in v0's frame), at the same forward depth.
    let v5 = d01.camera("v5").unwrap();
    let (p, z) = v5.warp(v0, DVec2::new(1043.09, 480.55), 3.0).unwrap();
    assert!(p.x > 1041.39 && (z - 3.0).abs() < 1e-12, "{p}");

    let j01 = load(&dir, "tmiv_ctc/J01.json");
    assert_eq!(j01.content_name.as_deref(), Some("Kitchen"));
    let src = j01.source_cameras();
    let want: Vec<String> = (0..25).map(|i| format!("v{i:02}")).collect();
    assert_eq!(names(&src), want, "sourceCameraNames order, not file order");
    assert_eq!(j01.cameras[0].name, "v20");
    for c in &src {
        assert_eq!(c.resolution, [1920, 1080]);
        assert_eq!(c.depth_range, [2.24, 7.17]);
        assert_eq!(c.bit_depth_depth, 10);
    }
    let v04 = j01.camera("v04").unwrap();
    assert_eq!(
        v04.position,
        DVec3::new(0.0, -0.800000011920929, 0.800000011920929)
    );
    let vp = j01.camera("viewport").unwrap();
    assert_eq!((vp.bit_depth_depth, vp.has_invalid_depth), (16, true));
}

#[test]
fn json_round_trip() {
    let dir_scratch = crate::test_support::TempDir::new("mpeg-rt");
    let dir = dir_scratch.path().to_path_buf();
    with_all_files("rt", |files| {
        for f in files {
            let mut a = CameraFile::from_json_file(f).unwrap();
            // An infinite far plane ("inf") is written as RVS's 1000, which means the same.
            for c in a.cameras.iter_mut() {
                if c.depth_range[1].is_infinite() {
                    c.depth_range[1] = crate::mpeg::FAR_INFINITY_M;
                }
            }
            let b = CameraFile::from_json_str(&a.to_json_string(), f).unwrap();
            assert_eq!(a, b, "{}", f.display());
            let out = dir.join(f.file_name().unwrap());
            a.write(&out).unwrap();
            let c = CameraFile::from_json_file(&out).unwrap();
            assert_eq!(a.cameras, c.cameras, "{}", f.display());
            assert_eq!(a, c);
            // The keys of every camera survive (HasInvalidDepth may be added).
            let raw: Value = serde_json::from_str(&std::fs::read_to_string(f).unwrap()).unwrap();
            let written: Value =
                serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
            for (r, w) in raw["cameras"]
                .as_array()
                .unwrap()
                .iter()
                .zip(written["cameras"].as_array().unwrap())
            {
                for (k, v) in r.as_object().unwrap() {
                    let same = match (v.as_f64(), w[k].as_f64()) {
                        (Some(x), Some(y)) => x == y,
                        _ => v == &w[k],
                    };
                    let same = same
                        || v.as_array().is_some_and(|a| {
                            a.iter().zip(w[k].as_array().unwrap()).all(|(x, y)| {
                                x == y
                                    || x.as_f64().is_some() && x.as_f64() == y.as_f64()
                                    // "inf" is written as RVS's 1000.
                                    || x == "inf" && y.as_f64() == Some(1000.0)
                            })
                        });
                    assert!(same, "{}: {k}: {v} vs {}", f.display(), w[k]);
                }
            }
            for k in raw.as_object().unwrap().keys() {
                assert!(
                    written.get(k).is_some(),
                    "{}: top-level {k} lost",
                    f.display()
                );
            }
        }
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_camera_pixel_round_trip() {
    with_all_files("px", |files| {
        for f in files {
            let file = CameraFile::from_json_file(f).unwrap();
            for c in &file.cameras {
                let (w, h) = (c.width() as f64, c.height() as f64);
                let [near, far] = c.depth_range;
                let far = if c.far_is_infinite() { 100.0 } else { far };
                for (fx, fy) in [
                    (0.5, 0.5),
                    (0.0, 0.0),
                    (1.0, 1.0),
                    (0.13, 0.71),
                    (0.86, 0.22),
                    (0.5, 0.0),
                ] {
                    let p = DVec2::new(
                        (fx * w).floor().min(w - 1.0) + 0.5,
                        (fy * h).floor().min(h - 1.0) + 0.5,
                    );
                    for d in [near, (near + far) / 2.0, far] {
                        let x = c.unproject(p, d);
                        let (q, d2) = c
                            .project(x)
                            .unwrap_or_else(|| panic!("{}: {}: {p} at {d}", f.display(), c.name));
                        assert!((q - p).length() < 1e-6, "{}: {p} -> {q}", c.name);
                        assert!((d2 - d).abs() < 1e-9 * d, "{}: {d} -> {d2}", c.name);
                        assert!(c.in_image(q));
                        // Through the world and back.
                        let y = c.to_camera(c.to_world(x));
                        assert!((y - x).length() < 1e-9);
                    }
                }
            }
        }
    });
}

#[test]
fn relative_transform_between_rig_cameras() {
    for file in museum_rigs() {
        let (v0, v1) = (file.camera("v0").unwrap(), file.camera("v1").unwrap());
        let (a, b) = relative_transform(v0, v1);
        let r1 = v0.rotation();
        let r2 = v1.rotation();
        assert!((a - r2.transpose() * r1).abs_diff_eq(glam::DMat3::ZERO, 1e-15));
        assert!((b + r2.transpose() * (v1.position - v0.position)).length() < 1e-15);
        for (px, d) in [
            ((1024.0, 1024.0), 2.0),
            ((300.5, 1700.5), 5.0),
            ((1900.5, 80.5), 0.7),
        ] {
            let x = v0.unproject(DVec2::new(px.0, px.1), d);
            let y = a * x + b;
            assert!((y - v1.to_camera(v0.to_world(x))).length() < 1e-12);
            assert!((v1.to_world(y) - v0.to_world(x)).length() < 1e-12);
        }
        // A world point 3 m along v0's axis, seen by the camera that looks most like v0,
        // warps from one view onto the other.
        let world = v0.position + 3.0 * v0.forward();
        let other = file
            .source_cameras()
            .into_iter()
            .filter(|c| c.name != "v0")
            .max_by(|p, q| {
                let dp = p.forward().dot(v0.forward());
                dp.total_cmp(&q.forward().dot(v0.forward()))
            })
            .unwrap();
        let (pa, da) = v2_project(v0, world);
        let (pb, db) = v2_project(other, world);
        let (q, dq) = v0.warp(other, pa, da).unwrap();
        assert!(
            (q - pb).length() < 1e-6 && (dq - db).abs() < 1e-9,
            "{:?}",
            file.content_name
        );
    }
}

fn v2_project(c: &Camera, world: DVec3) -> (DVec2, f64) {
    c.project(c.to_camera(world)).unwrap()
}

#[test]
fn rig_cameras_agree_with_render() {
    let mut files = museum_rigs();
    files.push(RigLayout::Classroom.default_file());
    if let Some(dir) = data_dir() {
        files.push(load(&dir, "tmiv_ctc/D01.json"));
    }
    let mut cameras: Vec<&Camera> = Vec::new();
    for f in &files {
        for name in ["v0", "v3", "v13", "center", "viewport"] {
            cameras.extend(f.camera(name));
        }
    }
    assert!(cameras.len() >= 9);
    for c in cameras {
        let rc = c.to_render_camera();
        rc.validate().unwrap();
        for p in [
            DVec2::new(0.5, 0.5),
            DVec2::new(c.width() as f64 / 2.0, c.height() as f64 / 2.0),
            DVec2::new(c.width() as f64 * 0.3 + 0.5, c.height() as f64 * 0.8 + 0.5),
        ] {
            let (o, dir) = rc.pixel_ray(p.x, p.y);
            let want = omaf_to_bevy(c.rotation() * c.ray(p).normalize());
            assert!((dir - want).length() < 1e-9, "{}: {p}", c.name);
            assert!((o - omaf_to_bevy(c.position)).length() < 1e-12);
        }
    }
}

#[test]
fn errors_name_file_and_field() {
    // The built-in Museum-like rig: `viewport`, `center`, then `v0` at index 2.
    let text = RigLayout::Museum.default_file().to_json_string();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["cameras"][2]["Name"], "v0");
    let check = |v: &Value, field: &str| {
        let e = CameraFile::from_json_value(v, "Museum.json").unwrap_err();
        match &e {
            LfError::Field { path, field: f, .. } => {
                assert_eq!(path, Path::new("Museum.json"));
                assert_eq!(f, field, "{e}");
            }
            other => panic!("{other:?}"),
        }
        assert!(e.to_string().contains("Museum.json"), "{e}");
    };
    let good = v.clone();
    v["cameras"][3]
        .as_object_mut()
        .unwrap()
        .remove("Resolution");
    check(&v, "cameras[3].Resolution");
    let mut v = good.clone();
    v["cameras"][3]["Resolution"] = serde_json::json!([2048, 0]);
    check(&v, "cameras[3].Resolution");
    let mut v = good.clone();
    v["cameras"][2]["Depth_range"] = serde_json::json!([0.5, "far"]);
    check(&v, "cameras[2].Depth_range");
    let mut v = good.clone();
    v["cameras"][5]["Projection"] = serde_json::json!("Fisheye");
    check(&v, "cameras[5].Projection");
    let mut v = good.clone();
    v["cameras"][0]
        .as_object_mut()
        .unwrap()
        .remove("Principle_point");
    check(&v, "cameras[0].Principle_point");
    let mut v = good.clone();
    v["cameras"][4]["Name"] = serde_json::json!("v0");
    check(&v, "cameras[4].Name");
    // Names that would lead out of a dataset folder once they are part of a file name.
    for bad in ["../../escaped_v0", "/tmp/abs", "a\\b", "", "v..0"] {
        let mut v = good.clone();
        v["cameras"][4]["Name"] = serde_json::json!(bad);
        check(&v, "cameras[4].Name");
    }
    let mut v = good.clone();
    v["cameras"][4]["BitDepthDepth"] = serde_json::json!(0);
    check(&v, "cameras[4].BitDepthDepth");
    let mut v = good.clone();
    v["sourceCameraNames"] = serde_json::json!(["v0", "nope"]);
    check(&v, "sourceCameraNames[1]");
    let mut v = good;
    v.as_object_mut().unwrap().remove("Version");
    check(&v, "Version");

    // Invalid JSON: a decode error with serde_json's line and column.
    let e = CameraFile::from_json_str(
        "{\n  \"Version\": \"3.0\",\n  \"cameras\": [,]\n}",
        "x.json",
    )
    .unwrap_err();
    match &e {
        LfError::Decode { path, reason } => {
            assert_eq!(path, Path::new("x.json"));
            assert!(reason.contains("line 3"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    // A missing file: an I/O error naming it.
    let e = CameraFile::from_json_file(std::env::temp_dir().join("no_such.json")).unwrap_err();
    assert!(matches!(e, LfError::Io { .. }) && e.to_string().contains("no_such.json"));
}

#[test]
fn minimal_rvs_file_without_optional_keys() {
    let text = r#"{"Version": "2.0", "cameras": [{"Name": "virtual", "Position": [0, 0, 0],
        "Rotation": [10, 0, 0], "Resolution": [640, 480], "Projection": "Perspective",
        "Focal": [500, 500], "Principle_point": [320, 240], "Depth_range": [0.3, 100],
        "BitDepthColor": 8, "BitDepthDepth": 16}]}"#;
    let f = CameraFile::from_json_str(text, "virtual.json").unwrap();
    assert_eq!(f.version, "2.0");
    assert_eq!((f.content_name.as_deref(), f.fps), (None, None));
    assert!(f.informative.is_null());
    let c = &f.cameras[0];
    assert_eq!(
        (c.color_space.as_str(), c.has_invalid_depth),
        ("YUV420", true)
    );
    assert!(f.source_cameras().is_empty());
    let back = CameraFile::from_json_str(&f.to_json_string(), "v.json").unwrap();
    assert_eq!(back, f);
    let out: Value = serde_json::from_str(&f.to_json_string()).unwrap();
    assert!(out.get("Fps").is_none() && out.get("Informative").is_none());
    assert_eq!(
        out["cameras"][0]["Resolution"],
        serde_json::json!([640, 480])
    );
}
