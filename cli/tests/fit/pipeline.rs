//! The paper's pipeline: head normalisation, correlation, simulate → resynth → correlate, eSpeak corpora, mangled recordings.

use super::*;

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
        assert_eq!(spoken_phones(&labels), u.phones, "{}", u.name);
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
    // The English sentences: phonemised and spoken by the English voice (`speak` sets each
    // corpus's voice), every phone one the inventory knows, a third without a bilabial.
    engine.set_voice("en").unwrap();
    let english = talkinghead::fit::corpus::english_sentences(&mut engine).unwrap();
    assert_eq!(english.len(), 24);
    assert_eq!(
        english[0].phones[..2],
        ["ð", "ə"],
        "{:?}",
        english[0].phones
    );
    let bilabial = |u: &talkinghead::fit::corpus::Utterance| {
        u.phones
            .iter()
            .any(|p| ["p", "b", "m", "w"].contains(&p.as_str()))
    };
    assert!(english.iter().filter(|u| !bilabial(u)).count() >= 8);
    // Every English phone reaches a target of the default mapping (none falls back to rest),
    // and `speak` says each in its corpus's voice whatever the engine's was.
    let mapping = talkinghead::coart::Mapping::default_mapping();
    engine.set_voice("sv").unwrap();
    for u in &english {
        let (_, labels) = speak(&mut engine, u).unwrap();
        // Every phonemised phone has its segment, a coda /l/ too (eSpeak NG's English times
        // it at the end of the vowel: `tts::timing::CODA_LATERAL_S`).
        assert_eq!(spoken_phones(&labels), u.phones, "{}", u.text);
        let ev = talkinghead::coart::Evaluator::for_mapping(&mapping)
            .unwrap()
            .with_timeline(&labels);
        let rest: Vec<_> = ev.fallbacks().iter().filter(|f| f.used == "_").collect();
        assert!(rest.is_empty(), "{}: {rest:?}", u.text);
    }
}

/// The phones of `labels` without its pauses.
fn spoken_phones(labels: &talkinghead::Timeline) -> Vec<&str> {
    labels
        .segments()
        .iter()
        .filter(|s| !s.is_pause())
        .map(|s| s.phone.as_str())
        .collect()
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
    assert_eq!(
        track.names().len(),
        talkinghead::model::ARTICULATORY_PARAMETERS.len()
    );
    let o = run(&["correlate", "--dir", &s(&session)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("EMA from face"));
    // A held-out tongue coil: fitted without it, predicted from the fitted tongue.
    let held = dir.join("held");
    let o = run(&[
        "resynth",
        "--dir",
        &s(&session),
        "--ema-only",
        "--no-placement-search",
        "--hold-out",
        "TB",
        "--out",
        &s(&held),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("held out tongue_body: predicted"),
        "{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(held.join("report.json")).unwrap()).unwrap();
    let h = &report["held_out"];
    assert_eq!(h["coil"], "tongue_body");
    assert!(h["frames"].as_u64().unwrap() > 50, "{h}");
    // The simulator's default coils sit on the landmarks and its tongue is the model's: the
    // held-out coil is predicted to within a few millimetres.
    let e = h["mean_error_mm"].as_f64().unwrap();
    assert!(e > 0.0 && e < 3.0, "{h}");
    assert!(
        !report["attachments"]
            .as_array()
            .unwrap()
            .iter()
            .any(|a| a["name"] == "tongue_body"),
        "the held-out coil took part in the fit"
    );
    // A file in centimetres with its x axis backwards (another corpus's convention): the layout
    // check finds both against anatomy, undoes them and says so; the fit is the file's as read
    // right.
    let ema = std::fs::read_to_string(session.join("vcv_apa.ema.tsv")).unwrap();
    let mut lines = ema.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let mut bad = header.join("\t") + "\n";
    for l in lines {
        let row: Vec<String> = l
            .split('\t')
            .zip(&header)
            .map(|(v, h)| match (v.parse::<f64>(), *h) {
                (Ok(x), h) if h.ends_with("_x") => format!("{}", -x / 10.0),
                (Ok(x), h) if h.ends_with("_y") => format!("{}", x / 10.0),
                _ => v.to_string(),
            })
            .collect();
        bad += &(row.join("\t") + "\n");
    }
    let bad_path = dir.join("backwards_cm.ema.tsv");
    std::fs::write(&bad_path, bad).unwrap();
    let labels = s(&session.join("vcv_apa.json"));
    let fit_files = |ema: &str, out: &std::path::Path| {
        run(&[
            "resynth",
            "--ema",
            ema,
            "--labels",
            &labels,
            "--no-placement-search",
            "--out",
            &s(out),
        ])
    };
    let (right, wrong) = (dir.join("as_recorded"), dir.join("backwards_cm"));
    let o = fit_files(&s(&session.join("vcv_apa.ema.tsv")), &right);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("as far apart"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = fit_files(&s(&bad_path), &wrong);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("backwards_cm.ema.tsv: the coils are 0.1") && err.contains("multiplied by 10"),
        "{err}"
    );
    assert!(err.contains("anatomy fits forward = −x, up = y"), "{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(wrong.join("report.json")).unwrap()).unwrap();
    assert_eq!(
        report["layout_checks"].as_array().unwrap().len(),
        2,
        "{report}"
    );
    let a = talkinghead::track::Track::read(&right.join("vcv_apa.track.tsv")).unwrap();
    let b = talkinghead::track::Track::read(&wrong.join("vcv_apa.track.tsv")).unwrap();
    let (mut ya, mut yb) = (vec![0.0f32; a.names().len()], vec![0.0f32; b.names().len()]);
    let mut worst = 0.0f32;
    for i in 0..50 {
        let t = i as f64 * 0.02;
        a.sample(t, &mut ya);
        b.sample(t, &mut yb);
        worst = ya
            .iter()
            .zip(&yb)
            .map(|(x, y)| (x - y).abs())
            .fold(worst, f32::max);
    }
    assert!(worst < 0.02, "the corrected file's fit differs by {worst}");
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
        (
            vec![
                "resynth",
                "--dir",
                &s(&session),
                "--ema-only",
                "--hold-out",
                "lower_incisor",
                "--out",
                &s(&fitted),
            ],
            "--hold-out lower_incisor: expected one of tongue_tip, tongue_body, tongue_dorsum",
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
