//! View selection on Museum-like rigs (24 ERP 180 x 180 degree source views) around a
//! synthetic room, at a small resolution: the built-in rig always, MPEG's Technicolor Museum
//! rig too when `LFVR_TEST_DATA` names the folder that holds `mpeg_cameras/`.

use glam::{DVec2, DVec3};
use lightfield::mpeg::{Camera, CameraFile, RigLayout};
use lightfield::select::*;
use lightfield::test_data::real_data;

/// The built-in Museum-like rig, and MPEG's Technicolor Museum rig when available.
fn museum_rigs() -> Vec<CameraFile> {
    let mut rigs = vec![RigLayout::Museum.default_file()];
    if let Some(p) = real_data("mpeg_cameras/TechnicolorMuseum.json") {
        rigs.push(CameraFile::from_json_file(&p).expect("MPEG's Museum camera file"));
    }
    rigs
}

/// The camera at `1 / scale` of its resolution (ERP: the ranges stay).
fn scaled(c: &Camera, scale: u32) -> Camera {
    let mut c = c.clone();
    c.resolution = [c.resolution[0] / scale, c.resolution[1] / scale];
    c
}

/// Radial depth from each pixel of `camera` to a sphere of radius 3.5 m around `centre`.
fn room_depth(camera: &Camera, centre: DVec3) -> Vec<f32> {
    let (w, h) = (camera.width(), camera.height());
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let dir = (camera.rotation() * camera.ray(DVec2::new(x as f64 + 0.5, y as f64 + 0.5)))
                .normalize();
            let o = camera.position - centre;
            let b = o.dot(dir);
            out.push((-b + (b * b - o.length_squared() + 3.5 * 3.5).sqrt()) as f32);
        }
    }
    out
}

#[test]
fn algorithms_on_museum_rigs_keep_their_order() {
    for file in museum_rigs() {
        algorithms_keep_their_order(&file);
    }
}

fn algorithms_keep_their_order(file: &CameraFile) {
    let centre = file.bounding_box_center.expect("BoundingBox_center");
    let sources: Vec<Camera> = file
        .source_cameras()
        .iter()
        .map(|c| scaled(c, 16))
        .collect();
    assert_eq!(sources.len(), 24);
    let clouds: Vec<PointCloud> = sources
        .iter()
        .map(|c| PointCloud::from_depth(c, &room_depth(c, centre), 1).unwrap())
        .collect();
    let mut target = scaled(file.camera("center").expect("center camera"), 16);
    let refs: Vec<&Camera> = sources.iter().collect();
    for (offset, yaw) in [(DVec3::ZERO, 0.0), (DVec3::new(0.1, -0.15, 0.05), 30.0)] {
        target.position = centre + offset;
        target.rotation_deg = [yaw, 0.0, 0.0];
        let masks: Vec<Mask> = clouds
            .iter()
            .map(|c| coverage_mask(c, &target, HoleFilter::default()))
            .collect();
        let all = all_views(&masks);
        // The rig's 24 half-sphere views leave little of the full sphere unseen.
        assert!(all.coverage > 0.95, "all views cover {:.4}", all.coverage);
        for k in [2, 4] {
            let opt = optimal(&masks, k);
            let g = greedy(&masks, k);
            let p = pixel_importance(&masks, k);
            let geo = geometry_baseline(&refs, &target, k, GeometryWeights::default(), &masks);
            assert!(
                opt.covered >= g.covered && opt.covered >= p.covered && opt.covered >= geo.covered
            );
            assert!(g.covered as f64 >= (1.0 - 1.0 / std::f64::consts::E) * opt.covered as f64);
            assert!(all.covered >= opt.covered);
            // The scene-aware greedy choice beats choosing by pose alone.
            assert!(
                g.covered >= geo.covered,
                "k {k}: greedy {} < geometry {}",
                g.covered,
                geo.covered
            );
        }
    }
}

/// Indicative timings at the real 2048 x 2048 resolution (not a benchmark; `lfvr bench select`
/// is where figures belong): `cargo test --release -p lightfield --test selection -- --ignored
/// --nocapture`.
#[test]
#[ignore]
fn museum_rig_timing() {
    let file = RigLayout::Museum.default_file();
    let centre = file.bounding_box_center.unwrap();
    let sources: Vec<Camera> = file.source_cameras().into_iter().cloned().collect();
    let depths: Vec<Vec<f32>> = sources.iter().map(|c| room_depth(c, centre)).collect();
    let mut target = file.camera("v0").unwrap().clone();
    target.position = centre + DVec3::new(0.05, 0.05, 0.0);
    for d in [16, 8, 4, 2, 1] {
        let clouds: Vec<PointCloud> = sources
            .iter()
            .zip(&depths)
            .map(|(c, z)| PointCloud::from_depth(c, z, d).unwrap())
            .collect();
        let t = std::time::Instant::now();
        let masks: Vec<Mask> = clouds
            .iter()
            .map(|c| coverage_mask(c, &target, HoleFilter::default()))
            .collect();
        let mask_ms = t.elapsed().as_secs_f64() * 1e3;
        let g = greedy(&masks, 4);
        let t = std::time::Instant::now();
        let o = optimal(&masks, 4);
        let opt_ms = t.elapsed().as_secs_f64() * 1e3;
        println!(
            "d {d:2}: masks {mask_ms:8.1} ms, greedy {:6.2} ms ({:.3} %), optimal {opt_ms:8.1} ms ({:.3} %)",
            g.time.as_secs_f64() * 1e3,
            100.0 * g.coverage,
            100.0 * o.coverage
        );
    }
}
