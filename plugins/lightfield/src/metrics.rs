//! Image-quality metrics of synthesized views: PSNR (RGB and luma), WS-PSNR for
//! equirectangular images, and SSIM.
//!
//! All take images with samples in 0..1 (peak 1).
//!
//! - [`psnr_rgb`]: `10 log10(1 / MSE)` over every sample of the three channels.
//! - [`psnr_luma`]: the same on BT.709 luma `Y = 0.2126 R + 0.7152 G + 0.0722 B`. 4:2:0 data
//!   halves the chroma resolution, so luma is the fairer figure against an RGB ground truth.
//! - [`ws_psnr`]: WS-PSNR as MPEG uses it for equirectangular images: each row's squared errors
//!   weighted by `cos(latitude)` of the row's centre, `w(y) = cos((y + 0.5 - H/2) pi / H)` for a
//!   180-degree-tall panorama, so the over-sampled rows near the poles count for their area on
//!   the sphere.
//! - [`ssim`]: SSIM of Wang et al. 2004 on luma: an 11-tap Gaussian window (sigma 1.5), K1 0.01,
//!   K2 0.03, dynamic range 1, local statistics with the window's weights (no sample-covariance
//!   correction), averaged over the pixels whose window lies inside the image. This is what
//!   scikit-image's `structural_similarity(..., gaussian_weights=True, sigma=1.5,
//!   use_sample_covariance=False, data_range=1)` computes; a test holds it to values computed
//!   that way.
//!
//! A mask restricts every metric to the pixels it marks (e.g. those a 180-degree source
//! camera can see); the masked variants say how many pixels they used.

use crate::error::{LfError, Result};
use crate::image::RgbImage;

/// BT.709 luma weights of R, G and B.
pub const LUMA_709: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// SSIM's Gaussian window: 11 taps, sigma 1.5 (Wang et al. 2004).
const SSIM_RADIUS: usize = 5;
const SSIM_SIGMA: f64 = 1.5;
const SSIM_K1: f64 = 0.01;
const SSIM_K2: f64 = 0.03;

fn check_same_size(a: &RgbImage, b: &RgbImage, mask: Option<&[bool]>) -> Result<()> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(LfError::Invalid(format!(
            "the images differ in size: {}x{} and {}x{}",
            a.width, a.height, b.width, b.height
        )));
    }
    if let Some(m) = mask
        && m.len() != a.width * a.height
    {
        return Err(LfError::Invalid(format!(
            "the mask has {} pixels, the images {}x{}",
            m.len(),
            a.width,
            a.height
        )));
    }
    Ok(())
}

/// PSNR in dB from a mean squared error (peak 1); `+inf` for identical images.
pub fn psnr_from_mse(mse: f64) -> f64 {
    if mse <= 0.0 {
        f64::INFINITY
    } else {
        10.0 * (1.0 / mse).log10()
    }
}

/// Weighted mean squared error of `err(pixel) -> squared error` with per-row weights, over the
/// masked pixels.
fn weighted_mse(
    w: usize,
    h: usize,
    mask: Option<&[bool]>,
    row_weight: impl Fn(usize) -> f64,
    err: impl Fn(usize) -> f64,
) -> Result<f64> {
    let (mut sum, mut total) = (0f64, 0f64);
    for y in 0..h {
        let rw = row_weight(y);
        for x in 0..w {
            let p = y * w + x;
            if mask.is_some_and(|m| !m[p]) {
                continue;
            }
            sum += rw * err(p);
            total += rw;
        }
    }
    if total <= 0.0 {
        return Err(LfError::Invalid(
            "no pixel to measure: the mask is empty".into(),
        ));
    }
    Ok(sum / total)
}

fn rgb_err(a: &RgbImage, b: &RgbImage) -> impl Fn(usize) -> f64 {
    move |p| {
        (0..3)
            .map(|k| (a.data[3 * p + k] as f64 - b.data[3 * p + k] as f64).powi(2))
            .sum::<f64>()
            / 3.0
    }
}

fn luma_at(img: &RgbImage, p: usize) -> f64 {
    (0..3)
        .map(|k| LUMA_709[k] * img.data[3 * p + k] as f64)
        .sum()
}

/// The BT.709 luma plane of an image.
pub fn luma(img: &RgbImage) -> Vec<f64> {
    (0..img.width * img.height)
        .map(|p| luma_at(img, p))
        .collect()
}

/// PSNR over R, G and B, in dB (over the pixels of `mask`, if given).
pub fn psnr_rgb(a: &RgbImage, b: &RgbImage, mask: Option<&[bool]>) -> Result<f64> {
    check_same_size(a, b, mask)?;
    weighted_mse(a.width, a.height, mask, |_| 1.0, rgb_err(a, b)).map(psnr_from_mse)
}

/// PSNR of BT.709 luma, in dB (over the pixels of `mask`, if given).
pub fn psnr_luma(a: &RgbImage, b: &RgbImage, mask: Option<&[bool]>) -> Result<f64> {
    check_same_size(a, b, mask)?;
    let err = |p| (luma_at(a, p) - luma_at(b, p)).powi(2);
    weighted_mse(a.width, a.height, mask, |_| 1.0, err).map(psnr_from_mse)
}

/// WS-PSNR over R, G and B of two equirectangular images spanning 180 degrees of latitude, in
/// dB: row `y`'s errors weighted by `cos((y + 0.5 - H/2) pi / H)`.
pub fn ws_psnr(a: &RgbImage, b: &RgbImage, mask: Option<&[bool]>) -> Result<f64> {
    check_same_size(a, b, mask)?;
    let h = a.height as f64;
    let row = |y: usize| ((y as f64 + 0.5 - h / 2.0) * std::f64::consts::PI / h).cos();
    weighted_mse(a.width, a.height, mask, row, rgb_err(a, b)).map(psnr_from_mse)
}

/// The normalised 1D Gaussian of SSIM's window.
fn gaussian_taps() -> [f64; 2 * SSIM_RADIUS + 1] {
    let mut t = [0f64; 2 * SSIM_RADIUS + 1];
    for (i, v) in t.iter_mut().enumerate() {
        let x = i as f64 - SSIM_RADIUS as f64;
        *v = (-x * x / (2.0 * SSIM_SIGMA * SSIM_SIGMA)).exp();
    }
    let s: f64 = t.iter().sum();
    t.map(|v| v / s)
}

/// The windowed mean of `plane` at every pixel whose window lies inside the image, as a
/// `(w - 10) x (h - 10)` plane (separable Gaussian).
fn window_mean(plane: &[f64], w: usize, h: usize) -> Vec<f64> {
    let g = gaussian_taps();
    let r = SSIM_RADIUS;
    let (ow, oh) = (w - 2 * r, h - 2 * r);
    let mut rows = vec![0f64; ow * h];
    for y in 0..h {
        for x in 0..ow {
            rows[y * ow + x] = (0..=2 * r).map(|k| g[k] * plane[y * w + x + k]).sum();
        }
    }
    let mut out = vec![0f64; ow * oh];
    for y in 0..oh {
        for x in 0..ow {
            out[y * ow + x] = (0..=2 * r).map(|k| g[k] * rows[(y + k) * ow + x]).sum();
        }
    }
    out
}

/// SSIM of the luma of two images (Wang et al. 2004; see the module docs), over the pixels of
/// `mask` (those whose window lies inside the image), if given. Images need at least 11 x 11
/// pixels.
pub fn ssim(a: &RgbImage, b: &RgbImage, mask: Option<&[bool]>) -> Result<f64> {
    check_same_size(a, b, mask)?;
    let (w, h) = (a.width, a.height);
    let win = 2 * SSIM_RADIUS + 1;
    if w < win || h < win {
        return Err(LfError::Invalid(format!(
            "SSIM needs images of at least {win}x{win} pixels, got {w}x{h}"
        )));
    }
    let (la, lb) = (luma(a), luma(b));
    let prod = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).collect::<Vec<_>>();
    let (mu_a, mu_b) = (window_mean(&la, w, h), window_mean(&lb, w, h));
    let (aa, bb, ab) = (
        window_mean(&prod(&la, &la), w, h),
        window_mean(&prod(&lb, &lb), w, h),
        window_mean(&prod(&la, &lb), w, h),
    );
    let (c1, c2) = (SSIM_K1 * SSIM_K1, SSIM_K2 * SSIM_K2);
    let (ow, r) = (w - 2 * SSIM_RADIUS, SSIM_RADIUS);
    let (mut sum, mut n) = (0f64, 0usize);
    for (i, ((&ma, &mb), ((&saa, &sbb), &sab))) in mu_a
        .iter()
        .zip(&mu_b)
        .zip(aa.iter().zip(&bb).zip(&ab))
        .enumerate()
    {
        let (x, y) = (i % ow + r, i / ow + r);
        if mask.is_some_and(|m| !m[y * w + x]) {
            continue;
        }
        let (va, vb, cov) = (saa - ma * ma, sbb - mb * mb, sab - ma * mb);
        sum +=
            ((2.0 * ma * mb + c1) * (2.0 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
        n += 1;
    }
    if n == 0 {
        return Err(LfError::Invalid(
            "no pixel to measure: the mask is empty".into(),
        ));
    }
    Ok(sum / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixtures of `plugins/lightfield/tests/fixtures/ssim_fixtures.py` (the same formula).
    fn fixture(w: usize, h: usize, shift: f64, noise: f64) -> RgbImage {
        let mut img = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f64 + shift, y as f64);
                let base = 0.5 + 0.3 * (0.37 * xf).sin() * (0.23 * yf).cos();
                let n = noise * (((x * 7 + y * 13) % 11) as f64 / 10.0 - 0.5);
                let v = (base + n).clamp(0.0, 1.0);
                img.set_pixel(x, y, [v as f32, (0.8 * v) as f32, (1.0 - v) as f32]);
            }
        }
        img
    }

    #[test]
    fn identical_images() {
        let a = fixture(32, 24, 0.0, 0.0);
        assert_eq!(psnr_rgb(&a, &a, None).unwrap(), f64::INFINITY);
        assert_eq!(ws_psnr(&a, &a, None).unwrap(), f64::INFINITY);
        assert!((ssim(&a, &a, None).unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn psnr_of_a_known_noise_level() {
        // +-0.05 on every sample: MSE 0.0025, PSNR 26.0206 dB; WS-PSNR the same (uniform error).
        let a = RgbImage::from_data(16, 8, vec![0.5; 16 * 8 * 3]).unwrap();
        let mut b = a.clone();
        for (i, v) in b.data.iter_mut().enumerate() {
            *v += if i % 2 == 0 { 0.05 } else { -0.05 };
        }
        let want = 10.0 * (1.0f64 / 0.0025).log10();
        assert!((psnr_rgb(&a, &b, None).unwrap() - want).abs() < 1e-4);
        assert!((ws_psnr(&a, &b, None).unwrap() - want).abs() < 1e-4);
        // Luma of (+e, -e, +e) is (0.2126 - 0.7152 + 0.0722) e = -0.4304 e on even pixels.
        let luma_err: f64 = 0.05 * 0.4304;
        let want_luma = 10.0 * (1.0 / (luma_err * luma_err)).log10();
        assert!((psnr_luma(&a, &b, None).unwrap() - want_luma).abs() < 1e-3);
        // Errors only in the top row of a panorama weigh less in WS-PSNR than in PSNR.
        let mut c = a.clone();
        for v in c.data[..16 * 3].iter_mut() {
            *v += 0.2;
        }
        assert!(ws_psnr(&a, &c, None).unwrap() > psnr_rgb(&a, &c, None).unwrap() + 5.0);
        // A mask that leaves the top row out sees no error.
        let mask: Vec<bool> = (0..16 * 8).map(|p| p >= 16).collect();
        assert_eq!(psnr_rgb(&a, &c, Some(&mask)).unwrap(), f64::INFINITY);
    }

    #[test]
    fn ssim_matches_scikit_image() {
        // Values from plugins/lightfield/tests/fixtures/ssim_fixtures.py (scikit-image structural_similarity on the
        // luma planes, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
        // data_range=1).
        let a = fixture(40, 30, 0.0, 0.0);
        for (b, want) in [
            (fixture(40, 30, 1.0, 0.0), SSIM_SHIFT_1),
            (fixture(40, 30, 0.0, 0.2), SSIM_NOISE_02),
            (fixture(40, 30, 3.0, 0.1), SSIM_SHIFT_3_NOISE_01),
        ] {
            let got = ssim(&a, &b, None).unwrap();
            assert!(
                (got - want).abs() < 1e-6,
                "SSIM {got} vs scikit-image {want}"
            );
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let a = fixture(20, 20, 0.0, 0.0);
        assert!(psnr_rgb(&a, &fixture(20, 19, 0.0, 0.0), None).is_err());
        assert!(ssim(&fixture(10, 20, 0.0, 0.0), &fixture(10, 20, 0.0, 0.0), None).is_err());
        assert!(psnr_rgb(&a, &a, Some(&[true; 3])).is_err());
        assert!(psnr_rgb(&a, &a, Some(&[false; 400])).is_err());
    }

    // Printed by `python3 plugins/lightfield/tests/fixtures/ssim_fixtures.py` (scikit-image
    // 0.26.0).
    const SSIM_SHIFT_1: f64 = 0.9277495853360483;
    const SSIM_NOISE_02: f64 = 0.7809153666892127;
    const SSIM_SHIFT_3_NOISE_01: f64 = 0.44659345041182386;
}
