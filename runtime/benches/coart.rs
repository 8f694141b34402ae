//! Benchmark (not a test): evaluating coarticulation for one frame of a 10-second utterance
//! with the default mapping, batch and streaming. Prints the median microseconds a frame over
//! repeated passes. Target (DESIGN.md): ≤ 10 µs a frame.
//!
//! Run: `cargo bench -p talkinghead --bench coart`.

use std::time::Instant;

use talkinghead::coart::{Evaluator, Mapping, Stream};
use talkinghead::phoneme::{Segment, Timeline};
use talkinghead::Model;

fn utterance(seconds: f64) -> Timeline {
    let phones = [
        "a", "p", "i", "t", "u", "k", "m", "s", "aʊ", "f", "ɛ", "l", "ɧ", "oː", "n", "ə", "r", "eɪ",
    ];
    let mut t = Timeline::new();
    let mut at = 0.0;
    let mut x: u64 = 99;
    while at < seconds {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let p = phones[(x >> 33) as usize % phones.len()];
        let d = 0.05 + ((x >> 20) % 100) as f64 * 0.001;
        t.push(Segment::new(p, at, at + d)).expect("ordered");
        at += d;
    }
    t
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let model = Model::default_head();
    let mapping = Mapping::default_mapping();
    let tl = utterance(10.0);
    let ev = Evaluator::new(&mapping, &model)
        .expect("default mapping")
        .with_timeline(&tl);
    let frames = 6000; // 10 s at 600 Hz, to have enough work per pass
    let mut out = vec![0.0f32; model.parameters.len()];
    let mut sink = 0.0f32;
    let mut passes = Vec::new();
    for _ in 0..41 {
        let start = Instant::now();
        for i in 0..frames {
            ev.eval(i as f64 * 10.0 / frames as f64, &mut out);
            sink += out[0];
        }
        passes.push(start.elapsed().as_secs_f64() * 1e6 / frames as f64);
    }
    let batch = median(passes);

    let mut passes = Vec::new();
    for _ in 0..21 {
        let mut s = Stream::new(&mapping, &model).expect("default mapping");
        let segs = tl.segments();
        let mut next = 0;
        let start = Instant::now();
        for i in 0..frames {
            let t = i as f64 * 10.0 / frames as f64;
            while next < segs.len() && segs[next].start <= t + 0.5 {
                let g = &segs[next];
                let _ = s.push(&g.phone, g.start, g.duration());
                next += 1;
            }
            s.advance(t);
            s.eval(t, &mut out);
            sink += out[0];
        }
        passes.push(start.elapsed().as_secs_f64() * 1e6 / frames as f64);
    }
    let stream = median(passes);
    println!(
        "coart: 10 s utterance, {} segments, {} parameters, look-ahead {:.3} s",
        tl.segments().len(),
        model.parameters.len(),
        ev.lookahead()
    );
    println!("coart batch eval:     median {batch:.3} µs/frame (target ≤ 10)");
    println!("coart streaming eval: median {stream:.3} µs/frame (push + advance + eval)");
    if sink.is_nan() {
        println!("(unreachable)");
    }
}
