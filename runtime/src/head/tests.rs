//! Tests of [`super::Head`].

use super::*;
use crate::render::RenderSettings;

fn head() -> Head {
    Head::new(Model::default_head()).unwrap()
}

/// Attaches a `width` × `height` renderer without multisampling, keeping `frames_in_flight`
/// frames (the software Vulkan adapter in CI).
pub(crate) fn attach_small_renderer(
    h: &mut Head,
    width: u32,
    height: u32,
    frames_in_flight: usize,
) {
    let settings = RenderSettings {
        width,
        height,
        samples: 1,
        frames_in_flight,
        ..Default::default()
    };
    if let Err(e) = h.attach_renderer(settings) {
        panic!("no renderer (install mesa-vulkan-drivers): {e}");
    }
}

#[test]
fn pushed_bilabial_closes_the_lips() {
    let mut h = head();
    h.push_phoneme("a", 0.0, 0.15).unwrap();
    h.push_phoneme("p", 0.15, 0.1).unwrap();
    h.push_phoneme("a", 0.25, 0.15).unwrap();
    h.finish(0.4).unwrap();
    let open = h.measures_at(0.07).unwrap().lip_aperture_mm;
    let closed = h.measures_at(0.2).unwrap().lip_aperture_mm;
    assert!(open > 5.0 && closed < 1.0, "open {open} closed {closed}");
    assert_eq!(h.horizon(), f64::INFINITY);
    assert!((h.end() - 0.4).abs() < 1e-12);
}

#[test]
fn bad_arguments_are_errors() {
    let mut h = head();
    let mut y = vec![0.0; h.parameter_count() + 1];
    assert!(h.params_at(0.0, &mut y).is_err());
    y.pop();
    assert!(h.params_at(f64::NAN, &mut y).is_err());
    assert!(h.push_phoneme("a", f64::INFINITY, 0.1).is_err());
    assert!(h.push_phoneme("a", 0.0, -0.1).is_err());
    assert!(h.set_source(Source::Track).is_err());
    assert!(h.render_at(0.0, &mut [0; 16], 4).is_err());
    h.push_phoneme("a", 0.5, 0.1).unwrap();
    assert!(h.push_phoneme("a", 0.2, 0.1).is_err(), "out of order");
}

#[test]
fn submitted_frames_come_back_in_order_and_equal_rendered_ones() {
    let mut h = head();
    h.push_phoneme("a", 0.0, 0.2).unwrap();
    h.push_phoneme("m", 0.2, 0.2).unwrap();
    attach_small_renderer(&mut h, 48, 32, 2);
    let stride = 48 * 4;
    let mut direct = vec![0u8; stride * 32];
    h.render_at(0.3, &mut direct, stride).unwrap();
    h.submit_at(0.1).unwrap();
    h.submit_at(0.3).unwrap();
    assert!(h.submit_at(0.35).is_err(), "two frames in flight at most");
    let mut got = vec![0u8; stride * 32];
    assert_eq!(h.receive(&mut got, stride).unwrap(), Some(0.1));
    assert_ne!(got, direct);
    assert_eq!(h.receive(&mut got, stride).unwrap(), Some(0.3));
    assert_eq!(got, direct);
    assert_eq!(h.receive(&mut got, stride).unwrap(), None);
    assert_eq!(h.frames_in_flight(), 0);
}

#[test]
fn track_source_plays_the_track() {
    let mut h = head();
    let names = vec!["jaw_open".to_string()];
    let mut track = Track::new(names, 10.0, 0.0).unwrap();
    track.push_frame(&[0.0]).unwrap();
    track.push_frame(&[1.0]).unwrap();
    h.set_track(track);
    h.set_source(Source::Track).unwrap();
    let mut y = vec![0.0; h.parameter_count()];
    h.params_at(0.05, &mut y).unwrap();
    let j = h.model().param_index("jaw_open").unwrap();
    assert!((y[j] - 0.5).abs() < 1e-5, "{}", y[j]);
    assert!(h.measures_at(0.1).unwrap().incisor_gap_mm > 10.0);
}

/// The behaviour layer streams: frames evaluated as phoneme events arrive, each as soon as the
/// head's horizon passes it, are bit-identical to the frames of the finished utterance (no cue
/// changes a frame the horizon has declared final).
#[test]
fn behaviour_frames_at_the_horizon_equal_the_finished_utterances() {
    let settings = crate::behaviour::Settings {
        seed: 5,
        ..Default::default()
    };
    // Phrases of syllables, some vowels long (accents), with pauses (turns).
    let mut events = vec![("_", 0.0)];
    let mut t = 0.4;
    for phrase in 0..6 {
        for k in 0..8 {
            events.push(("t", t));
            t += 0.06;
            events.push((if (k + phrase) % 3 == 0 { "aː" } else { "a" }, t));
            t += if (k + phrase) % 3 == 0 { 0.18 } else { 0.08 };
        }
        events.push(("_", t));
        t += 0.5 + 0.1 * phrase as f64;
    }
    let end = t;
    let fps = 50.0;
    let mut batch = head();
    for &(p, o) in &events {
        batch.push_event(p, o).unwrap();
    }
    batch.finish(end).unwrap();
    batch.enable_behaviour(settings);
    let n = (end * fps) as usize;
    let frame = |h: &Head, i: usize| {
        let mut y = vec![0.0; h.parameter_count()];
        h.params_at(i as f64 / fps, &mut y).unwrap();
        y
    };
    let mut live = head();
    live.enable_behaviour(settings);
    let mut next = 0;
    let mut streamed = Vec::new();
    for &(p, o) in &events {
        live.push_event(p, o).unwrap();
        while next < n && (next as f64 / fps) <= live.horizon() {
            streamed.push(frame(&live, next));
            next += 1;
        }
    }
    live.finish(end).unwrap();
    let before_finish = streamed.len();
    while next < n {
        streamed.push(frame(&live, next));
        next += 1;
    }
    assert!(
        before_finish > n / 2,
        "{before_finish} of {n} frames streamed"
    );
    for (i, y) in streamed.iter().enumerate() {
        assert_eq!(y, &frame(&batch, i), "frame {i}");
    }
    assert!(live.cues().cues().len() > 12);
}
