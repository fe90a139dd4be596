//! Offline view selection (thesis 4.3.2): view sets precomputed on a grid of viewpoints, looked
//! up at run time.
//!
//! The grid fixes `z` and roll and spans `x`, `y`, yaw and pitch (thesis Fig. 4.7); the thesis's
//! Table 4.4 grid ([`OfflineGrid::table_4_4`]) has `x, y` in `-0.3..=0.3` m by 0.1 and yaw,
//! pitch in `-50..=50` degrees by 10: 7 x 7 x 11 x 11 = 5929 viewpoints. The precomputation
//! shards (`shard i of n` takes every index with `index % n == i`, so shards cost the same) for
//! a batch scheduler, and [`OfflineTable::merge`] joins the shards into one table.

use crate::atomic;
use crate::error::{LfError, Result, SelectionError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One axis of the grid: `start..=end` by `step`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// First value.
    pub start: f64,
    /// Last value.
    pub end: f64,
    /// Spacing (positive).
    pub step: f64,
}

impl Axis {
    /// Number of values, `(end - start) / step + 1` (thesis 4.3.2).
    pub fn len(&self) -> usize {
        ((self.end - self.start) / self.step).round() as usize + 1
    }
    /// Whether the axis has no values (never, once validated).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The `i`-th value.
    pub fn value(&self, i: usize) -> f64 {
        self.start + i as f64 * self.step
    }
    /// The index of the nearest value (clamped to the axis).
    pub fn nearest(&self, v: f64) -> usize {
        let i = ((v - self.start) / self.step).round();
        i.clamp(0.0, (self.len() - 1) as f64) as usize
    }
    fn valid(&self) -> bool {
        [self.start, self.end, self.step]
            .iter()
            .all(|x| x.is_finite())
            && self.step > 0.0
            && self.end >= self.start
            && self.len() <= 10_000
    }
}

/// The viewpoint grid: positions relative to the rig centre (metres, MPEG axes), angles in
/// degrees; `z` and roll are 0.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OfflineGrid {
    /// Forward offset `x`, metres.
    pub x: Axis,
    /// Left offset `y`, metres.
    pub y: Axis,
    /// Yaw, degrees.
    pub yaw: Axis,
    /// Pitch, degrees.
    pub pitch: Axis,
}

/// A grid viewpoint: `[x, y, yaw, pitch]`.
pub type Viewpoint = [f64; 4];

impl OfflineGrid {
    /// Thesis Table 4.4: 7 x 7 positions by 0.1 m, 11 x 11 orientations by 10 degrees.
    pub fn table_4_4() -> Self {
        let pos = Axis {
            start: -0.3,
            end: 0.3,
            step: 0.1,
        };
        let ang = Axis {
            start: -50.0,
            end: 50.0,
            step: 10.0,
        };
        Self {
            x: pos,
            y: pos,
            yaw: ang,
            pitch: ang,
        }
    }

    /// Number of viewpoints.
    pub fn len(&self) -> usize {
        self.x.len() * self.y.len() * self.yaw.len() * self.pitch.len()
    }

    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The viewpoint of an index (`x` slowest, pitch fastest).
    pub fn viewpoint(&self, index: usize) -> Viewpoint {
        let ip = index % self.pitch.len();
        let r = index / self.pitch.len();
        let iw = r % self.yaw.len();
        let r = r / self.yaw.len();
        let iy = r % self.y.len();
        let ix = r / self.y.len();
        [
            self.x.value(ix),
            self.y.value(iy),
            self.yaw.value(iw),
            self.pitch.value(ip),
        ]
    }

    /// The index of the grid viewpoint nearest to a pose, axis by axis.
    pub fn nearest(&self, v: Viewpoint) -> usize {
        ((self.x.nearest(v[0]) * self.y.len() + self.y.nearest(v[1])) * self.yaw.len()
            + self.yaw.nearest(v[2]))
            * self.pitch.len()
            + self.pitch.nearest(v[3])
    }
}

/// Precomputed view sets (a whole table or one shard of it), as stored in a JSON file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OfflineTable {
    /// Always `"lfvr-offline-selection"`.
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// The grid.
    pub grid: OfflineGrid,
    /// The algorithm that made the sets (e.g. `greedy`).
    pub algo: String,
    /// Views per set.
    pub k: usize,
    /// Mask down-sampling ratio used.
    pub d: usize,
    /// The reference views, by name; sets hold indices into this list.
    pub views: Vec<String>,
    /// `[i, n]` for shard `i` of `n`; `None` for a complete table.
    pub shard: Option<[usize; 2]>,
    /// Viewpoint index to view set.
    pub sets: BTreeMap<usize, Vec<usize>>,
}

const FORMAT: &str = "lfvr-offline-selection";

impl OfflineTable {
    /// Computes the sets of shard `shard` of `shards` (every index with `index % shards ==
    /// shard`) with `select(viewpoint) -> view indices`, calling `progress(done, total)`.
    pub fn precompute(
        grid: OfflineGrid,
        algo: &str,
        k: usize,
        d: usize,
        views: Vec<String>,
        (shard, shards): (usize, usize),
        mut select: impl FnMut(Viewpoint) -> Result<Vec<usize>>,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self> {
        if shards == 0 || shard >= shards {
            return Err(SelectionError::Shard { shard, shards }.into());
        }
        let mine: Vec<usize> = (shard..grid.len()).step_by(shards).collect();
        let mut sets = BTreeMap::new();
        for (done, &i) in mine.iter().enumerate() {
            let set = select(grid.viewpoint(i))?;
            // A table holds what its reader accepts: at least one view a viewpoint.
            if set.is_empty() {
                return Err(SelectionError::EmptySet { viewpoint: i }.into());
            }
            sets.insert(i, set);
            progress(done + 1, mine.len());
        }
        Ok(Self {
            format: FORMAT.into(),
            version: 1,
            grid,
            algo: algo.into(),
            k,
            d,
            views,
            shard: (shards > 1).then_some([shard, shards]),
            sets,
        })
    }

    /// Joins shards into a complete table; they must agree on everything but their sets and
    /// cover every viewpoint exactly once.
    pub fn merge(parts: Vec<OfflineTable>) -> Result<Self> {
        let mut it = parts.into_iter();
        let mut out = it
            .next()
            .ok_or_else(|| SelectionError::Merge("no shards to merge".into()))?;
        for p in it {
            if (p.grid, &p.algo, p.k, p.d, &p.views)
                != (out.grid, &out.algo, out.k, out.d, &out.views)
            {
                return Err(SelectionError::Merge(
                    "the shards disagree on the grid, algorithm, k, d or views".into(),
                )
                .into());
            }
            for (i, s) in p.sets {
                if out.sets.insert(i, s).is_some() {
                    return Err(
                        SelectionError::Merge(format!("viewpoint {i} is in two shards")).into(),
                    );
                }
            }
        }
        let missing = out.grid.len() - out.sets.len();
        if missing > 0 {
            return Err(SelectionError::Merge(format!(
                "{missing} of {} viewpoints are missing: merge every shard",
                out.grid.len()
            ))
            .into());
        }
        out.shard = None;
        Ok(out)
    }

    /// The set stored for the grid viewpoint nearest to a pose (`[x, y, yaw, pitch]`).
    pub fn lookup(&self, v: Viewpoint) -> Option<&[usize]> {
        self.sets.get(&self.grid.nearest(v)).map(Vec::as_slice)
    }

    /// Reads a table or shard, checking its format, grid and set contents.
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::io::fs::read_regular_to_string(path)?;
        let t: Self = serde_json::from_str(&text).map_err(|e| LfError::decode(path, e))?;
        if t.format != FORMAT || t.version != 1 {
            return Err(LfError::field(
                path,
                "format",
                format!("`{FORMAT}` version 1"),
            ));
        }
        for (name, a) in [
            ("grid.x", t.grid.x),
            ("grid.y", t.grid.y),
            ("grid.yaw", t.grid.yaw),
            ("grid.pitch", t.grid.pitch),
        ] {
            if !a.valid() {
                return Err(LfError::field(
                    path,
                    name,
                    "finite start <= end, step > 0, at most 10000 values",
                ));
            }
        }
        if t.views.is_empty() {
            return Err(LfError::field(path, "views", "at least one view name"));
        }
        if t.k == 0 || t.k > t.views.len() {
            return Err(LfError::field(
                path,
                "k",
                format!("1 to the {} views, found {}", t.views.len(), t.k),
            ));
        }
        if !super::MASK_RATIOS.contains(&t.d) {
            return Err(LfError::field(
                path,
                "d",
                format!("one of {:?}, found {}", super::MASK_RATIOS, t.d),
            ));
        }
        if let Some([shard, shards]) = t.shard
            && (shards < 2 || shard >= shards)
        {
            return Err(LfError::field(
                path,
                "shard",
                format!("[i, n] with n >= 2 and i < n, found [{shard}, {shards}]"),
            ));
        }
        for (i, s) in &t.sets {
            let mut seen = vec![false; t.views.len()];
            let distinct = s
                .iter()
                .all(|&v| v < seen.len() && !std::mem::replace(&mut seen[v], true));
            let in_shard = t.shard.is_none_or(|[shard, shards]| i % shards == shard);
            if *i >= t.grid.len() || !in_shard || s.is_empty() || s.len() > t.k || !distinct {
                return Err(LfError::field(
                    path,
                    format!("sets.{i}"),
                    format!(
                        "a viewpoint index below {}{} and 1 to k = {} distinct view indices \
                         below {}, found {s:?}",
                        t.grid.len(),
                        t.shard
                            .map(|[a, n]| format!(" of shard {a} of {n}"))
                            .unwrap_or_default(),
                        t.k,
                        t.views.len()
                    ),
                ));
            }
        }
        Ok(t)
    }

    /// Writes the table as JSON, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(self).map_err(|e| LfError::Invalid(e.to_string()))?;
        atomic::write_file(path, text.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_4_4_has_5929_viewpoints_and_round_trips_indices() {
        let g = OfflineGrid::table_4_4();
        assert_eq!((g.x.len(), g.yaw.len()), (7, 11));
        assert_eq!(g.len(), 5929);
        for i in [0, 1, 120, 121, 3000, 5928] {
            assert_eq!(g.nearest(g.viewpoint(i)), i);
        }
        assert_eq!(g.viewpoint(0), [-0.3, -0.3, -50.0, -50.0]);
        let far = g.nearest([1.0, -1.0, 90.0, -3.0]);
        let v = g.viewpoint(far);
        assert!((v[0] - 0.3).abs() < 1e-9 && (v[1] + 0.3).abs() < 1e-9);
        assert_eq!(v[2], 50.0);
        assert_eq!(v[3], 0.0);
    }

    #[test]
    fn shards_merge_into_the_whole_table() {
        let grid = OfflineGrid {
            x: Axis {
                start: -0.1,
                end: 0.1,
                step: 0.1,
            },
            y: Axis {
                start: 0.0,
                end: 0.0,
                step: 0.1,
            },
            yaw: Axis {
                start: -10.0,
                end: 10.0,
                step: 10.0,
            },
            pitch: Axis {
                start: 0.0,
                end: 10.0,
                step: 10.0,
            },
        };
        let views: Vec<String> = (0..5).map(|i| format!("v{i}")).collect();
        let select = |v: Viewpoint| {
            Ok(vec![
                ((v[2] + 10.0) / 10.0) as usize,
                (v[3] / 10.0) as usize + 3,
            ])
        };
        let whole = OfflineTable::precompute(
            grid,
            "greedy",
            2,
            8,
            views.clone(),
            (0, 1),
            select,
            &mut |_, _| {},
        )
        .unwrap();
        let parts: Vec<OfflineTable> = (0..3)
            .map(|i| {
                OfflineTable::precompute(
                    grid,
                    "greedy",
                    2,
                    8,
                    views.clone(),
                    (i, 3),
                    select,
                    &mut |_, _| {},
                )
                .unwrap()
            })
            .collect();
        assert_eq!(
            parts.iter().map(|p| p.sets.len()).sum::<usize>(),
            grid.len()
        );
        let dir_scratch = crate::test_support::TempDir::new("offline");
        let dir = dir_scratch.path().to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        let mut read_back = Vec::new();
        for (i, p) in parts.iter().enumerate() {
            let f = dir.join(format!("part{i}.json"));
            p.write(&f).unwrap();
            read_back.push(OfflineTable::read(&f).unwrap());
        }
        assert!(
            OfflineTable::merge(read_back[..2].to_vec()).is_err(),
            "a missing shard must fail"
        );
        let mut dup = read_back.clone();
        dup.push(read_back[0].clone());
        assert!(OfflineTable::merge(dup).is_err(), "a shard twice must fail");
        let merged = OfflineTable::merge(read_back).unwrap();
        assert_eq!(merged, whole);
        assert_eq!(merged.lookup([0.04, 0.0, 9.0, 2.0]), Some(&[2usize, 3][..]));
        std::fs::write(dir.join("bad.json"), "{\"format\": \"x\"}").unwrap();
        let e = OfflineTable::read(&dir.join("bad.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.json"), "{e}");
        // Tables that no selector could have made are refused, naming the field.
        let json: serde_json::Value = serde_json::to_value(&whole).unwrap();
        let bad = |edit: &dyn Fn(&mut serde_json::Value), field: &str| {
            let mut j = json.clone();
            edit(&mut j);
            let f = dir.join("edited.json");
            std::fs::write(&f, j.to_string()).unwrap();
            let e = OfflineTable::read(&f).unwrap_err().to_string();
            assert!(
                e.contains("edited.json") && e.contains(field),
                "{field}: {e}"
            );
        };
        bad(&|j| j["sets"]["0"] = serde_json::json!([0, 0]), "sets.0");
        bad(&|j| j["sets"]["0"] = serde_json::json!([]), "sets.0");
        bad(&|j| j["sets"]["0"] = serde_json::json!([0, 1, 2]), "sets.0");
        bad(&|j| j["sets"]["0"] = serde_json::json!([0, 9]), "sets.0");
        bad(&|j| j["k"] = serde_json::json!(0), "`k`");
        bad(&|j| j["k"] = serde_json::json!(6), "`k`");
        bad(&|j| j["d"] = serde_json::json!(3), "`d`");
        bad(&|j| j["views"] = serde_json::json!([]), "`views`");
        bad(&|j| j["shard"] = serde_json::json!([5, 3]), "`shard`");
        bad(&|j| j["shard"] = serde_json::json!([1, 3]), "sets.0");
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            OfflineTable::precompute(grid, "greedy", 2, 8, views, (3, 3), select, &mut |_, _| {})
                .is_err()
        );
    }
}
