//! Light-field VR for Bevy: gaze-driven auto-refocus of light-field panoramas (thesis
//! chapter 3) and 3DoF+ view selection and synthesis from multi-view + depth captures
//! (chapter 4).
//!
//! [`LightFieldPlugins`] is the whole suite as one plugin group:
//!
//! | plugin | crate | does |
//! |---|---|---|
//! | [`LightFieldAssetPlugin`](lfvr_assets::LightFieldAssetPlugin) | `lfvr_assets` | loads light fields (manifest, HCI, Lytro, packed) as texture arrays + depth |
//! | [`GazePlugin`](lfvr_gaze::GazePlugin) | `lfvr_gaze` | mouse, fixed, trace, OpenXR or HID gaze -> panorama pixel |
//! | [`RefocusPlugin`](lfvr_refocus::RefocusPlugin) | `lfvr_refocus` | focal cache + viewport shift-sum on the GPU |
//! | [`ViewSelectionPlugin`](lfvr_select::ViewSelectionPlugin) | `lfvr_select` | 3DoF+ coverage masks + view selection when the head moves |
//! | [`ViewSynthesisPlugin`](lfvr_synth::ViewSynthesisPlugin) | `lfvr_synth` | the selected views blended into the view at the head pose |
//! | [`PlayerPlugin`](lfvr_player::PlayerPlugin) | `lfvr_player` | the displayed panorama on a sphere, mouse-look and head-move camera |
//! | `PanelPlugin` (feature `panel`) | `lfvr_player` | the egui control panel |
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
//!     .add_plugins((DefaultPlugins, LightFieldPlugins))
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

pub mod app;
pub mod experiment;
pub mod headless;
pub mod script;

pub use lfvr_assets;
pub use lfvr_gaze;
pub use lfvr_player;
pub use lfvr_refocus;
pub use lfvr_select;
pub use lfvr_synth;
pub use lightfield;

use bevy::app::{PluginGroup, PluginGroupBuilder};

/// The suite's plugins: assets, gaze, refocus, view selection, view synthesis, player and
/// (feature `panel`) the panel.
pub struct LightFieldPlugins;

impl PluginGroup for LightFieldPlugins {
    fn build(self) -> PluginGroupBuilder {
        let group = PluginGroupBuilder::start::<Self>()
            .add(lfvr_assets::LightFieldAssetPlugin)
            .add(lfvr_gaze::GazePlugin::default())
            .add(lfvr_refocus::RefocusPlugin)
            .add(lfvr_select::ViewSelectionPlugin)
            .add(lfvr_synth::ViewSynthesisPlugin)
            .add(lfvr_player::PlayerPlugin::default());
        #[cfg(feature = "panel")]
        let group = group.add(lfvr_player::PanelPlugin);
        group
    }
}

/// Everything an app or experiment script usually needs.
pub mod prelude {
    pub use crate::LightFieldPlugins;
    pub use crate::experiment::{
        ExperimentLog, ExperimentRow, GazeExperiment, GazeExperimentPlugin, GazeLog, GazeRow,
        PoseTraceExperiment, PoseTraceExperimentPlugin,
    };
    pub use crate::script::{ScriptPlugin, ScriptedRun};
    pub use lfvr_assets::prelude::*;
    pub use lfvr_gaze::prelude::*;
    pub use lfvr_player::prelude::*;
    pub use lfvr_refocus::prelude::*;
    pub use lfvr_select::prelude::*;
    pub use lfvr_synth::prelude::*;
}
