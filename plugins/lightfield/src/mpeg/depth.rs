//! Depth-map sample coding of RVS and TMIV: normalised inverse depth.
//!
//! A depth sample `level` of `b` bits has `v = level / (2^b - 1)` and
//! `1 / z = 1 / far + v (1 / near - 1 / far)`: `v = 1` is `near`, `v = 0` is `far`. With an
//! infinite far plane (TMIV's `"inf"`, or any `far >= 1000` as RVS treats it) this is
//! `z = near / v`. Level `0` marks an invalid sample unless `HasInvalidDepth` is false.

/// Far depths of at least this many metres mean an infinite far plane (RVS's rule; TMIV writes
/// `"inf"`, read as `f64::INFINITY`). Camera files we write give an infinite far plane as this
/// number, which RVS and TMIV both read.
pub const FAR_INFINITY_M: f64 = 1000.0;

/// Whether a far depth (metres) means infinity: `far >= 1000` (including `f64::INFINITY`).
#[inline]
pub fn is_infinite_far(far_m: f64) -> bool {
    far_m >= FAR_INFINITY_M
}

/// The largest level of `bits`-bit samples, `2^bits - 1`; `None` unless `1 <= bits <= 32`.
#[inline]
fn max_level(bits: u32) -> Option<u64> {
    (1..=32).contains(&bits).then(|| (1u64 << bits) - 1)
}

/// The depth in metres of depth-map sample `level` (`bits` bits per sample), for the depth range
/// `near..far` metres (`far` may be infinite, see [`is_infinite_far`]).
///
/// `None` when the sample is invalid (`level == 0` with `has_invalid_depth`), when `level`
/// exceeds `2^bits - 1`, or when `bits` is not in `1..=32`. Level `0` of a file without invalid
/// depth is `far` (infinity for an infinite far plane).
pub fn depth_from_level(
    level: u32,
    bits: u32,
    near_m: f64,
    far_m: f64,
    has_invalid_depth: bool,
) -> Option<f64> {
    let max = max_level(bits)?;
    if u64::from(level) > max || (level == 0 && has_invalid_depth) {
        return None;
    }
    let v = f64::from(level) / max as f64;
    Some(if is_infinite_far(far_m) {
        near_m / v
    } else {
        1.0 / (1.0 / far_m + v * (1.0 / near_m - 1.0 / far_m))
    })
}

/// The depth-map sample (`bits` bits) of a depth in metres: the inverse of [`depth_from_level`],
/// rounded to the nearest level and clamped to the valid levels (`1..=2^bits - 1` with
/// `has_invalid_depth`, else `0..=2^bits - 1`), so depths nearer than `near` give the largest
/// level and depths beyond `far` (or infinite) the smallest valid one.
///
/// `None` when `depth_m` is NaN or not positive, or `bits` is not in `1..=32`.
pub fn level_from_depth(
    depth_m: f64,
    bits: u32,
    near_m: f64,
    far_m: f64,
    has_invalid_depth: bool,
) -> Option<u32> {
    let max = max_level(bits)?;
    if depth_m.is_nan() || depth_m <= 0.0 {
        return None;
    }
    let v = if is_infinite_far(far_m) {
        near_m / depth_m
    } else {
        (1.0 / depth_m - 1.0 / far_m) / (1.0 / near_m - 1.0 / far_m)
    };
    let lo = if has_invalid_depth { 1.0 } else { 0.0 };
    let level = (v * max as f64).round().clamp(lo, max as f64);
    Some(level as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn end_points_and_formula() {
        // v = 1 is near, the smallest level is nearly far.
        assert_eq!(depth_from_level(1023, 10, 0.5, 25.0, true), Some(0.5));
        let z = depth_from_level(0, 10, 0.5, 25.0, false).unwrap();
        assert!((z - 25.0).abs() < 1e-12);
        // Midway: 1/z = 1/far + v (1/near - 1/far).
        let z = depth_from_level(512, 10, 0.5, 25.0, true).unwrap();
        let v = 512.0 / 1023.0;
        assert!((1.0 / z - (1.0 / 25.0 + v * (2.0 - 1.0 / 25.0))).abs() < 1e-12);
        // 16 bits.
        let z = depth_from_level(40000, 16, 0.8, 7.0, false).unwrap();
        let v = 40000.0 / 65535.0;
        assert!((1.0 / z - (1.0 / 7.0 + v * (1.25 - 1.0 / 7.0))).abs() < 1e-12);
    }

    #[test]
    fn invalid_levels() {
        assert_eq!(depth_from_level(0, 10, 0.5, 25.0, true), None);
        assert!(depth_from_level(0, 16, 0.5, 25.0, false).is_some());
        assert_eq!(depth_from_level(1024, 10, 0.5, 25.0, false), None);
        assert_eq!(depth_from_level(5, 0, 0.5, 25.0, false), None);
        assert_eq!(depth_from_level(5, 33, 0.5, 25.0, false), None);
        // Encoding never produces the invalid level, and rejects non-depths.
        assert_eq!(level_from_depth(1e9, 10, 0.5, 25.0, true), Some(1));
        assert_eq!(level_from_depth(1e9, 10, 0.5, 25.0, false), Some(0));
        assert_eq!(
            level_from_depth(f64::INFINITY, 16, 0.5, 25.0, true),
            Some(1)
        );
        assert_eq!(level_from_depth(0.1, 10, 0.5, 25.0, true), Some(1023));
        assert_eq!(level_from_depth(0.0, 10, 0.5, 25.0, true), None);
        assert_eq!(level_from_depth(f64::NAN, 10, 0.5, 25.0, true), None);
        assert_eq!(level_from_depth(-1.0, 10, 0.5, 25.0, true), None);
    }

    #[test]
    fn infinite_far() {
        assert!(is_infinite_far(f64::INFINITY) && is_infinite_far(1000.0));
        assert!(!is_infinite_far(999.0) && !is_infinite_far(25.0) && !is_infinite_far(f64::NAN));
        for far in [f64::INFINITY, 1000.0] {
            // z = near / v.
            let z = depth_from_level(100, 10, 0.8, far, true).unwrap();
            assert!((z - 0.8 / (100.0 / 1023.0)).abs() < 1e-12, "{far}: {z}");
            assert_eq!(depth_from_level(65535, 16, 0.8, far, true), Some(0.8));
            assert_eq!(
                depth_from_level(0, 16, 0.8, far, false),
                Some(f64::INFINITY)
            );
            assert_eq!(
                level_from_depth(f64::INFINITY, 16, 0.8, far, false),
                Some(0)
            );
        }
    }

    #[test]
    fn round_trips() {
        for (bits, near, far, inv) in [
            (10, 0.5, 25.0, true),
            (10, 0.8, 1000.0, true),
            (10, 2.24, 7.17, false),
            (16, 0.8, f64::INFINITY, false),
            (16, 1.808811, 5.402476, false),
            (8, 1.0, 10.0, true),
        ] {
            let max = (1u32 << bits) - 1;
            let lo = u32::from(inv);
            for level in lo..=max {
                let z = depth_from_level(level, bits, near, far, inv).unwrap();
                assert_eq!(level_from_depth(z, bits, near, far, inv), Some(level));
            }
            // Depth -> level -> depth is within half a level.
            for i in 0..100 {
                let z = near * (1.0 + i as f64 * 0.05);
                let fin = if is_infinite_far(far) { f64::MAX } else { far };
                if z >= fin {
                    break;
                }
                let l = level_from_depth(z, bits, near, far, inv).unwrap();
                let z2 = depth_from_level(l, bits, near, far, inv).unwrap();
                let step = if is_infinite_far(far) {
                    1.0 / (near * max as f64)
                } else {
                    (1.0 / near - 1.0 / far) / max as f64
                };
                assert!((1.0 / z - 1.0 / z2).abs() <= step / 2.0 + 1e-12, "{z} {z2}");
            }
        }
    }
}
