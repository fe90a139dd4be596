//! Headless benchmark of the live 3DoF+ pipeline (view selection + synthesis as Bevy systems on
//! the task pool, the CPU synthesizer): for head poses spread over a trace, the masks, the
//! selection, the synthesis and the wall time from moving the head to the new view on display,
//! each also as a ratio against a floor measured in the same run: copying the selected views'
//! colour and depth once (`copy_ms`, the least any synthesis of them must touch).
//!
//! ```text
//! cargo run --release --example bench_three_dof                         # scale 0.5: 1024x1024 views, 2048x1024 target
//! cargo run --release --example bench_three_dof -- --scale 1 --poses 10 --json
//! cargo run --release --example bench_three_dof -- --ipd-mm 63     # a view per eye
//! ```
//!
//! The dataset is the built-in Museum-like rig (rendered once and cached); the target is the
//! viewer's panorama (the rig's 360-degree `center` camera at the head position); the set is
//! plain greedy (so every pose selects anew), k = 4, d = 8. Figures are medians over the poses
//! that selected anew. With `--json` the last stdout line is one JSON object.

use anyhow::{Result, bail};
use bevy::prelude::*;
use clap::Parser;
use lightfield_vr::experiment::{ExperimentLog, PoseTraceExperiment};
use lightfield_vr::lightfield::builtin::cached::cached_mvd;
use lightfield_vr::lightfield::mpeg::RigLayout;
use lightfield_vr::lightfield::render::Scene;
use lightfield_vr::lightfield::select::Algorithm;
use lightfield_vr::lightfield::stats::{median, median_ms};
use lightfield_vr::prelude::*;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(about = "Headless benchmark of the 3DoF+ selection + synthesis pipeline")]
struct Args {
    /// Dataset scale (1 = the rig's 2048x2048 views and a 4096x2048 target).
    #[arg(long, default_value_t = 0.5)]
    scale: f64,
    /// Head poses, spread over the trace.
    #[arg(long, default_value_t = 8)]
    poses: usize,
    /// Synthesize on the GPU (the render-world passes; a Vulkan device, lavapipe here) instead
    /// of the CPU task pool; `synth_ms` is then the GPU's submission-to-completion time.
    #[arg(long)]
    gpu: bool,
    /// Stereo: a view per eye, the eyes this far apart in millimetres (the selection is made
    /// at the head; `synth_ms` then covers both eyes).
    #[arg(long)]
    ipd_mm: Option<f64>,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    json: bool,
}

fn main() -> Result<()> {
    let args = Args::parse();
    if !(args.scale > 0.0 && args.scale <= 1.0) {
        bail!("--scale {}: must be in (0, 1]", args.scale);
    }
    if let Some(mm) = args.ipd_mm
        && !(mm.is_finite() && mm > 0.0 && mm <= 100.0)
    {
        bail!("--ipd-mm {mm}: must be in (0, 100]");
    }
    if !(2..=300).contains(&args.poses) {
        bail!("--poses {}: must be from 2 to 300", args.poses);
    }
    let trace = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/traces/museum_walk.csv");
    let all = lightfield_vr::lightfield::trace::read_pose_trace(&trace)?;
    let poses: Vec<_> = (0..args.poses)
        .map(|i| all[i * all.len() / args.poses])
        .collect();
    let (file, scene) = (RigLayout::Museum.default_file(), Scene::museum());
    eprintln!(
        "the built-in Museum-like rig at scale {} (rendered once, cached)",
        args.scale
    );
    let dir = cached_mvd(&file, &scene, args.scale, 1)?.path().clone();
    let (root, name) = lightfield_vr::app::asset_root_and_path(&dir)?;

    let mut app = if args.gpu {
        lightfield_vr::headless::three_dof_gpu_app(&root)
    } else {
        lightfield_vr::headless::three_dof_cpu_app(&root, false)
    };
    app.insert_resource(ViewSelectionSettings {
        algorithm: Algorithm::Greedy,
        stereo_ipd_m: args.ipd_mm.map(|mm| mm * 1e-3),
        ..default()
    })
    .insert_resource(PoseTraceExperiment {
        poses: poses.clone(),
        ground_truth: false,
        output: None,
        exit_when_done: true,
    })
    .add_systems(
        Startup,
        move |mut commands: Commands, server: Res<AssetServer>| {
            commands.insert_resource(ActiveDataset(server.load::<MultiViewDataset>(name.clone())));
        },
    );
    // 1 ms frames: a spinning loop would take a core from the synthesizer's threads.
    while app.should_exit().is_none() {
        if args.gpu {
            lightfield_vr::headless::step(&mut app);
        } else {
            app.update();
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    let log = app.world().resource::<ExperimentLog>().clone();
    if !log.done {
        bail!("the pipeline stopped after {} poses", log.rows.len());
    }
    let fresh: Vec<_> = log
        .rows
        .iter()
        .filter(|r| (r.selected_at.position - r.pose.position).length() < 1e-6)
        .collect();
    if fresh.is_empty() {
        bail!("no pose selected anew");
    }

    // The floor: the selected views' colour and depth, copied once.
    let datasets = app.world().resource::<Assets<MultiViewDataset>>();
    let ds = datasets
        .iter()
        .next()
        .map(|(_, d)| d.clone())
        .expect("loaded");
    let chosen: Vec<usize> = fresh[0]
        .views
        .iter()
        .filter_map(|n| ds.views.iter().position(|v| &v.camera.name == n))
        .collect();
    let copy_ms = median_ms(10, || {
        for &i in &chosen {
            let v = &ds.views[i];
            std::hint::black_box((v.color.data.clone(), v.depth.clone()));
        }
    });
    let bytes: usize = chosen
        .iter()
        .map(|&i| ds.views[i].color.data.len() * 4 + ds.views[i].depth.len() * 4)
        .sum();
    let m = |f: fn(&lightfield_vr::experiment::ExperimentRow) -> f64| {
        median(fresh.iter().map(|r| f(r)))
    };
    let (masks, select, synth, latency) = (
        m(|r| r.masks_ms),
        m(|r| r.select_ms),
        m(|r| r.synth_ms),
        m(|r| r.latency_ms),
    );
    let view = &ds.views[0].camera;
    let target = app
        .world()
        .resource::<ViewSynthesis>()
        .target
        .as_ref()
        .map_or((0, 0), |t| (t.width(), t.height()));
    println!(
        "{} of {} poses selected anew; {} views of {}x{}, a {}x{} target from the set's {} views ({:.0} MB of colour and depth)",
        fresh.len(),
        poses.len(),
        ds.views.len(),
        view.width(),
        view.height(),
        target.0,
        target.1,
        chosen.len(),
        bytes as f64 / 1e6
    );
    println!("copy_ms (floor)   {copy_ms:8.2} ms");
    println!(
        "masks_ms          {masks:8.2} ms  {:6.2}x floor",
        masks / copy_ms
    );
    println!(
        "select_ms         {select:8.3} ms  {:6.3}x floor",
        select / copy_ms
    );
    println!(
        "synth_ms          {synth:8.2} ms  {:6.2}x floor ({})",
        synth / copy_ms,
        if args.gpu { "GPU" } else { "CPU task pool" }
    );
    println!(
        "head-to-view ms   {latency:8.2} ms  {:6.2}x floor (head moved -> new view on display)",
        latency / copy_ms
    );
    if args.json {
        let j = serde_json::json!({
            "scale": args.scale,
            "gpu": args.gpu,
            "ipd_mm": args.ipd_mm,
            "poses": poses.len(),
            "fresh": fresh.len(),
            "views": ds.views.len(),
            "view_size": [view.width(), view.height()],
            "target_size": [target.0, target.1],
            "copy_ms": copy_ms,
            "masks_ms": masks,
            "select_ms": select,
            "synth_ms": synth,
            "latency_ms": latency,
        });
        println!("{j}");
    }
    Ok(())
}
