//! Audio–articulation sync, checked end to end against the audio itself: eSpeak NG speaks
//! sentences with bilabials, the closures are found in its audio (silence before a /p b/
//! release, the voice bar of a /b/, the murmur of an /m/), and the default head's lips must be
//! closed (aperture ≤ 0.5 mm) within one frame of the middle of each closure. Also: the `say`
//! command's frame count equals the audio's duration × fps (±1), and where eSpeak NG puts a
//! stop's event relative to its closure is measured and printed.
//!
//! eSpeak NG must be installed (scripts/install-deps.sh does it in CI): these tests fail, they
//! do not skip, without it.

use std::path::PathBuf;
use std::process::Command;

use talkinghead::audio::{find_closures, Audio, Closure, ClosureOptions};
use talkinghead::measures::MeasureSet;
use talkinghead::phoneme::inventory::{lookup, Features, Manner, Place};
use talkinghead::tts::{speak, Espeak, EventTiming, Utterance};
use talkinghead::{Mapping, Model};

const FPS: f64 = 60.0;
const CLOSED_MM: f32 = 0.5;

fn head() -> &'static Model {
    use std::sync::OnceLock;
    static HEAD: OnceLock<Model> = OnceLock::new();
    HEAD.get_or_init(Model::default_head)
}

fn utter(voice: &str, text: &str, timing: EventTiming) -> Utterance {
    let mut e = Espeak::lock(None).expect("eSpeak NG (apt-get install libespeak-ng1)");
    e.set_voice(voice).expect("voice");
    speak(&mut e, text, &Mapping::default_mapping(), head(), timing).expect("speak")
}

/// (manner is a stop, voiced) of a bilabial stop or nasal.
fn bilabial(ipa: &str) -> Option<(bool, bool)> {
    match lookup(ipa)?.phone.features {
        Features::Consonant {
            place: Place::Bilabial,
            manner,
            voiced,
        } if matches!(manner, Manner::Plosive | Manner::Nasal) => {
            Some((manner == Manner::Plosive, voiced))
        }
        _ => None,
    }
}

struct Found {
    ipa: String,
    event: f64,
    closure: Closure,
}

/// Each bilabial event with its acoustic closure: for a voiceless stop the closure that ends
/// at (just before) its release-aligned event; otherwise the closure overlapping the event's
/// segment most (between this event and the next).
fn bilabial_closures(u: &Utterance) -> Vec<Found> {
    let x = u.audio.mono();
    let closures = find_closures(&x, u.audio.rate, &ClosureOptions::default());
    let strict_options = ClosureOptions {
        murmur_drop_db: ClosureOptions::default().drop_db,
        ..Default::default()
    };
    let strict = find_closures(&x, u.audio.rate, &strict_options);
    let mut out = Vec::new();
    for (i, e) in u.events.iter().enumerate() {
        let Some((stop, voiced)) = bilabial(&e.ipa) else {
            continue;
        };
        let next = u.events.get(i + 1).map_or(u.audio.duration(), |n| n.time);
        let prev = if i > 0 { u.events[i - 1].time } else { 0.0 };
        let found = if stop && voiced {
            // The voice bar or silence of a voiced stop (a strong high-band drop, not a
            // murmur) either ends at its event (a release-aligned event, as after a nasal)
            // or starts at it (the event at the start of the voice bar): the nearest one.
            // A voice bar too weak for the strict test (at the start, after a pause) is
            // found with the murmur criterion.
            let nearest = |set: &[Closure]| {
                set.iter()
                    .filter(|c| c.end >= e.time - 0.03 && c.start <= next && c.end > prev)
                    .map(|c| (c, (c.end - e.time).abs().min((c.start - e.time).abs())))
                    .filter(|(_, d)| *d <= 0.04)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(c, _)| *c)
            };
            nearest(&strict).or_else(|| nearest(&closures))
        } else if stop {
            closures
                .iter()
                .filter(|c| c.end <= e.time + 0.012 && c.end >= e.time - 0.03 && c.end > prev)
                .max_by(|a, b| a.end.total_cmp(&b.end))
                .copied()
        } else {
            closures
                .iter()
                .map(|c| (c, c.end.min(next) - c.start.max(e.time - 0.01)))
                .filter(|(_, overlap)| *overlap > 0.0)
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(c, _)| *c)
        };
        let closure = found.unwrap_or_else(|| {
            panic!(
                "no acoustic closure found for /{}/ at {:.3} s; closures: {closures:?}",
                e.ipa, e.time
            )
        });
        // Clip to this phone's neighbourhood (a pause before the utterance is not a closure).
        let closure = Closure {
            start: closure.start.max(prev).max(closure.end - 0.15),
            ..closure
        };
        out.push(Found {
            ipa: e.ipa.clone(),
            event: e.time,
            closure,
        });
    }
    out
}

fn aperture(u: &Utterance, t: f64) -> f32 {
    let model = head();
    let set = MeasureSet::new(model);
    let mut v = model.neutral_values();
    u.stream.eval(t, &mut v);
    let mut pose = model.rest_pose();
    model.deform(&v, &mut pose);
    set.measure(&pose).lip_aperture_mm
}

/// The smallest aperture over the frames within one frame of `t`.
fn closed_within_a_frame(u: &Utterance, t: f64) -> f32 {
    let k = (t * FPS).round() as i64;
    (k - 1..=k + 1)
        .filter(|&i| i >= 0 && ((i as f64 / FPS) - t).abs() <= 1.0 / FPS + 1e-9)
        .map(|i| aperture(u, i as f64 / FPS))
        .fold(f32::INFINITY, f32::min)
}

fn check(voice: &str, text: &str) -> usize {
    check_with(voice, text, EventTiming::ESPEAK_NG)
}

fn check_with(voice: &str, text: &str, timing: EventTiming) -> usize {
    let u = utter(voice, text, timing);
    let found = bilabial_closures(&u);
    assert!(!found.is_empty(), "{text}: no bilabials");
    let mut failures = Vec::new();
    for f in &found {
        let mid = f.closure.middle();
        let at_mid = aperture(&u, mid);
        let best = closed_within_a_frame(&u, mid);
        println!(
            "{voice} {text:?}: /{}/ event {:.3} s, closure {:.3}–{:.3} s ({}), event − closure end {:+.0} ms, \
             − closure start {:+.0} ms; aperture at the middle {at_mid:.2} mm, best within a frame {best:.2} mm",
            f.ipa,
            f.event,
            f.closure.start,
            f.closure.end,
            if f.closure.silent { "silent" } else { "voiced" },
            (f.event - f.closure.end) * 1e3,
            (f.event - f.closure.start) * 1e3,
        );
        if best > CLOSED_MM {
            failures.push(format!("/{}/ at {:.3} s: {best:.2} mm", f.ipa, mid));
        }
    }
    assert!(
        failures.is_empty(),
        "{voice} {text:?}: lips open at closures: {failures:?}"
    );
    found.len()
}

#[test]
fn lips_close_at_the_acoustic_closures_swedish() {
    assert_eq!(check("sv", "Pappa packar mamma"), 5);
    assert_eq!(check("sv", "Peter pratar"), 2);
}

#[test]
fn lips_close_at_the_acoustic_closures_english() {
    assert!(check("en", "Peter put the paper by the bin, Bob") >= 7);
}

/// Voiced stops over their acoustic closures: after nasals (eSpeak NG renders a /b/ after /n/
/// with a silent closure before its release-aligned event), after vowels (the event at the
/// start of the voice bar) and after pauses, in Swedish and English.
#[test]
fn voiced_stops_close_the_lips_over_their_closures() {
    // After a nasal.
    assert_eq!(check("sv", "en bil"), 1);
    assert_eq!(check("sv", "Han kom in baklänges"), 2);
    assert!(check("en", "Ten boys came by") >= 3);
    // After vowels.
    assert_eq!(check("sv", "vi bor i Boden"), 2);
    assert!(check("en", "a big bin, a baby") >= 4);
    // After a pause (and at the start).
    assert!(check("sv", "Bo. Bodil bad.") >= 3);
    assert!(check("en", "Bob. Bill bit.") >= 3);
}

/// The voicing-class rule alone (no audio) leaves the lips open in the middle of the silent
/// closure of a Swedish /b/ after /n/: the test above measures something.
#[test]
fn the_class_rule_misses_a_voiced_stop_after_a_nasal() {
    let class_only = EventTiming {
        acoustic_closures: false,
        ..EventTiming::ESPEAK_NG
    };
    let u = utter("sv", "en bil", class_only);
    let found = bilabial_closures(&u);
    let b = found.iter().find(|f| f.ipa == "b").expect("the /b/");
    let a = aperture(&u, b.closure.middle());
    println!("class rule: /b/ aperture {a:.2} mm in the middle of its closure");
    assert!(a > CLOSED_MM, "{a}");
}

/// Live (a `Feeder` given the audio buffer by buffer) and batch (`segments_with_audio`)
/// place the stops alike.
#[test]
fn live_and_batch_timing_agree() {
    use talkinghead::tts::timing::{is_stop, segments_with_audio};
    for (voice, text) in [
        ("sv", "Han kom in baklänges, en bil."),
        ("en", "Ten big boys"),
    ] {
        let u = utter(voice, text, EventTiming::ESPEAK_NG);
        let x = u.audio.mono();
        let segs = segments_with_audio(
            &u.events,
            u.audio.duration(),
            EventTiming::ESPEAK_NG,
            &x,
            u.audio.rate,
        );
        let mut stops = 0;
        for (e, onset) in u.events.iter().zip(&u.onsets) {
            if !is_stop(&e.ipa) {
                continue;
            }
            stops += 1;
            let s = segs
                .iter()
                .find(|s| s.phone == e.ipa && s.end >= e.time - 1e-9 && s.start <= e.time)
                .unwrap_or_else(|| panic!("{text}: no segment for /{}/ at {}", e.ipa, e.time));
            assert!(
                (s.start - onset).abs() < 0.005,
                "{text}: /{}/ live {onset:.3} batch {:.3}",
                e.ipa,
                s.start
            );
        }
        assert!(stops >= 3, "{text}: {stops} stops");
    }
}

/// Without the closure correction the articulation follows eSpeak's release-aligned /p/
/// events, and the lips are still open in the middle of some /p/ closures: the test above
/// would fail, so it measures something.
#[test]
fn raw_event_times_miss_the_closures() {
    let u = utter("sv", "Pappa packar mamma", EventTiming::NONE);
    let corrected = utter("sv", "Pappa packar mamma", EventTiming::ESPEAK_NG);
    let found = bilabial_closures(&corrected);
    let open: Vec<f32> = found
        .iter()
        .filter(|f| f.ipa.starts_with('p'))
        .map(|f| aperture(&u, f.closure.middle()))
        .collect();
    println!("raw timing, aperture at the /p/ closure middles: {open:?}");
    assert!(open.iter().any(|&a| a > CLOSED_MM), "{open:?}");
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("th-sync-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d.join(name)
}

/// `talkinghead say` end to end: Y4M frames, the WAV beside them, the track of measures.
#[test]
fn say_writes_frames_for_the_whole_audio_and_the_track_agrees() {
    let out = tmp("peter.y4m");
    let track = tmp("peter.tsv");
    let fps = 30.0;
    let status = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args([
            "say",
            "--no-idle",
            "Peter pratar",
            "--voice",
            "sv",
            "--size",
            "96x72",
            "--samples",
            "1",
        ])
        .args(["--fps", "30", "--out"])
        .arg(&out)
        .arg("--track-out")
        .arg(&track)
        .status()
        .expect("run talkinghead");
    assert!(status.success());
    let wav = Audio::read(&out.with_extension("wav")).expect("WAV beside the video");
    let y4m = std::fs::read(&out).expect("y4m");
    let frames = y4m.windows(6).filter(|w| w == b"FRAME\n").count() as f64;
    let expect = wav.duration() * fps;
    assert!(
        (frames - expect).abs() <= 1.0,
        "{frames} frames for {expect:.2}"
    );
    let tsv = std::fs::read_to_string(&track).expect("track");
    let header = tsv.lines().find(|l| !l.starts_with('#')).expect("header");
    let col = header
        .split('\t')
        .position(|c| c == "lip_aperture_mm")
        .expect("aperture column");
    let apertures: Vec<f32> = tsv
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .filter_map(|l| l.split('\t').nth(col)?.parse().ok())
        .collect();
    assert!((apertures.len() as f64 - frames).abs() < 0.5);
    assert!(
        apertures.iter().any(|&a| a <= CLOSED_MM),
        "lips never close"
    );
    assert!(apertures.iter().any(|&a| a > 3.0), "lips never open");
}

/// A missing engine library is an error naming the fix, not a crash.
#[test]
fn missing_espeak_library_is_a_clear_cli_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args([
            "say",
            "hej",
            "--espeak-lib",
            "/nonexistent/libespeak-ng.so.1",
            "--out",
        ])
        .arg(tmp("x.y4m"))
        .output()
        .expect("run talkinghead");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("apt-get install libespeak-ng1"), "{err}");
}

/// `talkinghead play` with no audio device (here and in CI): it says so, runs on the virtual
/// clock, writes frames and reports the A/V offset and the streaming latency.
#[test]
fn play_runs_on_the_virtual_clock_and_reports() {
    let out = tmp("play.y4m");
    let o = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args([
            "play",
            "--no-idle",
            "Peter pratar",
            "--voice",
            "sv",
            "--size",
            "96x72",
            "--samples",
            "1",
        ])
        .args(["--fps", "30", "--tts-realtime", "--out"])
        .arg(&out)
        .output()
        .expect("run talkinghead");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("A/V offset over"), "{err}");
    assert!(err.contains("look-ahead the timeline needs"), "{err}");
    if err.contains("virtual clock") {
        // The virtual clock runs in real time: about one frame a tick for the whole audio.
        let y4m = std::fs::read(&out).expect("y4m");
        let frames = y4m.windows(6).filter(|w| w == b"FRAME\n").count();
        assert!((10..=32).contains(&frames), "{frames} frames\n{err}");
    }
}

#[test]
fn voices_by_language_and_name_and_unknown_ones_fail() {
    let mut e = Espeak::lock(None).expect("eSpeak NG");
    let voices = e.voices();
    for lang in ["sv", "en", "en-us"] {
        assert!(
            voices.iter().any(|v| v.languages.iter().any(|l| l == lang)),
            "{lang} not installed"
        );
        e.set_voice(lang).expect(lang);
    }
    e.set_voice("Swedish").expect("by name");
    let m = e.set_voice("no-such-voice").unwrap_err().to_string();
    assert!(m.contains("no-such-voice") && m.contains("sv"), "{m}");
    assert_eq!(e.sample_rate(), 22050);
}

/// `play --send`: every frame's ARKit and Oculus weights arrive on localhost as VMC (OSC) and
/// as JSON lines while the utterance plays; their times follow the play clock (the virtual
/// clock without an audio device) and their content follows the speech.
#[test]
fn play_sends_vmc_and_json_lines_on_the_clock() {
    use std::net::UdpSocket;
    use std::time::{Duration, Instant};
    use talkinghead::send::osc::{decode, Arg};
    let listen = || {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        s
    };
    let (osc, jsonl) = (listen(), listen());
    let urls = [
        format!("osc://127.0.0.1:{}", osc.local_addr().unwrap().port()),
        format!("jsonl://127.0.0.1:{}", jsonl.local_addr().unwrap().port()),
    ];
    let receive = |s: UdpSocket| {
        std::thread::spawn(move || {
            let mut got: Vec<(Instant, Vec<u8>)> = Vec::new();
            let mut buf = vec![0u8; 65536];
            let mut idle = 0;
            while idle < 100 {
                match s.recv(&mut buf) {
                    Ok(n) => {
                        got.push((Instant::now(), buf[..n].to_vec()));
                        idle = 0;
                    }
                    Err(_) => idle += 1,
                }
            }
            got
        })
    };
    let (osc_rx, json_rx) = (receive(osc), receive(jsonl));
    let out = tmp("play_send.y4m");
    let o = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args([
            "play",
            "Peter pratar om boken",
            "--voice",
            "sv",
            "--no-audio",
        ])
        .args(["--size", "64x48", "--samples", "1", "--fps", "30", "--out"])
        .arg(&out)
        .args([
            "--weights",
            "arkit,oculus",
            "--send",
            &urls[0],
            "--send",
            &urls[1],
        ])
        .output()
        .expect("run talkinghead");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let packets = osc_rx.join().unwrap();
    let lines = json_rx.join().unwrap();
    assert!(packets.len() >= 15, "{} packets\n{err}", packets.len());
    assert_eq!(packets.len(), lines.len());
    let t0 = packets[0].0;
    let mut frames = Vec::new();
    for (arrived, p) in &packets {
        let msgs = decode(p).expect("OSC");
        let t = msgs
            .iter()
            .find(|m| m.address == "/VMC/Ext/T")
            .and_then(|m| match m.args[..] {
                [Arg::Float(t)] => Some(t as f64),
                _ => None,
            })
            .expect("/VMC/Ext/T");
        let vals: Vec<(String, f32)> = msgs
            .iter()
            .filter(|m| m.address == "/VMC/Ext/Blend/Val")
            .map(|m| match &m.args[..] {
                [Arg::Str(n), Arg::Float(v)] => (n.clone(), *v),
                _ => panic!("{m:?}"),
            })
            .collect();
        assert_eq!(vals.len(), 52 + 15);
        assert_eq!(msgs.last().unwrap().address, "/VMC/Ext/Blend/Apply");
        assert!(vals.iter().all(|(_, v)| (0.0..=1.0).contains(v)));
        let get = |n: &str| vals.iter().find(|(k, _)| k == n).unwrap().1;
        frames.push(((*arrived - t0).as_secs_f64(), t, get("jawOpen"), get("PP")));
    }
    // Times increase, and the packets arrive as the clock runs: arrival − t stays constant
    // to within the render jitter.
    assert!(frames.windows(2).all(|w| w[1].1 > w[0].1), "{frames:?}");
    let lag: Vec<f64> = frames.iter().map(|f| f.0 - f.1).collect();
    let spread =
        lag.iter().cloned().fold(f64::MIN, f64::max) - lag.iter().cloned().fold(f64::MAX, f64::min);
    assert!(
        spread < 0.15,
        "arrival − t spread {spread:.3} s: {frames:?}"
    );
    let span = frames.last().unwrap().1 - frames[0].1;
    assert!(span > 0.8, "the frames cover {span:.2} s");
    // The speech shows: the jaw opens for the vowels, PP wins somewhere (/p b/).
    assert!(frames.iter().any(|f| f.2 > 0.2), "{frames:?}");
    assert!(frames.iter().any(|f| f.3 > 0.4), "{frames:?}");
    // The JSON lines carry the same frames.
    for ((_, l), f) in lines.iter().zip(&frames) {
        let v: serde_json::Value = serde_json::from_slice(l).expect("JSON line");
        assert!(l.ends_with(b"\n"));
        assert!((v["t"].as_f64().unwrap() - f.1).abs() < 1e-3);
        assert!((v["weights"]["jawOpen"].as_f64().unwrap() - f.2 as f64).abs() < 1e-3);
    }
}

/// `say … --out U.glb`: the head with the utterance's animation and U.wav beside it; the
/// animation (read back from the file) lasts as long as the audio, the Khronos validator
/// finds no errors, an existing file is replaced only whole, and `--weights` columns land in
/// `--track-out` and `--weights-out`.
#[test]
fn say_writes_an_animated_glb_as_long_as_its_audio() {
    use talkinghead::model::file::anim::animation_duration;
    let dir = tmp("anim_glb");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let glb = dir.join("u.glb");
    std::fs::write(&glb, b"old").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args([
            "say",
            "Peter pratar om boken",
            "--voice",
            "sv",
            "--fps",
            "30",
        ])
        .arg("--out")
        .arg(&glb)
        .args(["--weights", "arkit,oculus,azure", "--track-out"])
        .arg(dir.join("t.tsv"))
        .output()
        .expect("run talkinghead");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let bytes = std::fs::read(&glb).unwrap();
    let wav = Audio::read(&dir.join("u.wav")).expect("u.wav beside the glb");
    let d = animation_duration(&bytes, "u.glb").unwrap();
    assert!(
        (d - wav.duration()).abs() < 1e-4,
        "animation {d} s, audio {} s",
        wav.duration()
    );
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let v = Command::new("node")
        .arg(root.join("scripts/validate-gltf.mjs"))
        .arg(&glb)
        .output()
        .expect("node is required for the glTF validator (run scripts/install-deps.sh)");
    let report =
        String::from_utf8_lossy(&v.stdout).into_owned() + &String::from_utf8_lossy(&v.stderr);
    assert!(
        v.status.success() && report.contains(" 0 errors"),
        "{report}"
    );
    let track = talkinghead::Track::read(&dir.join("t.tsv")).unwrap();
    for c in [
        "jaw_open",
        "lip_aperture_mm",
        "jawOpen",
        "tongueOut",
        "PP",
        "azure_viseme",
    ] {
        assert!(
            track.column(c).is_some(),
            "no column {c}: {:?}",
            track.names()
        );
    }
    let jaw = track.column("jawOpen").unwrap();
    assert!((0..track.len()).any(|i| track.frame(i)[jaw] > 0.2));
}
