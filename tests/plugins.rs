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

/// The settings are registered for reflection, as Bevy's own are: an inspector, a scene or the
/// remote protocol finds each by its type path and edits its fields (nested ones too, in the
/// core's types) by path, and the plugins see the change.
#[test]
fn settings_are_reflected_and_edited_by_path() {
    use bevy::reflect::{GetPath, PartialReflect};
    use lightfield_vr::LightFieldPlugins;
    use lightfield_vr::lfvr_player::PlayerSettings;
    use lightfield_vr::lfvr_refocus::RefocusSettings;
    use lightfield_vr::lfvr_select::{HeadPose, ViewSelectionSettings};
    use lightfield_vr::lfvr_synth::ViewSynthesisSettings;
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, AssetPlugin::default()));
    #[cfg(feature = "panel")]
    app.add_plugins(
        LightFieldPlugins
            .build()
            .disable::<lightfield_vr::bevy_egui::EguiPlugin>()
            .disable::<lightfield_vr::lfvr_player::PanelPlugin>(),
    );
    #[cfg(not(feature = "panel"))]
    app.add_plugins(LightFieldPlugins);
    app.finish();
    let edits: Vec<(&str, &str, Box<dyn PartialReflect>)> = vec![
        (
            "lfvr_refocus::RefocusSettings",
            "cache_size",
            Box::new(7usize),
        ),
        (
            "lfvr_refocus::RefocusSettings",
            "filter.accommodation_s",
            Box::new(0.25f64),
        ),
        (
            "lfvr_select::ViewSelectionSettings",
            "hole_filter.kernel",
            Box::new(7usize),
        ),
        ("lfvr_select::HeadPose", "0.position.y", Box::new(0.1f64)),
        (
            "lfvr_synth::ViewSynthesisSettings",
            "synth.blending_factor",
            Box::new(3.0f64),
        ),
        (
            "lfvr_player::PlayerSettings",
            "move_m_per_s",
            Box::new(0.5f32),
        ),
        (
            "lfvr_gaze::GazeSettings",
            "source",
            Box::new(GazeSource::Head),
        ),
        // The state an inspector shows: the refocus, the selection and the synthesis.
        (
            "lfvr_refocus::RefocusState",
            "stats.requests",
            Box::new(3u64),
        ),
        ("lfvr_select::ViewSelection", "coverage", Box::new(0.5f64)),
        (
            "lfvr_synth::ViewSynthesis",
            "latency_frames",
            Box::new(2u32),
        ),
        ("lfvr_assets::ViewerEyes", "ipd_m", Box::new(Some(0.065f64))),
    ];
    let registry = app.world().resource::<AppTypeRegistry>().clone();
    let registry = registry.read();
    let world = app.world_mut();
    for (type_path, path, value) in edits {
        let registration = registry
            .get_with_type_path(type_path)
            .unwrap_or_else(|| panic!("{type_path} is not registered"));
        assert!(
            registration.data::<ReflectResource>().is_some(),
            "{type_path} is not reflected as a resource"
        );
        let component = registration.data::<ReflectComponent>().unwrap();
        let id = world
            .components()
            .get_id(registration.type_id())
            .unwrap_or_else(|| panic!("{type_path} is not in the world"));
        let entity = world.resource_entities().get(id).unwrap();
        let mut settings = component.reflect_mut(world.entity_mut(entity)).unwrap();
        settings
            .reflect_path_mut(path)
            .unwrap_or_else(|e| panic!("{type_path}: {path}: {e}"))
            .try_apply(value.as_ref())
            .unwrap_or_else(|e| panic!("{type_path}: {path}: {e}"));
    }
    let world = app.world();
    let refocus = world.resource::<RefocusSettings>();
    assert_eq!(
        (refocus.cache_size, refocus.filter.accommodation_s),
        (7, 0.25)
    );
    assert_eq!(
        world.resource::<ViewSelectionSettings>().hole_filter.kernel,
        7
    );
    assert_eq!(world.resource::<HeadPose>().0.position.y, 0.1);
    assert_eq!(
        world
            .resource::<ViewSynthesisSettings>()
            .synth
            .blending_factor,
        3.0
    );
    assert_eq!(world.resource::<PlayerSettings>().move_m_per_s, 0.5);
    assert_eq!(world.resource::<GazeSettings>().source, GazeSource::Head);
    assert_eq!(
        world
            .resource::<lightfield_vr::lfvr_refocus::RefocusState>()
            .stats
            .requests,
        3
    );
    assert_eq!(
        world
            .resource::<lightfield_vr::lfvr_select::ViewSelection>()
            .coverage,
        0.5
    );
    assert_eq!(
        world
            .resource::<lightfield_vr::lfvr_synth::ViewSynthesis>()
            .latency_frames,
        2
    );
    assert_eq!(
        world
            .resource::<lightfield_vr::lfvr_assets::ViewerEyes>()
            .ipd_m,
        Some(0.065)
    );
    // The viewer's head and the player's camera are reflected components.
    for type_path in [
        "lfvr_gaze::GazeHead",
        "lfvr_player::PlayerCamera",
        "lfvr_assets::EyeView",
    ] {
        let registration = registry.get_with_type_path(type_path).unwrap();
        assert!(
            registration.data::<ReflectComponent>().is_some(),
            "{type_path}"
        );
    }
}
