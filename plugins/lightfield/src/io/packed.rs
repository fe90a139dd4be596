//! The packed light field: one memory-mappable `.lfvr` file.
//!
//! Reading maps the file and hands the views to the renderer without copying or decoding
//! ([`Store::Mapped`]), so opening even a multi-gigabyte light field is instant.
//!
//! # Layout (all integers little-endian)
//!
//! | Bytes | Content |
//! |---|---|
//! | 0..8 | magic `LFVRPACK` ([`PACKED_MAGIC`]) |
//! | 8..12 | `u32` version = 2 ([`PACKED_VERSION`]; version 1 files, without checksums, are read too) |
//! | 12..16 | `u32` `header_json_len`: length of the JSON header in bytes (at most 1 MiB) |
//! | 16..24 | version 2: `u64` checksum of the JSON header ([`super::checksum`]) |
//! | 24..24 + len | the JSON header (UTF-8; at 16 in version 1) |
//! | .. `views.offset` | zero padding (the writer pads to a multiple of 4096) |
//! | `views.offset` .. + `views.bytes` | every view's samples, layer-major exactly as [`ViewData`] holds them: layer `v * U + u`, `H` rows of `W` interleaved RGB pixels; `u8` bytes or `f32` little-endian |
//! | .. `depth.offset` | zero padding (the writer pads to a multiple of 4096) |
//! | `depth.offset` .. + `depth.bytes` | optional: the depth map, `W * H` `f32` little-endian, row-major, top row first |
//!
//! The JSON header:
//!
//! ```json
//! {
//!   "grid": [U, V],
//!   "size": [W, H],
//!   "sample": "u8" | "f32",
//!   "projection": { "type": "planar" },
//!   "calibration": { "type": "uncalibrated" },
//!   "views": { "offset": 4096, "bytes": 1234, "checksums": [c0, c1, ...] },
//!   "depth": { "kind": "distance" | "disparity", "offset": 8192, "bytes": 567, "checksum": c } | null
//! }
//! ```
//!
//! **Checksums** (version 2, [`super::checksum`] of the bytes): the header's is verified on
//! every read, and so is the depth map's (it is copied anyway); the views' (one per view, layer
//! order) only by [`verify_packed`] (`lfvr info --verify`), because reading maps the views
//! without touching them, which is what makes opening a large field instant.
//!
//! `projection` and `calibration` are spelled and validated as in the manifest
//! ([`super::manifest`]). A reader checks the payload `U V W H 3 sample_bytes` against
//! [`crate::lightfield::MAX_BYTES`], every size against the grid (`views.bytes = U V W H 3
//! sample_bytes`, `depth.bytes = W H 4`), offsets for alignment (a multiple of 4 for `f32` data)
//! and against the header, and the file length against the data ([`LfError::Truncated`]). Files
//! written by [`write_packed`] align every data block to 4096 bytes. The file must not be
//! modified while a light field read from it is alive (it is mapped, not copied);
//! [`write_packed`] replaces files atomically (a new file is renamed over the old one), which is
//! safe.

use super::{SampleType, check_projection_and_calibration};
use crate::atomic;
use crate::error::{LfError, Result};
use crate::lightfield::{
    AngularGrid, Calibration, DepthKind, DepthMap, LightField, Projection, Store, ViewData,
    check_dimensions, check_payload,
};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;
use std::sync::Arc;

/// The first 8 bytes of a packed light field.
pub const PACKED_MAGIC: &[u8; 8] = b"LFVRPACK";
/// The packed format version this code writes (it reads this one and version 1).
pub const PACKED_VERSION: u32 = 2;
/// The file extension of packed light fields (`scene.lfvr`).
pub const PACKED_EXTENSION: &str = "lfvr";
/// Data blocks are aligned to this many bytes by the writer.
pub const PACKED_ALIGN: usize = 4096;

const FIXED_HEADER: usize = 16;
/// Bytes before the JSON header in version 2: the fixed header and the header's checksum.
const HEADER_V2: usize = FIXED_HEADER + 8;
const MAX_HEADER_JSON: u64 = 1 << 20;

#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
#[serde(deny_unknown_fields)]
struct Region {
    offset: u64,
    bytes: u64,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields)]
struct ViewsRegion {
    offset: u64,
    bytes: u64,
    /// Version 2: each view's checksum, layer order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    checksums: Option<Vec<u64>>,
}

#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
#[serde(deny_unknown_fields)]
struct DepthRegion {
    kind: DepthKind,
    offset: u64,
    bytes: u64,
    /// Version 2: the depth samples' checksum.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    checksum: Option<u64>,
}

#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields)]
struct Header {
    grid: [u64; 2],
    size: [u64; 2],
    sample: SampleType,
    projection: Projection,
    calibration: Calibration,
    views: ViewsRegion,
    #[serde(default)]
    depth: Option<DepthRegion>,
}

/// `U V` of a header's grid, saturating (the grid is checked against its limits later).
fn to_usize_len(u: u64, v: u64) -> usize {
    usize::try_from(u.saturating_mul(v)).unwrap_or(usize::MAX)
}

fn round_up(x: usize, to: usize) -> usize {
    x.div_ceil(to) * to
}

fn not_packed(path: &Path) -> LfError {
    LfError::decode(
        path,
        format!(
            "not an lfvr packed light field (expected the magic {:?} at the start)",
            String::from_utf8_lossy(PACKED_MAGIC)
        ),
    )
}

/// Reads a packed light field by memory-mapping it (see the [module docs](self)): the views are
/// a [`Store::Mapped`] of the file, not a copy. The depth map, if any, is copied.
pub fn read_packed(path: &Path) -> Result<LightField> {
    Ok(open_packed(path)?.field)
}

/// A packed file read: the light field, the map it lives in, and what the header says of
/// the views (their checksums), with the format version.
struct Opened {
    field: LightField,
    map: Arc<memmap2::Mmap>,
    views: ViewsRegion,
    version: u32,
}

/// [`read_packed`], keeping the map and the views' header for [`verify_packed`].
fn open_packed(path: &Path) -> Result<Opened> {
    let file = super::fs::open_regular(path)?;
    let len = file.metadata().map_err(|e| LfError::io(path, e))?.len();
    if len < FIXED_HEADER as u64 {
        let mut head = [0u8; FIXED_HEADER];
        let got = super::read_up_to(&mut &file, &mut head).map_err(|e| LfError::io(path, e))?;
        let k = got.min(PACKED_MAGIC.len());
        if head[..k] != PACKED_MAGIC[..k] || got == 0 {
            return Err(not_packed(path));
        }
        return Err(LfError::Truncated {
            path: path.to_path_buf(),
            expected: FIXED_HEADER as u64,
            found: len,
        });
    }
    // SAFETY: the map is read-only and the file is only ever replaced atomically by this crate's
    // writers (a new inode is renamed over it), so the mapped bytes do not change underneath us;
    // the module docs tell users not to modify packed files in place while they are open.
    let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| LfError::io(path, e))?;
    let map = Arc::new(map);
    let bytes: &[u8] = &map;
    let found = bytes.len() as u64;
    if bytes.len() < FIXED_HEADER {
        return Err(LfError::Truncated {
            path: path.to_path_buf(),
            expected: FIXED_HEADER as u64,
            found,
        });
    }
    if &bytes[..8] != PACKED_MAGIC {
        return Err(not_packed(path));
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if !(1..=PACKED_VERSION).contains(&version) {
        return Err(LfError::field(
            path,
            "version",
            format!(
                "1 to {PACKED_VERSION} (the packed versions this reader knows), found {version}"
            ),
        ));
    }
    let json_len = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as u64;
    if json_len > MAX_HEADER_JSON {
        return Err(LfError::TooLarge {
            path: path.to_path_buf(),
            what: "header_json_len".into(),
            value: json_len,
            limit: MAX_HEADER_JSON,
        });
    }
    let json_start = if version >= 2 {
        HEADER_V2
    } else {
        FIXED_HEADER
    };
    let json_end = json_start as u64 + json_len;
    if found < json_end {
        return Err(LfError::Truncated {
            path: path.to_path_buf(),
            expected: json_end,
            found,
        });
    }
    let json = &bytes[json_start..json_end as usize];
    if version >= 2 {
        let stored =
            u64::from_le_bytes(bytes[FIXED_HEADER..HEADER_V2].try_into().expect("8 bytes"));
        if stored != super::checksum(json) {
            return Err(LfError::field(
                path,
                "header checksum",
                "the checksum of the JSON header stored at byte 16: the header is corrupt",
            ));
        }
    }
    let header: Header = serde_json::from_slice(json).map_err(|e| {
        LfError::field(
            path,
            "header",
            format!("a valid JSON header of an lfvr packed light field ({e})"),
        )
    })?;
    if version >= 2
        && (header.views.checksums.as_ref().map(Vec::len)
            != Some(to_usize_len(header.grid[0], header.grid[1]))
            || header.depth.is_some_and(|d| d.checksum.is_none()))
    {
        return Err(LfError::field(
            path,
            "views.checksums",
            "version 2: one checksum per view, and one for the depth map",
        ));
    }

    let to_usize = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
    let grid = AngularGrid::new(to_usize(header.grid[0]), to_usize(header.grid[1]));
    let (w, h) = (to_usize(header.size[0]), to_usize(header.size[1]));
    check_dimensions(path, grid, w, h)?;
    let sb = header.sample.bytes();
    check_payload(path, grid, w, h, sb)?;
    check_projection_and_calibration(path, &header.projection, &header.calibration)?;
    let n_samples = grid.len() * w * h * 3;

    let views = check_region(
        path,
        "views",
        Region {
            offset: header.views.offset,
            bytes: header.views.bytes,
        },
        (n_samples * sb) as u64,
        json_end,
        sb,
        found,
    )?;
    let views_end = header.views.offset + header.views.bytes;

    let data = match header.sample {
        SampleType::U8 => ViewData::U8(Store::Mapped {
            map: map.clone(),
            offset: views,
            len: n_samples,
        }),
        SampleType::F32 => {
            let ptr = map.as_ptr() as usize + views;
            if !ptr.is_multiple_of(std::mem::align_of::<f32>()) {
                return Err(LfError::field(
                    path,
                    "views.offset",
                    "an offset aligned for f32 samples (the map is not aligned)",
                ));
            }
            if cfg!(target_endian = "little") {
                ViewData::F32(Store::Mapped {
                    map: map.clone(),
                    offset: views,
                    len: n_samples,
                })
            } else {
                ViewData::F32(le_f32s(&bytes[views..views + n_samples * 4]).into())
            }
        }
    };

    let depth = match header.depth {
        None => None,
        Some(d) => {
            let region = Region {
                offset: d.offset,
                bytes: d.bytes,
            };
            let off = check_region(
                path,
                "depth",
                region,
                (w * h * 4) as u64,
                views_end,
                4,
                found,
            )?;
            let raw = &bytes[off..off + w * h * 4];
            if let Some(c) = d.checksum
                && c != super::checksum(raw)
            {
                return Err(LfError::field(
                    path,
                    "depth.checksum",
                    "the checksum of the depth samples: the depth map is corrupt",
                ));
            }
            Some(DepthMap::new(w, h, le_f32s(raw), d.kind)?)
        }
    };

    let field = LightField::new(
        grid,
        w,
        h,
        header.projection,
        header.calibration,
        data,
        depth,
    )?;
    Ok(Opened {
        field,
        map,
        views: header.views,
        version,
    })
}

/// What [`verify_packed`] checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PackedCheck {
    /// The file's format version.
    pub version: u32,
    /// Views whose checksum was verified (0 for a version 1 file, which has none).
    pub views_verified: usize,
}

/// Reads a packed light field (which verifies its header and depth checksums) and verifies
/// every view's checksum against its bytes; a mismatch is an error naming the view.
pub fn verify_packed(path: &Path) -> Result<PackedCheck> {
    let Opened {
        field: lf,
        map,
        views,
        version,
    } = open_packed(path)?;
    let sums = views.checksums.unwrap_or_default();
    let per_view = lf.samples_per_view() * SampleType::of(lf.views()).bytes();
    let start = views.offset as usize;
    let grid = lf.grid();
    // The views in parallel; the first corrupt one (in layer order) is reported.
    let bad = {
        use rayon::prelude::*;
        sums.par_iter()
            .enumerate()
            .filter(|&(i, want)| {
                super::checksum(&map[start + i * per_view..start + (i + 1) * per_view]) != *want
            })
            .map(|(i, _)| i)
            .min()
    };
    if let Some(i) = bad {
        return Err(LfError::field(
            path,
            format!("views.checksums[{i}]"),
            format!(
                "the checksum of view ({}, {}): its samples are corrupt",
                i % grid.u,
                i / grid.u
            ),
        ));
    }
    Ok(PackedCheck {
        version,
        views_verified: sums.len(),
    })
}

/// Validates a data region: exact size, alignment, after `min_offset`, inside the file.
fn check_region(
    path: &Path,
    name: &str,
    r: Region,
    expected_bytes: u64,
    min_offset: u64,
    align: usize,
    file_len: u64,
) -> Result<usize> {
    if r.bytes != expected_bytes {
        return Err(LfError::field(
            path,
            format!("{name}.bytes"),
            format!(
                "{expected_bytes} (from grid, size and sample), found {}",
                r.bytes
            ),
        ));
    }
    if r.offset < min_offset || !r.offset.is_multiple_of(align as u64) {
        return Err(LfError::field(
            path,
            format!("{name}.offset"),
            format!(
                "an offset at or after byte {min_offset} and a multiple of {align}, found {}",
                r.offset
            ),
        ));
    }
    let end = r.offset.checked_add(r.bytes).ok_or_else(|| {
        LfError::field(path, format!("{name}.offset"), "an offset inside the file")
    })?;
    if end > file_len {
        return Err(LfError::Truncated {
            path: path.to_path_buf(),
            expected: end,
            found: file_len,
        });
    }
    Ok(r.offset as usize)
}

/// `values` as little-endian bytes (what the file holds).
fn le_bytes(values: &[f32]) -> std::borrow::Cow<'_, [u8]> {
    if cfg!(target_endian = "little") {
        std::borrow::Cow::Borrowed(bytemuck::cast_slice(values))
    } else {
        std::borrow::Cow::Owned(values.iter().flat_map(|v| v.to_le_bytes()).collect())
    }
}

fn le_f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

fn write_f32s(w: &mut dyn Write, values: &[f32]) -> std::io::Result<()> {
    if cfg!(target_endian = "little") {
        w.write_all(bytemuck::cast_slice(values))
    } else {
        for chunk in values.chunks(16384) {
            let buf: Vec<u8> = chunk.iter().flat_map(|v| v.to_le_bytes()).collect();
            w.write_all(&buf)?;
        }
        Ok(())
    }
}

fn write_zeros(w: &mut dyn Write, n: usize) -> std::io::Result<()> {
    const Z: [u8; PACKED_ALIGN] = [0; PACKED_ALIGN];
    let mut left = n;
    while left > 0 {
        let k = left.min(Z.len());
        w.write_all(&Z[..k])?;
        left -= k;
    }
    Ok(())
}

/// Writes `lf` as a packed light field (see the [module docs](self)), atomically: the file is
/// written to a temporary sibling and renamed over `path` (an existing file is replaced).
pub fn write_packed(path: &Path, lf: &LightField) -> Result<()> {
    let grid = lf.grid();
    let (w, h) = (lf.width(), lf.height());
    let sample = SampleType::of(lf.views());
    let view_bytes = lf.views().len() * sample.bytes();
    let depth_bytes = w * h * 4;

    // Checksums of each view's bytes as stored (little-endian), and of the depth samples.
    let per_view = lf.samples_per_view();
    let view_sums: Vec<u64> = match lf.views() {
        ViewData::U8(s) => s
            .as_slice()
            .chunks(per_view.max(1))
            .map(super::checksum)
            .collect(),
        ViewData::F32(s) => s
            .as_slice()
            .chunks(per_view.max(1))
            .map(|c| super::checksum(&le_bytes(c)))
            .collect(),
    };
    let depth_sum = lf.depth().map(|d| super::checksum(&le_bytes(&d.values)));
    // The JSON length does not depend on the offsets' values beyond their digit count, so lay
    // out with a generous estimate and recompute until stable.
    let mut views_offset = PACKED_ALIGN;
    let (json, depth_offset) = loop {
        let depth_offset = round_up(views_offset + view_bytes, PACKED_ALIGN);
        let header = Header {
            grid: [grid.u as u64, grid.v as u64],
            size: [w as u64, h as u64],
            sample,
            projection: lf.projection().clone(),
            calibration: lf.calibration().clone(),
            views: ViewsRegion {
                offset: views_offset as u64,
                bytes: view_bytes as u64,
                checksums: Some(view_sums.clone()),
            },
            depth: lf.depth().map(|d| DepthRegion {
                kind: d.kind,
                offset: depth_offset as u64,
                bytes: depth_bytes as u64,
                checksum: depth_sum,
            }),
        };
        let json =
            serde_json::to_vec(&header).map_err(|e| LfError::io(path, std::io::Error::other(e)))?;
        let needed = round_up(HEADER_V2 + json.len(), PACKED_ALIGN);
        if needed == views_offset {
            break (json, depth_offset);
        }
        views_offset = needed;
    };
    let json_len = u32::try_from(json.len())
        .map_err(|_| LfError::Invalid(format!("{}: packed header too large", path.display())))?;

    atomic::write_file_with(path, |out| {
        out.write_all(PACKED_MAGIC)?;
        out.write_all(&PACKED_VERSION.to_le_bytes())?;
        out.write_all(&json_len.to_le_bytes())?;
        out.write_all(&super::checksum(&json).to_le_bytes())?;
        out.write_all(&json)?;
        write_zeros(out, views_offset - HEADER_V2 - json.len())?;
        match lf.views() {
            ViewData::U8(s) => out.write_all(s.as_slice())?,
            ViewData::F32(s) => write_f32s(out, s.as_slice())?,
        }
        if let Some(d) = lf.depth() {
            write_zeros(out, depth_offset - views_offset - view_bytes)?;
            write_f32s(out, &d.values)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::super::checksum;
    use super::*;
    use crate::io::test_util::*;

    fn is_mapped(lf: &LightField) -> bool {
        matches!(
            lf.views(),
            ViewData::U8(Store::Mapped { .. }) | ViewData::F32(Store::Mapped { .. })
        )
    }

    #[test]
    fn u8_round_trip_is_mapped_with_depth_and_calibration() {
        let t = TempDir::new("pack-u8");
        let mut lf = u8_field(AngularGrid::new(3, 2), 5, 4);
        lf.set_depth(Some(depth_with_specials(5, 4, DepthKind::Distance)))
            .unwrap();
        let p = t.join("scene.lfvr");
        write_packed(&p, &lf).unwrap();
        let back = read_packed(&p).unwrap();
        assert!(is_mapped(&back));
        assert_same_views(&back, &lf);
        assert_eq!(back.projection(), lf.projection());
        assert_eq!(back.calibration(), lf.calibration());
        assert!(same_f32(
            &back.depth().unwrap().values,
            &lf.depth().unwrap().values
        ));
        let raw = std::fs::read(&p).unwrap();
        assert_eq!(&raw[..8], b"LFVRPACK");
        assert_eq!(raw.len(), 2 * PACKED_ALIGN + 5 * 4 * 4);
        // Writing again over a mapped file is safe (atomic rename); the old map stays valid.
        write_packed(&p, &u8_field(AngularGrid::new(1, 1), 2, 2)).unwrap();
        assert_same_views(&back, &lf);
        assert_eq!(read_packed(&p).unwrap().grid(), AngularGrid::new(1, 1));
    }

    #[test]
    fn f32_round_trip_is_mapped_and_exact() {
        let t = TempDir::new("pack-f32");
        let mut lf = f32_field(AngularGrid::new(2, 2), 3, 3);
        lf.set_depth(Some(depth_with_specials(3, 3, DepthKind::Disparity)))
            .unwrap();
        let p = t.join("scene.lfvr");
        write_packed(&p, &lf).unwrap();
        let back = read_packed(&p).unwrap();
        assert!(is_mapped(&back));
        assert_same_views(&back, &lf);
        assert_eq!(back.calibration(), lf.calibration());
        assert_eq!(back.projection(), lf.projection());
        let d = back.depth().unwrap();
        assert_eq!(d.kind, DepthKind::Disparity);
        assert!(same_f32(&d.values, &lf.depth().unwrap().values));
        // Without depth.
        let lf = f32_field(AngularGrid::new(2, 1), 3, 3);
        write_packed(&p, &lf).unwrap();
        let back = read_packed(&p).unwrap();
        assert!(back.depth().is_none());
        assert_same_views(&back, &lf);
    }

    #[test]
    fn checksums_find_corrupt_headers_views_and_depth() {
        let t = TempDir::new("pack-sums");
        let mut lf = u8_field(AngularGrid::new(3, 2), 5, 4);
        lf.set_depth(Some(depth_with_specials(5, 4, DepthKind::Distance)))
            .unwrap();
        let p = t.join("scene.lfvr");
        write_packed(&p, &lf).unwrap();
        assert_eq!(
            verify_packed(&p).unwrap(),
            PackedCheck {
                version: 2,
                views_verified: 6
            }
        );
        let raw = std::fs::read(&p).unwrap();
        let json_len = u32::from_le_bytes(raw[12..16].try_into().unwrap()) as usize;
        let header: Header = serde_json::from_slice(&raw[HEADER_V2..HEADER_V2 + json_len]).unwrap();
        let views = header.views.offset as usize;
        let depth = header.depth.unwrap().offset as usize;
        let flip = |at: usize, name: &str| {
            let mut bad = raw.clone();
            bad[at] ^= 0x10;
            let q = t.join(name);
            std::fs::write(&q, &bad).unwrap();
            q
        };
        // A flipped payload byte of view (1, 1) (layer 4): the map loads, verify names it.
        let q = flip(views + 4 * 5 * 4 * 3 + 7, "view.lfvr");
        assert!(read_packed(&q).is_ok());
        let e = verify_packed(&q).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }), "{e:?}");
        assert_msg(&e, "view.lfvr");
        assert_msg(&e, "views.checksums[4]");
        assert_msg(&e, "view (1, 1)");
        // A flipped depth byte and a flipped header byte fail every read.
        let e = read_packed(&flip(depth + 3, "depth.lfvr")).unwrap_err();
        assert_msg(&e, "depth.checksum");
        let e = read_packed(&flip(HEADER_V2 + 3, "header.lfvr")).unwrap_err();
        assert_msg(&e, "header checksum");
        // The checksum covers every byte, and the length.
        assert_ne!(checksum(&[0; 8]), checksum(&[0; 9]));
        assert_ne!(checksum(b"abcdefgh"), checksum(b"abcdefgi"));
    }

    #[test]
    fn version_1_files_without_checksums_are_read() {
        // A version 1 file as earlier writers laid it out: the JSON at byte 16, no checksums.
        let t = TempDir::new("pack-v1");
        let json = format!(
            r#"{{"grid": [1, 1], "size": [2, 1], "sample": "u8", {PLAIN},
                "views": {{"offset": 4096, "bytes": 6}}}}"#
        );
        let mut raw = raw_file(&json, 1, 4096);
        raw.extend_from_slice(&[1, 2, 3, 4, 5, 6]);
        let p = t.join("v1.lfvr");
        std::fs::write(&p, &raw).unwrap();
        let lf = read_packed(&p).unwrap();
        let ViewData::U8(s) = lf.views() else {
            panic!("u8 views")
        };
        assert_eq!(s.as_slice(), &[1, 2, 3, 4, 5, 6]);
        assert_eq!(
            verify_packed(&p).unwrap(),
            PackedCheck {
                version: 1,
                views_verified: 0
            }
        );
    }

    #[test]
    fn truncated_file_is_reported() {
        let t = TempDir::new("pack-trunc");
        let mut lf = u8_field(AngularGrid::new(2, 2), 4, 4);
        lf.set_depth(Some(depth_with_specials(4, 4, DepthKind::Distance)))
            .unwrap();
        let p = t.join("full.lfvr");
        write_packed(&p, &lf).unwrap();
        let raw = std::fs::read(&p).unwrap();
        for (name, cut) in [
            ("cut-depth.lfvr", raw.len() - 1),
            ("cut-views.lfvr", PACKED_ALIGN + 10),
            ("cut-json.lfvr", 30),
            ("cut-fixed.lfvr", 12),
        ] {
            let q = t.join(name);
            std::fs::write(&q, &raw[..cut]).unwrap();
            let e = read_packed(&q).unwrap_err();
            assert!(
                matches!(e, LfError::Truncated { found, .. } if found == cut as u64),
                "{name}: {e:?}"
            );
            assert_msg(&e, name);
        }
    }

    #[test]
    fn bad_magic_is_not_a_packed_file() {
        let t = TempDir::new("pack-magic");
        for (name, bytes) in [
            ("png.lfvr", b"\x89PNG\r\n\x1a\n0000000000000000".to_vec()),
            ("short.lfvr", b"LFVX".to_vec()),
            ("empty.lfvr", Vec::new()),
        ] {
            let p = t.join(name);
            std::fs::write(&p, &bytes).unwrap();
            let e = read_packed(&p).unwrap_err();
            assert!(matches!(e, LfError::Decode { .. }), "{name}: {e:?}");
            assert_msg(&e, name);
            assert_msg(&e, "not an lfvr packed light field");
        }
    }

    fn raw_file(json: &str, version: u32, total: usize) -> Vec<u8> {
        let mut out = PACKED_MAGIC.to_vec();
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(json.as_bytes());
        out.resize(total.max(out.len()), 0);
        out
    }

    const PLAIN: &str =
        r#""projection": {"type": "planar"}, "calibration": {"type": "uncalibrated"}"#;

    #[test]
    fn absurd_header_dimensions_fail_before_allocating() {
        let t = TempDir::new("pack-absurd");
        for (name, grid, size, what) in [
            ("side.lfvr", "[1, 1]", "[100000000, 1]", "width"),
            ("grid.lfvr", "[65, 1]", "[1, 1]", "grid.u"),
            ("bytes.lfvr", "[64, 64]", "[60000, 60000]", "sample bytes"),
            ("huge.lfvr", "[1, 1]", "[18446744073709551615, 1]", "width"),
        ] {
            let json = format!(
                r#"{{"grid": {grid}, "size": {size}, "sample": "f32", {PLAIN},
                    "views": {{"offset": 4096, "bytes": 12}}}}"#
            );
            let p = t.join(name);
            std::fs::write(&p, raw_file(&json, 1, 4096 + 12)).unwrap();
            let e = read_packed(&p).unwrap_err();
            assert!(matches!(e, LfError::TooLarge { .. }), "{name}: {e:?}");
            assert_msg(&e, name);
            assert_msg(&e, what);
        }
        // An absurd JSON length.
        let mut raw = raw_file("{}", 1, 0);
        raw[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let p = t.join("jsonlen.lfvr");
        std::fs::write(&p, &raw).unwrap();
        let e = read_packed(&p).unwrap_err();
        assert!(matches!(e, LfError::TooLarge { .. }), "{e:?}");
        assert_msg(&e, "jsonlen.lfvr");
        assert_msg(&e, "header_json_len");
    }

    #[test]
    fn f32_payload_is_checked_with_four_bytes_per_sample() {
        let t = TempDir::new("pack-f32-bytes");
        // 64 x 64 views of 2048 x 1024 RGB: 25.8 GB as bytes (accepted), 103 GB as f32.
        let json = format!(
            r#"{{"grid": [64, 64], "size": [2048, 1024], "sample": "f32", {PLAIN},
                "views": {{"offset": 4096, "bytes": 103079215104}}}}"#
        );
        let p = t.join("f32.lfvr");
        std::fs::write(&p, raw_file(&json, 1, 4096)).unwrap();
        let e = read_packed(&p).unwrap_err();
        assert!(matches!(e, LfError::TooLarge { .. }), "{e:?}");
        assert_msg(&e, "f32.lfvr");
        assert_msg(&e, "sample bytes");
    }

    #[test]
    fn invalid_projection_and_calibration_name_the_field() {
        let t = TempDir::new("pack-proj");
        let header = |proj: &str, cal: &str| {
            format!(
                r#"{{"grid": [1, 1], "size": [1, 1], "sample": "f32", "projection": {proj},
                    "calibration": {cal}, "views": {{"offset": 4096, "bytes": 12}}}}"#
            )
        };
        let unc = r#"{"type": "uncalibrated"}"#;
        for (name, proj, cal, field) in [
            (
                "zero-width.lfvr",
                r#"{"type": "equirect", "hor_range_deg": [30, 30], "ver_range_deg": [-90, 90]}"#,
                unc,
                "projection.hor_range_deg",
            ),
            (
                "too-wide.lfvr",
                r#"{"type": "equirect", "hor_range_deg": [-200, 200], "ver_range_deg": [-90, 90]}"#,
                unc,
                "projection.hor_range_deg",
            ),
            (
                "focal.lfvr",
                r#"{"type": "perspective", "focal_px": [-3, 3], "principal_px": [0, 0]}"#,
                unc,
                "projection.focal_px",
            ),
            (
                "epipolar.lfvr",
                r#"{"type": "planar"}"#,
                r#"{"type": "epipolar_slope", "focal_length": 0.0}"#,
                "calibration.focal_length",
            ),
        ] {
            let p = t.join(name);
            std::fs::write(&p, raw_file(&header(proj, cal), 1, 4096 + 12)).unwrap();
            let e = read_packed(&p).unwrap_err();
            assert!(matches!(e, LfError::Field { .. }), "{name}: {e:?}");
            assert_msg(&e, name);
            assert_msg(&e, field);
        }
        let p = t.join("ok.lfvr");
        let proj =
            r#"{"type": "equirect", "hor_range_deg": [-90, 90], "ver_range_deg": [-45, 45]}"#;
        std::fs::write(&p, raw_file(&header(proj, unc), 1, 4096 + 12)).unwrap();
        assert!(read_packed(&p).is_ok());
    }

    #[test]
    fn inconsistent_headers_name_the_field() {
        let t = TempDir::new("pack-fields");
        let good = format!(
            r#"{{"grid": [1, 1], "size": [1, 1], "sample": "f32", {PLAIN},
                "views": {{"offset": 4096, "bytes": 12}}}}"#
        );
        let p = t.join("ok.lfvr");
        std::fs::write(&p, raw_file(&good, 1, 4096 + 12)).unwrap();
        assert!(read_packed(&p).is_ok());
        let cases = [
            ("version.lfvr", raw_file(&good, 3, 4096 + 12), "version"),
            (
                "bytes.lfvr",
                raw_file(&good.replace("\"bytes\": 12", "\"bytes\": 13"), 1, 8192),
                "views.bytes",
            ),
            (
                "align.lfvr",
                raw_file(&good.replace("4096", "4098"), 1, 8192),
                "views.offset",
            ),
            (
                "overlap.lfvr",
                raw_file(&good.replace("4096", "8"), 1, 8192),
                "views.offset",
            ),
            (
                "sample.lfvr",
                raw_file(&good.replace("\"f32\"", "\"u16\""), 1, 8192),
                "header",
            ),
            (
                "unknown.lfvr",
                raw_file(
                    &good.replace("\"grid\"", "\"colour\": 1, \"grid\""),
                    1,
                    8192,
                ),
                "header",
            ),
            (
                "depth.lfvr",
                raw_file(
                    &good.replace(
                        "}}",
                        r#"}, "depth": {"kind": "distance", "offset": 4100, "bytes": 4}}"#,
                    ),
                    1,
                    8192,
                ),
                "depth.offset",
            ),
        ];
        for (name, bytes, field) in cases {
            let p = t.join(name);
            std::fs::write(&p, &bytes).unwrap();
            let e = read_packed(&p).unwrap_err();
            assert!(matches!(e, LfError::Field { .. }), "{name}: {e:?}");
            assert_msg(&e, name);
            assert_msg(&e, field);
        }
    }
}
