//! The two angles of camera-space points for equirectangular targets: a branch-free `atan2`
//! that vectorizes, and an explicit AVX2 + FMA kernel behind a CPU capability token.

/// `atan2(y, x)` to within about 1e-5 rad (0.01 pixel on a 2048-pixel 180-degree image):
/// a minimax polynomial for `atan` on `[0, 1]` and octant folding, without branches so that
/// it vectorizes. `f64::atan2` made mask generation several times slower.
#[cfg(test)]
#[inline(always)]
pub(super) fn fast_atan2(y: f32, x: f32) -> f32 {
    let (lo, hi) = fold(y, x);
    unfold(lo / hi, y, x)
}

/// [`fast_atan2`] of two points with one division (`a / b = a d / (b d)`): mask generation
/// needs both angles of every point, and division is the slowest vector operation. `NaN` when
/// either point is the origin (or a product underflows, within 1e-19 of it): such points are
/// the camera centre or on its vertical axis, and miss.
#[inline(always)]
pub(super) fn fast_atan2_pair(y1: f32, x1: f32, y2: f32, x2: f32) -> (f32, f32) {
    let ((lo1, hi1), (lo2, hi2)) = (fold(y1, x1), fold(y2, x2));
    let inv = 1.0 / (hi1 * hi2);
    (
        unfold(lo1 * hi2 * inv, y1, x1),
        unfold(lo2 * hi1 * inv, y2, x2),
    )
}

/// The smaller and larger of `|x|`, `|y|`.
#[inline(always)]
pub(super) fn fold(y: f32, x: f32) -> (f32, f32) {
    let (ax, ay) = (x.abs(), y.abs());
    if ax < ay { (ax, ay) } else { (ay, ax) }
}

/// `atan2(y, x)` from `a = min(|x|, |y|) / max(|x|, |y|)`.
#[inline(always)]
pub(super) fn unfold(a: f32, y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let s = a * a;
    // Abramowitz & Stegun 4.4.49: |error| <= 1e-5 rad on [0, 1].
    let mut r =
        a * (0.999_866 + s * (-0.330_299_5 + s * (0.180_141 + s * (-0.085_133 + s * 0.020_835_1))));
    r = if y.abs() > x.abs() { FRAC_PI_2 - r } else { r };
    r = if x < 0.0 { PI - r } else { r };
    r.copysign(y)
}

/// The longitude `atan2(y, x)` and latitude `atan2(z, |(x, y)|)` of camera-space points, in
/// place: `x` (as `f32` bits) becomes the longitude, `y` the latitude ([`fast_atan2_pair`];
/// `NaN` for the origin and points on the vertical axis). With AVX2 and FMA, in explicit
/// 8-lane code: reciprocal estimate plus a Newton step for the one division, fused
/// multiply-adds for the polynomials.
#[inline(always)]
pub(super) fn angles(x: &mut [u32], y: &mut [f32], z: &[f32]) {
    let n = x.len().min(y.len()).min(z.len());
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if let Some(cpu) = crate::simd::Avx2Fma::detect() {
        done = angles_fma(cpu, &mut x[..n], &mut y[..n], &z[..n]);
    }
    for i in done..n {
        let (qx, qy, qz) = (f32::from_bits(x[i]), y[i], z[i]);
        let rxy = (qx * qx + qy * qy).sqrt();
        let (phi, theta) = fast_atan2_pair(qy, qx, qz, rxy);
        x[i] = phi.to_bits();
        y[i] = theta;
    }
}

/// [`angles_avx2`], which `_cpu` proves the CPU can run.
#[cfg(target_arch = "x86_64")]
pub(super) fn angles_fma(
    _cpu: crate::simd::Avx2Fma,
    x: &mut [u32],
    y: &mut [f32],
    z: &[f32],
) -> usize {
    // SAFETY: the token exists only where the CPU has AVX2 and FMA.
    unsafe { angles_avx2(x, y, z) }
}

/// [`angles`] of the first multiple of 8 points; returns how many it did.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) fn angles_avx2(x: &mut [u32], y: &mut [f32], z: &[f32]) -> usize {
    use std::arch::x86_64::*;
    use std::f32::consts::{FRAC_PI_2, PI};
    let n = x.len().min(y.len()).min(z.len()) / 8 * 8;
    let abs = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
    let sign = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MIN));
    let (two, zero) = (_mm256_set1_ps(2.0), _mm256_setzero_ps());
    let (half_pi, pi) = (_mm256_set1_ps(FRAC_PI_2), _mm256_set1_ps(PI));
    let c = [
        _mm256_set1_ps(0.020_835_1),
        _mm256_set1_ps(-0.085_133),
        _mm256_set1_ps(0.180_141),
        _mm256_set1_ps(-0.330_299_5),
        _mm256_set1_ps(0.999_866),
    ];
    // Abramowitz & Stegun 4.4.49, as in `unfold`.
    let poly = |a: __m256| {
        let s = _mm256_mul_ps(a, a);
        let mut p = _mm256_fmadd_ps(s, c[0], c[1]);
        p = _mm256_fmadd_ps(s, p, c[2]);
        p = _mm256_fmadd_ps(s, p, c[3]);
        p = _mm256_fmadd_ps(s, p, c[4]);
        _mm256_mul_ps(a, p)
    };
    for i in (0..n).step_by(8) {
        // SAFETY: `i + 8 <= n` and every slice holds at least `n` values.
        unsafe {
            let qx = _mm256_loadu_ps(x.as_ptr().add(i).cast());
            let qy = _mm256_loadu_ps(y.as_ptr().add(i));
            let qz = _mm256_loadu_ps(z.as_ptr().add(i));
            let rxy = _mm256_sqrt_ps(_mm256_fmadd_ps(qx, qx, _mm256_mul_ps(qy, qy)));
            let (ax, ay, az) = (
                _mm256_and_ps(qx, abs),
                _mm256_and_ps(qy, abs),
                _mm256_and_ps(qz, abs),
            );
            let (lo1, hi1) = (_mm256_min_ps(ax, ay), _mm256_max_ps(ax, ay));
            let (lo2, hi2) = (_mm256_min_ps(az, rxy), _mm256_max_ps(az, rxy));
            // 1 / (hi1 hi2): the estimate and one Newton step (relative error ~1e-7).
            let den = _mm256_mul_ps(hi1, hi2);
            let r = _mm256_rcp_ps(den);
            let inv = _mm256_mul_ps(r, _mm256_fnmadd_ps(den, r, two));
            let a1 = _mm256_mul_ps(_mm256_mul_ps(lo1, hi2), inv);
            let a2 = _mm256_mul_ps(_mm256_mul_ps(lo2, hi1), inv);
            let mut phi = poly(a1);
            phi = _mm256_blendv_ps(
                phi,
                _mm256_sub_ps(half_pi, phi),
                _mm256_cmp_ps::<_CMP_GT_OQ>(ay, ax),
            );
            phi = _mm256_blendv_ps(
                phi,
                _mm256_sub_ps(pi, phi),
                _mm256_cmp_ps::<_CMP_LT_OQ>(qx, zero),
            );
            // The angle so far is non-negative: the sign is y's.
            phi = _mm256_or_ps(phi, _mm256_and_ps(qy, sign));
            // |(x, y)| >= 0: the latitude never needs the x < 0 fold.
            let mut theta = poly(a2);
            theta = _mm256_blendv_ps(
                theta,
                _mm256_sub_ps(half_pi, theta),
                _mm256_cmp_ps::<_CMP_GT_OQ>(az, rxy),
            );
            theta = _mm256_or_ps(theta, _mm256_and_ps(qz, sign));
            _mm256_storeu_ps(x.as_mut_ptr().add(i).cast(), phi);
            _mm256_storeu_ps(y.as_mut_ptr().add(i), theta);
        }
    }
    n
}
