//! Mapping files: parse, validate, and evaluate a short utterance with what was accepted.
#![no_main]

use libfuzzer_sys::fuzz_target;
use talkinghead::coart::{Evaluator, Mapping};
use talkinghead::phoneme::{Segment, Timeline};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(m) = Mapping::from_json("fuzz", text) else {
        return;
    };
    let tl = Timeline::from_segments([
        Segment::new("a", 0.0, 0.1),
        Segment::new("p", 0.1, 0.2),
        Segment::new("u", 0.2, 0.3),
    ])
    .unwrap();
    let ev = Evaluator::for_mapping(&m).unwrap().with_timeline(&tl);
    let mut y = vec![0.0f32; m.parameters.len()];
    for i in 0..8 {
        ev.eval(i as f64 * 0.05, &mut y);
        assert!(y.iter().all(|v| v.is_finite()), "{y:?}");
    }
});
