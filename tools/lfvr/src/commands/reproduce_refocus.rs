//! `lfvr reproduce refocus`: the auto-refocus experiments of thesis 3.3 (Table 3.1, Figs.
//! 3.5-3.7) on the generated lab panorama.
//!
//! The thesis's protocol (3.3.2): in each of 6 runs, 50 random pixels of the panorama; each
//! one's depth is the focus request, sent to the proposed system (focal cache of N slices at
//! tolerance eps, viewport-only rendering on a miss; the head turned towards the pixel) and to
//! the baseline (the whole panorama refocused on every request). Per request: the refocusing
//! time, hit or miss, the depth deviation of the shown image (normalised depth) and its PSNR
//! against the ground truth, the whole panorama refocused at the requested depth (the
//! baseline's image). N and eps vary one at a time around the defaults N = 20, eps = 0.005
//! (Figs. 3.6 and 3.7).

use crate::cli::ReproduceRefocus;
use crate::data::{cached_lab, read_with_depth};
use crate::output::{check_out, print_report, write_results};
use crate::plot::{self, Series};
use anyhow::{Result, bail};
use lightfield::refocus::cache::{DEFAULT_CACHE_SIZE, DEFAULT_TOLERANCE};
use lightfield::refocus::protocol::{look_at_pixel, random_depth_pixels};
use lightfield::refocus::{CacheOutcome, PolicySettings, RefocusEngine, RefocusMode};
use lightfield::stats::Summary;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// The PSNR of identical images is infinite; a request reports at most this (dB).
const PSNR_CAP_DB: f64 = 100.0;

/// The thesis's Table 3.1 (i7-2600): baseline, proposed, cache hit, cache miss (ms).
const THESIS_TABLE_3_1: [f64; 4] = [5691.0, 27.16, 17.8, 634.6];

/// One request: the proposed system's answer and the baseline's time for the same pixel.
struct Request {
    cache_size: usize,
    tolerance: f64,
    run: usize,
    pixel: (usize, usize),
    depth: f64,
    hit: bool,
    proposed_ms: f64,
    baseline_ms: f64,
    shown_depth: f64,
    deviation: f64,
    psnr_db: f64,
}

/// The results of one (N, eps) configuration.
#[derive(Debug, serde::Serialize)]
struct ConfigSummary {
    cache_size: usize,
    tolerance: f64,
    refocus_ms: Summary,
    hit_ms: Summary,
    miss_ms: Summary,
    baseline_ms: Summary,
    hit_rate: f64,
    psnr_db: Summary,
    depth_deviation: Summary,
}

fn summarise(reqs: &[&Request]) -> ConfigSummary {
    let by = |hit: bool| Summary::of(reqs.iter().filter(|r| r.hit == hit).map(|r| r.proposed_ms));
    ConfigSummary {
        cache_size: reqs[0].cache_size,
        tolerance: reqs[0].tolerance,
        refocus_ms: Summary::of(reqs.iter().map(|r| r.proposed_ms)),
        hit_ms: by(true),
        miss_ms: by(false),
        baseline_ms: Summary::of(reqs.iter().map(|r| r.baseline_ms)),
        hit_rate: reqs.iter().filter(|r| r.hit).count() as f64 / reqs.len().max(1) as f64,
        psnr_db: Summary::of(reqs.iter().map(|r| r.psnr_db)),
        depth_deviation: Summary::of(reqs.iter().map(|r| r.deviation)),
    }
}

/// Runs the experiments and writes the folder.
pub fn refocus(args: &ReproduceRefocus) -> Result<()> {
    let size = args
        .size
        .unwrap_or(if args.quick { (960, 480) } else { (3840, 1920) });
    let runs = args.runs.unwrap_or(if args.quick { 2 } else { 6 });
    let pixels = args.pixels.unwrap_or(if args.quick { 25 } else { 50 });
    if runs == 0 || pixels == 0 {
        bail!("--runs and --pixels must be at least 1");
    }
    if args.cache_sizes.is_empty() || args.cache_sizes.contains(&0) {
        bail!("--cache-sizes must list sizes of at least 1");
    }
    if let Some(e) = args
        .tolerances
        .iter()
        .find(|e| !(e.is_finite() && **e >= 0.0))
    {
        bail!("--tolerances must be non-negative numbers, got {e}");
    }
    check_out(&args.out, args.force)?;
    let started = Instant::now();
    let lf = match &args.input {
        Some(path) => read_with_depth(path)?,
        None => cached_lab(args.grid, size)?,
    };
    let (w, h) = (lf.width(), lf.height());
    // One seeded stream for the whole experiment, `pixels` per run: the same pixels for every
    // configuration.
    let runs_px: Vec<Vec<(usize, usize)>> = random_depth_pixels(&lf, args.seed, runs * pixels)
        .chunks(pixels)
        .map(<[_]>::to_vec)
        .collect();
    let mut baseline = RefocusEngine::new(
        lf.clone(),
        PolicySettings {
            mode: RefocusMode::Baseline,
            ..Default::default()
        },
    )?;
    // Fig. 3.6 varies N at the default eps, Fig. 3.7 eps at the default N; the defaults (Table
    // 3.1, Fig. 3.5) are measured once.
    let mut sizes = args.cache_sizes.clone();
    if !sizes.contains(&DEFAULT_CACHE_SIZE) {
        sizes.push(DEFAULT_CACHE_SIZE);
    }
    let tolerances: Vec<f64> = args
        .tolerances
        .iter()
        .copied()
        .filter(|&e| e != DEFAULT_TOLERANCE)
        .collect();
    let total = (sizes.len() + tolerances.len()) * runs * pixels;
    eprintln!(
        "{}x{} views of {w}x{h}: {runs} runs x {pixels} pixels, N in {sizes:?} (eps {DEFAULT_TOLERANCE}), eps in {tolerances:?} (N {DEFAULT_CACHE_SIZE}): {total} requests to each system",
        lf.grid().u,
        lf.grid().v,
    );
    let bar = crate::progress::bar(total as u64, "requests");
    let mut reqs = Vec::with_capacity(total);
    let mut build_ms = Vec::new();
    for &n in &sizes {
        bar.set_message(format!("cache N = {n}"));
        let t = Instant::now();
        let mut engine = RefocusEngine::new(
            lf.clone(),
            PolicySettings {
                cache_size: n,
                tolerance: DEFAULT_TOLERANCE,
                ..Default::default()
            },
        )?;
        build_ms.push((n, t.elapsed().as_secs_f64() * 1e3));
        bar.set_message(format!("N = {n}"));
        let eps_list: Vec<f64> = if n == DEFAULT_CACHE_SIZE {
            std::iter::once(DEFAULT_TOLERANCE)
                .chain(tolerances.iter().copied())
                .collect()
        } else {
            vec![DEFAULT_TOLERANCE]
        };
        for eps in eps_list {
            engine.set_tolerance(eps);
            for (run, px) in runs_px.iter().enumerate() {
                for &(x, y) in px {
                    reqs.push(request(
                        &mut engine,
                        &mut baseline,
                        &lf,
                        (n, eps),
                        run,
                        (x, y),
                    )?);
                    bar.inc(1);
                }
            }
        }
    }
    bar.finish_and_clear();

    let default =
        |r: &&Request| r.cache_size == DEFAULT_CACHE_SIZE && r.tolerance == DEFAULT_TOLERANCE;
    let configs: Vec<ConfigSummary> = {
        let mut keys: Vec<(usize, f64)> = Vec::new();
        for r in &reqs {
            if !keys.contains(&(r.cache_size, r.tolerance)) {
                keys.push((r.cache_size, r.tolerance));
            }
        }
        keys.iter()
            .map(|&(n, e)| {
                let rs: Vec<&Request> = reqs
                    .iter()
                    .filter(|r| r.cache_size == n && r.tolerance == e)
                    .collect();
                summarise(&rs)
            })
            .collect()
    };
    let def: Vec<&Request> = reqs.iter().filter(default).collect();
    let def_summary = summarise(&def);
    let per_run: Vec<ConfigSummary> = (0..runs)
        .map(|run| {
            let rs: Vec<&Request> = def.iter().copied().filter(|r| r.run == run).collect();
            summarise(&rs)
        })
        .collect();
    let elapsed = started.elapsed().as_secs_f64();
    let summary = serde_json::json!({
        "grid": [lf.grid().u, lf.grid().v],
        "size": [w, h],
        "runs": runs,
        "pixels": pixels,
        "seed": args.seed,
        "threads": rayon::current_num_threads(),
        "psnr_cap_db": PSNR_CAP_DB,
        "table_3_1": {
            "baseline_ms": def_summary.baseline_ms,
            "proposed_ms": def_summary.refocus_ms,
            "hit_ms": def_summary.hit_ms,
            "miss_ms": def_summary.miss_ms,
            "hit_rate": def_summary.hit_rate,
            "thesis_ms": THESIS_TABLE_3_1,
        },
        "per_run": per_run,
        "configs": configs,
        "cache_build_ms": build_ms,
        "elapsed_s": elapsed,
    });
    let field = match &args.input {
        Some(p) => format!("Light field {}:", p.display()),
        None => "Lab panorama".to_string(),
    };
    let report = report(
        &summary,
        &def_summary,
        &per_run,
        &configs,
        (&field, lf.grid(), (w, h)),
        args,
    );
    write_results(
        &args.out,
        args.force,
        &summary,
        &[
            ("requests.csv", &requests_csv(&reqs)),
            ("report.md", &report),
        ],
        |out| plots(out, &def_summary, &per_run, &configs),
    )?;
    print_report(&report, &args.out, elapsed);
    Ok(())
}

/// One pixel's request to the proposed system at `(N, eps)` and to the baseline.
fn request(
    engine: &mut RefocusEngine,
    baseline: &mut RefocusEngine,
    lf: &lightfield::LightField,
    (cache_size, tolerance): (usize, f64),
    run: usize,
    (x, y): (usize, usize),
) -> Result<Request> {
    let req = look_at_pixel(lf, x, y);
    let truth = baseline.request(&req)?;
    let baseline_ms = truth.timings.total.as_secs_f64() * 1e3;
    let p = engine.request(&req)?;
    let psnr = p.image.psnr(truth.image).min(PSNR_CAP_DB);
    Ok(Request {
        cache_size,
        tolerance,
        run,
        pixel: (x, y),
        depth: p.normalized_depth,
        hit: matches!(p.outcome, CacheOutcome::Hit { .. }),
        proposed_ms: p.timings.total.as_secs_f64() * 1e3,
        baseline_ms,
        shown_depth: p.shown_normalized_depth,
        deviation: p.depth_deviation,
        psnr_db: psnr,
    })
}

fn requests_csv(reqs: &[Request]) -> String {
    let mut s = String::from(
        "cache_size,tolerance,run,x,y,normalized_depth,outcome,proposed_ms,baseline_ms,shown_normalized_depth,depth_deviation,psnr_db\n",
    );
    for r in reqs {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{:.6},{},{:.4},{:.3},{:.6},{:.6},{:.3}",
            r.cache_size,
            r.tolerance,
            r.run,
            r.pixel.0,
            r.pixel.1,
            r.depth,
            if r.hit { "hit" } else { "miss" },
            r.proposed_ms,
            r.baseline_ms,
            r.shown_depth,
            r.deviation,
            r.psnr_db
        );
    }
    s
}

/// `mean (sd)` in ms, or `-` where nothing was measured.
fn ms_sd(s: &Summary) -> String {
    if s.n == 0 {
        "-".into()
    } else {
        format!("{} ({})", plot::fmt_value(s.mean), plot::fmt_value(s.sd))
    }
}

fn report(
    summary: &serde_json::Value,
    def: &ConfigSummary,
    per_run: &[ConfigSummary],
    configs: &[ConfigSummary],
    (field, grid, size): (&str, lightfield::AngularGrid, (usize, usize)),
    args: &ReproduceRefocus,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Auto-refocus experiments (thesis 3.3)\n");
    let _ = writeln!(
        s,
        "{field} {}x{} views of {}x{}, {} runs x {} random pixels (seed {}), {} threads; `lfvr reproduce refocus`. Times are whole requests (gaze mapping, depth look-up, cache test and rendering), in ms; PSNR against the whole panorama refocused at the requested depth (capped at {PSNR_CAP_DB} dB); depth deviation in normalised depth.\n",
        grid.u,
        grid.v,
        size.0,
        size.1,
        per_run.len(),
        summary["pixels"],
        args.seed,
        summary["threads"],
    );
    let _ = writeln!(
        s,
        "## Table 3.1: average (standard deviation) refocusing time, N = {DEFAULT_CACHE_SIZE}, eps = {DEFAULT_TOLERANCE}\n"
    );
    let _ = writeln!(s, "| | baseline | proposed | cache hit | cache miss |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    let _ = writeln!(
        s,
        "| this run | {} | {} | {} | {} |",
        ms_sd(&def.baseline_ms),
        ms_sd(&def.refocus_ms),
        ms_sd(&def.hit_ms),
        ms_sd(&def.miss_ms)
    );
    let t = THESIS_TABLE_3_1;
    let _ = writeln!(
        s,
        "| thesis (i7-2600) | {} | {} | {} | {} |\n",
        t[0], t[1], t[2], t[3]
    );
    let _ = writeln!(
        s,
        "Hit rate {:.1} %; baseline / proposed = {:.1}x (thesis {:.0}x); baseline / miss = {:.1}x (thesis {:.1}x).\n",
        100.0 * def.hit_rate,
        def.baseline_ms.mean / def.refocus_ms.mean,
        t[0] / t[1],
        def.baseline_ms.mean / def.miss_ms.mean,
        t[0] / t[3],
    );
    let _ = writeln!(
        s,
        "## Fig. 3.5: per run (N = {DEFAULT_CACHE_SIZE}, eps = {DEFAULT_TOLERANCE})\n"
    );
    let _ = writeln!(s, "| run | baseline | proposed | hit | miss | hit rate |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (i, r) in per_run.iter().enumerate() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:.0} % |",
            i + 1,
            plot::fmt_value(r.baseline_ms.mean),
            plot::fmt_value(r.refocus_ms.mean),
            ms_or_dash(&r.hit_ms),
            ms_or_dash(&r.miss_ms),
            100.0 * r.hit_rate
        );
    }
    let _ = writeln!(
        s,
        "\n## Figs. 3.6 and 3.7: cache size N and tolerance eps\n"
    );
    let _ = writeln!(
        s,
        "| N | eps | refocus ms (95 % CI) | hit rate | PSNR dB (95 % CI) | depth deviation (95 % CI) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for c in configs {
        let _ = writeln!(
            s,
            "| {} | {} | {} +- {} | {:.1} % | {:.2} +- {:.2} | {:.5} +- {:.5} |",
            c.cache_size,
            c.tolerance,
            plot::fmt_value(c.refocus_ms.mean),
            plot::fmt_value(c.refocus_ms.ci95),
            100.0 * c.hit_rate,
            c.psnr_db.mean,
            c.psnr_db.ci95,
            c.depth_deviation.mean,
            c.depth_deviation.ci95
        );
    }
    s
}

fn ms_or_dash(s: &Summary) -> String {
    if s.n == 0 {
        "-".into()
    } else {
        plot::fmt_value(s.mean)
    }
}

/// A bar's time label; `-` for a run without such requests (drawn as zero).
fn bar_label(ms: f64) -> String {
    if ms <= 0.0 {
        "-".into()
    } else if ms < 0.01 {
        // Cache hits take microseconds.
        format!("{ms:.4}")
    } else {
        plot::fmt_value(ms)
    }
}

/// Figs. 3.5(a, b), 3.6(a-d) and 3.7(a-d) as PNGs.
fn plots(
    out: &Path,
    def: &ConfigSummary,
    per_run: &[ConfigSummary],
    configs: &[ConfigSummary],
) -> Result<()> {
    let mut groups: Vec<String> = (1..=per_run.len()).map(|i| format!("run {i}")).collect();
    groups.push("average".into());
    let with_avg = |f: &dyn Fn(&ConfigSummary) -> f64| {
        let mut v: Vec<f64> = per_run.iter().map(f).collect();
        v.push(f(def));
        // Runs without a hit (or a miss) have no time to draw.
        v.into_iter()
            .map(|x| if x.is_finite() { x } else { 0.0 })
            .collect::<Vec<f64>>()
    };
    // Fig. 3.5: per run and on average, on a log axis.
    let time_bars = |file: &str, title: &str, series: [(String, Vec<f64>); 2]| {
        plot::bars(
            &out.join(file),
            title,
            "ms (log)",
            &groups,
            &series,
            None,
            true,
            bar_label,
        )
    };
    time_bars(
        "fig3_5a.png",
        "Fig. 3.5(a): refocusing time",
        [
            ("baseline".into(), with_avg(&|c| c.baseline_ms.mean)),
            ("proposed".into(), with_avg(&|c| c.refocus_ms.mean)),
        ],
    )?;
    time_bars(
        "fig3_5b.png",
        "Fig. 3.5(b): cache-hit and cache-miss time",
        [
            ("cache hit".into(), with_avg(&|c| c.hit_ms.mean)),
            ("cache miss".into(), with_avg(&|c| c.miss_ms.mean)),
        ],
    )?;
    let sweep = |fig: &str,
                 name: &str,
                 x_label: &str,
                 pick: &dyn Fn(&ConfigSummary) -> Option<f64>|
     -> Result<()> {
        let mut pts: Vec<&ConfigSummary> = configs.iter().filter(|c| pick(c).is_some()).collect();
        pts.sort_by(|a, b| pick(a).unwrap().total_cmp(&pick(b).unwrap()));
        let line = |f: &dyn Fn(&ConfigSummary) -> f64| {
            pts.iter()
                .map(|c| (pick(c).unwrap(), f(c)))
                .collect::<Vec<_>>()
        };
        let panels = [
            ("a", "refocusing time (ms)", line(&|c| c.refocus_ms.mean)),
            ("b", "hit ratio (%)", line(&|c| 100.0 * c.hit_rate)),
            ("c", "PSNR (dB)", line(&|c| c.psnr_db.mean)),
            (
                "d",
                "depth deviation (normalised)",
                line(&|c| c.depth_deviation.mean),
            ),
        ];
        for (p, y_label, points) in panels {
            plot::lines(
                &out.join(format!("{fig}{p}.png")),
                &format!(
                    "Fig. {}({p}): {y_label} vs {name}",
                    &fig[3..].replace('_', ".")
                ),
                x_label,
                y_label,
                &[Series::new("proposed", points)],
                None,
                true,
            )?;
        }
        Ok(())
    };
    sweep("fig3_6", "N", "cache size N", &|c| {
        (c.tolerance == DEFAULT_TOLERANCE).then_some(c.cache_size as f64)
    })?;
    sweep("fig3_7", "eps", "depth tolerance eps", &|c| {
        (c.cache_size == DEFAULT_CACHE_SIZE).then_some(c.tolerance)
    })?;
    Ok(())
}
