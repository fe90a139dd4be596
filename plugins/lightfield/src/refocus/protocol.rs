//! The thesis's random-gaze protocol (3.3.2): panorama pixels drawn uniformly at random, the
//! head turned towards each, one refocus request per pixel. The benchmarks, the demo and the
//! reproduction of Table 3.1 and Figs. 3.5-3.7 all draw their requests here.

use super::RefocusRequest;
use crate::lightfield::LightField;
use crate::panorama::Display;
use crate::stats::seeded_rng;
use glam::{DQuat, DVec2};
use rand::RngExt;

/// Gaze samples per run in the thesis's evaluation.
pub const THESIS_SAMPLES_PER_RUN: usize = 50;

/// The head orientation that looks at continuous pixel `(x, y)` of `lf`: yaw and pitch towards
/// it, no roll ([`Display::head_towards`]).
pub fn head_towards(lf: &LightField, x: f64, y: f64) -> DQuat {
    Display::of(lf).head_towards(DVec2::new(x, y))
}

/// The request that looks at pixel `(x, y)` (its centre) of `lf`, the head turned towards it.
pub fn look_at_pixel(lf: &LightField, x: usize, y: usize) -> RefocusRequest {
    let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
    RefocusRequest::at_pixel(px, py, head_towards(lf, px, py))
}

/// `count` pixels of a `width x height` panorama, each drawn uniformly, from `seed` (the same
/// pixels for the same seed on every machine).
pub fn random_pixels(
    seed: u64,
    count: usize,
    (width, height): (usize, usize),
) -> Vec<(usize, usize)> {
    let mut rng = seeded_rng(seed);
    (0..count)
        .map(|_| {
            (
                rng.random_range(0..width.max(1)),
                rng.random_range(0..height.max(1)),
            )
        })
        .collect()
}

/// `count` pixels of `lf` drawn as [`random_pixels`] draws them, skipping those where its depth
/// map is invalid (a real capture's black vignette corners, where no depth can be looked up):
/// for a field whose depth is valid everywhere (every render) exactly [`random_pixels`]. A
/// field without any valid depth gets [`random_pixels`].
pub fn random_depth_pixels(lf: &LightField, seed: u64, count: usize) -> Vec<(usize, usize)> {
    let (w, h) = (lf.width(), lf.height());
    let Some(depth) = lf
        .depth()
        .filter(|d| d.values.iter().any(|&v| d.is_valid(v)))
    else {
        return random_pixels(seed, count, (w, h));
    };
    let mut rng = seeded_rng(seed);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let (x, y) = (rng.random_range(0..w.max(1)), rng.random_range(0..h.max(1)));
        if depth.is_valid(depth.get(x, y)) {
            out.push((x, y));
        }
    }
    out
}

/// The protocol's requests: `count` random pixels of `lf` from `seed` with a valid depth
/// ([`random_depth_pixels`]), each looked at with [`look_at_pixel`].
pub fn random_gaze(lf: &LightField, seed: u64, count: usize) -> Vec<RefocusRequest> {
    random_depth_pixels(lf, seed, count)
        .into_iter()
        .map(|(x, y)| look_at_pixel(lf, x, y))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AngularGrid;
    use crate::panorama::{Equirect, gaze_to_world};
    use crate::render::{LightFieldCamera, RenderOptions, Scene, render_light_field};
    use glam::DVec3;

    #[test]
    fn requests_look_at_their_pixels() {
        let (w, h) = (64, 32);
        let camera = LightFieldCamera::lab_panorama(AngularGrid::new(2, 2), w, h);
        assert!((camera.baseline_m - 0.004 * 60.0).abs() < 1e-12);
        let lf = render_light_field(&Scene::lab(), &camera, &RenderOptions::default()).unwrap();
        let px = random_pixels(9, 200, (w, h));
        assert_eq!(px, random_pixels(9, 200, (w, h)));
        assert_ne!(px, random_pixels(10, 200, (w, h)));
        assert!(px.iter().all(|&(x, y)| x < w && y < h));
        // Uniform: every quarter of the panorama gets some of the 200.
        for q in 0..4 {
            assert!(px.iter().any(|&(x, _)| x * 4 / w == q));
        }
        let erp = Equirect::full(w, h);
        for (r, &(x, y)) in random_gaze(&lf, 9, 200).iter().zip(&px) {
            // The head looks straight at the pixel's centre.
            let ahead = gaze_to_world(r.head, DVec3::NEG_Z);
            let seen = erp.direction_to_pixel(ahead).unwrap();
            let want = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            let dx = (seen.x - want.x).abs();
            assert!(dx.min(w as f64 - dx) < 1e-6 && (seen.y - want.y).abs() < 1e-6);
        }
        // Depth valid everywhere: the same pixels.
        assert_eq!(random_depth_pixels(&lf, 9, 200), px);
    }

    #[test]
    fn pixels_without_depth_are_not_looked_at() {
        // The left half's depth is invalid (a vignette): every pixel drawn is in the right
        // half, and they are the pixels of the plain stream that are.
        let mut lf = crate::test_support::two_depth_field(AngularGrid::new(2, 2), 16, 8, 0.5, 0.5);
        let mut depth = lf.depth().unwrap().clone();
        for (i, v) in depth.values.iter_mut().enumerate() {
            if i % 16 < 8 {
                *v = f32::NAN;
            }
        }
        lf.set_depth(Some(depth)).unwrap();
        let px = random_depth_pixels(&lf, 3, 50);
        assert_eq!(px.len(), 50);
        assert!(px.iter().all(|&(x, _)| x >= 8));
        let plain: Vec<_> = random_pixels(3, 400, (16, 8))
            .into_iter()
            .filter(|&(x, _)| x >= 8)
            .take(50)
            .collect();
        assert_eq!(px, plain);
    }
}
