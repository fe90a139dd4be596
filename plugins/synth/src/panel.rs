//! The egui control panel of a 3DoF+ scene: the dataset, the head and the captured volume; the
//! selection's algorithm, `k`, `d`, hole filter and thresholds, the chosen views, their coverage
//! and a mask preview; the synthesis settings and times; head-trace recording to an RVS
//! pose-trace CSV.

use crate::{Inpaint, ViewSynthesis, ViewSynthesisSettings, ViewSynthesisState};
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use lfvr_assets::{ActiveDataset, MultiViewDataset, ViewerEyes};
use lfvr_player::PlayerSettings;
use lfvr_select::{HeadPose, ViewSelection, ViewSelectionSettings, ViewSelectionState};
use lightfield::pose::Pose;
use lightfield::select::{Algorithm, MASK_RATIOS};
use lightfield::stats::mean;
use std::collections::VecDeque;
use std::path::PathBuf;

/// The control panel of a 3DoF+ scene. It draws with bevy_egui's [`EguiPlugin`], which the
/// app adds once (the suite's plugin groups add it unless it is disabled there, so an app with
/// egui of its own disables it: `.build().disable::<EguiPlugin>()`).
pub struct ThreeDofPanelPlugin;

impl Plugin for ThreeDofPanelPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<ThreeDofPanelState>()
            .add_systems(Update, (record_frame, record_trace))
            .add_systems(EguiPrimaryContextPass, draw_panel);
    }

    fn finish(&self, app: &mut App) {
        lfvr_assets::expect_plugins(
            "ThreeDofPanelPlugin (lfvr_synth)",
            &[
                (
                    "EguiPlugin (bevy_egui)",
                    app.is_plugin_added::<EguiPlugin>(),
                ),
                (
                    "ViewSynthesisPlugin (lfvr_synth)",
                    app.is_plugin_added::<crate::ViewSynthesisPlugin>(),
                ),
                (
                    "PlayerPlugin (lfvr_player)",
                    app.is_plugin_added::<lfvr_player::PlayerPlugin>(),
                ),
            ],
        );
    }
}

/// What the panel remembers between frames.
#[derive(Resource, Clone)]
pub struct ThreeDofPanelState {
    /// Recent frame times in milliseconds, newest last.
    pub frame_ms: VecDeque<f64>,
    /// Whether the head trace is being recorded.
    pub recording: bool,
    /// The recorded head poses, one per frame.
    pub trace: Vec<Pose>,
    /// Where the trace is saved (a free name is chosen when it exists: nothing is overwritten).
    pub trace_path: String,
    /// The last save's outcome.
    pub saved: Option<String>,
    mask_generation: u64,
    mask: Option<egui::TextureHandle>,
}

impl Default for ThreeDofPanelState {
    fn default() -> Self {
        Self {
            frame_ms: VecDeque::new(),
            recording: false,
            trace: Vec::new(),
            trace_path: "head_trace.csv".into(),
            saved: None,
            mask_generation: 0,
            mask: None,
        }
    }
}

/// The real interval between frames (Bevy's default clock is capped at 250 ms a frame).
fn record_frame(time: Res<Time<Real>>, mut panel: ResMut<ThreeDofPanelState>) {
    panel.frame_ms.push_back(time.delta_secs_f64() * 1e3);
    while panel.frame_ms.len() > 120 {
        panel.frame_ms.pop_front();
    }
}

fn record_trace(head: Res<HeadPose>, mut panel: ResMut<ThreeDofPanelState>) {
    if panel.recording {
        panel.trace.push(head.0);
    }
}

/// `path`, or `stem_1.ext`, `stem_2.ext`, ... when it exists.
fn free_path(path: &str) -> PathBuf {
    let p = PathBuf::from(path);
    if !p.exists() {
        return p;
    }
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("trace");
    let ext = p.extension().and_then(|s| s.to_str()).unwrap_or("csv");
    (1..)
        .map(|i| p.with_file_name(format!("{stem}_{i}.{ext}")))
        .find(|c| !c.exists())
        .expect("some numbered name is free")
}

const ALGORITHMS: [(&str, Algorithm); 6] = [
    ("coherent", Algorithm::COHERENT),
    ("greedy", Algorithm::Greedy),
    ("importance", Algorithm::Importance),
    ("optimal", Algorithm::Optimal),
    ("geometry", Algorithm::GEOMETRY),
    ("all", Algorithm::All),
];

/// The union of the selected views' masks as an image: covered white, uncovered dark red.
fn mask_image(selection: &ViewSelection) -> Option<egui::ColorImage> {
    let masks = selection.masks.as_ref()?;
    let first = masks.first()?;
    let (w, h) = (first.width(), first.height());
    let mut union = lightfield::select::Mask::new(w, h);
    for &v in &selection.views {
        union.union_with(&masks[v]);
    }
    let pixels = (0..w * h)
        .map(|i| {
            if union.get(i % w, i / w) {
                egui::Color32::from_gray(230)
            } else {
                egui::Color32::from_rgb(110, 0, 0)
            }
        })
        .collect();
    Some(egui::ColorImage::new([w, h], pixels))
}

#[allow(clippy::too_many_arguments)]
fn draw_panel(
    mut contexts: EguiContexts,
    mut select: ResMut<ViewSelectionSettings>,
    selection: Res<ViewSelection>,
    selection_state: Res<ViewSelectionState>,
    mut synth: ResMut<ViewSynthesisSettings>,
    synthesis: Res<ViewSynthesis>,
    synthesis_state: Res<ViewSynthesisState>,
    mut player: ResMut<PlayerSettings>,
    head: Res<HeadPose>,
    active: Option<Res<ActiveDataset>>,
    datasets: Res<Assets<MultiViewDataset>>,
    eyes: Option<Res<ViewerEyes>>,
    mut panel: ResMut<ThreeDofPanelState>,
) -> Result {
    let ctx = contexts.ctx_mut()?.clone();
    if panel.mask_generation != selection.generation {
        panel.mask_generation = selection.generation;
        panel.mask = mask_image(&selection)
            .map(|img| ctx.load_texture("lfvr_mask", img, egui::TextureOptions::NEAREST));
    }
    let ds = active.and_then(|a| datasets.get(&a.0));
    let mut viewport = egui::Ui::new(
        ctx.clone(),
        "lfvr_3dof_viewport".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    egui::Panel::left("lfvr_3dof_panel")
        .resizable(true)
        .default_size(300.0)
        .show(&mut viewport, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("Dataset");
                match ds {
                    Some(d) => {
                        let c = &d.views[0].camera;
                        ui.label(format!(
                            "{}\n{} views of {}x{} px (down-scaled {}x), frame {}",
                            d.dir.display(),
                            d.views.len(),
                            c.width(),
                            c.height(),
                            d.downscale,
                            d.frame
                        ));
                    }
                    None => {
                        ui.label("loading the dataset...");
                    }
                }
                let p = head.0;
                ui.label(format!(
                    "head {:+.3} {:+.3} {:+.3} m, yaw {:+.1} pitch {:+.1} roll {:+.1} deg",
                    p.position.x, p.position.y, p.position.z, p.yaw_deg, p.pitch_deg, p.roll_deg
                ));
                if selection.generation > 0 && !selection.inside_volume {
                    ui.colored_label(
                        egui::Color32::from_rgb(255, 120, 80),
                        "outside the captured volume: parts of the view were seen by no camera from nearby",
                    );
                }
                ui.add(
                    egui::Slider::new(&mut player.move_m_per_s, 0.0..=1.0)
                        .text("move speed (m/s, W A S D R F)"),
                );
                ui.checkbox(&mut player.show_depth, "show the synthesized depth");

                ui.separator();
                ui.heading("View selection");
                let current = ALGORITHMS
                    .iter()
                    .find(|(_, a)| std::mem::discriminant(a) == std::mem::discriminant(&select.algorithm))
                    .map_or("?", |(n, _)| n);
                egui::ComboBox::from_label("algorithm")
                    .selected_text(current)
                    .show_ui(ui, |ui| {
                        for (name, algo) in ALGORITHMS {
                            if ui.selectable_label(current == name, name).clicked() {
                                select.algorithm = algo;
                            }
                        }
                    });
                if let Some(t) = &select.offline {
                    ui.label(format!(
                        "offline table: {} sets of {} ({}, d = {})",
                        t.sets.len(),
                        t.k,
                        t.algo,
                        t.d
                    ));
                    if ui.button("select live instead").clicked() {
                        select.offline = None;
                    }
                }
                let n = ds.map_or(64, |d| d.views.len()).max(1);
                ui.add(egui::Slider::new(&mut select.k, 1..=n.min(64)).text("k views"));
                if matches!(select.algorithm, Algorithm::Optimal) && select.k > 5 {
                    ui.label("optimal tries every C(n, k) set: slow for k > 5");
                }
                ui.horizontal(|ui| {
                    ui.label("d");
                    for d in MASK_RATIOS {
                        if ui.selectable_label(select.d == d, d.to_string()).clicked() {
                            select.d = d;
                        }
                    }
                });
                let mut kernel = select.hole_filter.kernel;
                ui.add(egui::Slider::new(&mut kernel, 1..=11).step_by(2.0).text("hole kernel (px)"));
                select.hole_filter.kernel = kernel | 1;
                let max_t = select.hole_filter.kernel * select.hole_filter.kernel;
                ui.add(
                    egui::Slider::new(&mut select.hole_filter.threshold, 0..=max_t)
                        .text("hole threshold (px)"),
                );
                ui.add(egui::Slider::new(&mut select.reselect_m, 0.001..=0.2).logarithmic(true).text("re-select after (m)"));
                ui.add(egui::Slider::new(&mut select.reselect_deg, 0.1..=20.0).logarithmic(true).text("re-select after (deg)"));
                ui.checkbox(&mut select.enabled, "select");
                if let Some(e) = &selection_state.error {
                    ui.colored_label(egui::Color32::from_rgb(255, 120, 80), e);
                }
                if selection.generation > 0 {
                    ui.label(format!(
                        "views {}{}\ncoverage {:.3} %\nmasks {:.1} ms + selection {:.2} ms, arrived {} frames after the request",
                        selection.names.join(", "),
                        if selection.kept_previous { " (kept)" } else { "" },
                        100.0 * selection.coverage,
                        selection.masks_ms,
                        selection.select_ms,
                        selection.latency_frames
                    ));
                }
                if let Some(mask) = &panel.mask {
                    let side = ui.available_width().min(240.0);
                    let [w, h] = mask.size();
                    ui.image(egui::load::SizedTexture::new(
                        mask.id(),
                        egui::vec2(side, side * h as f32 / w as f32),
                    ));
                    ui.label("mask union of the set (white: covered)");
                }

                ui.separator();
                ui.heading("Synthesis");
                ui.add(
                    egui::Slider::new(&mut synth.synth.blending_factor, 0.0..=10.0)
                        .text("blending factor"),
                );
                ui.horizontal(|ui| {
                    ui.label("inpaint");
                    for (name, i) in [
                        ("background", Inpaint::Background),
                        ("nearest", Inpaint::Nearest),
                        ("none", Inpaint::None),
                    ] {
                        if ui.selectable_label(synth.synth.inpaint == i, name).clicked() {
                            synth.synth.inpaint = i;
                        }
                    }
                });
                ui.checkbox(&mut synth.enabled, "synthesize");
                ui.checkbox(&mut synth.gpu, "on the GPU");
                let mut stereo = select.stereo_ipd_m.is_some();
                ui.checkbox(&mut stereo, "a view per eye");
                let headset_ipd = eyes.as_ref().and_then(|e| e.ipd_m);
                match (stereo, select.stereo_ipd_m.as_mut(), headset_ipd) {
                    // In a headset the eyes are as far apart as the runtime places them.
                    (true, Some(_), Some(headset)) => {
                        let mm = headset * 1e3;
                        ui.label(format!("eye distance {mm:.1} mm (the headset's)"));
                    }
                    (true, Some(ipd), None) => {
                        let mut mm = *ipd * 1e3;
                        ui.add(egui::Slider::new(&mut mm, 50.0..=80.0).text("eye distance (mm)"));
                        *ipd = mm * 1e-3;
                    }
                    (true, None, _) => {
                        select.stereo_ipd_m = Some(lightfield::pose::DEFAULT_IPD_M);
                    }
                    (false, _, _) => select.stereo_ipd_m = None,
                }
                let mut dof = synth.depth_of_field.is_some();
                ui.add_enabled(!synth.gpu, egui::Checkbox::new(&mut dof, "gaze depth of field (CPU)"));
                match (dof, synth.depth_of_field.as_mut()) {
                    (true, Some(d)) => {
                        let mut mm = d.aperture_m * 1e3;
                        ui.add(egui::Slider::new(&mut mm, 1.0..=40.0).text("aperture (mm)"));
                        d.aperture_m = mm * 1e-3;
                    }
                    (true, None) => synth.depth_of_field = Some(Default::default()),
                    (false, _) => synth.depth_of_field = None,
                }
                if let Some((focus, ms)) = synthesis.focus {
                    ui.label(format!("focused at {focus:.2} m (blur {ms:.1} ms)"));
                }
                if let Some(e) = &synthesis_state.error {
                    ui.colored_label(egui::Color32::from_rgb(255, 120, 80), e);
                }
                if synthesis.generation > 0 && synth.gpu {
                    ui.label(if synthesis.synth_ms.is_nan() {
                        "synthesis on the GPU: on its way".to_string()
                    } else {
                        format!(
                            "synthesis {:.1} ms on the GPU (recording to completion)",
                            synthesis.synth_ms
                        )
                    });
                } else if synthesis.generation > 0 {
                    let t = synthesis.timings;
                    ui.label(format!(
                        "{:.3} % covered before inpainting\nsynthesis {:.1} ms{} (last view: mesh {:.1}, raster {:.1}, inpaint {:.1}), on the CPU task pool, {} frames after the selection",
                        100.0 * synthesis.coverage,
                        synthesis.synth_ms,
                        if synthesis.right.is_some() { " for both eyes" } else { "" },
                        t.mesh_ms,
                        t.raster_ms,
                        t.inpaint_ms,
                        synthesis.latency_frames
                    ));
                }
                let frame_ms = mean(panel.frame_ms.iter().copied());
                ui.label(format!("frame {frame_ms:.1} ms"));

                ui.separator();
                ui.heading("Head trace");
                let recording = panel.recording;
                if ui
                    .button(if recording { "stop recording" } else { "record" })
                    .clicked()
                {
                    panel.recording = !recording;
                    if !recording {
                        panel.trace.clear();
                    }
                }
                ui.label(format!("{} poses", panel.trace.len()));
                ui.text_edit_singleline(&mut panel.trace_path);
                if ui
                    .add_enabled(!panel.trace.is_empty(), egui::Button::new("save CSV"))
                    .clicked()
                {
                    let path = free_path(&panel.trace_path);
                    panel.saved = Some(
                        match lightfield::trace::write_pose_trace(&path, &panel.trace) {
                            Ok(()) => format!("saved {}", path.display()),
                            Err(e) => format!("not saved: {e}"),
                        },
                    );
                }
                if let Some(s) = &panel.saved {
                    ui.label(s);
                }
            });
        });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traces_never_overwrite_a_file() {
        let dir = lightfield::test_support::TempDir::new("panel-trace");
        let p = dir.path().join("t.csv");
        assert_eq!(free_path(p.to_str().unwrap()), p);
        std::fs::write(&p, "x").unwrap();
        let q = free_path(p.to_str().unwrap());
        assert_eq!(q, dir.path().join("t_1.csv"));
    }
}
