//! Tests of the fast path's parts against their definitions.

use super::*;
use crate::stats::seeded_rng;
use rand::RngExt;

#[test]
fn the_blend_is_in_f32_only_where_its_weights_fit() {
    // Museum-like depths: f32, and the extreme weights (best quality nearest, worst
    // farthest) stay within 2^-100 ..= 2^100.
    let Blend::F32 { n, k } = Blend::of(BlendWeight::Whole(5), [0.5, 50.0]) else {
        panic!("museum depths blend in f64")
    };
    let weight = |q: f32, z: f32| pow_whole(q * k / z, 1.0, n);
    let (hi, lo) = (weight(1e4, 0.5), weight(1.0, 50.0));
    assert!(
        hi <= 2f32.powi(100) && lo >= 2f32.powi(-100),
        "{lo:e} {hi:e}"
    );
    // Their ratio is the f64 weights' ratio.
    let (hi64, lo64) = (
        BlendWeight::Whole(5).at(1e4, 0.5),
        BlendWeight::Whole(5).at(1.0, 50.0),
    );
    let ratio = (hi as f64 / lo as f64) / (hi64 / lo64);
    assert!((ratio - 1.0).abs() < 1e-5, "{ratio}");
    // A depth range of 1e12, a real exponent, a large exponent, no vertices: f64.
    for (w, z) in [
        (BlendWeight::Whole(5), [1e-6, 1e6]),
        (BlendWeight::Real(2.5), [0.5, 50.0]),
        (BlendWeight::Whole(40), [0.5, 50.0]),
        (BlendWeight::Whole(5), [f32::INFINITY, f32::NEG_INFINITY]),
        (BlendWeight::Whole(5), [0.0, 50.0]),
    ] {
        assert!(matches!(Blend::of(w, z), Blend::F64(_)), "{w:?} {z:?}");
    }
}

/// A mesh of `w x h` vertices at random target positions: mostly a grid about as fine as a
/// 2048-pixel target, with missing vertices, far-flung ones (triangles over 128 pixels,
/// whose `i32` areas are not exact) and, on a 360-degree reference, a last column across
/// the target's seam.
fn random_mesh(seed: u64, (w, h): (usize, usize), full_360: bool) -> Mesh {
    let mut rng = seeded_rng(seed);
    let (mut x, mut y) = (vec![0i32; w * h], vec![0i32; w * h]);
    for r in 0..h {
        for c in 0..w {
            let i = r * w + c;
            x[i] = (c as i32 * 256 + 100 + rng.random_range(-200..200)).rem_euclid(2048 * 256);
            y[i] = r as i32 * 256 + 300 + rng.random_range(-200..200);
            match rng.random_range(0..40) {
                0 => x[i] = INVALID,
                1 => x[i] = rng.random_range(0..2048 * 256),
                2 => y[i] = rng.random_range(-512..2048 * 256),
                _ => {}
            }
        }
        if full_360 {
            // The last vertex wraps to the target's other side.
            x[r * w + w - 1] = 2048 * 256 - 60 + rng.random_range(0..40);
            x[r * w] = rng.random_range(0..40);
        }
    }
    let quads_x = if full_360 { w } else { w - 1 };
    Mesh {
        w,
        quads_x,
        z: vec![1.0; w * h],
        x,
        y,
        h,
        segments_per_row: quads_x.div_ceil(SEGMENT),
        ..Mesh::default()
    }
}

#[test]
fn the_sampled_edges_in_lanes_are_the_triangles_longest_edges() {
    let cos: Vec<f32> = (0..2048 * COS_STEPS as usize)
        .map(|i| (i as f32 / 3000.0).cos().abs())
        .collect();
    let metrics = [EdgeMetric { cos }, EdgeMetric { cos: Vec::new() }];
    for (seed, (w, full_360)) in [
        (150, false),
        (150, true),
        (64, true),
        (65, false),
        (3, false),
    ]
    .into_iter()
    .enumerate()
    {
        let mesh = random_mesh(seed as u64, (w, 6), full_360);
        let seam = full_360.then_some(2048 * S);
        for metric in &metrics {
            for qy in 0..5 {
                let naive: Vec<f32> = (0..2 * mesh.quads_x)
                    .map(|k| {
                        mesh.triangle(k / 2, qy, k % 2, seam)
                            .map_or(f32::INFINITY, |v| metric.longest(&v))
                    })
                    .collect();
                for cpu in [None, crate::simd::Avx2::detect()] {
                    let mut out = vec![-1.0; 2 * mesh.quads_x];
                    row_edges(cpu, &mesh, metric, (qy, seam), &mut out);
                    for (k, (a, b)) in out.iter().zip(&naive).enumerate() {
                        assert_eq!(
                            a.to_bits(),
                            b.to_bits(),
                            "w {w}, 360 {full_360}, row {qy}, triangle {k}: {a} against {b}"
                        );
                    }
                }
                let drawn = naive.iter().filter(|e| e.is_finite()).count();
                assert!(drawn > mesh.quads_x, "{drawn} triangles drawn");
            }
        }
    }
}

#[test]
fn a_rows_reach_is_the_range_of_its_segments_vertices() {
    for (seed, (w, full_360)) in [(200, false), (128, true), (129, true), (2, false)]
        .into_iter()
        .enumerate()
    {
        let mesh = random_mesh(10 + seed as u64, (w, 2), full_360);
        let (x, y) = (&mesh.x[..w], &mesh.y[..w]);
        for cpu in [None, crate::simd::Avx2::detect()] {
            let mut out = vec![[0; 2]; mesh.segments_per_row];
            row_reach(cpu, (x, y), mesh.quads_x, &mut out);
            for (s, r) in out.iter().enumerate() {
                // The quads' corners: columns s SEGMENT ..= (s + 1) SEGMENT, wrapped.
                let cols = s * SEGMENT..=((s + 1) * SEGMENT).min(mesh.quads_x);
                let ys: Vec<i32> = cols
                    .map(|c| c % w)
                    .filter(|&c| x[c] != INVALID)
                    .map(|c| y[c])
                    .collect();
                let want = [
                    ys.iter().copied().min().unwrap_or(i32::MAX),
                    ys.iter().copied().max().unwrap_or(i32::MIN),
                ];
                assert_eq!(*r, want, "w {w}, 360 {full_360}, segment {s}");
            }
        }
    }
}

#[test]
fn lanes_pack_into_their_bits() {
    let mut rng = seeded_rng(7);
    for _ in 0..200 {
        let lanes: [bool; SEGMENT] = std::array::from_fn(|_| rng.random());
        let naive = (0..SEGMENT).fold(0u64, |a, k| a | u64::from(lanes[k]) << k);
        assert_eq!(bits(&lanes), naive);
    }
    assert_eq!(bits(&[true; SEGMENT]), u64::MAX);
    assert_eq!(bits(&[false; SEGMENT]), 0);
}
