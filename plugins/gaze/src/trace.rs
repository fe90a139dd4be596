//! Recorded gaze traces: CSV files replayed one row per frame.
//!
//! The first line is a header naming the columns; the trace holds either head-space gaze
//! directions (columns `x`, `y`, `z`; Bevy's axes, `-z` straight ahead, need not be unit) or
//! normalised panorama coordinates (columns `u`, `v` in `0..=1`, left to right and top to
//! bottom). Other columns (a `time_s` or `frame` column, say) are ignored, so traces exported
//! by eye-tracking tools can be used after renaming their columns.
//!
//! ```text
//! time_s,x,y,z
//! 0.000,0.0,0.0,-1.0
//! 0.011,0.05,0.01,-1.0
//! ```

use bevy::math::{Vec2, Vec3};
use std::path::{Path, PathBuf};

/// One sample of a trace.
#[derive(Clone, Copy, Debug, PartialEq, bevy::reflect::Reflect)]
pub enum TraceSample {
    /// A head-space gaze direction.
    Direction(Vec3),
    /// Normalised panorama coordinates.
    Normalized(Vec2),
}

/// A gaze trace in memory.
#[derive(Clone, Debug, PartialEq, bevy::reflect::Reflect)]
pub struct GazeTrace {
    /// Where it was read from (empty for traces built in code).
    pub source: PathBuf,
    /// The samples, one per frame.
    pub samples: Vec<TraceSample>,
    /// Start again at the first sample after the last (default); otherwise hold the last.
    pub looping: bool,
}

/// Why a gaze trace could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GazeTraceError {
    /// The file could not be read.
    #[error("{path}: cannot read the gaze trace: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The header names neither `x,y,z` nor `u,v`.
    #[error(
        "{path}: line 1: the header must name columns `x,y,z` (head-space direction) or `u,v` (normalised panorama coordinates), got `{header}`"
    )]
    Header {
        /// The file.
        path: String,
        /// The header line.
        header: String,
    },
    /// A value is missing or not a finite number.
    #[error("{path}: line {line}: column `{column}` must be a finite number, got `{value}`")]
    Value {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// The column name.
        column: String,
        /// The text found.
        value: String,
    },
    /// A direction is zero, or a normalised coordinate is outside `0..=1`.
    #[error("{path}: line {line}: {what}")]
    Range {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What was wrong.
        what: String,
    },
    /// No sample.
    #[error("{path}: the gaze trace has no samples")]
    Empty {
        /// The file.
        path: String,
    },
}

impl GazeTrace {
    /// Reads a trace file.
    pub fn read(path: &Path) -> Result<Self, GazeTraceError> {
        let text = std::fs::read_to_string(path).map_err(|source| GazeTraceError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut trace = Self::parse(&text, &path.display().to_string())?;
        trace.source = path.to_path_buf();
        Ok(trace)
    }

    /// Parses trace text; `name` is used in error messages.
    pub fn parse(text: &str, name: &str) -> Result<Self, GazeTraceError> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let Some((_, header)) = lines.next() else {
            return Err(GazeTraceError::Empty { path: name.into() });
        };
        let cols: Vec<String> = header.split(',').map(|c| c.trim().to_lowercase()).collect();
        let find = |n: &str| cols.iter().position(|c| c == n);
        let layout = match (find("x"), find("y"), find("z"), find("u"), find("v")) {
            (Some(x), Some(y), Some(z), _, _) => vec![("x", x), ("y", y), ("z", z)],
            (_, _, _, Some(u), Some(v)) => vec![("u", u), ("v", v)],
            _ => {
                return Err(GazeTraceError::Header {
                    path: name.into(),
                    header: header.into(),
                });
            }
        };
        let mut samples = Vec::new();
        for (line, text) in lines {
            let fields: Vec<&str> = text.split(',').map(str::trim).collect();
            let mut vals = [0f32; 3];
            for (k, &(col, idx)) in layout.iter().enumerate() {
                let raw = fields.get(idx).copied().unwrap_or("");
                vals[k] = raw
                    .parse::<f32>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| GazeTraceError::Value {
                        path: name.into(),
                        line,
                        column: col.into(),
                        value: raw.into(),
                    })?;
            }
            let range = |what: String| GazeTraceError::Range {
                path: name.into(),
                line,
                what,
            };
            samples.push(if layout.len() == 3 {
                let d = Vec3::from_array(vals);
                if d.length_squared() < 1e-12 {
                    return Err(range("the gaze direction is zero".into()));
                }
                TraceSample::Direction(d.normalize())
            } else {
                let p = Vec2::new(vals[0], vals[1]);
                if !(0.0..=1.0).contains(&p.x) || !(0.0..=1.0).contains(&p.y) {
                    return Err(range(format!(
                        "normalised coordinates must be within 0..=1, got ({}, {})",
                        p.x, p.y
                    )));
                }
                TraceSample::Normalized(p)
            });
        }
        if samples.is_empty() {
            return Err(GazeTraceError::Empty { path: name.into() });
        }
        Ok(Self {
            source: PathBuf::new(),
            samples,
            looping: true,
        })
    }

    /// The sample of frame `frame` (looping or holding the last).
    pub fn sample(&self, frame: usize) -> Option<TraceSample> {
        if self.samples.is_empty() {
            return None;
        }
        let i = if self.looping {
            frame % self.samples.len()
        } else {
            frame.min(self.samples.len() - 1)
        };
        Some(self.samples[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_and_coordinates_parse() {
        let t = GazeTrace::parse("time_s,x,y,z\n0,0,0,-2\n0.1, 1, 0, -1\n", "t.csv").unwrap();
        assert_eq!(t.samples.len(), 2);
        assert_eq!(t.sample(0), Some(TraceSample::Direction(Vec3::NEG_Z)));
        assert_eq!(t.sample(2), t.sample(0), "loops");
        let t = GazeTrace::parse("# recorded\nu,v\n0.5,0.25\n", "t.csv").unwrap();
        assert_eq!(
            t.sample(7),
            Some(TraceSample::Normalized(Vec2::new(0.5, 0.25)))
        );
    }

    #[test]
    fn errors_name_the_file_line_and_column() {
        let e = GazeTrace::parse("a,b\n1,2\n", "g.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("g.csv") && e.contains("x,y,z"), "{e}");
        let e = GazeTrace::parse("x,y,z\n0,0,-1\n0,nan,-1\n", "g.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("`y`"), "{e}");
        let e = GazeTrace::parse("x,y,z\n0,0\n", "g.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("`z`"), "{e}");
        let e = GazeTrace::parse("u,v\n1.5,0\n", "g.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("0..=1"), "{e}");
        let e = GazeTrace::parse("x,y,z\n0,0,0\n", "g.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("zero"), "{e}");
        assert!(matches!(
            GazeTrace::parse("x,y,z\n", "g.csv"),
            Err(GazeTraceError::Empty { .. })
        ));
        assert!(matches!(
            GazeTrace::read(Path::new("/nonexistent/gaze.csv")),
            Err(GazeTraceError::Io { .. })
        ));
    }
}
