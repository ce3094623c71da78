//! `memcpy` and the ARM EABI's `__aeabi_memcpy{,4,8}` as plain copy loops, in place of
//! compiler-builtins' (whose definitions are weak: these, strong, replace them at link
//! time). compiler-builtins' `memcpy` is unrolled for speed (with `__aeabi_memcpy4` and
//! `__aeabi_memcpy8`, 1.0 KB); the firmware copies memory only when it builds the
//! controller and the plant, moves them, and in the harness's touch loop outside the
//! timed region: the control step calls none of these (`run.sh` lists what it calls).
//! `memset` / `memclr` (`__aeabi_memclr4` is called by the step) and `memmove` stay
//! compiler-builtins'.
//!
//! `#![no_builtins]`: without it LLVM recognises the copy loops as `memcpy` and compiles
//! them into calls of `memcpy`, that is, of themselves.
#![no_std]
#![no_builtins]

/// Copies `n` bytes from `src` to `dst`, one byte at a time; returns `dst`.
///
/// # Safety
/// The C `memcpy` contract: `src` valid for reads and `dst` for writes of `n` bytes,
/// the two not overlapping.
#[no_mangle]
pub unsafe extern "C" fn memcpy(dst: *mut u8, src: *const u8, n: usize) -> *mut u8 {
    let mut i = 0;
    while i < n {
        // SAFETY: i < n, and both ranges are valid for n bytes (the caller's contract).
        unsafe { *dst.add(i) = *src.add(i) };
        i += 1;
    }
    dst
}

/// `memcpy` under the ARM EABI's name (LLVM's call for a copy of unknown alignment).
///
/// # Safety
/// As [`memcpy`].
#[no_mangle]
pub unsafe extern "C" fn __aeabi_memcpy(dst: *mut u8, src: *const u8, n: usize) {
    // SAFETY: the same contract.
    unsafe { memcpy(dst, src, n) };
}

/// `memcpy` of 4-aligned `dst` and `src`: words, then the last `n % 4` bytes.
///
/// # Safety
/// As [`memcpy`], and `dst` and `src` 4-aligned.
#[no_mangle]
pub unsafe extern "C" fn __aeabi_memcpy4(dst: *mut u8, src: *const u8, n: usize) {
    let words = n / 4;
    let (d, s) = (dst.cast::<u32>(), src.cast::<u32>());
    let mut i = 0;
    while i < words {
        // SAFETY: 4-aligned (the caller's contract), and 4 i + 4 <= n.
        unsafe { *d.add(i) = *s.add(i) };
        i += 1;
    }
    let done = words * 4;
    // SAFETY: the remaining n - done bytes of the same ranges.
    unsafe { memcpy(dst.add(done), src.add(done), n - done) };
}

/// `memcpy` of 8-aligned `dst` and `src` (4-aligned too: [`__aeabi_memcpy4`]).
///
/// # Safety
/// As [`memcpy`], and `dst` and `src` 8-aligned.
#[no_mangle]
pub unsafe extern "C" fn __aeabi_memcpy8(dst: *mut u8, src: *const u8, n: usize) {
    // SAFETY: 8-aligned is 4-aligned.
    unsafe { __aeabi_memcpy4(dst, src, n) };
}
