//! A simulated speaker and recording session: a speaker whose static shape differs from the
//! model (the default head's rest shape under a smooth, left–right symmetric non-rigid warp and
//! an 8 % scale; its articulatory motion is the model's, scaled by 8 %), saying the paper's
//! corpora through eSpeak NG ([`speak`]: audio and phone labels) and articulating the labels
//! (the default coarticulation mapping with token-to-token variation of the phone targets and
//! smooth random variation of every parameter, under the mapping's constraints), with smooth
//! head motion, 28 markers (3 on a head mount) at 60 Hz and 6 EMA coils at 200 Hz, noise (RMS
//! position error 0.5 mm for the markers in 3D, 0.3 mm for the coils in the midsagittal plane:
//! how measurement systems state their accuracy) and gaps. The realistic speaker
//! ([`Speaker::realistic`]) also stretches its skin ([`SkinStretch`]): every face marker but the
//! head reference ([`HEAD_REFERENCE`]) moves with the articulation.

use glam::{DMat3, DVec3};

mod articulate;
mod skin;

pub use skin::{SkinStretch, HEAD_REFERENCE};

use super::corpus::Utterance;
use super::innerlip::Rng;
use super::preprocess::Midsagittal;
use super::recording::{EmaRecording, MarkerRecording};
use crate::audio::Audio;
use crate::error::{Error, Result};
use crate::model::{Model, VertexRef};
use crate::phoneme::PAUSE;
use crate::phoneme::{Segment, Timeline};
use crate::track::Track;
use crate::tts::timing::segments;
use crate::tts::{Espeak, EventTiming};
use articulate::articulate;

/// Standard deviation of the token-to-token variation of the phone targets, as a fraction of
/// each parameter's range.
pub const TARGET_SPREAD: f64 = 0.12;

/// Marker frame rate, Hz.
pub const MARKER_RATE: f64 = 60.0;
/// EMA sample rate, Hz.
pub const EMA_RATE: f64 = 200.0;

/// The names of the eight outer-lip markers, `o1` (upper midline) and `o2` (lower midline) first.
pub const OUTER_LIP: [&str; 8] = [
    "upper_lip_outer_mid",
    "lower_lip_outer_mid",
    "mouth_corner_left",
    "mouth_corner_right",
    "upper_lip_left",
    "upper_lip_right",
    "lower_lip_left",
    "lower_lip_right",
];

/// The head-mount markers (names start with `mount`).
pub const MOUNT: [&str; 3] = ["mount_top", "mount_left", "mount_right"];

/// The simulated EMA coils, in the order of the correlation analysis (tongue ×3, jaw, upper
/// lip), then the upper incisor (reference).
pub const COILS: [&str; 6] = [
    "tongue_tip",
    "tongue_body",
    "tongue_dorsum",
    "lower_incisor",
    "upper_lip",
    "upper_incisor",
];

/// Face marker placements besides the lips: name and an approximate head-frame position (mm);
/// the marker sits on the front-most skin vertex near `(x, y)`.
const FACE_POINTS: [(&str, [f32; 2]); 17] = [
    ("nose_tip", [0.0, 29.9]),
    ("nasion", [0.0, 72.0]),
    ("chin", [0.0, -31.0]),
    ("chin_left", [14.0, -28.0]),
    ("chin_right", [-14.0, -28.0]),
    ("jaw_left", [38.0, -18.0]),
    ("jaw_right", [-38.0, -18.0]),
    ("cheek_left", [38.0, 15.0]),
    ("cheek_right", [-38.0, 15.0]),
    ("lower_cheek_left", [32.0, -2.0]),
    ("lower_cheek_right", [-32.0, -2.0]),
    ("brow_left", [30.0, 58.0]),
    ("brow_right", [-30.0, 58.0]),
    ("nostril_left", [12.0, 22.0]),
    ("nostril_right", [-12.0, 22.0]),
    ("philtrum", [0.0, 13.0]),
    ("forehead", [0.0, 90.0]),
];

/// The simulated speaker: the model, its static warp and where its markers and coils sit.
#[derive(Debug, Clone)]
pub struct Speaker {
    /// The articulatory model whose deformation the speaker follows.
    pub model: Model,
    /// Overall scale of the speaker relative to the model.
    pub scale: f64,
    /// Face markers: name and vertex (25: eight outer-lip points first).
    pub face: Vec<(String, VertexRef)>,
    /// Head-mount marker positions in the speaker's head frame, mm.
    pub mount: Vec<DVec3>,
    /// Coils: name and vertex (projected to the midsagittal plane).
    pub coils: Vec<(String, VertexRef)>,
    /// The EMA system's placement: EMA `(x, y)` → speaker `(z, y)`.
    pub ema_frame: Midsagittal,
    /// How far the speaker's static shape departs from the model: the warp's amplitude
    /// (1: up to about 3 mm; 0: the model's shape, only scaled).
    pub warp_amplitude: f64,
    /// The warp's shape ([`Speaker::warp`]): the weights of its five terms and the front–back
    /// shift of its vertical wave, mm. The default speaker's `[1, 1, 1, 1, 1]` and 0; a
    /// realistic speaker draws its own, so that its tongue sits higher or lower against its
    /// palate and teeth than the model's, by a different amount from one speaker to the next.
    pub warp_shape: ([f64; 5], f64),
    /// RMS of the markers' 3D position error, mm (0.5): Gaussian, `marker_noise / √3` per
    /// coordinate.
    pub marker_noise: f64,
    /// RMS of the coils' 2D (midsagittal) position error, mm (0.3): `coil_noise / √2` per
    /// coordinate.
    pub coil_noise: f64,
    /// Scale of the head motion (1: a few degrees and about a centimetre; 0: still).
    pub head_motion: f64,
    /// Where each coil really sits, when not on its vertex (the realistic speaker, see
    /// [`Speaker::realistic`]): one entry per coil, `None` for "on its vertex".
    pub coil_sites: Vec<Option<crate::model::VirtualMarker>>,
    /// How the realistic speaker differs from the model (for the record): tongue scale, jaw
    /// pivot move (up, forward, mm), and each coil's offset from its conventional site (mm).
    pub realism: Option<Realism>,
    /// The realistic speaker's skin stretch ([`SkinStretch`]): the face markers off the lips
    /// and chin move with the articulation; `None`: only as the model's skin rig moves them.
    pub skin: Option<SkinStretch>,
}

/// Least distance (front to back, mm) between neighbouring tongue coils of a realistic speaker
/// ([`Speaker::realistic`]): EMA protocols glue the tip, body and dorsum coils 1-2 cm apart
/// in that order.
pub const TONGUE_COIL_SPACING: f64 = 10.0;

/// How far from its site (`tongue_blade`, 6 mm behind the model's tip) a realistic speaker's
/// tip coil may sit, mm: protocols glue it 5-10 mm behind the apex (MOCHA-TIMIT, mngu0, the
/// X-ray microbeam's T1), where the tip's own motion still reaches it. The body and dorsum coils
/// may sit up to 10 mm from theirs.
pub const TIP_COIL_REACH: f64 = 5.0;

/// How a realistic speaker ([`Speaker::realistic`]) differs from the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Realism {
    /// The speaker's tongue relative to the model's (about its root).
    pub tongue_scale: f64,
    /// The speaker's jaw pivot relative to the model's, mm (up, forward).
    pub jaw_pivot_move: (f64, f64),
    /// Per coil: its distance from its conventional site (midsagittal), mm.
    pub coil_offsets: Vec<(String, f64)>,
}

/// How far a face marker's centre sits off the skin, mm: the radius of a 4 mm hemispherical
/// marker on tape. The upper-lip coil is glued on the skin under its marker (on the marker's
/// vertex, no offset), so the coil sits this far behind the marker's centre. The fitter puts its
/// markers as far off the skin ([`MARKER_HEIGHT`](crate::fit::MARKER_HEIGHT)) and, when it
/// places the EMA, pairs the upper-lip coil with its marker's centre brought back onto the skin
/// by that height (docs/recordings.md).
pub const MARKER_RADIUS: f64 = 2.0;

/// Where a face marker sits on the model in `pose`: [`MARKER_RADIUS`] out along its vertex's
/// normal, model frame, mm.
pub(crate) fn face_point(model: &Model, pose: &crate::model::Pose, at: VertexRef) -> DVec3 {
    model.position(pose, at).as_dvec3()
        + pose.normals[at.mesh][at.vertex as usize].as_dvec3() * MARKER_RADIUS
}

fn skin_vertex(model: &Model, skin: usize, region: Option<&[u32]>, x: f32, y: f32) -> u32 {
    let mesh = &model.meshes[skin];
    let mut normals = vec![glam::Vec3::Z; mesh.positions.len()];
    crate::model::compute_normals(&mesh.positions, &mesh.triangles, &mut normals);
    let cand: Vec<u32> = match region {
        Some(r) => r.to_vec(),
        None => (0..mesh.positions.len() as u32).collect(),
    };
    let mut best = (f32::INFINITY, 0u32);
    for &v in &cand {
        let p = mesh.positions[v as usize];
        if normals[v as usize].z < 0.3 {
            continue;
        }
        let d = (p.x - x).powi(2) + (p.y - y).powi(2) - 0.05 * p.z;
        if d < best.0 {
            best = (d, v);
        }
    }
    best.1
}

impl Speaker {
    /// The default speaker over `model` (which must have the default head's landmarks).
    pub fn new(model: Model) -> Result<Speaker> {
        let skin = model
            .mesh_index("skin")
            .ok_or_else(|| Error::Model("the simulator needs a `skin` mesh".into()))?;
        let lm = |n: &str| {
            model
                .landmark(n)
                .ok_or_else(|| Error::Model(format!("the simulator needs landmark `{n}`")))
        };
        let o1 = lm("upper_lip_outer_mid")?;
        let o2 = lm("lower_lip_outer_mid")?;
        let p1 = model.meshes[skin].positions[o1.vertex as usize];
        let p2 = model.meshes[skin].positions[o2.vertex as usize];
        let upper = model.region("upper_lip").map(|r| r.vertices.clone());
        let lower = model.region("lower_lip").map(|r| r.vertices.clone());
        let mut face = vec![
            (OUTER_LIP[0].to_string(), o1),
            (OUTER_LIP[1].to_string(), o2),
            (OUTER_LIP[2].to_string(), lm("mouth_corner_left")?),
            (OUTER_LIP[3].to_string(), lm("mouth_corner_right")?),
        ];
        for (name, region, x, y) in [
            (OUTER_LIP[4], &upper, 12.0, p1.y - 1.0),
            (OUTER_LIP[5], &upper, -12.0, p1.y - 1.0),
            (OUTER_LIP[6], &lower, 12.0, p2.y + 1.0),
            (OUTER_LIP[7], &lower, -12.0, p2.y + 1.0),
        ] {
            let v = skin_vertex(&model, skin, region.as_deref(), x, y);
            face.push((
                name.to_string(),
                VertexRef {
                    mesh: skin,
                    vertex: v,
                },
            ));
        }
        for (name, [x, y]) in FACE_POINTS {
            let at = match model.landmark(name) {
                Some(at) => at,
                None => VertexRef {
                    mesh: skin,
                    vertex: skin_vertex(&model, skin, None, x, y),
                },
            };
            face.push((name.to_string(), at));
        }
        let coils = vec![
            ("tongue_tip".to_string(), lm("tongue_blade")?),
            ("tongue_body".to_string(), lm("tongue_body")?),
            ("tongue_dorsum".to_string(), lm("tongue_dorsum")?),
            ("lower_incisor".to_string(), lm("lower_incisor_tip")?),
            ("upper_lip".to_string(), o1),
            ("upper_incisor".to_string(), lm("upper_incisor_tip")?),
        ];
        Ok(Speaker {
            model,
            scale: 1.08,
            face,
            // A wide head mount (a frame over the head and out in front): its span sets how much
            // marker noise the head-motion normalisation levers onto the face.
            mount: vec![
                DVec3::new(0.0, 125.0, 60.0),
                DVec3::new(70.0, 95.0, -30.0),
                DVec3::new(-70.0, 95.0, -30.0),
            ],
            coils,
            ema_frame: Midsagittal {
                angle: 0.12,
                ty: -8.0,
                tz: -70.0,
            },
            warp_amplitude: 1.0,
            warp_shape: ([1.0; 5], 0.0),
            marker_noise: 0.5,
            coil_noise: 0.3,
            head_motion: 1.0,
            coil_sites: Vec::new(),
            realism: None,
            skin: None,
        })
    }

    /// A speaker as real ones are: a tongue 0.9–1.1 times the model's length, the jaw's pivot
    /// up to 6 mm from the model's, the jaw coil 5–10 mm below the incisal edge (on the gum,
    /// moving with the jaw), the tongue coils on any vertex of the tongue's midline strip
    /// (±3 mm, not facing down) within 10 mm of their conventional sites (the tip coil within
    /// [`TIP_COIL_REACH`]), front to back at least [`TONGUE_COIL_SPACING`] apart, and its own
    /// static shape ([`warp_shape`](Self::warp_shape), drawn); the articulation is still the
    /// model's parameters (the truth).
    pub fn realistic(model: Model, seed: u64) -> Result<Speaker> {
        let mut rng = super::innerlip::Rng::new(seed.wrapping_mul(7919).wrapping_add(13));
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
        let tongue_scale = u(0.9, 1.1);
        let pivot = (u(-6.0, 6.0), u(-6.0, 6.0));
        let m = super::move_jaw_pivot(
            &super::scale_tongue(&model, tongue_scale as f32),
            pivot.0 as f32,
            pivot.1 as f32,
        );
        let mut sp = Speaker::new(m)?;
        let model = &sp.model;
        let rest = model.rest_pose();
        let mut sites = Vec::new();
        let mut offsets = Vec::new();
        let mut front: Option<f64> = None;
        for (name, at) in &sp.coils {
            let site = model.position(&rest, *at).as_dvec3();
            let mesh = &model.meshes[at.mesh];
            let target = match name.as_str() {
                "lower_incisor" => Some(site - DVec3::new(0.0, u(5.0, 10.0), u(0.0, 1.5))),
                n if n.starts_with("tongue") => {
                    // A midline vertex of the tongue's upper surface within 10 mm of the site,
                    // and (coils are glued front to back: tip, body, dorsum) at least
                    // TONGUE_COIL_SPACING behind the coil in front of it.
                    let behind =
                        |p: DVec3| front.is_none_or(|z: f64| p.z <= z - TONGUE_COIL_SPACING);
                    let near: Vec<u32> = (0..mesh.positions.len() as u32)
                        .filter(|&v| {
                            let p = rest.positions[at.mesh][v as usize].as_dvec3();
                            let nrm = rest.normals[at.mesh][v as usize];
                            p.x.abs() < 3.0
                                && nrm.y > -0.2
                                && (DVec3::new(0.0, p.y, p.z) - DVec3::new(0.0, site.y, site.z))
                                    .length()
                                    < if n == "tongue_tip" {
                                        TIP_COIL_REACH
                                    } else {
                                        10.0
                                    }
                        })
                        .collect();
                    let ordered: Vec<u32> = near
                        .iter()
                        .copied()
                        .filter(|&v| behind(rest.positions[at.mesh][v as usize].as_dvec3()))
                        .collect();
                    let cands = if ordered.is_empty() { near } else { ordered };
                    if cands.is_empty() {
                        None
                    } else {
                        let i = ((u(0.0, 1.0) * cands.len() as f64) as usize).min(cands.len() - 1);
                        Some(rest.positions[at.mesh][cands[i] as usize].as_dvec3())
                    }
                }
                _ => None,
            };
            let vm = target.and_then(|p| {
                mesh.triangles
                    .iter()
                    .filter(|t| {
                        t.iter().any(|&v| {
                            (rest.positions[at.mesh][v as usize].as_dvec3() - p).length() < 4.0
                        }) || name == "lower_incisor" && t.contains(&at.vertex)
                    })
                    .find_map(|t| {
                        crate::model::VirtualMarker::fit(
                            name,
                            model,
                            &rest,
                            at.mesh,
                            *t,
                            p.as_vec3(),
                        )
                        .ok()
                    })
            });
            let q = vm
                .as_ref()
                .map(|m| m.position(&rest).as_dvec3())
                .unwrap_or(site);
            if name.starts_with("tongue") {
                front = Some(q.z);
            }
            offsets.push((
                name.clone(),
                (DVec3::new(0.0, q.y, q.z) - DVec3::new(0.0, site.y, site.z)).length(),
            ));
            sites.push(vm);
        }
        sp.coil_sites = sites;
        // The skin: every face marker but the head reference moves with the articulation.
        let names: Vec<String> = sp.face.iter().map(|(n, _)| n.clone()).collect();
        let face_rest: Vec<DVec3> = sp
            .face
            .iter()
            .map(|(_, at)| face_point(&sp.model, &rest, *at))
            .collect();
        let amplitude = u(0.8, 1.2);
        sp.skin = Some(SkinStretch::new(&names, &face_rest, amplitude, |_| {
            u(0.8, 1.25)
        }));
        // The speaker's own static shape: each term of the warp weighted by -1..1 and its
        // vertical wave shifted by up to 30 mm front to back, so that the tongue sits up to
        // about 2.5 mm higher or lower against the upper incisor than the model's (the default
        // speaker's warp lowers it by about 2.4 mm at the dorsum on every seed).
        let mut shape = [0.0; 5];
        for w in &mut shape {
            *w = u(-1.0, 1.0);
        }
        sp.warp_shape = (shape, u(-30.0, 30.0));
        sp.realism = Some(Realism {
            tongue_scale,
            jaw_pivot_move: pivot,
            coil_offsets: offsets,
        });
        Ok(sp)
    }

    /// Where each coil truly sits on the speaker's model at its rest pose (every parameter 0),
    /// model frame before the speaker's warp and scale, mm: its realistic site, else its vertex.
    pub fn coil_rest_sites(&self) -> Vec<(String, DVec3)> {
        let rest = self.model.rest_pose();
        self.coils
            .iter()
            .enumerate()
            .map(|(k, (name, at))| {
                let p = match self.coil_sites.get(k).and_then(|s| s.as_ref()) {
                    Some(m) => m.position(&rest),
                    None => self.model.position(&rest, *at),
                };
                (name.clone(), p.as_dvec3())
            })
            .collect()
    }

    /// Where each coil is glued, on the model's own articulator (the truth that a fit's
    /// [`Attachment::site`](crate::fit::report::Attachment::site) estimates): a tongue coil's
    /// rest site ([`coil_rest_sites`](Self::coil_rest_sites), on the speaker's tongue's surface)
    /// with the speaker's tongue scale divided out
    /// ([`unscale_tongue`](crate::fit::unscale_tongue)); any other coil's rest site. The
    /// distance between two such sites times the speaker's tongue scale is their distance
    /// along the speaker's tongue, mm.
    pub fn coil_model_sites(&self) -> Vec<(String, DVec3)> {
        let k = self.realism.as_ref().map_or(1.0, |r| r.tongue_scale);
        let tongue = self.model.mesh_index("tongue");
        self.coil_rest_sites()
            .into_iter()
            .zip(&self.coils)
            .map(|((name, p), (_, at))| {
                let p = if Some(at.mesh) == tongue {
                    crate::fit::unscale_tongue(&self.model, k, p)
                } else {
                    p
                };
                (name, p)
            })
            .collect()
    }

    /// Where a point of the speaker is, given the model's point at rest `rest` and deformed
    /// `moved`: the warped rest shape plus the scaled articulatory motion. The speaker's static
    /// shape differs (non-rigid warp, scale) while the articulation is the model's, scaled.
    pub fn place(&self, rest: DVec3, moved: DVec3) -> DVec3 {
        self.warp(rest) + (moved - rest) * self.scale
    }

    /// The static warp from the model's frame to the speaker's head frame: a smooth non-rigid,
    /// left–right symmetric displacement (up to about 3 mm; its shape
    /// [`warp_shape`](Self::warp_shape)) then the scale.
    pub fn warp(&self, p: DVec3) -> DVec3 {
        let ([wa, wb, wc, wd, we], z0) = self.warp_shape;
        let d = self.warp_amplitude
            * DVec3::new(
                wa * 2.0 * (p.x / 40.0).sin() * (p.y / 60.0).cos(),
                wb * 2.5 * ((p.z - z0) / 45.0).sin() + wc * 1.5 * (p.x / 35.0).cos(),
                -wd * 2.0 * (p.y / 50.0).sin() + we * 1.5 * ((p.x / 30.0).powi(2)).min(2.0),
            );
        (p + d) * self.scale
    }
}

/// Smooth head motion: rotation of a few degrees and translation of about a centimetre,
/// sums of slow sinusoids, about a fixed laboratory placement.
#[derive(Debug, Clone)]
pub struct HeadMotion {
    lab_rotation: DMat3,
    lab_translation: DVec3,
    waves: Vec<(usize, f64, f64, f64)>, // (axis 0..6, amplitude, frequency Hz, phase)
}

impl HeadMotion {
    /// Random head motion from `rng`.
    pub fn random(rng: &mut Rng, scale: f64) -> HeadMotion {
        let mut waves = Vec::new();
        for axis in 0..6 {
            for _ in 0..2 {
                let amp = if axis < 3 {
                    (2.0f64).to_radians() * (0.5 + rng.uniform())
                } else {
                    3.5 * (0.5 + rng.uniform())
                };
                waves.push((
                    axis,
                    amp * scale,
                    0.15 + 0.5 * rng.uniform(),
                    6.3 * rng.uniform(),
                ));
            }
        }
        HeadMotion {
            lab_rotation: DMat3::from_euler(glam::EulerRot::YXZ, 0.35, -0.05, 0.03),
            lab_translation: DVec3::new(120.0, 1150.0, 400.0),
            waves,
        }
    }

    /// Head frame → laboratory frame at time `t` s.
    pub fn apply(&self, t: f64, p: DVec3) -> DVec3 {
        let mut v = [0.0; 6];
        for &(axis, amp, f, ph) in &self.waves {
            v[axis] += amp * (2.0 * std::f64::consts::PI * f * t + ph).sin();
        }
        let r = DMat3::from_euler(glam::EulerRot::XYZ, v[0], v[1], v[2]);
        self.lab_rotation * (r * p + DVec3::new(v[3], v[4], v[5])) + self.lab_translation
    }
}

/// Everything simulated for one utterance.
#[derive(Debug, Clone)]
pub struct Simulated {
    /// Phone labels (with pauses).
    pub labels: Timeline,
    /// Markers at 60 Hz, laboratory frame.
    pub markers: MarkerRecording,
    /// Coils at 200 Hz, EMA frame.
    pub ema: EmaRecording,
    /// The true parameters at the marker frames.
    pub truth: Track,
    /// The true inner-lip points `i1`, `i2` at the marker frames, laboratory frame (markers
    /// `inner_upper`, `inner_lower`), without noise.
    pub inner: MarkerRecording,
}

/// Phone durations: pauses of 0.3 s around the utterance, vowels 0.12 s (long 0.2 s),
/// consonants 0.08 s (long 0.14 s), all ±15 % at random.
pub fn timeline_for(phones: &[String], rng: &mut Rng) -> Timeline {
    let mut segs = Vec::new();
    let mut t = 0.3;
    segs.push(Segment::new("_", 0.0, t));
    for p in phones {
        let long = p.contains('ː');
        let vowel = crate::phoneme::lookup(p).is_some_and(|l| {
            matches!(
                l.phone.features,
                crate::phoneme::Features::Vowel { .. } | crate::phoneme::Features::Diphthong { .. }
            )
        });
        let base = match (vowel, long) {
            (true, false) => 0.12,
            (true, true) => 0.2,
            (false, false) => 0.08,
            (false, true) => 0.14,
        };
        let d = base * (0.85 + 0.3 * rng.uniform());
        segs.push(Segment::new(p, t, t + d));
        t += d;
    }
    segs.push(Segment::new("_", t, t + 0.3));
    Timeline::from_segments(segs).unwrap_or_default()
}

/// Simulates one utterance with `seed`, its phones timed by [`timeline_for`].
pub fn simulate(speaker: &Speaker, utt: &Utterance, seed: u64) -> Result<Simulated> {
    let mut rng = Rng::new(seed);
    let labels = timeline_for(&utt.phones, &mut rng);
    articulate(speaker, labels, &mut rng)
}

/// Silence before and after each utterance, seconds.
pub const LEAD_S: f64 = 0.3;

/// Simulates an utterance articulating `labels` (for example eSpeak NG's timing of it, see
/// [`speak`]) with `seed`.
pub fn simulate_labels(speaker: &Speaker, labels: Timeline, seed: u64) -> Result<Simulated> {
    articulate(speaker, labels, &mut Rng::new(seed))
}

/// The audio of `utt` spoken by `engine` in its corpus's voice (which this sets,
/// [`Corpus::voice`](super::corpus::Corpus::voice)) and its phone labels, both with
/// [`LEAD_S`] of silence before and after. The labels are the engine's phoneme events, timed
/// as the `say` command times them ([`EventTiming::ESPEAK_NG`]); for the word corpora,
/// spoken from their phones, the events carry the corpus's symbols when they match one to one.
pub fn speak(engine: &mut Espeak, utt: &Utterance) -> Result<(Audio, Timeline)> {
    engine.set_voice(utt.corpus.voice())?;
    let input = utt.speech_input().ok_or_else(|| {
        Error::Invalid(format!(
            "{}: eSpeak NG has no mnemonic for one of the phones {:?}",
            utt.name, utt.phones
        ))
    })?;
    let synth = engine.synthesize(&input)?;
    let duration = synth.audio.duration();
    let mut segs = segments(&synth.events, duration, EventTiming::ESPEAK_NG);
    let spoken: Vec<usize> = (0..segs.len()).filter(|&i| !segs[i].is_pause()).collect();
    if !utt.corpus.is_text() && spoken.len() == utt.phones.len() {
        for (&i, p) in spoken.iter().zip(&utt.phones) {
            segs[i].phone = p.clone();
        }
    }
    let mut out = vec![Segment::new(PAUSE, 0.0, LEAD_S)];
    for s in segs {
        let s = Segment::new(&s.phone, s.start + LEAD_S, s.end + LEAD_S);
        match out.last_mut() {
            Some(prev) if prev.is_pause() && s.is_pause() => prev.end = s.end,
            _ => out.push(s),
        }
    }
    let end = duration + LEAD_S;
    match out.last_mut() {
        Some(prev) if prev.is_pause() => prev.end = end + LEAD_S,
        _ => out.push(Segment::new(PAUSE, end, end + LEAD_S)),
    }
    let labels = Timeline::from_segments(out).map_err(|e| {
        Error::Tts(format!(
            "{}: eSpeak NG's events make no timeline: {e}",
            utt.name
        ))
    })?;
    let mono = synth.audio.mono();
    let lead = (LEAD_S * f64::from(synth.audio.rate)).round() as usize;
    let mut samples = vec![0.0f32; lead];
    samples.extend_from_slice(&mono);
    samples.extend(std::iter::repeat_n(0.0, lead));
    Ok((Audio::new(synth.audio.rate, 1, samples)?, labels))
}
