//! Experiments as ECS systems: a pose trace replayed through the live 3DoF+ pipeline (view
//! selection and synthesis, [`lfvr_select`] and [`lfvr_synth`]), one CSV row per trace row.
//!
//! [`PoseTraceExperimentPlugin`] runs a [`PoseTraceExperiment`] in **lockstep**: it puts the
//! head at a row's pose (as [`HeadPose`], and the [`GazeHead`] entity's transform if there is
//! one; no head entity or window is needed), waits until
//! the pipeline has settled on it (the selection and the synthesis for that pose have arrived,
//! or the head moved less than the re-selection thresholds and the last set stays, exactly as
//! a viewer would see it), records an [`ExperimentRow`] and goes on with the next row. With
//! [`PoseTraceExperiment::ground_truth`] each row also renders the true view at the pose with
//! the ground-truth renderer (the dataset's `render.json` names the scene) and scores the
//! synthesized view against it (PSNR and SSIM over RGB, as `lfvr reproduce selection`). At
//! the end the rows are written to CSV (whole or not at all) and, if asked, the app exits.
//!
//! An experiment of your own is a system that reads the same resources; see the README.

use bevy::prelude::*;
use lfvr_assets::{ActiveDataset, MultiViewDataset};
use lfvr_gaze::GazeHead;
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
}

/// The CSV header of [`rows_csv`].
pub const CSV_HEADER: &str = "row,x,y,z,yaw,pitch,roll,views,coverage,kept_previous,synth_coverage,masks_ms,select_ms,synth_ms,selection_frames,synthesis_frames,inside_volume,psnr_db,ssim,focus_m";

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
            "{},{x},{y},{z},{yaw},{pitch},{roll},{},{:.6},{},{:.6},{:.3},{:.3},{:.3},{},{},{},{},{},{}",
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
    mut heads: Query<&mut Transform, With<GazeHead>>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(exp) = experiment else { return };
    if log.done || exp.poses.is_empty() {
        return;
    }
    let Some(ds) = active.as_ref().and_then(|a| datasets.get(&a.0)) else {
        return;
    };
    let mut put_head = |pose: &Pose, head: &mut HeadPose| {
        head.0 = *pose;
        let (t, r) = pose.to_bevy();
        for mut h in &mut heads {
            *h = Transform::from_translation(t.as_vec3()).with_rotation(r.as_quat());
        }
    };
    if log.next == 0 {
        put_head(&exp.poses[0], &mut head);
        log.next = 1;
        return;
    }
    let row = log.next - 1;
    // A head entity's transform reaches `HeadPose` a frame later: wait for it.
    if !same_pose(&head.0, &exp.poses[row])
        || !three_dof_idle(&selection, &selection_state, &synthesis, &synthesis_state)
    {
        return;
    }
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
        inside_volume: selection.inside_volume,
        psnr_db,
        ssim,
        focus_m: synthesis.focus.map(|f| f.0),
    });
    if log.next < exp.poses.len() {
        put_head(&exp.poses[log.next], &mut head);
        log.next += 1;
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
