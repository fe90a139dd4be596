//! View synthesis and its metrics: `lfvr synth` (arguments or an RVS configuration) and `lfvr metrics`.

use crate::cli::*;
use crate::data::*;
use crate::output::*;
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use lightfield::RgbImage;
use lightfield::io::{self};
use lightfield::select::Selector;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// `lfvr synth`: the view at a head pose from a dataset's reference views.
pub(crate) fn synth(args: &SynthArgs) -> Result<()> {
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
        refuse_inputs_as_output(o, &[dataset])?;
        refuse_existing(o, args.force)?;
        if outputs[..i].contains(o) {
            bail!("{} is named as two outputs", o.display());
        }
    }
    let settings = synth_settings(args, None);
    let mut ds = MvdDataset::open(dataset)?;
    if let Some(coding) = args.yuv_coding {
        ds.coding = coding;
    }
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
    let target = target_camera(&ds.cameras, like, &pose);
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
        let rig = Selector::open(dataset, args.d)?;
        let masks = rig.masks(&target);
        let algo = args
            .select
            .algorithm()
            .context("--select offline needs a table")?;
        let s = rig.select(algo, args.k, &target, &masks, None);
        (
            s.views
                .iter()
                .map(|&i| rig.sources()[i].name.clone())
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
    // The colour, depth and mask land together.
    let mut outputs: Vec<Output> = vec![(output.clone(), Box::new(|p| Ok(out.color.save_png(p)?)))];
    if let Some(path) = &args.depth {
        let map = lightfield::DepthMap::new(
            target.width(),
            target.height(),
            out.depth.clone(),
            lightfield::DepthKind::Distance,
        )?;
        outputs.push((
            path.clone(),
            Box::new(move |p| Ok(io::write_depth(p, &map, io::DEFAULT_PNG_SCALE)?)),
        ));
    }
    if let Some(path) = &args.mask {
        let w = target.width();
        let mask =
            lightfield::select::Mask::from_fn(w, target.height(), |x, y| out.covered[y * w + x]);
        outputs.push((path.clone(), Box::new(move |p| Ok(mask.save_png(p)?))));
    }
    write_outputs(outputs)?;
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
pub(crate) fn synth_settings(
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
pub(crate) fn synth_config(path: &Path, args: &SynthArgs) -> Result<()> {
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
    // The textures' coding: the user's, or what a dataset folder holding the input camera file
    // records (the default of MPEG content otherwise). YUV outputs are written in it too.
    let coding = match args.yuv_coding {
        Some(c) => c,
        None => lightfield::mvd::folder_coding(
            cfg.input_cameras.parent().unwrap_or_else(|| Path::new(".")),
        )?,
    };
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
    for (i, o) in cfg.outputs.iter().enumerate() {
        refuse_inputs_as_output(o, &inputs_all)
            .with_context(|| format!("{}: `OutputFiles`", path.display()))?;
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
                    read_texture(&tex, c, ti, coding)?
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
                yuv[v].push(rgb_to_yuv_frame(&out.color, vc.bit_depth_color, coding)?);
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

/// Whether `p` names a planar YUV file (by its `.yuv` extension).
fn is_yuv(p: &Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("yuv"))
}

/// The frame of a YUV file to read for frame `frame`: itself, or frame 0 of a file that holds
/// a single frame (a still capture seen along a pose trace); past the end of a sequence, an
/// error naming the file.
pub(crate) fn still_frame(
    path: &Path,
    format: lightfield::mpeg::YuvFormat,
    frame: usize,
) -> Result<usize> {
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

/// `lfvr metrics`: PSNR, luma PSNR, SSIM (and WS-PSNR) of an image against a reference.
pub(crate) fn metrics(args: &MetricsArgs) -> Result<()> {
    use lightfield::metrics;
    if args.opencv_png && is_yuv(&args.image) {
        bail!(
            "--opencv-png: {} is a YUV file, read with its own coding; the option is for \
             PNG output that OpenCV converted from YUV",
            args.image.display()
        );
    }
    // A YUV file's camera, from `--yuv-camera FILE:NAME`, and the file's folder.
    let camera = match &args.yuv_camera {
        None => None,
        Some(spec) => {
            let (file, name) = spec
                .rsplit_once(':')
                .with_context(|| format!("--yuv-camera {spec}: expected CAMERAS.json:NAME"))?;
            let cams = lightfield::mpeg::CameraFile::from_json_file(file)?;
            let camera = cams
                .camera(name)
                .cloned()
                .with_context(|| format!("--yuv-camera: {file} has no camera `{name}`"))?;
            let folder = Path::new(file).parent().unwrap_or_else(|| Path::new("."));
            Some((camera, folder.to_path_buf()))
        }
    };
    // YUV samples' coding: the user's, or what the dataset holding the camera file records.
    let coding = match (args.yuv_coding, &camera) {
        (Some(c), _) => c,
        (None, Some((_, folder))) => lightfield::mvd::folder_coding(folder)?,
        (None, None) => lightfield::mpeg::YuvCoding::default(),
    };
    let camera = camera.map(|(c, _)| c);
    let read = |path: &Path| -> Result<RgbImage> {
        if !is_yuv(path) {
            return Ok(io::read_rgb_image(path)?);
        }
        let c = camera.as_ref().with_context(|| {
            format!(
                "{}: a YUV file needs --yuv-camera CAMERAS.json:NAME for its size and bit depth",
                path.display()
            )
        })?;
        Ok(lightfield::mpeg::read_texture(path, c, args.frame, coding)?)
    };
    let mut a = read(&args.image)?;
    if args.opencv_png {
        let bits = camera.as_ref().map_or(10, |c| c.bit_depth_color);
        a = lightfield::mpeg::undo_opencv_yuv_to_rgb(&a, coding, bits);
    }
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
