//! Planar YUV files as the MPEG tools (RVS, TMIV) read and write them, their conversion to and
//! from [`RgbImage`], and depth maps stored in their `Y` plane.
//!
//! # File layout
//!
//! - `YUV420` ([`Chroma::Yuv420`]): the `Y` plane (`W x H` samples), then the `U` (Cb) and `V`
//!   (Cr) planes of `W/2 x H/2` samples each; `W` and `H` must be even.
//! - `YUV400` ([`Chroma::Yuv400`]): the `Y` plane only.
//! - Planes are stored row by row, top to bottom. Samples of up to 8 bits take 1 byte, samples
//!   of 9 to 16 bits take 2 bytes, little-endian. Frames follow each other without headers:
//!   frame `f` starts at byte `f * frame_bytes()`.
//! - Depth maps ([`YuvFormat::from_camera_depth`]) use the same layout with the camera's
//!   `DepthColorSpace` and `BitDepthDepth`; only the `Y` plane carries depth (a `YUV420` depth
//!   frame is `1.5 W H` samples, its `U` and `V` planes hold the mid value `2^(bits-1)`).
//!
//! # Colour conversion
//!
//! A [`YuvCoding`] names the matrix and the range (ITU-T H.273). The default, and what
//! [`crate::mvd::write_mvd`] writes, is BT.709 with limited ("video") range, as TMIV and RVS
//! content uses. With `n` bits per sample and `s = 2^(n-8)`:
//! - limited range: `Y = s (16 + 219 Y')`, `Cb = s (128 + 224 Pb)`, `Cr = s (128 + 224 Pr)`;
//! - full range: `Y = (2^n - 1) Y'`, `Cb = 2^(n-1) + (2^n - 1) Pb`, `Cr = 2^(n-1) + (2^n - 1) Pr`;
//!
//! where `Y' = KR R + KG G + KB B`, `Pb = (B - Y') / (2 (1 - KB))`, `Pr = (R - Y') / (2 (1 - KR))`
//! with the matrix's `KR, KB` (BT.709: 0.2126, 0.0722; BT.601: 0.299, 0.114; BT.2020: 0.2627,
//! 0.0593; `KG = 1 - KR - KB`), and `R, G, B` are the display-encoded `0..=1` values of
//! [`RgbImage`] (no linearisation). Samples are rounded to the nearest integer and clamped to
//! `0..=2^n - 1`.
//!
//! MPEG camera files name no matrix or range. A dataset records its coding in `render.json`
//! ([`crate::mvd::MvdDataset::coding`]); the CLI takes `--yuv-coding` for other files.
//! [`undo_opencv_yuv_to_rgb`] recovers the colours of a PNG that OpenCV's BT.601 full-range
//! conversion made from samples of another coding (how RVS writes PNG output from YUV inputs).
//!
//! Chroma subsampling (4:4:4 to 4:2:0) averages `Cb` and `Cr` over each 2x2 pixel block before
//! rounding (a box filter centred between the four pixels); upsampling back repeats each chroma
//! sample over its 2x2 block (nearest neighbour). Both are simple and exactly invert each other
//! on images whose chroma is constant over every 2x2 block; they are not the tools' exact
//! resampling filters, so expect small differences at sharp colour edges.

use crate::atomic;
use crate::error::{LfError, Result};
use crate::image::RgbImage;
use crate::mpeg::Camera;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

/// The most pixels (`width * height`) of one frame accepted (guards against absurd sizes).
pub const MAX_FRAME_PIXELS: u64 = 1 << 28;

/// The matrix of a [`YuvCoding`]: the luma weights of red and blue (ITU-T H.273
/// `MatrixCoefficients`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum YuvMatrix {
    /// ITU-R BT.601 (`KR` 0.299, `KB` 0.114; OpenCV's `COLOR_YUV2BGR`, JPEG).
    Bt601,
    /// ITU-R BT.709 (`KR` 0.2126, `KB` 0.0722; HD video, MPEG immersive video content).
    #[default]
    Bt709,
    /// ITU-R BT.2020 non-constant luminance (`KR` 0.2627, `KB` 0.0593).
    Bt2020,
}

impl YuvMatrix {
    /// `(KR, KB)`, the luma weights of red and blue.
    pub fn weights(self) -> (f64, f64) {
        match self {
            Self::Bt601 => (0.299, 0.114),
            Self::Bt709 => (0.2126, 0.0722),
            Self::Bt2020 => (0.2627, 0.0593),
        }
    }

    /// `"BT.601"`, `"BT.709"` or `"BT.2020"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Bt601 => "BT.601",
            Self::Bt709 => "BT.709",
            Self::Bt2020 => "BT.2020",
        }
    }

    /// `(Y', Pb, Pr)` of display-encoded RGB in `0..=1` (not clamped).
    fn to_ypbpr(self, [r, g, b]: [f64; 3]) -> [f64; 3] {
        let (kr, kb) = self.weights();
        let y = kr * r + (1.0 - kr - kb) * g + kb * b;
        [
            y,
            (b - y) / (2.0 * (1.0 - kb)),
            (r - y) / (2.0 * (1.0 - kr)),
        ]
    }

    /// RGB of `(Y', Pb, Pr)` (not clamped); inverts [`Self::to_ypbpr`].
    fn to_rgb(self, [y, pb, pr]: [f64; 3]) -> [f64; 3] {
        let (kr, kb) = self.weights();
        let r = y + 2.0 * (1.0 - kr) * pr;
        let b = y + 2.0 * (1.0 - kb) * pb;
        [r, (y - kr * r - kb * b) / (1.0 - kr - kb), b]
    }
}

/// The range of a [`YuvCoding`] (ITU-T H.273 `VideoFullRangeFlag`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum YuvRange {
    /// Limited ("video", "TV") range: 8-bit `Y` in `16..=235`, chroma in `16..=240`.
    #[default]
    Limited,
    /// Full ("PC", "JPEG") range: 8-bit samples in `0..=255`.
    Full,
}

/// How a YUV file's samples code colour: a matrix and a range. Written and parsed as
/// `"BT.709 limited range"` (the default), `"BT.601 full range"`, ...; the parser also takes
/// short forms such as `bt709-limited`, `bt601-full` or `709 tv` (case-insensitive).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct YuvCoding {
    /// The matrix.
    pub matrix: YuvMatrix,
    /// The range.
    pub range: YuvRange,
}

impl YuvCoding {
    /// BT.709 limited range, as RVS and TMIV content and our datasets use.
    pub const BT709_LIMITED: Self = Self {
        matrix: YuvMatrix::Bt709,
        range: YuvRange::Limited,
    };
    /// BT.601 full range, what OpenCV's `COLOR_YUV2BGR` / `COLOR_BGR2YUV` assume.
    pub const BT601_FULL: Self = Self {
        matrix: YuvMatrix::Bt601,
        range: YuvRange::Full,
    };

    /// `(offset, scale)` of `Y` and of chroma at `bits` bits per sample: a sample is
    /// `offset + scale * value`, with `value` being `Y'` in `0..=1` or `Pb`/`Pr` in
    /// `-0.5..=0.5`.
    fn levels(self, bits: u32) -> [(f64, f64); 2] {
        let bits = bits.clamp(1, 16);
        match self.range {
            YuvRange::Limited => {
                let s = f64::from(1u32 << bits) / 256.0;
                [(16.0 * s, 219.0 * s), (128.0 * s, 224.0 * s)]
            }
            YuvRange::Full => {
                let max = f64::from((1u32 << bits) - 1);
                [(0.0, max), (f64::from(1u32 << (bits - 1)), max)]
            }
        }
    }

    /// The samples `[Y, Cb, Cr]` of display-encoded RGB (clamped to `0..=1` first, NaN as 0),
    /// before rounding.
    fn encode(self, rgb: [f32; 3], bits: u32) -> [f64; 3] {
        let rgb = rgb.map(|c| {
            if c.is_nan() {
                0.0
            } else {
                f64::from(c.clamp(0.0, 1.0))
            }
        });
        let [y, pb, pr] = self.matrix.to_ypbpr(rgb);
        let [(yo, ys), (co, cs)] = self.levels(bits);
        [yo + ys * y, co + cs * pb, co + cs * pr]
    }

    /// Display-encoded RGB (not clamped) of samples `[Y, Cb, Cr]`; inverts [`Self::encode`].
    fn decode(self, [y, cb, cr]: [f64; 3], bits: u32) -> [f64; 3] {
        let [(yo, ys), (co, cs)] = self.levels(bits);
        self.matrix
            .to_rgb([(y - yo) / ys, (cb - co) / cs, (cr - co) / cs])
    }
}

impl std::fmt::Display for YuvCoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let range = match self.range {
            YuvRange::Limited => "limited",
            YuvRange::Full => "full",
        };
        write!(f, "{} {range} range", self.matrix.name())
    }
}

impl std::str::FromStr for YuvCoding {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let expected = || {
            format!(
                "`{s}` is no YUV coding: expected a matrix (BT.601, BT.709 or BT.2020) and a \
                 range (limited or full), e.g. \"BT.709 limited range\" or bt601-full"
            )
        };
        let lower = s.to_ascii_lowercase();
        let words: Vec<&str> = lower
            .split(|c: char| c.is_whitespace() || c == '-' || c == '_' || c == ',')
            .filter(|w| !w.is_empty() && *w != "range")
            .collect();
        let [matrix, range] = words.as_slice() else {
            return Err(expected());
        };
        let matrix = match matrix.trim_start_matches("bt").trim_start_matches('.') {
            "601" => YuvMatrix::Bt601,
            "709" => YuvMatrix::Bt709,
            "2020" => YuvMatrix::Bt2020,
            _ => return Err(expected()),
        };
        let range = match *range {
            "limited" | "tv" | "video" => YuvRange::Limited,
            "full" | "pc" | "jpeg" => YuvRange::Full,
            _ => return Err(expected()),
        };
        Ok(Self { matrix, range })
    }
}

/// Chroma layout of a planar YUV file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Chroma {
    /// `YUV420`: `Y` at full resolution, `U` and `V` at half the width and half the height.
    Yuv420,
    /// `YUV400`: `Y` only (monochrome, e.g. depth maps).
    Yuv400,
}

impl Chroma {
    /// The chroma of an MPEG `ColorSpace` / `DepthColorSpace` value (`"YUV420"`, `"YUV400"`,
    /// case-insensitive); `None` for anything else.
    pub fn from_color_space(s: &str) -> Option<Self> {
        match s.trim().to_ascii_uppercase().as_str() {
            "YUV420" => Some(Self::Yuv420),
            "YUV400" => Some(Self::Yuv400),
            _ => None,
        }
    }

    /// The MPEG name, `"YUV420"` or `"YUV400"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Yuv420 => "YUV420",
            Self::Yuv400 => "YUV400",
        }
    }
}

/// The format of one frame of a planar YUV file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct YuvFormat {
    /// Width of the `Y` plane in pixels (even for [`Chroma::Yuv420`]).
    pub width: usize,
    /// Height of the `Y` plane in pixels (even for [`Chroma::Yuv420`]).
    pub height: usize,
    /// Bits per sample, `1..=16` (1 byte per sample up to 8 bits, 2 bytes little-endian above).
    pub bits: u32,
    /// Chroma layout.
    pub chroma: Chroma,
}

/// What is wrong with a [`YuvFormat`]: a field and what it should be, or too many pixels.
enum Problem {
    Field(&'static str, String),
    TooLarge(u64),
}

impl YuvFormat {
    /// Bytes per sample: 1 for up to 8 bits, 2 for 9 to 16 bits.
    pub fn bytes_per_sample(&self) -> usize {
        if self.bits <= 8 { 1 } else { 2 }
    }

    /// Width and height of the `U` and `V` planes in samples (`(0, 0)` for `YUV400`).
    pub fn chroma_size(&self) -> (usize, usize) {
        match self.chroma {
            Chroma::Yuv420 => (self.width / 2, self.height / 2),
            Chroma::Yuv400 => (0, 0),
        }
    }

    /// Samples in one frame, all planes: `1.5 W H` for `YUV420`, `W H` for `YUV400`.
    pub fn frame_samples(&self) -> usize {
        let (cw, ch) = self.chroma_size();
        self.width * self.height + 2 * cw * ch
    }

    /// Bytes of one frame in the file: [`YuvFormat::frame_samples`] times
    /// [`YuvFormat::bytes_per_sample`].
    pub fn frame_bytes(&self) -> u64 {
        self.frame_samples() as u64 * self.bytes_per_sample() as u64
    }

    /// The largest sample value, `2^bits - 1`.
    pub fn max_value(&self) -> u16 {
        ((1u32 << self.bits.clamp(1, 16)) - 1) as u16
    }

    /// The neutral chroma value, `2^(bits-1)` (also the fill of a depth frame's `U` and `V`).
    pub fn mid_value(&self) -> u16 {
        (1u32 << (self.bits.clamp(1, 16) - 1)) as u16
    }

    /// The format of a camera's texture: its resolution, `BitDepthColor` and `ColorSpace`.
    ///
    /// Fails ([`LfError::Invalid`] naming the camera) for an unknown colour space, a bit depth
    /// outside `1..=16`, a zero or too large resolution or an odd one for `YUV420`.
    pub fn from_camera_texture(camera: &Camera) -> Result<Self> {
        Self::from_camera(
            camera,
            camera.bit_depth_color,
            &camera.color_space,
            "ColorSpace",
        )
    }

    /// The format of a camera's depth map: its resolution, `BitDepthDepth` and
    /// `DepthColorSpace` (depth is the `Y` plane; a `YUV420` frame is `1.5 W H` samples).
    ///
    /// Fails as [`YuvFormat::from_camera_texture`] does.
    pub fn from_camera_depth(camera: &Camera) -> Result<Self> {
        Self::from_camera(
            camera,
            camera.bit_depth_depth,
            &camera.depth_color_space,
            "DepthColorSpace",
        )
    }

    fn from_camera(camera: &Camera, bits: u32, space: &str, key: &str) -> Result<Self> {
        let chroma = Chroma::from_color_space(space).ok_or_else(|| {
            LfError::Invalid(format!(
                "camera `{}`: {key} `{space}` is not supported (expected YUV420 or YUV400)",
                camera.name
            ))
        })?;
        let format = Self {
            width: camera.width(),
            height: camera.height(),
            bits,
            chroma,
        };
        format.check().map_err(|p| {
            let what = match p {
                Problem::Field(field, expected) => format!("{field}: expected {expected}"),
                Problem::TooLarge(v) => {
                    format!("{v} pixels per frame exceed the limit of {MAX_FRAME_PIXELS}")
                }
            };
            LfError::Invalid(format!("camera `{}`: {what}", camera.name))
        })?;
        Ok(format)
    }

    fn check(&self) -> std::result::Result<(), Problem> {
        if !(1..=16).contains(&self.bits) {
            return Err(Problem::Field(
                "bits",
                format!("1..=16 bits per sample, found {}", self.bits),
            ));
        }
        if self.width == 0 || self.height == 0 {
            return Err(Problem::Field(
                "width x height",
                format!(
                    "a non-empty frame, found {}x{} pixels",
                    self.width, self.height
                ),
            ));
        }
        let pixels = (self.width as u64).saturating_mul(self.height as u64);
        if pixels > MAX_FRAME_PIXELS {
            return Err(Problem::TooLarge(pixels));
        }
        if self.chroma == Chroma::Yuv420 {
            if !self.width.is_multiple_of(2) {
                return Err(Problem::Field(
                    "width",
                    format!("an even width for YUV420 (4:2:0), found {}", self.width),
                ));
            }
            if !self.height.is_multiple_of(2) {
                return Err(Problem::Field(
                    "height",
                    format!("an even height for YUV420 (4:2:0), found {}", self.height),
                ));
            }
        }
        Ok(())
    }

    /// Checks the format for use with the file `path` ([`LfError::Field`] or
    /// [`LfError::TooLarge`] naming it).
    fn check_for(&self, path: &Path) -> Result<()> {
        self.check().map_err(|p| match p {
            Problem::Field(field, expected) => LfError::field(path, field, expected),
            Problem::TooLarge(value) => LfError::TooLarge {
                path: path.to_path_buf(),
                what: "pixels per frame".into(),
                value,
                limit: MAX_FRAME_PIXELS,
            },
        })
    }
}

/// One decoded frame: sample values (not bytes) of each plane, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct YuvFrame {
    /// The frame's format.
    pub format: YuvFormat,
    /// Luma (or depth level) samples, `width * height`.
    pub y: Vec<u16>,
    /// Cb samples, `(width/2) * (height/2)` for `YUV420`, empty for `YUV400`.
    pub u: Vec<u16>,
    /// Cr samples, `(width/2) * (height/2)` for `YUV420`, empty for `YUV400`.
    pub v: Vec<u16>,
}

impl YuvFrame {
    /// A frame of `format` with every `Y` sample `y` and every `U` and `V` sample
    /// [`YuvFormat::mid_value`].
    pub fn filled(format: YuvFormat, y: u16) -> Self {
        let (cw, ch) = format.chroma_size();
        let mid = format.mid_value();
        Self {
            format,
            y: vec![y; format.width * format.height],
            u: vec![mid; cw * ch],
            v: vec![mid; cw * ch],
        }
    }

    /// The planes with their names, in file order.
    fn planes(&self) -> [(&'static str, &[u16]); 3] {
        [("Y", &self.y), ("U", &self.u), ("V", &self.v)]
    }
}

/// Reads frame `frame_index` (0-based) of the planar YUV file `path`, seeking to byte
/// `frame_index * format.frame_bytes()` and reading only that frame.
///
/// Errors name the file: [`LfError::Field`] / [`LfError::TooLarge`] for an invalid format (e.g.
/// an odd width for `YUV420`), [`LfError::Truncated`] when the file is shorter than the end of
/// the frame (expected and found byte counts), [`LfError::Decode`] for a sample above
/// `2^bits - 1` (with the frame, plane and position), [`LfError::Io`] otherwise.
pub fn read_frame(
    path: impl AsRef<Path>,
    format: YuvFormat,
    frame_index: usize,
) -> Result<YuvFrame> {
    let path = path.as_ref();
    format.check_for(path)?;
    let frame_bytes = format.frame_bytes();
    let mut file = crate::io::fs::open_regular(path)?;
    let len = file.metadata().map_err(|e| LfError::io(path, e))?.len();
    let start = (frame_index as u64).checked_mul(frame_bytes);
    let end = start.and_then(|s| s.checked_add(frame_bytes));
    let (Some(start), Some(end)) = (start, end) else {
        return Err(LfError::TooLarge {
            path: path.to_path_buf(),
            what: "frame index".into(),
            value: frame_index as u64,
            limit: u64::MAX / frame_bytes - 1,
        });
    };
    if len < end {
        return Err(LfError::Truncated {
            path: path.to_path_buf(),
            expected: end,
            found: len,
        });
    }
    let mut bytes = vec![0u8; frame_bytes as usize];
    file.seek(SeekFrom::Start(start))
        .and_then(|_| file.read_exact(&mut bytes))
        .map_err(|e| LfError::io(path, e))?;

    let bps = format.bytes_per_sample();
    let max = format.max_value();
    let (cw, ch) = format.chroma_size();
    let plane_sizes = [
        ("Y", format.width, format.width * format.height),
        ("U", cw, cw * ch),
        ("V", cw, cw * ch),
    ];
    let mut planes: [Vec<u16>; 3] = Default::default();
    let mut offset = 0;
    for (i, (name, plane_w, n)) in plane_sizes.into_iter().enumerate() {
        let raw = &bytes[offset * bps..(offset + n) * bps];
        offset += n;
        let samples: Vec<u16> = if bps == 1 {
            raw.iter().map(|&b| u16::from(b)).collect()
        } else {
            raw.chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect()
        };
        if let Some(k) = samples.iter().position(|&s| s > max) {
            return Err(LfError::decode(
                path,
                format!(
                    "frame {frame_index}, plane {name}: sample {} at (x {}, y {}) exceeds the \
                     {}-bit maximum {max}",
                    samples[k],
                    k % plane_w,
                    k / plane_w,
                    format.bits
                ),
            ));
        }
        planes[i] = samples;
    }
    let [y, u, v] = planes;
    Ok(YuvFrame { format, y, u, v })
}

/// The number of frames of the planar YUV file `path`: its length in bytes divided by
/// `format.frame_bytes()`.
///
/// Errors name the file: [`LfError::Decode`] when the length is not a multiple of the frame
/// size, [`LfError::Field`] / [`LfError::TooLarge`] for an invalid format, [`LfError::Io`].
pub fn frame_count(path: impl AsRef<Path>, format: YuvFormat) -> Result<usize> {
    let path = path.as_ref();
    format.check_for(path)?;
    let len = std::fs::metadata(path)
        .map_err(|e| LfError::io(path, e))?
        .len();
    let frame_bytes = format.frame_bytes();
    if len % frame_bytes != 0 {
        return Err(LfError::decode(
            path,
            format!(
                "length {len} bytes is not a multiple of the frame size {frame_bytes} bytes \
                 ({}x{} {}-bit {})",
                format.width,
                format.height,
                format.bits,
                format.chroma.name()
            ),
        ));
    }
    Ok((len / frame_bytes) as usize)
}

/// Writes `frames` one after the other to the planar YUV file `path`, atomically (the file is
/// complete or untouched). An empty slice writes an empty file.
///
/// Every frame must have the first frame's format, planes of the format's sizes and samples of
/// at most `2^bits - 1`; otherwise nothing is written and the error ([`LfError::Field`])
/// names the file, the frame and the plane.
pub fn write_frames(path: impl AsRef<Path>, frames: &[YuvFrame]) -> Result<()> {
    let path = path.as_ref();
    if let Some(first) = frames.first() {
        first.format.check_for(path)?;
        let format = first.format;
        let (cw, ch) = format.chroma_size();
        let sizes = [format.width * format.height, cw * ch, cw * ch];
        let max = format.max_value();
        for (f, frame) in frames.iter().enumerate() {
            if frame.format != format {
                return Err(LfError::field(
                    path,
                    format!("frame {f}.format"),
                    format!(
                        "the first frame's format {format:?}, found {:?}",
                        frame.format
                    ),
                ));
            }
            for ((name, plane), n) in frame.planes().into_iter().zip(sizes) {
                if plane.len() != n {
                    return Err(LfError::field(
                        path,
                        format!("frame {f}.{name}"),
                        format!("{n} samples, found {}", plane.len()),
                    ));
                }
                if let Some(s) = plane.iter().find(|&&s| s > max) {
                    return Err(LfError::field(
                        path,
                        format!("frame {f}.{name}"),
                        format!("samples of at most {max} ({} bits), found {s}", format.bits),
                    ));
                }
            }
        }
    }
    atomic::write_file_with(path, |w: &mut dyn Write| {
        let mut buf = Vec::new();
        for frame in frames {
            let two = frame.format.bytes_per_sample() == 2;
            for (_, plane) in frame.planes() {
                buf.clear();
                if two {
                    buf.extend(plane.iter().flat_map(|s| s.to_le_bytes()));
                } else {
                    buf.extend(plane.iter().map(|&s| s as u8));
                }
                w.write_all(&buf)?;
            }
        }
        Ok(())
    })
}

/// `x` rounded to the nearest integer and clamped to `0..=max`.
#[inline]
fn quantise(x: f64, max: u16) -> u16 {
    x.round().clamp(0.0, f64::from(max)) as u16
}

/// Converts an RGB image (display-encoded `0..=1`, see [`RgbImage`]) to a `YUV420` frame of
/// `bits` bits per sample in `coding` (module documentation; for BT.709 limited range `Y` is in
/// `16..=235 * 2^(bits-8)`, `Cb`/`Cr` in `16..=240 * 2^(bits-8)`), chroma averaged over each
/// 2x2 block. Out-of-range RGB values are clamped to `0..=1`, NaN is read as 0.
///
/// Fails ([`LfError::Invalid`]) for an odd width or height, an empty image or `bits` outside
/// `1..=16` (the limited-range offsets need `bits >= 8` to be meaningful).
pub fn rgb_to_yuv_frame(image: &RgbImage, bits: u32, coding: YuvCoding) -> Result<YuvFrame> {
    let format = YuvFormat {
        width: image.width,
        height: image.height,
        bits,
        chroma: Chroma::Yuv420,
    };
    if let Err(p) = format.check() {
        return Err(LfError::Invalid(match p {
            Problem::Field(field, expected) => {
                format!("RGB to YUV420: {field}: expected {expected}")
            }
            Problem::TooLarge(v) => {
                format!("RGB to YUV420: {v} pixels exceed the limit of {MAX_FRAME_PIXELS}")
            }
        }));
    }
    let max = format.max_value();
    let (w, h) = (image.width, image.height);
    let (cw, ch) = format.chroma_size();
    let mut frame = YuvFrame::filled(format, 0);
    let mut cb = vec![0.0f64; cw * ch];
    let mut cr = vec![0.0f64; cw * ch];
    for yy in 0..h {
        for x in 0..w {
            let [l, b, r] = coding.encode(image.pixel(x, yy), bits);
            frame.y[yy * w + x] = quantise(l, max);
            let c = (yy / 2) * cw + x / 2;
            cb[c] += b;
            cr[c] += r;
        }
    }
    for c in 0..cw * ch {
        frame.u[c] = quantise(cb[c] / 4.0, max);
        frame.v[c] = quantise(cr[c] / 4.0, max);
    }
    Ok(frame)
}

/// Converts a frame to RGB (display-encoded `0..=1`, clamped), inverting `coding` at
/// `frame.format.bits` ([`rgb_to_yuv_frame`]). `YUV420` chroma is upsampled by nearest
/// neighbour (each sample covers its 2x2 block); a `YUV400` frame is grey.
///
/// # Panics
///
/// When a plane's length differs from the format's plane size.
pub fn yuv_frame_to_rgb(frame: &YuvFrame, coding: YuvCoding) -> RgbImage {
    let f = frame.format;
    let (w, h) = (f.width, f.height);
    let (cw, _) = f.chroma_size();
    assert_eq!(frame.y.len(), w * h, "Y plane size of a {w}x{h} frame");
    if f.chroma == Chroma::Yuv420 {
        let n = (w / 2) * (h / 2);
        assert!(
            frame.u.len() == n && frame.v.len() == n,
            "U and V plane sizes of a {w}x{h} YUV420 frame"
        );
    }
    let mid = f64::from(f.mid_value());
    let mut image = RgbImage::new(w, h);
    for yy in 0..h {
        for x in 0..w {
            let (cb, cr) = match f.chroma {
                Chroma::Yuv420 => {
                    let c = (yy / 2) * cw + x / 2;
                    (f64::from(frame.u[c]), f64::from(frame.v[c]))
                }
                // Neutral chroma in either range (the chroma offset is 2^(bits-1) in both).
                Chroma::Yuv400 => (mid, mid),
            };
            let rgb = coding.decode([f64::from(frame.y[yy * w + x]), cb, cr], f.bits);
            image.set_pixel(x, yy, rgb.map(|c| c.clamp(0.0, 1.0) as f32));
        }
    }
    image
}

/// The colours behind a PNG that OpenCV's `cvtColor(.., COLOR_YUV2BGR)` made from YUV samples
/// of `coding` at `bits` bits per sample: OpenCV decodes every YUV as BT.601 full range, so the
/// image's RGB is re-encoded with that coding (exactly, before rounding) and decoded with the
/// samples' own. RVS writes its PNG output this way from YUV inputs; compared as it is, a
/// BT.709 limited-range synthesis loses about 3 dB against its true view. Returns values
/// clamped to `0..=1`.
pub fn undo_opencv_yuv_to_rgb(image: &RgbImage, coding: YuvCoding, bits: u32) -> RgbImage {
    // OpenCV sees the samples as fractions of their full scale; `bits` only places the
    // limited-range offsets within it (16 * 2^(bits-8) of 2^bits - 1), a fraction of an 8-bit
    // step between bit depths.
    let mut out = RgbImage::new(image.width, image.height);
    for y in 0..image.height {
        for x in 0..image.width {
            let samples = YuvCoding::BT601_FULL.encode(image.pixel(x, y), bits);
            let rgb = coding.decode(samples, bits);
            out.set_pixel(x, y, rgb.map(|c| c.clamp(0.0, 1.0) as f32));
        }
    }
    out
}

/// Codes a depth map (metres, rows top to bottom, `width * height` values; the camera's depth
/// measure: radial for equirectangular, forward for perspective cameras) as a depth frame of
/// `camera`: format [`YuvFormat::from_camera_depth`], `Y` from [`Camera::level_from_depth`],
/// `U` and `V` (for `YUV420`) filled with [`YuvFormat::mid_value`].
///
/// Depths that cannot be coded (NaN, zero or negative) become level 0 (invalid) when the
/// camera has `HasInvalidDepth`; `+inf` codes as the farthest valid level.
///
/// Fails ([`LfError::Invalid`] naming the camera) when `width x height` is not the camera's
/// resolution or `depth_m` has not `width * height` values, when the camera's depth format is
/// not supported, or when a depth is invalid and the camera has no invalid level.
pub fn depth_to_frame(
    depth_m: &[f32],
    width: usize,
    height: usize,
    camera: &Camera,
) -> Result<YuvFrame> {
    let format = YuvFormat::from_camera_depth(camera)?;
    if (width, height) != (format.width, format.height) || depth_m.len() != width * height {
        return Err(LfError::Invalid(format!(
            "camera `{}`: depth map of {width}x{height} pixels with {} values, expected the \
             camera resolution {}x{} ({} values)",
            camera.name,
            depth_m.len(),
            format.width,
            format.height,
            format.width * format.height
        )));
    }
    let mut frame = YuvFrame::filled(format, 0);
    for (i, &z) in depth_m.iter().enumerate() {
        frame.y[i] = match camera.level_from_depth(f64::from(z)) {
            Some(level) => level as u16,
            None if camera.has_invalid_depth => 0,
            None => {
                return Err(LfError::Invalid(format!(
                    "camera `{}`: invalid depth {z} m at pixel (x {}, y {}), and the camera has \
                     no invalid depth level (HasInvalidDepth is false)",
                    camera.name,
                    i % width,
                    i / width
                )));
            }
        };
    }
    Ok(frame)
}

/// Decodes the `Y` plane of a depth frame to metres with [`Camera::depth_from_level`] (the
/// camera's `BitDepthDepth`, depth range and `HasInvalidDepth`; not `frame.format.bits`):
/// `width * height` values, rows top to bottom, NaN for invalid samples, `+inf` for level 0
/// of an infinite far plane without invalid depth.
pub fn frame_to_depth(frame: &YuvFrame, camera: &Camera) -> Vec<f32> {
    frame
        .y
        .iter()
        .map(|&level| {
            camera
                .depth_from_level(u32::from(level))
                .map_or(f32::NAN, |z| z as f32)
        })
        .collect()
}

/// Frame `frame` of a camera's texture file as RGB: the camera's `Resolution`,
/// `BitDepthColor` and `ColorSpace`, decoded with `coding` ([`read_frame`],
/// [`yuv_frame_to_rgb`]).
pub fn read_texture(
    path: impl AsRef<Path>,
    camera: &Camera,
    frame: usize,
    coding: YuvCoding,
) -> Result<RgbImage> {
    let path = path.as_ref();
    let format = YuvFormat::from_camera_texture(camera).map_err(|e| reading(path, e))?;
    Ok(yuv_frame_to_rgb(&read_frame(path, format, frame)?, coding))
}

/// A camera's format error, named by the file that was to be read with it.
fn reading(path: &Path, e: LfError) -> LfError {
    LfError::Invalid(format!("{}: {e}", path.display()))
}

/// Frame `frame` of a camera's depth file in metres, `NaN` where invalid ([`read_frame`],
/// [`frame_to_depth`]).
pub fn read_depth_frame(path: impl AsRef<Path>, camera: &Camera, frame: usize) -> Result<Vec<f32>> {
    let path = path.as_ref();
    let format = YuvFormat::from_camera_depth(camera).map_err(|e| reading(path, e))?;
    Ok(frame_to_depth(&read_frame(path, format, frame)?, camera))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpeg::Projection;
    use glam::DVec3;

    use crate::test_support::TempDir;

    fn fmt(width: usize, height: usize, bits: u32, chroma: Chroma) -> YuvFormat {
        YuvFormat {
            width,
            height,
            bits,
            chroma,
        }
    }

    fn camera(w: u32, h: u32, bits: u32, far: f64, invalid: bool) -> Camera {
        let mut c = Camera::new(
            "cam7",
            DVec3::ZERO,
            [0.0; 3],
            [w, h],
            Projection::Perspective {
                focal: [100.0, 100.0],
                principal: [w as f64 / 2.0, h as f64 / 2.0],
            },
            [0.5, far],
        );
        c.bit_depth_depth = bits;
        c.has_invalid_depth = invalid;
        c
    }

    /// A frame with distinct, in-range samples.
    fn pattern(format: YuvFormat, seed: u32) -> YuvFrame {
        let max = u32::from(format.max_value());
        let mut f = YuvFrame::filled(format, 0);
        for (p, plane) in [&mut f.y, &mut f.u, &mut f.v].into_iter().enumerate() {
            for (i, s) in plane.iter_mut().enumerate() {
                *s = ((i as u32 * 37 + p as u32 * 1001 + seed * 7919) % (max + 1)) as u16;
            }
        }
        f
    }

    fn assert_names(e: &LfError, path: &Path, words: &[&str]) {
        let msg = e.to_string();
        let name = path.file_name().unwrap().to_string_lossy();
        assert!(msg.contains(&*name), "{msg} does not name {name}");
        for w in words {
            assert!(msg.contains(w), "{msg} lacks `{w}`");
        }
    }

    #[test]
    fn frame_sizes() {
        assert_eq!(fmt(4, 2, 8, Chroma::Yuv420).frame_bytes(), 12);
        assert_eq!(fmt(4, 2, 10, Chroma::Yuv420).frame_bytes(), 24);
        assert_eq!(fmt(4, 2, 16, Chroma::Yuv400).frame_bytes(), 16);
        assert_eq!(fmt(3, 3, 8, Chroma::Yuv400).frame_bytes(), 9);
        let c = camera(1920, 1080, 16, 25.0, true);
        let t = YuvFormat::from_camera_texture(&c).unwrap();
        assert_eq!(t, fmt(1920, 1080, 10, Chroma::Yuv420));
        assert_eq!(t.frame_bytes(), 1920 * 1080 * 3);
        let d = YuvFormat::from_camera_depth(&c).unwrap();
        assert_eq!(d, fmt(1920, 1080, 16, Chroma::Yuv420));
        assert_eq!(d.frame_bytes(), 1920 * 1080 * 3);
        let mut c400 = c.clone();
        c400.depth_color_space = "YUV400".into();
        let d = YuvFormat::from_camera_depth(&c400).unwrap();
        assert_eq!(d.frame_bytes(), 1920 * 1080 * 2);
        let mut bad = c.clone();
        bad.depth_color_space = "YUV444".into();
        let e = YuvFormat::from_camera_depth(&bad).unwrap_err().to_string();
        assert!(e.contains("cam7") && e.contains("YUV444"), "{e}");
        bad = c.clone();
        bad.resolution = [1919, 1080];
        let e = YuvFormat::from_camera_texture(&bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cam7") && e.contains("1919"), "{e}");
        bad = c;
        bad.bit_depth_depth = 32;
        assert!(YuvFormat::from_camera_depth(&bad).is_err());
    }

    #[test]
    fn write_read_round_trip() {
        let dir = TempDir::new("rt");
        for format in [
            fmt(6, 4, 8, Chroma::Yuv420),
            fmt(6, 4, 10, Chroma::Yuv420),
            fmt(6, 4, 16, Chroma::Yuv420),
            fmt(5, 3, 12, Chroma::Yuv400),
        ] {
            let frames: Vec<_> = (0..3).map(|k| pattern(format, k)).collect();
            let p = dir.join(format!("{}bit_{}.yuv", format.bits, format.chroma.name()));
            write_frames(&p, &frames).unwrap();
            let len = std::fs::metadata(&p).unwrap().len();
            assert_eq!(len, 3 * format.frame_bytes());
            assert_eq!(frame_count(&p, format).unwrap(), 3);
            for k in [2, 0, 1] {
                assert_eq!(read_frame(&p, format, k).unwrap(), frames[k]);
            }
        }
        // Byte layout: 8 bits one byte per sample, 10 bits little-endian pairs, planes Y U V.
        let format = fmt(2, 2, 10, Chroma::Yuv420);
        let frame = YuvFrame {
            format,
            y: vec![1, 2, 3, 0x3ff],
            u: vec![0x201],
            v: vec![5],
        };
        let p = dir.join("layout.yuv");
        write_frames(&p, std::slice::from_ref(&frame)).unwrap();
        assert_eq!(
            std::fs::read(&p).unwrap(),
            [1, 0, 2, 0, 3, 0, 0xff, 3, 1, 2, 5, 0]
        );
        let mut f8 = frame.clone();
        f8.format.bits = 8;
        f8.y[3] = 200;
        f8.u[0] = 128;
        write_frames(&p, &[f8]).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), [1, 2, 3, 200, 128, 5]);
        // Empty file: zero frames.
        write_frames(&p, &[]).unwrap();
        assert_eq!(frame_count(&p, format).unwrap(), 0);
    }

    #[test]
    fn bad_files_name_the_file() {
        let dir = TempDir::new("bad");
        let format = fmt(4, 2, 10, Chroma::Yuv420);
        let p = dir.join("short_clip.yuv");
        write_frames(&p, &[pattern(format, 0), pattern(format, 1)]).unwrap();
        // Truncated: frame 2 would end at 72 bytes, the file has 48.
        let e = read_frame(&p, format, 2).unwrap_err();
        assert!(
            matches!(
                e,
                LfError::Truncated {
                    expected: 72,
                    found: 48,
                    ..
                }
            ),
            "{e}"
        );
        assert_names(&e, &p, &["72", "48"]);
        // Cut one byte: the last frame is truncated and the length is no multiple.
        let mut bytes = std::fs::read(&p).unwrap();
        bytes.pop();
        std::fs::write(&p, &bytes).unwrap();
        assert!(read_frame(&p, format, 0).is_ok());
        let e = read_frame(&p, format, 1).unwrap_err();
        assert!(matches!(e, LfError::Truncated { .. }), "{e}");
        assert_names(&e, &p, &["48", "47"]);
        let e = frame_count(&p, format).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e}");
        assert_names(&e, &p, &["47", "24"]);
        // A sample above 2^10 - 1 in frame 1's V plane.
        bytes.push(0);
        let v_last = 2 * format.frame_bytes() as usize - 2;
        bytes[v_last..].copy_from_slice(&1024u16.to_le_bytes());
        std::fs::write(&p, &bytes).unwrap();
        assert!(read_frame(&p, format, 0).is_ok());
        let e = read_frame(&p, format, 1).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e}");
        assert_names(&e, &p, &["frame 1", "plane V", "1024", "1023"]);
        // Odd width (and height) for 4:2:0.
        let e = read_frame(&p, fmt(3, 2, 10, Chroma::Yuv420), 0).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }), "{e}");
        assert_names(&e, &p, &["width", "even"]);
        let e = frame_count(&p, fmt(4, 5, 10, Chroma::Yuv420)).unwrap_err();
        assert_names(&e, &p, &["height", "even"]);
        let e = frame_count(&p, fmt(4, 2, 17, Chroma::Yuv420)).unwrap_err();
        assert_names(&e, &p, &["bits", "17"]);
        // Missing file.
        let gone = dir.join("missing.yuv");
        let e = read_frame(&gone, format, 0).unwrap_err();
        assert!(matches!(e, LfError::Io { .. }));
        assert_names(&e, &gone, &[]);
        // Writing bad frames fails before touching the file.
        let before = std::fs::read(&p).unwrap();
        let mut big = pattern(format, 0);
        big.u[0] = 2000;
        let e = write_frames(&p, &[big]).unwrap_err();
        assert_names(&e, &p, &["frame 0.U", "2000"]);
        let mut short = pattern(format, 0);
        short.y.pop();
        let e = write_frames(&p, &[pattern(format, 0), short]).unwrap_err();
        assert_names(&e, &p, &["frame 1.Y"]);
        let mut odd = pattern(fmt(3, 2, 8, Chroma::Yuv400), 0);
        odd.format.chroma = Chroma::Yuv420;
        assert_names(&write_frames(&p, &[odd]).unwrap_err(), &p, &["width"]);
        assert_eq!(std::fs::read(&p).unwrap(), before);
    }

    fn solid(rgb: [f32; 3]) -> RgbImage {
        let mut im = RgbImage::new(4, 2);
        for y in 0..2 {
            for x in 0..4 {
                im.set_pixel(x, y, rgb);
            }
        }
        im
    }

    fn yuv_of(rgb: [f32; 3], bits: u32) -> (u16, u16, u16) {
        let f = rgb_to_yuv_frame(&solid(rgb), bits, YuvCoding::default()).unwrap();
        assert!(f.y.iter().all(|&s| s == f.y[0]));
        assert!(f.u.iter().all(|&s| s == f.u[0]) && f.v.iter().all(|&s| s == f.v[0]));
        assert_eq!((f.y.len(), f.u.len()), (8, 2));
        (f.y[0], f.u[0], f.v[0])
    }

    #[test]
    fn bt709_limited_range_exact_values() {
        assert_eq!(yuv_of([0.0; 3], 8), (16, 128, 128));
        assert_eq!(yuv_of([1.0; 3], 8), (235, 128, 128));
        assert_eq!(yuv_of([1.0, 0.0, 0.0], 8), (63, 102, 240));
        assert_eq!(yuv_of([0.0; 3], 10), (64, 512, 512));
        assert_eq!(yuv_of([1.0; 3], 10), (940, 512, 512));
        // Red, 10 bits: Y = 64 + 876 * 0.2126 = 250.24, Cb = 512 - 896 * 0.2126 / 1.8556 =
        // 409.34, Cr = 512 + 896 / 2 = 960.
        assert_eq!(yuv_of([1.0, 0.0, 0.0], 10), (250, 409, 960));
        assert_eq!(yuv_of([0.0; 3], 16), (4096, 32768, 32768));
        assert_eq!(yuv_of([1.0; 3], 16), (60160, 32768, 32768));
        // And back.
        for (rgb, bits) in [
            ([0.0; 3], 10),
            ([1.0; 3], 10),
            ([1.0, 0.0, 0.0], 10),
            ([1.0, 0.0, 0.0], 8),
        ] {
            let back = yuv_frame_to_rgb(
                &rgb_to_yuv_frame(&solid(rgb), bits, YuvCoding::default()).unwrap(),
                YuvCoding::default(),
            );
            let d = back.max_abs_diff(&solid(rgb));
            assert!(
                d < if bits == 8 { 1e-2 } else { 3e-3 },
                "{rgb:?} {bits}: {d}"
            );
        }
        // Grey for YUV400, and the clamping of out-of-range input.
        let grey = YuvFrame::filled(fmt(2, 2, 10, Chroma::Yuv400), 940);
        assert_eq!(
            yuv_frame_to_rgb(&grey, YuvCoding::default()).pixel(1, 1),
            [1.0; 3]
        );
        assert_eq!(yuv_of([2.0, -1.0, f32::NAN], 8), yuv_of([1.0, 0.0, 0.0], 8));
    }

    /// A smooth, colourful test image.
    fn smooth(w: usize, h: usize) -> RgbImage {
        let mut im = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (u, v) = (x as f32 / w as f32, y as f32 / h as f32);
                im.set_pixel(
                    x,
                    y,
                    [
                        0.1 + 0.8 * u,
                        0.5 + 0.4 * (3.0 * v + 2.0 * u).sin(),
                        0.9 - 0.7 * u * v,
                    ],
                );
            }
        }
        im
    }

    #[test]
    fn every_coding_has_its_exact_values_and_round_trips() {
        let coded = |rgb: [f32; 3], bits: u32, coding: YuvCoding| {
            let f = rgb_to_yuv_frame(&solid(rgb), bits, coding).unwrap();
            (f.y[0], f.u[0], f.v[0])
        };
        // JPEG's full-range BT.601: red is (76.245, 84.97, 255.5) before rounding and clamping.
        let jpeg = YuvCoding::BT601_FULL;
        assert_eq!(coded([0.0; 3], 8, jpeg), (0, 128, 128));
        assert_eq!(coded([1.0; 3], 8, jpeg), (255, 128, 128));
        assert_eq!(coded([1.0, 0.0, 0.0], 8, jpeg), (76, 85, 255));
        assert_eq!(coded([0.0, 0.0, 1.0], 8, jpeg), (29, 255, 107));
        // 10-bit full range: Y = 1023 Y', chroma 512 + 1023 P.
        assert_eq!(coded([1.0; 3], 10, jpeg), (1023, 512, 512));
        // BT.2020 limited, 10 bits, green: Y = 64 + 876 * 0.678 = 657.93, Cb = 512 - 896 *
        // 0.678 / 1.8814 = 189.11, Cr = 512 - 896 * 0.678 / 1.4746 = 100.03.
        let uhd = YuvCoding {
            matrix: YuvMatrix::Bt2020,
            range: YuvRange::Limited,
        };
        assert_eq!(coded([0.0, 1.0, 0.0], 10, uhd), (658, 189, 100));
        let im = smooth(96, 64);
        for matrix in [YuvMatrix::Bt601, YuvMatrix::Bt709, YuvMatrix::Bt2020] {
            for range in [YuvRange::Limited, YuvRange::Full] {
                let coding = YuvCoding { matrix, range };
                assert_eq!(coding.to_string().parse::<YuvCoding>(), Ok(coding));
                let frame = rgb_to_yuv_frame(&im, 10, coding).unwrap();
                let psnr = yuv_frame_to_rgb(&frame, coding).psnr(&im);
                assert!(psnr > 40.0, "{coding}: {psnr} dB");
                // Grey stays grey in every coding.
                let grey = solid([0.25; 3]);
                let back = yuv_frame_to_rgb(&rgb_to_yuv_frame(&grey, 16, coding).unwrap(), coding);
                assert!(back.max_abs_diff(&grey) < 1e-4, "{coding}");
            }
        }
    }

    #[test]
    fn codings_parse_from_their_names_and_short_forms() {
        let ok = |s: &str| s.parse::<YuvCoding>().unwrap();
        assert_eq!(ok("BT.709 limited range"), YuvCoding::BT709_LIMITED);
        assert_eq!(YuvCoding::default(), YuvCoding::BT709_LIMITED);
        assert_eq!(YuvCoding::BT709_LIMITED.to_string(), "BT.709 limited range");
        assert_eq!(ok("bt601-full"), YuvCoding::BT601_FULL);
        assert_eq!(ok("601 PC"), YuvCoding::BT601_FULL);
        assert_eq!(ok("bt.2020_tv").matrix, YuvMatrix::Bt2020);
        for bad in [
            "",
            "BT.709",
            "BT.709 limited full",
            "BT.710 limited",
            "rgb full",
        ] {
            let e = bad.parse::<YuvCoding>().unwrap_err();
            assert!(e.contains("BT.601, BT.709 or BT.2020"), "{bad}: {e}");
        }
    }

    /// OpenCV's `COLOR_YUV2BGR` on float samples, as its documentation gives it (BT.601,
    /// full range, delta 0.5): an implementation independent of [`YuvCoding`].
    fn opencv_yuv_to_rgb(y: f64, u: f64, v: f64) -> [f64; 3] {
        [
            y + 1.403 * (v - 0.5),
            y - 0.714 * (v - 0.5) - 0.344 * (u - 0.5),
            y + 1.773 * (u - 0.5),
        ]
    }

    #[test]
    fn opencv_png_of_video_range_samples_is_undone() {
        let im = smooth(96, 64);
        let coding = YuvCoding::BT709_LIMITED;
        let frame = rgb_to_yuv_frame(&im, 10, coding).unwrap();
        let decoded = yuv_frame_to_rgb(&frame, coding);
        // What RVS writes: the samples as fractions of full scale through OpenCV, then 8 bits.
        let max = f64::from(frame.format.max_value());
        let mut png = RgbImage::new(96, 64);
        for y in 0..64 {
            for x in 0..96 {
                let c = (y / 2) * 48 + x / 2;
                let [r, g, b] = opencv_yuv_to_rgb(
                    f64::from(frame.y[y * 96 + x]) / max,
                    f64::from(frame.u[c]) / max,
                    f64::from(frame.v[c]) / max,
                );
                let byte = |c: f64| ((c.clamp(0.0, 1.0) * 255.0).round() / 255.0) as f32;
                png.set_pixel(x, y, [byte(r), byte(g), byte(b)]);
            }
        }
        let naive = png.psnr(&decoded);
        let undone = undo_opencv_yuv_to_rgb(&png, coding, 10);
        let fixed = undone.psnr(&decoded);
        assert!(naive < 30.0, "read as it is: {naive} dB");
        assert!(fixed > 45.0, "undone: {fixed} dB (naive {naive} dB)");
    }

    #[test]
    fn smooth_image_round_trip_psnr() {
        let im = smooth(96, 64);
        let frame = rgb_to_yuv_frame(&im, 10, YuvCoding::default()).unwrap();
        assert!(frame.y.iter().all(|&s| (64..=940).contains(&s)));
        assert!(
            frame
                .u
                .iter()
                .chain(&frame.v)
                .all(|&s| (64..=960).contains(&s))
        );
        let back = yuv_frame_to_rgb(&frame, YuvCoding::default());
        let psnr = back.psnr(&im);
        assert!(psnr > 40.0, "PSNR {psnr} dB");
        // Through a file too.
        let dir = TempDir::new("psnr");
        let p = dir.join("smooth.yuv");
        write_frames(&p, std::slice::from_ref(&frame)).unwrap();
        assert_eq!(read_frame(&p, frame.format, 0).unwrap(), frame);
        // Odd sizes and bad bit depths are refused.
        assert!(rgb_to_yuv_frame(&RgbImage::new(3, 2), 10, YuvCoding::default()).is_err());
        assert!(rgb_to_yuv_frame(&RgbImage::new(4, 2), 0, YuvCoding::default()).is_err());
        assert!(rgb_to_yuv_frame(&RgbImage::new(4, 2), 17, YuvCoding::default()).is_err());
    }

    /// Depth round trip within half a quantisation step of inverse depth.
    fn check_depth_round_trip(bits: u32, far: f64) {
        let (w, h) = (8, 4);
        let cam = camera(w as u32, h as u32, bits, far, true);
        let near = cam.depth_range[0];
        let infinite = crate::mpeg::is_infinite_far(far);
        let top = if infinite { 200.0 } else { 0.9 * far };
        let depth: Vec<f32> = (0..w * h)
            .map(|i| (near * (top / near).powf(i as f64 / (w * h - 1) as f64)) as f32)
            .collect();
        let frame = depth_to_frame(&depth, w, h, &cam).unwrap();
        assert_eq!(frame.format.bits, bits);
        let mid = 1u16 << (bits - 1);
        assert!(frame.u.iter().chain(&frame.v).all(|&s| s == mid));
        assert_eq!(frame.u.len(), (w / 2) * (h / 2));
        let inv_far = if infinite { 0.0 } else { 1.0 / far };
        let step = (1.0 / near - inv_far) / ((1u64 << bits) - 1) as f64;
        let back = frame_to_depth(&frame, &cam);
        for (z, b) in depth.iter().zip(&back) {
            let (z, b) = (f64::from(*z), f64::from(*b));
            // f32 storage adds a relative error of ~1e-7.
            let err = (1.0 / b - 1.0 / z).abs();
            assert!(
                err <= 0.5 * step + 1e-6 / z,
                "{bits} bits far {far}: {z} -> {b} (step {step})"
            );
        }
        // Through a file.
        let dir = TempDir::new("depth");
        let p = dir.join("depth.yuv");
        write_frames(&p, std::slice::from_ref(&frame)).unwrap();
        let fmt = YuvFormat::from_camera_depth(&cam).unwrap();
        assert_eq!(read_frame(&p, fmt, 0).unwrap(), frame);
    }

    #[test]
    fn depth_round_trip() {
        for bits in [10, 16] {
            check_depth_round_trip(bits, 25.0);
            check_depth_round_trip(bits, f64::INFINITY);
            check_depth_round_trip(bits, 1000.0);
        }
    }

    #[test]
    fn depth_invalid_and_infinity() {
        let mut cam = camera(4, 2, 10, f64::INFINITY, true);
        let depth = [0.5, f32::NAN, 0.0, -1.0, f32::INFINITY, 1e9, 1.0, 2.0];
        let frame = depth_to_frame(&depth, 4, 2, &cam).unwrap();
        assert_eq!(frame.y, [1023, 0, 0, 0, 1, 1, 512, 256]);
        let back = frame_to_depth(&frame, &cam);
        assert_eq!(back[0], 0.5);
        assert!(back[1..4].iter().all(|z| z.is_nan()), "{back:?}");
        // The farthest valid level of an infinite far plane: near * 1023.
        assert!((back[4] - 511.5).abs() < 1e-3, "{}", back[4]);
        // Without an invalid level, an invalid depth is an error naming the camera, and level 0
        // is the (infinite) far plane.
        cam.has_invalid_depth = false;
        let e = depth_to_frame(&depth, 4, 2, &cam).unwrap_err().to_string();
        assert!(
            e.contains("cam7") && e.contains("NaN") && e.contains("x 1"),
            "{e}"
        );
        let ok = [0.5, f32::INFINITY, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0];
        let frame = depth_to_frame(&ok, 4, 2, &cam).unwrap();
        assert_eq!(frame.y[1], 0);
        assert_eq!(frame_to_depth(&frame, &cam)[1], f32::INFINITY);
        // YUV400: no chroma planes.
        cam.depth_color_space = "YUV400".into();
        let frame = depth_to_frame(&ok, 4, 2, &cam).unwrap();
        assert!(frame.u.is_empty() && frame.v.is_empty());
        assert_eq!(frame.format.frame_bytes(), 16);
        // Wrong size.
        let e = depth_to_frame(&ok, 2, 4, &cam).unwrap_err().to_string();
        assert!(e.contains("cam7") && e.contains("4x2"), "{e}");
        assert!(depth_to_frame(&ok[..7], 4, 2, &cam).is_err());
    }
}
