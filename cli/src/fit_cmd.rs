//! `talkinghead simulate`, `resynth` and `correlate`: the paper's pipeline (sections 4–5).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::stdout::{out, outln};
use clap::{Args, ValueEnum};
use talkinghead::analysis::{format_table, table_row};
use talkinghead::audio::WavFormat;
use talkinghead::fit::corpus::{cvc_words, sentences, vcv_words, Utterance};
use talkinghead::fit::simulate::{simulate_labels, speak, Speaker, COILS};
use talkinghead::fit::{
    accuracy, correlation_rows, resynthesise, Attach, Options, Recording, Session,
};
use talkinghead::fit::{Distance, EmaRecording, MarkerRecording, Weights};
use talkinghead::phoneme::{read_file, ReadOptions};
use talkinghead::track::Track;
use talkinghead::tts::Espeak;
use talkinghead::{Error, Model, Result};

/// Which corpus to simulate.
#[derive(Clone, Copy, ValueEnum)]
pub enum CorpusArg {
    /// VCV and VCCV words.
    Vcv,
    /// CVC words.
    Cvc,
    /// Everyday sentences.
    Sentences,
    /// All three.
    All,
}

/// Arguments of `simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    /// Corpus.
    #[arg(long, value_enum)]
    corpus: CorpusArg,
    /// Output folder (created).
    #[arg(long)]
    out: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// At most this many utterances per corpus (0: all); [apa] is always included.
    #[arg(long, default_value_t = 0)]
    max: usize,
    /// Marker noise: RMS of the 3D position error, mm.
    #[arg(long, default_value_t = 0.5)]
    marker_noise: f64,
    /// Coil noise: RMS of the 2D (midsagittal) position error, mm.
    #[arg(long, default_value_t = 0.3)]
    coil_noise: f64,
    /// How far the speaker's shape departs from the model's (1: up to about 3 mm, 0: only
    /// rescaled).
    #[arg(long, default_value_t = 1.0)]
    warp: f64,
    /// Scale of the head motion (1: a few degrees and about a centimetre, 0: still).
    #[arg(long, default_value_t = 1.0)]
    head_motion: f64,
    /// Path of the eSpeak NG library (default: libespeak-ng.so.1 from the system).
    #[arg(long)]
    espeak_lib: Option<PathBuf>,
    /// A speaker as real ones are: tongue length and jaw pivot differ from the model's, the jaw
    /// coil 5-10 mm below the incisal edge, the tongue coils off their conventional sites.
    #[arg(long)]
    realistic: bool,
}

fn io(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Checks that every option `(name, value)` is a finite, non-negative number.
fn non_negative(options: &[(&str, f64)]) -> Result<()> {
    match options.iter().find(|(_, v)| !v.is_finite() || *v < 0.0) {
        Some((name, v)) => Err(Error::Invalid(format!(
            "{name} must be a non-negative number, not {v}"
        ))),
        None => Ok(()),
    }
}

/// Runs `simulate`.
pub fn simulate_cmd(a: SimulateArgs) -> Result<()> {
    non_negative(&[
        ("--marker-noise", a.marker_noise),
        ("--coil-noise", a.coil_noise),
        ("--warp", a.warp),
        ("--head-motion", a.head_motion),
    ])?;
    std::fs::create_dir_all(&a.out).map_err(|e| io(&a.out, e))?;
    // eSpeak NG speaks every utterance (its audio and timing) and phonemises the sentences.
    let mut engine = Espeak::lock(a.espeak_lib.as_deref())?;
    engine.set_voice("sv")?;
    let mut utts: Vec<Utterance> = Vec::new();
    let limit = |mut v: Vec<Utterance>| {
        if a.max > 0 {
            v.truncate(a.max);
        }
        v
    };
    let vcv = vcv_words();
    let apa = vcv.iter().find(|u| u.name == "vcv_apa").cloned();
    if matches!(a.corpus, CorpusArg::Vcv | CorpusArg::All) {
        utts.extend(limit(vcv));
    }
    if matches!(a.corpus, CorpusArg::Cvc | CorpusArg::All) {
        utts.extend(limit(cvc_words()));
    }
    if matches!(a.corpus, CorpusArg::Sentences | CorpusArg::All) {
        utts.extend(limit(sentences(&mut engine)?));
    }
    if let Some(apa) = apa {
        if !utts.iter().any(|u| u.name == apa.name) {
            utts.insert(0, apa);
        }
    }
    let mut speaker = if a.realistic {
        Speaker::realistic(Model::default_head(), a.seed)?
    } else {
        Speaker::new(Model::default_head())?
    };
    speaker.marker_noise = a.marker_noise;
    speaker.coil_noise = a.coil_noise;
    speaker.warp_amplitude = a.warp;
    speaker.head_motion = a.head_motion;
    let mut manifest = String::from("utterance\tcorpus\ttext\n");
    for (i, u) in utts.iter().enumerate() {
        let (audio, labels) = speak(&mut engine, u)?;
        let sim = simulate_labels(
            &speaker,
            labels,
            a.seed.wrapping_mul(1000).wrapping_add(i as u64),
        )?;
        let base = a.out.join(&u.name);
        audio.write(&base.with_extension("wav"), WavFormat::Int16)?;
        sim.markers.write(&base.with_extension("markers.tsv"))?;
        sim.ema.write(&base.with_extension("ema.tsv"))?;
        sim.truth.write(&base.with_extension("truth.tsv"))?;
        sim.inner.write(&base.with_extension("inner.tsv"))?;
        let lp = base.with_extension("json");
        std::fs::write(&lp, talkinghead::phoneme::json::to_json(&sim.labels))
            .map_err(|e| io(&lp, e))?;
        manifest.push_str(&format!("{}\t{}\t{}\n", u.name, u.corpus.name(), u.text));
    }
    let mp = a.out.join("manifest.tsv");
    std::fs::write(&mp, manifest).map_err(|e| io(&mp, e))?;
    let sim = serde_json::json!({
        "format": "talkinghead-simulation",
        "version": 1,
        "seed": a.seed,
        "speaker_scale": speaker.scale,
        "warp": speaker.warp_amplitude,
        "head_motion": speaker.head_motion,
        "marker_noise_rms_mm": speaker.marker_noise,
        "coil_noise_rms_mm": speaker.coil_noise,
        "marker_rate_hz": talkinghead::fit::simulate::MARKER_RATE,
        "ema_rate_hz": talkinghead::fit::simulate::EMA_RATE,
        "espeak_ng": engine.version(),
        "realistic": speaker.realism.as_ref().map(|r| serde_json::json!({
            "tongue_scale": r.tongue_scale,
            "jaw_pivot_move_up_forward_mm": [r.jaw_pivot_move.0, r.jaw_pivot_move.1],
            "coil_offsets_mm": r.coil_offsets.iter().map(|(n, d)| (n.clone(), serde_json::json!(d))).collect::<serde_json::Map<_, _>>(),
        })),
    });
    let sp = a.out.join("simulation.json");
    std::fs::write(&sp, format!("{sim:#}\n")).map_err(|e| io(&sp, e))?;
    eprintln!(
        "simulated {} utterances into {} (audio by eSpeak NG {}, markers 60 Hz, coils {} at 200 Hz)",
        utts.len(),
        a.out.display(),
        engine.version(),
        COILS.join(", ")
    );
    Ok(())
}

/// Arguments of `resynth`.
#[derive(Args)]
pub struct ResynthArgs {
    /// Marker recording (QTM TSV); repeat for several utterances.
    #[arg(long)]
    markers: Vec<PathBuf>,
    /// EMA recording (TSV); repeat, in the order of the labels.
    #[arg(long)]
    ema: Vec<PathBuf>,
    /// Phone labels (.lab, .TextGrid, .pho, .json); one per utterance.
    #[arg(long)]
    labels: Vec<PathBuf>,
    /// A simulated session (its manifest.tsv) instead of single files; truth is compared.
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Audio (WAV), one per utterance in the order of the labels, muxed into the `--render`
    /// videos (with --dir, each utterance's `NAME.wav` is used).
    #[arg(long)]
    audio: Vec<PathBuf>,
    /// Render every fitted utterance side by side (front with the measured markers, midsagittal
    /// cut with the coils) to OUT/NAME.mp4, with its audio.
    #[arg(long)]
    render: bool,
    /// Render only these utterances (repeat; implies --render).
    #[arg(long)]
    render_only: Vec<String>,
    /// Size of the rendered videos, WIDTHxHEIGHT (two panels side by side).
    #[arg(long, default_value = "960x480")]
    render_size: String,
    /// Use squared distances in eq. 8.
    #[arg(long)]
    squared: bool,
    /// Rounds of: re-attach each face marker where the model's surface best follows it over the
    /// whole session, fit again (beyond the paper's eq. 7, which fixes it at one frame; 4 gets
    /// most of the gain).
    #[arg(long, default_value_t = 0)]
    refine_markers: usize,
    /// Cut-off of the low-pass filter on the face markers, Hz (0: none).
    #[arg(long, default_value_t = talkinghead::fit::MARKER_CUTOFF)]
    marker_cutoff: f64,
    /// Weight of the squared change of every parameter from the previous frame (not in the
    /// paper, which fits every frame on its own: 0).
    #[arg(long, default_value_t = 0.0)]
    smooth: f64,
    /// Ignore the markers (fit from EMA alone).
    #[arg(long)]
    ema_only: bool,
    /// The model's parameters at the reference frame (`NAME=VALUE`, comma-separated; the paper
    /// adjusts them by hand); by default the coarticulation mapping's values there.
    #[arg(long, value_delimiter = ',')]
    reference: Vec<String>,
    /// With --dir: take the reference parameters from the simulator's truth (stands in for the
    /// paper's manual adjustment).
    #[arg(long)]
    true_reference: bool,
    /// The reference frame: a time in seconds in the first utterance, or `NAME:SECONDS`
    /// (default: the [p] of [apa], else the middle of the longest pause, else a bilabial).
    #[arg(long)]
    reference_time: Option<String>,
    /// Where the EMA coils sit on the model: `data` estimates it (the nearest surface of each
    /// coil's articulator at the reference frame, refined over the session), `landmarks` takes
    /// the conventional sites (right only for coils glued exactly there).
    #[arg(long, value_enum, default_value_t = AttachArg::Data)]
    attach: AttachArg,
    /// Rounds of re-attaching every coil where the model best follows it over the session
    /// (with `--attach data`).
    #[arg(long, default_value_t = 3)]
    refine_coils: usize,
    /// With `--attach data`: do not search the EMA placement's rotation (EMA alone), the jaw
    /// pivot, the lip (EMA alone) and tongue motion gains and the tongue's scale.
    #[arg(long)]
    no_placement_search: bool,
    /// Format of the --ema files (`tsv`, `est`, `mocha`, `pos`, `wave`, `txy`; default: from
    /// the extension and content).
    #[arg(long)]
    ema_format: Option<String>,
    /// Channel-to-coil map of the --ema files, `COIL=X:Y,…` (channel names or 1-based
    /// indices, `-` negates) or `COIL=SENSOR,…` for 3D sensor formats (default per format; see
    /// docs/recordings.md).
    #[arg(long)]
    channels: Option<String>,
    /// Millimetres per unit of the --ema files (default per format).
    #[arg(long)]
    ema_units: Option<f64>,
    /// Axes of a 3D sensor format, `FORWARD,UP,LEFT` of its x y z (`-y,z,x`).
    #[arg(long)]
    axes: Option<String>,
    /// No head correction from the reference coils (nose bridge and mastoids).
    #[arg(long)]
    no_head_correction: bool,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

/// Where the coils sit.
#[derive(Clone, Copy, ValueEnum)]
pub enum AttachArg {
    /// Estimated from the data.
    Data,
    /// At the conventional landmarks.
    Landmarks,
}

struct Loaded {
    recs: Vec<Recording>,
    /// The simulator's true parameters per utterance, where a `U.truth.tsv` is there.
    truth: Vec<Option<Track>>,
    inner: Vec<Option<MarkerRecording>>,
    audio: Vec<Option<PathBuf>>,
    /// The simulated marker noise (RMS, mm), from a simulated session's simulation.json.
    marker_noise: Option<f64>,
}

fn read_manifest(dir: &Path, with_markers: bool) -> Result<Loaded> {
    let mp = dir.join("manifest.tsv");
    let text = std::fs::read_to_string(&mp).map_err(|e| io(&mp, e))?;
    let mut l = Loaded {
        recs: Vec::new(),
        truth: Vec::new(),
        inner: Vec::new(),
        audio: Vec::new(),
        marker_noise: None,
    };
    let sp = dir.join("simulation.json");
    if sp.exists() {
        let text = std::fs::read_to_string(&sp).map_err(|e| io(&sp, e))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: sp.clone(),
            message: e.to_string(),
        })?;
        l.marker_noise = v["marker_noise_rms_mm"].as_f64();
    }
    for (li, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split('\t').collect();
        if f.len() < 2 {
            return Err(Error::Parse {
                path: mp.clone(),
                message: format!("line {}: expected utterance and corpus", li + 1),
            });
        }
        let base = dir.join(f[0]);
        let labels = read_file(&base.with_extension("json"), None, &ReadOptions::default())?;
        let ep = base.with_extension("ema.tsv");
        let kp = base.with_extension("markers.tsv");
        l.recs.push(Recording {
            name: f[0].to_string(),
            corpus: f[1].to_string(),
            markers: if with_markers && kp.exists() {
                Some(MarkerRecording::read(&kp)?)
            } else {
                None
            },
            ema: if ep.exists() {
                Some(EmaRecording::read(&ep)?)
            } else {
                None
            },
            labels,
        });
        let tp = base.with_extension("truth.tsv");
        l.truth.push(if tp.exists() {
            Some(Track::read(&tp)?)
        } else {
            None
        });
        let wav = base.with_extension("wav");
        l.audio.push(wav.exists().then_some(wav));
        let ip = base.with_extension("inner.tsv");
        l.inner.push(if ip.exists() && with_markers {
            Some(MarkerRecording::read(&ip)?)
        } else {
            None
        });
    }
    Ok(l)
}

fn stem(p: &Path) -> String {
    let s = p
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    s.split('.').next().unwrap_or("utterance").to_string()
}

/// Runs `resynth`.
pub fn resynth_cmd(a: ResynthArgs) -> Result<()> {
    let loaded = if let Some(dir) = &a.dir {
        read_manifest(dir, !a.ema_only)?
    } else {
        if a.labels.is_empty() {
            return Err(Error::Invalid(
                "give --labels (one per utterance) or --dir".into(),
            ));
        }
        let n = a.labels.len();
        if (!a.markers.is_empty() && a.markers.len() != n)
            || (!a.ema.is_empty() && a.ema.len() != n)
            || (!a.audio.is_empty() && a.audio.len() != n)
        {
            return Err(Error::Invalid(
                "give as many --markers, --ema and --audio files as --labels files".into(),
            ));
        }
        if a.markers.is_empty() && a.ema.is_empty() {
            return Err(Error::Invalid("give --markers, --ema or both".into()));
        }
        let ema_options = talkinghead::fit::EmaOptions {
            format: match &a.ema_format {
                None => None,
                Some(f) => Some(talkinghead::fit::EmaFormat::from_name(f).ok_or_else(|| {
                    Error::Invalid(format!(
                        "--ema-format {f}: expected tsv, est, mocha, pos, wave or txy"
                    ))
                })?),
            },
            channels: a.channels.clone().unwrap_or_default(),
            mm_per_unit: match a.ema_units {
                Some(u) if !(u.is_finite() && u > 0.0) => {
                    return Err(Error::Invalid(format!(
                        "--ema-units must be a positive number, not {u}"
                    )))
                }
                u => u,
            },
            axes: a.axes.clone().unwrap_or_default(),
            no_head_correction: a.no_head_correction,
        };
        let mut recs = Vec::new();
        for i in 0..n {
            recs.push(Recording {
                name: stem(&a.labels[i]),
                corpus: "all".into(),
                markers: match a.markers.get(i) {
                    Some(p) if !a.ema_only => Some(talkinghead::fit::read_markers(p)?),
                    _ => None,
                },
                ema: a
                    .ema
                    .get(i)
                    .map(|p| talkinghead::fit::read_ema(p, &ema_options))
                    .transpose()?,
                labels: talkinghead::fit::labels::read_labels(&a.labels[i])?,
            });
        }
        Loaded {
            truth: vec![None; n],
            inner: vec![None; n],
            audio: (0..n).map(|i| a.audio.get(i).cloned()).collect(),
            marker_noise: None,
            recs,
        }
    };
    if loaded.recs.is_empty() {
        std::fs::create_dir_all(&a.out).map_err(|e| io(&a.out, e))?;
        outln!("an empty session (no utterances): nothing to fit");
        return Ok(());
    }
    let reference = match &a.reference_time {
        None => None,
        Some(s) => {
            let (name, t) = match s.rsplit_once(':') {
                Some((n, t)) => (Some(n), t),
                None => (None, s.as_str()),
            };
            let t: f64 = t.trim().parse().map_err(|_| {
                Error::Invalid(format!(
                    "--reference-time {s}: expected SECONDS or NAME:SECONDS"
                ))
            })?;
            let ri = match name {
                None => 0,
                Some(n) => loaded
                    .recs
                    .iter()
                    .position(|r| r.name == n)
                    .ok_or_else(|| {
                        Error::Invalid(format!("--reference-time {s}: no utterance `{n}`"))
                    })?,
            };
            Some((ri, t))
        }
    };
    for audio in loaded.audio.iter().flatten() {
        // Read it now, so that a bad file stops before the fit rather than after it.
        crate::render_cmd::wav_duration(audio)?;
    }
    let render = a.render || !a.render_only.is_empty();
    let render_size = talkinghead::render::parse_size(&a.render_size)?;
    for n in &a.render_only {
        if !loaded.recs.iter().any(|r| &r.name == n) {
            return Err(Error::Invalid(format!(
                "--render-only {n}: no such utterance"
            )));
        }
    }
    non_negative(&[("--marker-cutoff", a.marker_cutoff), ("--smooth", a.smooth)])?;
    std::fs::create_dir_all(&a.out).map_err(|e| io(&a.out, e))?;
    let weights = Weights {
        distance: if a.squared {
            Distance::Squared
        } else {
            Distance::Euclidean
        },
        smooth: a.smooth,
        ..Weights::default()
    };
    let model = Model::default_head();
    let y_ref: Option<Vec<f64>> = if !a.reference.is_empty() {
        Some(
            model
                .params_from_settings(&a.reference)?
                .iter()
                .map(|&v| f64::from(v))
                .collect(),
        )
    } else if a.true_reference {
        let (ri, t) = talkinghead::fit::find_reference(&loaded.recs)?;
        let Some(tr) = loaded.truth[ri].as_ref().filter(|t| !t.is_empty()) else {
            return Err(Error::Invalid(
                "--true-reference needs the simulator's truth files".into(),
            ));
        };
        let mut y = vec![0.0f32; tr.names().len()];
        tr.sample(t, &mut y);
        Some(y.iter().map(|&v| f64::from(v)).collect())
    } else {
        None
    };
    let mut last = 0;
    let res = resynthesise(
        &model,
        &loaded.recs,
        y_ref.as_deref(),
        &Options {
            weights,
            marker_cutoff: a.marker_cutoff,
            refine_markers: a.refine_markers,
            reference,
            attach: match a.attach {
                AttachArg::Data => Attach::Data,
                AttachArg::Landmarks => Attach::Landmarks,
            },
            refine_coils: a.refine_coils,
            search_placement: !a.no_placement_search,
        },
        |done, total| {
            let pct = done * 100 / total.max(1);
            if pct != last || done == total {
                last = pct;
                let bar = "#".repeat(pct / 4) + &" ".repeat(25 - pct / 4);
                eprint!("\rfitting [{bar}] {pct:3}% ({done}/{total} frames)");
                let _ = std::io::stderr().flush();
            }
        },
    )?;
    eprintln!();
    let frames: usize = res.fitted.iter().map(|f| f.frames_fitted).sum();
    for (r, f) in loaded.recs.iter().zip(&res.fitted) {
        let base = a.out.join(&r.name);
        // The expression channels are not fitted: left out, so that a player's layers (blinks,
        // gaze, head motion) still drive them.
        let params = &res.session.model.parameters;
        f.track
            .select(|n| {
                params
                    .iter()
                    .any(|p| p.name == n && p.group != talkinghead::model::ParamGroup::Expression)
            })
            .write(&base.with_extension("track.tsv"))?;
        let names = &res.prepared[res.session.reference.0].names;
        let mut s = String::from("time\tresidual_mm\tmarker_residual_mm");
        for n in names {
            s.push_str(&format!("\t{n}_mm"));
        }
        s.push('\n');
        for (i, (x, m)) in f.residual.iter().zip(&f.marker_residual).enumerate() {
            s.push_str(&format!("{:.5}\t{x:.4}\t{m:.4}", i as f64 / 60.0));
            for v in f.point_residual.get(i).into_iter().flatten() {
                s.push_str(&format!("\t{v:.4}"));
            }
            s.push('\n');
        }
        let rp = base.with_extension("residual.tsv");
        std::fs::write(&rp, s).map_err(|e| io(&rp, e))?;
    }
    let utt_names: Vec<String> = loaded.recs.iter().map(|r| r.name.clone()).collect();
    let report = talkinghead::fit::report::report_json(&res, &utt_names);
    let rp = a.out.join("report.json");
    std::fs::write(&rp, format!("{report:#}\n")).map_err(|e| io(&rp, e))?;
    outln!(
        "reference: {} at {:.3} s ({}); model scale {:.4} ({}); {} virtual markers",
        loaded.recs[res.session.reference.0].name,
        res.session.reference.1,
        res.session.reference_kind.describe(),
        res.session.scale,
        if res.session.mount.is_empty() {
            match a.attach {
                AttachArg::Landmarks => "from the coils' spread: no markers".to_string(),
                AttachArg::Data => "no markers".to_string(),
            }
        } else {
            format!("ICP RMS {:.2} mm", res.session.icp_rms)
        },
        res.markers.len()
    );
    if let Some(why) = &res.inner_lip_skipped {
        eprintln!("talkinghead: note: no inner-lip points: {why}");
    }
    if let Some(il) = &res.inner_lip {
        outln!(
            "inner lips: {} bilabial training frames, lip thickness mu = {:.2} mm",
            il.bilabial_frames,
            il.mu.length()
        );
    }
    // Every pass fits every frame: the speed counts them all.
    let work = (frames * res.passes) as f64;
    outln!(
        "fitted {frames} frames{} in {:.2} s wall: {:.0} frames/s, {:.1} LM iterations and {:.1} evaluations a frame; CPU {}",
        if res.passes > 1 {
            format!(
                " {} times (markers or coils re-attached {} times)",
                res.passes,
                res.passes - 1
            )
        } else {
            String::new()
        },
        res.fit_seconds,
        work / res.fit_seconds.max(1e-9),
        res.fitted.iter().map(|f| f.iterations).sum::<usize>() as f64 / frames.max(1) as f64,
        res.fitted.iter().map(|f| f.evaluations).sum::<usize>() as f64 / frames.max(1) as f64,
        match res.fit_cpu_seconds {
            Some(c) => format!(
                "{c:.2} s: {:.0} frames/s per core",
                work / c.max(1e-9)
            ),
            None => "time unavailable".into(),
        }
    );
    let names = &res.prepared[res.session.reference.0].names;
    let mut line =
        String::from("mean residual per point, against the fitted (low-passed) points, mm:");
    for (k, n) in names.iter().enumerate() {
        let (s, c) = res.fitted.iter().fold((0.0, 0usize), |acc, f| {
            (acc.0 + f.per_point[k].0, acc.1 + f.per_point[k].1)
        });
        line.push_str(&format!(" {n} {:.2};", s / c.max(1) as f64));
    }
    outln!("{line}");
    print_plausibility(&res);
    if loaded.truth.iter().flatten().any(|t| !t.is_empty()) {
        // Utterances without a truth file count for nothing (an empty track of the model's
        // parameters).
        let none = Track::new(
            res.session
                .model
                .parameters
                .iter()
                .map(|p| p.name.clone())
                .collect(),
            60.0,
            0.0,
        )?;
        let truth: Vec<Track> = loaded
            .truth
            .iter()
            .map(|t| t.clone().unwrap_or_else(|| none.clone()))
            .collect();
        let acc = accuracy(&res, &loaded.recs, &truth, &loaded.inner);
        for (n, c) in &acc.per_parameter {
            outln!("  correlation {n:<22} {c:.3}");
        }
        outln!(
            "parameter correlation: face {:.3}, tongue {:.3}; mean marker residual {:.3} mm{}; inner-lip error {:.2} mm ({:.2} mm without each point's constant offset)",
            acc.face,
            acc.tongue,
            acc.marker_residual,
            match loaded.marker_noise {
                Some(n) if n > 0.0 => format!(
                    " = {:.2} x the marker noise (RMS {n:.2} mm)",
                    acc.marker_residual / n
                ),
                _ => String::new(),
            },
            acc.inner_lip_error,
            acc.inner_lip_motion_error
        );
    }
    if render {
        let gpu = talkinghead::render::Gpu::new()?;
        for (u, r) in loaded.recs.iter().enumerate() {
            if !a.render_only.is_empty() && !a.render_only.contains(&r.name) {
                continue;
            }
            let out = a.out.join(&r.name).with_extension("mp4");
            let view = crate::resynth_render::Resynthesised {
                model: &res.session.model,
                prepared: &res.prepared[u],
                fitted: &res.fitted[u],
                markers: &res.markers,
                labels: &r.labels,
            };
            let audio = loaded.audio[u].as_deref();
            let n = crate::resynth_render::render(&gpu, &view, audio, &out, render_size, 60.0)?;
            outln!(
                "rendered {} ({n} frames{})",
                out.display(),
                if audio.is_some() { ", with audio" } else { "" }
            );
        }
    }
    Ok(())
}

/// Prints the session's plausibility report (all of it is in `report.json`).
fn print_plausibility(res: &talkinghead::fit::Resynthesis) {
    use talkinghead::fit::report;
    let p = report::plausibility(res, None);
    let frozen = report::frozen(res);
    if !frozen.is_empty() {
        let list: Vec<String> = frozen
            .iter()
            .map(|(n, v)| format!("{n} = {v:.3}"))
            .collect();
        outln!("held (the data cannot see them): {}", list.join(", "));
    }
    let mut line = String::from("frames at a hard limit (min/max %):");
    for s in &p.saturation {
        if s.at_min > 0.0 || s.at_max > 0.0 {
            line.push_str(&format!(
                " {} {:.1}/{:.1};",
                s.name,
                100.0 * s.at_min,
                100.0 * s.at_max
            ));
        }
    }
    outln!("{line}");
    let mut line = String::from("attachments (mm from the conventional site):");
    for (a, planar) in report::attachments(res)
        .iter()
        .zip(&res.prepared[res.session.reference.0].planar)
    {
        if *planar {
            line.push_str(&format!(
                " {} on {} ({});",
                a.name,
                a.mesh,
                a.from_landmark
                    .map(|d| format!("{d:.1}"))
                    .unwrap_or_else(|| "-".into())
            ));
        }
    }
    outln!("{line}");
    if let Some((a, k, _)) = res.session.placement_search {
        let (dy, dz) = res.session.jaw_pivot_move;
        outln!(
            "EMA placement rotated {a:+.1} degrees about the upper incisor; tongue scale {k:.2}; jaw pivot moved {dy:+.0} mm up, {dz:+.0} mm forward; lip gain {:.1}, tongue gain {:.1}",
            res.session.motion_gains.0, res.session.motion_gains.1
        );
    }
    for (n, r) in report::coil_checks(res) {
        outln!("check: {n}: r = {r:.3}");
    }
    for w in &p.warnings {
        eprintln!("talkinghead: warning: {w}");
    }
}

/// Arguments of `correlate`.
#[derive(Args)]
pub struct CorrelateArgs {
    /// A session folder with manifest.tsv (utterance, corpus) and the recordings.
    #[arg(long)]
    dir: PathBuf,
}

/// Runs `correlate`.
pub fn correlate_cmd(a: CorrelateArgs) -> Result<()> {
    let loaded = read_manifest(&a.dir, true)?;
    let model = Model::default_head();
    let session = Session::align(&model, &loaded.recs, None)?;
    let mut corpora: Vec<String> = Vec::new();
    for r in &loaded.recs {
        if !corpora.contains(&r.corpus) {
            corpora.push(r.corpus.clone());
        }
    }
    let mut all = (Vec::new(), Vec::new());
    let mut rows = Vec::new();
    let coils: Vec<String> = talkinghead::fit::CORRELATION_COILS
        .iter()
        .map(|s| s.to_string())
        .collect();
    for c in &corpora {
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for r in loaded.recs.iter().filter(|r| &r.corpus == c) {
            let p = session.prepare(r)?;
            let (x, y) = correlation_rows(&p);
            xs.extend(x);
            ys.extend(y);
        }
        all.0.extend(xs.iter().cloned());
        all.1.extend(ys.iter().cloned());
        rows.push(table_row(c, &xs, &ys, &coils)?);
    }
    if corpora.len() > 1 {
        rows.push(table_row("all", &all.0, &all.1, &coils)?);
    }
    out!("{}", format_table(&rows));
    Ok(())
}
