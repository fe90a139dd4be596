//! The depth commands: `lfvr estimate-depth` and `lfvr eval-depth`.

use crate::cli::{DisparitySign, EstimateDepthArgs, EvalDepthArgs, ReproduceDepth};
use crate::data::{cached_field, load_scene, read};
use crate::output::{
    Output, check_out, print_report, refuse_existing, refuse_inputs_as_output, write_outputs,
    write_results, write_rgb_image,
};
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use lightfield::depth::{
    self, DepthOptions, DisparityErrors, disparity_errors, errors_all_and_confident,
    exact_disparity,
};
use lightfield::{DepthKind, DepthMap};
use std::path::Path;
use std::time::Instant;

/// A float map output: `.pfm` or `.exr` (a 16-bit PNG cannot hold negative disparities).
fn check_float_output(path: &Path, what: &str) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("pfm" | "exr")) {
        bail!(
            "{what} {}: expected a .pfm or .exr file (disparities are signed floats)",
            path.display()
        );
    }
    Ok(())
}

/// One output file and how to write it.
/// One line of the HCI metrics.
fn metrics_line(label: &str, e: &DisparityErrors) -> String {
    format!(
        "{label:<10} BadPix0.07 {:6.2} %  BadPix0.03 {:6.2} %  BadPix0.01 {:6.2} %  MSEx100 {:8.4}  ({} px{})",
        e.badpix_007,
        e.badpix_003,
        e.badpix_001,
        e.mse_x100,
        e.pixels,
        if e.missing > 0 {
            format!(", {} without estimate", e.missing)
        } else {
            String::new()
        }
    )
}

pub(crate) fn estimate(args: &EstimateDepthArgs) -> Result<()> {
    let mut outputs: Vec<&Path> = vec![&args.output];
    check_float_output(&args.output, "output")?;
    if let Some(c) = &args.confidence {
        check_float_output(c, "--confidence")?;
        outputs.push(c);
    }
    if let Some(p) = &args.preview {
        outputs.push(p);
    }
    for (i, out) in outputs.iter().enumerate() {
        refuse_inputs_as_output(out, &[&args.input])?;
        refuse_existing(out, args.force)?;
        if outputs[..i].contains(out) {
            bail!("{} is given as two outputs", out.display());
        }
    }
    let lf = read(&args.input)?;
    let opts = DepthOptions {
        range: args.range,
        steps: args.steps,
        radius: args.radius,
        ..Default::default()
    };
    opts.validate()?;
    let pb = bar(depth::progress_total(&lf, &opts), "estimating depth");
    let tick = |n: u64| pb.inc(n);
    let t = Instant::now();
    let est = depth::estimate_disparity(&lf, &opts, Some(&tick))
        .with_context(|| format!("estimating the depth of {}", args.input.display()))?;
    let seconds = t.elapsed().as_secs_f64();
    pb.finish_and_clear();
    // The report is printed after the outputs are written, so a closed stdout (`| head`)
    // cannot cost them.
    use std::fmt::Write as _;
    let mut report = String::new();
    let _ = writeln!(
        report,
        "estimated {}x{} disparities of {} ({}x{} views, {} used) in {seconds:.2} s: {} \
         candidates over {:.3} .. {:.3} px per step{}",
        lf.width(),
        lf.height(),
        args.input.display(),
        lf.grid().u,
        lf.grid().v,
        est.views.used,
        est.steps,
        est.range[0],
        est.range[1],
        if est.range_estimated {
            " (range estimated from the data)"
        } else {
            ""
        }
    );
    for ((u, v), why) in &est.views.dropped {
        let _ = writeln!(report, "  view ({u}, {v}) dropped: {why}");
    }
    if let Some(truth) = exact_disparity(&lf) {
        let (all, confident) =
            errors_all_and_confident(&est.disparity.values, &est.confidence, &truth)?;
        let _ = writeln!(report, "against the light field's own depth map:");
        let _ = writeln!(report, "{}", metrics_line("all", &all));
        let _ = writeln!(report, "{}", metrics_line("confident", &confident));
    }
    let confidence = DepthMap::new(
        lf.width(),
        lf.height(),
        est.confidence.clone(),
        DepthKind::Disparity,
    )?;
    let mut writes: Vec<Output> = Vec::new();
    if let Some(c) = &args.confidence {
        let conf = confidence.clone();
        writes.push((
            c.clone(),
            Box::new(move |p| Ok(lightfield::io::write_depth(p, &conf, 1.0)?)),
        ));
    }
    if let Some(p) = &args.preview {
        let img = depth::disparity_preview(&est.disparity);
        writes.push((p.clone(), Box::new(move |p| write_rgb_image(p, &img))));
    }
    let map = est.disparity.clone();
    writes.push((
        args.output.clone(),
        Box::new(move |p| Ok(lightfield::io::write_depth(p, &map, 1.0)?)),
    ));
    write_outputs(writes)?;
    print!("{report}");
    println!(
        "wrote {}",
        outputs
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

pub(crate) fn eval(args: &EvalDepthArgs) -> Result<()> {
    let read_map = |p: &Path| -> Result<DepthMap> {
        lightfield::io::read_depth(p, DepthKind::Disparity, 1.0)
            .with_context(|| format!("reading disparity map {}", p.display()))
    };
    let est = read_map(&args.estimate)?;
    let mut truth = read_map(&args.truth)?;
    if (est.width, est.height) != (truth.width, truth.height) {
        bail!(
            "{} is {}x{}, {} is {}x{}: the maps must be the same size",
            args.estimate.display(),
            est.width,
            est.height,
            args.truth.display(),
            truth.width,
            truth.height
        );
    }
    let hci_named = args
        .truth
        .file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with("gt_disp"));
    let sign = args.truth_sign.unwrap_or(if hci_named {
        DisparitySign::Hci
    } else {
        DisparitySign::Lfvr
    });
    if sign == DisparitySign::Hci {
        truth.values.iter_mut().for_each(|v| *v = -*v);
    }
    println!(
        "truth {} in the {} sign{}",
        args.truth.display(),
        match sign {
            DisparitySign::Hci => "HCI benchmark's (negated)",
            DisparitySign::Lfvr => "suite's",
        },
        if args.truth_sign.is_none() {
            " (from its name; --truth-sign to choose)"
        } else {
            ""
        }
    );
    let (all, confident) = match &args.confidence {
        Some(c) => {
            let conf = read_map(c)?;
            if conf.values.len() != est.values.len() {
                bail!(
                    "{} is {}x{}, the estimate {}x{}",
                    c.display(),
                    conf.width,
                    conf.height,
                    est.width,
                    est.height
                );
            }
            let (all, confident) =
                errors_all_and_confident(&est.values, &conf.values, &truth.values)?;
            (all, Some(confident))
        }
        None => (disparity_errors(&est.values, &truth.values, None)?, None),
    };
    println!("{}", metrics_line("all", &all));
    if let Some(e) = &confident {
        println!("{}", metrics_line("confident", e));
    }
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "all": all, "confident": confident })
        );
    }
    Ok(())
}

/// One measured light field of `lfvr reproduce depth`.
#[derive(serde::Serialize)]
struct DepthRow {
    scene: String,
    projection: &'static str,
    grid: [usize; 2],
    size: [usize; 2],
    range: [f32; 2],
    estimate_ms: f64,
    all: DisparityErrors,
    confident: DisparityErrors,
}

pub(crate) fn reproduce(args: &ReproduceDepth) -> Result<()> {
    use lightfield::render::{Camera, LightFieldCamera};
    check_out(&args.out, args.force)?;
    let (w, h) = args
        .size
        .unwrap_or(if args.quick { (256, 192) } else { (512, 384) });
    let grid = lightfield::AngularGrid::new(args.grid.0, args.grid.1);
    lightfield::lightfield::check_dimensions(Path::new(""), grid, 2 * w, h)?;
    if grid.len() < 2 {
        bail!("--grid must have at least two views");
    }
    let started = Instant::now();
    // Perspective arrays with disparities of about -0.4 .. -2 px per step on the lab (a 10 mm
    // baseline at 512 px across, scaled with the width); the lab panorama's own baseline.
    let mut cases: Vec<(String, &'static str, LightFieldCamera)> = Vec::new();
    for scene in &args.scenes {
        cases.push((
            scene.clone(),
            "perspective",
            LightFieldCamera {
                base: Camera::perspective(w, h, 60.0),
                grid,
                baseline_m: 0.01 * 512.0 / w as f64,
            },
        ));
    }
    if args.scenes.iter().any(|s| s == "lab") {
        cases.push((
            "lab".into(),
            "equirect",
            LightFieldCamera::lab_panorama(grid, 2 * w, w),
        ));
    }
    let mut rows = Vec::new();
    let mut previews = Vec::new();
    let opts = DepthOptions::default();
    for (scene_name, projection, cam) in &cases {
        let scene = load_scene(scene_name)?;
        let label = format!("depth-{scene_name}-{projection}");
        let lf = cached_field(&label, &scene, cam, args.spp)?;
        let truth = exact_disparity(&lf).context("a rendered light field has a depth map")?;
        let pb = bar(depth::progress_total(&lf, &opts), "estimating depth");
        let tick = |n: u64| pb.inc(n);
        let t = Instant::now();
        let est = depth::estimate_disparity(&lf, &opts, Some(&tick))?;
        let estimate_ms = t.elapsed().as_secs_f64() * 1e3;
        pb.finish_and_clear();
        let (all, confident) =
            errors_all_and_confident(&est.disparity.values, &est.confidence, &truth)?;
        eprintln!(
            "{scene_name} {projection}: BadPix0.07 {:.2} % (confident {:.2} %) in {estimate_ms:.0} ms",
            all.badpix_007, confident.badpix_007
        );
        let truth_map = DepthMap::new(lf.width(), lf.height(), truth, DepthKind::Disparity)?;
        previews.push((
            format!("{scene_name}-{projection}"),
            lf.centre_view(),
            depth::disparity_preview(&est.disparity),
            depth::disparity_preview(&truth_map),
        ));
        rows.push(DepthRow {
            scene: scene_name.clone(),
            projection,
            grid: [grid.u, grid.v],
            size: [lf.width(), lf.height()],
            range: est.range,
            estimate_ms,
            all,
            confident,
        });
    }
    let mut csv = String::from(
        "scene,projection,grid,width,height,range_min,range_max,estimate_ms,\
         badpix007,badpix003,badpix001,mse_x100,\
         confident_badpix007,confident_badpix003,confident_badpix001,confident_mse_x100\n",
    );
    let mut report = format!(
        "# Depth from the light field on rendered scenes\n\n\
         `lfvr reproduce depth{}` on {} threads: `lightfield::depth`'s default estimate of each \
         render ({}x{} views, {}x{} samples per pixel) against the renderer's exact disparity, \
         with the HCI 4D benchmark's metrics (BadPix: % of pixels off by more than 0.07, 0.03, \
         0.01 px per step; MSE x 100), over all pixels and over the confident half (confidence \
         at least its median).\n\n\
         | scene | projection | size | BadPix0.07 | BadPix0.03 | BadPix0.01 | MSEx100 | confident BadPix0.07 | confident MSEx100 | time |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
        if args.quick { " --quick" } else { "" },
        rayon::current_num_threads(),
        grid.u,
        grid.v,
        args.spp,
        args.spp
    );
    for r in &rows {
        csv.push_str(&format!(
            "{},{},{}x{},{},{},{},{},{:.1},{:.3},{:.3},{:.3},{:.4},{:.3},{:.3},{:.3},{:.4}\n",
            r.scene,
            r.projection,
            r.grid[0],
            r.grid[1],
            r.size[0],
            r.size[1],
            r.range[0],
            r.range[1],
            r.estimate_ms,
            r.all.badpix_007,
            r.all.badpix_003,
            r.all.badpix_001,
            r.all.mse_x100,
            r.confident.badpix_007,
            r.confident.badpix_003,
            r.confident.badpix_001,
            r.confident.mse_x100
        ));
        report.push_str(&format!(
            "| {} | {} | {}x{} | {:.2} % | {:.2} % | {:.2} % | {:.3} | {:.2} % | {:.3} | {:.0} ms |\n",
            r.scene,
            r.projection,
            r.size[0],
            r.size[1],
            r.all.badpix_007,
            r.all.badpix_003,
            r.all.badpix_001,
            r.all.mse_x100,
            r.confident.badpix_007,
            r.confident.mse_x100,
            r.estimate_ms
        ));
    }
    report.push_str(
        "\nEach `NAME-view.png` is the centre view, `NAME-estimate.png` the estimate and \
         `NAME-truth.png` the exact disparity (each 1 % .. 99 % of its values black to white).\n",
    );
    let summary = serde_json::json!({ "rows": rows });
    write_results(
        &args.out,
        args.force,
        &summary,
        &[("depth.csv", &csv), ("report.md", &report)],
        |dir| {
            for (name, view, estimate, truth) in &previews {
                write_rgb_image(&dir.join(format!("{name}-view.png")), view)?;
                write_rgb_image(&dir.join(format!("{name}-estimate.png")), estimate)?;
                write_rgb_image(&dir.join(format!("{name}-truth.png")), truth)?;
            }
            Ok(())
        },
    )?;
    print_report(&report, &args.out, started.elapsed().as_secs_f64());
    Ok(())
}
