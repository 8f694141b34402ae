//! `talkinghead resynth`: the paper's fit of a session, its outputs and report.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use super::{io, non_negative};
use crate::stdout::outln;
use clap::{Args, ValueEnum};
use talkinghead::fit::session_dir::{self, SessionFolder};
use talkinghead::fit::{accuracy, resynthesise, Attach, Options, Recording, Resynthesis};
use talkinghead::fit::{Distance, Weights};
use talkinghead::track::Track;
use talkinghead::{Error, Model, Result};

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
    /// With `--attach data`: start the coil refinement with a multi-start search of the tongue
    /// coils' sites along the tongue (slower; not yet shown to do better than the default).
    #[arg(long)]
    coil_search: bool,
    /// Hold out this tongue coil (`tongue_tip`, `tongue_body`, `tongue_dorsum`, `tongue_back`
    /// or `TT`, `TB`, `TD`, `T4`): fit the session without it, then predict it from the fitted
    /// tongue (its site along the tongue estimated from its data) and report the prediction
    /// error (report.json `held_out`).
    #[arg(long)]
    hold_out: Option<String>,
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
    /// No head correction from the reference coils (a 6-DOF reference, or any three of nose
    /// bridge, upper incisor and mastoids).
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

fn stem(p: &Path) -> String {
    let s = p
        .file_name()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default();
    s.split('.').next().unwrap_or("utterance").to_string()
}

/// Runs `resynth`: loads the session, checks the options, fits, writes the outputs, reports
/// and renders.
pub fn resynth_cmd(a: ResynthArgs) -> Result<()> {
    let mut loaded = match &a.dir {
        Some(dir) => session_dir::read(dir, !a.ema_only)?,
        None => load_files(&a)?,
    };
    let model = Model::default_head();
    let layout = check_layouts(&a, &mut loaded.recs, &model);
    for n in &layout {
        eprintln!("talkinghead: warning: {n}");
    }
    if loaded.recs.is_empty() {
        std::fs::create_dir_all(&a.out).map_err(|e| io(&a.out, e))?;
        outln!("an empty session (no utterances): nothing to fit");
        return Ok(());
    }
    let reference = reference_time(&a, &loaded.recs)?;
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
    let y_ref = reference_params(&a, &model, &loaded)?;
    let (res, held) = match &a.hold_out {
        Some(coil) => {
            let recs = talkinghead::fit::without_coil(&loaded.recs, coil)?;
            let res = fit(&a, &model, &recs, reference, y_ref.as_deref())?;
            let held = talkinghead::fit::predict_held_out(&res, &loaded.recs, coil)?;
            (res, Some(held))
        }
        None => (
            fit(&a, &model, &loaded.recs, reference, y_ref.as_deref())?,
            None,
        ),
    };
    write_outputs(&a.out, &loaded.recs, &res, held.as_ref(), &layout)?;
    print_fit(&a, &loaded.recs, &res);
    print_plausibility(&res);
    if let Some(h) = &held {
        outln!(
            "held out {}: predicted from the fitted tongue with a mean error of {:.2} mm over {} frames ({:.2} mm without its constant part {:+.2} up, {:+.2} forward); RMS up {:.2}, forward {:.2} mm",
            h.name,
            h.mean_error,
            h.frames,
            h.mean_error_without_offset,
            h.mean_offset_up_forward.0,
            h.mean_offset_up_forward.1,
            h.rms_up_forward.0,
            h.rms_up_forward.1
        );
    }
    print_accuracy(&loaded, &res)?;
    if render {
        render_videos(&a, &loaded, &res, render_size)?;
    }
    Ok(())
}

/// The session of single files (`--labels` with `--markers`, `--ema`, `--audio`).
fn load_files(a: &ResynthArgs) -> Result<SessionFolder> {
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
    let ema_options = ema_options(a)?;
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
    Ok(SessionFolder {
        truth: vec![None; n],
        inner: vec![None; n],
        audio: (0..n).map(|i| a.audio.get(i).cloned()).collect(),
        marker_noise: None,
        recs,
    })
}

/// Checks every EMA recording's units and axes against anatomy
/// ([`check_layout`](talkinghead::fit::check_layout)), correcting what the user did not set
/// (`--ema-units`; `--channels`, `--axes`); returns the findings.
fn check_layouts(a: &ResynthArgs, recs: &mut [Recording], model: &Model) -> Vec<String> {
    let fixes = talkinghead::fit::LayoutFixes {
        units: a.ema_units.is_none(),
        axes: a.channels.is_none() && a.axes.is_none(),
    };
    let mut notes = Vec::new();
    for (i, r) in recs.iter_mut().enumerate() {
        let name = match (&a.dir, a.ema.get(i)) {
            (None, Some(p)) => p.display().to_string(),
            _ => format!("{}'s EMA", r.name),
        };
        if let Some(ema) = r.ema.as_mut() {
            notes.extend(talkinghead::fit::check_layout(&name, ema, model, fixes));
        }
    }
    notes
}

/// How the `--ema` files are read.
fn ema_options(a: &ResynthArgs) -> Result<talkinghead::fit::EmaOptions> {
    Ok(talkinghead::fit::EmaOptions {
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
    })
}

/// `--reference-time` as (utterance, seconds).
fn reference_time(a: &ResynthArgs, recs: &[Recording]) -> Result<Option<(usize, f64)>> {
    let Some(s) = &a.reference_time else {
        return Ok(None);
    };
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
        Some(n) => recs
            .iter()
            .position(|r| r.name == n)
            .ok_or_else(|| Error::Invalid(format!("--reference-time {s}: no utterance `{n}`")))?,
    };
    Ok(Some((ri, t)))
}

/// The reference parameters: `--reference`, the simulator's truth (`--true-reference`) or
/// none (the mapping's).
fn reference_params(
    a: &ResynthArgs,
    model: &Model,
    loaded: &SessionFolder,
) -> Result<Option<Vec<f64>>> {
    Ok(if !a.reference.is_empty() {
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
    })
}

/// The fit, with a progress bar on stderr.
fn fit(
    a: &ResynthArgs,
    model: &Model,
    recs: &[Recording],
    reference: Option<(usize, f64)>,
    y_ref: Option<&[f64]>,
) -> Result<Resynthesis> {
    let weights = Weights {
        distance: if a.squared {
            Distance::Squared
        } else {
            Distance::Euclidean
        },
        smooth: a.smooth,
        ..Weights::default()
    };
    let mut last = 0;
    let res = resynthesise(
        model,
        recs,
        y_ref,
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
            search_coil_sites: a.coil_search,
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
    Ok(res)
}

/// Writes `OUT/NAME.track.tsv` and `OUT/NAME.residual.tsv` per utterance and `OUT/report.json`.
fn write_outputs(
    out: &Path,
    recs: &[Recording],
    res: &Resynthesis,
    held: Option<&talkinghead::fit::HeldOut>,
    layout: &[String],
) -> Result<()> {
    for (r, f) in recs.iter().zip(&res.fitted) {
        let base = out.join(&r.name);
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
    let utt_names: Vec<String> = recs.iter().map(|r| r.name.clone()).collect();
    let mut report = talkinghead::fit::report::report_json(res, &utt_names);
    if let Some(obj) = report.as_object_mut() {
        if let Some(h) = held {
            obj.insert(
                "held_out".into(),
                talkinghead::fit::holdout::held_out_json(h),
            );
        }
        obj.insert("layout_checks".into(), serde_json::json!(layout));
    }
    let rp = out.join("report.json");
    std::fs::write(&rp, format!("{report:#}\n")).map_err(|e| io(&rp, e))?;
    Ok(())
}

/// Prints the alignment, the inner lips, the speed and the mean residual per point.
fn print_fit(a: &ResynthArgs, recs: &[Recording], res: &Resynthesis) {
    let frames: usize = res.fitted.iter().map(|f| f.frames_fitted).sum();
    outln!(
        "reference: {} at {:.3} s ({}); model scale {:.4} ({}); {} virtual markers",
        recs[res.session.reference.0].name,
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
}

/// Against the simulator's truth, where there is one: the parameters' correlations, the marker
/// residual against the noise, the inner-lip error.
fn print_accuracy(loaded: &SessionFolder, res: &Resynthesis) -> Result<()> {
    if !loaded.truth.iter().flatten().any(|t| !t.is_empty()) {
        return Ok(());
    }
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
    let acc = accuracy(res, &loaded.recs, &truth, &loaded.inner);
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
    Ok(())
}

/// Renders every fitted utterance (or those of `--render-only`) side by side with its audio.
fn render_videos(
    a: &ResynthArgs,
    loaded: &SessionFolder,
    res: &Resynthesis,
    render_size: (u32, u32),
) -> Result<()> {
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
    Ok(())
}

/// Prints the session's plausibility report (all of it is in `report.json`).
fn print_plausibility(res: &Resynthesis) {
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
    if let Some(e) = res.session.placement_search {
        let v = e.values;
        outln!(
            "EMA placement rotated {:+.1} degrees about the upper incisor; tongue scale {:.2}; jaw pivot moved {:+.0} mm up, {:+.0} mm forward; lip gain {:.2}, tongue gain {:.2}",
            v[0], v[1], v[2], v[3], v[4], v[5]
        );
        let mut line = String::from("placement search, moved in prior standard deviations:");
        for ((p, z), edge) in talkinghead::fit::PRIORS
            .iter()
            .zip(e.moved_sd())
            .zip(e.at_edge())
        {
            line.push_str(&format!(
                " {} {z:+.1}{};",
                p.name,
                if edge { " (at its range's edge)" } else { "" }
            ));
        }
        outln!(
            "{line} prior term {:.2} mm of the score {:.2} mm",
            e.prior_cost,
            e.score
        );
    }
    for (n, r) in report::coil_checks(res) {
        outln!("check: {n}: r = {r:.3}");
    }
    for w in &p.warnings {
        eprintln!("talkinghead: warning: {w}");
    }
}
