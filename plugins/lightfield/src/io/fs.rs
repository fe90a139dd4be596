//! File-system helpers of the readers: opening regular files only, allocation that fails with an
//! error instead of an abort, bounded reads, and relative paths from files that must stay inside
//! their folder.

use crate::error::{LfError, Result};
use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// Allocates `n` default values, turning an allocation failure into an error instead of an abort.
///
/// Every page is written (and so committed) here: use it only for a buffer that is filled right
/// away, after the file has been checked to hold that much data. A light field's buffer of all
/// views is [`reserve`]d instead.
pub(crate) fn alloc<T: Clone + Default>(path: &Path, n: usize) -> Result<Vec<T>> {
    let mut v = reserve(path, n)?;
    v.resize(n, T::default());
    Ok(v)
}

/// An empty vector with room for `n` values, turning an allocation failure into an error instead
/// of an abort. Nothing is written, so the operating system commits no page until the vector is
/// extended.
pub(crate) fn reserve<T>(path: &Path, n: usize) -> Result<Vec<T>> {
    #[cfg(test)]
    super::test_util::note_reservation(n.saturating_mul(std::mem::size_of::<T>()));
    let mut v = Vec::new();
    if v.try_reserve_exact(n).is_err() {
        return Err(LfError::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::OutOfMemory,
                format!(
                    "cannot allocate {} bytes for the samples",
                    n as u128 * std::mem::size_of::<T>() as u128
                ),
            ),
        ));
    }
    Ok(v)
}

/// Opens a file for reading, refusing what is not a regular file (a folder, a FIFO, a socket,
/// a device) with an error that says what it is, before anything could block on it: a FIFO in
/// place of a view or a trace would otherwise hang the reader.
pub(crate) fn open_regular(path: &Path) -> Result<std::fs::File> {
    let meta = std::fs::metadata(path).map_err(|e| LfError::io(path, e))?;
    if !meta.is_file() {
        let what = file_kind(&meta);
        return Err(LfError::io(
            path,
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("is {what}, not a regular file"),
            ),
        ));
    }
    std::fs::File::open(path).map_err(|e| LfError::io(path, e))
}

/// [`open_regular`] and read the whole file as UTF-8 text.
pub(crate) fn read_regular_to_string(path: &Path) -> Result<String> {
    let mut text = String::new();
    open_regular(path)?
        .read_to_string(&mut text)
        .map_err(|e| LfError::io(path, e))?;
    Ok(text)
}

/// What kind of file system object `meta` describes, for messages.
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        return "a folder";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
    }
    "not a regular file"
}

/// Reads until `buf` is full or the end of the stream; returns the bytes read.
pub(crate) fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// Reads a whole (small) file, refusing files larger than `limit` bytes.
pub(crate) fn read_small_file(path: &Path, what: &str, limit: u64) -> Result<Vec<u8>> {
    let file = open_regular(path)?;
    let len = file.metadata().map_err(|e| LfError::io(path, e))?.len();
    if len > limit {
        return Err(LfError::TooLarge {
            path: path.to_path_buf(),
            what: what.into(),
            value: len,
            limit,
        });
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| LfError::io(path, e))?;
    Ok(bytes)
}

/// Checks that `rel` (from a file) is a relative path that stays inside its folder: no absolute
/// path, no drive or root, no `..`. Returns it as a path.
pub(crate) fn safe_relative_path(file: &Path, field: &str, rel: &str) -> Result<PathBuf> {
    let bad = |why: &str| {
        LfError::field(
            file,
            field,
            format!("a relative path inside the folder ({why}), found {rel:?}"),
        )
    };
    if rel.is_empty() {
        return Err(bad("empty"));
    }
    if rel.contains('\\') || rel.contains('\0') {
        return Err(bad("use `/` as separator"));
    }
    let p = Path::new(rel);
    let mut normal = 0;
    for c in p.components() {
        match c {
            Component::Normal(_) => normal += 1,
            Component::CurDir => {}
            Component::ParentDir => return Err(bad("`..` is not allowed")),
            Component::RootDir | Component::Prefix(_) => {
                return Err(bad("absolute paths are not allowed"));
            }
        }
    }
    if normal == 0 {
        return Err(bad("no file name"));
    }
    Ok(p.to_path_buf())
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use crate::test_support::TempDir;

    fn mkfifo(path: &Path) {
        let ok = std::process::Command::new("mkfifo")
            .arg(path)
            .status()
            .expect("mkfifo runs")
            .success();
        assert!(ok, "mkfifo {}", path.display());
    }

    /// A FIFO, a folder or a device where a file is expected is refused at once with what it
    /// is (reading a FIFO would block for ever).
    #[test]
    fn only_regular_files_are_opened() {
        let dir = TempDir::new("fs-special");
        let fifo = dir.join("trace.csv");
        mkfifo(&fifo);
        let e = crate::trace::read_pose_trace(&fifo)
            .unwrap_err()
            .to_string();
        assert!(e.contains("trace.csv") && e.contains("FIFO"), "{e}");
        let e = read_regular_to_string(dir.path()).unwrap_err().to_string();
        assert!(e.contains("a folder"), "{e}");
        let e = open_regular(Path::new("/dev/null"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/dev/null") && e.contains("a device"), "{e}");
        // A light field with a FIFO in place of a view fails instead of hanging.
        let lf =
            crate::test_support::two_depth_field(crate::AngularGrid::new(2, 2), 8, 4, 0.5, -0.5);
        let field = dir.join("field");
        crate::io::write_light_field(&field, &lf, crate::io::Format::Manifest, true).unwrap();
        let view = std::fs::read_dir(field.join("views"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.extension().is_some_and(|x| x == "png"))
            .expect("a PNG view");
        std::fs::remove_file(&view).unwrap();
        mkfifo(&view);
        let e = crate::io::read_light_field(&field).unwrap_err().to_string();
        assert!(e.contains("FIFO"), "{e}");
    }
}
