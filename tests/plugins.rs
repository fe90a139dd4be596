//! The suite's plugins in a Bevy developer's own app, without a GPU: each plugin names the
//! plugins it needs when one is missing, the plugin groups bring everything each of their
//! plugins needs, and settings the app inserted first are kept.

use bevy::prelude::*;
use lightfield_vr::lfvr_assets::LightFieldAssetPlugin;
use lightfield_vr::lfvr_gaze::{GazePlugin, GazeSettings, GazeSource};
use lightfield_vr::lfvr_player::PlayerPlugin;
use lightfield_vr::lfvr_refocus::RefocusPlugin;
use lightfield_vr::lfvr_select::ViewSelectionPlugin;
use lightfield_vr::lfvr_synth::ViewSynthesisPlugin;
use std::panic::AssertUnwindSafe;

/// A windowless app with the asset server and `add`'s plugins, finished (the point at which
/// the plugins check what they need); the panic message, if finishing panicked.
fn finish(add: impl FnOnce(&mut App)) -> Option<String> {
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
        let mut app = App::new();
        app.add_plugins((MinimalPlugins, AssetPlugin::default()));
        add(&mut app);
        app.finish();
    }));
    result.err().map(|e| {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
}

/// Adds plugins to an app.
type AddPlugins = Box<dyn FnOnce(&mut App)>;

#[test]
fn a_missing_plugin_is_named_with_the_plugin_that_needs_it() {
    #[cfg_attr(not(feature = "panel"), allow(unused_mut))]
    let mut cases: Vec<(&str, AddPlugins, &[&str])> = vec![
        (
            "GazePlugin (lfvr_gaze) needs",
            Box::new(|app| {
                app.add_plugins(GazePlugin::default());
            }),
            &["LightFieldAssetPlugin (lfvr_assets)"],
        ),
        (
            "RefocusPlugin (lfvr_refocus) needs",
            Box::new(|app| {
                app.add_plugins((LightFieldAssetPlugin, RefocusPlugin));
            }),
            &["GazePlugin (lfvr_gaze)"],
        ),
        (
            "ViewSelectionPlugin (lfvr_select) needs",
            Box::new(|app| {
                app.add_plugins(ViewSelectionPlugin);
            }),
            &["LightFieldAssetPlugin (lfvr_assets)"],
        ),
        (
            "ViewSynthesisPlugin (lfvr_synth) needs",
            Box::new(|app| {
                app.add_plugins((LightFieldAssetPlugin, ViewSynthesisPlugin));
            }),
            &["ViewSelectionPlugin (lfvr_select)"],
        ),
        (
            "PlayerPlugin (lfvr_player) needs",
            Box::new(|app| {
                app.add_plugins(PlayerPlugin::default());
            }),
            &["LightFieldAssetPlugin (lfvr_assets)"],
        ),
    ];
    #[cfg(feature = "panel")]
    cases.push((
        "PanelPlugin (lfvr_player) needs",
        Box::new(|app| {
            app.add_plugins(lightfield_vr::lfvr_player::PanelPlugin);
        }),
        &[
            "EguiPlugin (bevy_egui)",
            "GazePlugin (lfvr_gaze)",
            "RefocusPlugin (lfvr_refocus)",
            "PlayerPlugin (lfvr_player)",
        ],
    ));
    for (plugin, add, missing) in cases {
        let message = finish(add).unwrap_or_else(|| panic!("{plugin}: no panic"));
        assert!(message.starts_with(plugin), "{message}");
        for m in missing {
            assert!(message.contains(m), "{plugin}: {m} not named: {message}");
        }
    }
}

/// With its dependencies, in any order, a plugin finishes: the check runs when every plugin
/// has been built.
#[test]
fn dependencies_added_after_the_plugin_count() {
    assert_eq!(
        finish(|app| {
            app.add_plugins((
                ViewSynthesisPlugin,
                ViewSelectionPlugin,
                GazePlugin::default(),
                LightFieldAssetPlugin,
            ));
        }),
        None
    );
}

/// Gaze settings the app inserted before adding the plugins are the app's: the plugin's own
/// start-up source does not overwrite them.
#[test]
fn gaze_settings_inserted_first_are_kept() {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, AssetPlugin::default()))
        .insert_resource(GazeSettings {
            source: GazeSource::Head,
        })
        .add_plugins((LightFieldAssetPlugin, GazePlugin::default()));
    assert_eq!(
        app.world().resource::<GazeSettings>().source,
        GazeSource::Head
    );
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, AssetPlugin::default()))
        .add_plugins((
            LightFieldAssetPlugin,
            GazePlugin {
                source: GazeSource::Fixed(Vec2::new(0.25, 0.5)),
            },
        ));
    assert_eq!(
        app.world().resource::<GazeSettings>().source,
        GazeSource::Fixed(Vec2::new(0.25, 0.5))
    );
}

/// Each plugin group brings what each of its plugins needs (here without the panels, whose
/// egui needs a window: `.disable` works as it does on `DefaultPlugins`).
#[test]
fn each_plugin_group_is_complete() {
    use bevy::app::PluginGroupBuilder;
    use lightfield_vr::{AutoRefocusPlugins, LightFieldPlugins, ThreeDofPlugins};
    #[cfg(feature = "panel")]
    use lightfield_vr::{
        bevy_egui::EguiPlugin, lfvr_player::PanelPlugin, lfvr_synth::ThreeDofPanelPlugin,
    };
    #[cfg(feature = "panel")]
    let groups: [PluginGroupBuilder; 3] = [
        AutoRefocusPlugins
            .build()
            .disable::<EguiPlugin>()
            .disable::<PanelPlugin>(),
        ThreeDofPlugins
            .build()
            .disable::<EguiPlugin>()
            .disable::<ThreeDofPanelPlugin>(),
        LightFieldPlugins
            .build()
            .disable::<EguiPlugin>()
            .disable::<PanelPlugin>(),
    ];
    #[cfg(not(feature = "panel"))]
    let groups: [PluginGroupBuilder; 3] = [
        AutoRefocusPlugins.build(),
        ThreeDofPlugins.build(),
        LightFieldPlugins.build(),
    ];
    for group in groups {
        assert_eq!(
            finish(|app| {
                app.add_plugins(group);
            }),
            None
        );
    }
    // Without the egui plugin the panel says what to add.
    #[cfg(feature = "panel")]
    {
        let message = finish(|app| {
            app.add_plugins(AutoRefocusPlugins.build().disable::<EguiPlugin>());
        })
        .expect("the panel needs egui");
        assert!(
            message.starts_with("PanelPlugin (lfvr_player) needs EguiPlugin (bevy_egui):"),
            "{message}"
        );
    }
}
