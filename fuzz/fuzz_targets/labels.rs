//! Every label-file reader (the first byte picks the format), then coarticulation over what it
//! read: nothing may panic, a timeline must be well formed and evaluate to finite values.
#![no_main]

use libfuzzer_sys::fuzz_target;
use talkinghead::coart::{Evaluator, Mapping};
use talkinghead::phoneme::{read_bytes, Format, ReadOptions};

fuzz_target!(|data: &[u8]| {
    let Some((&sel, body)) = data.split_first() else {
        return;
    };
    let format = [
        Format::Pho,
        Format::Lab,
        Format::TextGrid,
        Format::Polly,
        Format::Json,
        Format::Azure,
        Format::Oculus,
    ][sel as usize % 7];
    // The SSML check sees the same bytes as text.
    if let Ok(text) = std::str::from_utf8(body) {
        let _ = talkinghead::tts::check_ssml(text);
    }
    let Ok(tl) = read_bytes("fuzz", body, format, &ReadOptions::default()) else {
        return;
    };
    let mut prev_end = None;
    for s in tl.segments() {
        assert!(s.start.is_finite() && s.end.is_finite() && s.start < s.end);
        if let Some(e) = prev_end {
            assert!(s.start >= e);
        }
        prev_end = Some(s.end);
    }
    static EV: std::sync::OnceLock<Evaluator> = std::sync::OnceLock::new();
    let ev = EV
        .get_or_init(|| Evaluator::for_mapping(&Mapping::default_mapping()).unwrap())
        .clone()
        .with_timeline(&tl);
    let mut y = [0.0f32; 12];
    for s in tl.segments().iter().take(64) {
        ev.eval(s.centre(), &mut y);
        assert!(y.iter().all(|v| v.is_finite()), "{y:?}");
    }
});
