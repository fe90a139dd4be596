//! Head-pose traces: the RVS pose-trace CSV (`X,Y,Z,Yaw,Pitch,Roll`) and a generator of
//! realistic seeded 3DoF+ traces.
//!
//! Poses use the MPEG conventions of the camera files (OMAF axes: x forward, y left, z up,
//! metres; yaw, pitch, roll in degrees with `R = Rz(yaw) Ry(pitch) Rx(roll)`), one row per
//! frame. A row's position is an offset, as RVS reads a pose trace (it adds the row to its
//! virtual camera's position): `lfvr` adds it to the camera file's `BoundingBox_center`
//! ([`crate::mvd::target_camera`]), where the built-in rigs' `center` and `viewport` cameras
//! sit.

use crate::atomic;
use crate::error::{LfError, Result};
use glam::DVec3;
use rand::RngExt;
use std::fmt::Write as _;
use std::path::Path;

pub use crate::pose::Pose;

/// Reads a pose trace. A first line of column names (`X,Y,Z,Yaw,Pitch,Roll`, any case) is
/// optional; blank lines are skipped. Errors name the file, the line and the column.
pub fn read_pose_trace(path: &Path) -> Result<Vec<Pose>> {
    let text = crate::io::fs::read_regular_to_string(path)?;
    let mut poses = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        if i == 0 && cols.first().is_some_and(|c| c.eq_ignore_ascii_case("x")) {
            continue;
        }
        if cols.len() != 6 {
            return Err(LfError::field(
                path,
                format!("line {}", i + 1),
                format!(
                    "6 comma-separated numbers X,Y,Z,Yaw,Pitch,Roll, found {} values",
                    cols.len()
                ),
            ));
        }
        let mut v = [0.0f64; 6];
        for (j, (c, name)) in cols
            .iter()
            .zip(["X", "Y", "Z", "Yaw", "Pitch", "Roll"])
            .enumerate()
        {
            v[j] = c
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    LfError::field(
                        path,
                        format!("line {} column {name}", i + 1),
                        format!("a finite number, found `{c}`"),
                    )
                })?;
        }
        poses.push(Pose::from_array(v));
    }
    Ok(poses)
}

/// Writes a pose trace with its header line, atomically.
pub fn write_pose_trace(path: &Path, poses: &[Pose]) -> Result<()> {
    let mut s = String::from("X,Y,Z,Yaw,Pitch,Roll\n");
    for p in poses {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{}",
            p.position.x, p.position.y, p.position.z, p.yaw_deg, p.pitch_deg, p.roll_deg
        );
    }
    atomic::write_file(path, s.as_bytes())
}

/// Settings of [`generate_trace`]; the defaults follow the thesis's user trace (1200 frames)
/// and stay inside the Table 4.4 ranges (x, y within 0.3 m, yaw and pitch within 50 degrees).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceSettings {
    /// Number of frames.
    pub frames: usize,
    /// Frames per second (sets how fast the head moves).
    pub fps: f64,
    /// Seed of the motion.
    pub seed: u64,
    /// The pose the motion is centred on, as an offset from the rig centre (see the module docs;
    /// default: the centre itself, looking along the rig's `+x`).
    pub centre: Pose,
    /// Largest offset from the centre along x, y, z, metres.
    pub max_offset_m: [f64; 3],
    /// Largest yaw, pitch and roll away from the centre, degrees.
    pub max_angle_deg: [f64; 3],
}

impl Default for TraceSettings {
    fn default() -> Self {
        Self {
            frames: 1200,
            fps: 30.0,
            seed: 1,
            centre: Pose::IDENTITY,
            max_offset_m: [0.25, 0.25, 0.05],
            max_angle_deg: [45.0, 30.0, 5.0],
        }
    }
}

/// A smooth, seeded head trace: each of the six degrees of freedom is a sum of three sinusoids
/// with random frequencies between 0.03 and 0.25 Hz (slow looking around, head sway) and random
/// phases, scaled so that it never exceeds its bound. Deterministic for a seed.
pub fn generate_trace(s: &TraceSettings) -> Vec<Pose> {
    let mut rng = crate::stats::seeded_rng(s.seed);
    let mut rnd = move || rng.random::<f64>();
    // Per DoF: three (frequency Hz, phase, weight), weights summing to 1.
    let dofs: Vec<[(f64, f64, f64); 3]> = (0..6)
        .map(|_| {
            let w = [rnd() + 0.2, rnd() + 0.2, rnd() + 0.2];
            let sum: f64 = w.iter().sum();
            std::array::from_fn(|i| {
                (
                    0.03 + 0.22 * rnd(),
                    std::f64::consts::TAU * rnd(),
                    w[i] / sum,
                )
            })
        })
        .collect();
    let bounds = [
        s.max_offset_m[0],
        s.max_offset_m[1],
        s.max_offset_m[2],
        s.max_angle_deg[0],
        s.max_angle_deg[1],
        s.max_angle_deg[2],
    ];
    (0..s.frames)
        .map(|f| {
            let t = f as f64 / s.fps;
            let v: Vec<f64> = dofs
                .iter()
                .zip(bounds)
                .map(|(terms, b)| {
                    b * terms
                        .iter()
                        .map(|&(freq, phase, w)| {
                            w * (std::f64::consts::TAU * freq * t + phase).sin()
                        })
                        .sum::<f64>()
                })
                .collect();
            Pose {
                position: s.centre.position + DVec3::new(v[0], v[1], v[2]),
                yaw_deg: s.centre.yaw_deg + v[3],
                pitch_deg: s.centre.pitch_deg + v[4],
                roll_deg: s.centre.roll_deg + v[5],
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_trace_is_smooth_bounded_and_seeded() {
        let s = TraceSettings::default();
        let t = generate_trace(&s);
        assert_eq!(t.len(), 1200);
        for p in &t {
            assert!(p.position.x.abs() <= 0.25 + 1e-12 && p.position.y.abs() <= 0.25 + 1e-12);
            assert!(p.position.z.abs() <= 0.05 + 1e-12);
            assert!(p.yaw_deg.abs() <= 45.0 + 1e-9 && p.pitch_deg.abs() <= 30.0 + 1e-9);
            assert!(p.roll_deg.abs() <= 5.0 + 1e-9);
        }
        // Smooth: a degree of freedom of bound b changes by at most b 2 pi f_max / fps per
        // frame (f_max = 0.25 Hz), e.g. 1.3 cm and 2.4 degrees of yaw at 30 fps.
        let step = |b: f64| b * std::f64::consts::TAU * 0.25 / s.fps + 1e-12;
        for w in t.windows(2) {
            let (a, b) = (w[0].to_array(), w[1].to_array());
            let bounds = [s.max_offset_m, s.max_angle_deg].concat();
            for i in 0..6 {
                assert!(
                    (b[i] - a[i]).abs() <= step(bounds[i]),
                    "dof {i}: {a:?} -> {b:?}"
                );
            }
        }
        // It moves: the trace spans a good part of its range.
        let (lo, hi) = t.iter().fold((f64::MAX, f64::MIN), |(a, b), p| {
            (a.min(p.yaw_deg), b.max(p.yaw_deg))
        });
        assert!(hi - lo > 20.0, "{lo}..{hi}");
        assert_eq!(t, generate_trace(&s));
        assert_ne!(t, generate_trace(&TraceSettings { seed: 2, ..s }));
    }

    #[test]
    fn csv_round_trip_and_errors() {
        let t = generate_trace(&TraceSettings {
            frames: 20,
            ..Default::default()
        });
        let dir = crate::test_support::TempDir::new("trace");
        let p = dir.join("ok.csv");
        write_pose_trace(&p, &t).unwrap();
        assert_eq!(read_pose_trace(&p).unwrap(), t);
        std::fs::write(&p, "0,0,0,0,0,0\n1,2,3,4,5,6\n").unwrap();
        assert_eq!(read_pose_trace(&p).unwrap().len(), 2);
        std::fs::write(&p, "X,Y,Z,Yaw,Pitch,Roll\n0,0,0,0,0\n").unwrap();
        let e = read_pose_trace(&p).unwrap_err().to_string();
        assert!(e.contains("ok.csv") && e.contains("line 2"), "{e}");
        std::fs::write(&p, "0,0,zero,0,0,0\n").unwrap();
        let e = read_pose_trace(&p).unwrap_err().to_string();
        assert!(e.contains("column Z") && e.contains("zero"), "{e}");
        std::fs::remove_file(&p).unwrap();
        assert!(read_pose_trace(&dir.join("missing.csv")).is_err());
    }
}
