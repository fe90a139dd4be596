//! 3DoF+ view selection as Bevy systems (thesis 4.2-4.3 and Fig. 4.1: the selector picks the
//! reference views for the viewer's head pose, the synthesizer turns them into the view shown).
//!
//! [`ViewSelectionPlugin`] watches the viewer's head (the [`GazeHead`] entity, as a
//! [`HeadPose`] in the suite's one pose convention, [`lightfield::pose::Pose`], relative to
//! the rig centre at Bevy's origin). When the head has moved by more than
//! [`ViewSelectionSettings::reselect_m`] metres or turned by more than
//! [`ViewSelectionSettings::reselect_deg`] degrees since the last selection, it builds the
//! target camera ([`Selector::viewer_target`]: the rig's 360-degree `center` panorama at the
//! head position, world-aligned, so that turning the head needs nothing new; without such a
//! camera, the first source view's projection and size at the head pose), generates every source view's coverage mask (3D warp and hole filter, thesis
//! Alg. 1) and runs the chosen algorithm ([`Algorithm`], thesis Alg. 2 and the comparisons),
//! all with the core's [`Selector`]. The work runs on Bevy's [`AsyncComputeTaskPool`] and never
//! blocks a frame; a still head costs nothing. The result is the [`ViewSelection`] resource,
//! and a [`ViewSetChanged`] message when the set changes.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use lfvr_assets::{ActiveDataset, LightFieldAssetPlugin, MultiViewDataset};
//! use lfvr_select::{ViewSelection, ViewSelectionPlugin};
//!
//! fn open(mut commands: Commands, server: Res<AssetServer>) {
//!     let handle = server.load::<MultiViewDataset>("museum/cameras.json");
//!     commands.insert_resource(ActiveDataset(handle));
//! }
//! fn report(selection: Res<ViewSelection>) {
//!     if selection.is_changed() && !selection.views.is_empty() {
//!         info!("views {:?}: {:.2} % covered", selection.names, 100.0 * selection.coverage);
//!     }
//! }
//! App::new()
//!     .add_plugins((DefaultPlugins, LightFieldAssetPlugin, ViewSelectionPlugin))
//!     .add_systems(Startup, open)
//!     .add_systems(Update, report)
//!     .run();
//! ```

#![forbid(unsafe_code)]

use bevy::diagnostic::FrameCount;
use bevy::prelude::*;
use bevy::tasks::futures::check_ready;
use bevy::tasks::{AsyncComputeTaskPool, Task};
use lfvr_assets::{ActiveDataset, MultiViewDataset, ViewerEyes};
use lfvr_gaze::GazeHead;
use lightfield::mpeg::Camera;
use lightfield::pose::{Eye, Pose};
use lightfield::select::offline::OfflineTable;
use lightfield::select::{
    Algorithm, DEFAULT_VIEWS, HoleFilter, Mask, RECOMMENDED_RATIO, Selection, Selector,
};
use std::sync::Arc;
use std::time::Instant;

pub use lightfield::select::Algorithm as SelectionAlgorithm;

/// Selects the reference views for the viewer's head pose (see the crate docs).
pub struct ViewSelectionPlugin;

impl Plugin for ViewSelectionPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<ViewSelectionSettings>()
            .register_type::<ViewSelectionSettings>()
            .register_type::<HeadPose>()
            .register_type::<ViewSelection>()
            .init_resource::<HeadPose>()
            .init_resource::<ViewSelection>()
            .init_resource::<ViewSelectionState>()
            .add_message::<ViewSetChanged>()
            .add_systems(
                Update,
                (
                    track_head,
                    prepare_selector,
                    request_selection,
                    collect_selection,
                )
                    .chain()
                    .in_set(ViewSelectionSystems),
            );
    }

    fn finish(&self, app: &mut App) {
        lfvr_assets::expect_plugins(
            "ViewSelectionPlugin (lfvr_select)",
            &[(
                "LightFieldAssetPlugin (lfvr_assets)",
                app.is_plugin_added::<lfvr_assets::LightFieldAssetPlugin>(),
            )],
        );
    }
}

/// The systems of [`ViewSelectionPlugin`] (order other systems against it).
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ViewSelectionSystems;

/// Settings of the view selection.
#[derive(Resource, Clone, Debug, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, Default, PartialEq)]
pub struct ViewSelectionSettings {
    /// The algorithm (default: greedy with the thesis's temporal coherence).
    pub algorithm: Algorithm,
    /// Views per set, `k` (default 4).
    pub k: usize,
    /// Mask down-sampling ratio `d`, one of [`lightfield::select::MASK_RATIOS`] (default 8).
    pub d: usize,
    /// The masks' hole filter (thesis Alg. 1; kernel and threshold).
    pub hole_filter: HoleFilter,
    /// Re-select when the head has moved this far, metres (default 0.01).
    pub reselect_m: f64,
    /// Re-select when the head has turned this far, degrees (default 2; only for targets that
    /// turn with the head, see [`Selector::viewer_target`]).
    pub reselect_deg: f64,
    /// Keep every mask of the last selection in [`ViewSelection::masks`] (for previews).
    pub keep_masks: bool,
    /// An offline table (thesis 4.3.2, `lfvr offline build`): when set, the set is the table's
    /// for the grid viewpoint nearest to the head (`algorithm` is used only where the table has
    /// no set); its coverage is measured on the live masks.
    #[reflect(ignore, clone)]
    pub offline: Option<Arc<OfflineTable>>,
    /// Selection runs (off: the last set stays).
    pub enabled: bool,
    /// Stereo: the eyes are this far apart, metres ([`lightfield::pose::DEFAULT_IPD_M`] is a
    /// good value), where the headset does not say how far ([`ViewerEyes`]: in a headset the
    /// runtime's own eye distance is used instead). Each selection then also gives both
    /// eyes' target cameras ([`ViewSelection::eyes`], for a view per eye), and an eye that
    /// moves `reselect_m` (a turn of the head moves them) selects again. `None` (the default):
    /// one view at the head.
    pub stereo_ipd_m: Option<f64>,
}

impl Default for ViewSelectionSettings {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::COHERENT,
            k: DEFAULT_VIEWS,
            d: RECOMMENDED_RATIO,
            hole_filter: HoleFilter::default(),
            reselect_m: 0.01,
            reselect_deg: 2.0,
            keep_masks: true,
            offline: None,
            enabled: true,
            stereo_ipd_m: None,
        }
    }
}

/// The viewer's head in the rig's frame: the [`GazeHead`] entity's transform as a [`Pose`]
/// (Bevy's origin is the rig centre, `BoundingBox_center`). Written every frame when a head
/// exists; an app without one may write it itself.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, Default, PartialEq)]
pub struct HeadPose(pub Pose);

/// The last view selection that arrived (reflected for inspectors, but for its cameras and
/// masks).
#[derive(Resource, Clone, Debug, Default, Reflect)]
#[reflect(Resource, Debug, Default)]
pub struct ViewSelection {
    /// Counts arrivals (0: none yet); consumers redo their work when it changes.
    pub generation: u64,
    /// The dataset selected from.
    pub dataset: Option<AssetId<MultiViewDataset>>,
    /// The head pose selected for.
    pub pose: Pose,
    /// The target camera at that pose.
    #[reflect(ignore)]
    pub target: Option<Camera>,
    /// With [`ViewSelectionSettings::stereo_ipd_m`]: the left and right eyes' target cameras
    /// (the target's projection at each eye's position, [`Pose::eye`]). The views are selected
    /// for `target`, at the head's centre, between the eyes.
    #[reflect(ignore)]
    pub eyes: Option<[Camera; 2]>,
    /// The chosen views: indices into the dataset's views, in the order chosen.
    pub views: Vec<usize>,
    /// Their camera names.
    pub names: Vec<String>,
    /// The fraction of the target's (down-sampled) pixels their masks cover, `0..=1`.
    pub coverage: f64,
    /// Whether the temporal coherence kept the previous set.
    pub kept_previous: bool,
    /// Time to generate the masks, milliseconds.
    pub masks_ms: f64,
    /// Time to select from them, milliseconds.
    pub select_ms: f64,
    /// Frames from the request to the arrival (0: the same frame).
    pub latency_frames: u32,
    /// Whether the head is inside the captured volume ([`Selector::inside_volume`], 5 cm
    /// margin); outside, parts of the view were seen by no camera from nearby.
    pub inside_volume: bool,
    /// Every source view's mask of the target (with [`ViewSelectionSettings::keep_masks`]).
    #[reflect(ignore)]
    pub masks: Option<Arc<[Mask]>>,
}

/// Written when the selected set changes (not when the same set is chosen again).
#[derive(Message, Clone, Debug, PartialEq)]
pub struct ViewSetChanged {
    /// The set before (empty for the first).
    pub previous: Vec<usize>,
    /// The new set.
    pub views: Vec<usize>,
}

/// What the selection has settled on: the selection depends on these.
#[derive(Clone, Debug, PartialEq)]
struct Request {
    dataset: AssetId<MultiViewDataset>,
    pose: Pose,
    algorithm: Algorithm,
    k: usize,
    d: usize,
    hole_filter: HoleFilter,
    /// The offline table's address (tables compare by identity: a new table selects again).
    offline: Option<usize>,
    stereo_ipd_m: Option<f64>,
}

struct Selected {
    request: Request,
    names: Vec<String>,
    target: Camera,
    eyes: Option<[Camera; 2]>,
    selection: Selection,
    masks: Arc<[Mask]>,
    masks_ms: f64,
    select_ms: f64,
    inside: bool,
}

/// The plugin's work in flight and the selector it holds.
#[derive(Resource, Default)]
pub struct ViewSelectionState {
    /// The selector of the active dataset at its `d` and hole filter.
    selector: Option<(AssetId<MultiViewDataset>, usize, HoleFilter, Arc<Selector>)>,
    building: Option<BuildTask>,
    selecting: Option<(Task<Selected>, u32)>,
    last: Option<Request>,
    refused: Option<(AssetId<MultiViewDataset>, usize, HoleFilter)>,
    /// The last error (a dataset the selector cannot use), shown by the panel.
    pub error: Option<String>,
}

type BuildTask = (
    AssetId<MultiViewDataset>,
    usize,
    HoleFilter,
    Task<lightfield::Result<Selector>>,
);

impl ViewSelectionState {
    /// Whether nothing is in flight and a selection has been made. Run after
    /// [`ViewSelectionSystems`] in the same frame as a head move, this means the selection for
    /// that pose has arrived (or the move was within the thresholds); scripted runs and
    /// experiments wait for it. [`ViewSelectionState::error`] says why it may never become
    /// true (a dataset the selector refused).
    pub fn idle(&self) -> bool {
        self.building.is_none() && self.selecting.is_none() && self.last.is_some()
    }

    /// The selector in use, once built.
    pub fn selector(&self) -> Option<&Arc<Selector>> {
        self.selector.as_ref().map(|s| &s.3)
    }
}

/// The offline table's set for the grid viewpoint nearest to `pose`, as indices into the
/// selector's views; `None` where the table has no set there or names a view the dataset
/// lacks (the live algorithm then selects).
pub fn table_set(table: &OfflineTable, selector: &Selector, pose: &Pose) -> Option<Vec<usize>> {
    let p = pose.position;
    let set = table.lookup([p.x, p.y, pose.yaw_deg, pose.pitch_deg])?;
    set.iter()
        .map(|&i| {
            let name = table.views.get(i)?;
            selector.sources().iter().position(|c| &c.name == name)
        })
        .collect()
}

/// The eye distance stereo is synthesized with (`None`: one view at the head): the headset's
/// own ([`ViewerEyes`]) where it reports one, else the settings'
/// [`ViewSelectionSettings::stereo_ipd_m`]; stereo is on only when the settings ask for it.
pub fn stereo_ipd_m(settings: &ViewSelectionSettings, eyes: Option<&ViewerEyes>) -> Option<f64> {
    settings
        .stereo_ipd_m
        .map(|ipd| eyes.and_then(|e| e.ipd_m).unwrap_or(ipd))
}

/// Whether `pose` is far enough from `last` to select again; turning counts only when
/// `rotation_matters` (a target that is not a full sphere turns with the head), and in stereo
/// ([`ViewSelectionSettings::stereo_ipd_m`]) through the eyes: either moving `reselect_m`
/// selects again.
pub fn moved(
    settings: &ViewSelectionSettings,
    last: &Pose,
    pose: &Pose,
    rotation_matters: bool,
) -> bool {
    moved_eyes(
        settings,
        settings.stereo_ipd_m,
        last,
        pose,
        rotation_matters,
    )
}

/// [`moved`] with the eyes `ipd_m` apart (the eye distance the last selection was made with).
fn moved_eyes(
    settings: &ViewSelectionSettings,
    ipd_m: Option<f64>,
    last: &Pose,
    pose: &Pose,
    rotation_matters: bool,
) -> bool {
    let dist = (pose.position - last.position).length();
    let angle = last
        .head_rotation()
        .angle_between(pose.head_rotation())
        .to_degrees();
    let eyes = ipd_m.is_some_and(|ipd| {
        [Eye::Left, Eye::Right].into_iter().any(|e| {
            (pose.eye(e, ipd).position - last.eye(e, ipd).position).length() > settings.reselect_m
        })
    });
    dist > settings.reselect_m || eyes || (rotation_matters && angle > settings.reselect_deg)
}

fn track_head(heads: Query<&GlobalTransform, With<GazeHead>>, mut head: ResMut<HeadPose>) {
    if let Some(t) = heads.iter().next() {
        let (_, rotation, translation) = t.to_scale_rotation_translation();
        let pose = Pose::from_bevy(translation.as_dvec3(), rotation.as_dquat());
        if head.0 != pose {
            head.0 = pose;
        }
    }
}

/// Builds the point clouds of the active dataset (on the task pool) when it or `d` changes.
fn prepare_selector(
    settings: Res<ViewSelectionSettings>,
    active: Option<Res<ActiveDataset>>,
    datasets: Res<Assets<MultiViewDataset>>,
    mut state: ResMut<ViewSelectionState>,
) {
    if let Some((id, d, filter, task)) = state.building.as_mut()
        && let Some(result) = check_ready(task)
    {
        let (id, d, filter) = (*id, *d, *filter);
        state.building = None;
        match result {
            Ok(mut selector) => {
                selector.hole_filter = filter;
                info!(
                    "view selection: {} source views, masks down-sampled by {d}",
                    selector.sources().len()
                );
                state.selector = Some((id, d, filter, Arc::new(selector)));
                state.error = None;
            }
            Err(e) => {
                error!("view selection: {e}");
                state.error = Some(e.to_string());
                state.refused = Some((id, d, filter));
            }
        }
    }
    let Some(active) = active else { return };
    let Some(ds) = datasets.get(&active.0) else {
        return;
    };
    let want = (active.0.id(), settings.d, settings.hole_filter);
    let have = state.selector.as_ref().map(|s| (s.0, s.1, s.2));
    let building = state.building.as_ref().map(|b| (b.0, b.1, b.2));
    if have == Some(want) || building == Some(want) || state.refused == Some(want) {
        // Ready, on its way, or refused (until the dataset or the settings change).
        return;
    }
    let (views, file, dir, d) = (
        ds.views.clone(),
        ds.cameras.clone(),
        ds.dir.clone(),
        settings.d,
    );
    let task = AsyncComputeTaskPool::get()
        .spawn(async move { Selector::from_views(&file, &views, d, &dir) });
    state.building = Some((want.0, want.1, want.2, task));
}

/// Starts a selection when the head has moved or the settings changed.
fn request_selection(
    settings: Res<ViewSelectionSettings>,
    head: Res<HeadPose>,
    viewer: Option<Res<ViewerEyes>>,
    selection: Res<ViewSelection>,
    frame: Option<Res<FrameCount>>,
    mut state: ResMut<ViewSelectionState>,
) {
    if !settings.enabled || state.selecting.is_some() {
        return;
    }
    let Some((id, d, filter, selector)) = state.selector.clone() else {
        return;
    };
    if (d, filter) != (settings.d, settings.hole_filter) {
        return; // A selector for the new settings is being built.
    }
    let request = Request {
        dataset: id,
        pose: head.0,
        algorithm: settings.algorithm,
        k: settings.k,
        d,
        hole_filter: filter,
        offline: settings.offline.as_ref().map(|t| Arc::as_ptr(t) as usize),
        stereo_ipd_m: stereo_ipd_m(&settings, viewer.as_deref()),
    };
    if let Some(last) = &state.last {
        let same_settings = Request {
            pose: last.pose,
            ..request.clone()
        } == *last;
        let turns = !selector.panorama_camera().is_full_sphere();
        let ipd = request.stereo_ipd_m;
        if same_settings && !moved_eyes(&settings, ipd, &last.pose, &head.0, turns) {
            return;
        }
    }
    let previous = selection.views.clone();
    let keep_masks = settings.keep_masks;
    let offline = settings.offline.clone();
    let r = request.clone();
    let task = AsyncComputeTaskPool::get().spawn(async move {
        let target = selector.viewer_target(&r.pose);
        let eyes = r.stereo_ipd_m.map(|ipd| {
            [Eye::Left, Eye::Right].map(|e| selector.viewer_target(&r.pose.eye(e, ipd)))
        });
        let t = Instant::now();
        let masks: Arc<[Mask]> = selector.masks(&target).into();
        let masks_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let prev = (!previous.is_empty()).then_some(previous.as_slice());
        let from_table = offline
            .as_ref()
            .and_then(|t| table_set(t, &selector, &r.pose));
        let selection = match from_table {
            Some(views) => Selection::measure(&masks, views, t),
            None => selector.select(r.algorithm, r.k, &target, &masks, prev),
        };
        let select_ms = t.elapsed().as_secs_f64() * 1e3;
        let inside = selector.inside_volume(&r.pose, 0.05);
        let names = selection
            .views
            .iter()
            .map(|&i| selector.sources()[i].name.clone())
            .collect();
        Selected {
            request: r,
            names,
            target,
            eyes,
            selection,
            masks: if keep_masks { masks } else { Arc::from([]) },
            masks_ms,
            select_ms,
            inside,
        }
    });
    let now = frame.map_or(0, |f| f.0);
    state.selecting = Some((task, now));
    state.last = Some(request);
}

/// Publishes a finished selection.
fn collect_selection(
    frame: Option<Res<FrameCount>>,
    settings: Res<ViewSelectionSettings>,
    mut state: ResMut<ViewSelectionState>,
    mut selection: ResMut<ViewSelection>,
    mut changed: MessageWriter<ViewSetChanged>,
) {
    let Some((task, started)) = state.selecting.as_mut() else {
        return;
    };
    let started = *started;
    let Some(done) = check_ready(task) else {
        return;
    };
    state.selecting = None;
    let names = done.names;
    if selection.inside_volume != done.inside || selection.generation == 0 {
        if done.inside {
            info!("the head is inside the captured volume");
        } else {
            warn!(
                "the head at {:?} m is outside the captured volume: parts of the view were seen by no camera from nearby",
                done.request.pose.position.to_array()
            );
        }
    }
    let previous = std::mem::take(&mut selection.views);
    if previous != done.selection.views {
        changed.write(ViewSetChanged {
            previous,
            views: done.selection.views.clone(),
        });
    }
    let now = frame.map_or(0, |f| f.0);
    *selection = ViewSelection {
        generation: selection.generation + 1,
        dataset: Some(done.request.dataset),
        pose: done.request.pose,
        target: Some(done.target),
        eyes: done.eyes,
        views: done.selection.views,
        names,
        coverage: done.selection.coverage,
        kept_previous: done.selection.kept_previous,
        masks_ms: done.masks_ms,
        select_ms: done.select_ms,
        latency_frames: now.wrapping_sub(started),
        inside_volume: done.inside,
        masks: settings.keep_masks.then_some(done.masks),
    };
}

/// Commonly used types.
pub mod prelude {
    pub use crate::{
        HeadPose, SelectionAlgorithm, ViewSelection, ViewSelectionPlugin, ViewSelectionSettings,
        ViewSelectionSystems, ViewSetChanged,
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_past_a_threshold_selects_again() {
        let s = ViewSelectionSettings::default();
        let a = Pose::default();
        let near = Pose::from_array([0.005, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert!(!moved(&s, &a, &near, true));
        let far = Pose::from_array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert!(moved(&s, &a, &far, true) && moved(&s, &a, &far, false));
        let turned = Pose::from_array([0.0, 0.0, 0.0, 0.0, 3.0, 0.0]);
        assert!(moved(&s, &a, &turned, true));
        assert!(
            !moved(&s, &a, &turned, false),
            "a world-aligned panorama ignores turns"
        );
        // In stereo a turn moves the eyes: 6.3 cm apart, a turn of 18.3 degrees moves each 1 cm.
        let stereo = ViewSelectionSettings {
            stereo_ipd_m: Some(0.063),
            ..s.clone()
        };
        let yaw = |deg: f64| Pose::from_array([0.0, 0.0, 0.0, deg, 0.0, 0.0]);
        assert!(!moved(&stereo, &a, &yaw(18.0), false));
        assert!(moved(&stereo, &a, &yaw(18.5), false));
        assert!(!moved(&s, &a, &yaw(18.5), false));
    }

    /// Stereo uses the headset's eye distance where there is one, the setting's elsewhere,
    /// and stays off without the setting.
    #[test]
    fn stereo_takes_the_headsets_eye_distance() {
        let settings = ViewSelectionSettings {
            stereo_ipd_m: Some(0.063),
            ..default()
        };
        let headset = ViewerEyes {
            ipd_m: Some(0.0642),
        };
        assert_eq!(stereo_ipd_m(&settings, Some(&headset)), Some(0.0642));
        assert_eq!(
            stereo_ipd_m(&settings, Some(&ViewerEyes::default())),
            Some(0.063)
        );
        assert_eq!(stereo_ipd_m(&settings, None), Some(0.063));
        let mono = ViewSelectionSettings::default();
        assert_eq!(
            stereo_ipd_m(&mono, Some(&headset)),
            None,
            "stereo stays opt-in"
        );
    }
}
