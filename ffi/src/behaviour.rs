//! Behaviour through the C ABI: the generators (blinks, gaze, head motion, brows) with a
//! seed, moods with intensity and fade, the gaze target. Off by default: a head gives exactly
//! its source and layers until `th_head_set_behaviour` (or a mood or gaze target) is set.

use std::ffi::c_char;

use talkinghead::behaviour::{GazeTarget, Mood, Settings};

use crate::args::{self, finite};
use crate::handle::write;
use crate::head::th_head;
use crate::status::{th_status, Failure};

/// Blinks (a `th_head_set_behaviour` flag).
pub const TH_BEHAVIOUR_BLINK: u32 = 1;
/// Gaze: fixation on the target, saccades, aversion at turn starts.
pub const TH_BEHAVIOUR_GAZE: u32 = 2;
/// Head motion: idle sway, nods and tilts.
pub const TH_BEHAVIOUR_HEAD_MOTION: u32 = 4;
/// Brow raises on accents and questions.
pub const TH_BEHAVIOUR_BROWS: u32 = 8;
/// Every generator.
pub const TH_BEHAVIOUR_ALL: u32 = 15;

/// The eyes look at the camera (`th_head_set_gaze`).
pub const TH_GAZE_CAMERA: u32 = 0;
/// The eyes look away (20° to the subject's right, 10° down).
pub const TH_GAZE_AWAY: u32 = 1;
/// The eyes look at the point (x, y, z), millimetres from the midpoint between the eyes
/// (x to the subject's left, y up, z forward).
pub const TH_GAZE_POINT: u32 = 2;

/// Turns the behaviour layer on with the generators in `flags` (`TH_BEHAVIOUR_*`, or 0 for
/// moods and gaze targets only) and the `seed` of their random draws (the same seed gives the
/// same frames); moods and gaze targets already set stay. `TH_STATUS_INVALID_ARGUMENT` for
/// unknown flag bits.
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub extern "C" fn th_head_set_behaviour(
    head: Option<&mut th_head>,
    flags: u32,
    seed: u64,
) -> th_status {
    write(head, |h| {
        if flags & !TH_BEHAVIOUR_ALL != 0 {
            return Err(Failure::invalid(format!(
                "behaviour flags {flags:#x}: only TH_BEHAVIOUR_* bits (0x0..0xf)"
            )));
        }
        let settings = Settings {
            seed,
            blink: flags & TH_BEHAVIOUR_BLINK != 0,
            gaze: flags & TH_BEHAVIOUR_GAZE != 0,
            head_motion: flags & TH_BEHAVIOUR_HEAD_MOTION != 0,
            brows: flags & TH_BEHAVIOUR_BROWS != 0,
        };
        h.behaviour_mut().set_settings(settings);
        Ok(())
    })
}

/// Turns the behaviour layer off (its moods and gaze targets are dropped).
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub extern "C" fn th_head_disable_behaviour(head: Option<&mut th_head>) -> th_status {
    write(head, |h| {
        h.disable_behaviour();
        Ok(())
    })
}

/// Sets the mood `name` (`neutral`, `happy`, `sad`, `angry`, `surprised`, `thinking`, or the
/// path of a mood file `NAME.json`) at `intensity` in [0, 1] from `t` seconds, fading in over
/// `fade` seconds (changes in time order). It moves expression parameters only; the speech's
/// closures still win. Parameters the model lacks are skipped. Turns the behaviour layer on
/// (with no generator) if it is off.
///
/// # Safety
/// `head` a live handle; `name` readable for `name_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn th_head_set_mood(
    head: Option<&mut th_head>,
    name: *const c_char,
    name_len: usize,
    intensity: f32,
    t: f64,
    fade: f64,
) -> th_status {
    write(head, |h| {
        // SAFETY: the caller's contract.
        let name = unsafe { args::str_arg(name, name_len, "name")? };
        let intensity = finite(f64::from(intensity), "intensity")? as f32;
        let t = finite(t, "t")?;
        let fade = finite(fade, "fade")?;
        let mood = Mood::named_or_file(name)?;
        let model = h.model().clone();
        h.behaviour_mut()
            .set_mood(&model, &mood, intensity, t, fade)?;
        Ok(())
    })
}

/// The eyes go to `target` (`TH_GAZE_CAMERA`, `TH_GAZE_AWAY`, or `TH_GAZE_POINT` with
/// `x, y, z` millimetres; ignored otherwise) from `t` seconds (changes in time order), with
/// the gaze generator's saccades and aversions about it when that is on. Turns the behaviour
/// layer on (with no generator) if it is off.
///
/// # Safety
/// `head` a live handle.
#[no_mangle]
pub extern "C" fn th_head_set_gaze(
    head: Option<&mut th_head>,
    target: u32,
    x: f64,
    y: f64,
    z: f64,
    t: f64,
) -> th_status {
    write(head, |h| {
        let t = finite(t, "t")?;
        let target = match target {
            TH_GAZE_CAMERA => GazeTarget::Camera,
            TH_GAZE_AWAY => GazeTarget::Away,
            TH_GAZE_POINT => {
                let p = [finite(x, "x")?, finite(y, "y")?, finite(z, "z")?];
                GazeTarget::Point(p)
            }
            other => {
                return Err(Failure::invalid(format!(
                    "gaze target {other}: use TH_GAZE_CAMERA, TH_GAZE_AWAY or TH_GAZE_POINT"
                )))
            }
        };
        h.behaviour_mut().set_gaze(target, t)?;
        Ok(())
    })
}
