//! Atomic writes: outputs are written whole or not at all.
//!
//! A file is written to a temporary sibling (`NAME.tmp-XXXXXX`, created by the `tempfile` crate),
//! flushed to disk and renamed over the destination, so a reader never sees a half-written file
//! and a crash leaves the old file intact. Folders are assembled the same way: in a temporary
//! sibling folder that is renamed into place.
//!
//! Temporaries are removed when the write fails or unwinds (the `tempfile` guards). A signal such
//! as Ctrl-C ends the process without running destructors, so every live temporary is also
//! registered here: a signal handler calls [`remove_unfinished`] before it exits (the `lfvr` CLI
//! does so for SIGINT, SIGTERM and SIGHUP). The final renames run under the registry's lock, so
//! the handler never interrupts a replacement half-way.

use crate::error::{LfError, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// The temporaries being written now (files and folders).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn live() -> MutexGuard<'static, Vec<PathBuf>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

fn unregister(list: &mut Vec<PathBuf>, path: &Path) {
    if let Some(i) = list.iter().position(|p| p == path) {
        list.swap_remove(i);
    }
}

/// A temporary (a `tempfile` guard) that stays in the registry for as long as it lives. The
/// fields drop in order: the temporary is removed before it leaves the registry.
struct Live<T> {
    temp: T,
    path: PathBuf,
}

impl<T> Live<Option<T>> {
    /// Makes a temporary with `make` (which also creates the folder it goes in) and registers
    /// it, all under the registry's lock. So once a signal handler holds the lock, no new
    /// temporary can appear (nor a removed temporary folder be made again to hold one) while it
    /// removes those listed.
    fn create(make: impl FnOnce() -> Result<T>, path_of: impl FnOnce(&T) -> &Path) -> Result<Self> {
        let mut list = live();
        let temp = make()?;
        let path = path_of(&temp).to_path_buf();
        list.push(path.clone());
        Ok(Self {
            temp: Some(temp),
            path,
        })
    }
}

impl<T> Drop for Live<T> {
    fn drop(&mut self) {
        unregister(&mut live(), &self.path);
    }
}

/// Removes every temporary file and folder that a write in progress has not yet renamed into
/// place, and returns how many there were. Meant for a signal handler that exits right after:
/// the registry stays locked, so no write in progress can rename a temporary afterwards (and one
/// renaming now finishes first).
pub fn remove_unfinished() -> usize {
    let list = live();
    let removed = remove_all(&list);
    std::mem::forget(list);
    removed
}

/// Removes the files and folders listed, returning how many outputs were there: a temporary
/// inside another listed temporary (a file being written into a dataset's temporary folder)
/// goes with it and is not counted again.
fn remove_all(paths: &[PathBuf]) -> usize {
    paths
        .iter()
        .filter(|path| {
            !paths
                .iter()
                .any(|outer| outer != *path && path.starts_with(outer))
        })
        .filter(|path| {
            if path.is_dir() {
                // A writer that does not go through this module (a plain `File::create`
                // into the folder) can make one removal meet a new entry: try again.
                (0..8).any(|_| std::fs::remove_dir_all(path).is_ok() || !path.exists())
            } else {
                std::fs::remove_file(path).is_ok()
            }
        })
        .count()
}

/// What kind of thing `path` is, when it is neither a regular file nor a folder (nor absent):
/// outputs never replace devices, FIFOs or sockets, even when asked to overwrite (a rename
/// over `/dev/null` would replace the device with a file).
fn special_kind(path: &Path) -> Option<&'static str> {
    let meta = std::fs::metadata(path).ok()?;
    let t = meta.file_type();
    if t.is_file() || t.is_dir() {
        return None;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return Some("a character device");
        }
        if t.is_block_device() {
            return Some("a block device");
        }
        if t.is_fifo() {
            return Some("a FIFO");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a regular file or folder")
}

fn refuse(path: &Path, kind: std::io::ErrorKind, why: String) -> LfError {
    LfError::io(path, std::io::Error::new(kind, why))
}

/// Checks an output path before anything is written: not a device, FIFO or socket, a file
/// name that does not end in `/`, and a parent that is a folder (or can be made one).
fn check_output(path: &Path, file: bool) -> Result<()> {
    use std::io::ErrorKind;
    if let Some(kind) = special_kind(path) {
        return Err(refuse(
            path,
            ErrorKind::InvalidInput,
            format!("is {kind}: outputs are written as regular files and folders only"),
        ));
    }
    if file && path.as_os_str().to_string_lossy().ends_with('/') {
        return Err(refuse(
            path,
            ErrorKind::InvalidInput,
            "names a folder (it ends with `/`): an output file needs a file name".into(),
        ));
    }
    if file && path.is_dir() {
        return Err(refuse(
            path,
            ErrorKind::InvalidInput,
            "is a folder: an output file needs a file name".into(),
        ));
    }
    // The nearest existing ancestor must be a folder (one look at each: a folder removed
    // meanwhile is absent, not "not a folder").
    let mut at = path.parent();
    while let Some(p) = at.filter(|p| !p.as_os_str().is_empty()) {
        match std::fs::metadata(p) {
            Ok(meta) if meta.is_dir() => break,
            Ok(_) => {
                return Err(refuse(
                    path,
                    ErrorKind::InvalidInput,
                    format!(
                        "{} is not a folder, so nothing can be written inside it",
                        p.display()
                    ),
                ));
            }
            Err(_) => at = p.parent(),
        }
    }
    Ok(())
}

/// A `tempfile` builder for an output's temporary: `tempfile` makes its files readable by
/// their owner only (0600), but an output keeps the permissions any new file gets (0666 or
/// 0777 less the umask), so that datasets stay readable by the tools and users they are for.
fn temp_builder(prefix: &str, folder: bool) -> tempfile::Builder<'_, 'static> {
    let mut b = tempfile::Builder::new();
    b.prefix(prefix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(if folder {
            0o777
        } else {
            0o666
        }));
    }
    #[cfg(not(unix))]
    let _ = folder;
    b
}

/// The folder a temporary sibling of `path` goes in, created if needed, and `path`'s file name.
fn sibling_parts(path: &Path) -> Result<(PathBuf, String)> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| LfError::io(&parent, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    Ok((parent, format!("{name}.tmp-")))
}

/// Writes `path` atomically with the bytes that `fill` writes into the given writer.
pub fn write_file_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    check_output(path, true)?;
    let mut tmp = Live::create(
        || {
            let (parent, prefix) = sibling_parts(path)?;
            temp_builder(&prefix, false)
                .tempfile_in(&parent)
                .map_err(|e| LfError::io(path, e))
        },
        |f| f.path(),
    )?;
    let path_tmp = tmp.path.clone();
    let file = tmp.temp.as_ref().expect("set above");
    let result = (|| {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file.as_file());
        fill(&mut w)?;
        w.flush()?;
        drop(w);
        file.as_file().sync_all()
    })();
    if let Err(e) = result {
        return Err(LfError::io(path, e));
    }
    let file = tmp.temp.take().expect("set above");
    let mut list = live();
    if let Err(e) = file.persist(path) {
        drop(list);
        return Err(LfError::io(path, e.error));
    }
    unregister(&mut list, &path_tmp);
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
    check_output(dir, false)?;
    if dir.exists() && !overwrite {
        return Err(LfError::io(
            dir,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "output folder exists (pass --force / overwrite to replace it)",
            ),
        ));
    }
    let temp_dir = || {
        let (parent, prefix) = sibling_parts(dir)?;
        temp_builder(&prefix, true)
            .tempdir_in(&parent)
            .map_err(|e| LfError::io(dir, e))
    };
    let mut tmp = Live::create(temp_dir, |d| d.path())?;
    let new_path = tmp.path.clone();
    fill(&new_path)?;
    let new = tmp.temp.take().expect("set above").keep();
    // From here the new folder is no longer removed on drop; the registry still lists it.
    let mut list = live();
    if dir.exists() {
        // The old output moves into a holder folder of its own, the new folder takes its place,
        // and only then is the old one removed.
        let holder = temp_dir()?.keep();
        list.push(holder.clone());
        let moved = std::fs::rename(dir, holder.join("old"));
        let placed = moved.and_then(|()| {
            std::fs::rename(&new, dir).inspect_err(|_| {
                let _ = std::fs::rename(holder.join("old"), dir);
            })
        });
        unregister(&mut list, &new_path);
        drop(list);
        if let Err(e) = placed {
            let _ = std::fs::remove_dir_all(&new);
            let _ = std::fs::remove_dir_all(&holder);
            unregister(&mut live(), &holder);
            return Err(LfError::io(dir, e));
        }
        let _ = std::fs::remove_dir_all(&holder);
        unregister(&mut live(), &holder);
    } else {
        let placed = std::fs::rename(&new, dir);
        unregister(&mut list, &new_path);
        drop(list);
        if let Err(e) = placed {
            let _ = std::fs::remove_dir_all(&new);
            return Err(LfError::io(dir, e));
        }
    }
    Ok(())
}

/// One output of [`write_together`]: its destination and the writer that writes it to the
/// path it is given.
pub type Output<'a, E> = (PathBuf, Box<dyn FnOnce(&Path) -> Result<(), E> + 'a>);

/// Writes several files so that they land together or not at all (a command's image, depth
/// map and mask, say).
///
/// Each writer writes its file to a staging path with the destination's file name (so writers
/// that go by the extension work unchanged) in a temporary folder beside the destination. Only
/// when every writer has succeeded are the files renamed into place, under the registry's lock;
/// on an error, or a signal, the staging folders are removed and no destination is touched.
pub fn write_together<E: From<LfError>>(outputs: Vec<Output<'_, E>>) -> Result<(), E> {
    for (path, _) in &outputs {
        check_output(path, true)?;
    }
    let mut staged = Vec::with_capacity(outputs.len());
    for (path, write) in outputs {
        let stage = Live::create(
            || {
                let (parent, prefix) = sibling_parts(&path)?;
                temp_builder(&prefix, true)
                    .tempdir_in(&parent)
                    .map_err(|e| LfError::io(&path, e))
            },
            |d| d.path(),
        )?;
        let stage_path = stage.path.clone();
        let file = stage_path.join(path.file_name().unwrap_or_else(|| "out".as_ref()));
        write(&file)?;
        staged.push((path, file, stage));
    }
    let list = live();
    for (path, file, _) in &staged {
        std::fs::rename(file, path).map_err(|e| LfError::io(path, e))?;
    }
    drop(list);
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

    /// What a signal handler sees mid-write: the temporaries of the writes in progress are
    /// listed, and removing them (as `remove_unfinished` does) leaves neither a temporary nor
    /// an output; after a write ends, nothing of it is listed.
    #[test]
    fn unfinished_temporaries_are_listed_until_renamed() {
        let scratch = crate::test_support::TempDir::new("atomic-live");
        let mine = |list: &[PathBuf]| -> Vec<PathBuf> {
            // Other tests write concurrently: only this folder's temporaries count.
            list.iter()
                .filter(|p| p.starts_with(scratch.path()))
                .cloned()
                .collect()
        };
        let file = scratch.join("a.bin");
        let r = write_file_with(&file, |w| {
            w.write_all(b"partial")?;
            let listed = mine(&live());
            assert_eq!(listed.len(), 1);
            assert!(listed[0].is_file());
            assert_eq!(remove_all(&listed), 1);
            Ok(())
        });
        assert!(
            r.is_err(),
            "the temporary was removed, so nothing can be renamed"
        );
        assert!(!file.exists());
        let folder = scratch.join("out");
        write_dir_with(&folder, false, |tmp| {
            write_file(&tmp.join("x"), b"1")?;
            let listed = mine(&live());
            assert_eq!(listed, vec![tmp.to_path_buf()]);
            Ok(())
        })
        .unwrap();
        // Replacing keeps the old folder aside under a listed holder until the new one is in.
        write_dir_with(&folder, true, |tmp| write_file(&tmp.join("x"), b"2")).unwrap();
        assert_eq!(std::fs::read(folder.join("x")).unwrap(), b"2");
        assert!(mine(&live()).is_empty());
        let names: Vec<_> = std::fs::read_dir(scratch.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("out")], "leftovers");
    }

    /// While a signal handler holds the registry (as `remove_unfinished` does until the process
    /// exits), a write that starts cannot make its temporary, nor make a removed temporary
    /// folder again to hold it; and a file inside a listed folder counts with the folder.
    #[test]
    fn no_temporary_appears_while_the_handler_removes() {
        let scratch = crate::test_support::TempDir::new("atomic-handler");
        let folder = scratch.join("ds.tmp-x");
        std::fs::create_dir_all(&folder).unwrap();
        let inner = folder.join("v0.yuv.tmp-y");
        std::fs::write(&inner, b"partial").unwrap();
        let list = live();
        let writer = {
            let file = folder.join("v1.yuv");
            std::thread::spawn(move || write_file(&file, b"view"))
        };
        assert_eq!(remove_all(&[folder.clone(), inner]), 1);
        std::thread::sleep(std::time::Duration::from_millis(100));
        assert!(
            !folder.exists(),
            "a write made the removed folder again while the registry was held"
        );
        drop(list);
        // Released (which a handler never does), the write goes on as usual, whether it
        // checked its folder before, during or after the removal.
        writer.join().unwrap().unwrap();
        assert_eq!(std::fs::read(folder.join("v1.yuv")).unwrap(), b"view");
    }

    /// Devices, FIFOs, folder-like file names and paths under a file are refused before
    /// anything is written; `/dev/null` stays a device.
    #[test]
    fn special_outputs_are_refused_and_kept() {
        let scratch = crate::test_support::TempDir::new("atomic-special");
        let null = Path::new("/dev/null");
        if null.exists() {
            let e = write_file(null, b"x").unwrap_err().to_string();
            assert!(e.contains("/dev/null: is a character device"), "{e}");
            let e = write_dir_with(null, true, |_| Ok(()))
                .unwrap_err()
                .to_string();
            assert!(e.contains("character device"), "{e}");
            #[cfg(unix)]
            {
                use std::os::unix::fs::FileTypeExt;
                assert!(
                    std::fs::metadata(null)
                        .unwrap()
                        .file_type()
                        .is_char_device()
                );
            }
            let e = write_file(&null.join("x.png"), b"x")
                .unwrap_err()
                .to_string();
            assert!(e.contains("/dev/null is not a folder"), "{e}");
        }
        let e = write_file(
            Path::new(&format!("{}/out.png/", scratch.path().display())),
            b"x",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("ends with `/`"), "{e}");
        let e = write_file(scratch.path(), b"x").unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        let file = scratch.join("plain");
        write_file(&file, b"1").unwrap();
        let e = write_file(&file.join("deeper").join("x"), b"x")
            .unwrap_err()
            .to_string();
        assert!(e.contains("plain is not a folder"), "{e}");
        #[cfg(unix)]
        {
            let fifo = scratch.join("fifo");
            let made = std::process::Command::new("mkfifo").arg(&fifo).status();
            if made.is_ok_and(|s| s.success()) {
                let e = write_file(&fifo, b"x").unwrap_err().to_string();
                assert!(e.contains("is a FIFO"), "{e}");
                use std::os::unix::fs::FileTypeExt;
                assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
            }
        }
    }

    /// Outputs written together land together: a failing writer leaves every destination as
    /// it was (the old contents kept, no new file, no staging folder).
    #[test]
    fn outputs_written_together_land_together() {
        let scratch = crate::test_support::TempDir::new("atomic-together");
        let (a, b) = (scratch.join("a.txt"), scratch.join("b.txt"));
        write_file(&a, b"old a").unwrap();
        let outputs: Vec<Output<'_, LfError>> = vec![
            (a.clone(), Box::new(|p: &Path| write_file(p, b"new a"))),
            (
                b.clone(),
                Box::new(|_: &Path| Err(LfError::Invalid("the second writer fails".into()))),
            ),
        ];
        let e = write_together(outputs).unwrap_err();
        assert!(e.to_string().contains("second writer"));
        assert_eq!(std::fs::read(&a).unwrap(), b"old a");
        assert!(!b.exists());
        let names = |dir: &Path| -> Vec<String> {
            let mut n: Vec<String> = std::fs::read_dir(dir)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            n.sort();
            n
        };
        assert_eq!(names(scratch.path()), ["a.txt"]);
        let outputs: Vec<Output<'_, LfError>> = vec![
            (a.clone(), Box::new(|p: &Path| write_file(p, b"new a"))),
            (b.clone(), Box::new(|p: &Path| write_file(p, b"new b"))),
        ];
        write_together(outputs).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), b"new a");
        assert_eq!(std::fs::read(&b).unwrap(), b"new b");
        assert_eq!(names(scratch.path()), ["a.txt", "b.txt"]);
    }

    /// Outputs get the permissions a plain `File::create` / `create_dir` gives (umask applied),
    /// not the owner-only ones of temporary files.
    #[cfg(unix)]
    #[test]
    fn outputs_get_ordinary_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let scratch = crate::test_support::TempDir::new("atomic-mode");
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        let plain = scratch.join("plain");
        std::fs::File::create(&plain).unwrap();
        let plain_dir = scratch.join("plain-dir");
        std::fs::create_dir(&plain_dir).unwrap();
        let out = scratch.join("out.bin");
        write_file(&out, b"x").unwrap();
        assert_eq!(mode(&out), mode(&plain));
        let folder = scratch.join("folder");
        write_dir_with(&folder, false, |d| write_file(&d.join("x"), b"1")).unwrap();
        assert_eq!(mode(&folder), mode(&plain_dir));
        assert_eq!(mode(&folder.join("x")), mode(&plain));
        let together = scratch.join("t.bin");
        let outputs: Vec<Output<'_, LfError>> =
            vec![(together.clone(), Box::new(|p: &Path| write_file(p, b"t")))];
        write_together(outputs).unwrap();
        assert_eq!(mode(&together), mode(&plain));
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
