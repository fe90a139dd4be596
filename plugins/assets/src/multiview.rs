//! Multi-view + depth datasets (thesis chapter 4: a camera array's views with depth maps, in
//! the MPEG format) as Bevy assets.
//!
//! A [`MultiViewDataset`] is one frame of a dataset folder: an MPEG camera file
//! (`cameras.json`) with TMIV-named YUV textures and depth maps, read by the core
//! ([`lightfield::mvd::MvdDataset`]; YUV 4:2:0 or 4:0:0 of 8 to 16 bits). It holds
//!
//! - the source views in memory ([`LoadedView`]: camera, colour, depth in metres), which the
//!   view selector and the CPU synthesizer read;
//! - the colours as **one texture array** (`Rgba8Unorm`, the stored values, layer `i` = view
//!   `i`) and the depths as another (`R32Float`, metres, NaN where invalid), for GPU passes.
//!
//! Load it by path with the asset type named, a dataset folder or its camera file:
//! `server.load::<MultiViewDataset>("museum")` or `server.load::<MultiViewDataset>(
//! "museum/cameras.json")`. Sequences are stepped with [`MultiViewLoaderSettings::frame`]
//! (the frame's offset in every YUV file). A dataset larger than the GPU allows is
//! down-scaled by the smallest integer factor that fits, with a warning
//! ([`LoadedView::downscale`]).

use super::*;
use lightfield::mpeg::CameraFile;
use lightfield::mvd::{CAMERAS_FILE, LoadedView, MvdDataset};

/// One frame of a multi-view + depth dataset, in memory and on the GPU (see the module docs).
#[derive(Asset, TypePath, Debug, Clone)]
pub struct MultiViewDataset {
    /// The dataset folder.
    pub dir: PathBuf,
    /// Its camera file, as written (the loaded views' cameras carry the down-scaled sizes).
    pub cameras: CameraFile,
    /// The frame loaded.
    pub frame: u32,
    /// The down-scaling factor applied on load.
    pub downscale: u32,
    /// The source views with both files, in the camera file's order (down-scaled).
    pub views: Arc<[LoadedView]>,
    /// The colours, one texture-array layer per view (`Rgba8Unorm`, alpha 1).
    pub colors: Handle<Image>,
    /// The depths in metres, one layer per view (`R32Float`, NaN where invalid).
    pub depths: Handle<Image>,
}

/// Settings of the dataset loader (`load_builder().with_settings(..)`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MultiViewLoaderSettings {
    /// The frame of a sequence (0: the first).
    pub frame: u32,
    /// Integer down-scaling factor (1: full resolution); raised further when the views do not
    /// fit the GPU.
    pub downscale: u32,
}

impl Default for MultiViewLoaderSettings {
    fn default() -> Self {
        Self {
            frame: 0,
            downscale: 1,
        }
    }
}

/// The dataset the 3DoF+ plugins select from and synthesize.
#[derive(Resource, Clone, Debug, PartialEq, Eq)]
pub struct ActiveDataset(pub Handle<MultiViewDataset>);

/// Why a dataset could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MultiViewLoadError {
    /// The core reader failed (it names the file and the field).
    #[error(transparent)]
    Core(#[from] lightfield::LfError),
    /// The asset does not live on the local file system.
    #[error(
        "{path}: datasets load from the file-system asset source and the built-in `lfvr` one only, not `{source_id}`"
    )]
    NotOnDisk {
        /// The asset path.
        path: String,
        /// Its source.
        source_id: String,
    },
    /// No source view has both its texture and depth file.
    #[error("{path}: no source view of {CAMERAS_FILE} has both its texture and depth file")]
    NoViews {
        /// The dataset folder.
        path: String,
    },
    /// The views differ in size, so they cannot form one texture array.
    #[error(
        "{path}: view `{name}` is {got:?} pixels but `{first}` is {want:?}; the views of one dataset must share a size"
    )]
    MixedSizes {
        /// The dataset folder.
        path: String,
        /// The first view.
        first: String,
        /// Its size.
        want: [u32; 2],
        /// The view that differs.
        name: String,
        /// Its size.
        got: [u32; 2],
    },
    /// The frame is past the sequence's end.
    #[error("{path}: frame {frame} requested, but {CAMERAS_FILE} says Frames_number {frames}")]
    FrameOutside {
        /// The dataset folder.
        path: String,
        /// The frame asked for.
        frame: u32,
        /// The sequence length.
        frames: u32,
    },
    /// Not even one texel per view fits the GPU.
    #[error(
        "{path}: {views} views exceed the GPU's {max_layers} texture-array layers; no down-scaling can fit them"
    )]
    TooManyViews {
        /// The dataset folder.
        path: String,
        /// Number of views.
        views: usize,
        /// The GPU's layer limit.
        max_layers: u32,
    },
    /// The settings are invalid.
    #[error("{path}: loader setting `downscale` must be at least 1, got 0")]
    BadDownscale {
        /// The asset path.
        path: String,
    },
}

/// A dataset frame turned into the parts of a [`MultiViewDataset`], before its images become
/// assets.
#[derive(Debug)]
pub struct BuiltDataset {
    /// The dataset folder.
    pub dir: PathBuf,
    /// Its camera file.
    pub cameras: CameraFile,
    /// The frame.
    pub frame: u32,
    /// The down-scaling factor applied.
    pub downscale: u32,
    /// The views, down-scaled.
    pub views: Arc<[LoadedView]>,
    /// The colour texture array.
    pub colors: Image,
    /// The depth texture array.
    pub depths: Image,
}

/// The dataset folder of `path`: the folder itself, or the folder of its camera file (which
/// must be the folder's `cameras.json`: the YUV files are named after it).
fn dataset_dir(path: &Path) -> Result<PathBuf, MultiViewLoadError> {
    if !path.is_file() {
        return Ok(path.to_path_buf());
    }
    if path.file_name().is_some_and(|n| n != CAMERAS_FILE) {
        return Err(MultiViewLoadError::Core(lightfield::LfError::Invalid(
            format!(
                "{}: a dataset's camera file is its folder's {CAMERAS_FILE}; open the folder or that file",
                path.display()
            ),
        )));
    }
    Ok(path.parent().map(Path::to_path_buf).unwrap_or_default())
}

/// Reads frame `settings.frame` of the dataset at `path` (a folder or its camera file) and
/// prepares its GPU images, down-scaled to fit `limits`: the loader's work, usable without an
/// asset server.
pub fn build_dataset(
    path: &Path,
    settings: &MultiViewLoaderSettings,
    limits: GpuLimits,
) -> Result<BuiltDataset, MultiViewLoadError> {
    let shown = path.display().to_string();
    if settings.downscale == 0 {
        return Err(MultiViewLoadError::BadDownscale { path: shown });
    }
    let ds = MvdDataset::open(&dataset_dir(path)?)?;
    let shown = ds.dir.display().to_string();
    let frames = ds.cameras.frames_number.unwrap_or(1).max(1);
    if settings.frame >= frames {
        return Err(MultiViewLoadError::FrameOutside {
            path: shown,
            frame: settings.frame,
            frames,
        });
    }
    let views = ds.load_source_views(settings.frame as usize)?;
    dataset_from_views(ds.dir, ds.cameras, settings, views, limits)
}

/// Prepares the GPU images of views already in memory (see [`build_dataset`]).
pub fn dataset_from_views(
    dir: PathBuf,
    cameras: CameraFile,
    settings: &MultiViewLoaderSettings,
    views: Vec<LoadedView>,
    limits: GpuLimits,
) -> Result<BuiltDataset, MultiViewLoadError> {
    let shown = dir.display().to_string();
    if settings.downscale == 0 {
        return Err(MultiViewLoadError::BadDownscale { path: shown });
    }
    let first = views
        .first()
        .ok_or_else(|| MultiViewLoadError::NoViews {
            path: shown.clone(),
        })?
        .camera
        .clone();
    if let Some(v) = views
        .iter()
        .find(|v| v.camera.resolution != first.resolution)
    {
        return Err(MultiViewLoadError::MixedSizes {
            path: shown,
            first: first.name,
            want: first.resolution,
            name: v.camera.name.clone(),
            got: v.camera.resolution,
        });
    }
    let (w, h) = (first.width(), first.height());
    let fit = limits
        .fit_factor(views.len(), w, h, 4)
        .ok_or(MultiViewLoadError::TooManyViews {
            path: shown.clone(),
            views: views.len(),
            max_layers: limits.max_texture_array_layers,
        })?;
    let factor = fit.max(settings.downscale as usize);
    if fit > settings.downscale as usize {
        warn!(
            "{shown}: {} views of {w}x{h} exceed the GPU limits {limits:?}; down-scaling by {factor}",
            views.len()
        );
    }
    let views: Vec<LoadedView> = if factor > 1 {
        views
            .iter()
            .map(|v| v.downscale(factor))
            .collect::<lightfield::Result<_>>()?
    } else {
        views
    };
    let (colors, depths) = view_arrays(&views);
    Ok(BuiltDataset {
        dir,
        cameras,
        frame: settings.frame,
        downscale: factor as u32,
        views: views.into(),
        colors,
        depths,
    })
}

/// RGB samples in 0..1 as `Rgba8Unorm` texels (rounded, alpha 255): the stored values of a
/// dataset view or a synthesized view on the GPU.
pub fn rgba8_texels(rgb: &[f32]) -> Vec<u8> {
    let q = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    let mut out = Vec::with_capacity(rgb.len() / 3 * 4);
    for px in rgb.chunks_exact(3) {
        out.extend_from_slice(&[q(px[0]), q(px[1]), q(px[2]), 255]);
    }
    out
}

/// The colour (`Rgba8Unorm`) and depth (`R32Float`) texture arrays of views of one size.
pub fn view_arrays(views: &[LoadedView]) -> (Image, Image) {
    let (w, h) = (views[0].camera.width(), views[0].camera.height());
    let mut colors = Vec::with_capacity(w * h * views.len() * 4);
    let mut depths = Vec::with_capacity(w * h * views.len() * 4);
    for v in views {
        colors.extend(rgba8_texels(&v.color.data));
        for d in &v.depth {
            depths.extend_from_slice(&d.to_le_bytes());
        }
    }
    let array = |data: Vec<u8>, format: TextureFormat| {
        texture_image(
            data,
            (w, h, views.len()),
            format,
            true,
            false,
            ImageSampler::nearest(),
        )
    };
    (
        array(colors, TextureFormat::Rgba8Unorm),
        array(depths, TextureFormat::R32Float),
    )
}

impl BuiltDataset {
    /// The asset, with its images added through `add` (the loader's labelled assets, or
    /// `Assets<Image>` directly).
    pub fn into_asset(
        self,
        mut add: impl FnMut(&'static str, Image) -> Handle<Image>,
    ) -> MultiViewDataset {
        MultiViewDataset {
            colors: add("colors", self.colors),
            depths: add("depths", self.depths),
            dir: self.dir,
            cameras: self.cameras,
            frame: self.frame,
            downscale: self.downscale,
            views: self.views,
        }
    }
}

/// The loader behind [`MultiViewDataset`].
#[derive(TypePath)]
pub struct MultiViewLoader {
    pub(crate) root: PathBuf,
    /// The built-in data's cache, with [`crate::BuiltinDataPlugin`].
    pub(crate) builtin: Option<PathBuf>,
    pub(crate) limits: GpuLimits,
}

impl AssetLoader for MultiViewLoader {
    type Asset = MultiViewDataset;
    type Settings = MultiViewLoaderSettings;
    type Error = MultiViewLoadError;

    async fn load(
        &self,
        _reader: &mut dyn Reader,
        settings: &MultiViewLoaderSettings,
        load_context: &mut LoadContext<'_>,
    ) -> Result<MultiViewDataset, MultiViewLoadError> {
        let asset_path = load_context.path().clone();
        let path = match (asset_path.source(), &self.builtin) {
            (AssetSourceId::Default, _) => self.root.join(asset_path.path()),
            (AssetSourceId::Name(n), Some(cache)) if n.as_ref() == crate::BUILTIN_SOURCE => {
                crate::builtin::resolve(asset_path.path(), false, cache)?
            }
            (source, _) => {
                return Err(MultiViewLoadError::NotOnDisk {
                    path: asset_path.to_string(),
                    source_id: source.to_string(),
                });
            }
        };
        let built = build_dataset(&path, settings, self.limits)?;
        info!(
            "{}: {} views of {}x{} (frame {}, down-scaled by {})",
            built.dir.display(),
            built.views.len(),
            built.views[0].camera.width(),
            built.views[0].camera.height(),
            built.frame,
            built.downscale
        );
        Ok(built.into_asset(|label, image| load_context.add_labeled_asset(label, image)))
    }

    fn extensions(&self) -> &[&str] {
        // Folders and camera files load by path with the type named; claiming `.json` would
        // take every JSON asset of the app.
        &[]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lightfield::test_support::TempDir;

    #[test]
    fn a_dataset_frame_becomes_two_texture_arrays() {
        let dir = TempDir::new("mv-asset");
        lightfield::test_support::museum_dataset(dir.path(), 1.0 / 64.0);
        let built = build_dataset(
            &dir.path().join(CAMERAS_FILE),
            &MultiViewLoaderSettings::default(),
            GpuLimits::default(),
        )
        .unwrap();
        assert_eq!(built.views.len(), 24);
        let (w, h) = (
            built.views[0].camera.width(),
            built.views[0].camera.height(),
        );
        assert_eq!(
            built.colors.texture_descriptor.size.depth_or_array_layers,
            24
        );
        let colors = built.colors.data.as_ref().unwrap();
        let depths = built.depths.data.as_ref().unwrap();
        // View 5, pixel (3, 7): the stored colour and the depth in metres.
        let (layer, x, y) = (5, 3, 7);
        let i = layer * w * h + y * w + x;
        let want = built.views[layer].color.pixel(x, y);
        assert_eq!(colors[i * 4], (want[0] * 255.0).round() as u8);
        let d = f32::from_le_bytes(depths[i * 4..i * 4 + 4].try_into().unwrap());
        assert_eq!(d.to_bits(), built.views[layer].depth[y * w + x].to_bits());

        // Too large for the GPU: down-scaled with the cameras.
        let small = GpuLimits {
            max_allocation_bytes: (w * h * 24 * 4 / 3) as u64,
            ..GpuLimits::default()
        };
        let scaled = build_dataset(dir.path(), &MultiViewLoaderSettings::default(), small).unwrap();
        assert_eq!(scaled.downscale, 2);
        assert_eq!(scaled.views[0].camera.width(), w / 2);

        // Frames past the end and empty folders are errors naming the folder.
        let e = build_dataset(
            dir.path(),
            &MultiViewLoaderSettings {
                frame: 1,
                ..default()
            },
            GpuLimits::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("frame 1") && e.contains("Frames_number 1"),
            "{e}"
        );
        let other = dir.path().join("other.json");
        std::fs::copy(dir.path().join(CAMERAS_FILE), &other).unwrap();
        let e = build_dataset(&other, &default(), GpuLimits::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("other.json") && e.contains(CAMERAS_FILE), "{e}");
        let empty = TempDir::new("mv-asset-none");
        let e = build_dataset(empty.path(), &default(), GpuLimits::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains(CAMERAS_FILE), "{e}");
    }
}
