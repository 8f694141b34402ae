//! Standard animation weights through the C ABI: ARKit's 52 blendshapes, the Oculus 15
//! visemes and Azure's viseme ID, computed from the head's state at `t` into a caller array
//! of named channels; and a live UDP sender of them (VMC over OSC, or JSON lines).

use std::ffi::{c_char, CString};
use std::ptr;
use std::sync::OnceLock;

use talkinghead::send::Sender;
use talkinghead::weights::{Solver, Standard};

use crate::args::{self, finite, out_slice};
use crate::boundary;
use crate::handle::{self, impl_handle, into_raw, need, write, Guarded};
use crate::head::th_head;
use crate::status::{th_status, Failure, FfiResult};

/// ARKit's 52 blendshape weights (`eyeBlinkLeft` … `tongueOut`), each 0..1.
pub const TH_WEIGHTS_ARKIT: u32 = 0;
/// The Oculus/Meta 15 visemes (`sil`, `PP`, … `ou`), each 0..1, summing to 1.
pub const TH_WEIGHTS_OCULUS: u32 = 1;
/// Azure's viseme ID: one channel, `azure_viseme`, an integer 0..21 as a float.
pub const TH_WEIGHTS_AZURE: u32 = 2;

fn standard(s: u32) -> FfiResult<Standard> {
    let standards = [
        (TH_WEIGHTS_ARKIT, Standard::Arkit),
        (TH_WEIGHTS_OCULUS, Standard::Oculus),
        (TH_WEIGHTS_AZURE, Standard::Azure),
    ];
    args::choice(s, &standards, "standard", "TH_WEIGHTS_")
}

fn names(s: Standard) -> &'static [CString] {
    static N: OnceLock<[Vec<CString>; 3]> = OnceLock::new();
    let all = N.get_or_init(|| {
        [Standard::Arkit, Standard::Oculus, Standard::Azure].map(|s| {
            s.channels()
                .iter()
                .map(|n| CString::new(*n).unwrap_or_default())
                .collect()
        })
    });
    &all[s as usize]
}

/// The number of channels of `standard` (52, 15, 1) into `*count`.
///
/// # Safety
/// `count` writable.
#[no_mangle]
pub extern "C" fn th_weights_channel_count(
    standard_id: u32,
    count: Option<&mut usize>,
) -> th_status {
    boundary!({
        let count = need(count, "count")?;
        *count = standard(standard_id)?.channels().len();
        Ok(())
    })
}

/// Channel `index` of `standard`'s name (`"jawOpen"`, `"PP"`, `"azure_viseme"`), a static
/// NUL-terminated string; NULL for an unknown standard or an index out of range.
#[no_mangle]
pub extern "C" fn th_weights_channel_name(standard_id: u32, index: usize) -> *const c_char {
    boundary!(value ptr::null(), {
        match standard(standard_id) {
            Ok(s) => names(s).get(index).map_or(ptr::null(), |n| n.as_ptr()),
            Err(_) => ptr::null(),
        }
    })
}

/// Evaluates `standard`'s weights at `t` seconds into `out[0..len]` (`len` ≥ the channel
/// count; that many are written, in `th_weights_channel_name`'s order). Computed from the
/// head's state (parameters and articulatory measures), not from the phone; expression
/// parameters the model lacks leave their channels at 0.
///
/// # Safety
/// `head` a live handle; `out` writable for `len` floats.
#[no_mangle]
pub unsafe extern "C" fn th_head_eval_weights(
    head: Option<&mut th_head>,
    standard_id: u32,
    t: f64,
    out: *mut f32,
    len: usize,
) -> th_status {
    write(head, |h| {
        let s = standard(standard_id)?;
        let t = finite(t, "t")?;
        let n = s.channels().len();
        // SAFETY: the caller's contract.
        let out = unsafe { out_slice(out, len, n, "out")? };
        let mut params = vec![0.0; h.parameter_count()];
        h.params_at(t, &mut params)?;
        let solver = Solver::new(h.model());
        let pose = h.pose_at(t)?;
        let mut w = vec![0.0; n];
        solver.weights(s, &params, pose, &mut w)?;
        out[..n].copy_from_slice(&w);
        Ok(())
    })
}

/// A live sender of weights over UDP (opaque), made by `th_sender_new` for one head's model.
pub struct th_sender(Guarded<Sender>);
impl_handle!(th_sender, Sender, "sender");

/// Opens a sender of the weights of `standards[0..count]` (`TH_WEIGHTS_…`; each frame carries
/// their channels in that order) to `url` (UTF-8, `url_len` bytes): `osc://HOST:PORT` sends
/// the VMC protocol (`/VMC/Ext/Blend/Val name value` per channel, then
/// `/VMC/Ext/Blend/Apply`, one OSC bundle a frame; `/VMC/Ext/Bone/Pos` for `Head` when the
/// model has head parameters), `jsonl://HOST:PORT` one JSON line a frame. On success `*out`
/// gets the handle (free it with `th_sender_free`).
///
/// # Safety
/// `head` a live handle; `url` readable for `url_len` bytes; `standards` readable for `count`
/// values; `out` writable.
#[no_mangle]
pub unsafe extern "C" fn th_sender_new(
    head: Option<&mut th_head>,
    url: *const c_char,
    url_len: usize,
    standards: *const u32,
    count: usize,
    out: Option<&mut *mut th_sender>,
) -> th_status {
    write(head, |h| {
        let out = need(out, "out")?;
        // SAFETY: the caller's contract.
        let url = unsafe { args::str_arg(url, url_len, "url")? };
        if standards.is_null() || count == 0 {
            return Err(Failure::invalid(
                "`standards` needs at least one TH_WEIGHTS_… value",
            ));
        }
        if count > 3 {
            return Err(Failure::invalid(format!(
                "`count` {count}: there are 3 standards"
            )));
        }
        if !standards.is_aligned() {
            return Err(Failure::invalid("`standards` is not aligned"));
        }
        // SAFETY: non-null, aligned, `count` readable values (the caller's contract).
        let ids = unsafe { std::slice::from_raw_parts(standards, count) };
        let list = ids
            .iter()
            .map(|s| standard(*s))
            .collect::<FfiResult<Vec<_>>>()?;
        *out = into_raw(Sender::open(url, h.model(), &list)?);
        Ok(())
    })
}

/// Sends one frame: `head`'s weights at `t` seconds (its clock: the audio time the frame
/// shows). A target nobody listens on yet is not an error.
///
/// # Safety
/// `sender` a live handle from `th_sender_new`; `head` a live handle; neither used by another
/// thread now.
#[no_mangle]
pub extern "C" fn th_sender_send(
    sender: Option<&mut th_sender>,
    head: Option<&mut th_head>,
    t: f64,
) -> th_status {
    write(sender, |s| {
        let t = finite(t, "t")?;
        match write(head, |h| Ok(s.send_at(h, t)?)) {
            th_status::Ok => Ok(()),
            status => Err(Failure::new(status, crate::status::last_error())),
        }
    })
}

/// Frees a sender; NULL does nothing.
///
/// # Safety
/// `sender` NULL or a live handle from `th_sender_new`, not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn th_sender_free(sender: Option<Box<th_sender>>) {
    handle::free(sender);
}
