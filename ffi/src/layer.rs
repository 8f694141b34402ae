//! Layers and callback sources through the C ABI: a constant offset on a parameter (over
//! speech, before the mapping's constraints, so that /p b m/ still close the lips), removing
//! layers, and a parameter source that is a C callback.

use std::ffi::{c_char, c_void};

use talkinghead::pipeline::{Envelope, Offset, ParamSource};

use crate::args::{self, finite};
use crate::handle::write;
use crate::head::th_head;
use crate::status::{th_status, Failure};

/// Parameters come from the callback set with `th_head_set_callback_source`.
pub const TH_SOURCE_CALLBACK: u32 = 2;

/// A parameter source written in C: called with the time `t` (seconds) and the parameter
/// vector `values` (`count` floats, the model's parameters in `th_head_parameter_info`'s
/// order), which holds the neutral values on entry; it writes the values at `t`. It is called
/// on the thread using the head, from inside the head's calls (evaluation, rendering, dumps),
/// and must not call back into the same head.
pub type th_params_fn =
    Option<unsafe extern "C" fn(user: *mut c_void, t: f64, values: *mut f32, count: usize)>;

/// The callback and its user pointer.
struct Callback {
    f: unsafe extern "C" fn(*mut c_void, f64, *mut f32, usize),
    user: *mut c_void,
    end: f64,
}

// SAFETY: the header makes the callback's caller responsible for its thread safety: it is
// only called on the thread that uses the head, one at a time.
unsafe impl Send for Callback {}

impl ParamSource for Callback {
    fn eval(&self, t: f64, out: &mut [f32]) {
        // SAFETY: the caller's contract: `f` is callable with `user` and a buffer of
        // `out.len()` floats.
        unsafe { (self.f)(self.user, t, out.as_mut_ptr(), out.len()) };
        for v in out.iter_mut() {
            if !v.is_finite() {
                *v = 0.0;
            }
        }
    }
    fn end(&self) -> f64 {
        self.end
    }
}

/// Makes a C callback the head's parameter source (`TH_SOURCE_CALLBACK`); `end` (seconds,
/// positive) is how long it lasts, for `th_head_dump`. Layers and the renderer stay. Values the
/// callback leaves NaN or infinite become 0. `th_head_set_source(h, TH_SOURCE_PHONEMES)`
/// goes back to the timeline, `TH_SOURCE_CALLBACK` to the callback.
///
/// # Safety
/// `head` a live handle; `callback` callable with `user` as `th_params_fn` says, for as long
/// as it is the head's source.
#[no_mangle]
pub unsafe extern "C" fn th_head_set_callback_source(
    head: Option<&mut th_head>,
    callback: th_params_fn,
    user: *mut c_void,
    end: f64,
) -> th_status {
    write(head, |h| {
        let f = callback.ok_or_else(|| Failure::null("callback"))?;
        let end = finite(end, "end")?;
        if end <= 0.0 {
            return Err(Failure::invalid(format!(
                "`end` {end} must be a positive number of seconds"
            )));
        }
        h.set_custom_source(Box::new(Callback { f, user, end }));
        Ok(())
    })
}

/// Puts a constant offset layer named `name` on the head: `value` is added to parameter
/// `param` at every time, after the source's blend and before the mapping's constraints (so
/// the lips still close for /p b m/). A layer of the same name is replaced; layers apply in
/// the order they were first added. `TH_STATUS_UNKNOWN_PARAMETER` when the model has no
/// `param`.
///
/// # Safety
/// `head` a live handle; `name` and `param` readable for their lengths.
#[no_mangle]
pub unsafe extern "C" fn th_head_set_offset(
    head: Option<&mut th_head>,
    name: *const c_char,
    name_len: usize,
    param: *const c_char,
    param_len: usize,
    value: f32,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let (name, param) = unsafe {
            (
                args::str_arg(name, name_len, "name")?,
                args::str_arg(param, param_len, "param")?,
            )
        };
        let value = finite(f64::from(value), "value")? as f32;
        let layer = Offset::new(name, h.model(), &[(param, value)], Envelope::ALWAYS)?;
        Ok(h.push_layer(Box::new(layer))?)
    })
}

/// Removes the layer named `name`; `TH_STATUS_INVALID_ARGUMENT` when there is none.
///
/// # Safety
/// `head` a live handle; `name` readable for `name_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_remove_layer(
    head: Option<&mut th_head>,
    name: *const c_char,
    name_len: usize,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let name = unsafe { args::str_arg(name, name_len, "name")? };
        if h.remove_layer(name) {
            Ok(())
        } else {
            Err(Failure::invalid(format!("the head has no layer `{name}`")))
        }
    })
}

/// Removes every layer.
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub extern "C" fn th_head_clear_layers(head: Option<&mut th_head>) -> th_status {
    write(head, |h| {
        h.clear_layers();
        Ok(())
    })
}
