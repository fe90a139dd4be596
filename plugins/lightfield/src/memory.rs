//! The machine's free memory, so that work too large for it is refused with a clear error
//! before anything is allocated, instead of an abort ("memory allocation failed") half-way.

use crate::error::{LfError, Result};

/// Bytes of memory available to new allocations: `MemAvailable` of `/proc/meminfo` on Linux;
/// `None` where the system does not say.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    parse_meminfo(&text)
}

fn parse_meminfo(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut parts = line["MemAvailable:".len()..].split_whitespace();
    let value: u64 = parts.next()?.parse().ok()?;
    match parts.next() {
        Some("kB") => value.checked_mul(1024),
        None => Some(value),
        Some(_) => None,
    }
}

/// A byte count for messages: `25.8 GB`, `512.0 MB`, `4.0 kB` (powers of 1000).
pub fn format_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    match bytes {
        0..1_000 => format!("{bytes} B"),
        1_000..1_000_000 => format!("{:.1} kB", b / 1e3),
        1_000_000..1_000_000_000 => format!("{:.1} MB", b / 1e6),
        _ => format!("{:.1} GB", b / 1e9),
    }
}

/// Fails when `what` needs more than the memory available now (nothing is checked where the
/// system does not report it).
pub fn ensure_available(what: &str, bytes: u64) -> Result<()> {
    check(what, bytes, available_bytes())
}

fn check(what: &str, bytes: u64, available: Option<u64>) -> Result<()> {
    match available {
        Some(free) if bytes > free => Err(LfError::Invalid(format!(
            "{what} needs about {} of memory, but {} is available: choose a smaller size, fewer \
             views or a lower scale",
            format_bytes(bytes),
            format_bytes(free)
        ))),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meminfo_is_read_in_kibibytes() {
        let text = "MemTotal:       24576000 kB\nMemFree:  100 kB\nMemAvailable:   24228012 kB\n";
        assert_eq!(parse_meminfo(text), Some(24_228_012 * 1024));
        assert_eq!(parse_meminfo("MemTotal: 5 kB\n"), None);
        assert_eq!(parse_meminfo("MemAvailable: x kB\n"), None);
    }

    #[test]
    fn work_past_the_free_memory_is_refused_with_both_sizes() {
        let e = check(
            "rendering 16x16 views",
            103_079_215_104,
            Some(24_000_000_000),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("rendering 16x16 views needs about 103.1 GB"),
            "{e}"
        );
        assert!(e.contains("24.0 GB is available"), "{e}");
        assert!(check("x", 10, Some(10)).is_ok());
        assert!(check("x", u64::MAX, None).is_ok());
        assert_eq!(format_bytes(999), "999 B");
        assert_eq!(format_bytes(512_000_000), "512.0 MB");
    }
}
