//! The files in `assets/` are what their generators write (see `assets/README.md`), so they
//! cannot drift from the built-in scenes, rigs and trace settings.

use lightfield_vr::lightfield::mpeg::{CameraFile, RigLayout};
use lightfield_vr::lightfield::mvd::scene_origin;
use lightfield_vr::lightfield::render::Scene;
use lightfield_vr::lightfield::trace::{TraceSettings, generate_trace, read_pose_trace};
use std::path::{Path, PathBuf};

fn asset(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(rel)
}

#[test]
fn scenes_are_the_built_in_ones() {
    for name in ["lab", "museum"] {
        let file = Scene::from_json_file(asset(&format!("scenes/{name}.json"))).unwrap();
        assert_eq!(Some(file), Scene::by_name(name), "{name}");
    }
}

#[test]
fn rigs_are_the_built_in_layouts() {
    for (name, layout) in [
        ("museum", RigLayout::Museum),
        ("classroom", RigLayout::Classroom),
    ] {
        let file = CameraFile::from_json_file(asset(&format!("rigs/{name}.json"))).unwrap();
        assert_eq!(
            file.to_json_string(),
            layout.default_file().to_json_string(),
            "{name}"
        );
    }
}

#[test]
fn the_walk_stays_inside_the_museum_rigs_captured_volume() {
    let poses = read_pose_trace(&asset("traces/museum_walk.csv")).unwrap();
    let generated = generate_trace(&TraceSettings {
        frames: 300,
        seed: 7,
        ..TraceSettings::default()
    });
    assert_eq!(poses.len(), generated.len());
    for (a, b) in poses.iter().zip(&generated) {
        let (a, b) = (a.to_array(), b.to_array());
        assert!(
            a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-12),
            "{a:?} {b:?}"
        );
    }
    let rig = RigLayout::Museum.default_file();
    let centre = scene_origin(&rig);
    let (lo, hi) = rig.source_cameras().iter().fold(
        (bevy::math::DVec3::INFINITY, bevy::math::DVec3::NEG_INFINITY),
        |(lo, hi), c| (lo.min(c.position - centre), hi.max(c.position - centre)),
    );
    for (i, p) in poses.iter().enumerate() {
        assert!(
            (p.position.cmpge(lo) & p.position.cmple(hi)).all(),
            "row {i}: {:?} outside {lo} .. {hi}",
            p.position
        );
    }
    // A walk, not a still head: it spans centimetres and turns tens of degrees.
    let span = poses
        .iter()
        .map(|p| p.position)
        .fold(bevy::math::DVec3::ZERO, |m, q| m.max(q.abs()));
    assert!(span.max_element() > 0.05, "{span}");
    assert!(poses.iter().any(|p| p.yaw_deg.abs() > 10.0));
}
