//! Generated data cached on disk: light fields, rendered once and then memory-mapped from a
//! packed `.lfvr` file, and multi-view + depth datasets, rendered once into an MPEG folder. The
//! CLI's benchmarks, demo and experiments and the Bevy examples share the cache, so the built-in
//! scenes need no download and are rendered only on the first run.
//!
//! A cache key is the hash of [`CACHE_VERSION`] and the JSON of everything the rendering depends
//! on (the scene, the camera or camera file, the scale and the supersampling): an edited scene
//! or camera gets a new entry, and so does every entry when the renderer's output changes.

use crate::error::Result;
use crate::io::{self, Format};
use crate::lightfield::LightField;
use crate::mpeg::CameraFile;
use crate::mvd::{CAMERAS_FILE, write_mvd};
use crate::render::{LightFieldCamera, RenderOptions, Scene, render_light_field};
use std::path::{Path, PathBuf};

/// The cache folder (not in any repository): `$LFVR_CACHE_DIR`, else `$XDG_CACHE_HOME/lfvr`,
/// else `~/.cache/lfvr`, else a folder in the system's temporary directory.
pub fn cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("LFVR_CACHE_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("lfvr");
    }
    std::env::var_os("HOME")
        .map(|h| PathBuf::from(h).join(".cache/lfvr"))
        .unwrap_or_else(|| std::env::temp_dir().join("lfvr-cache"))
}

/// The 64-bit FNV-1a hash (cache keys).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

/// The version of the cached renderings, part of every key: raise it when a change to the
/// renderer, the scenes' defaults or a file format changes what a key's entry holds.
pub const CACHE_VERSION: u32 = 2;

/// The hash of the version and the parts of a key.
fn key_hash(parts: &[&str]) -> u64 {
    let mut key = format!("lfvr-cache-v{CACHE_VERSION}");
    for p in parts {
        key.push('|');
        key.push_str(p);
    }
    fnv1a(key.as_bytes())
}

/// A label as a file-name part.
fn file_label(label: &str) -> String {
    label.replace(['/', '\\', '.'], "_")
}

/// The cache file of a rendering: named after `label` and the grid and size, keyed by a hash
/// of the scene, the camera and the supersampling.
pub fn cache_path(
    dir: &Path,
    label: &str,
    scene: &Scene,
    camera: &LightFieldCamera,
    spp: usize,
) -> PathBuf {
    let camera_json = serde_json::to_string(camera).expect("a camera serializes");
    let hash = key_hash(&[&scene.to_json(), &camera_json, &format!("spp{spp}")]);
    let (w, h) = (camera.base.width(), camera.base.height());
    dir.join(format!(
        "{}-{}x{}-{}x{}-{hash:016x}.lfvr",
        file_label(label),
        camera.grid.u,
        camera.grid.v,
        w,
        h,
    ))
}

/// The cache folder of a multi-view + depth dataset of every source camera of `file` rendered
/// from `scene` at `scale` with `spp x spp` samples per pixel: `mvd-<content name>-<hash>`.
pub fn mvd_cache_path(
    dir: &Path,
    file: &CameraFile,
    scene: &Scene,
    scale: f64,
    spp: usize,
) -> PathBuf {
    let hash = key_hash(&[
        &file.to_json_string(),
        &scene.to_json(),
        &format!("scale{scale}"),
        &format!("spp{spp}"),
    ]);
    let content = file.content_name.as_deref().unwrap_or("rig");
    dir.join(format!("mvd-{}-{hash:016x}", file_label(content)))
}

/// What [`cached_light_field`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CacheUse {
    /// The field was read from the cache.
    Hit(PathBuf),
    /// The field was rendered and written to the cache.
    Rendered(PathBuf),
}

impl CacheUse {
    /// The cache file.
    pub fn path(&self) -> &PathBuf {
        match self {
            Self::Hit(p) | Self::Rendered(p) => p,
        }
    }
}

/// The light field of `camera` on `scene`: read from the [`cache_dir`] when present and
/// readable, otherwise rendered (`progress` as in [`RenderOptions::progress`]) and written to
/// the cache atomically, then read back memory-mapped. An unreadable cache file is rendered
/// again.
pub fn cached_light_field(
    label: &str,
    scene: &Scene,
    camera: &LightFieldCamera,
    spp: usize,
    progress: Option<&(dyn Fn(u64) + Sync)>,
) -> Result<(LightField, CacheUse)> {
    cached_light_field_in(&cache_dir(), label, scene, camera, spp, progress)
}

/// [`cached_light_field`] with the cache in `dir`.
pub fn cached_light_field_in(
    dir: &Path,
    label: &str,
    scene: &Scene,
    camera: &LightFieldCamera,
    spp: usize,
    progress: Option<&(dyn Fn(u64) + Sync)>,
) -> Result<(LightField, CacheUse)> {
    let path = cache_path(dir, label, scene, camera, spp);
    if path.exists()
        && let Ok(lf) = io::read_light_field(&path)
    {
        return Ok((lf, CacheUse::Hit(path)));
    }
    let opts = RenderOptions {
        samples_per_axis: spp.max(1),
        progress,
        ..Default::default()
    };
    let lf = render_light_field(scene, camera, &opts)?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| crate::LfError::io(dir, e))?;
    }
    io::write_light_field(&path, &lf, Format::Packed, true)?;
    Ok((io::read_light_field(&path)?, CacheUse::Rendered(path)))
}

/// The dataset folder of every source camera of `file` on `scene` at `scale` with `spp x spp`
/// samples per pixel: the cached one in `dir` when it is complete, otherwise rendered into it
/// (atomically: a folder is there whole or not at all).
pub fn cached_mvd_in(
    dir: &Path,
    file: &CameraFile,
    scene: &Scene,
    scale: f64,
    spp: usize,
) -> Result<CacheUse> {
    let path = mvd_cache_path(dir, file, scene, scale, spp);
    if path.join(CAMERAS_FILE).is_file() {
        return Ok(CacheUse::Hit(path));
    }
    let opts = RenderOptions {
        samples_per_axis: spp.max(1),
        ..Default::default()
    };
    std::fs::create_dir_all(dir).map_err(|e| crate::LfError::io(dir, e))?;
    write_mvd(&path, scene, file, &[], scale, &opts, true)?;
    Ok(CacheUse::Rendered(path))
}

/// [`cached_mvd_in`] in the [`cache_dir`].
pub fn cached_mvd(file: &CameraFile, scene: &Scene, scale: f64, spp: usize) -> Result<CacheUse> {
    cached_mvd_in(&cache_dir(), file, scene, scale, spp)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AngularGrid;
    use crate::render::Camera;

    #[test]
    fn renders_once_then_reads_the_cache() {
        let dir_scratch = crate::test_support::TempDir::new("cache-test");
        let dir = dir_scratch.path().to_path_buf();
        let _ = std::fs::remove_dir_all(&dir);
        let scene = Scene::by_name("planes").unwrap();
        let camera = LightFieldCamera {
            base: Camera::full_equirect(32, 16),
            grid: AngularGrid::new(2, 2),
            baseline_m: 0.01,
        };
        let (a, first) = cached_light_field_in(&dir, "t", &scene, &camera, 1, None).unwrap();
        assert!(matches!(first, CacheUse::Rendered(_)));
        let (b, second) = cached_light_field_in(&dir, "t", &scene, &camera, 1, None).unwrap();
        assert_eq!(second, CacheUse::Hit(first.path().clone()));
        assert_eq!(a.centre_view().data, b.centre_view().data);
        // The key depends on the camera and the supersampling.
        let other = LightFieldCamera {
            baseline_m: 0.02,
            ..camera.clone()
        };
        let p = |c: &LightFieldCamera, spp| cache_path(&dir, "t", &scene, c, spp);
        assert_ne!(p(&camera, 1), p(&other, 1));
        assert_ne!(p(&camera, 1), p(&camera, 2));
        // A corrupt cache file is rendered again.
        std::fs::write(first.path(), b"not a light field").unwrap();
        let (_, third) = cached_light_field_in(&dir, "t", &scene, &camera, 1, None).unwrap();
        assert!(matches!(third, CacheUse::Rendered(_)));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_edited_scene_or_rig_gets_its_own_dataset() {
        let dir_scratch = crate::test_support::TempDir::new("mvd-cache");
        let dir = dir_scratch.path().to_path_buf();
        let _ = std::fs::remove_dir_all(&dir);
        let file = crate::mpeg::RigLayout::Museum.default_file();
        let scene = Scene::lab();
        let first = cached_mvd_in(&dir, &file, &scene, 1.0 / 64.0, 1).unwrap();
        assert!(matches!(first, CacheUse::Rendered(_)));
        let second = cached_mvd_in(&dir, &file, &scene, 1.0 / 64.0, 1).unwrap();
        assert_eq!(second, CacheUse::Hit(first.path().clone()));
        assert!(crate::mvd::MvdDataset::open(first.path()).is_ok());
        // Every part of the key counts: the scene's content (not only its name), the rig, the
        // scale and the supersampling.
        let key = |f: &CameraFile, s: &Scene, scale, spp| mvd_cache_path(&dir, f, s, scale, spp);
        let base = key(&file, &scene, 0.5, 1);
        let mut edited = scene.clone();
        edited.objects.pop();
        assert_ne!(key(&file, &edited, 0.5, 1), base);
        let mut moved = file.clone();
        moved.cameras[0].position.x += 0.01;
        assert_ne!(key(&moved, &scene, 0.5, 1), base);
        assert_ne!(key(&file, &scene, 0.25, 1), base);
        assert_ne!(key(&file, &scene, 0.5, 2), base);
        assert_eq!(key(&file, &scene, 0.5, 1), base);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
