//! Generated light fields cached on disk: rendered once, then memory-mapped from a packed
//! `.lfvr` file. The CLI's benchmarks and demo and the Bevy examples share the cache, so the
//! built-in scenes need no download and are rendered only on the first run.

use super::{LightFieldCamera, RenderOptions, Scene, render_light_field};
use crate::error::Result;
use crate::io::{self, Format};
use crate::lightfield::LightField;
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

/// The cache file of a rendering: named after `label` and the grid and size, keyed by a hash
/// of the scene, the camera and the supersampling.
pub fn cache_path(
    dir: &Path,
    label: &str,
    scene: &Scene,
    camera: &LightFieldCamera,
    spp: usize,
) -> PathBuf {
    let key = format!("{}|{camera:?}|{spp}", scene.to_json());
    let (w, h) = (camera.base.width(), camera.base.height());
    dir.join(format!(
        "{}-{}x{}-{}x{}-{:016x}.lfvr",
        label.replace(['/', '\\', '.'], "_"),
        camera.grid.u,
        camera.grid.v,
        w,
        h,
        fnv1a(key.as_bytes())
    ))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::AngularGrid;
    use crate::render::Camera;

    #[test]
    fn renders_once_then_reads_the_cache() {
        let dir = std::env::temp_dir().join(format!("lfvr-cache-test-{}", std::process::id()));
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
}
