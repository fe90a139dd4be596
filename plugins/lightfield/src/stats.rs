//! The statistics and the random numbers of every experiment, benchmark and test: one mean,
//! one median, one quantile, one summary, one way to time a run, and one seeded generator.
//!
//! Empty inputs give `NaN` (a figure that was not measured), never a panic.

use rand::SeedableRng;
use std::time::Instant;

/// The seeded generator of the suite: PCG (`rand_pcg::Pcg64Mcg`), whose stream is the same on
/// every platform and every `rand` version, so a seed names one experiment for good.
pub type SeededRng = rand_pcg::Pcg64Mcg;

/// The generator for `seed`. Draw from it with [`rand::RngExt`] (`random::<f64>()` is uniform
/// in `[0, 1)`, `random_range(a..b)`).
pub fn seeded_rng(seed: u64) -> SeededRng {
    SeededRng::seed_from_u64(seed)
}

/// The arithmetic mean (`NaN` when there are no values).
pub fn mean(values: impl IntoIterator<Item = f64>) -> f64 {
    let (sum, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// The mean of the finite values only (a PSNR of two equal images is infinite).
pub fn finite_mean(values: impl IntoIterator<Item = f64>) -> f64 {
    mean(values.into_iter().filter(|x| x.is_finite()))
}

/// The median: the middle value, or the mean of the two middle values of an even count (`NaN`
/// when there are none). `NaN` values sort last.
pub fn median(values: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = values.into_iter().collect();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// The `p`-quantile (`p` in `0..=1`) of the finite values by nearest rank: the smallest value
/// with at least a fraction `p` of the values at or below it (`NaN` when there are none).
pub fn quantile(values: impl IntoIterator<Item = f64>, p: f64) -> f64 {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[i]
}

/// The least value (`+inf` when there are none).
pub fn min(values: impl IntoIterator<Item = f64>) -> f64 {
    values.into_iter().fold(f64::INFINITY, f64::min)
}

/// The greatest value (`-inf` when there are none).
pub fn max(values: impl IntoIterator<Item = f64>) -> f64 {
    values.into_iter().fold(f64::NEG_INFINITY, f64::max)
}

/// Mean, sample standard deviation and the half-width of a 95 % confidence interval of the
/// mean (normal approximation, `1.96 sd / sqrt(n)`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// The mean (`NaN` for no values).
    pub mean: f64,
    /// The sample standard deviation (`0` for fewer than two values).
    pub sd: f64,
    /// The 95 % confidence half-width of the mean.
    pub ci95: f64,
    /// The number of values.
    pub n: usize,
}

impl Summary {
    /// The summary of `values`.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let v: Vec<f64> = values.into_iter().collect();
        let n = v.len();
        let mean = mean(v.iter().copied());
        let sd = if n < 2 {
            0.0
        } else {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        };
        Self {
            mean,
            sd,
            ci95: 1.96 * sd / (n.max(1) as f64).sqrt(),
            n,
        }
    }
}

/// The wall time of one call of `f`, in milliseconds, and its result.
pub fn time_ms<T>(f: impl FnOnce() -> T) -> (f64, T) {
    let start = Instant::now();
    let out = f();
    (start.elapsed().as_secs_f64() * 1e3, out)
}

/// The wall times of `runs` calls of `f` (at least one), in milliseconds.
pub fn times_ms(runs: usize, mut f: impl FnMut()) -> Vec<f64> {
    (0..runs.max(1)).map(|_| time_ms(&mut f).0).collect()
}

/// The median wall time of `runs` calls of `f`, in milliseconds.
pub fn median_ms(runs: usize, f: impl FnMut()) -> f64 {
    median(times_ms(runs, f))
}

/// The fastest wall time of `runs` calls of `f`, in milliseconds: for a floor, the least the
/// machine needed is the figure (slower runs lost time to other work on the machine).
pub fn min_ms(runs: usize, f: impl FnMut()) -> f64 {
    min(times_ms(runs, f))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn the_statistics_match_their_definitions() {
        assert!(mean([]).is_nan());
        assert_eq!(mean([1.0, 2.0, 6.0]), 3.0);
        assert_eq!(finite_mean([1.0, f64::INFINITY, 3.0]), 2.0);
        assert!(median([]).is_nan());
        assert_eq!(median([5.0, 1.0, 3.0]), 3.0);
        assert_eq!(median([4.0, 1.0, 3.0, 2.0]), 2.5);
        // Nearest rank: of 1..=10, the 0.9-quantile is 9 and the 0.95-quantile 10.
        let v: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(quantile(v.iter().copied(), 0.9), 9.0);
        assert_eq!(quantile(v.iter().copied(), 0.95), 10.0);
        assert_eq!(quantile(v.iter().copied(), 0.0), 1.0);
        assert!(quantile([f64::NAN], 0.5).is_nan());
        assert_eq!(
            (min(v.iter().copied()), max(v.iter().copied())),
            (1.0, 10.0)
        );
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, sample variance 32/7.
        let s = Summary::of([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(s.mean, 5.0);
        assert!((s.sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
        assert!((s.ci95 - 1.96 * s.sd / 8f64.sqrt()).abs() < 1e-12);
        assert_eq!(Summary::of([3.0]).sd, 0.0);
    }

    #[test]
    fn a_seed_names_one_stream() {
        let draw = |seed| -> Vec<u64> {
            let mut r = seeded_rng(seed);
            (0..4).map(|_| r.random_range(0..1_000_000)).collect()
        };
        assert_eq!(draw(7), draw(7));
        assert_ne!(draw(7), draw(8));
        let mut r = seeded_rng(1);
        let u: Vec<f64> = (0..10_000).map(|_| r.random::<f64>()).collect();
        assert!(u.iter().all(|x| (0.0..1.0).contains(x)));
        assert!((mean(u.iter().copied()) - 0.5).abs() < 0.02);
    }
}
