//! Data the commands load: scenes, rigs, light fields and datasets, rendered into the cache
//! on first use.

use crate::cli::{GenProjection, LightFieldSpec, RigArgs, RigChoice};
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use lightfield::builtin::cached::{self, CacheUse};
use lightfield::io;
use lightfield::render::{Camera, LightFieldCamera, RenderOptions, Scene, render_light_field};
use lightfield::{AngularGrid, LightField, RgbImage};
use std::path::{Path, PathBuf};

/// A built-in scene by name, or a scene JSON file.
pub(crate) fn load_scene(name: &str) -> Result<Scene> {
    if let Some(scene) = Scene::by_name(name) {
        return Ok(scene);
    }
    let Some(path) = scene_file(name) else {
        bail!(
            "`{name}` is neither a built-in scene ({}) nor an existing scene JSON file",
            Scene::builtin_names().join(", ")
        );
    };
    Ok(Scene::from_json_file(path)?)
}

/// The scene file that `--scene NAME` reads, if it names one rather than a built-in scene (an
/// input that outputs must never replace).
pub(crate) fn scene_file(name: &str) -> Option<&Path> {
    (Scene::by_name(name).is_none() && Path::new(name).exists()).then_some(Path::new(name))
}

/// The core's layout of a command-line rig choice.
pub(crate) fn rig_layout(choice: RigChoice) -> lightfield::mpeg::RigLayout {
    match choice {
        RigChoice::Museum => lightfield::mpeg::RigLayout::Museum,
        RigChoice::Classroom => lightfield::mpeg::RigLayout::Classroom,
    }
}

/// The camera file a 3DoF+ command works on, and how to name it in logs and reports: the
/// `--cameras` file, or else the built-in rig of `--rig`.
pub(crate) fn load_rig(args: &RigArgs) -> Result<(lightfield::mpeg::CameraFile, String)> {
    match &args.cameras {
        Some(path) => Ok((
            lightfield::mpeg::CameraFile::from_json_file(path)?,
            path.display().to_string(),
        )),
        None => {
            let layout = rig_layout(args.rig);
            Ok((
                layout.default_file(),
                format!("the built-in {} rig", layout.name()),
            ))
        }
    }
}

/// The light-field camera of a spec.
pub(crate) fn camera_for(spec: &LightFieldSpec) -> LightFieldCamera {
    let (w, h) = spec.size;
    let base = match spec.projection {
        GenProjection::Equirect => Camera::full_equirect(w, h),
        GenProjection::Perspective => Camera::perspective(w, h, spec.fov_deg),
    };
    LightFieldCamera {
        base,
        grid: AngularGrid::new(spec.grid.0, spec.grid.1),
        baseline_m: spec.baseline_mm / 1000.0,
    }
}

/// The scene and the light-field camera of a spec, its grid and size checked.
pub(crate) fn scene_and_camera(spec: &LightFieldSpec) -> Result<(Scene, LightFieldCamera)> {
    let scene = load_scene(&spec.scene)?;
    let ((u, v), (w, h)) = (spec.grid, spec.size);
    lightfield::lightfield::check_dimensions(Path::new(""), AngularGrid::new(u, v), w, h)
        .with_context(|| format!("--grid {u}x{v} --size {w}x{h}"))?;
    Ok((scene, camera_for(spec)))
}

/// Renders a light field with a progress bar.
pub(crate) fn render_spec(spec: &LightFieldSpec) -> Result<LightField> {
    let (scene, cam) = scene_and_camera(spec)?;
    let pb = bar(cam.progress_total(), "rendering views");
    let tick = |n: u64| pb.inc(n);
    let opts = RenderOptions {
        samples_per_axis: spec.spp.max(1),
        progress: Some(&tick),
        ..Default::default()
    };
    let lf = render_light_field(&scene, &cam, &opts)?;
    pb.finish_and_clear();
    Ok(lf)
}

/// The lab panorama of `grid` views of `size` (the core's
/// [`LightFieldCamera::lab_panorama`]), rendered once and then loaded from the cache.
pub(crate) fn cached_lab(grid: (usize, usize), size: (usize, usize)) -> Result<LightField> {
    lightfield::lightfield::check_dimensions(
        Path::new(""),
        AngularGrid::new(grid.0, grid.1),
        size.0,
        size.1,
    )?;
    let cam = LightFieldCamera::lab_panorama(AngularGrid::new(grid.0, grid.1), size.0, size.1);
    cached_field("lab", &Scene::lab(), &cam, 1)
}

/// [`cached::cached_light_field`] with a progress bar and a log line.
pub(crate) fn cached_field(
    label: &str,
    scene: &Scene,
    cam: &LightFieldCamera,
    spp: usize,
) -> Result<LightField> {
    let path = cached::cache_path(&cached::cache_dir(), label, scene, cam, spp);
    if !path.exists() {
        eprintln!(
            "rendering {label} {}x{} light field of {}x{} (cached in {})",
            cam.grid.u,
            cam.grid.v,
            cam.base.width(),
            cam.base.height(),
            path.display()
        );
    }
    let pb = bar(cam.progress_total(), "rendering views");
    let tick = |n: u64| pb.inc(n);
    let (lf, used) = cached::cached_light_field(label, scene, cam, spp, Some(&tick))?;
    pb.finish_and_clear();
    if let CacheUse::Hit(p) = used {
        eprintln!("using cached light field {}", p.display());
    }
    Ok(lf)
}

/// A multi-view + depth dataset of every source camera of `file`, rendered from a scene
/// (built-in name or JSON file) at `scale` with `spp x spp` samples per pixel once into the
/// cache folder, then reused ([`cached::cached_mvd`]).
pub(crate) fn cached_mvd(
    file: &lightfield::mpeg::CameraFile,
    scene: &str,
    scale: f64,
    spp: usize,
) -> Result<PathBuf> {
    let loaded = load_scene(scene)?;
    let path = cached::mvd_cache_path(&cached::cache_dir(), file, &loaded, scale, spp);
    if !path.join(lightfield::mvd::CAMERAS_FILE).is_file() {
        eprintln!(
            "rendering the {scene} dataset ({} views at scale {scale}, {spp}x{spp} samples per \
             pixel) into {} (once)...",
            file.source_cameras().len(),
            path.display()
        );
    }
    Ok(cached::cached_mvd(file, &loaded, scale, spp)?
        .path()
        .clone())
}

pub(crate) fn read(path: &Path) -> Result<LightField> {
    io::read_light_field(path).with_context(|| format!("reading light field {}", path.display()))
}

/// [`read`], and a light field without a depth map gets the disparity estimated from its views
/// ([`lightfield::depth::ensure_depth`]: computed once with a progress bar, then cached); the
/// log says which.
pub(crate) fn read_with_depth(path: &Path) -> Result<LightField> {
    let mut lf = read(path)?;
    estimate_missing_depth(&mut lf, path)?;
    Ok(lf)
}

/// Gives `lf` (read from `path`) the estimated disparity when it has no depth map, as
/// [`read_with_depth`] does.
pub(crate) fn estimate_missing_depth(lf: &mut LightField, path: &Path) -> Result<()> {
    if lf.depth().is_none() {
        eprintln!(
            "{} has no depth map: estimating the disparity from its {}x{} views",
            path.display(),
            lf.grid().u,
            lf.grid().v
        );
        let opts = lightfield::depth::DepthOptions::default();
        let pb = bar(
            lightfield::depth::progress_total(lf, &opts),
            "estimating depth",
        );
        let tick = |n: u64| pb.inc(n);
        let source = lightfield::depth::ensure_depth(lf, Some(&tick))
            .with_context(|| format!("estimating the depth of {}", path.display()))?;
        pb.finish_and_clear();
        eprintln!("depth of {}: {source}", path.display());
    }
    Ok(())
}

/// The source views `indices` of `rig` (a selector of `ds`) with their frame-0 texture and
/// depth, for the synthesizer ([`source_views`]).
pub(crate) fn load_views(
    rig: &lightfield::select::Selector,
    ds: &lightfield::mvd::MvdDataset,
    indices: &[usize],
) -> Result<Vec<(lightfield::mpeg::Camera, RgbImage, Vec<f32>)>> {
    indices
        .iter()
        .map(|&i| {
            let c = rig.sources()[i].clone();
            let (t, d) = (ds.texture(&c.name, 0)?, ds.depth(&c.name, 0)?);
            Ok((c, t, d))
        })
        .collect()
}

/// The `k` views the hole-aware greedy selector of `rig` (a selector of `ds`) picks for
/// `target`, loaded as [`load_views`] loads them, in the order chosen.
pub(crate) fn load_greedy(
    rig: &lightfield::select::Selector,
    ds: &lightfield::mvd::MvdDataset,
    target: &lightfield::mpeg::Camera,
    k: usize,
) -> Result<Vec<(lightfield::mpeg::Camera, RgbImage, Vec<f32>)>> {
    let masks = rig.masks(target);
    let chosen = rig.select(
        lightfield::select::Algorithm::Greedy,
        k,
        target,
        &masks,
        None,
    );
    load_views(rig, ds, &chosen.views)
}

/// Borrowed synthesizer inputs of loaded views.
pub(crate) fn source_views(
    v: &[(lightfield::mpeg::Camera, RgbImage, Vec<f32>)],
) -> Vec<lightfield::synth::SourceView<'_>> {
    v.iter()
        .map(|(camera, color, depth)| lightfield::synth::SourceView {
            camera,
            color,
            depth,
        })
        .collect()
}

/// The selector of a dataset folder ([`lightfield::select::Selector::from_dataset`]), saying on
/// stderr which of its camera file's source views have no files and are left out.
pub(crate) fn open_selector(dir: &Path, d: usize) -> Result<lightfield::select::Selector> {
    let ds = lightfield::mvd::MvdDataset::open(dir)?;
    let (_, absent) = ds.views_present()?;
    if !absent.is_empty() {
        eprintln!(
            "note: {} source view(s) of {} have no texture or depth file in {} and are left out: {}",
            absent.len(),
            lightfield::mvd::CAMERAS_FILE,
            dir.display(),
            absent.join(", ")
        );
    }
    Ok(lightfield::select::Selector::from_dataset(&ds, d)?)
}
