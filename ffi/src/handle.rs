//! The typed handle layer: one way to create, borrow and free every handle (`th_head`,
//! `th_audio`, `th_sender`). Each handle is a library value behind a poison flag; the helpers
//! here do the NULL check, the panic boundary (a panic poisons the handle it ran on), the
//! last error, and the status, so that each exported call is the few lines of what it does.
//!
//! Handles cross the boundary as references: `Option<&H>` is a `const H *` in the header
//! (read-only calls), `Option<&mut H>` an `H *`, `Option<Box<H>>` the pointer a `_free` call
//! takes back, and `Option<&mut *mut H>` the `H **out` a creating call writes. NULL is `None`.

use std::sync::atomic::AtomicBool;

use crate::status::{run, th_status, Failure, FfiResult};

/// A library value and the flag a panic on it sets.
pub struct Guarded<T> {
    poisoned: AtomicBool,
    value: T,
}

impl<T> Guarded<T> {
    fn parts(&self) -> (&AtomicBool, &T) {
        (&self.poisoned, &self.value)
    }

    fn parts_mut(&mut self) -> (&AtomicBool, &mut T) {
        (&self.poisoned, &mut self.value)
    }

    /// A fresh, unpoisoned value.
    pub fn new(value: T) -> Self {
        Guarded {
            poisoned: AtomicBool::new(false),
            value,
        }
    }
}

/// An opaque C handle over a [`Guarded`] value.
pub trait Handle: Sized {
    /// The library value behind the handle.
    type Inner;
    /// The argument's name in messages (`head`).
    const NAME: &'static str;
    /// The handle wrapping `g`.
    fn wrap(g: Guarded<Self::Inner>) -> Self;
    /// The guarded value.
    fn guarded(&self) -> &Guarded<Self::Inner>;
    /// The guarded value, to change.
    fn guarded_mut(&mut self) -> &mut Guarded<Self::Inner>;
}

/// Implements [`Handle`] for an opaque `pub struct NAME(Guarded<INNER>)`.
macro_rules! impl_handle {
    ($name:ident, $inner:ty, $what:literal) => {
        impl $crate::handle::Handle for $name {
            type Inner = $inner;
            const NAME: &'static str = $what;
            fn wrap(g: $crate::handle::Guarded<$inner>) -> Self {
                $name(g)
            }
            fn guarded(&self) -> &$crate::handle::Guarded<$inner> {
                &self.0
            }
            fn guarded_mut(&mut self) -> &mut $crate::handle::Guarded<$inner> {
                &mut self.0
            }
        }
    };
}
pub(crate) use impl_handle;

/// A new handle owning `value`, as the pointer C gets (free it with the handle's `_free`).
pub fn into_raw<H: Handle>(value: H::Inner) -> *mut H {
    Box::into_raw(Box::new(H::wrap(Guarded::new(value))))
}

/// The required argument `arg` (a handle, an output), or a NULL-argument failure naming it.
pub fn need<T>(arg: Option<T>, what: &str) -> FfiResult<T> {
    arg.ok_or_else(|| Failure::null(what))
}

/// Writes `value` through the required output `out` (`what` names it when NULL).
pub fn set<T>(out: Option<&mut T>, what: &str, value: T) -> FfiResult {
    *need(out, what)? = value;
    Ok(())
}

/// Writes `value` through an optional output (NULL: nothing is written).
pub fn put<T>(out: Option<&mut T>, value: T) {
    if let Some(o) = out {
        *o = value;
    }
}

/// A creating call: `make` runs inside the panic boundary once `out` is known not to be NULL,
/// and `*out` gets the new handle only on success.
pub fn create<H: Handle>(
    out: Option<&mut *mut H>,
    make: impl FnOnce() -> FfiResult<H::Inner>,
) -> th_status {
    run(None, || {
        let out = need(out, "out")?;
        *out = into_raw::<H>(make()?);
        Ok(())
    })
}

/// A `_free` call: drops the handle (NULL does nothing; a poisoned handle is freed too).
pub fn free<H: Handle>(handle: Option<Box<H>>) {
    crate::status::run_value((), || drop(handle));
}

/// Runs `body` on the value of a handle (`None`: NULL, named `what`) inside the panic
/// boundary: a poisoned handle is refused, and a panic in `body` poisons it.
fn call<T>(
    handle: Option<(&AtomicBool, T)>,
    what: &str,
    body: impl FnOnce(T) -> FfiResult,
) -> th_status {
    match handle {
        None => run(None, || Err(Failure::null(what))),
        Some((poisoned, value)) => run(Some(poisoned), || body(value)),
    }
}

/// A read-only call on `handle` (a `const` handle in the header).
pub fn read<H: Handle>(handle: Option<&H>, body: impl FnOnce(&H::Inner) -> FfiResult) -> th_status {
    call(handle.map(|h| h.guarded().parts()), H::NAME, body)
}

/// A call that changes `handle`.
pub fn write<H: Handle>(
    handle: Option<&mut H>,
    body: impl FnOnce(&mut H::Inner) -> FfiResult,
) -> th_status {
    call(handle.map(|h| h.guarded_mut().parts_mut()), H::NAME, body)
}
