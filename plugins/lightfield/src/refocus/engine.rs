//! The refocus engine: gaze and head pose in, refocused panorama out (thesis Fig. 3.3).

use super::cache::{
    DEFAULT_CACHE_SIZE, DEFAULT_TOLERANCE, FocalCache, SlopeRange, normalized_depths, robust_value,
    slope_map,
};
use super::fast::refocus_rects;
use super::reference::horizontal_edge;
use crate::error::{LfError, Result};
use crate::gaze::{Equirect, FieldOfView, PixelRect, viewport_rects};
use crate::image::RgbImage;
use crate::lightfield::{LightField, Projection};
use glam::{DQuat, DVec2, DVec3};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// Which system answers requests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RefocusMode {
    /// The thesis's proposed system: focal cache, and viewport-only rendering on a miss.
    #[default]
    Proposed,
    /// No cache, viewport-only rendering on every request.
    ViewportOnly,
    /// The thesis's baseline: the whole panorama refocused on every request.
    Baseline,
}

/// Settings of a [`RefocusEngine`], with the thesis's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EngineSettings {
    /// Number of pre-rendered slices N (thesis default 20).
    pub cache_size: usize,
    /// Depth tolerance eps in normalised depth (thesis default 0.005).
    pub tolerance: f64,
    /// Field of view of the viewport rendered on a miss (thesis: about 100 x 100 degrees).
    pub fov: FieldOfView,
    /// Radius in pixels of the neighbourhood whose median depth is the gaze depth (2: 5 x 5).
    pub depth_radius: usize,
    /// Which system runs.
    pub mode: RefocusMode,
}

impl Default for EngineSettings {
    fn default() -> Self {
        Self {
            cache_size: DEFAULT_CACHE_SIZE,
            tolerance: DEFAULT_TOLERANCE,
            fov: FieldOfView::default(),
            depth_radius: 2,
            mode: RefocusMode::Proposed,
        }
    }
}

/// Where the viewer looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GazeTarget {
    /// A gaze direction in head space (the head looks along `-z`, `+y` up); rotated by the
    /// request's head orientation.
    Head(DVec3),
    /// A gaze direction in world space.
    World(DVec3),
    /// Continuous panorama pixel coordinates (pixel centres at `+0.5`).
    Pixel(DVec2),
}

/// One refocus request.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefocusRequest {
    /// The gaze.
    pub target: GazeTarget,
    /// Head orientation (head space to world), which places the viewport.
    pub head: DQuat,
}

impl RefocusRequest {
    /// Looking at a panorama pixel with the head turned towards it.
    pub fn at_pixel(x: f64, y: f64, head: DQuat) -> Self {
        Self {
            target: GazeTarget::Pixel(DVec2::new(x, y)),
            head,
        }
    }
}

/// How a request was served.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CacheOutcome {
    /// A cached slice within eps was shown as is.
    Hit {
        /// Index into [`FocalCache::slices`].
        slice: usize,
    },
    /// No slice within eps: the viewport was rendered at the exact slope.
    Miss,
    /// The baseline or viewport-only modes (no cache involved).
    Uncached,
}

/// Where the time of a request went.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefocusTimings {
    /// Gaze mapping, depth look-up and cache test.
    pub lookup: Duration,
    /// Restoring the background around the viewport (the nearest slice; a miss).
    pub background: Duration,
    /// Shift-sum rendering.
    pub render: Duration,
    /// The whole request.
    pub total: Duration,
}

/// The answer to a request.
#[derive(Debug)]
pub struct Refocused<'a> {
    /// The panorama to display.
    pub image: &'a RgbImage,
    /// Hit, miss or uncached.
    pub outcome: CacheOutcome,
    /// The gaze pixel `(x, y)`.
    pub pixel: (usize, usize),
    /// Normalised depth requested (robust depth at the gaze pixel).
    pub normalized_depth: f64,
    /// Normalised depth shown: the slice's on a hit, the requested one otherwise.
    pub shown_normalized_depth: f64,
    /// Slope shown: the slice's on a hit, the requested one otherwise.
    pub slope: f64,
    /// Distance in focus in metres, when the calibration knows it.
    pub distance_m: Option<f64>,
    /// `|requested - shown|` normalised depth (0 on a miss).
    pub depth_deviation: f64,
    /// The viewport rectangles rendered (empty on a hit).
    pub viewport: Vec<PixelRect>,
    /// Timings.
    pub timings: RefocusTimings,
}

/// Gaze-driven refocusing of one light field with the thesis's focal cache and viewport
/// rendering.
///
/// ```no_run
/// # use lightfield::refocus::*;
/// # fn demo(lf: lightfield::LightField) -> lightfield::Result<()> {
/// let mut engine = RefocusEngine::new(lf, EngineSettings::default())?;
/// let r = engine.request(&RefocusRequest::at_pixel(1920.0, 960.0, glam::DQuat::IDENTITY))?;
/// println!("{:?} at slope {:.3} in {:?}", r.outcome, r.slope, r.timings.total);
/// # Ok(()) }
/// ```
pub struct RefocusEngine {
    lf: LightField,
    settings: EngineSettings,
    slopes: Vec<f32>,
    range: SlopeRange,
    cache: FocalCache,
    display: RgbImage,
    /// What `display` shows outside `last_rects`.
    background: Background,
    /// The rectangles of the last rendered viewport, restored from the background on the next
    /// miss so that no stale viewport survives.
    last_rects: Vec<PixelRect>,
    /// The all-in-focus centre view, the background when no slice is cached.
    centre: Option<RgbImage>,
}

/// The content of the display buffer outside the last viewport.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Background {
    /// Nothing valid yet (or a baseline full refocus).
    None,
    /// A cached slice.
    Slice(usize),
    /// The centre view.
    CentreView,
}

impl RefocusEngine {
    /// Builds the engine and pre-renders the cache (the light field needs a depth map and a
    /// calibration).
    pub fn new(lf: LightField, settings: EngineSettings) -> Result<Self> {
        Self::with_progress(lf, settings, &mut |_, _| {})
    }

    /// Like [`Self::new`], reporting `(slices done, slices)` while pre-rendering.
    pub fn with_progress(
        lf: LightField,
        settings: EngineSettings,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self> {
        let slopes = slope_map(&lf)?;
        let range = SlopeRange::of(&slopes)?;
        if !(settings.tolerance.is_finite() && settings.tolerance >= 0.0) {
            return Err(LfError::Invalid(format!(
                "cache tolerance eps must be a non-negative number, got {}",
                settings.tolerance
            )));
        }
        let size = if settings.mode == RefocusMode::Proposed {
            settings.cache_size
        } else {
            0
        };
        // Only the cache's k-means needs every pixel's normalised depth.
        let normalized = if size > 0 {
            normalized_depths(&slopes, range)
        } else {
            Vec::new()
        };
        let cache = FocalCache::build(&lf, range, &normalized, size, settings.tolerance, progress)?;
        let display = RgbImage::new(lf.width(), lf.height());
        Ok(Self {
            lf,
            settings,
            slopes,
            range,
            cache,
            display,
            background: Background::None,
            last_rects: Vec::new(),
            centre: None,
        })
    }

    /// The light field.
    pub fn light_field(&self) -> &LightField {
        &self.lf
    }
    /// The settings.
    pub fn settings(&self) -> &EngineSettings {
        &self.settings
    }
    /// The focal cache.
    pub fn cache(&self) -> &FocalCache {
        &self.cache
    }
    /// The depth map's slope range (normalised depth 0 and 1).
    pub fn slope_range(&self) -> SlopeRange {
        self.range
    }
    /// Changes eps (no re-rendering needed).
    pub fn set_tolerance(&mut self, eps: f64) {
        self.settings.tolerance = eps;
        self.cache.set_tolerance(eps);
    }

    /// Continuous pixel coordinates of a gaze target.
    pub fn gaze_pixel(&self, target: GazeTarget, head: DQuat) -> Result<DVec2> {
        let dir = match target {
            GazeTarget::Pixel(p) => return Ok(p),
            GazeTarget::Head(d) => head * d,
            GazeTarget::World(d) => d,
        };
        let (w, h) = (self.lf.width(), self.lf.height());
        match *self.lf.projection() {
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => Equirect {
                width: w,
                height: h,
                hor_range_deg,
                ver_range_deg,
            }
            .direction_to_pixel(dir)
            .ok_or_else(|| LfError::Invalid(format!("gaze {dir} is outside the panorama"))),
            Projection::Perspective {
                focal_px,
                principal_px,
            } => {
                if dir.z >= 0.0 {
                    return Err(LfError::Invalid(format!(
                        "gaze {dir} looks away from the image"
                    )));
                }
                Ok(DVec2::new(
                    principal_px[0] + focal_px[0] * dir.x / -dir.z,
                    principal_px[1] - focal_px[1] * dir.y / -dir.z,
                ))
            }
            Projection::Planar => Err(LfError::Invalid(
                "a planar light field without intrinsics takes the gaze as a pixel".into(),
            )),
        }
    }

    /// Normalised depth at a pixel: the median of the valid depths around it.
    pub fn normalized_depth_at(&self, x: usize, y: usize) -> Option<f64> {
        let s = robust_value(
            &self.slopes,
            self.lf.width(),
            self.lf.height(),
            x,
            y,
            self.settings.depth_radius,
            horizontal_edge(&self.lf),
        )?;
        Some(self.range.normalize(s))
    }

    /// The viewport rectangles for a head orientation (the whole image for planar fields).
    pub fn viewport(&self, head: DQuat) -> Vec<PixelRect> {
        match *self.lf.projection() {
            Projection::Equirect {
                hor_range_deg,
                ver_range_deg,
            } => viewport_rects(
                &Equirect {
                    width: self.lf.width(),
                    height: self.lf.height(),
                    hor_range_deg,
                    ver_range_deg,
                },
                head,
                self.settings.fov,
            ),
            _ => vec![PixelRect::full(self.lf.width(), self.lf.height())],
        }
    }

    /// Serves one request.
    pub fn request(&mut self, req: &RefocusRequest) -> Result<Refocused<'_>> {
        let start = Instant::now();
        let p = self.gaze_pixel(req.target, req.head)?;
        let (w, h) = (self.lf.width(), self.lf.height());
        if !((0.0..=w as f64).contains(&p.x) && (0.0..=h as f64).contains(&p.y)) {
            return Err(LfError::Invalid(format!(
                "gaze pixel ({}, {}) is outside the {w}x{h} image",
                p.x, p.y
            )));
        }
        let x = (p.x.floor().max(0.0) as usize).min(w - 1);
        let y = (p.y.floor().max(0.0) as usize).min(h - 1);
        let n = self.normalized_depth_at(x, y).ok_or_else(|| {
            LfError::Invalid(format!("no valid depth around gaze pixel ({x}, {y})"))
        })?;
        self.serve(n, (x, y), req.head, start)
    }

    /// Serves a request for a normalised depth directly (experiments that sample depths).
    pub fn request_depth(&mut self, n: f64, head: DQuat) -> Result<Refocused<'_>> {
        self.serve(n, (0, 0), head, Instant::now())
    }

    fn serve(
        &mut self,
        n: f64,
        pixel: (usize, usize),
        head: DQuat,
        start: Instant,
    ) -> Result<Refocused<'_>> {
        if !n.is_finite() {
            return Err(LfError::Invalid(format!(
                "normalised depth must be finite, got {n}"
            )));
        }
        let mut timings = RefocusTimings::default();
        let slope = self.range.slope(n);
        let grid = self.lf.grid();
        if self.settings.mode == RefocusMode::Proposed
            && let Some(i) = self.cache.lookup(n)
        {
            timings.lookup = start.elapsed();
            timings.total = timings.lookup;
            let s = &self.cache.slices()[i];
            return Ok(Refocused {
                image: &s.image,
                outcome: CacheOutcome::Hit { slice: i },
                pixel,
                normalized_depth: n,
                shown_normalized_depth: s.normalized_depth,
                slope: s.slope,
                distance_m: self.lf.calibration().depth_for_slope(grid, s.slope),
                depth_deviation: (s.normalized_depth - n).abs(),
                viewport: Vec::new(),
                timings,
            });
        }
        timings.lookup = start.elapsed();
        let (outcome, viewport) = if self.settings.mode == RefocusMode::Baseline {
            // Into the display buffer in place: a fresh 3840 x 1920 image costs ~20 ms of page
            // faults alone.
            let full = vec![PixelRect::full(self.lf.width(), self.lf.height())];
            let t = Instant::now();
            refocus_rects(&self.lf, slope, &full, &mut self.display)?;
            timings.render = t.elapsed();
            self.background = Background::None;
            self.last_rects = full.clone();
            (CacheOutcome::Uncached, full)
        } else {
            let rects = self.viewport(head);
            let t = Instant::now();
            self.paste_background(n);
            timings.background = t.elapsed();
            let t = Instant::now();
            refocus_rects(&self.lf, slope, &rects, &mut self.display)?;
            timings.render = t.elapsed();
            self.last_rects = rects.clone();
            let outcome = if self.settings.mode == RefocusMode::Proposed {
                CacheOutcome::Miss
            } else {
                CacheOutcome::Uncached
            };
            (outcome, rects)
        };
        timings.total = start.elapsed();
        Ok(Refocused {
            image: &self.display,
            outcome,
            pixel,
            normalized_depth: n,
            shown_normalized_depth: n,
            slope,
            distance_m: self.lf.calibration().depth_for_slope(grid, slope),
            depth_deviation: 0.0,
            viewport,
            timings,
        })
    }

    /// Makes `display` show the background for a miss at normalised depth `n` everywhere: the
    /// nearest cached slice (or the centre view without a cache). A new background is copied
    /// whole; an unchanged one only restores the pixels of the previous viewport.
    fn paste_background(&mut self, n: f64) {
        let want = match self.cache.nearest(n) {
            Some((i, _)) => Background::Slice(i),
            None => Background::CentreView,
        };
        let src = match want {
            Background::Slice(i) => &self.cache.slices()[i].image,
            _ => self.centre.get_or_insert_with(|| self.lf.centre_view()),
        };
        let row = self.lf.width() * 3;
        if want != self.background {
            self.display
                .data
                .par_chunks_mut(1 << 16)
                .zip(src.data.par_chunks(1 << 16))
                .for_each(|(d, s)| d.copy_from_slice(s));
            self.background = want;
        } else {
            for r in &self.last_rects {
                for y in r.y0..r.y1 {
                    let span = y * row + r.x0 * 3..y * row + r.x1 * 3;
                    self.display.data[span.clone()].copy_from_slice(&src.data[span]);
                }
            }
        }
    }
}
