//! Floating-point RGB images, the currency of the renderer and the refocus passes.

use crate::atomic;
use crate::error::{LfError, Result};
use std::path::Path;

/// An RGB image with `f32` samples, rows top to bottom, channels interleaved (`[r, g, b, r, ...]`).
///
/// Values are display-encoded (sRGB-like) intensities in `0..=1`, the way 8-bit views store them;
/// the shift-sum averages these values exactly as LFToolbox does.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height * 3` samples.
    pub data: Vec<f32>,
}

impl RgbImage {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; width * height * 3],
        }
    }

    /// Wraps samples; fails when the length is not `width * height * 3`.
    pub fn from_data(width: usize, height: usize, data: Vec<f32>) -> Result<Self> {
        if data.len() != width * height * 3 {
            return Err(LfError::Invalid(format!(
                "RGB image {width}x{height} needs {} samples, got {}",
                width * height * 3,
                data.len()
            )));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Converts 8-bit interleaved RGB (`0..=255` maps to `0..=1`).
    pub fn from_rgb8(width: usize, height: usize, bytes: &[u8]) -> Self {
        assert_eq!(bytes.len(), width * height * 3);
        Self {
            width,
            height,
            data: bytes.iter().map(|&b| b as f32 / 255.0).collect(),
        }
    }

    /// The pixel at `(x, y)`.
    #[inline]
    pub fn pixel(&self, x: usize, y: usize) -> [f32; 3] {
        let i = (y * self.width + x) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Sets the pixel at `(x, y)`.
    #[inline]
    pub fn set_pixel(&mut self, x: usize, y: usize, rgb: [f32; 3]) {
        let i = (y * self.width + x) * 3;
        self.data[i..i + 3].copy_from_slice(&rgb);
    }

    /// Rounds to 8-bit RGB, clamping to `0..=1`.
    pub fn to_rgb8(&self) -> Vec<u8> {
        self.data
            .iter()
            .map(|&v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
            .collect()
    }

    /// Saves as an 8-bit PNG, atomically.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        save_rgb8_png(path, self.width, self.height, &self.to_rgb8())
    }

    /// Largest absolute difference of any sample (`0..=1` units); infinite when either image
    /// has a non-finite sample, so a NaN never passes a tolerance.
    pub fn max_abs_diff(&self, other: &RgbImage) -> f32 {
        assert_eq!((self.width, self.height), (other.width, other.height));
        self.data.iter().zip(&other.data).fold(0.0f32, |m, (a, b)| {
            let d = (a - b).abs();
            if d.is_nan() { f32::INFINITY } else { m.max(d) }
        })
    }

    /// Peak signal-to-noise ratio in dB against `reference`, peak 1.0 (infinite when identical).
    pub fn psnr(&self, reference: &RgbImage) -> f64 {
        assert_eq!(
            (self.width, self.height),
            (reference.width, reference.height)
        );
        let mse = self
            .data
            .iter()
            .zip(&reference.data)
            .map(|(a, b)| {
                let d = (*a as f64) - (*b as f64);
                d * d
            })
            .sum::<f64>()
            / self.data.len().max(1) as f64;
        if mse == 0.0 {
            f64::INFINITY
        } else {
            10.0 * (1.0 / mse).log10()
        }
    }

    /// Mean of the per-pixel gradient magnitude of the luma: a simple sharpness measure.
    pub fn sharpness(&self) -> f64 {
        let luma = |x: usize, y: usize| {
            let p = self.pixel(x, y);
            0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64
        };
        let mut sum = 0.0;
        let mut n = 0usize;
        for y in 0..self.height.saturating_sub(1) {
            for x in 0..self.width.saturating_sub(1) {
                let c = luma(x, y);
                sum += (luma(x + 1, y) - c).abs() + (luma(x, y + 1) - c).abs();
                n += 1;
            }
        }
        sum / n.max(1) as f64
    }

    /// The sub-image `[x0, x0 + w) x [y0, y0 + h)`.
    pub fn crop(&self, x0: usize, y0: usize, w: usize, h: usize) -> RgbImage {
        let mut out = RgbImage::new(w, h);
        for y in 0..h {
            let src = ((y0 + y) * self.width + x0) * 3;
            out.data[y * w * 3..(y + 1) * w * 3].copy_from_slice(&self.data[src..src + w * 3]);
        }
        out
    }
}

/// Saves 8-bit interleaved RGB as a PNG, atomically.
pub fn save_rgb8_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<()> {
    use image::ImageEncoder;
    atomic::write_file_with(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(
                rgb,
                width as u32,
                height as u32,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(std::io::Error::other)
    })
}
