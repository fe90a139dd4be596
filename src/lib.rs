//! Light-field VR for Bevy: gaze-driven auto-refocus of light-field panoramas (thesis
//! chapter 3) and 3DoF+ view selection and synthesis from multi-view + depth captures
//! (chapter 4).
//!
//! [`AutoRefocusPlugins`] is the auto-refocus system as one plugin group, [`ThreeDofPlugins`]
//! the 3DoF+ system, and [`LightFieldPlugins`] both; each is configured with `.set` and
//! `.disable` as Bevy's `DefaultPlugins` is. Their plugins:
//!
//! | plugin | crate | does |
//! |---|---|---|
//! | [`LightFieldAssetPlugin`](lfvr_assets::LightFieldAssetPlugin) | `lfvr_assets` | loads light fields (manifest, HCI, Lytro, packed) as texture arrays + depth |
//! | [`GazePlugin`](lfvr_gaze::GazePlugin) | `lfvr_gaze` | mouse, fixed, trace, OpenXR or HID gaze -> panorama pixel |
//! | [`RefocusPlugin`](lfvr_refocus::RefocusPlugin) | `lfvr_refocus` | focal cache + viewport shift-sum on the GPU |
//! | [`ViewSelectionPlugin`](lfvr_select::ViewSelectionPlugin) | `lfvr_select` | 3DoF+ coverage masks + view selection when the head moves |
//! | [`ViewSynthesisPlugin`](lfvr_synth::ViewSynthesisPlugin) | `lfvr_synth` | the selected views blended into the view at the head pose |
//! | [`PlayerPlugin`](lfvr_player::PlayerPlugin) | `lfvr_player` | the displayed panorama behind each eye's view (`EyeView`), mouse-look and head-move camera |
//! | `PanelPlugin`, `ThreeDofPanelPlugin` (feature `panel`) | `lfvr_player`, `lfvr_synth` | the egui control panels, with bevy_egui's `EguiPlugin` |
//!
//! ```no_run
//! use bevy::prelude::*;
//! use lightfield_vr::prelude::*;
//!
//! fn open(mut commands: Commands, server: Res<AssetServer>) {
//!     let handle = server.load::<LightFieldPanorama>("my_field.lfvr");
//!     commands.insert_resource(ActivePanorama(handle));
//! }
//! App::new()
//!     .add_plugins((DefaultPlugins, AutoRefocusPlugins))
//!     .add_systems(Startup, open)
//!     .run();
//! ```
//!
//! A light field becomes the [`ActivePanorama`](lfvr_assets::ActivePanorama) and is refocused;
//! a multi-view dataset becomes the [`ActiveDataset`](lfvr_assets::ActiveDataset) and is
//! selected from and synthesized (the `three_dof_plus` example). Open one of the two per app:
//! both pipelines show their result through the player's one
//! [`DisplayedPanorama`](lfvr_assets::DisplayedPanorama).
//!
//! The algorithms live in the Bevy-free core crate [`lightfield`], where each GPU pass has its
//! CPU reference; the `lfvr` command-line tool runs the thesis's experiments on the same code.

#![forbid(unsafe_code)]

// Every Rust block of the README compiles (and runs, unless marked `no_run`) as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;

pub mod app;
pub mod experiment;
pub mod headless;
pub mod script;

/// bevy_egui, whose `EguiPlugin` the plugin groups add (feature `panel`).
#[cfg(feature = "panel")]
pub use bevy_egui;
pub use lfvr_assets;
pub use lfvr_gaze;
pub use lfvr_player;
pub use lfvr_refocus;
pub use lfvr_select;
pub use lfvr_synth;
pub use lightfield;

use bevy::app::{PluginGroup, PluginGroupBuilder};

/// The auto-refocus system (thesis chapter 3): light-field assets, gaze, the GPU refocus, the
/// player and (feature `panel`) bevy_egui's `EguiPlugin` with the control panel.
///
/// Configure it as Bevy's `DefaultPlugins`: `.set(GazePlugin { .. })` replaces a plugin's
/// settings, `.disable::<EguiPlugin>()` leaves egui to an app that adds its own, and
/// `.disable::<PanelPlugin>()` leaves out the panel.
pub struct AutoRefocusPlugins;

impl PluginGroup for AutoRefocusPlugins {
    fn build(self) -> PluginGroupBuilder {
        let group = PluginGroupBuilder::start::<Self>()
            .add(lfvr_assets::LightFieldAssetPlugin)
            .add(lfvr_gaze::GazePlugin::default())
            .add(lfvr_refocus::RefocusPlugin)
            .add(lfvr_player::PlayerPlugin::default());
        #[cfg(feature = "panel")]
        let group = group
            .add(bevy_egui::EguiPlugin::default())
            .add(lfvr_player::PanelPlugin);
        group
    }
}

/// The 3DoF+ system (thesis chapter 4): multi-view dataset assets, gaze (for the depth of
/// field), view selection, view synthesis, the player and (feature `panel`) bevy_egui's
/// `EguiPlugin` with the 3DoF+ control panel. Configured as [`AutoRefocusPlugins`] is.
pub struct ThreeDofPlugins;

impl PluginGroup for ThreeDofPlugins {
    fn build(self) -> PluginGroupBuilder {
        let group = PluginGroupBuilder::start::<Self>()
            .add(lfvr_assets::LightFieldAssetPlugin)
            .add(lfvr_gaze::GazePlugin::default())
            .add(lfvr_select::ViewSelectionPlugin)
            .add(lfvr_synth::ViewSynthesisPlugin)
            .add(lfvr_player::PlayerPlugin::default());
        #[cfg(feature = "panel")]
        let group = group
            .add(bevy_egui::EguiPlugin::default())
            .add(lfvr_synth::ThreeDofPanelPlugin);
        group
    }
}

/// Both systems in one app: assets, gaze, refocus, view selection, view synthesis, the player
/// and (feature `panel`) bevy_egui's `EguiPlugin` with the auto-refocus panel: the
/// [`AutoRefocusPlugins`] with the view selection and synthesis. Configured as
/// [`AutoRefocusPlugins`] is.
pub struct LightFieldPlugins;

impl PluginGroup for LightFieldPlugins {
    fn build(self) -> PluginGroupBuilder {
        PluginGroupBuilder::start::<Self>()
            .add_group(AutoRefocusPlugins)
            .add_before::<lfvr_player::PlayerPlugin>(lfvr_select::ViewSelectionPlugin)
            .add_before::<lfvr_player::PlayerPlugin>(lfvr_synth::ViewSynthesisPlugin)
    }
}

/// Everything an app or experiment script usually needs.
pub mod prelude {
    pub use crate::experiment::{
        ExperimentLog, ExperimentRow, GazeExperiment, GazeExperimentPlugin, GazeLog, GazeRow,
        PoseTraceExperiment, PoseTraceExperimentPlugin,
    };
    pub use crate::script::{ScriptPlugin, ScriptedRun};
    pub use crate::{AutoRefocusPlugins, LightFieldPlugins, ThreeDofPlugins};
    /// The egui plugin the groups add (feature `panel`): `.disable::<EguiPlugin>()` in an
    /// app with egui of its own.
    #[cfg(feature = "panel")]
    pub use bevy_egui::EguiPlugin;
    pub use lfvr_assets::prelude::*;
    pub use lfvr_gaze::prelude::*;
    pub use lfvr_player::prelude::*;
    pub use lfvr_refocus::prelude::*;
    pub use lfvr_select::prelude::*;
    pub use lfvr_synth::prelude::*;
}
