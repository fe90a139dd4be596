//! Folders of decoded Lytro sub-aperture views (read only).
//!
//! Decoders such as LFToolbox write a Lytro capture's sub-aperture images as
//! `NAME_RR_CC.png`: `RR` is the row (our `v`) and `CC` the column (our `u`), both 1-based with two
//! or more digits (`2067_03_05.png` is view `(u, v) = (4, 2)`). The grid is `U = max CC` by
//! `V = max RR`; every `(RR, CC)` in it must exist, and all files must share one `NAME`. Files
//! not matching the pattern are ignored. Decoded light fields carry no intrinsics: the result
//! is [`Projection::Planar`], [`Calibration::Uncalibrated`], without a depth map.

use super::decode_folder_views;
use crate::error::{LfError, Result};
use crate::lightfield::{AngularGrid, Calibration, LightField, MAX_GRID, Projection};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A parsed `NAME_RR_CC.png`.
#[derive(Clone, Debug, PartialEq, Eq)]
struct ViewName {
    name: String,
    row: usize,
    col: usize,
    digits: usize,
}

fn parse_name(file: &str) -> Option<ViewName> {
    let cut = file.len().checked_sub(4)?;
    let (stem, ext) = (file.get(..cut)?, file.get(cut..)?);
    if !ext.eq_ignore_ascii_case(".png") {
        return None;
    }
    let (rest, cc) = stem.rsplit_once('_')?;
    let (name, rr) = rest.rsplit_once('_')?;
    let index = |s: &str| -> Option<usize> {
        if s.len() < 2 || s.len() > 6 || !s.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        s.parse().ok()
    };
    if name.is_empty() {
        return None;
    }
    Some(ViewName {
        name: name.to_string(),
        row: index(rr)?,
        col: index(cc)?,
        digits: rr.len().min(cc.len()),
    })
}

/// Whether `dir` holds at least one `NAME_RR_CC.png` file.
pub(crate) fn has_lytro_views(dir: &Path) -> Result<bool> {
    let entries = std::fs::read_dir(dir).map_err(|e| LfError::io(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| LfError::io(dir, e))?;
        if entry.file_name().to_str().and_then(parse_name).is_some() {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Reads a folder of Lytro sub-aperture views `NAME_RR_CC.png` (see the [module docs](self)).
pub fn read_lytro_dir(dir: &Path) -> Result<LightField> {
    let entries = std::fs::read_dir(dir).map_err(|e| LfError::io(dir, e))?;
    let mut views: HashMap<(usize, usize), PathBuf> = HashMap::new();
    let mut common: Option<String> = None;
    let mut digits = usize::MAX;
    let (mut max_row, mut max_col) = (0usize, 0usize);
    for entry in entries {
        let entry = entry.map_err(|e| LfError::io(dir, e))?;
        let file_name = entry.file_name();
        let Some(file) = file_name.to_str() else {
            continue;
        };
        let Some(v) = parse_name(file) else {
            continue;
        };
        match &common {
            None => common = Some(v.name.clone()),
            Some(name) if *name != v.name => {
                return Err(LfError::field(
                    dir,
                    "NAME_RR_CC.png",
                    format!(
                        "one common NAME for every view, found {name:?} and {:?} ({file})",
                        v.name
                    ),
                ));
            }
            Some(_) => {}
        }
        if v.row == 0 || v.col == 0 {
            return Err(LfError::field(
                dir,
                "NAME_RR_CC.png",
                format!("1-based row and column indices (01, 02, ...), found {file}"),
            ));
        }
        for (what, value) in [("rows (RR)", v.row), ("columns (CC)", v.col)] {
            if value > MAX_GRID {
                return Err(LfError::TooLarge {
                    path: entry.path(),
                    what: format!("Lytro view {what}"),
                    value: value as u64,
                    limit: MAX_GRID as u64,
                });
            }
        }
        if let Some(previous) = views.insert((v.row, v.col), entry.path()) {
            return Err(LfError::field(
                dir,
                "NAME_RR_CC.png",
                format!(
                    "one file per (row, column), found {} and {file}",
                    previous.display()
                ),
            ));
        }
        digits = digits.min(v.digits);
        max_row = max_row.max(v.row);
        max_col = max_col.max(v.col);
    }
    let Some(name) = common else {
        return Err(LfError::MissingView {
            path: dir.to_path_buf(),
            view: "NAME_01_01.png (no NAME_RR_CC.png file found)".into(),
        });
    };
    let grid = AngularGrid::new(max_col, max_row);
    let mut paths = Vec::with_capacity(grid.len());
    for row in 1..=max_row {
        for col in 1..=max_col {
            match views.get(&(row, col)) {
                Some(p) => paths.push(p.clone()),
                None => {
                    return Err(LfError::MissingView {
                        path: dir.to_path_buf(),
                        view: format!("{name}_{row:0digits$}_{col:0digits$}.png"),
                    });
                }
            }
        }
    }
    let (w, h, data) = decode_folder_views(&paths, grid, dir)?;
    LightField::new(
        grid,
        w,
        h,
        Projection::Planar,
        Calibration::Uncalibrated,
        data,
        None,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::*;
    use crate::lightfield::ViewData;

    /// The real Lytro Illum capture (`lytro_2067/`), when `LFVR_TEST_DATA` names its folder.
    fn lytro_dir() -> Option<PathBuf> {
        crate::test_data::real_data("lytro_2067")
    }

    #[test]
    fn reads_the_real_lytro_capture() {
        let Some(dir) = &lytro_dir() else {
            return;
        };
        assert_eq!(
            crate::io::detect_format(dir).unwrap(),
            crate::io::Format::Lytro
        );
        let lf = read_lytro_dir(dir).unwrap();
        assert_eq!(lf.grid(), AngularGrid::new(9, 9));
        assert_eq!((lf.width(), lf.height()), (552, 383));
        assert_eq!(lf.projection(), &Projection::Planar);
        assert_eq!(lf.calibration(), &Calibration::Uncalibrated);
        assert!(lf.depth().is_none());
        // View (u = 4, v = 2) is row 3, column 5.
        let (w, h, samples) = crate::io::read_view_image(&dir.join("2067_03_05.png")).unwrap();
        assert_eq!((w, h), (552, 383));
        let crate::io::ViewSamples::U8(expected) = samples else {
            panic!("expected an 8-bit view");
        };
        let ViewData::U8(store) = lf.views() else {
            panic!("expected u8 views");
        };
        let n = lf.samples_per_view();
        let layer = lf.grid().index(4, 2);
        assert_eq!(&store.as_slice()[layer * n..(layer + 1) * n], &expected[..]);
        // And it differs from its neighbours (the index is not off by one).
        let other = lf.grid().index(3, 2);
        assert_ne!(&store.as_slice()[other * n..(other + 1) * n], &expected[..]);
    }

    fn folder(t: &TempDir, rows: usize, cols: usize) -> PathBuf {
        let dir = t.join("lytro");
        std::fs::create_dir_all(&dir).unwrap();
        for r in 1..=rows {
            for c in 1..=cols {
                let rgb = vec![(r * 16 + c) as u8; 2 * 2 * 3];
                write_png_rgb(&dir.join(format!("cap_{r:02}_{c:02}.png")), 2, 2, &rgb);
            }
        }
        std::fs::write(dir.join("notes.txt"), b"ignored").unwrap();
        dir
    }

    #[test]
    fn synthetic_grid_and_order() {
        let t = TempDir::new("lytro-syn");
        let dir = folder(&t, 2, 3);
        let lf = read_lytro_dir(&dir).unwrap();
        assert_eq!(lf.grid(), AngularGrid::new(3, 2));
        for v in 0..2 {
            for u in 0..3 {
                let px = lf.view_image(u, v).pixel(0, 0)[0];
                assert_eq!(px, ((v + 1) * 16 + u + 1) as f32 / 255.0);
            }
        }
    }

    #[test]
    fn missing_view_names_the_expected_file() {
        let t = TempDir::new("lytro-missing");
        let dir = folder(&t, 3, 3);
        std::fs::remove_file(dir.join("cap_02_03.png")).unwrap();
        let e = read_lytro_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::MissingView { .. }), "{e:?}");
        assert_msg(&e, "cap_02_03.png");
    }

    #[test]
    fn mixed_names_and_zero_indices_are_errors() {
        let t = TempDir::new("lytro-names");
        let dir = folder(&t, 2, 2);
        write_png_rgb(&dir.join("other_01_01.png"), 2, 2, &[0; 12]);
        let e = read_lytro_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }), "{e:?}");
        assert_msg(&e, "other");
        assert_msg(&e, "cap");
        std::fs::remove_file(dir.join("other_01_01.png")).unwrap();
        write_png_rgb(&dir.join("cap_00_01.png"), 2, 2, &[0; 12]);
        let e = read_lytro_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::Field { .. }), "{e:?}");
        assert_msg(&e, "cap_00_01.png");
    }

    #[test]
    fn mismatched_view_size_names_the_view() {
        let t = TempDir::new("lytro-size");
        let dir = folder(&t, 2, 2);
        write_png_rgb(&dir.join("cap_02_02.png"), 3, 2, &[0; 18]);
        let e = read_lytro_dir(&dir).unwrap_err();
        assert!(matches!(e, LfError::SizeMismatch { .. }), "{e:?}");
        assert_msg(&e, "cap_02_02.png");
    }

    #[test]
    fn names_parse() {
        let v = parse_name("2067_03_05.png").unwrap();
        assert_eq!((v.name.as_str(), v.row, v.col), ("2067", 3, 5));
        let v = parse_name("my_scene_010_002.PNG").unwrap();
        assert_eq!((v.name.as_str(), v.row, v.col), ("my_scene", 10, 2));
        assert!(parse_name("2067_3_05.png").is_none());
        assert!(parse_name("_03_05.png").is_none());
        assert!(parse_name("2067_03_05.jpg").is_none());
        assert!(parse_name("input_Cam000.png").is_none());
        assert!(parse_name(".png").is_none());
    }
}
