//! Filters between the raw gaze depth and the focus shown: a saccade filter and smooth
//! accommodation. Both are optional refinements of the thesis's system (which refocuses on every
//! gaze sample); they are off by default.
//!
//! - **Saccade filter** (velocity threshold, the I-VT classifier of Salvucci and Goldberg, 2000):
//!   while the gaze direction moves faster than `threshold_deg_s` the eye is in a saccade and
//!   sees little, so the focus holds; a new depth is taken once the gaze has stayed below the
//!   threshold for `min_fixation_s` (a fixation). This avoids refocusing on every object a
//!   saccade sweeps over. Typical thresholds are 30 to 100 degrees per second.
//! - **Smooth accommodation**: the shown normalised depth approaches the target as a first-order
//!   system, `n += (target - n) (1 - exp(-dt / tau))`, like the eye's own accommodation (time
//!   constants of a few hundred milliseconds); `tau = 0` jumps at once.

use glam::DVec3;

/// Settings of a [`FocusFilter`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct FocusFilterSettings {
    /// Saccade threshold in degrees per second (`None`: no saccade filter).
    pub saccade_threshold_deg_s: Option<f64>,
    /// Time below the threshold that makes a fixation, in seconds.
    pub min_fixation_s: f64,
    /// Accommodation time constant tau in seconds (0: no smoothing).
    pub accommodation_s: f64,
}

impl Default for FocusFilterSettings {
    /// Both filters off (the thesis's behaviour); `min_fixation_s` 0.05 s for when the saccade
    /// filter is switched on.
    fn default() -> Self {
        Self {
            saccade_threshold_deg_s: None,
            min_fixation_s: 0.05,
            accommodation_s: 0.0,
        }
    }
}

/// The state of the filters.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FocusFilter {
    last: Option<(f64, DVec3)>,
    below_since: Option<f64>,
    fixated_depth: Option<f64>,
    shown: Option<f64>,
}

impl FocusFilter {
    /// Feeds one gaze sample (time in seconds, unit gaze direction, normalised depth under the
    /// gaze) and returns the normalised depth to show.
    pub fn update(
        &mut self,
        settings: &FocusFilterSettings,
        t: f64,
        direction: DVec3,
        depth: f64,
    ) -> f64 {
        let target = match settings.saccade_threshold_deg_s {
            None => depth,
            Some(threshold) => {
                let speed = match self.last {
                    Some((t0, d0)) if t > t0 => d0.angle_between(direction).to_degrees() / (t - t0),
                    _ => 0.0,
                };
                if speed > threshold {
                    self.below_since = None;
                } else if self.below_since.is_none() {
                    self.below_since = Some(t);
                }
                let fixated = self
                    .below_since
                    .is_some_and(|since| t - since >= settings.min_fixation_s);
                if fixated || self.fixated_depth.is_none() {
                    self.fixated_depth = Some(depth);
                }
                self.fixated_depth.unwrap_or(depth)
            }
        };
        let dt = self.last.map_or(0.0, |(t0, _)| (t - t0).max(0.0));
        self.last = Some((t, direction));
        let shown = match self.shown {
            Some(n) if settings.accommodation_s > 0.0 => {
                n + (target - n) * (1.0 - (-dt / settings.accommodation_s).exp())
            }
            _ => target,
        };
        self.shown = Some(shown);
        shown
    }

    /// Forgets the history (a new panorama, a jump in time).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(deg: f64) -> DVec3 {
        let a = deg.to_radians();
        DVec3::new(a.sin(), 0.0, -a.cos())
    }

    #[test]
    fn off_by_default_passes_the_depth_through() {
        let mut f = FocusFilter::default();
        let s = FocusFilterSettings::default();
        for (i, n) in [0.2, 0.9, 0.4].into_iter().enumerate() {
            assert_eq!(f.update(&s, i as f64 * 0.01, dir(i as f64 * 30.0), n), n);
        }
    }

    #[test]
    fn saccades_hold_the_focus_until_a_fixation() {
        let s = FocusFilterSettings {
            saccade_threshold_deg_s: Some(100.0),
            min_fixation_s: 0.05,
            accommodation_s: 0.0,
        };
        let mut f = FocusFilter::default();
        let dt = 0.01;
        // Fixating at 0 degrees on depth 0.3.
        for i in 0..10 {
            assert_eq!(f.update(&s, i as f64 * dt, dir(0.0), 0.3), 0.3);
        }
        // A 300 deg/s saccade sweeping over other depths: the focus holds.
        for i in 10..20 {
            let a = (i - 9) as f64 * 3.0;
            assert_eq!(f.update(&s, i as f64 * dt, dir(a), 0.8), 0.3, "frame {i}");
        }
        // Landing at 30 degrees on depth 0.6: held for less than 50 ms, then taken.
        let mut t = 20.0 * dt;
        let mut shown = Vec::new();
        for _ in 0..8 {
            shown.push(f.update(&s, t, dir(30.0), 0.6));
            t += dt;
        }
        assert_eq!(shown[0], 0.3);
        assert_eq!(shown[4], 0.3);
        assert_eq!(*shown.last().unwrap(), 0.6);
    }

    #[test]
    fn accommodation_is_a_first_order_approach() {
        let s = FocusFilterSettings {
            accommodation_s: 0.2,
            ..FocusFilterSettings::default()
        };
        let mut f = FocusFilter::default();
        assert_eq!(f.update(&s, 0.0, dir(0.0), 0.0), 0.0);
        // A step to 1: after one time constant the focus has covered 1 - 1/e of the way.
        let mut n = 0.0;
        for i in 1..=20 {
            n = f.update(&s, i as f64 * 0.01, dir(0.0), 1.0);
        }
        assert!((n - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{n}");
        f.reset();
        assert_eq!(f.update(&s, 5.0, dir(0.0), 0.7), 0.7);
    }
}
