//! Gaze-driven refocusing of light-field panoramas on the GPU (thesis chapter 3).
//!
//! Every frame [`RefocusPlugin`] reads the depth under the [`Gaze`] (the median of a small
//! neighbourhood of the panorama's slope map, so one noisy pixel cannot throw it off), turns it
//! into a normalised depth and serves it the way the thesis's proposed system does (Fig. 3.3):
//!
//! - **focal cache** (thesis 3.2.1): `N` slices (default 20) at the k-means centres of the
//!   depth map's normalised depths are pre-rendered once, over the first frames, into textures.
//!   A request within `eps` (default 0.005) of a slice is a **hit**: the displayed texture is
//!   swapped to that slice and nothing is dispatched;
//! - a **miss** copies the nearest slice into the live texture as the background and refocuses
//!   only the **viewport** (thesis 3.2.2; the panorama rectangles a `100 x 100` degree view
//!   around the head direction covers) at the exact slope.
//!
//! [`RefocusMode::ViewportOnly`] skips the cache and [`RefocusMode::Baseline`] refocuses the
//! whole panorama on every change (the thesis's baseline). The shift-sum itself (Eq. 2.4) is a
//! compute pass in the `RenderGraph` schedule, before the cameras (`pass.rs`); it is the GPU twin
//! of the core's [`lightfield::refocus::refocus_reference`] and a GPU test holds them
//! equal within `1/255`.
//!
//! The displayed texture goes to [`DisplayedPanorama`] (a slice on a hit, the live texture
//! otherwise), which the player samples in each eye's view. It is `Rgba8Unorm` holding the light field's
//! stored values (sRGB-encoded for PNG captures). [`RefocusShown`] tells when a new focus is on
//! screen; [`refocus_idle`] is the run condition for "nothing left to render".
//!
//! ```no_run
//! use bevy::prelude::*;
//! use lfvr_refocus::{RefocusPlugin, RefocusSettings, RefocusState};
//!
//! fn report(state: Res<RefocusState>) {
//!     if let Some(f) = &state.focus {
//!         info!("focused at slope {:.3} ({:?})", f.slope, f.outcome);
//!     }
//! }
//! App::new()
//!     .add_plugins(DefaultPlugins)
//!     .add_plugins((
//!         lfvr_assets::LightFieldAssetPlugin,
//!         lfvr_gaze::GazePlugin::default(),
//!         RefocusPlugin,
//!     ))
//!     .insert_resource(RefocusSettings { cache_size: 12, ..default() })
//!     .add_systems(Update, report.after(lfvr_refocus::RefocusSystems::Request))
//!     .run();
//! ```

#![forbid(unsafe_code)]

mod pass;
mod plan;

use lightfield::refocus::cache::plan_slices;
pub use lightfield::refocus::focus_filter::{FocusFilter, FocusFilterSettings};
use lightfield::refocus::policy::CENTRE_APERTURE;
pub use lightfield::refocus::policy::{Background, Decision};
pub use lightfield::refocus::{CacheOutcome, PolicySettings, RefocusMode};
pub use plan::{CacheSlice, gaze_depth, gaze_target, plan_request};

use bevy::asset::RenderAssetUsages;
use bevy::image::{ImageAddressMode, ImageFilterMode, ImageSampler, ImageSamplerDescriptor};
use bevy::prelude::*;
use bevy::render::extract_resource::ExtractResource;
use bevy::render::render_resource::{Extent3d, TextureDimension, TextureFormat, TextureUsages};
use lfvr_assets::{ActivePanorama, DisplayedPanorama, LightFieldPanorama};
use lfvr_gaze::{Gaze, GazeSystems};
use lightfield::panorama::{FieldOfView, PixelRect};
use lightfield::refocus::Edge;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// The refocus plugin: settings, state, the request logic and the GPU pass.
pub struct RefocusPlugin;

impl Plugin for RefocusPlugin {
    fn build(&self, app: &mut App) {
        let feedback = RefocusFeedback::default();
        app.init_resource::<RefocusSettings>()
            .register_type::<RefocusSettings>()
            .register_type::<RefocusState>()
            .init_resource::<RefocusState>()
            .init_resource::<RefocusJobs>()
            .insert_resource(feedback.clone())
            .configure_sets(
                Update,
                (RefocusSystems::Prepare, RefocusSystems::Request)
                    .chain()
                    .after(GazeSystems::Scene),
            )
            .add_message::<RefocusShown>()
            .add_systems(First, (clear_sent_jobs, receive_feedback))
            .add_systems(
                Update,
                (
                    prepare_cache.in_set(RefocusSystems::Prepare),
                    request_refocus.in_set(RefocusSystems::Request),
                    note_queued.after(RefocusSystems::Request),
                ),
            );
        pass::build(app, feedback);
    }

    fn finish(&self, app: &mut App) {
        lfvr_assets::expect_plugins(
            "RefocusPlugin (lfvr_refocus)",
            &[
                (
                    "LightFieldAssetPlugin (lfvr_assets)",
                    app.is_plugin_added::<lfvr_assets::LightFieldAssetPlugin>(),
                ),
                (
                    "GazePlugin (lfvr_gaze)",
                    app.is_plugin_added::<lfvr_gaze::GazePlugin>(),
                ),
            ],
        );
        pass::finish(app);
    }
}

/// The phases of the refocus update, in `Update` after the gaze is mapped.
#[derive(SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
pub enum RefocusSystems {
    /// A newly loaded panorama (or a new cache size) gets its slices planned and queued.
    Prepare,
    /// The gaze's depth is served: a hit swaps the display, a miss queues a viewport pass.
    Request,
}

/// What focuses the panorama.
#[derive(Clone, Copy, Debug, PartialEq, Default, Reflect)]
#[reflect(Clone, Debug, Default, PartialEq)]
pub enum FocusControl {
    /// The depth under the gaze (auto-refocus).
    #[default]
    Gaze,
    /// A fixed normalised depth `0..=1` (light fields with a depth map).
    Depth(f64),
    /// A fixed slope in Eq. 2.4 units (any light field, with or without depth).
    Slope(f64),
}

/// Refocus settings, with the thesis's defaults.
#[derive(Resource, Clone, Debug, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, Default, PartialEq)]
pub struct RefocusSettings {
    /// Number of pre-rendered slices N (thesis 3.3.2: 20). Changing it re-plans the cache.
    pub cache_size: usize,
    /// Depth tolerance eps in normalised depth (thesis 3.3.2: 0.005).
    pub tolerance: f64,
    /// Which system serves requests.
    pub mode: RefocusMode,
    /// Field of view of the viewport rendered on a miss (thesis 3.2.2: about 100 x 100 degrees).
    pub fov: FieldOfView,
    /// Radius in pixels of the neighbourhood whose median is the gaze depth (2: 5 x 5 pixels).
    pub depth_radius: usize,
    /// What sets the focus.
    pub focus: FocusControl,
    /// Synthetic aperture radius in angular steps around the centre view (`inf`, the default:
    /// every view; 0: the centre view alone, everything sharp). A smaller aperture keeps the
    /// focal plane and deepens the depth of field. Changing it re-renders the cache.
    pub aperture: f64,
    /// Saccade filter and smooth accommodation between the gaze depth and the focus (both off
    /// by default, as in the thesis).
    pub filter: FocusFilterSettings,
}

impl Default for RefocusSettings {
    fn default() -> Self {
        let p = PolicySettings::default();
        Self {
            cache_size: p.cache_size,
            tolerance: p.tolerance,
            mode: p.mode,
            fov: p.fov,
            depth_radius: p.depth_radius,
            focus: FocusControl::Gaze,
            aperture: f64::INFINITY,
            filter: FocusFilterSettings::default(),
        }
    }
}

impl RefocusSettings {
    /// The core policy's settings of these (the refocus decisions are the core's).
    pub fn policy(&self) -> PolicySettings {
        PolicySettings {
            cache_size: self.cache_size,
            tolerance: self.tolerance,
            fov: self.fov,
            depth_radius: self.depth_radius,
            mode: self.mode,
        }
    }
}

/// The focus being shown.
#[derive(Clone, Debug, PartialEq, Reflect)]
#[reflect(Clone, Debug, PartialEq)]
pub struct Focus {
    /// The requested normalised depth (`None` when focused by slope).
    pub normalized_depth: Option<f64>,
    /// The slope shown (the slice's slope on a hit).
    pub slope: f64,
    /// Distance in metres focused, when the calibration knows it.
    pub distance_m: Option<f64>,
    /// How it is served.
    pub outcome: CacheOutcome,
    /// The gaze pixel it was read at.
    pub pixel: Option<Vec2>,
    /// The rectangles rendered (empty on a hit).
    pub viewport: Vec<PixelRect>,
}

/// Running statistics of the refocus requests.
#[derive(Clone, Debug, Default, PartialEq, Reflect)]
#[reflect(Clone, Debug, Default, PartialEq)]
pub struct RefocusStats {
    /// Requests served (a new focus; an unchanged gaze depth is not a request).
    pub requests: u64,
    /// Requests served by a cached slice.
    pub hits: u64,
    /// Submission-to-completion time of recent frames' passes in milliseconds, newest last:
    /// the wall time from submitting a frame's passes until the queue reports them done (GPU
    /// work plus queueing). The GPU's own time, from timestamp queries, is the
    /// [`REFOCUS_GPU_DIAGNOSTIC`] diagnostic with Bevy's `RenderDiagnosticsPlugin`.
    pub recent_gpu_ms: VecDeque<f64>,
    /// Submission-to-completion time of the last pass in milliseconds.
    pub last_gpu_ms: Option<f64>,
    /// Passes queued for the GPU so far (slices, the centre background, misses, renders).
    pub passes_queued: u64,
    /// Passes the render world holds that wait for their pipeline or textures.
    pub passes_waiting: usize,
}

impl RefocusStats {
    /// Fraction of requests served from the cache.
    pub fn hit_rate(&self) -> f64 {
        if self.requests == 0 {
            0.0
        } else {
            self.hits as f64 / self.requests as f64
        }
    }
}

/// The refocus pass's GPU time (milliseconds, timestamp queries) in Bevy's `DiagnosticsStore`,
/// recorded with `bevy::render::diagnostic::RenderDiagnosticsPlugin`.
pub const REFOCUS_GPU_DIAGNOSTIC: &str = "render/refocus/elapsed_gpu";

/// Most recent pass times kept in [`RefocusStats::recent_gpu_ms`].
pub const RECENT_PASSES: usize = 120;

/// The refocus state of the active panorama (reflected for inspectors; its bookkeeping is
/// private and not).
#[derive(Resource, Debug, Clone, Default, Reflect)]
#[reflect(Resource, Debug, Default)]
pub struct RefocusState {
    /// The panorama the slices belong to.
    pub panorama: Option<AssetId<LightFieldPanorama>>,
    /// The cache slices (sorted by normalised depth).
    pub slices: Vec<CacheSlice>,
    /// The texture of misses and uncached renders.
    pub live: Handle<Image>,
    /// The centre background ([`lightfield::refocus::policy::centre_background`]), rendered
    /// once per panorama by the pass, under misses before any slice is ready and in the
    /// viewport-only mode.
    pub centre: Handle<Image>,
    /// The focus shown.
    pub focus: Option<Focus>,
    /// Statistics.
    pub stats: RefocusStats,
    /// The cache size and aperture the slices were planned with.
    #[reflect(ignore)]
    planned: (usize, f64),
    /// The last served request (normalised depth or slope, and mode), to skip repeats.
    #[reflect(ignore)]
    last_key: Option<(i64, RefocusMode, usize)>,
    /// Highest job id the GPU has finished.
    #[reflect(ignore)]
    last_finished: u64,
    /// Whether the compute pipeline has compiled.
    #[reflect(ignore)]
    pipeline_ready: bool,
    /// The render whose pixels are not on screen yet: its job id, focus and request key.
    #[reflect(ignore)]
    awaiting: Option<(u64, Focus, FocusKey)>,
    /// The request key of the last focus announced with [`RefocusShown`].
    #[reflect(ignore)]
    announced: Option<FocusKey>,
    /// The saccade and accommodation filter state.
    #[reflect(ignore)]
    filter: FocusFilter,
}

impl RefocusState {
    /// Whether every slice has been rendered.
    pub fn cache_ready(&self) -> bool {
        self.slices.iter().all(|s| s.state.ready)
    }

    /// Whether the refocus has shown its first result: a panorama is planned, the pipeline
    /// has compiled, every slice is rendered and the GPU has finished a pass. Unlike
    /// [`idle`](Self::idle) it stays true while a moving gaze keeps passes in flight.
    pub fn shown(&self) -> bool {
        self.panorama.is_some()
            && self.pipeline_ready
            && self.cache_ready()
            && self.last_finished > 0
    }

    /// Where the refocus stands, in words (for messages that say what a run waits for).
    pub fn progress(&self) -> String {
        format!(
            "pipeline compiled: {}; {} of {} cache slices rendered; {} of {} passes finished",
            if self.pipeline_ready { "yes" } else { "no" },
            self.slices.iter().filter(|s| s.state.ready).count(),
            self.slices.len(),
            self.last_finished.min(self.stats.passes_queued),
            self.stats.passes_queued,
        )
    }

    /// Whether the refocus is idle: a panorama is planned, the pipeline has compiled, every
    /// slice is rendered and every queued pass has finished on the GPU (see also the
    /// [`refocus_idle`] run condition).
    pub fn idle(&self) -> bool {
        self.panorama.is_some()
            && self.pipeline_ready
            && self.cache_ready()
            && self.last_finished >= self.stats.passes_queued
    }
}

/// A focus as requests compare it: the slope in millionths of a pixel per step, and the mode.
type FocusKey = (i64, RefocusMode);

/// Written once when the pixels of a new focus are on screen: at once for a cache hit (the
/// slice is shown), when the GPU has finished the pass for a render. The same focus served
/// again (a slice finished while the cache fills, and now serves it) is not a new one.
#[derive(Message, Clone, Debug, PartialEq)]
pub struct RefocusShown {
    /// The focus now shown.
    pub focus: Focus,
}

/// Run condition: the refocus is idle ([`RefocusState::idle`]).
pub fn refocus_idle(state: Res<RefocusState>) -> bool {
    state.idle()
}

/// One unit of GPU work.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct RefocusJob {
    /// Identifies the job in the feedback.
    pub id: u64,
    /// The view texture array.
    pub views: Handle<Image>,
    /// Where the result goes.
    pub target: Handle<Image>,
    /// Copied whole into `target` before the pass (a miss's background), if any.
    pub background: Option<Handle<Image>>,
    /// Slope (Eq. 2.4 units).
    pub slope: f32,
    /// View size `(W, H)` in pixels.
    pub size: UVec2,
    /// Angular grid `(U, V)`.
    pub grid: UVec2,
    /// Horizontal edge rule.
    pub edge: Edge,
    /// Synthetic aperture radius in angular steps (`inf`: every view).
    pub aperture: f32,
    /// Rectangles to refocus (the whole image for slices and the baseline).
    pub rects: Vec<PixelRect>,
    /// The slice this job renders, if it is a cache slice.
    pub slice: Option<usize>,
}

/// Jobs queued this frame, moved to the render world at extraction.
#[derive(Resource, Clone, Debug, Default, ExtractResource)]
pub(crate) struct RefocusJobs {
    /// The jobs, in order.
    pub jobs: Vec<RefocusJob>,
    /// Textures removed this frame: render-world jobs that write or read them are dropped.
    pub cancelled: Vec<AssetId<Image>>,
    next_id: u64,
}

impl RefocusJobs {
    /// Removes a texture the refocus state owned and cancels the jobs that use it.
    pub fn remove_texture(&mut self, images: &mut Assets<Image>, handle: &Handle<Image>) {
        if *handle != Handle::default() {
            self.cancelled.push(handle.id());
            images.remove(handle);
        }
    }

    /// Queues a job, giving it an id.
    pub fn push(&mut self, mut job: RefocusJob) -> u64 {
        self.next_id += 1;
        job.id = self.next_id;
        self.jobs.push(job);
        self.next_id
    }

    /// The id of the most recently queued job (0 before any).
    pub(crate) fn last_id(&self) -> u64 {
        self.next_id
    }
}

/// What the render world reports back: jobs finished on the GPU and their times.
#[derive(Resource, Clone, Default, Debug)]
pub(crate) struct RefocusFeedback(pub Arc<Mutex<FeedbackInner>>);

/// The contents of [`RefocusFeedback`].
#[derive(Default, Debug)]
pub(crate) struct FeedbackInner {
    /// `(job id, slice, GPU milliseconds)` of finished jobs not yet read by the main world.
    pub finished: Vec<(u64, Option<usize>, f64)>,
    /// Whether the compute pipeline has compiled.
    pub pipeline_ready: bool,
    /// Jobs waiting in the render world.
    pub waiting: usize,
}

fn clear_sent_jobs(mut jobs: ResMut<RefocusJobs>) {
    jobs.jobs.clear();
    jobs.cancelled.clear();
}

fn receive_feedback(
    feedback: Res<RefocusFeedback>,
    mut state: ResMut<RefocusState>,
    mut shown: MessageWriter<RefocusShown>,
) {
    let (finished, pipeline_ready, waiting) = {
        let mut f = feedback.0.lock().unwrap_or_else(|e| e.into_inner());
        (std::mem::take(&mut f.finished), f.pipeline_ready, f.waiting)
    };
    state.pipeline_ready = pipeline_ready;
    state.stats.passes_waiting = waiting;
    for (id, slice, ms) in finished {
        state.last_finished = state.last_finished.max(id);
        if let Some(i) = slice
            && let Some(s) = state.slices.get_mut(i)
        {
            s.state.ready = true;
        }
        let stats = &mut state.stats;
        stats.last_gpu_ms = Some(ms);
        stats.recent_gpu_ms.push_back(ms);
        while stats.recent_gpu_ms.len() > RECENT_PASSES {
            stats.recent_gpu_ms.pop_front();
        }
    }
    if state
        .awaiting
        .as_ref()
        .is_some_and(|(id, _, _)| state.last_finished >= *id)
        && let Some((_, focus, key)) = state.awaiting.take()
        && state.announced != Some(key)
    {
        state.announced = Some(key);
        shown.write(RefocusShown { focus });
    }
}

/// Notes the jobs queued so far in the statistics (for [`RefocusState::idle`]).
fn note_queued(jobs: Res<RefocusJobs>, mut state: ResMut<RefocusState>) {
    state.stats.passes_queued = jobs.last_id();
}

/// An `Rgba8Unorm` texture the refocus pass writes and the player samples (bilinear, wrapping
/// horizontally when the panorama does).
pub fn refocus_target(width: u32, height: u32, wraps: bool) -> Image {
    let mut image = Image::new_uninit(
        Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        TextureDimension::D2,
        TextureFormat::Rgba8Unorm,
        RenderAssetUsages::RENDER_WORLD,
    );
    image.texture_descriptor.usage = TextureUsages::STORAGE_BINDING
        | TextureUsages::TEXTURE_BINDING
        | TextureUsages::COPY_SRC
        | TextureUsages::COPY_DST;
    image.sampler = ImageSampler::Descriptor(ImageSamplerDescriptor {
        address_mode_u: if wraps {
            ImageAddressMode::Repeat
        } else {
            ImageAddressMode::ClampToEdge
        },
        address_mode_v: ImageAddressMode::ClampToEdge,
        mag_filter: ImageFilterMode::Linear,
        min_filter: ImageFilterMode::Linear,
        ..default()
    });
    image
}

/// Plans the cache of a newly loaded panorama and queues its slices.
fn prepare_cache(
    settings: Res<RefocusSettings>,
    mut displayed: ResMut<DisplayedPanorama>,
    active: Option<Res<ActivePanorama>>,
    panoramas: Res<Assets<LightFieldPanorama>>,
    mut images: ResMut<Assets<Image>>,
    mut state: ResMut<RefocusState>,
    mut jobs: ResMut<RefocusJobs>,
) {
    let Some(active) = active else { return };
    let Some(pano) = panoramas.get(&active.0) else {
        return;
    };
    let id = active.0.id();
    let fresh = state.panorama != Some(id);
    let planned = (settings.cache_size, settings.aperture);
    if !fresh && state.planned == planned {
        return;
    }
    let info = &pano.info;
    let target = || {
        refocus_target(
            info.width,
            info.height,
            info.projection.wraps_horizontally(),
        )
    };
    if fresh {
        // The previous panorama's live and centre textures go with it (slices are dropped
        // below).
        for old in [state.live.clone(), state.centre.clone()] {
            jobs.remove_texture(&mut images, &old);
        }
        let live = images.add(target());
        state.live = live.clone();
        displayed.image = live;
        displayed.mapping = Some(info.mapping());
        displayed.depth_preview = pano.depth.as_ref().map(|d| d.preview.clone());
        // A light-field panorama is one image for both eyes.
        displayed.right_eye = None;
        state.centre = images.add(target());
        jobs.push(job(
            pano,
            state.centre.clone(),
            None,
            0.0,
            CENTRE_APERTURE,
            full_rect(pano),
            None,
        ));
        state.focus = None;
        state.stats = RefocusStats::default();
    }
    for s in state.slices.drain(..) {
        jobs.remove_texture(&mut images, &s.image);
    }
    state.panorama = Some(id);
    state.planned = planned;
    state.filter.reset();
    state.last_key = None;
    state.announced = None;
    let Some(depth) = &pano.depth else {
        info!(
            "{}: no usable depth map; focused by slope (0 = the mean of the views, also under \
             gaze control) from the panel",
            info.source.display()
        );
        return;
    };
    let planned_slices = plan_slices(&depth.slopes, depth.range, settings.cache_size);
    info!(
        "{}: {} focal slices at normalised depths {:?}",
        info.source.display(),
        planned_slices.len(),
        planned_slices
            .iter()
            .map(|s| (s.normalized_depth * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>()
    );
    for (i, st) in planned_slices.into_iter().enumerate() {
        let image = images.add(target());
        jobs.push(job(
            pano,
            image.clone(),
            None,
            st.slope,
            settings.aperture,
            full_rect(pano),
            Some(i),
        ));
        state.slices.push(CacheSlice { state: st, image });
    }
}

fn full_rect(pano: &LightFieldPanorama) -> Vec<PixelRect> {
    vec![PixelRect::full(
        pano.info.width as usize,
        pano.info.height as usize,
    )]
}

fn job(
    pano: &LightFieldPanorama,
    target: Handle<Image>,
    background: Option<Handle<Image>>,
    slope: f64,
    aperture: f64,
    rects: Vec<PixelRect>,
    slice: Option<usize>,
) -> RefocusJob {
    let info = &pano.info;
    RefocusJob {
        id: 0,
        views: pano.views.clone(),
        target,
        background,
        slope: slope as f32,
        size: UVec2::new(info.width, info.height),
        grid: UVec2::new(info.grid.u as u32, info.grid.v as u32),
        edge: if info.projection.wraps_horizontally() {
            Edge::Wrap
        } else {
            Edge::Clamp
        },
        aperture: aperture as f32,
        rects,
        slice,
    }
}

/// Serves the gaze's depth: hit, miss or uncached render.
fn request_refocus(
    settings: Res<RefocusSettings>,
    time: Res<Time>,
    gaze: Res<Gaze>,
    active: Option<Res<ActivePanorama>>,
    panoramas: Res<Assets<LightFieldPanorama>>,
    mut state: ResMut<RefocusState>,
    mut jobs: ResMut<RefocusJobs>,
    mut displayed: ResMut<DisplayedPanorama>,
    mut shown: MessageWriter<RefocusShown>,
) {
    let Some(active) = active else { return };
    let Some(pano) = panoramas.get(&active.0) else {
        return;
    };
    if state.panorama != Some(active.0.id()) {
        return;
    }
    // With a filter on, the gaze's normalised depth (the app's geometry or the panorama's)
    // goes through it and is then served as a fixed depth.
    let filtered = (settings.focus == FocusControl::Gaze
        && settings.filter != FocusFilterSettings::default())
    .then(|| plan::gaze_target(&gaze, pano, settings.depth_radius))
    .flatten()
    .and_then(|(n, _)| n)
    .map(|n| {
        let t = time.elapsed_secs_f64();
        let dir = gaze.world_direction.as_dvec3();
        RefocusSettings {
            focus: FocusControl::Depth(state.filter.update(&settings.filter, t, dir, n)),
            ..settings.clone()
        }
    });
    let Some(decision) = plan_request(
        filtered.as_ref().unwrap_or(&settings),
        &gaze,
        pano,
        &state.slices,
    ) else {
        return;
    };
    // Unchanged focus: nothing to do (a new head direction alone does not re-render; the
    // viewport of the last miss already covers what the thesis's system would show). A slice
    // finishing changes what the cache can serve, so it re-opens the request.
    let ready = state.slices.iter().filter(|s| s.state.ready).count();
    let key = (
        (decision.slope() * 1.0e6).round() as i64,
        settings.mode,
        ready,
    );
    if state.last_key == Some(key) {
        return;
    }
    // Only a new focus is a request in the statistics (not a slice finishing).
    let focus_key: FocusKey = (key.0, key.1);
    let new_focus = state.last_key.is_none_or(|k| (k.0, k.1) != focus_key);
    state.last_key = Some(key);
    if new_focus {
        state.stats.requests += 1;
    }
    let info = &pano.info;
    let distance_m = |slope: f64| info.calibration.depth_for_slope(info.grid, slope);
    let focus = match decision {
        Decision::Hit { slice, n, .. } => {
            if new_focus {
                state.stats.hits += 1;
            }
            let hit = &state.slices[slice];
            let (image, slope) = (hit.image.clone(), hit.state.slope);
            displayed.image = image;
            let focus = Focus {
                normalized_depth: Some(n),
                slope,
                distance_m: distance_m(slope),
                outcome: decision.outcome(settings.mode),
                pixel: gaze.pixel,
                viewport: Vec::new(),
            };
            state.awaiting = None;
            if state.announced != Some(focus_key) {
                state.announced = Some(focus_key);
                shown.write(RefocusShown {
                    focus: focus.clone(),
                });
            }
            focus
        }
        Decision::Render {
            n,
            slope,
            background,
            viewport,
        } => {
            let rects = if viewport {
                plan::viewport_rects(info, gaze.head_rotation, settings.fov)
            } else {
                full_rect(pano)
            };
            // The background is copied whole: it also restores the previous viewport.
            let bg = match background {
                Background::None => None,
                Background::Slice(i) => Some(state.slices[i].image.clone()),
                Background::Centre => Some(state.centre.clone()),
            };
            let id = jobs.push(job(
                pano,
                state.live.clone(),
                bg,
                slope,
                settings.aperture,
                rects.clone(),
                None,
            ));
            displayed.image = state.live.clone();
            let focus = Focus {
                normalized_depth: n,
                slope,
                distance_m: distance_m(slope),
                outcome: decision.outcome(settings.mode),
                pixel: gaze.pixel,
                viewport: rects,
            };
            state.awaiting = Some((id, focus.clone(), focus_key));
            focus
        }
    };
    state.focus = Some(focus);
}

/// Commonly used types.
pub mod prelude {
    pub use crate::{
        CacheOutcome, FocusControl, RefocusMode, RefocusPlugin, RefocusSettings, RefocusShown,
        RefocusState, RefocusSystems, refocus_idle,
    };
}
