//! EMA without APA and the realistic speaker: coil attachments and face markers.

use super::*;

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
            // Measured: tip 2.6, body 4.0, dorsum 8.0 mm with the default mapping's neutral
            // consonant targets (tip 2.1, body 3.1, dorsum 5.0 before them: the simulated
            // tongue's motion decides how well the dorsum coil's site is seen). The issue's
            // target is 2 mm: not met along the tongue, whose surface slides under a coil.
            let d = a.from_landmark.unwrap();
            assert!(d < 9.0, "{}: {d:.1} mm from its site", a.name);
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
    let on_model = sp.coil_model_sites();
    let k = sp.realism.as_ref().unwrap().tongue_scale;
    let errors = |search: bool| -> Vec<(String, f64, f64)> {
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
                // At rest, and along the tongue (the foot on its surface, on the speaker's
                // tongue: the difference of the sites on the model's tongue times its scale).
                let t = sites.iter().find(|(n, _)| *n == a.name).unwrap().1;
                let d = (a.rest_position.y - t.y).hypot(a.rest_position.z - t.z);
                let m = on_model.iter().find(|(n, _)| *n == a.name).unwrap().1;
                let f = if a.name.starts_with("tongue") { k } else { 1.0 };
                (a.name, d, f * (a.site.y - m.y).hypot(a.site.z - m.z))
            })
            .collect()
    };
    let with = errors(true);
    eprintln!("from the true sites (at rest, on the surface), mm: {with:?}");
    // Measured (the speaker's own warp, drawn since session 11): tip 0.3, body 4.1, dorsum 5.0,
    // jaw 1.1 mm at rest, and along the surface (the coil's height off it left out, the tongue
    // scale divided out) tip 0.9, body 2.9, dorsum 0.0 mm; with EMA alone and no placement
    // search the EMA's rotation is not estimated, which moves the coils far from the incisor
    // (before, with every speaker's warp the same: at rest 0.9, 3.0, 3.8, 0.9, along 0.3, 2.7,
    // 1.8). Guards against regressions, not the target.
    for (n, d, site) in &with {
        let along = match n.as_str() {
            "tongue_tip" => 1.25,
            "tongue_body" => 3.5,
            "tongue_dorsum" => 2.5,
            _ => 2.0,
        };
        assert!(
            *site <= along,
            "{n}: {site:.2} mm along the surface (limit {along})"
        );
        let limit = match n.as_str() {
            "lower_incisor" => 2.0,
            "tongue_dorsum" => 5.5,
            _ => 4.5,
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

#[test]
fn a_held_out_tongue_coil_is_predicted_from_the_fitted_tongue() {
    use talkinghead::fit::{predict_held_out, without_coil, Attach};
    // A realistic speaker, EMA alone, five VCV words; the body coil held out. The fitted
    // tongue (tip and dorsum coils only) must predict the body coil's motion far better than
    // its mean position does (the spread of the coil about its mean), and its site along the
    // tongue, estimated from its data, near the truth.
    let model = Model::default_head();
    let sp = Speaker::realistic(model.clone(), 2).unwrap();
    let utts: Vec<_> = vcv_words().into_iter().take(5).collect();
    let (recs, _) = ema_recordings(&sp, &utts, 60);
    assert!(without_coil(&recs, "lower_incisor").is_err());
    assert!(without_coil(&recs, "tongue_root").is_err());
    let fit_recs = without_coil(&recs, "TB").unwrap();
    assert!(fit_recs.iter().all(|r| {
        let names = &r.ema.as_ref().unwrap().names;
        !names.iter().any(|n| n == "tongue_body") && names.iter().any(|n| n == "tongue_tip")
    }));
    let opts = Options {
        attach: Attach::Data,
        search_placement: false,
        ..Options::default()
    };
    let res = resynthesise(&model, &fit_recs, None, &opts, |_, _| {}).unwrap();
    assert!(!res.markers.iter().any(|m| m.name == "tongue_body"));
    let held = predict_held_out(&res, &recs, "tongue_body").unwrap();
    eprintln!("{held:?}");
    // The body coil's own spread about its mean (what predicting it by a constant leaves).
    let k = recs[0]
        .ema
        .as_ref()
        .unwrap()
        .names
        .iter()
        .position(|n| n == "tongue_body")
        .unwrap();
    let pts: Vec<DVec3> = recs
        .iter()
        .flat_map(|r| r.ema.as_ref().unwrap().coils[k].iter().flatten().copied())
        .collect();
    let mean = pts.iter().sum::<DVec3>() / pts.len() as f64;
    let spread = pts.iter().map(|p| (*p - mean).length()).sum::<f64>() / pts.len() as f64;
    eprintln!("body coil spread about its mean {spread:.2} mm");
    assert!(held.frames > 50, "{} frames", held.frames);
    assert!(
        held.mean_error < 0.5 * spread,
        "held-out error {:.2} mm against the coil's spread {spread:.2} mm",
        held.mean_error
    );
    let t = sp
        .coil_rest_sites()
        .into_iter()
        .find(|(n, _)| n == "tongue_body")
        .unwrap()
        .1;
    let d = (held.rest_position.y - t.y).hypot(held.rest_position.z - t.z);
    assert!(d < 6.0, "held-out site {d:.1} mm from the truth");
}

#[test]
fn a_fourth_tongue_coil_and_a_molar_coil_are_fitted() {
    use talkinghead::fit::{report, Attach};
    // The X-ray microbeam's pellet set: a fourth tongue coil (T4, `tongue_back`) behind the
    // dorsum coil and a second mandible coil (MM, `jaw_molar`) on a lower molar, besides the
    // usual ones; a realistic speaker, EMA alone, five VCV words. Both coils are fitted: attached
    // from the data on their articulator, followed to within the coils' noise, and near where
    // they truly sit.
    let model = Model::default_head();
    let mut sp = Speaker::realistic(model.clone(), 2).unwrap();
    let rest = sp.model.rest_pose();
    let (tongue, teeth) = (
        sp.model.mesh_index("tongue").unwrap(),
        sp.model.mesh_index("lower_teeth").unwrap(),
    );
    let at = |name: &str| sp.model.landmark(name).unwrap();
    let dorsum = sp.model.position(&rest, at("tongue_dorsum"));
    let incisor = sp.model.position(&rest, at("lower_incisor_tip"));
    // T4: the highest midline vertex of the tongue's back (facing the pharynx, more than 4 mm
    // behind the dorsum's site: about 12 mm from it along the surface); MM: the lower-teeth
    // vertex nearest a point 25 mm behind the incisal edge and 20 mm to the left (a molar).
    let back = (0..rest.positions[tongue].len())
        .filter(|&v| {
            let (p, n) = (rest.positions[tongue][v], rest.normals[tongue][v]);
            p.x.abs() < 3.0 && n.z < -0.5 && dorsum.z - p.z > 4.0
        })
        .max_by(|&a, &b| {
            rest.positions[tongue][a]
                .y
                .total_cmp(&rest.positions[tongue][b].y)
        })
        .unwrap();
    let molar_at = incisor + glam::Vec3::new(20.0, 0.0, -25.0);
    let molar = (0..rest.positions[teeth].len())
        .min_by(|&a, &b| {
            (rest.positions[teeth][a] - molar_at)
                .length()
                .total_cmp(&(rest.positions[teeth][b] - molar_at).length())
        })
        .unwrap();
    for (name, mesh, v) in [("tongue_back", tongue, back), ("jaw_molar", teeth, molar)] {
        sp.coils.push((
            name.to_string(),
            talkinghead::model::VertexRef {
                mesh,
                vertex: v as u32,
            },
        ));
        sp.coil_sites.push(None);
    }
    let utts: Vec<_> = vcv_words().into_iter().take(5).collect();
    let (recs, truth) = ema_recordings(&sp, &utts, 60);
    assert!(recs[0].ema.as_ref().unwrap().unknown_coils().is_empty());
    let opts = Options {
        attach: Attach::Data,
        search_placement: false,
        ..Options::default()
    };
    let res = resynthesise(&model, &recs, None, &opts, |_, _| {}).unwrap();
    let inner = vec![None; recs.len()];
    let acc = accuracy(&res, &recs, &truth, &inner);
    eprintln!("{acc:?}");
    // The same session with the usual six coils.
    let mut three = recs.clone();
    for r in &mut three {
        let e = r.ema.as_mut().unwrap();
        for name in ["tongue_back", "jaw_molar"] {
            let k = e.index(name).unwrap();
            e.names.remove(k);
            e.coils.remove(k);
        }
    }
    let res3 = resynthesise(&model, &three, None, &opts, |_, _| {}).unwrap();
    let acc3 = accuracy(&res3, &three, &truth, &inner);
    eprintln!("with the usual six coils: {acc3:?}");
    // Measured: tongue r 0.908 with the two coils, 0.909 without; jaw_thrust 0.660 both.
    assert!(
        acc.tongue >= acc3.tongue - 0.01,
        "tongue r {:.3} with T4 and MM, {:.3} without",
        acc.tongue,
        acc3.tongue
    );
    assert!(acc.tongue > 0.8, "tongue {}", acc.tongue);
    let p = report::plausibility(&res, None);
    let (sites, on_model) = (sp.coil_rest_sites(), sp.coil_model_sites());
    let k = sp.realism.as_ref().unwrap().tongue_scale;
    let attachments = report::attachments(&res);
    for (name, mesh) in [("tongue_back", "tongue"), ("jaw_molar", "lower_teeth")] {
        let q = p.points.iter().find(|q| q.name == name).unwrap();
        let a = attachments.iter().find(|a| a.name == name).unwrap();
        let t = sites.iter().find(|(n, _)| n == name).unwrap().1;
        let d = (a.rest_position.y - t.y).hypot(a.rest_position.z - t.z);
        let m = on_model.iter().find(|(n, _)| n == name).unwrap().1;
        let f = if mesh == "tongue" { k } else { 1.0 };
        let along = f * (a.site.y - m.y).hypot(a.site.z - m.z);
        eprintln!(
            "{name}: mean residual {:.2} mm; from its true site {d:.2} mm at rest, {along:.2} mm \
             along the surface (height {:.2} mm)",
            q.mean_residual, a.height
        );
        assert!(q.coil && q.frames > 50, "{q:?}");
        assert_eq!(a.mesh, mesh);
        assert!(q.mean_residual < 1.0, "{q:?}");
        // Measured: T4 2.72 mm along the tongue's surface (5.84 mm behind it); MM 4.54 mm at
        // rest, the two jaw coils 24.77 mm apart against a true 24.43 mm. With EMA alone and no
        // placement search the EMA's rotation about the incisor is not estimated, and these
        // are the coils farthest from it; for the jaw, a rigid body,
        // the distance between its two coils does not depend on that rotation.
        if mesh == "tongue" {
            assert!(
                along < 3.5,
                "{name}: {along:.2} mm along the tongue from its true site"
            );
        } else {
            let li = attachments
                .iter()
                .find(|a| a.name == "lower_incisor")
                .unwrap();
            let tli = sites.iter().find(|(n, _)| n == "lower_incisor").unwrap().1;
            let mid = |p: DVec3| DVec3::new(0.0, p.y, p.z);
            let fitted = (mid(a.rest_position) - mid(li.rest_position)).length();
            // With EMA alone the model is not rescaled to the speaker (a head `sp.scale` times
            // the model's): the fit's sites are in the speaker's millimetres.
            let true_gap = (mid(t) - mid(tli)).length() * sp.scale;
            eprintln!("jaw coils {fitted:.2} mm apart, truly {true_gap:.2} mm");
            assert!(
                (fitted - true_gap).abs() < 1.5,
                "the jaw coils {fitted:.2} mm apart, truly {true_gap:.2} mm"
            );
        }
    }
}
