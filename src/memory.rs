//! Transparent huge pages for the Cholesky factor, and software prefetch
//! for the passes that stream it.
//!
//! A step at 256² reads its 105 MB factor ten times (forward and back
//! substitutions). With 4 KiB pages every 4 KiB of it is a TLB entry, of
//! which a few thousand fit, so each pass walks page tables as it streams.
//! Linux backs memory with 2 MiB pages only where a program asks
//! (`/sys/kernel/mm/transparent_hugepage/enabled` is `madvise` on Debian's
//! kernels); [`advise_huge_pages`] asks for one buffer, the factor, which
//! cut the assembly, factorisation and solve of a 256² step by about 4 %
//! (less at 128² and 512²); asking for every allocation (glibc's
//! `glibc.malloc.hugetlb=1`) gained no more. `vepic bench --timing
//! --resolutions 128,256,512` prints that time per resolution.

/// Asks the kernel to back the whole 2 MiB regions inside `v` with huge
/// pages from their next page fault on (best before the buffer is first
/// written: `vec![0.0; n]` maps untouched zero pages). Only a hint: where
/// the kernel has no huge pages to give, or is not Linux, nothing changes,
/// and the contents are never affected.
pub fn advise_huge_pages<T>(v: &[T]) {
    #[cfg(target_os = "linux")]
    if let Some((first, len)) = huge_regions(v.as_ptr() as usize, std::mem::size_of_val(v)) {
        // SAFETY: the range lies inside `v`'s allocation, and MADV_HUGEPAGE
        // changes how pages are backed, never their contents; its result is
        // only a hint's, so it is ignored.
        unsafe {
            libc::madvise(first as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = v;
}

/// Asks for the cache lines of `v` in the byte range `bytes` (no effect
/// on anything but timing; nothing off x86-64).
#[inline]
pub fn prefetch<T>(v: &[T], bytes: std::ops::Range<usize>) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let base = v.as_ptr().cast::<i8>();
        let end = bytes.end.min(std::mem::size_of_val(v));
        for byte in (bytes.start & !63..end).step_by(64) {
            // SAFETY: a prefetch is a hint that never faults or changes
            // memory; the address stays inside `v` (`bytes` is cut to its
            // length and its start rounded down to a line).
            unsafe { _mm_prefetch::<_MM_HINT_T0>(base.wrapping_add(byte)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (v, bytes);
}

/// The size of a huge page on x86-64 and most arm64 kernels.
const HUGE_PAGE: usize = 2 << 20;

/// The whole huge pages inside the bytes `start .. start + len`: their
/// first address and length, or `None` where no whole one fits (a huge
/// page straddling the buffer's ends would take in memory that is not
/// its own).
fn huge_regions(start: usize, len: usize) -> Option<(usize, usize)> {
    let first = start.next_multiple_of(HUGE_PAGE);
    let last = (start + len) / HUGE_PAGE * HUGE_PAGE;
    (last > first).then(|| (first, last - first))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_whole_huge_pages_inside_the_buffer_are_advised() {
        const M: usize = HUGE_PAGE;
        // aligned at both ends: all of it
        assert_eq!(huge_regions(4 * M, 3 * M), Some((4 * M, 3 * M)));
        // unaligned: rounded inwards at both ends
        assert_eq!(huge_regions(4 * M + 8, 3 * M), Some((5 * M, 2 * M)));
        assert_eq!(huge_regions(4 * M - 8, 2 * M + 16), Some((4 * M, 2 * M)));
        // no whole huge page inside
        assert_eq!(huge_regions(4 * M + 8, 2 * M - 16), None);
        assert_eq!(huge_regions(4 * M, M - 1), None);
        assert_eq!(huge_regions(12_345, 0), None);
        // a buffer advised keeps its contents
        let v: Vec<f64> = (0..(3 * M / 8)).map(|i| i as f64).collect();
        advise_huge_pages(&v);
        assert!(v.iter().enumerate().all(|(i, &x)| x == i as f64));
    }
}
