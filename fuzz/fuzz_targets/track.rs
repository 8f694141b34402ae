//! Track TSV files: parse, then sample, resample and slice what was accepted.
#![no_main]

use libfuzzer_sys::fuzz_target;
use talkinghead::track::read_tsv;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(t) = read_tsv("fuzz", text) else {
        return;
    };
    let mut out = vec![0.0f32; t.names().len()];
    t.sample(t.start() + 0.5 / t.rate(), &mut out);
    t.sample(f64::NAN, &mut out);
    let _ = t.slice(t.start(), t.end());
    if t.len() < 10_000 && t.rate() < 1000.0 {
        let _ = t.resample(t.rate() * 0.5);
    }
});
