//! `lfvr bench focus`: the two methods of gaze-contingent depth of field on a synthesized view
//! (`lightfield::synth::focus`), against the ground-truth renderer's thin lens.
//!
//! The eye is a perspective camera at a head pose inside a generated dataset of a rig. It looks
//! at the gaze pixel, and the synthesized depth there is the focus distance.
//! - **Method A** blurs the synthesized view by its depth.
//! - **Method B** synthesizes the `n x n` eye positions of a square aperture and shift-sums
//!   them.
//! - **Truth:** the thin lens through a square aperture of the pupil's area, sampled
//!   `lens_samples^2` times.
//!
//! Each method's time is all it takes from the selected views (its syntheses, then its blur or
//! refocus), reported as a multiple of one synthesis of the eye's view in the same run. Both
//! focus at the depth the pinhole synthesis has under the gaze; for odd `n` that synthesis is
//! B's centre view, so B needs no other. The synthesis and A are medians of `--runs`; B runs
//! once.

use crate::cli::BenchFocus;
use crate::data::*;
use crate::output::write_rgb_image;
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use lightfield::RgbImage;
use lightfield::metrics;
use lightfield::mpeg::{Camera, Projection};
use lightfield::mvd::{MvdDataset, render_view, scene_origin, target_camera};
use lightfield::render::{RenderOptions, ThinLens, render_thin_lens};
use lightfield::stats::median;
use lightfield::synth::focus::{
    DepthOfField, SyntheticAperture, coc_radius_px, depth_of_field, focus_depth,
};
use lightfield::synth::{SynthSettings, Synthesis, Synthesizer};
use std::time::Instant;

/// Largest blur window method A is given, pixels.
const MAX_RADIUS_PX: usize = 24;

/// Largest side of the eye's view, pixels.
const MAX_SIDE: usize = 16384;

/// One method's result: its image, quality against the lens and time.
struct Row {
    name: String,
    image: RgbImage,
    ms: f64,
    syntheses: usize,
}

pub(crate) fn focus(args: &BenchFocus) -> Result<()> {
    let (w, h) = args.size;
    if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
        bail!("--size must be 1x1 to {MAX_SIDE}x{MAX_SIDE} pixels, got {w}x{h}");
    }
    let gaze = args.gaze.unwrap_or((w / 2, h / 2));
    if gaze.0 >= w || gaze.1 >= h {
        bail!("--gaze {},{} lies outside the {w}x{h} view", gaze.0, gaze.1);
    }
    if !(args.pupil_mm.is_finite() && args.pupil_mm > 0.0) {
        bail!(
            "--pupil-mm must be a positive number of millimetres, got {}",
            args.pupil_mm
        );
    }
    if args.k == 0 {
        bail!("-k must be at least 1");
    }
    if let Some(out) = &args.out {
        crate::output::check_out(out, args.force)?;
    }
    let pupil_m = args.pupil_mm * 1e-3;
    let (file, _) = load_rig(&args.data.rig)?;
    let dir = cached_mvd(&file, &args.data.scene, args.data.scale, args.data.spp)?;
    let ds = MvdDataset::open(&dir)?;
    let rig = open_selector(&dir, args.d)?;
    let first = rig
        .sources()
        .first()
        .with_context(|| format!("{}: no source views", dir.display()))?;
    // The eye: a perspective camera of --size and --fov-deg at the pose.
    let lightfield::render::Camera::Perspective {
        focal_px,
        principal_px,
        ..
    } = lightfield::render::Camera::perspective(w, h, args.fov_deg)
    else {
        unreachable!("a perspective camera")
    };
    let template = Camera::new(
        "eye",
        first.position,
        first.rotation_deg,
        [w as u32, h as u32],
        Projection::Perspective {
            focal: focal_px,
            principal: principal_px,
        },
        first.depth_range,
    );
    let mut eye = target_camera(&ds.cameras, &template, &args.data.pose);
    eye.name = "eye".into();
    let loaded = load_greedy(&rig, &ds, &eye, args.k)?;
    let views = source_views(&loaded);
    let settings = SynthSettings::default();
    let mut synth = Synthesizer::new();
    let mut pinhole = Synthesis::default();
    synth.synthesize_into(&views, &eye, &settings, &mut pinhole)?;
    let runs = args.runs.max(1);
    let mut times = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        synth.synthesize_into(&views, &eye, &settings, &mut pinhole)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let synth_ms = median(times);
    let focus_m = focus_depth(&pinhole.depth, w, gaze, 2)
        .with_context(|| format!("no view covers the gaze pixel {gaze:?}: nothing to focus on"))?;
    // Method A: the blur window large enough for every depth in the view (up to the cap).
    let ppr = lightfield::synth::focus::pixels_per_radian(&eye);
    let widest = pinhole
        .depth
        .iter()
        .filter(|z| z.is_finite() && **z > 0.0)
        .map(|&z| coc_radius_px(z as f64, focus_m, pupil_m, ppr))
        .fold(0.0, f64::max);
    let dof = DepthOfField {
        aperture_m: pupil_m,
        max_radius_px: (widest.ceil() as usize).clamp(1, MAX_RADIUS_PX),
    };
    let mut rows = Vec::new();
    // Each row's time is all it takes from the selected views: its syntheses and its blur or
    // refocus.
    rows.push(Row {
        name: "pinhole (no depth of field)".into(),
        image: pinhole.color.clone(),
        ms: synth_ms,
        syntheses: 1,
    });
    let mut times = Vec::new();
    let mut blurred = None;
    for _ in 0..runs {
        let t = Instant::now();
        blurred = Some(depth_of_field(
            &pinhole.color,
            &pinhole.depth,
            &eye,
            focus_m,
            &dof,
        )?);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    rows.push(Row {
        name: "A: blur by depth".into(),
        image: blurred.expect("at least one run"),
        ms: synth_ms + median(times),
        syntheses: 1,
    });
    for &n in &args.views_per_axis {
        let ap = SyntheticAperture::of_pupil(pupil_m, n);
        let t = Instant::now();
        let lf = ap.synthesize(&mut synth, &views, &eye, &settings)?;
        let image = SyntheticAperture::refocus(&lf, focus_m)?;
        rows.push(Row {
            name: format!("B: {n}x{n} synthesized light field"),
            image,
            ms: t.elapsed().as_secs_f64() * 1e3,
            syntheses: n * n,
        });
    }
    // The truth: the thin lens of the same pupil area, and the pinhole view.
    let side = SyntheticAperture::of_pupil(pupil_m, 1).side_m;
    let mut base = eye.clone();
    base.position -= scene_origin(&ds.cameras);
    let lens = ThinLens {
        base: base.to_render_camera(),
        focus_distance_m: focus_m,
        aperture_half_m: side / 2.0,
        samples: args.lens_samples.max(1),
    };
    let scene = load_scene(&args.data.scene)?;
    let pb = bar(lens.progress_total(), "rendering the true thin-lens view");
    let tick = |n: u64| pb.inc(n);
    let opts = RenderOptions {
        samples_per_axis: args.lens_spp.max(1),
        progress: Some(&tick),
        ..Default::default()
    };
    let truth = render_thin_lens(&scene, &lens, &opts).image;
    pb.finish_and_clear();
    let pin_opts = RenderOptions {
        samples_per_axis: args.lens_spp.max(1),
        ..Default::default()
    };
    let (true_pinhole, _) = render_view(&scene, &eye, scene_origin(&ds.cameras), &pin_opts);
    let names: Vec<&str> = loaded.iter().map(|(c, _, _)| c.name.as_str()).collect();
    println!(
        "depth of field on a synthesized {w}x{h} view ({:.0} degrees) at pose {:?} from {} \
         ({}), {:.0} mm pupil focused at {focus_m:.3} m (gaze pixel {gaze:?}); truth: the thin \
         lens of the same area, {}x{} aperture samples, {}x{} pixel samples",
        args.fov_deg,
        args.data.pose,
        names.len(),
        names.join(", "),
        args.pupil_mm,
        lens.samples,
        lens.samples,
        opts.samples_per_axis,
        opts.samples_per_axis,
    );
    println!(
        "  one synthesis {synth_ms:.1} ms (median of {runs}, the baseline); the synthesized \
         pinhole view is {:.2} dB from the true pinhole view",
        metrics::psnr_rgb(&pinhole.color, &true_pinhole, None)?
    );
    println!(
        "  {:<34} {:>9} {:>9} {:>8} {:>10} {:>9} {:>10}",
        "method", "PSNR dB", "luma dB", "SSIM", "time ms", "x synth", "syntheses"
    );
    let mut json_rows = Vec::new();
    for r in &rows {
        let psnr = metrics::psnr_rgb(&r.image, &truth, None)?;
        let luma = metrics::psnr_luma(&r.image, &truth, None)?;
        let ssim = metrics::ssim(&r.image, &truth, None)?;
        println!(
            "  {:<34} {psnr:>9.2} {luma:>9.2} {ssim:>8.4} {:>10.1} {:>9.2} {:>10}",
            r.name,
            r.ms,
            r.ms / synth_ms,
            r.syntheses
        );
        json_rows.push(serde_json::json!({
            "method": r.name,
            "psnr": psnr,
            "psnr_luma": luma,
            "ssim": ssim,
            "ms": r.ms,
            "over_synth": r.ms / synth_ms,
            "syntheses": r.syntheses,
        }));
    }
    if let Some(out) = &args.out {
        // The folder lands whole or not at all.
        lightfield::atomic::write_dir_with(out, args.force, |dir| {
            let images = [("truth", &truth), ("true_pinhole", &true_pinhole)]
                .into_iter()
                .map(|(n, i)| (n.to_string(), i))
                .chain(
                    rows.iter()
                        .enumerate()
                        .map(|(i, r)| (format!("{i}_{}", slug(&r.name)), &r.image)),
                );
            for (name, image) in images {
                write_rgb_image(&dir.join(format!("{name}.png")), image)
                    .map_err(|e| lightfield::LfError::Invalid(format!("{e:#}")))?;
            }
            Ok(())
        })?;
        println!("wrote the images to {}", out.display());
    }
    if args.json {
        let j = serde_json::json!({
            "size": [w, h],
            "fov_deg": args.fov_deg,
            "pose": args.data.pose.to_array(),
            "views": names,
            "pupil_mm": args.pupil_mm,
            "focus_m": focus_m,
            "gaze": [gaze.0, gaze.1],
            "lens_samples": lens.samples,
            "synth_ms": synth_ms,
            "blur_radius_px": dof.max_radius_px,
            "methods": json_rows,
        });
        println!("{j}");
    }
    Ok(())
}

/// A file-name form of a row's name: lower-case words joined by `_`.
fn slug(name: &str) -> String {
    name.split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|s| !s.is_empty())
        .collect::<Vec<_>>()
        .join("_")
        .to_lowercase()
}
