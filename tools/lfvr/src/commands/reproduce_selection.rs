//! `lfvr reproduce selection`: the view-selection experiments of thesis 4.4 over a head trace.
//!
//! On a generated multi-view + depth dataset of the Museum rig (cached), for every frame of a
//! pose trace (the thesis's user trace has 1200), the target view's masks are generated at the
//! selection ratio `d` and every algorithm picks `k` views: hole-aware greedy with temporal
//! coherence (the online system), brute-force optimal, pixel importance, the geometry baseline,
//! all views, and the offline tables (greedy and optimal sets precomputed on the Table 4.4 grid,
//! looked up at the nearest grid viewpoint). Each set's coverage is then measured on masks at a
//! finer ratio (`--eval-d`), so that selecting on coarse masks is judged on fine ones.
//! Every N-th frame is also timed at each d in {1, 2, 4, 8, 16}. On a few frames spread over the
//! trace (`--synth-frames`), each algorithm's views are synthesized ([`lightfield::synth`]) and
//! measured as the thesis's Fig. 4.10 does, against the all-views synthesis, and also against
//! the true view from the ground-truth renderer, which the thesis could not do. The dataset is
//! rendered with 4 x 4 samples per pixel (and the true views too), so the textures do not alias.
//!
//! Written whole at the end into `--out`: `frames.csv`, `per_d.csv`, `summary.json`,
//! `report.md` (our figures beside the thesis's), the plots `fig4_*.png`, the trace used and
//! the two offline tables.

use crate::cli::ReproduceSelection;
use crate::data::{cached_mvd, load_rig, source_views};
use crate::output::{check_out, print_report, write_results};
use crate::plot::{self, Series};
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use lightfield::mpeg::Camera;
use lightfield::pose::Pose;
use lightfield::select::offline::{OfflineGrid, OfflineTable};
use lightfield::select::{self as sel, Mask, Selection};
use lightfield::select::{Algorithm, Selector};
use lightfield::stats::{finite_mean, max, mean, min, quantile};
use lightfield::trace::{TraceSettings, generate_trace, read_pose_trace, write_pose_trace};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// The online algorithms, as (column id, label).
const ALGOS: [(&str, &str); 5] = [
    ("greedy", "hole-aware (greedy)"),
    ("optimal", "optimal (brute force)"),
    ("importance", "pixel importance"),
    ("geometry", "geometry baseline"),
    ("all", "all views"),
];

/// Supersamples per pixel and axis of the dataset and of the true views: enough that the
/// scenes' textures do not alias, so synthesis quality can be measured.
const SYNTH_SPP: usize = 4;

/// The view sets whose synthesis Fig. 4.10 measures, as (id, label): the online algorithms, the
/// offline greedy table, and all views (the thesis's reference).
const QUALITY_SETS: [(&str, &str); 6] = [
    ("greedy", "hole-aware (greedy)"),
    ("optimal", "optimal (brute force)"),
    ("importance", "pixel importance"),
    ("geometry", "geometry baseline"),
    ("offline", "offline greedy"),
    ("all", "all views"),
];

/// One synthesized frame's quality, per [`QUALITY_SETS`] entry.
struct QualityFrame {
    frame: usize,
    /// Against the all-views synthesis (the thesis's measure): PSNR (RGB) and SSIM.
    psnr_all: [f64; 6],
    ssim_all: [f64; 6],
    /// Against the true view: PSNR (RGB and BT.709 luma), WS-PSNR and SSIM.
    psnr_gt: [f64; 6],
    psnr_luma_gt: [f64; 6],
    wspsnr_gt: [f64; 6],
    ssim_gt: [f64; 6],
    /// Synthesized pixels some view covered, before inpainting (percent).
    coverage: [f64; 6],
}

/// The ratios timed for Figs. 4.11 and 4.12.
const RATIOS: [usize; 5] = [1, 2, 4, 8, 16];

/// One frame's results.
struct Frame {
    pose: [f64; 6],
    /// Per algorithm: coverage on the evaluation masks and on the selection masks (percent),
    /// selection time (ms) and the views chosen.
    cov: [f64; 5],
    sel_cov: [f64; 5],
    ms: [f64; 5],
    views: [Vec<usize>; 5],
    /// Mask generation at the selection ratio, ms.
    mask_ms: f64,
    /// Whether coherence kept the previous frame's greedy set.
    kept: bool,
    /// Coverage of the offline greedy and optimal sets (percent).
    offline: [f64; 2],
}

impl Frame {
    /// Online minus offline coverage, percentage points, for greedy and optimal.
    fn deviation(&self) -> [f64; 2] {
        [self.cov[0] - self.offline[0], self.cov[1] - self.offline[1]]
    }
}

/// One ratio's timings over the timing frames.
struct PerD {
    d: usize,
    frames: usize,
    mask_ms: f64,
    greedy_ms: f64,
    /// Coverage of the greedy set measured on the evaluation masks (percent, mean).
    coverage: f64,
    optimal_ms: f64,
    optimal_frames: usize,
    geometry_ms: f64,
}

fn percent(masks: &[Mask], views: &[usize]) -> f64 {
    let total = masks.first().map_or(1, Mask::len).max(1);
    100.0 * sel::union_count(masks, views) as f64 / total as f64
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Runs `lfvr reproduce selection`.
pub fn selection(args: &ReproduceSelection) -> Result<()> {
    let scale = args.scale.unwrap_or(if args.quick { 0.25 } else { 1.0 });
    let frames_n = args.frames.unwrap_or(if args.quick { 120 } else { 1200 });
    let eval_d = args.eval_d.unwrap_or(if args.quick { 1 } else { 2 });
    if args.k == 0 {
        bail!("-k must be at least 1");
    }
    if args.timing_every == 0 || args.optimal_every == 0 {
        bail!("--timing-every and --optimal-every must be at least 1");
    }
    if !(scale.is_finite() && scale > 0.0 && scale <= 1.0) {
        bail!("--scale must be in (0, 1], got {scale}");
    }
    check_out(&args.out, args.force)?;
    let started = Instant::now();
    let (file, rig_name) = load_rig(&args.rig)?;
    if let Some(name) = &args.target_camera
        && file.camera(name).is_none()
    {
        bail!(
            "--target-camera {name}: {rig_name} has no such camera (it has {})",
            file.cameras
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let dir = cached_mvd(&file, &args.scene, scale, SYNTH_SPP)?;
    let synth_n = args.synth_frames.unwrap_or(if args.quick { 6 } else { 10 });
    let poses = match &args.trace {
        Some(path) => read_pose_trace(path)?,
        None => {
            if frames_n == 0 {
                bail!("--frames must be at least 1");
            }
            generate_trace(&TraceSettings {
                frames: frames_n,
                seed: args.seed,
                ..Default::default()
            })
        }
    };
    if poses.is_empty() {
        match &args.trace {
            Some(path) => bail!("{}: the trace has no poses (no data rows)", path.display()),
            None => bail!("the generated trace has no poses"),
        }
    }
    let rig = Selector::open(&dir, args.d)?;
    let eval = if eval_d == args.d {
        None
    } else {
        Some(Selector::open(&dir, eval_d)?)
    };
    let names: Vec<String> = rig.sources().iter().map(|c| c.name.clone()).collect();
    let like = match &args.target_camera {
        Some(name) => rig
            .file()
            .camera(name)
            .cloned()
            .with_context(|| format!("{}: no camera {name}", dir.display()))?,
        // The thesis's player shows the synthesized view as a panorama on a sphere.
        None => rig.panorama_camera().clone(),
    };
    eprintln!(
        "{} views of {}x{}, target like `{}` ({}x{}), {} frames, k = {}, selection at d = {}, coverage at d = {eval_d}",
        names.len(),
        rig.sources()[0].resolution[0],
        rig.sources()[0].resolution[1],
        like.name,
        like.resolution[0],
        like.resolution[1],
        poses.len(),
        args.k,
        args.d
    );
    let target = |rig: &Selector, pose: &Pose| rig.target_like(&like, pose);

    let (tables, offline_ms) = offline_tables(&rig, &target, args.k, args.d, &names)?;
    let frames = online(&rig, eval.as_ref(), &target, &poses, args.k, &tables)?;
    let per_d = timings(&dir, &target, &poses, args, eval.as_ref().unwrap_or(&rig))?;
    let quality = synthesis_quality(&dir, &rig, &target, &frames, &tables[0], synth_n)?;

    let elapsed = started.elapsed().as_secs_f64();
    let mut summary = summary(
        args, &rig_name, scale, eval_d, &rig, &like.name, &frames, &per_d, offline_ms, elapsed,
    );
    summary["synthesis"] = quality_summary(&quality);
    let report = report(&summary, &frames, &per_d);
    write_results(
        &args.out,
        args.force,
        &summary,
        &[
            ("frames.csv", &frames_csv(&frames, &names)),
            ("per_d.csv", &per_d_csv(&per_d)),
            ("synthesis.csv", &quality_csv(&quality)),
            ("report.md", &report),
        ],
        |out| {
            write_pose_trace(&out.join("trace.csv"), &poses)?;
            tables[0].write(&out.join("offline_greedy.json"))?;
            tables[1].write(&out.join("offline_optimal.json"))?;
            plots(out, &frames, &per_d, args.d)?;
            quality_plots(out, &quality)
        },
    )?;
    print_report(&report, &args.out, elapsed);
    Ok(())
}

/// The offline greedy and optimal tables on the Table 4.4 grid (thesis 4.3.2), viewpoints in
/// parallel. Returns them with the time they took (ms).
fn offline_tables(
    rig: &Selector,
    target_at: &(dyn Fn(&Selector, &Pose) -> Camera + Sync),
    k: usize,
    d: usize,
    names: &[String],
) -> Result<([OfflineTable; 2], f64)> {
    let grid = OfflineGrid::table_4_4();
    let t = Instant::now();
    let pb = bar(grid.len() as u64, "offline grid");
    let done = AtomicU64::new(0);
    let sets: Vec<[Vec<usize>; 2]> = (0..grid.len())
        .into_par_iter()
        .map(|i| {
            let v = grid.viewpoint(i);
            let target = target_at(rig, &Pose::from_array([v[0], v[1], 0.0, v[2], v[3], 0.0]));
            let masks = masks_here(rig, &target);
            let out = [sel::greedy(&masks, k).views, sel::optimal(&masks, k).views];
            pb.set_position(done.fetch_add(1, Ordering::Relaxed) + 1);
            out
        })
        .collect();
    pb.finish_and_clear();
    let elapsed = ms(t);
    let table = |a: usize, algo: &str| {
        OfflineTable::precompute(
            grid,
            algo,
            k,
            d,
            names.to_vec(),
            (0, 1),
            |v| Ok(sets[grid.nearest(v)][a].clone()),
            &mut |_, _| {},
        )
    };
    Ok(([table(0, "greedy")?, table(1, "optimal")?], elapsed))
}

/// Masks on the calling thread (callers run viewpoints in parallel).
fn masks_here(rig: &Selector, target: &Camera) -> Vec<Mask> {
    let f = sel::HoleFilter::default();
    rig.clouds()
        .iter()
        .map(|c| sel::coverage_mask(c, target, f))
        .collect()
}

/// Every frame of the trace, in order (greedy's coherence carries the previous set).
fn online(
    rig: &Selector,
    eval: Option<&Selector>,
    target_at: &(dyn Fn(&Selector, &Pose) -> Camera + Sync),
    poses: &[Pose],
    k: usize,
    tables: &[OfflineTable; 2],
) -> Result<Vec<Frame>> {
    let pb = bar(poses.len() as u64, "trace frames");
    let mut previous: Option<Vec<usize>> = None;
    let mut frames = Vec::with_capacity(poses.len());
    for (i, p) in poses.iter().enumerate() {
        let pose = p.to_array();
        let target = target_at(rig, &Pose::from_array(pose));
        let t = Instant::now();
        let masks = rig.masks(&target);
        let mask_ms = ms(t);
        let eval_masks = eval.map(|e| e.masks(&target));
        let eval_masks = eval_masks.as_deref().unwrap_or(&masks);
        let g = sel::greedy_coherent(
            &masks,
            k,
            previous.as_deref(),
            sel::DEFAULT_COHERENCE_PERCENT,
        );
        let runs: [Selection; 5] = [
            g,
            sel::optimal(&masks, k),
            sel::pixel_importance(&masks, k),
            rig.select(Algorithm::GEOMETRY, k, &target, &masks, None),
            sel::all_views(&masks),
        ];
        previous = Some(runs[0].views.clone());
        let [x, y, _, yaw, pitch, _] = pose;
        let offline = [0, 1].map(|a| {
            tables[a]
                .lookup([x, y, yaw, pitch])
                .map_or(f64::NAN, |v| percent(eval_masks, v))
        });
        frames.push(Frame {
            pose,
            cov: std::array::from_fn(|a| percent(eval_masks, &runs[a].views)),
            sel_cov: std::array::from_fn(|a| 100.0 * runs[a].coverage),
            ms: std::array::from_fn(|a| runs[a].time.as_secs_f64() * 1e3),
            kept: runs[0].kept_previous,
            views: runs.map(|r| r.views),
            mask_ms,
            offline,
        });
        pb.set_position(i as u64 + 1);
    }
    pb.finish_and_clear();
    Ok(frames)
}

/// Figs. 4.11 and 4.12: mask generation, greedy and brute force at every ratio, on every
/// `timing_every`-th frame (brute force on every `optimal_every`-th).
fn timings(
    dir: &Path,
    target_at: &(dyn Fn(&Selector, &Pose) -> Camera + Sync),
    poses: &[Pose],
    args: &ReproduceSelection,
    eval: &Selector,
) -> Result<Vec<PerD>> {
    let timed: Vec<usize> = (0..poses.len()).step_by(args.timing_every).collect();
    let pb = bar((timed.len() * RATIOS.len()) as u64, "timing d");
    let mut out = Vec::new();
    let mut step = 0;
    for d in RATIOS {
        let rig = Selector::open(dir, d)?;
        let (mut mask_t, mut greedy_t, mut cov, mut opt_t, mut geo_t) =
            (vec![], vec![], vec![], vec![], vec![]);
        for &i in &timed {
            let target = target_at(&rig, &poses[i]);
            let t = Instant::now();
            let masks = rig.masks(&target);
            mask_t.push(ms(t));
            let g = sel::greedy(&masks, args.k);
            greedy_t.push(g.time.as_secs_f64() * 1e3);
            cov.push(percent(&eval.masks(&target), &g.views));
            let geo = rig.select(Algorithm::GEOMETRY, args.k, &target, &masks, None);
            geo_t.push(geo.time.as_secs_f64() * 1e3);
            if i % args.optimal_every == 0 {
                opt_t.push(sel::optimal(&masks, args.k).time.as_secs_f64() * 1e3);
            }
            step += 1;
            pb.set_position(step);
        }
        out.push(PerD {
            d,
            frames: timed.len(),
            mask_ms: lightfield::stats::median(mask_t),
            greedy_ms: lightfield::stats::median(greedy_t),
            coverage: mean(cov),
            optimal_frames: opt_t.len(),
            optimal_ms: lightfield::stats::median(opt_t),
            geometry_ms: lightfield::stats::median(geo_t),
        });
    }
    pb.finish_and_clear();
    Ok(out)
}

fn frames_csv(frames: &[Frame], names: &[String]) -> String {
    let mut s = String::from("frame,x,y,z,yaw,pitch,roll,mask_ms");
    for (id, _) in ALGOS {
        write!(s, ",cov_{id},sel_cov_{id},ms_{id},views_{id}").unwrap();
    }
    s.push_str(
        ",greedy_kept_previous,cov_offline_greedy,cov_offline_optimal,dev_greedy,dev_optimal\n",
    );
    for (i, f) in frames.iter().enumerate() {
        let p = f.pose;
        write!(
            s,
            "{i},{},{},{},{},{},{},{:.3}",
            p[0], p[1], p[2], p[3], p[4], p[5], f.mask_ms
        )
        .unwrap();
        for a in 0..ALGOS.len() {
            let views: Vec<&str> = f.views[a].iter().map(|&v| names[v].as_str()).collect();
            write!(
                s,
                ",{:.4},{:.4},{:.4},{}",
                f.cov[a],
                f.sel_cov[a],
                f.ms[a],
                views.join(" ")
            )
            .unwrap();
        }
        let dev = f.deviation();
        writeln!(
            s,
            ",{},{:.4},{:.4},{:.4},{:.4}",
            f.kept, f.offline[0], f.offline[1], dev[0], dev[1]
        )
        .unwrap();
    }
    s
}

fn per_d_csv(per_d: &[PerD]) -> String {
    let mut s = String::from(
        "d,frames,mask_ms,greedy_ms,total_ms,coverage,optimal_ms,optimal_frames,geometry_ms\n",
    );
    for p in per_d {
        writeln!(
            s,
            "{},{},{:.3},{:.4},{:.3},{:.4},{:.3},{},{:.4}",
            p.d,
            p.frames,
            p.mask_ms,
            p.greedy_ms,
            p.mask_ms + p.greedy_ms,
            p.coverage,
            p.optimal_ms,
            p.optimal_frames,
            p.geometry_ms
        )
        .unwrap();
    }
    s
}

#[allow(clippy::too_many_arguments)]
fn summary(
    args: &ReproduceSelection,
    rig_name: &str,
    scale: f64,
    eval_d: usize,
    rig: &Selector,
    like_name: &str,
    frames: &[Frame],
    per_d: &[PerD],
    offline_ms: f64,
    elapsed_s: f64,
) -> serde_json::Value {
    let col = |a: usize| frames.iter().map(move |f| f.cov[a]);
    let algos: serde_json::Map<String, serde_json::Value> = ALGOS
        .iter()
        .enumerate()
        .map(|(a, (id, label))| {
            (
                id.to_string(),
                serde_json::json!({
                    "label": label,
                    "mean_coverage": mean(col(a)),
                    "min_coverage": min(col(a)),
                    "p10_coverage": quantile(col(a), 0.1),
                    "mean_selection_coverage": mean(frames.iter().map(|f| f.sel_cov[a])),
                    "median_ms": lightfield::stats::median(frames.iter().map(|f| f.ms[a])),
                }),
            )
        })
        .collect();
    let dev = |a: usize| frames.iter().map(move |f| f.deviation()[a]);
    let off = |a: usize| frames.iter().map(move |f| f.offline[a]);
    let at = |d: usize| per_d.iter().find(|p| p.d == d);
    let sel_d = at(args.d);
    serde_json::json!({
        "dataset": {
            "cameras": args.rig.cameras.as_ref().map(|p| p.display().to_string()),
            "rig": rig_name,
            "scene": args.scene,
            "scale": scale,
            "views": rig.sources().len(),
            "size": rig.sources()[0].resolution,
            "target_like": like_name,
        },
        "frames": frames.len(),
        "k": args.k,
        "d": args.d,
        "eval_d": eval_d,
        "threads": rayon::current_num_threads(),
        "algorithms": algos,
        "frames_at_least_99": 100.0 * frames.iter().filter(|f| f.cov[0] >= 99.0).count() as f64 / frames.len().max(1) as f64,
        "greedy_kept_previous": frames.iter().filter(|f| f.kept).count(),
        "gap_all_minus_greedy": mean(col(4)) - mean(col(0)),
        "gap_greedy_minus_geometry": mean(col(0)) - mean(col(3)),
        "gap_optimal_minus_greedy_selection": mean(frames.iter().map(|f| f.sel_cov[1] - f.sel_cov[0])),
        "mask_ms_median": lightfield::stats::median(frames.iter().map(|f| f.mask_ms)),
        "offline": {
            "grid_viewpoints": OfflineGrid::table_4_4().len(),
            "build_ms": offline_ms,
            "greedy": {"mean_online": mean(col(0)), "mean_offline": mean(off(0)), "min_online": min(col(0)), "min_offline": min(off(0)),
                       "deviation_p90": quantile(dev(0), 0.9), "deviation_max": max(dev(0)), "deviation_min": min(dev(0))},
            "optimal": {"mean_online": mean(col(1)), "mean_offline": mean(off(1)), "min_online": min(col(1)), "min_offline": min(off(1)),
                        "deviation_p90": quantile(dev(1), 0.9), "deviation_max": max(dev(1)), "deviation_min": min(dev(1))},
        },
        "per_d": per_d.iter().map(|p| serde_json::json!({
            "d": p.d, "mask_ms": p.mask_ms, "greedy_ms": p.greedy_ms, "total_ms": p.mask_ms + p.greedy_ms,
            "coverage": p.coverage, "optimal_ms": p.optimal_ms, "geometry_ms": p.geometry_ms,
        })).collect::<Vec<_>>(),
        "optimal_over_greedy_selection": sel_d.map(|p| p.optimal_ms / p.greedy_ms),
        "optimal_over_greedy_with_masks": sel_d.map(|p| (p.mask_ms + p.optimal_ms) / (p.mask_ms + p.greedy_ms)),
        "elapsed_s": elapsed_s,
    })
}

/// The markdown report: our figures beside the thesis's.
fn report(s: &serde_json::Value, frames: &[Frame], per_d: &[PerD]) -> String {
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let a = |id: &str, key: &str| f(&s["algorithms"][id][key]);
    let mut r = String::new();
    let ds = &s["dataset"];
    writeln!(r, "# View selection (thesis 4.4), reproduced\n").unwrap();
    writeln!(
        r,
        "{} views of {}x{} (scene `{}`, scale {}), target views shaped like camera `{}`, {} trace \
         frames, k = {}, selection masks at d = {}, coverage measured on hole-filtered masks at d = {} (the union of the chosen views' \
         masks, in percent of the target's pixels). {} threads, {:.0} s.\n",
        ds["views"],
        ds["size"][0],
        ds["size"][1],
        ds["scene"].as_str().unwrap_or(""),
        ds["scale"],
        ds["target_like"].as_str().unwrap_or(""),
        s["frames"],
        s["k"],
        s["d"],
        s["eval_d"],
        s["threads"],
        f(&s["elapsed_s"])
    )
    .unwrap();
    writeln!(r, "## Coverage per algorithm (Figs. 4.8, 4.9)\n").unwrap();
    writeln!(
        r,
        "| algorithm | mean % | min % | 10th percentile % | mean on selection masks % | median time ms |\n|---|---|---|---|---|---|"
    )
    .unwrap();
    for (id, label) in ALGOS {
        writeln!(
            r,
            "| {label} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            a(id, "mean_coverage"),
            a(id, "min_coverage"),
            a(id, "p10_coverage"),
            a(id, "mean_selection_coverage"),
            a(id, "median_ms")
        )
        .unwrap();
    }
    let off = &s["offline"];
    let sel_ratio = f(&s["optimal_over_greedy_selection"]);
    let with_masks = f(&s["optimal_over_greedy_with_masks"]);
    let at = |d: usize| per_d.iter().find(|p| p.d == d);
    let total = |d: usize| at(d).map_or(f64::NAN, |p| p.mask_ms + p.greedy_ms);
    writeln!(r, "\n## Against the thesis\n").unwrap();
    writeln!(r, "| quantity | thesis | here |\n|---|---|---|").unwrap();
    let rows = [
        (
            "hole-aware average coverage",
            "99.67 %".to_string(),
            format!("{:.3} %", a("greedy", "mean_coverage")),
        ),
        (
            "all views minus hole-aware",
            "0.1 points".into(),
            format!("{:.3} points", f(&s["gap_all_minus_greedy"])),
        ),
        (
            "hole-aware minus geometry baseline",
            "15.5 points".into(),
            format!("{:.3} points", f(&s["gap_greedy_minus_geometry"])),
        ),
        (
            "optimal minus greedy (selection masks, mean)",
            "target <= 0.1 points".into(),
            format!("{:.4} points", f(&s["gap_optimal_minus_greedy_selection"])),
        ),
        (
            "frames with hole-aware coverage >= 99 %",
            "> 80 %".into(),
            format!("{:.1} %", f(&s["frames_at_least_99"])),
        ),
        (
            "brute force / greedy time",
            "17.8x".into(),
            format!(
                "{sel_ratio:.1}x selection only, {with_masks:.2}x with mask generation (d = {})",
                s["d"]
            ),
        ),
        (
            "masks + greedy at d = 1",
            "2.5 s".into(),
            format!("{:.0} ms", total(1)),
        ),
        (
            "masks + greedy at d = 16",
            "30 ms".into(),
            format!("{:.2} ms", total(16)),
        ),
        (
            "offline greedy below online (mean)",
            "about 1 point".into(),
            format!(
                "{:.3} points",
                f(&off["greedy"]["mean_online"]) - f(&off["greedy"]["mean_offline"])
            ),
        ),
        (
            "90 % of online - offline deviations below",
            "4.88 points".into(),
            format!(
                "{:.3} points (greedy), {:.3} (optimal)",
                f(&off["greedy"]["deviation_p90"]),
                f(&off["optimal"]["deviation_p90"])
            ),
        ),
        (
            "max deviation, optimal minus greedy",
            "16.8 points".into(),
            format!(
                "{:.3} points",
                f(&off["optimal"]["deviation_max"]) - f(&off["greedy"]["deviation_max"])
            ),
        ),
    ];
    for (q, t, h) in rows {
        writeln!(r, "| {q} | {t} | {h} |").unwrap();
    }
    writeln!(r, "\n## Down-sampling ratio (Figs. 4.11, 4.12)\n").unwrap();
    writeln!(
        r,
        "Medians over {} frames (brute force over {}).\n\n| d | masks ms | greedy ms | total ms | coverage % | brute force ms | geometry ms |\n|---|---|---|---|---|---|---|",
        per_d.first().map_or(0, |p| p.frames),
        per_d.first().map_or(0, |p| p.optimal_frames)
    )
    .unwrap();
    for p in per_d {
        writeln!(
            r,
            "| {} | {:.2} | {:.4} | {:.2} | {:.3} | {:.2} | {:.4} |",
            p.d,
            p.mask_ms,
            p.greedy_ms,
            p.mask_ms + p.greedy_ms,
            p.coverage,
            p.optimal_ms,
            p.geometry_ms
        )
        .unwrap();
    }
    writeln!(r, "\n## Offline vs online (Figs. 4.13, 4.14)\n").unwrap();
    writeln!(
        r,
        "Offline sets from the Table 4.4 grid ({} viewpoints, built in {:.1} s), looked up at the nearest grid viewpoint of each frame.\n\n| algorithm | online mean % | offline mean % | online min % | offline min % | deviation p90 | deviation max | deviation min |\n|---|---|---|---|---|---|---|---|",
        off["grid_viewpoints"],
        f(&off["build_ms"]) / 1e3
    )
    .unwrap();
    for id in ["greedy", "optimal"] {
        let o = &off[id];
        writeln!(
            r,
            "| {id} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            f(&o["mean_online"]),
            f(&o["mean_offline"]),
            f(&o["min_online"]),
            f(&o["min_offline"]),
            f(&o["deviation_p90"]),
            f(&o["deviation_max"]),
            f(&o["deviation_min"])
        )
        .unwrap();
    }
    let kept = frames.iter().filter(|f| f.kept).count();
    writeln!(
        r,
        "\nTemporal coherence kept the previous greedy set on {kept} of {} frames.\n\nPlots: \
         `fig4_8a_coverage_trace.png`, `fig4_8b_coverage_pdf_cdf.png`, \
         `fig4_9_average_coverage.png`, `fig4_11_downsampling.png`, `fig4_12_selector_times.png`, \
         `fig4_13a_offline_online_average.png`, `fig4_13b_offline_online_minimum.png`, \
         `fig4_14a_deviation_distribution.png`, `fig4_14b_max_deviation.png`{}.",
        frames.len(),
        if s["synthesis"]["frames"].as_u64().unwrap_or(0) > 0 {
            ", `fig4_10_psnr.png`, `fig4_10_ssim.png`"
        } else {
            ""
        }
    )
    .unwrap();
    quality_report(&mut r, &s["synthesis"]);
    r
}

fn plots(out: &Path, frames: &[Frame], per_d: &[PerD], d: usize) -> Result<()> {
    let col = |a: usize| frames.iter().map(|f| f.cov[a]).collect::<Vec<f64>>();
    let greedy = col(0);
    let trace_series = vec![
        Series::new(
            ALGOS[0].1,
            greedy
                .iter()
                .enumerate()
                .map(|(i, &c)| (i as f64, c))
                .collect(),
        ),
        Series::new(
            ALGOS[3].1,
            col(3)
                .iter()
                .enumerate()
                .map(|(i, &c)| (i as f64, c))
                .collect(),
        ),
    ];
    plot::lines(
        &out.join("fig4_8a_coverage_trace.png"),
        "Fig. 4.8(a): coverage along the trace",
        "frame",
        "coverage (%)",
        &trace_series,
        None,
        false,
    )?;
    let lo = min(greedy.iter().copied()).floor().min(99.0);
    plot::pdf_cdf(
        &out.join("fig4_8b_coverage_pdf_cdf.png"),
        "Fig. 4.8(b): PDF and CDF of the hole-aware coverage",
        "coverage (%)",
        &[(ALGOS[0].1.to_string(), greedy.clone())],
        lo..100.0,
        20,
    )?;
    let labels: Vec<String> = ALGOS.iter().map(|a| a.1.to_string()).collect();
    let means: Vec<f64> = (0..ALGOS.len()).map(|a| mean(col(a))).collect();
    let floor = min(means.iter().copied()).floor() - 1.0;
    plot::bars(
        &out.join("fig4_9_average_coverage.png"),
        "Fig. 4.9: average coverage per algorithm",
        "coverage (%)",
        &labels,
        &[("mean coverage".into(), means)],
        Some(floor.max(0.0)..100.5),
        false,
        plot::percent,
    )?;
    let pts = |f: &dyn Fn(&PerD) -> f64| per_d.iter().map(|p| (p.d as f64, f(p))).collect();
    plot::two_axes(
        &out.join("fig4_11_downsampling.png"),
        "Fig. 4.11: latency and coverage against the down-sampling ratio d",
        "d",
        (
            "latency, masks + greedy (ms)",
            &[Series::new("latency", pts(&|p| p.mask_ms + p.greedy_ms))],
            true,
        ),
        (
            "coverage (%)",
            &[Series::new("coverage", pts(&|p| p.coverage))],
            None,
        ),
    )?;
    let groups: Vec<String> = per_d.iter().map(|p| format!("d = {}", p.d)).collect();
    plot::bars(
        &out.join("fig4_12_selector_times.png"),
        "Fig. 4.12: time of the view selector's parts",
        "time (ms, log)",
        &groups,
        &[
            (
                "mask generation".into(),
                per_d.iter().map(|p| p.mask_ms).collect(),
            ),
            (
                "greedy selection".into(),
                per_d.iter().map(|p| p.greedy_ms).collect(),
            ),
            (
                "brute-force selection".into(),
                per_d.iter().map(|p| p.optimal_ms).collect(),
            ),
            (
                "geometry baseline".into(),
                per_d.iter().map(|p| p.geometry_ms).collect(),
            ),
        ],
        None,
        true,
        plot::fmt_value,
    )?;
    let off = |a: usize| frames.iter().map(move |f| f.offline[a]);
    let groups = vec!["hole-aware (greedy)".to_string(), "optimal".to_string()];
    let avg = [
        ("online".to_string(), vec![mean(col(0)), mean(col(1))]),
        ("offline".to_string(), vec![mean(off(0)), mean(off(1))]),
    ];
    let lo = min(avg.iter().flat_map(|s| s.1.iter().copied())).floor() - 1.0;
    plot::bars(
        &out.join("fig4_13a_offline_online_average.png"),
        &format!("Fig. 4.13(a): average coverage, online vs offline (d = {d})"),
        "coverage (%)",
        &groups,
        &avg,
        Some(lo.max(0.0)..100.5),
        false,
        plot::percent,
    )?;
    let mins = [
        (
            "online".to_string(),
            vec![min(col(0).into_iter()), min(col(1).into_iter())],
        ),
        ("offline".to_string(), vec![min(off(0)), min(off(1))]),
    ];
    let lo = min(mins.iter().flat_map(|s| s.1.iter().copied())).floor() - 1.0;
    plot::bars(
        &out.join("fig4_13b_offline_online_minimum.png"),
        "Fig. 4.13(b): minimum coverage, online vs offline",
        "coverage (%)",
        &groups,
        &mins,
        Some(lo.max(0.0)..100.5),
        false,
        plot::percent,
    )?;
    let dev = |a: usize| {
        frames
            .iter()
            .map(|f| f.deviation()[a])
            .collect::<Vec<f64>>()
    };
    let (d0, d1) = (dev(0), dev(1));
    let lo = min(d0.iter().chain(&d1).copied()).min(0.0);
    let hi = max(d0.iter().chain(&d1).copied()).max(lo + 1.0);
    plot::pdf_cdf(
        &out.join("fig4_14a_deviation_distribution.png"),
        "Fig. 4.14(a): online - offline coverage deviation",
        "deviation (percentage points)",
        &[
            ("hole-aware (greedy)".into(), d0.clone()),
            ("optimal".into(), d1.clone()),
        ],
        lo..hi,
        20,
    )?;
    plot::bars(
        &out.join("fig4_14b_max_deviation.png"),
        "Fig. 4.14(b): maximum deviation over the trace",
        "deviation (percentage points)",
        &groups,
        &[(
            "max deviation".into(),
            vec![max(d0.iter().copied()), max(d1.iter().copied())],
        )],
        None,
        false,
        plot::fmt_value,
    )?;
    Ok(())
}

/// Fig. 4.10: on `n` frames spread evenly over the trace, the view each algorithm's set (and the
/// offline greedy table's, and all views) synthesizes, measured against the all-views synthesis
/// and against the true view.
fn synthesis_quality(
    dir: &Path,
    rig: &Selector,
    target_at: &(dyn Fn(&Selector, &Pose) -> Camera + Sync),
    frames: &[Frame],
    offline_greedy: &OfflineTable,
    n: usize,
) -> Result<Vec<QualityFrame>> {
    use lightfield::metrics;
    use lightfield::mvd::{MvdDataset, render_view, scene_origin};
    use lightfield::synth::{SourceView, SynthSettings, Synthesis, Synthesizer};
    let n = n.min(frames.len());
    if n == 0 {
        return Ok(Vec::new());
    }
    let ds = MvdDataset::open(dir)?;
    let record = ds.render_record()?.with_context(|| {
        format!(
            "{}: no {} to render the true views from",
            dir.display(),
            lightfield::mvd::RENDER_FILE
        )
    })?;
    let pb = bar(n as u64, "synthesis (Fig. 4.10)");
    let loaded: Vec<(Camera, lightfield::RgbImage, Vec<f32>)> = rig
        .sources()
        .iter()
        .map(|c| Ok((c.clone(), ds.texture(&c.name, 0)?, ds.depth(&c.name, 0)?)))
        .collect::<Result<_>>()?;
    let views = source_views(&loaded);
    let opts = lightfield::render::RenderOptions {
        samples_per_axis: SYNTH_SPP,
        ..Default::default()
    };
    let settings = SynthSettings::default();
    let mut synth = Synthesizer::new();
    let mut out = Vec::with_capacity(n);
    for j in 0..n {
        let i = j * frames.len() / n;
        let f = &frames[i];
        let target = target_at(rig, &Pose::from_array(f.pose));
        let [x, y, _, yaw, pitch, _] = f.pose;
        let offline = offline_greedy
            .lookup([x, y, yaw, pitch])
            .map(<[usize]>::to_vec)
            .unwrap_or_default();
        let sets: [&[usize]; 6] = [
            &f.views[0],
            &f.views[1],
            &f.views[2],
            &f.views[3],
            &offline,
            &f.views[4],
        ];
        let mut images = Vec::with_capacity(6);
        for set in sets {
            let chosen: Vec<SourceView<'_>> = set.iter().map(|&v| views[v]).collect();
            let mut s = Synthesis::default();
            if !chosen.is_empty() {
                synth.synthesize_into(&chosen, &target, &settings, &mut s)?;
            }
            images.push(s);
        }
        let (truth, _) = render_view(&record.scene, &target, scene_origin(&ds.cameras), &opts);
        let all = &images[5].color;
        let measure = |m: fn(
            &lightfield::RgbImage,
            &lightfield::RgbImage,
            Option<&[bool]>,
        ) -> lightfield::Result<f64>,
                       reference: &lightfield::RgbImage|
         -> [f64; 6] {
            std::array::from_fn(|a| {
                let img = &images[a].color;
                if img.width == 0 {
                    f64::NAN
                } else {
                    m(img, reference, None).unwrap_or(f64::NAN)
                }
            })
        };
        out.push(QualityFrame {
            frame: i,
            psnr_all: measure(metrics::psnr_rgb, all),
            ssim_all: measure(metrics::ssim, all),
            psnr_gt: measure(metrics::psnr_rgb, &truth),
            psnr_luma_gt: measure(metrics::psnr_luma, &truth),
            wspsnr_gt: measure(metrics::ws_psnr, &truth),
            ssim_gt: measure(metrics::ssim, &truth),
            coverage: std::array::from_fn(|a| 100.0 * images[a].coverage()),
        });
        pb.set_position(j as u64 + 1);
    }
    pb.finish_and_clear();
    Ok(out)
}

fn quality_summary(q: &[QualityFrame]) -> serde_json::Value {
    let sets: serde_json::Map<String, serde_json::Value> = QUALITY_SETS
        .iter()
        .enumerate()
        .map(|(a, (id, label))| {
            let col = |f: fn(&QualityFrame) -> &[f64; 6]| finite_mean(q.iter().map(|x| f(x)[a]));
            (
                id.to_string(),
                serde_json::json!({
                    "label": label,
                    "psnr_all": col(|x| &x.psnr_all),
                    "ssim_all": col(|x| &x.ssim_all),
                    "psnr_gt": col(|x| &x.psnr_gt),
                    "psnr_luma_gt": col(|x| &x.psnr_luma_gt),
                    "wspsnr_gt": col(|x| &x.wspsnr_gt),
                    "ssim_gt": col(|x| &x.ssim_gt),
                    "coverage": col(|x| &x.coverage),
                }),
            )
        })
        .collect();
    serde_json::json!({
        "frames": q.len(),
        "frame_indices": q.iter().map(|x| x.frame).collect::<Vec<_>>(),
        "spp": SYNTH_SPP,
        "sets": sets,
    })
}

fn quality_csv(q: &[QualityFrame]) -> String {
    let mut s = String::from(
        "frame,set,psnr_all,ssim_all,psnr_gt,psnr_luma_gt,wspsnr_gt,ssim_gt,coverage\n",
    );
    for x in q {
        for (a, (id, _)) in QUALITY_SETS.iter().enumerate() {
            writeln!(
                s,
                "{},{id},{:.4},{:.6},{:.4},{:.4},{:.4},{:.6},{:.4}",
                x.frame,
                x.psnr_all[a],
                x.ssim_all[a],
                x.psnr_gt[a],
                x.psnr_luma_gt[a],
                x.wspsnr_gt[a],
                x.ssim_gt[a],
                x.coverage[a]
            )
            .unwrap();
        }
    }
    s
}

fn quality_report(r: &mut String, s: &serde_json::Value) {
    let n = s["frames"].as_u64().unwrap_or(0);
    if n == 0 {
        return;
    }
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    writeln!(
        r,
        "\n## Synthesized views (Fig. 4.10)\n\nOn {n} frames spread over the trace, each set's \
         view synthesized by `lightfield::synth` (RVS-style; blending factor 5, background-side \
         inpainting), measured against the all-views synthesis (the thesis's reference) and \
         against the true view rendered with {0}x{0} samples per pixel (which the thesis could \
         not do). Means over the frames; PSNR against the all-views synthesis is infinite for \
         all views themselves.\n\n| set | PSNR vs all views dB | SSIM vs all views | PSNR vs \
         true view dB | luma PSNR vs true view dB | WS-PSNR vs true view dB | SSIM vs true view \
         | coverage % |\n|---|---|---|---|---|---|---|---|",
        s["spp"]
    )
    .unwrap();
    for (id, label) in QUALITY_SETS {
        let x = &s["sets"][id];
        let vs_all = f(&x["psnr_all"]);
        let vs_all = if vs_all.is_finite() {
            format!("{vs_all:.2}")
        } else {
            "-".into()
        };
        writeln!(
            r,
            "| {label} | {vs_all} | {:.4} | {:.2} | {:.2} | {:.2} | {:.4} | {:.3} |",
            f(&x["ssim_all"]),
            f(&x["psnr_gt"]),
            f(&x["psnr_luma_gt"]),
            f(&x["wspsnr_gt"]),
            f(&x["ssim_gt"]),
            f(&x["coverage"])
        )
        .unwrap();
    }
    writeln!(
        r,
        "\nThe thesis (Fig. 4.10, against the all-views synthesis): the hole-aware selection \
         performs best and pixel importance poorly (its figure gives no numbers in the text)."
    )
    .unwrap();
}

/// Fig. 4.10 as two bar charts: PSNR and SSIM per set, against the all-views synthesis and the
/// true view.
fn quality_plots(out: &Path, q: &[QualityFrame]) -> Result<()> {
    if q.is_empty() {
        return Ok(());
    }
    // All views is the thesis's reference: left out of its own comparison, kept against the
    // true view.
    let labels: Vec<String> = QUALITY_SETS.iter().map(|a| a.1.to_string()).collect();
    let col = |f: fn(&QualityFrame) -> &[f64; 6], a: usize| finite_mean(q.iter().map(|x| f(x)[a]));
    let series = |f_all: fn(&QualityFrame) -> &[f64; 6], f_gt: fn(&QualityFrame) -> &[f64; 6]| {
        let all: Vec<f64> = (0..6)
            .map(|a| if a == 5 { f64::NAN } else { col(f_all, a) })
            .collect();
        let gt: Vec<f64> = (0..6).map(|a| col(f_gt, a)).collect();
        vec![
            ("against the all-views synthesis".to_string(), all),
            ("against the true view".to_string(), gt),
        ]
    };
    let psnr = series(|x| &x.psnr_all, |x| &x.psnr_gt);
    let values =
        |s: &[(String, Vec<f64>)]| -> Vec<f64> { s.iter().flat_map(|s| s.1.clone()).collect() };
    // The finite values' range (all views has no bar against itself).
    let std::ops::Range { start: lo, end: hi } = plot::extent(values(&psnr).into_iter());
    plot::bars(
        &out.join("fig4_10_psnr.png"),
        "Fig. 4.10: PSNR of the synthesized views (RGB)",
        "PSNR (dB)",
        &labels,
        &psnr,
        Some((lo - 3.0).max(0.0)..hi + 2.0),
        false,
        plot::fmt_value,
    )?;
    let ssim = series(|x| &x.ssim_all, |x| &x.ssim_gt);
    let lo = plot::extent(values(&ssim).into_iter()).start;
    plot::bars(
        &out.join("fig4_10_ssim.png"),
        "Fig. 4.10: SSIM of the synthesized views (luma)",
        "SSIM",
        &labels,
        &ssim,
        Some((lo - 0.02).max(0.0)..1.005),
        false,
        plot::fmt_value,
    )
}
