//! Headless GPU tests of the suite (lavapipe on CI): the refocus pass against the core's CPU
//! reference, each eye's panorama view against the core's direction convention, the asset loaders on every
//! format, and the mouse gaze mapping.
//!
//! Each test builds its own Bevy app (and wgpu device); they run one at a time (a lock), as
//! lavapipe uses every core. A machine without any Vulkan/GL adapter skips them with a message
//! (or fails them, with `LFVR_REQUIRE_GPU=1`).

use bevy::asset::RenderAssetUsages;
use bevy::camera::RenderTarget;
use bevy::prelude::*;
use bevy::render::gpu_readback::{Readback, ReadbackComplete};
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat, TextureUsages};
use bevy::window::{PrimaryWindow, WindowResolution};
use lightfield_vr::headless;
use lightfield_vr::lfvr_assets::{
    LightFieldAssetPlugin, LightFieldLoaderSettings, LightFieldPanorama,
};
use lightfield_vr::lfvr_gaze::{Gaze, GazeHead, GazePlugin, GazeSettings, GazeSource};
use lightfield_vr::lfvr_player::{PlayerPlugin, exact_camera};
use lightfield_vr::lfvr_refocus::{
    FocusControl, RefocusMode, RefocusPlugin, RefocusSettings, RefocusState,
};
use lightfield_vr::lightfield::panorama::Equirect;
use lightfield_vr::lightfield::refocus::refocus_reference;
use lightfield_vr::lightfield::{AngularGrid, Calibration, LightField, Projection, RgbImage};
use std::path::Path;
use std::sync::{Arc, Mutex};

static GPU: Mutex<()> = Mutex::new(());

/// Whether a GPU adapter exists (wgpu instance probe, all backends).
fn has_adapter() -> bool {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let found =
        bevy::tasks::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()));
    found.is_ok()
}

/// Whether to skip a GPU test: there is no adapter. With `LFVR_REQUIRE_GPU=1` (set by CI,
/// which installs lavapipe) a missing adapter fails the test instead, so a broken adapter setup
/// cannot pass silently.
fn skip() -> bool {
    if has_adapter() {
        return false;
    }
    assert!(
        std::env::var_os("LFVR_REQUIRE_GPU").is_none_or(|v| v.is_empty() || v == "0"),
        "LFVR_REQUIRE_GPU is set but no GPU adapter was found (is mesa-vulkan-drivers installed?)"
    );
    eprintln!("no GPU adapter (install mesa-vulkan-drivers for lavapipe): GPU test skipped");
    true
}

/// A windowless app with the suite's plugins, pipelines compiled synchronously; the asset
/// root is `/` so tests load absolute paths.
fn headless(player: bool) -> App {
    let mut app = App::new();
    app.add_plugins(
        headless::plugins()
            .set(AssetPlugin {
                file_path: "/".into(),
                ..default()
            })
            .disable::<bevy::log::LogPlugin>(),
    )
    .add_plugins((LightFieldAssetPlugin, GazePlugin::default(), RefocusPlugin));
    if player {
        app.add_plugins(PlayerPlugin { no_camera: true });
    }
    headless::finish(&mut app);
    app
}

fn step(app: &mut App) {
    headless::step(app);
}

/// The [`RefocusShown`] messages written so far.
#[derive(Resource, Default)]
struct Shown(Vec<lightfield_vr::lfvr_refocus::Focus>);

fn collect_shown(
    mut shown: MessageReader<lightfield_vr::lfvr_refocus::RefocusShown>,
    mut out: ResMut<Shown>,
) {
    out.0.extend(shown.read().map(|m| m.focus.clone()));
}

/// The least time [`run_until`] waits before it gives up. Frames are not the unit of the
/// asynchronous work that conditions wait for (asset loads on Bevy's IO pool, tasks on the
/// compute pool): on a loaded 2-core CI machine hundreds of light frames can pass before one
/// small file is read.
const MIN_WAIT: std::time::Duration = std::time::Duration::from_secs(30);

/// Updates until `done` holds; gives up after `max` frames, but not before [`MIN_WAIT`].
fn run_until(app: &mut App, max: usize, mut done: impl FnMut(&mut App) -> bool) {
    let start = std::time::Instant::now();
    let mut frames = 0;
    loop {
        step(app);
        frames += 1;
        if done(app) {
            return;
        }
        if frames >= max && start.elapsed() >= MIN_WAIT {
            panic!(
                "condition not reached in {frames} frames ({:.1} s)",
                start.elapsed().as_secs_f64()
            );
        }
    }
}

/// All refocus jobs queued so far are finished on the GPU.
fn refocus_idle(app: &mut App) -> bool {
    headless::refocus_idle(app)
}

/// The refocus plugin is idle and shows the focus at `slope`.
fn shows_slope(app: &mut App, slope: f64) -> bool {
    refocus_idle(app)
        && app
            .world()
            .resource::<RefocusState>()
            .focus
            .as_ref()
            .is_some_and(|f| (f.slope - slope).abs() < 1e-9)
}

/// Reads an `Rgba8` texture back as float RGB (row padding removed).
fn read_back(app: &mut App, image: Handle<Image>, w: usize, h: usize) -> RgbImage {
    let slot: Arc<Mutex<Option<Vec<u8>>>> = Arc::default();
    let sink = slot.clone();
    let e = app
        .world_mut()
        .spawn(Readback::texture(image))
        .observe(move |ev: On<ReadbackComplete>| {
            *sink.lock().unwrap() = Some(ev.data.clone());
        })
        .id();
    run_until(app, 20, |_| slot.lock().unwrap().is_some());
    app.world_mut().entity_mut(e).despawn();
    let data = slot.lock().unwrap().take().unwrap();
    let stride = data.len() / h;
    assert!(
        stride >= w * 4,
        "readback of {} bytes for {w}x{h}",
        data.len()
    );
    let mut out = RgbImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let p = &data[y * stride + x * 4..];
            out.set_pixel(
                x,
                y,
                [
                    p[0] as f32 / 255.0,
                    p[1] as f32 / 255.0,
                    p[2] as f32 / 255.0,
                ],
            );
        }
    }
    out
}

/// An sRGB `w x h` image a camera renders into and tests read back.
fn render_target(app: &mut App, w: u32, h: u32) -> Handle<Image> {
    let mut target = Image::new_uninit(
        Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::RENDER_WORLD,
    );
    target.texture_descriptor.usage |=
        TextureUsages::RENDER_ATTACHMENT | TextureUsages::COPY_SRC | TextureUsages::TEXTURE_BINDING;
    app.world_mut().resource_mut::<Assets<Image>>().add(target)
}

/// A panorama light field with fine texture and two depths (disparity per step).
fn test_field(grid: AngularGrid, w: usize, h: usize) -> LightField {
    lightfield_vr::lightfield::test_support::two_depth_field(grid, w, h, 0.8, -0.4)
}

/// Adds a light field to the app's assets as the active panorama.
fn add_panorama(app: &mut App, lf: LightField) -> Handle<LightFieldPanorama> {
    headless::insert_panorama(app, lf, "test-field", &LightFieldLoaderSettings::default()).unwrap()
}

fn max_err(a: &RgbImage, b: &RgbImage) -> f32 {
    a.max_abs_diff(b)
}

/// The GPU shift-sum equals the CPU reference (Eq. 2.4) within 1/255: the 8-bit output rounds
/// to within 0.5/255, float arithmetic adds far less.
#[test]
fn gpu_refocus_equals_the_cpu_reference() {
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let (w, h) = (96, 48);
    let lf = test_field(AngularGrid::new(5, 5), w, h);
    let mut app = headless(false);
    app.insert_resource(RefocusSettings {
        mode: RefocusMode::Baseline,
        focus: FocusControl::Slope(0.0),
        ..default()
    });
    add_panorama(&mut app, lf.clone());
    let tol = 1.0 / 255.0;
    for slope in [0.0, -1.3, 0.77, 2.25] {
        app.world_mut().resource_mut::<RefocusSettings>().focus = FocusControl::Slope(slope);
        run_until(&mut app, 50, |a| shows_slope(a, slope));
        let live = app.world().resource::<RefocusState>().live.clone();
        let gpu = read_back(&mut app, live, w, h);
        let cpu = refocus_reference(&lf, slope).unwrap();
        let err = max_err(&gpu, &cpu);
        assert!(err <= tol, "slope {slope}: max abs error {err} > 1/255");
    }

    // A smaller synthetic aperture: the views within one step of the centre.
    app.world_mut().resource_mut::<RefocusSettings>().aperture = 1.0;
    app.world_mut().resource_mut::<RefocusSettings>().focus = FocusControl::Slope(1.1);
    run_until(&mut app, 50, |a| shows_slope(a, 1.1));
    let live = app.world().resource::<RefocusState>().live.clone();
    let gpu = read_back(&mut app, live, w, h);
    let cpu =
        lightfield_vr::lightfield::refocus::refocus_reference_aperture(&lf, 1.1, 1.0).unwrap();
    let err = max_err(&gpu, &cpu);
    assert!(err <= tol, "aperture 1: max abs error {err} > 1/255");
    let full = refocus_reference(&lf, 1.1).unwrap();
    assert!(
        max_err(&gpu, &full) > 4.0 * tol,
        "the aperture changed nothing"
    );
    app.world_mut().resource_mut::<RefocusSettings>().aperture = f64::INFINITY;

    // Every cache slice is the reference at its slope.
    app.world_mut().resource_mut::<RefocusSettings>().mode = RefocusMode::Proposed;
    app.world_mut().resource_mut::<RefocusSettings>().cache_size = 3;
    run_until(&mut app, 50, |a| {
        let s = a.world().resource::<RefocusState>();
        s.slices.len() == 2 && refocus_idle(a)
    });
    let slices = app.world().resource::<RefocusState>().slices.clone();
    for s in &slices {
        let gpu = read_back(&mut app, s.image.clone(), w, h);
        let cpu = refocus_reference(&lf, s.state.slope).unwrap();
        let err = max_err(&gpu, &cpu);
        assert!(
            err <= tol,
            "slice at slope {}: max abs error {err}",
            s.state.slope
        );
    }
}

/// A miss renders only the viewport, over the nearest slice: inside the viewport the pixels
/// are the reference at the requested slope, outside they are the slice's.
#[test]
fn gpu_viewport_miss_draws_over_the_nearest_slice() {
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let (w, h) = (128, 64);
    let lf = test_field(AngularGrid::new(3, 3), w, h);
    let mut app = headless(false);
    app.insert_resource(RefocusSettings {
        focus: FocusControl::Depth(0.5),
        ..default()
    })
    .init_resource::<Shown>()
    .add_systems(Last, collect_shown);
    add_panorama(&mut app, lf.clone());
    // Until the slices are ready a miss draws over the centre background; then over a slice.
    run_until(&mut app, 80, |a| {
        refocus_idle(a)
            && a.world().resource::<RefocusState>().cache_ready()
            && a.world()
                .resource::<RefocusState>()
                .focus
                .as_ref()
                .is_some_and(|f| f.outcome == lightfield_vr::lfvr_refocus::CacheOutcome::Miss)
    });
    let state = app.world().resource::<RefocusState>().clone();
    let focus = state.focus.clone().unwrap();
    assert!(!focus.viewport.is_empty());
    // The miss was announced once its pass had finished, and once only: the same focus
    // served again over each slice that finished meanwhile is not a new one.
    let shown = &app.world().resource::<Shown>().0;
    assert_eq!(shown.last().map(|f| f.slope), Some(focus.slope));
    assert_eq!(
        shown.iter().filter(|f| f.slope == focus.slope).count(),
        1,
        "{shown:?}"
    );
    let gpu = read_back(&mut app, state.live.clone(), w, h);
    let inside = refocus_reference(&lf, focus.slope).unwrap();
    // The nearest slice to 0.5 of the two (0 and 1) is the first on a tie-free map.
    let bg = state
        .slices
        .iter()
        .min_by(|a, b| {
            (a.state.normalized_depth - 0.5)
                .abs()
                .total_cmp(&(b.state.normalized_depth - 0.5).abs())
        })
        .unwrap();
    let outside = refocus_reference(&lf, bg.state.slope).unwrap();
    let (mut n_in, mut n_out) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let want = if focus.viewport.iter().any(|r| r.contains(x, y)) {
                n_in += 1;
                inside.pixel(x, y)
            } else {
                n_out += 1;
                outside.pixel(x, y)
            };
            let got = gpu.pixel(x, y);
            for c in 0..3 {
                assert!(
                    (got[c] - want[c]).abs() <= 1.0 / 255.0,
                    "pixel ({x}, {y}) channel {c}: {} vs {}",
                    got[c],
                    want[c]
                );
            }
        }
    }
    assert!(n_in > 0 && n_out > 0, "{n_in} inside, {n_out} outside");
}

/// The viewport-only mode draws over the centre background, which the pass renders as the
/// core's `centre_background` (an even grid: the mean of the middle views). Re-planning the
/// cache many times leaves no job waiting for a removed texture, and a replaced panorama's view
/// array leaves the GPU.
#[test]
fn gpu_centre_background_and_replans_free_their_textures() {
    use bevy::render::RenderApp;
    use bevy::render::render_asset::RenderAssets;
    use bevy::render::texture::GpuImage;
    use lightfield_vr::lightfield::refocus::policy::centre_background;
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let (w, h) = (96, 48);
    let lf = test_field(AngularGrid::new(4, 2), w, h);
    let mut app = headless(false);
    app.insert_resource(RefocusSettings {
        mode: RefocusMode::ViewportOnly,
        focus: FocusControl::Depth(0.5),
        ..default()
    });
    let first = add_panorama(&mut app, lf.clone());
    run_until(&mut app, 80, |a| {
        refocus_idle(a) && a.world().resource::<RefocusState>().focus.is_some()
    });
    let state = app.world().resource::<RefocusState>().clone();
    let focus = state.focus.clone().unwrap();
    let centre = centre_background(&lf).unwrap();
    let gpu_centre = read_back(&mut app, state.centre.clone(), w, h);
    let err = max_err(&gpu_centre, &centre);
    assert!(err <= 1.0 / 255.0, "centre background: max abs error {err}");
    let live = read_back(&mut app, state.live.clone(), w, h);
    let outside = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| !focus.viewport.iter().any(|r| r.contains(x, y)))
        .collect::<Vec<_>>();
    assert!(!outside.is_empty());
    for &(x, y) in &outside {
        let (a, b) = (live.pixel(x, y), centre.pixel(x, y));
        assert!(
            (0..3).all(|c| (a[c] - b[c]).abs() <= 1.0 / 255.0),
            "({x}, {y})"
        );
    }
    // The copy's strong handles would keep the textures below alive.
    drop(state);

    // Re-plans (every aperture change re-renders the cache) faster than the slices render
    // (one per frame): superseded slice jobs are cancelled, not rendered into removed
    // textures, and the removed textures leave the GPU.
    app.world_mut().resource_mut::<RefocusSettings>().mode = RefocusMode::Proposed;
    let mut removed = Vec::new();
    for i in 0..12 {
        let state = app.world().resource::<RefocusState>();
        removed.extend(state.slices.iter().map(|s| s.image.id()));
        app.world_mut().resource_mut::<RefocusSettings>().aperture = 1.0 + i as f64;
        step(&mut app);
    }
    // Two more frames: a removal reaches the render world at the next extraction.
    step(&mut app);
    step(&mut app);
    let render = app.sub_app(RenderApp).world();
    let state = app.world().resource::<RefocusState>();
    let (waiting, slices) = (state.stats.passes_waiting, state.slices.len());
    assert!(
        waiting <= slices,
        "{waiting} jobs waiting for {slices} slices"
    );
    let gpu_images = render.resource::<RenderAssets<GpuImage>>();
    let alive = removed
        .iter()
        .filter(|id| gpu_images.get(**id).is_some())
        .count();
    assert_eq!(
        alive,
        0,
        "{alive} of {} removed slice textures still on the GPU",
        removed.len()
    );
    run_until(&mut app, 200, refocus_idle);

    // A new panorama replaces the first, whose asset is then dropped: its views leave the GPU.
    let views = app
        .world()
        .resource::<Assets<LightFieldPanorama>>()
        .get(&first)
        .unwrap()
        .views
        .id();
    add_panorama(&mut app, test_field(AngularGrid::new(3, 3), w, h));
    app.world_mut()
        .resource_mut::<Assets<LightFieldPanorama>>()
        .remove(&first);
    drop(first);
    run_until(&mut app, 100, |a| {
        refocus_idle(a)
            && a.sub_app(RenderApp)
                .world()
                .resource::<RenderAssets<GpuImage>>()
                .get(views)
                .is_none()
    });
}

/// With Bevy's render diagnostics the refocus pass reports its time span: CPU time always, the
/// GPU's own time where the device has timestamp queries.
#[test]
fn the_pass_reports_its_time_span_to_bevys_diagnostics() {
    use bevy::diagnostic::{DiagnosticPath, DiagnosticsStore};
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let mut app = App::new();
    app.add_plugins(
        headless::plugins()
            .disable::<bevy::log::LogPlugin>()
            .add(bevy::render::diagnostic::RenderDiagnosticsPlugin),
    )
    .add_plugins((LightFieldAssetPlugin, GazePlugin::default(), RefocusPlugin))
    .insert_resource(RefocusSettings {
        mode: RefocusMode::Baseline,
        focus: FocusControl::Slope(0.0),
        ..default()
    });
    headless::finish(&mut app);
    add_panorama(&mut app, test_field(AngularGrid::new(3, 3), 64, 32));
    let path = |p: &'static str| DiagnosticPath::const_new(p);
    let has = |a: &App, p: &'static str| {
        a.world()
            .resource::<DiagnosticsStore>()
            .get(&path(p))
            .and_then(|d| d.measurement())
            .is_some()
    };
    for i in 0..30 {
        // A new slope every frame: a pass every frame.
        app.world_mut().resource_mut::<RefocusSettings>().focus =
            FocusControl::Slope(0.01 * i as f64);
        step(&mut app);
    }
    assert!(has(&app, "render/refocus/elapsed_cpu"), "no CPU time span");
    let timestamps = app
        .world()
        .resource::<bevy::render::renderer::RenderDevice>()
        .features()
        .contains(wgpu::Features::TIMESTAMP_QUERY);
    if timestamps {
        assert!(has(
            &app,
            lightfield_vr::lfvr_refocus::REFOCUS_GPU_DIAGNOSTIC
        ));
    } else {
        eprintln!("the device has no timestamp queries: only the CPU span is recorded");
    }
}

/// The size of [`blocks_field`]'s view, and of its flat colour blocks, in pixels.
const BLOCKS_SIZE: (usize, usize) = (256, 128);
const BLOCK: usize = 16;

/// The colour of [`blocks_field`] at pixel `(x, y)`: one per block, never pure red.
fn block_colour(x: usize, y: usize) -> [u8; 3] {
    let (bx, by) = (x / BLOCK, y / BLOCK);
    [
        (bx * 15 + 10) as u8,
        (by * 30 + 10) as u8,
        ((bx * 7 + by * 11) % 16 * 15) as u8,
    ]
}

/// A one-view 360-degree panorama of flat colour blocks, so filtering does not matter.
fn blocks_field() -> LightField {
    let (w, h) = BLOCKS_SIZE;
    LightField::from_u8_views(
        AngularGrid::new(1, 1),
        w,
        h,
        Projection::full_equirect(),
        Calibration::Uncalibrated,
        |_, _| {
            (0..w * h)
                .flat_map(|p| block_colour(p % w, p / w))
                .collect()
        },
    )
    .unwrap()
}

/// The frame a camera at `at` sees in `target` (`size` pixels) once the refocus has shown its
/// focus: the camera is the head for that frame, then goes.
fn look_through(
    app: &mut App,
    target: &Handle<Image>,
    size: (u32, u32),
    at: Transform,
) -> RgbImage {
    let cam = app
        .world_mut()
        .spawn((
            exact_camera(),
            RenderTarget::Image(target.clone().into()),
            at,
            GazeHead,
        ))
        .id();
    run_until(app, 40, |a| {
        refocus_idle(a) && a.world().resource::<RefocusState>().focus.is_some()
    });
    // A few frames for the eye's view to pick up the refocused texture.
    for _ in 0..3 {
        step(app);
    }
    let shot = read_back(app, target.clone(), size.0 as usize, size.1 as usize);
    app.world_mut().entity_mut(cam).despawn();
    shot
}

/// Asserts that a pixel's colour (0..1) is `want` (8-bit) within 2 levels a channel.
fn assert_colour(got: [f32; 3], want: [u8; 3], what: &str) {
    for c in 0..3 {
        let g = (got[c] * 255.0).round() as i32;
        assert!(
            (g - want[c] as i32).abs() <= 2,
            "{what}: channel {c} is {g}, want {}",
            want[c]
        );
    }
}

/// An eye's view shows, at its centre, the panorama pixel of the view direction in the
/// core's convention (a test pattern of flat colour blocks, so filtering does not matter).
#[test]
fn an_eye_shows_the_panorama_pixel_of_the_view_direction() {
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let (w, h) = (BLOCKS_SIZE.0, BLOCKS_SIZE.1);
    let block = BLOCK;
    let colour = block_colour;
    let mut app = headless(true);
    add_panorama(&mut app, blocks_field());
    let (tw, th) = (64u32, 64u32);
    let target = render_target(&mut app, tw, th);
    let erp = Equirect::full(w, h);
    // Look at block centres (the target's centre pixel is half a pixel off the optical axis,
    // so a block edge would blend two colours); (0, 3) is next to the seam behind the viewer.
    for (bx, by) in [(8usize, 4usize), (2, 1), (15, 6), (0, 3), (11, 2)] {
        let yaw = ((bx as f64 + 0.5) * block as f64 / w as f64) * 360.0 - 180.0;
        let pitch = 90.0 - ((by as f64 + 0.5) * block as f64 / h as f64) * 180.0;
        let rot = lightfield_vr::lightfield::panorama::head_from_lonlat_deg(yaw, pitch, 0.0);
        let shot = look_through(
            &mut app,
            &target,
            (tw, th),
            Transform::from_rotation(rot.as_quat()),
        );
        let dir = rot * bevy::math::DVec3::NEG_Z;
        let (px, py) = erp.direction_to_pixel_index(dir).unwrap();
        assert_eq!((px / block, py / block), (bx, by));
        // Centre of the 64x64 target: the 2x2 pixels around the optical axis.
        assert_colour(
            shot.pixel(32, 32),
            colour(px, py),
            &format!("yaw {yaw} pitch {pitch}, the panorama at ({px}, {py})"),
        );
    }
}

/// The panorama is drawn at infinity, as Bevy's skybox is: the app's own geometry 200 m away
/// is in front of it, and a viewer 300 m from the origin still sees the panorama's pixel of
/// each view direction.
#[test]
fn the_panorama_is_behind_the_apps_geometry_at_any_distance() {
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let (w, h) = BLOCKS_SIZE;
    let mut app = headless(true);
    add_panorama(&mut app, blocks_field());
    let red = {
        let mut meshes = app.world_mut().resource_mut::<Assets<Mesh>>();
        let mesh = meshes.add(Cuboid::new(40.0, 40.0, 40.0));
        let mut materials = app.world_mut().resource_mut::<Assets<StandardMaterial>>();
        let material = materials.add(StandardMaterial {
            base_color: Color::srgb(1.0, 0.0, 0.0),
            unlit: true,
            ..default()
        });
        (mesh, material)
    };
    app.world_mut().spawn((
        Mesh3d(red.0),
        MeshMaterial3d(red.1),
        Transform::from_xyz(0.0, 0.0, -200.0),
    ));
    let (tw, th) = (64u32, 64u32);
    let target = render_target(&mut app, tw, th);
    let erp = Equirect::full(w, h);
    // Ahead (-z) from the centre: the cube. Turned to a block centre, 300 m away: the panorama.
    let yaw = (8.5 * BLOCK as f64 / w as f64) * 360.0 - 180.0;
    let pitch = 90.0 - (2.5 * BLOCK as f64 / h as f64) * 180.0;
    let turned = lightfield_vr::lightfield::panorama::head_from_lonlat_deg(yaw, pitch, 0.0);
    for (at, rot, cube) in [
        (Vec3::ZERO, bevy::math::DQuat::IDENTITY, true),
        (Vec3::new(300.0, 0.0, 0.0), turned, false),
    ] {
        let shot = look_through(
            &mut app,
            &target,
            (tw, th),
            Transform::from_translation(at).with_rotation(rot.as_quat()),
        );
        let want = if cube {
            [255, 0, 0]
        } else {
            let (px, py) = erp
                .direction_to_pixel_index(rot * bevy::math::DVec3::NEG_Z)
                .unwrap();
            block_colour(px, py)
        };
        assert_colour(shot.pixel(32, 32), want, &format!("viewer at {at}"));
    }
}

/// A synthesized 3DoF+ view in an eye's view: a partial equirectangular image seen through a
/// rotated MPEG camera shows, in each view direction, the pixel [`Camera::project`] gives that
/// direction (the synthesizer's own projection), through the displayed panorama's mapping.
#[test]
fn an_eye_shows_a_rotated_camera_image_where_the_camera_projects() {
    use lightfield_vr::lfvr_assets::{DisplayedPanorama, EyeView, PanoramaMapping};
    use lightfield_vr::lightfield::mpeg;
    use lightfield_vr::lightfield::pose::{Pose, bevy_to_omaf};
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let (w, h, block) = (192usize, 128usize, 16usize);
    let colour = |x: usize, y: usize| -> [u8; 3] {
        let (bx, by) = (x / block, y / block);
        [
            (bx * 20 + 10) as u8,
            (by * 30 + 10) as u8,
            ((bx * 7 + by * 11) % 16 * 15) as u8,
        ]
    };
    let camera = mpeg::Camera::new(
        "target",
        bevy::math::DVec3::new(0.2, -0.1, 1.6),
        [40.0, -15.0, 10.0],
        [w as u32, h as u32],
        mpeg::Projection::Equirect {
            hor_range_deg: [-90.0, 90.0],
            ver_range_deg: [-60.0, 60.0],
        },
        [0.5, 25.0],
    );
    let data: Vec<u8> = (0..w * h)
        .flat_map(|p| {
            let [r, g, b] = colour(p % w, p / w);
            [r, g, b, 255]
        })
        .collect();
    let image = Image::new(
        Extent3d {
            width: w as u32,
            height: h as u32,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        data,
        TextureFormat::Rgba8Unorm,
        RenderAssetUsages::RENDER_WORLD,
    );
    let mut app = headless(true);
    let image = app.world_mut().resource_mut::<Assets<Image>>().add(image);
    app.insert_resource(DisplayedPanorama {
        image,
        mapping: Some(PanoramaMapping {
            display: camera.display(),
            rotation: camera.pose().head_rotation().as_quat(),
            decode_srgb: true,
        }),
        depth_preview: None,
        right_eye: None,
    });
    let (tw, th) = (64u32, 64u32);
    let target = render_target(&mut app, tw, th);
    // Heads looking at block centres of the camera's image (the camera's ray through them,
    // as MPEG yaw and pitch), and one looking behind it.
    let mut heads: Vec<(f64, f64)> = [(5usize, 3usize), (1, 1), (10, 6), (7, 2), (2, 5)]
        .iter()
        .map(|&(bx, by)| {
            let px = bevy::math::DVec2::new(
                (bx as f64 + 0.5) * block as f64,
                (by as f64 + 0.5) * block as f64,
            );
            let d = camera.rotation() * camera.ray(px).normalize();
            (d.y.atan2(d.x).to_degrees(), (-d.z).asin().to_degrees())
        })
        .collect();
    heads.push((-150.0, 0.0));
    let mut checked = 0;
    for (yaw, pitch) in heads {
        let head = Pose::new(bevy::math::DVec3::ZERO, [yaw, pitch, 0.0]);
        let rot = head.head_rotation();
        let cam = app
            .world_mut()
            .spawn((
                exact_camera(),
                RenderTarget::Image(target.clone().into()),
                Transform::from_rotation(rot.as_quat()),
                EyeView::default(),
            ))
            .id();
        for _ in 0..4 {
            step(&mut app);
        }
        let shot = read_back(&mut app, target.clone(), tw as usize, th as usize);
        app.world_mut().entity_mut(cam).despawn();
        // The direction through the shot's centre, seen by the camera.
        let dir = bevy_to_omaf(rot * bevy::math::DVec3::NEG_Z);
        let got = shot.pixel(32, 32);
        let got: [i32; 3] = std::array::from_fn(|c| (got[c] * 255.0).round() as i32);
        match camera.project(camera.rotation().transpose() * dir) {
            Some((px, _)) if camera.in_image(px) => {
                let (x, y) = (px.x as usize, px.y as usize);
                let want = colour(x, y);
                for c in 0..3 {
                    assert!(
                        (got[c] - want[c] as i32).abs() <= 2,
                        "head yaw {yaw} pitch {pitch}: channel {c} is {}, the camera sees {} at {px}",
                        got[c],
                        want[c]
                    );
                }
                checked += 1;
            }
            _ => {
                // Outside the image: the panorama's outside colour (linear 0.02, 0.02, 0.025 is
                // sRGB 39, 39, 44).
                let outside = [39, 39, 44];
                assert!(
                    (0..3).all(|c| (got[c] - outside[c]).abs() <= 2),
                    "head yaw {yaw} pitch {pitch}: {got:?} outside the image"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 6);
}

/// The viewer model: each camera that is an eye ([`EyeView`]) draws its own eye's image
/// ([`DisplayedPanorama::image_for`]), a camera without one draws no panorama (only its clear
/// colour), and with no right-eye image both eyes see the one image; a camera that stops being
/// an eye, and every eye once nothing is displayed, shows only its clear colour again. Two flat images, so the
/// colour of every pixel is known.
#[test]
fn each_eye_camera_shows_its_own_eyes_image() {
    use lightfield_vr::lfvr_assets::{DisplayedPanorama, Eye, EyeView, PanoramaMapping};
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let mut app = headless(true);
    let flat = |rgb: [u8; 3]| {
        let data = (0..64 * 32)
            .flat_map(|_| [rgb[0], rgb[1], rgb[2], 255])
            .collect();
        Image::new(
            Extent3d {
                width: 64,
                height: 32,
                depth_or_array_layers: 1,
            },
            TextureDimension::D2,
            data,
            TextureFormat::Rgba8UnormSrgb,
            RenderAssetUsages::RENDER_WORLD,
        )
    };
    let (left_rgb, right_rgb) = ([200, 40, 10], [20, 60, 220]);
    let (left, right) = {
        let mut images = app.world_mut().resource_mut::<Assets<Image>>();
        (images.add(flat(left_rgb)), images.add(flat(right_rgb)))
    };
    app.insert_resource(DisplayedPanorama {
        image: left.clone(),
        mapping: Some(PanoramaMapping {
            display: lightfield_vr::lightfield::panorama::Display::Equirect(Equirect::full(64, 32)),
            rotation: Quat::IDENTITY,
            decode_srgb: false,
        }),
        depth_preview: None,
        right_eye: Some(right),
    });
    let (tw, th) = (16u32, 16u32);
    let targets: Vec<Handle<Image>> = (0..3).map(|_| render_target(&mut app, tw, th)).collect();
    let clear = [0u8, 255, 0];
    let mut cameras = Vec::new();
    for (target, eye) in targets
        .iter()
        .zip([Some(Eye::Left), Some(Eye::Right), None])
    {
        let mut camera = app.world_mut().spawn((
            exact_camera(),
            Camera {
                clear_color: ClearColorConfig::Custom(Color::srgb_u8(clear[0], clear[1], clear[2])),
                ..default()
            },
            RenderTarget::Image(target.clone().into()),
            Transform::from_rotation(Quat::from_rotation_y(0.7)),
        ));
        if let Some(eye) = eye {
            camera.insert(EyeView::new(eye));
        }
        cameras.push(camera.id());
    }
    let shot = |app: &mut App, i: usize| {
        for _ in 0..3 {
            step(app);
        }
        read_back(app, targets[i].clone(), tw as usize, th as usize)
    };
    let all = |img: &RgbImage, want: [u8; 3], what: &str| {
        for (x, y) in [(0, 0), (8, 8), (15, 3), (4, 15)] {
            assert_colour(img.pixel(x, y), want, &format!("{what} at ({x}, {y})"));
        }
    };
    all(&shot(&mut app, 0), left_rgb, "the left eye");
    all(&shot(&mut app, 1), right_rgb, "the right eye");
    all(&shot(&mut app, 2), clear, "a camera that is no eye");
    app.world_mut()
        .resource_mut::<DisplayedPanorama>()
        .right_eye = None;
    all(
        &shot(&mut app, 1),
        left_rgb,
        "the right eye without a right-eye image",
    );
    app.world_mut().entity_mut(cameras[0]).remove::<EyeView>();
    all(
        &shot(&mut app, 0),
        clear,
        "a camera that is no longer an eye",
    );
    app.world_mut().resource_mut::<DisplayedPanorama>().mapping = None;
    all(&shot(&mut app, 1), clear, "an eye with nothing displayed");
}

/// The gaze experiment (refocus as an ECS experiment) serves each looked-at pixel as the CPU
/// engine of `lfvr reproduce refocus` serves the same request: the same outcome (hit of the same
/// slice, or miss) and normalised depth; a repeat of the depth shown is no request.
#[test]
fn a_gaze_experiment_serves_what_the_cpu_engine_serves() {
    use lightfield_vr::experiment::{GazeExperiment, GazeExperimentPlugin, GazeLog};
    use lightfield_vr::lightfield::refocus::RefocusEngine;
    use lightfield_vr::lightfield::refocus::policy::PolicySettings;
    use lightfield_vr::lightfield::refocus::protocol::{look_at_pixel, random_pixels};
    use lightfield_vr::lightfield::{DepthKind, DepthMap};
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let (w, h) = (128, 64);
    // A depth ramp across the panorama: gazes land between the cached slices too.
    let mut lf = test_field(AngularGrid::new(3, 3), w, h);
    let ramp = (0..w * h)
        .map(|i| -0.6 + 1.2 * ((i % w) as f32 / w as f32))
        .collect();
    lf.set_depth(Some(
        DepthMap::new(w, h, ramp, DepthKind::Disparity).unwrap(),
    ))
    .unwrap();
    let pixels = random_pixels(11, 24, (w, h));
    let mut app = App::new();
    app.add_plugins(
        headless::plugins()
            .set(AssetPlugin {
                file_path: "/".into(),
                ..default()
            })
            .disable::<bevy::log::LogPlugin>(),
    )
    .add_plugins((
        LightFieldAssetPlugin,
        GazePlugin::default(),
        RefocusPlugin,
        GazeExperimentPlugin,
    ))
    .insert_resource(GazeExperiment {
        pixels: pixels.clone(),
        output: None,
        exit_when_done: false,
    });
    headless::finish(&mut app);
    add_panorama(&mut app, lf.clone());
    run_until(&mut app, 3000, |a| a.world().resource::<GazeLog>().done);
    let log = app.world().resource::<GazeLog>().clone();
    assert_eq!(log.rows.len(), pixels.len());

    let mut engine = RefocusEngine::new(lf.clone(), PolicySettings::default()).unwrap();
    let (mut hits, mut misses, mut repeats) = (0, 0, 0);
    for (row, &(x, y)) in log.rows.iter().zip(&pixels) {
        let served = engine.request(&look_at_pixel(&lf, x, y)).unwrap();
        assert_eq!(row.outcome, served.outcome, "row {} at ({x}, {y})", row.row);
        assert!((row.slope - served.slope).abs() < 1e-6, "row {}", row.row);
        match row.normalized_depth {
            Some(n) => assert!(
                (n - served.normalized_depth).abs() < 1e-6,
                "row {}",
                row.row
            ),
            None => repeats += 1,
        }
        match served.outcome {
            lightfield_vr::lfvr_refocus::CacheOutcome::Hit { .. } => hits += 1,
            _ => misses += 1,
        }
    }
    assert!(
        hits > 0 && misses > 0,
        "{hits} hits, {misses} misses, {repeats} repeats"
    );
    assert!((log.hit_rate() - hits as f64 / pixels.len() as f64).abs() < 1e-12);
}

/// The GPU synthesis (`lfvr_synth`'s passes) against the core's synthesizer on the same views
/// and target: a Museum-like rig of 64x64 views, the viewer's 128x64 panorama. They differ by
/// design (hard depth test, stretch unit, unstitched poles, 8-bit source colours, bounded
/// inpainting search; see `lfvr_synth::gpu`), so the bound is on the image: PSNR against the
/// CPU view over the pixels the CPU covered, and over all pixels after inpainting.
#[test]
fn gpu_synthesis_matches_the_core_synthesizer() {
    use lightfield_vr::lfvr_assets::{ActiveDataset, MultiViewDataset};
    use lightfield_vr::lfvr_select::{HeadPose, ViewSelection, ViewSelectionPlugin};
    use lightfield_vr::lfvr_synth::{
        GpuSynthRequest, ViewSynthesis, ViewSynthesisPlugin, ViewSynthesisSettings,
    };
    use lightfield_vr::lightfield::mvd::MvdDataset;
    use lightfield_vr::lightfield::pose::Pose;
    use lightfield_vr::lightfield::synth::synthesize;
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let dir = lightfield_vr::lightfield::test_support::TempDir::new("gpu-synth");
    lightfield_vr::lightfield::test_support::museum_dataset(dir.path(), 1.0 / 32.0);
    let mut app = App::new();
    app.add_plugins(
        headless::plugins()
            .set(AssetPlugin {
                file_path: "/".into(),
                ..default()
            })
            .disable::<bevy::log::LogPlugin>(),
    )
    .add_plugins((
        LightFieldAssetPlugin,
        ViewSelectionPlugin,
        ViewSynthesisPlugin,
    ))
    .insert_resource(ViewSynthesisSettings {
        gpu: true,
        ..default()
    });
    headless::finish(&mut app);
    let rel = dir
        .path()
        .strip_prefix("/")
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let handle = app
        .world()
        .resource::<AssetServer>()
        .load::<MultiViewDataset>(rel);
    app.insert_resource(ActiveDataset(handle));
    let pose = Pose::from_array([0.08, -0.05, 0.02, 0.0, 0.0, 0.0]);
    app.insert_resource(HeadPose(pose));
    // Until a selection after `generation` has arrived and the GPU has synthesized it.
    let synthesized_after = |app: &mut App, generation: u64| {
        run_until(app, 2000, |a| {
            let sel = a.world().resource::<ViewSelection>().generation;
            let done = a
                .world()
                .resource::<GpuSynthRequest>()
                .done
                .load(std::sync::atomic::Ordering::Acquire);
            sel > generation && done == sel
        });
        step(app);
    };
    synthesized_after(&mut app, 0);
    let synth = app.world().resource::<ViewSynthesis>().clone();
    assert!(
        synth.synth_ms > 0.0,
        "the GPU time arrives: {}",
        synth.synth_ms
    );
    let target = synth.target.clone().unwrap();
    let ds = MvdDataset::open(dir.path()).unwrap();
    let views = ds.load_source_views(0).unwrap();
    // The GPU's view `image` of `target` against the core's synthesis of the same views.
    let check = |app: &mut App,
                 image: Handle<Image>,
                 target: &lightfield_vr::lightfield::mpeg::Camera,
                 views_used: &[usize]| {
        let (w, h) = (target.width(), target.height());
        let gpu = read_back(app, image, w, h);
        let sources: Vec<_> = views_used.iter().map(|&i| views[i].source()).collect();
        let cpu = synthesize(&sources, target, &Default::default()).unwrap();
        let psnr = |mask: &dyn Fn(usize) -> bool| {
            let (mut se, mut n) = (0f64, 0usize);
            for p in 0..w * h {
                if mask(p) {
                    for k in 0..3 {
                        let d = (gpu.data[p * 3 + k] - cpu.color.data[p * 3 + k].clamp(0.0, 1.0))
                            as f64;
                        se += d * d;
                    }
                    n += 3;
                }
            }
            10.0 * (1.0 / (se / n as f64)).log10()
        };
        let covered = psnr(&|p| cpu.covered[p]);
        let all = psnr(&|_| true);
        // Measured on lavapipe: 54.3 dB over the covered pixels, 49.6 dB over all, at the
        // head; 42.8 / 39.8 dB at its left eye (the same as a mono view there: the
        // rasterization rules differ more at some poses), 55.7 / 42.7 dB at its right eye.
        assert!(covered > 40.0, "{covered:.2} dB over the covered pixels");
        assert!(all > 35.0, "{all:.2} dB over all pixels");
        // Not the zeroed texture it started as: the view has the scene's colours.
        assert!(gpu.data.iter().any(|&v| v > 0.2), "the output is empty");
    };
    check(&mut app, synth.image.clone(), &target, &synth.views);

    // Stereo: both eyes in one submission, each held to the core at its eye.
    app.world_mut()
        .resource_mut::<lightfield_vr::lfvr_select::ViewSelectionSettings>()
        .stereo_ipd_m = Some(0.064);
    synthesized_after(&mut app, synth.generation);
    let sel = app.world().resource::<ViewSelection>().clone();
    let [left, right] = sel.eyes.clone().expect("eye targets");
    let synth = app.world().resource::<ViewSynthesis>().clone();
    assert_eq!(synth.target.as_ref(), Some(&left));
    let shown = app
        .world()
        .resource::<lightfield_vr::lfvr_assets::DisplayedPanorama>()
        .clone();
    assert_eq!(shown.image, synth.image);
    let right_image = shown.right_eye.clone().expect("a right-eye image");
    assert_ne!(right_image, synth.image);
    // One home for the right eye on both paths: the synthesis record names what is shown.
    let r = synth.right.clone().expect("the right eye in ViewSynthesis");
    assert_eq!((&r.image, &r.target), (&right_image, &right));
    assert!(r.result.is_none(), "no CPU result on the GPU path");
    check(&mut app, synth.image.clone(), &left, &sel.views);
    check(&mut app, right_image, &right, &sel.views);
}

/// The asset loader reads every format the core reads, from disk, through the asset server;
/// a broken file fails with the core's message naming it.
#[test]
fn asset_loader_reads_every_format() {
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("lfvr-gpu-assets-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let lf = test_field(AngularGrid::new(3, 2), 40, 20);
    use lightfield_vr::lightfield::io::{Format, write_light_field};
    write_light_field(&dir.join("field"), &lf, Format::Manifest, false).unwrap();
    write_light_field(&dir.join("field.lfvr"), &lf, Format::Packed, false).unwrap();
    std::fs::write(dir.join("broken.lfvr"), b"LFVR but not really").unwrap();
    // The real Lytro capture, when `LFVR_TEST_DATA` names the folder that holds it.
    let lytro = lightfield_vr::lightfield::test_data::real_data("lytro_2067");

    let mut app = headless(false);
    let rel = |p: &Path| p.strip_prefix("/").unwrap().to_string_lossy().into_owned();
    let server = app.world().resource::<AssetServer>().clone();
    // (handle, expected (U, V, W, H); None: must fail)
    type Case = (Handle<LightFieldPanorama>, Option<(usize, usize, u32, u32)>);
    let mut cases: Vec<Case> = vec![
        (server.load(rel(&dir.join("field"))), Some((3, 2, 40, 20))),
        (
            server.load(rel(&dir.join("field.lfvr"))),
            Some((3, 2, 40, 20)),
        ),
        (server.load(rel(&dir.join("broken.lfvr"))), None),
    ];
    if let Some(lytro) = lytro {
        let lytro = std::fs::canonicalize(&lytro).expect("an absolute path to the Lytro folder");
        cases.push((server.load(rel(&lytro)), Some((9, 9, 552, 383))));
    }
    run_until(&mut app, 400, |_| {
        cases.iter().all(|(h, _)| {
            matches!(
                server.load_state(h),
                bevy::asset::LoadState::Loaded | bevy::asset::LoadState::Failed(_)
            )
        })
    });
    let panoramas = app.world().resource::<Assets<LightFieldPanorama>>();
    let images = app.world().resource::<Assets<Image>>();
    for (handle, want) in &cases {
        match want {
            Some((u, v, w, h)) => {
                let p = panoramas.get(handle).expect("loaded");
                assert_eq!(
                    (p.info.grid.u, p.info.grid.v, p.info.width, p.info.height),
                    (*u, *v, *w, *h)
                );
                let views = images.get(&p.views).expect("views image");
                assert_eq!(
                    views.texture_descriptor.size.depth_or_array_layers as usize,
                    u * v
                );
            }
            None => {
                let bevy::asset::LoadState::Failed(err) = server.load_state(handle) else {
                    panic!("the broken file loaded");
                };
                assert!(err.to_string().contains("broken.lfvr"), "{err}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The mouse gaze maps the pointer through the head camera to the panorama pixel of that ray
/// (computed here from the camera's field of view, independently of Bevy's ray helper).
#[test]
fn mouse_gaze_maps_to_the_panorama_pixel() {
    let _gpu = GPU.lock().unwrap_or_else(|e| e.into_inner());
    if skip() {
        return;
    }
    let (w, h) = (360, 180);
    let mut app = headless(false);
    add_panorama(&mut app, test_field(AngularGrid::new(1, 1), w, h));
    app.world_mut().resource_mut::<GazeSettings>().source = GazeSource::Mouse;
    let (ww, wh) = (400u32, 300u32);
    let mut window = Window {
        resolution: WindowResolution::new(ww, wh).with_scale_factor_override(1.0),
        ..default()
    };
    let cursor = Vec2::new(300.0, 100.0);
    window.set_cursor_position(Some(cursor));
    app.world_mut().spawn((window, PrimaryWindow));
    let fov = 60f32.to_radians();
    let yaw = 30.0;
    let rot = lightfield_vr::lightfield::panorama::head_from_lonlat_deg(yaw, 0.0, 0.0).as_quat();
    let mut target = Image::new_uninit(
        Extent3d {
            width: ww,
            height: wh,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        TextureFormat::Rgba8UnormSrgb,
        RenderAssetUsages::RENDER_WORLD,
    );
    target.texture_descriptor.usage |= TextureUsages::RENDER_ATTACHMENT;
    let target = app.world_mut().resource_mut::<Assets<Image>>().add(target);
    app.world_mut().spawn((
        exact_camera(),
        bevy::camera::Projection::Perspective(PerspectiveProjection { fov, ..default() }),
        RenderTarget::Image(target.into()),
        Transform::from_rotation(rot),
        GazeHead,
    ));
    run_until(&mut app, 20, |a| {
        a.world().resource::<Gaze>().pixel.is_some()
    });
    let gaze = app.world().resource::<Gaze>().clone();
    // The ray through the cursor: NDC from the pixel, scaled by tan(fov/2) and the aspect.
    let t = (fov / 2.0).tan();
    let ndc = Vec2::new(
        cursor.x / ww as f32 * 2.0 - 1.0,
        1.0 - cursor.y / wh as f32 * 2.0,
    );
    let local = Vec3::new(ndc.x * t * ww as f32 / wh as f32, ndc.y * t, -1.0).normalize();
    let world = rot * local;
    let want = Equirect::full(w, h)
        .direction_to_pixel(world.as_dvec3())
        .unwrap();
    let got = gaze.pixel.unwrap();
    assert!(
        (got.as_dvec2() - want).length() < 0.05,
        "gaze pixel {got}, expected {want}"
    );
}
