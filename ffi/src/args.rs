//! Checked conversions of what C passes: (pointer, length) strings, option structs with
//! `struct_size`, output pointers and buffers. Nothing here trusts a value it has not checked.

use std::ffi::c_char;
use std::path::PathBuf;

use crate::status::{th_status, Failure, FfiResult};

/// The bytes at `ptr[0..len]`, at most `max` of them. NULL is a failure.
///
/// # Safety
/// `ptr` must be NULL or point to `len` readable bytes.
pub unsafe fn bytes_arg<'a>(
    ptr: *const c_char,
    len: usize,
    max: u64,
    what: &str,
) -> FfiResult<&'a [u8]> {
    if ptr.is_null() {
        return Err(Failure::null(what));
    }
    if isize::try_from(len).is_err() || len as u64 > max {
        return Err(Failure::invalid(format!(
            "`{what}`: length {len} is more than {max} bytes"
        )));
    }
    // SAFETY: non-null, and the caller guarantees `len` readable bytes.
    Ok(unsafe { std::slice::from_raw_parts(ptr.cast::<u8>(), len) })
}

/// The UTF-8 string at `ptr[0..len]`. NULL, zero length and invalid UTF-8 are failures.
///
/// # Safety
/// `ptr` must be NULL or point to `len` readable bytes.
pub unsafe fn str_arg<'a>(ptr: *const c_char, len: usize, what: &str) -> FfiResult<&'a str> {
    if len == 0 && !ptr.is_null() {
        return Err(Failure::invalid(format!("`{what}` is empty (length 0)")));
    }
    // SAFETY: forwarded contract.
    let bytes = unsafe { bytes_arg(ptr, len, isize::MAX as u64, what)? };
    std::str::from_utf8(bytes).map_err(|e| {
        Failure::new(
            th_status::InvalidUtf8,
            format!("`{what}` is not valid UTF-8 (at byte {})", e.valid_up_to()),
        )
    })
}

/// An optional string: NULL with length 0 is `None`.
///
/// # Safety
/// As [`str_arg`].
pub unsafe fn optional_str<'a>(
    ptr: *const c_char,
    len: usize,
    what: &str,
) -> FfiResult<Option<&'a str>> {
    if ptr.is_null() && len == 0 {
        return Ok(None);
    }
    // SAFETY: forwarded contract.
    unsafe { str_arg(ptr, len, what) }.map(Some)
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

/// An options struct whose first field is `uint32_t struct_size`. A program built against an
/// older header passes the older, smaller size: the fields it knows are read, the newer ones
/// take their defaults.
pub trait Options: Copy {
    /// The size of every released version, oldest first; the last is `size_of::<Self>()`.
    const SIZES: &'static [usize];

    /// The defaults (what `th_..._default()` returns and the `_INIT` macro spells).
    fn defaults() -> Self;

    /// The options from `ptr`, whose `struct_size` is `size`, one of [`Options::SIZES`]. The
    /// default reads the first `size` bytes over the defaults: right where each version only
    /// appended fields.
    ///
    /// # Safety
    /// `ptr` must point to `size` readable bytes.
    unsafe fn read_version(ptr: *const Self, size: usize) -> Self {
        let mut v = Self::defaults();
        // SAFETY: `size` readable bytes at `ptr` (the caller's contract), and `size` is at
        // most `size_of::<Self>()` (one of SIZES); every field of `Self` is plain data.
        unsafe {
            std::ptr::copy_nonoverlapping(
                ptr.cast::<u8>(),
                std::ptr::addr_of_mut!(v).cast::<u8>(),
                size,
            );
        }
        v
    }
}

/// Reads an options struct (see [`Options`]): its `struct_size` must be the size of one of
/// its versions, else [`th_status::StructSize`] with the sizes this library reads.
///
/// # Safety
/// `ptr` must be NULL or point to a readable options struct of the size its first field says.
pub unsafe fn options<T: Options>(ptr: *const T, what: &str) -> FfiResult<T> {
    if ptr.is_null() {
        return Err(Failure::null(what));
    }
    if !ptr.is_aligned() {
        return Err(Failure::invalid(format!("`{what}` is not aligned")));
    }
    // SAFETY: non-null and aligned; every options struct starts with a u32.
    let size = unsafe { ptr.cast::<u32>().read() } as usize;
    let (first, current) = (T::SIZES[0], std::mem::size_of::<T>());
    debug_assert_eq!(T::SIZES.last(), Some(&current));
    let problem = if size < first {
        format!("smaller than the first version's {first}")
    } else if size > current {
        format!("larger than this library's {current}: the program was built against a newer talkinghead.h")
    } else if !T::SIZES.contains(&size) {
        "between the sizes of two versions".to_string()
    } else {
        // SAFETY: the caller's contract: `size` readable bytes.
        return Ok(unsafe { T::read_version(ptr, size) });
    };
    Err(Failure::new(
        th_status::StructSize,
        format!(
            "`{what}->struct_size` is {size}, {problem}; this library reads {:?} (initialise it with the _INIT macro or the _default() call)",
            T::SIZES
        ),
    ))
}

/// Options that may be NULL for the defaults.
///
/// # Safety
/// As [`options`].
pub unsafe fn options_or_default<T: Options>(ptr: *const T, what: &str) -> FfiResult<T> {
    if ptr.is_null() {
        Ok(T::defaults())
    } else {
        // SAFETY: forwarded contract.
        unsafe { options(ptr, what) }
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
/// `buf` must be NULL or valid for writing `cap` bytes.
pub unsafe fn copy_string(
    s: &str,
    buf: *mut c_char,
    cap: usize,
    needed: Option<&mut usize>,
    what: &str,
) -> FfiResult {
    let need = s.len() + 1;
    crate::handle::put(needed, need);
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

/// An item's info as the `_info` calls give it: its name by [`copy_string`]'s rule into
/// `buf[0..cap]`, then, when that succeeds, each of `numbers` into its output (which may be
/// NULL).
///
/// # Safety
/// As [`copy_string`].
pub unsafe fn copy_info<T>(
    name: &str,
    (buf, cap): (*mut c_char, usize),
    needed: Option<&mut usize>,
    numbers: [(Option<&mut T>, T); 2],
) -> FfiResult {
    // SAFETY: forwarded contract.
    unsafe { copy_string(name, buf, cap, needed, "buf")? };
    for (out, value) in numbers {
        crate::handle::put(out, value);
    }
    Ok(())
}

/// What the header's constant `v` stands for in `table` (constant, meaning); another value is
/// an invalid-argument failure naming the argument `what` and the constants' `prefix`.
pub fn choice<T: Copy>(v: u32, table: &[(u32, T)], what: &str, prefix: &str) -> FfiResult<T> {
    table
        .iter()
        .find(|(c, _)| *c == v)
        .map(|(_, t)| *t)
        .ok_or_else(|| Failure::invalid(format!("`{what}` {v} is not a {prefix} value")))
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
