//! Tests of [`super::Head`].

use super::*;

fn head() -> Head {
    Head::new(Model::default_head()).unwrap()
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
    let settings = RenderSettings {
        width: 48,
        height: 32,
        samples: 1,
        frames_in_flight: 2,
        ..Default::default()
    };
    if let Err(e) = h.attach_renderer(settings) {
        panic!("no renderer (install mesa-vulkan-drivers): {e}");
    }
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
