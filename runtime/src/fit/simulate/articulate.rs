//! Articulating an utterance's labels: the varied mapping, the parameters over time, the
//! markers (with head motion, noise and gaps), the true parameters and inner lips at 60 Hz, the
//! coils at 200 Hz.

use glam::DVec3;

use super::{
    face_point, HeadMotion, Simulated, Speaker, EMA_RATE, MARKER_RADIUS, MARKER_RATE, MOUNT,
    TARGET_SPREAD,
};
use crate::coart::{Evaluator, Mapping};
use crate::error::Result;
use crate::fit::innerlip::Rng;
use crate::fit::recording::{EmaRecording, MarkerRecording};
use crate::model::{Model, Pose, VertexRef};
use crate::phoneme::Timeline;
use crate::track::Track;

pub(super) fn articulate(speaker: &Speaker, labels: Timeline, rng: &mut Rng) -> Result<Simulated> {
    let model = &speaker.model;
    let mapping = varied_mapping(model, rng);
    let evaluator = Evaluator::new(&mapping, model)?.with_timeline(&labels);
    let np = model.parameters.len();
    // Smooth variation of every parameter (so that each one moves and differs from the mapping).
    let waves: Vec<Vec<(f64, f64, f64)>> = (0..np)
        .map(|_| {
            (0..3)
                .map(|_| {
                    (
                        0.03 + 0.05 * rng.uniform(),
                        0.5 + 3.0 * rng.uniform(),
                        6.3 * rng.uniform(),
                    )
                })
                .collect()
        })
        .collect();
    // The variation enters before the mapping's constraints, so that the speaker still closes
    // the lips for /p b m/ and touches the ridge for /t d n/. A one-sided parameter (rest at
    // its lower limit) varies above its rest value, as muscle tone does, instead of being cut
    // off at the limit half of the time.
    let mut offset = vec![0.0f32; np];
    let params_at = |t: f64, out: &mut Vec<f32>, offset: &mut Vec<f32>| {
        out.resize(np, 0.0);
        for (k, p) in model.parameters.iter().enumerate() {
            let range = f64::from(p.max - p.min);
            let one_sided = p.neutral <= p.min;
            let mut v = 0.0;
            for &(a, f, ph) in &waves[k] {
                let s = (2.0 * std::f64::consts::PI * f * t + ph).sin();
                v += a * range * if one_sided { 0.5 * (1.0 + s) } else { s };
            }
            offset[k] = v as f32;
        }
        evaluator.eval_offset(t, offset, out);
        for (k, p) in model.parameters.iter().enumerate() {
            out[k] = out[k].clamp(p.min, p.max);
        }
    };
    let mut motion = Motion {
        speaker,
        head: HeadMotion::random(rng, speaker.head_motion),
        end: labels.end(),
        rest: model.rest_pose(),
        pose: model.rest_pose(),
        y: Vec::new(),
        params: |t: f64, y: &mut Vec<f32>| params_at(t, y, &mut offset),
    };
    let (markers, inner, truth) = motion.markers(rng)?;
    let ema = motion.coils(rng);
    Ok(Simulated {
        labels,
        markers,
        ema,
        truth,
        inner,
    })
}

/// The default mapping with the speaker's token-to-token variation of the phone targets.
fn varied_mapping(model: &Model, rng: &mut Rng) -> Mapping {
    // The speaker's phone targets vary from token to token around the default mapping's (the
    // classic variability of speech): every target of every phone in this utterance moves by
    // a normal deviate of `TARGET_SPREAD` of its parameter's range, reflected at its limits.
    // Each deviate comes from its own generator, seeded from the utterance's seed, the phone and
    // the parameter, so that adding, removing or reordering phones or parameters in the mapping
    // leaves every other phone's draws as they were (and `rng` advances by one draw).
    let seed = (rng.uniform() * (1u64 << 53) as f64) as u64;
    vary(Mapping::default_mapping(), model, seed)
}

/// `mapping` with every phone target varied (see [`varied_mapping`]), from `seed`.
fn vary(mut mapping: Mapping, model: &Model, seed: u64) -> Mapping {
    let ranges: Vec<Option<(f32, f32)>> = mapping
        .parameters
        .iter()
        .map(|n| {
            model
                .parameters
                .iter()
                .find(|p| &p.name == n)
                .map(|p| (p.min, p.max))
        })
        .collect();
    for (phone, entry) in mapping.phones.iter_mut() {
        for (k, v) in entry.target.iter_mut().enumerate() {
            if let Some(Some((lo, hi))) = ranges.get(k) {
                let mut draw = Rng::new(draw_seed(seed, phone, &mapping.parameters[k]));
                // Reflected at the limits rather than cut off there, so that a target at a
                // limit (most one-sided targets are at rest, 0) varies too.
                let x = *v + (TARGET_SPREAD * f64::from(hi - lo) * draw.normal()) as f32;
                let x = if x < *lo { 2.0 * lo - x } else { x };
                let x = if x > *hi { 2.0 * hi - x } else { x };
                *v = x.clamp(*lo, *hi);
            }
        }
    }
    mapping
}

/// The seed of one phone's variation of one parameter: FNV-1a over the utterance's seed, the
/// phone's symbol and the parameter's name, mixed by SplitMix64's finaliser (so that nearby
/// seeds and symbols give unrelated generators).
fn draw_seed(seed: u64, phone: &str, parameter: &str) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    let bytes = seed
        .to_le_bytes()
        .into_iter()
        .chain(phone.bytes())
        .chain([0xFF])
        .chain(parameter.bytes());
    for b in bytes {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3);
    }
    h ^= h >> 30;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^ (h >> 31)
}

/// The simulated speaker in motion: the head's motion, the parameters at `t` (`params`), the
/// pose they deform (`pose`, reused from frame to frame).
struct Motion<'a, F> {
    speaker: &'a Speaker,
    head: HeadMotion,
    /// The utterance's end, s.
    end: f64,
    rest: Pose,
    pose: Pose,
    y: Vec<f32>,
    params: F,
}

impl<F: FnMut(f64, &mut Vec<f32>)> Motion<'_, F> {
    /// A point of the rest pose, `offset` mm along its normal.
    fn at_rest(&self, at: &VertexRef, offset: f64) -> DVec3 {
        let model = &self.speaker.model;
        let v = model.position(&self.rest, *at).as_dvec3();
        v + self.rest.normals[at.mesh][at.vertex as usize].as_dvec3() * offset
    }

    /// The markers (with noise and a few gaps), the true inner lips and the true parameters,
    /// at 60 Hz.
    fn markers(&mut self, rng: &mut Rng) -> Result<(MarkerRecording, MarkerRecording, Track)> {
        let (speaker, model) = (self.speaker, &self.speaker.model);
        let nf = (self.end * MARKER_RATE).floor() as usize;
        let mut names: Vec<String> = MOUNT.iter().map(|s| s.to_string()).collect();
        names.extend(speaker.face.iter().map(|(n, _)| n.clone()));
        let mut frames = Vec::with_capacity(nf);
        let mut inner_frames = Vec::with_capacity(nf);
        let mut truth = Track::new(
            model.parameters.iter().map(|p| p.name.clone()).collect(),
            MARKER_RATE,
            0.0,
        )?;
        let il = [
            model.landmark("upper_lip_inner_mid"),
            model.landmark("lower_lip_inner_mid"),
        ];
        // Gaps: a few short dropouts of random face markers.
        let mut gaps: Vec<(usize, usize, usize)> = Vec::new();
        for _ in 0..3 {
            let m = 3 + (rng.uniform() * speaker.face.len() as f64) as usize;
            let start = (rng.uniform() * nf as f64) as usize;
            gaps.push((m, start, start + 3 + (rng.uniform() * 8.0) as usize));
        }
        for i in 0..nf {
            let t = i as f64 / MARKER_RATE;
            (self.params)(t, &mut self.y);
            truth.push_frame(&self.y)?;
            model.deform(&self.y, &mut self.pose);
            let mut row = Vec::with_capacity(names.len());
            for p in &speaker.mount {
                row.push(Some(
                    self.head.apply(t, *p) + noise(rng, speaker.marker_noise),
                ));
            }
            let rest: Vec<DVec3> = speaker
                .face
                .iter()
                .map(|(_, at)| self.at_rest(at, MARKER_RADIUS))
                .collect();
            let mut moved: Vec<DVec3> = speaker
                .face
                .iter()
                .map(|(_, at)| face_point(model, &self.pose, *at))
                .collect();
            if let Some(skin) = &speaker.skin {
                skin.apply(&rest, &mut moved);
            }
            for (mi, (r, v)) in rest.iter().zip(&moved).enumerate() {
                let p = self.head.apply(t, speaker.place(*r, *v));
                let gap = gaps.iter().any(|&(m, a, b)| m == mi + 3 && i >= a && i < b);
                row.push((!gap).then(|| p + noise(rng, speaker.marker_noise)));
            }
            frames.push(row);
            inner_frames.push(
                il.iter()
                    .map(|l| {
                        l.map(|at| {
                            self.head
                                .apply(t, speaker.warp(model.position(&self.pose, at).as_dvec3()))
                        })
                    })
                    .collect(),
            );
        }
        Ok((
            MarkerRecording {
                names,
                rate: MARKER_RATE,
                frames,
            },
            MarkerRecording {
                names: vec!["inner_upper".into(), "inner_lower".into()],
                rate: MARKER_RATE,
                frames: inner_frames,
            },
            truth,
        ))
    }

    /// The coils (midsagittal, EMA frame, with noise) at 200 Hz.
    fn coils(&mut self, rng: &mut Rng) -> EmaRecording {
        let (speaker, model) = (self.speaker, &self.speaker.model);
        let ne = (self.end * EMA_RATE).floor() as usize;
        let inv = speaker.ema_frame;
        let mut times = Vec::with_capacity(ne);
        let mut coils = vec![Vec::with_capacity(ne); speaker.coils.len()];
        for i in 0..ne {
            let t = i as f64 / EMA_RATE;
            (self.params)(t, &mut self.y);
            if speaker.coil_sites.iter().any(Option::is_some) {
                model.deform(&self.y, &mut self.pose); // the off-surface sites need the normals
            } else {
                model.deform_positions(&self.y, &mut self.pose);
            }
            times.push(t);
            for (ci, (_, at)) in speaker.coils.iter().enumerate() {
                let (rest_p, moved) = match speaker.coil_sites.get(ci).and_then(Option::as_ref) {
                    Some(vm) => (
                        vm.position(&self.rest).as_dvec3(),
                        vm.position(&self.pose).as_dvec3(),
                    ),
                    None => (
                        self.at_rest(at, 0.0),
                        model.position(&self.pose, *at).as_dvec3(),
                    ),
                };
                let mut v = speaker.place(rest_p, moved);
                v.x = 0.0;
                // Speaker (z, y) → EMA (x, y): the inverse of the EMA frame's placement.
                let (s, c) = inv.angle.sin_cos();
                let (dz, dy) = (v.z - inv.tz, v.y - inv.ty);
                let ex = c * dz + s * dy;
                let ey = -s * dz + c * dy;
                coils[ci].push(Some(
                    DVec3::new(ex, ey, 0.0) + noise2(rng, speaker.coil_noise),
                ));
            }
        }
        EmaRecording {
            names: speaker.coils.iter().map(|(n, _)| n.clone()).collect(),
            times,
            coils,
            has_z: false,
        }
    }
}

/// 3D Gaussian noise of RMS length `rms`.
fn noise(rng: &mut Rng, rms: f64) -> DVec3 {
    let sigma = rms / 3f64.sqrt();
    DVec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma
}

/// 2D (x, y) Gaussian noise of RMS length `rms`.
fn noise2(rng: &mut Rng, rms: f64) -> DVec3 {
    let sigma = rms / 2f64.sqrt();
    DVec3::new(rng.normal(), rng.normal(), 0.0) * sigma
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_phone_added_to_the_mapping_leaves_the_other_phones_draws_alone() {
        let model = Model::default_head();
        let base = Mapping::default_mapping();
        let mut more = base.clone();
        let mut extra = more.phones["a"].clone();
        extra.target[0] = 0.5;
        // Sorts before every IPA symbol of the inventory, so that it is drawn first.
        more.phones.insert("!".into(), extra);
        more.phones.remove("i");
        let (a, b) = (vary(base.clone(), &model, 7), vary(more, &model, 7));
        let mut varied = 0;
        for (phone, entry) in &a.phones {
            if phone == "i" {
                continue;
            }
            assert_eq!(entry.target, b.phones[phone].target, "{phone}");
            varied += usize::from(entry.target != base.phones[phone].target);
        }
        assert_eq!(varied, a.phones.len() - 1, "every phone varies");
        // Another seed gives another speaker.
        let c = vary(base, &model, 8);
        assert_ne!(a.phones["a"].target, c.phones["a"].target);
    }
}
