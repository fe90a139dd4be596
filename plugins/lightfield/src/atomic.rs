//! Atomic writes: outputs are written whole or not at all.
//!
//! A file is written to a temporary sibling (`NAME.tmp-PID-N`), flushed to disk and renamed over the
//! destination, so a reader never sees a half-written file and a crash leaves the old file intact.
//! Folders are assembled the same way: in a temporary sibling folder that is renamed into place.

use crate::error::{LfError, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A unique temporary sibling path of `path` (same folder, so the final rename is atomic).
pub fn temp_sibling(path: &Path) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!("{name}.tmp-{}-{n}", std::process::id()))
}

/// Writes `path` atomically with the bytes that `fill` writes into the given writer.
pub fn write_file_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| LfError::io(parent, e))?;
    }
    let tmp = temp_sibling(path);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(LfError::io(path, e));
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    write_file_with(path, |w| w.write_all(bytes))
}

/// Builds a folder atomically: `fill` writes into a fresh temporary sibling folder, which then
/// replaces `dir`.
///
/// An existing `dir` is only replaced when `overwrite` is set; otherwise the call fails before
/// anything is written, so inputs are never overwritten by accident.
pub fn write_dir_with(
    dir: &Path,
    overwrite: bool,
    fill: impl FnOnce(&Path) -> Result<()>,
) -> Result<()> {
    if dir.exists() && !overwrite {
        return Err(LfError::io(
            dir,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "output folder exists (pass --force / overwrite to replace it)",
            ),
        ));
    }
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| LfError::io(parent, e))?;
    }
    let tmp = temp_sibling(dir);
    std::fs::create_dir_all(&tmp).map_err(|e| LfError::io(&tmp, e))?;
    if let Err(e) = fill(&tmp) {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    if dir.exists() {
        let old = temp_sibling(dir);
        std::fs::rename(dir, &old).map_err(|e| LfError::io(dir, e))?;
        if let Err(e) = std::fs::rename(&tmp, dir) {
            let _ = std::fs::rename(&old, dir);
            return Err(LfError::io(dir, e));
        }
        let _ = std::fs::remove_dir_all(&old);
    } else {
        std::fs::rename(&tmp, dir).map_err(|e| LfError::io(dir, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fill_leaves_no_file_and_keeps_old() {
        let dir_scratch = crate::test_support::TempDir::new("atomic");
        let dir = dir_scratch.path().to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.bin");
        write_file(&p, b"old").unwrap();
        let r = write_file_with(&p, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter(|e| e.as_ref().unwrap().file_name() != "a.bin")
            .collect();
        assert!(leftovers.is_empty(), "temporary files left behind");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn dir_is_not_overwritten_without_permission() {
        let dir_scratch = crate::test_support::TempDir::new("atomic-dir");
        let dir = dir_scratch.path().to_path_buf();
        let _ = std::fs::remove_dir_all(&dir);
        write_dir_with(&dir, false, |d| write_file(&d.join("x"), b"1")).unwrap();
        assert!(write_dir_with(&dir, false, |d| write_file(&d.join("x"), b"2")).is_err());
        assert_eq!(std::fs::read(dir.join("x")).unwrap(), b"1");
        write_dir_with(&dir, true, |d| write_file(&d.join("x"), b"3")).unwrap();
        assert_eq!(std::fs::read(dir.join("x")).unwrap(), b"3");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
