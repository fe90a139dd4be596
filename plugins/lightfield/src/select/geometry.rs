//! The geometry baseline of the thesis's evaluation, after Dziembowski et al. (thesis ref. [37]):
//! views chosen from the camera poses alone, with no knowledge of the scene.

use super::{Mask, Selection};
use crate::mpeg::Camera;
use std::time::Instant;

/// How orientation is weighed against position in [`geometry_baseline`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "reflect", derive(bevy_reflect::Reflect))]
pub struct GeometryWeights {
    /// Metres of camera distance that one radian between optical axes is worth. The default
    /// 0.25 m/rad makes a 45-degree turn weigh like 20 cm of offset, the scale of a 3DoF+ rig
    /// (the Museum rig's radius is 0.3 m).
    pub metres_per_radian: f64,
}

impl GeometryWeights {
    /// 0.25 m per radian.
    pub const DEFAULT: Self = Self {
        metres_per_radian: 0.25,
    };
}

impl Default for GeometryWeights {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The `k` source views most similar in pose to the target: the smallest
/// `cost = |P_source - P_target| + w * angle(forward_source, forward_target)` (metres; the angle
/// between the optical axes in radians; ties to the lower index). The selection's coverage is
/// measured on `masks` (one per source, in the same order) so that it compares with the
/// scene-aware algorithms; the choice itself never looks at them.
pub fn geometry_baseline(
    sources: &[&Camera],
    target: &Camera,
    k: usize,
    weights: GeometryWeights,
    masks: &[Mask],
) -> Selection {
    let start = Instant::now();
    let f_t = target.forward().normalize();
    let mut cost: Vec<(f64, usize)> = sources
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let angle = s.forward().normalize().dot(f_t).clamp(-1.0, 1.0).acos();
            (
                (s.position - target.position).length() + weights.metres_per_radian * angle,
                i,
            )
        })
        .collect();
    cost.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let views: Vec<usize> = cost.iter().take(k).map(|&(_, i)| i).collect();
    if masks.len() == sources.len() {
        Selection::measure(masks, views, start)
    } else {
        Selection::measure(&[], views, start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mpeg::Projection;
    use glam::DVec3;

    fn cam(name: &str, position: DVec3, yaw: f64) -> Camera {
        Camera::new(
            name,
            position,
            [yaw, 0.0, 0.0],
            [64, 64],
            Projection::Equirect {
                hor_range_deg: [-90.0, 90.0],
                ver_range_deg: [-90.0, 90.0],
            },
            [0.5, 25.0],
        )
    }

    #[test]
    fn nearest_and_best_aligned_views_win() {
        let sources = [
            cam("v0", DVec3::new(0.0, 0.3, 0.0), 0.0),
            cam("v1", DVec3::new(0.0, 0.05, 0.0), 170.0),
            cam("v2", DVec3::new(0.0, 0.1, 0.0), 10.0),
            cam("v3", DVec3::new(0.0, -0.1, 0.0), 0.0),
        ];
        let refs: Vec<&Camera> = sources.iter().collect();
        let target = cam("t", DVec3::ZERO, 0.0);
        let masks: Vec<Mask> = (0..4)
            .map(|i| Mask::from_fn(8, 1, |x, _| x / 2 == i))
            .collect();
        let s = geometry_baseline(&refs, &target, 2, GeometryWeights::default(), &masks);
        // v1 is nearest but faces backwards (cost 0.05 + 0.25 * 2.97); v3 and v2 win.
        assert_eq!(s.views, vec![3, 2]);
        assert_eq!(s.covered, 4);
        // With orientation ignored, the nearest views win.
        let s = geometry_baseline(
            &refs,
            &target,
            2,
            GeometryWeights {
                metres_per_radian: 0.0,
            },
            &masks,
        );
        assert_eq!(s.views, vec![1, 2]);
    }
}
