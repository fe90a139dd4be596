//! Without an OpenXR runtime the XR build falls back to the desktop path with a logged reason.
#![cfg(feature = "xr")]

use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::window::ExitCondition;
use bevy::winit::WinitPlugin;
use lightfield_vr::lfvr_player::xr::{XrPlayerPlugin, XrStatus, xr_plugins};

/// This process has no OpenXR runtime (CI has none; set `XR_RUNTIME_JSON` to a missing file so
/// a developer machine with one behaves the same).
#[test]
fn no_runtime_falls_back_to_the_desktop() {
    // SAFETY: set before any thread of this test process reads the environment.
    unsafe { std::env::set_var("XR_RUNTIME_JSON", "/nonexistent/openxr_runtime.json") };
    let mut app = App::new();
    app.add_plugins(
        xr_plugins(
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
                .disable::<bevy::render::pipelined_rendering::PipelinedRenderingPlugin>(),
        )
        .disable::<WinitPlugin>(),
    )
    .add_plugins(XrPlayerPlugin);
    while app.plugins_state() == bevy::app::PluginsState::Adding {
        bevy::tasks::tick_global_task_pools_on_main_thread();
    }
    app.finish();
    app.cleanup();
    for _ in 0..3 {
        app.update();
    }
    assert_eq!(
        *app.world().resource::<XrStatus>(),
        XrStatus::DesktopFallback
    );
}
