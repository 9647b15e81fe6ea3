//! Helpers shared by the test binaries that read their own process's memory.

/// Resident memory of this process [bytes] (Linux).
pub fn rss_bytes() -> usize {
    let s = std::fs::read_to_string("/proc/self/statm").unwrap();
    let pages: usize = s.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}
