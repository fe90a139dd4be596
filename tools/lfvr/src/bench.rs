//! `lfvr bench refocus`: every refocus path timed next to the memory-bandwidth limit.
//!
//! Figures are medians of several runs on a generated lab light field (cached on disk). The
//! baseline `stream_ms` is the time to read every byte of the views once with the same threads
//! and 256-bit loads, the fastest of at least ten runs: the least any full refocus can take.
//! Report ratios against it, since absolute times on a shared machine drift.

use crate::cli::{BenchRefocus, GenProjection, LightFieldSpec};
use crate::commands::cached_light_field;
use anyhow::Result;
use glam::DQuat;
use lightfield::gaze::{Equirect, FieldOfView, viewport_rects};
use lightfield::refocus::{
    self, CacheOutcome, EngineSettings, RefocusEngine, RefocusRequest, cache::SlopeRange,
    cache::slope_map,
};
use lightfield::{LightField, RgbImage, ViewData};
use rayon::prelude::*;
use std::hint::black_box;
use std::time::Instant;

/// Median wall time of `runs` calls of `f`, in milliseconds.
fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..runs.max(1))
            .map(|_| {
                let s = Instant::now();
                f();
                s.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

/// The median of the samples (NaN when there are none).
pub(crate) fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    let n = t.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        t[n / 2]
    } else {
        (t[n / 2 - 1] + t[n / 2]) / 2.0
    }
}

/// Fastest wall time of `runs` calls of `f`, in milliseconds: for a floor, the least the
/// machine needed is the figure (the other runs lost time to the shared machine's neighbours).
fn min_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    (0..runs.max(1))
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
}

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
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is present on this CPU (checked just above).
        return unsafe { fold_avx2(bytes) };
    }
    fold_words(bytes)
}

/// The loads [`fold_bytes`] uses on this CPU, as the report names them.
fn load_width() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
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

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// The generated lab panorama of the benchmarks and experiments: `grid` views of `size`, the
/// 4 mm baseline of 3840-pixel views scaled with the width (the same parallax in degrees).
pub(crate) fn lab_spec(grid: (usize, usize), size: (usize, usize)) -> LightFieldSpec {
    LightFieldSpec {
        scene: "lab".into(),
        grid,
        size,
        baseline_mm: 4.0 * 3840.0 / size.0 as f64,
        projection: GenProjection::Equirect,
        fov_deg: 60.0,
        spp: 1,
    }
}

/// Runs the benchmark and prints the table (and the JSON line).
pub fn refocus(args: &BenchRefocus) -> Result<()> {
    let lf = cached_light_field(&lab_spec(args.grid, args.size))?;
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
    let full_rect = [lightfield::gaze::PixelRect::full(w, h)];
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
    let settings = EngineSettings {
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
        .slices()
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
    let mut seed = 0x5eedu64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut proposed, mut hits) = (Vec::new(), 0usize);
    for _ in 0..50 {
        let (x, y) = (rnd() * w as f64, rnd() * h as f64);
        let head = crate::commands::head_towards(&lf, x, y);
        if let Ok(r) = engine.request(&RefocusRequest::at_pixel(x, y, head)) {
            proposed.push(r.timings.total.as_secs_f64() * 1e3);
            hits += matches!(r.outcome, CacheOutcome::Hit { .. }) as usize;
        }
    }
    let proposed_ms = mean(&proposed);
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
        engine.cache().slices().len()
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
            "cache_slices": engine.cache().slices().len(),
            "max_abs_err": max_abs_err,
            "error_bound": error_bound,
        });
        println!("{j}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wide_fold_reads_every_byte_as_the_word_fold() {
        #[cfg(target_arch = "x86_64")]
        if !std::arch::is_x86_feature_detected!("avx2") {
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
