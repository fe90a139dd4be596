//! 3DoF+ view synthesis as Bevy systems (thesis 4.1.2, Fig. 4.1): the views the selector
//! chose, blended into the view at the viewer's head pose and shown by the player in each eye's
//! view.
//!
//! [`ViewSynthesisPlugin`] waits for each new [`ViewSelection`] (from
//! [`lfvr_select::ViewSelectionPlugin`]) and synthesizes its target camera from the selected
//! views of the [`ActiveDataset`] with the core's RVS-style synthesizer
//! ([`lightfield::synth`]: triangle warp, quality- and depth-weighted blending, inpainting).
//! The result goes to [`DisplayedPanorama`] with the target's [`PanoramaMapping`] (its
//! projection, rotated to the head's orientation at the selection), so the player
//! shows it by direction; its depth becomes the depth preview. A still head costs nothing: a
//! synthesis runs for each new selection (the head moved past the re-selection thresholds, or
//! the selection settings changed) and when the synthesis settings change.
//!
//! **Stereo.** When the selection carries both eyes' targets
//! ([`lfvr_select::ViewSelectionSettings::stereo_ipd_m`], [`ViewSelection::eyes`]), the CPU
//! path synthesizes the same set at each eye: the left view takes the place of the mono one
//! ([`ViewSynthesis::image`], [`DisplayedPanorama::image`], which the window shows), the right
//! one goes to [`ViewSynthesis::right`] and [`DisplayedPanorama::right_eye`], which the player
//! shows to the right eye's camera ([`lfvr_assets::EyeView`]). With depth of field both are
//! blurred at the left eye's gaze depth. The GPU path renders both eyes in one submission and
//! fills the same places (with no CPU result: [`RightEye::result`] is `None`).
//!
//! **Where it runs.** By default the core's fast CPU synthesizer ([`Synthesizer`], all cores,
//! buffers kept between frames) on Bevy's [`AsyncComputeTaskPool`], so a frame never waits for
//! it; the picture arrives some frames after the head moved ([`ViewSynthesis::latency_frames`]),
//! and the CPU result is there for experiments and the depth of field. With
//! [`ViewSynthesisSettings::gpu`] the same method runs as GPU passes in the render world
//! (the `gpu` module: each view's grid mesh warped in the vertex stage from the dataset's
//! texture arrays, [`lfvr_assets::MultiViewDataset::colors`] and `depths`, a depth test, the
//! blend and the inpainting in compute passes) straight into the displayed texture; a GPU test
//! holds it to the CPU synthesizer (54 dB over the covered pixels on lavapipe).
//!
//! ```no_run
//! use bevy::prelude::*;
//! use lfvr_assets::{ActiveDataset, LightFieldAssetPlugin, MultiViewDataset};
//! use lfvr_select::ViewSelectionPlugin;
//! use lfvr_synth::ViewSynthesisPlugin;
//!
//! fn open(mut commands: Commands, server: Res<AssetServer>) {
//!     let handle = server.load::<MultiViewDataset>("museum");
//!     commands.insert_resource(ActiveDataset(handle));
//! }
//! App::new()
//!     .add_plugins((DefaultPlugins, LightFieldAssetPlugin, ViewSelectionPlugin, ViewSynthesisPlugin))
//!     .add_systems(Startup, open)
//!     .run();
//! ```

#![forbid(unsafe_code)]

mod gpu;
#[cfg(feature = "panel")]
mod panel;
pub use gpu::{GpuSynthJob, GpuSynthRequest};
#[cfg(feature = "panel")]
pub use panel::{ThreeDofPanelPlugin, ThreeDofPanelState};

use bevy::diagnostic::FrameCount;
use bevy::image::ImageSampler;
use bevy::math::DVec3;
use bevy::prelude::*;
use bevy::render::render_resource::{TextureFormat, TextureUsages};
use bevy::tasks::futures::check_ready;
use bevy::tasks::{AsyncComputeTaskPool, Task};
use lfvr_assets::{
    ActiveDataset, DisplayedPanorama, MultiViewDataset, PanoramaMapping, rgba8_texels,
    texture_image,
};
use lfvr_gaze::Gaze;
use lfvr_select::{ViewSelection, ViewSelectionState, ViewSelectionSystems};
use lightfield::mpeg::Camera;
use lightfield::pose::Pose;
use lightfield::synth::focus::{DepthOfField, depth_of_field, focus_depth};
use lightfield::synth::{SynthSettings, SynthTimings, Synthesis, Synthesizer};
use std::time::Instant;

pub use lightfield::synth::Inpaint;

/// Synthesizes the selected views into the displayed panorama (see the crate docs).
pub struct ViewSynthesisPlugin;

impl Plugin for ViewSynthesisPlugin {
    fn build(&self, app: &mut App) {
        gpu::build(app);
        app.init_resource::<ViewSynthesisSettings>()
            .register_type::<ViewSynthesisSettings>()
            .register_type::<ViewSynthesis>()
            .init_resource::<ViewSynthesis>()
            .init_resource::<ViewSynthesisState>()
            .add_message::<ViewSynthesized>()
            // After the app's systems that find where the gaze meets its geometry.
            .configure_sets(
                Update,
                ViewSynthesisSystems
                    .after(ViewSelectionSystems)
                    .after(lfvr_gaze::GazeSystems::Scene),
            )
            .add_systems(
                Update,
                (
                    (collect_gpu_synthesis, request_gpu_synthesis).chain(),
                    (request_synthesis, collect_synthesis, refocus_synthesis).chain(),
                )
                    .in_set(ViewSynthesisSystems),
            );
    }

    fn finish(&self, app: &mut App) {
        lfvr_assets::expect_plugins(
            "ViewSynthesisPlugin (lfvr_synth)",
            &[
                (
                    "LightFieldAssetPlugin (lfvr_assets)",
                    app.is_plugin_added::<lfvr_assets::LightFieldAssetPlugin>(),
                ),
                (
                    "ViewSelectionPlugin (lfvr_select)",
                    app.is_plugin_added::<lfvr_select::ViewSelectionPlugin>(),
                ),
            ],
        );
    }
}

/// The synthesis systems, in `Update` after [`ViewSelectionSystems`]: requests for a new
/// selection, collecting finished views into [`ViewSynthesis`] and the displayed panorama.
#[derive(SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub struct ViewSynthesisSystems;

/// Written when a newly synthesized view is on display (on the GPU path, when the GPU has
/// finished it); [`ViewSynthesis`] holds it.
#[derive(Message, Clone, Debug, PartialEq)]
pub struct ViewSynthesized {
    /// The [`ViewSelection::generation`] it shows.
    pub generation: u64,
    /// The head pose it was synthesized for.
    pub pose: Pose,
}

/// Settings of the synthesis.
#[derive(Resource, Clone, Debug, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, Default, PartialEq)]
pub struct ViewSynthesisSettings {
    /// The synthesizer's settings (RVS's `BlendingFactor`, default 5; the inpainting, default
    /// from the background side of each hole).
    pub synth: SynthSettings,
    /// Synthesis runs (off: the last view stays).
    pub enabled: bool,
    /// Gaze-contingent depth of field (thesis future work 1): the view is blurred as an eye
    /// focused at the synthesized depth under the gaze sees it ([`lightfield::synth::focus`]),
    /// or at the app's own geometry where the gaze meets it first ([`Gaze::scene_depth_m`],
    /// [`scene_focus`]); `None` (the default) shows it sharp.
    pub depth_of_field: Option<DepthOfField>,
    /// Refocus when the depth under the gaze changes by more than this, dioptres (1/m;
    /// default 0.05).
    pub refocus_dioptres: f64,
    /// Synthesize on the GPU (the `gpu` module's passes, in the render world) instead of the
    /// CPU task pool: the view goes straight to the displayed texture, with no CPU copy
    /// ([`ViewSynthesis::result`] stays `None`; the depth of field needs the CPU path).
    pub gpu: bool,
}

impl Default for ViewSynthesisSettings {
    fn default() -> Self {
        Self {
            synth: SynthSettings::default(),
            enabled: true,
            depth_of_field: None,
            refocus_dioptres: 0.05,
            gpu: false,
        }
    }
}

/// The synthesized view on display (reflected for inspectors, but for its cameras and CPU
/// results).
#[derive(Resource, Clone, Debug, Default, Reflect)]
#[reflect(Resource, Debug, Default)]
pub struct ViewSynthesis {
    /// The [`ViewSelection::generation`] it shows (0: none yet).
    pub generation: u64,
    /// The head pose it was synthesized for.
    pub pose: Pose,
    /// Its target camera.
    #[reflect(ignore)]
    pub target: Option<Camera>,
    /// The views it was synthesized from (indices into the dataset's views).
    pub views: Vec<usize>,
    /// The fraction of its pixels some view covered before inpainting, `0..=1`.
    pub coverage: f64,
    /// Wall time of the synthesis, milliseconds.
    pub synth_ms: f64,
    /// Where the synthesizer spent it.
    pub timings: SynthTimings,
    /// Frames from the selection's arrival to the synthesized view's.
    pub latency_frames: u32,
    /// With depth of field: the focus depth in metres shown (the synthesized depth under the
    /// gaze, or the app's geometry where the gaze meets it), and the blur's time in
    /// milliseconds.
    pub focus: Option<(f64, f64)>,
    /// The colour image (`Rgba8Unorm`, the views' stored values), also in
    /// [`DisplayedPanorama::image`].
    pub image: Handle<Image>,
    /// The depth preview (grey, white = near), also in [`DisplayedPanorama::depth_preview`].
    pub depth_preview: Handle<Image>,
    /// The last synthesis, on the CPU (colour in 0..1, depth in metres, coverage mask), for
    /// experiments and tests.
    #[reflect(ignore)]
    pub result: Option<std::sync::Arc<Synthesis>>,
    /// In stereo (the selection has [`ViewSelection::eyes`]): the right eye's view, on either
    /// path; the rest of this resource is then the left eye's (`target`, `image`, `result`,
    /// `coverage`; `synth_ms` covers both eyes).
    #[reflect(ignore)]
    pub right: Option<RightEye>,
}

/// The right eye's synthesized view in stereo ([`ViewSynthesis::right`]).
#[derive(Clone, Debug)]
pub struct RightEye {
    /// Its target camera (the selection's target at the right eye).
    pub target: Camera,
    /// Its colour image (`Rgba8Unorm`), also in [`DisplayedPanorama::right_eye`].
    pub image: Handle<Image>,
    /// The synthesis on the CPU (`None` on the GPU path, as [`ViewSynthesis::result`]).
    pub result: Option<std::sync::Arc<Synthesis>>,
}

/// A synthesis's result: the synthesizer back, the view (the left eye's in stereo), its time
/// (both eyes'), with depth of field the blurred colour at the focus, and in stereo the right
/// eye's view.
struct Job {
    synthesizer: Synthesizer,
    result: lightfield::Result<Synthesis>,
    ms: f64,
    focused: Option<Focused>,
    right: Option<lightfield::Result<Synthesis>>,
}

/// A view blurred at a focus depth (in stereo, both eyes at the left eye's focus).
struct Focused {
    focus_m: f64,
    color: lightfield::RgbImage,
    right: Option<lightfield::RgbImage>,
    ms: f64,
}

/// Where the depth of field focuses: the gaze direction (world, Bevy axes) and, when the gaze
/// meets the app's own geometry first ([`Gaze::scene_depth_m`]), its distance in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
struct GazeAim {
    direction: Vec3,
    scene_m: Option<f64>,
}

impl GazeAim {
    fn of(gaze: Option<&Gaze>) -> Self {
        gaze.map_or(
            Self {
                direction: Vec3::NEG_Z,
                scene_m: None,
            },
            |g| Self {
                direction: g.world_direction,
                scene_m: g.scene_distance_m(),
            },
        )
    }

    /// The focus depth on `out` (of `target`; in stereo the left eye's, `right` the right
    /// eye's target): the app's geometry where the gaze meets it ([`scene_focus`], from the
    /// head between the eyes), else the synthesized depth under the gaze ([`gaze_focus`]).
    fn focus(&self, out: &Synthesis, target: &Camera, right: Option<&Camera>) -> Option<f64> {
        let head = right.map_or(target.position, |r| (target.position + r.position) / 2.0);
        self.scene_m
            .and_then(|d| scene_focus(target, head, self.direction, d))
            .or_else(|| gaze_focus(out, target, self.direction))
    }
}

/// Blurs `out` (of `target`) at the depth the gaze `aim` sees, and in stereo the right eye's
/// view (of its target) at the same depth: the eyes converge on one point. `None` where the
/// gaze sees no depth or misses the image.
fn focus_view(
    out: &Synthesis,
    target: &Camera,
    right: Option<(&Synthesis, &Camera)>,
    aim: GazeAim,
    dof: &DepthOfField,
) -> Option<Focused> {
    let start = Instant::now();
    let focus_m = aim.focus(out, target, right.map(|(_, t)| t))?;
    let blur = |out: &Synthesis, target: &Camera| {
        depth_of_field(&out.color, &out.depth, target, focus_m, dof).ok()
    };
    let color = blur(out, target)?;
    let right = match right {
        Some((out, target)) => Some(blur(out, target)?),
        None => None,
    };
    Some(Focused {
        focus_m,
        color,
        right,
        ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

/// The synthesized depth in the gaze direction `gaze` (world, Bevy axes): the median within 2
/// pixels of where the target camera's image sees it.
pub fn gaze_focus(out: &Synthesis, target: &Camera, gaze: Vec3) -> Option<f64> {
    let local = target.pose().head_rotation().inverse() * gaze.as_dvec3();
    let p = target.display().direction_to_pixel(local)?;
    let (w, h) = (target.width(), target.height());
    let px = ((p.x as usize).min(w - 1), (p.y as usize).min(h - 1));
    focus_depth(&out.depth, w, px, 2)
}

/// The focus depth, in `target`'s depth convention (forward for perspective cameras, radial for
/// equirectangular ones, [`Camera::project`]), of the point `distance_m` metres from the head
/// at `head` (OMAF metres, the frame of the target's position) along the gaze direction `gaze`
/// (world, Bevy axes): where the gaze meets the app's own geometry ([`Gaze::scene_depth_m`]).
/// In stereo `target` is the left eye's, whose depth both eyes' blur follows. `None` behind a
/// perspective target or for a distance that is not positive.
pub fn scene_focus(target: &Camera, head: DVec3, gaze: Vec3, distance_m: f64) -> Option<f64> {
    if !(distance_m.is_finite() && distance_m > 0.0) {
        return None;
    }
    let dir = lightfield::pose::bevy_to_omaf(gaze.as_dvec3()).normalize_or_zero();
    let point = head + dir * distance_m;
    target
        .project(target.to_camera(point))
        .map(|(_, depth)| depth)
        .filter(|d| d.is_finite() && *d > 0.0)
}

/// A synthesis in flight and what it was asked for.
struct InFlight {
    task: Task<Job>,
    generation: u64,
    pose: Pose,
    target: Camera,
    right_target: Option<Camera>,
    views: Vec<usize>,
    started: u32,
    dof: Option<DepthOfField>,
}

/// The work in flight.
#[derive(Resource, Default)]
pub struct ViewSynthesisState {
    synthesizer: Option<Synthesizer>,
    task: Option<InFlight>,
    /// A re-blur for a new gaze depth: (the synthesis generation it blurs, the task).
    refocus: Option<(u64, Task<Option<Focused>>)>,
    /// The depth-of-field settings of the view shown.
    shown_dof: Option<DepthOfField>,
    /// Why the depth-of-field settings were refused, while they are.
    refused_dof: Option<String>,
    /// The GPU synthesis requested and not finished yet (its serial).
    gpu_pending: Option<u64>,
    /// The synthesis settings (and backend) of the last request: a change requests again.
    requested_with: Option<(SynthSettings, bool)>,
    requested: u64,
    /// Whether a synthesized view has been on display (on the GPU path, one the GPU finished).
    shown: bool,
    /// The last error (it names the views), shown by the panel.
    pub error: Option<String>,
}

impl ViewSynthesisState {
    /// Whether nothing is in flight (on the task pool or the GPU).
    pub fn idle(&self) -> bool {
        self.task.is_none() && self.refocus.is_none() && self.gpu_pending.is_none()
    }

    /// Whether a synthesized view has been on display (on the GPU path, one the GPU has
    /// finished). Unlike [`three_dof_idle`] it stays true while a moving head keeps new
    /// selections and syntheses in flight.
    pub fn shown(&self) -> bool {
        self.shown
    }

    /// Forgets refused depth-of-field settings, and their error if it is the last one.
    fn forget_refused_dof(&mut self) {
        if let Some(e) = self.refused_dof.take()
            && self.error.as_ref() == Some(&e)
        {
            self.error = None;
        }
    }
}

/// Whether the 3DoF+ pipeline has settled: the selection is idle and its latest set is the
/// one on display (what scripted runs and experiments wait for).
pub fn three_dof_idle(
    selection: &ViewSelection,
    selection_state: &ViewSelectionState,
    synthesis: &ViewSynthesis,
    state: &ViewSynthesisState,
) -> bool {
    selection_state.idle()
        && state.idle()
        && selection.generation > 0
        && synthesis.generation == selection.generation
}

/// The active dataset and the target cameras to synthesize, when the selection is of that
/// dataset and it is loaded: the selection's target, or in stereo the left eye's (in the mono
/// view's place) and the right eye's.
fn selected_inputs<'a>(
    selection: &ViewSelection,
    active: Option<&ActiveDataset>,
    datasets: &'a Assets<MultiViewDataset>,
) -> Option<(&'a MultiViewDataset, Camera, Option<Camera>)> {
    let active = active?;
    if selection.dataset != Some(active.0.id()) {
        return None;
    }
    let head = selection.target.clone()?;
    let (target, right) = match &selection.eyes {
        Some([left, right]) => (left.clone(), Some(right.clone())),
        None => (head, None),
    };
    Some((datasets.get(&active.0)?, target, right))
}

fn request_synthesis(
    settings: Res<ViewSynthesisSettings>,
    gaze: Option<Res<Gaze>>,
    selection: Res<ViewSelection>,
    active: Option<Res<ActiveDataset>>,
    datasets: Res<Assets<MultiViewDataset>>,
    frame: Option<Res<FrameCount>>,
    mut state: ResMut<ViewSynthesisState>,
) {
    let same_request = selection.generation == state.requested
        && state.requested_with == Some((settings.synth, false));
    if !settings.enabled
        || settings.gpu
        || state.task.is_some()
        || same_request
        || selection.views.is_empty()
    {
        return;
    }
    let Some((ds, target, right_target)) =
        selected_inputs(&selection, active.as_deref(), &datasets)
    else {
        return;
    };
    let views = ds.views.clone();
    let chosen = selection.views.clone();
    let synth_settings = settings.synth;
    let mut synthesizer = state.synthesizer.take().unwrap_or_default();
    let (t, tr) = (target.clone(), right_target.clone());
    let c = chosen.clone();
    let dof = settings.depth_of_field;
    let aim = GazeAim::of(gaze.as_deref());
    let task = AsyncComputeTaskPool::get().spawn(async move {
        let sources: Vec<_> = c.iter().map(|&i| views[i].source()).collect();
        let start = Instant::now();
        let mut synthesize = |target: &Camera| {
            let mut out = Synthesis::default();
            synthesizer
                .synthesize_into(&sources, target, &synth_settings, &mut out)
                .map(|()| out)
        };
        let result = synthesize(&t);
        let right = tr.as_ref().map(synthesize);
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let focused = match (&result, &right, dof) {
            (Ok(out), None, Some(dof)) => focus_view(out, &t, None, aim, &dof),
            (Ok(out), Some(Ok(r)), Some(dof)) => {
                let tr = tr.as_ref().expect("a right eye");
                focus_view(out, &t, Some((r, tr)), aim, &dof)
            }
            _ => None,
        };
        Job {
            synthesizer,
            result,
            ms,
            focused,
            right,
        }
    });
    state.requested = selection.generation;
    state.requested_with = Some((settings.synth, false));
    let now = frame.map_or(0, |f| f.0);
    state.task = Some(InFlight {
        task,
        generation: selection.generation,
        pose: selection.pose,
        target,
        right_target,
        views: chosen,
        started: now,
        dof,
    });
}

fn collect_synthesis(
    settings: Res<ViewSynthesisSettings>,
    frame: Option<Res<FrameCount>>,
    mut state: ResMut<ViewSynthesisState>,
    mut synthesis: ResMut<ViewSynthesis>,
    mut displayed: ResMut<DisplayedPanorama>,
    mut images: ResMut<Assets<Image>>,
    mut synthesized: MessageWriter<ViewSynthesized>,
) {
    let Some(flight) = state.task.as_mut() else {
        return;
    };
    let Some(Job {
        synthesizer,
        result,
        ms: synth_ms,
        focused,
        right,
    }) = check_ready(&mut flight.task)
    else {
        return;
    };
    let InFlight {
        generation,
        pose,
        target,
        right_target,
        views,
        started,
        dof,
        ..
    } = state.task.take().expect("checked above");
    let timings = synthesizer.timings();
    state.synthesizer = Some(synthesizer);
    // A view older than the one shown, or the CPU's while the GPU path is on: dropped.
    if generation < synthesis.generation || settings.gpu {
        return;
    }
    let (out, right) = match (result, right.transpose()) {
        (Ok(out), Ok(right)) => (out, right),
        (Err(e), _) | (_, Err(e)) => {
            error!("view synthesis from views {views:?}: {e}");
            state.error = Some(e.to_string());
            // Handled: the last view stays on display, and nothing waits for this one.
            synthesis.generation = generation;
            return;
        }
    };
    // A success clears the last error, but not refused depth-of-field settings.
    state.error = state.refused_dof.clone();
    state.shown_dof = dof.filter(|_| focused.is_some());
    let (w, h) = (target.width(), target.height());
    let color = match &focused {
        Some(f) => rgb_image(&f.color),
        None => color_image(&out),
    };
    let depth = depth_preview(&out.depth, w, h);
    let image = replace(&mut images, &synthesis.image, color);
    let depth_preview = replace(&mut images, &synthesis.depth_preview, depth);
    let right = right.zip(right_target).map(|(result, target)| {
        let color = match focused.as_ref().and_then(|f| f.right.as_ref()) {
            Some(blurred) => rgb_image(blurred),
            None => color_image(&result),
        };
        let old = synthesis.right.as_ref().map(|r| r.image.clone());
        RightEye {
            target,
            image: replace(&mut images, &old.unwrap_or_default(), color),
            result: Some(std::sync::Arc::new(result)),
        }
    });
    state.shown = true;
    displayed.image = image.clone();
    displayed.depth_preview = Some(depth_preview.clone());
    displayed.right_eye = right.as_ref().map(|r| r.image.clone());
    displayed.mapping = Some(PanoramaMapping {
        display: target.display(),
        rotation: target.pose().head_rotation().as_quat(),
        decode_srgb: true,
    });
    let now = frame.map_or(0, |f| f.0);
    synthesized.write(ViewSynthesized { generation, pose });
    *synthesis = ViewSynthesis {
        generation,
        pose,
        coverage: out.coverage(),
        target: Some(target),
        views,
        synth_ms,
        timings,
        latency_frames: now.wrapping_sub(started),
        focus: focused.map(|f| (f.focus_m, f.ms)),
        image,
        depth_preview,
        result: Some(std::sync::Arc::new(out)),
        right,
    };
}

/// With [`ViewSynthesisSettings::gpu`]: hands each new selection to the render world's passes
/// and shows their output texture.
#[allow(clippy::too_many_arguments)]
fn request_gpu_synthesis(
    settings: Res<ViewSynthesisSettings>,
    selection: Res<ViewSelection>,
    active: Option<Res<ActiveDataset>>,
    datasets: Res<Assets<MultiViewDataset>>,
    mut state: ResMut<ViewSynthesisState>,
    mut synthesis: ResMut<ViewSynthesis>,
    mut request: ResMut<GpuSynthRequest>,
    mut displayed: ResMut<DisplayedPanorama>,
    mut images: ResMut<Assets<Image>>,
    limits: Option<Res<lfvr_assets::GpuLimits>>,
) {
    let same_request = selection.generation == state.requested
        && state.requested_with == Some((settings.synth, true));
    if !settings.enabled
        || !settings.gpu
        || same_request
        || state.gpu_pending.is_some()
        || selection.views.is_empty()
    {
        return;
    }
    // In stereo both eyes' targets are the selection's target at an eye: one size.
    let Some((ds, target, right_target)) =
        selected_inputs(&selection, active.as_deref(), &datasets)
    else {
        return;
    };
    let (w, h) = (target.width(), target.height());
    let limits = limits.map(|l| *l).unwrap_or_default();
    let too_small = selection
        .views
        .iter()
        .any(|&i| ds.views[i].camera.width() < 2 || ds.views[i].camera.height() < 2);
    let side = limits.max_texture_dimension_2d as usize;
    if too_small
        || w == 0
        || h == 0
        || w > side
        || h > side
        || (w * h * 16) as u64 > limits.max_allocation_bytes
    {
        let why = format!(
            "GPU synthesis: a {w}x{h} target (or views under 2x2 pixels) does not fit the GPU's limits {limits:?}; use the CPU path"
        );
        error!("{why}");
        state.error = Some(why);
        state.requested = selection.generation;
        state.requested_with = Some((settings.synth, true));
        synthesis.generation = selection.generation;
        return;
    }
    synthesis.image = storage_output(&mut images, &synthesis.image, w, h);
    let right = right_target.map(|t| {
        let old = synthesis.right.as_ref().map(|r| r.image.clone());
        (
            t,
            storage_output(&mut images, &old.unwrap_or_default(), w, h),
        )
    });
    request.job = Some(GpuSynthJob {
        serial: selection.generation,
        colors: ds.colors.clone(),
        depths: ds.depths.clone(),
        views: selection
            .views
            .iter()
            .map(|&i| (i as u32, ds.views[i].camera.clone()))
            .collect(),
        target: target.clone(),
        blending_factor: settings.synth.blending_factor as f32,
        inpaint: settings.synth.inpaint,
        output: synthesis.image.clone(),
        right: right.clone(),
    });
    state.requested = selection.generation;
    state.requested_with = Some((settings.synth, true));
    state.gpu_pending = Some(selection.generation);
    displayed.image = synthesis.image.clone();
    displayed.depth_preview = None;
    displayed.right_eye = right.as_ref().map(|(_, image)| image.clone());
    displayed.mapping = Some(PanoramaMapping {
        display: target.display(),
        rotation: target.pose().head_rotation().as_quat(),
        decode_srgb: true,
    });
    synthesis.generation = selection.generation;
    synthesis.pose = selection.pose;
    synthesis.views = selection.views.clone();
    synthesis.target = Some(target);
    synthesis.result = None;
    synthesis.right = right.map(|(target, image)| RightEye {
        target,
        image,
        result: None,
    });
    synthesis.focus = None;
    synthesis.coverage = f64::NAN;
    synthesis.synth_ms = f64::NAN;
}

/// `handle`'s image if it is a `w x h` storage texture (the GPU path's output), else a new,
/// zeroed one.
fn storage_output(
    images: &mut Assets<Image>,
    handle: &Handle<Image>,
    w: usize,
    h: usize,
) -> Handle<Image> {
    let fits = images.get(handle).is_some_and(|i| {
        (i.width() as usize, i.height() as usize) == (w, h)
            && i.texture_descriptor
                .usage
                .contains(TextureUsages::STORAGE_BINDING)
    });
    if fits {
        return handle.clone();
    }
    let mut out = texture_image(
        vec![0; w * h * 4],
        (w, h, 1),
        TextureFormat::Rgba8Unorm,
        false,
        false,
        ImageSampler::linear(),
    );
    out.texture_descriptor.usage = TextureUsages::STORAGE_BINDING
        | TextureUsages::TEXTURE_BINDING
        | TextureUsages::COPY_SRC
        | TextureUsages::COPY_DST;
    images.add(out)
}

/// With [`ViewSynthesisSettings::gpu`]: the GPU's time for the view on display, once it is done.
fn collect_gpu_synthesis(
    settings: Res<ViewSynthesisSettings>,
    request: Res<GpuSynthRequest>,
    mut state: ResMut<ViewSynthesisState>,
    mut synthesis: ResMut<ViewSynthesis>,
    mut synthesized: MessageWriter<ViewSynthesized>,
) {
    use std::sync::atomic::Ordering;
    let Some(serial) = state.gpu_pending else {
        return;
    };
    if let Some(e) = request.error.lock().ok().and_then(|mut e| e.take()) {
        error!("{e}");
        state.error = Some(e);
        state.gpu_pending = None;
        return;
    }
    if request.done.load(Ordering::Acquire) >= serial {
        state.shown = true;
        if synthesis.generation == serial {
            synthesis.synth_ms = f64::from_bits(request.gpu_ms.load(Ordering::Acquire));
            synthesized.write(ViewSynthesized {
                generation: serial,
                pose: synthesis.pose,
            });
        }
        state.gpu_pending = None;
    } else if !settings.gpu {
        // Switched to the CPU path: the GPU's view is no longer waited for.
        state.gpu_pending = None;
    }
}

/// With depth of field on: re-blurs the shown view when the depth under the gaze has moved by
/// more than [`ViewSynthesisSettings::refocus_dioptres`], or shows it sharp again when switched
/// off.
fn refocus_synthesis(
    settings: Res<ViewSynthesisSettings>,
    gaze: Option<Res<Gaze>>,
    mut state: ResMut<ViewSynthesisState>,
    mut synthesis: ResMut<ViewSynthesis>,
    mut images: ResMut<Assets<Image>>,
) {
    if let Some((generation, task)) = state.refocus.as_mut() {
        let generation = *generation;
        let Some(done) = check_ready(task) else {
            return;
        };
        state.refocus = None;
        if let Some(f) = done
            && generation == synthesis.generation
        {
            replace(&mut images, &synthesis.image, rgb_image(&f.color));
            if let (Some(r), Some(color)) = (&synthesis.right, &f.right) {
                replace(&mut images, &r.image, rgb_image(color));
            }
            synthesis.focus = Some((f.focus_m, f.ms));
        }
        return;
    }
    if state.task.is_some() {
        return; // The new synthesis brings its own focus.
    }
    let (Some(out), Some(target)) = (synthesis.result.clone(), synthesis.target.clone()) else {
        return;
    };
    // The sharp view, where a blurred one is shown.
    let mut show_sharp = |synthesis: &mut ViewSynthesis| {
        if synthesis.focus.is_some() {
            replace(&mut images, &synthesis.image, color_image(&out));
            if let Some((r, result)) = synthesis
                .right
                .as_ref()
                .and_then(|r| Some((r, r.result.as_ref()?)))
            {
                replace(&mut images, &r.image, color_image(result));
            }
            synthesis.focus = None;
        }
    };
    let Some(dof) = settings.depth_of_field else {
        show_sharp(&mut synthesis);
        state.forget_refused_dof();
        return;
    };
    // Settings the blur refuses are reported once, the view is shown sharp, and nothing is
    // started for them (a blur that fails would otherwise be started again every frame).
    if let Err(e) = dof.validate() {
        show_sharp(&mut synthesis);
        let e = e.to_string();
        if state.refused_dof.as_ref() != Some(&e) {
            error!("{e}");
            state.error = Some(e.clone());
            state.refused_dof = Some(e);
        }
        return;
    }
    state.forget_refused_dof();
    let aim = GazeAim::of(gaze.as_deref());
    let right_target = synthesis.right.as_ref().map(|r| &r.target);
    let Some(focus_m) = aim.focus(&out, &target, right_target) else {
        return;
    };
    let moved = synthesis
        .focus
        .is_none_or(|(shown, _)| (1.0 / focus_m - 1.0 / shown).abs() > settings.refocus_dioptres);
    if !moved && state.shown_dof == Some(dof) {
        return;
    }
    state.shown_dof = Some(dof);
    let right = synthesis
        .right
        .as_ref()
        .and_then(|r| Some((r.result.clone()?, r.target.clone())));
    let task = AsyncComputeTaskPool::get().spawn(async move {
        let right = right.as_ref().map(|(out, target)| (&**out, target));
        focus_view(&out, &target, right, aim, &dof)
    });
    state.refocus = Some((synthesis.generation, task));
}

/// An RGB image in 0..1 as an `Rgba8Unorm` image of its values.
fn rgb_image(color: &lightfield::RgbImage) -> Image {
    let data = rgba8_texels(&color.data);
    image(data, color.width, color.height, TextureFormat::Rgba8Unorm)
}

/// Puts `image` in the asset of `handle` (kept, so the handles every eye's view and the panel hold stay valid), or adds
/// it when `handle` holds nothing yet.
fn replace(images: &mut Assets<Image>, handle: &Handle<Image>, image: Image) -> Handle<Image> {
    // The GPU path's output is a storage texture its pending job still writes: never reused.
    let storage = images.get(handle).is_some_and(|i| {
        i.texture_descriptor
            .usage
            .contains(TextureUsages::STORAGE_BINDING)
    });
    if *handle != Handle::default() && images.contains(handle) && !storage {
        let _ = images.insert(handle, image);
        handle.clone()
    } else {
        images.add(image)
    }
}

/// The synthesized colour as an `Rgba8Unorm` image of its stored values.
pub fn color_image(out: &Synthesis) -> Image {
    rgb_image(&out.color)
}

/// A grey `Rgba8UnormSrgb` preview of a depth map: inverse depth normalised between the
/// nearest and farthest finite depths (white = near); unknown depth is dark red.
pub fn depth_preview(depth: &[f32], width: usize, height: usize) -> Image {
    let finite = depth.iter().copied().filter(|d| d.is_finite() && *d > 0.0);
    let (near, far) = finite.fold((f32::INFINITY, 0f32), |(n, f), d| (n.min(d), f.max(d)));
    let (inv_near, inv_far) = (1.0 / near, 1.0 / far.max(near));
    let mut data = Vec::with_capacity(width * height * 4);
    for &d in depth {
        if d.is_finite() && d > 0.0 {
            let t = if inv_near > inv_far {
                (1.0 / d - inv_far) / (inv_near - inv_far)
            } else {
                1.0
            };
            let g = (t.clamp(0.0, 1.0) * 255.0).round() as u8;
            data.extend_from_slice(&[g, g, g, 255]);
        } else {
            data.extend_from_slice(&[96, 0, 0, 255]);
        }
    }
    image(data, width, height, TextureFormat::Rgba8UnormSrgb)
}

fn image(data: Vec<u8>, width: usize, height: usize, format: TextureFormat) -> Image {
    // Kept in the main world too: experiments and tests read the shown pixels back.
    texture_image(
        data,
        (width, height, 1),
        format,
        false,
        true,
        ImageSampler::linear(),
    )
}

/// Commonly used types.
pub mod prelude {
    #[cfg(feature = "panel")]
    pub use crate::ThreeDofPanelPlugin;
    pub use crate::{
        ViewSynthesis, ViewSynthesisPlugin, ViewSynthesisSettings, ViewSynthesisSystems,
        ViewSynthesized, three_dof_idle,
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_depth_preview_is_white_near_and_red_where_unknown() {
        let img = depth_preview(&[1.0, 2.0, 4.0, f32::NAN], 2, 2);
        let d = img.data.unwrap();
        // Inverse depths 1, 0.5, 0.25 normalised between 0.25 and 1.
        assert_eq!([d[0], d[4], d[8]], [255, 85, 0]);
        assert_eq!(&d[12..16], &[96, 0, 0, 255]);
    }
}
