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
use talkinghead::coart::Evaluator;
use talkinghead::measures::MeasureSet;
use talkinghead::phoneme::inventory::{lookup, Features, Manner, Place};
use talkinghead::phoneme::{read_bytes, read_file, read_labels, Format, ReadOptions};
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
        // Apply after the blend values, then the head bone (the default head has head_*).
        let apply = msgs
            .iter()
            .position(|m| m.address == "/VMC/Ext/Blend/Apply")
            .expect("Apply");
        assert!(msgs[..apply]
            .iter()
            .rev()
            .take(vals.len())
            .all(|m| m.address == "/VMC/Ext/Blend/Val"));
        assert_eq!(msgs.last().unwrap().address, "/VMC/Ext/Bone/Pos");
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

// ---- The TTS vendors' timing in (issue 15, item 5): SSML, Azure visemes, word timestamps,
// Oculus frames, TextGrid out. Every input file is written here from the formats' specs.

/// 10-ms RMS frames of `a`.
fn rms_frames(a: &Audio) -> Vec<f32> {
    let n = (a.rate as usize / 100).max(1);
    let mono = a.mono();
    mono.chunks(n)
        .map(|c| (c.iter().map(|x| x * x).sum::<f32>() / c.len() as f32).sqrt())
        .collect()
}

/// The longest run of low-energy frames (below 2 % of the loudest) between the first and
/// the last loud frame: (start s, end s).
fn longest_inner_gap(a: &Audio) -> (f64, f64) {
    let e = rms_frames(a);
    let max = e.iter().copied().fold(0.0f32, f32::max);
    let loud: Vec<bool> = e.iter().map(|&x| x > 0.02 * max).collect();
    let first = loud.iter().position(|&l| l).unwrap_or(0);
    let last = loud.iter().rposition(|&l| l).unwrap_or(0);
    let (mut best, mut run_start) = ((0, 0), None);
    for (i, &l) in loud.iter().enumerate().take(last + 1).skip(first) {
        match (l, run_start) {
            (false, None) => run_start = Some(i),
            (true, Some(s)) => {
                if i - s > best.1 - best.0 {
                    best = (s, i);
                }
                run_start = None;
            }
            _ => {}
        }
    }
    (best.0 as f64 * 0.01, best.1 as f64 * 0.01)
}

/// What `say_apart` returns: the audio, the phones, (t, jaw_open, aperture mm) per frame.
type Said = (Audio, Vec<String>, Vec<(f64, f32, f32)>);

/// `talkinghead say TEXT --voice en` in its own process (eSpeak NG's state carries over
/// between the utterances of one process, and the closure tests here are sensitive to it):
/// the audio, the phones of its `--textgrid-out`, and (t, jaw_open, lip aperture mm) of every
/// frame of its `--track-out`. `Err` holds standard error when it fails.
fn say_apart(name: &str, text: &str, extra: &[&str]) -> Result<Said, String> {
    let out = tmp(&format!("{name}.y4m"));
    let tg = tmp(&format!("{name}.TextGrid"));
    let track = tmp(&format!("{name}.tsv"));
    let o = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args([
            "say",
            text,
            "--voice",
            "en",
            "--size",
            "32x24",
            "--samples",
            "1",
        ])
        .args(extra)
        .args(["--fps", "60", "--out"])
        .arg(&out)
        .arg("--textgrid-out")
        .arg(&tg)
        .arg("--track-out")
        .arg(&track)
        .output()
        .expect("run talkinghead");
    if !o.status.success() {
        return Err(String::from_utf8_lossy(&o.stderr).into_owned());
    }
    let audio = Audio::read(&out.with_extension("wav")).expect("WAV");
    let phones = read_file(&tg, None, &ReadOptions::default())
        .expect("TextGrid")
        .segments()
        .iter()
        .filter(|s| !s.is_pause())
        .map(|s| s.phone.clone())
        .collect();
    let tsv = std::fs::read_to_string(&track).expect("track");
    let mut lines = tsv.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().expect("header").split('\t').collect();
    let col = |n: &str| header.iter().position(|c| *c == n).expect(n);
    let (t, j, a) = (col("time"), col("jaw_open"), col("lip_aperture_mm"));
    let rows = lines
        .map(|l| {
            let c: Vec<&str> = l.split('\t').collect();
            (
                c[t].parse().unwrap(),
                c[j].parse().unwrap(),
                c[a].parse().unwrap(),
            )
        })
        .collect();
    Ok((audio, phones, rows))
}

/// SSML `<break time="500ms"/>` through `say`: a 0.5 s silence in the audio, the mouth closed
/// and at rest across it, and none of the markup spoken.
#[test]
fn ssml_break_is_a_half_second_resting_pause_and_no_markup_is_spoken() {
    let (plain, plain_phones, _) = say_apart("plain", "Hello world", &[]).unwrap();
    let (ssml, ssml_phones, rows) = say_apart(
        "break",
        r#"<speak>Hello <break time="500ms"/> world</speak>"#,
        &[],
    )
    .unwrap();
    // The markup is not read aloud: the same phones as the plain text.
    assert_eq!(plain_phones, ssml_phones);
    let (a0, a1) = longest_inner_gap(&plain);
    let (g0, g1) = longest_inner_gap(&ssml);
    println!(
        "plain: longest inner gap {:.2} s; SSML break: {g0:.2}–{g1:.2} s ({:.2} s); durations {:.2} / {:.2} s",
        a1 - a0,
        g1 - g0,
        plain.duration(),
        ssml.duration()
    );
    assert!(a1 - a0 < 0.15, "plain text has a {:.2} s gap", a1 - a0);
    assert!(
        (0.45..=0.65).contains(&(g1 - g0)),
        "the break is {:.2} s of silence",
        g1 - g0
    );
    // Across the pause (150 ms in from each edge, where neither word's coarticulation
    // reaches) the lips are closed and the jaw rests.
    let model = head();
    let jaw = model
        .parameter_names()
        .iter()
        .position(|n| *n == "jaw_open")
        .expect("jaw_open");
    let rest = model.neutral_values()[jaw];
    let inside: Vec<_> = rows
        .iter()
        .filter(|r| r.0 >= g0 + 0.15 && r.0 <= g1 - 0.15)
        .collect();
    assert!(inside.len() >= 10, "{} frames checked", inside.len());
    for &&(t, j, ap) in &inside {
        assert!(
            ap <= CLOSED_MM,
            "aperture {ap:.2} mm at {t:.3} s in the break"
        );
        assert!(
            (j - rest).abs() <= 0.02,
            "jaw_open {j:.3} at {t:.3} s (rest {rest})"
        );
    }
    // `--ssml` reads markup without a <speak> root the same way.
    let (flagged, _, _) =
        say_apart("flag", r#"Hello <break time="500ms"/> world"#, &["--ssml"]).unwrap();
    let (f0, f1) = longest_inner_gap(&flagged);
    assert!(
        (0.45..=0.65).contains(&(f1 - f0)),
        "--ssml: a {:.2} s break",
        f1 - f0
    );
    // <prosody> acts: a slower rate lengthens.
    let (slow, slow_phones, _) = say_apart(
        "slow",
        r#"<speak><prosody rate="x-slow">Hello world</prosody></speak>"#,
        &[],
    )
    .unwrap();
    assert_eq!(slow_phones, plain_phones);
    assert!(slow.duration() > 1.3 * plain.duration());
    // Malformed SSML is a clear error (exit status 1), never spoken markup.
    let err = say_apart(
        "bad",
        r#"<speak>Hello <break time="500ms" world</speak>"#,
        &[],
    )
    .unwrap_err();
    assert!(err.contains("SSML, byte 13"), "{err}");
}

fn write(name: &str, text: &str) -> PathBuf {
    let p = tmp(name);
    std::fs::write(&p, text).expect("write test file");
    p
}

fn aperture_of(ev: &Evaluator, t: f64) -> f32 {
    let model = head();
    let mut v = model.neutral_values();
    ev.eval(t, &mut v);
    let mut pose = model.rest_pose();
    model.deform(&v, &mut pose);
    MeasureSet::new(model).measure(&pose).lip_aperture_mm
}

/// Azure viseme events (a file in the Speech SDK's spelling, offsets in 100-ns ticks) drive
/// the coarticulation: viseme 21 (p b m) closes the lips, 2 (ɑ) opens them.
#[test]
fn azure_visemes_drive_the_lips() {
    // "mama": silence, m, a, m, a, silence; ticks of 100 ns.
    let events = [
        (0, 0.0),
        (21, 0.10),
        (2, 0.22),
        (21, 0.42),
        (2, 0.54),
        (0, 0.80),
    ];
    let list: Vec<String> = events
        .iter()
        .map(|(id, t)| {
            format!(
                r#"{{"VisemeId": {id}, "AudioOffset": {}, "Animation": ""}}"#,
                (t * 1e7f64).round() as u64
            )
        })
        .collect();
    let path = write("mama.azure.json", &format!("[{}]", list.join(",\n")));
    let timeline = read_file(&path, None, &ReadOptions::default()).expect("Azure visemes");
    let phones: Vec<_> = timeline
        .segments()
        .iter()
        .map(|s| s.phone.as_str())
        .collect();
    assert_eq!(phones, ["_", "p", "ɑ", "p", "ɑ", "_"]);
    assert!((timeline.segments()[1].start - 0.10).abs() < 1e-9);
    // The same events under a plain .json name, snake case, milliseconds: told by content.
    let ms: Vec<String> = events
        .iter()
        .map(|(id, t)| format!(r#"{{"viseme_id": {id}, "audio_offset_ms": {}}}"#, t * 1e3))
        .collect();
    let p2 = write(
        "mama-ms.json",
        &format!("{{\"visemes\": [{}]}}", ms.join(",")),
    );
    assert_eq!(
        read_file(&p2, None, &ReadOptions::default()).unwrap(),
        timeline
    );
    let ev = Evaluator::new(&Mapping::default_mapping(), head())
        .unwrap()
        .with_timeline(&timeline);
    for t in [0.16, 0.48] {
        let a = aperture_of(&ev, t);
        assert!(a <= CLOSED_MM, "aperture {a:.2} mm at {t} (viseme 21)");
    }
    for t in [0.32, 0.66] {
        let a = aperture_of(&ev, t);
        assert!(a > 3.0, "aperture {a:.2} mm at {t} (viseme 2)");
    }
    // Oculus frames of the same "mama" (PP for p b m, aa), dominant viseme per 10-ms frame.
    let mut csv = String::from("# frame_rate = 100\ntime,sil,PP,aa\n");
    for i in 0..90 {
        let t = i as f64 / 100.0;
        let v = events
            .iter()
            .rev()
            .find(|e| e.1 <= t + 1e-9)
            .map_or(0, |e| e.0);
        let (s, p, a) = match v {
            21 => (0.1, 0.8, 0.1),
            2 => (0.05, 0.15, 0.8),
            _ => (0.9, 0.05, 0.05),
        };
        csv.push_str(&format!("{t},{s},{p},{a}\n"));
    }
    let oculus = read_file(&write("mama.csv", &csv), None, &ReadOptions::default()).unwrap();
    let o: Vec<_> = oculus.segments().iter().map(|s| s.phone.as_str()).collect();
    assert_eq!(o, phones);
    let ev = Evaluator::new(&Mapping::default_mapping(), head())
        .unwrap()
        .with_timeline(&oculus);
    assert!(aperture_of(&ev, 0.16) <= CLOSED_MM && aperture_of(&ev, 0.32) > 3.0);
    // Errors name the file, the entry and the problem.
    let bad = write(
        "bad.azure.json",
        r#"[{"VisemeId": 3, "AudioOffset": 0}, {"VisemeId": 30, "AudioOffset": 5}]"#,
    );
    let e = read_file(&bad, None, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.azure.json") && e.contains("entry 2") && e.contains("0 to 21"),
        "{e}"
    );
}

/// Word timestamps (ElevenLabs/OpenAI style) are phonemised by eSpeak NG and each word's
/// phones fill its interval, in proportion to eSpeak NG's durations; between words, silence.
#[test]
fn word_timestamps_are_phonemised_into_their_intervals() {
    let path = write(
        "hello.words.json",
        r#"[{"word": "Hello", "start": 0.20, "end": 0.70}, {"word": "world", "start": 1.10, "end": 1.60}]"#,
    );
    let options = ReadOptions {
        voice: Some("en".into()),
        ..Default::default()
    };
    let labels = read_labels(&path, None, &options).expect("word timestamps");
    let segs = labels.timeline.segments();
    let phones: Vec<_> = segs.iter().map(|s| s.phone.as_str()).collect();
    println!("{phones:?}");
    // The phones of each word are eSpeak NG's own for it.
    let mut e = Espeak::lock(None).expect("eSpeak NG");
    e.set_voice("en").unwrap();
    let hello: Vec<String> = talkinghead::tts::words::phonemise(&mut e, "Hello")
        .unwrap()
        .into_iter()
        .map(|p| p.0)
        .collect();
    let world: Vec<String> = talkinghead::tts::words::phonemise(&mut e, "world")
        .unwrap()
        .into_iter()
        .map(|p| p.0)
        .collect();
    drop(e);
    let mut want = vec!["_".to_string()];
    want.extend(hello.iter().cloned());
    want.push("_".into());
    want.extend(world.iter().cloned());
    assert_eq!(phones, want);
    // Every phone inside its word; the pause between the words is the gap.
    let first = &segs[1];
    assert!((first.start - 0.20).abs() < 1e-9);
    let gap = &segs[1 + hello.len()];
    assert!(gap.is_pause() && (gap.start - 0.70).abs() < 1e-9 && (gap.end - 1.10).abs() < 1e-9);
    assert!((labels.timeline.end() - 1.60).abs() < 1e-9);
    assert_eq!(labels.words.len(), 2);
    // ElevenLabs' character alignment gives the same words.
    let chars = r#"{"audio_base64": "", "alignment": {"characters": ["H","e","l","l","o"," ","w","o","r","l","d"],
        "character_start_times_seconds": [0.2,0.3,0.4,0.5,0.6,0.7,1.1,1.2,1.3,1.4,1.5],
        "character_end_times_seconds": [0.3,0.4,0.5,0.6,0.7,1.1,1.2,1.3,1.4,1.5,1.6]}}"#;
    let p2 = write("hello-chars.json", chars);
    let l2 = read_labels(&p2, None, &options).expect("character alignment");
    assert_eq!(l2.words, labels.words);
    // (eSpeak NG's durations for a word vary by a fraction of a millisecond between calls.)
    assert_eq!(l2.timeline.segments().len(), segs.len());
    for (a, b) in l2.timeline.segments().iter().zip(segs) {
        assert_eq!(a.phone, b.phone);
        assert!(
            (a.start - b.start).abs() < 0.005 && (a.end - b.end).abs() < 0.005,
            "{a:?} {b:?}"
        );
    }
    // The words and phones out as a TextGrid read back the same.
    let tg = tmp("hello.TextGrid");
    talkinghead::phoneme::textgrid::write_file(&tg, &labels.words, &labels.timeline, 2.0).unwrap();
    let back_labels = read_labels(&tg, None, &ReadOptions::default()).unwrap();
    assert_eq!(back_labels.words, labels.words, "the words tier reads back");
    let back = back_labels.timeline;
    let trimmed: Vec<_> = back
        .segments()
        .iter()
        .filter(|s| s.end <= 1.6 + 1e-9)
        .cloned()
        .collect();
    assert_eq!(trimmed, labels.timeline.segments());
    let w = read_file(
        &tg,
        None,
        &ReadOptions {
            tier: Some("words".into()),
            symbols: Some(talkinghead::phoneme::SymbolSet::Ipa),
            ..Default::default()
        },
    );
    assert!(w.is_ok(), "{w:?}");
}

/// `say --textgrid-out`: the words and phones of what was spoken, readable by the TextGrid
/// reader; and `render` from Azure visemes with the vendor's WAV writes frames for the audio.
#[test]
fn say_writes_a_textgrid_and_render_takes_vendor_timing_with_its_audio() {
    let out = tmp("tg.y4m");
    let tg = tmp("tg.TextGrid");
    let status = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args([
            "say",
            "Peter put the paper down",
            "--voice",
            "en",
            "--size",
            "64x48",
        ])
        .args(["--samples", "1", "--fps", "30", "--out"])
        .arg(&out)
        .arg("--textgrid-out")
        .arg(&tg)
        .status()
        .expect("run talkinghead");
    assert!(status.success());
    let text = std::fs::read_to_string(&tg).expect("TextGrid");
    for w in ["Peter", "put", "the", "paper", "down"] {
        assert!(
            text.contains(&format!("text = \"{w}\"")),
            "{w} missing:\n{text}"
        );
    }
    let phones = read_file(&tg, None, &ReadOptions::default()).expect("reads back");
    let wav = Audio::read(&out.with_extension("wav")).unwrap();
    assert!((phones.end() - wav.duration()).abs() < 0.02);
    assert!(phones.segments().iter().filter(|s| s.phone == "p").count() >= 3);
    // The vendor's audio (here eSpeak NG's WAV) with Azure events for it.
    let azure = write(
        "vendor.azure.json",
        r#"[{"VisemeId":0,"AudioOffset":0},{"VisemeId":21,"AudioOffset":1500000},{"VisemeId":1,"AudioOffset":2500000},{"VisemeId":0,"AudioOffset":4000000}]"#,
    );
    let frames = tmp("vendor.y4m");
    let tg2 = tmp("vendor.TextGrid");
    let o = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args(["render", "--phonemes"])
        .arg(&azure)
        .arg("--audio")
        .arg(out.with_extension("wav"))
        .args(["--size", "64x48", "--samples", "1", "--fps", "30", "--out"])
        .arg(&frames)
        .arg("--textgrid-out")
        .arg(&tg2)
        .output()
        .expect("run talkinghead");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let y4m = std::fs::read(&frames).unwrap();
    let n = y4m.windows(6).filter(|w| w == b"FRAME\n").count() as f64;
    assert!((n - wav.duration() * 30.0).abs() <= 1.0, "{n} frames");
    let t = read_file(&tg2, None, &ReadOptions::default()).unwrap();
    assert_eq!(t.segments()[1].phone, "p");
    assert!((t.end() - wav.duration()).abs() < 1e-6);
    // A bad vendor file is an error naming it and the entry, exit status 1.
    let bad = write(
        "broken.azure.json",
        r#"[{"VisemeId":1,"AudioOffset":9},{"VisemeId":1}]"#,
    );
    let o = Command::new(env!("CARGO_BIN_EXE_talkinghead"))
        .args(["render", "--phonemes"])
        .arg(&bad)
        .args(["--out"])
        .arg(tmp("never.y4m"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("broken.azure.json") && err.contains("entry 2"),
        "{err}"
    );
}

/// Mangled vendor inputs (truncated, bytes flipped, wrong types, huge numbers) give errors
/// or timelines, never a panic.
#[test]
fn mangled_vendor_timing_never_panics() {
    let good = [
        (Format::Azure, r#"[{"VisemeId":0,"AudioOffset":0},{"VisemeId":21,"AudioOffset":1000000},{"VisemeId":2,"AudioOffset":2000000}]"#.to_string()),
        (Format::Oculus, "# frame_rate = 100\nsil,PP,aa\n1,0,0\n0,1,0\n0,0,1\n".to_string()),
        (Format::Oculus, r#"{"frame_rate":100,"visemes":["sil","PP"],"frames":[[1,0],[0,1]]}"#.to_string()),
    ];
    let options = ReadOptions::default();
    let mut errors = 0;
    for (format, text) in &good {
        read_bytes("good", text.as_bytes(), *format, &options).expect(text);
        let bytes = text.as_bytes();
        let mut seed = 12345u64;
        for k in 0..60 {
            let mut b = bytes[..bytes.len() * k / 60].to_vec();
            if k % 2 == 1 {
                b = bytes.to_vec();
                for _ in 0..3 {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let i = (seed >> 33) as usize % b.len();
                    b[i] =
                        [b'"', b'9', b'-', b'e', b']', b'{', 0xff, b','][(seed >> 20) as usize % 8];
                }
            }
            if read_bytes("mangled", &b, *format, &options).is_err() {
                errors += 1;
            }
        }
        for swap in [
            ("0.3", "1e308"),
            ("0,", "-5,"),
            ("1", "\"1\""),
            ("100", "0"),
        ] {
            let t = text.replacen(swap.0, swap.1, 1);
            let _ = read_bytes("swapped", t.as_bytes(), *format, &options);
        }
    }
    // Word timestamps: the parser sees the mangled bytes (what survives it is eSpeak NG's to
    // phonemise, and eSpeak NG speaks any text).
    let words = [
        r#"[{"word":"papa","start":0,"end":0.3},{"word":"mama","start":0.4,"end":0.6}]"#,
        r#"{"alignment":{"characters":["m","a"],"character_start_times_seconds":[0,0.1],"character_end_times_seconds":[0.1,0.2]}}"#,
    ];
    for text in words {
        talkinghead::phoneme::words::parse(text).expect(text);
        let bytes = text.as_bytes();
        let mut seed = 999u64;
        for k in 0..200 {
            let mut b = bytes[..bytes.len() * (k % 50) / 50].to_vec();
            if k >= 50 {
                b = bytes.to_vec();
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let i = (seed >> 33) as usize % b.len();
                b[i] = [b'"', b'9', b'-', b'e', b']', b'{', b'[', b','][(seed >> 20) as usize % 8];
            }
            if talkinghead::phoneme::words::parse(&String::from_utf8_lossy(&b)).is_err() {
                errors += 1;
            }
        }
    }
    assert!(errors > 150, "{errors} of the mangled inputs were refused");
}
