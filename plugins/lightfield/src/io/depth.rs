//! Depth maps in OpenEXR, PFM and 16-bit PNG files.
//!
//! The format follows the file extension (case-insensitive):
//!
//! - **`.exr`**: one float channel. On read, the first flat layer that has a half or float
//!   channel is used, and gives both the size and the samples; of its channels, the one named `Z`
//!   is taken, else `Y`, else `R`, else the first half/float channel of its (alphabetical) channel
//!   list (a layer prefix such as `depth.Z` is ignored for the name match). Only that channel is
//!   decoded, after the layer's size has been bounded by the file's length. Written as a single
//!   float channel `Z`, ZIP-compressed (lossless). NaN and infinities round-trip.
//! - **`.pfm`**: Portable Float Map, grey (`Pf`) or colour (`PF`, the first channel is taken). A
//!   negative scale means little-endian samples, a positive one big-endian; samples are
//!   multiplied by `|scale|` when it is not 1 (as the HCI benchmark toolkit does). PFM stores rows
//!   bottom-up; they are flipped on read and write, so row 0 of a [`DepthMap`] is always the top.
//!   Written as little-endian `Pf` with scale `-1`. NaN and infinities round-trip.
//! - **`.png`**: 16-bit greyscale; `value = level * png_scale` (`png_scale` in the depth map's
//!   unit per level, [`DEFAULT_PNG_SCALE`] = 0.001, i.e. millimetre levels for metres). Level 0
//!   is an invalid pixel and reads as NaN; invalid values (see [`DepthMap::is_valid`]) write as
//!   level 0. A valid value whose level falls outside `1..=65535` cannot be written (error).
//!
//! The file does not say what the values measure: the caller passes a [`DepthKind`].

use super::views;
use crate::atomic;
use crate::error::{LfError, Result};
use crate::lightfield::{AngularGrid, DepthKind, DepthMap, check_dimensions};
use image::ImageDecoder;
use std::path::Path;

/// Default `png_scale`: one 16-bit PNG level is 0.001 (a millimetre, for depths in metres).
pub const DEFAULT_PNG_SCALE: f64 = 0.001;

/// The depth file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DepthFormat {
    Exr,
    Pfm,
    Png,
}

fn format_of(path: &Path) -> Result<DepthFormat> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("exr") => Ok(DepthFormat::Exr),
        Some("pfm") => Ok(DepthFormat::Pfm),
        Some("png") => Ok(DepthFormat::Png),
        _ => Err(LfError::field(
            path,
            "extension",
            "`.exr`, `.pfm` or `.png` (16-bit grey) for a depth map",
        )),
    }
}

fn check_scale(path: &Path, png_scale: f64) -> Result<()> {
    if !(png_scale.is_finite() && png_scale > 0.0) {
        return Err(LfError::field(
            path,
            "png_scale",
            format!("a positive, finite size of one 16-bit PNG level, got {png_scale}"),
        ));
    }
    Ok(())
}

/// Reads a depth map (EXR, PFM or 16-bit PNG, by extension; see the [module docs](self)).
///
/// `kind` says what the values measure; `png_scale` is the value of one level of a 16-bit PNG
/// (ignored for EXR and PFM; [`DEFAULT_PNG_SCALE`] for millimetres).
pub fn read_depth(path: &Path, kind: DepthKind, png_scale: f64) -> Result<DepthMap> {
    let (w, h, values) = match format_of(path)? {
        DepthFormat::Exr => read_exr(path)?,
        DepthFormat::Pfm => read_pfm(path)?,
        DepthFormat::Png => {
            check_scale(path, png_scale)?;
            read_png16(path, png_scale)?
        }
    };
    DepthMap::new(w, h, values, kind)
}

/// Writes a depth map (EXR, PFM or 16-bit PNG, by extension; see the [module docs](self)),
/// atomically.
pub fn write_depth(path: &Path, depth: &DepthMap, png_scale: f64) -> Result<()> {
    check_dimensions(path, AngularGrid::new(1, 1), depth.width, depth.height)?;
    if depth.values.len() != depth.width * depth.height {
        return Err(LfError::Invalid(format!(
            "{}: depth map {}x{} has {} values",
            path.display(),
            depth.width,
            depth.height,
            depth.values.len()
        )));
    }
    match format_of(path)? {
        // `Z` for renderers and compositors, and the same values as `Y`, the one float
        // channel OpenCV (and so MPEG's RVS) reads from an EXR: with `Z` alone it reads zeros.
        DepthFormat::Exr => views::write_exr_planes(
            path,
            depth.width,
            depth.height,
            vec![("Y", depth.values.clone()), ("Z", depth.values.clone())],
        ),
        DepthFormat::Pfm => write_pfm(path, depth.width, depth.height, &depth.values),
        DepthFormat::Png => {
            check_scale(path, png_scale)?;
            write_png16(path, depth, png_scale)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// EXR

fn read_exr(path: &Path) -> Result<(usize, usize, Vec<f32>)> {
    let file = super::fs::open_regular(path)?;
    let exr = views::exr_open(path, file)?;
    // One layer gives both the size and the samples.
    let layer = exr.select(
        views::pick_depth_channel,
        "depth EXR needs a half or float channel (e.g. `Z`)",
    )?;
    let (w, h) = (layer.width, layer.height);
    check_dimensions(path, AngularGrid::new(1, 1), w, h)?;
    let mut values = super::alloc::<f32>(path, w * h)?;
    exr.decode(&layer, &mut |i, [v, _, _]| values[i] = v)?;
    Ok((w, h, values))
}

// ---------------------------------------------------------------------------------------------
// PFM

/// Smallest accepted `|scale|` of a PFM header (smaller ones turn every value into 0).
pub const MIN_PFM_SCALE: f64 = 1e-20;
/// Largest accepted `|scale|` of a PFM header (larger ones turn every value into infinity).
pub const MAX_PFM_SCALE: f64 = 1e20;

/// Reads a PFM's first channel, rows flipped so that row 0 is the top.
pub(crate) fn read_pfm(path: &Path) -> Result<(usize, usize, Vec<f32>)> {
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut super::fs::open_regular(path)?, &mut bytes)
        .map_err(|e| LfError::io(path, e))?;
    decode_pfm(path, &bytes)
}

/// Parses the whitespace-separated header tokens of a PFM (skipping `#` comment lines), returning
/// the tokens and the offset of the first sample byte.
fn pfm_header(path: &Path, bytes: &[u8]) -> Result<([String; 4], usize)> {
    let mut tokens: Vec<String> = Vec::with_capacity(4);
    let mut i = 0;
    let limit = bytes.len().min(4096);
    while tokens.len() < 4 {
        // Skip whitespace and comments.
        while i < limit {
            if bytes[i].is_ascii_whitespace() {
                i += 1;
            } else if bytes[i] == b'#' {
                while i < limit && bytes[i] != b'\n' {
                    i += 1;
                }
            } else {
                break;
            }
        }
        let start = i;
        while i < limit && !bytes[i].is_ascii_whitespace() {
            i += 1;
        }
        if start == i {
            if i < bytes.len() {
                return Err(LfError::decode(
                    path,
                    "PFM header is longer than 4096 bytes",
                ));
            }
            return Err(LfError::Truncated {
                path: path.to_path_buf(),
                expected: (i + 1) as u64,
                found: bytes.len() as u64,
            });
        }
        tokens.push(String::from_utf8_lossy(&bytes[start..i]).into_owned());
        if tokens.len() == 1 && tokens[0] != "Pf" && tokens[0] != "PF" {
            return Err(LfError::decode(
                path,
                format!(
                    "not a PFM file: expected `Pf` (grey) or `PF` (colour), found {:?}",
                    truncate(&tokens[0], 20)
                ),
            ));
        }
    }
    // Exactly one whitespace byte separates the scale from the samples.
    if i >= bytes.len() || !bytes[i].is_ascii_whitespace() {
        return Err(LfError::Truncated {
            path: path.to_path_buf(),
            expected: (i + 1) as u64,
            found: bytes.len() as u64,
        });
    }
    let tokens: [String; 4] = tokens
        .try_into()
        .map_err(|_| LfError::decode(path, "malformed PFM header"))?;
    Ok((tokens, i + 1))
}

fn truncate(s: &str, n: usize) -> String {
    s.chars().take(n).collect()
}

fn decode_pfm(path: &Path, bytes: &[u8]) -> Result<(usize, usize, Vec<f32>)> {
    let ([id, w, h, scale], data_start) = pfm_header(path, bytes)?;
    let channels = if id == "PF" { 3 } else { 1 };
    let dim = |field: &str, s: &str| {
        s.parse::<usize>().map_err(|_| {
            LfError::field(
                path,
                field,
                format!(
                    "a positive integer in the PFM header, found {:?}",
                    truncate(s, 20)
                ),
            )
        })
    };
    let (w, h) = (dim("width", &w)?, dim("height", &h)?);
    check_dimensions(path, AngularGrid::new(1, 1), w, h)?;
    let scale: f64 = scale
        .parse()
        .ok()
        .filter(|s: &f64| (MIN_PFM_SCALE..=MAX_PFM_SCALE).contains(&s.abs()))
        .ok_or_else(|| {
            LfError::field(
                path,
                "scale",
                format!(
                    "a number of magnitude {MIN_PFM_SCALE:e} to {MAX_PFM_SCALE:e} (negative: \
                     little-endian; 1 for plain values) in the PFM header, found {:?}",
                    truncate(&scale, 20)
                ),
            )
        })?;
    let little = scale < 0.0;
    let factor = scale.abs() as f32;
    let row_bytes = w * channels * 4;
    let needed = row_bytes * h;
    let data = &bytes[data_start..];
    if data.len() < needed {
        return Err(LfError::Truncated {
            path: path.to_path_buf(),
            expected: (data_start + needed) as u64,
            found: bytes.len() as u64,
        });
    }
    if data.len() > needed {
        // A stray byte after the scale (a second newline) shifts every sample: refuse it.
        return Err(LfError::decode(
            path,
            format!(
                "{} bytes follow the header, {w}x{h}x{channels} samples need exactly {needed}: \
                 exactly one whitespace byte may follow the scale, and nothing the samples",
                data.len()
            ),
        ));
    }
    let mut values = super::alloc::<f32>(path, w * h)?;
    for (file_row, row) in data[..needed].chunks_exact(row_bytes).enumerate() {
        let y = h - 1 - file_row;
        let out = &mut values[y * w..(y + 1) * w];
        for (x, px) in row.chunks_exact(channels * 4).enumerate() {
            let b = [px[0], px[1], px[2], px[3]];
            let v = if little {
                f32::from_le_bytes(b)
            } else {
                f32::from_be_bytes(b)
            };
            out[x] = if factor == 1.0 { v } else { v * factor };
        }
    }
    Ok((w, h, values))
}

/// Writes a little-endian grey PFM (`Pf`, scale -1), rows bottom-up as the format requires.
pub(crate) fn write_pfm(path: &Path, w: usize, h: usize, values: &[f32]) -> Result<()> {
    atomic::write_file_with(path, |out| {
        write!(out, "Pf\n{w} {h}\n-1\n")?;
        let mut row = Vec::with_capacity(w * 4);
        for y in (0..h).rev() {
            row.clear();
            for v in &values[y * w..(y + 1) * w] {
                row.extend_from_slice(&v.to_le_bytes());
            }
            out.write_all(&row)?;
        }
        Ok(())
    })
}

// ---------------------------------------------------------------------------------------------
// 16-bit PNG

fn read_png16(path: &Path, png_scale: f64) -> Result<(usize, usize, Vec<f32>)> {
    let file = super::fs::open_regular(path)?;
    let dec = views::open_png(path, file)?;
    let (w, h) = dec.dimensions();
    let (w, h) = (w as usize, h as usize);
    check_dimensions(path, AngularGrid::new(1, 1), w, h)?;
    if dec.color_type() != image::ColorType::L16 {
        return Err(LfError::decode(
            path,
            format!(
                "a PNG depth map must be 16-bit greyscale, found {:?}",
                dec.color_type()
            ),
        ));
    }
    let mut raw = super::alloc::<u8>(path, w * h * 2)?;
    dec.read_image(&mut raw)
        .map_err(|e| LfError::decode(path, format!("invalid PNG data: {e}")))?;
    let values = raw
        .chunks_exact(2)
        .map(|b| match u16::from_ne_bytes([b[0], b[1]]) {
            0 => f32::NAN,
            level => (level as f64 * png_scale) as f32,
        })
        .collect();
    Ok((w, h, values))
}

fn write_png16(path: &Path, depth: &DepthMap, png_scale: f64) -> Result<()> {
    use image::ImageEncoder;
    let mut bytes = Vec::with_capacity(depth.values.len() * 2);
    for (i, &v) in depth.values.iter().enumerate() {
        let level = if depth.is_valid(v) {
            let l = (v as f64 / png_scale).round();
            if !(1.0..=65535.0).contains(&l) {
                return Err(LfError::Invalid(format!(
                    "{}: depth value {v} at ({}, {}) is level {l} with png_scale {png_scale}; a \
                     16-bit PNG holds levels 1..=65535 (use EXR or PFM, or another scale)",
                    path.display(),
                    i % depth.width,
                    i / depth.width
                )));
            }
            l as u16
        } else {
            0
        };
        bytes.extend_from_slice(&level.to_ne_bytes());
    }
    atomic::write_file_with(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(
                &bytes,
                depth.width as u32,
                depth.height as u32,
                image::ExtendedColorType::L16,
            )
            .map_err(std::io::Error::other)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::*;

    #[test]
    fn exr_and_pfm_round_trip_with_nan_and_inf() {
        let t = TempDir::new("depth-rt");
        for kind in [DepthKind::Distance, DepthKind::Disparity] {
            let d = depth_with_specials(7, 5, kind);
            for name in ["d.exr", "d.pfm", "D.EXR", "D.PFM"] {
                let p = t.join(name);
                write_depth(&p, &d, DEFAULT_PNG_SCALE).unwrap();
                let back = read_depth(&p, kind, DEFAULT_PNG_SCALE).unwrap();
                assert_eq!((back.width, back.height, back.kind), (7, 5, kind));
                assert!(same_f32(&back.values, &d.values), "{name}");
                assert!(back.values.iter().any(|v| v.is_nan()));
            }
        }
    }

    #[test]
    fn exr_depth_carries_the_values_as_y_for_opencv_and_as_z() {
        use exr::prelude::{ReadChannels, ReadLayers, read};
        let t = TempDir::new("depth-y");
        let d = depth_with_specials(6, 4, DepthKind::Distance);
        let p = t.join("d.exr");
        write_depth(&p, &d, DEFAULT_PNG_SCALE).unwrap();
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_file(&p)
            .unwrap();
        let channels = &image.layer_data.channel_data.list;
        let names: Vec<String> = channels.iter().map(|c| c.name.to_string()).collect();
        assert_eq!(names, ["Y", "Z"]);
        for c in channels {
            let v: Vec<f32> = c.sample_data.values_as_f32().collect();
            assert!(same_f32(&v, &d.values), "{}", c.name);
        }
    }

    #[test]
    fn png16_round_trips_millimetres_and_invalid_pixels() {
        let t = TempDir::new("depth-png");
        let values = vec![1.5, f32::NAN, 0.0, 65.535, 0.0004, 2.0];
        let d = DepthMap::new(3, 2, values, DepthKind::Distance).unwrap();
        let p = t.join("d.png");
        // 0.0004 m is level 0: not representable.
        let e = write_depth(&p, &d, DEFAULT_PNG_SCALE).unwrap_err();
        assert!(matches!(e, LfError::Invalid(_)), "{e:?}");
        assert_msg(&e, "d.png");
        assert!(!p.exists());
        let values = vec![1.5, f32::NAN, 0.0, 65.535, f32::INFINITY, 2.0];
        let d = DepthMap::new(3, 2, values, DepthKind::Distance).unwrap();
        write_depth(&p, &d, DEFAULT_PNG_SCALE).unwrap();
        let back = read_depth(&p, DepthKind::Distance, DEFAULT_PNG_SCALE).unwrap();
        assert_eq!((back.width, back.height), (3, 2));
        assert!((back.values[0] - 1.5).abs() < 1e-6);
        assert!(back.values[1].is_nan() && back.values[2].is_nan() && back.values[4].is_nan());
        assert!((back.values[3] - 65.535).abs() < 1e-5);
        // Another scale: centimetres.
        let back = read_depth(&p, DepthKind::Distance, 0.01).unwrap();
        assert!((back.values[0] - 15.0).abs() < 1e-5);
        // Bad scale.
        let e = read_depth(&p, DepthKind::Distance, 0.0).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }));
        assert_msg(&e, "d.png");
        assert_msg(&e, "png_scale");
    }

    #[test]
    fn png_depth_must_be_grey16() {
        let t = TempDir::new("depth-png8");
        let p = t.join("rgb.png");
        write_png_rgb(&p, 2, 2, &[1; 12]);
        let e = read_depth(&p, DepthKind::Distance, DEFAULT_PNG_SCALE).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }));
        assert_msg(&e, "rgb.png");
        assert_msg(&e, "16-bit");
    }

    #[test]
    fn pfm_rows_are_flipped_and_endianness_follows_the_scale() {
        let t = TempDir::new("depth-pfm");
        // Big-endian colour PFM, 2x2, with a comment; file rows are bottom-up.
        let mut bytes = b"PF\n# a comment\n2 2\n1.0\n".to_vec();
        let file_rows = [[1.0f32, 2.0], [3.0, 4.0]]; // bottom row first
        for row in file_rows {
            for v in row {
                for c in 0..3 {
                    let s = if c == 0 { v } else { -99.0 };
                    bytes.extend_from_slice(&s.to_be_bytes());
                }
            }
        }
        let p = t.join("colour.pfm");
        std::fs::write(&p, &bytes).unwrap();
        let d = read_depth(&p, DepthKind::Disparity, DEFAULT_PNG_SCALE).unwrap();
        assert_eq!(d.values, vec![3.0, 4.0, 1.0, 2.0]);
        // Little-endian grey with scale magnitude 2.
        let mut bytes = b"Pf\n2 1\n-2.0\n".to_vec();
        for v in [1.5f32, f32::NEG_INFINITY] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::write(&p, &bytes).unwrap();
        let d = read_depth(&p, DepthKind::Disparity, DEFAULT_PNG_SCALE).unwrap();
        assert_eq!(d.values, vec![3.0, f32::NEG_INFINITY]);
        // Our writer stores rows bottom-up.
        let d = DepthMap::new(1, 2, vec![10.0, 20.0], DepthKind::Distance).unwrap();
        write_depth(&p, &d, DEFAULT_PNG_SCALE).unwrap();
        let raw = std::fs::read(&p).unwrap();
        let header = b"Pf\n1 2\n-1\n".len();
        assert_eq!(&raw[header..header + 4], &20.0f32.to_le_bytes());
    }

    #[test]
    fn bad_depth_files_name_the_file() {
        let t = TempDir::new("depth-bad");
        let p = t.join("short.pfm");
        let mut bytes = b"Pf\n4 4\n-1\n".to_vec();
        bytes.extend_from_slice(&[0u8; 20]);
        std::fs::write(&p, &bytes).unwrap();
        let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
        assert!(
            matches!(e, LfError::Truncated { expected: 74, .. }),
            "{e:?}"
        );
        assert_msg(&e, "short.pfm");

        let p = t.join("huge.pfm");
        std::fs::write(&p, b"Pf\n4000000 4000000\n-1\n\0\0\0\0").unwrap();
        let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
        assert!(matches!(e, LfError::TooLarge { .. }), "{e:?}");
        assert_msg(&e, "huge.pfm");

        let p = t.join("magic.pfm");
        std::fs::write(&p, b"P6\n4 4\n255\n").unwrap();
        let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "magic.pfm");

        let p = t.join("scale.pfm");
        std::fs::write(&p, b"Pf\n1 1\nzero\n\0\0\0\0").unwrap();
        let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }), "{e:?}");
        assert_msg(&e, "scale.pfm");
        assert_msg(&e, "scale");

        // Scales that would make every value infinite or zero.
        for scale in ["1e300", "-1e-300"] {
            std::fs::write(&p, format!("Pf\n1 1\n{scale}\n\0\0\0\0")).unwrap();
            let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
            assert!(matches!(e, LfError::Field { .. }), "{scale}: {e:?}");
            assert_msg(&e, "scale");
        }

        // A second newline after the scale would shift every sample by a byte.
        let p = t.join("shifted.pfm");
        let mut bytes = b"Pf\n1 1\n-1\n\n".to_vec();
        bytes.extend_from_slice(&1.0f32.to_le_bytes());
        std::fs::write(&p, &bytes).unwrap();
        let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "shifted.pfm");
        assert_msg(&e, "exactly one whitespace byte");

        let p = t.join("empty.pfm");
        std::fs::write(&p, b"").unwrap();
        let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
        assert!(matches!(e, LfError::Truncated { .. }), "{e:?}");
        assert_msg(&e, "empty.pfm");

        let p = t.join("depth.tiff");
        let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }));
        assert_msg(&e, "depth.tiff");

        let p = t.join("cut.exr");
        write_depth(&p, &depth_with_specials(5, 5, DepthKind::Distance), 1.0).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        let e = read_depth(&p, DepthKind::Distance, 1.0).unwrap_err();
        assert!(matches!(e, LfError::Decode { .. }), "{e:?}");
        assert_msg(&e, "cut.exr");
    }

    #[test]
    fn exr_depth_size_and_samples_come_from_one_layer() {
        use exr::prelude::{
            AnyChannel, AnyChannels, Encoding, FlatSamples, Image, ImageAttributes, Layer,
            LayerAttributes, SmallVec, WritableImage,
        };
        let t = TempDir::new("depth-layers");
        let p = t.join("layers.exr");
        // Layer 0 (2 x 1) has no float channel; layer 1 (3 x 2) has the depth.
        let ids = Layer::new(
            (2, 1),
            LayerAttributes::named("ids"),
            Encoding::SMALL_LOSSLESS,
            AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
                "id",
                FlatSamples::U32(vec![1, 2]),
            )])),
        );
        let depth = Layer::new(
            (3, 2),
            LayerAttributes::named("depth"),
            Encoding::SMALL_LOSSLESS,
            AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
                "Z",
                FlatSamples::F32(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
            )])),
        );
        Image::from_layers(ImageAttributes::with_size((3, 2)), vec![ids, depth])
            .write()
            .to_file(&p)
            .unwrap();
        let d = read_depth(&p, DepthKind::Distance, 1.0).unwrap();
        assert_eq!((d.width, d.height), (3, 2));
        assert_eq!(d.values, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    fn png16_depth_claiming_more_than_its_file_can_hold_is_rejected() {
        let t = TempDir::new("depth-png-bomb");
        let p = t.join("bomb.png");
        std::fs::write(&p, png_header_only(20_000, 20_000, 0, 16)).unwrap();
        take_largest_reservation();
        let e = read_depth(&p, DepthKind::Distance, DEFAULT_PNG_SCALE).unwrap_err();
        assert!(matches!(e, LfError::TooLarge { .. }), "{e:?}");
        assert_msg(&e, "bomb.png");
        assert!(take_largest_reservation() < 1 << 20);
    }

    #[test]
    fn exr_depth_prefers_z_then_first_float_channel() {
        let t = TempDir::new("depth-chan");
        let p = t.join("multi.exr");
        views::write_exr_planes(
            &p,
            2,
            1,
            vec![
                ("A", vec![1.0, 1.0]),
                ("depth.Z", vec![5.0, 6.0]),
                ("B", vec![0.0, 0.0]),
            ],
        )
        .unwrap();
        let d = read_depth(&p, DepthKind::Distance, 1.0).unwrap();
        assert_eq!(d.values, vec![5.0, 6.0]);
        views::write_exr_planes(&p, 2, 1, vec![("B", vec![7.0, 8.0]), ("G", vec![0.0, 0.0])])
            .unwrap();
        let d = read_depth(&p, DepthKind::Distance, 1.0).unwrap();
        assert_eq!(d.values, vec![7.0, 8.0]);
    }
}
