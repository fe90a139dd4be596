//! Coverage masks: one bit per target pixel, and hole filtering (thesis Alg. 1).

use crate::error::Result;
use std::path::Path;

/// A binary mask over a `width x height` target view, one bit per pixel, packed in 64-bit words
/// row by row: row `y` starts at word `y * words_per_row()` and pixel `(x, y)` is bit `x % 64`
/// of word `y * words_per_row() + x / 64`. Bits past the end of a row are zero, so unions and
/// counts are plain word operations and rows can be shifted as words (the hole filter).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mask {
    width: usize,
    height: usize,
    stride: usize,
    words: Vec<u64>,
}

impl Mask {
    /// An empty (all-uncovered) mask.
    pub fn new(width: usize, height: usize) -> Self {
        let stride = width.div_ceil(64);
        Self {
            width,
            height,
            stride,
            words: vec![0; stride * height],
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
    /// Words per row, `ceil(width / 64)`.
    pub fn words_per_row(&self) -> usize {
        self.stride
    }
    /// The packed words, row by row (bits past the end of a row are zero).
    pub fn words(&self) -> &[u64] {
        &self.words
    }
    /// The packed words, for writers that set bits directly: bit `(x, y)` as in [`Mask`]. The
    /// bits past the end of a row must stay zero.
    pub(crate) fn words_mut(&mut self) -> &mut [u64] {
        &mut self.words
    }

    /// Whether pixel `(x, y)` is covered.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> bool {
        self.words[y * self.stride + x / 64] >> (x % 64) & 1 == 1
    }

    /// Marks pixel `(x, y)` covered.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize) {
        debug_assert!(x < self.width && y < self.height);
        self.words[y * self.stride + x / 64] |= 1 << (x % 64);
    }

    /// Number of covered pixels.
    pub fn count(&self) -> usize {
        popcount(&self.words, &self.words, |a, _| a)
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
        popcount(&self.words, &other.words, |a, b| a | b)
    }

    /// `|other \ self|`: the pixels `other` would add to `self` (greedy's marginal gain).
    pub fn gain(&self, other: &Mask) -> usize {
        self.check_same(other);
        popcount(&self.words, &other.words, |a, b| b & !a)
    }

    /// Widens the covered runs of row `y`: every covered pixel `x` also covers
    /// `x - left ..= x + right` (wrapping around the row when `wrap`, for a 360-degree panorama;
    /// clipped otherwise). Word-wide shifts, doubling the reach each step.
    pub fn dilate_row(&mut self, y: usize, left: usize, right: usize, wrap: bool) {
        let (w, s) = (self.width, self.stride);
        if w == 0 || (left == 0 && right == 0) {
            return;
        }
        let (left, right) = (left.min(w - 1), right.min(w - 1));
        let row = y * s..(y + 1) * s;
        let original: Vec<u64> = self.words[row.clone()].to_vec();
        let mut cur = original.clone();
        // Towards higher x by `right`, then towards lower x by `left`.
        for (reach, up) in [(right, true), (left, false)] {
            let mut covered = 1;
            while covered < reach + 1 {
                let step = covered.min(reach + 1 - covered);
                let shifted = shift_row(&cur, step, up);
                cur.iter_mut().zip(&shifted).for_each(|(a, b)| *a |= b);
                covered += step;
            }
        }
        if let Some(last) = cur.last_mut() {
            *last &= row_bits(s - 1, w);
        }
        self.words[row].copy_from_slice(&cur);
        if wrap {
            let get = |x: usize| original[x / 64] >> (x % 64) & 1 == 1;
            for x in w - right..w {
                if get(x) {
                    (0..=x + right - w).for_each(|t| self.set(t, y));
                }
            }
            for x in 0..left {
                if get(x) {
                    (w - (left - x)..w).for_each(|t| self.set(t, y));
                }
            }
        }
    }

    /// Hole filtering, thesis Alg. 1: every uncovered pixel whose `k x k` neighbourhood holds at
    /// least `tau` covered pixels is filled.
    ///
    /// Every pixel is judged on the warped mask as it came (a convolution `M * K`, as the thesis
    /// describes it), not on holes filled earlier in the same pass. At the image border the
    /// window is clipped and `tau` scales with the part of the window inside the image, since the
    /// border of the target view is not a coverage boundary.
    ///
    /// The neighbourhood counts are bit-sliced: a row's `k`-row column sums are kept as binary
    /// digit planes of 64-pixel words, the `k` horizontal shifts of those planes are added with
    /// word-wide full adders and compared with `tau` plane by plane, so 64 pixels cost a few
    /// hundred word operations whatever the mask holds, and words whose neighbourhood is empty
    /// (or that are fully covered) are skipped. Pixels within `k / 2` of the image border are
    /// judged one by one. [`Mask::hole_filter_reference`] is the direct definition; the two are
    /// equal (tested). Kernels wider than 127 pixels use the reference.
    pub fn hole_filter(&self, filter: HoleFilter) -> Mask {
        let r = filter.kernel / 2;
        if filter.kernel > 127 || filter.threshold == 0 || self.is_empty() {
            return self.hole_filter_reference(filter);
        }
        let k2 = (2 * r + 1) * (2 * r + 1);
        let mut out = match (bits(2 * r + 1), bits(k2)) {
            (2, 4) => self.filter_sliced::<2, 4>(r, filter.threshold),
            (3, 5) => self.filter_sliced::<3, 5>(r, filter.threshold),
            (3, 6) => self.filter_sliced::<3, 6>(r, filter.threshold),
            (4, 7) => self.filter_sliced::<4, 7>(r, filter.threshold),
            (1, 1) => self.filter_sliced::<1, 1>(r, filter.threshold),
            _ => self.filter_sliced::<7, 14>(r, filter.threshold),
        };
        // The border band: clipped windows, judged one by one.
        let (w, h) = (self.width, self.height);
        let judge = |out: &mut Mask, x: usize, y: usize| {
            if !self.get(x, y) && self.fills(x, y, r, k2, filter.threshold) {
                out.set(x, y);
            }
        };
        for y in 0..h {
            if y < r || y + r >= h {
                for x in 0..w {
                    judge(&mut out, x, y);
                }
            } else {
                for x in (0..r.min(w)).chain(w.saturating_sub(r).max(r.min(w))..w) {
                    judge(&mut out, x, y);
                }
            }
        }
        out
    }

    /// Whether the clipped window around `(x, y)` holds enough covered pixels.
    fn fills(&self, x: usize, y: usize, r: usize, k2: usize, tau: usize) -> bool {
        let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(self.width));
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(self.height));
        let mut d = 0;
        for yy in y0..y1 {
            for xx in x0..x1 {
                d += self.get(xx, yy) as usize;
            }
        }
        d * k2 >= tau * (x1 - x0) * (y1 - y0)
    }

    /// The bit-sliced interior filter: `PV` digit planes hold a column sum of `2r + 1` rows,
    /// `PH` planes the window sum. Pixels within `r` of the border are left to the caller.
    fn filter_sliced<const PV: usize, const PH: usize>(&self, r: usize, tau: usize) -> Mask {
        let (w, h, s) = (self.width, self.height, self.stride);
        let mut out = self.clone();
        if h < 2 * r + 1 || w < 2 * r + 1 {
            return out;
        }
        // tau beyond the window can never be met; 0 always is.
        if tau > (2 * r + 1) * (2 * r + 1) {
            return out;
        }
        let row = |y: usize| &self.words[y * s..(y + 1) * s];
        // Column sums of the current window rows, plane by plane; one extra zero word each side.
        let mut vert = vec![[0u64; PV]; s + 2];
        let mut any = vec![0u64; s + 2];
        for y in r..h - r {
            for v in vert.iter_mut() {
                *v = [0; PV];
            }
            any.iter_mut().for_each(|a| *a = 0);
            for yy in y - r..=y + r {
                for (j, &bit) in row(yy).iter().enumerate() {
                    any[j + 1] |= bit;
                    if bit != 0 {
                        add_bit(&mut vert[j + 1], bit);
                    }
                }
            }
            let centre = row(y);
            for j in 0..s {
                let own = centre[j];
                if own == !0 || (any[j] | any[j + 1] | any[j + 2]) == 0 {
                    continue;
                }
                let mut sum = [0u64; PH];
                for dx in 0..=2 * r {
                    // Bit x of the shifted planes is the column sum at x + dx - r.
                    let mut shifted = [0u64; PV];
                    for p in 0..PV {
                        shifted[p] = shift_planes(
                            vert[j][p],
                            vert[j + 1][p],
                            vert[j + 2][p],
                            dx as isize - r as isize,
                        );
                    }
                    add_planes(&mut sum, &shifted);
                }
                let fill = at_least(&sum, tau) & !own;
                out.words[y * s + j] |= fill & row_bits(j, w);
            }
        }
        out
    }

    /// Hole filtering by its definition: the covered pixels of each (clipped) `k x k` window
    /// counted from a summed-area table. The reference for [`Mask::hole_filter`].
    pub fn hole_filter_reference(&self, filter: HoleFilter) -> Mask {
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

/// `sum(popcount(f(a[i], b[i])))`: the counting loop of every selection algorithm. The
/// default x86-64 target has no popcount instruction; with AVX2 the compiler counts four
/// words per instruction sequence (byte-table lookups), so the loop is compiled for it and
/// picked at run time.
#[inline]
pub(crate) fn popcount(a: &[u64], b: &[u64], f: impl Fn(u64, u64) -> u64 + Copy) -> usize {
    #[cfg(target_arch = "x86_64")]
    if let Some(cpu) = crate::simd::Avx2Popcnt::detect() {
        return popcount_with(cpu, a, b, f);
    }
    popcount_generic(a, b, f)
}

/// [`popcount_avx2`], which `_cpu` proves the CPU can run.
#[cfg(target_arch = "x86_64")]
fn popcount_with(
    _cpu: crate::simd::Avx2Popcnt,
    a: &[u64],
    b: &[u64],
    f: impl Fn(u64, u64) -> u64 + Copy,
) -> usize {
    // SAFETY: the token exists only where the CPU has AVX2 and POPCNT.
    unsafe { popcount_avx2(a, b, f) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
fn popcount_avx2(a: &[u64], b: &[u64], f: impl Fn(u64, u64) -> u64 + Copy) -> usize {
    popcount_generic(a, b, f)
}

#[inline(always)]
fn popcount_generic(a: &[u64], b: &[u64], f: impl Fn(u64, u64) -> u64 + Copy) -> usize {
    a.iter()
        .zip(b)
        .map(|(&a, &b)| f(a, b).count_ones() as usize)
        .sum()
}

/// A row of words shifted by `by` bits towards higher (`up`) or lower bit indices, zeros
/// shifted in.
fn shift_row(row: &[u64], by: usize, up: bool) -> Vec<u64> {
    let (q, r) = (by / 64, by % 64);
    let n = row.len();
    let at = |i: isize| {
        if i >= 0 && (i as usize) < n {
            row[i as usize]
        } else {
            0
        }
    };
    (0..n as isize)
        .map(|j| {
            if up {
                let (a, b) = (at(j - q as isize), at(j - q as isize - 1));
                if r == 0 {
                    a
                } else {
                    (a << r) | (b >> (64 - r))
                }
            } else {
                let (a, b) = (at(j + q as isize), at(j + q as isize + 1));
                if r == 0 {
                    a
                } else {
                    (a >> r) | (b << (64 - r))
                }
            }
        })
        .collect()
}

/// Binary digits needed for the numbers `0..=n`.
fn bits(n: usize) -> usize {
    (usize::BITS - n.leading_zeros()) as usize
}

/// Adds a 1-bit number to a bit-sliced counter (ripple of half adders; the counter has room).
#[inline(always)]
fn add_bit<const P: usize>(planes: &mut [u64; P], mut carry: u64) {
    for p in planes.iter_mut() {
        let c = *p & carry;
        *p ^= carry;
        carry = c;
        if carry == 0 {
            break;
        }
    }
}

/// `sum += add` on bit-sliced numbers (full adders; `sum` has room for the result).
#[inline(always)]
fn add_planes<const PH: usize, const PV: usize>(sum: &mut [u64; PH], add: &[u64; PV]) {
    let mut carry = 0u64;
    for p in 0..PH {
        let b = if p < PV { add[p] } else { 0 };
        let a = sum[p];
        let t = a ^ b;
        sum[p] = t ^ carry;
        carry = (a & b) | (carry & t);
    }
}

/// Word `mid` of a row shifted so that its bit `x` holds the row's bit `x + by` (`|by| < 64`),
/// with `left` and `right` the neighbouring words.
#[inline(always)]
fn shift_planes(left: u64, mid: u64, right: u64, by: isize) -> u64 {
    match by {
        0 => mid,
        b if b > 0 => (mid >> b) | (right << (64 - b)),
        b => (mid << -b) | (left >> (64 + b)),
    }
}

/// Bit-sliced `n >= tau`, per bit.
#[inline(always)]
fn at_least<const P: usize>(n: &[u64; P], tau: usize) -> u64 {
    if tau >= 1 << P {
        return 0;
    }
    let (mut greater, mut equal) = (0u64, !0u64);
    for p in (0..P).rev() {
        if tau >> p & 1 == 1 {
            equal &= n[p];
        } else {
            greater |= equal & n[p];
            equal &= !n[p];
        }
    }
    greater | equal
}

/// The bits of word `j` of a row that are pixels of a `w`-pixel row.
#[inline(always)]
fn row_bits(j: usize, w: usize) -> u64 {
    let left = w - 64 * j;
    if left >= 64 { !0 } else { (1u64 << left) - 1 }
}

/// Parameters of [`Mask::hole_filter`] (thesis Table 4.1: kernel size `k`, threshold `tau`).
///
/// The thesis gives no values. The default `k = 5`, `tau = 15` fills a hole when at least 60 %
/// of its 5 x 5 neighbourhood is covered: a point-cloud discontinuity hole inside a covered area
/// has almost all 25 neighbours covered, while a pixel just outside a straight coverage boundary
/// sees at most 10 of 25 (two of five columns) and one two pixels out at most 5, so the view's
/// true coverage limit stays put.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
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

    fn rng(r: &mut crate::stats::SeededRng) -> u64 {
        rand::Rng::next_u64(r)
    }

    #[test]
    fn masks_save_as_one_bit_pngs() {
        let dir_scratch = crate::test_support::TempDir::new("mask-png");
        let dir = dir_scratch.path().to_path_buf();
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
        let mut seed = crate::stats::seeded_rng(99);
        let m = Mask::from_fn(41, 23, |_, _| rng(&mut seed) % 10 < 7);
        let f = HoleFilter {
            kernel: 5,
            threshold: 15,
        };
        let out = m.hole_filter_reference(f);
        assert_eq!(m.hole_filter(f), out);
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
    fn bit_sliced_hole_filter_equals_the_reference() {
        let mut seed = crate::stats::seeded_rng(4242);
        for &(w, h) in &[
            (1, 1),
            (3, 9),
            (63, 17),
            (64, 12),
            (65, 20),
            (130, 31),
            (200, 7),
            (256, 40),
        ] {
            for density in [3u64, 50, 85, 97] {
                // Blobs and scattered holes: a few discs, then noise.
                let discs: Vec<(f64, f64, f64)> = (0..4)
                    .map(|_| {
                        (
                            (rng(&mut seed) % w as u64) as f64,
                            (rng(&mut seed) % h as u64) as f64,
                            (rng(&mut seed) % 30) as f64,
                        )
                    })
                    .collect();
                let m = Mask::from_fn(w, h, |x, y| {
                    let inside = discs.iter().any(|&(cx, cy, r)| {
                        (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2) <= r * r
                    });
                    (inside || rng(&mut seed) % 100 < 20) && rng(&mut seed) % 100 < density
                });
                for kernel in [1, 3, 4, 5, 7, 9, 15, 21] {
                    let k2 = (kernel / 2 * 2 + 1) * (kernel / 2 * 2 + 1);
                    for threshold in [0, 1, k2 / 3, k2 * 3 / 5, k2 - 1, k2, k2 + 1] {
                        let f = HoleFilter { kernel, threshold };
                        assert_eq!(
                            m.hole_filter(f),
                            m.hole_filter_reference(f),
                            "{w}x{h} density {density} k {kernel} tau {threshold}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn rows_are_word_aligned_and_padding_stays_clear() {
        let m = Mask::from_fn(70, 3, |_, _| true);
        assert_eq!(m.words_per_row(), 2);
        assert_eq!(m.words().len(), 6);
        assert_eq!(m.count(), 210);
        assert_eq!(m.words()[1], (1 << 6) - 1);
        let f = m.hole_filter(HoleFilter::default());
        assert_eq!(f.count(), 210);
        let a = Mask::from_fn(70, 3, |x, _| x < 10);
        assert_eq!(a.gain(&m), 180);
        assert_eq!(m.gain(&a), 0);
    }

    #[test]
    fn row_dilation_equals_the_per_pixel_definition() {
        let mut seed = crate::stats::seeded_rng(5);
        for &w in &[1usize, 7, 64, 100, 200] {
            let m = Mask::from_fn(w, 3, |_, _| rng(&mut seed) % 100 < 4);
            for (left, right) in [(0, 0), (1, 1), (0, 3), (2, 0), (5, 7), (40, 70), (300, 2)] {
                for wrap in [false, true] {
                    let mut got = m.clone();
                    got.dilate_row(1, left, right, wrap);
                    let (l, r) = (left.min(w - 1) as isize, right.min(w - 1) as isize);
                    let want = Mask::from_fn(w, 3, |x, y| {
                        if y != 1 {
                            return m.get(x, y);
                        }
                        (-l..=r).any(|dx| {
                            // Pixel x is covered by a source at x - dx.
                            let src = x as isize - dx;
                            let src = if wrap {
                                src.rem_euclid(w as isize)
                            } else {
                                src
                            };
                            (0..w as isize).contains(&src) && m.get(src as usize, y)
                        })
                    });
                    assert_eq!(got, want, "w {w} left {left} right {right} wrap {wrap}");
                }
            }
        }
    }

    #[test]
    fn hole_filter_fills_discontinuity_holes_not_the_coverage_boundary() {
        // The left half is covered, with 8 % scattered single-pixel holes; the right half is
        // outside the view.
        let (w, h) = (64, 48);
        let mut seed = crate::stats::seeded_rng(7);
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
