//! The suite's built-in data as an asset source: `lfvr://lab` (the lab light-field panorama)
//! and `lfvr://museum` (the Museum-like multi-view dataset), beside the app's own `assets/`.
//!
//! [`BuiltinDataPlugin`] registers the `lfvr` asset source. Bevy reads its asset sources when
//! its `AssetPlugin` is built, so the plugin goes before `DefaultPlugins`:
//!
//! ```no_run
//! use bevy::prelude::*;
//! use lfvr_assets::{ActivePanorama, BuiltinDataPlugin, LightFieldAssetPlugin, LightFieldPanorama};
//!
//! fn open(mut commands: Commands, server: Res<AssetServer>) {
//!     let lab: Handle<LightFieldPanorama> = server.load("lfvr://lab");
//!     commands.insert_resource(ActivePanorama(lab));
//! }
//! App::new()
//!     .add_plugins((BuiltinDataPlugin::default(), DefaultPlugins, LightFieldAssetPlugin))
//!     .add_systems(Startup, open)
//!     .run();
//! ```
//!
//! The names, their sizes and their defaults are the core's ([`Builtin`]): `lab`, `lab/WxH`,
//! `museum`, `museum/SCALE`. An item missing from the cache is rendered by the ground-truth ray
//! tracer on the loader's task the first time it is loaded (seconds to minutes, logged), then
//! read from the cache.

use bevy::asset::io::{AssetReader, AssetReaderError, AssetSourceBuilder, PathStream, VecReader};
use bevy::prelude::*;
use lightfield::LfError;
use lightfield::builtin::Builtin;
use std::path::{Path, PathBuf};

/// The name of the built-in data's asset source: `lfvr://NAME`.
pub const BUILTIN_SOURCE: &str = "lfvr";

/// Registers the `lfvr://` asset source of the built-in data (see the module docs). Add it
/// before `AssetPlugin` (`DefaultPlugins`).
#[derive(Clone, Debug, Default)]
pub struct BuiltinDataPlugin {
    /// The cache folder the items are rendered into and read from (`None`: the suite's cache,
    /// [`lightfield::builtin::cached::cache_dir`]: `$LFVR_CACHE_DIR`, else `~/.cache/lfvr`).
    pub cache: Option<PathBuf>,
}

/// Where the built-in data is cached (inserted by [`BuiltinDataPlugin`]; the loaders read it).
#[derive(Resource, Clone, Debug, PartialEq, Eq)]
pub struct BuiltinDataCache(pub PathBuf);

impl Plugin for BuiltinDataPlugin {
    fn build(&self, app: &mut App) {
        if app.world().contains_resource::<AssetServer>() {
            panic!(
                "BuiltinDataPlugin (lfvr_assets) must be added before AssetPlugin, which \
                 DefaultPlugins adds: Bevy reads its asset sources when AssetPlugin is built, \
                 e.g. `app.add_plugins((BuiltinDataPlugin::default(), DefaultPlugins, ...))`"
            );
        }
        let cache = self
            .cache
            .clone()
            .unwrap_or_else(lightfield::builtin::cached::cache_dir);
        app.insert_resource(BuiltinDataCache(cache))
            .register_asset_source(
                BUILTIN_SOURCE,
                AssetSourceBuilder::new(|| Box::new(BuiltinReader)),
            );
    }
}

/// The reader of the `lfvr` source. The loaders find (or render) an item's files themselves,
/// as they do for folders on disk, so it hands them no bytes.
struct BuiltinReader;

impl AssetReader for BuiltinReader {
    async fn read<'a>(&'a self, _path: &'a Path) -> Result<VecReader, AssetReaderError> {
        Ok(VecReader::new(Vec::new()))
    }

    async fn read_meta<'a>(&'a self, path: &'a Path) -> Result<VecReader, AssetReaderError> {
        Err(AssetReaderError::NotFound(path.to_path_buf()))
    }

    async fn read_directory<'a>(
        &'a self,
        path: &'a Path,
    ) -> Result<Box<PathStream>, AssetReaderError> {
        Err(AssetReaderError::NotFound(path.to_path_buf()))
    }

    async fn is_directory<'a>(&'a self, _path: &'a Path) -> Result<bool, AssetReaderError> {
        Ok(false)
    }
}

/// The file or folder of the built-in item `name` in `cache`, rendered first if it is not
/// there; `light_field` says which kind the loader asking for it loads.
pub(crate) fn resolve(name: &Path, light_field: bool, cache: &Path) -> Result<PathBuf, LfError> {
    let text = name.to_string_lossy();
    let item = Builtin::parse(&text)?;
    if item.is_light_field() != light_field {
        return Err(LfError::Invalid(format!(
            "{BUILTIN_SOURCE}://{text} is {}: load it as {}",
            if item.is_light_field() {
                "a light field"
            } else {
                "a multi-view dataset"
            },
            if item.is_light_field() {
                "a LightFieldPanorama"
            } else {
                "a MultiViewDataset"
            }
        )));
    }
    let path = item.cache_path(cache);
    if !path.exists() {
        info!(
            "rendering {} into {} (first use only)",
            item.describe(),
            path.display()
        );
    }
    Ok(item.ensure_in(cache)?.path().clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LightFieldAssetPlugin, LightFieldPanorama, MultiViewDataset};
    use bevy::asset::LoadState;
    use lightfield::test_support::TempDir;

    /// Loads `path` as an `A` in an app with the built-in source cached in `cache`; the asset's
    /// load state once it is loaded or failed.
    fn load<A: Asset>(cache: &Path, path: &'static str) -> (App, Handle<A>, LoadState) {
        let mut app = App::new();
        app.add_plugins((
            BuiltinDataPlugin {
                cache: Some(cache.to_path_buf()),
            },
            MinimalPlugins,
            AssetPlugin::default(),
        ))
        .init_asset::<Image>()
        .add_plugins(LightFieldAssetPlugin);
        app.finish();
        app.cleanup();
        let server = app.world().resource::<AssetServer>().clone();
        let handle: Handle<A> = server.load(path);
        // A deadline, not a frame count: the first load renders the item.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
        let state = loop {
            app.update();
            match server.load_state(&handle) {
                s @ (LoadState::Loaded | LoadState::Failed(_)) => break s,
                _ if std::time::Instant::now() > deadline => panic!("{path}: still loading"),
                _ => std::thread::sleep(std::time::Duration::from_millis(5)),
            }
        };
        (app, handle, state)
    }

    #[test]
    fn builtin_items_load_by_name_and_bad_names_say_what_exists() {
        let cache = TempDir::new("assets-builtin");
        let (app, handle, state) = load::<LightFieldPanorama>(cache.path(), "lfvr://lab/32x16");
        assert!(matches!(state, LoadState::Loaded), "{state:?}");
        let pano = app.world().resource::<Assets<LightFieldPanorama>>();
        let info = &pano.get(&handle).unwrap().info;
        assert_eq!((info.width, info.height, info.grid.len()), (32, 16, 49));
        let (app, handle, state) = load::<MultiViewDataset>(cache.path(), "lfvr://museum/0.015625");
        assert!(matches!(state, LoadState::Loaded), "{state:?}");
        let datasets = app.world().resource::<Assets<MultiViewDataset>>();
        assert_eq!(datasets.get(&handle).unwrap().views.len(), 24);
        for (path, says) in [
            ("lfvr://garden", "no such item"),
            (
                "lfvr://museum/0.015625",
                "is a multi-view dataset: load it as a MultiViewDataset",
            ),
        ] {
            let (_, _, state) = load::<LightFieldPanorama>(cache.path(), path);
            let LoadState::Failed(e) = state else {
                panic!("{path}: {state:?}")
            };
            assert!(e.to_string().contains(says), "{path}: {e}");
        }
    }

    #[test]
    #[should_panic(expected = "must be added before AssetPlugin")]
    fn the_source_after_the_asset_plugin_says_where_it_goes() {
        App::new().add_plugins((AssetPlugin::default(), BuiltinDataPlugin::default()));
    }
}
