//! Scripted runs: exit after N frames, save the last frame, fail loudly on a bad light field.
//!
//! Every example takes `--frames N` and `--screenshot PATH` through [`ScriptedRun`]. Frames
//! are counted once the scene is *ready* ([`SceneStatus::ready`]): for a light field, the
//! panorama is loaded, the refocus pipeline has compiled, every cache slice is rendered and the
//! GPU has finished every queued refocus pass; for a multi-view dataset, it is loaded and the
//! view selection and synthesis for the current head pose are on display.
//! The screenshot is written whole or not at all (temporary file + rename). A panorama or a
//! dataset that fails to load ends the app with the loader's error and a failure exit code.

use bevy::asset::LoadState;
use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use lfvr_assets::{ActiveDataset, ActivePanorama, LightFieldPanorama};
use lfvr_refocus::RefocusState;
use lfvr_select::{ViewSelection, ViewSelectionState};
use lfvr_synth::{ViewSynthesis, ViewSynthesisState, three_dof_idle};
use std::path::PathBuf;

/// What a scripted run does.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct ScriptedRun {
    /// Exit after this many rendered frames once the scene is ready (`None`: run until closed).
    pub frames: Option<u32>,
    /// Save the last frame of the primary window to this PNG.
    pub screenshot: Option<PathBuf>,
}

/// Where a scripted run stands.
#[derive(Resource, Clone, Debug, Default, PartialEq, Eq)]
pub struct ScriptProgress {
    /// Whether the scene has been ready.
    pub ready: bool,
    /// Frames rendered since it became ready.
    pub frames: u32,
    /// The screenshot has been requested.
    pub requested: bool,
    /// The screenshot has been written.
    pub saved: bool,
}

/// Runs a [`ScriptedRun`] (insert the resource before or after adding the plugin).
pub struct ScriptPlugin;

impl Plugin for ScriptPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<ScriptedRun>()
            .init_resource::<ScriptProgress>()
            .add_systems(Last, (fail_on_load_error, drive_script).chain());
    }
}

/// Whether the active panorama is loaded and its refocus is idle ([`RefocusState::idle`]).
pub fn scene_ready(
    active: Option<&ActivePanorama>,
    panoramas: &Assets<LightFieldPanorama>,
    state: &RefocusState,
) -> bool {
    let Some(active) = active else { return false };
    panoramas.get(&active.0).is_some() && state.panorama == Some(active.0.id()) && state.idle()
}

/// What a scripted run waits for: the light field's refocus or the dataset's 3DoF+ pipeline
/// (whichever the app opened; plugins the app lacks count as absent).
#[derive(SystemParam)]
pub struct SceneStatus<'w> {
    active: Option<Res<'w, ActivePanorama>>,
    panoramas: Option<Res<'w, Assets<LightFieldPanorama>>>,
    refocus: Option<Res<'w, RefocusState>>,
    dataset: Option<Res<'w, ActiveDataset>>,
    selection: Option<Res<'w, ViewSelection>>,
    selection_state: Option<Res<'w, ViewSelectionState>>,
    synthesis: Option<Res<'w, ViewSynthesis>>,
    synthesis_state: Option<Res<'w, ViewSynthesisState>>,
}

impl SceneStatus<'_> {
    /// Whether the opened scene is ready (see the module docs).
    pub fn ready(&self) -> bool {
        let light_field = matches!(
            (&self.panoramas, &self.refocus),
            (Some(p), Some(r)) if scene_ready(self.active.as_deref(), p, r)
        );
        let three_dof = self.dataset.is_some()
            && matches!(
                (&self.selection, &self.selection_state, &self.synthesis, &self.synthesis_state),
                (Some(a), Some(b), Some(c), Some(d)) if three_dof_idle(a, b, c, d)
            );
        light_field || three_dof
    }
}

fn fail_on_load_error(
    active: Option<Res<ActivePanorama>>,
    dataset: Option<Res<ActiveDataset>>,
    selection: Option<Res<ViewSelectionState>>,
    server: Res<AssetServer>,
    mut exit: MessageWriter<AppExit>,
    mut reported: Local<bool>,
) {
    if *reported {
        return;
    }
    // A dataset the selector refused never becomes a scene.
    if dataset.is_some()
        && let Some(e) = selection.as_ref().and_then(|s| s.error.clone())
        && selection.as_ref().is_some_and(|s| s.selector().is_none())
    {
        error!("cannot select views of the dataset: {e}");
        *reported = true;
        exit.write(AppExit::error());
        return;
    }
    let states = [
        active.map(|a| ("light field", server.load_state(&a.0))),
        dataset.map(|d| ("multi-view dataset", server.load_state(&d.0))),
    ];
    for (what, state) in states.into_iter().flatten() {
        if let LoadState::Failed(err) = state {
            error!("cannot open the {what}: {err}");
            *reported = true;
            exit.write(AppExit::error());
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn drive_script(
    mut commands: Commands,
    run: Res<ScriptedRun>,
    mut progress: ResMut<ScriptProgress>,
    status: SceneStatus,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(frames) = run.frames else { return };
    if !progress.ready {
        progress.ready = status.ready();
        if progress.ready {
            info!("scene ready; running {frames} more frames");
        }
        return;
    }
    progress.frames += 1;
    if progress.frames < frames {
        return;
    }
    match &run.screenshot {
        None => {
            exit.write(AppExit::Success);
        }
        Some(path) if !progress.requested => {
            progress.requested = true;
            let path = path.clone();
            commands.spawn(Screenshot::primary_window()).observe(
                move |captured: On<ScreenshotCaptured>, mut p: ResMut<ScriptProgress>| {
                    match save_png(&captured.image, &path) {
                        Ok(()) => info!("saved the last frame to {}", path.display()),
                        Err(e) => error!("cannot save the screenshot {}: {e}", path.display()),
                    }
                    p.saved = true;
                },
            );
        }
        Some(_) => {
            if progress.saved {
                exit.write(AppExit::Success);
            }
        }
    }
}

/// Writes a captured frame as an RGB PNG, atomically.
pub fn save_png(image: &Image, path: &std::path::Path) -> Result<(), String> {
    let rgba = image
        .clone()
        .try_into_dynamic()
        .map_err(|e| format!("unsupported frame format: {e}"))?
        .to_rgb8();
    lightfield::image::save_rgb8_png(
        path,
        rgba.width() as usize,
        rgba.height() as usize,
        rgba.as_raw(),
    )
    .map_err(|e| e.to_string())
}
