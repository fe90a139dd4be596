//! `lfvr bench refocus`: every refocus path timed next to the memory-bandwidth limit.
//!
//! Figures are medians of several runs on a generated lab light field (cached on disk). The
//! baseline `stream_ms` is the time to read every byte of the views once with the same threads
//! and 256-bit loads, the fastest of at least ten runs: the least any full refocus can take.
//! Report ratios against it, since absolute times on a shared machine drift.

use crate::cli::{BenchDepth, BenchRefocus, BenchSelect, BenchSynth};
use crate::data::*;
use anyhow::{Context, Result, bail};
use glam::DQuat;
use lightfield::panorama::{Equirect, FieldOfView, viewport_rects};
use lightfield::pose::Pose;
use lightfield::refocus::protocol::{THESIS_SAMPLES_PER_RUN, random_gaze};
use lightfield::refocus::{
    self, CacheOutcome, PolicySettings, RefocusEngine, cache::SlopeRange, cache::slope_map,
};
use lightfield::render::RenderOptions;
use lightfield::select::{Algorithm, Selector};
use lightfield::stats::{mean, median, median_ms, min_ms};
use lightfield::{LightField, RgbImage, ViewData};
use rayon::prelude::*;
use std::hint::black_box;
use std::time::Instant;

/// The bytes of the views, as they sit in memory (a memory map or a buffer).
fn view_bytes(lf: &LightField) -> &[u8] {
    match lf.views() {
        ViewData::U8(s) => s.as_slice(),
        ViewData::F32(s) => bytemuck::cast_slice(s.as_slice()),
    }
}

/// Reads every byte of the views once, as fast as this machine reads memory: the floor of a
/// full refocus, which must read every view sample at least once. The threads of the refocus
/// (rayon's pool) fold contiguous chunks (four per thread, at least 64 KiB, a multiple of 128
/// bytes) with 256-bit loads (AVX2, four independent XOR accumulators, 128 bytes an
/// iteration) or, without AVX2, 8-byte words that the compiler turns into 128-bit SSE2 loads.
/// The XOR keeps every load alive and costs less than the load.
fn stream(bytes: &[u8]) -> u64 {
    let per_chunk = bytes.len() / (4 * rayon::current_num_threads()).max(1);
    let chunk = per_chunk.next_multiple_of(128).max(64 << 10);
    bytes
        .par_chunks(chunk)
        .map(fold_bytes)
        .reduce(|| 0, |a, b| a ^ b)
}

/// The XOR of `bytes` taken as little-endian 64-bit words (a zero-padded tail).
fn fold_bytes(bytes: &[u8]) -> u64 {
    #[cfg(target_arch = "x86_64")]
    if let Some(cpu) = lightfield::simd::Avx2::detect() {
        return fold_with(cpu, bytes);
    }
    fold_words(bytes)
}

/// [`fold_avx2`], which `_cpu` proves the CPU can run.
#[cfg(target_arch = "x86_64")]
fn fold_with(_cpu: lightfield::simd::Avx2, bytes: &[u8]) -> u64 {
    // SAFETY: the token exists only where the CPU has AVX2.
    unsafe { fold_avx2(bytes) }
}

/// The loads [`fold_bytes`] uses on this CPU, as the report names them.
fn load_width() -> &'static str {
    if lightfield::simd::Avx2::detect().is_some() {
        return "256-bit loads";
    }
    "64-bit words"
}

/// [`fold_bytes`] with plain 64-bit words.
fn fold_words(bytes: &[u8]) -> u64 {
    let words = bytes.chunks_exact(8);
    let mut tail = [0u8; 8];
    tail[..words.remainder().len()].copy_from_slice(words.remainder());
    words.fold(u64::from_le_bytes(tail), |a, w| {
        a ^ u64::from_le_bytes(w.try_into().expect("8 bytes"))
    })
}

/// [`fold_bytes`] with 256-bit loads.
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fold_avx2(bytes: &[u8]) -> u64 {
    use std::arch::x86_64::*;
    let blocks = bytes.chunks_exact(128);
    let rest = blocks.remainder();
    let mut acc = [_mm256_setzero_si256(); 4];
    for b in blocks {
        let p = b.as_ptr().cast::<__m256i>();
        for (i, a) in acc.iter_mut().enumerate() {
            // SAFETY: `b` holds 128 bytes, so `p + i` for i < 4 is in bounds; `loadu` needs no
            // alignment.
            *a = _mm256_xor_si256(*a, unsafe { _mm256_loadu_si256(p.add(i)) });
        }
    }
    let x = _mm256_xor_si256(
        _mm256_xor_si256(acc[0], acc[1]),
        _mm256_xor_si256(acc[2], acc[3]),
    );
    let mut lanes = [0u64; 4];
    // SAFETY: `lanes` is 32 bytes; `storeu` needs no alignment.
    unsafe { _mm256_storeu_si256(lanes.as_mut_ptr().cast(), x) };
    lanes.iter().fold(fold_words(rest), |a, &l| a ^ l)
}

/// Runs the benchmark and prints the table (and the JSON line).
pub fn refocus(args: &BenchRefocus) -> Result<()> {
    let lf = cached_lab(args.grid, args.size)?;
    let (w, h) = (lf.width(), lf.height());
    let runs = args.runs.max(1);
    eprintln!("benchmarking on {} threads", rayon::current_num_threads());

    // The floor: the fastest of at least 10 reads (each takes a few tens of ms), after one
    // read that maps every page.
    let bytes = view_bytes(&lf);
    black_box(stream(bytes));
    let stream_ms = min_ms(runs.max(10), || {
        black_box(stream(black_box(bytes)));
    });

    let range = SlopeRange::of(&slope_map(&lf)?)?;
    let slope = range.slope(0.37);
    // Into one image reused across runs, as the engine's baseline mode renders; a fresh image
    // per call (`refocus::refocus`) adds the page faults of a new buffer (`full_alloc_ms`).
    let full_rect = [lightfield::panorama::PixelRect::full(w, h)];
    let mut full_img = RgbImage::new(w, h);
    let mut full_result = Ok(());
    let full_ms = median_ms(runs, || {
        full_result = refocus::refocus_rects(&lf, slope, &full_rect, &mut full_img)
    });
    full_result?;
    // The portable f32 kernel on the same views (what CPUs without AVX2 run).
    let mut f32_img = RgbImage::new(w, h);
    let mut f32_result = Ok(());
    let full_f32_ms = median_ms(runs, || {
        f32_result = refocus::refocus_rects_f32(&lf, slope, &full_rect, &mut f32_img)
    });
    f32_result?;
    drop(f32_img);
    let mut fresh = Ok(RgbImage::new(1, 1));
    let full_alloc_ms = median_ms(runs, || fresh = refocus::refocus(&lf, slope));
    fresh?;
    let error_bound = refocus::fast_error_bound(&lf) as f64;

    let erp = Equirect::full(w, h);
    let rects = viewport_rects(&erp, DQuat::IDENTITY, FieldOfView::default());
    let viewport_px: usize = rects.iter().map(|r| r.area()).sum();
    let mut vp = RgbImage::new(w, h);
    let mut vp_result = Ok(());
    let viewport_ms = median_ms(runs, || {
        vp_result = refocus::refocus_rects(&lf, slope, &rects, &mut vp)
    });
    vp_result?;

    let (reference_ms, max_abs_err) = if args.no_reference {
        (None, None)
    } else {
        eprintln!("running the scalar reference ({} runs)...", runs.min(3));
        let mut ref_img = Ok(RgbImage::new(1, 1));
        let ms = median_ms(runs.min(3), || {
            ref_img = refocus::refocus_reference(&lf, slope)
        });
        (Some(ms), Some(full_img.max_abs_diff(&ref_img?) as f64))
    };

    if args.cache_size == 0 {
        anyhow::bail!("--cache-size must be at least 1");
    }
    let settings = PolicySettings {
        cache_size: args.cache_size,
        ..Default::default()
    };
    eprintln!("pre-rendering the cache ({} runs)...", runs.min(3));
    let mut engine = None;
    let cache_build_ms = median_ms(runs.min(3), || {
        engine = Some(RefocusEngine::new(lf.clone(), settings));
    });
    let mut engine = engine.expect("at least one run")?;
    let slices: Vec<f64> = engine
        .cache()
        .states()
        .iter()
        .map(|s| s.normalized_depth)
        .collect();

    // Hits: each slice's own depth. Any failure is kept and reported after the timing.
    let mut failure: Option<String> = None;
    let mut k = 0usize;
    let hit_ms = median_ms(runs * 20, || {
        match engine.request_depth(slices[k % slices.len()], DQuat::IDENTITY) {
            Ok(r) if matches!(r.outcome, CacheOutcome::Hit { .. }) => {}
            Ok(r) => failure = Some(format!("expected a cache hit, got {:?}", r.outcome)),
            Err(e) => failure = Some(e.to_string()),
        }
        k += 1;
    });
    // Misses: depths half-way between neighbouring slices (outside eps).
    let gaps: Vec<f64> = slices
        .windows(2)
        .filter(|p| p[1] - p[0] > 2.0 * settings.tolerance)
        .map(|p| (p[0] + p[1]) / 2.0)
        .collect();
    let mut k = 0usize;
    let miss_ms = if gaps.is_empty() {
        f64::NAN
    } else {
        median_ms(runs, || {
            match engine.request_depth(gaps[k % gaps.len()], DQuat::IDENTITY) {
                Ok(r) if r.outcome == CacheOutcome::Miss => {}
                Ok(r) => failure = Some(format!("expected a cache miss, got {:?}", r.outcome)),
                Err(e) => failure = Some(e.to_string()),
            }
            k += 1;
        })
    };
    if let Some(f) = failure {
        anyhow::bail!("benchmark request failed: {f}");
    }
    // The thesis protocol (3.3.2): 50 random pixels, the head turned towards each.
    let (mut proposed, mut hits) = (Vec::new(), 0usize);
    for req in random_gaze(&lf, 0x5eed, THESIS_SAMPLES_PER_RUN) {
        if let Ok(r) = engine.request(&req) {
            proposed.push(r.timings.total.as_secs_f64() * 1e3);
            hits += matches!(r.outcome, CacheOutcome::Hit { .. }) as usize;
        }
    }
    let proposed_ms = mean(proposed.iter().copied());
    let hit_rate = hits as f64 / proposed.len().max(1) as f64;

    println!(
        "refocus benchmark: {}x{} views of {w}x{h} (8-bit), medians of {runs} runs (stream_ms: the fastest of {})",
        lf.grid().u,
        lf.grid().v,
        runs.max(10)
    );
    println!(
        "  stream_ms      {stream_ms:10.2}   read every byte once, {} (baseline)",
        load_width()
    );
    println!(
        "  full_ms        {full_ms:10.2}   fast path, full panorama   ({:.2}x stream)",
        full_ms / stream_ms
    );
    println!(
        "  full_alloc_ms  {full_alloc_ms:10.2}   the same into a fresh image ({:.2}x stream)",
        full_alloc_ms / stream_ms
    );
    println!(
        "  full_f32_ms    {full_f32_ms:10.2}   the f32 kernel (CPUs without AVX2) ({:.2}x stream)",
        full_f32_ms / stream_ms
    );
    println!(
        "  viewport_ms    {viewport_ms:10.2}   100x100 deg viewport ({:.1} % of pixels, {:.3}x full)",
        100.0 * viewport_px as f64 / (w * h) as f64,
        viewport_ms / full_ms
    );
    if let (Some(r), Some(e)) = (reference_ms, max_abs_err) {
        println!(
            "  reference_ms   {r:10.2}   scalar reference           ({:.1}x full)",
            r / full_ms
        );
        println!(
            "  max_abs_err    {e:10.2e}   fast vs reference (0..1 units; planned bound {error_bound:.2e})"
        );
    }
    println!("  hit_ms         {hit_ms:10.4}   cache hit");
    println!("  miss_ms        {miss_ms:10.2}   cache miss (viewport + background)");
    println!(
        "  proposed_ms    {proposed_ms:10.2}   mean of 50 random gaze pixels, hit rate {:.0} %",
        100.0 * hit_rate
    );
    println!(
        "  cache_build_ms {cache_build_ms:10.1}   pre-rendering N = {} slices",
        engine.cache().states().len()
    );
    if args.json {
        let j = serde_json::json!({
            "grid": [lf.grid().u, lf.grid().v],
            "size": [w, h],
            "threads": rayon::current_num_threads(),
            "runs": runs,
            "stream_ms": stream_ms,
            "stream_loads": load_width(),
            "reference_ms": reference_ms,
            "full_ms": full_ms,
            "full_alloc_ms": full_alloc_ms,
            "full_f32_ms": full_f32_ms,
            "viewport_ms": viewport_ms,
            "viewport_fraction": viewport_px as f64 / (w * h) as f64,
            "hit_ms": hit_ms,
            "miss_ms": miss_ms,
            "proposed_ms": proposed_ms,
            "hit_rate": hit_rate,
            "cache_build_ms": cache_build_ms,
            "cache_slices": engine.cache().states().len(),
            "max_abs_err": max_abs_err,
            "error_bound": error_bound,
        });
        println!("{j}");
    }
    Ok(())
}

/// `lfvr bench select`: mask generation and selection times per d on a generated dataset of the
/// rig (cached in the cache folder), for a pose 10 cm off the rig centre.
pub(crate) fn select(args: &BenchSelect) -> Result<()> {
    use lightfield::select as sel;
    let (file, _) = load_rig(&args.rig)?;
    let dir = cached_mvd(&file, "lab", args.scale, 1)?;
    let runs = args.runs.max(1);
    let median = median;
    let pose = Pose::from_array([0.1, -0.05, 0.0, 20.0, -10.0, 0.0]);
    let mut per_d = serde_json::Map::new();
    let mut summary = serde_json::Map::new();
    let mut views = 0;
    let mut size = [0u32; 2];
    for d in [16usize, 8, 4, 2, 1] {
        let rig = Selector::open(&dir, d)?;
        views = rig.sources().len();
        size = rig.sources()[0].resolution;
        let target = rig.target(&pose);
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
            let raw: Vec<sel::Mask> = rig.clouds().par_iter().map(|c| c.warp(&target)).collect();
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
                            .clouds()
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
            let geo = rig.select(Algorithm::GEOMETRY, args.k, &target, &masks, None);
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
        j.insert("pose".into(), serde_json::json!(pose.to_array()));
        j.insert("d".into(), serde_json::Value::Object(per_d));
        j.extend(summary);
        println!("{}", serde_json::Value::Object(j));
    }
    Ok(())
}

/// `lfvr bench synth`: the fast synthesizer against the reference on the greedy-selected views
/// of a generated dataset (cached), and the quality of its view against the true view.
pub(crate) fn synth(args: &BenchSynth) -> Result<()> {
    use lightfield::metrics;
    use lightfield::mvd::{MvdDataset, render_view, scene_origin, target_camera};
    use lightfield::synth::{Lanes, SynthSettings, Synthesis, Synthesizer, synthesize_reference};
    if args.k == 0 {
        bail!("-k must be at least 1");
    }
    let (file, _) = load_rig(&args.data.rig)?;
    let dir = cached_mvd(&file, &args.data.scene, args.data.scale, args.data.spp)?;
    let ds = MvdDataset::open(&dir)?;
    let rig = Selector::open(&dir, args.d)?;
    let first = rig
        .sources()
        .first()
        .with_context(|| format!("{}: no source views", dir.display()))?;
    let target = target_camera(&ds.cameras, first, &args.data.pose);
    let chosen = load_greedy(&rig, &ds, &target, args.k)?;
    let views = source_views(&chosen);
    let settings = SynthSettings::default();
    let mut synth = Synthesizer::with_lanes(args.lanes.into());
    let lanes = synth.lanes();
    // Where the raster's lanes run in AVX-512, the AVX2 build runs too, interleaved with it
    // run by run, so that the two read this machine's drift alike.
    let mut narrow = (lanes == Lanes::Avx512).then(|| Synthesizer::with_lanes(Lanes::Avx2));
    let mut out = Synthesis::default();
    let mut narrow_out = Synthesis::default();
    // The first run allocates the buffers (page faults included): reported on its own.
    let t = Instant::now();
    synth.synthesize_into(&views, &target, &settings, &mut out)?;
    let first_ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(n) = &mut narrow {
        n.synthesize_into(&views, &target, &settings, &mut narrow_out)?;
    }
    let (mut times, mut narrow_times) = (Vec::new(), Vec::new());
    for _ in 0..args.runs.max(1) {
        let t = Instant::now();
        synth.synthesize_into(&views, &target, &settings, &mut out)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        if let Some(n) = &mut narrow {
            let t = Instant::now();
            n.synthesize_into(&views, &target, &settings, &mut narrow_out)?;
            narrow_times.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    if narrow.is_some() && narrow_out.color.data != out.color.data {
        bail!("the AVX2 build of the synthesizer gave another image than the AVX-512 build");
    }
    let synth_min_ms = lightfield::stats::min(times.iter().copied());
    let synth_ms = median(times);
    let avx2_ms = narrow.is_some().then(|| median(narrow_times));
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
        args.data.spp.max(1)
    );
    let scene = load_scene(&args.data.scene)?;
    let opts = RenderOptions {
        samples_per_axis: args.data.spp.max(1),
        ..Default::default()
    };
    let (truth, _) = render_view(&scene, &target, scene_origin(&ds.cameras), &opts);
    eprintln!("synthesizing from all {} views...", rig.sources().len());
    let all_idx: Vec<usize> = (0..rig.sources().len()).collect();
    let all = load_views(&rig, &ds, &all_idx)?;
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
    let names: Vec<&str> = chosen.iter().map(|(c, _, _)| c.name.as_str()).collect();
    let (w, h) = (target.width(), target.height());
    let avx2 = synth.lanes_in_avx2();
    println!(
        "view synthesis, {w}x{h} target at pose {:?} from {} ({}; greedy, d = {}), {} threads, \
         raster lanes in {}:",
        args.data.pose,
        names.len(),
        names.join(", "),
        args.d,
        rayon::current_num_threads(),
        match lanes {
            Lanes::Avx512 => "AVX-512",
            Lanes::Avx2 => "AVX2",
            Lanes::Baseline => "the CPU's baseline vectors (no AVX2)",
        }
    );
    println!(
        "  synth_ms        {synth_ms:9.1}   fast path, median of {} runs (buffers reused; fastest \
         {synth_min_ms:.1}, what A/B comparisons on a shared machine read)",
        args.runs.max(1)
    );
    println!(
        "                            last run: meshes {:.1}, raster + blend {:.1}, inpaint {:.1}",
        stages.mesh_ms, stages.raster_ms, stages.inpaint_ms
    );
    if let Some(a) = avx2_ms {
        println!(
            "  avx2_ms         {a:9.1}   the AVX2 build, its runs interleaved with those above \
             (= {:.3}x synth_ms; the same image)",
            a / synth_ms
        );
    }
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
        args.data.spp.max(1)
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
            "pose": args.data.pose.to_array(),
            "d": args.d,
            "spp": args.data.spp,
            "scene": args.data.scene,
            "rig": file.content_name,
            "threads": rayon::current_num_threads(),
            "avx2": avx2,
            "lanes": lanes.name(),
            "synth_ms": synth_ms,
            "avx2_ms": avx2_ms,
            "synth_min_ms": synth_min_ms,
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

/// `lfvr bench depth`: the estimate's range pass and sweep next to reading the views once.
pub(crate) fn depth(args: &BenchDepth) -> Result<()> {
    use lightfield::depth::{self, DepthOptions};
    let lf = match &args.input {
        Some(p) => read(p)?,
        None => cached_lab(args.grid, args.size)?,
    };
    let (w, h) = (lf.width(), lf.height());
    let runs = args.runs.max(1);
    eprintln!("benchmarking on {} threads", rayon::current_num_threads());
    let bytes = view_bytes(&lf);
    black_box(stream(bytes));
    let stream_ms = min_ms(10, || {
        black_box(stream(black_box(bytes)));
    });
    let defaults = DepthOptions::default();
    let mut range = [0.0f32; 2];
    let range_ms = median_ms(runs, || {
        range = depth::estimate_range(&lf, &defaults).expect("the range pass runs");
    });
    let given = DepthOptions {
        range: Some(range),
        ..defaults.clone()
    };
    let mut estimate = None;
    let sweep_ms = median_ms(runs, || {
        estimate = Some(depth::estimate_disparity(&lf, &given, None).expect("the sweep runs"));
    });
    let estimate = estimate.context("no run")?;
    let total_ms = range_ms + sweep_ms;
    let name = args.input.as_ref().map_or_else(
        || "the generated lab panorama".to_string(),
        |p| p.display().to_string(),
    );
    println!(
        "depth benchmark: {} ({}x{} views of {w}x{h}, {} used), {} candidates over {:.3} .. {:.3}, medians of {runs} runs",
        name,
        lf.grid().u,
        lf.grid().v,
        estimate.views.used,
        given.steps,
        range[0],
        range[1]
    );
    println!(
        "  stream_ms  {stream_ms:10.2}   read every byte of the views once, {} (baseline)",
        load_width()
    );
    println!(
        "  range_ms   {range_ms:10.2}   the range pass on a copy at most {} px wide ({:.1}x stream)",
        depth::RANGE_PASS_WIDTH,
        range_ms / stream_ms
    );
    println!(
        "  sweep_ms   {sweep_ms:10.2}   the sweep, aggregation and winner-take-all ({:.1}x stream)",
        sweep_ms / stream_ms
    );
    println!(
        "  total_ms   {total_ms:10.2}   the whole estimate ({:.1}x stream)",
        total_ms / stream_ms
    );
    let metrics = depth::exact_disparity(&lf)
        .map(|truth| -> Result<_> {
            let (all, confident) = depth::errors_all_and_confident(
                &estimate.disparity.values,
                &estimate.confidence,
                &truth,
            )?;
            println!(
                "  against the exact disparity: BadPix0.07 {:.2} % of all pixels, {:.2} % of the confident half; MSEx100 {:.3} / {:.3}",
                all.badpix_007, confident.badpix_007, all.mse_x100, confident.mse_x100
            );
            Ok(serde_json::json!({ "all": all, "confident": confident }))
        })
        .transpose()?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "input": name,
                "grid": [lf.grid().u, lf.grid().v],
                "size": [w, h],
                "threads": rayon::current_num_threads(),
                "steps": given.steps,
                "range": range,
                "stream_ms": stream_ms,
                "stream_loads": load_width(),
                "range_ms": range_ms,
                "sweep_ms": sweep_ms,
                "total_ms": total_ms,
                "total_over_stream": total_ms / stream_ms,
                "metrics": metrics,
            })
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wide_fold_reads_every_byte_as_the_word_fold() {
        if lightfield::simd::Avx2::detect().is_none() {
            eprintln!("no AVX2 on this CPU: the 256-bit fold is not exercised");
        }
        let bytes: Vec<u8> = (0..(9u32 << 20) + 5)
            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        for n in [0, 1, 7, 8, 9, 127, 128, 129, 1000, 4097] {
            assert_eq!(
                fold_bytes(&bytes[..n]),
                fold_words(&bytes[..n]),
                "{n} bytes"
            );
        }
        // Any flipped byte changes the fold, wherever it is.
        let whole = stream(&bytes);
        assert_eq!(whole, fold_words(&bytes));
        for at in [0, 127, 128, 3 << 20, 4 << 20, bytes.len() - 1] {
            let mut b = bytes.clone();
            b[at] ^= 0x10;
            assert_ne!(stream(&b), whole, "byte {at}");
        }
    }
}
