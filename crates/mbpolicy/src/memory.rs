//! Where the search's arrays live: on cache-line boundaries, and the large ones in
//! transparent huge pages where the OS offers them.
//!
//! Why lines: the scans read their arrays in 64-byte vectors, and the allocator aligns a
//! `Vec` to 16 bytes only (a large one to 16 bytes past a page). Then most vector loads
//! straddle two lines, a 32-point leaf column spans five lines instead of four, and asking
//! for a column's lines ahead of the scan misses its last one. Measured in alternating runs:
//! 11-15 % off a 2 000-point decision (the flat scan), a few per cent at 200 points.
//!
//! Why huge pages: a decision in a database of millions of points touches a few dozen tree
//! nodes and leaves scattered over some hundred megabytes, and with 4 KiB pages most of those
//! touches also miss the TLB; in 2 MiB pages the whole index is a few hundred TLB entries.
//! Linux's default policy (`transparent_hugepage=madvise`) gives huge pages only to memory
//! that asks for them, so a large array asks before it is first written. Measured against a
//! copy in ordinary pages, in alternating rounds, this may take 1-10 % off a 2 000 000-point
//! GG decision, nothing off LG.
//!
//! This changes nothing but where the bytes live.

use std::alloc::{Layout, alloc, dealloc, handle_alloc_error};
use std::fmt;
use std::ops::{Deref, DerefMut};
use std::ptr::NonNull;

/// Bytes of a cache line on the CPUs this crate is tuned for.
const LINE: usize = 64;

/// Arrays at least this large start on a huge page and ask for huge pages: smaller ones span
/// too few huge pages to matter.
const MIN_HUGE_BYTES: usize = 4 << 20;

/// Huge page size on x86-64 and aarch64 Linux (the kernel ignores the advice elsewhere).
const HUGE_PAGE: usize = 2 << 20;

/// A fixed-length array of `T` starting on a cache line (on a huge page when it is large):
/// the search's arrays, built once and then read (the scale factors are also written in
/// place). Derefs to a slice.
pub(crate) struct Aligned<T: Copy> {
    ptr: NonNull<T>,
    len: usize,
}

// SAFETY: `Aligned` owns its elements like a `Box<[T]>` does.
unsafe impl<T: Copy + Send> Send for Aligned<T> {}
// SAFETY: as above; shared access only reads.
unsafe impl<T: Copy + Sync> Sync for Aligned<T> {}

impl<T: Copy> Aligned<T> {
    /// `n` copies of `value`.
    pub fn filled(value: T, n: usize) -> Self {
        let out = Self::uninit(n);
        for i in 0..n {
            // SAFETY: `uninit` allocated room for `n` elements.
            unsafe { out.ptr.as_ptr().add(i).write(value) };
        }
        out
    }

    /// A copy of `v`.
    pub fn from_slice(v: &[T]) -> Self {
        let out = Self::uninit(v.len());
        // SAFETY: room for `v.len()` elements, in a fresh allocation that cannot overlap `v`.
        unsafe { std::ptr::copy_nonoverlapping(v.as_ptr(), out.ptr.as_ptr(), v.len()) };
        out
    }

    /// The layout of `n` elements: line-aligned, huge-page-aligned from
    /// [`MIN_HUGE_BYTES`]; `None` for zero bytes (nothing is allocated).
    fn layout(n: usize) -> Option<Layout> {
        let bytes = n
            .checked_mul(size_of::<T>())
            .expect("array size overflows usize");
        if bytes == 0 {
            return None;
        }
        let align = if bytes >= MIN_HUGE_BYTES {
            HUGE_PAGE
        } else {
            LINE
        };
        Some(Layout::from_size_align(bytes, align.max(align_of::<T>())).expect("valid layout"))
    }

    /// Room for `n` elements, not yet written (so the huge-page advice precedes the first
    /// write, which faults the pages in). The caller writes all `n` before any read.
    fn uninit(n: usize) -> Self {
        let Some(layout) = Self::layout(n) else {
            return Self {
                ptr: NonNull::dangling(),
                len: n,
            };
        };
        // SAFETY: the layout has a non-zero size.
        let raw = unsafe { alloc(layout) } as *mut T;
        let Some(ptr) = NonNull::new(raw) else {
            handle_alloc_error(layout)
        };
        if layout.align() == HUGE_PAGE {
            advise_huge(raw as usize, layout.size());
        }
        Self { ptr, len: n }
    }
}

impl<T: Copy> Drop for Aligned<T> {
    fn drop(&mut self) {
        if let Some(layout) = Self::layout(self.len) {
            // SAFETY: allocated by `uninit` with this same layout.
            unsafe { dealloc(self.ptr.as_ptr() as *mut u8, layout) };
        }
    }
}

impl<T: Copy> Deref for Aligned<T> {
    type Target = [T];
    #[inline(always)]
    fn deref(&self) -> &[T] {
        // SAFETY: `len` initialised elements (or a dangling pointer for zero bytes, which a
        // slice allows).
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Copy> DerefMut for Aligned<T> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as in `deref`, and `&mut self` is exclusive.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Copy> Clone for Aligned<T> {
    fn clone(&self) -> Self {
        Self::from_slice(self)
    }
}

impl<T: Copy + fmt::Debug> fmt::Debug for Aligned<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl<'a, T: Copy> IntoIterator for &'a Aligned<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<T: Copy> From<Vec<T>> for Aligned<T> {
    fn from(v: Vec<T>) -> Self {
        Self::from_slice(&v)
    }
}

/// Asks the kernel to back `[start, start + len)` (starting on a huge page) with huge pages.
#[cfg(target_os = "linux")]
fn advise_huge(start: usize, len: usize) {
    // SAFETY: madvise only changes how the kernel backs the pages of this range, which is
    // the live allocation starting at `start`; MADV_HUGEPAGE never alters contents. A refusal
    // (an old kernel, THP disabled) returns an error that is harmless to ignore.
    unsafe {
        libc::madvise(start as *mut libc::c_void, len, libc::MADV_HUGEPAGE);
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge(_start: usize, _len: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contents_survive_and_every_array_starts_on_a_line() {
        let small: Vec<u32> = (0..1000).collect();
        let a = Aligned::from(small.clone());
        assert_eq!(&a[..], &small[..]);
        assert_eq!(a.as_ptr() as usize % LINE, 0);
        let large: Vec<f64> = (0..(MIN_HUGE_BYTES / 8) * 3 + 17)
            .map(|i| i as f64 * 0.5)
            .collect();
        let b = Aligned::from_slice(&large);
        assert_eq!(&b[..], &large[..]);
        assert_eq!(b.as_ptr() as usize % HUGE_PAGE, 0);
        let c = b.clone();
        assert_eq!(&c[..], &large[..]);
        assert_eq!(c.as_ptr() as usize % HUGE_PAGE, 0);
        assert_eq!(&Aligned::filled(7u8, 10)[..], &[7u8; 10]);
        let mut ones = Aligned::filled(1.0f64, MIN_HUGE_BYTES / 8 + 3);
        assert_eq!(ones.len(), MIN_HUGE_BYTES / 8 + 3);
        assert!(ones.iter().all(|&x| x == 1.0));
        ones[5] = 2.0;
        assert_eq!(ones[5], 2.0);
        let empty = Aligned::<u64>::filled(0, 0);
        assert!(empty.is_empty());
        assert!(Aligned::<()>::filled((), 5).len() == 5);
        assert_eq!(format!("{:?}", Aligned::from_slice(&[1u8, 2])), "[1, 2]");
    }
}
