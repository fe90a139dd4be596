//! Multi-view + depth (MVD) datasets in the MPEG format, rendered by the ground-truth renderer.
//!
//! [`write_mvd`] renders every source camera of an MPEG camera file (scaled by a factor) with
//! [`crate::render`] and writes what RVS and TMIV read unchanged:
//!
//! ```text
//! DIR/cameras.json                               the camera file, resolutions scaled
//! DIR/v0_texture_512x512_yuv420p10le.yuv         planar YUV 4:2:0 texture (BitDepthColor)
//! DIR/v0_depth_512x512_yuv420p16le.yuv           normalised inverse depth (BitDepthDepth)
//! ...
//! DIR/render.json                                how it was rendered (RenderRecord)
//! ```
//!
//! `cameras.json` says `Frames_number: 1` (one frame is written, whatever the source file's
//! sequence length) and gives an infinite far plane as RVS's 1000. `render.json`, which MPEG's
//! tools ignore, records the scene, the supersampling and the scale, so a true target view
//! (`lfvr generate target`) is rendered from the same scene as the views.
//!
//! The scene is placed with its origin (the built-in scenes' eye point) at the camera file's
//! `BoundingBox_center`, so a rig centred there looks around the room from inside. Texture and
//! depth file names follow TMIV's `NAME_texture_WxH_FMT.yuv` / `NAME_depth_WxH_FMT.yuv`.

use crate::error::{LfError, Result};
use crate::image::RgbImage;
use crate::mpeg::yuv::{Chroma, YuvCoding, YuvFormat};
use crate::mpeg::{
    self, Camera, CameraFile, Projection, depth_to_frame, rgb_to_yuv_frame, write_frames,
};
use crate::pose::Pose;
use crate::render::{self, RenderOptions, Scene};
use crate::synth::SourceView;
use glam::DVec3;
use std::path::{Path, PathBuf};

/// The camera file name inside a dataset folder.
pub const CAMERAS_FILE: &str = "cameras.json";

/// The name of the file inside a dataset folder that records how it was rendered.
pub const RENDER_FILE: &str = "render.json";

/// How [`write_mvd`] rendered a dataset (its `render.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderRecord {
    /// The scene, in full (the scene JSON format), placed with its origin at the camera file's
    /// `BoundingBox_center`.
    pub scene: Scene,
    /// Supersamples per pixel and axis.
    pub samples_per_axis: usize,
    /// The resolution scale applied to the source camera file.
    pub scale: f64,
    /// How the textures' YUV samples code colour, as [`YuvCoding`] writes it: `"BT.709 limited
    /// range"` (RVS and TMIV's convention for YUV 4:2:0 video). MPEG camera files have no
    /// field for it; [`MvdDataset::open`] reads it from here.
    pub texture_coding: String,
}

impl RenderRecord {
    /// The record of a render of `scene` with `opts` at `scale`.
    pub fn new(scene: &Scene, opts: &RenderOptions, scale: f64) -> Self {
        Self {
            scene: scene.clone(),
            samples_per_axis: opts.samples_per_axis.max(1),
            scale,
            texture_coding: TEXTURE_CODING.to_string(),
        }
    }

    /// Reads `dir/render.json`: `None` for a folder without one (a real capture, or a dataset
    /// from another tool), an error naming the file for one that cannot be read.
    pub fn read(dir: &Path) -> Result<Option<Self>> {
        let path = dir.join(RENDER_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let text = crate::io::fs::read_regular_to_string(&path)?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| LfError::Invalid(format!("{}: {e}", path.display())))
    }

    /// The [`YuvCoding`] its `texture_coding` names; an error naming `dir/render.json` and
    /// the field when it names none.
    pub fn coding(&self, dir: &Path) -> Result<YuvCoding> {
        self.texture_coding.parse().map_err(|e| {
            LfError::Invalid(format!(
                "{}: texture_coding: {e}",
                dir.join(RENDER_FILE).display()
            ))
        })
    }

    /// Writes it as `dir/render.json` (atomically).
    pub fn write(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| LfError::Invalid(format!("cannot encode {RENDER_FILE}: {e}")))?;
        crate::atomic::write_file(&dir.join(RENDER_FILE), json.as_bytes())
    }
}

/// The texture coding [`write_mvd`] uses.
pub const TEXTURE_CODING: YuvCoding = YuvCoding::BT709_LIMITED;

/// How the YUV textures in folder `dir` code colour: what its `render.json` records, BT.709
/// limited range (MPEG content's convention) for a folder without one. Errors as
/// [`RenderRecord::read`] and [`RenderRecord::coding`].
pub fn folder_coding(dir: &Path) -> Result<YuvCoding> {
    match RenderRecord::read(dir)? {
        Some(record) => record.coding(dir),
        None => Ok(YuvCoding::default()),
    }
}

/// The camera with its resolution multiplied by `scale` (rounded to even sizes for 4:2:0;
/// focal length and principal point scaled with it).
pub fn scaled_camera(c: &Camera, scale: f64) -> Result<Camera> {
    if !(scale.is_finite() && scale > 0.0 && scale <= 16.0) {
        return Err(LfError::Invalid(format!(
            "scale must be in (0, 16], got {scale}"
        )));
    }
    let even = |v: u32| (((v as f64 * scale) / 2.0).round() as u32 * 2).max(2);
    let (w, h) = (even(c.resolution[0]), even(c.resolution[1]));
    let mut out = c.clone();
    out.resolution = [w, h];
    if let Projection::Perspective { focal, principal } = c.projection {
        let (sx, sy) = (w as f64 / c.width() as f64, h as f64 / c.height() as f64);
        out.projection = Projection::Perspective {
            focal: [focal[0] * sx, focal[1] * sy],
            principal: [principal[0] * sx, principal[1] * sy],
        };
    }
    Ok(out)
}

fn pixel_format(bits: u32, chroma: &str) -> String {
    let base = if chroma.eq_ignore_ascii_case("YUV400") {
        "gray"
    } else {
        "yuv420p"
    };
    match bits {
        8 => base.to_string(),
        b => format!("{base}{b}le"),
    }
}

/// `NAME_texture_WxH_FMT.yuv`.
pub fn texture_file_name(c: &Camera) -> String {
    format!(
        "{}_texture_{}x{}_{}.yuv",
        c.name,
        c.width(),
        c.height(),
        pixel_format(c.bit_depth_color, &c.color_space)
    )
}

/// `NAME_depth_WxH_FMT.yuv`.
pub fn depth_file_name(c: &Camera) -> String {
    format!(
        "{}_depth_{}x{}_{}.yuv",
        c.name,
        c.width(),
        c.height(),
        pixel_format(c.bit_depth_depth, &c.depth_color_space)
    )
}

/// Where the scene's origin goes in the camera file's world: `BoundingBox_center` (metres,
/// OMAF axes), or the world origin when the file has none.
pub fn scene_origin(file: &CameraFile) -> DVec3 {
    file.bounding_box_center.unwrap_or(DVec3::ZERO)
}

/// Renders one camera: colour and depth in the camera's own depth convention (radial for ERP,
/// forward for perspective), metres; rays that hit nothing get `+inf`.
pub fn render_view(
    scene: &Scene,
    camera: &Camera,
    origin: DVec3,
    opts: &RenderOptions,
) -> (RgbImage, Vec<f32>) {
    let mut shifted = camera.clone();
    shifted.position -= origin;
    let r = render::render(scene, &shifted.to_render_camera(), opts);
    (r.image, r.depth.values)
}

/// Renders and writes a dataset for the source cameras of `file` (all of them when `views` is
/// empty, else those named) at `scale`, into the folder `dir` (atomically; an existing folder
/// is replaced only with `overwrite`). Returns the written (scaled) camera file.
pub fn write_mvd(
    dir: &Path,
    scene: &Scene,
    file: &CameraFile,
    views: &[String],
    scale: f64,
    opts: &RenderOptions,
    overwrite: bool,
) -> Result<CameraFile> {
    let origin = scene_origin(file);
    let chosen: Vec<&Camera> = if views.is_empty() {
        file.source_cameras()
    } else {
        views
            .iter()
            .map(|n| {
                file.camera(n)
                    .ok_or_else(|| LfError::Invalid(format!("the camera file has no camera `{n}`")))
            })
            .collect::<Result<_>>()?
    };
    if chosen.is_empty() {
        return Err(LfError::Invalid(
            "the camera file has no source cameras".into(),
        ));
    }
    let mut out_file = file.clone();
    // One frame is written.
    out_file.frames_number = Some(1);
    for c in out_file.cameras.iter_mut() {
        *c = scaled_camera(c, scale)?;
    }
    let scaled: Vec<Camera> = chosen
        .iter()
        .map(|c| scaled_camera(c, scale))
        .collect::<Result<_>>()?;
    // Every camera's formats are checked before anything is rendered or written.
    // Textures are written as YUV 4:2:0 (rgb_to_yuv_frame), depth in its declared colour space.
    for c in &scaled {
        if YuvFormat::from_camera_texture(c)?.chroma != Chroma::Yuv420 {
            return Err(LfError::Invalid(format!(
                "camera `{}`: ColorSpace `{}`: generated textures are written as YUV420",
                c.name, c.color_space
            )));
        }
        YuvFormat::from_camera_depth(c)?;
        // One view at a time: f32 colour and depth, and its two 16-bit YUV frames.
        crate::memory::ensure_available(
            &format!(
                "rendering camera `{}` at {}x{}",
                c.name,
                c.width(),
                c.height()
            ),
            c.width() as u64 * c.height() as u64 * (12 + 4 + 3 + 3),
        )?;
    }
    crate::atomic::write_dir_with(dir, overwrite, |tmp| {
        for c in &scaled {
            let (image, depth) = render_view(scene, c, origin, opts);
            let texture = rgb_to_yuv_frame(&image, c.bit_depth_color, TEXTURE_CODING)?;
            write_frames(tmp.join(texture_file_name(c)), &[texture])?;
            let depth = depth_to_frame(&depth, c.width(), c.height(), c)?;
            write_frames(tmp.join(depth_file_name(c)), &[depth])?;
        }
        RenderRecord::new(scene, opts, scale).write(tmp)?;
        out_file.write(tmp.join(CAMERAS_FILE))
    })?;
    Ok(out_file)
}

/// The target camera of a head pose: `reference`'s projection and size at `pose`, whose position
/// is an offset in metres from the camera file's `BoundingBox_center` (OMAF axes) and whose
/// rotation replaces the reference's, as RVS applies a pose-trace row to its virtual camera.
pub fn target_camera(file: &CameraFile, reference: &Camera, pose: &Pose) -> Camera {
    let mut t = reference.clone();
    t.name = "target".into();
    t.position = scene_origin(file) + pose.position;
    t.rotation_deg = pose.ypr_deg();
    t
}

/// A dataset folder written by [`write_mvd`] (or any folder with `cameras.json` and TMIV-named
/// YUV files).
#[derive(Clone, Debug)]
pub struct MvdDataset {
    /// The folder.
    pub dir: PathBuf,
    /// Its camera file.
    pub cameras: CameraFile,
    /// How its YUV textures code colour: `render.json`'s `texture_coding`, BT.709 limited range
    /// for a folder without one (what MPEG content uses). A caller that knows better (a user's
    /// `--yuv-coding`) may set it.
    pub coding: YuvCoding,
}

impl MvdDataset {
    /// Opens a dataset folder: its camera file, and the texture coding its `render.json`
    /// records. A `render.json` that cannot be read, or names no known coding, is an error that
    /// names the file (and the field).
    pub fn open(dir: &Path) -> Result<Self> {
        Ok(Self {
            dir: dir.to_path_buf(),
            cameras: CameraFile::from_json_file(dir.join(CAMERAS_FILE))?,
            coding: folder_coding(dir)?,
        })
    }

    /// How the dataset was rendered (its `render.json`), `None` for a folder without one (a
    /// real capture, or a dataset from another tool).
    pub fn render_record(&self) -> Result<Option<RenderRecord>> {
        RenderRecord::read(&self.dir)
    }

    /// The source cameras whose texture and depth files are in the folder (a dataset may hold a
    /// subset of a rig's views).
    pub fn source_views(&self) -> Vec<&Camera> {
        self.cameras
            .source_cameras()
            .into_iter()
            .filter(|c| {
                self.dir.join(texture_file_name(c)).is_file()
                    && self.dir.join(depth_file_name(c)).is_file()
            })
            .collect()
    }

    /// The source views with both files, as [`Self::source_views`] finds them, and the names
    /// of the source cameras with neither (a dataset may hold a subset of a rig's views; say
    /// so to the user). A camera with only one of its two files is an error naming the missing
    /// file: a half-written view is broken, not left out.
    pub fn views_present(&self) -> Result<(Vec<&Camera>, Vec<String>)> {
        let mut present = Vec::new();
        let mut absent = Vec::new();
        for c in self.cameras.source_cameras() {
            let (texture, depth) = (
                self.dir.join(texture_file_name(c)),
                self.dir.join(depth_file_name(c)),
            );
            match (texture.is_file(), depth.is_file()) {
                (true, true) => present.push(c),
                (false, false) => absent.push(c.name.clone()),
                (has_texture, _) => {
                    let (missing, other) = if has_texture {
                        (&depth, "texture")
                    } else {
                        (&texture, "depth map")
                    };
                    return Err(LfError::Invalid(format!(
                        "{}: view `{}` has its {other} but not {}: a half-written view (add \
                         the file, or remove both for a dataset without the view)",
                        self.dir.display(),
                        c.name,
                        missing.display()
                    )));
                }
            }
        }
        Ok((present, absent))
    }

    fn camera(&self, name: &str) -> Result<&Camera> {
        self.cameras.camera(name).ok_or_else(|| {
            LfError::Invalid(format!(
                "{}: no camera `{name}` in {CAMERAS_FILE}",
                self.dir.display()
            ))
        })
    }

    /// Frame `frame` of a view's texture as RGB, decoded with [`Self::coding`].
    pub fn texture(&self, name: &str, frame: usize) -> Result<RgbImage> {
        let c = self.camera(name)?;
        mpeg::read_texture(self.dir.join(texture_file_name(c)), c, frame, self.coding)
    }

    /// Frame `frame` of a view's depth map in metres (NaN where invalid).
    pub fn depth(&self, name: &str, frame: usize) -> Result<Vec<f32>> {
        let c = self.camera(name)?;
        mpeg::read_depth_frame(self.dir.join(depth_file_name(c)), c, frame)
    }
}

/// One source view of a dataset frame, in memory: its camera, colour and depth, what the
/// selector ([`crate::select::Selector::from_views`]) and the synthesizer
/// ([`LoadedView::source`]) need of it.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedView {
    /// The camera (its resolution is the images' size).
    pub camera: Camera,
    /// Colour, RGB in 0..1 (the texture's stored, gamma-encoded values).
    pub color: RgbImage,
    /// Depth in metres, row-major, NaN where invalid (the camera's convention: radial for
    /// equirectangular cameras, forward for perspective ones).
    pub depth: Vec<f32>,
}

impl LoadedView {
    /// The view as synthesizer input.
    pub fn source(&self) -> SourceView<'_> {
        SourceView {
            camera: &self.camera,
            color: &self.color,
            depth: &self.depth,
        }
    }

    /// The view down-scaled by the integer `factor`: `floor(W / f) x floor(H / f)` pixels, each
    /// the mean colour of its `f x f` block and the **nearest** valid depth in it (at a depth
    /// edge the block keeps the foreground, so a warped foreground never opens a crack that
    /// the background shows through). The camera keeps its geometry: an equirectangular
    /// camera keeps its ranges over the cropped-to-a-multiple image, a perspective camera's
    /// focal length and principal point are divided by `f`.
    pub fn downscale(&self, factor: usize) -> Result<Self> {
        let (w, h) = (self.camera.width(), self.camera.height());
        if factor == 0 || w / factor == 0 || h / factor == 0 {
            return Err(LfError::Invalid(format!(
                "camera `{}`: cannot down-scale {w}x{h} views by {factor}",
                self.camera.name
            )));
        }
        if factor == 1 {
            return Ok(self.clone());
        }
        let (nw, nh) = (w / factor, h / factor);
        let mut camera = self.camera.clone();
        camera.resolution = [nw as u32, nh as u32];
        if let Projection::Perspective { focal, principal } = camera.projection {
            let f = factor as f64;
            camera.projection = Projection::Perspective {
                focal: [focal[0] / f, focal[1] / f],
                principal: [principal[0] / f, principal[1] / f],
            };
        }
        let mut color = RgbImage::new(nw, nh);
        let mut depth = vec![f32::NAN; nw * nh];
        let n = (factor * factor) as f32;
        for y in 0..nh {
            for x in 0..nw {
                let mut sum = [0f32; 3];
                let mut near = f32::INFINITY;
                for by in 0..factor {
                    for bx in 0..factor {
                        let (sx, sy) = (x * factor + bx, y * factor + by);
                        let p = self.color.pixel(sx, sy);
                        for k in 0..3 {
                            sum[k] += p[k];
                        }
                        let d = self.depth[sy * w + sx];
                        if d.is_finite() && d > 0.0 {
                            near = near.min(d);
                        }
                    }
                }
                color.set_pixel(x, y, sum.map(|v| v / n));
                if near.is_finite() {
                    depth[y * nw + x] = near;
                }
            }
        }
        Ok(Self {
            camera,
            color,
            depth,
        })
    }
}

impl MvdDataset {
    /// Frame `frame` of the source view `name`: its camera, texture and depth.
    pub fn load_view(&self, name: &str, frame: usize) -> Result<LoadedView> {
        Ok(LoadedView {
            camera: self.camera(name)?.clone(),
            color: self.texture(name, frame)?,
            depth: self.depth(name, frame)?,
        })
    }

    /// Frame `frame` of every source view with both files, in the camera file's order; a view
    /// with only one of them is an error ([`MvdDataset::views_present`]).
    pub fn load_source_views(&self, frame: usize) -> Result<Vec<LoadedView>> {
        self.views_present()?
            .0
            .into_iter()
            .map(|c| self.load_view(&c.name, frame))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpeg::yuv_frame_to_rgb;

    /// The built-in Museum-like rig (24 outward-facing ERP 180 x 180 views of 2048 x 2048).
    fn museum() -> CameraFile {
        crate::mpeg::RigLayout::Museum.default_file()
    }

    #[test]
    fn down_scaling_a_view_averages_colour_and_keeps_the_nearest_depth() {
        let mut camera = crate::mpeg::RigLayout::Museum.default_file().cameras[0].clone();
        camera.resolution = [4, 2];
        camera.projection = Projection::Perspective {
            focal: [4.0, 4.0],
            principal: [2.0, 1.0],
        };
        let mut color = RgbImage::new(4, 2);
        for (i, v) in color.data.iter_mut().enumerate() {
            *v = i as f32 / 24.0;
        }
        let depth = vec![2.0, 1.0, f32::NAN, f32::NAN, 3.0, 4.0, f32::NAN, f32::NAN];
        let v = LoadedView {
            camera,
            color: color.clone(),
            depth,
        };
        let d = v.downscale(2).unwrap();
        assert_eq!(d.camera.resolution, [2, 1]);
        assert_eq!(
            d.camera.projection,
            Projection::Perspective {
                focal: [2.0, 2.0],
                principal: [1.0, 0.5]
            }
        );
        let mean = |x0: usize| {
            let mut s = [0f32; 3];
            for (x, y) in [(x0, 0), (x0 + 1, 0), (x0, 1), (x0 + 1, 1)] {
                let p = color.pixel(x, y);
                for k in 0..3 {
                    s[k] += p[k] / 4.0;
                }
            }
            s
        };
        for k in 0..3 {
            assert!((d.color.pixel(0, 0)[k] - mean(0)[k]).abs() < 1e-6);
            assert!((d.color.pixel(1, 0)[k] - mean(2)[k]).abs() < 1e-6);
        }
        assert_eq!(d.depth[0], 1.0);
        assert!(
            d.depth[1].is_nan(),
            "a block without valid depth stays invalid"
        );
        let same = v.downscale(1).unwrap();
        assert_eq!((&same.camera, &same.color), (&v.camera, &v.color));
        assert!(v.downscale(3).is_err() && v.downscale(0).is_err());
    }

    #[test]
    fn a_dataset_records_its_render_and_writes_what_rvs_reads() {
        let mut file = crate::mpeg::RigLayout::Classroom.default_file();
        // A sequence's camera file: the dataset has one frame, whatever the source says.
        file.frames_number = Some(300);
        for c in file.cameras.iter_mut() {
            c.depth_range[1] = f64::INFINITY;
        }
        let dir_scratch = crate::test_support::TempDir::new("mvd-rec");
        let dir = dir_scratch.path().to_path_buf();
        let scene = Scene::museum();
        let opts = RenderOptions {
            samples_per_axis: 2,
            ..Default::default()
        };
        let views = vec!["v0".to_string()];
        write_mvd(&dir, &scene, &file, &views, 1.0 / 64.0, &opts, true).unwrap();
        let ds = MvdDataset::open(&dir).unwrap();
        let text = std::fs::read_to_string(dir.join(CAMERAS_FILE)).unwrap();
        assert!(!text.contains("inf"), "RVS aborts on \"inf\": {text}");
        assert_eq!(ds.cameras.frames_number, Some(1));
        let v0 = ds.cameras.camera("v0").unwrap();
        assert_eq!(v0.depth_range[1], crate::mpeg::FAR_INFINITY_M);
        let rec = ds.render_record().unwrap().unwrap();
        assert_eq!(rec.scene, scene);
        assert_eq!((rec.samples_per_axis, rec.scale), (2, 1.0 / 64.0));
        assert_eq!(rec.texture_coding, "BT.709 limited range");
        assert_eq!(ds.coding, TEXTURE_CODING);
        // A folder without the record (a real capture) has none; a broken one is an error that
        // names the file.
        std::fs::remove_file(dir.join(RENDER_FILE)).unwrap();
        assert_eq!(ds.render_record().unwrap(), None);
        std::fs::write(dir.join(RENDER_FILE), "{\"scene\": 3}").unwrap();
        let e = ds.render_record().unwrap_err().to_string();
        assert!(e.contains(RENDER_FILE), "{e}");
        let e = MvdDataset::open(&dir).unwrap_err().to_string();
        assert!(e.contains(RENDER_FILE), "{e}");
        // The coding the record names is the one the textures are read with.
        let mut other = rec.clone();
        other.texture_coding = "BT.601 full range".into();
        other.write(&dir).unwrap();
        assert_eq!(
            MvdDataset::open(&dir).unwrap().coding,
            YuvCoding::BT601_FULL
        );
        other.texture_coding = "BT.710 limited range".into();
        other.write(&dir).unwrap();
        let e = MvdDataset::open(&dir).unwrap_err().to_string();
        assert!(
            e.contains(RENDER_FILE) && e.contains("texture_coding: `BT.710"),
            "{e}"
        );
        std::fs::remove_file(dir.join(RENDER_FILE)).unwrap();
        assert_eq!(MvdDataset::open(&dir).unwrap().coding, TEXTURE_CODING);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn museum_views_round_trip_through_the_mpeg_files() {
        let file = museum();
        let dir_scratch = crate::test_support::TempDir::new("mvd");
        let dir = dir_scratch.path().to_path_buf();
        let scene = Scene::lab();
        let views = vec!["v0".to_string(), "v7".to_string()];
        let opts = RenderOptions::default();
        let written = write_mvd(&dir, &scene, &file, &views, 1.0 / 32.0, &opts, true).unwrap();
        let ds = MvdDataset::open(&dir).unwrap();
        assert_eq!(ds.cameras.camera("v0").unwrap().resolution, [64, 64]);
        assert_eq!(written.cameras.len(), file.cameras.len());
        for name in &views {
            let c = ds.cameras.camera(name).unwrap();
            let (image, depth) = render_view(&scene, c, scene_origin(&file), &opts);
            let tex = ds.texture(name, 0).unwrap();
            // The file holds exactly the 4:2:0 encoding of the render...
            let frame = rgb_to_yuv_frame(&image, c.bit_depth_color, TEXTURE_CODING).unwrap();
            let encoded = yuv_frame_to_rgb(&frame, TEXTURE_CODING);
            assert_eq!(tex, encoded);
            // ...whose luma is faithful (chroma is subsampled 2 x 2).
            let luma = |img: &RgbImage| {
                let mut l = img.clone();
                for p in l.data.chunks_exact_mut(3) {
                    let y = 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
                    p.fill(y);
                }
                l
            };
            let p = luma(&tex).psnr(&luma(&image));
            assert!(p > 40.0, "{name}: luma PSNR {p:.1} dB");
            let back = ds.depth(name, 0).unwrap();
            for (a, b) in depth.iter().zip(&back) {
                // 10-bit inverse depth over 0.5..25 m: about 0.1 % at 1 m, 5 % at 25 m.
                assert!((a - b).abs() <= 0.003 * a * a + 1e-3, "{name}: {a} vs {b}");
            }
        }
        // A camera looking at the room from inside sees depths of the room's size.
        let d = ds.depth("v0", 0).unwrap();
        assert!(d.iter().all(|z| (0.3..12.0).contains(z)));
        assert!(ds.texture("v0", 1).is_err(), "only one frame was written");
        let names: Vec<&str> = ds.source_views().iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["v0", "v7"]);
        // The other 22 views are absent (a subset dataset), named for the user.
        let (present, absent) = ds.views_present().unwrap();
        assert_eq!(present.len(), 2);
        assert_eq!(absent.len(), file.source_cameras().len() - 2);
        assert!(absent.contains(&"v1".to_string()) && !absent.contains(&"v7".to_string()));
        // A view with its texture but not its depth is broken, not left out.
        let v7 = ds.cameras.camera("v7").unwrap().clone();
        std::fs::remove_file(dir.join(depth_file_name(&v7))).unwrap();
        let e = ds.views_present().unwrap_err().to_string();
        assert!(
            e.contains("`v7`") && e.contains(&depth_file_name(&v7)),
            "{e}"
        );
        let Err(e) = crate::select::Selector::open(&dir, 8) else {
            panic!("a half view fails")
        };
        assert!(ds.load_source_views(0).is_err());
        assert!(e.to_string().contains("`v7`"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(write_mvd(&dir, &scene, &file, &["nope".into()], 0.1, &opts, true).is_err());
        assert!(!dir.exists());
    }

    #[test]
    fn scaling_keeps_the_geometry() {
        let file = museum();
        let v0 = file.camera("v0").unwrap();
        let s = scaled_camera(v0, 0.25).unwrap();
        assert_eq!(s.resolution, [512, 512]);
        assert!(scaled_camera(v0, 0.0).is_err());
        let p = Camera::new(
            "p",
            DVec3::ZERO,
            [0.0; 3],
            [1920, 1080],
            Projection::Perspective {
                focal: [1000.0, 1000.0],
                principal: [960.0, 540.0],
            },
            [0.5, 25.0],
        );
        let s = scaled_camera(&p, 0.5).unwrap();
        assert_eq!(
            s.projection,
            Projection::Perspective {
                focal: [500.0, 500.0],
                principal: [480.0, 270.0]
            }
        );
        assert_eq!(texture_file_name(&s), "p_texture_960x540_yuv420p10le.yuv");
        assert_eq!(depth_file_name(&s), "p_depth_960x540_yuv420p16le.yuv");
    }
}
