//! Procedural textures evaluated from surface coordinates in metres.
//!
//! Every texture is a pure function of the hit's surface coordinates `(s, t)` (metres along the
//! surface, see [`super::Shape`] for how each shape defines them), so every view of a light field
//! sees exactly the same colour at the same surface point. Noise is value-noise fBm built on an
//! integer hash: deterministic on every platform and thread count, no random-number crate.

use super::scene::{Rgb, check_colour, check_positive};
use crate::error::{LfError, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A procedural texture. Colours are display-encoded RGB in `0..=1`; lengths are metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Texture {
    /// One colour everywhere.
    Solid {
        /// The colour.
        colour: Rgb,
    },
    /// A checkerboard of `size_m x size_m` squares; the square containing `(0, 0)..(size, size)`
    /// has colour `a`.
    Checker {
        /// Side of a square in metres.
        size_m: f64,
        /// Colour of the even squares.
        a: Rgb,
        /// Colour of the odd squares.
        b: Rgb,
    },
    /// Parallel stripes `width_m` wide, alternating `a` and `b`; `angle_deg = 0` gives stripes
    /// that change colour along `s` (lines of constant `s`), `90` along `t`.
    Stripes {
        /// Width of one stripe in metres (the period is twice this).
        width_m: f64,
        /// Direction, in degrees from the `s` axis towards the `t` axis, along which the
        /// stripes alternate.
        #[serde(default)]
        angle_deg: f64,
        /// Colour of the even stripes.
        a: Rgb,
        /// Colour of the odd stripes.
        b: Rgb,
    },
    /// Value-noise fBm: `octaves` octaves, the first with lattice spacing `scale_m`, each next one
    /// at half the spacing and half the amplitude; blends from `a` (noise 0) to `b` (noise 1).
    Noise {
        /// Lattice spacing of the coarsest octave in metres.
        scale_m: f64,
        /// Number of octaves (`1..=12`).
        #[serde(default = "default_octaves")]
        octaves: u32,
        /// Colour at noise value 0.
        a: Rgb,
        /// Colour at noise value 1.
        b: Rgb,
        /// Seed of the hash, so that surfaces with the same parameters differ.
        #[serde(default)]
        seed: u32,
    },
    /// Grid lines of colour `line`, `line_m` wide, every `spacing_m` along `s` and `t`, drawn
    /// over `base`.
    Grid {
        /// Distance between neighbouring lines in metres.
        spacing_m: f64,
        /// Line width in metres (less than `spacing_m`).
        line_m: f64,
        /// Line colour.
        line: Rgb,
        /// The texture between the lines.
        base: Box<Texture>,
    },
    /// A constant blend `(1 - weight) a + weight b`.
    Mix {
        /// First texture.
        a: Box<Texture>,
        /// Second texture.
        b: Box<Texture>,
        /// Weight of `b` in `0..=1`.
        weight: f32,
    },
    /// The channel-wise product `a * b` (e.g. a pattern modulated by light noise).
    Multiply {
        /// First texture.
        a: Box<Texture>,
        /// Second texture.
        b: Box<Texture>,
    },
    /// A ready "detailed" texture with structure at every scale: a checkerboard of `size_m`
    /// squares (colours `a`, `b`) modulated by 4-octave noise (spacing `size_m / 2`, brightness
    /// `0.7..1.3`), with fine lines of colour `line` every `size_m / 4`, `size_m / 32` wide.
    Detailed {
        /// Side of a checker square in metres.
        size_m: f64,
        /// Colour of the even squares.
        a: Rgb,
        /// Colour of the odd squares.
        b: Rgb,
        /// Colour of the fine lines.
        line: Rgb,
        /// Seed of the noise.
        #[serde(default)]
        seed: u32,
    },
}

fn default_octaves() -> u32 {
    4
}

/// Largest accepted number of noise octaves.
pub const MAX_OCTAVES: u32 = 12;

impl Texture {
    /// The colour at surface coordinates `(s, t)` in metres.
    pub fn eval(&self, s: f64, t: f64) -> Rgb {
        match self {
            Self::Solid { colour } => *colour,
            Self::Checker { size_m, a, b } => {
                if checker_odd(s / size_m, t / size_m) {
                    *b
                } else {
                    *a
                }
            }
            Self::Stripes {
                width_m,
                angle_deg,
                a,
                b,
            } => {
                let (sn, cs) = angle_deg.to_radians().sin_cos();
                let q = (s * cs + t * sn) / width_m;
                if (q.floor() as i64) & 1 == 1 { *b } else { *a }
            }
            Self::Noise {
                scale_m,
                octaves,
                a,
                b,
                seed,
            } => {
                let n = fbm(s / scale_m, t / scale_m, *octaves, *seed) as f32;
                lerp(*a, *b, n)
            }
            Self::Grid {
                spacing_m,
                line_m,
                line,
                base,
            } => {
                if on_line(s, *spacing_m, *line_m) || on_line(t, *spacing_m, *line_m) {
                    *line
                } else {
                    base.eval(s, t)
                }
            }
            Self::Mix { a, b, weight } => lerp(a.eval(s, t), b.eval(s, t), *weight),
            Self::Multiply { a, b } => {
                let (x, y) = (a.eval(s, t), b.eval(s, t));
                [x[0] * y[0], x[1] * y[1], x[2] * y[2]]
            }
            Self::Detailed {
                size_m,
                a,
                b,
                line,
                seed,
            } => {
                let k = *size_m;
                if on_line(s, k / 4.0, k / 32.0) || on_line(t, k / 4.0, k / 32.0) {
                    return *line;
                }
                let base = if checker_odd(s / k, t / k) { *b } else { *a };
                let n = fbm(2.0 * s / k, 2.0 * t / k, 4, *seed) as f32;
                let f = 0.7 + 0.6 * n;
                [
                    (base[0] * f).min(1.0),
                    (base[1] * f).min(1.0),
                    (base[2] * f).min(1.0),
                ]
            }
        }
    }

    /// Checks every parameter; `field` is the dotted path of this texture in the scene file.
    pub(crate) fn validate(&self, path: &Path, field: &str) -> Result<()> {
        let f = |name: &str| format!("{field}.{name}");
        match self {
            Self::Solid { colour } => check_colour(path, &f("colour"), *colour),
            Self::Checker { size_m, a, b } => {
                check_positive(path, &f("size_m"), *size_m)?;
                check_colour(path, &f("a"), *a)?;
                check_colour(path, &f("b"), *b)
            }
            Self::Stripes {
                width_m,
                angle_deg,
                a,
                b,
            } => {
                check_positive(path, &f("width_m"), *width_m)?;
                if !angle_deg.is_finite() {
                    return Err(LfError::field(
                        path,
                        f("angle_deg"),
                        "a finite angle in degrees",
                    ));
                }
                check_colour(path, &f("a"), *a)?;
                check_colour(path, &f("b"), *b)
            }
            Self::Noise {
                scale_m,
                octaves,
                a,
                b,
                ..
            } => {
                check_positive(path, &f("scale_m"), *scale_m)?;
                if !(1..=MAX_OCTAVES).contains(octaves) {
                    return Err(LfError::field(
                        path,
                        f("octaves"),
                        format!("an integer in 1..={MAX_OCTAVES}, found {octaves}"),
                    ));
                }
                check_colour(path, &f("a"), *a)?;
                check_colour(path, &f("b"), *b)
            }
            Self::Grid {
                spacing_m,
                line_m,
                line,
                base,
            } => {
                check_positive(path, &f("spacing_m"), *spacing_m)?;
                check_positive(path, &f("line_m"), *line_m)?;
                if line_m >= spacing_m {
                    return Err(LfError::field(
                        path,
                        f("line_m"),
                        format!("a line width below spacing_m = {spacing_m} m, found {line_m}"),
                    ));
                }
                check_colour(path, &f("line"), *line)?;
                base.validate(path, &f("base"))
            }
            Self::Mix { a, b, weight } => {
                if !(0.0..=1.0).contains(weight) {
                    return Err(LfError::field(
                        path,
                        f("weight"),
                        format!("a number in 0..1, found {weight}"),
                    ));
                }
                a.validate(path, &f("a"))?;
                b.validate(path, &f("b"))
            }
            Self::Multiply { a, b } => {
                a.validate(path, &f("a"))?;
                b.validate(path, &f("b"))
            }
            Self::Detailed {
                size_m, a, b, line, ..
            } => {
                check_positive(path, &f("size_m"), *size_m)?;
                check_colour(path, &f("a"), *a)?;
                check_colour(path, &f("b"), *b)?;
                check_colour(path, &f("line"), *line)
            }
        }
    }
}

#[inline]
fn lerp(a: Rgb, b: Rgb, w: f32) -> Rgb {
    [
        a[0] + (b[0] - a[0]) * w,
        a[1] + (b[1] - a[1]) * w,
        a[2] + (b[2] - a[2]) * w,
    ]
}

#[inline]
fn checker_odd(x: f64, y: f64) -> bool {
    ((x.floor() as i64).wrapping_add(y.floor() as i64)) & 1 == 1
}

/// Whether coordinate `x` lies within `width / 2` of a multiple of `spacing`.
#[inline]
fn on_line(x: f64, spacing: f64, width: f64) -> bool {
    let r = x.rem_euclid(spacing);
    r.min(spacing - r) < 0.5 * width
}

/// The murmur3 64-bit finaliser: a fast, well-mixing integer hash.
#[inline]
pub(crate) fn mix64(mut h: u64) -> u64 {
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    h ^ (h >> 33)
}

/// A hash value mapped to `[0, 1)` (its top 53 bits).
#[inline]
pub(crate) fn unit_f64(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[inline]
fn lattice(ix: i64, iy: i64, seed: u64) -> f64 {
    let h = (ix as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (iy as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
        ^ seed.wrapping_mul(0x1656_67b1_9e37_79f9);
    unit_f64(mix64(h))
}

/// Value noise in `[0, 1)` at `(x, y)` (lattice units): hashed lattice values, bilinearly
/// interpolated with a smoothstep weight, so it is continuous with continuous gradient.
pub fn value_noise(x: f64, y: f64, seed: u32) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let (rx, ry) = (x - fx, y - fy);
    let wx = rx * rx * (3.0 - 2.0 * rx);
    let wy = ry * ry * (3.0 - 2.0 * ry);
    let s = seed as u64;
    let v00 = lattice(ix, iy, s);
    let v10 = lattice(ix.wrapping_add(1), iy, s);
    let v01 = lattice(ix, iy.wrapping_add(1), s);
    let v11 = lattice(ix.wrapping_add(1), iy.wrapping_add(1), s);
    let a = v00 + (v10 - v00) * wx;
    let b = v01 + (v11 - v01) * wx;
    a + (b - a) * wy
}

/// Fractional Brownian motion in `[0, 1)`: `octaves` octaves of [`value_noise`] at doubling
/// frequency and halving amplitude, normalised by the total amplitude. Each octave uses its own
/// seed and a small offset so that lattice points do not line up.
pub fn fbm(x: f64, y: f64, octaves: u32, seed: u32) -> f64 {
    let mut sum = 0.0;
    let mut amp = 1.0;
    let mut total = 0.0;
    let mut freq = 1.0;
    for o in 0..octaves.max(1) {
        let off = 0.37 * o as f64;
        sum += amp
            * value_noise(
                x * freq + off,
                y * freq - off,
                seed.wrapping_mul(31).wrapping_add(o),
            );
        total += amp;
        amp *= 0.5;
        freq *= 2.0;
    }
    sum / total
}
