//! `lfvr generate ...`: light fields, multi-view datasets, target views, rigs and pose traces.

use crate::cli::*;
use crate::data::*;
use crate::output::*;
use anyhow::{Context, Result, bail};
use lightfield::io::{self, Format};
use lightfield::render::RenderOptions;
use std::time::Instant;

/// `lfvr generate rig`: a built-in rig's camera file.
/// `lfvr generate scene`: a built-in scene as an editable JSON description.
pub(crate) fn scene(args: &GenerateScene) -> Result<()> {
    refuse_existing(&args.output, args.force)?;
    let Some(scene) = lightfield::render::Scene::by_name(&args.name) else {
        bail!(
            "`{}` is not a built-in scene ({})",
            args.name,
            lightfield::render::Scene::builtin_names().join(", ")
        );
    };
    let mut text = scene.to_json();
    text.push('\n');
    lightfield::atomic::write_file(&args.output, text.as_bytes())?;
    println!("wrote the {} scene to {}", args.name, args.output.display());
    Ok(())
}

pub(crate) fn rig(args: &GenerateRig) -> Result<()> {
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

pub(crate) fn light_field(args: &GenerateLightField) -> Result<()> {
    refuse_inputs_as_output(&args.output, &Vec::from_iter(scene_file(&args.spec.scene)))?;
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

pub(crate) fn mvd(args: &GenerateMvd) -> Result<()> {
    use lightfield::mvd::{MvdDataset, write_mvd};
    let inputs: Vec<&std::path::Path> = scene_file(&args.scene)
        .into_iter()
        .chain(args.rig.cameras.as_deref())
        .collect();
    refuse_inputs_as_output(&args.output, &inputs)?;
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

pub(crate) fn trace(args: &GenerateTrace) -> Result<()> {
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

/// `lfvr generate target`: the ground-truth view at a pose.
pub(crate) fn target(args: &GenerateTarget) -> Result<()> {
    use lightfield::mvd::{MvdDataset, render_view, scene_origin, target_camera};
    let inputs: Vec<&std::path::Path> = std::iter::once(args.dataset.as_path())
        .chain(args.scene.as_deref().and_then(scene_file))
        .collect();
    for o in std::iter::once(&args.output).chain(&args.depth) {
        refuse_inputs_as_output(o, &inputs)?;
        refuse_existing(o, args.force)?;
    }
    if args.depth.as_ref() == Some(&args.output) {
        bail!("{} is named as two outputs", args.output.display());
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
    let target = target_camera(&ds.cameras, &reference, &args.pose);
    let t = Instant::now();
    let opts = RenderOptions {
        samples_per_axis: spp.max(1),
        ..Default::default()
    };
    let (image, depth) = render_view(&scene, &target, scene_origin(&ds.cameras), &opts);
    // The colour and the depth land together (a 16-bit PNG depth holds 0-65.535 m in
    // millimetres, and its writer refuses values past that).
    let mut outputs: Vec<Output> = Vec::new();
    if let Some(path) = &args.depth {
        let map = lightfield::DepthMap::new(
            image.width,
            image.height,
            depth,
            lightfield::DepthKind::Distance,
        )?;
        outputs.push((
            path.clone(),
            Box::new(move |p| Ok(io::write_depth(p, &map, io::DEFAULT_PNG_SCALE)?)),
        ));
    }
    outputs.push((args.output.clone(), Box::new(|p| Ok(image.save_png(p)?))));
    write_outputs(outputs)?;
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
