//! WAV decoding of arbitrary bytes: nothing may panic; decoded audio is well formed.
#![no_main]

use libfuzzer_sys::fuzz_target;
use talkinghead::audio::Audio;

fuzz_target!(|data: &[u8]| {
    if let Ok(a) = Audio::from_bytes(std::path::Path::new("fuzz.wav"), data) {
        assert!(a.rate > 0 && a.channels > 0);
        assert_eq!(a.samples.len() % a.channels as usize, 0);
    }
});
