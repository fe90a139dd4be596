//! Finding the OpenXR loader where distributions put it.
//!
//! bevy_mod_openxr opens the loader through the `openxr` crate by its unversioned name,
//! `libopenxr_loader.so`. Distributions ship that name only in their development package
//! (Debian and Ubuntu: `libopenxr-dev`); the runtime package (`libopenxr-loader1`) has just the
//! versioned `libopenxr_loader.so.1`. On such a system [`ensure_loader_findable`] links the
//! versioned file under the plain name in a private folder and runs the program again with that
//! folder first on `LD_LIBRARY_PATH` (the dynamic linker reads it only when a process starts),
//! so a user with a working runtime gets the headset without installing a -dev package.

use std::ffi::{OsStr, OsString};
use std::path::{Path, PathBuf};

/// The loader's unversioned file name, the one `openxr::Entry::load` opens.
pub const LOADER: &str = "libopenxr_loader.so";
/// Set in the environment of the re-run program (to the versioned loader's path), so that it
/// runs at most once again, and can say why.
pub const REEXEC_MARKER: &str = "LFVR_OPENXR_LOADER_LINKED";
/// Set in the environment of the re-run program when the link is in a folder of its own, made
/// for this run (no `XDG_RUNTIME_DIR`): [`LoaderNote::log`] removes it once the loader is open.
pub const LINK_DIR_MARKER: &str = "LFVR_OPENXR_LOADER_DIR";

/// Where the loader is, as the dynamic linker would find it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LoaderLookup {
    /// `libopenxr_loader.so` is findable: nothing to do.
    Unversioned(PathBuf),
    /// Only a versioned `libopenxr_loader.so.N` is (the runtime package without the -dev one).
    VersionedOnly(PathBuf),
    /// No loader at all: OpenXR cannot start (install the distribution's OpenXR loader, e.g.
    /// Debian's `libopenxr-loader1`, and a runtime).
    Missing,
}

/// Looks the loader up in the folders of `ld_library_path` (searched first by the dynamic
/// linker) and in `ldconfig -p`'s listing of the linker cache, preferring the unversioned name
/// anywhere. `is_file` tells whether a path exists (the file system in an app).
pub fn find_loader(
    ldconfig_listing: &str,
    ld_library_path: Option<&OsStr>,
    is_file: impl Fn(&Path) -> bool,
) -> LoaderLookup {
    let mut versioned: Option<PathBuf> = None;
    let mut consider = |path: PathBuf| -> Option<PathBuf> {
        let name = path.file_name()?.to_str()?.to_owned();
        if name == LOADER {
            return Some(path);
        }
        let is_versioned = name
            .strip_prefix(LOADER)
            .and_then(|rest| rest.strip_prefix('.'))
            .is_some_and(|v| !v.is_empty() && v.split('.').all(|n| n.parse::<u32>().is_ok()));
        if is_versioned && versioned.is_none() {
            versioned = Some(path);
        }
        None
    };
    for dir in ld_library_path
        .map(|p| std::env::split_paths(p).collect::<Vec<_>>())
        .unwrap_or_default()
    {
        let plain = dir.join(LOADER);
        if is_file(&plain) {
            return LoaderLookup::Unversioned(plain);
        }
        let v1 = dir.join(format!("{LOADER}.1"));
        if is_file(&v1) {
            consider(v1);
        }
    }
    // Lines such as `\tlibopenxr_loader.so.1 (libc6,x86-64) => /usr/lib/x86_64-linux-gnu/libopenxr_loader.so.1`.
    for line in ldconfig_listing.lines() {
        let Some((_, path)) = line.split_once("=>") else {
            continue;
        };
        let path = PathBuf::from(path.trim());
        // `(libc6,x86-64)`, `(libc6,AArch64)`: 64-bit libraries; `(libc6)`: 32-bit ones, which
        // a 64-bit program cannot load.
        let wide = line
            .split_once('(')
            .and_then(|(_, rest)| rest.split_once(')'))
            .is_some_and(|(flags, _)| flags.contains(','));
        if !line.trim_start().starts_with(LOADER)
            || wide != cfg!(target_pointer_width = "64")
            || !is_file(&path)
        {
            continue;
        }
        if let Some(plain) = consider(path) {
            return LoaderLookup::Unversioned(plain);
        }
    }
    versioned.map_or(LoaderLookup::Missing, LoaderLookup::VersionedOnly)
}

/// What [`ensure_loader_findable`] found, for the log once logging runs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LoaderNote {
    /// Findable as it is.
    Found,
    /// This process was re-run with the versioned loader linked under the plain name.
    Linked(String),
    /// No loader: OpenXR will report it unavailable, and the app falls back to the window.
    Missing,
    /// The loader is only versioned, and linking it or re-running failed (the reason).
    Failed(String),
}

impl LoaderNote {
    /// Logs [`Self::message`]: information when the loader was linked, a warning when there is
    /// none. In the re-run program, whose loader is open by now, it also removes the link's
    /// folder when it was made for this run.
    pub fn log(&self) {
        if let Self::Linked(_) = self
            && let Some(dir) = std::env::var_os(LINK_DIR_MARKER)
            && let Err(e) = std::fs::remove_dir_all(&dir)
        {
            bevy::log::debug!("cannot remove {}: {e}", Path::new(&dir).display());
        }
        if let Some(m) = self.message() {
            match self {
                Self::Linked(_) => bevy::log::info!("{m}"),
                _ => bevy::log::warn!("{m}"),
            }
        }
    }

    /// The line to log, if any.
    pub fn message(&self) -> Option<String> {
        match self {
            Self::Found => None,
            Self::Linked(path) => Some(format!(
                "OpenXR loader: only {path} is installed (no {LOADER}, which comes with the -dev \
                 package); linked it under the plain name for bevy_mod_openxr"
            )),
            Self::Missing => Some(format!(
                "no OpenXR loader ({LOADER} or {LOADER}.1) is installed: install the \
                 distribution's OpenXR loader (Debian/Ubuntu: libopenxr-loader1) and a runtime \
                 (e.g. Monado, SteamVR)"
            )),
            Self::Failed(why) => Some(format!(
                "OpenXR loader: only a versioned loader is installed, and linking it failed \
                 ({why}); install libopenxr-dev or link {LOADER} yourself"
            )),
        }
    }
}

/// Makes `libopenxr_loader.so` findable before bevy_mod_openxr looks for it (see the module
/// docs): returns at once when it already is (or when this process is the re-run one); with
/// only a versioned loader, links it in a private folder and runs this program again with that
/// folder on `LD_LIBRARY_PATH`, which does not return unless the re-run cannot start.
pub fn ensure_loader_findable() -> LoaderNote {
    if let Some(path) = std::env::var_os(REEXEC_MARKER) {
        return LoaderNote::Linked(path.to_string_lossy().into_owned());
    }
    if !cfg!(target_os = "linux") {
        return LoaderNote::Found;
    }
    let listing = ["/sbin/ldconfig", "ldconfig"]
        .iter()
        .find_map(|cmd| std::process::Command::new(cmd).arg("-p").output().ok())
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default();
    let lib_path = std::env::var_os("LD_LIBRARY_PATH");
    match find_loader(&listing, lib_path.as_deref(), Path::is_file) {
        LoaderLookup::Unversioned(_) => LoaderNote::Found,
        LoaderLookup::Missing => LoaderNote::Missing,
        LoaderLookup::VersionedOnly(versioned) => match link_and_rerun(&versioned, lib_path) {
            Ok(never) => match never {},
            Err(why) => LoaderNote::Failed(why),
        },
    }
}

/// Links `versioned` as `LOADER` in a private folder and re-runs this program with it on
/// `LD_LIBRARY_PATH`; only returns on failure. The folder is in `XDG_RUNTIME_DIR` (the user's
/// own, by the XDG specification) when it is set; else a new folder that only this user can
/// open, with a random name (a predictable name in the shared temporary folder could be made
/// first by another user, with a loader of theirs in it), removed by the re-run program.
fn link_and_rerun(
    versioned: &Path,
    lib_path: Option<OsString>,
) -> Result<std::convert::Infallible, String> {
    let runtime = std::env::var_os("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .filter(|p| p.is_dir());
    let (dir, own_dir) = match runtime {
        Some(base) => {
            let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
            let dir = base.join(format!("lfvr-openxr-loader-{user}"));
            std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            (dir, false)
        }
        None => {
            let dir = tempfile::Builder::new()
                .prefix("lfvr-openxr-loader-")
                .tempdir()
                .map_err(|e| format!("a private temporary folder: {e}"))?;
            (dir.keep(), true)
        }
    };
    let link = dir.join(LOADER);
    if std::fs::read_link(&link).ok().as_deref() != Some(versioned) {
        let _ = std::fs::remove_file(&link);
        #[cfg(unix)]
        std::os::unix::fs::symlink(versioned, &link)
            .map_err(|e| format!("{}: {e}", link.display()))?;
    }
    let mut paths = vec![dir.clone()];
    paths.extend(lib_path.iter().flat_map(std::env::split_paths));
    let joined = std::env::join_paths(paths).map_err(|e| e.to_string())?;
    let exe = std::env::current_exe().map_err(|e| format!("this program's path: {e}"))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(std::env::args_os().skip(1))
        .env("LD_LIBRARY_PATH", joined)
        .env(REEXEC_MARKER, versioned);
    if own_dir {
        cmd.env(LINK_DIR_MARKER, &dir);
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let e = cmd.exec();
        Err(format!("re-running the program: {e}"))
    }
    #[cfg(not(unix))]
    {
        let _ = cmd;
        Err("re-running needs a Unix system".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LISTING: &str = "\
1234 libs found in cache `/etc/ld.so.cache'
\tlibopenxr_loader.so.1 (libc6) => /usr/lib/i386-linux-gnu/libopenxr_loader.so.1
\tlibopenxr_loader.so.1 (libc6,x86-64) => /usr/lib/x86_64-linux-gnu/libopenxr_loader.so.1
\tlibopenxr_loader_extra.so (libc6,x86-64) => /usr/lib/x86_64-linux-gnu/libopenxr_loader_extra.so
\tlibm.so.6 (libc6,x86-64) => /usr/lib/x86_64-linux-gnu/libm.so.6
";

    #[cfg(target_pointer_width = "64")]
    #[test]
    fn the_runtime_package_alone_is_found_by_its_versioned_name() {
        let all = |_: &Path| true;
        assert_eq!(
            find_loader(LISTING, None, all),
            LoaderLookup::VersionedOnly("/usr/lib/x86_64-linux-gnu/libopenxr_loader.so.1".into())
        );
        // With the -dev package's plain name as well, nothing needs doing.
        let dev = format!(
            "{LISTING}\tlibopenxr_loader.so (libc6,x86-64) => /usr/lib/x86_64-linux-gnu/libopenxr_loader.so\n"
        );
        assert_eq!(
            find_loader(&dev, None, all),
            LoaderLookup::Unversioned("/usr/lib/x86_64-linux-gnu/libopenxr_loader.so".into())
        );
        // A listed file that is not there does not count; neither do similar names.
        assert_eq!(find_loader(LISTING, None, |_| false), LoaderLookup::Missing);
        assert_eq!(
            find_loader("\tlibm.so.6 (libc6,x86-64) => /lib/libm.so.6\n", None, all),
            LoaderLookup::Missing
        );
    }

    #[test]
    fn ld_library_path_comes_first() {
        let path = std::env::join_paths(["/opt/xr/lib", "/other"]).unwrap();
        let only = |want: &'static str| move |p: &Path| p == Path::new(want);
        assert_eq!(
            find_loader(
                LISTING,
                Some(&path),
                only("/opt/xr/lib/libopenxr_loader.so")
            ),
            LoaderLookup::Unversioned("/opt/xr/lib/libopenxr_loader.so".into())
        );
        assert_eq!(
            find_loader("", Some(&path), only("/other/libopenxr_loader.so.1")),
            LoaderLookup::VersionedOnly("/other/libopenxr_loader.so.1".into())
        );
    }

    #[test]
    fn every_outcome_but_found_is_explained() {
        assert_eq!(LoaderNote::Found.message(), None);
        assert!(
            LoaderNote::Missing
                .message()
                .unwrap()
                .contains("libopenxr-loader1")
        );
        assert!(
            LoaderNote::Linked("/x/libopenxr_loader.so.1".into())
                .message()
                .unwrap()
                .contains("/x/libopenxr_loader.so.1")
        );
    }
}
