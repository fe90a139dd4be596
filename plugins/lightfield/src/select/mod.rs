//! View selection for 3DoF+ (thesis 4.2.2 and 4.3): which `k` reference views cover the most of
//! a target view.
//!
//! Each reference view's coverage of the target is a [`Mask`] (one bit per target pixel, from
//! 3D warping, [`PointCloud`], plus [`Mask::hole_filter`], thesis Alg. 1: [`coverage_mask`]). Choosing `k` masks with the largest
//! union is the maximum coverage problem (Eq. 4.2), NP-hard; the algorithms here:
//!
//! - [`greedy`]: thesis Alg. 2, at each stage the view that adds the most uncovered pixels, with
//!   word-level unions and popcounts; it reaches at least `1 - 1/e` of the optimum.
//! - [`greedy_coherent`]: Alg. 2 with the thesis's temporal coherence: the previous frame's set
//!   is kept when it covers more, or less by at most a threshold (default 0.001 %).
//! - [`optimal`]: brute force over all `C(n, k)` sets (the thesis's "optimal").
//! - [`pixel_importance`]: thesis 4.3.1, views picked from the least-covered pixels up.
//! - [`geometry_baseline`]: the thesis's baseline after Dziembowski et al., views chosen from the
//!   camera poses alone.
//! - [`all_views`]: every view (the thesis's ground-truth synthesis input).
//! - [`offline`]: sets precomputed on a viewpoint grid (thesis 4.3.2, Table 4.4), sharded.
//!
//! [`Selector`] holds a dataset's source views and point clouds and runs any [`Algorithm`] for a
//! target pose: the one entry point of the CLI, the experiments and the Bevy plugins.
//!
//! Every algorithm returns a [`Selection`]: the views in the order chosen, the pixels their
//! union covers, the fraction of the target that is, and the time it took.

mod geometry;
mod mask;
pub mod offline;
mod selector;
mod warp;

pub use geometry::{GeometryWeights, geometry_baseline};
pub use mask::{HoleFilter, Mask};
pub use selector::{Algorithm, DEFAULT_VIEWS, MASK_RATIOS, RECOMMENDED_RATIO, Selector};
pub(crate) use warp::RowProjection;
pub use warp::{PointCloud, coverage_mask, coverage_masks, pole_footprints};

use rayon::prelude::*;
use std::time::{Duration, Instant};

/// A set of selected reference views.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    /// Indices into the masks, in the order chosen.
    pub views: Vec<usize>,
    /// Target pixels covered by the union of their masks.
    pub covered: usize,
    /// `covered` as a fraction of the target's pixels (`0..=1`).
    pub coverage: f64,
    /// Time the selection took (masks given).
    pub time: Duration,
    /// For [`greedy_coherent`]: whether the previous frame's set was kept.
    pub kept_previous: bool,
}

impl Selection {
    /// The selection of `views`, its coverage measured on `masks`, timed from `start`.
    pub fn measure(masks: &[Mask], views: Vec<usize>, start: Instant) -> Self {
        let covered = union_count(masks, &views);
        let total = masks.first().map_or(0, Mask::len);
        Self {
            views,
            covered,
            coverage: covered as f64 / total.max(1) as f64,
            time: start.elapsed(),
            kept_previous: false,
        }
    }
}

/// Pixels covered by the union of the masks in `set`.
pub fn union_count(masks: &[Mask], set: &[usize]) -> usize {
    match set {
        [] => 0,
        [a] => masks[*a].count(),
        [a, rest @ ..] => {
            let mut u = masks[*a].clone();
            rest.iter().for_each(|&v| u.union_with(&masks[v]));
            u.count()
        }
    }
}

/// Thesis Alg. 2: `k` stages, each adding the view whose union with the canvas covers the most
/// pixels (ties to the lower index; a view is chosen at most once). Stops early when every view
/// is chosen.
///
/// Evaluated lazily (Minoux's accelerated greedy): a view's gain over the canvas only shrinks
/// as the canvas grows, so its last computed gain bounds its gain now. Each stage recomputes
/// gains in order of those bounds and stops as soon as the best bound is a gain computed at
/// this stage; the first stage's gains are the masks' counts. The result is Alg. 2's exactly
/// (tested against the plain loop); most views are evaluated once or twice instead of `k`
/// times.
pub fn greedy(masks: &[Mask], k: usize) -> Selection {
    let start = Instant::now();
    let Some(first) = masks.first() else {
        return Selection::measure(masks, Vec::new(), start);
    };
    let mut canvas = Mask::new(first.width(), first.height());
    let mut chosen = Vec::with_capacity(k.min(masks.len()));
    // Per view: the gain bound and the stage it was computed at (None once chosen).
    let mut bound: Vec<Option<(usize, usize)>> =
        masks.iter().map(|m| Some((m.count(), 0))).collect();
    for stage in 0..k.min(masks.len()) {
        loop {
            // The largest bound, ties to the lower index.
            let best = bound
                .iter()
                .enumerate()
                .filter_map(|(v, b)| b.map(|(g, at)| (g, at, v)))
                .max_by(|a, b| a.0.cmp(&b.0).then(b.2.cmp(&a.2)));
            let Some((_, at, v)) = best else { break };
            if at == stage {
                canvas.union_with(&masks[v]);
                chosen.push(v);
                bound[v] = None;
                break;
            }
            bound[v] = Some((canvas.gain(&masks[v]), stage));
        }
    }
    Selection::measure(masks, chosen, start)
}

/// Thesis default coherence threshold: 0.001 % of the target's pixels.
pub const DEFAULT_COHERENCE_PERCENT: f64 = 0.001;

/// [`greedy`] with temporal coherence (thesis 4.2.2): the previous frame's set, evaluated on this
/// frame's masks, is kept when it covers more than the greedy set, or less by at most
/// `threshold_percent` percent of the target's pixels. A previous set of another size than `k`
/// (the user changed `k`) is not a candidate.
pub fn greedy_coherent(
    masks: &[Mask],
    k: usize,
    previous: Option<&[usize]>,
    threshold_percent: f64,
) -> Selection {
    let start = Instant::now();
    let fresh = greedy(masks, k);
    let Some(prev) =
        previous.filter(|p| p.len() == k.min(masks.len()) && p.iter().all(|&v| v < masks.len()))
    else {
        return Selection {
            time: start.elapsed(),
            ..fresh
        };
    };
    let total = masks[0].len().max(1) as f64;
    let prev_covered = union_count(masks, prev);
    let deficit_percent = (fresh.covered as f64 - prev_covered as f64) / total * 100.0;
    if deficit_percent <= threshold_percent {
        Selection {
            views: prev.to_vec(),
            covered: prev_covered,
            coverage: prev_covered as f64 / total,
            time: start.elapsed(),
            kept_previous: true,
        }
    } else {
        Selection {
            time: start.elapsed(),
            ..fresh
        }
    }
}

/// The best `k`-set by brute force over all `C(n, k)` combinations (parallel over the first
/// view; ties to the lexicographically smallest set). Unions are built incrementally along the
/// search, so each set costs one union-count pass.
pub fn optimal(masks: &[Mask], k: usize) -> Selection {
    let start = Instant::now();
    let n = masks.len();
    let k = k.min(n);
    if k == 0 {
        return Selection::measure(masks, Vec::new(), start);
    }
    fn search(
        masks: &[Mask],
        k: usize,
        set: &mut Vec<usize>,
        partial: &mut Vec<Mask>,
        best: &mut (usize, Vec<usize>),
    ) {
        let last = *set.last().expect("non-empty");
        let depth = set.len();
        if depth == k {
            let c = partial[depth - 1].count();
            if c > best.0 || (c == best.0 && *set < best.1) {
                *best = (c, set.clone());
            }
            return;
        }
        for v in last + 1..=masks.len() - (k - depth) {
            if depth + 1 == k {
                let c = partial[depth - 1].union_count(&masks[v]);
                set.push(v);
                if c > best.0 || (c == best.0 && *set < best.1) {
                    *best = (c, set.clone());
                }
                set.pop();
            } else {
                let mut next = partial[depth - 1].clone();
                next.union_with(&masks[v]);
                partial.truncate(depth);
                partial.push(next);
                set.push(v);
                search(masks, k, set, partial, best);
                set.pop();
            }
        }
    }
    let best = (0..=n - k)
        .into_par_iter()
        .map(|v0| {
            let mut best = (0usize, Vec::new());
            let mut set = vec![v0];
            let mut partial = vec![masks[v0].clone()];
            search(masks, k, &mut set, &mut partial, &mut best);
            best
        })
        .reduce(
            || (0, Vec::new()),
            |a, b| {
                if b.0 > a.0 || (b.0 == a.0 && !b.1.is_empty() && (a.1.is_empty() || b.1 < a.1)) {
                    b
                } else {
                    a
                }
            },
        );
    Selection::measure(masks, best.1, start)
}

/// Thesis 4.3.1, pixel-importance selection. A pixel's importance is the number of views that
/// cover it (fewer is more important; pixels no view covers are ignored). Each stage takes the
/// most important pixel not yet covered by the chosen views, with the thesis's tie rules: among
/// equally important pixels the one farthest from the previous stage's pixel (the first stage
/// takes the first in row-major order), and among the views covering it the one with the largest
/// coverage (then the lower index). Stops after `k` views or when every coverable pixel is
/// covered.
pub fn pixel_importance(masks: &[Mask], k: usize) -> Selection {
    let start = Instant::now();
    let Some(first) = masks.first() else {
        return Selection::measure(masks, Vec::new(), start);
    };
    let (w, h) = (first.width(), first.height());
    let mut importance = vec![0u16; w * h];
    for m in masks {
        for y in 0..h {
            for x in 0..w {
                importance[y * w + x] += m.get(x, y) as u16;
            }
        }
    }
    let areas: Vec<usize> = masks.iter().map(Mask::count).collect();
    let mut covered = Mask::new(w, h);
    let mut chosen: Vec<usize> = Vec::new();
    let mut previous: Option<(usize, usize)> = None;
    while chosen.len() < k.min(masks.len()) {
        // The most important uncovered pixel, ties by distance to the previous pixel.
        let mut pick: Option<(u16, f64, usize, usize)> = None;
        for y in 0..h {
            for x in 0..w {
                let imp = importance[y * w + x];
                if imp == 0 || covered.get(x, y) {
                    continue;
                }
                let dist = previous.map_or(0.0, |(px, py)| {
                    let (dx, dy) = (x as f64 - px as f64, y as f64 - py as f64);
                    dx * dx + dy * dy
                });
                let better = match pick {
                    None => true,
                    Some((bi, bd, _, _)) => imp < bi || (imp == bi && dist > bd),
                };
                if better {
                    pick = Some((imp, dist, x, y));
                }
            }
        }
        let Some((_, _, x, y)) = pick else { break };
        let view = (0..masks.len())
            .filter(|&v| !chosen.contains(&v) && masks[v].get(x, y))
            .max_by(|&a, &b| areas[a].cmp(&areas[b]).then(b.cmp(&a)));
        let Some(view) = view else { break };
        covered.union_with(&masks[view]);
        chosen.push(view);
        previous = Some((x, y));
    }
    Selection::measure(masks, chosen, start)
}

/// Every view.
pub fn all_views(masks: &[Mask]) -> Selection {
    let start = Instant::now();
    Selection::measure(masks, (0..masks.len()).collect(), start)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random masks made of rectangles, like views covering parts of a target.
    fn instance(seed: u64, n: usize) -> Vec<Mask> {
        let mut s = seed | 1;
        let mut r = move |m: usize| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % m as u64) as usize
        };
        (0..n)
            .map(|_| {
                let rects: Vec<(usize, usize, usize, usize)> = (0..3)
                    .map(|_| {
                        let (x, y) = (r(60), r(40));
                        (x, y, x + 5 + r(30), y + 5 + r(20))
                    })
                    .collect();
                Mask::from_fn(80, 50, |x, y| {
                    rects
                        .iter()
                        .any(|&(x0, y0, x1, y1)| x >= x0 && x < x1 && y >= y0 && y < y1)
                })
            })
            .collect()
    }

    fn brute(masks: &[Mask], k: usize) -> usize {
        let n = masks.len();
        let mut best = 0;
        for bits in 0u32..1 << n {
            if bits.count_ones() as usize == k.min(n) {
                let set: Vec<usize> = (0..n).filter(|i| bits >> i & 1 == 1).collect();
                best = best.max(union_count(masks, &set));
            }
        }
        best
    }

    #[test]
    fn a_k_beyond_the_views_selects_every_view_without_allocating_for_k() {
        let masks = instance(7, 6);
        let all = all_views(&masks);
        for s in [
            greedy(&masks, usize::MAX),
            greedy_coherent(&masks, usize::MAX, None, DEFAULT_COHERENCE_PERCENT),
            optimal(&masks, usize::MAX),
            pixel_importance(&masks, usize::MAX),
        ] {
            assert!(s.views.len() <= masks.len(), "{:?}", s.views);
            assert!(s.covered <= all.covered);
        }
        assert_eq!(greedy(&masks, usize::MAX).covered, all.covered);
    }

    #[test]
    fn optimal_is_the_brute_force_optimum_and_bounds_the_rest() {
        for seed in 1..25 {
            let masks = instance(seed, 9);
            for k in 1..=4 {
                let opt = optimal(&masks, k);
                assert_eq!(opt.views.len(), k);
                assert_eq!(opt.covered, brute(&masks, k), "seed {seed} k {k}");
                assert_eq!(opt.covered, union_count(&masks, &opt.views));
                let g = greedy(&masks, k);
                let p = pixel_importance(&masks, k);
                assert!(g.covered <= opt.covered && p.covered <= opt.covered);
                // The greedy guarantee.
                assert!(g.covered as f64 >= (1.0 - 1.0 / std::f64::consts::E) * opt.covered as f64);
                assert!(p.views.len() <= k);
            }
        }
    }

    /// Alg. 2 as written: every remaining view evaluated at every stage.
    fn plain_greedy(masks: &[Mask], k: usize) -> Vec<usize> {
        let mut canvas = Mask::new(masks[0].width(), masks[0].height());
        let mut chosen = Vec::new();
        for _ in 0..k.min(masks.len()) {
            let (_, v) = (0..masks.len())
                .filter(|v| !chosen.contains(v))
                .map(|v| (canvas.union_count(&masks[v]), v))
                .max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)))
                .unwrap();
            canvas.union_with(&masks[v]);
            chosen.push(v);
        }
        chosen
    }

    #[test]
    fn lazy_greedy_equals_the_plain_loop() {
        for seed in 1..60 {
            let masks = instance(seed, 12);
            for k in 1..=12 {
                assert_eq!(
                    greedy(&masks, k).views,
                    plain_greedy(&masks, k),
                    "seed {seed} k {k}"
                );
            }
        }
        // Ties everywhere: equal and nested masks.
        let masks: Vec<Mask> = (0..6)
            .map(|i| Mask::from_fn(20, 2, |x, _| x / 5 == i % 4 || (i >= 4 && x < 5)))
            .collect();
        for k in 1..=6 {
            assert_eq!(
                greedy(&masks, k).views,
                plain_greedy(&masks, k),
                "ties k {k}"
            );
        }
    }

    #[test]
    fn greedy_follows_alg_2() {
        // Fig. 4.4-like: view 0 is largest, view 1 adds the most to it, view 2 is inside view 0.
        let masks = vec![
            Mask::from_fn(10, 1, |x, _| x < 6),
            Mask::from_fn(10, 1, |x, _| x >= 5),
            Mask::from_fn(10, 1, |x, _| x < 3),
        ];
        let g = greedy(&masks, 2);
        assert_eq!(g.views, vec![0, 1]);
        assert_eq!(g.covered, 10);
        assert!((g.coverage - 1.0).abs() < 1e-12);
        // k beyond the number of views: each view once.
        assert_eq!(greedy(&masks, 5).views.len(), 3);
        assert_eq!(all_views(&masks).covered, 10);
    }

    #[test]
    fn coherence_keeps_the_set_across_identical_frames_and_drops_a_worse_one() {
        let masks = instance(5, 8);
        let first = greedy_coherent(&masks, 3, None, DEFAULT_COHERENCE_PERCENT);
        assert!(!first.kept_previous);
        // Same frame, a previous set as good as greedy (its own permutation): kept.
        let mut prev = first.views.clone();
        prev.reverse();
        let again = greedy_coherent(&masks, 3, Some(&prev), DEFAULT_COHERENCE_PERCENT);
        assert!(again.kept_previous);
        assert_eq!(again.views, prev);
        // A clearly worse previous set is replaced.
        let mut by_count: Vec<(usize, usize)> = (0..8).map(|v| (masks[v].count(), v)).collect();
        by_count.sort();
        let bad: Vec<usize> = by_count[..3].iter().map(|&(_, v)| v).collect();
        let r = greedy_coherent(&masks, 3, Some(&bad), DEFAULT_COHERENCE_PERCENT);
        assert!(!r.kept_previous);
        assert_eq!(r.views, first.views);
        // Worse but within the threshold: kept.
        let generous = greedy_coherent(&masks, 3, Some(&bad), 100.0);
        assert!(generous.kept_previous);
        // A set of another size (k changed) is never kept.
        let other_k = greedy_coherent(&masks, 2, Some(&first.views), 100.0);
        assert!(!other_k.kept_previous && other_k.views.len() == 2);
    }

    #[test]
    fn pixel_importance_follows_its_tie_rules() {
        // Pixel 0 is covered only by view 2 (most important); then pixel 9 only by view 1.
        let masks = vec![
            Mask::from_fn(10, 1, |x, _| (1..9).contains(&x)),
            Mask::from_fn(10, 1, |x, _| x >= 7),
            Mask::from_fn(10, 1, |x, _| x <= 2),
        ];
        let p = pixel_importance(&masks, 3);
        assert_eq!(p.views, vec![2, 1, 0]);
        assert_eq!(p.covered, 10);
        // With two equally important pixels the farther one from the previous wins, and the
        // larger view covering it.
        let masks = vec![
            Mask::from_fn(10, 1, |x, _| x == 0),
            Mask::from_fn(10, 1, |x, _| x == 9 || x == 1),
            Mask::from_fn(10, 1, |x, _| x >= 8),
        ];
        let p = pixel_importance(&masks, 2);
        assert_eq!(p.views[0], 0);
        assert_eq!(p.views[1], 2);
    }
}
