//! Headless GPU benchmark of the refocus pass: full-panorama and viewport refocus times against
//! the time to stream the views once on the same GPU, a cache hit, and the end-to-end latency
//! from a gaze change to a displayed refocused frame.
//!
//! ```text
//! cargo run --release --example bench_refocus                       # 7x7 at 960x480 .. 3840x1920
//! cargo run --release --example bench_refocus -- --sizes 1920x960 --runs 9 --json
//! ```
//!
//! Each figure is the median over `--runs` passes of the GPU time from submission to
//! completion (a queue callback), one pass per frame, in a windowless app with no camera, so
//! the pass is the only GPU work. The baseline `stream_ms` is the floor any refocus of all
//! views sits on: the faster of two ways of touching every texel of the view array once, each
//! the fastest of at least ten runs: `read_ms`, a compute pass that loads every texel of every
//! layer once and writes nothing (the refocus's access pattern without its arithmetic), and
//! `copy_ms`, a texture-to-texture copy of the array (every texel read and written; a copy
//! engine or `memcpy` may do it faster than shaders read). The views are a deterministic
//! pattern: timings do not depend on the content. With `--json` the last stdout line is one
//! JSON object with a row per size.

use bevy::prelude::*;
use bevy::render::render_asset::RenderAssets;
use bevy::render::render_resource::{
    CommandEncoderDescriptor, PollType, TextureDescriptor, TextureDimension, TextureUsages,
};
use bevy::render::renderer::{RenderDevice, RenderQueue};
use bevy::render::texture::GpuImage;
use clap::Parser;
use lightfield_vr::headless;
use lightfield_vr::lfvr_assets::{
    LightFieldAssetPlugin, LightFieldLoaderSettings, LightFieldPanorama,
};
use lightfield_vr::lfvr_gaze::{GazePlugin, GazeSettings, GazeSource};
use lightfield_vr::lfvr_refocus::{
    FocusControl, RefocusMode, RefocusPlugin, RefocusSettings, RefocusState,
};
use lightfield_vr::lightfield::AngularGrid;
use lightfield_vr::lightfield::stats::median;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(about = "GPU refocus benchmark (headless)")]
struct Args {
    /// Panorama sizes `WxH`, comma separated.
    #[arg(long, default_value = "960x480,1920x960,3840x1920")]
    sizes: String,
    /// Angular grid `UxV`.
    #[arg(long, default_value = "7x7")]
    grid: String,
    /// Passes per figure (the median is reported).
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Print one JSON object as the last stdout line.
    #[arg(long)]
    json: bool,
}

fn pair(s: &str) -> anyhow::Result<(usize, usize)> {
    let (a, b) = s
        .split_once('x')
        .ok_or_else(|| anyhow::anyhow!("expected `AxB`, got `{s}`"))?;
    Ok((a.trim().parse()?, b.trim().parse()?))
}

fn headless() -> App {
    let mut app = App::new();
    app.add_plugins(headless::plugins()).add_plugins((
        LightFieldAssetPlugin,
        GazePlugin::default(),
        RefocusPlugin,
    ));
    headless::finish(&mut app);
    app
}

fn step(app: &mut App) {
    headless::step(app);
}

fn settle(app: &mut App) {
    for _ in 0..1000 {
        step(app);
        if headless::refocus_idle(app) {
            step(app);
            return;
        }
    }
    panic!("the refocus queue did not drain");
}

/// GPU time of each of `runs` passes at alternating slopes (new requests every frame).
fn pass_times(app: &mut App, mode: RefocusMode, runs: usize) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 0..runs {
        {
            let mut s = app.world_mut().resource_mut::<RefocusSettings>();
            s.mode = mode;
            s.focus = FocusControl::Slope(0.3 + 0.01 * i as f64);
        }
        settle(app);
        out.push(
            app.world()
                .resource::<RefocusState>()
                .stats
                .last_gpu_ms
                .expect("a pass time"),
        );
    }
    out
}

/// The read floor's shader: each invocation loads its texel in every layer once and writes
/// only if the sum of the loads is negative, which unorm or float views never give, so no load
/// can be optimised away and nothing is written.
const READ_SHADER: &str = r#"
@group(0) @binding(0) var views: texture_2d_array<f32>;
@group(0) @binding(1) var<storage, read_write> sink: array<u32>;

@compute @workgroup_size(16, 16, 1)
fn read_all(@builtin(global_invocation_id) id: vec3<u32>) {
    let size = textureDimensions(views);
    if (id.x >= size.x || id.y >= size.y) {
        return;
    }
    var acc = vec4<f32>(0.0);
    for (var l = 0u; l < textureNumLayers(views); l++) {
        acc += textureLoad(views, id.xy, l, 0);
    }
    if (acc.x + acc.y + acc.z + acc.w < 0.0) {
        sink[0] = 1u;
    }
}
"#;

/// GPU time (ms) of each of `runs` submissions of the commands `record` writes, after one
/// warm-up submission.
fn submit_times(
    device: &RenderDevice,
    queue: &RenderQueue,
    runs: usize,
    mut record: impl FnMut(&mut wgpu::CommandEncoder),
) -> Vec<f64> {
    (0..runs + 1)
        .map(|_| {
            let mut enc = device.create_command_encoder(&CommandEncoderDescriptor::default());
            record(&mut enc);
            let t = Instant::now();
            queue.submit([enc.finish()]);
            device
                .wgpu_device()
                .poll(PollType::Wait {
                    submission_index: None,
                    timeout: None,
                })
                .expect("poll");
            t.elapsed().as_secs_f64() * 1e3
        })
        .skip(1)
        .collect()
}

/// The fastest of the samples (a floor is the least the device needed).
fn fastest(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

/// GPU times to read the uploaded view array once (`read`, a compute pass) and to copy it once
/// (`copy`, read and write every texel), `runs` of each.
fn stream_times(app: &mut App, views: &Handle<Image>, runs: usize) -> (Vec<f64>, Vec<f64>) {
    let device = app.world().resource::<RenderDevice>().clone();
    let queue = app.world().resource::<RenderQueue>().clone();
    let render_world = app.sub_app(bevy::render::RenderApp).world();
    let gpu = render_world
        .resource::<RenderAssets<GpuImage>>()
        .get(views)
        .expect("the view array is uploaded");
    let (texture, size, format) = (
        gpu.texture.clone(),
        gpu.texture_descriptor.size,
        gpu.texture_descriptor.format,
    );
    let wgpu_device = device.wgpu_device();
    let module = wgpu_device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("read floor"),
        source: wgpu::ShaderSource::Wgsl(READ_SHADER.into()),
    });
    let pipeline = wgpu_device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("read floor"),
        layout: None,
        module: &module,
        entry_point: Some("read_all"),
        compilation_options: Default::default(),
        cache: None,
    });
    let view = texture.create_view(&wgpu::TextureViewDescriptor {
        dimension: Some(wgpu::TextureViewDimension::D2Array),
        ..Default::default()
    });
    let sink = wgpu_device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("read floor sink"),
        size: 16,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let bind = wgpu_device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("read floor"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: sink.as_entire_binding(),
            },
        ],
    });
    let read = submit_times(&device, &queue, runs, |enc| {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(size.width.div_ceil(16), size.height.div_ceil(16), 1);
    });
    let target = device.create_texture(&TextureDescriptor {
        label: Some("stream copy"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: TextureDimension::D2,
        format,
        usage: TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let copy = submit_times(&device, &queue, runs, |enc| {
        enc.copy_texture_to_texture(texture.as_image_copy(), target.as_image_copy(), size);
    });
    (read, copy)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let (gu, gv) = pair(&args.grid)?;
    let grid = AngularGrid::new(gu, gv);
    let runs = args.runs.max(1);
    let mut app = headless();
    let adapter = format!(
        "{:?}",
        app.world()
            .resource::<bevy::render::renderer::RenderAdapterInfo>()
            .0
            .name
    );
    let mut rows = Vec::new();
    for size in args.sizes.split(',') {
        let (w, h) = pair(size)?;
        eprintln!("{gu}x{gv} views of {w}x{h}: building the field and its texture");
        let handle = headless::insert_panorama(
            &mut app,
            // Its content does not change timings; its two depths give the cache two slices.
            lightfield_vr::lightfield::test_support::two_depth_field(grid, w, h, 0.5, -0.5),
            "bench",
            &LightFieldLoaderSettings {
                keep_cpu_copy: false,
                ..default()
            },
        )?;
        let views = app
            .world()
            .resource::<Assets<LightFieldPanorama>>()
            .get(&handle)
            .expect("inserted")
            .views
            .clone();
        {
            let mut s = app.world_mut().resource_mut::<RefocusSettings>();
            s.cache_size = 2;
            s.mode = RefocusMode::Baseline;
            s.focus = FocusControl::Slope(0.0);
        }
        eprintln!("  uploading and pre-rendering the cache");
        settle(&mut app);
        eprintln!("  timing");
        let (read, copy) = stream_times(&mut app, &views, runs.max(10));
        let (read, copy) = (fastest(&read), fastest(&copy));
        let stream = read.min(copy);
        let full = median(pass_times(&mut app, RefocusMode::Baseline, runs));
        let viewport = median(pass_times(&mut app, RefocusMode::ViewportOnly, runs));
        // A cache hit: the gaze moves to the other depth's slice; the time of that whole frame
        // (no pass is dispatched: the displayed texture is swapped).
        let hit = {
            {
                let mut s = app.world_mut().resource_mut::<RefocusSettings>();
                s.mode = RefocusMode::Proposed;
                s.focus = FocusControl::Gaze;
            }
            app.world_mut().resource_mut::<GazeSettings>().source =
                GazeSource::Fixed(Vec2::new(0.25, 0.5));
            settle(&mut app);
            let before = app.world().resource::<RefocusState>().stats.passes_queued;
            app.world_mut().resource_mut::<GazeSettings>().source =
                GazeSource::Fixed(Vec2::new(0.75, 0.5));
            let t = Instant::now();
            step(&mut app);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            let hit = matches!(
                app.world()
                    .resource::<RefocusState>()
                    .focus
                    .as_ref()
                    .map(|f| f.outcome),
                Some(lightfield_vr::lfvr_refocus::CacheOutcome::Hit { .. })
            );
            let dispatched = app.world().resource::<RefocusState>().stats.passes_queued != before;
            assert!(hit && !dispatched, "the fixed gaze should hit a slice");
            ms
        };
        // End to end: from a gaze change (a new focus) until the refocused texture is done and
        // one more frame has been rendered with it.
        let latency = median((0..runs).map(|i| {
            app.world_mut().resource_mut::<RefocusSettings>().focus =
                FocusControl::Slope(-0.2 - 0.01 * i as f64);
            let t = Instant::now();
            settle(&mut app);
            t.elapsed().as_secs_f64() * 1e3
        }));
        app.world_mut()
            .resource_mut::<Assets<LightFieldPanorama>>()
            .remove(&handle);
        app.world_mut()
            .resource_mut::<Assets<Image>>()
            .remove(&views);
        eprintln!(
            "  stream {stream:.2} ms (read {read:.2}, copy {copy:.2}), full {full:.2} ms ({:.2}x stream), viewport {viewport:.2} ms ({:.3}x full), hit frame {hit:.2} ms, gaze-to-display {latency:.1} ms",
            full / stream,
            viewport / full
        );
        rows.push(serde_json::json!({
            "size": format!("{w}x{h}"),
            "grid": format!("{gu}x{gv}"),
            "stream_ms": stream,
            "read_ms": read,
            "copy_ms": copy,
            "full_ms": full,
            "full_over_stream": full / stream,
            "viewport_ms": viewport,
            "viewport_over_full": viewport / full,
            "hit_frame_ms": hit,
            "gaze_to_display_ms": latency,
        }));
    }
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "adapter": adapter, "runs": runs, "rows": rows })
        );
    } else {
        println!("adapter {adapter}");
        for r in &rows {
            println!("{r}");
        }
    }
    Ok(())
}
