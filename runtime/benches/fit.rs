//! Fitting benchmark: simulates a session (VCV, CVC and sentence utterances), resynthesises it
//! and reports fitting frames/s on one core with the accuracy figures of issue 7, item 8.
//! `cargo bench -p talkinghead --bench fit [-- N]` (N utterances per corpus, default 6).
use talkinghead::fit::corpus::{cvc_words, sentences, vcv_words};
use talkinghead::fit::simulate::{simulate_labels, speak, Speaker};
use talkinghead::fit::Weights;
use talkinghead::fit::{accuracy, resynthesise, Options, Recording};
use talkinghead::tts::Espeak;
use talkinghead::Model;

fn main() {
    let n: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(6);
    let speaker = Speaker::new(Model::default_head()).expect("speaker");
    let mut engine = Espeak::lock(None).expect("eSpeak NG (scripts/install-deps.sh installs it)");
    engine.set_voice("sv").expect("Swedish voice");
    let mut utts: Vec<_> = vcv_words().into_iter().take(n).collect();
    utts.extend(cvc_words().into_iter().take(n));
    utts.extend(
        sentences(&mut engine)
            .expect("phonemise the sentences")
            .into_iter()
            .take(n),
    );
    let (mut recs, mut truth, mut inner) = (Vec::new(), Vec::new(), Vec::new());
    for (i, u) in utts.iter().enumerate() {
        let (_, labels) = speak(&mut engine, u).expect("speak");
        let s = simulate_labels(&speaker, labels, 1000 + i as u64).expect("simulate");
        recs.push(Recording {
            name: u.name.clone(),
            corpus: u.corpus.name().into(),
            markers: Some(s.markers),
            ema: Some(s.ema),
            labels: s.labels,
        });
        truth.push(s.truth);
        inner.push(Some(s.inner));
    }
    let (ri, t) = talkinghead::fit::find_reference(&recs).expect("reference");
    let mut yr = vec![0.0f32; truth[ri].names().len()];
    truth[ri].sample(t, &mut yr);
    let true_ref: Vec<f64> = yr.iter().map(|&v| f64::from(v)).collect();
    for (label, weights, y_ref, refine) in [
        (
            "sum of distances, reference from the landmarks",
            Weights::default(),
            None,
            0,
        ),
        (
            "the same, markers refined 4 times",
            Weights::default(),
            None,
            4,
        ),
        (
            "sum of distances, true reference",
            Weights::default(),
            Some(&true_ref[..]),
            0,
        ),
        (
            "squared distances, true reference",
            Weights {
                distance: talkinghead::fit::Distance::Squared,
                ..Weights::default()
            },
            Some(&true_ref[..]),
            0,
        ),
    ] {
        let res = resynthesise(
            &Model::default_head(),
            &recs,
            y_ref,
            &Options {
                weights,
                refine_markers: refine,
                ..Options::default()
            },
            |_, _| {},
        )
        .expect("fit");
        let frames: usize = res.fitted.iter().map(|f| f.frames_fitted).sum();
        let acc = accuracy(&res, &recs, &truth, &inner);
        let sm = talkinghead::fit::SparseModel::new(&res.session.model, &res.markers);
        let mut st = talkinghead::fit::sparse::SparseState::default();
        let t0 = std::time::Instant::now();
        for _ in 0..1000 {
            sm.eval(&res.session.y_ref, true, &mut st);
        }
        println!(
            "sparse set: {} vertices, polynomial volume: {}, {:.1} us per evaluation with Jacobian",
            sm.vertex_count(),
            sm.polynomial_volume(),
            t0.elapsed().as_secs_f64() * 1e3
        );
        println!(
            "model scale {:.4} (speaker 1.08), ICP RMS {:.2} mm",
            res.session.scale, res.session.icp_rms
        );
        let iters: usize = res.fitted.iter().map(|f| f.iterations).sum();
        println!(
            "mean LM iterations per frame: {:.1}",
            iters as f64 / frames as f64
        );
        println!(
            "{label}: {frames} frames x {} passes in {:.3} s wall = {:.0} frames/s, {:.0} frames/s per CPU-second of the thread; correlation face {:.3} tongue {:.3}; marker residual {:.3} mm = {:.2} x the marker noise (RMS {:.2} mm); inner-lip error {:.2} mm ({:.2} mm without its constant offset)",
            res.passes,
            res.fit_seconds,
            (frames * res.passes) as f64 / res.fit_seconds,
            (frames * res.passes) as f64 / res.fit_cpu_seconds.unwrap_or(f64::NAN),
            acc.face,
            acc.tongue,
            acc.marker_residual,
            acc.marker_residual / speaker.marker_noise,
            speaker.marker_noise,
            acc.inner_lip_error,
            acc.inner_lip_motion_error
        );
        for (p, c) in &acc.per_parameter {
            println!("    {p:<22} {c:.3}");
        }
    }
    // EMA alone.
    let ema_only: Vec<Recording> = recs
        .iter()
        .map(|r| Recording {
            markers: None,
            ..r.clone()
        })
        .collect();
    let res = resynthesise(
        &Model::default_head(),
        &ema_only,
        None,
        &Options::default(),
        |_, _| {},
    )
    .expect("fit ema");
    let frames: usize = res.fitted.iter().map(|f| f.frames_fitted).sum();
    let acc = accuracy(&res, &ema_only, &truth, &inner);
    println!(
        "EMA alone: {:.0} frames/s; correlation tongue {:.3}, jaw_open {:.3}",
        frames as f64 / res.fit_seconds,
        acc.tongue,
        acc.per_parameter[0].1
    );
}
