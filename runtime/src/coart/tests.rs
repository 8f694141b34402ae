//! Tests of blending, constraints, fallbacks and streaming against batch.

use super::*;
use crate::model::ARTICULATORY_PARAMETERS;
use crate::phoneme::{Segment, Timeline};

/// The default mapping's parameter count.
const N: usize = ARTICULATORY_PARAMETERS.len();

fn timeline(phones: &[(&str, f64)]) -> Timeline {
    let mut t = Timeline::new();
    let mut at = 0.0;
    for (p, d) in phones {
        t.push(Segment::new(p, at, at + d)).unwrap();
        at += d;
    }
    t
}

fn names(m: &Mapping) -> Vec<&str> {
    m.parameters.iter().map(String::as_str).collect()
}

/// A pseudo-random utterance of `n` phones (deterministic).
fn random_timeline(n: usize, seed: u64) -> Timeline {
    let phones = [
        "a", "p", "i", "t", "u", "k", "m", "s", "aʊ", "f", "ɛ", "_", "l", "ɧ",
    ];
    let mut x = seed;
    let mut segs = Vec::new();
    for _ in 0..n {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let p = phones[(x >> 33) as usize % phones.len()];
        let d = 0.04 + ((x >> 20) % 1000) as f64 * 1.6e-4;
        segs.push((p, d));
    }
    timeline(&segs)
}

#[test]
fn bilabial_centre_is_closed_and_vowels_coarticulate() {
    let m = Mapping::default_mapping();
    let ev = Evaluator::for_mapping(&m)
        .unwrap()
        .with_timeline(&timeline(&[
            ("_", 0.2),
            ("a", 0.15),
            ("p", 0.1),
            ("a", 0.15),
            ("_", 0.2),
        ]));
    let mut y = vec![0.0; N];
    ev.eval(0.4, &mut y);
    assert!(y[0] <= 1e-6, "jaw at /p/ {}", y[0]);
    assert_eq!(y[4], 0.0);
    assert_eq!(y[5], 0.0);
    // The jaw opens in /a/ (its peak leads the acoustic centre; the 150 ms vowel undershoots
    // its careful target a little).
    let peak = (0..=30)
        .map(|i| {
            ev.eval(0.2 + 0.005 * f64::from(i), &mut y);
            y[0]
        })
        .fold(0.0f32, f32::max);
    assert!(peak > 0.4, "jaw open in /a/: {peak}");
    // Far into a long pause the rest target holds exactly.
    let ev = ev.with_timeline(&timeline(&[("a", 0.1), ("_", 3.0)]));
    ev.eval(2.0, &mut y);
    assert!(y.iter().all(|v| v.abs() < 1e-6), "{y:?}");
    // Round vowels round the lips through a consonant with little lip dominance.
    let ev = Evaluator::for_mapping(&m)
        .unwrap()
        .with_timeline(&timeline(&[("u", 0.12), ("t", 0.08), ("u", 0.12)]));
    ev.eval(0.16, &mut y);
    assert!(y[3] > 0.6, "lip rounding carries through /t/: {}", y[3]);
    assert!(
        (ev.lookahead() - f64::from(super::default::DEFAULT_LOOKAHEAD_S)).abs() < 1e-5,
        "{}",
        ev.lookahead()
    );
}

#[test]
fn lookahead_truncates_influence_before_an_onset() {
    for cut in [0.05f32, 0.1, 0.15, 0.3] {
        let mut m = Mapping::default_mapping();
        m.lookahead_s = Some(cut);
        let with_p = timeline(&[("_", 0.2), ("a", 0.6), ("p", 0.1), ("a", 0.4), ("_", 0.2)]);
        let without = timeline(&[("_", 0.2), ("a", 0.6), ("a", 0.1), ("a", 0.4), ("_", 0.2)]);
        let a = Evaluator::for_mapping(&m).unwrap().with_timeline(&with_p);
        let b = Evaluator::for_mapping(&m).unwrap().with_timeline(&without);
        assert!((a.lookahead() - f64::from(cut)).abs() < 1e-5);
        let (mut ya, mut yb) = (vec![0.0; N], vec![0.0; N]);
        let onset = 0.8;
        for i in 0..200 {
            let t = onset - f64::from(cut) - 0.3 + i as f64 * 0.0015;
            if t >= onset - f64::from(cut) {
                break;
            }
            a.eval(t, &mut ya);
            b.eval(t, &mut yb);
            assert_eq!(
                ya,
                yb,
                "look-ahead {cut}: /p/ is seen {} s ahead",
                onset - t
            );
        }
        // Within the look-ahead the /p/ starts to close the jaw.
        let t = onset - 0.3 * f64::from(cut);
        a.eval(t, &mut ya);
        b.eval(t, &mut yb);
        assert!(
            ya[0] < yb[0] - 1e-3,
            "look-ahead {cut}: {} vs {}",
            ya[0],
            yb[0]
        );
    }
    let mut m = Mapping::default_mapping();
    m.lookahead_s = Some(-0.1);
    assert!(m.validate().unwrap_err().contains("lookahead_s"));
}

#[test]
fn output_maps_by_name_onto_any_parameters() {
    let m = Mapping::default_mapping();
    let ev = Evaluator::for_parameters(&m, &["blink", "jaw_open"], vec![0.5, 0.0])
        .unwrap()
        .with_timeline(&timeline(&[("a", 0.2)]));
    let mut y = [0.0; 2];
    ev.eval(0.1, &mut y);
    assert_eq!(y[0], 0.5);
    assert!(y[1] > 0.3);
    assert_eq!(ev.unmapped().len(), N - 1);
}

#[test]
fn unknown_symbols_fall_back_once() {
    let mut m = Mapping::default_mapping();
    m.phones.remove("ɫ");
    let tl = timeline(&[
        ("ɫ", 0.1),
        ("Q#", 0.1),
        ("Q#", 0.1),
        ("tʰ", 0.1),
        ("aː", 0.1),
    ]);
    let ev = Evaluator::for_mapping(&m).unwrap().with_timeline(&tl);
    let f = ev.fallbacks();
    assert_eq!(f.len(), 2, "{f:?}");
    assert_eq!((f[0].symbol.as_str(), f[0].used.as_str()), ("ɫ", "l"));
    assert_eq!((f[1].symbol.as_str(), f[1].used.as_str()), ("Q#", "_"));
}

#[test]
fn streaming_equals_batch_with_eviction() {
    for lookahead in [None, Some(0.06), Some(0.15), Some(0.3)] {
        let mut m = Mapping::default_mapping();
        m.lookahead_s = lookahead;
        streaming_equals_batch(&m);
    }
}

fn streaming_equals_batch(m: &Mapping) {
    let m = m.clone();
    let tl = random_timeline(300, 7);
    let batch = Evaluator::for_mapping(&m).unwrap().with_timeline(&tl);
    for onset_only in [false, true] {
        let mut s = Stream::for_parameters(&m, &names(&m), vec![0.0; N]).unwrap();
        let fps = 100.0;
        let mut frame = 0usize;
        let (mut a, mut b) = (vec![0.0; N], vec![0.0; N]);
        let mut max_held = 0;
        let mut check = |s: &mut Stream, upto: f64, frame: &mut usize| {
            while (*frame as f64) / fps <= upto && (*frame as f64) / fps <= tl.end() + 0.5 {
                let t = *frame as f64 / fps;
                s.advance(t);
                s.eval(t, &mut a);
                batch.eval(t, &mut b);
                assert_eq!(a, b, "frame {frame} at {t}, onset_only {onset_only}");
                *frame += 1;
            }
        };
        for seg in tl.segments() {
            if onset_only {
                s.push_onset(&seg.phone, seg.start).unwrap();
            } else {
                s.push(&seg.phone, seg.start, seg.duration()).unwrap();
            }
            let h = s.horizon();
            check(&mut s, h, &mut frame);
            max_held = max_held.max(s.held());
        }
        s.finish(Some(tl.end()));
        check(&mut s, f64::INFINITY, &mut frame);
        assert!(frame as f64 / fps > tl.end());
        assert!(max_held < 120, "held {max_held} segments");
    }
}

#[test]
fn stream_memory_stays_flat_and_late_segments_are_rejected() {
    let m = Mapping::default_mapping();
    let mut s = Stream::for_parameters(&m, &names(&m), vec![0.0; N]).unwrap();
    let mut y = vec![0.0; N];
    let mut max_held = 0;
    for i in 0..200_000 {
        let t = i as f64 * 0.07;
        s.push(["a", "p", "s", "i"][i % 4], t, 0.07).unwrap();
        s.advance(t - 0.1);
        s.eval(t - 0.1, &mut y);
        max_held = max_held.max(s.held());
    }
    assert!(max_held < 150, "held {max_held}");
    let last = 199_999.0 * 0.07;
    assert!(matches!(
        s.push("a", last - 1.0, 0.1),
        Err(crate::phoneme::Rejected::OutOfOrder { .. })
    ));
    assert!(s.horizon() < last && s.horizon() > last - 1.0);
    // An overlapping segment cuts the previous one.
    s.push("m", last + 0.03, 0.05).unwrap();
    s.finish(None);
    assert_eq!(s.horizon(), f64::INFINITY);
}

#[test]
fn a_pushed_phone_shows_in_the_next_frame() {
    let m = Mapping::default_mapping();
    let mut s = Stream::for_parameters(&m, &names(&m), vec![0.0; N]).unwrap();
    s.push_onset("a", 0.0).unwrap();
    s.push_onset("a", 0.1).unwrap();
    let mut before = vec![0.0; N];
    s.eval(0.21, &mut before);
    s.push_onset("p", 0.2).unwrap();
    let mut after = vec![0.0; N];
    s.eval(0.21, &mut after);
    assert!(after[0] < before[0] - 0.1, "{} vs {}", after[0], before[0]);
    assert!(s.push("a", f64::NAN, 0.1).is_err());
    assert!(s.push("a", 0.3, -1.0).is_err());
    assert!(s.push_onset("a", f64::INFINITY).is_err());
    // Nothing was lost by the rejected pushes: the open /p/ still closes the lips.
    s.eval(0.21, &mut before);
    assert_eq!(before, after);
}

#[test]
fn class_constraints_apply_to_every_phone_of_the_class() {
    let mut m = Mapping::default_mapping();
    m.constraints = vec![Constraint {
        name: "open back vowels".into(),
        phones: Vec::new(),
        class: vec!["vowel".into(), "back".into(), "open".into()],
        hold: 0.5,
        ramp_s: 0.02,
        params: [(
            "jaw_open".to_string(),
            Bound {
                max: Some(0.2),
                ..Bound::default()
            },
        )]
        .into(),
    }];
    let ev = Evaluator::for_mapping(&m)
        .unwrap()
        .with_timeline(&timeline(&[("a", 0.15), ("ɑː", 0.15), ("ɒ", 0.15)]));
    let mut y = vec![0.0; N];
    ev.eval(0.075, &mut y);
    assert!(y[0] > 0.3, "/a/ is front: {}", y[0]);
    for t in [0.225, 0.375] {
        ev.eval(t, &mut y);
        assert!(y[0] <= 0.2 + 1e-6, "{t}: {}", y[0]);
    }
}

/// The default head's outer-lip distance (the UL–LL coil sites) at the centre of a long vowel
/// `v` between pauses, with the jaw held at `jaw` (the mapping's own jaw when `None`).
fn outer_lip_distance(v: &str, jaw: Option<f32>) -> f32 {
    let model = crate::model::Model::default_head();
    let ev = Evaluator::new(&Mapping::default_mapping(), &model)
        .unwrap()
        .with_timeline(&timeline(&[("_", 0.3), (v, 0.3), ("_", 0.3)]));
    let mut params = vec![0.0; ev.parameter_count()];
    ev.eval(0.45, &mut params);
    if let Some(j) = jaw {
        params[model.param_index("jaw_open").unwrap()] = j;
    }
    let mut pose = model.rest_pose();
    model.deform(&params, &mut pose);
    let at = |name: &str| model.position(&pose, model.landmark(name).unwrap());
    at("upper_lip_outer_mid").distance(at("lower_lip_outer_mid"))
}

/// Real speakers part the lips (the coils on the vermilion) most in spread /i/, with a nearly
/// closed jaw: the lips' own opening differs per vowel, independently of the jaw
/// (docs/coarticulation.md, "Lips"). With the jaw held equal, /i/ parts the lips more than /ɑ/,
/// /ɑ/ more than the neutral /ə/, and rounded /u/ least; with each vowel's own jaw, /ɑ/ still
/// opens widest.
#[test]
fn spread_vowels_part_the_lips_beyond_the_jaw() {
    let jaw = Some(0.15);
    let (i, a, schwa, u) = (
        outer_lip_distance("i", jaw),
        outer_lip_distance("ɑ", jaw),
        outer_lip_distance("ə", jaw),
        outer_lip_distance("u", jaw),
    );
    assert!(i > a + 2.0, "equal jaw: /i/ {i} mm, /ɑ/ {a} mm");
    assert!(a > schwa + 0.5, "equal jaw: /ɑ/ {a} mm, /ə/ {schwa} mm");
    assert!(schwa > u + 0.5, "equal jaw: /ə/ {schwa} mm, /u/ {u} mm");
    let (i, a) = (outer_lip_distance("i", None), outer_lip_distance("ɑ", None));
    assert!(a > i + 2.0, "own jaw: /ɑ/ {a} mm, /i/ {i} mm");
}

/// A short vowel in connected speech falls short of its jaw opening towards the consonants'
/// high jaw (undershoot towards the context), so a 40 ms /ə/ between /s/s opens the jaw less
/// than a 200 ms one, and /ə/ itself is undershot, not only the other vowels.
#[test]
fn short_vowels_keep_the_jaw_nearer_closed() {
    let m = Mapping::default_mapping();
    let jaw_peak = |d: f64| {
        let ev = Evaluator::for_mapping(&m)
            .unwrap()
            .with_timeline(&timeline(&[
                ("_", 0.3),
                ("s", 0.1),
                ("ə", d),
                ("s", 0.1),
                ("_", 0.3),
            ]));
        let mut y = vec![0.0; N];
        (0..200)
            .map(|k| {
                ev.eval(0.3 + 0.005 * f64::from(k), &mut y);
                y[0]
            })
            .fold(0.0f32, f32::max)
    };
    let target = m.phones["ə"].target[0];
    let reduced = m.undershoot.as_ref().unwrap().toward[0];
    assert!(
        reduced < 0.6 * target,
        "reduced jaw {reduced}, /ə/ {target}"
    );
    let (short, long) = (jaw_peak(0.04), jaw_peak(0.2));
    assert!(
        long > 0.8 * target,
        "200 ms /ə/: jaw {long}, target {target}"
    );
    // (Undershoot towards /ə/'s own jaw gave 0.46 here: only the blend with the /s/s.)
    assert!(short < 0.4 * long, "40 ms /ə/ jaw {short}, 200 ms {long}");
}

#[test]
fn diphthongs_glide_from_their_first_vowel_to_their_second() {
    // /aɪ/ opens the jaw and lowers the tongue body early and closes and raises them late; /ɔɪ/
    // rounds the lips early and not late. Not one target held throughout.
    let m = Mapping::default_mapping();
    assert!(!m.phones.contains_key("aɪ") && !m.phones.contains_key("ɔɪ"));
    let at = |d: &str, t: f64| {
        let ev = Evaluator::for_mapping(&m)
            .unwrap()
            .with_timeline(&timeline(&[("t", 0.08), (d, 0.3), ("t", 0.08)]));
        let mut y = vec![0.0; 12];
        ev.eval(t, &mut y);
        y
    };
    let (early, late) = (at("aɪ", 0.08 + 0.075), at("aɪ", 0.08 + 0.225));
    assert!(early[0] > late[0] + 0.15, "jaw {} -> {}", early[0], late[0]);
    assert!(late[9] > early[9] + 0.3, "body {} -> {}", early[9], late[9]);
    let (early, late) = (at("ɔɪ", 0.08 + 0.075), at("ɔɪ", 0.08 + 0.225));
    assert!(
        early[3] > late[3] + 0.2,
        "rounding {} -> {}",
        early[3],
        late[3]
    );
    // No fallback: both halves are the mapping's own vowels.
    let ev = Evaluator::for_mapping(&m)
        .unwrap()
        .with_timeline(&timeline(&[("aɪ", 0.2), ("eɪ", 0.2), ("əʊ", 0.2)]));
    assert!(ev.fallbacks().is_empty(), "{:?}", ev.fallbacks());
}

/// What a consonant does not specify stays at the neutral position (/ə/'s targets), not at the
/// closed rest: the lips keep /ə/'s opening through a long /s/ and the tongue tip its vowel
/// height through a long /p/. The tongue tip of a vowel does not depend on its openness (the
/// jaw lowers it), and English /ɹ/ narrows the lips as far as /w/, while /ʃ/ opens them wider
/// than the neutral position.
#[test]
fn consonants_leave_what_they_do_not_specify_neutral() {
    let m = Mapping::default_mapping();
    let centre = |c: &str, p: usize| {
        let ev = Evaluator::for_mapping(&m)
            .unwrap()
            .with_timeline(&timeline(&[("ə", 0.15), (c, 0.3), ("ə", 0.15)]));
        let mut y = vec![0.0; N];
        ev.eval(0.3, &mut y);
        y[p]
    };
    let schwa = &m.phones["ə"].target;
    for p in [4, 5] {
        let (s, n) = (centre("s", p), schwa[p]);
        assert!(
            n > 0.1 && (s - n).abs() < 0.01,
            "lips {p} at /s/ {s}, /ə/ {n}"
        );
    }
    let (tip, n) = (centre("p", 10), schwa[10]);
    assert!((tip - n).abs() < 0.01, "tip at /p/ {tip}, /ə/ {n}");
    for v in ["i", "ɑ", "u", "ʌ"] {
        assert_eq!(m.phones[v].target[10], n, "tip target of /{v}/");
    }
    for p in [4, 5] {
        assert_eq!(m.phones["ɹ"].target[p], m.phones["w"].target[p]);
        let (sh, s) = (centre("ʃ", p), centre("s", p));
        assert!(sh > s + 0.2, "lips {p} at /ʃ/ {sh}, /s/ {s}");
    }
}
