//! Experiments as ECS systems: a pose trace replayed through the live 3DoF+ pipeline (view
//! selection and synthesis, [`lfvr_select`] and [`lfvr_synth`]), one CSV row per trace row.
//!
//! [`PoseTraceExperimentPlugin`] runs a [`PoseTraceExperiment`] in **lockstep**: it puts the
//! head at a row's pose (as [`HeadPose`], and the [`GazeHead`] entity's transform if there is
//! one, under a parent too: its local transform is what puts it at the pose in the world; no
//! head entity or window is needed), waits until
//! the pipeline has settled on it (the selection and the synthesis for that pose have arrived,
//! or the head moved less than the re-selection thresholds and the last set stays, exactly as
//! a viewer would see it), records an [`ExperimentRow`] and goes on with the next row. With
//! [`PoseTraceExperiment::ground_truth`] each row also renders the true view at the pose with
//! the ground-truth renderer (the dataset's `render.json` names the scene) and scores the
//! synthesized view against it (PSNR and SSIM over RGB, as `lfvr reproduce selection`). At
//! the end the rows are written to CSV (whole or not at all) and, if asked, the app exits.
//!
//! [`GazeExperimentPlugin`] does the same for auto-refocus: gaze pixels looked at one after
//! another through the live refocus plugin, a row per pixel (hit, miss, slope, pixels
//! rendered, frames).
//!
//! An experiment of your own is a system that reads the same resources; see the README.

use bevy::prelude::*;
use lfvr_assets::{ActiveDataset, MultiViewDataset};
use lfvr_gaze::{GazeHead, GazeSettings, GazeSource};
use lfvr_refocus::{CacheOutcome, RefocusShown, RefocusState};
use lfvr_select::{HeadPose, ViewSelection, ViewSelectionState, ViewSelectionSystems};
use lfvr_synth::{ViewSynthesis, ViewSynthesisState, three_dof_idle};
use lightfield::pose::Pose;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Runs a [`PoseTraceExperiment`] (insert the resource to start one).
pub struct PoseTraceExperimentPlugin;

impl Plugin for PoseTraceExperimentPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<ExperimentLog>()
            .add_systems(Update, run_experiment.before(ViewSelectionSystems));
    }
}

/// A pose trace to replay and what to do with the rows.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct PoseTraceExperiment {
    /// The head poses, one per row (offsets from the rig centre, MPEG conventions).
    pub poses: Vec<Pose>,
    /// Render the true view of each row and score the synthesized one against it (needs the
    /// dataset's `render.json`; costs one ray-traced view per row, on the main thread).
    pub ground_truth: bool,
    /// Where to write the rows as CSV when done (`None`: keep them in [`ExperimentLog`] only).
    pub output: Option<PathBuf>,
    /// Exit the app when done (with a failure code if the CSV cannot be written).
    pub exit_when_done: bool,
}

/// One row of an experiment: what the pipeline showed at a trace row's pose.
#[derive(Clone, Debug, PartialEq)]
pub struct ExperimentRow {
    /// The trace row.
    pub row: usize,
    /// Its head pose.
    pub pose: Pose,
    /// The pose the shown selection was made for (the row's, or an earlier one within the
    /// re-selection thresholds).
    pub selected_at: Pose,
    /// The selected views' names, in the order chosen.
    pub views: Vec<String>,
    /// Coverage of the selection's masks, `0..=1`.
    pub coverage: f64,
    /// Whether temporal coherence kept the previous set.
    pub kept_previous: bool,
    /// Coverage of the synthesized view before inpainting, `0..=1`.
    pub synth_coverage: f64,
    /// Mask generation time, milliseconds.
    pub masks_ms: f64,
    /// Selection time, milliseconds.
    pub select_ms: f64,
    /// Synthesis time, milliseconds.
    pub synth_ms: f64,
    /// Frames from the selection request to its arrival.
    pub selection_frames: u32,
    /// Frames from the selection's arrival to the synthesized view's.
    pub synthesis_frames: u32,
    /// Wall time from putting the head at the row's pose to the pipeline settled on it (the
    /// selection and synthesis on display), milliseconds.
    pub latency_ms: f64,
    /// Whether the head was inside the captured volume.
    pub inside_volume: bool,
    /// PSNR (dB, RGB) of the synthesized view against the true view, with `ground_truth`.
    pub psnr_db: Option<f64>,
    /// SSIM against the true view, with `ground_truth`.
    pub ssim: Option<f64>,
    /// With depth of field on: the focus depth shown, metres (the synthesized depth under the
    /// gaze).
    pub focus_m: Option<f64>,
}

/// The rows recorded so far.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct ExperimentLog {
    /// One per trace row done.
    pub rows: Vec<ExperimentRow>,
    /// Whether every row is done (and the CSV written, if asked).
    pub done: bool,
    /// The next row to put the head at.
    next: usize,
    /// When the head was put at the current row's pose.
    put_at: Option<std::time::Instant>,
}

/// The CSV header of [`rows_csv`].
pub const CSV_HEADER: &str = "row,x,y,z,yaw,pitch,roll,views,coverage,kept_previous,synth_coverage,masks_ms,select_ms,synth_ms,selection_frames,synthesis_frames,latency_ms,inside_volume,psnr_db,ssim,focus_m";

/// The rows as CSV text with [`CSV_HEADER`]; views are separated by spaces, missing scores
/// are empty.
pub fn rows_csv(rows: &[ExperimentRow]) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
    for r in rows {
        let [x, y, z, yaw, pitch, roll] = r.pose.to_array();
        let _ = writeln!(
            s,
            "{},{x},{y},{z},{yaw},{pitch},{roll},{},{:.6},{},{:.6},{:.3},{:.3},{:.3},{},{},{:.3},{},{},{},{}",
            r.row,
            r.views.join(" "),
            r.coverage,
            r.kept_previous,
            r.synth_coverage,
            r.masks_ms,
            r.select_ms,
            r.synth_ms,
            r.selection_frames,
            r.synthesis_frames,
            r.latency_ms,
            r.inside_volume,
            opt(r.psnr_db),
            opt(r.ssim),
            opt(r.focus_m),
        );
    }
    s
}

/// The scores of a synthesized view against the true view at its target camera.
fn score(
    ds: &MultiViewDataset,
    synthesis: &ViewSynthesis,
) -> Result<(f64, f64), lightfield::LfError> {
    use lightfield::mvd::{MvdDataset, render_view, scene_origin};
    let (Some(target), Some(out)) = (&synthesis.target, &synthesis.result) else {
        return Err(lightfield::LfError::Invalid(
            "nothing synthesized yet".into(),
        ));
    };
    let record = MvdDataset::open(&ds.dir)?.render_record()?.ok_or_else(|| {
        lightfield::LfError::Invalid(format!(
            "{}: no {} to render the true views from",
            ds.dir.display(),
            lightfield::mvd::RENDER_FILE
        ))
    })?;
    let opts = lightfield::render::RenderOptions {
        samples_per_axis: record.samples_per_axis,
        ..Default::default()
    };
    let (truth, _) = render_view(&record.scene, target, scene_origin(&ds.cameras), &opts);
    Ok((
        lightfield::metrics::psnr_rgb(&out.color, &truth, None)?,
        lightfield::metrics::ssim(&out.color, &truth, None)?,
    ))
}

/// Whether two poses agree to a micrometre and a microradian (a round trip through a Bevy
/// transform).
fn same_pose(a: &Pose, b: &Pose) -> bool {
    (a.position - b.position).length() < 1e-6
        && a.head_rotation().angle_between(b.head_rotation()) < 1e-6
}

/// A head entity as the experiment moves it: its transform, its parent, and the desktop
/// camera's mouse-look angles where it is the player's camera.
type HeadItem = (
    &'static mut Transform,
    Option<&'static ChildOf>,
    Option<&'static mut lfvr_player::PlayerCamera>,
);

#[allow(clippy::too_many_arguments)]
fn run_experiment(
    experiment: Option<Res<PoseTraceExperiment>>,
    mut log: ResMut<ExperimentLog>,
    mut head: ResMut<HeadPose>,
    selection: Res<ViewSelection>,
    selection_state: Res<ViewSelectionState>,
    synthesis: Res<ViewSynthesis>,
    synthesis_state: Res<ViewSynthesisState>,
    active: Option<Res<ActiveDataset>>,
    datasets: Res<Assets<MultiViewDataset>>,
    mut heads: Query<HeadItem, With<GazeHead>>,
    parents: Query<&GlobalTransform>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(exp) = experiment else { return };
    if log.done || exp.poses.is_empty() {
        return;
    }
    // A dataset the selector refused: the experiment cannot go on.
    if let Some(e) = &selection_state.error
        && selection_state.selector().is_none()
    {
        error!("experiment stopped: {e}");
        log.done = true;
        if exp.exit_when_done {
            exit.write(AppExit::error());
        }
        return;
    }
    let Some(ds) = active.as_ref().and_then(|a| datasets.get(&a.0)) else {
        return;
    };
    let mut put_head = |pose: &Pose, head: &mut HeadPose| {
        head.0 = *pose;
        let (t, r) = pose.to_bevy();
        let world = Transform::from_translation(t.as_vec3()).with_rotation(r.as_quat());
        for (mut h, parent, cam) in &mut heads {
            // A head under a parent (a rig, an XR tracking root) gets the local transform that
            // puts it at the pose in the world, as the parent stood at the last propagation (a
            // parent that moves meanwhile moves the head a frame later; the row then waits).
            *h = match parent.and_then(|p| parents.get(p.parent()).ok()) {
                Some(p) => GlobalTransform::from(world).reparented_to(p),
                None => world,
            };
            // The desktop camera's mouse-look goes on from the pose, not from its own angles.
            if let Some(mut cam) = cam {
                cam.yaw_deg = pose.yaw_deg as f32;
                cam.pitch_deg = pose.pitch_deg.clamp(-89.0, 89.0) as f32;
            }
        }
    };
    if log.next == 0 {
        put_head(&exp.poses[0], &mut head);
        log.next = 1;
        log.put_at = Some(std::time::Instant::now());
        return;
    }
    let row = log.next - 1;
    // A head entity's transform reaches `HeadPose` a frame later: wait for it.
    if !same_pose(&head.0, &exp.poses[row])
        || !three_dof_idle(&selection, &selection_state, &synthesis, &synthesis_state)
    {
        return;
    }
    let latency_ms = log.put_at.map_or(0.0, |t| t.elapsed().as_secs_f64() * 1e3);
    let (psnr_db, ssim) = if exp.ground_truth {
        match score(ds, &synthesis) {
            Ok((p, s)) => (Some(p), Some(s)),
            Err(e) => {
                error!("experiment row {row}: no ground-truth score: {e}");
                (None, None)
            }
        }
    } else {
        (None, None)
    };
    log.rows.push(ExperimentRow {
        row,
        pose: exp.poses[row],
        selected_at: selection.pose,
        views: selection.names.clone(),
        coverage: selection.coverage,
        kept_previous: selection.kept_previous,
        synth_coverage: synthesis.coverage,
        masks_ms: selection.masks_ms,
        select_ms: selection.select_ms,
        synth_ms: synthesis.synth_ms,
        selection_frames: selection.latency_frames,
        synthesis_frames: synthesis.latency_frames,
        latency_ms,
        inside_volume: selection.inside_volume,
        psnr_db,
        ssim,
        focus_m: synthesis.focus.map(|f| f.0),
    });
    if log.next < exp.poses.len() {
        put_head(&exp.poses[log.next], &mut head);
        log.next += 1;
        log.put_at = Some(std::time::Instant::now());
        return;
    }
    log.done = true;
    info!("experiment done: {} rows", log.rows.len());
    let mut failed = false;
    if let Some(path) = &exp.output {
        match lightfield::atomic::write_file(path, rows_csv(&log.rows).as_bytes()) {
            Ok(()) => info!("wrote {}", path.display()),
            Err(e) => {
                error!("cannot write the experiment's rows: {e}");
                failed = true;
            }
        }
    }
    if exp.exit_when_done {
        exit.write(if failed {
            AppExit::error()
        } else {
            AppExit::Success
        });
    }
}

/// A gaze experiment: panorama pixels looked at one after another through the live refocus
/// plugin ([`lfvr_refocus`]), as `lfvr reproduce refocus` requests them of the CPU engine.
///
/// [`GazeExperimentPlugin`] waits until the [`ActivePanorama`](lfvr_assets::ActivePanorama)'s
/// focal cache is rendered, then for each pixel turns the head (the [`GazeHead`] entity,
/// spawned if there is none) towards it and fixes the gaze on it ([`GazeSource::Fixed`]),
/// waits for the refocus to show the new focus (a hit at once, a render when the GPU has
/// finished it) and records a [`GazeRow`]. A pixel whose focus is the one already shown (the
/// same cached slice, or the same slope) is no new request for the plugin, which keeps showing
/// it: its row repeats the shown focus's outcome and is marked as a repeat, so the rows count
/// as `lfvr reproduce refocus` counts requests.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct GazeExperiment {
    /// Pixels `(x, y)` of the panorama, one per row (their centres are looked at).
    pub pixels: Vec<(usize, usize)>,
    /// Where to write the rows as CSV when done.
    pub output: Option<PathBuf>,
    /// Exit the app when done.
    pub exit_when_done: bool,
}

/// One row of a gaze experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct GazeRow {
    /// The row.
    pub row: usize,
    /// The pixel looked at.
    pub pixel: (usize, usize),
    /// How the refocus served it (for a repeat, how the focus shown was served).
    pub outcome: CacheOutcome,
    /// Whether its focus was the one already shown (no new request for the plugin).
    pub repeat: bool,
    /// The slope shown after it (Eq. 2.4 units).
    pub slope: f64,
    /// The requested normalised depth (`None` for a repeat).
    pub normalized_depth: Option<f64>,
    /// Pixels rendered for it (0 on a hit).
    pub rendered_px: usize,
    /// Frames from fixing the gaze to the focus on screen.
    pub frames: u32,
}

/// The rows of a gaze experiment so far.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct GazeLog {
    /// One per pixel done.
    pub rows: Vec<GazeRow>,
    /// Whether every row is done (and written, if asked).
    pub done: bool,
    next: usize,
    waited: u32,
    shown: Option<lfvr_refocus::Focus>,
}

impl GazeLog {
    /// The share of rows served by a cached slice (repeats of a shown slice included, as the
    /// CPU engine counts them).
    pub fn hit_rate(&self) -> f64 {
        let hits = self
            .rows
            .iter()
            .filter(|r| matches!(r.outcome, CacheOutcome::Hit { .. }))
            .count();
        hits as f64 / self.rows.len().max(1) as f64
    }
}

/// The CSV header of [`gaze_rows_csv`].
pub const GAZE_CSV_HEADER: &str =
    "row,x,y,outcome,repeat,slope,normalized_depth,rendered_px,frames";

/// The rows as CSV text with [`GAZE_CSV_HEADER`] (`outcome` is `hit`, `miss` or `uncached`).
pub fn gaze_rows_csv(rows: &[GazeRow]) -> String {
    let mut s = String::from(GAZE_CSV_HEADER);
    s.push('\n');
    for r in rows {
        let outcome = match r.outcome {
            CacheOutcome::Hit { .. } => "hit",
            CacheOutcome::Miss => "miss",
            CacheOutcome::Uncached => "uncached",
        };
        let _ = writeln!(
            s,
            "{},{},{},{outcome},{},{:.6},{},{},{}",
            r.row,
            r.pixel.0,
            r.pixel.1,
            r.repeat,
            r.slope,
            r.normalized_depth
                .map_or(String::new(), |n| format!("{n:.6}")),
            r.rendered_px,
            r.frames
        );
    }
    s
}

/// Runs a [`GazeExperiment`] (insert the resource to start one).
pub struct GazeExperimentPlugin;

impl Plugin for GazeExperimentPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<GazeLog>().add_systems(
            Update,
            run_gaze_experiment.before(lfvr_gaze::GazeSystems::Sample),
        );
    }
}

/// Frames a row waits for a focus before it counts as a repeat (no request).
const REPEAT_FRAMES: u32 = 8;

#[allow(clippy::too_many_arguments)]
fn run_gaze_experiment(
    mut commands: Commands,
    experiment: Option<Res<GazeExperiment>>,
    mut log: ResMut<GazeLog>,
    mut gaze: ResMut<GazeSettings>,
    state: Res<RefocusState>,
    active: Option<Res<lfvr_assets::ActivePanorama>>,
    panoramas: Res<Assets<lfvr_assets::LightFieldPanorama>>,
    mut shown: MessageReader<RefocusShown>,
    mut heads: Query<&mut Transform, With<GazeHead>>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(exp) = experiment else { return };
    let Some(pano) = active.as_ref().and_then(|a| panoramas.get(&a.0)) else {
        return;
    };
    if log.done || exp.pixels.is_empty() || !state.cache_ready() || !state.idle() && log.next == 0 {
        shown.clear();
        return;
    }
    let (w, h) = (pano.info.width as f64, pano.info.height as f64);
    let centre = |(x, y): (usize, usize)| Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
    let look = |row: usize,
                gaze: &mut GazeSettings,
                heads: &mut Query<&mut Transform, With<GazeHead>>,
                commands: &mut Commands| {
        let p = centre(exp.pixels[row]);
        gaze.source = GazeSource::Fixed(Vec2::new(p.x / w as f32, p.y / h as f32));
        let rot = pano
            .info
            .display_projection()
            .head_towards(p.as_dvec2())
            .as_quat();
        if heads.is_empty() {
            commands.spawn((GazeHead, Transform::from_rotation(rot)));
        }
        for mut t in heads.iter_mut() {
            t.rotation = rot;
        }
    };
    if log.next == 0 {
        look(0, &mut gaze, &mut heads, &mut commands);
        log.next = 1;
        log.waited = 0;
        log.shown = None;
        shown.clear();
        return;
    }
    let row = log.next - 1;
    let want = centre(exp.pixels[row]);
    for m in shown.read() {
        if m.focus.pixel.is_some_and(|p| (p - want).length() < 1e-3) {
            log.shown = Some(m.focus.clone());
        }
    }
    log.waited += 1;
    if !state.idle() || (log.shown.is_none() && log.waited < REPEAT_FRAMES) {
        return;
    }
    let fresh = log.shown.take();
    let waited = log.waited;
    let repeat = fresh.is_none();
    let Some(shown_focus) = fresh.as_ref().or(state.focus.as_ref()) else {
        return; // Nothing shown yet: keep waiting.
    };
    let (outcome, slope) = (shown_focus.outcome, shown_focus.slope);
    let focus = fresh;
    log.rows.push(GazeRow {
        row,
        pixel: exp.pixels[row],
        outcome,
        repeat,
        slope,
        normalized_depth: focus.as_ref().and_then(|f| f.normalized_depth),
        rendered_px: focus
            .as_ref()
            .map_or(0, |f| f.viewport.iter().map(|r| r.area()).sum()),
        frames: waited,
    });
    if log.next < exp.pixels.len() {
        look(log.next, &mut gaze, &mut heads, &mut commands);
        log.next += 1;
        log.waited = 0;
        return;
    }
    log.done = true;
    info!(
        "gaze experiment done: {} rows, hit rate {:.1} %",
        log.rows.len(),
        100.0 * log.hit_rate()
    );
    let mut failed = false;
    if let Some(path) = &exp.output {
        if let Err(e) = lightfield::atomic::write_file(path, gaze_rows_csv(&log.rows).as_bytes()) {
            error!("cannot write the experiment's rows: {e}");
            failed = true;
        } else {
            info!("wrote {}", path.display());
        }
    }
    if exp.exit_when_done {
        exit.write(if failed {
            AppExit::error()
        } else {
            AppExit::Success
        });
    }
}
