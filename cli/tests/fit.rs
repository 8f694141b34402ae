//! The paper's pipeline end to end on simulated data (simulate, resynth, correlate), and the
//! closed forms of eq. 1–6 and 13–14 and of the pre-processing on tiny data.
use glam::{DMat3, DVec3};
use talkinghead::analysis::{column_correlations, format_table, jackknife, table_row};
use talkinghead::fit::corpus::{cvc_words, vcv_words};
use talkinghead::fit::preprocess::{kabsch, normalise_head_motion, Similarity};
use talkinghead::fit::simulate::{simulate, Speaker};
use talkinghead::fit::MarkerRecording;
use talkinghead::fit::{
    accuracy, correlation_rows, find_reference, resynthesise, Options, Recording,
};
use talkinghead::Model;

#[test]
fn kabsch_head_normalisation_removes_a_known_motion() {
    let mount = [
        DVec3::new(0.0, 100.0, 0.0),
        DVec3::new(40.0, 90.0, 10.0),
        DVec3::new(-40.0, 90.0, 10.0),
    ];
    let face = DVec3::new(5.0, -20.0, 60.0);
    let motion = Similarity {
        rotation: DMat3::from_euler(glam::EulerRot::XYZ, 0.05, -0.03, 0.02),
        scale: 1.0,
        translation: DVec3::new(3.0, -7.0, 10.0),
    };
    let mut frames = vec![
        mount
            .iter()
            .chain([&face])
            .map(|&p| Some(p))
            .collect::<Vec<_>>(),
        mount
            .iter()
            .chain([&face])
            .map(|&p| Some(motion.apply(p)))
            .collect(),
    ];
    let lost = normalise_head_motion(&mut frames, &[0, 1, 2], &mount, 60.0, 0.0);
    assert_eq!(lost, 0);
    assert!((frames[1][3].unwrap() - face).length() < 1e-9);
    let t = kabsch(&mount, &mount.map(|p| motion.apply(p)), false).unwrap();
    assert!((t.rotation - motion.rotation)
        .to_cols_array()
        .iter()
        .all(|v| v.abs() < 1e-9));
}

#[test]
fn exact_linear_relation_gives_correlation_one_in_the_table() {
    let face: Vec<Vec<f64>> = (0..200)
        .map(|i| {
            let t = i as f64 * 0.05;
            (0..75)
                .map(|k| (t * (1.0 + k as f64 * 0.01)).sin() + k as f64)
                .collect()
        })
        .collect();
    // EMA an exact linear function of the first face columns (and vice versa, up to rank).
    let ema: Vec<Vec<f64>> = face
        .iter()
        .map(|r| {
            (0..10)
                .map(|c| 2.0 * r[c] - 0.5 * r[c + 1] + c as f64)
                .collect()
        })
        .collect();
    let pred = jackknife(&face, &ema, 10).unwrap();
    for c in column_correlations(&pred, &ema) {
        assert!((c - 1.0).abs() < 1e-6, "{c}");
    }
    let coils: Vec<String> = (0..5).map(|i| format!("c{i}")).collect();
    let row = table_row("test", &face, &ema, &coils).unwrap();
    assert!(row.ema_from_face.iter().all(|&c| (c - 1.0).abs() < 1e-6));
    let table = format_table(&[row]);
    assert!(table.contains("EMA from face") && table.contains("5 coils"));
}

#[test]
fn simulate_resynth_correlate_end_to_end() {
    let model = Model::default_head();
    let speaker = Speaker::new(model.clone()).unwrap();
    let mut utts: Vec<_> = vcv_words().into_iter().take(5).collect();
    utts.extend(cvc_words().into_iter().take(3));
    let (mut recs, mut truth, mut inner) = (Vec::new(), Vec::new(), Vec::new());
    for (i, u) in utts.iter().enumerate() {
        let s = simulate(&speaker, u, 77 + i as u64).unwrap();
        // The recording formats round-trip.
        let back = MarkerRecording::parse("m.tsv", &s.markers.to_tsv()).unwrap();
        assert_eq!(back.names.len(), 28);
        assert_eq!(back.frames.len(), s.markers.frames.len());
        recs.push(Recording {
            name: u.name.clone(),
            corpus: u.corpus.name().into(),
            markers: Some(back),
            ema: Some(s.ema),
            labels: s.labels,
        });
        truth.push(s.truth);
        inner.push(Some(s.inner));
    }
    let (ri, t) = find_reference(&recs).unwrap();
    assert_eq!(recs[ri].name, "vcv_apa");
    assert!(t > 0.3 && t < 0.6);
    let res = resynthesise(&model, &recs, None, &Options::default(), |_, _| {}).unwrap();
    assert_eq!(res.markers.len(), 25 + 2 + 5);
    let acc = accuracy(&res, &recs, &truth, &inner);
    eprintln!("{acc:?}");
    // Measured on this small session: face 0.90, tongue 0.99, residual 1.0 mm, inner lips
    // about 6 mm (see the report); the asserts guard against regressions.
    assert!(acc.tongue > 0.95, "tongue {}", acc.tongue);
    assert!(acc.face > 0.8, "face {}", acc.face);
    assert!(
        acc.per_parameter[0].1 > 0.95,
        "jaw_open {}",
        acc.per_parameter[0].1
    );
    assert!(
        acc.marker_residual < 1.5,
        "residual {}",
        acc.marker_residual
    );
    assert!(
        acc.inner_lip_error < 10.0,
        "inner lips {}",
        acc.inner_lip_error
    );
    // Re-attaching the markers where the fitted surface follows them best lowers the residual.
    let refined = resynthesise(
        &model,
        &recs,
        None,
        &Options {
            refine_markers: 1,
            ..Options::default()
        },
        |_, _| {},
    )
    .unwrap();
    let racc = accuracy(&refined, &recs, &truth, &inner);
    assert_eq!(refined.passes, 2);
    assert!(
        racc.marker_residual < acc.marker_residual,
        "refined {} vs {}",
        racc.marker_residual,
        acc.marker_residual
    );
    assert!(racc.face > 0.8 && racc.tongue > 0.95, "{racc:?}");
    // Correlation rows: 25 face points and 5 coils.
    let (x, y) = correlation_rows(&res.prepared[0]);
    assert_eq!(x[0].len(), 75);
    assert_eq!(y[0].len(), 10);
    // EMA alone fits the tongue too.
    let ema_only: Vec<Recording> = recs
        .iter()
        .map(|r| Recording {
            markers: None,
            ..r.clone()
        })
        .collect();
    let res = resynthesise(&model, &ema_only, None, &Options::default(), |_, _| {}).unwrap();
    let acc = accuracy(&res, &ema_only, &truth, &inner);
    eprintln!("EMA alone: {acc:?}");
    assert!(acc.tongue > 0.9, "EMA alone: tongue {}", acc.tongue);
}

#[test]
fn espeak_speaks_the_corpora_with_their_phones_and_timing() {
    use talkinghead::fit::corpus::sentences;
    use talkinghead::fit::simulate::{speak, LEAD_S};
    let mut engine = talkinghead::tts::Espeak::lock(None).unwrap();
    engine.set_voice("sv").unwrap();
    let words: Vec<_> = vcv_words()
        .into_iter()
        .filter(|u| ["vcv_apa", "vcv_aLa", "vcv_aCa", "vcv_uskru"].contains(&u.name.as_str()))
        .chain(
            cvc_words()
                .into_iter()
                .filter(|u| u.text == "kuːp" || u.text == "kæːr"),
        )
        .collect();
    assert_eq!(words.len(), 6);
    for u in &words {
        let (audio, labels) = speak(&mut engine, u).unwrap();
        let phones: Vec<&str> = labels
            .segments()
            .iter()
            .filter(|s| !s.is_pause())
            .map(|s| s.phone.as_str())
            .collect();
        assert_eq!(phones, u.phones, "{}", u.name);
        assert!((audio.duration() - labels.end()).abs() < 0.01, "{}", u.name);
        let rms = |a: f64, b: f64| {
            let m = audio.mono();
            let r = f64::from(audio.rate);
            let s = &m[(a * r) as usize..((b * r) as usize).min(m.len())];
            (s.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / s.len().max(1) as f64).sqrt()
        };
        // Silence in the lead, voice in every vowel.
        assert!(rms(0.0, LEAD_S - 0.01) < 1e-4, "{}", u.name);
        for s in labels.segments() {
            let vowel = talkinghead::phoneme::lookup(&s.phone).is_some_and(|l| {
                matches!(
                    l.phone.features,
                    talkinghead::phoneme::Features::Vowel { .. }
                )
            });
            if vowel {
                assert!(rms(s.start, s.end) > 0.01, "{} {}", u.name, s.phone);
            }
        }
        // The [p] of [apa] is its silent closure: the labels put it where the audio is quiet.
        if u.name == "vcv_apa" {
            let p = labels.segments().iter().find(|s| s.phone == "p").unwrap();
            let a = labels.segments().iter().find(|s| s.phone == "a").unwrap();
            assert!(
                rms(p.start + 0.005, p.end - 0.005) < 0.1 * rms(a.start, a.end),
                "closure {} vs vowel {}",
                rms(p.start, p.end),
                rms(a.start, a.end)
            );
        }
    }
    let s = sentences(&mut engine).unwrap();
    assert!(s.len() >= 50);
    assert_eq!(s[0].text, "Katten sover på mattan");
    assert_eq!(s[0].phones[..3], ["k", "a", "t"]);
}

#[test]
fn the_simulate_resynth_and_correlate_commands_run_and_render_with_audio() {
    let exe = env!("CARGO_BIN_EXE_talkinghead");
    let dir = std::env::temp_dir().join(format!("th-fit-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let run = |args: &[&str]| std::process::Command::new(exe).args(args).output().unwrap();
    let session = dir.join("session");
    let o = run(&[
        "simulate",
        "--corpus",
        "vcv",
        "--max",
        "4",
        "--out",
        &s(&session),
        "--seed",
        "3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for ext in [
        "markers.tsv",
        "ema.tsv",
        "json",
        "truth.tsv",
        "inner.tsv",
        "wav",
    ] {
        assert!(session.join(format!("vcv_apa.{ext}")).exists(), "{ext}");
    }
    let audio = talkinghead::audio::Audio::read(&session.join("vcv_apa.wav")).unwrap();
    assert!(audio.duration() > 0.8 && audio.duration() < 2.0);
    let fitted = dir.join("fitted");
    let o = run(&[
        "resynth",
        "--dir",
        &s(&session),
        "--out",
        &s(&fitted),
        "--render-only",
        "vcv_apa",
        "--render-size",
        "160x80",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("parameter correlation: face"), "{stdout}");
    assert!(stdout.contains("with audio"), "{stdout}");
    assert!(fitted.join("vcv_apa.track.tsv").exists());
    let mp4 = fitted.join("vcv_apa.mp4");
    let probe = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-show_entries", "stream=codec_type,width"])
        .args(["-of", "csv=p=0"])
        .arg(&mp4)
        .output()
        .unwrap();
    let streams = String::from_utf8_lossy(&probe.stdout);
    assert!(
        streams.contains("video,160") && streams.contains("audio"),
        "{streams}"
    );
    // The track is in the track format: `render --track` plays it.
    let track = talkinghead::track::Track::read(&fitted.join("vcv_apa.track.tsv")).unwrap();
    assert_eq!(track.names().len(), 12);
    let o = run(&["correlate", "--dir", &s(&session)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("EMA from face"));
    // Bad input: a clear error, exit status 1.
    for (args, needle) in [
        (
            vec![
                "resynth",
                "--dir",
                &s(&session),
                "--out",
                &s(&fitted),
                "--render-only",
                "nope",
            ],
            "--render-only nope: no such utterance",
        ),
        (
            vec![
                "simulate",
                "--corpus",
                "vcv",
                "--out",
                &s(&session),
                "--marker-noise=-1",
            ],
            "--marker-noise must be a non-negative number",
        ),
        (
            vec!["resynth", "--labels", "x.lab", "--out", &s(&fitted)],
            "give --markers, --ema or both",
        ),
    ] {
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Mutations of a file's text: truncation, a changed, deleted or repeated character, a deleted
/// or repeated line, a field replaced by something hostile.
fn mutate(text: &str, rng: &mut talkinghead::fit::innerlip::Rng) -> String {
    let chars: Vec<char> = text.chars().collect();
    let at =
        |rng: &mut talkinghead::fit::innerlip::Rng, n: usize| (rng.uniform() * n as f64) as usize;
    let lines: Vec<&str> = text.lines().collect();
    match at(rng, 7) {
        0 => chars[..at(rng, chars.len())].iter().collect(),
        1 => {
            let mut c = chars.clone();
            let i = at(rng, c.len());
            c[i] = ['\t', '\n', '-', '.', 'e', '9', 'N', 'x', ' ', '0', 'ä'][at(rng, 11)];
            c.into_iter().collect()
        }
        2 => {
            let mut c = chars.clone();
            c.remove(at(rng, c.len()));
            c.into_iter().collect()
        }
        3 => {
            let mut l = lines.clone();
            l.remove(at(rng, l.len()));
            l.join("\n")
        }
        4 => {
            let mut l = lines.clone();
            let i = at(rng, l.len());
            l.insert(i, lines[i]);
            l.join("\n")
        }
        5 => {
            let i = at(rng, lines.len());
            let mut f: Vec<String> = lines[i].split('\t').map(String::from).collect();
            let j = at(rng, f.len());
            f[j] = [
                "1e999",
                "-1e308",
                "NaN",
                "",
                "0",
                "-0",
                "inf",
                "99999999999999999999",
                "1e-320",
            ][at(rng, 9)]
            .to_string();
            let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            l[i] = f.join("\t");
            l.join("\n")
        }
        _ => {
            let mut c = chars.clone();
            let i = at(rng, c.len());
            let j = at(rng, c.len());
            c.swap(i, j);
            c.into_iter().collect()
        }
    }
}

#[test]
fn the_recording_readers_and_the_pipeline_survive_mangled_files() {
    use talkinghead::fit::innerlip::Rng;
    use talkinghead::fit::EmaRecording;
    let speaker = Speaker::new(Model::default_head()).unwrap();
    let apa = vcv_words()
        .into_iter()
        .find(|u| u.name == "vcv_apa")
        .unwrap();
    let s = simulate(&speaker, &apa, 5).unwrap();
    let (qtm, ema) = (s.markers.to_tsv(), s.ema.to_tsv());
    let mut rng = Rng::new(11);
    let (mut ok, mut err) = (0, 0);
    for i in 0..3000 {
        // Mutate one, two or three times.
        let mut q = qtm.clone();
        let mut e = ema.clone();
        for _ in 0..1 + i % 3 {
            if rng.uniform() < 0.5 {
                q = mutate(&q, &mut rng);
            } else {
                e = mutate(&e, &mut rng);
            }
        }
        let mr = MarkerRecording::parse("m.tsv", &q);
        let er = EmaRecording::parse("e.tsv", &e);
        for r in [mr.as_ref().err(), er.as_ref().err()].into_iter().flatten() {
            let m = r.to_string();
            assert!(m.contains("m.tsv") || m.contains("e.tsv"), "{m}");
        }
        match (&mr, &er) {
            (Ok(m), Ok(e)) => {
                ok += 1;
                assert!(m.frames.iter().flatten().flatten().all(|p| p.is_finite()));
                assert!(e.coils.iter().flatten().flatten().all(|p| p.is_finite()));
                assert!(e.times.windows(2).all(|w| w[1] > w[0]));
            }
            _ => err += 1,
        }
        // The whole pipeline on some of the mangled pairs: a result or an error, never a panic.
        if i % 75 == 0 {
            if let (Ok(m), Ok(e)) = (mr, er) {
                let rec = Recording {
                    name: "apa".into(),
                    corpus: "vcv".into(),
                    markers: Some(m),
                    ema: Some(e),
                    labels: s.labels.clone(),
                };
                if let Ok(res) = resynthesise(
                    &Model::default_head(),
                    &[rec],
                    None,
                    &Options::default(),
                    |_, _| {},
                ) {
                    for f in &res.fitted {
                        assert!(!f.track.is_empty());
                        assert!((0..f.track.len()).all(|i| f
                            .track
                            .frame(i)
                            .iter()
                            .all(|v| v.is_finite())));
                    }
                }
            }
        }
    }
    assert!(ok > 100 && err > 100, "{ok} parsed, {err} rejected");
}

// ---------------------------------------------------------------------------------------------
// Recording formats: fixtures written byte by byte from each format's layout, then mangled.

mod formats {
    use glam::DVec3;
    use std::path::{Path, PathBuf};
    use talkinghead::fit::formats::{parse_ema, read_ema, EmaOptions, MOCHA_CHANNELS};
    use talkinghead::fit::{c3d, MarkerRecording};

    fn dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!("th-fit-formats-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// The truth of the 2D fixtures: sample `i` of tongue tip, jaw, upper incisor (mm, x
    /// forward, y up).
    fn truth(i: usize) -> [DVec3; 3] {
        let f = i as f64;
        [
            DVec3::new(-10.0 - f, -12.0 + 0.5 * f, 0.0),
            DVec3::new(-2.0, -20.0 - f, 0.0),
            DVec3::new(0.5, -0.25, 0.0),
        ]
    }

    const N: usize = 6;

    /// MOCHA's 20 values of sample `i` (1/100 mm, x backwards).
    fn mocha_values(i: usize) -> Vec<f64> {
        let t = truth(i);
        MOCHA_CHANNELS
            .iter()
            .map(|c| {
                let (coil, axis) = c.split_once('_').unwrap();
                let p = match coil {
                    "tt" => t[0],
                    "li" => t[1],
                    "ui" => t[2],
                    _ => DVec3::new(-30.0, -5.0, 0.0),
                };
                if axis == "x" {
                    -p.x * 100.0
                } else {
                    p.y * 100.0
                }
            })
            .collect()
    }

    fn est_header(binary: bool, big: bool) -> String {
        let mut s = String::from("EST_File Track\n");
        s.push_str(if binary {
            "DataType binary\n"
        } else {
            "DataType ascii\n"
        });
        if binary {
            s.push_str(if big {
                "ByteOrder 10\n"
            } else {
                "ByteOrder 01\n"
            });
        }
        s.push_str(&format!(
            "NumFrames {N}\nNumChannels 20\nEqualSpace 1\nBreaksPresent true\nCommentChar ;\n"
        ));
        for (i, c) in MOCHA_CHANNELS.iter().enumerate() {
            s.push_str(&format!("Channel_{i} {c}\n"));
        }
        s.push_str("EST_Header_End\n");
        s
    }

    fn est_ascii() -> Vec<u8> {
        let mut s = est_header(false, false);
        for i in 0..N {
            s.push_str(&format!("{:.6}\t1 ", i as f64 / 500.0));
            for v in mocha_values(i) {
                s.push_str(&format!(" {v:.3}"));
            }
            s.push('\n');
        }
        s.into_bytes()
    }

    fn est_binary(big: bool) -> Vec<u8> {
        let mut b = est_header(true, big).into_bytes();
        let put = |v: f64, b: &mut Vec<u8>| {
            let v = v as f32;
            b.extend(if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            });
        };
        for i in 0..N {
            put(i as f64 / 500.0, &mut b);
            put(1.0, &mut b);
            for v in mocha_values(i) {
                put(v, &mut b);
            }
        }
        b
    }

    fn mocha_ascii() -> Vec<u8> {
        let mut s = String::new();
        for i in 0..N {
            s.push_str(&format!("{:.6}\t1 \t", i as f64 / 500.0));
            for v in mocha_values(i) {
                s.push_str(&format!("{v:.6} "));
            }
            s.push('\n');
        }
        s.into_bytes()
    }

    fn txy() -> Vec<u8> {
        let mut s = String::new();
        for i in 0..N {
            let t = truth(i);
            s.push_str(&format!("{}", i as f64 * 6.866));
            // ul ll t1 t2 t3 t4 mi mm, µm; t2 missing in sample 2.
            let pel = [
                DVec3::new(8.0, 5.0, 0.0),
                DVec3::new(10.0, -18.0, 0.0),
                t[0],
                DVec3::new(-30.0, -8.0, 0.0),
                DVec3::new(-45.0, -9.0, 0.0),
                DVec3::new(-55.0, -12.0, 0.0),
                t[1],
                DVec3::new(-35.0, -25.0, 0.0),
            ];
            for (k, p) in pel.iter().enumerate() {
                if k == 3 && i == 2 {
                    s.push_str(" 1000000 1000000");
                } else {
                    s.push_str(&format!(" {} {}", p.x * 1000.0, p.y * 1000.0));
                }
            }
            s.push('\n');
        }
        s.into_bytes()
    }

    /// Head-frame positions (forward, up, left) of the 3D fixtures' sensors 1-10 at sample i:
    /// TT TB TD LI UL LL UI BN ML MR.
    fn head3d(i: usize) -> Vec<DVec3> {
        let f = i as f64;
        vec![
            DVec3::new(-60.0 - f, -40.0 + f, 0.5),
            DVec3::new(-75.0, -38.0, 0.0),
            DVec3::new(-95.0, -40.0, 0.0),
            DVec3::new(-52.0, -75.0 - f, 0.0),
            DVec3::new(-40.0, -52.0, 0.0),
            DVec3::new(-40.0, -70.0 - f, 0.0),
            DVec3::new(-50.0, -55.0, 0.0),
            DVec3::ZERO,
            DVec3::new(-90.0, 0.0, 65.0),
            DVec3::new(-90.0, 0.0, -65.0),
        ]
    }

    /// A device frame: rotated and moved from the head frame (the head turned in the field).
    fn device(p: DVec3, i: usize) -> DVec3 {
        let r = glam::DMat3::from_euler(glam::EulerRot::XYZ, 0.2 + 0.01 * i as f64, -0.3, 0.15);
        // (forward, up, left) → a right-handed (forward, up, right) before the rotation.
        r * DVec3::new(p.x, p.y, -p.z) + DVec3::new(10.0, -200.0, 35.0)
    }

    fn ag501() -> Vec<u8> {
        let body = "NumberOfChannels=10\nSamplingFrequencyHz=250\n";
        // Header: line 1, then the whole header's length (8 digits), then key=value lines.
        let len = "AG50xDATA_V002\n".len() + 9 + body.len();
        let mut b = format!("AG50xDATA_V002\n{len:08}\n{body}").into_bytes();
        assert_eq!(b.len(), len);
        for i in 0..N {
            for p in head3d(i) {
                let d = device(p, i);
                for v in [d.x, d.y, d.z, 0.0, 0.0, 1.0, 0.0] {
                    b.extend((v as f32).to_le_bytes());
                }
            }
        }
        b
    }

    fn ag500() -> Vec<u8> {
        let mut b = Vec::new();
        for i in 0..N {
            for k in 0..12 {
                let p = head3d(i).get(k).copied().unwrap_or(DVec3::splat(1.0));
                // Device axes x forward, y right, z up: (fwd, up, left) = (x, z, -y).
                for v in [p.x, -p.z, p.y, 0.0, 0.0, 1.0, 0.0] {
                    b.extend((v as f32).to_le_bytes());
                }
            }
        }
        b
    }

    fn wave() -> Vec<u8> {
        let mut s = String::from("Time\tMeasId");
        for k in 1..=3 {
            s.push_str(&format!(
                "\tSensor {k} Id\tSensor {k} State\tSensor {k} Q0\tSensor {k} Qx\tSensor {k} Qy\tSensor {k} Qz\tSensor {k} Tx\tSensor {k} Ty\tSensor {k} Tz"
            ));
        }
        s.push('\n');
        for i in 0..N {
            s.push_str(&format!("{:.4}\t{}", i as f64 / 100.0, i + 1));
            for k in 0..3 {
                let p = head3d(i)[k];
                // Device: x left, y backwards, z up: (fwd, up, left) = (-y, z, x).
                let state = if k == 1 && i == 3 { "Missing" } else { "OK" };
                s.push_str(&format!(
                    "\t{}\t{state}\t1\t0\t0\t0\t{:.3}\t{:.3}\t{:.3}",
                    k + 1,
                    p.z,
                    -p.x,
                    p.y
                ));
            }
            s.push('\n');
        }
        s.into_bytes()
    }

    /// A C3D file (Intel): `n` points over `frames` frames, int16 scaled by 0.1 or float32.
    pub fn c3d_file(float: bool) -> Vec<u8> {
        let labels = ["mount_a", "mount_b", "lip"];
        let frames = 4u16;
        let scale: f32 = if float { -1.0 } else { 0.1 };
        let mut b = vec![0u8; 512];
        b[0] = 2;
        b[1] = 0x50;
        let w16 =
            |b: &mut Vec<u8>, at: usize, v: u16| b[at..at + 2].copy_from_slice(&v.to_le_bytes());
        w16(&mut b, 2, labels.len() as u16);
        w16(&mut b, 4, 0);
        w16(&mut b, 6, 1);
        w16(&mut b, 8, frames);
        b[12..16].copy_from_slice(&scale.to_le_bytes());
        w16(&mut b, 16, 4);
        b[20..24].copy_from_slice(&100.0f32.to_le_bytes());
        // Parameter section: blocks 2-3.
        let mut p = vec![0x01, 0x50, 2, 84];
        p.extend([5, (-1i8) as u8]);
        p.extend(b"POINT");
        p.extend(3u16.to_le_bytes());
        p.push(0);
        p.extend([6, 1]);
        p.extend(b"LABELS");
        let next = 2 + 1 + 1 + 2 + 8 * labels.len() + 1;
        p.extend((next as u16).to_le_bytes());
        p.extend([(-1i8) as u8, 2, 8, labels.len() as u8]);
        for l in labels {
            p.extend(format!("{l:<8}").bytes());
        }
        p.push(0);
        p.extend([5, 1]);
        p.extend(b"UNITS");
        p.extend(0u16.to_le_bytes());
        p.extend([(-1i8) as u8, 1, 2]);
        p.extend(b"mm");
        p.push(0);
        p.resize(1024, 0);
        b.extend(p);
        for i in 0..frames as usize {
            for k in 0..labels.len() {
                let v = [
                    10.0 * k as f64 + i as f64,
                    -5.0 * k as f64,
                    100.0 + i as f64 * 0.5,
                ];
                let gap = k == 2 && i == 1;
                if float {
                    for x in v {
                        b.extend((x as f32).to_le_bytes());
                    }
                    b.extend((if gap { -1.0f32 } else { 0.5 }).to_le_bytes());
                } else {
                    for x in v {
                        b.extend(((x / 0.1).round() as i16).to_le_bytes());
                    }
                    b.extend((if gap { -1i16 } else { 3 }).to_le_bytes());
                }
            }
        }
        b
    }

    fn read(name: &str, bytes: &[u8], opts: &EmaOptions) -> talkinghead::fit::EmaRecording {
        let p = dir().join(name);
        std::fs::write(&p, bytes).unwrap();
        read_ema(&p, opts).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    fn coil(r: &talkinghead::fit::EmaRecording, n: &str, i: usize) -> DVec3 {
        r.coils[r
            .index(n)
            .unwrap_or_else(|| panic!("no {n}: {:?}", r.names))][i]
            .unwrap_or_else(|| panic!("{n} missing at {i}"))
    }

    #[test]
    fn every_format_reads_its_fixture() {
        let o = EmaOptions::default();
        for (name, bytes) in [
            ("u.est", est_ascii()),
            ("ub.est", est_binary(false)),
            ("ubb.est", est_binary(true)),
            ("u.ema", mocha_ascii()),
        ] {
            let r = read(name, &bytes, &o);
            assert_eq!(r.times.len(), N, "{name}");
            for i in 0..N {
                let t = truth(i);
                for (k, c) in ["tongue_tip", "lower_incisor", "upper_incisor"]
                    .iter()
                    .enumerate()
                {
                    let got = coil(&r, c, i);
                    assert!(
                        (got - t[k]).length() < 1e-3,
                        "{name} {c} {i}: {got} vs {}",
                        t[k]
                    );
                }
            }
            assert!((r.times[1] - 0.002).abs() < 1e-6);
        }
        // A channel map picks and negates columns (here: the tip's x left as in the file).
        let r = read(
            "m.ema",
            &mocha_ascii(),
            &EmaOptions {
                channels: "TT=5:10".into(),
                ..EmaOptions::default()
            },
        );
        assert_eq!(r.names, ["tongue_tip"]);
        assert!((coil(&r, "tongue_tip", 0).x - 10.0).abs() < 1e-6);
        // XRMB.
        let r = read("u.txy", &txy(), &o);
        assert!((coil(&r, "tongue_tip", 4) - truth(4)[0]).length() < 1e-6);
        assert!((coil(&r, "lower_incisor", 3) - truth(3)[1]).length() < 1e-6);
        assert_eq!(coil(&r, "upper_incisor", 0), DVec3::ZERO);
        assert_eq!(r.coils[r.index("tongue_body").unwrap()][2], None);
        assert!((r.times[1] - 0.006866).abs() < 1e-9);
        // Carstens AG501, head-corrected from the nose bridge and mastoids.
        let r = read("u.pos", &ag501(), &o);
        assert!((r.times[1] - 1.0 / 250.0).abs() < 1e-9);
        for i in 0..N {
            for (k, c) in ["tongue_tip", "lower_incisor", "upper_incisor"]
                .iter()
                .enumerate()
            {
                let want = head3d(i)[[0, 3, 6][k]];
                let got = coil(&r, c, i);
                assert!((got - want).length() < 1e-3, "pos {c} {i}: {got} vs {want}");
            }
        }
        // AG500 (headerless), without reference coils in the map: the device axes.
        let r = read(
            "v.pos",
            &ag500(),
            &EmaOptions {
                channels: "TT=1,LI=4".into(),
                ..EmaOptions::default()
            },
        );
        assert!((r.times[1] - 1.0 / 200.0).abs() < 1e-9);
        assert!((coil(&r, "tongue_tip", 2) - head3d(2)[0]).length() < 1e-3);
        // NDI Wave.
        let r = read("u.tsv", &wave(), &o);
        assert_eq!(r.names, ["tongue_tip", "tongue_body", "tongue_dorsum"]);
        assert!((coil(&r, "tongue_tip", 5) - head3d(5)[0]).length() < 1e-3);
        assert_eq!(r.coils[1][3], None);
        // C3D, int16 and float.
        for float in [false, true] {
            let m = c3d::parse("u.c3d", &c3d_file(float)).unwrap();
            assert_eq!(m.names, ["mount_a", "mount_b", "lip"]);
            assert_eq!(m.rate, 100.0);
            assert_eq!(m.frames.len(), 4);
            assert_eq!(m.frames[1][2], None);
            let p = m.frames[3][1].unwrap();
            assert!((p - DVec3::new(13.0, -5.0, 101.5)).length() < 0.06, "{p}");
        }
    }

    /// Mangled copies: truncated, bytes flipped, digits replaced. Every one reads or fails with
    /// an error naming the file; none panics.
    type Reader<'a> = &'a dyn Fn(&str, &[u8]) -> Result<(), String>;

    fn mangle(name: &str, bytes: &[u8], read: Reader) {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = |n: usize| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % n.max(1) as u64) as usize
        };
        let check = |b: &[u8]| {
            if let Err(e) = read(name, b) {
                assert!(e.contains(name), "{name}: error without the file name: {e}");
            }
        };
        let n = bytes.len();
        for k in (0..n).step_by((n / 60).max(1)) {
            check(&bytes[..k]);
        }
        for _ in 0..300 {
            let mut b = bytes.to_vec();
            for _ in 0..1 + rnd(4) {
                let at = rnd(n);
                b[at] = match rnd(4) {
                    0 => b[at] ^ 0xff,
                    1 => b"0123456789"[rnd(10)],
                    2 => b"-e.\tN \n"[rnd(7)],
                    _ => rnd(256) as u8,
                };
            }
            check(&b);
        }
        // Huge numbers where counts and rates go.
        let text = String::from_utf8_lossy(bytes).to_string();
        for (from, to) in [
            ("NumFrames 6", "NumFrames 99999999999"),
            ("NumChannels 20", "NumChannels 4000000000"),
            ("SamplingFrequencyHz=250", "SamplingFrequencyHz=1e300"),
            ("NumberOfChannels=10", "NumberOfChannels=999999999"),
        ] {
            if text.contains(from) {
                let mut b = bytes.to_vec();
                let at = text.find(from).unwrap();
                b.splice(at..at + from.len(), to.bytes());
                check(&b);
                assert!(read(name, &b).is_err(), "{name}: `{to}` accepted");
            }
        }
    }

    #[test]
    fn mangled_files_give_clear_errors_and_never_panic() {
        let ema = |path: &'static str| {
            move |name: &str, b: &[u8]| -> Result<(), String> {
                parse_ema(name, Path::new(path), b, &EmaOptions::default())
                    .map(|_| ())
                    .map_err(|e| e.to_string())
            }
        };
        mangle("a.est", &est_ascii(), &ema("a.est"));
        mangle("b.est", &est_binary(false), &ema("b.est"));
        mangle("c.ema", &mocha_ascii(), &ema("c.ema"));
        mangle("d.txy", &txy(), &ema("d.txy"));
        mangle("e.pos", &ag501(), &ema("e.pos"));
        mangle("f.pos", &ag500(), &ema("f.pos"));
        mangle("g.tsv", &wave(), &ema("g.tsv"));
        for float in [false, true] {
            mangle("h.c3d", &c3d_file(float), &|name, b| {
                c3d::parse(name, b).map(|_| ()).map_err(|e| e.to_string())
            });
        }
        // A wrong channel map is an error, not a panic.
        let e = parse_ema(
            "m.ema",
            Path::new("m.ema"),
            &mocha_ascii(),
            &EmaOptions {
                channels: "TT=99:1".into(),
                ..EmaOptions::default()
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("99"), "{e}");
        // A file error names the line.
        let mut bad = mocha_ascii();
        let second = bad.iter().position(|&c| c == b'\n').unwrap() + 3;
        bad[second] = b'x';
        let e = parse_ema("m.ema", Path::new("m.ema"), &bad, &EmaOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.ema") && e.contains("line 2"), "{e}");
    }

    #[test]
    fn qtm_sizes_from_the_file_are_bounded() {
        for f in ["1e12", "1e300", "0", "-5", "inf"] {
            let text = format!("FREQUENCY\t{f}\nMARKER_NAMES\ta\n1\t2\t3\n4\t5\t6\n");
            let e = MarkerRecording::parse("q.tsv", &text)
                .unwrap_err()
                .to_string();
            assert!(e.contains("q.tsv") && e.contains("line 1"), "{f}: {e}");
        }
        assert!(
            MarkerRecording::parse("q.tsv", "FREQUENCY\t60\nMARKER_NAMES\ta\n1\t2\t3\n").is_ok()
        );
    }
}

/// EMA alone, no [apa] (a rest reference from the pauses), coils attached from the data: the fit
/// runs, follows the truth, leaves unseen parameters at neutral, and finds the simulator's coil
/// sites (its coils sit on the landmarks) without being told them.
/// EMA-only recordings (and their truths) of `utts` spoken by `speaker`, seeds from `seed`.
fn ema_recordings(
    speaker: &Speaker,
    utts: &[talkinghead::fit::corpus::Utterance],
    seed: u64,
) -> (Vec<Recording>, Vec<talkinghead::Track>) {
    let (mut recs, mut truth) = (Vec::new(), Vec::new());
    for (i, u) in utts.iter().enumerate() {
        let s = simulate(speaker, u, seed + i as u64).unwrap();
        recs.push(Recording {
            name: u.name.clone(),
            corpus: u.corpus.name().into(),
            markers: None,
            ema: Some(s.ema),
            labels: s.labels,
        });
        truth.push(s.truth);
    }
    (recs, truth)
}

#[test]
fn ema_alone_without_apa_attaches_coils_from_the_data() {
    use talkinghead::fit::report;
    use talkinghead::fit::{choose_reference, Attach, ReferenceKind};
    let model = Model::default_head();
    let speaker = Speaker::new(model.clone()).unwrap();
    let utts: Vec<_> = vcv_words()
        .into_iter()
        .filter(|u| u.name != "vcv_apa")
        .take(4)
        .collect();
    let (recs, truth) = ema_recordings(&speaker, &utts, 300);
    let (_, a, b, kind) = choose_reference(&recs, None).unwrap();
    assert_eq!(kind, ReferenceKind::Rest);
    assert!(b > a);
    let (_, ga, gb, gk) = choose_reference(&recs, Some((1, 0.5))).unwrap();
    assert_eq!(gk, ReferenceKind::Given);
    assert!(ga < 0.5 && gb > 0.5);
    assert!(choose_reference(&recs, Some((0, 1e6))).is_err());
    let opts = Options {
        attach: Attach::Data,
        ..Options::default()
    };
    let res = resynthesise(&model, &recs, None, &opts, |_, _| {}).unwrap();
    let inner = vec![None; recs.len()];
    let acc = accuracy(&res, &recs, &truth, &inner);
    eprintln!("{acc:?}");
    assert!(
        acc.per_parameter[0].1 > 0.9,
        "jaw_open {:?}",
        acc.per_parameter[0]
    );
    assert!(acc.tongue > 0.8, "tongue {}", acc.tongue);
    let p = report::plausibility(&res, None);
    for q in &p.points {
        assert!(q.mean_residual < 1.5, "{q:?}");
    }
    // jaw_shift cannot be seen from midsagittal coils: held at its neutral value.
    let frozen = report::frozen(&res);
    assert!(
        frozen.iter().any(|(n, v)| n == "jaw_shift" && *v == 0.0),
        "{frozen:?}"
    );
    for a in report::attachments(&res) {
        eprintln!("{} {:?}", a.name, a.from_landmark);
        if a.name.starts_with("tongue") || a.name == "lower_incisor" {
            // Measured: tip 4.0, body 3.6, dorsum 5.9 mm (the target is
            // 2 mm: not met yet along the tongue, whose surface slides under a coil).
            let d = a.from_landmark.unwrap();
            assert!(d < 7.0, "{}: {d:.1} mm from its site", a.name);
        }
    }
    let json = report::report_json(&res, &["a".into(), "b".into(), "c".into(), "d".into()]);
    assert_eq!(json["utterances"].as_array().unwrap().len(), 4);
    assert!(json["session"]["points"].as_array().unwrap().len() >= 5);
}

#[test]
fn the_realistic_speaker_puts_coils_off_their_sites() {
    let model = Model::default_head();
    for seed in 1..4 {
        let sp = Speaker::realistic(model.clone(), seed).unwrap();
        let r = sp.realism.clone().unwrap();
        assert!((0.9..=1.1).contains(&r.tongue_scale));
        assert!(r.jaw_pivot_move.0.abs() <= 6.0 && r.jaw_pivot_move.1.abs() <= 6.0);
        for (n, d) in &r.coil_offsets {
            match n.as_str() {
                "lower_incisor" => assert!((5.0..11.6).contains(d), "{n} {d}"),
                n if n.starts_with("tongue") => assert!(*d < 10.0, "{n} {d}"),
                _ => assert_eq!(*d, 0.0),
            }
        }
        let u = vcv_words().into_iter().next().unwrap();
        let s = simulate(&sp, &u, seed).unwrap();
        assert_eq!(s.ema.names.len(), 6);
        assert!(s
            .ema
            .coils
            .iter()
            .flatten()
            .flatten()
            .all(|p| p.is_finite()));
    }
}

#[test]
fn realistic_coil_attachments_are_recovered_within_a_few_mm() {
    use talkinghead::fit::{report, Attach};
    // A realistic speaker (tongue coils off their sites along the tongue, the jaw coil on the
    // gum, its tongue and jaw pivot not the model's), EMA alone, five utterances; the placement
    // search is off to keep the test fast (it is measured in docs/recordings.md).
    let model = Model::default_head();
    let sp = Speaker::realistic(model.clone(), 2).unwrap();
    let utts: Vec<_> = vcv_words().into_iter().take(5).collect();
    let (recs, _) = ema_recordings(&sp, &utts, 60);
    let sites = sp.coil_rest_sites();
    let errors = |search: bool| -> Vec<(String, f64)> {
        // `search`: the multi-start search along the tongue (else refined from the nearest
        // surface only).
        let opts = Options {
            attach: Attach::Data,
            search_placement: false,
            search_coil_sites: search,
            ..Options::default()
        };
        let res = resynthesise(&model, &recs, None, &opts, |_, _| {}).unwrap();
        report::attachments(&res)
            .into_iter()
            .filter(|a| a.name.starts_with("tongue") || a.name == "lower_incisor")
            .map(|a| {
                let t = sites.iter().find(|(n, _)| *n == a.name).unwrap().1;
                let d = (a.rest_position.y - t.y).hypot(a.rest_position.z - t.z);
                (a.name, d)
            })
            .collect()
    };
    let with = errors(true);
    eprintln!("from the true sites, mm: {with:?}");
    // Measured: tip 2.1, body 3.3, dorsum 4.4, jaw 0.7 mm (the 2 mm is not met along
    // the tongue, and on this small EMA-only session the multi-start search does no better
    // than refining from the nearest surface: tip 1.8, body 3.4, dorsum 4.0). A guard against
    // regressions, not the target.
    for (n, d) in &with {
        let limit = match n.as_str() {
            "lower_incisor" => 2.0,
            "tongue_dorsum" => 5.5,
            _ => 4.0,
        };
        assert!(
            *d <= limit,
            "{n}: {d:.2} mm from its true site (limit {limit})"
        );
    }
}

#[test]
fn realistic_face_markers_all_move_with_the_articulation_but_the_head_reference() {
    use talkinghead::fit::simulate::HEAD_REFERENCE;
    // Noise and head motion off: what is left is each marker's articulatory motion (the lab
    // placement is a fixed rigid transform, so the spread is the head frame's).
    let model = Model::default_head();
    for seed in 1..3 {
        let mut sp = Speaker::realistic(model.clone(), seed).unwrap();
        let noise = sp.marker_noise;
        sp.marker_noise = 0.0;
        sp.head_motion = 0.0;
        let mut pts: Vec<Vec<DVec3>> = vec![Vec::new(); sp.face.len()];
        for (k, u) in vcv_words().into_iter().take(3).enumerate() {
            let s = simulate(&sp, &u, seed * 10 + k as u64).unwrap();
            for row in &s.markers.frames {
                for (m, p) in row[3..].iter().enumerate() {
                    if let Some(p) = p {
                        pts[m].push(*p);
                    }
                }
            }
        }
        for ((name, _), p) in sp.face.iter().zip(&pts) {
            let mean = p.iter().sum::<DVec3>() / p.len() as f64;
            let sd = (p.iter().map(|q| (*q - mean).length_squared()).sum::<f64>() / p.len() as f64)
                .sqrt();
            eprintln!("seed {seed}: {name} {sd:.2} mm");
            if HEAD_REFERENCE.contains(&name.as_str()) {
                assert!(
                    sd < 1e-6,
                    "seed {seed}: reference {name} moves ({sd:.4} mm)"
                );
            } else {
                // Above the marker noise's RMS (0.5 mm in 3D, 0.29 mm per coordinate).
                assert!(
                    sd > noise,
                    "seed {seed}: {name} moves {sd:.2} mm, not above the noise ({noise} mm)"
                );
            }
        }
    }
}
