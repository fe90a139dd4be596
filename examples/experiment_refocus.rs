//! An auto-refocus experiment as ECS systems, headless: random gaze pixels looked at one after
//! another through the live GPU refocus plugin (cache of N focal slices, viewport misses), one
//! CSV row per pixel, and the hit rate beside the CPU engine's on the same requests, as
//! `lfvr reproduce refocus` measures it (the test `a_gaze_experiment_serves_what_the_cpu_engine_serves`
//! holds the two to the same outcome per request).
//!
//! ```text
//! cargo run --release --example experiment_refocus                      # lab panorama 960x480, 200 pixels
//! cargo run --release --example experiment_refocus -- --count 500 --cache-size 10 -o rows.csv
//! ```
//!
//! It needs a Vulkan device (on a machine without a GPU, Mesa's lavapipe).

use anyhow::{Result, bail};
use bevy::prelude::*;
use clap::Parser;
use lightfield_vr::app::parse_size;
use lightfield_vr::experiment::{GazeExperiment, GazeExperimentPlugin, GazeLog};
use lightfield_vr::headless;
use lightfield_vr::lightfield::AngularGrid;
use lightfield_vr::lightfield::builtin::cached::cached_light_field;
use lightfield_vr::lightfield::refocus::RefocusEngine;
use lightfield_vr::lightfield::refocus::protocol::{look_at_pixel, random_pixels};
use lightfield_vr::lightfield::render::{LightFieldCamera, Scene};
use lightfield_vr::prelude::*;
use std::path::PathBuf;

/// Command line of the example.
#[derive(Parser, Debug)]
#[command(about = "Replay random gaze pixels through the live refocus plugin, a row per pixel")]
struct Args {
    /// Gaze pixels to look at.
    #[arg(long, default_value_t = 200)]
    count: usize,
    /// Seed of the pixels (the same pixels on every machine).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Cache size N.
    #[arg(long, default_value_t = 20)]
    cache_size: usize,
    /// Built-in lab panorama size `WxH`.
    #[arg(long, default_value = "960x480", value_parser = parse_size)]
    size: (u32, u32),
    /// Write the rows here as CSV.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Replace an existing output.
    #[arg(long)]
    force: bool,
}

fn main() -> Result<()> {
    let args = Args::parse();
    if !(1..=100_000).contains(&args.count) {
        bail!("--count {}: must be from 1 to 100000", args.count);
    }
    if !(1..=256).contains(&args.cache_size) {
        bail!("--cache-size {}: must be from 1 to 256", args.cache_size);
    }
    if let Some(o) = &args.output
        && o.exists()
        && !args.force
    {
        bail!("{}: exists (pass --force to replace it)", o.display());
    }
    let scene = Scene::by_name("lab").expect("the built-in lab scene");
    let (w, h) = (args.size.0 as usize, args.size.1 as usize);
    let camera = LightFieldCamera::lab_panorama(AngularGrid::new(7, 7), w, h);
    let (lf, _) = cached_light_field("lab", &scene, &camera, 1, None)?;
    let pixels = random_pixels(args.seed, args.count, (w, h));

    let mut app = App::new();
    app.add_plugins(headless::plugins())
        .add_plugins((
            LightFieldAssetPlugin,
            GazePlugin::default(),
            RefocusPlugin,
            GazeExperimentPlugin,
        ))
        .insert_resource(RefocusSettings {
            cache_size: args.cache_size,
            ..default()
        })
        .insert_resource(GazeExperiment {
            pixels: pixels.clone(),
            output: args.output.clone(),
            exit_when_done: true,
        });
    headless::finish(&mut app);
    headless::insert_panorama(&mut app, lf.clone(), "lab", &Default::default())?;
    let exit = loop {
        headless::step(&mut app);
        if let Some(exit) = app.should_exit() {
            break exit;
        }
    };
    let log = app.world().resource::<GazeLog>().clone();
    if !log.done {
        bail!("the experiment stopped after {} rows", log.rows.len());
    }

    // The CPU engine on the same requests, as `lfvr reproduce refocus` serves them.
    let policy = app.world().resource::<RefocusSettings>().policy();
    let mut engine = RefocusEngine::new(lf.clone(), policy)?;
    let mut hits = 0usize;
    for &(x, y) in &pixels {
        let served = engine.request(&look_at_pixel(&lf, x, y))?;
        hits += usize::from(matches!(served.outcome, CacheOutcome::Hit { .. }));
    }
    let repeats = log.rows.iter().filter(|r| r.repeat).count();
    println!(
        "{} pixels ({repeats} repeats of the focus shown): hit rate {:.1} % in the Bevy plugin (N = {}), {:.1} % in the CPU engine on the same requests",
        log.rows.len(),
        100.0 * log.hit_rate(),
        args.cache_size,
        100.0 * hits as f64 / pixels.len() as f64
    );
    match exit {
        AppExit::Success => Ok(()),
        AppExit::Error(code) => std::process::exit(code.get() as i32),
    }
}
