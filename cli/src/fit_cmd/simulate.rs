//! `talkinghead simulate`: a simulated speaker's session folder.

use std::path::PathBuf;

use super::{io, non_negative};
use clap::{Args, ValueEnum};
use talkinghead::fit::corpus::{cvc_words, english_sentences, sentences, vcv_words, Utterance};
use talkinghead::fit::session_dir;
use talkinghead::fit::simulate::{simulate_labels, speak, Speaker, COILS};
use talkinghead::tts::Espeak;
use talkinghead::{Model, Result};

/// Which corpus to simulate.
#[derive(Clone, Copy, ValueEnum)]
pub enum CorpusArg {
    /// VCV and VCCV words.
    Vcv,
    /// CVC words.
    Cvc,
    /// Everyday Swedish sentences.
    Sentences,
    /// Everyday English sentences (spoken by eSpeak NG's English voice).
    English,
    /// All four.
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
    /// A speaker as real ones are: tongue length, jaw pivot and static shape (the warp's, drawn
    /// per speaker) differ from the model's, the jaw coil 5-10 mm below the incisal edge, the
    /// tongue coils off their conventional sites.
    #[arg(long)]
    realistic: bool,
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
    // eSpeak NG speaks every utterance (its audio and timing, in its corpus's voice) and
    // phonemises the sentences.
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
    if matches!(a.corpus, CorpusArg::English | CorpusArg::All) {
        engine.set_voice("en")?;
        utts.extend(limit(english_sentences(&mut engine)?));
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
    for (i, u) in utts.iter().enumerate() {
        let (audio, labels) = speak(&mut engine, u)?;
        let sim = simulate_labels(
            &speaker,
            labels,
            a.seed.wrapping_mul(1000).wrapping_add(i as u64),
        )?;
        session_dir::write_utterance(&a.out, &u.name, &audio, &sim)?;
    }
    let index: Vec<(&str, &str, &str)> = utts
        .iter()
        .map(|u| (u.name.as_str(), u.corpus.name(), u.text.as_str()))
        .collect();
    session_dir::write_index(&a.out, &index, &speaker, a.seed, engine.version())?;
    eprintln!(
        "simulated {} utterances into {} (audio by eSpeak NG {}, markers 60 Hz, coils {} at 200 Hz)",
        utts.len(),
        a.out.display(),
        engine.version(),
        COILS.join(", ")
    );
    Ok(())
}
