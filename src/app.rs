//! What the suite's examples, and apps built like them, share: the plugin set with or without
//! an OpenXR headset, a file as an asset path, and window-size arguments.

use bevy::app::PluginGroupBuilder;
use bevy::prelude::*;
use std::path::{Path, PathBuf};

/// Adds `defaults` (Bevy's default plugins, configured by [`default_plugins`] with the same
/// `scripted`) to `app`, for an OpenXR headset when `xr` is set (`lfvr_player::xr`: without a
/// runtime the app falls back to the window with a logged reason), or for the desktop window.
#[cfg(feature = "xr")]
pub fn add_default_plugins(app: &mut App, defaults: PluginGroupBuilder, xr: bool, scripted: bool) {
    if xr {
        // Before bevy_mod_openxr looks for the loader: with only the versioned
        // libopenxr_loader.so.1 installed, this re-runs the program with it linked.
        let note = lfvr_player::xr::loader::ensure_loader_findable();
        app.add_plugins(lfvr_player::xr::xr_plugins(defaults, scripted))
            .add_plugins(lfvr_player::xr::XrPlayerPlugin)
            .add_systems(Startup, move || note.log());
    } else {
        app.add_plugins(defaults);
    }
}

/// Adds `defaults` for the desktop window (this build has no `xr` feature; asking for a
/// headset logs why it falls back).
#[cfg(not(feature = "xr"))]
pub fn add_default_plugins(app: &mut App, defaults: PluginGroupBuilder, xr: bool, scripted: bool) {
    let _ = scripted;
    if xr {
        warn!("this build has no `xr` feature: falling back to the desktop window");
    }
    app.add_plugins(defaults);
}

/// Why a window cannot open here, if it cannot: on Linux and the BSDs a window needs an X11
/// (`DISPLAY`) or Wayland (`WAYLAND_DISPLAY`) display, and Bevy's window backend panics without
/// one. `var` reads the environment (`std::env::var_os` in an app). `None` on other systems.
pub fn missing_display(var: impl Fn(&str) -> Option<std::ffi::OsString>) -> Option<String> {
    if !cfg!(any(
        target_os = "linux",
        target_os = "freebsd",
        target_os = "openbsd",
        target_os = "netbsd",
        target_os = "dragonfly"
    )) {
        return None;
    }
    let set = |k: &str| var(k).is_some_and(|v| !v.is_empty());
    if set("DISPLAY") || set("WAYLAND_DISPLAY") {
        return None;
    }
    Some(
        "no display to open a window on (neither DISPLAY nor WAYLAND_DISPLAY is set): run it in a \
         desktop session, or under a virtual X server (`xvfb-run -a cargo run ...`); the \
         experiment_* examples run without a window"
            .into(),
    )
}

/// Bevy's default plugins for a scene opened from `asset_root`: the asset folder there, one
/// window of `window` pixels titled `title` that ends the app when closed, and with `scripted`
/// (a `--frames` run) every pipeline compiled before its first frame.
pub fn default_plugins(
    asset_root: &Path,
    title: String,
    window: (u32, u32),
    scripted: bool,
) -> PluginGroupBuilder {
    use bevy::render::RenderPlugin;
    use bevy::window::{ExitCondition, WindowResolution};
    DefaultPlugins
        .set(AssetPlugin {
            file_path: asset_root.display().to_string(),
            ..default()
        })
        .set(WindowPlugin {
            primary_window: Some(Window {
                title,
                resolution: WindowResolution::new(window.0, window.1),
                ..default()
            }),
            exit_condition: ExitCondition::OnPrimaryClosed,
            ..default()
        })
        .set(RenderPlugin {
            synchronous_pipeline_compilation: scripted,
            ..default()
        })
}

/// A file or folder the user named (`what` says what it should be, for the error), resolved:
/// its canonical path, and its asset folder and asset path ([`asset_root_and_path`]).
pub fn resolve_asset_path(path: &Path, what: &str) -> anyhow::Result<(PathBuf, PathBuf, String)> {
    use anyhow::Context;
    if !path.exists() {
        anyhow::bail!("{}: no such {what}", path.display());
    }
    let path = std::fs::canonicalize(path)
        .with_context(|| format!("{}: cannot resolve the path", path.display()))?;
    let (root, name) = asset_root_and_path(&path)?;
    Ok((path, root, name))
}

/// The asset folder and asset path of a file or folder outside any asset folder: its parent
/// folder (to be `AssetPlugin::file_path`) and its name.
pub fn asset_root_and_path(path: &Path) -> anyhow::Result<(PathBuf, String)> {
    use anyhow::Context;
    let root = path
        .parent()
        .with_context(|| format!("{}: needs a parent folder", path.display()))?;
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .with_context(|| format!("{}: the name is not valid UTF-8", path.display()))?;
    Ok((root.to_path_buf(), name.to_string()))
}

/// Parses `WxH` (two positive integers), for window and image sizes on command lines.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (a, b) = s
        .split_once('x')
        .ok_or_else(|| format!("expected `WxH`, got `{s}`"))?;
    let p = |t: &str| {
        t.trim()
            .parse::<u32>()
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| format!("`{t}` is not a positive integer"))
    };
    Ok((p(a)?, p(b)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_needs_a_display() {
        use std::ffi::OsString;
        let none = |_: &str| None::<OsString>;
        let x11 = |k: &str| (k == "DISPLAY").then(|| OsString::from(":0"));
        let wayland = |k: &str| (k == "WAYLAND_DISPLAY").then(|| OsString::from("wayland-0"));
        let empty = |k: &str| (k == "DISPLAY").then(OsString::new);
        if cfg!(target_os = "linux") {
            let why = missing_display(none).expect("no display");
            assert!(why.contains("DISPLAY") && why.contains("xvfb-run"), "{why}");
            assert!(missing_display(empty).is_some());
        }
        assert_eq!(missing_display(x11), None);
        assert_eq!(missing_display(wayland), None);
    }

    #[test]
    fn sizes_and_asset_paths() {
        assert_eq!(parse_size("640x480"), Ok((640, 480)));
        for bad in ["640", "0x480", "ax480", "640x-1"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
        let (root, name) = asset_root_and_path(Path::new("/data/museum")).unwrap();
        assert_eq!((root, name.as_str()), (PathBuf::from("/data"), "museum"));
        assert!(asset_root_and_path(Path::new("/")).is_err());
        let e = resolve_asset_path(Path::new("/nonexistent/museum"), "dataset folder")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/nonexistent/museum: no such dataset folder"),
            "{e}"
        );
        let (p, root, name) = resolve_asset_path(Path::new("/tmp/."), "folder").unwrap();
        assert_eq!((root.join(&name)), p);
    }
}
