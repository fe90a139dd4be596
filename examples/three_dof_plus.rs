//! 3DoF+ VR (thesis chapter 4): move your head inside a camera array's multi-view + depth
//! capture. The selector picks the reference views for the head pose (greedy max coverage with
//! temporal coherence, thesis Alg. 2), the synthesizer blends them into the view at that pose
//! (RVS-style), and the player shows it around the viewer.
//!
//! ```text
//! cargo run --release --example three_dof_plus                      # built-in Museum-like rig
//! cargo run --release --example three_dof_plus -- path/to/dataset   # any MPEG dataset folder or camera JSON
//! cargo run --release --example three_dof_plus -- --pose 0.1,0,0,30,0,0 --frames 5 --screenshot out.png
//! cargo run --release --example three_dof_plus -- --trace assets/traces/museum_walk.csv
//! cargo run --release --example three_dof_plus -- --dof-mm 20   # focus where the mouse points
//! cargo run --release --features xr --example three_dof_plus -- --xr   # a headset: a view per eye
//! ```
//!
//! Without a path it opens the built-in Museum-like rig (24 outward-facing 180-degree cameras
//! around a gallery, rendered by the ground-truth ray tracer on the first run and cached in
//! `$LFVR_CACHE_DIR`, else `~/.cache/lfvr`). `W A S D` move the head, `R F` raise and lower it,
//! a right-button drag or the arrow keys turn it; the panel sets the algorithm, `k`, `d`, the
//! re-selection thresholds and the synthesis, and shows the selected views, their coverage, a
//! mask preview and the times. Leaving the captured volume (the box of the rig's camera
//! positions) is logged and shown in the panel. Poses are MPEG's, as `lfvr select --pose`
//! takes them: metres from the rig centre (`x` forward, `y` left, `z` up) and degrees (yaw
//! positive to the left, pitch positive down).

use anyhow::{Result, bail};
use bevy::prelude::*;
use clap::Parser;
use lightfield_vr::app::{
    add_default_plugins, default_plugins, missing_display, parse_size, resolve_asset_path,
};
use lightfield_vr::lightfield::builtin::Builtin;
use lightfield_vr::lightfield::builtin::cached::cache_dir;
use lightfield_vr::lightfield::pose::Pose;
use lightfield_vr::lightfield::select::{Algorithm, MASK_RATIOS};
use lightfield_vr::lightfield::synth::focus::DepthOfField;
use lightfield_vr::prelude::*;
use std::path::PathBuf;

/// Command line of the example.
#[derive(Parser, Debug)]
#[command(about = "3DoF+ view selection and synthesis around the viewer's head")]
struct Args {
    /// An MPEG dataset folder (cameras.json with TMIV-named YUV textures and depth maps) or its
    /// camera file; default: the built-in Museum-like rig.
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
    /// Head pose at start `X,Y,Z,YAW,PITCH,ROLL` (metres from the rig centre and degrees, MPEG
    /// axes, as `lfvr select --pose`).
    #[arg(long, allow_hyphen_values = true)]
    pose: Option<Pose>,
    /// Replay an RVS pose-trace CSV, one row per frame (the head follows it, then stays).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Selection algorithm: coherent (greedy with temporal coherence), greedy, importance,
    /// optimal, geometry or all.
    #[arg(long, default_value = "coherent")]
    algo: String,
    /// An offline table (`lfvr offline build`): the set of the grid viewpoint nearest to the
    /// head, instead of selecting live (`--algo` where the table has no set).
    #[arg(long)]
    offline: Option<PathBuf>,
    /// Views per set.
    #[arg(short, default_value_t = lightfield_vr::lightfield::select::DEFAULT_VIEWS)]
    k: usize,
    /// Mask down-sampling ratio (1, 2, 4, 8 or 16).
    #[arg(short, default_value_t = lightfield_vr::lightfield::select::RECOMMENDED_RATIO)]
    d: usize,
    /// Built-in dataset scale (1 = the rig's 2048x2048 views; only without a path).
    #[arg(long, default_value_t = 0.25)]
    scale: f64,
    /// Dataset frame (sequences).
    #[arg(long, default_value_t = 0)]
    frame: u32,
    /// Gaze-contingent depth of field with this pupil diameter in millimetres (focus at the
    /// synthesized depth under the gaze: the mouse pointer, or the view's centre).
    #[arg(long)]
    dof_mm: Option<f64>,
    /// Synthesize on the GPU (render-world passes) instead of the CPU task pool.
    #[arg(long, conflicts_with = "dof_mm")]
    gpu: bool,
    /// Run in an OpenXR headset (falls back to the window without a runtime); the view is
    /// synthesized per eye (`--ipd-mm`).
    #[arg(long)]
    xr: bool,
    /// Synthesize a view per eye, the eyes this far apart in millimetres [default with --xr:
    /// 63, the adult mean; without: one view at the head]. In a headset the runtime's own eye
    /// distance is used instead. The window shows the left eye's; in a headset each eye sees
    /// its own.
    #[arg(long)]
    ipd_mm: Option<f64>,
    /// Window size `WxH` in pixels.
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    window: (u32, u32),
}

fn algorithm(name: &str) -> Result<Algorithm> {
    Ok(match name {
        "coherent" => Algorithm::COHERENT,
        "greedy" => Algorithm::Greedy,
        "importance" => Algorithm::Importance,
        "optimal" => Algorithm::Optimal,
        "geometry" => Algorithm::GEOMETRY,
        "all" => Algorithm::All,
        other => {
            bail!("--algo {other}: expected coherent, greedy, importance, optimal, geometry or all")
        }
    })
}

/// The built-in dataset: the Museum-like rig in the museum scene, rendered once and cached
/// (what a Bevy app opens as `lfvr://museum/SCALE`).
fn builtin_dataset(scale: f64) -> Result<PathBuf> {
    if !(scale > 0.0 && scale <= 1.0) {
        bail!("--scale {scale}: must be in (0, 1]");
    }
    let item = Builtin::Museum { scale };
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
    let algo = algorithm(&args.algo)?;
    if !MASK_RATIOS.contains(&args.d) {
        bail!("-d {}: must be one of {MASK_RATIOS:?}", args.d);
    }
    if !(1..=64).contains(&args.k) {
        bail!("-k {}: must be from 1 to 64", args.k);
    }
    let trace = match &args.trace {
        Some(p) => {
            let poses = lightfield_vr::lightfield::trace::read_pose_trace(p)?;
            if poses.is_empty() {
                bail!("{}: the pose trace has no rows", p.display());
            }
            poses
        }
        None => Vec::new(),
    };
    let path = match &args.path {
        Some(p) => p.clone(),
        None => builtin_dataset(args.scale)?,
    };
    let (path, root, name) = resolve_asset_path(&path, "dataset folder or camera file")?;

    let mut app = App::new();
    let defaults = default_plugins(
        &root,
        format!("3DoF+: {}", path.display()),
        args.window,
        args.frames.is_some(),
    );
    add_default_plugins(&mut app, defaults, args.xr, args.frames.is_some());
    app.add_plugins((ThreeDofPlugins, ScriptPlugin))
        .insert_resource(ScriptedRun {
            frames: args.frames,
            screenshot: args.screenshot.clone(),
            timeout: std::time::Duration::from_secs(args.timeout),
        })
        .insert_resource(ClearColor(Color::BLACK))
        .insert_resource(ViewSelectionSettings {
            algorithm: algo,
            k: args.k,
            d: args.d,
            offline: match &args.offline {
                Some(p) => Some(std::sync::Arc::new(
                    lightfield_vr::lightfield::select::offline::OfflineTable::read(p)?,
                )),
                None => None,
            },
            stereo_ipd_m: match args.ipd_mm {
                Some(mm) if !(mm.is_finite() && mm > 0.0 && mm <= 100.0) => {
                    bail!("--ipd-mm {mm}: must be in (0, 100]")
                }
                Some(mm) => Some(mm * 1e-3),
                None => args
                    .xr
                    .then_some(lightfield_vr::lightfield::pose::DEFAULT_IPD_M),
            },
            ..default()
        });
    if args.gpu {
        app.insert_resource(ViewSynthesisSettings {
            gpu: true,
            ..default()
        });
    }
    if let Some(mm) = args.dof_mm {
        if !(mm.is_finite() && mm > 0.0 && mm <= 100.0) {
            bail!("--dof-mm {mm}: must be in (0, 100]");
        }
        app.insert_resource(ViewSynthesisSettings {
            depth_of_field: Some(DepthOfField {
                aperture_m: mm * 1e-3,
                ..default()
            }),
            ..default()
        });
    }
    let frame = args.frame;
    app.add_systems(
        Startup,
        move |mut commands: Commands, server: Res<AssetServer>| {
            let handle = server
                .load_builder()
                .with_settings(move |s: &mut MultiViewLoaderSettings| s.frame = frame)
                .load::<MultiViewDataset>(name.clone());
            commands.insert_resource(ActiveDataset(handle));
        },
    );
    let start = trace.first().copied().or(args.pose).unwrap_or_default();
    app.add_systems(
        PostStartup,
        (move |mut heads: Query<(&mut Transform, Option<&mut PlayerCamera>), With<GazeHead>>| {
            for (mut t, cam) in &mut heads {
                set_head(&mut t, cam, &start);
            }
        })
        .after(PlayerSystems::Head),
    );
    if !trace.is_empty() {
        app.insert_resource(Replay(trace))
            .add_systems(Update, replay);
    }
    match app.run() {
        AppExit::Success => Ok(()),
        AppExit::Error(code) => std::process::exit(code.get() as i32),
    }
}

/// Puts the head at `pose` (the desktop camera keeps its yaw and pitch for mouse-look).
fn set_head(t: &mut Transform, cam: Option<Mut<PlayerCamera>>, pose: &Pose) {
    let (p, r) = pose.to_bevy();
    t.translation = p.as_vec3();
    t.rotation = r.as_quat();
    if let Some(mut cam) = cam {
        cam.yaw_deg = pose.yaw_deg as f32;
        cam.pitch_deg = pose.pitch_deg.clamp(-89.0, 89.0) as f32;
    }
}

/// The pose trace to replay.
#[derive(Resource)]
struct Replay(Vec<Pose>);

/// Moves the head along the [`Replay`] trace, one row per frame once the dataset is loaded.
fn replay(
    mut row: Local<usize>,
    trace: Res<Replay>,
    active: Option<Res<ActiveDataset>>,
    datasets: Res<Assets<MultiViewDataset>>,
    mut heads: Query<(&mut Transform, Option<&mut PlayerCamera>), With<GazeHead>>,
) {
    let loaded = active.is_some_and(|a| datasets.contains(&a.0));
    if !loaded || *row >= trace.0.len() {
        return;
    }
    for (mut t, cam) in &mut heads {
        set_head(&mut t, cam, &trace.0[*row]);
    }
    *row += 1;
    if *row == trace.0.len() {
        info!("pose trace replayed ({} rows)", trace.0.len());
    }
}
