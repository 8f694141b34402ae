//! `talkinghead say` as a user runs it: text → eSpeak NG → articulation → 640×480 video, to
//! Y4M and to MP4 (ffmpeg, with the audio), at 60 and 30 fps, as a real-time factor (audio
//! seconds per wall-clock second; targets ≥ 2 at 60 fps and ≥ 4 at 30 fps on two cores
//! without a GPU, i.e. on lavapipe: `WGPU_BACKEND=vulkan`).
//!
//! `cargo bench -p talkinghead-cli --bench say` runs the `talkinghead` binary (startup, model,
//! GPU set-up, synthesis, rendering, encoding: the whole command) `RUNS` times per case and
//! prints the median. On a shared machine the wall clock varies with the load, so it also
//! prints the children's CPU time (the command, lavapipe's threads, ffmpeg) and the factor that
//! CPU time would give on two idle cores with both busy (an upper bound).
//!
//! The last section (alone with `cargo bench -p talkinghead-cli --bench say -- behaviour`) gives
//! the behaviour layer's cost (issue 14: at most 2 % of a `say` run): the median time of every
//! frame's parameters with and without it, in process, against the wall time of the whole
//! `say` command, and the wall times of `say` and `say --no-idle`.

use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

const RUNS: usize = 3;
const TEXT: &str = "Katten lekte med ett nystan medan pappa packade väskan och mamma målade köket.";

/// CPU time of this process's waited-for children (user + system), seconds; `None` off Linux.
fn children_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let f: Vec<&str> = stat.rsplit(')').next()?.split_whitespace().collect();
    let ticks: f64 = f.get(13)?.parse::<f64>().ok()? + f.get(14)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `talkinghead say TEXT --voice sv` at 640×480 with `samples` per pixel and `fps`, to `out`,
/// its standard error discarded.
fn say_command(exe: &str, samples: u32, fps: u32, out: &std::path::Path) -> Command {
    let mut c = Command::new(exe);
    c.args([
        "say",
        TEXT,
        "--voice",
        "sv",
        "--size",
        "640x480",
        "--samples",
    ])
    .arg(samples.to_string())
    .arg("--fps")
    .arg(fps.to_string())
    .arg("--out")
    .arg(out)
    .stderr(std::process::Stdio::null());
    c
}

/// Wall seconds of one `say` at 640×480, 1 sample, 60 fps, to Y4M, with `extra` arguments.
fn say_wall(exe: &str, out: &std::path::Path, extra: &[&str]) -> f64 {
    let t0 = Instant::now();
    let st = say_command(exe, 1, 60, out)
        .args(extra)
        .status()
        .expect("run talkinghead");
    assert!(st.success(), "talkinghead say failed");
    t0.elapsed().as_secs_f64()
}

/// The behaviour layer's cost against a `say` run.
fn behaviour_cost(exe: &str, dir: &std::path::Path) {
    use talkinghead::behaviour::{Cues, Settings};
    let model = talkinghead::Model::default_head();
    let mapping = talkinghead::Mapping::default_mapping();
    let mut engine = talkinghead::tts::Espeak::lock(None).expect("eSpeak NG");
    engine.set_voice("sv").expect("voice sv");
    let utt = talkinghead::tts::speak(
        &mut engine,
        TEXT,
        &mapping,
        &model,
        talkinghead::tts::EventTiming::ESPEAK_NG,
    )
    .expect("synthesis");
    drop(engine);
    let secs = utt.audio.duration();
    let mut head = talkinghead::Head::with_mapping(model, mapping).expect("head");
    head.set_stream(utt.stream.clone(), secs).expect("stream");
    let onsets = utt.events.iter().zip(&utt.onsets);
    let mut cues = Cues::from_onsets(onsets.map(|(e, o)| (e.ipa.as_str(), *o)), secs, false);
    cues.weigh_by_energy(&utt.audio.mono(), utt.audio.rate);
    head.set_cues(cues);
    let frames = (secs * 60.0).ceil() as usize;
    let mut y = vec![0.0f32; head.parameter_count()];
    let mut pass = |head: &talkinghead::Head| {
        let t0 = Instant::now();
        for i in 0..frames {
            head.params_at(i as f64 / 60.0, &mut y).expect("params");
        }
        t0.elapsed().as_secs_f64()
    };
    let plain = median((0..15).map(|_| pass(&head)).collect());
    head.enable_behaviour(Settings::default());
    let with = median((0..15).map(|_| pass(&head)).collect());
    let out = dir.join("behaviour.y4m");
    let idle = median((0..RUNS).map(|_| say_wall(exe, &out, &[])).collect());
    let none = median(
        (0..RUNS)
            .map(|_| say_wall(exe, &out, &["--no-idle"]))
            .collect(),
    );
    let layer = (with - plain).max(0.0);
    println!(
        "behaviour layer: {frames} frames at 60 fps ({secs:.2} s of audio): parameters {:.1} µs/frame \
         without, {:.1} µs/frame with; the layer {:.3} ms of a {:.2} s say run = {:.3} % \
         (target <= 2 %)",
        1e6 * plain / frames as f64,
        1e6 * with / frames as f64,
        1e3 * layer,
        idle,
        100.0 * layer / idle
    );
    println!(
        "say wall (640x480, 1 sample, 60 fps, y4m; median of {RUNS}): {idle:.2} s with idle \
         behaviour, {none:.2} s with --no-idle ({:+.1} %; on a loaded machine the run-to-run \
         spread of the wall time is larger than the layer's in-process cost above)",
        100.0 * (idle - none) / none
    );
}

fn main() {
    let dir = std::env::temp_dir().join(format!("th-bench-say-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let exe = env!("CARGO_BIN_EXE_talkinghead");
    if std::env::args().any(|a| a == "behaviour") {
        behaviour_cost(exe, &dir);
        let _ = std::fs::remove_dir_all(&dir);
        return;
    }
    println!("say {TEXT:?} (voice sv) at 640x480; median of {RUNS} runs");
    println!(
        "format  msaa  fps  audio_s  wall_s  realtime_x  cpu_s  realtime_x_bound_2_idle_cores"
    );
    let cases = [
        ("y4m", 4, 60),
        ("y4m", 4, 30),
        ("mp4", 4, 60),
        ("mp4", 4, 30),
        ("y4m", 1, 60),
        ("y4m", 1, 30),
        ("mp4", 1, 60),
    ];
    for (ext, msaa, fps) in cases {
        {
            let out: PathBuf = dir.join(format!("say{fps}.{ext}"));
            let mut walls = Vec::new();
            let mut cpus = Vec::new();
            for _ in 0..RUNS {
                let cpu0 = children_cpu_seconds();
                let t0 = Instant::now();
                let st = say_command(exe, msaa, fps, &out)
                    .status()
                    .expect("run talkinghead");
                walls.push(t0.elapsed().as_secs_f64());
                assert!(st.success(), "talkinghead say failed");
                if let (Some(a), Some(b)) = (cpu0, children_cpu_seconds()) {
                    cpus.push(b - a);
                }
            }
            let audio = talkinghead::audio::Audio::read(&out.with_extension("wav"))
                .expect("the WAV beside the video")
                .duration();
            let wall = median(walls);
            let (cpu, idle2) = if cpus.is_empty() {
                (f64::NAN, f64::NAN)
            } else {
                let c = median(cpus);
                (c, audio / (c / 2.0).max(1e-9))
            };
            println!(
                "{ext:6}  {msaa:4}  {fps:3}  {audio:7.2}  {wall:6.2}  {:10.2}  {cpu:5.2}  {idle2:10.2}",
                audio / wall
            );
        }
    }
    behaviour_cost(exe, &dir);
    let _ = std::fs::remove_dir_all(&dir);
}
