//! Windowless apps for tests, benchmarks and scripted experiments.
//!
//! ```no_run
//! use lightfield_vr::headless;
//! use lightfield_vr::lfvr_refocus::RefocusPlugin;
//!
//! let mut app = bevy::app::App::new();
//! app.add_plugins(headless::plugins())
//!     .add_plugins((
//!         lightfield_vr::lfvr_assets::LightFieldAssetPlugin,
//!         lightfield_vr::lfvr_gaze::GazePlugin::default(),
//!         RefocusPlugin,
//!     ));
//! headless::finish(&mut app);
//! headless::step(&mut app); // one frame, waiting for the GPU
//! ```

use bevy::app::{PluginGroupBuilder, PluginsState};
use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::render_resource::PollType;
use bevy::render::renderer::RenderDevice;
use bevy::window::ExitCondition;
use bevy::winit::WinitPlugin;
use lfvr_assets::{
    ActivePanorama, GpuLimits, LightFieldLoadError, LightFieldLoaderSettings, LightFieldPanorama,
    PanoramaDepth, panorama_from_field,
};
use lfvr_refocus::RefocusState;
use lightfield::LightField;
use std::path::Path;

/// `DefaultPlugins` without a window or winit, pipelines compiled before their first use, and
/// no pipelined rendering (each [`step`] renders the frame it updates).
pub fn plugins() -> PluginGroupBuilder {
    DefaultPlugins
        .set(WindowPlugin {
            primary_window: None,
            exit_condition: ExitCondition::DontExit,
            ..default()
        })
        .set(RenderPlugin {
            synchronous_pipeline_compilation: true,
            ..default()
        })
        .disable::<WinitPlugin>()
        .disable::<bevy::render::pipelined_rendering::PipelinedRenderingPlugin>()
}

/// A windowless app of the 3DoF+ pipeline on the CPU, with no renderer at all: Bevy's minimal
/// plugins, transform propagation (a head entity under a parent), the asset server rooted at
/// `asset_root`, images, the asset plugin, view selection, view synthesis and the pose-trace
/// experiment, and with `log` Bevy's log output. Drive it with `App::update` or `App::run`.
pub fn three_dof_cpu_app(asset_root: &Path, log: bool) -> App {
    let mut app = App::new();
    if log {
        app.add_plugins(bevy::log::LogPlugin::default());
    }
    app.add_plugins((
        MinimalPlugins,
        bevy::transform::TransformPlugin,
        AssetPlugin {
            file_path: asset_root.display().to_string(),
            ..default()
        },
        bevy::image::ImagePlugin::default(),
        lfvr_assets::LightFieldAssetPlugin,
        lfvr_select::ViewSelectionPlugin,
        lfvr_synth::ViewSynthesisPlugin,
        crate::experiment::PoseTraceExperimentPlugin,
    ))
    .add_message::<AppExit>();
    app.finish();
    app.cleanup();
    app
}

/// A windowless app of the 3DoF+ pipeline with the renderer (for the GPU synthesis): the
/// [`plugins`] with the asset server rooted at `asset_root`, the asset plugin, view selection,
/// view synthesis and the pose-trace experiment, finished. Drive it with [`step`].
pub fn three_dof_gpu_app(asset_root: &Path) -> App {
    let mut app = App::new();
    app.add_plugins(
        plugins()
            .set(AssetPlugin {
                file_path: asset_root.display().to_string(),
                ..default()
            })
            .disable::<bevy::log::LogPlugin>(),
    )
    .add_plugins((
        lfvr_assets::LightFieldAssetPlugin,
        lfvr_select::ViewSelectionPlugin,
        lfvr_synth::ViewSynthesisPlugin,
        crate::experiment::PoseTraceExperimentPlugin,
    ))
    .insert_resource(lfvr_synth::ViewSynthesisSettings {
        gpu: true,
        ..default()
    });
    finish(&mut app);
    app
}

/// Finishes building an app that will be driven by [`step`] instead of `App::run`.
pub fn finish(app: &mut App) {
    while app.plugins_state() == PluginsState::Adding {
        bevy::tasks::tick_global_task_pools_on_main_thread();
    }
    app.finish();
    app.cleanup();
}

/// Runs one frame and waits until the GPU has finished it.
pub fn step(app: &mut App) {
    app.update();
    if let Some(device) = app.world().get_resource::<RenderDevice>() {
        // A lost device shows up in the next frame's errors; waiting here only paces frames.
        let _ = device.wgpu_device().poll(PollType::Wait {
            submission_index: None,
            timeout: None,
        });
    }
}

/// Whether the refocus plugin is idle ([`RefocusState::idle`]).
pub fn refocus_idle(app: &App) -> bool {
    app.world().resource::<RefocusState>().idle()
}

/// Adds an in-memory light field as an asset (the loader's work without a file) and makes it
/// the [`ActivePanorama`]. `name` appears in logs and errors.
pub fn insert_panorama(
    app: &mut App,
    lf: LightField,
    name: &str,
    settings: &LightFieldLoaderSettings,
) -> Result<Handle<LightFieldPanorama>, LightFieldLoadError> {
    let limits = app
        .world()
        .get_resource::<GpuLimits>()
        .copied()
        .unwrap_or_default();
    let built = panorama_from_field(lf, Path::new(name), settings, limits)?;
    let world = app.world_mut();
    let mut images = world.resource_mut::<Assets<Image>>();
    let views = images.add(built.views);
    let depth = built.depth.map(|(slopes, range, preview)| PanoramaDepth {
        slopes,
        range,
        preview: images.add(preview),
    });
    let handle = world
        .resource_mut::<Assets<LightFieldPanorama>>()
        .add(LightFieldPanorama {
            info: built.info,
            views,
            depth,
            field: built.field,
        });
    world.insert_resource(ActivePanorama(handle.clone()));
    Ok(handle)
}
