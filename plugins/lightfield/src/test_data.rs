//! Where the tests find third-party data (real captures, MPEG camera files).
//!
//! The repository holds no third-party data: every test that can runs on generated data and on
//! the built-in rigs ([`crate::mpeg::rig`]). The few tests that check behaviour on real files
//! (the Lytro Illum capture, MPEG's own camera files) take the folder that holds them from one
//! environment variable, [`TEST_DATA_ENV`]:
//!
//! ```text
//! LFVR_TEST_DATA=/path/to/data cargo test --workspace
//! ```
//!
//! where `/path/to/data` (an absolute path) contains `lytro_2067/` (a 9 x 9 Lytro folder, `2067_RR_CC.png`) and
//! `mpeg_cameras/` (`TechnicolorMuseum.json`, `TechnicolorHijack.json`, `ClassroomVideo.json`
//! and `tmiv_ctc/{A01,B01,C01,D01,J01}.json`). Unset, those tests print a line saying they were
//! skipped and pass; set, a missing file fails them, so a broken data setup cannot pass
//! silently.

use std::path::PathBuf;

/// The environment variable naming the folder of third-party test data.
pub const TEST_DATA_ENV: &str = "LFVR_TEST_DATA";

/// The path of `rel` (e.g. `"mpeg_cameras/TechnicolorMuseum.json"`) inside the folder that
/// [`TEST_DATA_ENV`] names, or `None` when the variable is unset or empty. `None` also prints
/// one `skipped:` line on the process's stderr (not captured by the test harness) naming the
/// test (the current thread's name, which is the test's under the standard harness) and what it
/// needs.
///
/// For tests only.
///
/// # Panics
///
/// When the variable is set but is not an absolute path, or `rel` does not exist inside it: a
/// test that was asked to run on real data must not pass without it.
pub fn real_data(rel: &str) -> Option<PathBuf> {
    let root = std::env::var_os(TEST_DATA_ENV).filter(|v| !v.is_empty());
    let Some(root) = root else {
        let thread = std::thread::current();
        let test = thread.name().unwrap_or("a test");
        // Straight to the process's stderr, past the test harness's capture, so the skip shows
        // in every run's log.
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr().lock(),
            "skipped: the {rel} case of {test} (set {TEST_DATA_ENV} to the folder that holds \
             {rel} to run it)"
        );
        return None;
    };
    let root = PathBuf::from(root);
    assert!(
        root.is_absolute(),
        "{TEST_DATA_ENV} must be an absolute path (each crate's tests run in its own folder), \
         got {}",
        root.display()
    );
    let path = root.join(rel);
    assert!(
        path.exists(),
        "{TEST_DATA_ENV} is set, but {} does not exist: point {TEST_DATA_ENV} at the folder \
         that holds {rel}",
        path.display()
    );
    Some(path)
}
