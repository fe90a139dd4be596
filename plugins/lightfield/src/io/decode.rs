//! Decoding the views of a folder format: the first view's header checked before anything is
//! allocated, then every view decoded in parallel batches into one reserved buffer.

use super::{SampleType, alloc, reserve, views};
use crate::error::{LfError, Result};
use crate::lightfield::{AngularGrid, ViewData, check_dimensions, check_payload};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Decodes the views `files` (layer order) of `width x height` pixels into one buffer of
/// `sample` type, in parallel. A view of another size is a [`LfError::SizeMismatch`] naming it;
/// when several views fail, the error of the first (in layer order) is returned.
///
/// Nothing is allocated for the whole light field before the payload has passed
/// [`check_payload`] for `sample` (errors name `alloc_path`) and the first view's header (only
/// its header) has been read and found to be `width x height`. The buffer is then only reserved
/// ([`reserve`]) and filled view by view: a batch of views (one per thread) decodes in parallel
/// into per-view buffers (reused from batch to batch), which are appended in layer order, so the
/// big buffer's memory is committed only as views decode successfully.
pub(crate) fn decode_views(
    files: &[PathBuf],
    width: usize,
    height: usize,
    sample: SampleType,
    alloc_path: &Path,
) -> Result<ViewData> {
    let grid = AngularGrid::new(files.len(), 1);
    let n = width * height * 3;
    let open = |path: &PathBuf| -> Result<views::OpenView> {
        let view = views::open_view(path)?;
        if (view.width(), view.height()) != (width, height) {
            return Err(LfError::SizeMismatch {
                path: path.clone(),
                expected_w: width,
                expected_h: height,
                found_w: view.width(),
                found_h: view.height(),
            });
        }
        Ok(view)
    };
    let Some(first) = files.first() else {
        return Err(LfError::Invalid(format!(
            "{}: internal: no view files to decode",
            alloc_path.display()
        )));
    };
    if width == 0 || height == 0 {
        return Err(LfError::Invalid(format!(
            "{}: internal: views of {width}x{height} pixels",
            alloc_path.display()
        )));
    }
    check_payload(alloc_path, grid, width, height, sample.bytes())?;
    drop(open(first)?);
    match sample {
        SampleType::U8 => decode_in_batches(files, n, alloc_path, |path, out: &mut [u8]| {
            open(path)?.decode_u8(out)
        })
        .map(|data| ViewData::U8(data.into())),
        SampleType::F32 => decode_in_batches(files, n, alloc_path, |path, out: &mut [f32]| {
            open(path)?.decode_f32(out)
        })
        .map(|data| ViewData::F32(data.into())),
    }
}

/// Decodes `files` of `n` samples each with `decode`, a batch at a time (in parallel), appending
/// each view to a buffer reserved for all of them; returns the first error in layer order.
fn decode_in_batches<T: Copy + Default + Send + Sync>(
    files: &[PathBuf],
    n: usize,
    alloc_path: &Path,
    decode: impl Fn(&PathBuf, &mut [T]) -> Result<()> + Sync,
) -> Result<Vec<T>> {
    let mut data = reserve::<T>(alloc_path, files.len() * n)?;
    let batch = rayon::current_num_threads().clamp(1, files.len());
    let mut buffers: Vec<Vec<T>> = Vec::with_capacity(batch);
    for group in files.chunks(batch) {
        while buffers.len() < group.len() {
            buffers.push(alloc::<T>(&group[buffers.len()], n)?);
        }
        let results: Vec<Result<()>> = buffers
            .par_iter_mut()
            .zip(group.par_iter())
            .map(|(buf, path)| decode(path, buf))
            .collect();
        for (result, buf) in results.into_iter().zip(&buffers) {
            result?;
            data.extend_from_slice(buf);
        }
    }
    Ok(data)
}

/// The size and sample type of the first view of a folder layout: its size is checked with
/// [`check_dimensions`] and [`check_payload`] (with the bytes of that sample type) for the whole
/// grid, from its header only, before anything is allocated. 8-bit views give
/// [`SampleType::U8`], 16-bit and EXR views [`SampleType::F32`].
pub(crate) fn probe_first_view(
    path: &Path,
    grid: AngularGrid,
) -> Result<(usize, usize, SampleType)> {
    let view = views::open_view(path)?;
    let (w, h) = (view.width(), view.height());
    check_dimensions(path, grid, w, h)?;
    let sample = if view.is_8bit() {
        SampleType::U8
    } else {
        SampleType::F32
    };
    check_payload(path, grid, w, h, sample.bytes())?;
    Ok((w, h, sample))
}

/// The size and views of a folder layout without a manifest (HCI, Lytro), whose size is the
/// first view's: [`probe_first_view`], then [`decode_views`]. When a later view's size differs and
/// the second view has that size too, the first view is the odd one out and the error names
/// it (with the size the others have), not the first view that disagrees with it.
pub(crate) fn decode_folder_views(
    paths: &[PathBuf],
    grid: AngularGrid,
    dir: &Path,
) -> Result<(usize, usize, ViewData)> {
    let (w, h, sample) = probe_first_view(&paths[0], grid)?;
    let views = decode_views(paths, w, h, sample, dir).map_err(|e| match e {
        LfError::SizeMismatch {
            ref path,
            found_w,
            found_h,
            ..
        } if paths.len() > 1 && *path != paths[0] => {
            let second = views::open_view(&paths[1]).map(|v| (v.width(), v.height()));
            if second.is_ok_and(|s| s == (found_w, found_h)) {
                LfError::SizeMismatch {
                    path: paths[0].clone(),
                    expected_w: found_w,
                    expected_h: found_h,
                    found_w: w,
                    found_h: h,
                }
            } else {
                e
            }
        }
        e => e,
    })?;
    Ok((w, h, views))
}
