//! Decoding and encoding of single view images (PNG and OpenEXR).
//!
//! Opening a view reads only its header (PNG: up to the first image data chunk; EXR: the headers,
//! not the pixel blocks), so a caller can check the size before any sample buffer is allocated;
//! decoding then writes straight into the caller's slice of the light field.
//!
//! Opening also bounds the size a header claims by the file's length, because both formats
//! compress by a bounded ratio (see [`PNG_MAX_RATIO`] and [`EXR_MAX_RATIO`]): a tiny file that
//! claims a huge image is rejected before its decoder allocates anything.

use crate::atomic;
use crate::error::{LfError, Result};
use crate::lightfield::{MAX_BYTES, MAX_SIDE};
use exr::meta::attribute::{ChannelDescription, SampleType as ExrSampleType};
use exr::meta::header::Header as ExrHeader;
use exr::prelude::{
    AnyChannel, AnyChannels, Encoding, FlatSamples, Image, Layer, LayerAttributes, ReadChannels,
    ReadLayers, ReadSpecificChannel, SmallVec, Vec2, WritableImage,
};
use image::ImageDecoder;
use image::codecs::png::PngDecoder;
use std::cell::Cell;
use std::fs::File;
use std::io::{BufReader, Cursor, Seek};
use std::path::{Path, PathBuf};

const PNG_MAGIC: &[u8; 8] = b"\x89PNG\r\n\x1a\n";
const EXR_MAGIC: &[u8; 4] = &[0x76, 0x2f, 0x31, 0x01];

/// The most decoded bytes a PNG may claim per byte of file.
///
/// PNG pixel data is one zlib (deflate) stream, and deflate cannot do better than 1032:1 (the
/// longest match, 258 bytes, costs at least 2 bits: one for the length code, one for the
/// distance code). The file also holds the signature, `IHDR`, `IEND` and the filter byte of every
/// row, so `width * height * bytes_per_pixel <= 1032 * file_length` holds for every valid PNG.
pub(crate) const PNG_MAX_RATIO: u64 = 1032;

/// The most uncompressed pixel bytes (all channels of the decoded layer, as stored) an EXR layer
/// may claim per byte of file.
///
/// The codecs the `exr` crate decodes are bounded well below this: `ZIP` / `ZIPS` are deflate
/// (at most 1032:1, see [`PNG_MAX_RATIO`]); `PXR24` stores 32-bit floats as 24 bits before
/// deflate (at most 1032 * 4 / 3 = 1376:1); `PIZ`'s Huffman stage spends at least 10 bits on a
/// run of at most 256 16-bit values (about 410:1); `RLE` spends 2 bytes on a run of at most 128
/// bytes (64:1); `B44` / `B44A` spend at least 3 bytes on a 4x4 block of 32 bytes (under 11:1);
/// uncompressed data is 1:1. Every chunk also costs an 8-byte offset-table entry and a chunk
/// header. 2048 leaves a margin over the largest (1376) while still bounding what a decoder may
/// allocate to a small multiple of the file.
pub(crate) const EXR_MAX_RATIO: u64 = 2048;

/// A view image whose header has been read.
pub(crate) struct OpenView {
    path: PathBuf,
    width: usize,
    height: usize,
    source: Source,
}

enum Source {
    Png(Box<PngDecoder<BufReader<File>>>),
    Exr(Box<ExrFile>, ExrLayer),
}

/// Opens a PNG or EXR view (chosen by the file's signature) and reads its header only. The
/// size the header claims is bounded by the file's length (see the [module docs](self)).
pub(crate) fn open_view(path: &Path) -> Result<OpenView> {
    let mut file = super::fs::open_regular(path)?;
    let mut magic = [0u8; 8];
    let got = super::read_up_to(&mut file, &mut magic).map_err(|e| LfError::io(path, e))?;
    file.rewind().map_err(|e| LfError::io(path, e))?;
    if got == 8 && &magic == PNG_MAGIC {
        let dec = open_png(path, file)?;
        let (w, h) = dec.dimensions();
        Ok(OpenView {
            path: path.to_path_buf(),
            width: w as usize,
            height: h as usize,
            source: Source::Png(Box::new(dec)),
        })
    } else if got >= 4 && &magic[..4] == EXR_MAGIC {
        let exr = exr_open(path, file)?;
        let layer = exr.select(
            pick_view_channels,
            "an OpenEXR view needs channels R, G and B (or one Y channel)",
        )?;
        Ok(OpenView {
            path: path.to_path_buf(),
            width: layer.width,
            height: layer.height,
            source: Source::Exr(Box::new(exr), layer),
        })
    } else {
        Err(LfError::decode(
            path,
            "not a PNG or OpenEXR image (unrecognised file signature)",
        ))
    }
}

/// Opens a PNG decoder on `file` (its header only), with the side limits of the core, and
/// rejects a header whose decoded size exceeds [`PNG_MAX_RATIO`] times the file's length.
pub(crate) fn open_png(path: &Path, file: File) -> Result<PngDecoder<BufReader<File>>> {
    let len = file.metadata().map_err(|e| LfError::io(path, e))?.len();
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE as u32);
    limits.max_image_height = Some(MAX_SIDE as u32);
    limits.max_alloc = Some(1 << 32);
    let dec = PngDecoder::with_limits(BufReader::new(file), limits)
        .map_err(|e| LfError::decode(path, format!("invalid PNG: {e}")))?;
    let (w, h) = dec.dimensions();
    // The image crate rejects indexed and sub-byte PNGs, so the colour type is what is stored.
    let decoded = w as u64 * h as u64 * dec.color_type().bytes_per_pixel() as u64;
    let limit = PNG_MAX_RATIO.saturating_mul(len);
    if decoded > limit {
        return Err(LfError::TooLarge {
            path: path.to_path_buf(),
            what: format!(
                "decoded bytes of the {w}x{h} PNG (a PNG decodes to at most {PNG_MAX_RATIO} \
                 times its {len}-byte file)"
            ),
            value: decoded,
            limit,
        });
    }
    Ok(dec)
}

// ---------------------------------------------------------------------------------------------
// OpenEXR

/// An OpenEXR file whose headers (not its pixels) have been read.
pub(crate) struct ExrFile {
    path: PathBuf,
    reader: BufReader<File>,
    len: u64,
    headers: SmallVec<[ExrHeader; 3]>,
}

/// The one layer of an EXR file that a reader decodes, and the channels it takes from it. Both
/// the size and the samples come from this layer.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ExrLayer {
    /// Index of the layer's header in the file.
    index: usize,
    /// Width in pixels (the header's data window).
    pub(crate) width: usize,
    /// Height in pixels.
    pub(crate) height: usize,
    /// The full names of the channels to read: one (grey / depth) or three (R, G, B).
    channels: Vec<String>,
}

/// Opens an EXR file and reads its headers only (not the offset tables or pixel blocks). Every
/// layer's sides are checked against [`MAX_SIDE`].
pub(crate) fn exr_open(path: &Path, file: File) -> Result<ExrFile> {
    let len = file.metadata().map_err(|e| LfError::io(path, e))?.len();
    let mut reader = BufReader::new(file);
    let meta = exr::meta::MetaData::read_from_buffered(&mut reader, false)
        .map_err(|e| LfError::decode(path, format!("invalid OpenEXR header: {e}")))?;
    reader.rewind().map_err(|e| LfError::io(path, e))?;
    for header in &meta.headers {
        for (what, value) in [
            ("width", header.layer_size.0),
            ("height", header.layer_size.1),
        ] {
            if value > MAX_SIDE {
                return Err(LfError::TooLarge {
                    path: path.to_path_buf(),
                    what: what.into(),
                    value: value as u64,
                    limit: MAX_SIDE as u64,
                });
            }
        }
    }
    Ok(ExrFile {
        path: path.to_path_buf(),
        reader,
        len,
        headers: meta.headers,
    })
}

/// The last component of an EXR channel name (`"left.R"` -> `"R"`).
pub(crate) fn channel_base(name: &str) -> &str {
    name.rsplit('.').next().unwrap_or(name)
}

/// The channels of a view: `R`, `G`, `B` (any layer prefix, any sample type), else a `Y` channel
/// or the only channel as grey.
fn pick_view_channels(channels: &[ChannelDescription]) -> Option<Vec<String>> {
    let find = |base: &str| {
        channels
            .iter()
            .find(|c| channel_base(&c.name.to_string()).eq_ignore_ascii_case(base))
            .map(|c| c.name.to_string())
    };
    if let (Some(r), Some(g), Some(b)) = (find("R"), find("G"), find("B")) {
        return Some(vec![r, g, b]);
    }
    match (find("Y"), channels) {
        (Some(y), _) => Some(vec![y]),
        (None, [only]) => Some(vec![only.name.to_string()]),
        _ => None,
    }
}

/// The channel of a depth map: the half/float channel named `Z`, else `Y`, else `R` (any layer
/// prefix), else the first half/float channel.
pub(crate) fn pick_depth_channel(channels: &[ChannelDescription]) -> Option<Vec<String>> {
    let is_float =
        |c: &&ChannelDescription| matches!(c.sample_type, ExrSampleType::F16 | ExrSampleType::F32);
    let by_name = |base: &str| {
        channels
            .iter()
            .filter(is_float)
            .find(|c| channel_base(&c.name.to_string()).eq_ignore_ascii_case(base))
    };
    by_name("Z")
        .or_else(|| by_name("Y"))
        .or_else(|| by_name("R"))
        .or_else(|| channels.iter().find(is_float))
        .map(|c| vec![c.name.to_string()])
}

/// Collects decoded pixels into the caller's buffer (through `put`), counting them.
struct Sink<'a> {
    put: Option<&'a mut dyn FnMut(usize, [f32; 3])>,
    width: usize,
    height: usize,
    written: usize,
}

impl Sink<'_> {
    fn set(&mut self, pos: Vec2<usize>, rgb: [f32; 3]) {
        if let Some(put) = self.put.as_mut()
            && pos.x() < self.width
            && pos.y() < self.height
        {
            put(pos.y() * self.width + pos.x(), rgb);
            self.written += 1;
        }
    }
}

impl ExrFile {
    /// The first flat (non-deep) layer for which `pick` chooses channels, checked before anything
    /// is decoded: no subsampled channel, and its uncompressed pixel bytes (every channel of the
    /// layer, as stored) at most [`MAX_BYTES`] and at most [`EXR_MAX_RATIO`] times the file's
    /// length. `needs` says what `pick` looks for, for the error when no layer has it.
    pub(crate) fn select(
        &self,
        pick: impl Fn(&[ChannelDescription]) -> Option<Vec<String>>,
        needs: &str,
    ) -> Result<ExrLayer> {
        let path = &self.path;
        let mut flat = self
            .headers
            .iter()
            .enumerate()
            .filter(|(_, h)| !h.deep)
            .peekable();
        if flat.peek().is_none() {
            return Err(LfError::decode(
                path,
                "OpenEXR file has no flat (non-deep) layer",
            ));
        }
        let Some((index, header, channels)) =
            flat.find_map(|(i, h)| pick(&h.channels.list).map(|c| (i, h, c)))
        else {
            let names: Vec<String> = self
                .headers
                .iter()
                .flat_map(|h| h.channels.list.iter().map(|c| c.name.to_string()))
                .collect();
            return Err(LfError::decode(path, format!("{needs}, found {names:?}")));
        };
        // The exr reader decodes the first layer that has every chosen channel: it must be this
        // one, or the samples would come from another layer than the size.
        let has_all = |h: &ExrHeader| {
            channels
                .iter()
                .all(|n| h.channels.list.iter().any(|c| c.name.to_string() == *n))
        };
        if let Some((other, _)) = self
            .headers
            .iter()
            .enumerate()
            .take(index)
            .find(|(_, h)| !h.deep && has_all(h))
        {
            return Err(LfError::decode(
                path,
                format!(
                    "OpenEXR layers {other} and {index} both have channels {channels:?}, but only \
                     layer {index} has the channels needed ({needs}); the layer to read is \
                     ambiguous"
                ),
            ));
        }
        if let Some(c) = header
            .channels
            .list
            .iter()
            .find(|c| c.sampling != Vec2(1, 1))
        {
            return Err(LfError::decode(
                path,
                format!(
                    "OpenEXR channel `{}` is subsampled ({}x{}); subsampled channels are not \
                     supported",
                    c.name,
                    c.sampling.x(),
                    c.sampling.y()
                ),
            ));
        }
        let (w, h) = (header.layer_size.0, header.layer_size.1);
        let stored = (w as u64)
            .saturating_mul(h as u64)
            .saturating_mul(header.channels.bytes_per_pixel as u64);
        let ratio_limit = EXR_MAX_RATIO.saturating_mul(self.len);
        for (limit, why) in [
            (MAX_BYTES, "the core's limit".to_string()),
            (
                ratio_limit,
                format!(
                    "an OpenEXR layer holds at most {EXR_MAX_RATIO} times its {}-byte file",
                    self.len
                ),
            ),
        ] {
            if stored > limit {
                return Err(LfError::TooLarge {
                    path: path.clone(),
                    what: format!(
                        "uncompressed bytes of the {w}x{h} OpenEXR layer with {} channels ({why})",
                        header.channels.list.len()
                    ),
                    value: stored,
                    limit,
                });
            }
        }
        Ok(ExrLayer {
            index,
            width: w,
            height: h,
            channels,
        })
    }

    /// Decodes `layer` (from [`Self::select`]) and calls `put(pixel, [r, g, b])` for every pixel,
    /// `pixel = y * width + x` (a single channel is passed as `[v, v, v]`). Only the chosen
    /// channels are converted; the only buffer allocated is one line of pixels at a time.
    pub(crate) fn decode(
        mut self,
        layer: &ExrLayer,
        put: &mut dyn FnMut(usize, [f32; 3]),
    ) -> Result<()> {
        let path = self.path.clone();
        let slot = Cell::new(Some(put));
        let (w, h) = (layer.width, layer.height);
        let create = |size: Vec2<usize>| Sink {
            put: slot.take(),
            width: size.x(),
            height: size.y(),
            written: 0,
        };
        let invalid =
            |e: exr::error::Error| LfError::decode(&path, format!("invalid OpenEXR data: {e}"));
        let (size, sink) = match layer.channels.as_slice() {
            [one] => {
                let image = exr::prelude::read()
                    .no_deep_data()
                    .largest_resolution_level()
                    .specific_channels()
                    .required(one.as_str())
                    .collect_pixels(
                        |size, _| create(size),
                        |sink: &mut Sink, pos, (v,): (f32,)| sink.set(pos, [v, v, v]),
                    )
                    .first_valid_layer()
                    .all_attributes()
                    .from_buffered(&mut self.reader)
                    .map_err(invalid)?;
                (image.layer_data.size, image.layer_data.channel_data.pixels)
            }
            [r, g, b] => {
                let image = exr::prelude::read()
                    .no_deep_data()
                    .largest_resolution_level()
                    .specific_channels()
                    .required(r.as_str())
                    .required(g.as_str())
                    .required(b.as_str())
                    .collect_pixels(
                        |size, _| create(size),
                        |sink: &mut Sink, pos, (r, g, b): (f32, f32, f32)| sink.set(pos, [r, g, b]),
                    )
                    .first_valid_layer()
                    .all_attributes()
                    .from_buffered(&mut self.reader)
                    .map_err(invalid)?;
                (image.layer_data.size, image.layer_data.channel_data.pixels)
            }
            other => {
                return Err(LfError::Invalid(format!(
                    "{}: internal: {} OpenEXR channels requested",
                    path.display(),
                    other.len()
                )));
            }
        };
        check_exr_layer(
            &path,
            layer,
            (size.x(), size.y()),
            sink.put.is_some(),
            sink.written,
            w * h,
        )
    }
}

/// Checks that the layer the exr reader decoded is the selected one, whole: the same size (else
/// a [`LfError::SizeMismatch`] naming the file) and every pixel written once.
fn check_exr_layer(
    path: &Path,
    layer: &ExrLayer,
    decoded: (usize, usize),
    had_sink: bool,
    written: usize,
    expected: usize,
) -> Result<()> {
    if decoded != (layer.width, layer.height) || !had_sink {
        return Err(LfError::SizeMismatch {
            path: path.to_path_buf(),
            expected_w: layer.width,
            expected_h: layer.height,
            found_w: decoded.0,
            found_h: decoded.1,
        });
    }
    if written != expected {
        return Err(LfError::decode(
            path,
            format!(
                "OpenEXR layer {} holds {written} of its {expected} pixels (missing or repeated \
                 blocks)",
                layer.index
            ),
        ));
    }
    Ok(())
}

impl OpenView {
    pub(crate) fn width(&self) -> usize {
        self.width
    }

    pub(crate) fn height(&self) -> usize {
        self.height
    }

    /// Whether the samples are 8-bit (an 8-bit PNG).
    pub(crate) fn is_8bit(&self) -> bool {
        match &self.source {
            Source::Png(dec) => {
                dec.color_type().bytes_per_pixel() == dec.color_type().channel_count()
            }
            Source::Exr(..) => false,
        }
    }

    fn check_len(&self, len: usize) -> Result<()> {
        if len != self.width * self.height * 3 {
            return Err(LfError::Invalid(format!(
                "{}: internal: buffer of {len} samples for a {}x{} RGB view",
                self.path.display(),
                self.width,
                self.height
            )));
        }
        Ok(())
    }

    /// Decodes to 8-bit RGB (16-bit and float samples are rounded, floats clamped to `0..=1`).
    pub(crate) fn decode_u8(self, out: &mut [u8]) -> Result<()> {
        self.check_len(out.len())?;
        let path = self.path;
        match self.source {
            Source::Png(dec) => {
                let ct = dec.color_type();
                if ct == image::ColorType::Rgb8 {
                    return dec
                        .read_image(out)
                        .map_err(|e| LfError::decode(&path, format!("invalid PNG data: {e}")));
                }
                let raw = png_raw(&path, *dec)?;
                png_to_rgb(&path, ct, &raw, out.len() / 3, |i, [r, g, b], wide| {
                    let q = |v: u16| {
                        if wide {
                            ((v as u32 * 255 + 32767) / 65535) as u8
                        } else {
                            v as u8
                        }
                    };
                    out[i * 3] = q(r);
                    out[i * 3 + 1] = q(g);
                    out[i * 3 + 2] = q(b);
                })
            }
            Source::Exr(exr, layer) => exr.decode(&layer, &mut |i, rgb| {
                for c in 0..3 {
                    out[i * 3 + c] = (rgb[c].clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
                }
            }),
        }
    }

    /// Decodes to float RGB (8-bit levels / 255, 16-bit levels / 65535, EXR values unchanged).
    pub(crate) fn decode_f32(self, out: &mut [f32]) -> Result<()> {
        self.check_len(out.len())?;
        let path = self.path;
        match self.source {
            Source::Png(dec) => {
                let ct = dec.color_type();
                let raw = png_raw(&path, *dec)?;
                png_to_rgb(&path, ct, &raw, out.len() / 3, |i, rgb, wide| {
                    let scale = if wide { 65535.0 } else { 255.0 };
                    for c in 0..3 {
                        out[i * 3 + c] = rgb[c] as f32 / scale;
                    }
                })
            }
            Source::Exr(exr, layer) => exr.decode(&layer, &mut |i, rgb| {
                out[i * 3..i * 3 + 3].copy_from_slice(&rgb);
            }),
        }
    }
}

/// The raw decoded bytes of a PNG (native-endian for 16-bit samples).
fn png_raw(path: &Path, dec: PngDecoder<BufReader<File>>) -> Result<Vec<u8>> {
    let total = usize::try_from(dec.total_bytes()).map_err(|_| LfError::TooLarge {
        path: path.to_path_buf(),
        what: "decoded bytes".into(),
        value: dec.total_bytes(),
        limit: usize::MAX as u64,
    })?;
    let mut raw = super::alloc::<u8>(path, total)?;
    dec.read_image(&mut raw)
        .map_err(|e| LfError::decode(path, format!("invalid PNG data: {e}")))?;
    Ok(raw)
}

/// Calls `put(pixel, [r, g, b], is_16_bit)` for every pixel of raw PNG samples.
fn png_to_rgb(
    path: &Path,
    ct: image::ColorType,
    raw: &[u8],
    pixels: usize,
    mut put: impl FnMut(usize, [u16; 3], bool),
) -> Result<()> {
    use image::ColorType as C;
    let (channels, wide) = match ct {
        C::L8 => (1, false),
        C::La8 => (2, false),
        C::Rgb8 => (3, false),
        C::Rgba8 => (4, false),
        C::L16 => (1, true),
        C::La16 => (2, true),
        C::Rgb16 => (3, true),
        C::Rgba16 => (4, true),
        other => {
            return Err(LfError::decode(
                path,
                format!("unsupported PNG colour type {other:?}: expected grey, RGB or RGBA"),
            ));
        }
    };
    let bpp = channels * if wide { 2 } else { 1 };
    if raw.len() != pixels * bpp {
        return Err(LfError::decode(
            path,
            format!("PNG holds {} bytes, expected {}", raw.len(), pixels * bpp),
        ));
    }
    let sample = |px: &[u8], c: usize| -> u16 {
        if wide {
            u16::from_ne_bytes([px[2 * c], px[2 * c + 1]])
        } else {
            px[c] as u16
        }
    };
    for (i, px) in raw.chunks_exact(bpp).enumerate() {
        let rgb = if channels < 3 {
            let g = sample(px, 0);
            [g, g, g]
        } else {
            [sample(px, 0), sample(px, 1), sample(px, 2)]
        };
        put(i, rgb, wide);
    }
    Ok(())
}

/// Encodes float channels (row-major planes, top row first) as a lossless (ZIP) EXR, atomically.
pub(crate) fn write_exr_planes(
    path: &Path,
    width: usize,
    height: usize,
    planes: Vec<(&str, Vec<f32>)>,
) -> Result<()> {
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> = planes
        .into_iter()
        .map(|(name, values)| AnyChannel::new(name, FlatSamples::F32(values)))
        .collect();
    let layer = Layer::new(
        (width, height),
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(list),
    );
    let mut bytes = Vec::new();
    Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_buffered(Cursor::new(&mut bytes))
        .map_err(|e| {
            LfError::io(
                path,
                std::io::Error::other(format!("cannot encode OpenEXR: {e}")),
            )
        })?;
    atomic::write_file(path, &bytes)
}

/// Writes interleaved RGB floats as an EXR with `R`, `G`, `B` float channels.
pub(crate) fn write_exr_rgb(path: &Path, width: usize, height: usize, rgb: &[f32]) -> Result<()> {
    let plane = |c: usize| rgb.iter().skip(c).step_by(3).copied().collect::<Vec<f32>>();
    write_exr_planes(
        path,
        width,
        height,
        vec![("R", plane(0)), ("G", plane(1)), ("B", plane(2))],
    )
}

/// Writes one float channel named `name` as an EXR (tests: files as other tools write them).
#[cfg(test)]
pub(crate) fn write_exr_single(
    path: &Path,
    width: usize,
    height: usize,
    name: &str,
    values: &[f32],
) -> Result<()> {
    write_exr_planes(path, width, height, vec![(name, values.to_vec())])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::*;

    #[test]
    fn a_decoded_layer_of_another_size_is_a_size_mismatch() {
        let t = TempDir::new("exr-layer");
        let p = t.join("v.exr");
        write_exr_rgb(&p, 3, 2, &[0.25; 18]).unwrap();
        let open = || exr_open(&p, File::open(&p).unwrap()).unwrap();
        let layer = open().select(pick_view_channels, "RGB").unwrap();
        assert_eq!((layer.width, layer.height), (3, 2));
        let mut seen = 0;
        open()
            .decode(&layer, &mut |_, rgb| {
                assert_eq!(rgb, [0.25; 3]);
                seen += 1;
            })
            .unwrap();
        assert_eq!(seen, 6);
        // Samples for a size that is not the selected layer's: a typed error naming the file.
        let wrong = ExrLayer {
            width: 4,
            ..layer.clone()
        };
        let e = open().decode(&wrong, &mut |_, _| {}).unwrap_err();
        assert!(
            matches!(
                e,
                LfError::SizeMismatch {
                    expected_w: 4,
                    expected_h: 2,
                    found_w: 3,
                    found_h: 2,
                    ..
                }
            ),
            "{e:?}"
        );
        assert_msg(&e, "v.exr");
    }

    #[test]
    fn tiled_and_offset_layers_decode_every_pixel() {
        use exr::prelude::{Blocks, Compression, LineOrder};
        let t = TempDir::new("exr-tiled");
        let values: Vec<f32> = (0..15).map(|i| i as f32).collect();
        for (name, blocks, position) in [
            ("tiled.exr", Blocks::Tiles(Vec2(2, 2)), Vec2(0, 0)),
            ("offset.exr", Blocks::ScanLines, Vec2(-3, 5)),
        ] {
            let p = t.join(name);
            let attributes = LayerAttributes {
                layer_position: position,
                ..LayerAttributes::default()
            };
            let layer = Layer::new(
                (5, 3),
                attributes,
                Encoding {
                    compression: Compression::ZIP16,
                    blocks,
                    line_order: LineOrder::Increasing,
                },
                AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
                    "Y",
                    FlatSamples::F32(values.clone()),
                )])),
            );
            Image::from_layer(layer).write().to_file(&p).unwrap();
            let exr = exr_open(&p, File::open(&p).unwrap()).unwrap();
            let layer = exr.select(pick_view_channels, "RGB").unwrap();
            let mut out = vec![f32::NAN; 15];
            exr.decode(&layer, &mut |i, [v, _, _]| out[i] = v).unwrap();
            assert_eq!(out, values, "{name}");
        }
    }

    #[test]
    fn depth_channel_choice() {
        let t = TempDir::new("exr-pick");
        let p = t.join("d.exr");
        write_exr_planes(
            &p,
            1,
            1,
            vec![("A", vec![1.0]), ("Y", vec![2.0]), ("R", vec![3.0])],
        )
        .unwrap();
        let exr = exr_open(&p, File::open(&p).unwrap()).unwrap();
        let layer = exr.select(pick_depth_channel, "depth").unwrap();
        assert_eq!(layer.channels, vec!["Y".to_string()]);
    }
}
