//! Readers and writers of light fields and depth maps.
//!
//! | Format | Reads | Writes | What it is |
//! |---|---|---|---|
//! | [`Format::Manifest`] | yes | yes | a folder with `lightfield.json` and one image per view ([`manifest`]) |
//! | [`Format::Packed`] | yes (memory-mapped) | yes | one `.lfvr` file, views stored raw ([`packed`]) |
//! | [`Format::Hci`] | yes | no | an HCI 4D Light Field Benchmark scene folder ([`hci`]) |
//! | [`Format::Lytro`] | yes | no | a folder of decoded Lytro sub-aperture views `NAME_RR_CC.png` ([`lytro`]) |
//!
//! Depth maps (EXR, PFM, 16-bit PNG) are read and written by [`depth`].
//!
//! [`read_light_field`] detects the format ([`detect_format`]) and reads any of them;
//! [`write_light_field`] writes the two writable ones. Every write is atomic (see
//! [`crate::atomic`]): an output is written whole or not at all, and an existing output is only
//! replaced when the caller allows it.
//!
//! # Replacing an existing output
//!
//! A packed file is replaced by one rename of a complete new file over the old one: the path
//! always names the old or the new file.
//!
//! A manifest folder cannot be renamed over a non-empty folder, so replacing one takes two
//! renames: the old folder is moved aside to a temporary sibling, then the complete new folder
//! (assembled in another temporary sibling) is moved in, and the old one is deleted. Between the
//! two renames the path does not exist for an instant (a reader then fails with "not found"), but
//! a reader never sees a half-written folder: whatever folder the path names is complete. A
//! reader that opens the manifest before the swap and the views after it can still mix the two,
//! so do not read a folder while it is being replaced.
//!
//! # Sizes found in files
//!
//! Views of a folder are decoded in parallel (rayon). Readers never trust a size found in a file:
//!
//! - Light-field dimensions go through [`crate::lightfield::check_dimensions`] (each factor) and
//!   [`crate::lightfield::check_payload`] with the real bytes per sample (1 for `u8`, 4 for
//!   `f32`) before the samples are allocated.
//! - For folder formats, the first view's header (only its header) is read and must give the
//!   size that the manifest (or the first view) says before the buffer for all views is
//!   reserved. The buffer is reserved without being written (no page of it is committed up
//!   front) and filled view by view as views decode, so a wrong size or a corrupt view fails
//!   having committed only the views decoded so far and one view-sized buffer per thread.
//! - A single image's decoded size is bounded by its file's length before its decoder allocates:
//!   a PNG decodes to at most 1032 times its file (deflate's limit), an EXR layer to at most 2048
//!   times (`PNG_MAX_RATIO` and `EXR_MAX_RATIO` in `views.rs` give the reasoning). EXR views and
//!   depth maps decode only the channels they use, straight into the caller's buffer.
//! - Projection and calibration are validated on read (finite numbers, sane ranges, positive
//!   focal lengths; see `check_projection_and_calibration`).
//!
//! A manifest and `parameters.cfg` are read whole after their length has been checked against a
//! limit; a packed file is mapped, and its header length is checked against a limit and the file;
//! a PFM depth map is read whole (its real length, which then bounds the size its header claims).
//! Every error names the file or folder and, for a bad value, the field and what was expected.
//!
//! # View images
//!
//! Folder formats accept, for every view, an 8-bit PNG (RGB, RGBA, grey or grey + alpha; alpha is
//! dropped, grey is replicated to RGB), a 16-bit PNG of the same colour types (`level / 65535`) or
//! an OpenEXR file (channels `R`, `G`, `B`, or a single `Y` / single channel replicated to RGB; half,
//! float or uint samples; the first flat layer that has them is read, and only those channels).
//! The file's signature decides, not its extension. See [`read_view_image`].

mod decode;
pub mod depth;
pub(crate) mod fs;
pub mod hci;
pub mod lytro;
pub mod manifest;
pub mod packed;
mod views;

pub(crate) use crate::lightfield::check_projection_and_calibration;
#[cfg(test)]
use decode::probe_first_view;
pub(crate) use decode::{decode_folder_views, decode_views};
pub(crate) use fs::{alloc, read_small_file, read_up_to, reserve, safe_relative_path};

pub use depth::{DEFAULT_PNG_SCALE, read_depth, write_depth};
pub use hci::read_hci_dir;
pub use lytro::read_lytro_dir;
pub use manifest::{MANIFEST_FILE, read_manifest_dir, write_manifest_dir};
pub use packed::{
    PACKED_EXTENSION, PACKED_MAGIC, PackedCheck, read_packed, verify_packed, write_packed,
};

use crate::error::{LfError, Result};
use crate::image::RgbImage;
use crate::lightfield::{AngularGrid, LightField, ViewData, check_dimensions, check_payload};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The light-field storage formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// A folder with `lightfield.json` and one image per view (read and write), see [`manifest`].
    Manifest,
    /// An HCI 4D Light Field Benchmark scene folder (read only), see [`hci`].
    Hci,
    /// A folder of Lytro sub-aperture views `NAME_RR_CC.png` (read only), see [`lytro`].
    Lytro,
    /// A packed, memory-mappable `.lfvr` file (read and write), see [`packed`].
    Packed,
}

impl Format {
    /// Every format, in detection order.
    pub const ALL: [Format; 4] = [Self::Packed, Self::Manifest, Self::Hci, Self::Lytro];

    /// The lower-case name (`manifest`, `hci`, `lytro`, `packed`), as accepted by [`str::parse`].
    pub const fn name(self) -> &'static str {
        match self {
            Self::Manifest => "manifest",
            Self::Hci => "hci",
            Self::Lytro => "lytro",
            Self::Packed => "packed",
        }
    }

    /// Whether [`write_light_field`] can write this format.
    pub const fn is_writable(self) -> bool {
        matches!(self, Self::Manifest | Self::Packed)
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Format {
    type Err = LfError;

    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|f| f.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                LfError::Invalid(format!(
                    "unknown light-field format `{s}`: expected one of manifest, packed, hci, lytro"
                ))
            })
    }
}

/// The sample type of a light field's views: 8-bit or 32-bit float (JSON `"u8"` / `"f32"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleType {
    /// 8-bit samples, `0..=255` meaning `0..=1`.
    U8,
    /// 32-bit float samples.
    F32,
}

impl SampleType {
    /// The JSON name (`u8` or `f32`).
    pub const fn name(self) -> &'static str {
        match self {
            Self::U8 => "u8",
            Self::F32 => "f32",
        }
    }

    /// Bytes per sample.
    pub const fn bytes(self) -> usize {
        match self {
            Self::U8 => 1,
            Self::F32 => 4,
        }
    }

    /// The sample type of stored views.
    pub fn of(views: &ViewData) -> Self {
        match views {
            ViewData::U8(_) => Self::U8,
            ViewData::F32(_) => Self::F32,
        }
    }
}

/// The interleaved RGB samples of one decoded view image.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewSamples {
    /// From an 8-bit PNG.
    U8(Vec<u8>),
    /// From a 16-bit PNG (`level / 65535`) or an EXR file.
    F32(Vec<f32>),
}

impl ViewSamples {
    /// Number of samples (`width * height * 3`).
    pub fn len(&self) -> usize {
        match self {
            Self::U8(v) => v.len(),
            Self::F32(v) => v.len(),
        }
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Decodes one view image (PNG or EXR, see the [module docs](self#view-images)) to interleaved
/// RGB: returns `(width, height, samples)`. 8-bit PNGs give [`ViewSamples::U8`], 16-bit PNGs and
/// EXR files [`ViewSamples::F32`].
pub fn read_view_image(path: &Path) -> Result<(usize, usize, ViewSamples)> {
    let view = views::open_view(path)?;
    let (w, h) = (view.width(), view.height());
    let sample = if view.is_8bit() {
        SampleType::U8
    } else {
        SampleType::F32
    };
    check_dimensions(path, AngularGrid::new(1, 1), w, h)?;
    check_payload(path, AngularGrid::new(1, 1), w, h, sample.bytes())?;
    let n = w * h * 3;
    if sample == SampleType::U8 {
        let mut out = alloc::<u8>(path, n)?;
        view.decode_u8(&mut out)?;
        Ok((w, h, ViewSamples::U8(out)))
    } else {
        let mut out = alloc::<f32>(path, n)?;
        view.decode_f32(&mut out)?;
        Ok((w, h, ViewSamples::F32(out)))
    }
}

/// An image file (PNG of any bit depth or colour type, or EXR) as RGB in `0..1` (EXR samples as
/// stored): for comparing images ([`crate::metrics`]).
pub fn read_rgb_image(path: &Path) -> Result<RgbImage> {
    let (w, h, samples) = read_view_image(path)?;
    match samples {
        ViewSamples::U8(v) => Ok(RgbImage::from_rgb8(w, h, &v)),
        ViewSamples::F32(v) => RgbImage::from_data(w, h, v),
    }
}

/// Writes an RGB image as a float EXR (`R`, `G`, `B` channels, lossless), atomically.
pub fn write_rgb_exr(path: &Path, img: &RgbImage) -> Result<()> {
    views::write_exr_rgb(path, img.width, img.height, &img.data)
}

/// A mask image (e.g. a coverage mask from `lfvr synth --mask` or `lfvr select --masks`): a
/// pixel is in the mask where its first channel is at least one half.
pub fn read_mask_image(path: &Path) -> Result<(usize, usize, Vec<bool>)> {
    let img = read_rgb_image(path)?;
    let mask = img.data.chunks_exact(3).map(|p| p[0] >= 0.5).collect();
    Ok((img.width, img.height, mask))
}

/// Which format `path` holds.
///
/// In this order: a file starting with [`PACKED_MAGIC`] is [`Format::Packed`]; a file named
/// `lightfield.json`, or a folder containing one, is [`Format::Manifest`]; a folder containing
/// `input_Cam000.png` is [`Format::Hci`]; a folder containing files named `NAME_RR_CC.png` is
/// [`Format::Lytro`]. A folder with both of the last two is an error that names both layouts
/// (one stray file must not hide the other layout's views); anything else is an error that
/// lists what was looked for.
pub fn detect_format(path: &Path) -> Result<Format> {
    let meta = std::fs::metadata(path).map_err(|e| LfError::io(path, e))?;
    if meta.is_file() {
        let mut magic = [0u8; 8];
        let mut file = fs::open_regular(path)?;
        let got = read_up_to(&mut file, &mut magic).map_err(|e| LfError::io(path, e))?;
        if got == magic.len() && &magic == PACKED_MAGIC {
            return Ok(Format::Packed);
        }
        if path.file_name().is_some_and(|n| n == MANIFEST_FILE) {
            return Ok(Format::Manifest);
        }
        return Err(LfError::decode(
            path,
            format!(
                "not a light field: a packed file starts with {:?} and a manifest is named \
                 `{MANIFEST_FILE}`",
                String::from_utf8_lossy(PACKED_MAGIC)
            ),
        ));
    }
    if path.join(MANIFEST_FILE).is_file() {
        return Ok(Format::Manifest);
    }
    let hci = path.join(hci::FIRST_VIEW).is_file();
    let lytro = lytro::has_lytro_views(path)?;
    match (hci, lytro) {
        (true, true) => {
            return Err(LfError::decode(
                path,
                format!(
                    "ambiguous folder: it holds `{}` (an HCI benchmark folder) and                      `NAME_RR_CC.png` files (a Lytro folder); remove the files of the layout                      it is not",
                    hci::FIRST_VIEW
                ),
            ));
        }
        (true, false) => return Ok(Format::Hci),
        (false, true) => return Ok(Format::Lytro),
        (false, false) => {}
    }
    Err(LfError::decode(
        path,
        format!(
            "no light field found: looked for `{MANIFEST_FILE}` (manifest folder), `{}` (HCI \
             benchmark folder) and `NAME_RR_CC.png` files (Lytro folder); a packed light field \
             is a single `.{PACKED_EXTENSION}` file",
            hci::FIRST_VIEW
        ),
    ))
}

/// The suite's content checksum: 64-bit FNV-1a over the bytes taken as little-endian 64-bit
/// words (the last word zero-padded) and then the length, so every byte counts and the hash runs
/// at several GB/s. Packed files store it per view; caches key on it.
pub fn checksum(bytes: &[u8]) -> u64 {
    const PRIME: u64 = 0x100000001b3;
    let mut h = 0xcbf29ce484222325u64;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        h = (h ^ u64::from_le_bytes(w.try_into().expect("8 bytes"))).wrapping_mul(PRIME);
    }
    let mut tail = [0u8; 8];
    tail[..words.remainder().len()].copy_from_slice(words.remainder());
    h = (h ^ u64::from_le_bytes(tail)).wrapping_mul(PRIME);
    (h ^ bytes.len() as u64).wrapping_mul(PRIME)
}

/// Reads a light field of any [`Format`] (see [`detect_format`]).
pub fn read_light_field(path: &Path) -> Result<LightField> {
    match detect_format(path)? {
        Format::Packed => read_packed(path),
        Format::Manifest => {
            if path.is_file() {
                let dir = path
                    .parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .unwrap_or(Path::new("."));
                read_manifest_dir(dir)
            } else {
                read_manifest_dir(path)
            }
        }
        Format::Hci => read_hci_dir(path),
        Format::Lytro => read_lytro_dir(path),
    }
}

/// Writes `lf` to `path` as a [`Format::Manifest`] folder or a [`Format::Packed`] file.
///
/// An existing output is replaced only when `overwrite` is set. A packed file is replaced by one
/// atomic rename (the path names the old or the new file); a manifest folder by two renames, so
/// for an instant the path does not exist, but a reader never sees a half-written folder (see
/// [Replacing an existing output](self#replacing-an-existing-output)). [`Format::Hci`] and
/// [`Format::Lytro`] are read-only formats.
pub fn write_light_field(
    path: &Path,
    lf: &LightField,
    format: Format,
    overwrite: bool,
) -> Result<()> {
    match format {
        Format::Manifest => write_manifest_dir(path, lf, overwrite),
        Format::Packed => {
            if !overwrite && path.exists() {
                return Err(LfError::io(
                    path,
                    std::io::Error::new(
                        std::io::ErrorKind::AlreadyExists,
                        "output file exists (pass --force / overwrite to replace it)",
                    ),
                ));
            }
            write_packed(path, lf)
        }
        Format::Hci | Format::Lytro => Err(LfError::field(
            path,
            "format",
            format!("a writable format (manifest or packed); {format} is a read-only format"),
        )),
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    //! Synthetic light fields and the reservation probe of the io tests (temporary folders are
    //! `crate::test_support::TempDir`).

    use super::*;
    use crate::lightfield::{Calibration, DepthKind, DepthMap, Projection};
    thread_local! {
        /// The largest reservation (bytes) made by [`super::reserve`] on this thread.
        static LARGEST_RESERVATION: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
    }

    pub(crate) fn note_reservation(bytes: usize) {
        LARGEST_RESERVATION.with(|c| c.set(c.get().max(bytes)));
    }

    /// The largest reservation on this thread since the last call (which resets it).
    pub fn take_largest_reservation() -> usize {
        LARGEST_RESERVATION.with(|c| c.replace(0))
    }

    pub use crate::test_support::TempDir;

    /// A deterministic 8-bit RGB pattern value for view `(u, v)`, pixel `(x, y)`, channel `c`.
    pub fn pattern(u: usize, v: usize, x: usize, y: usize, c: usize) -> u8 {
        ((u * 37 + v * 91 + x * 13 + y * 7 + c * 71) % 256) as u8
    }

    pub fn u8_field(grid: AngularGrid, w: usize, h: usize) -> LightField {
        LightField::from_u8_views(
            grid,
            w,
            h,
            Projection::Perspective {
                focal_px: [20.5, 20.5],
                principal_px: [w as f64 / 2.0, h as f64 / 2.0],
            },
            Calibration::InverseDepth {
                scale_px_m: -3.25,
                offset_px: 0.125,
            },
            |u, v| {
                let mut out = Vec::with_capacity(w * h * 3);
                for y in 0..h {
                    for x in 0..w {
                        for c in 0..3 {
                            out.push(pattern(u, v, x, y, c));
                        }
                    }
                }
                out
            },
        )
        .unwrap()
    }

    pub fn f32_field(grid: AngularGrid, w: usize, h: usize) -> LightField {
        let n = grid.len() * w * h * 3;
        let data: Vec<f32> = (0..n)
            .map(|i| match i % 97 {
                0 => 1e6,
                1 => -0.25,
                k => k as f32 / 37.0,
            })
            .collect();
        LightField::new(
            grid,
            w,
            h,
            Projection::full_equirect(),
            Calibration::EpipolarSlope { focal_length: 0.05 },
            ViewData::F32(data.into()),
            None,
        )
        .unwrap()
    }

    pub fn depth_with_specials(w: usize, h: usize, kind: DepthKind) -> DepthMap {
        let values = (0..w * h)
            .map(|i| match i % 11 {
                3 => f32::NAN,
                5 if kind == DepthKind::Distance => f32::INFINITY,
                _ => 0.5 + i as f32 * 0.25,
            })
            .collect();
        DepthMap::new(w, h, values, kind).unwrap()
    }

    /// Bitwise equality that treats NaN == NaN.
    pub fn same_f32(a: &[f32], b: &[f32]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x.is_nan() && y.is_nan()) || x == y)
    }

    pub fn assert_same_views(a: &LightField, b: &LightField) {
        assert_eq!(a.grid(), b.grid());
        assert_eq!((a.width(), a.height()), (b.width(), b.height()));
        match (a.views(), b.views()) {
            (ViewData::U8(x), ViewData::U8(y)) => assert!(x.as_slice() == y.as_slice()),
            (ViewData::F32(x), ViewData::F32(y)) => {
                assert!(same_f32(x.as_slice(), y.as_slice()))
            }
            _ => panic!("sample types differ"),
        }
    }

    /// Writes an 8-bit RGB PNG.
    pub fn write_png_rgb(path: &Path, w: usize, h: usize, rgb: &[u8]) {
        crate::image::save_rgb8_png(path, w, h, rgb).unwrap();
    }

    pub fn crc32(data: &[u8]) -> u32 {
        let mut crc = 0xffff_ffffu32;
        for &b in data {
            crc ^= b as u32;
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0xedb8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    /// A PNG whose IHDR claims `w x h` pixels of `colour_type` (2 = RGB, 0 = grey) and
    /// `bit_depth`, followed by a tiny IDAT and IEND: a valid header for a few dozen bytes.
    pub fn png_header_only(w: u32, h: u32, colour_type: u8, bit_depth: u8) -> Vec<u8> {
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut chunk = |kind: &[u8], data: &[u8]| {
            let mut body = kind.to_vec();
            body.extend_from_slice(data);
            png.extend_from_slice(&(data.len() as u32).to_be_bytes());
            png.extend_from_slice(&body);
            png.extend_from_slice(&crc32(&body).to_be_bytes());
        };
        let mut ihdr = w.to_be_bytes().to_vec();
        ihdr.extend_from_slice(&h.to_be_bytes());
        ihdr.extend_from_slice(&[bit_depth, colour_type, 0, 0, 0]);
        chunk(b"IHDR", &ihdr);
        chunk(
            b"IDAT",
            &[0x78, 0x01, 0x01, 0x00, 0x00, 0xff, 0xff, 0, 0, 0, 1],
        );
        chunk(b"IEND", &[]);
        png
    }

    /// Rewrites the `dataWindow` of an EXR file written by this crate to `0..w x 0..h` pixels
    /// (the pixel data stays as it was).
    pub fn patch_exr_data_window(path: &Path, w: i32, h: i32) {
        let mut bytes = std::fs::read(path).unwrap();
        let key = b"dataWindow\0box2i\0";
        let at = bytes
            .windows(key.len())
            .position(|win| win == key)
            .expect("dataWindow attribute")
            + key.len()
            + 4;
        for (i, v) in [0i32, 0, w - 1, h - 1].into_iter().enumerate() {
            bytes[at + 4 * i..at + 4 * i + 4].copy_from_slice(&v.to_le_bytes());
        }
        std::fs::write(path, bytes).unwrap();
    }

    /// Asserts that `err` displays a message containing `needle`.
    pub fn assert_msg(err: &LfError, needle: &str) {
        let msg = err.to_string();
        assert!(
            msg.contains(needle),
            "message {msg:?} should contain {needle:?}"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::*;
    use super::*;
    use crate::lightfield::{Calibration, Projection};

    #[test]
    fn detect_and_dispatch_every_format() {
        let t = TempDir::new("detect");
        let lf = u8_field(AngularGrid::new(2, 2), 4, 3);

        let m = t.join("manifest");
        write_light_field(&m, &lf, Format::Manifest, false).unwrap();
        assert_eq!(detect_format(&m).unwrap(), Format::Manifest);
        assert_eq!(
            detect_format(&m.join(MANIFEST_FILE)).unwrap(),
            Format::Manifest
        );
        assert_same_views(&read_light_field(&m).unwrap(), &lf);
        assert_same_views(&read_light_field(&m.join(MANIFEST_FILE)).unwrap(), &lf);

        let p = t.join("field.lfvr");
        write_light_field(&p, &lf, Format::Packed, false).unwrap();
        assert_eq!(detect_format(&p).unwrap(), Format::Packed);
        assert_same_views(&read_light_field(&p).unwrap(), &lf);
        // Not overwritten without permission; overwritten with it.
        let e = write_light_field(&p, &lf, Format::Packed, false).unwrap_err();
        assert!(matches!(e, LfError::Io { .. }));
        assert_msg(&e, "field.lfvr");
        write_light_field(&p, &lf, Format::Packed, true).unwrap();

        let h = t.join("hci");
        std::fs::create_dir_all(&h).unwrap();
        for i in 0..4 {
            write_png_rgb(&h.join(format!("input_Cam{i:03}.png")), 2, 2, &[9; 12]);
        }
        assert_eq!(detect_format(&h).unwrap(), Format::Hci);
        assert_eq!(read_light_field(&h).unwrap().grid(), AngularGrid::new(2, 2));

        let l = t.join("lytro");
        std::fs::create_dir_all(&l).unwrap();
        for r in 1..=2 {
            for c in 1..=3 {
                write_png_rgb(&l.join(format!("img_{r:02}_{c:02}.png")), 2, 2, &[9; 12]);
            }
        }
        assert_eq!(detect_format(&l).unwrap(), Format::Lytro);
        assert_eq!(read_light_field(&l).unwrap().grid(), AngularGrid::new(3, 2));
        // One stray HCI view in the Lytro folder: neither layout is guessed.
        write_png_rgb(&l.join(hci::FIRST_VIEW), 2, 2, &[9; 12]);
        let e = detect_format(&l).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }));
        assert_msg(&e, "ambiguous");
        assert_msg(&e, "input_Cam000.png");
        assert_msg(&e, "NAME_RR_CC.png");

        let empty = t.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let e = detect_format(&empty).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }));
        assert_msg(&e, "empty");
        assert_msg(&e, "lightfield.json");
        assert_msg(&e, "input_Cam000.png");
        assert_msg(&e, "NAME_RR_CC.png");

        let other = t.join("notes.txt");
        std::fs::write(&other, b"hello").unwrap();
        let e = detect_format(&other).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }));
        assert_msg(&e, "notes.txt");

        let e = detect_format(&t.join("missing")).unwrap_err();
        assert!(matches!(e, LfError::Io { .. }));
        assert_msg(&e, "missing");
    }

    #[test]
    fn read_only_formats_are_not_written() {
        let t = TempDir::new("readonly");
        let lf = u8_field(AngularGrid::new(2, 1), 2, 2);
        for f in [Format::Hci, Format::Lytro] {
            let out = t.join("out");
            let e = write_light_field(&out, &lf, f, true).unwrap_err();
            assert!(matches!(e, LfError::Field { .. }));
            assert_msg(&e, "out");
            assert_msg(&e, "read-only");
            assert!(!out.exists());
        }
    }

    #[test]
    fn format_names_round_trip() {
        for f in Format::ALL {
            assert_eq!(f.name().parse::<Format>().unwrap(), f);
            assert_eq!(f.to_string(), f.name());
        }
        assert!("tiff".parse::<Format>().is_err());
        assert!(Format::Manifest.is_writable() && !Format::Hci.is_writable());
    }

    #[test]
    fn view_images_decode_every_colour_type() {
        use image::ImageEncoder;
        let t = TempDir::new("views");
        let write = |name: &str, bytes: &[u8], ct: image::ExtendedColorType| {
            let p = t.join(name);
            let mut out = Vec::new();
            image::codecs::png::PngEncoder::new(&mut out)
                .write_image(bytes, 2, 1, ct)
                .unwrap();
            std::fs::write(&p, out).unwrap();
            p
        };
        let p = write(
            "rgba.png",
            &[1, 2, 3, 4, 5, 6, 7, 8],
            image::ExtendedColorType::Rgba8,
        );
        assert_eq!(
            read_view_image(&p).unwrap(),
            (2, 1, ViewSamples::U8(vec![1, 2, 3, 5, 6, 7]))
        );
        let p = write("grey.png", &[10, 20], image::ExtendedColorType::L8);
        assert_eq!(
            read_view_image(&p).unwrap(),
            (2, 1, ViewSamples::U8(vec![10, 10, 10, 20, 20, 20]))
        );
        let p = write("la.png", &[10, 99, 20, 99], image::ExtendedColorType::La8);
        assert_eq!(
            read_view_image(&p).unwrap().2,
            ViewSamples::U8(vec![10, 10, 10, 20, 20, 20])
        );
        let levels: [u16; 2] = [0, 65535];
        let bytes: Vec<u8> = levels.iter().flat_map(|l| l.to_ne_bytes()).collect();
        let p = write("grey16.png", &bytes, image::ExtendedColorType::L16);
        assert_eq!(
            read_view_image(&p).unwrap().2,
            ViewSamples::F32(vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
        );
        let rgb16: [u16; 6] = [65535, 0, 32768, 0, 65535, 0];
        let bytes: Vec<u8> = rgb16.iter().flat_map(|l| l.to_ne_bytes()).collect();
        let p = write("rgb16.png", &bytes, image::ExtendedColorType::Rgb16);
        match read_view_image(&p).unwrap().2 {
            ViewSamples::F32(v) => {
                assert_eq!(v[0], 1.0);
                assert!((v[2] - 32768.0 / 65535.0).abs() < 1e-7);
            }
            other => panic!("{other:?}"),
        }
        // EXR views (written by the manifest writer) decode to f32.
        let p = t.join("v.exr");
        views::write_exr_rgb(&p, 2, 1, &[0.5, f32::NAN, -1.0, 2.0, 3.0, 4.0]).unwrap();
        match read_view_image(&p).unwrap() {
            (2, 1, ViewSamples::F32(v)) => {
                assert!(same_f32(&v, &[0.5, f32::NAN, -1.0, 2.0, 3.0, 4.0]))
            }
            other => panic!("{other:?}"),
        }
        // A single-channel EXR is grey.
        let p = t.join("y.exr");
        views::write_exr_single(&p, 2, 1, "Y", &[0.25, 0.75]).unwrap();
        assert_eq!(
            read_view_image(&p).unwrap().2,
            ViewSamples::F32(vec![0.25, 0.25, 0.25, 0.75, 0.75, 0.75])
        );
    }

    #[test]
    fn corrupt_view_images_fail_with_the_file_name() {
        let t = TempDir::new("corrupt");
        let p = t.join("broken.png");
        let mut bytes = Vec::new();
        {
            use image::ImageEncoder;
            image::codecs::png::PngEncoder::new(&mut bytes)
                .write_image(&[7u8; 4 * 4 * 3], 4, 4, image::ExtendedColorType::Rgb8)
                .unwrap();
        }
        let len = bytes.len();
        for b in &mut bytes[len / 2..len - 12] {
            *b ^= 0x5a;
        }
        std::fs::write(&p, &bytes).unwrap();
        let e = read_view_image(&p).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "broken.png");

        let p = t.join("garbage.png");
        std::fs::write(&p, b"this is not an image at all").unwrap();
        let e = read_view_image(&p).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "garbage.png");

        let p = t.join("half.png");
        std::fs::write(&p, &bytes[..20]).unwrap();
        let e = read_view_image(&p).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "half.png");

        let p = t.join("broken.exr");
        views::write_exr_rgb(&p, 3, 3, &[0.5; 27]).unwrap();
        let mut bytes = std::fs::read(&p).unwrap();
        bytes.truncate(bytes.len() - 20);
        std::fs::write(&p, &bytes).unwrap();
        let e = read_view_image(&p).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "broken.exr");
    }

    #[test]
    fn absurd_png_header_is_rejected_before_allocating() {
        let t = TempDir::new("absurd-png");
        // A valid PNG signature and IHDR claiming 100000 x 100000 pixels, no data.
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut ihdr = b"IHDR".to_vec();
        ihdr.extend_from_slice(&100_000u32.to_be_bytes());
        ihdr.extend_from_slice(&100_000u32.to_be_bytes());
        ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
        png.extend_from_slice(&13u32.to_be_bytes());
        png.extend_from_slice(&ihdr);
        png.extend_from_slice(&crc32(&ihdr).to_be_bytes());
        let p = t.join("huge.png");
        std::fs::write(&p, &png).unwrap();
        let e = read_view_image(&p).unwrap_err();
        assert!(
            matches!(e, LfError::TooLarge { .. } | LfError::Decode { .. }),
            "{e:?}"
        );
        assert_msg(&e, "huge.png");
    }

    #[test]
    fn png_claiming_more_than_its_file_can_hold_is_rejected_before_decoding() {
        let t = TempDir::new("ratio-png");
        // 20000 x 20000 RGB is 1.2 GB of pixels; the file has a few dozen bytes, and deflate
        // cannot expand a byte to more than 1032.
        let p = t.join("bomb.png");
        std::fs::write(&p, png_header_only(20_000, 20_000, 2, 8)).unwrap();
        take_largest_reservation();
        let e = read_view_image(&p).unwrap_err();
        assert!(matches!(e, LfError::TooLarge { .. }), "{e:?}");
        assert_msg(&e, "bomb.png");
        assert_msg(&e, "1032");
        assert!(take_largest_reservation() < 1 << 20);
        // A real PNG at a high but possible ratio still reads.
        let p = t.join("flat.png");
        write_png_rgb(&p, 256, 256, &vec![7; 256 * 256 * 3]);
        assert_eq!(read_view_image(&p).unwrap().0, 256);
    }

    #[test]
    fn exr_claiming_more_than_its_file_can_hold_is_rejected_before_decoding() {
        let t = TempDir::new("ratio-exr");
        let p = t.join("bomb.exr");
        views::write_exr_rgb(&p, 2, 1, &[0.5; 6]).unwrap();
        let file_len = std::fs::metadata(&p).unwrap().len();
        // The header now claims 30000 x 30000 float RGB pixels (10.8 GB) for a tiny file.
        patch_exr_data_window(&p, 30_000, 30_000);
        take_largest_reservation();
        let e = read_view_image(&p).unwrap_err();
        match &e {
            LfError::TooLarge { value, limit, .. } => {
                assert_eq!(*value, 30_000 * 30_000 * 12);
                assert_eq!(*limit, views::EXR_MAX_RATIO * file_len);
            }
            other => panic!("{other:?}"),
        }
        assert_msg(&e, "bomb.exr");
        assert!(take_largest_reservation() < 1 << 20);
        // The same for a depth map.
        let p = t.join("bomb-depth.exr");
        views::write_exr_single(&p, 2, 1, "Z", &[1.0, 2.0]).unwrap();
        patch_exr_data_window(&p, 40_000, 40_000);
        let e = read_depth(&p, crate::lightfield::DepthKind::Distance, 1.0).unwrap_err();
        assert!(matches!(e, LfError::TooLarge { .. }), "{e:?}");
        assert_msg(&e, "bomb-depth.exr");
    }

    #[test]
    fn exr_views_read_only_the_colour_channels() {
        let t = TempDir::new("exr-channels");
        let p = t.join("extra.exr");
        views::write_exr_planes(
            &p,
            2,
            1,
            vec![
                ("A", vec![9.0, 9.0]),
                ("B", vec![0.3, 0.6]),
                ("G", vec![0.2, 0.5]),
                ("R", vec![0.1, 0.4]),
                ("depth", vec![7.0, 8.0]),
            ],
        )
        .unwrap();
        assert_eq!(
            read_view_image(&p).unwrap(),
            (2, 1, ViewSamples::F32(vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6]))
        );
        // Neither RGB nor Y nor a single channel.
        let p = t.join("xy.exr");
        views::write_exr_planes(&p, 2, 1, vec![("X", vec![0.0; 2]), ("W", vec![0.0; 2])]).unwrap();
        let e = read_view_image(&p).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "xy.exr");
        assert_msg(&e, "R, G and B");
    }

    #[test]
    fn first_view_payload_is_checked_with_its_sample_size() {
        use image::ImageEncoder;
        let t = TempDir::new("probe-f32");
        // A 16-bit view: f32 samples, 4 bytes each. 64 x 64 views of 1024 x 1025 RGB pixels are
        // 12.9 GB as bytes (under the 48 GiB limit) but 51.6 GB as floats (over it).
        let (w, h) = (1024u32, 1025u32);
        let levels: Vec<u8> = (0..w * h)
            .flat_map(|i| ((i.wrapping_mul(2_654_435_761) >> 16) as u16).to_ne_bytes())
            .collect();
        let p = t.join("input_Cam000.png");
        let mut bytes = Vec::new();
        image::codecs::png::PngEncoder::new(&mut bytes)
            .write_image(&levels, w, h, image::ExtendedColorType::L16)
            .unwrap();
        std::fs::write(&p, bytes).unwrap();
        let grid = AngularGrid::new(64, 64);
        let e = probe_first_view(&p, grid).unwrap_err();
        assert!(matches!(e, LfError::TooLarge { .. }), "{e:?}");
        assert_msg(&e, "input_Cam000.png");
        assert_msg(&e, "sample bytes");
        assert_eq!(
            probe_first_view(&p, AngularGrid::new(16, 16)).unwrap(),
            (1024, 1025, SampleType::F32)
        );
    }

    #[test]
    fn projection_and_calibration_are_validated() {
        let p = Path::new("lightfield.json");
        let ok =
            |proj: &Projection, cal: &Calibration| check_projection_and_calibration(p, proj, cal);
        let equi = |h: [f64; 2], v: [f64; 2]| Projection::Equirect {
            hor_range_deg: h,
            ver_range_deg: v,
        };
        let persp = |f: [f64; 2], c: [f64; 2]| Projection::Perspective {
            focal_px: f,
            principal_px: c,
        };
        let unc = Calibration::Uncalibrated;
        for (proj, cal) in [
            (Projection::full_equirect(), unc.clone()),
            (equi([0.0, 360.0], [-30.0, 30.0]), unc.clone()),
            (equi([-360.0, -10.0], [0.0, 180.0]), unc.clone()),
            (persp([1.0, 2.0], [-5.0, 1e6]), unc.clone()),
            (
                Projection::Planar,
                Calibration::EpipolarSlope { focal_length: -0.5 },
            ),
            (
                Projection::Planar,
                Calibration::InverseDepth {
                    scale_px_m: -3.0,
                    offset_px: 0.0,
                },
            ),
        ] {
            assert!(ok(&proj, &cal).is_ok(), "{proj:?} {cal:?}");
        }
        let nan = f64::NAN;
        let inf = f64::INFINITY;
        for (proj, cal, field) in [
            (
                equi([180.0, -180.0], [-90.0, 90.0]),
                unc.clone(),
                "projection.hor_range_deg",
            ),
            (
                equi([10.0, 10.0], [-90.0, 90.0]),
                unc.clone(),
                "projection.hor_range_deg",
            ),
            (
                equi([-400.0, 0.0], [-90.0, 90.0]),
                unc.clone(),
                "projection.hor_range_deg",
            ),
            (
                equi([-180.0, 270.0], [-90.0, 90.0]),
                unc.clone(),
                "projection.hor_range_deg",
            ),
            (
                equi([nan, 180.0], [-90.0, 90.0]),
                unc.clone(),
                "projection.hor_range_deg",
            ),
            (
                equi([-180.0, inf], [-90.0, 90.0]),
                unc.clone(),
                "projection.hor_range_deg",
            ),
            (
                equi([-180.0, 180.0], [-100.0, 100.0]),
                unc.clone(),
                "projection.ver_range_deg",
            ),
            (
                equi([-180.0, 180.0], [90.0, -90.0]),
                unc.clone(),
                "projection.ver_range_deg",
            ),
            (
                equi([-180.0, 180.0], [0.0, 400.0]),
                unc.clone(),
                "projection.ver_range_deg",
            ),
            (
                equi([-180.0, 180.0], [0.0, nan]),
                unc.clone(),
                "projection.ver_range_deg",
            ),
            (
                persp([0.0, 2.0], [0.0, 0.0]),
                unc.clone(),
                "projection.focal_px",
            ),
            (
                persp([2.0, -1.0], [0.0, 0.0]),
                unc.clone(),
                "projection.focal_px",
            ),
            (
                persp([nan, 2.0], [0.0, 0.0]),
                unc.clone(),
                "projection.focal_px",
            ),
            (
                persp([2.0, 2.0], [inf, 0.0]),
                unc.clone(),
                "projection.principal_px",
            ),
            (
                Projection::Planar,
                Calibration::EpipolarSlope { focal_length: 0.0 },
                "calibration.focal_length",
            ),
            (
                Projection::Planar,
                Calibration::EpipolarSlope { focal_length: nan },
                "calibration.focal_length",
            ),
            (
                Projection::Planar,
                Calibration::InverseDepth {
                    scale_px_m: inf,
                    offset_px: 0.0,
                },
                "calibration.scale_px_m",
            ),
            (
                Projection::Planar,
                Calibration::InverseDepth {
                    scale_px_m: 1.0,
                    offset_px: nan,
                },
                "calibration.offset_px",
            ),
            // Finite but absurd: every slope would be infinite.
            (
                Projection::Planar,
                Calibration::InverseDepth {
                    scale_px_m: -1e300,
                    offset_px: 0.0,
                },
                "calibration.scale_px_m",
            ),
            (
                Projection::Planar,
                Calibration::EpipolarSlope {
                    focal_length: 1e300,
                },
                "calibration.focal_length",
            ),
            (
                persp([1e300, 2.0], [0.0, 0.0]),
                unc.clone(),
                "projection.focal_px",
            ),
            (
                persp([2.0, 2.0], [0.0, -1e300]),
                unc.clone(),
                "projection.principal_px",
            ),
        ] {
            let e = ok(&proj, &cal).unwrap_err();
            match &e {
                LfError::Field { field: f, .. } => assert_eq!(f, field, "{proj:?} {cal:?}"),
                other => panic!("{other:?}"),
            }
            assert_msg(&e, "lightfield.json");
        }
    }

    #[test]
    fn relative_paths_must_stay_inside() {
        let f = Path::new("lightfield.json");
        assert!(safe_relative_path(f, "views[0]", "views/a.png").is_ok());
        assert!(safe_relative_path(f, "views[0]", "./a.png").is_ok());
        for bad in [
            "",
            "/etc/passwd",
            "../a.png",
            "views/../../a.png",
            "a\\b.png",
            ".",
        ] {
            let e = safe_relative_path(f, "views[0]", bad).unwrap_err();
            assert!(matches!(e, LfError::Field { .. }));
            assert_msg(&e, "lightfield.json");
            assert_msg(&e, "views[0]");
        }
    }
}
