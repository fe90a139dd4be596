//! The subcommands.

use crate::cli::*;
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use glam::DQuat;
use lightfield::gaze::{Equirect, direction_to_lonlat, head_from_yaw_pitch_roll};
use lightfield::io::{self, Format};
use lightfield::refocus::{
    self, CacheOutcome, EngineSettings, RefocusEngine, RefocusRequest, cache, horizontal_edge,
};
use lightfield::render::{Camera, LightFieldCamera, RenderOptions, Scene, render_light_field};
use lightfield::{AngularGrid, LightField, Projection, RgbImage};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Generate(Generate::Lightfield(args)) => generate_light_field(&args),
        Command::Generate(Generate::Trace(args)) => generate_trace(&args),
        Command::Generate(Generate::Mvd(args)) => generate_mvd(&args),
        Command::Generate(Generate::Target(args)) => generate_target(&args),
        Command::Generate(Generate::Rig(args)) => generate_rig(&args),
        Command::Refocus(args) => refocus_cmd(&args),
        Command::Convert(args) => convert(&args),
        Command::Info(args) => info(&args),
        Command::Demo(args) => demo(&args),
        Command::Select(args) => select(&args),
        Command::Synth(args) => synth(&args),
        Command::Metrics(args) => metrics(&args),
        Command::Offline(Offline::Build(args)) => offline_build(&args),
        Command::Offline(Offline::Merge(args)) => offline_merge(&args),
        Command::Bench(Bench::Refocus(args)) => crate::bench::refocus(&args),
        Command::Bench(Bench::Select(args)) => bench_select(&args),
        Command::Bench(Bench::Synth(args)) => bench_synth(&args),
        Command::Reproduce(Reproduce::Selection(args)) => crate::reproduce::selection(&args),
        Command::Reproduce(Reproduce::Refocus(args)) => crate::reproduce_refocus::refocus(&args),
    }
}

/// A built-in scene by name, or a scene JSON file.
pub fn load_scene(name: &str) -> Result<Scene> {
    if let Some(scene) = Scene::by_name(name) {
        return Ok(scene);
    }
    let path = Path::new(name);
    if !path.exists() {
        bail!(
            "`{name}` is neither a built-in scene ({}) nor an existing scene JSON file",
            Scene::builtin_names().join(", ")
        );
    }
    Ok(Scene::from_json_file(path)?)
}

/// The core's layout of a command-line rig choice.
fn rig_layout(choice: RigChoice) -> lightfield::mpeg::RigLayout {
    match choice {
        RigChoice::Museum => lightfield::mpeg::RigLayout::Museum,
        RigChoice::Classroom => lightfield::mpeg::RigLayout::Classroom,
    }
}

/// The camera file a 3DoF+ command works on, and how to name it in logs and reports: the
/// `--cameras` file, or else the built-in rig of `--rig`.
pub(crate) fn load_rig(args: &RigArgs) -> Result<(lightfield::mpeg::CameraFile, String)> {
    match &args.cameras {
        Some(path) => Ok((
            lightfield::mpeg::CameraFile::from_json_file(path)?,
            path.display().to_string(),
        )),
        None => {
            let layout = rig_layout(args.rig);
            Ok((
                layout.default_file(),
                format!("the built-in {} rig", layout.name()),
            ))
        }
    }
}

/// `lfvr generate rig`: a built-in rig's camera file.
fn generate_rig(args: &GenerateRig) -> Result<()> {
    use lightfield::mpeg::{ClassroomRig, MuseumRig};
    refuse_existing(&args.output, args.force)?;
    let museum_only = args.views.is_some() || args.radius.is_some() || args.cap_deg.is_some();
    let file = match args.layout {
        RigChoice::Museum => {
            if args.spacing.is_some() {
                bail!("--spacing applies to the classroom layout only");
            }
            let d = MuseumRig::default();
            MuseumRig {
                views: args.views.unwrap_or(d.views),
                radius_m: args.radius.unwrap_or(d.radius_m),
                cap_deg: args.cap_deg.unwrap_or(d.cap_deg),
                ..d
            }
            .camera_file()
            .context("check --views, --radius and --cap-deg")?
        }
        RigChoice::Classroom => {
            if museum_only {
                bail!("--views, --radius and --cap-deg apply to the museum layout only");
            }
            let d = ClassroomRig::default();
            ClassroomRig {
                spacing_m: args.spacing.unwrap_or(d.spacing_m),
                ..d
            }
            .camera_file()
            .context("check --spacing")?
        }
    };
    file.write(&args.output)?;
    println!(
        "wrote the {} rig ({} source cameras, plus `viewport` and `center`) to {}",
        rig_layout(args.layout).name(),
        file.source_cameras().len(),
        args.output.display()
    );
    Ok(())
}

/// The light-field camera of a spec.
pub fn camera_for(spec: &LightFieldSpec) -> LightFieldCamera {
    let (w, h) = spec.size;
    let base = match spec.projection {
        GenProjection::Equirect => Camera::full_equirect(w, h),
        GenProjection::Perspective => Camera::perspective(w, h, spec.fov_deg),
    };
    LightFieldCamera {
        base,
        grid: AngularGrid::new(spec.grid.0, spec.grid.1),
        baseline_m: spec.baseline_mm / 1000.0,
    }
}

/// The scene and the light-field camera of a spec, its grid and size checked.
fn scene_and_camera(spec: &LightFieldSpec) -> Result<(Scene, LightFieldCamera)> {
    let scene = load_scene(&spec.scene)?;
    lightfield::lightfield::check_dimensions(
        Path::new(""),
        AngularGrid::new(spec.grid.0, spec.grid.1),
        spec.size.0,
        spec.size.1,
    )?;
    Ok((scene, camera_for(spec)))
}

/// Renders a light field with a progress bar.
pub fn render_spec(spec: &LightFieldSpec) -> Result<LightField> {
    let (scene, cam) = scene_and_camera(spec)?;
    let pb = bar(cam.progress_total(), "rendering views");
    let tick = |n: u64| pb.inc(n);
    let opts = RenderOptions {
        samples_per_axis: spec.spp.max(1),
        progress: Some(&tick),
        ..Default::default()
    };
    let lf = render_light_field(&scene, &cam, &opts)?;
    pb.finish_and_clear();
    Ok(lf)
}

/// Fails when `path` exists and `--force` was not given: inputs are never overwritten.
fn refuse_existing(path: &Path, force: bool) -> Result<()> {
    if path.exists() && !force {
        bail!(
            "{} exists: choose another output or pass --force to replace it",
            path.display()
        );
    }
    Ok(())
}

/// Refuses, even with `--force`, an output that is one of the inputs or lies inside an input
/// folder (compared as absolute paths with links resolved, so `o/./in.lfvr` is `o/in.lfvr`).
fn refuse_inputs_as_output(output: &Path, inputs: &[&Path]) -> Result<()> {
    // The longest existing ancestor resolved, the rest appended: outputs need not exist yet.
    let resolve = |p: &Path| -> PathBuf {
        let mut rest = Vec::new();
        let mut at = p.to_path_buf();
        loop {
            if let Ok(c) = at.canonicalize() {
                return rest.iter().rev().fold(c, |acc, part| acc.join(part));
            }
            match (at.parent(), at.file_name()) {
                (Some(parent), Some(name)) => {
                    rest.push(name.to_os_string());
                    at = if parent.as_os_str().is_empty() {
                        PathBuf::from(".")
                    } else {
                        parent.to_path_buf()
                    };
                }
                _ => return p.to_path_buf(),
            }
        }
    };
    let out = resolve(output);
    for input in inputs {
        let i = resolve(input);
        if out == i || out.starts_with(&i) {
            bail!(
                "{} is {} {}: choose another output (inputs are never overwritten)",
                output.display(),
                if out == i {
                    "the input"
                } else {
                    "inside the input"
                },
                input.display()
            );
        }
    }
    Ok(())
}

pub use lightfield::render::cached::{cache_dir, fnv1a};

/// A generated light field, rendered once and then loaded (memory-mapped) from the cache.
pub fn cached_light_field(spec: &LightFieldSpec) -> Result<LightField> {
    let (scene, cam) = scene_and_camera(spec)?;
    let path =
        lightfield::render::cached::cache_path(&cache_dir(), &spec.scene, &scene, &cam, spec.spp);
    if !path.exists() {
        eprintln!(
            "rendering {} {}x{} light field of {}x{} (cached in {})",
            spec.scene,
            spec.grid.0,
            spec.grid.1,
            spec.size.0,
            spec.size.1,
            path.display()
        );
    }
    let pb = bar(cam.progress_total(), "rendering views");
    let tick = |n: u64| pb.inc(n);
    let (lf, used) = lightfield::render::cached::cached_light_field(
        &spec.scene,
        &scene,
        &cam,
        spec.spp,
        Some(&tick),
    )?;
    pb.finish_and_clear();
    if let lightfield::render::cached::CacheUse::Hit(p) = used {
        eprintln!("using cached light field {}", p.display());
    }
    Ok(lf)
}

fn generate_light_field(args: &GenerateLightField) -> Result<()> {
    refuse_existing(&args.output, args.force)?;
    let t = Instant::now();
    let lf = render_spec(&args.spec)?;
    let format = match args.format {
        OutFormat::Manifest => Format::Manifest,
        OutFormat::Packed => Format::Packed,
    };
    io::write_light_field(&args.output, &lf, format, args.force)?;
    println!(
        "wrote {}x{} views of {}x{} with depth map to {} in {:.1} s",
        lf.grid().u,
        lf.grid().v,
        lf.width(),
        lf.height(),
        args.output.display(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn generate_mvd(args: &GenerateMvd) -> Result<()> {
    use lightfield::mvd::{MvdDataset, write_mvd};
    refuse_existing(&args.output, args.force)?;
    let (file, rig_name) = load_rig(&args.rig)?;
    let scene = load_scene(&args.scene)?;
    let t = Instant::now();
    eprintln!(
        "rendering {} views of {rig_name} at scale {}...",
        if args.views.is_empty() {
            file.source_cameras().len()
        } else {
            args.views.len()
        },
        args.scale
    );
    let opts = RenderOptions {
        samples_per_axis: args.spp.max(1),
        ..Default::default()
    };
    let written = write_mvd(
        &args.output,
        &scene,
        &file,
        &args.views,
        args.scale,
        &opts,
        args.force,
    )?;
    if args.previews {
        let ds = MvdDataset::open(&args.output)?;
        let names: Vec<String> = if args.views.is_empty() {
            written
                .source_cameras()
                .iter()
                .map(|c| c.name.clone())
                .collect()
        } else {
            args.views.clone()
        };
        for name in names {
            ds.texture(&name, 0)?
                .save_png(&args.output.join("previews").join(format!("{name}.png")))?;
        }
    }
    println!(
        "wrote an MPEG dataset to {} in {:.1} s",
        args.output.display(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn generate_trace(args: &GenerateTrace) -> Result<()> {
    use lightfield::trace::{Pose, TraceSettings, generate_trace, write_pose_trace};
    refuse_existing(&args.output, args.force)?;
    if args.frames == 0 || !(args.fps.is_finite() && args.fps > 0.0) {
        bail!("--frames must be at least 1 and --fps a positive number");
    }
    if args
        .max_offset
        .iter()
        .chain(&args.max_angle)
        .any(|&b| b < 0.0)
    {
        bail!("--max-offset and --max-angle must not be negative");
    }
    let settings = TraceSettings {
        frames: args.frames,
        fps: args.fps,
        seed: args.seed,
        centre: Pose {
            position: glam::DVec3::from_array(args.centre),
            yaw_deg: 0.0,
            pitch_deg: 0.0,
            roll_deg: 0.0,
        },
        max_offset_m: args.max_offset,
        max_angle_deg: args.max_angle,
    };
    let trace = generate_trace(&settings);
    write_pose_trace(&args.output, &trace)?;
    println!(
        "wrote {} poses ({:.1} s at {} fps) to {}",
        trace.len(),
        trace.len() as f64 / args.fps,
        args.fps,
        args.output.display()
    );
    Ok(())
}

fn read(path: &Path) -> Result<LightField> {
    io::read_light_field(path).with_context(|| format!("reading light field {}", path.display()))
}

/// The slope that focuses on the depth under a pixel: the median slope of the valid depths
/// around it, as the refocus engine reads gaze depth.
fn slope_at_pixel(lf: &LightField, x: usize, y: usize) -> Result<f64> {
    if lf.depth().is_none() {
        bail!("--pixel needs a depth map, and this light field has none");
    }
    if x >= lf.width() || y >= lf.height() {
        bail!(
            "--pixel {x},{y} is outside the {}x{} image",
            lf.width(),
            lf.height()
        );
    }
    let slopes = cache::slope_map(lf)?;
    cache::robust_value(
        &slopes,
        lf.width(),
        lf.height(),
        x,
        y,
        2,
        horizontal_edge(lf),
    )
    .with_context(|| format!("no valid depth around pixel {x},{y}"))
}

fn refocus_cmd(args: &RefocusArgs) -> Result<()> {
    refuse_inputs_as_output(&args.output, &[&args.input])?;
    refuse_existing(&args.output, args.force)?;
    let lf = read(&args.input)?;
    let slope = match (args.slope, args.depth, args.pixel) {
        (Some(s), _, _) => s,
        (_, Some(z), _) => {
            if !(z.is_finite() && z > 0.0) {
                bail!("--depth must be a positive distance in metres, got {z}");
            }
            lf.calibration()
                .slope_for_depth(lf.grid(), z)
                .context("the light field is uncalibrated: use --slope")?
        }
        (_, _, Some((x, y))) => slope_at_pixel(&lf, x, y)?,
        _ => bail!("give one of --slope, --depth or --pixel"),
    };
    let t = Instant::now();
    let img = if args.reference {
        refocus::refocus_reference(&lf, slope)?
    } else {
        refocus::refocus(&lf, slope)?
    };
    let ms = t.elapsed().as_secs_f64() * 1e3;
    img.save_png(&args.output)?;
    println!(
        "refocused {} at slope {slope} in {ms:.1} ms -> {}",
        args.input.display(),
        args.output.display()
    );
    Ok(())
}

fn convert(args: &ConvertArgs) -> Result<()> {
    let lf = read(&args.input)?;
    let format = match args.format {
        Some(OutFormat::Packed) => Format::Packed,
        Some(OutFormat::Manifest) => Format::Manifest,
        None if args.output.extension().is_some_and(|e| e == "lfvr") => Format::Packed,
        None => Format::Manifest,
    };
    refuse_existing(&args.output, args.force)?;
    io::write_light_field(&args.output, &lf, format, args.force)?;
    println!("wrote {} ({format:?})", args.output.display());
    Ok(())
}

fn info(args: &InfoArgs) -> Result<()> {
    let lf = read(&args.input)?;
    println!("format:      {:?}", io::detect_format(&args.input)?);
    println!("grid:        {}x{} views", lf.grid().u, lf.grid().v);
    println!("size:        {}x{} pixels", lf.width(), lf.height());
    println!(
        "samples:     {} ({} MiB)",
        if lf.views().sample_bytes() == 1 {
            "8-bit"
        } else {
            "32-bit float"
        },
        (lf.views().len() * lf.views().sample_bytes()) >> 20
    );
    println!("projection:  {:?}", lf.projection());
    println!("calibration: {:?}", lf.calibration());
    match lf.depth() {
        Some(d) => {
            let valid: Vec<f32> = d
                .values
                .iter()
                .copied()
                .filter(|&v| d.is_valid(v))
                .collect();
            let lo = valid.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = valid.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            println!(
                "depth:       {:?}, {} of {} pixels valid, range {lo:.4} .. {hi:.4}",
                d.kind,
                valid.len(),
                d.values.len()
            );
            if let (Some(a), Some(b)) = (
                lf.slope_for_depth_value(lo as f64, d.kind),
                lf.slope_for_depth_value(hi as f64, d.kind),
            ) {
                println!("slopes:      {a:.4} .. {b:.4} (Eq. 2.4 units)");
            }
        }
        None => println!("depth:       none"),
    }
    Ok(())
}

/// A grey PNG of normalised depth (white = 1, the largest slope: the farthest point for the
/// renderer's calibration).
fn depth_preview(engine: &RefocusEngine) -> RgbImage {
    let lf = engine.light_field();
    let mut img = RgbImage::new(lf.width(), lf.height());
    let slopes = cache::slope_map(lf).unwrap_or_default();
    let range = engine.slope_range();
    for (i, s) in slopes.iter().enumerate() {
        let n = if s.is_finite() {
            range.normalize(*s as f64) as f32
        } else {
            0.0
        };
        img.data[i * 3..i * 3 + 3].fill(n);
    }
    img
}

struct SplitMix(u64);
impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e3779b97f4a7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The head orientation that looks at a panorama pixel.
pub(crate) fn head_towards(lf: &LightField, x: f64, y: f64) -> DQuat {
    if let Projection::Equirect {
        hor_range_deg,
        ver_range_deg,
    } = *lf.projection()
    {
        let erp = Equirect {
            width: lf.width(),
            height: lf.height(),
            hor_range_deg,
            ver_range_deg,
        };
        let (lon, lat) = direction_to_lonlat(erp.pixel_to_direction(glam::DVec2::new(x, y)));
        head_from_yaw_pitch_roll(lon.to_degrees(), lat.to_degrees(), 0.0)
    } else {
        DQuat::IDENTITY
    }
}

fn demo(args: &DemoArgs) -> Result<()> {
    let lf = match &args.input {
        Some(p) => read(p)?,
        None => cached_light_field(&crate::bench::lab_spec(args.grid, args.size))?,
    };
    let settings = EngineSettings {
        cache_size: args.cache_size,
        tolerance: args.tolerance,
        ..Default::default()
    };
    let pb = bar(args.cache_size as u64, "pre-rendering");
    let t = Instant::now();
    let mut engine = RefocusEngine::with_progress(lf, settings, &mut |done, total| {
        pb.set_length(total as u64);
        pb.set_position(done as u64);
    })?;
    pb.finish_and_clear();
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let (w, h) = (engine.light_field().width(), engine.light_field().height());

    let out = &args.output;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    engine
        .light_field()
        .centre_view()
        .save_png(&out.join("centre_view.png"))?;
    depth_preview(&engine).save_png(&out.join("depth.png"))?;

    let t = Instant::now();
    let baseline = refocus::refocus(engine.light_field(), engine.slope_range().slope(0.5))?;
    let baseline_ms = t.elapsed().as_secs_f64() * 1e3;
    drop(baseline);

    let mut rng = SplitMix(args.seed);
    let mut csv =
        String::from("sample,x,y,normalized_depth,outcome,slice,slope,depth_deviation,time_ms\n");
    let (mut hits, mut hit_ms, mut miss_ms) = (0usize, Vec::new(), Vec::new());
    let mut all_ms = Vec::new();
    let mut skipped = 0usize;
    for i in 0..args.samples {
        let x = rng.next_f64() * w as f64;
        let y = rng.next_f64() * h as f64;
        let head = head_towards(engine.light_field(), x, y);
        let r = match engine.request(&RefocusRequest::at_pixel(x, y, head)) {
            Ok(r) => r,
            Err(_) => {
                skipped += 1;
                continue;
            }
        };
        let ms = r.timings.total.as_secs_f64() * 1e3;
        all_ms.push(ms);
        let (kind, slice) = match r.outcome {
            CacheOutcome::Hit { slice } => {
                hits += 1;
                hit_ms.push(ms);
                ("hit", slice.to_string())
            }
            _ => {
                miss_ms.push(ms);
                ("miss", String::new())
            }
        };
        let _ = writeln!(
            csv,
            "{i},{},{},{:.5},{kind},{slice},{:.5},{:.5},{ms:.3}",
            r.pixel.0, r.pixel.1, r.normalized_depth, r.slope, r.depth_deviation
        );
        if i < 4 {
            r.image
                .save_png(&out.join(format!("refocused_{i:02}.png")))?;
        }
    }
    lightfield::atomic::write_file(&out.join("requests.csv"), csv.as_bytes())?;
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let n = all_ms.len().max(1);
    let summary = serde_json::json!({
        "grid": [engine.light_field().grid().u, engine.light_field().grid().v],
        "size": [w, h],
        "cache_size": args.cache_size,
        "tolerance": args.tolerance,
        "requests": all_ms.len(),
        "skipped_no_depth": skipped,
        "hit_rate": hits as f64 / n as f64,
        "mean_ms": mean(&all_ms),
        "hit_ms": mean(&hit_ms),
        "miss_ms": mean(&miss_ms),
        "baseline_ms": baseline_ms,
        "cache_build_ms": build_ms,
    });
    let report = format!(
        "# Auto-refocus demo\n\n{}x{} views of {w}x{h}, N = {}, eps = {}, {} gaze samples (seed {}).\n\n\
         | system | mean refocus time (ms) |\n|---|---|\n| baseline (full panorama) | {baseline_ms:.1} |\n\
         | proposed (all requests) | {:.2} |\n| proposed, cache hit | {:.3} |\n| proposed, cache miss | {:.1} |\n\n\
         Hit rate {:.1} %. Pre-rendering the cache took {build_ms:.0} ms. Per-request rows: `requests.csv`.\n\
         Thesis Table 3.1 (i7-2600, 7x7x3840x1920): baseline 5691 ms, proposed 27.16 ms, hit 17.8 ms, miss 634.6 ms.\n",
        engine.light_field().grid().u,
        engine.light_field().grid().v,
        args.cache_size,
        args.tolerance,
        args.samples,
        args.seed,
        mean(&all_ms),
        mean(&hit_ms),
        mean(&miss_ms),
        100.0 * hits as f64 / n as f64,
    );
    lightfield::atomic::write_file(&out.join("report.md"), report.as_bytes())?;
    println!("{report}");
    println!("wrote {}", out.display());
    if args.json {
        println!("{summary}");
    }
    Ok(())
}

/// `lfvr generate target`: the ground-truth view at a pose.
fn generate_target(args: &GenerateTarget) -> Result<()> {
    use lightfield::mvd::{MvdDataset, render_view, scene_origin, target_camera};
    refuse_existing(&args.output, args.force)?;
    if let Some(d) = &args.depth {
        refuse_existing(d, args.force)?;
    }
    let ds = MvdDataset::open(&args.dataset)?;
    let reference = ds
        .source_views()
        .first()
        .map(|c| (*c).clone())
        .with_context(|| {
            format!(
                "{}: no source view with texture and depth",
                args.dataset.display()
            )
        })?;
    let record = ds.render_record()?;
    let scene = match (&args.scene, &record) {
        (Some(name), _) => load_scene(name)?,
        (None, Some(r)) => r.scene.clone(),
        (None, None) => bail!(
            "{}: the dataset has no {} saying which scene rendered it: pass --scene",
            args.dataset.display(),
            lightfield::mvd::RENDER_FILE
        ),
    };
    let spp = args
        .spp
        .unwrap_or_else(|| record.as_ref().map_or(4, |r| r.samples_per_axis.max(4)));
    let target = target_camera(&ds.cameras, &reference, args.pose);
    let t = Instant::now();
    let opts = RenderOptions {
        samples_per_axis: spp.max(1),
        ..Default::default()
    };
    let (image, depth) = render_view(&scene, &target, scene_origin(&ds.cameras), &opts);
    // The depth first: its writer checks the values (a 16-bit PNG holds 0-65.535 m in
    // millimetres), the colour PNG cannot fail on them.
    if let Some(path) = &args.depth {
        let map = lightfield::DepthMap::new(
            image.width,
            image.height,
            depth,
            lightfield::DepthKind::Distance,
        )?;
        io::write_depth(path, &map, io::DEFAULT_PNG_SCALE)?;
    }
    image.save_png(&args.output)?;
    println!(
        "rendered the {}x{} target view at pose {:?} in {:.1} s: {}",
        image.width,
        image.height,
        args.pose,
        t.elapsed().as_secs_f64(),
        args.output.display()
    );
    Ok(())
}

/// A multi-view + depth dataset of every source camera of `file`, rendered from a scene
/// (built-in name or JSON file) at `scale` once into the cache folder, then reused. The cache
/// key is the camera file's content, the scene and the scale (the built-in `lab` scene keeps
/// its older key).
pub(crate) fn cached_mvd(
    file: &lightfield::mpeg::CameraFile,
    scene: &str,
    scale: f64,
    spp: usize,
) -> Result<std::path::PathBuf> {
    let mut key = if scene == "lab" {
        format!("{}|{scale}", file.to_json_string())
    } else {
        let scene_json = serde_json::to_string(&load_scene(scene)?)?;
        format!("{}|{scale}|{scene_json}", file.to_json_string())
    };
    if spp > 1 {
        key.push_str(&format!("|spp{spp}"));
    }
    let dir = cache_dir().join(format!(
        "mvd-{}-{:016x}",
        file.content_name.clone().unwrap_or_else(|| "rig".into()),
        fnv1a(key.as_bytes())
    ));
    if !dir.join(lightfield::mvd::CAMERAS_FILE).exists() {
        eprintln!(
            "rendering the {scene} dataset ({} views at scale {scale}, {spp}x{spp} samples per \
             pixel) into {} (once)...",
            file.source_cameras().len(),
            dir.display()
        );
        lightfield::mvd::write_mvd(
            &dir,
            &load_scene(scene)?,
            file,
            &[],
            scale,
            &RenderOptions {
                samples_per_axis: spp.max(1),
                ..Default::default()
            },
            true,
        )?;
    } else if !dir.join(lightfield::mvd::RENDER_FILE).exists() {
        // Cached by an lfvr from before datasets recorded their render: the key says how.
        let opts = RenderOptions {
            samples_per_axis: spp.max(1),
            ..Default::default()
        };
        lightfield::mvd::RenderRecord::new(&load_scene(scene)?, &opts, scale).write(&dir)?;
    }
    Ok(dir)
}

/// A dataset's source views with their point clouds at down-sampling `d`.
pub(crate) struct Rig {
    pub(crate) file: lightfield::mpeg::CameraFile,
    pub(crate) sources: Vec<lightfield::mpeg::Camera>,
    pub(crate) clouds: Vec<lightfield::select::PointCloud>,
}

impl Rig {
    pub(crate) fn load(dataset: &Path, d: usize) -> Result<Self> {
        use lightfield::mvd::MvdDataset;
        if !matches!(d, 1 | 2 | 4 | 8 | 16) {
            bail!("-d must be one of 1, 2, 4, 8, 16, got {d}");
        }
        let ds = MvdDataset::open(dataset)?;
        let sources: Vec<lightfield::mpeg::Camera> =
            ds.source_views().into_iter().cloned().collect();
        if sources.is_empty() {
            bail!(
                "{}: no source view has both its texture and depth file",
                dataset.display()
            );
        }
        let clouds = sources
            .iter()
            .map(|c| {
                let depth = ds.depth(&c.name, 0)?;
                Ok(lightfield::select::PointCloud::from_depth(c, &depth, d)?)
            })
            .collect::<Result<_>>()?;
        Ok(Self {
            file: ds.cameras.clone(),
            sources,
            clouds,
        })
    }

    /// The first source camera's projection at a pose relative to the rig centre.
    pub(crate) fn target(&self, pose: [f64; 6]) -> lightfield::mpeg::Camera {
        lightfield::mvd::target_camera(&self.file, &self.sources[0], pose)
    }

    /// Camera `like`'s projection and size at a pose relative to the rig centre.
    pub(crate) fn target_like(
        &self,
        like: &lightfield::mpeg::Camera,
        pose: [f64; 6],
    ) -> lightfield::mpeg::Camera {
        lightfield::mvd::target_camera(&self.file, like, pose)
    }

    pub(crate) fn masks(&self, target: &lightfield::mpeg::Camera) -> Vec<lightfield::select::Mask> {
        use lightfield::select::{HoleFilter, coverage_masks};
        coverage_masks(&self.clouds, target, HoleFilter::default())
    }

    pub(crate) fn select(
        &self,
        algo: SelectAlgo,
        k: usize,
        target: &lightfield::mpeg::Camera,
        masks: &[lightfield::select::Mask],
    ) -> Result<lightfield::select::Selection> {
        use lightfield::select as sel;
        let refs: Vec<&lightfield::mpeg::Camera> = self.sources.iter().collect();
        Ok(match algo {
            SelectAlgo::Greedy => sel::greedy(masks, k),
            SelectAlgo::Importance => sel::pixel_importance(masks, k),
            SelectAlgo::Optimal => sel::optimal(masks, k),
            SelectAlgo::Geometry => {
                sel::geometry_baseline(&refs, target, k, sel::GeometryWeights::default(), masks)
            }
            SelectAlgo::All => sel::all_views(masks),
            SelectAlgo::Offline => {
                bail!("the offline algorithm needs a table: see `lfvr select --offline`")
            }
        })
    }
}

fn offline_build(args: &OfflineBuild) -> Result<()> {
    use lightfield::select::offline::{OfflineGrid, OfflineTable};
    refuse_inputs_as_output(&args.output, &[&args.dataset])?;
    refuse_existing(&args.output, args.force)?;
    if args.algo == SelectAlgo::Offline || args.algo == SelectAlgo::All {
        bail!("--algo must be greedy, optimal, importance or geometry");
    }
    let rig = Rig::load(&args.dataset, args.d)?;
    let grid = OfflineGrid::table_4_4();
    let total = grid.len().div_ceil(args.shard.1) as u64;
    let pb = bar(total, "offline sets");
    let names = rig.sources.iter().map(|c| c.name.clone()).collect();
    let table = OfflineTable::precompute(
        grid,
        &format!("{:?}", args.algo).to_lowercase(),
        args.k,
        args.d,
        names,
        args.shard,
        |v| {
            let target = rig.target([v[0], v[1], 0.0, v[2], v[3], 0.0]);
            let masks = rig.masks(&target);
            Ok(rig
                .select(args.algo, args.k, &target, &masks)
                .map_err(|e| lightfield::LfError::Invalid(e.to_string()))?
                .views)
        },
        &mut |done, _| pb.set_position(done as u64),
    )?;
    pb.finish_and_clear();
    table.write(&args.output)?;
    println!(
        "wrote {} of {} viewpoint sets (shard {}/{}) to {}",
        table.sets.len(),
        grid.len(),
        args.shard.0,
        args.shard.1,
        args.output.display()
    );
    Ok(())
}

fn offline_merge(args: &OfflineMerge) -> Result<()> {
    use lightfield::select::offline::OfflineTable;
    let inputs: Vec<&Path> = args.parts.iter().map(PathBuf::as_path).collect();
    refuse_inputs_as_output(&args.output, &inputs)?;
    refuse_existing(&args.output, args.force)?;
    let parts = args
        .parts
        .iter()
        .map(|p| OfflineTable::read(p))
        .collect::<Result<Vec<_>, _>>()?;
    let table = OfflineTable::merge(parts)?;
    table.write(&args.output)?;
    println!(
        "merged {} shards into {} viewpoint sets -> {}",
        args.parts.len(),
        table.sets.len(),
        args.output.display()
    );
    Ok(())
}

fn select(args: &SelectArgs) -> Result<()> {
    use lightfield::select::{self as sel, offline::OfflineTable};
    if args.k == 0 {
        bail!("-k must be at least 1");
    }
    let t = Instant::now();
    let rig = Rig::load(&args.dataset, args.d)?;
    let target = rig.target(args.pose);
    let masks = rig.masks(&target);
    let mask_ms = t.elapsed().as_secs_f64() * 1e3;
    let sources = &rig.sources;
    let s = if args.algo == SelectAlgo::Offline {
        let path = args
            .offline
            .as_ref()
            .context("--algo offline needs --offline FILE (from `lfvr offline merge`)")?;
        let t = Instant::now();
        let table = OfflineTable::read(path)?;
        let names: Vec<&str> = sources.iter().map(|c| c.name.as_str()).collect();
        if table
            .views
            .iter()
            .map(String::as_str)
            .ne(names.iter().copied())
        {
            bail!(
                "{}: the table was made for views {:?}, the dataset has {:?}",
                path.display(),
                table.views,
                names
            );
        }
        let [x, y, _, yaw, pitch, _] = args.pose;
        let views = table
            .lookup([x, y, yaw, pitch])
            .context("the table has no set for the nearest viewpoint")?
            .to_vec();
        sel::Selection::measure(&masks, views, t)
    } else {
        rig.select(args.algo, args.k, &target, &masks)?
    };
    if let Some(dir) = &args.masks {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the mask folder {}", dir.display()))?;
        for (c, m) in sources.iter().zip(&masks) {
            m.save_png(&dir.join(format!("{}.png", c.name)))?;
        }
    }
    let names: Vec<&str> = s.views.iter().map(|&i| sources[i].name.as_str()).collect();
    let select_ms = s.time.as_secs_f64() * 1e3;
    println!(
        "{:?} k = {} d = {}: views {} cover {:.3} % of the target; masks {mask_ms:.1} ms, selection {select_ms:.3} ms",
        args.algo,
        args.k,
        args.d,
        names.join(", "),
        100.0 * s.coverage
    );
    if args.json {
        let j = serde_json::json!({
            "algo": format!("{:?}", args.algo).to_lowercase(),
            "k": args.k,
            "d": args.d,
            "views": names,
            "coverage": 100.0 * s.coverage,
            "mask_ms": mask_ms,
            "select_ms": select_ms,
        });
        println!("{j}");
    }
    Ok(())
}

/// `lfvr synth`: the view at a head pose from a dataset's reference views.
fn synth(args: &SynthArgs) -> Result<()> {
    use lightfield::mvd::{MvdDataset, target_camera};
    use lightfield::synth::{synthesize, synthesize_reference};
    if let Some(config) = &args.config {
        return synth_config(config, args);
    }
    // clap requires these without a config.
    let (Some(dataset), Some(pose), Some(output)) = (&args.dataset, args.pose, &args.output) else {
        bail!("--dataset, --pose and -o are needed without an RVS configuration file");
    };
    let outputs: Vec<&Path> = std::iter::once(output.as_path())
        .chain(args.depth.as_deref())
        .chain(args.mask.as_deref())
        .collect();
    for (i, o) in outputs.iter().enumerate() {
        refuse_existing(o, args.force)?;
        if outputs[..i].contains(o) {
            bail!("{} is named as two outputs", o.display());
        }
    }
    let settings = synth_settings(args, None);
    let ds = MvdDataset::open(dataset)?;
    let sources: Vec<lightfield::mpeg::Camera> = ds.source_views().into_iter().cloned().collect();
    let first = sources.first().with_context(|| {
        format!(
            "{}: no source view has both its texture and depth file",
            dataset.display()
        )
    })?;
    let like = match &args.target_camera {
        Some(name) => ds.cameras.camera(name).with_context(|| {
            format!(
                "--target-camera {name}: {} has no such camera",
                dataset.join(lightfield::mvd::CAMERAS_FILE).display()
            )
        })?,
        None => first,
    };
    let target = target_camera(&ds.cameras, like, pose);
    let t = Instant::now();
    let (names, coverage): (Vec<String>, Option<f64>) = if args.views.is_empty() {
        if args.k == 0 {
            bail!("-k must be at least 1");
        }
        if matches!(args.select, SelectAlgo::Offline) {
            bail!(
                "--select offline needs a table: pick the views with `lfvr select --algo offline` and pass them as --views"
            );
        }
        let rig = Rig::load(dataset, args.d)?;
        let masks = rig.masks(&target);
        let s = rig.select(args.select, args.k, &target, &masks)?;
        (
            s.views
                .iter()
                .map(|&i| rig.sources[i].name.clone())
                .collect(),
            Some(s.coverage),
        )
    } else {
        for n in &args.views {
            if !sources.iter().any(|c| &c.name == n) {
                bail!(
                    "--views: {} has no source view `{n}` with texture and depth (it has {})",
                    dataset.display(),
                    sources
                        .iter()
                        .map(|c| c.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
        (args.views.clone(), None)
    };
    let select_ms = t.elapsed().as_secs_f64() * 1e3;
    let loaded: Vec<(lightfield::mpeg::Camera, RgbImage, Vec<f32>)> = names
        .iter()
        .map(|n| {
            let c = sources
                .iter()
                .find(|c| &c.name == n)
                .expect("checked above")
                .clone();
            Ok((c, ds.texture(n, 0)?, ds.depth(n, 0)?))
        })
        .collect::<Result<_>>()?;
    let views = source_views(&loaded);
    let t = Instant::now();
    let out = if args.reference {
        synthesize_reference(&views, &target, &settings)?
    } else {
        synthesize(&views, &target, &settings)?
    };
    let synth_ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(path) = &args.depth {
        let map = lightfield::DepthMap::new(
            target.width(),
            target.height(),
            out.depth.clone(),
            lightfield::DepthKind::Distance,
        )?;
        io::write_depth(path, &map, io::DEFAULT_PNG_SCALE)?;
    }
    out.color.save_png(output)?;
    if let Some(path) = &args.mask {
        let w = target.width();
        lightfield::select::Mask::from_fn(w, target.height(), |x, y| out.covered[y * w + x])
            .save_png(path)?;
    }
    println!(
        "synthesized the {}x{} view at pose {:?} from {} in {synth_ms:.0} ms: {:.3} % covered before inpainting; {}",
        target.width(),
        target.height(),
        pose,
        names.join(", "),
        100.0 * out.coverage(),
        output.display()
    );
    if args.json {
        let j = serde_json::json!({
            "views": names,
            "size": [target.width(), target.height()],
            "coverage": 100.0 * out.coverage(),
            "selection_coverage": coverage.map(|c| 100.0 * c),
            "select_ms": select_ms,
            "synth_ms": synth_ms,
        });
        println!("{j}");
    }
    Ok(())
}

/// The synthesizer settings of the command line (`config_factor`: an RVS configuration's
/// `BlendingFactor`, which `--blending-factor` overrides).
fn synth_settings(
    args: &SynthArgs,
    config_factor: Option<f64>,
) -> lightfield::synth::SynthSettings {
    use lightfield::synth::{Inpaint, SynthSettings};
    let defaults = SynthSettings::default();
    SynthSettings {
        blending_factor: args
            .blending_factor
            .or(config_factor)
            .unwrap_or(defaults.blending_factor),
        inpaint: match args.inpaint {
            InpaintChoice::Background => Inpaint::Background,
            InpaintChoice::Nearest => Inpaint::Nearest,
            InpaintChoice::None => Inpaint::None,
        },
    }
}

/// `lfvr synth CONFIG.json`: an RVS synthesis configuration, run as RVS runs it (see
/// `lightfield::mpeg::config`): every frame from `StartFrame` on, every virtual camera, at the
/// pose trace's row for the frame when there is a trace (its position added to the virtual
/// camera's, its rotation replacing the camera's). A YUV input of a single frame is a still
/// capture: it serves every frame.
fn synth_config(path: &Path, args: &SynthArgs) -> Result<()> {
    use lightfield::mpeg::{
        CameraFile, SynthesisConfig, YuvFormat, config::frame_file_name, read_depth_frame,
        read_texture, rgb_to_yuv_frame, write_frames,
    };
    use lightfield::synth::{SourceView, Synthesis, Synthesizer};
    let cfg = SynthesisConfig::from_json_file(path)?;
    for w in &cfg.warnings {
        eprintln!("warning: {w}");
    }
    let inputs = CameraFile::from_json_file(&cfg.input_cameras)?;
    let virtuals = CameraFile::from_json_file(&cfg.virtual_cameras)?;
    let find = |file: &CameraFile, at: &Path, name: &str, key: &str| {
        file.camera(name).cloned().with_context(|| {
            format!(
                "{}: `{key}` names `{name}`, which {} does not have",
                path.display(),
                at.display()
            )
        })
    };
    let cams: Vec<lightfield::mpeg::Camera> = cfg
        .input_names
        .iter()
        .map(|n| find(&inputs, &cfg.input_cameras, n, "InputCameraNames"))
        .collect::<Result<_>>()?;
    let vcams: Vec<lightfield::mpeg::Camera> = cfg
        .virtual_names
        .iter()
        .map(|n| find(&virtuals, &cfg.virtual_cameras, n, "VirtualCameraNames"))
        .collect::<Result<_>>()?;
    let trace = match &cfg.pose_trace {
        Some(p) => {
            let t = lightfield::trace::read_pose_trace(p)?;
            if t.len() < cfg.start_frame + cfg.frames {
                bail!(
                    "{}: the pose trace has {} rows, but frames {}..{} are asked for \
                     (`StartFrame`, `NumberOfFrames` in {})",
                    p.display(),
                    t.len(),
                    cfg.start_frame,
                    cfg.start_frame + cfg.frames,
                    path.display()
                );
            }
            Some(t)
        }
        None => None,
    };
    // Every output is checked before anything is written; image outputs of several frames
    // need a frame pattern.
    let inputs_all: Vec<&Path> = cfg
        .view_images
        .iter()
        .chain(&cfg.depth_maps)
        .map(PathBuf::as_path)
        .chain([
            path,
            cfg.input_cameras.as_path(),
            cfg.virtual_cameras.as_path(),
        ])
        .collect();
    let is_yuv = |p: &Path| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("yuv"));
    for (i, o) in cfg.outputs.iter().enumerate() {
        if inputs_all.contains(&o.as_path()) {
            bail!(
                "{}: `OutputFiles` names the input {}",
                path.display(),
                o.display()
            );
        }
        if cfg.outputs[..i].contains(o) {
            bail!(
                "{}: `OutputFiles` names {} twice",
                path.display(),
                o.display()
            );
        }
        let per_frame = frame_file_name(o, 0).is_some();
        if !is_yuv(o) && cfg.frames > 1 && !per_frame {
            bail!(
                "{}: `OutputFiles` {}: {} frames need a frame pattern such as %04d in an image \
                 file name (or a .yuv file, which holds them all)",
                path.display(),
                o.display(),
                cfg.frames
            );
        }
        if per_frame {
            for f in 0..cfg.frames {
                refuse_existing(
                    &frame_file_name(o, cfg.start_frame + f).expect("a pattern"),
                    args.force,
                )?;
            }
        } else {
            refuse_existing(o, args.force)?;
        }
    }
    let settings = synth_settings(args, Some(cfg.blending_factor));
    let file_for = |p: &Path, frame: usize| -> (PathBuf, usize) {
        match frame_file_name(p, frame) {
            Some(f) => (f, 0),
            None => (p.to_path_buf(), frame),
        }
    };
    let mut synth = Synthesizer::new();
    let mut out = Synthesis::default();
    let mut yuv: Vec<Vec<lightfield::mpeg::YuvFrame>> = vec![Vec::new(); vcams.len()];
    let pb = bar((cfg.frames * vcams.len()) as u64, "synthesizing");
    let t = Instant::now();
    for f in 0..cfg.frames {
        let frame = cfg.start_frame + f;
        let loaded: Vec<(RgbImage, Vec<f32>)> = cams
            .iter()
            .zip(cfg.view_images.iter().zip(&cfg.depth_maps))
            .map(|(c, (tex, dep))| {
                let (tex, ti) = file_for(tex, frame);
                let color = if is_yuv(&tex) {
                    let ti = still_frame(&tex, YuvFormat::from_camera_texture(c)?, ti)?;
                    read_texture(&tex, c, ti)?
                } else {
                    io::read_rgb_image(&tex)?
                };
                let (dep, di) = file_for(dep, frame);
                let depth = if is_yuv(&dep) {
                    let di = still_frame(&dep, YuvFormat::from_camera_depth(c)?, di)?;
                    read_depth_frame(&dep, c, di)?
                } else {
                    io::read_depth(&dep, lightfield::DepthKind::Distance, io::DEFAULT_PNG_SCALE)?
                        .values
                };
                Ok((color, depth))
            })
            .collect::<Result<_>>()?;
        let views: Vec<SourceView<'_>> = cams
            .iter()
            .zip(&loaded)
            .map(|(camera, (color, depth))| SourceView {
                camera,
                color,
                depth,
            })
            .collect();
        for (v, vc) in vcams.iter().enumerate() {
            let mut target = vc.clone();
            if let Some(trace) = &trace {
                let p = &trace[frame];
                target.position += p.position;
                target.rotation_deg = [p.yaw_deg, p.pitch_deg, p.roll_deg];
            }
            synth.synthesize_into(&views, &target, &settings, &mut out)?;
            let o = &cfg.outputs[v];
            if is_yuv(o) {
                yuv[v].push(rgb_to_yuv_frame(&out.color, vc.bit_depth_color)?);
            } else {
                let (name, _) = file_for(o, frame);
                write_rgb_image(&name, &out.color)?;
            }
            pb.inc(1);
        }
    }
    pb.finish_and_clear();
    for (v, frames) in yuv.iter().enumerate() {
        if !frames.is_empty() {
            write_frames(&cfg.outputs[v], frames)?;
        }
    }
    println!(
        "synthesized {} frame(s) of {} virtual camera(s) from {} input views in {:.1} s: {}",
        cfg.frames,
        vcams.len(),
        cams.len(),
        t.elapsed().as_secs_f64(),
        cfg.outputs
            .iter()
            .map(|o| o.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// The frame of a YUV file to read for frame `frame`: itself, or frame 0 of a file that holds
/// a single frame (a still capture seen along a pose trace); past the end of a sequence, an
/// error naming the file.
fn still_frame(path: &Path, format: lightfield::mpeg::YuvFormat, frame: usize) -> Result<usize> {
    let n = lightfield::mpeg::frame_count(path, format)?;
    match n {
        1 => Ok(0),
        n if frame < n => Ok(frame),
        n => bail!(
            "{}: frame {frame} is asked for, the file holds {n} frames",
            path.display()
        ),
    }
}

/// Writes an RGB image as PNG (8-bit) or EXR (float) by the file's extension.
fn write_rgb_image(path: &Path, img: &RgbImage) -> Result<()> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
    {
        io::write_rgb_exr(path, img)?;
    } else {
        img.save_png(path)?;
    }
    Ok(())
}

/// `lfvr bench select`: mask generation and selection times per d on a generated dataset of the
/// rig (cached in the cache folder), for a pose 10 cm off the rig centre.
fn bench_select(args: &BenchSelect) -> Result<()> {
    use lightfield::select as sel;
    let (file, _) = load_rig(&args.rig)?;
    let dir = cached_mvd(&file, "lab", args.scale, 1)?;
    let runs = args.runs.max(1);
    let median = crate::bench::median;
    let pose = [0.1, -0.05, 0.0, 20.0, -10.0, 0.0];
    let mut per_d = serde_json::Map::new();
    let mut summary = serde_json::Map::new();
    let mut views = 0;
    let mut size = [0u32; 2];
    for d in [16usize, 8, 4, 2, 1] {
        let rig = Rig::load(&dir, d)?;
        views = rig.sources.len();
        size = rig.sources[0].resolution;
        let target = rig.target(pose);
        let n = if d == 1 { runs.min(3) } else { runs };
        let mut mask_t = Vec::new();
        let mut masks = Vec::new();
        for _ in 0..n {
            let t = Instant::now();
            masks = rig.masks(&target);
            mask_t.push(t.elapsed().as_secs_f64() * 1e3);
        }
        // The two phases apart: warping, then hole filtering (both parallel over views).
        let (mut warp_t, mut filter_t) = (Vec::new(), Vec::new());
        for _ in 0..n {
            use rayon::prelude::*;
            let t = Instant::now();
            let raw: Vec<sel::Mask> = rig.clouds.par_iter().map(|c| c.warp(&target)).collect();
            warp_t.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            let filtered: Vec<sel::Mask> = raw
                .par_iter()
                .map(|m| m.hole_filter(sel::HoleFilter::default()))
                .collect();
            filter_t.push(t.elapsed().as_secs_f64() * 1e3);
            debug_assert_eq!(filtered, masks);
        }
        let (warp_ms, filter_ms) = (median(warp_t), median(filter_t));
        // The naive baseline in the same run: f64 `Camera::project` point by point and the
        // summed-area hole filter (views in parallel too); skipped at d <= 2, where it takes
        // seconds.
        let naive_ms = (d >= 4).then(|| {
            use rayon::prelude::*;
            let f = sel::HoleFilter::default();
            median(
                (0..runs.min(3))
                    .map(|_| {
                        let t = Instant::now();
                        let naive: Vec<sel::Mask> = rig
                            .clouds
                            .par_iter()
                            .map(|c| c.warp_reference(&target).hole_filter_reference(f))
                            .collect();
                        std::hint::black_box(naive);
                        t.elapsed().as_secs_f64() * 1e3
                    })
                    .collect(),
            )
        });
        let mut sel_t = Vec::new();
        let mut g = sel::greedy(&masks, args.k);
        for _ in 0..runs * 4 {
            g = sel::greedy(&masks, args.k);
            sel_t.push(g.time.as_secs_f64() * 1e3);
        }
        let (mask_ms, select_ms) = (median(mask_t), median(sel_t));
        println!(
            "d {d:2}: mask {mask_ms:9.2} ms (warp {warp_ms:8.2}, filter {filter_ms:8.2}){}  greedy {select_ms:8.3} ms  coverage {:.3} %",
            naive_ms.map_or(String::new(), |n| format!(
                ", naive {n:.1} ms = {:.0}x",
                n / mask_ms
            )),
            100.0 * g.coverage
        );
        per_d.insert(
            d.to_string(),
            serde_json::json!({
                "mask_ms": mask_ms,
                "warp_ms": warp_ms,
                "filter_ms": filter_ms,
                "naive_mask_ms": naive_ms,
                "select_ms": select_ms,
                "coverage": 100.0 * g.coverage,
            }),
        );
        if d == 8 {
            let mut opt_t = Vec::new();
            let mut o = sel::optimal(&masks, args.k);
            for _ in 0..runs {
                o = sel::optimal(&masks, args.k);
                opt_t.push(o.time.as_secs_f64() * 1e3);
            }
            let geo = rig.select(SelectAlgo::Geometry, args.k, &target, &masks)?;
            let imp = sel::pixel_importance(&masks, args.k);
            let optimal_ms = median(opt_t);
            // Greedy runs on one thread; brute force on one thread too, for the like-for-like
            // ratio.
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .context("cannot start a one-thread pool")?;
            let opt1_t: Vec<f64> = (0..runs)
                .map(|_| {
                    one.install(|| sel::optimal(&masks, args.k))
                        .time
                        .as_secs_f64()
                        * 1e3
                })
                .collect();
            let optimal_1t_ms = median(opt1_t);
            println!(
                "d  8: optimal {optimal_ms:.2} ms on {} threads, {optimal_1t_ms:.2} ms on one ({:.1}x greedy's one thread); coverage greedy {:.3} %, optimal {:.3} %, geometry {:.3} %, importance {:.3} %",
                rayon::current_num_threads(),
                optimal_1t_ms / select_ms,
                100.0 * g.coverage,
                100.0 * o.coverage,
                100.0 * geo.coverage,
                100.0 * imp.coverage
            );
            summary.insert("greedy_ms".into(), select_ms.into());
            summary.insert("optimal_ms".into(), optimal_ms.into());
            summary.insert("optimal_1t_ms".into(), optimal_1t_ms.into());
            summary.insert("threads".into(), rayon::current_num_threads().into());
            summary.insert("coverage_greedy".into(), (100.0 * g.coverage).into());
            summary.insert("coverage_optimal".into(), (100.0 * o.coverage).into());
            summary.insert("coverage_geometry".into(), (100.0 * geo.coverage).into());
            summary.insert("coverage_importance".into(), (100.0 * imp.coverage).into());
        }
    }
    if args.json {
        let mut j = serde_json::Map::new();
        j.insert("views".into(), views.into());
        j.insert("size".into(), serde_json::json!(size));
        j.insert("k".into(), args.k.into());
        j.insert("pose".into(), serde_json::json!(pose));
        j.insert("d".into(), serde_json::Value::Object(per_d));
        j.extend(summary);
        println!("{}", serde_json::Value::Object(j));
    }
    Ok(())
}

/// `lfvr bench synth`: the fast synthesizer against the reference on the greedy-selected views
/// of a generated dataset (cached), and the quality of its view against the true view.
fn bench_synth(args: &BenchSynth) -> Result<()> {
    use lightfield::metrics;
    use lightfield::mvd::{MvdDataset, render_view, scene_origin, target_camera};
    use lightfield::synth::{SynthSettings, Synthesis, Synthesizer, synthesize_reference};
    if args.k == 0 {
        bail!("-k must be at least 1");
    }
    let (file, _) = load_rig(&args.rig)?;
    let dir = cached_mvd(&file, &args.scene, args.scale, args.spp)?;
    let ds = MvdDataset::open(&dir)?;
    let rig = Rig::load(&dir, args.d)?;
    let first = rig
        .sources
        .first()
        .with_context(|| format!("{}: no source views", dir.display()))?;
    let target = target_camera(&ds.cameras, first, args.pose);
    let masks = rig.masks(&target);
    let greedy = rig.select(SelectAlgo::Greedy, args.k, &target, &masks)?;
    let load = |names: &[usize]| -> Result<Vec<(lightfield::mpeg::Camera, RgbImage, Vec<f32>)>> {
        names
            .iter()
            .map(|&i| {
                let c = rig.sources[i].clone();
                let (t, d) = (ds.texture(&c.name, 0)?, ds.depth(&c.name, 0)?);
                Ok((c, t, d))
            })
            .collect()
    };
    let chosen = load(&greedy.views)?;
    let views = source_views(&chosen);
    let settings = SynthSettings::default();
    let mut synth = Synthesizer::new();
    let mut out = Synthesis::default();
    // The first run allocates the buffers (page faults included): reported on its own.
    let t = Instant::now();
    synth.synthesize_into(&views, &target, &settings, &mut out)?;
    let first_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut times = Vec::new();
    for _ in 0..args.runs.max(1) {
        let t = Instant::now();
        synth.synthesize_into(&views, &target, &settings, &mut out)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let synth_ms = crate::bench::median(times);
    let stages = synth.timings();
    let reference = if args.no_reference {
        None
    } else {
        eprintln!("running the single-threaded reference synthesizer once...");
        let t = Instant::now();
        let r = synthesize_reference(&views, &target, &settings)?;
        Some((t.elapsed().as_secs_f64() * 1e3, r))
    };
    eprintln!(
        "rendering the true target view ({0}x{0} samples per pixel)...",
        args.spp.max(1)
    );
    let scene = load_scene(&args.scene)?;
    let opts = RenderOptions {
        samples_per_axis: args.spp.max(1),
        ..Default::default()
    };
    let (truth, _) = render_view(&scene, &target, scene_origin(&ds.cameras), &opts);
    eprintln!("synthesizing from all {} views...", rig.sources.len());
    let all_idx: Vec<usize> = (0..rig.sources.len()).collect();
    let all = load(&all_idx)?;
    let mut all_out = Synthesis::default();
    synth.synthesize_into(&source_views(&all), &target, &settings, &mut all_out)?;
    let psnr_gt = metrics::psnr_rgb(&out.color, &truth, None)?;
    let psnr_luma_gt = metrics::psnr_luma(&out.color, &truth, None)?;
    let wspsnr_gt = metrics::ws_psnr(&out.color, &truth, None)?;
    let ssim_gt = metrics::ssim(&out.color, &truth, None)?;
    let psnr_all = metrics::psnr_rgb(&out.color, &all_out.color, None)?;
    let psnr_all_gt = metrics::psnr_luma(&all_out.color, &truth, None)?;
    let (reference_ms, fast_vs_reference) = match &reference {
        Some((ms, r)) => (
            Some(*ms),
            Some(metrics::psnr_rgb(&out.color, &r.color, None)?),
        ),
        None => (None, None),
    };
    let names: Vec<&str> = greedy
        .views
        .iter()
        .map(|&i| rig.sources[i].name.as_str())
        .collect();
    let (w, h) = (target.width(), target.height());
    println!(
        "view synthesis, {w}x{h} target at pose {:?} from {} ({}; greedy, d = {}), {} threads:",
        args.pose,
        names.len(),
        names.join(", "),
        args.d,
        rayon::current_num_threads()
    );
    println!(
        "  synth_ms        {synth_ms:9.1}   fast path, median of {} runs (buffers reused)",
        args.runs.max(1)
    );
    println!(
        "                            last run: meshes {:.1}, raster + blend {:.1}, inpaint {:.1}",
        stages.mesh_ms, stages.raster_ms, stages.inpaint_ms
    );
    println!("  first_ms        {first_ms:9.1}   fast path, first run (fresh buffers)");
    if let (Some(r), Some(p)) = (reference_ms, fast_vs_reference) {
        println!(
            "  reference_ms    {r:9.1}   = {:.1}x synth_ms; the fast path's view is {p:.1} dB from the reference's",
            r / synth_ms
        );
    }
    println!(
        "  coverage        {:9.3} % before inpainting",
        100.0 * out.coverage()
    );
    println!(
        "  psnr_gt         {psnr_gt:9.2} dB RGB against the true view ({0}x{0} spp)",
        args.spp.max(1)
    );
    println!("  psnr_luma_gt    {psnr_luma_gt:9.2} dB luma (BT.709)");
    println!("  wspsnr_gt       {wspsnr_gt:9.2} dB WS-PSNR RGB");
    println!("  ssim_gt         {ssim_gt:9.4}");
    println!(
        "  psnr_all        {psnr_all:9.2} dB RGB against the all-views synthesis (thesis Fig. 4.10)"
    );
    println!(
        "  psnr_luma_all_gt {psnr_all_gt:8.2} dB luma, all-views synthesis against the true view"
    );
    if args.json {
        let j = serde_json::json!({
            "size": [w, h],
            "views": names,
            "pose": args.pose,
            "d": args.d,
            "spp": args.spp,
            "scene": args.scene,
            "rig": file.content_name,
            "threads": rayon::current_num_threads(),
            "synth_ms": synth_ms,
            "first_ms": first_ms,
            "mesh_ms": stages.mesh_ms,
            "raster_ms": stages.raster_ms,
            "inpaint_ms": stages.inpaint_ms,
            "reference_ms": reference_ms,
            "reference_over_synth": reference_ms.map(|r| r / synth_ms),
            "psnr_fast_vs_reference": fast_vs_reference,
            "coverage": out.coverage(),
            "psnr_gt": psnr_gt,
            "psnr_luma_gt": psnr_luma_gt,
            "wspsnr_gt": wspsnr_gt,
            "ssim_gt": ssim_gt,
            "psnr_all": psnr_all,
            "psnr_luma_all_gt": psnr_all_gt,
        });
        println!("{j}");
    }
    Ok(())
}

/// Borrowed synthesizer inputs of loaded views.
pub(crate) fn source_views(
    v: &[(lightfield::mpeg::Camera, RgbImage, Vec<f32>)],
) -> Vec<lightfield::synth::SourceView<'_>> {
    v.iter()
        .map(|(camera, color, depth)| lightfield::synth::SourceView {
            camera,
            color,
            depth,
        })
        .collect()
}

/// `lfvr metrics`: PSNR, luma PSNR, SSIM (and WS-PSNR) of an image against a reference.
fn metrics(args: &MetricsArgs) -> Result<()> {
    use lightfield::metrics;
    // A YUV file's camera, from `--yuv-camera FILE:NAME`.
    let camera = match &args.yuv_camera {
        None => None,
        Some(spec) => {
            let (file, name) = spec
                .rsplit_once(':')
                .with_context(|| format!("--yuv-camera {spec}: expected CAMERAS.json:NAME"))?;
            let cams = lightfield::mpeg::CameraFile::from_json_file(file)?;
            Some(
                cams.camera(name)
                    .cloned()
                    .with_context(|| format!("--yuv-camera: {file} has no camera `{name}`"))?,
            )
        }
    };
    let read = |path: &Path| -> Result<RgbImage> {
        let yuv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("yuv"));
        if !yuv {
            return Ok(io::read_rgb_image(path)?);
        }
        let c = camera.as_ref().with_context(|| {
            format!(
                "{}: a YUV file needs --yuv-camera CAMERAS.json:NAME for its size and bit depth",
                path.display()
            )
        })?;
        Ok(lightfield::mpeg::read_texture(path, c, args.frame)?)
    };
    let a = read(&args.image)?;
    let b = read(&args.reference)?;
    if (a.width, a.height) != (b.width, b.height) {
        bail!(
            "{} is {}x{} pixels but the reference {} is {}x{}",
            args.image.display(),
            a.width,
            a.height,
            args.reference.display(),
            b.width,
            b.height
        );
    }
    let mask = match &args.mask {
        Some(path) => {
            let (w, h, m) = io::read_mask_image(path)?;
            if (w, h) != (a.width, a.height) {
                bail!(
                    "the mask {} is {w}x{h} pixels, the images {}x{}",
                    path.display(),
                    a.width,
                    a.height
                );
            }
            Some(m)
        }
        None => None,
    };
    let m = mask.as_deref();
    let pixels = m.map_or(a.width * a.height, |m| m.iter().filter(|&&v| v).count());
    if pixels == 0 {
        bail!("the mask selects no pixels");
    }
    let psnr = metrics::psnr_rgb(&a, &b, m)?;
    let psnr_luma = metrics::psnr_luma(&a, &b, m)?;
    let ssim = metrics::ssim(&a, &b, m)?;
    let ws = if args.equirect {
        Some(metrics::ws_psnr(&a, &b, m)?)
    } else {
        None
    };
    let total = a.width * a.height;
    println!(
        "{} against {}, {} of {} pixels{}:",
        args.image.display(),
        args.reference.display(),
        pixels,
        total,
        match &args.mask {
            Some(p) => format!(" (the mask {})", p.display()),
            None => String::new(),
        }
    );
    println!("  psnr_rgb   {psnr:8.3} dB");
    println!("  psnr_luma  {psnr_luma:8.3} dB (BT.709)");
    if let Some(ws) = ws {
        println!("  ws_psnr    {ws:8.3} dB (RGB, latitude-weighted)");
    }
    println!("  ssim       {ssim:8.5} (luma, 11x11 Gaussian window, sigma 1.5)");
    if args.json {
        let j = serde_json::json!({
            "image": args.image,
            "reference": args.reference,
            "mask": args.mask,
            "pixels": pixels,
            "total_pixels": total,
            "psnr_rgb": psnr,
            "psnr_luma": psnr_luma,
            "ws_psnr": ws,
            "ssim": ssim,
        });
        println!("{j}");
    }
    Ok(())
}
