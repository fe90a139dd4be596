//! Light-field panoramas and multi-view + depth datasets as Bevy assets.
//!
//! [`LightFieldAssetPlugin`] registers the [`LightFieldPanorama`] asset and its loader, which
//! reads every format of the algorithm core ([`lightfield::io`]): a manifest folder, an HCI 4D
//! benchmark folder, a Lytro-style `NAME_RR_CC.png` folder and the packed, memory-mapped
//! `.lfvr` file. The loaded asset holds
//!
//! - the `U x V` views as **one texture array**, layer `v * U + u`, in `Rgba8Unorm` (8-bit
//!   fields; the stored values, not sRGB-decoded, because shift-sum averages what the file
//!   holds) or `Rgba32Float` (float fields);
//! - the depth map as a grey preview texture (normalised depth, white = 1) for display, and
//!   as a CPU **slope map** for gaze look-ups ([`PanoramaDepth`]);
//! - optionally the CPU light field itself, for CPU fallbacks and references.
//!
//! ```no_run
//! use bevy::prelude::*;
//! use lfvr_assets::{LightFieldAssetPlugin, LightFieldPanorama};
//!
//! fn load(mut commands: Commands, server: Res<AssetServer>) {
//!     // A folder, a `.lfvr` file or a manifest; paths are relative to the asset folder.
//!     let handle: Handle<LightFieldPanorama> = server.load("lab_panorama.lfvr");
//!     commands.insert_resource(lfvr_assets::ActivePanorama(handle));
//! }
//! # let _ = App::new().add_plugins((DefaultPlugins, LightFieldAssetPlugin)).add_systems(Startup, load);
//! ```
//!
//! The same plugin registers [`MultiViewDataset`] (the `multiview` module): one frame of an
//! MPEG multi-view + depth capture, the input of the 3DoF+ plugins.
//!
//! Light fields are folders or large memory-mapped files, which Bevy's byte readers cannot
//! express, so the loader resolves assets of the default (file-system) asset source to files
//! on disk and lets the core read them. [`BuiltinDataPlugin`] adds the `lfvr` source of the
//! built-in data (`lfvr://lab`, `lfvr://museum`: the `builtin` module), rendered into the
//! cache on first use; any other source is refused with an error that says so. Folder formats are loaded by path with the asset type named, e.g.
//! `server.load::<LightFieldPanorama>("lytro_2067")`.
//!
//! A field larger than the GPU allows (texture size, array layers, or the size of one
//! allocation) is down-scaled by the smallest integer factor that fits, with a warning
//! ([`lightfield::resample::downscale`]).

#![forbid(unsafe_code)]

use bevy::asset::io::file::FileAssetReader;
use bevy::asset::io::{AssetSourceId, Reader};
use bevy::asset::{AssetLoader, LoadContext, RenderAssetUsages};
use bevy::image::{ImageSampler, TextureFormatPixelInfo};
use bevy::math::DVec3;
use bevy::prelude::*;
use bevy::render::RenderApp;
use bevy::render::render_resource::{
    Extent3d, TextureDimension, TextureFormat, TextureUsages, TextureViewDescriptor,
    TextureViewDimension,
};
use bevy::render::renderer::RenderDevice;
use lightfield::panorama::Display;
pub use lightfield::pose::Eye;
use lightfield::refocus::cache::{SlopeRange, slope_map};
use lightfield::{AngularGrid, Calibration, LightField, Projection, ViewData};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Registers [`LightFieldPanorama`] and its loader; reads the GPU's limits once the renderer
/// exists, so oversized fields are down-scaled instead of failing on upload.
pub struct LightFieldAssetPlugin;

impl Plugin for LightFieldAssetPlugin {
    fn build(&self, app: &mut App) {
        // Loads queued before `finish` (which knows the GPU limits) wait for the loader
        // instead of failing, as with Bevy's image loader.
        app.init_asset::<LightFieldPanorama>()
            .init_asset::<MultiViewDataset>()
            .init_resource::<DisplayedPanorama>()
            .register_type::<EyeView>()
            .register_type::<ViewerEyes>()
            .init_resource::<ViewerEyes>()
            .preregister_asset_loader::<LightFieldLoader>(LOADER_EXTENSIONS)
            .preregister_asset_loader::<MultiViewLoader>(&[]);
    }

    fn finish(&self, app: &mut App) {
        let limits = app
            .get_sub_app(RenderApp)
            .and_then(|render| render.world().get_resource::<RenderDevice>())
            .map(GpuLimits::from_device)
            .unwrap_or_default();
        let root = app
            .get_added_plugins::<AssetPlugin>()
            .first()
            .map(|p| FileAssetReader::get_base_path().join(&p.file_path))
            .unwrap_or_else(|| FileAssetReader::get_base_path().join("assets"));
        info!(
            "light-field loader: asset root {}, GPU limits {limits:?}",
            root.display()
        );
        let builtin = app
            .world()
            .get_resource::<BuiltinDataCache>()
            .map(|c| c.0.clone());
        app.insert_resource(limits)
            .register_asset_loader(LightFieldLoader {
                root: root.clone(),
                builtin: builtin.clone(),
                limits,
            })
            .register_asset_loader(MultiViewLoader {
                root,
                builtin,
                limits,
            });
    }
}

/// Checks, in a plugin's [`Plugin::finish`] (when every plugin of the app has been built, in
/// whatever order they were added), that `app` has the plugins that `plugin` needs. `needs`
/// pairs each needed plugin's name (with its crate) with whether it is added.
///
/// # Panics
/// When one is missing, naming `plugin` and every missing plugin, as Bevy's own plugins do
/// for a missing dependency: without them the first frame would fail on a missing resource
/// that names neither.
pub fn expect_plugins(plugin: &str, needs: &[(&str, bool)]) {
    let missing: Vec<&str> = needs
        .iter()
        .filter(|(_, added)| !added)
        .map(|(name, _)| *name)
        .collect();
    if !missing.is_empty() {
        panic!(
            "{plugin} needs {}: add {} to the app (the suite's plugin groups, \
             `lightfield_vr::AutoRefocusPlugins`, `ThreeDofPlugins` and `LightFieldPlugins`, \
             bring each plugin with what it needs)",
            missing.join(" and "),
            if missing.len() == 1 { "it" } else { "them" },
        );
    }
}

mod builtin;
mod images;
mod multiview;
pub use builtin::{BUILTIN_SOURCE, BuiltinDataCache, BuiltinDataPlugin};
pub use images::{
    BuiltPanorama, build_panorama, depth_preview, panorama_from_field, texture_image, view_array,
};
pub use multiview::{
    ActiveDataset, BuiltDataset, MultiViewDataset, MultiViewLoadError, MultiViewLoader,
    MultiViewLoaderSettings, build_dataset, dataset_from_views, rgba8_texels, view_arrays,
};

/// The file extensions the loader claims (packed light fields; other formats load by path).
const LOADER_EXTENSIONS: &[&str] = &["lfvr"];

/// The GPU limits a light field must fit.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuLimits {
    /// Largest 2D texture side, in pixels.
    pub max_texture_dimension_2d: u32,
    /// Largest number of layers of a texture array.
    pub max_texture_array_layers: u32,
    /// Largest single allocation in bytes (the buffer limit stands in for it: drivers such as
    /// lavapipe refuse textures above it).
    pub max_allocation_bytes: u64,
}

impl Default for GpuLimits {
    /// wgpu's default limits (what any adapter offers).
    fn default() -> Self {
        Self {
            max_texture_dimension_2d: 8192,
            max_texture_array_layers: 256,
            max_allocation_bytes: 256 << 20,
        }
    }
}

impl GpuLimits {
    /// The limits of a device.
    pub fn from_device(device: &RenderDevice) -> Self {
        let l = device.limits();
        Self {
            max_texture_dimension_2d: l.max_texture_dimension_2d,
            max_texture_array_layers: l.max_texture_array_layers,
            max_allocation_bytes: l.max_buffer_size,
        }
    }

    /// The smallest integer factor by which a texture array of `layers` views of
    /// `width x height` texels of `texel_bytes` bytes fits; `None` when even one texel per view
    /// would not (too many views).
    pub fn fit_factor(
        &self,
        layers: usize,
        width: usize,
        height: usize,
        texel_bytes: usize,
    ) -> Option<usize> {
        if layers as u64 > self.max_texture_array_layers as u64 {
            return None;
        }
        let max_side = self.max_texture_dimension_2d as usize;
        (1..=width.max(height)).find(|&f| {
            let (w, h) = (width / f, height / f);
            w <= max_side
                && h <= max_side
                && (w * h * texel_bytes * layers) as u64 <= self.max_allocation_bytes
        })
    }
}

/// Settings of the light-field loader (`load_builder().with_settings(..)`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LightFieldLoaderSettings {
    /// Integer down-scaling factor applied on load (1: full resolution). The loader raises it
    /// further when the field does not fit the GPU.
    pub downscale: u32,
    /// Keep the CPU light field in the asset (for CPU fallbacks, references and experiments;
    /// costs the field's size in memory).
    pub keep_cpu_copy: bool,
    /// Estimate the disparity from the views when the field has no depth map
    /// ([`lightfield::depth::ensure_depth`]: on the loader's task, never blocking a frame;
    /// computed once and cached), so gaze refocus works on real captures.
    pub estimate_depth: bool,
}

impl Default for LightFieldLoaderSettings {
    fn default() -> Self {
        Self {
            downscale: 1,
            keep_cpu_copy: true,
            estimate_depth: true,
        }
    }
}

/// Why a light field could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LightFieldLoadError {
    /// The core reader failed (it names the file and the field).
    #[error(transparent)]
    Core(#[from] lightfield::LfError),
    /// The asset does not live on the local file system.
    #[error(
        "{path}: light fields load from the file-system asset source and the built-in `lfvr` one only, not `{source_id}`"
    )]
    NotOnDisk {
        /// The asset path.
        path: String,
        /// Its source.
        source_id: String,
    },
    /// Not even one texel per view fits the GPU.
    #[error(
        "{path}: {views} views exceed the GPU's {max_layers} texture-array layers; no down-scaling can fit them"
    )]
    TooManyViews {
        /// The asset path.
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

/// Geometry and calibration of a loaded light field (the views may be down-scaled).
#[derive(Clone, Debug, PartialEq)]
pub struct PanoramaInfo {
    /// The angular grid (`U x V` views).
    pub grid: AngularGrid,
    /// View width in pixels, after down-scaling.
    pub width: u32,
    /// View height in pixels, after down-scaling.
    pub height: u32,
    /// The projection (equirectangular panoramas wrap horizontally).
    pub projection: Projection,
    /// The depth-to-slope calibration (rescaled with the views).
    pub calibration: Calibration,
    /// The down-scaling factor applied on load.
    pub downscale: u32,
    /// Whether the views are 8-bit (`Rgba8Unorm` texture) rather than float (`Rgba32Float`).
    pub eight_bit: bool,
    /// The file or folder the field was read from.
    pub source: PathBuf,
    /// Where the depth map came from (the field's own or estimated from its views); `None`
    /// without one.
    pub depth_source: Option<lightfield::depth::DepthSource>,
}

impl PanoramaInfo {
    /// The display mapping of the field ([`Display::new`]: a planar field without intrinsics
    /// is a pinhole of [`lightfield::panorama::PLANAR_FOV_DEG`]).
    pub fn display_projection(&self) -> Display {
        Display::new(&self.projection, self.width as usize, self.height as usize)
    }

    /// How the field's views (and refocused images) map to directions: its display
    /// projection, unrotated, sRGB-decoded when the views are 8-bit.
    pub fn mapping(&self) -> PanoramaMapping {
        PanoramaMapping {
            display: self.display_projection(),
            rotation: Quat::IDENTITY,
            decode_srgb: self.eight_bit,
        }
    }
}

/// The depth of a loaded light field, in the forms the suite uses.
#[derive(Clone, Debug)]
pub struct PanoramaDepth {
    /// Per-pixel refocus slope (Eq. 2.4 units; `NaN` where the depth is invalid), row-major.
    pub slopes: Arc<[f32]>,
    /// Slope range of the map: normalised depth 0 is `range.min`, 1 is `range.max`.
    pub range: SlopeRange,
    /// Grey preview of the normalised depth (white = 1), `Rgba8UnormSrgb`.
    pub preview: Handle<Image>,
}

/// A light field ready for the GPU: views as a texture array, depth for gaze look-ups.
#[derive(Asset, TypePath, Debug, Clone)]
pub struct LightFieldPanorama {
    /// Geometry and calibration.
    pub info: PanoramaInfo,
    /// All views, one texture-array layer per view (`v * U + u`).
    pub views: Handle<Image>,
    /// The depth, when the field has a depth map its calibration can turn into slopes.
    pub depth: Option<PanoramaDepth>,
    /// The CPU light field (after down-scaling), when the loader kept it.
    pub field: Option<Arc<LightField>>,
}

impl LightFieldPanorama {
    /// Normalised depth `0..=1` of a slope (see [`SlopeRange`]); `None` without depth.
    pub fn normalize_slope(&self, slope: f64) -> Option<f64> {
        self.depth.as_ref().map(|d| d.range.normalize(slope))
    }
}

/// The panorama the suite shows, refocuses and maps the gaze onto.
#[derive(Resource, Clone, Debug, PartialEq, Eq)]
pub struct ActivePanorama(pub Handle<LightFieldPanorama>);

/// The image the player shows in each eye's view, and how it maps to directions. The refocus
/// plugin writes the refocused light-field panorama here, the view-synthesis plugin the
/// synthesized 3DoF+ view; the player never needs to know which one did. With no [`PanoramaMapping`]
/// nothing is shown.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct DisplayedPanorama {
    /// The image: `Rgba8Unorm` holding the stored (sRGB-encoded) values, or a float format.
    pub image: Handle<Image>,
    /// How the image maps to directions; `None` until a producer has something to show.
    pub mapping: Option<PanoramaMapping>,
    /// A grey depth preview of the same mapping (`Rgba8UnormSrgb`, shown on request).
    pub depth_preview: Option<Handle<Image>>,
    /// In stereo, what the right eye sees instead of `image` (same format and mapping); `image`
    /// is then the left eye's, which the desktop window shows too. `None`: both eyes see
    /// `image`.
    pub right_eye: Option<Handle<Image>>,
}

impl DisplayedPanorama {
    /// The colour image `eye` sees: in stereo the right eye's own view, else `image` (the
    /// one rule every eye's camera is drawn by, see [`EyeView`]).
    pub fn image_for(&self, eye: Eye) -> &Handle<Image> {
        match (eye, &self.right_eye) {
            (Eye::Right, Some(right)) => right,
            _ => &self.image,
        }
    }
}

/// The viewer's eyes as the headset places them: the distance between its left and right eye
/// views in metres, to 0.1 mm, which the `xr` module of the player measures each frame from
/// the runtime's eye poses (a change under [`ViewerEyes::TOLERANCE_M`] is ignored; back to
/// `None` when a session's eyes go). In stereo the 3DoF+ views are synthesized this far apart,
/// so they match the wearer's own eyes. An app with a stereo rig of its own may write it (the
/// `xr` module writes only while a session has eyes, and once when they go).
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Reflect)]
#[reflect(Resource, Clone, Debug, Default, PartialEq)]
pub struct ViewerEyes {
    /// The distance between the left and the right eye, metres.
    pub ipd_m: Option<f64>,
}

impl ViewerEyes {
    /// Changes of the measured eye distance up to this, metres (0.2 mm), are tracking noise:
    /// the distance kept does not follow them, so they select and synthesize nothing again.
    pub const TOLERANCE_M: f64 = 2e-4;

    /// Whether `measured` is a change worth taking over `self` (see [`Self::TOLERANCE_M`]).
    pub fn differs_from(&self, measured: &Self) -> bool {
        match (self.ipd_m, measured.ipd_m) {
            (Some(a), Some(b)) => (a - b).abs() > Self::TOLERANCE_M,
            (a, b) => a.is_some() != b.is_some(),
        }
    }

    /// The eye distance of two eye positions (metres), rounded to 0.1 mm so that tracking
    /// noise does not count as a change; `None` for eyes at one point.
    pub fn between(left: DVec3, right: DVec3) -> Self {
        let d = (left.distance(right) * 1e4).round() / 1e4;
        Self {
            ipd_m: (d > 0.0).then_some(d),
        }
    }
}

/// A camera that is one of the viewer's eyes: the player draws the [`DisplayedPanorama`]
/// behind the app's geometry in its view, as Bevy's `Skybox` is drawn (per camera, at the
/// far plane), with the image its eye sees ([`DisplayedPanorama::image_for`]). The viewer's
/// head camera gets one from the player, the headset's eye cameras get theirs from the `xr`
/// module; any other 3D camera shows the panorama when given one (and none without).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Eq, Reflect)]
#[reflect(Component, Clone, Debug, Default, PartialEq)]
pub struct EyeView {
    /// The eye this camera is (the core's [`Eye`]; the default, the left eye, is also the
    /// one eye of a single view).
    pub eye: Eye,
}

impl EyeView {
    /// The view of `eye`.
    pub const fn new(eye: Eye) -> Self {
        Self { eye }
    }
}

/// How a displayed image maps to directions from the eye.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanoramaMapping {
    /// The image's projection in its own frame ([`lightfield::panorama`] conventions).
    pub display: Display,
    /// The image's frame in the world (camera-to-world, Bevy axes): identity for a light-field
    /// panorama, the target camera's rotation ([`lightfield::pose::Pose::head_rotation`]) for a
    /// synthesized view.
    pub rotation: Quat,
    /// The texture holds sRGB-encoded values in a linear format (8-bit captures), to be decoded
    /// by the shader.
    pub decode_srgb: bool,
}

/// The loader behind [`LightFieldPanorama`].
#[derive(TypePath)]
pub struct LightFieldLoader {
    root: PathBuf,
    /// The built-in data's cache, with [`BuiltinDataPlugin`].
    builtin: Option<PathBuf>,
    limits: GpuLimits,
}

impl AssetLoader for LightFieldLoader {
    type Asset = LightFieldPanorama;
    type Settings = LightFieldLoaderSettings;
    type Error = LightFieldLoadError;

    async fn load(
        &self,
        _reader: &mut dyn Reader,
        settings: &LightFieldLoaderSettings,
        load_context: &mut LoadContext<'_>,
    ) -> Result<LightFieldPanorama, LightFieldLoadError> {
        let asset_path = load_context.path().clone();
        let path = match (asset_path.source(), &self.builtin) {
            (AssetSourceId::Default, _) => self.root.join(asset_path.path()),
            (AssetSourceId::Name(n), Some(cache)) if n.as_ref() == BUILTIN_SOURCE => {
                builtin::resolve(asset_path.path(), true, cache)?
            }
            (source, _) => {
                return Err(LightFieldLoadError::NotOnDisk {
                    path: asset_path.to_string(),
                    source_id: source.to_string(),
                });
            }
        };
        let built = build_panorama(&path, settings, self.limits)?;
        let views = load_context.add_labeled_asset("views", built.views);
        let depth = built.depth.map(|(slopes, range, preview)| PanoramaDepth {
            slopes,
            range,
            preview: load_context.add_labeled_asset("depth", preview),
        });
        Ok(LightFieldPanorama {
            info: built.info,
            views,
            depth,
            field: built.field,
        })
    }

    fn extensions(&self) -> &[&str] {
        LOADER_EXTENSIONS
    }
}

/// Commonly used types.
pub mod prelude {
    pub use crate::{
        ActiveDataset, ActivePanorama, BuiltinDataPlugin, DisplayedPanorama, Eye, EyeView,
        LightFieldAssetPlugin, LightFieldLoaderSettings, LightFieldPanorama, MultiViewDataset,
        MultiViewLoaderSettings, PanoramaDepth, PanoramaInfo, PanoramaMapping, ViewerEyes,
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use lightfield::{DepthKind, DepthMap};

    fn field(grid: AngularGrid, w: usize, h: usize) -> LightField {
        let mut lf = LightField::from_u8_views(
            grid,
            w,
            h,
            Projection::full_equirect(),
            Calibration::Uncalibrated,
            |u, v| {
                (0..w * h * 3)
                    .map(|i| ((i + 3 * u + 5 * v) % 256) as u8)
                    .collect()
            },
        )
        .unwrap();
        let values = (0..w * h).map(|i| (i % 7) as f32 * 0.25 - 0.5).collect();
        lf.set_depth(Some(
            DepthMap::new(w, h, values, DepthKind::Disparity).unwrap(),
        ))
        .unwrap();
        lf
    }

    #[test]
    fn view_array_is_layer_major_rgba() {
        let lf = field(AngularGrid::new(3, 2), 8, 4);
        let img = view_array(&lf);
        assert_eq!(img.texture_descriptor.size.depth_or_array_layers, 6);
        let data = img.data.as_ref().unwrap();
        let views = match lf.views() {
            ViewData::U8(s) => s.as_slice(),
            _ => unreachable!(),
        };
        // Layer 4 = view (u 1, v 1); pixel (5, 2), green.
        let layer = lf.grid().index(1, 1);
        let px = (2 * 8 + 5) as usize;
        assert_eq!(
            data[(layer * 32 + px) * 4 + 1],
            views[layer * 96 + px * 3 + 1]
        );
        assert_eq!(data[(layer * 32 + px) * 4 + 3], 255);
    }

    #[test]
    fn oversized_fields_are_downscaled_to_fit() {
        let limits = GpuLimits {
            max_texture_dimension_2d: 16,
            max_texture_array_layers: 9,
            max_allocation_bytes: 1 << 20,
        };
        let lf = field(AngularGrid::new(3, 3), 40, 20);
        let built = panorama_from_field(
            lf,
            Path::new("x"),
            &LightFieldLoaderSettings::default(),
            limits,
        )
        .unwrap();
        assert_eq!(built.info.downscale, 3);
        assert_eq!((built.info.width, built.info.height), (13, 6));
        let depth = built.depth.unwrap();
        assert_eq!(depth.0.len(), 13 * 6);
        // Allocation cap: 9 views of 40x20 RGBA are 28.8 kB; a 10 kB cap needs factor 2.
        let capped = GpuLimits {
            max_allocation_bytes: 10_000,
            ..GpuLimits::default()
        };
        assert_eq!(capped.fit_factor(9, 40, 20, 4), Some(2));
        let too_many = GpuLimits {
            max_texture_array_layers: 4,
            ..GpuLimits::default()
        };
        assert!(matches!(
            panorama_from_field(
                field(AngularGrid::new(3, 3), 8, 8),
                Path::new("x"),
                &LightFieldLoaderSettings::default(),
                too_many
            ),
            Err(LightFieldLoadError::TooManyViews { views: 9, .. })
        ));
    }

    #[test]
    fn the_display_is_the_cores() {
        let info = PanoramaInfo {
            grid: AngularGrid::new(9, 9),
            width: 552,
            height: 383,
            projection: Projection::Planar,
            calibration: Calibration::Uncalibrated,
            downscale: 1,
            eight_bit: true,
            source: PathBuf::new(),
            depth_source: None,
        };
        assert_eq!(
            info.display_projection(),
            Display::new(&Projection::Planar, 552, 383)
        );
    }

    #[test]
    fn depth_preview_is_normalised_depth() {
        let slopes = [0.0f32, 1.0, 0.5, f32::NAN];
        let img = depth_preview(&slopes, SlopeRange { min: 0.0, max: 1.0 }, 2, 2);
        let d = img.data.unwrap();
        assert_eq!([d[0], d[4], d[8]], [0, 255, 128]);
        assert_eq!(&d[12..16], &[96, 0, 0, 255]);
    }

    #[test]
    fn core_errors_name_the_file() {
        let err = build_panorama(
            Path::new("/nonexistent/field.lfvr"),
            &LightFieldLoaderSettings::default(),
            GpuLimits::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("/nonexistent/field.lfvr"), "{err}");
        let err = panorama_from_field(
            field(AngularGrid::new(2, 2), 4, 4),
            Path::new("f"),
            &LightFieldLoaderSettings {
                downscale: 0,
                keep_cpu_copy: false,
                ..Default::default()
            },
            GpuLimits::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("downscale"), "{err}");
    }

    /// A load queued while the app is being built (before the plugin's `finish`) waits for the
    /// loader and succeeds.
    #[test]
    fn loads_queued_before_finish_wait_for_the_loader() {
        let dir = std::env::temp_dir().join(format!("lfvr-assets-early-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let lf = field(AngularGrid::new(2, 2), 8, 4);
        lightfield::io::write_light_field(
            &dir.join("f.lfvr"),
            &lf,
            lightfield::io::Format::Packed,
            true,
        )
        .unwrap();
        let mut app = App::new();
        app.add_plugins((
            MinimalPlugins,
            AssetPlugin {
                file_path: dir.display().to_string(),
                ..default()
            },
        ))
        .init_asset::<Image>()
        .add_plugins(LightFieldAssetPlugin);
        let handle: Handle<LightFieldPanorama> =
            app.world().resource::<AssetServer>().load("f.lfvr");
        // Give the load task time to look for its loader before `finish` registers it.
        std::thread::sleep(std::time::Duration::from_millis(200));
        app.finish();
        app.cleanup();
        let server = app.world().resource::<AssetServer>().clone();
        // A deadline, not a frame count: on a loaded CI machine the IO pool may take seconds.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while std::time::Instant::now() < deadline {
            app.update();
            match server.load_state(&handle) {
                bevy::asset::LoadState::Loaded => break,
                bevy::asset::LoadState::Failed(e) => panic!("the early load failed: {e}"),
                _ => std::thread::sleep(std::time::Duration::from_millis(5)),
            }
        }
        let panoramas = app.world().resource::<Assets<LightFieldPanorama>>();
        let pano = panoramas.get(&handle).expect("loaded");
        assert_eq!((pano.info.width, pano.info.height), (8, 4));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
