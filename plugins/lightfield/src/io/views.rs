//! Decoding and encoding of single view images (PNG and OpenEXR).
//!
//! Opening a view reads only its header, so a caller can check the size before any sample buffer
//! is allocated; decoding then writes straight into the caller's slice of the light field.

use crate::atomic;
use crate::error::{LfError, Result};
use crate::lightfield::MAX_SIDE;
use exr::prelude::{
    AnyChannel, AnyChannels, Encoding, FlatSamples, Image, Layer, LayerAttributes, ReadChannels,
    ReadLayers, SmallVec, WritableImage,
};
use image::ImageDecoder;
use image::codecs::png::PngDecoder;
use std::fs::File;
use std::io::{BufReader, Cursor, Read, Seek};
use std::path::{Path, PathBuf};

const PNG_MAGIC: &[u8; 8] = b"\x89PNG\r\n\x1a\n";
const EXR_MAGIC: &[u8; 4] = &[0x76, 0x2f, 0x31, 0x01];

/// A view image whose header has been read.
pub(crate) struct OpenView {
    path: PathBuf,
    width: usize,
    height: usize,
    source: Source,
}

enum Source {
    Png(Box<PngDecoder<BufReader<File>>>),
    Exr(Vec<u8>),
}

/// Opens a PNG or EXR view (chosen by the file's signature) and reads its header.
pub(crate) fn open_view(path: &Path) -> Result<OpenView> {
    let mut file = File::open(path).map_err(|e| LfError::io(path, e))?;
    let mut magic = [0u8; 8];
    let got = super::read_up_to(&mut file, &mut magic).map_err(|e| LfError::io(path, e))?;
    file.rewind().map_err(|e| LfError::io(path, e))?;
    if got == 8 && &magic == PNG_MAGIC {
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(MAX_SIDE as u32);
        limits.max_image_height = Some(MAX_SIDE as u32);
        limits.max_alloc = Some(1 << 32);
        let dec = PngDecoder::with_limits(BufReader::new(file), limits)
            .map_err(|e| LfError::decode(path, format!("invalid PNG: {e}")))?;
        let (w, h) = dec.dimensions();
        Ok(OpenView {
            path: path.to_path_buf(),
            width: w as usize,
            height: h as usize,
            source: Source::Png(Box::new(dec)),
        })
    } else if got >= 4 && &magic[..4] == EXR_MAGIC {
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes)
            .map_err(|e| LfError::io(path, e))?;
        let (w, h) = exr_size(path, &bytes)?;
        Ok(OpenView {
            path: path.to_path_buf(),
            width: w,
            height: h,
            source: Source::Exr(bytes),
        })
    } else {
        Err(LfError::decode(
            path,
            "not a PNG or OpenEXR image (unrecognised file signature)",
        ))
    }
}

/// The size of the first flat layer of an EXR file, from its header only. Every layer's size is
/// checked against [`MAX_SIDE`] so that decoding never allocates from an absurd header.
pub(crate) fn exr_size(path: &Path, bytes: &[u8]) -> Result<(usize, usize)> {
    let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
        .map_err(|e| LfError::decode(path, format!("invalid OpenEXR header: {e}")))?;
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
    let header = meta
        .headers
        .iter()
        .find(|h| !h.deep)
        .ok_or_else(|| LfError::decode(path, "OpenEXR file has no flat (non-deep) layer"))?;
    Ok((header.layer_size.0, header.layer_size.1))
}

/// Decodes the first flat layer of an EXR file with all its channels.
pub(crate) fn exr_decode(path: &Path, bytes: &[u8]) -> Result<Vec<(String, FlatSamples)>> {
    let image = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| LfError::decode(path, format!("invalid OpenEXR data: {e}")))?;
    let layer = image.layer_data;
    let n = layer.size.0 * layer.size.1;
    let mut out = Vec::with_capacity(layer.channel_data.list.len());
    for ch in layer.channel_data.list {
        let name = ch.name.to_string();
        if ch.sample_data.len() != n {
            return Err(LfError::decode(
                path,
                format!(
                    "OpenEXR channel `{name}` has {} samples for {}x{} pixels (subsampled \
                     channels are not supported)",
                    ch.sample_data.len(),
                    layer.size.0,
                    layer.size.1
                ),
            ));
        }
        out.push((name, ch.sample_data));
    }
    Ok(out)
}

/// The last component of an EXR channel name (`"left.R"` -> `"R"`).
pub(crate) fn channel_base(name: &str) -> &str {
    name.rsplit('.').next().unwrap_or(name)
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
            Source::Exr(_) => false,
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
            Source::Exr(bytes) => exr_to_rgb(&path, &bytes, out.len() / 3, |i, rgb| {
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
            Source::Exr(bytes) => exr_to_rgb(&path, &bytes, out.len() / 3, |i, rgb| {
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

/// Calls `put(pixel, [r, g, b])` for every pixel of an EXR view: channels `R`, `G`, `B` (any
/// layer prefix), else a `Y` channel or the only channel as grey.
fn exr_to_rgb(
    path: &Path,
    bytes: &[u8],
    pixels: usize,
    mut put: impl FnMut(usize, [f32; 3]),
) -> Result<()> {
    let channels = exr_decode(path, bytes)?;
    let find = |base: &str| {
        channels
            .iter()
            .find(|(n, _)| channel_base(n).eq_ignore_ascii_case(base))
            .map(|(_, s)| s)
    };
    let planes: [&FlatSamples; 3] = match (find("R"), find("G"), find("B")) {
        (Some(r), Some(g), Some(b)) => [r, g, b],
        _ => {
            let grey = find("Y").or(if channels.len() == 1 {
                channels.first().map(|(_, s)| s)
            } else {
                None
            });
            match grey {
                Some(y) => [y, y, y],
                None => {
                    let names: Vec<&str> = channels.iter().map(|(n, _)| n.as_str()).collect();
                    return Err(LfError::decode(
                        path,
                        format!(
                            "OpenEXR view needs channels R, G and B (or one Y channel), found {names:?}"
                        ),
                    ));
                }
            }
        }
    };
    if planes.iter().any(|p| p.len() != pixels) {
        return Err(LfError::decode(
            path,
            format!("OpenEXR layer does not hold {pixels} pixels"),
        ));
    }
    let mut its = planes.map(|p| p.values_as_f32());
    for i in 0..pixels {
        let mut rgb = [0.0f32; 3];
        for (c, it) in its.iter_mut().enumerate() {
            rgb[c] = it.next().unwrap_or(f32::NAN);
        }
        put(i, rgb);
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

/// Writes one float channel named `name` as an EXR.
pub(crate) fn write_exr_single(
    path: &Path,
    width: usize,
    height: usize,
    name: &str,
    values: &[f32],
) -> Result<()> {
    write_exr_planes(path, width, height, vec![(name, values.to_vec())])
}
