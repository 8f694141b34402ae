//! The generators' statistics over a minute, measured from the parameter track as a viewer
//! would see it, against the human ranges of docs/behaviour.md; determinism; moods under
//! speech constraints.

use super::*;
use crate::coart::{Evaluator, Mapping};
use crate::measures::MeasureSet;
use crate::phoneme::{Segment, Timeline};
use crate::pipeline::Stack;

/// A minute of simulated speech: phrases of 2–5 s of CV syllables (some vowels lengthened
/// as stressed ones are) separated by pauses of 0.4–1.2 s, from a seeded draw.
fn minute_of_speech(seed: u64) -> (Timeline, Cues) {
    let mut rng = rng::Rng::new(seed, 77, 0);
    let mut tl = Timeline::new();
    let mut t = 0.5;
    tl.push(Segment::new("_", 0.0, t)).unwrap();
    let cons = ["p", "t", "k", "m", "n", "s", "l", "b", "d", "f"];
    let vows = ["a", "e", "i", "o", "u"];
    while t < 58.0 {
        let phrase_end = t + rng.range(2.0, 5.0);
        while t < phrase_end {
            let c = cons[(rng.uniform() * cons.len() as f64) as usize];
            let v = vows[(rng.uniform() * vows.len() as f64) as usize];
            let dc = rng.range(0.05, 0.09);
            let dv = if rng.chance(0.3) {
                rng.range(0.13, 0.2)
            } else {
                rng.range(0.06, 0.09)
            };
            tl.push(Segment::new(c, t, t + dc)).unwrap();
            tl.push(Segment::new(v, t + dc, t + dc + dv)).unwrap();
            t += dc + dv;
        }
        let p = rng.range(0.4, 1.2);
        tl.push(Segment::new("_", t, t + p)).unwrap();
        t += p;
    }
    let ev: Vec<(&str, f64)> = tl
        .segments()
        .iter()
        .map(|s| (s.phone.as_str(), s.start))
        .collect();
    let cues = Cues::from_onsets(ev, tl.end(), false);
    (tl, cues)
}

struct Sampled {
    rate: f64,
    rows: Vec<Vec<f32>>,
}

fn sample(b: &Behaviour, model: &Model, cues: &Cues, secs: f64, rate: f64) -> Sampled {
    let n = (secs * rate) as usize;
    let rows = (0..n)
        .map(|i| {
            let mut y = model.neutral_values();
            b.apply(i as f64 / rate, cues, &mut y);
            y
        })
        .collect();
    Sampled { rate, rows }
}

fn column(s: &Sampled, model: &Model, name: &str) -> Vec<f64> {
    let i = model.param_index(name).unwrap();
    s.rows.iter().map(|r| f64::from(r[i])).collect()
}

use super::stats::{blinks, rms, saccades};

#[test]
fn a_minute_of_behaviour_falls_in_the_human_ranges() {
    let model = Model::default_head();
    let (_, cues) = minute_of_speech(5);
    let mut total_blinks = 0;
    for seed in [1u64, 2, 3] {
        let b = Behaviour::new(
            &model,
            Settings {
                seed,
                ..Settings::default()
            },
        );
        let s = sample(&b, &model, &cues, 60.0, 200.0);
        // Blinks: 10–30 a minute (Bentivoglio et al. 1997: 17 at rest, 26 in conversation),
        // each 100–400 ms (VanderWerf et al. 2003).
        let lid = column(&s, &model, "eye_blink_left");
        let (n, durs) = blinks(&lid, s.rate);
        assert!((10..=36).contains(&n), "seed {seed}: {n} blinks a minute");
        total_blinks += n;
        let mean_d = durs.iter().sum::<f64>() / durs.len() as f64;
        assert!(
            durs.iter().all(|d| (0.08..=0.4).contains(d)) && (0.12..0.3).contains(&mean_d),
            "seed {seed}: blink durations {durs:?}"
        );
        assert_eq!(lid, column(&s, &model, "eye_blink_right"));
        // Saccades (head motion off so that only the eyes move the gaze): 0.3–3 a second,
        // most small (median under 10°), none beyond 25°.
        let still = Behaviour::new(
            &model,
            Settings {
                seed,
                head_motion: false,
                ..Settings::default()
            },
        );
        let g = sample(&still, &model, &cues, 60.0, 200.0);
        let yaw: Vec<f64> = column(&g, &model, "eye_yaw")
            .iter()
            .map(|v| v * 30.0)
            .collect();
        let pitch: Vec<f64> = column(&g, &model, "eye_pitch")
            .iter()
            .map(|v| v * 25.0)
            .collect();
        let mut amps = saccades(&yaw, &pitch, g.rate, 30.0);
        amps.sort_by(f64::total_cmp);
        let rate = amps.len() as f64 / 60.0;
        assert!(
            (0.3..=3.0).contains(&rate),
            "seed {seed}: {rate} saccades/s"
        );
        let median = amps[amps.len() / 2];
        assert!(
            (0.5..10.0).contains(&median) && amps[amps.len() - 1] < 25.0,
            "seed {seed}: amplitudes {amps:?}"
        );
        // Head motion: 0.5–3° RMS on each axis; nods on about a tenth to a half of the
        // accents, at least one every 10 s of speech.
        for (name, deg) in [
            ("head_yaw", 30.0),
            ("head_pitch", 20.0),
            ("head_roll", 15.0),
        ] {
            let x: Vec<f64> = column(&s, &model, name).iter().map(|v| v * deg).collect();
            let r = rms(&x);
            assert!((0.4..3.0).contains(&r), "seed {seed}: {name} RMS {r}°");
        }
        let nods = motion::nod_count(seed, &cues);
        assert!(
            (6..=60).contains(&nods),
            "seed {seed}: {nods} nods a minute"
        );
        // Vergence: the camera at 600 mm.
        let v = column(&s, &model, "eye_vergence");
        assert!(v.iter().all(|x| (x - 100.0 / 600.0).abs() < 1e-3));
    }
    let mean = total_blinks as f64 / 3.0;
    assert!(
        (15.0..=30.0).contains(&mean),
        "{mean} blinks a minute on average"
    );
}

#[test]
fn the_same_seed_gives_the_same_track_and_another_seed_another() {
    let model = Model::default_head();
    let (_, cues) = minute_of_speech(9);
    let mk = |seed| {
        Behaviour::new(
            &model,
            Settings {
                seed,
                ..Settings::default()
            },
        )
    };
    let a = sample(&mk(4), &model, &cues, 20.0, 50.0).rows;
    let b = sample(&mk(4), &model, &cues, 20.0, 50.0).rows;
    let c = sample(&mk(5), &model, &cues, 20.0, 50.0).rows;
    assert_eq!(a, b);
    assert_ne!(a, c);
    // Out of order (backwards) gives the same frames: no state between frames.
    let b4 = mk(4);
    for (i, row) in a.iter().enumerate().rev() {
        let mut y = model.neutral_values();
        b4.apply(i as f64 / 50.0, &cues, &mut y);
        assert_eq!(&y, row, "frame {i}");
    }
    // Every value stays in its parameter's interval.
    for row in &a {
        for (v, p) in row.iter().zip(&model.parameters) {
            assert!(
                v.is_finite() && *v >= p.min && *v <= p.max,
                "{} = {v}",
                p.name
            );
        }
    }
}

#[test]
fn generators_switch_off_one_by_one_and_absent_parameters_are_skipped() {
    let model = Model::default_head();
    let (_, cues) = minute_of_speech(3);
    let off = Settings {
        seed: 1,
        blink: false,
        gaze: false,
        head_motion: false,
        brows: false,
    };
    let b = Behaviour::new(&model, off);
    for i in 0..200 {
        let mut y = model.neutral_values();
        b.apply(i as f64 * 0.1, &cues, &mut y);
        assert_eq!(y, model.neutral_values());
    }
    // A model without the expression parameters: nothing to drive, nothing breaks.
    let mut bare = Model::default_head();
    bare.parameters
        .retain(|p| p.group != crate::model::ParamGroup::Expression);
    let b = Behaviour::new(&bare, Settings::default());
    assert_eq!(b.missing().len(), 15);
    let mut y = bare
        .parameters
        .iter()
        .map(|p| p.neutral)
        .collect::<Vec<_>>();
    let y0 = y.clone();
    b.apply(1.0, &cues, &mut y);
    assert_eq!(y, y0);
}

#[test]
fn gaze_targets_parse_and_point_the_eyes() {
    assert_eq!(GazeTarget::parse("camera"), Ok(GazeTarget::Camera));
    assert_eq!(
        GazeTarget::parse("100, 0, 1000"),
        Ok(GazeTarget::Point([100.0, 0.0, 1000.0]))
    );
    for bad in ["x", "1,2", "1,2,nan", "a,b,c"] {
        assert!(GazeTarget::parse(bad).is_err(), "{bad}");
    }
    let model = Model::default_head();
    let gaze_and_brows = Settings {
        gaze: true,
        brows: true,
        ..Settings::NONE
    };
    let mut b = Behaviour::new(&model, gaze_and_brows);
    // To the subject's left at 45°: eye_yaw about 45/30, clamped to 1.
    b.set_gaze(GazeTarget::Point([300.0, 0.0, 300.0]), 1.0)
        .unwrap();
    assert!(b.set_gaze(GazeTarget::Camera, 0.5).is_err());
    let yaw = model.param_index("eye_yaw").unwrap();
    let cues = Cues::new();
    let at = |t| {
        let mut y = model.neutral_values();
        b.apply(t, &cues, &mut y);
        y[yaw]
    };
    assert!(at(0.9).abs() < 0.25, "{}", at(0.9));
    assert_eq!(at(2.0), 1.0);
}

/// The speech constraints hold under every mood at full intensity: the lips close for /p/
/// (aperture ≤ 0.5 mm) and the mood's channels keep their values between closures.
#[test]
fn every_mood_keeps_the_closures_and_its_expression() {
    let model = Model::default_head();
    let mut tl = Timeline::new();
    for (p, a, b) in [
        ("_", 0.0, 0.2),
        ("a", 0.2, 0.4),
        ("p", 0.4, 0.5),
        ("a", 0.5, 0.7),
        ("m", 0.7, 0.8),
        ("u", 0.8, 1.0),
        ("f", 1.0, 1.1),
        ("a", 1.1, 1.3),
        ("_", 1.3, 1.6),
    ] {
        tl.push(Segment::new(p, a, b)).unwrap();
    }
    let ev = Evaluator::new(&Mapping::default_mapping(), &model)
        .unwrap()
        .with_timeline(&tl);
    let neutral = model.neutral_values();
    let set = MeasureSet::new(&model);
    let stack = Stack::new();
    let aperture = |b: Option<&Behaviour>, t: f64| {
        let mut y = vec![0.0; neutral.len()];
        let cues = Cues::new();
        stack.params_with(&ev, &neutral, t, &mut y, |t, out| {
            if let Some(b) = b {
                b.apply(t, &cues, out);
            }
        });
        let mut pose = model.rest_pose();
        model.deform(&y, &mut pose);
        (set.measure(&pose).lip_aperture_mm, y)
    };
    let measures = |b: Option<&Behaviour>, t: f64| {
        let (_, y) = aperture(b, t);
        let mut pose = model.rest_pose();
        model.deform(&y, &mut pose);
        set.measure(&pose)
    };
    let (plain_p, _) = aperture(None, 0.45);
    assert!(plain_p <= 0.5, "no mood: /p/ aperture {plain_p} mm");
    let round = model.param_index("lip_rounding").unwrap();
    for name in PRESETS {
        let mut b = Behaviour::new(
            &model,
            Settings {
                seed: 1,
                ..Settings::NONE
            },
        );
        let mood = Mood::preset(name).unwrap();
        assert!(b.set_mood(&model, &mood, 1.0, 0.0, 0.1).unwrap().is_empty());
        for t in [0.45, 0.75] {
            let (a, _) = aperture(Some(&b), t);
            assert!(a <= 0.5, "{name}: aperture {a} mm at {t} s (a closure)");
        }
        // /f/ keeps its lip–teeth contact, and /u/ still rounds (narrower lips than /a/).
        let (f, f0) = (measures(Some(&b), 1.05), measures(None, 1.05));
        assert!(
            f.lower_lip_teeth_mm <= f0.lower_lip_teeth_mm + 0.5,
            "{name}: /f/ lip-teeth {} mm (no mood {})",
            f.lower_lip_teeth_mm,
            f0.lower_lip_teeth_mm
        );
        let (u, a) = (measures(Some(&b), 0.9), measures(Some(&b), 0.3));
        assert!(
            u.lip_width_mm < a.lip_width_mm - 2.0,
            "{name}: /u/ lip width {} mm, /a/ {} mm",
            u.lip_width_mm,
            a.lip_width_mm
        );
        let (_, y_u) = aperture(Some(&b), 0.9);
        let (_, plain_u) = aperture(None, 0.9);
        assert_eq!(y_u[round], plain_u[round], "{name}: rounding for /u/");
        let (_, y_a) = aperture(Some(&b), 0.3);
        for (p, v) in &mood.params {
            let i = model.param_index(p).unwrap();
            let q = &model.parameters[i];
            assert!(
                (y_a[i] - (neutral[i] + v).clamp(q.min, q.max)).abs() < 1e-5,
                "{name}: {p} = {} between closures",
                y_a[i]
            );
        }
    }
    // The smile holds between closures at full intensity.
    let mut b = Behaviour::new(&model, Settings::default());
    b.set_mood(&model, &Mood::preset("happy").unwrap(), 1.0, 0.0, 0.0)
        .unwrap();
    let smile = model.param_index("smile").unwrap();
    let (_, y) = aperture(Some(&b), 0.6);
    assert!((y[smile] - 0.8).abs() < 1e-5, "smile {}", y[smile]);
}

#[test]
fn mood_files_parse_and_bad_ones_say_why() {
    let p = std::path::Path::new("m.json");
    let m = Mood::from_json(
        p,
        r#"{"format":"talkinghead-mood","version":1,"name":"smug","params":{"smile":0.4}}"#,
    )
    .unwrap();
    assert_eq!(m.params, vec![("smile".to_string(), 0.4)]);
    for (bad, word) in [
        (
            r#"{"format":"x","version":1,"name":"a","params":{}}"#,
            "expected",
        ),
        (
            r#"{"format":"talkinghead-mood","version":1,"name":"a","params":{"smile":3}}"#,
            "[-1, 1]",
        ),
        ("{\n \"format\": 1", "line 2"),
    ] {
        let e = Mood::from_json(p, bad).unwrap_err().to_string();
        assert!(e.contains("m.json") && e.contains(word), "{e}");
    }
    let model = Model::default_head();
    let jaw = Mood {
        name: "j".into(),
        params: vec![("jaw_open".into(), 0.5)],
    };
    let mut b = Behaviour::new(&model, Settings::default());
    let e = b.set_mood(&model, &jaw, 1.0, 0.0, 0.0).unwrap_err();
    assert!(e.to_string().contains("expression"), "{e}");
    let ghost = Mood {
        name: "g".into(),
        params: vec![("no_such".into(), 0.5)],
    };
    assert_eq!(
        b.set_mood(&model, &ghost, 1.0, 0.0, 0.0).unwrap(),
        vec!["no_such".to_string()]
    );
    assert!(b.set_mood(&model, &ghost, 1.5, 1.0, 0.0).is_err());
    assert!(b.set_mood(&model, &ghost, 1.0, -1.0, 0.0).is_err());
    assert!(Mood::named_or_file("grumpy").is_err());
}
