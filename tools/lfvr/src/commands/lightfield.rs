//! The light-field commands: `lfvr refocus`, `convert`, `info` and `demo`.

use crate::cli::*;
use crate::data::*;
use crate::output::*;
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use lightfield::io::{self, Format};
use lightfield::refocus::protocol::random_gaze;
use lightfield::refocus::{
    self, CacheOutcome, PolicySettings, RefocusEngine, cache, horizontal_edge,
};
use lightfield::{LightField, RgbImage};
use std::fmt::Write as _;
use std::time::Instant;

/// The slope that focuses on the depth under a pixel: the gaze slope of the refocus policy
/// (the median of the valid slopes around it, with the default radius).
pub(crate) fn slope_at_pixel(lf: &LightField, x: usize, y: usize) -> Result<f64> {
    use lightfield::refocus::policy::{PolicySettings, gaze_slope};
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
    gaze_slope(
        &slopes,
        (lf.width(), lf.height()),
        glam::DVec2::new(x as f64 + 0.5, y as f64 + 0.5),
        PolicySettings::default().depth_radius,
        horizontal_edge(lf),
    )
    .with_context(|| format!("no valid depth around pixel {x},{y}"))
}

pub(crate) fn refocus(args: &RefocusArgs) -> Result<()> {
    refuse_inputs_as_output(&args.output, &[&args.input])?;
    refuse_existing(&args.output, args.force)?;
    let lf = if args.pixel.is_some() {
        read_with_depth(&args.input)?
    } else {
        read(&args.input)?
    };
    let slope = match (args.slope, args.depth, args.pixel) {
        (Some(s), _, _) => s,
        (_, Some(z), _) => {
            if !(z.is_finite() && z > 0.0) {
                bail!(
                    "--depth must be a positive distance in metres, got {}",
                    lightfield::error::Num(z)
                );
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
        "refocused {} at slope {} in {ms:.1} ms -> {}",
        args.input.display(),
        lightfield::error::Num(slope),
        args.output.display()
    );
    Ok(())
}

pub(crate) fn convert(args: &ConvertArgs) -> Result<()> {
    refuse_inputs_as_output(&args.output, &[&args.input])?;
    refuse_existing(&args.output, args.force)?;
    let mut lf = read(&args.input)?;
    if args.estimate_depth {
        if lf.depth().is_some() {
            bail!(
                "{} has a depth map already: --estimate-depth would replace it (convert without it)",
                args.input.display()
            );
        }
        estimate_missing_depth(&mut lf, &args.input)?;
    }
    let format = match args.format {
        Some(OutFormat::Packed) => Format::Packed,
        Some(OutFormat::Manifest) => Format::Manifest,
        None if args.output.extension().is_some_and(|e| e == "lfvr") => Format::Packed,
        None => Format::Manifest,
    };
    io::write_light_field(&args.output, &lf, format, args.force)?;
    println!("wrote {} ({format:?})", args.output.display());
    Ok(())
}

pub(crate) fn info(args: &InfoArgs) -> Result<()> {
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
    if args.verify {
        if io::detect_format(&args.input)? == Format::Packed {
            let t = Instant::now();
            let check = io::verify_packed(&args.input)?;
            if check.version < 2 {
                println!(
                    "checksums:   none (a version {} packed file; `lfvr convert` writes one with them)",
                    check.version
                );
            } else {
                println!(
                    "checksums:   header, depth and {} views verified in {:.1} ms",
                    check.views_verified,
                    t.elapsed().as_secs_f64() * 1e3
                );
            }
        } else {
            println!("checksums:   none (only packed .lfvr files carry them)");
        }
    }
    Ok(())
}

/// A grey PNG of normalised depth (white = 1, the largest slope: the farthest point for the
/// renderer's calibration).
pub(crate) fn depth_preview(engine: &RefocusEngine) -> RgbImage {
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

pub(crate) fn demo(args: &DemoArgs) -> Result<()> {
    let lf = match &args.input {
        Some(p) => read_with_depth(p)?,
        None => cached_lab(args.grid, args.size)?,
    };
    let settings = PolicySettings {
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

    let requests = random_gaze(engine.light_field(), args.seed, args.samples);
    let mut csv =
        String::from("sample,x,y,normalized_depth,outcome,slice,slope,depth_deviation,time_ms\n");
    let (mut hits, mut hit_ms, mut miss_ms) = (0usize, Vec::new(), Vec::new());
    let mut all_ms = Vec::new();
    let mut skipped = 0usize;
    for (i, req) in requests.iter().enumerate() {
        let r = match engine.request(req) {
            Ok(r) => r,
            // A random pixel may have no valid depth around it (a hole in the map): skipped and
            // counted, as the thesis's protocol draws another.
            Err(lightfield::LfError::Refocus(lightfield::RefocusError::NoDepth { .. })) => {
                skipped += 1;
                continue;
            }
            Err(e) => return Err(e.into()),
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
    let mean = |v: &[f64]| lightfield::stats::mean(v.iter().copied());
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
