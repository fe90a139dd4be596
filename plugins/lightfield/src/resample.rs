//! Integer down-scaling of a light field, for displays and GPUs whose limits a capture exceeds.
//!
//! Each view is box-filtered over `f x f` pixel blocks (partial blocks at the right and bottom
//! edges are dropped, so the result is `floor(W / f) x floor(H / f)`). Disparities are in pixels,
//! so they shrink by `f` too: the calibration and the projection's intrinsics are rescaled so
//! that a depth still maps to the slope that focuses it in the smaller views. The depth map is
//! not averaged (averaging across an occlusion edge invents a depth that is in neither object):
//! each block takes its centre pixel's value.

use crate::error::{LfError, Result};
use crate::lightfield::{Calibration, DepthKind, DepthMap, LightField, Projection, ViewData};

/// The light field `lf` shrunk by the integer factor `factor` (1 returns a copy).
pub fn downscale(lf: &LightField, factor: usize) -> Result<LightField> {
    if factor == 0 {
        return Err(LfError::Invalid(
            "down-scaling factor must be at least 1".into(),
        ));
    }
    let (w, h) = (lf.width() / factor, lf.height() / factor);
    if w == 0 || h == 0 {
        return Err(LfError::Invalid(format!(
            "down-scaling {}x{} views by {factor} leaves no pixel",
            lf.width(),
            lf.height()
        )));
    }
    if factor == 1 {
        return Ok(lf.clone());
    }
    let grid = lf.grid();
    let src_w = lf.width();
    let n_src = lf.samples_per_view();
    let n_dst = w * h * 3;
    let inv = 1.0 / (factor * factor) as f32;
    // One block average, reading samples through `get` (u8 or f32 storage).
    let block = |get: &dyn Fn(usize) -> f32, layer: usize, x: usize, y: usize, c: usize| -> f32 {
        let mut acc = 0.0f32;
        for dy in 0..factor {
            let row = layer * n_src + ((y * factor + dy) * src_w + x * factor) * 3 + c;
            for dx in 0..factor {
                acc += get(row + dx * 3);
            }
        }
        acc * inv
    };
    let views = match lf.views() {
        ViewData::U8(s) => {
            let s = s.as_slice();
            let get = |i: usize| s[i] as f32;
            let mut out = Vec::with_capacity(grid.len() * n_dst);
            for layer in 0..grid.len() {
                for y in 0..h {
                    for x in 0..w {
                        for c in 0..3 {
                            out.push(block(&get, layer, x, y, c).round().clamp(0.0, 255.0) as u8);
                        }
                    }
                }
            }
            ViewData::U8(out.into())
        }
        ViewData::F32(s) => {
            let s = s.as_slice();
            let get = |i: usize| s[i];
            let mut out = Vec::with_capacity(grid.len() * n_dst);
            for layer in 0..grid.len() {
                for y in 0..h {
                    for x in 0..w {
                        for c in 0..3 {
                            out.push(block(&get, layer, x, y, c));
                        }
                    }
                }
            }
            ViewData::F32(out.into())
        }
    };
    let f = factor as f64;
    let projection = match *lf.projection() {
        Projection::Perspective {
            focal_px,
            principal_px,
        } => Projection::Perspective {
            focal_px: [focal_px[0] / f, focal_px[1] / f],
            principal_px: [principal_px[0] / f, principal_px[1] / f],
        },
        ref other => other.clone(),
    };
    // Disparity-valued depth shrinks with the pixels; distances stay, and the calibration that
    // turns them into disparities shrinks instead. Eq. 2.3's slope cannot be rescaled, so such a
    // field keeps its depth as per-step disparities of the smaller views.
    let (calibration, depth_kind) = match *lf.calibration() {
        Calibration::InverseDepth {
            scale_px_m,
            offset_px,
        } => (
            Calibration::InverseDepth {
                scale_px_m: scale_px_m / f,
                offset_px: offset_px / f,
            },
            None,
        ),
        Calibration::Uncalibrated => (Calibration::Uncalibrated, None),
        Calibration::EpipolarSlope { .. } => {
            (Calibration::Uncalibrated, Some(DepthKind::Disparity))
        }
    };
    let depth = match lf.depth() {
        None => None,
        Some(d) => {
            let c = factor / 2;
            let mut values = Vec::with_capacity(w * h);
            for y in 0..h {
                for x in 0..w {
                    let v = d.get(x * factor + c, y * factor + c);
                    values.push(match (d.kind, depth_kind) {
                        (DepthKind::Disparity, _) => v / factor as f32,
                        (DepthKind::Distance, Some(DepthKind::Disparity)) => {
                            if d.is_valid(v) {
                                lf.slope_for_depth_value(v as f64, DepthKind::Distance)
                                    .map(|s| (grid.disparity_for_slope(s) / f) as f32)
                                    .unwrap_or(f32::NAN)
                            } else {
                                f32::NAN
                            }
                        }
                        (DepthKind::Distance, _) => v,
                    });
                }
            }
            let kind = match (d.kind, depth_kind) {
                (DepthKind::Distance, Some(k)) => k,
                (k, _) => k,
            };
            Some(DepthMap::new(w, h, values, kind)?)
        }
    };
    LightField::new(grid, w, h, projection, calibration, views, depth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AngularGrid;

    fn field(calibration: Calibration, kind: DepthKind) -> LightField {
        let grid = AngularGrid::new(3, 3);
        let (w, h) = (12, 8);
        let mut lf = LightField::from_u8_views(
            grid,
            w,
            h,
            Projection::full_equirect(),
            calibration,
            |u, v| {
                (0..w * h * 3)
                    .map(|i| ((i * 7 + u * 31 + v * 57) % 251) as u8)
                    .collect()
            },
        )
        .unwrap();
        let values = (0..w * h).map(|i| 1.0 + (i % 5) as f32).collect();
        lf.set_depth(Some(DepthMap::new(w, h, values, kind).unwrap()))
            .unwrap();
        lf
    }

    #[test]
    fn blocks_are_averaged() {
        let lf = field(Calibration::Uncalibrated, DepthKind::Disparity);
        let small = downscale(&lf, 2).unwrap();
        assert_eq!((small.width(), small.height()), (6, 4));
        let (big, sm) = (lf.view_image(1, 2), small.view_image(1, 2));
        for (x, y, c) in [(0, 0, 0), (5, 3, 2), (2, 1, 1)] {
            let mean = [(0, 0), (1, 0), (0, 1), (1, 1)]
                .iter()
                .map(|&(dx, dy)| big.data[((2 * y + dy) * 12 + 2 * x + dx) * 3 + c])
                .sum::<f32>()
                / 4.0;
            assert!((sm.data[(y * 6 + x) * 3 + c] - mean).abs() <= 0.5 / 255.0 + 1e-6);
        }
    }

    #[test]
    fn depth_keeps_its_slope_per_pixel_of_the_smaller_views() {
        for (cal, kind) in [
            (
                Calibration::InverseDepth {
                    scale_px_m: -6.0,
                    offset_px: 0.5,
                },
                DepthKind::Distance,
            ),
            (Calibration::Uncalibrated, DepthKind::Disparity),
            (
                Calibration::EpipolarSlope { focal_length: 0.5 },
                DepthKind::Distance,
            ),
        ] {
            let lf = field(cal, kind);
            let small = downscale(&lf, 2).unwrap();
            let d0 = lf.depth().unwrap();
            let d1 = small.depth().unwrap();
            for (x, y) in [(0, 0), (3, 2), (5, 3)] {
                let s0 = lf
                    .slope_for_depth_value(d0.get(2 * x + 1, 2 * y + 1) as f64, d0.kind)
                    .unwrap();
                let s1 = small
                    .slope_for_depth_value(d1.get(x, y) as f64, d1.kind)
                    .unwrap();
                assert!((s1 - s0 / 2.0).abs() < 1e-5, "{s0} -> {s1}");
            }
        }
    }

    #[test]
    fn bad_factors_are_errors() {
        let lf = field(Calibration::Uncalibrated, DepthKind::Disparity);
        assert!(downscale(&lf, 0).is_err());
        assert!(downscale(&lf, 13).is_err());
        assert_eq!(downscale(&lf, 1).unwrap().width(), 12);
    }
}
