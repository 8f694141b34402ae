//! Checked conversions of what C passes: (pointer, length) strings, option structs with
//! `struct_size`, output pointers and buffers. Nothing here trusts a value it has not checked.

use std::ffi::c_char;
use std::path::PathBuf;

use crate::status::{th_status, Failure, FfiResult};

/// The UTF-8 string at `ptr[0..len]`. NULL, zero length and invalid UTF-8 are failures.
///
/// # Safety
/// `ptr` must be NULL or point to `len` readable bytes.
pub unsafe fn str_arg<'a>(ptr: *const c_char, len: usize, what: &str) -> FfiResult<&'a str> {
    if ptr.is_null() {
        return Err(Failure::null(what));
    }
    if len == 0 {
        return Err(Failure::invalid(format!("`{what}` is empty (length 0)")));
    }
    if isize::try_from(len).is_err() {
        return Err(Failure::invalid(format!(
            "`{what}`: length {len} is too large"
        )));
    }
    // SAFETY: non-null, and the caller guarantees `len` readable bytes.
    let bytes = unsafe { std::slice::from_raw_parts(ptr.cast::<u8>(), len) };
    std::str::from_utf8(bytes).map_err(|e| {
        Failure::new(
            th_status::InvalidUtf8,
            format!("`{what}` is not valid UTF-8 (at byte {})", e.valid_up_to()),
        )
    })
}

/// A file path from `ptr[0..len]` (UTF-8).
///
/// # Safety
/// As [`str_arg`].
pub unsafe fn path_arg(ptr: *const c_char, len: usize, what: &str) -> FfiResult<PathBuf> {
    // SAFETY: forwarded contract.
    let s = unsafe { str_arg(ptr, len, what)? };
    if s.contains('\0') {
        return Err(Failure::invalid(format!("`{what}` contains a NUL byte")));
    }
    Ok(PathBuf::from(s))
}

/// An optional path: NULL with length 0 is `None`.
///
/// # Safety
/// As [`str_arg`].
pub unsafe fn optional_path(
    ptr: *const c_char,
    len: usize,
    what: &str,
) -> FfiResult<Option<PathBuf>> {
    if ptr.is_null() && len == 0 {
        return Ok(None);
    }
    // SAFETY: forwarded contract.
    unsafe { path_arg(ptr, len, what) }.map(Some)
}

/// A finite `f64`.
pub fn finite(x: f64, what: &str) -> FfiResult<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Failure::invalid(format!(
            "`{what}` is {x}; it must be a finite number"
        )))
    }
}

/// Reads an options struct whose first field is `uint32_t struct_size`; it must equal
/// `size_of::<T>()` (this is the first version of every options struct).
///
/// # Safety
/// `ptr` must be NULL or point to a readable `T` whose first field is its size.
pub unsafe fn options<T: Copy>(ptr: *const T, what: &str) -> FfiResult<T> {
    if ptr.is_null() {
        return Err(Failure::null(what));
    }
    if !ptr.is_aligned() {
        return Err(Failure::invalid(format!("`{what}` is not aligned")));
    }
    // SAFETY: non-null and aligned; every options struct starts with a u32.
    let size = unsafe { ptr.cast::<u32>().read() };
    let expected = std::mem::size_of::<T>();
    if usize::try_from(size).ok() != Some(expected) {
        return Err(Failure::new(
            th_status::StructSize,
            format!("`{what}->struct_size` is {size}; this library's is {expected} (initialise it with the _INIT macro or the _default() call)"),
        ));
    }
    // SAFETY: the caller guarantees a readable T; its size matches.
    Ok(unsafe { ptr.read() })
}

/// Writes `value` through the output pointer `out` (checked for NULL before any work).
///
/// # Safety
/// `out` must be NULL or valid for writing a `T`.
pub unsafe fn write_out<T>(out: *mut T, value: T) {
    if !out.is_null() {
        // SAFETY: non-null; the caller guarantees it is writable.
        unsafe { out.write(value) };
    }
}

/// Fails when the output pointer `out` is NULL.
pub fn need_out<T>(out: *mut T, what: &str) -> FfiResult {
    if out.is_null() {
        Err(Failure::null(what))
    } else {
        Ok(())
    }
}

/// The caller's output array `ptr[0..len]`, which must hold at least `need` elements.
///
/// # Safety
/// `ptr` must be NULL or valid for writing `len` elements.
pub unsafe fn out_slice<'a, T>(
    ptr: *mut T,
    len: usize,
    need: usize,
    what: &str,
) -> FfiResult<&'a mut [T]> {
    if ptr.is_null() {
        return Err(Failure::null(what));
    }
    if len < need {
        return Err(Failure::new(
            th_status::BufferTooSmall,
            format!("`{what}` holds {len} values; {need} are needed"),
        ));
    }
    if !ptr.is_aligned() {
        return Err(Failure::invalid(format!("`{what}` is not aligned")));
    }
    // SAFETY: non-null, aligned, and the caller guarantees `len` writable elements.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}

/// Copies `s` and a terminating NUL into `buf[0..cap]`. `*needed` (if not NULL) always gets
/// the size required, NUL included. The one rule for size queries: `buf` NULL with `cap` 0
/// asks for the size and succeeds; a buffer that is too small is `BUFFER_TOO_SMALL`; the
/// buffer is written only when it is big enough.
///
/// # Safety
/// `buf` must be NULL or valid for writing `cap` bytes; `needed` NULL or writable.
pub unsafe fn copy_string(
    s: &str,
    buf: *mut c_char,
    cap: usize,
    needed: *mut usize,
    what: &str,
) -> FfiResult {
    let need = s.len() + 1;
    // SAFETY: forwarded contract.
    unsafe { write_out(needed, need) };
    if buf.is_null() && cap != 0 {
        return Err(Failure::null(what));
    }
    if buf.is_null() {
        return Ok(());
    }
    if cap < need {
        return Err(Failure::new(
            th_status::BufferTooSmall,
            format!("`{what}` holds {cap} bytes; {need} are needed"),
        ));
    }
    // SAFETY: non-null (cap >= need > 0), at least `need` writable bytes (cap >= need).
    unsafe {
        std::ptr::copy_nonoverlapping(s.as_ptr(), buf.cast::<u8>(), s.len());
        buf.add(s.len()).write(0);
    }
    Ok(())
}

/// A C index (`size_t`) checked against `count`.
pub fn index(i: usize, count: usize, what: &str) -> FfiResult<usize> {
    if i < count {
        Ok(i)
    } else {
        Err(Failure::invalid(format!(
            "`{what}` {i} is out of range (there are {count})"
        )))
    }
}
