//! Without an OpenXR runtime the XR build falls back to the desktop path with a logged reason.
#![cfg(feature = "xr")]

use bevy::prelude::*;
use bevy::winit::WinitPlugin;
use lightfield_vr::headless;
use lightfield_vr::lfvr_player::xr::{XrPlayerPlugin, XrStatus, xr_plugins};

/// This process has no OpenXR runtime (CI has none; set `XR_RUNTIME_JSON` to a missing file so
/// a developer machine with one behaves the same).
#[test]
fn no_runtime_falls_back_to_the_desktop() {
    // SAFETY: set before any thread of this test process reads the environment.
    unsafe { std::env::set_var("XR_RUNTIME_JSON", "/nonexistent/openxr_runtime.json") };
    let mut app = App::new();
    app.add_plugins(xr_plugins(headless::plugins(), true).disable::<WinitPlugin>())
        .add_plugins(XrPlayerPlugin);
    headless::finish(&mut app);
    for _ in 0..3 {
        app.update();
    }
    assert_eq!(
        *app.world().resource::<XrStatus>(),
        XrStatus::DesktopFallback
    );
}
