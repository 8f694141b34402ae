//! What makes eSpeak NG's output the same on every call (issue 16): the voice file with its
//! pitch flutter and roughness off, and the end of an utterance without the run of zeros whose
//! length depends on history (see `Espeak::steady_voice` in `espeak.rs`).

use std::path::{Path, PathBuf};

use super::PhonemeEvent;

/// Holds back the silence (samples exactly 0) at the end of what eSpeak produces, and the
/// events inside it, passing them on only when sound follows. At the end of an utterance
/// eSpeak NG 1.51 pads with a run of zeros whose length depends on what the process
/// synthesised before (155 or 1,014 samples after "a papa", by history; the samples before it
/// are the same): [`SilentTail::finish`] drops that run and gives the events that fell in it
/// the time of the utterance's last sound, so that it ends there, the same on every call.
pub(crate) struct SilentTail {
    rate: u32,
    /// Zeros held back.
    held: usize,
    /// Events at or after the first zero held back.
    events: Vec<PhonemeEvent>,
    /// Samples passed on.
    passed: u64,
}

impl SilentTail {
    pub(crate) fn new(rate: u32) -> SilentTail {
        SilentTail {
            rate,
            held: 0,
            events: Vec::new(),
            passed: 0,
        }
    }

    pub(crate) fn pass(
        &mut self,
        samples: &[i16],
        events: &[PhonemeEvent],
        sink: &mut dyn FnMut(&[i16], &[PhonemeEvent]) -> bool,
    ) -> bool {
        self.events.extend_from_slice(events);
        let Some(k) = samples.iter().rposition(|&v| v != 0) else {
            self.held += samples.len();
            return true;
        };
        let mut out = vec![0; self.held];
        out.extend_from_slice(&samples[..=k]);
        self.passed += out.len() as u64;
        self.held = samples.len() - k - 1;
        let end = self.passed;
        let (now, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.events)
            .into_iter()
            .partition(|e| e.sample < end);
        self.events = later;
        sink(&out, &now)
    }

    pub(crate) fn finish(&mut self, sink: &mut dyn FnMut(&[i16], &[PhonemeEvent]) -> bool) {
        if self.events.is_empty() {
            return;
        }
        let end = self.passed;
        let time = end as f64 / f64::from(self.rate.max(1));
        for e in &mut self.events {
            (e.sample, e.time) = (end, time);
        }
        sink(&[], &self.events);
    }
}

/// The voice file of eSpeak's voice `identifier` (`gmw/en`, `gmw/en+f3`, `mb/mb-en1`) under
/// its data folder `data`, with its variant's file after it and `flutter 0`, `roughness 8` last (see
/// `Espeak::steady_voice`); `None` where a file is not found.
pub(crate) fn steady_voice_file(data: &Path, identifier: &str) -> Option<String> {
    let (base, variant) = match identifier.split_once('+') {
        Some((b, v)) => (b, Some(v)),
        None => (identifier, None),
    };
    if base.is_empty() || base.contains("..") || variant.is_some_and(|v| v.contains("..")) {
        return None;
    }
    let read = |p: PathBuf| {
        std::fs::read(p)
            .ok()
            .map(|b| String::from_utf8_lossy(&b).into_owned())
    };
    let mut text =
        read(data.join("lang").join(base)).or_else(|| read(data.join("voices").join(base)))?;
    if let Some(v) = variant {
        text.push('\n');
        text.push_str(&read(data.join("voices").join("!v").join(v))?);
    }
    text.push_str("\nflutter 0\nroughness 8\n");
    Some(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_voice_files_append_the_variant_and_no_flutter_or_roughness() {
        let dir = std::env::temp_dir().join(format!("th-steady-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("lang/gmw")).unwrap();
        std::fs::create_dir_all(dir.join("voices/!v")).unwrap();
        std::fs::write(dir.join("lang/gmw/en"), "name English\nlanguage en\n").unwrap();
        std::fs::write(dir.join("voices/!v/f3"), "name f3\npitch 100 200\n").unwrap();
        let t = steady_voice_file(&dir, "gmw/en+f3").unwrap();
        assert!(t.starts_with("name English"), "{t}");
        assert!(t.contains("pitch 100 200"), "{t}");
        assert!(t.trim_end().ends_with("flutter 0\nroughness 8"), "{t}");
        assert!(steady_voice_file(&dir, "gmw/xx").is_none());
        assert!(steady_voice_file(&dir, "../gmw/en").is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
