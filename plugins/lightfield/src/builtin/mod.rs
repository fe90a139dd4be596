//! The built-in data, by name: what the examples open without a path, and what a Bevy app
//! opens as `lfvr://NAME` (`lfvr_assets::BuiltinDataPlugin`).
//!
//! | name | what | default |
//! |---|---|---|
//! | `lab`, `lab/WxH` | the lab scene as a light-field panorama: 7 x 7 equirectangular views of `W x H` pixels with exact depth | 1536 x 768 |
//! | `museum`, `museum/SCALE` | the Museum-like rig (24 outward-facing 180-degree cameras) in the museum scene, as an MPEG multi-view + depth dataset at `SCALE` times the rig's 2048 x 2048 | 0.25 |
//!
//! Each is rendered by the ground-truth ray tracer on first use and kept in the cache folder
//! ([`cached::cache_dir`]); later uses read the cache.

pub mod cached;

use crate::AngularGrid;
use crate::error::{LfError, Result};
use crate::mpeg::RigLayout;
use crate::render::{LightFieldCamera, Scene};
use cached::CacheUse;
use std::path::{Path, PathBuf};

/// The size of the built-in lab panorama's views without one in the name (pixels).
pub const LAB_SIZE: (usize, usize) = (1536, 768);
/// The built-in Museum-like dataset's scale without one in the name.
pub const MUSEUM_SCALE: f64 = 0.25;
/// The largest built-in lab panorama (pixels per side; 7 x 7 views of 8192 x 4096 are 6.6 GB).
pub const LAB_MAX_SIDE: usize = 8192;

/// One item of the built-in data (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Builtin {
    /// The lab panorama with views of `width x height` pixels.
    Lab {
        /// View width in pixels.
        width: usize,
        /// View height in pixels.
        height: usize,
    },
    /// The Museum-like dataset at `scale` times the rig's size (`0 < scale <= 1`).
    Museum {
        /// Scale of the rig's 2048 x 2048 views.
        scale: f64,
    },
}

impl Builtin {
    /// What [`Builtin::parse`] accepts, for messages.
    pub const NAMES: &'static str =
        "lab, lab/WxH (a light field), museum, museum/SCALE (a multi-view dataset)";

    /// The item a name gives (`lab`, `lab/512x256`, `museum`, `museum/0.0625`).
    pub fn parse(name: &str) -> Result<Self> {
        let bad = |why: String| LfError::Invalid(format!("built-in data `{name}`: {why}"));
        let (base, arg) = match name.split_once('/') {
            Some((b, a)) => (b, Some(a)),
            None => (name, None),
        };
        match (base, arg) {
            ("lab", None) => Ok(Self::Lab {
                width: LAB_SIZE.0,
                height: LAB_SIZE.1,
            }),
            ("lab", Some(size)) => {
                let (w, h) = size
                    .split_once('x')
                    .and_then(|(w, h)| Some((w.parse::<usize>().ok()?, h.parse::<usize>().ok()?)))
                    .ok_or_else(|| bad(format!("`{size}` is not a size WxH in pixels")))?;
                if !(1..=LAB_MAX_SIDE).contains(&w) || !(1..=LAB_MAX_SIDE).contains(&h) {
                    return Err(bad(format!("each side must be 1 to {LAB_MAX_SIDE} pixels")));
                }
                Ok(Self::Lab {
                    width: w,
                    height: h,
                })
            }
            ("museum", None) => Ok(Self::Museum {
                scale: MUSEUM_SCALE,
            }),
            ("museum", Some(s)) => match s.parse::<f64>() {
                Ok(scale) if scale > 0.0 && scale <= 1.0 => Ok(Self::Museum { scale }),
                _ => Err(bad(format!("the scale `{s}` must be a number in (0, 1]"))),
            },
            _ => Err(bad(format!(
                "no such item; the built-in data: {}",
                Self::NAMES
            ))),
        }
    }

    /// Whether it is a light field (else a multi-view dataset).
    pub fn is_light_field(&self) -> bool {
        matches!(self, Self::Lab { .. })
    }

    /// What it is, in words (for logs).
    pub fn describe(&self) -> String {
        match self {
            Self::Lab { width, height } => {
                format!("the built-in lab panorama (7x7 views of {width}x{height})")
            }
            Self::Museum { scale } => {
                format!("the built-in Museum-like rig (24 views at scale {scale})")
            }
        }
    }

    /// Where the cache in `dir` keeps it: a light field's file, a dataset's folder.
    pub fn cache_path(&self, dir: &Path) -> PathBuf {
        match *self {
            Self::Lab { width, height } => {
                let (label, scene, camera) = lab(width, height);
                cached::cache_path(dir, label, &scene, &camera, 1)
            }
            Self::Museum { scale } => cached::mvd_cache_path(
                dir,
                &RigLayout::Museum.default_file(),
                &Scene::museum(),
                scale,
                1,
            ),
        }
    }

    /// Its path in the cache in `dir`, rendered into it first if it is not there.
    pub fn ensure_in(&self, dir: &Path) -> Result<CacheUse> {
        match *self {
            Self::Lab { width, height } => {
                let (label, scene, camera) = lab(width, height);
                Ok(cached::cached_light_field_in(dir, label, &scene, &camera, 1, None)?.1)
            }
            Self::Museum { scale } => cached::cached_mvd_in(
                dir,
                &RigLayout::Museum.default_file(),
                &Scene::museum(),
                scale,
                1,
            ),
        }
    }

    /// [`Builtin::ensure_in`] the user's cache folder ([`cached::cache_dir`]).
    pub fn ensure(&self) -> Result<CacheUse> {
        self.ensure_in(&cached::cache_dir())
    }
}

/// The cache label, scene and camera of the lab panorama of `width x height`.
fn lab(width: usize, height: usize) -> (&'static str, Scene, LightFieldCamera) {
    let scene = Scene::lab();
    let camera = LightFieldCamera::lab_panorama(AngularGrid::new(7, 7), width, height);
    ("lab", scene, camera)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_with_their_defaults_and_bad_ones_say_what_exists() {
        assert_eq!(
            Builtin::parse("lab").unwrap(),
            Builtin::Lab {
                width: 1536,
                height: 768
            }
        );
        assert_eq!(
            Builtin::parse("lab/64x32").unwrap(),
            Builtin::Lab {
                width: 64,
                height: 32
            }
        );
        assert_eq!(
            Builtin::parse("museum/0.0625").unwrap(),
            Builtin::Museum { scale: 0.0625 }
        );
        assert!(Builtin::parse("museum").unwrap() == Builtin::Museum { scale: 0.25 });
        for (bad, says) in [
            ("garden", "no such item"),
            ("lab/64", "is not a size"),
            ("lab/0x32", "1 to 8192"),
            ("museum/2", "in (0, 1]"),
            ("museum/nan", "in (0, 1]"),
        ] {
            let e = Builtin::parse(bad).unwrap_err().to_string();
            assert!(e.contains(&format!("`{bad}`")) && e.contains(says), "{e}");
        }
    }

    /// An item is rendered into the cache once, then read from it, at the path it names.
    #[test]
    fn an_item_is_rendered_once_into_the_cache() {
        let dir = crate::test_support::TempDir::new("builtin");
        let lab = Builtin::parse("lab/32x16").unwrap();
        let first = lab.ensure_in(dir.path()).unwrap();
        assert!(matches!(first, CacheUse::Rendered(_)), "{first:?}");
        assert_eq!(first.path(), &lab.cache_path(dir.path()));
        let lf = crate::io::read_light_field(first.path()).unwrap();
        assert_eq!(
            (lf.width(), lf.height(), lf.grid()),
            (32, 16, AngularGrid::new(7, 7))
        );
        let again = lab.ensure_in(dir.path()).unwrap();
        assert_eq!(again, CacheUse::Hit(first.path().clone()));
    }
}
