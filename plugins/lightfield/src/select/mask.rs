//! Coverage masks: one bit per target pixel, and hole filtering (thesis Alg. 1).

use crate::error::Result;
use std::path::Path;

/// A binary mask over a `width x height` target view, one bit per pixel in row-major order
/// (bit `y * width + x`), packed in 64-bit words: unions and counts are word operations.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mask {
    width: usize,
    height: usize,
    words: Vec<u64>,
}

impl Mask {
    /// An empty (all-uncovered) mask.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            words: vec![0; (width * height).div_ceil(64)],
        }
    }

    /// A mask whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> bool) -> Self {
        let mut m = Self::new(width, height);
        for y in 0..height {
            for x in 0..width {
                if f(x, y) {
                    m.set(x, y);
                }
            }
        }
        m
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.width * self.height
    }
    /// Whether the mask has no pixels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The packed words (bits past `len()` are zero).
    pub fn words(&self) -> &[u64] {
        &self.words
    }

    /// Whether pixel `(x, y)` is covered.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> bool {
        let i = y * self.width + x;
        self.words[i / 64] >> (i % 64) & 1 == 1
    }

    /// Marks pixel `(x, y)` covered.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize) {
        let i = y * self.width + x;
        self.words[i / 64] |= 1 << (i % 64);
    }

    /// Number of covered pixels.
    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Covered fraction of the pixels (`0..=1`).
    pub fn coverage(&self) -> f64 {
        self.count() as f64 / self.len().max(1) as f64
    }

    fn check_same(&self, other: &Mask) {
        assert_eq!(
            (self.width, self.height),
            (other.width, other.height),
            "masks of different sizes"
        );
    }

    /// `self |= other`.
    pub fn union_with(&mut self, other: &Mask) {
        self.check_same(other);
        for (a, b) in self.words.iter_mut().zip(&other.words) {
            *a |= b;
        }
    }

    /// `|self ∪ other|` without building the union.
    pub fn union_count(&self, other: &Mask) -> usize {
        self.check_same(other);
        self.words
            .iter()
            .zip(&other.words)
            .map(|(a, b)| (a | b).count_ones() as usize)
            .sum()
    }

    /// Hole filtering, thesis Alg. 1: every uncovered pixel whose `k x k` neighbourhood holds at
    /// least `tau` covered pixels is filled.
    ///
    /// Densities come from one summed-area table of the input, so each pixel costs O(1) whatever
    /// `k`, and every pixel is judged on the warped mask as it came (a convolution `M * K`, as the
    /// thesis describes it), not on holes filled earlier in the same pass. At the image border the
    /// window is clipped and `tau` scales with the part of the window inside the image, since the
    /// border of the target view is not a coverage boundary.
    pub fn hole_filter(&self, filter: HoleFilter) -> Mask {
        let (w, h) = (self.width, self.height);
        let r = filter.kernel / 2;
        let k2 = (2 * r + 1) * (2 * r + 1);
        // sat[(y + 1) * (w + 1) + (x + 1)] = covered pixels in [0, x] x [0, y].
        let sw = w + 1;
        let mut sat = vec![0u32; sw * (h + 1)];
        for y in 0..h {
            let mut row = 0u32;
            for x in 0..w {
                row += self.get(x, y) as u32;
                sat[(y + 1) * sw + x + 1] = sat[y * sw + x + 1] + row;
            }
        }
        let mut out = self.clone();
        for y in 0..h {
            let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
            for x in 0..w {
                if self.get(x, y) {
                    continue;
                }
                let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
                let d =
                    sat[y1 * sw + x1] + sat[y0 * sw + x0] - sat[y0 * sw + x1] - sat[y1 * sw + x0];
                let area = (x1 - x0) * (y1 - y0);
                if d as usize * k2 >= filter.threshold * area {
                    out.set(x, y);
                }
            }
        }
        out
    }

    /// Saves as a 1-bit greyscale PNG (covered = white), atomically.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        let row_bytes = self.width.div_ceil(8);
        let mut packed = vec![0u8; row_bytes * self.height];
        for y in 0..self.height {
            for x in 0..self.width {
                if self.get(x, y) {
                    // PNG packs sub-byte samples most significant bit first.
                    packed[y * row_bytes + x / 8] |= 0x80 >> (x % 8);
                }
            }
        }
        crate::atomic::write_file_with(path, |wr| {
            let mut enc = png::Encoder::new(wr, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::One);
            let mut writer = enc.write_header().map_err(std::io::Error::other)?;
            writer
                .write_image_data(&packed)
                .map_err(std::io::Error::other)?;
            writer.finish().map_err(std::io::Error::other)
        })
    }
}

/// Parameters of [`Mask::hole_filter`] (thesis Table 4.1: kernel size `k`, threshold `tau`).
///
/// The thesis gives no values. The default `k = 5`, `tau = 15` fills a hole when at least 60 %
/// of its 5 x 5 neighbourhood is covered: a point-cloud discontinuity hole inside a covered area
/// has almost all 25 neighbours covered, while a pixel just outside a straight coverage boundary
/// sees at most 10 of 25 (two of five columns) and one two pixels out at most 5, so the view's
/// true coverage limit stays put.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HoleFilter {
    /// Side `k` of the square neighbourhood, pixels (odd).
    pub kernel: usize,
    /// Minimum covered pixels `tau` in the neighbourhood for a hole to be filled.
    pub threshold: usize,
}

impl Default for HoleFilter {
    fn default() -> Self {
        Self {
            kernel: 5,
            threshold: 15,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(seed: &mut u64) -> u64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        *seed
    }

    #[test]
    fn masks_save_as_one_bit_pngs() {
        let dir = std::env::temp_dir().join(format!("lfvr-mask-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("v3.png");
        // 13 columns: rows end mid-byte.
        let m = Mask::from_fn(13, 5, |x, y| (x * 7 + y * 3) % 5 < 2);
        m.save_png(&path).unwrap();
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let reader = dec.read_info().unwrap();
        assert_eq!(reader.info().bit_depth, png::BitDepth::One);
        assert_eq!(reader.info().color_type, png::ColorType::Grayscale);
        let img = image::open(&path).unwrap().to_luma8();
        for y in 0..5 {
            for x in 0..13 {
                let want = if m.get(x, y) { 255 } else { 0 };
                assert_eq!(img.get_pixel(x as u32, y as u32).0[0], want, "({x}, {y})");
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bit_operations() {
        let a = Mask::from_fn(13, 7, |x, y| (x + y) % 3 == 0);
        let b = Mask::from_fn(13, 7, |x, _| x < 4);
        let naive_union = (0..7)
            .flat_map(|y| (0..13).map(move |x| (x, y)))
            .filter(|&(x, y)| a.get(x, y) || b.get(x, y))
            .count();
        assert_eq!(a.union_count(&b), naive_union);
        let mut u = a.clone();
        u.union_with(&b);
        assert_eq!(u.count(), naive_union);
        assert_eq!(b.count(), 4 * 7);
        assert_eq!(Mask::new(13, 7).count(), 0);
        assert!((b.coverage() - 4.0 / 13.0).abs() < 1e-12);
    }

    #[test]
    fn hole_filter_equals_the_naive_convolution() {
        let mut seed = 99u64;
        let m = Mask::from_fn(41, 23, |_, _| rng(&mut seed) % 10 < 7);
        let f = HoleFilter {
            kernel: 5,
            threshold: 15,
        };
        let out = m.hole_filter(f);
        for y in 0..23usize {
            for x in 0..41usize {
                let (mut d, mut area) = (0, 0);
                for yy in y.saturating_sub(2)..(y + 3).min(23) {
                    for xx in x.saturating_sub(2)..(x + 3).min(41) {
                        d += m.get(xx, yy) as usize;
                        area += 1;
                    }
                }
                let fill = d as f64 / area as f64 >= 15.0 / 25.0;
                assert_eq!(out.get(x, y), m.get(x, y) || fill, "({x}, {y})");
            }
        }
    }

    #[test]
    fn hole_filter_fills_discontinuity_holes_not_the_coverage_boundary() {
        // The left half is covered, with 8 % scattered single-pixel holes; the right half is
        // outside the view.
        let (w, h) = (64, 48);
        let mut seed = 7u64;
        let m = Mask::from_fn(w, h, |x, _| x < w / 2 && rng(&mut seed) % 100 >= 8);
        let out = m.hole_filter(HoleFilter::default());
        for y in 0..h {
            for x in 0..w {
                // Two pixels from the coverage boundary a hole cannot be told from the boundary;
                // everywhere else inside (image borders included) holes are filled.
                if x + 2 < w / 2 {
                    assert!(out.get(x, y), "hole at ({x}, {y}) not filled");
                } else if x >= w / 2 {
                    assert!(!out.get(x, y), "boundary moved at ({x}, {y})");
                }
            }
        }
        assert!(m.count() < out.count());
    }
}
