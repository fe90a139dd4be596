//! The egui control panel of the player.

use crate::{PlayerCamera, PlayerSettings};
use bevy::diagnostic::{DiagnosticPath, DiagnosticsStore};
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use lfvr_assets::{ActivePanorama, LightFieldPanorama};
use lfvr_gaze::{Gaze, GazeHead, GazeSettings, GazeSource};
use lfvr_refocus::{
    CacheOutcome, FocusControl, REFOCUS_GPU_DIAGNOSTIC, RefocusMode, RefocusSettings, RefocusState,
};
use lightfield::stats::mean;
use std::collections::VecDeque;

/// The control panel of an auto-refocus scene. It draws with bevy_egui's [`EguiPlugin`],
/// which the app adds once (the suite's plugin groups add it unless it is disabled there, so an
/// app with egui of its own disables it: `.build().disable::<EguiPlugin>()`).
pub struct PanelPlugin;

impl Plugin for PanelPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<PanelState>()
            .add_systems(Update, record_frame_time)
            .add_systems(EguiPrimaryContextPass, draw_panel);
    }

    fn finish(&self, app: &mut App) {
        lfvr_assets::expect_plugins(
            "PanelPlugin (lfvr_player)",
            &[
                (
                    "EguiPlugin (bevy_egui)",
                    app.is_plugin_added::<EguiPlugin>(),
                ),
                (
                    "GazePlugin (lfvr_gaze)",
                    app.is_plugin_added::<lfvr_gaze::GazePlugin>(),
                ),
                (
                    "RefocusPlugin (lfvr_refocus)",
                    app.is_plugin_added::<lfvr_refocus::RefocusPlugin>(),
                ),
                (
                    "PlayerPlugin (lfvr_player)",
                    app.is_plugin_added::<crate::PlayerPlugin>(),
                ),
            ],
        );
    }
}

/// What the panel remembers between frames.
#[derive(Resource, Clone, Debug, Default)]
pub struct PanelState {
    /// Recent frame times in milliseconds, newest last.
    pub frame_ms: VecDeque<f64>,
    /// The cache size being edited (applied with a button: re-planning re-renders N slices).
    pub pending_cache_size: Option<usize>,
    /// The fixed gaze point edited in the panel (normalised panorama coordinates).
    pub fixed_gaze: Vec2,
}

/// The real interval between frames (Bevy's default clock is capped at 250 ms a frame).
fn record_frame_time(time: Res<Time<Real>>, mut panel: ResMut<PanelState>) {
    panel.frame_ms.push_back(time.delta_secs_f64() * 1e3);
    while panel.frame_ms.len() > 120 {
        panel.frame_ms.pop_front();
    }
}

/// Where the gaze ring goes in the window, in logical pixels: the gaze's world direction
/// projected through the camera that renders the window (the desktop [`PlayerCamera`]; else,
/// when the app brought its own, the [`GazeHead`]). In a headset the window shows the desktop
/// camera, not an eye, so the ring marks the gaze in that view (or is not drawn when the gaze
/// is outside it), not at the eye camera's projection.
fn gaze_ring_position(
    window_cameras: &Query<(&Camera, &GlobalTransform), With<PlayerCamera>>,
    heads: &Query<(&Camera, &GlobalTransform), With<GazeHead>>,
    gaze: &Gaze,
) -> Option<Vec2> {
    let (camera, at) = window_cameras
        .iter()
        .next()
        .or_else(|| heads.iter().next())?;
    camera
        .world_to_viewport(at, at.translation() + gaze.world_direction)
        .ok()
}

#[allow(clippy::too_many_arguments)]
fn draw_panel(
    mut contexts: EguiContexts,
    mut refocus: ResMut<RefocusSettings>,
    state: Res<RefocusState>,
    mut gaze_settings: ResMut<GazeSettings>,
    gaze: Res<Gaze>,
    mut player: ResMut<PlayerSettings>,
    diagnostics: Option<Res<DiagnosticsStore>>,
    mut panel: ResMut<PanelState>,
    active: Option<Res<ActivePanorama>>,
    panoramas: Res<Assets<LightFieldPanorama>>,
    window_cameras: Query<(&Camera, &GlobalTransform), With<PlayerCamera>>,
    heads: Query<(&Camera, &GlobalTransform), With<GazeHead>>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let pano = active.and_then(|a| panoramas.get(&a.0));
    // The gaze ring, where the gaze is in the window's own view (logical pixels).
    if player.show_gaze
        && gaze.pixel.is_some()
        && let Some(p) = gaze_ring_position(&window_cameras, &heads, &gaze)
    {
        let painter = ctx.layer_painter(egui::LayerId::new(
            egui::Order::Foreground,
            egui::Id::new("lfvr_gaze_ring"),
        ));
        let centre = egui::pos2(p.x, p.y);
        painter.circle_stroke(
            centre,
            9.0,
            egui::Stroke::new(2.0, egui::Color32::from_rgb(255, 220, 60)),
        );
        painter.circle_filled(centre, 1.5, egui::Color32::from_rgb(255, 220, 60));
    }
    // A side panel over the left of the 3D view (the view is not shrunk: the panorama stays
    // centred on the window, where the gaze maths expects the camera's optical axis).
    let mut viewport = egui::Ui::new(
        ctx.clone(),
        "lfvr_viewport".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    egui::Panel::left("lfvr_panel")
        .resizable(true)
        .default_size(300.0)
        .show(&mut viewport, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("Light field");
                match pano {
                    Some(p) => {
                        let i = &p.info;
                        ui.label(format!(
                            "{}\n{}x{} views of {}x{} px (down-scaled {}x)",
                            i.source.display(),
                            i.grid.u,
                            i.grid.v,
                            i.width,
                            i.height,
                            i.downscale
                        ));
                    }
                    None => {
                        ui.label("loading the light field...");
                    }
                }
                ui.separator();
                ui.heading("Refocus");
                ui.horizontal(|ui| {
                    ui.label("mode");
                    for (mode, name) in [
                        (RefocusMode::Proposed, "cache + viewport"),
                        (RefocusMode::ViewportOnly, "viewport"),
                        (RefocusMode::Baseline, "baseline"),
                    ] {
                        if ui.selectable_label(refocus.mode == mode, name).clicked() {
                            refocus.mode = mode;
                        }
                    }
                });
                let mut n = panel.pending_cache_size.unwrap_or(refocus.cache_size);
                ui.horizontal(|ui| {
                    ui.add(egui::Slider::new(&mut n, 1..=64).text("N slices"));
                    if n != refocus.cache_size && ui.button("apply").clicked() {
                        refocus.cache_size = n;
                    }
                });
                panel.pending_cache_size = Some(n);
                ui.add(
                    egui::Slider::new(&mut refocus.tolerance, 0.0..=0.05)
                        .text("eps (normalised depth)")
                        .fixed_decimals(4),
                );
                ui.add(
                    egui::Slider::new(&mut refocus.depth_radius, 0..=8)
                        .text("gaze depth radius (px)"),
                );
                if let Some(p) = pano {
                    // Chebyshev radius of the whole grid: every view.
                    let full = ((p.info.grid.u.max(p.info.grid.v) as f64) - 1.0) / 2.0;
                    let mut r = refocus.aperture.min(full);
                    let changed = ui
                        .add(
                            egui::Slider::new(&mut r, 0.0..=full)
                                .step_by(0.5)
                                .text("aperture (views from centre)"),
                        )
                        .changed();
                    if changed {
                        refocus.aperture = if r >= full { f64::INFINITY } else { r };
                    }
                }

                ui.separator();
                ui.heading("Focus");
                let has_depth = pano.is_some_and(|p| p.depth.is_some());
                if let Some(p) = pano {
                    ui.label(match (&p.info.depth_source, has_depth) {
                        (Some(source), true) => format!("depth: {source}"),
                        (_, false) => "depth: none (focus by slope)".to_string(),
                        (None, true) => "depth: the light field's".to_string(),
                    });
                }
                ui.horizontal(|ui| {
                    if ui
                        .add_enabled(
                            has_depth,
                            egui::Button::new("gaze").selected(refocus.focus == FocusControl::Gaze),
                        )
                        .clicked()
                    {
                        refocus.focus = FocusControl::Gaze;
                    }
                    if ui
                        .selectable_label(matches!(refocus.focus, FocusControl::Slope(_)), "slope")
                        .clicked()
                    {
                        let s = state.focus.as_ref().map_or(0.0, |f| f.slope);
                        refocus.focus = FocusControl::Slope(s);
                    }
                });
                if let FocusControl::Slope(s) = &mut refocus.focus {
                    ui.add(egui::Slider::new(s, -3.0..=3.0).text("slope (px/view)"));
                }
                let mut saccades = refocus.filter.saccade_threshold_deg_s.is_some();
                ui.horizontal(|ui| {
                    ui.checkbox(&mut saccades, "saccade filter");
                    let mut t = refocus.filter.saccade_threshold_deg_s.unwrap_or(100.0);
                    if saccades {
                        ui.add(egui::Slider::new(&mut t, 20.0..=300.0).text("deg/s"));
                    }
                    let v = saccades.then_some(t);
                    if refocus.filter.saccade_threshold_deg_s != v {
                        refocus.filter.saccade_threshold_deg_s = v;
                    }
                });
                ui.add(
                    egui::Slider::new(&mut refocus.filter.accommodation_s, 0.0..=1.0)
                        .text("accommodation tau (s)"),
                );
                if let Some(f) = &state.focus {
                    let outcome = match f.outcome {
                        CacheOutcome::Hit { slice } => format!("hit (slice {slice})"),
                        CacheOutcome::Miss => "miss (viewport rendered)".into(),
                        CacheOutcome::Uncached => "rendered (no cache)".into(),
                    };
                    ui.label(format!(
                        "focus: slope {:.4}{}{}\n{outcome}",
                        f.slope,
                        f.normalized_depth
                            .map(|n| format!(", normalised depth {n:.3}"))
                            .unwrap_or_default(),
                        f.distance_m
                            .filter(|d| d.is_finite() && *d > 0.0)
                            .map(|d| format!(", {d:.2} m"))
                            .unwrap_or_default(),
                    ));
                }
                let ready = state.slices.iter().filter(|s| s.state.ready).count();
                ui.label(format!(
                    "cache: {ready}/{} slices ready, hit rate {:.0} % of {} requests",
                    state.slices.len(),
                    state.stats.hit_rate() * 100.0,
                    state.stats.requests
                ));
                ui.checkbox(&mut player.show_depth, "show depth map");
                ui.checkbox(&mut player.show_gaze, "show the gaze");

                ui.separator();
                ui.heading("Gaze");
                ui.horizontal(|ui| {
                    // The pointer aims through the head's camera; a headset's head is none.
                    let is_mouse = gaze_settings.source == GazeSource::Mouse;
                    ui.add_enabled_ui(!heads.is_empty(), |ui| {
                        if ui.selectable_label(is_mouse, "mouse").clicked() {
                            gaze_settings.source = GazeSource::Mouse;
                        }
                    })
                    .response
                    .on_disabled_hover_text(
                        "the viewer's head is not a camera (a headset): the desktop pointer \
                         cannot aim the gaze",
                    );
                    let is_fixed = matches!(gaze_settings.source, GazeSource::Fixed(_));
                    if ui.selectable_label(is_fixed, "fixed").clicked() {
                        let p = panel.fixed_gaze;
                        gaze_settings.source = GazeSource::Fixed(p);
                    }
                    let is_head = gaze_settings.source == GazeSource::Head;
                    if ui.selectable_label(is_head, "head").clicked() {
                        gaze_settings.source = GazeSource::Head;
                    }
                    if matches!(gaze_settings.source, GazeSource::Trace(_)) {
                        let _ = ui.selectable_label(true, "trace");
                    }
                    for (source, name) in [
                        (GazeSource::OpenXr, "OpenXR eyes"),
                        (GazeSource::Hid, "HID tracker"),
                        (GazeSource::External, "external"),
                    ] {
                        if gaze_settings.source == source {
                            let _ = ui.selectable_label(true, name);
                        }
                    }
                });
                if let GazeSource::Fixed(p) = &mut gaze_settings.source {
                    ui.add(egui::Slider::new(&mut p.x, 0.0..=1.0).text("u"));
                    ui.add(egui::Slider::new(&mut p.y, 0.0..=1.0).text("v"));
                    panel.fixed_gaze = *p;
                }
                ui.label(match gaze.pixel {
                    Some(p) => format!(
                        "{:?} gaze at pixel ({:.0}, {:.0}), confidence {:.2}",
                        gaze.source, p.x, p.y, gaze.confidence
                    ),
                    None => format!("{:?} gaze: off the panorama", gaze.source),
                });

                ui.separator();
                ui.heading("Timing");
                let frame = Some(mean(panel.frame_ms.iter().copied()))
                    .filter(|f| f.is_finite())
                    .unwrap_or(0.0);
                let gpu =
                    Some(mean(state.stats.recent_gpu_ms.iter().copied())).filter(|g| g.is_finite());
                ui.label(format!(
                    "frame {frame:.1} ms ({:.0} fps); refocus submit-to-done {}",
                    if frame > 0.0 { 1e3 / frame } else { 0.0 },
                    gpu.map(|g| format!(
                        "{g:.1} ms mean, last {:.1} ms",
                        state.stats.last_gpu_ms.unwrap_or(g)
                    ))
                    .unwrap_or_else(|| "-".into())
                ));
                // The GPU's own time of the pass (timestamp queries), with Bevy's render
                // diagnostics.
                if let Some(ms) = diagnostics
                    .as_ref()
                    .and_then(|d| d.get(&DiagnosticPath::const_new(REFOCUS_GPU_DIAGNOSTIC)))
                    .and_then(|d| d.smoothed())
                {
                    ui.label(format!("refocus GPU time {ms:.2} ms (timestamp queries)"));
                }
                plot(ui, &state.stats.recent_gpu_ms);
            });
        });
    Ok(())
}

/// A small line plot of recent refocus-pass times (milliseconds), scaled to its maximum.
fn plot(ui: &mut egui::Ui, values: &VecDeque<f64>) {
    let (rect, _) =
        ui.allocate_exact_size(egui::vec2(ui.available_width(), 60.0), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, egui::Color32::from_gray(24));
    let max = values.iter().copied().fold(0.0f64, f64::max);
    if values.len() < 2 || max <= 0.0 {
        return;
    }
    let n = values.len() - 1;
    let points: Vec<egui::Pos2> = values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            egui::pos2(
                rect.left() + rect.width() * i as f32 / n as f32,
                rect.bottom() - rect.height() * (v / max) as f32,
            )
        })
        .collect();
    painter.add(egui::Shape::line(
        points,
        egui::Stroke::new(1.5, egui::Color32::from_rgb(120, 200, 255)),
    ));
    painter.text(
        rect.left_top() + egui::vec2(4.0, 2.0),
        egui::Align2::LEFT_TOP,
        format!("{max:.1} ms"),
        egui::FontId::monospace(10.0),
        egui::Color32::LIGHT_GRAY,
    );
}
