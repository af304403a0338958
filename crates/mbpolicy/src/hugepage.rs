//! Large search arrays in transparent huge pages, where the OS offers them.
//!
//! Why: a decision in a database of millions of points touches a few dozen tree nodes and
//! leaves scattered over some hundred megabytes, and with 4 KiB pages most of those touches
//! also miss the TLB; in 2 MiB pages the whole index is a few hundred TLB entries. Linux's
//! default policy (`transparent_hugepage=madvise`) gives huge pages only to memory that asks
//! for them, so the index's arrays ask before they are first written. Measured against a
//! copy in ordinary pages, in alternating rounds: 1-10 % off a 2 000 000-point GG decision,
//! nothing off LG.
//!
//! This changes nothing but where the bytes live: on other systems, for small arrays, or
//! when the kernel refuses, the copy is an ordinary `Vec`.

/// Arrays smaller than this stay as they are: they span too few huge pages to matter.
const MIN_BYTES: usize = 4 << 20;

/// Huge page size on x86-64 and aarch64 Linux (the kernel ignores the advice elsewhere).
#[cfg(target_os = "linux")]
const HUGE_PAGE: usize = 2 << 20;

/// `v` moved into memory advised for transparent huge pages, when it is large enough (else
/// `v` itself). The contents are unchanged.
pub(crate) fn in_huge_pages<T: Copy>(v: Vec<T>) -> Vec<T> {
    match advised_with_capacity(v.len()) {
        Some(mut out) => {
            out.extend_from_slice(&v);
            out
        }
        None => v,
    }
}

/// `n` copies of `value` in memory advised for transparent huge pages when large enough:
/// written once, where building the vector first and then moving it writes it twice.
pub(crate) fn filled_in_huge_pages<T: Copy>(value: T, n: usize) -> Vec<T> {
    let mut out = advised_with_capacity(n).unwrap_or_default();
    out.resize(n, value);
    out
}

/// An empty vector with room for `n` elements whose pages are advised for huge pages, or
/// `None` when `n` elements are too few bytes to matter or the system has no such advice.
fn advised_with_capacity<T>(n: usize) -> Option<Vec<T>> {
    let bytes = n.checked_mul(std::mem::size_of::<T>())?;
    if bytes < MIN_BYTES {
        return None;
    }
    #[cfg(target_os = "linux")]
    {
        let mut out: Vec<T> = Vec::with_capacity(n);
        // A fresh allocation this large is a fresh anonymous mapping whose pages are not yet
        // touched; the advice must come before the first write, which faults them in.
        advise_huge(out.as_mut_ptr() as usize, bytes);
        Some(out)
    }
    #[cfg(not(target_os = "linux"))]
    None
}

/// Asks the kernel to back the whole huge pages inside `[start, start + len)` with huge pages.
#[cfg(target_os = "linux")]
fn advise_huge(start: usize, len: usize) {
    let lo = start.next_multiple_of(HUGE_PAGE);
    let hi = (start + len) / HUGE_PAGE * HUGE_PAGE;
    if hi <= lo {
        return;
    }
    // SAFETY: madvise only changes how the kernel backs the pages of this range, which lies
    // inside the live allocation starting at `start`; MADV_HUGEPAGE never alters contents. A
    // refusal (an old kernel, THP disabled) returns an error that is harmless to ignore.
    unsafe {
        libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contents_survive_the_move_and_fills_are_exact() {
        let small: Vec<u32> = (0..1000).collect();
        assert_eq!(in_huge_pages(small.clone()), small);
        let large: Vec<f64> = (0..(MIN_BYTES / 8) * 3 + 17)
            .map(|i| i as f64 * 0.5)
            .collect();
        let moved = in_huge_pages(large.clone());
        assert_eq!(moved, large);
        assert_eq!(filled_in_huge_pages(7u8, 10), vec![7u8; 10]);
        let ones = filled_in_huge_pages(1.0f64, MIN_BYTES / 8 + 3);
        assert_eq!(ones.len(), MIN_BYTES / 8 + 3);
        assert!(ones.iter().all(|&x| x == 1.0));
    }
}
