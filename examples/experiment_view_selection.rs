//! A 3DoF+ experiment as ECS systems, headless and without a GPU: a pose trace replayed
//! through the live view-selection and synthesis plugins, one CSV row per trace row (selected
//! views, coverage, times, and PSNR/SSIM against the ground-truth renderer's view).
//!
//! ```text
//! cargo run --release --example experiment_view_selection                   # built-in rig, assets/traces/museum_walk.csv
//! cargo run --release --example experiment_view_selection -- --rows 30 --truth -o rows.csv
//! cargo run --release --example experiment_view_selection -- path/to/dataset --trace my_trace.csv
//! ```
//!
//! The rows are what `lfvr reproduce selection` computes at the same poses (the test
//! `a_pose_trace_experiment_records_what_the_core_computes_per_row` holds them to the core's
//! selector, synthesizer, renderer and metrics exactly). The replay is lockstep: each row waits
//! until the pipeline has settled on its pose, as a viewer would see it.

use anyhow::{Result, bail};
use bevy::prelude::*;
use clap::Parser;
use lightfield_vr::experiment::{ExperimentLog, PoseTraceExperiment};
use lightfield_vr::lightfield::builtin::cached::{cache_dir, cached_mvd, mvd_cache_path};
use lightfield_vr::lightfield::mpeg::RigLayout;
use lightfield_vr::lightfield::render::Scene;
use lightfield_vr::lightfield::select::Algorithm;
use lightfield_vr::lightfield::stats::{mean, median};
use lightfield_vr::lightfield::synth::focus::DepthOfField;
use lightfield_vr::prelude::*;
use std::path::PathBuf;

/// Command line of the example.
#[derive(Parser, Debug)]
#[command(about = "Replay a pose trace through the live 3DoF+ pipeline and record a row per frame")]
struct Args {
    /// An MPEG dataset folder; default: the built-in Museum-like rig at --scale.
    path: Option<PathBuf>,
    /// The RVS pose trace (default: the repository's assets/traces/museum_walk.csv).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Replay only the first N rows.
    #[arg(long)]
    rows: Option<usize>,
    /// Score each row against the ground-truth renderer's view (one ray-traced view per row).
    #[arg(long)]
    truth: bool,
    /// Write the rows here as CSV.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
    /// Greedy with temporal coherence (default) or plain greedy.
    #[arg(long)]
    greedy: bool,
    /// Views per set.
    #[arg(short, default_value_t = lightfield_vr::lightfield::select::DEFAULT_VIEWS)]
    k: usize,
    /// Mask down-sampling ratio.
    #[arg(short, default_value_t = lightfield_vr::lightfield::select::RECOMMENDED_RATIO)]
    d: usize,
    /// Gaze-contingent depth of field with this pupil diameter in millimetres (the gaze
    /// straight ahead); rows record the focus depth. The scores are of the sharp view.
    #[arg(long)]
    dof_mm: Option<f64>,
    /// Built-in dataset scale (only without a path).
    #[arg(long, default_value_t = 0.25)]
    scale: f64,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let trace = args.trace.clone().unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/traces/museum_walk.csv")
    });
    let mut poses = lightfield_vr::lightfield::trace::read_pose_trace(&trace)?;
    if let Some(n) = args.rows {
        poses.truncate(n);
    }
    if poses.is_empty() {
        bail!("{}: no rows to replay", trace.display());
    }
    if let Some(mm) = args.dof_mm
        && !(mm.is_finite() && mm > 0.0 && mm <= 100.0)
    {
        bail!("--dof-mm {mm}: must be in (0, 100]");
    }
    if let Some(o) = &args.output
        && o.exists()
        && !args.force
    {
        bail!("{}: exists (pass --force to replace it)", o.display());
    }
    let path = match &args.path {
        Some(p) => p.clone(),
        None => {
            if !(args.scale > 0.0 && args.scale <= 1.0) {
                bail!("--scale {}: must be in (0, 1]", args.scale);
            }
            let (file, scene) = (RigLayout::Museum.default_file(), Scene::museum());
            // 4 x 4 samples per pixel, as `lfvr reproduce selection` renders its dataset and
            // true views (1 sample aliases the fine textures, and the scores with them).
            let p = mvd_cache_path(&cache_dir(), &file, &scene, args.scale, 4);
            if !p.join("cameras.json").is_file() {
                eprintln!(
                    "rendering the built-in Museum-like rig into {} (once)",
                    p.display()
                );
            }
            cached_mvd(&file, &scene, args.scale, 4)?.path().clone()
        }
    };
    let (_, root, name) = lightfield_vr::app::resolve_asset_path(&path, "dataset folder")?;

    let mut app = lightfield_vr::headless::three_dof_cpu_app(&root, true);
    app.insert_resource(ViewSelectionSettings {
        algorithm: if args.greedy {
            Algorithm::Greedy
        } else {
            Algorithm::COHERENT
        },
        k: args.k,
        d: args.d,
        ..default()
    })
    .insert_resource(ViewSynthesisSettings {
        depth_of_field: args.dof_mm.map(|mm| DepthOfField {
            aperture_m: mm * 1e-3,
            ..default()
        }),
        ..default()
    })
    .insert_resource(PoseTraceExperiment {
        poses,
        ground_truth: args.truth,
        output: args.output.clone(),
        exit_when_done: true,
    })
    .add_systems(
        Startup,
        move |mut commands: Commands, server: Res<AssetServer>| {
            commands.insert_resource(ActiveDataset(server.load::<MultiViewDataset>(name.clone())));
        },
    )
    .add_systems(Update, fail_on_load_error);
    // Driven here rather than by `App::run`, so the log is still there afterwards.
    // 1 ms frames: a spinning loop would take a core from the synthesizer's threads.
    let exit = loop {
        app.update();
        if let Some(exit) = app.should_exit() {
            break exit;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    };
    let log = app.world().resource::<ExperimentLog>();
    if !log.done {
        bail!("the experiment stopped after {} rows", log.rows.len());
    }
    let col = |f: fn(&ExperimentRow) -> f64| median(log.rows.iter().map(f));
    let (masks, synth) = (col(|r| r.masks_ms), col(|r| r.synth_ms));
    // A row selects anew when its own pose was selected for (the head moved past the
    // thresholds); the others show the set of an earlier row.
    let fresh: Vec<&ExperimentRow> = log
        .rows
        .iter()
        .filter(|r| (r.selected_at.position - r.pose.position).length() < 1e-6)
        .collect();
    println!(
        "{} rows, {} selections (the others within the re-selection thresholds), {} kept the previous set; coverage {:.3} % (mean); masks {:.1} ms and synthesis {:.1} ms (median)",
        log.rows.len(),
        fresh.len(),
        fresh.iter().filter(|r| r.kept_previous).count(),
        100.0 * mean(log.rows.iter().map(|r| r.coverage)),
        masks,
        synth,
    );
    if args.truth {
        println!(
            "against the true views: PSNR {:.2} dB, SSIM {:.4} (mean)",
            mean(log.rows.iter().filter_map(|r| r.psnr_db)),
            mean(log.rows.iter().filter_map(|r| r.ssim))
        );
    }
    match exit {
        AppExit::Success => Ok(()),
        AppExit::Error(code) => std::process::exit(code.get() as i32),
    }
}

fn fail_on_load_error(
    active: Option<Res<ActiveDataset>>,
    server: Res<AssetServer>,
    mut exit: MessageWriter<AppExit>,
) {
    if let Some(a) = active
        && let bevy::asset::LoadState::Failed(e) = server.load_state(&a.0)
    {
        error!("cannot open the dataset: {e}");
        exit.write(AppExit::error());
    }
}
