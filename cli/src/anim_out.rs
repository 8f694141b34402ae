//! `say … --out U.glb` and `render … --out U.glb`: the head with an animation of the
//! utterance (morph weights and joints at the frame rate, LINEAR), and its WAV beside it,
//! written as a staged pair (nothing replaces an existing file until both are complete).

use std::path::Path;

use talkinghead::audio::{Audio, WavFormat};
use talkinghead::model::file::anim::{to_glb_animated, Keyframes};
use talkinghead::pipeline::output::commit_all;
use talkinghead::pipeline::Staged;
use talkinghead::{Error, Head, Result};

/// Whether `out` asks for an animated glTF.
pub fn is_glb(out: &Path) -> bool {
    out.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"))
}

/// Writes the animation of `head` over `duration` seconds (`frames` keys at `fps`, and one at
/// the end) to `out`, and `audio` (when given) to `wav`, as a pair.
pub fn write(
    head: &Head,
    frames: u64,
    fps: f64,
    duration: f64,
    out: &Path,
    audio: Option<(&Audio, &Path)>,
) -> Result<()> {
    let np = head.parameter_count();
    let keys = Keyframes::sample(np, frames, fps, duration, |t, p| head.params_at(t, p))?;
    let name = out.file_stem().map_or("utterance".to_string(), |s| {
        s.to_string_lossy().into_owned()
    });
    let bytes = to_glb_animated(head.model(), &keys, &name)?;
    let glb = Staged::file(out)?;
    std::fs::write(glb.path(), &bytes).map_err(|e| Error::io(glb.path(), e))?;
    let mut staged = vec![glb];
    if let Some((audio, wav)) = audio {
        let w = Staged::file(wav)?;
        audio.write(w.path(), WavFormat::Int16)?;
        staged.push(w);
    }
    commit_all(staged)?;
    eprintln!(
        "wrote {} ({} keys at {} fps, {:.3} s){}",
        out.display(),
        keys.times.len(),
        fps,
        duration,
        audio.map_or(String::new(), |(_, w)| format!(" and {}", w.display()))
    );
    Ok(())
}
