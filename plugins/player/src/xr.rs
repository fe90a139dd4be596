//! The player in an OpenXR headset (bevy_mod_openxr), with a logged desktop fallback.
//!
//! [`xr_plugins`] swaps Bevy's renderer for bevy_mod_openxr's. Without an OpenXR runtime (no
//! loader, no runtime installed, or no headset) bevy_mod_openxr logs the error, keeps the
//! normal renderer and sets [`XrState::Unavailable`]; [`XrPlayerPlugin`] then logs the
//! fallback reason once and the desktop camera and window go on as usual. With a session, the
//! per-eye cameras get the exact-colour settings of [`crate::exact_camera`] and the first eye
//! becomes the [`GazeHead`], so gaze mapping and the refocus viewport follow the headset.
//! Each eye samples the panorama in its own direction (the sphere shader is per view).

use crate::PlayerCamera;
use bevy::app::PluginGroupBuilder;
use bevy::core_pipeline::tonemapping::{DebandDither, Tonemapping};
use bevy::prelude::*;
use bevy_mod_openxr::add_xr_plugins;
use bevy_mod_xr::camera::XrCamera;
use bevy_mod_xr::session::XrState;
use lfvr_gaze::GazeHead;

/// `plugins` (e.g. `DefaultPlugins`) with bevy_mod_openxr's session and renderer.
pub fn xr_plugins<G: PluginGroup>(plugins: G) -> PluginGroupBuilder {
    add_xr_plugins(plugins)
}

/// What the XR side of the player found.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum XrStatus {
    /// Not known yet (the first frames).
    #[default]
    Pending,
    /// No OpenXR runtime: the desktop window is used.
    DesktopFallback,
    /// An OpenXR session is available or running.
    Headset,
}

/// Hooks the player into an OpenXR session; logs the desktop fallback.
pub struct XrPlayerPlugin;

impl Plugin for XrPlayerPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<XrStatus>()
            .add_systems(PreUpdate, (report_xr_state, adopt_xr_cameras));
    }
}

fn report_xr_state(state: Option<Res<XrState>>, mut status: ResMut<XrStatus>) {
    if *status != XrStatus::Pending {
        return;
    }
    *status = match state.as_deref() {
        None | Some(XrState::Unavailable) => {
            warn!(
                "OpenXR is unavailable (no loader or runtime found, or no headset): \
                 falling back to the desktop window"
            );
            XrStatus::DesktopFallback
        }
        Some(_) => {
            info!("OpenXR session available: rendering to the headset");
            XrStatus::Headset
        }
    };
}

fn adopt_xr_cameras(
    mut commands: Commands,
    added: Query<(Entity, &XrCamera), Added<XrCamera>>,
    desktop: Query<Entity, (With<PlayerCamera>, With<GazeHead>)>,
) {
    for (entity, eye) in &added {
        let mut e = commands.entity(entity);
        e.insert((Tonemapping::None, DebandDither::Disabled, Msaa::Off));
        if eye.0 == 0 {
            e.insert(GazeHead);
            for d in &desktop {
                commands.entity(d).remove::<GazeHead>();
            }
        }
    }
}
