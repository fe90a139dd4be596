//! The GPU images of a light field: the view texture array, the depth preview, and the
//! down-scaling that makes a field fit the device (the loader's work, usable without an asset
//! server).

use super::*;

/// A light field turned into the images of a [`LightFieldPanorama`], before they become assets.
#[derive(Debug)]
pub struct BuiltPanorama {
    /// Geometry and calibration.
    pub info: PanoramaInfo,
    /// The view texture array.
    pub views: Image,
    /// Slopes, their range and the depth preview image.
    pub depth: Option<(Arc<[f32]>, SlopeRange, Image)>,
    /// The CPU copy, when kept.
    pub field: Option<Arc<LightField>>,
}

/// Reads the light field at `path` (any core format) and prepares its GPU images, down-scaling
/// it to fit `limits`. This is the loader's work, usable without an asset server.
pub fn build_panorama(
    path: &Path,
    settings: &LightFieldLoaderSettings,
    limits: GpuLimits,
) -> Result<BuiltPanorama, LightFieldLoadError> {
    let lf = lightfield::io::read_light_field(path)?;
    panorama_from_field(lf, path, settings, limits)
}

/// Prepares the GPU images of an in-memory light field (see [`build_panorama`]).
pub fn panorama_from_field(
    lf: LightField,
    path: &Path,
    settings: &LightFieldLoaderSettings,
    limits: GpuLimits,
) -> Result<BuiltPanorama, LightFieldLoadError> {
    let shown = path.display().to_string();
    if settings.downscale == 0 {
        return Err(LightFieldLoadError::BadDownscale { path: shown });
    }
    let eight_bit = matches!(lf.views(), ViewData::U8(_));
    let texel = if eight_bit { 4 } else { 16 };
    let fit = limits
        .fit_factor(lf.grid().len(), lf.width(), lf.height(), texel)
        .ok_or(LightFieldLoadError::TooManyViews {
            path: shown.clone(),
            views: lf.grid().len(),
            max_layers: limits.max_texture_array_layers,
        })?;
    let factor = fit.max(settings.downscale as usize);
    if fit > settings.downscale as usize {
        warn!(
            "{shown}: {}x{} views of {}x{} exceed the GPU limits {limits:?}; down-scaling by {factor}",
            lf.grid().u,
            lf.grid().v,
            lf.width(),
            lf.height()
        );
    }
    let mut lf = if factor > 1 {
        lightfield::resample::downscale(&lf, factor)?
    } else {
        lf
    };
    let depth_source = if lf.depth().is_some() {
        Some(lightfield::depth::DepthSource::Given)
    } else if settings.estimate_depth {
        info!(
            "{shown}: no depth map; estimating the disparity from the {}x{} views of {}x{}",
            lf.grid().u,
            lf.grid().v,
            lf.width(),
            lf.height()
        );
        match lightfield::depth::ensure_depth(&mut lf, None) {
            Ok(source) => {
                info!("{shown}: depth {source}");
                Some(source)
            }
            Err(e) => {
                warn!("{shown}: no depth map, and estimating one failed: {e}");
                None
            }
        }
    } else {
        None
    };
    let info = PanoramaInfo {
        grid: lf.grid(),
        width: lf.width() as u32,
        height: lf.height() as u32,
        projection: lf.projection().clone(),
        calibration: lf.calibration().clone(),
        downscale: factor as u32,
        eight_bit,
        source: path.to_path_buf(),
        depth_source,
    };
    let views = view_array(&lf);
    let depth = match lf.depth() {
        Some(_) => match slope_map(&lf) {
            Ok(slopes) => match SlopeRange::of(&slopes) {
                Ok(range) => {
                    let preview = depth_preview(&slopes, range, lf.width(), lf.height());
                    Some((Arc::from(slopes), range, preview))
                }
                Err(e) => {
                    warn!("{shown}: depth map ignored: {e}");
                    None
                }
            },
            Err(e) => {
                warn!("{shown}: depth map ignored: {e}");
                None
            }
        },
        None => None,
    };
    Ok(BuiltPanorama {
        info,
        views,
        depth,
        field: settings.keep_cpu_copy.then(|| Arc::new(lf)),
    })
}

/// A `width x height` image of `layers` layers (a texture array when more than one; `layers`
/// 1 and `array` false: a plain 2D image) of `data` in `format`, for the render world (and the
/// main world with `keep_cpu`), with `sampler`.
pub fn texture_image(
    data: Vec<u8>,
    (width, height, layers): (usize, usize, usize),
    format: TextureFormat,
    array: bool,
    keep_cpu: bool,
    sampler: ImageSampler,
) -> Image {
    let usage = if keep_cpu {
        RenderAssetUsages::RENDER_WORLD | RenderAssetUsages::MAIN_WORLD
    } else {
        RenderAssetUsages::RENDER_WORLD
    };
    let mut image = Image::new(
        Extent3d {
            width: width as u32,
            height: height as u32,
            depth_or_array_layers: layers as u32,
        },
        TextureDimension::D2,
        data,
        format,
        usage,
    );
    if array {
        // COPY_SRC: the layers can be read back or copied on the GPU (the benchmark's floor).
        image.texture_descriptor.usage =
            TextureUsages::TEXTURE_BINDING | TextureUsages::COPY_DST | TextureUsages::COPY_SRC;
        image.texture_view_descriptor = Some(TextureViewDescriptor {
            dimension: Some(TextureViewDimension::D2Array),
            ..default()
        });
    }
    image.sampler = sampler;
    image
}

/// The views as a `W x H x (U V)` texture array (RGBA, alpha 1), sampled by compute passes
/// with `textureLoad` (no filtering), copyable for tests.
pub fn view_array(lf: &LightField) -> Image {
    let (w, h, layers) = (lf.width(), lf.height(), lf.grid().len());
    let texels = w * h * layers;
    let (data, format) = match lf.views() {
        ViewData::U8(s) => {
            let mut out = Vec::with_capacity(texels * 4);
            for px in s.as_slice().chunks_exact(3) {
                out.extend_from_slice(&[px[0], px[1], px[2], 255]);
            }
            (out, TextureFormat::Rgba8Unorm)
        }
        ViewData::F32(s) => {
            let mut out = Vec::with_capacity(texels * 16);
            for px in s.as_slice().chunks_exact(3) {
                for v in [px[0], px[1], px[2], 1.0] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
            }
            (out, TextureFormat::Rgba32Float)
        }
    };
    debug_assert_eq!(data.len(), texels * format.pixel_size().unwrap_or(4));
    texture_image(
        data,
        (w, h, layers),
        format,
        true,
        false,
        ImageSampler::nearest(),
    )
}

/// A grey `Rgba8UnormSrgb` image of normalised depth (white = 1, the largest slope; invalid
/// pixels are dark red).
pub fn depth_preview(slopes: &[f32], range: SlopeRange, width: usize, height: usize) -> Image {
    let mut data = Vec::with_capacity(width * height * 4);
    for &s in slopes {
        if s.is_finite() {
            let g = (range.normalize(s as f64).clamp(0.0, 1.0) * 255.0).round() as u8;
            data.extend_from_slice(&[g, g, g, 255]);
        } else {
            data.extend_from_slice(&[96, 0, 0, 255]);
        }
    }
    texture_image(
        data,
        (width, height, 1),
        TextureFormat::Rgba8UnormSrgb,
        false,
        false,
        ImageSampler::linear(),
    )
}
