//! The 3DoF+ pipeline as Bevy systems, on the CPU (no GPU needed): a multi-view dataset loaded
//! through the asset server, the head pose from the head entity, the selection and the
//! synthesis on the task pools, held to the core's selector and synthesizer at the same pose.

use bevy::prelude::*;
use lightfield_vr::experiment::{ExperimentLog, PoseTraceExperiment, rows_csv};
use lightfield_vr::lfvr_assets::{ActiveDataset, DisplayedPanorama, MultiViewDataset};
use lightfield_vr::lfvr_gaze::GazeHead;
use lightfield_vr::lfvr_select::{
    HeadPose, ViewSelection, ViewSelectionSettings, ViewSelectionState, ViewSetChanged,
};
use lightfield_vr::lfvr_synth::{
    ViewSynthesis, ViewSynthesisSettings, ViewSynthesisState, three_dof_idle,
};
use lightfield_vr::lightfield::mvd::MvdDataset;
use lightfield_vr::lightfield::pose::Pose;
use lightfield_vr::lightfield::render::RenderOptions;
use lightfield_vr::lightfield::select::Selector;
use lightfield_vr::lightfield::synth::synthesize;
use lightfield_vr::lightfield::test_support::TempDir;

fn app() -> App {
    lightfield_vr::headless::three_dof_cpu_app(std::path::Path::new("/"), false)
}

/// An absolute path as an asset path under the tests' asset root `/`.
fn rel(p: &std::path::Path) -> String {
    p.strip_prefix("/").unwrap().to_string_lossy().into_owned()
}

fn set_head(app: &mut App, pose: &Pose) {
    let (t, r) = pose.to_bevy();
    let world = app.world_mut();
    let mut q = world.query_filtered::<&mut GlobalTransform, With<GazeHead>>();
    let g =
        GlobalTransform::from(Transform::from_translation(t.as_vec3()).with_rotation(r.as_quat()));
    match q.iter_mut(world).next() {
        Some(mut h) => *h = g,
        None => {
            world.spawn((GazeHead, g));
        }
    }
}

/// Loads the dataset at `path` (a folder or a camera file) and makes it the active one.
fn activate(app: &mut App, path: impl AsRef<std::path::Path>) {
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<MultiViewDataset>(rel(path.as_ref()));
    app.insert_resource(ActiveDataset(handle));
}

/// Updates `app` until `done` holds (at most 20 000 frames of at least 1 ms); whether it did.
fn update_until(app: &mut App, done: impl Fn(&World) -> bool) -> bool {
    for _ in 0..20_000 {
        app.update();
        if done(app.world()) {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    false
}

fn settle(app: &mut App) {
    for _ in 0..20_000 {
        app.update();
        let w = app.world();
        if three_dof_idle(
            w.resource::<ViewSelection>(),
            w.resource::<ViewSelectionState>(),
            w.resource::<ViewSynthesis>(),
            w.resource::<ViewSynthesisState>(),
        ) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    panic!(
        "the 3DoF+ pipeline did not settle: {:?}",
        app.world().resource::<ViewSelectionState>().error
    );
}

/// The Museum-like rig's 24 views at 64 x 64 pixels.
fn dataset(name: &str) -> TempDir {
    let dir = TempDir::new(name);
    lightfield_vr::lightfield::test_support::museum_dataset(dir.path(), 1.0 / 32.0);
    dir
}

#[test]
fn the_pipeline_selects_and_synthesizes_what_the_core_does_at_the_head_pose() {
    let dir = dataset("three-dof-app");
    let mut app = app();
    activate(&mut app, dir.path().join("cameras.json"));
    let pose = Pose::from_array([0.1, -0.05, 0.02, 30.0, -10.0, 0.0]);
    set_head(&mut app, &pose);
    settle(&mut app);

    // The core at the same pose.
    let ds = MvdDataset::open(dir.path()).unwrap();
    let views = ds.load_source_views(0).unwrap();
    let settings = app.world().resource::<ViewSelectionSettings>().clone();
    let selector = Selector::from_views(&ds.cameras, &views, settings.d, dir.path()).unwrap();
    let sel = app.world().resource::<ViewSelection>().clone();
    assert!(
        (sel.pose.position - pose.position).length() < 1e-6,
        "{:?}",
        sel.pose
    );
    // The rig's 360-degree `center` panorama at the head position, world-aligned.
    let target = selector.viewer_target(&sel.pose);
    assert_eq!(target.name, "target");
    assert!(target.is_full_sphere() && target.rotation_deg == [0.0; 3]);
    assert_eq!(sel.target.as_ref(), Some(&target));
    let masks = selector.masks(&target);
    let want = selector.select(settings.algorithm, settings.k, &target, &masks, None);
    assert_eq!(sel.views, want.views);
    assert_eq!(sel.coverage, want.coverage);
    assert!(sel.inside_volume);
    assert_eq!(
        sel.names,
        want.views
            .iter()
            .map(|&i| views[i].camera.name.clone())
            .collect::<Vec<_>>()
    );

    let synth = app.world().resource::<ViewSynthesis>().clone();
    let sources: Vec<_> = want.views.iter().map(|&i| views[i].source()).collect();
    let core = synthesize(
        &sources,
        &target,
        &app.world().resource::<ViewSynthesisSettings>().synth,
    )
    .unwrap();
    let got = synth.result.as_ref().unwrap();
    assert_eq!(got.covered, core.covered);
    let err = got.color.max_abs_diff(&core.color);
    assert!(err < 1e-6, "colour differs from the core by {err}");
    assert!(synth.coverage > 0.8, "{}", synth.coverage);

    // The displayed panorama is the synthesized view through the target camera's mapping.
    let shown = app.world().resource::<DisplayedPanorama>().clone();
    let mapping = shown.mapping.unwrap();
    assert_eq!(mapping.display, target.display());
    assert!(
        mapping
            .rotation
            .angle_between(target.pose().head_rotation().as_quat())
            < 1e-6
    );
    assert_eq!(shown.image, synth.image);
    let img = app
        .world()
        .resource::<Assets<Image>>()
        .get(&shown.image)
        .unwrap();
    let (x, y) = (17, 40);
    let i = y * target.width() + x;
    let texel = &img.data.as_ref().unwrap()[i * 4..i * 4 + 3];
    for c in 0..3 {
        assert_eq!(
            texel[c],
            (core.color.data[i * 3 + c].clamp(0.0, 1.0) * 255.0).round() as u8
        );
    }

    // New synthesis settings synthesize again, without a head move: no inpainting leaves
    // the uncovered pixels black.
    let before = synth.result.clone().unwrap();
    app.world_mut()
        .resource_mut::<ViewSynthesisSettings>()
        .synth
        .inpaint = lightfield_vr::lightfield::synth::Inpaint::None;
    settle(&mut app);
    let after = app
        .world()
        .resource::<ViewSynthesis>()
        .result
        .clone()
        .unwrap();
    assert!(!std::sync::Arc::ptr_eq(&before, &after), "no new synthesis");
    let hole = (0..after.covered.len()).find(|&p| !after.covered[p]);
    if let Some(p) = hole {
        assert_eq!(&after.color.data[p * 3..p * 3 + 3], &[0.0; 3]);
    }

    // A still head, a small move or a turn costs nothing (the panorama is all around); a step
    // past the threshold selects again.
    let generation = sel.generation;
    let small = Pose::from_array([0.105, -0.05, 0.02, 120.0, 20.0, 0.0]);
    set_head(&mut app, &small);
    for _ in 0..50 {
        app.update();
    }
    assert_eq!(
        app.world().resource::<ViewSelection>().generation,
        generation
    );
    let moved = Pose::from_array([-0.2, 0.15, 0.0, -150.0, 5.0, 0.0]);
    set_head(&mut app, &moved);
    settle(&mut app);
    let sel2 = app.world().resource::<ViewSelection>().clone();
    assert!(sel2.generation > generation);
    assert!((sel2.pose.position - moved.position).length() < 1e-6);
    assert_eq!(
        app.world().resource::<ViewSynthesis>().generation,
        sel2.generation
    );
    // New settings select again, and a new set is announced.
    app.world_mut().resource_mut::<ViewSelectionSettings>().k = 2;
    settle(&mut app);
    let sel3 = app.world().resource::<ViewSelection>().clone();
    assert_eq!(sel3.views.len(), 2);
    let changes: Vec<ViewSetChanged> = app
        .world_mut()
        .resource_mut::<Messages<ViewSetChanged>>()
        .drain()
        .collect();
    assert!(
        changes
            .iter()
            .any(|c| c.views == sel3.views && c.previous == sel2.views),
        "{changes:?}"
    );

    // Leaving the captured volume is reported.
    let outside = Pose::from_array([3.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    set_head(&mut app, &outside);
    settle(&mut app);
    assert!(!app.world().resource::<ViewSelection>().inside_volume);
}

#[test]
fn a_folder_without_views_is_a_load_error_naming_it() {
    let dir = TempDir::new("three-dof-empty");
    let mut app = app();
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<MultiViewDataset>(rel(dir.path()));
    for _ in 0..2000 {
        app.update();
        if let bevy::asset::LoadState::Failed(e) =
            app.world().resource::<AssetServer>().load_state(&handle)
        {
            let e = e.to_string();
            assert!(e.contains("cameras.json"), "{e}");
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    panic!(
        "the load neither failed nor finished: {:?}",
        app.world().resource::<AssetServer>().load_state(&handle)
    );
}

/// The experiment plugin's rows are what `lfvr reproduce selection` computes at the same poses:
/// the core's greedy set and coverage, and the synthesized view's PSNR and SSIM against the
/// ground-truth renderer's view (exactly: the same functions on the same inputs).
#[test]
fn a_pose_trace_experiment_records_what_the_core_computes_per_row() {
    use lightfield_vr::lightfield::metrics::{psnr_rgb, ssim};
    use lightfield_vr::lightfield::mvd::{render_view, scene_origin};
    use lightfield_vr::lightfield::select::Algorithm;
    let dir = dataset("three-dof-experiment");
    let mut app = app();
    app.insert_resource(ViewSelectionSettings {
        algorithm: Algorithm::Greedy,
        ..default()
    });
    activate(&mut app, dir.path());
    let poses = vec![
        Pose::from_array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Pose::from_array([0.1, 0.05, 0.0, 40.0, 10.0, 0.0]),
        // Within the re-selection thresholds of the row before, and turned (the panorama is
        // all around): the same set stays.
        Pose::from_array([0.102, 0.05, 0.0, 80.0, -10.0, 0.0]),
        Pose::from_array([-0.15, -0.1, 0.03, -120.0, -20.0, 5.0]),
    ];
    let csv = dir.path().join("rows.csv");
    app.insert_resource(PoseTraceExperiment {
        poses: poses.clone(),
        ground_truth: true,
        output: Some(csv.clone()),
        exit_when_done: true,
    });
    update_until(&mut app, |w| w.resource::<ExperimentLog>().done);
    let log = app.world().resource::<ExperimentLog>().clone();
    assert!(
        log.done,
        "the experiment did not finish: {} rows",
        log.rows.len()
    );
    assert_eq!(log.rows.len(), poses.len());
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), rows_csv(&log.rows));

    let ds = MvdDataset::open(dir.path()).unwrap();
    let views = ds.load_source_views(0).unwrap();
    let settings = app.world().resource::<ViewSelectionSettings>().clone();
    let selector = Selector::from_views(&ds.cameras, &views, settings.d, dir.path()).unwrap();
    let record = ds.render_record().unwrap().unwrap();
    let opts = RenderOptions {
        samples_per_axis: record.samples_per_axis,
        ..RenderOptions::default()
    };
    for (i, row) in log.rows.iter().enumerate() {
        // Row 2 shows the selection made at row 1's pose.
        let at = if i == 2 { poses[1] } else { poses[i] };
        assert_eq!(row.pose, poses[i]);
        assert!(
            (row.selected_at.position - at.position).length() < 1e-6,
            "row {i}"
        );
        let target = selector.viewer_target(&row.selected_at);
        let masks = selector.masks(&target);
        let want = selector.select(Algorithm::Greedy, settings.k, &target, &masks, None);
        let names: Vec<String> = want
            .views
            .iter()
            .map(|&v| views[v].camera.name.clone())
            .collect();
        assert_eq!(row.views, names, "row {i}");
        assert_eq!(row.coverage, want.coverage, "row {i}");
        let sources: Vec<_> = want.views.iter().map(|&v| views[v].source()).collect();
        let out = synthesize(&sources, &target, &Default::default()).unwrap();
        let (truth, _) = render_view(&record.scene, &target, scene_origin(&ds.cameras), &opts);
        let psnr = psnr_rgb(&out.color, &truth, None).unwrap();
        let s = ssim(&out.color, &truth, None).unwrap();
        assert!(
            (row.psnr_db.unwrap() - psnr).abs() < 1e-9,
            "row {i}: {:?} {psnr}",
            row.psnr_db
        );
        assert!((row.ssim.unwrap() - s).abs() < 1e-9, "row {i}");
        // 64 x 32 panoramas from 4 views of 64 x 64: a sanity bound, the equality is the test.
        assert!(psnr > 15.0, "row {i}: {psnr} dB");
    }
}

/// A head under a parent (a rig entity, as an XR tracking root is) is put at each row's pose
/// in the world: the rows complete, and the tracked head pose is the row's.
#[test]
fn a_pose_trace_experiment_moves_a_parented_head_to_the_pose_in_the_world() {
    let dir = dataset("three-dof-parented");
    let mut app = app();
    activate(&mut app, dir.path());
    let rig = Transform::from_xyz(0.5, -0.2, 1.0).with_rotation(Quat::from_rotation_y(0.7));
    let world = app.world_mut();
    let parent = world.spawn((rig, GlobalTransform::from(rig))).id();
    world.spawn((GazeHead, Transform::default(), ChildOf(parent)));
    let poses = vec![
        Pose::from_array([0.05, 0.0, 0.0, 10.0, 0.0, 0.0]),
        Pose::from_array([-0.1, 0.05, 0.02, -30.0, 5.0, 0.0]),
    ];
    app.insert_resource(PoseTraceExperiment {
        poses: poses.clone(),
        ground_truth: false,
        output: None,
        exit_when_done: false,
    });
    update_until(&mut app, |w| w.resource::<ExperimentLog>().done);
    let log = app.world().resource::<ExperimentLog>().clone();
    assert!(log.done, "{} of {} rows", log.rows.len(), poses.len());
    for (row, pose) in log.rows.iter().zip(&poses) {
        assert_eq!(row.pose, *pose);
        assert!(
            row.selected_at.position.distance(pose.position) < 1e-4,
            "{row:?}"
        );
    }
    let head = app.world().resource::<HeadPose>().0;
    let last = poses.last().unwrap();
    assert!(head.position.distance(last.position) < 1e-4, "{head:?}");
    assert!((head.yaw_deg - last.yaw_deg).abs() < 1e-3, "{head:?}");
}

/// An app on a fresh dataset `name` with depth of field `dof`, settled with the head 5 cm
/// ahead of the rig centre.
fn settled_with_depth_of_field(
    name: &str,
    dof: lightfield_vr::lightfield::synth::focus::DepthOfField,
) -> (TempDir, App) {
    let dir = dataset(name);
    let mut app = app();
    app.insert_resource(ViewSynthesisSettings {
        depth_of_field: Some(dof),
        ..default()
    });
    activate(&mut app, dir.path());
    set_head(&mut app, &Pose::from_array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0]));
    settle(&mut app);
    (dir, app)
}

/// Gaze-contingent depth of field on the synthesized view: the displayed image is the core's
/// blur of the core's synthesis at the synthesized depth under the gaze (straight ahead
/// without a gaze plugin), and switching it off shows the sharp view again.
#[test]
fn depth_of_field_blurs_the_shown_view_at_the_gaze_depth() {
    use lightfield_vr::lfvr_synth::gaze_focus;
    use lightfield_vr::lightfield::synth::focus::{DepthOfField, depth_of_field};
    let dof = DepthOfField {
        aperture_m: 0.03,
        ..DepthOfField::default()
    };
    let (_dir, mut app) = settled_with_depth_of_field("three-dof-dof", dof);
    let synth = app.world().resource::<ViewSynthesis>().clone();
    let out = synth.result.clone().unwrap();
    let target = synth.target.clone().unwrap();
    let focus = gaze_focus(&out, &target, Vec3::NEG_Z).expect("a depth straight ahead");
    assert_eq!(synth.focus.map(|f| f.0), Some(focus));
    let want = depth_of_field(&out.color, &out.depth, &target, focus, &dof).unwrap();
    let texel = |app: &App, i: usize| {
        let img = app
            .world()
            .resource::<Assets<Image>>()
            .get(&synth.image)
            .unwrap();
        img.data.as_ref().unwrap()[i * 4]
    };
    // The plugin's own 8-bit conversion of the blurred and the sharp colour.
    let (want, sharp) = (
        lightfield_vr::lfvr_assets::rgba8_texels(&want.data),
        lightfield_vr::lfvr_assets::rgba8_texels(&out.color.data),
    );
    let changed = (0..out.covered.len())
        .filter(|&i| want[i * 4] != sharp[i * 4])
        .collect::<Vec<_>>();
    assert!(!changed.is_empty(), "the blur changed nothing");
    for &i in changed.iter().take(50) {
        assert_eq!(texel(&app, i), want[i * 4], "pixel {i}");
    }
    // Off: the sharp view again.
    app.world_mut()
        .resource_mut::<ViewSynthesisSettings>()
        .depth_of_field = None;
    app.update();
    assert_eq!(app.world().resource::<ViewSynthesis>().focus, None);
    for &i in changed.iter().take(50) {
        assert_eq!(texel(&app, i), sharp[i * 4], "pixel {i}");
    }
}

/// Where the gaze meets the app's own geometry first ([`Gaze::scene_depth_m`]), the depth of
/// field focuses there, not on the synthesized depth behind it.
#[test]
fn depth_of_field_focuses_on_the_apps_geometry_under_the_gaze() {
    use lightfield_vr::lfvr_gaze::Gaze;
    use lightfield_vr::lfvr_synth::{gaze_focus, scene_focus};
    use lightfield_vr::lightfield::synth::focus::{DepthOfField, depth_of_field};
    let dof = DepthOfField {
        aperture_m: 0.03,
        ..DepthOfField::default()
    };
    let (_dir, mut app) = settled_with_depth_of_field("three-dof-dof-scene", dof);
    let synth = app.world().resource::<ViewSynthesis>().clone();
    let (out, target) = (synth.result.clone().unwrap(), synth.target.clone().unwrap());
    let behind = gaze_focus(&out, &target, Vec3::NEG_Z).unwrap();
    // The app's geometry 0.6 m ahead of the head, nearer than the synthesized scene there.
    assert!(behind > 1.0, "the scene straight ahead is at {behind} m");
    let hit = 0.6f32;
    app.insert_resource(Gaze {
        scene_depth_m: Some(hit),
        ..default()
    });
    settle(&mut app);
    let focus = scene_focus(&target, target.position, Vec3::NEG_Z, f64::from(hit)).unwrap();
    // Straight ahead the target's depth (forward or radial) is the distance itself.
    assert!((focus - f64::from(hit)).abs() < 1e-9, "{focus}");
    let synth = app.world().resource::<ViewSynthesis>().clone();
    assert_eq!(synth.focus.map(|f| f.0), Some(focus));
    let want = depth_of_field(&out.color, &out.depth, &target, focus, &dof).unwrap();
    let shown = app
        .world()
        .resource::<Assets<Image>>()
        .get(&synth.image)
        .unwrap();
    // The blurred colour as the plugin stores it (8-bit, the views' values).
    let want = lightfield_vr::lfvr_assets::rgba8_texels(&want.data);
    let data = shown.data.as_ref().unwrap();
    for i in (0..out.covered.len()).step_by(37) {
        assert_eq!(data[i * 4], want[i * 4], "pixel {i}");
    }
    // Behind a perspective target no depth (an equirectangular one sees all round, radially),
    // and at no distance none.
    let back = scene_focus(&target, target.position, Vec3::Z, 0.6);
    if target.is_equirect() {
        assert!(back.is_some_and(|d| (d - 0.6).abs() < 1e-9), "{back:?}");
    } else {
        assert_eq!(back, None);
    }
    assert_eq!(
        scene_focus(&target, target.position, Vec3::NEG_Z, 0.0),
        None
    );
}

/// Depth-of-field settings the blur refuses are an error on the state, once, that a new
/// synthesis does not clear, and no blur is started for them (it was started again every
/// frame); valid settings blur again and clear it.
#[test]
fn refused_depth_of_field_settings_are_reported_and_start_nothing() {
    use lightfield_vr::lightfield::synth::focus::DepthOfField;
    let bad = DepthOfField {
        aperture_m: f64::NAN,
        ..DepthOfField::default()
    };
    let (_dir, mut app) = settled_with_depth_of_field("three-dof-dof-refused", bad);
    // Settled means nothing in flight; it stays so, frame after frame.
    for _ in 0..20 {
        app.update();
        assert!(app.world().resource::<ViewSynthesisState>().idle());
    }
    let refused = |app: &App| {
        let e = app.world().resource::<ViewSynthesisState>().error.clone();
        assert!(
            e.as_deref().is_some_and(|e| e.contains("aperture_m")),
            "{e:?}"
        );
        assert_eq!(app.world().resource::<ViewSynthesis>().focus, None);
    };
    refused(&app);
    // A new synthesis (the head moved) does not clear the refusal.
    let generation = app.world().resource::<ViewSynthesis>().generation;
    set_head(
        &mut app,
        &Pose::from_array([-0.1, 0.05, 0.0, 0.0, 0.0, 0.0]),
    );
    settle(&mut app);
    assert!(app.world().resource::<ViewSynthesis>().generation > generation);
    refused(&app);
    // Valid settings blur the view and clear the error.
    app.world_mut()
        .resource_mut::<ViewSynthesisSettings>()
        .depth_of_field = Some(DepthOfField::default());
    assert!(
        update_until(&mut app, |w| w.resource::<ViewSynthesis>().focus.is_some()),
        "valid settings did not blur the view"
    );
    assert_eq!(app.world().resource::<ViewSynthesisState>().error, None);
}

/// With an offline table the set is the table's for the nearest grid viewpoint (by view name),
/// its coverage measured on the live masks.
#[test]
fn an_offline_table_gives_the_set_of_the_nearest_viewpoint() {
    use lightfield_vr::lightfield::select::offline::{Axis, OfflineGrid, OfflineTable};
    use lightfield_vr::lightfield::select::union_count;
    let dir = dataset("three-dof-offline");
    let ds = MvdDataset::open(dir.path()).unwrap();
    let names: Vec<String> = ds.source_views().iter().map(|c| c.name.clone()).collect();
    let axis = |start: f64, end: f64, step: f64| Axis { start, end, step };
    let grid = OfflineGrid {
        x: axis(-0.2, 0.2, 0.2),
        y: axis(-0.2, 0.2, 0.2),
        yaw: axis(0.0, 0.0, 1.0),
        pitch: axis(0.0, 0.0, 1.0),
    };
    // Each viewpoint's set: four views that depend on its index (in the table's name order).
    let want = |i: usize| vec![i % 24, (i + 5) % 24, (i + 11) % 24, (i + 17) % 24];
    let mut table_views = names.clone();
    table_views.reverse(); // the table's own order differs from the dataset's
    let table = OfflineTable::precompute(
        grid,
        "greedy",
        4,
        8,
        table_views.clone(),
        (0, 1),
        |v| Ok(want(grid.nearest(v))),
        &mut |_, _| {},
    )
    .unwrap();
    let mut app = app();
    app.insert_resource(ViewSelectionSettings {
        offline: Some(std::sync::Arc::new(table)),
        ..default()
    });
    activate(&mut app, dir.path());
    let pose = Pose::from_array([0.17, -0.04, 0.0, 10.0, 0.0, 0.0]);
    set_head(&mut app, &pose);
    settle(&mut app);
    let sel = app.world().resource::<ViewSelection>().clone();
    let i = grid.nearest([0.17, -0.04, 10.0, 0.0]);
    let expect: Vec<String> = want(i).iter().map(|&v| table_views[v].clone()).collect();
    assert_eq!(sel.names, expect);
    let masks = sel.masks.clone().unwrap();
    let covered = union_count(&masks, &sel.views);
    assert_eq!(sel.coverage, covered as f64 / masks[0].len() as f64);
}

/// Stereo: with the eyes 64 mm apart, each eye gets the core's synthesis at its own position
/// (the selection's views, chosen at the head's centre), the right one on
/// `DisplayedPanorama::right_eye`; a turn of the head moves the eyes and synthesizes again; with
/// depth of field both eyes are blurred at the left eye's gaze depth.
#[test]
fn stereo_synthesizes_a_view_per_eye_where_the_eyes_are() {
    use lightfield_vr::lfvr_synth::gaze_focus;
    use lightfield_vr::lightfield::pose::Eye;
    use lightfield_vr::lightfield::synth::focus::{DepthOfField, depth_of_field};
    let dir = dataset("three-dof-stereo");
    let mut app = app();
    let ipd = 0.064;
    app.insert_resource(ViewSelectionSettings {
        stereo_ipd_m: Some(ipd),
        ..default()
    });
    activate(&mut app, dir.path());
    let pose = Pose::from_array([0.05, -0.02, 0.0, 30.0, 0.0, 0.0]);
    set_head(&mut app, &pose);
    settle(&mut app);

    let ds = MvdDataset::open(dir.path()).unwrap();
    let views = ds.load_source_views(0).unwrap();
    let d = app.world().resource::<ViewSelectionSettings>().d;
    let selector = Selector::from_views(&ds.cameras, &views, d, dir.path()).unwrap();
    let check = |app: &App, pose: &Pose| {
        let sel = app.world().resource::<ViewSelection>().clone();
        let [left, right] = sel.eyes.clone().expect("eye targets");
        assert_eq!(left, selector.viewer_target(&sel.pose.eye(Eye::Left, ipd)));
        assert_eq!(
            right,
            selector.viewer_target(&sel.pose.eye(Eye::Right, ipd))
        );
        assert!((sel.pose.position - pose.position).length() < 1e-6);
        assert!(((right.position - left.position).length() - ipd).abs() < 1e-9);
        let synth = app.world().resource::<ViewSynthesis>().clone();
        let r = synth.right.clone().expect("a right eye");
        assert_eq!(synth.target.as_ref(), Some(&left));
        assert_eq!(r.target, right);
        let settings = app.world().resource::<ViewSynthesisSettings>().synth;
        let sources: Vec<_> = sel.views.iter().map(|&i| views[i].source()).collect();
        for (got, target) in [
            (synth.result.clone().unwrap(), &left),
            (
                r.result.clone().expect("the right eye's CPU result"),
                &right,
            ),
        ] {
            let core = synthesize(&sources, target, &settings).unwrap();
            assert_eq!(got.covered, core.covered);
            let err = got.color.max_abs_diff(&core.color);
            assert!(
                err < 1e-6,
                "{}: colour differs from the core by {err}",
                target.name
            );
        }
        let shown = app.world().resource::<DisplayedPanorama>().clone();
        assert_eq!(shown.image, synth.image);
        assert_eq!(shown.right_eye.as_ref(), Some(&r.image));
        // The eyes see different views (parallax).
        let left_out = synth.result.clone().unwrap();
        assert_ne!(left_out.color.data, r.result.as_ref().unwrap().color.data);
        (synth, r)
    };
    let (first, _) = check(&app, &pose);
    // A turn of the head moves the eyes 4.5 cm: a new selection and a view per eye again.
    let turned = Pose::from_array([0.05, -0.02, 0.0, 120.0, 0.0, 0.0]);
    set_head(&mut app, &turned);
    settle(&mut app);
    let (second, _) = check(&app, &turned);
    assert!(second.generation > first.generation);

    // Depth of field: both eyes at the left eye's gaze depth.
    let dof = DepthOfField {
        aperture_m: 0.03,
        ..DepthOfField::default()
    };
    app.world_mut()
        .resource_mut::<ViewSynthesisSettings>()
        .depth_of_field = Some(dof);
    assert!(update_until(&mut app, |w| {
        w.resource::<ViewSynthesis>().focus.is_some() && w.resource::<ViewSynthesisState>().idle()
    }));
    let synth = app.world().resource::<ViewSynthesis>().clone();
    let left = synth.result.clone().unwrap();
    let target = synth.target.clone().unwrap();
    let focus = gaze_focus(&left, &target, Vec3::NEG_Z).expect("a depth straight ahead");
    assert_eq!(synth.focus.map(|f| f.0), Some(focus));
    let r = synth.right.clone().unwrap();
    let sharp = r.result.clone().unwrap();
    let want = depth_of_field(&sharp.color, &sharp.depth, &r.target, focus, &dof).unwrap();
    let img = app
        .world()
        .resource::<Assets<Image>>()
        .get(&r.image)
        .unwrap();
    let data = img.data.as_ref().unwrap();
    let (want, sharp8) = (
        lightfield_vr::lfvr_assets::rgba8_texels(&want.data),
        lightfield_vr::lfvr_assets::rgba8_texels(&sharp.color.data),
    );
    let changed: Vec<usize> = (0..sharp.covered.len())
        .filter(|&i| want[i * 4] != sharp8[i * 4])
        .collect();
    assert!(
        !changed.is_empty(),
        "the blur changed nothing in the right eye"
    );
    for &i in changed.iter().take(50) {
        assert_eq!(data[i * 4], want[i * 4], "right-eye pixel {i}");
    }
}

/// A scripted run ends N frames after the first synthesized view is on display, although the
/// head moves every frame (as a headset's does), so that new selections and syntheses keep
/// arriving and the pipeline is never idle.
#[test]
fn a_scripted_run_ends_while_the_head_keeps_moving() {
    use lightfield_vr::script::{ScriptPlugin, ScriptProgress, ScriptedRun};
    let dir = dataset("three-dof-script-moving");
    let mut app = app();
    // The app is finished already: the script's systems are added as the plugin adds them.
    ScriptPlugin.build(&mut app);
    app.insert_resource(ScriptedRun {
        frames: Some(5),
        ..default()
    });
    activate(&mut app, dir.path().join("cameras.json"));
    // 2 cm a frame around a circle: past the 1 cm re-selection distance every frame.
    app.world_mut().spawn((GazeHead, Transform::default()));
    app.add_systems(
        Update,
        |mut heads: Query<&mut GlobalTransform, With<GazeHead>>, mut frame: Local<u32>| {
            *frame += 1;
            let a = *frame as f32 * 0.2;
            for mut h in &mut heads {
                *h =
                    GlobalTransform::from_translation(Vec3::new(0.1 * a.cos(), 0.0, 0.1 * a.sin()));
            }
        },
    );
    let ended = update_until(&mut app, |w| !exits_of(w).is_empty());
    let progress = app.world().resource::<ScriptProgress>().clone();
    assert!(ended, "the run did not end: {progress:?}");
    assert!(progress.ready && progress.frames == 5, "{progress:?}");
    assert_eq!(exits(&app), [AppExit::Success]);
    // New selections kept coming while the frames were counted.
    let generation = app.world().resource::<ViewSelection>().generation;
    assert!(generation >= 2, "selection generation {generation}");
}

/// A scripted run whose scene never shows anything fails when its timeout runs out, instead
/// of waiting forever, and its progress says it never became ready.
#[test]
fn a_scripted_run_with_nothing_to_show_fails_after_its_timeout() {
    use lightfield_vr::script::{ScriptPlugin, ScriptProgress, ScriptedRun};
    let mut app = app();
    // The app is finished already: the script's systems are added as the plugin adds them.
    ScriptPlugin.build(&mut app);
    app.insert_resource(ScriptedRun {
        frames: Some(3),
        timeout: std::time::Duration::from_millis(300),
        ..default()
    });
    let started = std::time::Instant::now();
    let ended = update_until(&mut app, |w| !exits_of(w).is_empty());
    assert!(ended, "no exit after {:?}", started.elapsed());
    assert!(started.elapsed() >= std::time::Duration::from_millis(300));
    let asked = exits(&app);
    assert!(matches!(asked.as_slice(), [AppExit::Error(_)]), "{asked:?}");
    assert!(!app.world().resource::<ScriptProgress>().ready);
}

/// What a run waits for names what is missing: nothing opened, then the dataset loading.
#[test]
fn the_scene_status_says_what_the_run_waits_for() {
    use lightfield_vr::script::SceneStatus;
    let mut app = app();
    let waiting = |app: &mut App| {
        let mut state = bevy::ecs::system::SystemState::<SceneStatus>::new(app.world_mut());
        state.get(app.world()).unwrap().waiting_for()
    };
    let why = waiting(&mut app);
    assert!(
        why.contains("neither an ActivePanorama nor an ActiveDataset"),
        "{why}"
    );
    let dir = dataset("three-dof-script-status");
    activate(&mut app, dir.path().join("cameras.json"));
    let why = waiting(&mut app);
    assert!(
        why.contains("multi-view dataset is not loaded yet"),
        "{why}"
    );
    // The default handle, which `AssetServer::load` returns for an unapproved path, can
    // never load: the run fails at once with a message that says so.
    let mut bad = app_with_script();
    bad.insert_resource(ActiveDataset(Handle::default()));
    bad.update();
    let asked = exits(&bad);
    assert!(matches!(asked.as_slice(), [AppExit::Error(_)]), "{asked:?}");
}

/// The exits asked for in the last update.
fn exits_of(world: &World) -> Vec<AppExit> {
    world
        .resource::<Messages<AppExit>>()
        .iter_current_update_messages()
        .cloned()
        .collect()
}

fn exits(app: &App) -> Vec<AppExit> {
    exits_of(app.world())
}

fn app_with_script() -> App {
    let mut app = app();
    lightfield_vr::script::ScriptPlugin.build(&mut app);
    app.insert_resource(lightfield_vr::script::ScriptedRun {
        frames: Some(1),
        ..default()
    });
    app
}
