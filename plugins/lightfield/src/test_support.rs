//! Shared support for the suite's tests (and for experiment scripts that test their own
//! pipelines): scratch folders, approximate equality and a light-field fixture. The seeded
//! generator is [`crate::stats::seeded_rng`].

use crate::lightfield::{
    AngularGrid, Calibration, DepthKind, DepthMap, LightField, Projection, ViewData,
};
use glam::DVec3;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A fresh, empty temporary folder, unique in the process (`<temp>/lfvr-<tag>-<pid>-<n>`),
/// removed with everything in it when dropped.
#[derive(Debug)]
pub struct TempDir(PathBuf);

impl TempDir {
    /// Creates the folder (after removing anything a crashed run left at its path).
    pub fn new(tag: &str) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let p = std::env::temp_dir().join(format!("lfvr-{tag}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p)
            .unwrap_or_else(|e| panic!("cannot create the scratch folder {}: {e}", p.display()));
        Self(p)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// A path inside the folder.
    pub fn join(&self, rel: impl AsRef<Path>) -> PathBuf {
        self.0.join(rel)
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Whether two light fields hold the same samples bit for bit: grid, size, sample type and
/// every view sample, and the same depth map (kind, size and every value's bits), or none.
pub fn same_samples(a: &LightField, b: &LightField) -> bool {
    let bits = |s: &[f32]| s.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let views = match (a.views(), b.views()) {
        (ViewData::U8(x), ViewData::U8(y)) => x.as_slice() == y.as_slice(),
        (ViewData::F32(x), ViewData::F32(y)) => bits(x.as_slice()) == bits(y.as_slice()),
        _ => false,
    };
    let depth = match (a.depth(), b.depth()) {
        (None, None) => true,
        (Some(x), Some(y)) => {
            (x.kind, x.width, x.height) == (y.kind, y.width, y.height)
                && bits(&x.values) == bits(&y.values)
        }
        _ => false,
    };
    a.grid() == b.grid() && (a.width(), a.height()) == (b.width(), b.height()) && views && depth
}

/// Whether two vectors are within `tol` of each other (Euclidean distance).
pub fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
    (a - b).length() <= tol
}

/// The built-in Museum-like rig's 24 views rendered from the `museum` scene at `scale` of the
/// rig's 2048 x 2048 (1/32: 64 x 64 pixels) into `dir` (the dataset the 3DoF+ tests share).
pub fn museum_dataset(dir: &Path, scale: f64) {
    crate::mvd::write_mvd(
        dir,
        &crate::render::Scene::museum(),
        &crate::mpeg::RigLayout::Museum.default_file(),
        &[],
        scale,
        &crate::render::RenderOptions::default(),
        true,
    )
    .expect("the Museum-like test dataset renders");
}

/// A full-panorama test field: fine hashed texture that differs per view, and a depth map of two
/// per-step disparities, `left` for the left half of the panorama and `right` for the right.
pub fn two_depth_field(grid: AngularGrid, w: usize, h: usize, left: f32, right: f32) -> LightField {
    let mut lf = LightField::from_u8_views(
        grid,
        w,
        h,
        Projection::full_equirect(),
        Calibration::Uncalibrated,
        |u, v| {
            (0..w * h * 3)
                .map(|i| {
                    let (p, c) = (i / 3, i % 3);
                    let (x, y) = (p % w, p / w);
                    let k = (x * 7 + y * 13 + c * 29 + u * 3 + v * 5) as u32;
                    (k.wrapping_mul(2654435761) >> 24) as u8
                })
                .collect()
        },
    )
    .expect("a valid test field");
    let values = (0..w * h)
        .map(|i| if i % w < w / 2 { left } else { right })
        .collect();
    lf.set_depth(Some(
        DepthMap::new(w, h, values, DepthKind::Disparity).expect("a valid depth map"),
    ))
    .expect("a depth map of the field's size");
    lf
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scratch_folders_are_unique_and_removed() {
        let (a, b) = (TempDir::new("t"), TempDir::new("t"));
        assert_ne!(a.path(), b.path());
        std::fs::write(a.join("f"), b"x").unwrap();
        let p = a.path().to_path_buf();
        drop(a);
        assert!(!p.exists());
        let lf = two_depth_field(AngularGrid::new(2, 2), 8, 4, 0.5, -0.5);
        let d = lf.depth().unwrap();
        assert_eq!((d.values[0], d.values[7]), (0.5, -0.5));
        assert!(close(DVec3::X, DVec3::X * 1.0001, 1e-3));
    }
}
