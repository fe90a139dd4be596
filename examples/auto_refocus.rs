//! Auto-refocus VR (thesis chapter 3): a light-field panorama around the viewer,
//! refocused live where the viewer looks.
//!
//! ```text
//! cargo run --release --example auto_refocus                 # built-in lab panorama
//! cargo run --release --example auto_refocus -- path/to/lytro_folder   # your own Lytro folder
//! cargo run --release --example auto_refocus -- --gaze 0.5,0.55 --frames 30 --screenshot out.png
//! cargo run --release --features xr --example auto_refocus -- --xr   # OpenXR headset, window fallback
//! ```
//!
//! Without a path it shows the built-in "lab" scene (ground-truth ray tracer, 7 x 7 views),
//! rendered on the first run and cached (`$LFVR_CACHE_DIR`, else `~/.cache/lfvr`). The mouse
//! pointer is the gaze: the depth under it picks the focal slice (a hit) or a viewport render
//! (a miss). Drag with the right mouse button or use the arrow keys to look around; the wheel
//! zooms; the panel sets N, eps, the mode, the focus and the gaze source. A light field
//! without a depth map (the Lytro capture) gets its disparity estimated from the views while it
//! loads (`lightfield::depth`, cached for the next run), so the gaze refocuses it too; `--slope`
//! focuses by slope instead.

use anyhow::{Result, bail};
use bevy::prelude::*;
use clap::Parser;
use lightfield_vr::app::{
    add_default_plugins, default_plugins, missing_display, parse_size, resolve_asset_path,
};
use lightfield_vr::lightfield::builtin::Builtin;
use lightfield_vr::lightfield::builtin::cached::cache_dir;
use lightfield_vr::prelude::*;
use std::path::PathBuf;

/// Command line of the example.
#[derive(Parser, Debug)]
#[command(about = "Gaze-driven auto-refocus of a light-field panorama")]
struct Args {
    /// A light field (manifest folder, HCI folder, Lytro folder or packed .lfvr file);
    /// default: the built-in lab panorama.
    path: Option<PathBuf>,
    /// Exit after this many frames, counted once the scene is ready.
    #[arg(long)]
    frames: Option<u32>,
    /// Save the last frame as a PNG (with --frames).
    #[arg(long, requires = "frames")]
    screenshot: Option<PathBuf>,
    /// Fail a --frames run that has not ended this many seconds after it started, saying
    /// what it was waiting for.
    #[arg(long, default_value_t = 600)]
    timeout: u64,
    /// Fix the gaze at normalised panorama coordinates `U,V` (0..1, left to right, top to
    /// bottom) instead of the mouse.
    #[arg(long, value_parser = parse_uv)]
    gaze: Option<Vec2>,
    /// Focus at this slope (Eq. 2.4 units, pixels per view step) instead of the gaze depth.
    #[arg(long, allow_hyphen_values = true)]
    slope: Option<f64>,
    /// Look in this direction at start: `YAW,PITCH` in degrees, MPEG's angles as everywhere in
    /// the suite (yaw positive to the left, pitch positive down).
    #[arg(long, value_parser = parse_uv, allow_hyphen_values = true)]
    look: Option<Vec2>,
    /// Run in an OpenXR headset (falls back to the window without a runtime).
    #[arg(long)]
    xr: bool,
    /// Take the gaze from a HID eye tracker (usage page 0x12): `any`, or `VID:PID` in hex
    /// (needs the `hid` feature; without a device the gaze stays on the mouse).
    #[arg(long)]
    hid: Option<String>,
    /// Window size `WxH` in pixels.
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    window: (u32, u32),
    /// Built-in panorama size `WxH` (only without a path).
    #[arg(long, default_value = "1536x768", value_parser = parse_size)]
    size: (u32, u32),
}

fn parse_uv(s: &str) -> Result<Vec2, String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected two numbers `A,B`, got `{s}`"))?;
    let p = |t: &str| {
        t.trim()
            .parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("`{t}` is not a number"))
    };
    Ok(Vec2::new(p(a)?, p(b)?))
}

/// The built-in panorama: the lab scene, 7 x 7 views, rendered once and cached (what a Bevy
/// app opens as `lfvr://lab/WxH`).
fn builtin_panorama(size: (u32, u32)) -> Result<PathBuf> {
    let item = Builtin::parse(&format!("lab/{}x{}", size.0, size.1))?;
    let path = item.cache_path(&cache_dir());
    if !path.exists() {
        eprintln!(
            "rendering {} into {} (first run only)",
            item.describe(),
            path.display()
        );
    }
    Ok(item.ensure()?.path().clone())
}

fn main() -> Result<()> {
    let args = Args::parse();
    // A clear error, before any work, instead of the window backend's panic. An OpenXR headset needs no desktop
    // window, but Bevy's renderer setup here does.
    if let Some(why) = missing_display(|k| std::env::var_os(k)) {
        bail!("{why}");
    }
    if let Some(g) = args.gaze
        && !((0.0..=1.0).contains(&g.x) && (0.0..=1.0).contains(&g.y))
    {
        bail!(
            "--gaze {},{}: both coordinates must be within 0..1",
            g.x,
            g.y
        );
    }
    let path = match &args.path {
        Some(p) => p.clone(),
        None => builtin_panorama(args.size)?,
    };
    let (path, root, name) = resolve_asset_path(&path, "light-field file or folder")?;

    let mut app = App::new();
    let defaults = default_plugins(
        &root,
        format!("auto-refocus: {}", path.display()),
        args.window,
        args.frames.is_some(),
    );
    add_default_plugins(&mut app, defaults, args.xr, args.frames.is_some());
    app.add_plugins((AutoRefocusPlugins, ScriptPlugin))
        .insert_resource(ScriptedRun {
            frames: args.frames,
            screenshot: args.screenshot.clone(),
            timeout: std::time::Duration::from_secs(args.timeout),
        })
        .insert_resource(ClearColor(Color::BLACK));
    if let Some(g) = args.gaze {
        app.insert_resource(GazeSettings {
            source: GazeSource::Fixed(g),
        });
    }
    if let Some(slope) = args.slope {
        if !slope.is_finite() {
            bail!("--slope {slope}: must be a finite number");
        }
        app.insert_resource(RefocusSettings {
            focus: FocusControl::Slope(slope),
            ..default()
        });
    }
    if let Some(filter) = &args.hid {
        add_hid(&mut app, filter)?;
    }
    let look = args.look.unwrap_or(Vec2::ZERO);
    app.add_systems(
        Startup,
        move |mut commands: Commands, server: Res<AssetServer>| {
            let handle = server.load::<LightFieldPanorama>(name.clone());
            commands.insert_resource(ActivePanorama(handle));
        },
    )
    .add_systems(
        PostStartup,
        (move |mut cams: Query<(&mut PlayerCamera, &mut Transform)>| {
            for (mut cam, mut t) in &mut cams {
                cam.yaw_deg = look.x;
                cam.pitch_deg = look.y.clamp(-89.0, 89.0);
                t.rotation = cam.rotation();
            }
        })
        .after(PlayerSystems::Head),
    );
    match app.run() {
        AppExit::Success => Ok(()),
        AppExit::Error(code) => std::process::exit(code.get() as i32),
    }
}

#[cfg(feature = "hid")]
fn add_hid(app: &mut App, filter: &str) -> Result<()> {
    use anyhow::Context;
    use lightfield_vr::lfvr_gaze::hid::DeviceFilter;
    use lightfield_vr::lfvr_gaze::{HidGazePlugin, HidGazeSettings};
    let filter = if filter == "any" {
        DeviceFilter::default()
    } else {
        DeviceFilter::parse(filter).with_context(|| format!("--hid {filter}"))?
    };
    app.add_plugins(HidGazePlugin {
        settings: HidGazeSettings { filter },
    });
    Ok(())
}

#[cfg(not(feature = "hid"))]
fn add_hid(_app: &mut App, _filter: &str) -> Result<()> {
    warn!(
        "this build has no `hid` feature (cargo run --features hid ...): the gaze stays on the mouse"
    );
    Ok(())
}
