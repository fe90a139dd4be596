//! The refocus engine: gaze and head pose in, refocused panorama out (thesis Fig. 3.3).

use super::cache::{FocalCache, SlopeRange, slope_map};
use super::fast::refocus_rects;
use super::policy::{
    Background, CacheOutcome, Decision, PolicySettings, centre_background, decide, gaze_depth,
};
use super::reference::edge_rule;
use crate::error::{LfError, RefocusError, Result};
use crate::image::RgbImage;
use crate::lightfield::LightField;
use crate::panorama::{Display, PixelRect};
use glam::{DQuat, DVec2, DVec3};
use rayon::prelude::*;
use std::time::{Duration, Instant};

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
/// let mut engine = RefocusEngine::new(lf, PolicySettings::default())?;
/// let r = engine.request(&RefocusRequest::at_pixel(1920.0, 960.0, glam::DQuat::IDENTITY))?;
/// println!("{:?} at slope {:.3} in {:?}", r.outcome, r.slope, r.timings.total);
/// # Ok(()) }
/// ```
pub struct RefocusEngine {
    lf: LightField,
    settings: PolicySettings,
    slopes: Vec<f32>,
    range: SlopeRange,
    cache: FocalCache,
    display: RgbImage,
    /// What `display` shows outside `last_rects`.
    background: Background,
    /// The rectangles of the last rendered viewport, restored from the background on the next
    /// miss so that no stale viewport survives.
    last_rects: Vec<PixelRect>,
    /// The centre background ([`centre_background`]), made on first use.
    centre: Option<RgbImage>,
}

impl RefocusEngine {
    /// Builds the engine and pre-renders the cache (the light field needs a depth map and a
    /// calibration).
    pub fn new(lf: LightField, settings: PolicySettings) -> Result<Self> {
        Self::with_progress(lf, settings, &mut |_, _| {})
    }

    /// Like [`Self::new`], reporting `(slices done, slices)` while pre-rendering.
    pub fn with_progress(
        lf: LightField,
        settings: PolicySettings,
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
        let cache = FocalCache::build(&lf, &slopes, range, settings.slices_to_render(), progress)?;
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
    pub fn settings(&self) -> &PolicySettings {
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
    }

    /// Continuous pixel coordinates of a gaze target.
    pub fn gaze_pixel(&self, target: GazeTarget, head: DQuat) -> Result<DVec2> {
        let dir = match target {
            GazeTarget::Pixel(p) => return Ok(p),
            GazeTarget::Head(d) => head * d,
            GazeTarget::World(d) => d,
        };
        Display::of(&self.lf)
            .direction_to_pixel(dir)
            .ok_or_else(|| {
                RefocusError::GazeOutside {
                    x: dir.x,
                    y: dir.y,
                    z: dir.z,
                }
                .into()
            })
    }

    /// Normalised depth under continuous pixel `p` ([`gaze_depth`] with this engine's radius).
    pub fn normalized_depth_at(&self, p: DVec2) -> Option<f64> {
        gaze_depth(
            &self.slopes,
            (self.lf.width(), self.lf.height()),
            self.range,
            p,
            self.settings.depth_radius,
            edge_rule(self.lf.projection()),
        )
    }

    /// The viewport rectangles for a head orientation ([`Display::viewport_rects`]: the whole
    /// image for pinhole displays).
    pub fn viewport(&self, head: DQuat) -> Vec<PixelRect> {
        Display::of(&self.lf).viewport_rects(head, self.settings.fov)
    }

    /// Serves one request.
    pub fn request(&mut self, req: &RefocusRequest) -> Result<Refocused<'_>> {
        let start = Instant::now();
        let p = self.gaze_pixel(req.target, req.head)?;
        let (w, h) = (self.lf.width(), self.lf.height());
        if !((0.0..=w as f64).contains(&p.x) && (0.0..=h as f64).contains(&p.y)) {
            return Err(RefocusError::PixelOutside {
                x: p.x,
                y: p.y,
                width: w,
                height: h,
            }
            .into());
        }
        let x = (p.x.floor().max(0.0) as usize).min(w - 1);
        let y = (p.y.floor().max(0.0) as usize).min(h - 1);
        let n = self
            .normalized_depth_at(p)
            .ok_or(RefocusError::NoDepth { x, y })?;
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
            return Err(RefocusError::NonFiniteDepth(n).into());
        }
        let mut timings = RefocusTimings::default();
        let grid = self.lf.grid();
        let decision = decide(
            &self.settings,
            Some(n),
            self.range.slope(n),
            self.cache.states(),
        );
        timings.lookup = start.elapsed();
        let outcome = decision.outcome(self.settings.mode);
        let (slope, background, viewport) = match decision {
            Decision::Hit { slice, .. } => {
                timings.total = timings.lookup;
                let s = &self.cache.states()[slice];
                return Ok(Refocused {
                    image: &self.cache.images()[slice],
                    outcome,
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
            Decision::Render {
                slope,
                background,
                viewport,
                ..
            } => (slope, background, viewport),
        };
        let rects = if viewport {
            self.viewport(head)
        } else {
            vec![PixelRect::full(self.lf.width(), self.lf.height())]
        };
        let t = Instant::now();
        self.paste_background(background)?;
        timings.background = t.elapsed();
        // Into the display buffer in place: a fresh 3840 x 1920 image costs ~20 ms of page
        // faults alone.
        let t = Instant::now();
        refocus_rects(&self.lf, slope, &rects, &mut self.display)?;
        timings.render = t.elapsed();
        self.last_rects = rects.clone();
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
            viewport: rects,
            timings,
        })
    }

    /// Makes `display` show `want` outside the rectangles about to be rendered. A new
    /// background is copied whole; an unchanged one only restores the pixels of the previous
    /// viewport. [`Background::None`] (the whole image is rendered) copies nothing.
    fn paste_background(&mut self, want: Background) -> Result<()> {
        let src = match want {
            Background::None => {
                self.background = Background::None;
                return Ok(());
            }
            Background::Slice(i) => &self.cache.images()[i],
            Background::Centre => match &mut self.centre {
                Some(c) => &*c,
                slot @ None => &*slot.insert(centre_background(&self.lf)?),
            },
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
        Ok(())
    }
}
