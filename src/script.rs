//! Scripted runs: exit after N frames, save the last frame, fail loudly on a bad light field.
//!
//! Every example takes `--frames N` and `--screenshot PATH` through [`ScriptedRun`]. Frames
//! are counted once the scene's first result is on display ([`SceneStatus::ready`]): for a
//! light field, the panorama is loaded, the refocus pipeline has compiled, every cache slice is
//! rendered and the GPU has finished a pass; for a multi-view dataset, it is loaded and a
//! synthesized view is on display. From then on the run ends after N frames, however much new
//! work a moving gaze or head keeps queueing (a headset's head never stops).
//! The screenshot is written whole or not at all (temporary file + rename). A panorama or a
//! dataset that fails to load ends the app with the loader's error and a failure exit code,
//! and so does a run that has not ended [`ScriptedRun::timeout`] after it started, with what it
//! was waiting for.

use bevy::asset::LoadState;
use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use bevy::window::PrimaryWindow;
use lfvr_assets::{ActiveDataset, ActivePanorama, LightFieldPanorama, MultiViewDataset};
use lfvr_refocus::RefocusState;
use lfvr_select::{ViewSelection, ViewSelectionState};
use lfvr_synth::{ViewSynthesis, ViewSynthesisState};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The default [`ScriptedRun::timeout`]: 10 minutes.
pub const DEFAULT_SCRIPT_TIMEOUT: Duration = Duration::from_secs(600);

/// What a scripted run does.
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct ScriptedRun {
    /// Exit after this many rendered frames once the scene's first result is on display
    /// (`None`: run until closed).
    pub frames: Option<u32>,
    /// Save the last frame of the primary window to this PNG.
    pub screenshot: Option<PathBuf>,
    /// A run with `frames` that has not ended this long (wall-clock time) after its first
    /// frame fails, with what it was waiting for (default [`DEFAULT_SCRIPT_TIMEOUT`]).
    pub timeout: Duration,
}

impl Default for ScriptedRun {
    fn default() -> Self {
        Self {
            frames: None,
            screenshot: None,
            timeout: DEFAULT_SCRIPT_TIMEOUT,
        }
    }
}

/// Where a scripted run stands.
#[derive(Resource, Clone, Debug, Default, PartialEq, Eq)]
pub struct ScriptProgress {
    /// Whether the scene's first result has been on display.
    pub ready: bool,
    /// Frames rendered since then.
    pub frames: u32,
    /// The screenshot has been requested.
    pub requested: bool,
    /// The screenshot has been captured (and written, unless `save_error` says why not).
    pub saved: bool,
    /// Why the captured screenshot could not be written.
    pub save_error: Option<String>,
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

/// Whether the active panorama is loaded and its refocus has shown its first result
/// ([`RefocusState::shown`]).
pub fn scene_ready(
    active: Option<&ActivePanorama>,
    panoramas: &Assets<LightFieldPanorama>,
    state: &RefocusState,
) -> bool {
    let Some(active) = active else { return false };
    panoramas.get(&active.0).is_some() && state.panorama == Some(active.0.id()) && state.shown()
}

/// What a scripted run waits for: the light field's refocus or the dataset's 3DoF+ pipeline
/// (whichever the app opened; plugins the app lacks count as absent).
#[derive(SystemParam)]
pub struct SceneStatus<'w> {
    active: Option<Res<'w, ActivePanorama>>,
    panoramas: Option<Res<'w, Assets<LightFieldPanorama>>>,
    refocus: Option<Res<'w, RefocusState>>,
    dataset: Option<Res<'w, ActiveDataset>>,
    datasets: Option<Res<'w, Assets<MultiViewDataset>>>,
    selection: Option<Res<'w, ViewSelection>>,
    selection_state: Option<Res<'w, ViewSelectionState>>,
    synthesis: Option<Res<'w, ViewSynthesis>>,
    synthesis_state: Option<Res<'w, ViewSynthesisState>>,
}

impl SceneStatus<'_> {
    /// Whether the opened scene's first result is on display (see the module docs).
    pub fn ready(&self) -> bool {
        let light_field = matches!(
            (&self.panoramas, &self.refocus),
            (Some(p), Some(r)) if scene_ready(self.active.as_deref(), p, r)
        );
        let three_dof =
            self.dataset.is_some() && self.synthesis_state.as_ref().is_some_and(|s| s.shown());
        light_field || three_dof
    }

    /// What the scene still waits for, in words: what was not opened or not added, what is
    /// loading, or how far the refocus or the 3DoF+ pipeline has got.
    pub fn waiting_for(&self) -> String {
        let mut parts = Vec::new();
        if let Some(active) = &self.active {
            parts.push(match (&self.panoramas, &self.refocus) {
                (None, _) => "the ActivePanorama needs LightFieldAssetPlugin".to_string(),
                (_, None) => "the ActivePanorama is refocused by RefocusPlugin, which the app \
                              does not have"
                    .to_string(),
                (Some(p), Some(r)) if p.get(&active.0).is_none() => {
                    format!("the light field is not loaded yet ({})", r.progress())
                }
                (Some(_), Some(r)) => format!("the refocus: {}", r.progress()),
            });
        }
        if let Some(dataset) = &self.dataset {
            let loaded = self
                .datasets
                .as_ref()
                .is_some_and(|d| d.get(&dataset.0).is_some());
            parts.push(
                match (&self.selection, &self.synthesis, &self.synthesis_state) {
                    (None, _, _) | (_, None, _) | (_, _, None) => {
                        "the ActiveDataset needs ViewSelectionPlugin and ViewSynthesisPlugin".into()
                    }
                    _ if !loaded => "the multi-view dataset is not loaded yet".into(),
                    (Some(sel), Some(syn), Some(state)) => {
                        let selecting = self.selection_state.as_ref().is_some_and(|s| !s.idle());
                        let mut s = format!(
                            "the 3DoF+ pipeline: selection {} (generation {}), synthesis of \
                         generation {}, none on display yet",
                            if selecting { "running" } else { "idle" },
                            sel.generation,
                            syn.generation,
                        );
                        for e in [
                            self.selection_state.as_ref().and_then(|s| s.error.clone()),
                            state.error.clone(),
                        ]
                        .into_iter()
                        .flatten()
                        {
                            s.push_str(&format!("; error: {e}"));
                        }
                        s
                    }
                },
            );
        }
        if parts.is_empty() {
            return "nothing was opened: the app inserted neither an ActivePanorama nor an \
                    ActiveDataset"
                .into();
        }
        parts.join("; ")
    }
}

/// Why an active handle can never load, if it cannot: the default handle, which
/// `AssetServer::load` returns for a path it refuses (an absolute path, or one with `..`,
/// is unapproved: see `AssetPlugin::unapproved_path_mode`).
fn never_loads<A: Asset>(handle: &Handle<A>, assets: Option<&Assets<A>>) -> Option<String> {
    let default = *handle == Handle::default();
    let present = assets.is_some_and(|a| a.contains(handle));
    (default && !present).then(|| {
        "its handle is the default handle: AssetServer::load refused the path (an absolute path \
         or one with `..` is unapproved; make it relative to the asset folder, or see \
         AssetPlugin::unapproved_path_mode), or the handle was never loaded"
            .to_string()
    })
}

#[allow(clippy::too_many_arguments)]
fn fail_on_load_error(
    active: Option<Res<ActivePanorama>>,
    panoramas: Option<Res<Assets<LightFieldPanorama>>>,
    dataset: Option<Res<ActiveDataset>>,
    datasets: Option<Res<Assets<MultiViewDataset>>>,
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
    let never = [
        active
            .as_ref()
            .and_then(|a| never_loads(&a.0, panoramas.as_deref()))
            .map(|why| ("light field", why)),
        dataset
            .as_ref()
            .and_then(|d| never_loads(&d.0, datasets.as_deref()))
            .map(|why| ("multi-view dataset", why)),
    ];
    let failed = [
        active.map(|a| ("light field", server.load_state(&a.0))),
        dataset.map(|d| ("multi-view dataset", server.load_state(&d.0))),
    ]
    .into_iter()
    .flatten()
    .filter_map(|(what, state)| match state {
        LoadState::Failed(err) => Some((what, err.to_string())),
        _ => None,
    });
    for (what, why) in never.into_iter().flatten().chain(failed) {
        error!("cannot open the {what}: {why}");
        *reported = true;
        exit.write(AppExit::error());
    }
}

#[allow(clippy::too_many_arguments)]
fn drive_script(
    mut commands: Commands,
    run: Res<ScriptedRun>,
    mut progress: ResMut<ScriptProgress>,
    status: SceneStatus,
    windows: Query<(), With<PrimaryWindow>>,
    mut exit: MessageWriter<AppExit>,
    mut started: Local<Option<Instant>>,
    mut failed: Local<bool>,
) {
    let Some(frames) = run.frames else { return };
    if *failed {
        return;
    }
    let started = *started.get_or_insert_with(Instant::now);
    if started.elapsed() > run.timeout {
        let why = if !progress.ready {
            format!(
                "its first result is not on display: {}",
                status.waiting_for()
            )
        } else if progress.requested {
            "the screenshot of the primary window was never captured".to_string()
        } else {
            format!("{} of {frames} frames ran", progress.frames)
        };
        error!(
            "the scripted run did not end within {} s: {why}",
            run.timeout.as_secs_f64()
        );
        *failed = true;
        exit.write(AppExit::error());
        return;
    }
    if !progress.ready {
        progress.ready = status.ready();
        if progress.ready {
            info!("scene on display; running {frames} more frames");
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
        Some(path) if windows.is_empty() => {
            error!(
                "cannot save the screenshot {}: the app has no primary window to capture",
                path.display()
            );
            *failed = true;
            exit.write(AppExit::error());
        }
        Some(path) if !progress.requested => {
            progress.requested = true;
            let path = path.clone();
            commands.spawn(Screenshot::primary_window()).observe(
                move |captured: On<ScreenshotCaptured>, mut p: ResMut<ScriptProgress>| {
                    match save_png(&captured.image, &path) {
                        Ok(()) => info!("saved the last frame to {}", path.display()),
                        Err(e) => {
                            error!("cannot save the screenshot {}: {e}", path.display());
                            p.save_error = Some(e);
                        }
                    }
                    p.saved = true;
                },
            );
        }
        Some(_) => {
            if progress.saved {
                exit.write(match progress.save_error {
                    None => AppExit::Success,
                    Some(_) => AppExit::error(),
                });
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
