//! The depth commands: `lfvr estimate-depth` and `lfvr eval-depth`.

use crate::cli::{DisparitySign, EstimateDepthArgs, EvalDepthArgs};
use crate::data::read;
use crate::output::{refuse_existing, refuse_inputs_as_output, write_rgb_image};
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use lightfield::depth::{
    self, DepthOptions, DisparityErrors, confident_mask, disparity_errors, exact_disparity,
};
use lightfield::{DepthKind, DepthMap};
use std::path::{Path, PathBuf};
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

/// Writes every `(path, write)` or none: on a failure the files already written are removed.
fn write_all(outputs: Vec<(PathBuf, Box<dyn FnOnce(&Path) -> Result<()> + '_>)>) -> Result<()> {
    let mut written: Vec<PathBuf> = Vec::new();
    for (path, write) in outputs {
        if let Err(e) = write(&path) {
            for p in &written {
                let _ = std::fs::remove_file(p);
            }
            return Err(e.context(format!("writing {}", path.display())));
        }
        written.push(path);
    }
    Ok(())
}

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
    println!(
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
        println!("  view ({u}, {v}) dropped: {why}");
    }
    if let Some(truth) = exact_disparity(&lf) {
        let all = disparity_errors(&est.disparity.values, &truth, None)?;
        let mask = confident_mask(&est.confidence);
        let confident = disparity_errors(&est.disparity.values, &truth, Some(&mask))?;
        println!("against the light field's own depth map:");
        println!("{}", metrics_line("all", &all));
        println!("{}", metrics_line("confident", &confident));
    }
    let confidence = DepthMap::new(
        lf.width(),
        lf.height(),
        est.confidence.clone(),
        DepthKind::Disparity,
    )?;
    let mut writes: Vec<(PathBuf, Box<dyn FnOnce(&Path) -> Result<()>>)> = Vec::new();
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
    write_all(writes)?;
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
    let all = disparity_errors(&est.values, &truth.values, None)?;
    println!("{}", metrics_line("all", &all));
    let confident = match &args.confidence {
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
            let mask = confident_mask(&conf.values);
            let e = disparity_errors(&est.values, &truth.values, Some(&mask))?;
            println!("{}", metrics_line("confident", &e));
            Some(e)
        }
        None => None,
    };
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "all": all, "confident": confident })
        );
    }
    Ok(())
}
