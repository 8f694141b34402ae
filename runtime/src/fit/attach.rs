//! Where each point sits on the model (eq. 7): virtual markers at the reference frame, and their
//! refinement over the whole session (face markers near their attachment, coils along their
//! articulator's midsagittal strip).

use glam::DVec3;

use super::frames::Fitted;
use super::gauge::gauge_shift;
use super::reference::reference_row;
use super::session::{Prepared, Session};
use crate::error::{Error, Result};
use crate::model::{Model, VirtualMarker};

/// Where the EMA coils are attached on the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Attach {
    /// At their conventional landmarks (`tongue_blade`, `tongue_body`, `tongue_dorsum`,
    /// `lower_incisor_tip`…), which also set the reference pose: right only where the coils were
    /// glued exactly there (the non-realistic simulator).
    Landmarks,
    /// Estimated from the data: each coil on the nearest surface of its articulator at the
    /// reference frame, then refined over the session ([`refine_coils`]); the coils take no
    /// part in estimating the reference pose.
    Data,
}

/// Height of a face marker's centre above the skin, mm, where a marker sits on a landmark
/// (the simulator's markers; a typical 4 mm hemispherical marker on tape).
pub const MARKER_HEIGHT: f64 = 2.0;

/// The model landmark a point is attached at: a face marker named after a landmark, or an EMA
/// coil by its conventional site (`tongue_tip` is the front-most tongue coil, about 8 mm behind
/// the tip: landmark `tongue_blade`).
pub fn point_landmark(name: &str) -> &str {
    match name {
        "tongue_tip" => "tongue_blade",
        "lower_incisor" => "lower_incisor_tip",
        "upper_incisor" => "upper_incisor_tip",
        "upper_lip" => "upper_lip_outer_mid",
        "lower_lip" => "lower_lip_outer_mid",
        "inner_upper" => "upper_lip_inner_mid",
        "inner_lower" => "lower_lip_inner_mid",
        other => other,
    }
}

pub(super) fn point_mesh(model: &Model, name: &str) -> Option<usize> {
    let m = match name {
        "tongue_tip" | "tongue_body" | "tongue_dorsum" | "tongue_back" => "tongue",
        "lower_incisor" | "jaw_molar" => "lower_teeth",
        "upper_incisor" => "upper_teeth",
        _ => "skin",
    };
    model.mesh_index(m)
}

/// Triangle `t` rotated (same winding) to start with its vertex `v` (unchanged when `v` is not
/// one of its corners).
pub(super) fn starting_at(t: &[u32; 3], v: u32) -> [u32; 3] {
    match t.iter().position(|&x| x == v) {
        Some(1) => [t[1], t[2], t[0]],
        Some(2) => [t[2], t[0], t[1]],
        _ => *t,
    }
}

/// The lip region a marker named `upper_lip…` or `lower_lip…` stays on (at the bilabial
/// reference both lips touch), if `mesh` has it.
fn lip_region<'a>(model: &'a Model, name: &str, mesh: usize) -> Option<&'a crate::model::Region> {
    let lip = if name.starts_with("upper_lip") {
        "upper_lip"
    } else if name.starts_with("lower_lip") {
        "lower_lip"
    } else {
        return None;
    };
    model.region(lip).filter(|r| r.mesh == mesh)
}

/// A triangle of `mesh` at `v1`, rotated to start with it, on which eq. 7 is solvable for `p`.
fn marker_at_vertex(
    name: &str,
    model: &Model,
    pose: &crate::model::Pose,
    mesh: usize,
    v1: u32,
    p: DVec3,
) -> Option<VirtualMarker> {
    model.meshes[mesh]
        .triangles
        .iter()
        .filter(|t| t.contains(&v1))
        .find_map(|t| {
            VirtualMarker::fit(name, model, pose, mesh, starting_at(t, v1), p.as_vec3()).ok()
        })
}

/// Virtual markers (eq. 7) for the points of the reference utterance at the reference frame
/// (see [`reference_row`]). A point named after a landmark (or a coil at its site, see
/// [`point_landmark`]) is attached at that vertex; any other at the nearest surface triangle
/// (lip markers only on their own lip, since both lips touch at the bilabial reference), its
/// `v1` the triangle's vertex nearest the point.
pub fn virtual_markers(session: &Session, reference: &Prepared) -> Result<Vec<VirtualMarker>> {
    let model = &session.model;
    let yf: Vec<f32> = session.y_ref.iter().map(|&v| v as f32).collect();
    let mut pose = model.rest_pose();
    model.deform(&yf, &mut pose);
    let row = reference_row(session, reference);
    let mut out = Vec::new();
    for (k, name) in reference.names.iter().enumerate() {
        let p = row[k].ok_or_else(|| {
            Error::Invalid(format!("point `{name}` is missing at the reference frame"))
        })?;
        let mesh = point_mesh(model, name)
            .ok_or_else(|| Error::Model(format!("no mesh for point `{name}`")))?;
        let region = lip_region(model, name, mesh);
        // Coils attached from the data start on the nearest surface, but a lip coil is glued on
        // its lip's vermilion at the midline (every EMA protocol's placement), so it starts at
        // its landmark: eq. 7's coordinates take up where this speaker's lip sits.
        let landmark = model
            .landmark(point_landmark(name))
            .filter(|at| at.mesh == mesh)
            .filter(|_| {
                !(reference.planar[k] && session.attach == Attach::Data) || region.is_some()
            })
            .map(|at| at.vertex);
        let inside = |v: u32| region.is_none_or(|r| r.vertices.binary_search(&v).is_ok());
        let pos = &pose.positions[mesh];
        let v1 = landmark.unwrap_or_else(|| {
            if reference.planar[k] {
                // A coil: the nearest vertex (of its lip for a lip coil), across the midline
                // counted three times over.
                let mut best = (f64::INFINITY, 0u32);
                for (i, q) in pos.iter().enumerate() {
                    if !inside(i as u32) {
                        continue;
                    }
                    let mut d = q.as_dvec3() - p;
                    d.x *= 3.0;
                    if d.length_squared() < best.0 {
                        best = (d.length_squared(), i as u32);
                    }
                }
                return best.1;
            }
            // The nearest surface triangle, and its vertex nearest the point.
            let pf = p.as_vec3();
            let mut best = (f32::INFINITY, 0u32);
            for t in &model.meshes[mesh].triangles {
                if !t.iter().all(|&v| inside(v)) {
                    continue;
                }
                let [a, b, c] = t.map(|v| pos[v as usize]);
                let cp = crate::model::geometry::closest_point_on_triangle(pf, a, b, c);
                let d = (cp - pf).length_squared();
                if d < best.0 {
                    let v = *t
                        .iter()
                        .min_by(|&&x, &&y| {
                            (pos[x as usize] - cp)
                                .length_squared()
                                .total_cmp(&(pos[y as usize] - cp).length_squared())
                        })
                        .unwrap_or(&t[0]);
                    best = (d, v);
                }
            }
            best.1
        });
        out.push(
            marker_at_vertex(name, model, &pose, mesh, v1, p).ok_or_else(|| {
                Error::Invalid(format!("no virtual marker could be attached for `{name}`"))
            })?,
        );
    }
    Ok(out)
}

/// Radius around a marker's attachment in which [`refine_markers`] looks, mm.
pub const REFINE_RADIUS: f32 = 5.0;

/// Re-attaches every face marker (not the coils, which are midsagittal) where it best follows
/// the fitted motion: over the triangles within [`REFINE_RADIUS`] of its vertex `v1` (on its
/// own lip for a lip marker) and each choice of `v1` among their corners, the coordinates
/// `(s, t, u)` of eq. 7 that minimise `Σ |q_i − p_i|²` over the fitted frames (every second
/// speech frame, the model posed at the fit), and the attachment with the least residual. Eq. 7
/// fixes `(s, t, u)` at one frame; a marker on a real face need not sit where the model's surface
/// moves as it does, and the whole session says better where it does.
pub fn refine_markers(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
) -> Vec<VirtualMarker> {
    let model = &session.model;
    let yf: Vec<f32> = session.y_ref.iter().map(|&v| v as f32).collect();
    let mut rest = model.rest_pose();
    model.deform(&yf, &mut rest);
    // Candidates per marker: (vertices, rotation applied).
    let mut cands: Vec<Vec<[u32; 3]>> = Vec::with_capacity(markers.len());
    let planar = &prepared[session.reference.0].planar;
    for (k, m) in markers.iter().enumerate() {
        if planar.get(k).copied().unwrap_or(true) {
            cands.push(Vec::new());
            continue;
        }
        let region = lip_region(model, &m.name, m.mesh);
        let inside = |v: u32| region.is_none_or(|r| r.vertices.binary_search(&v).is_ok());
        let pos = &rest.positions[m.mesh];
        let c = pos[m.vertices[0] as usize];
        let mut list = Vec::new();
        for t in &model.meshes[m.mesh].triangles {
            if !t.iter().all(|&v| inside(v))
                || !t
                    .iter()
                    .all(|&v| (pos[v as usize] - c).length() <= REFINE_RADIUS)
            {
                continue;
            }
            list.extend(t.iter().map(|&v| starting_at(t, v)));
        }
        cands.push(list);
    }
    let acc = normal_equations(
        session,
        prepared,
        fitted,
        markers,
        &cands,
        glam::DMat3::IDENTITY,
    );
    markers
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let systems = cands[k]
                .iter()
                .zip(&acc[k])
                .map(|(v, &(ata, atd, dd, _))| (*v, ata, atd, dd));
            least_squares_attachment(m, systems, 1e-9, |_| true)
        })
        .collect()
}

/// Half-width of the midsagittal strip in which [`refine_coils`] looks for a coil's site, mm
/// (model scale 1).
pub const COIL_STRIP: f32 = 3.0;

/// Weight of a coil attachment's height `u` above its triangle in [`refine_coils`], per frame:
/// a coil glued to a deformable surface sits on it (a rigid body's coil, the jaw's, may sit
/// anywhere on it).
pub const COIL_HEIGHT_WEIGHT: f64 = 0.2;

/// Largest height of a coil on a deformable surface (the tongue) above or below it that
/// [`refine_coils`] accepts, mm (model scale 1): a coil and its glue are about 2 mm thick.
pub const COIL_MAX_HEIGHT: f64 = 2.0;

/// Radius around its lip's landmark (the vermilion's most forward point) in which a lip coil is
/// re-attached by [`refine_coils`], mm (model scale 1): a lip coil sits on the vermilion, and
/// higher up on the skin the lip's fields move it less (the fit then wants larger lip motions).
pub const LIP_COIL_RADIUS: f32 = 3.0;

/// Least upward component of the (unit) surface normal where a tongue coil may be attached by
/// [`refine_coils`]: EMA protocols glue the tongue coils on the tongue's upper surface at the
/// midline, the tip coil 5–10 mm behind the apex (MOCHA-TIMIT, mngu0, the X-ray microbeam's
/// T1; see the simulator's `TIP_COIL_REACH`), never under the apex or on the tongue's underside,
/// which face down. The apex's front and the root's back (facing forward or back) stay
/// candidates.
pub const TONGUE_COIL_MIN_UP: f32 = -0.2;

/// Re-attaches every EMA coil where the model's surface best follows it over the session: over
/// the triangles of its articulator's midsagittal strip ([`COIL_STRIP`]; the whole upper
/// surface of the tongue ([`TONGUE_COIL_MIN_UP`]) for a tongue coil, the lower teeth for the jaw coil, its own lip's vermilion
/// ([`LIP_COIL_RADIUS`]) for a lip coil), the
/// coordinates `(s, t, u)` of eq. 7 that minimise the midsagittal `Σ |q_i − p_i|²` over the
/// fitted frames (every second speech frame), with a coil on a deformable surface kept near it
/// and within its triangle, and the attachment with the least residual. Face markers are
/// unchanged.
pub fn refine_coils(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
) -> Vec<VirtualMarker> {
    let (cands, acc) = coil_systems(session, prepared, fitted, markers);
    markers
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let (systems, accept) = coil_least_squares(session, m, &cands[k], &acc[k], true);
            least_squares_attachment_scored(m, systems, 1e-12, accept).map_or_else(
                || {
                    // No candidate within COIL_MAX_HEIGHT (the model's surface is that far
                    // from this speaker's): the foot within its triangle, the least-squares
                    // height for it, kept near by its weight.
                    let (systems, _) = coil_least_squares(session, m, &cands[k], &acc[k], false);
                    clamped_attachment(m, systems).map_or_else(|| m.clone(), |b| b.1)
                },
                |b| b.1,
            )
        })
        .collect()
}

/// Normal equations of one candidate attachment: `Σ AᵀWA`, `Σ AᵀWd`, `Σ dᵀWd`, frames.
type CoilAcc = (glam::DMat3, DVec3, f64, usize);

/// Per coil: its candidate triangles (see [`refine_coils`]) and, per candidate, the normal
/// equations of eq. 7's `(s, t, u)` over every second fitted speech frame
/// ([`normal_equations`]). Face markers get no candidates.
fn coil_systems(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
) -> (Vec<Vec<[u32; 3]>>, Vec<Vec<CoilAcc>>) {
    let model = &session.model;
    let yf: Vec<f32> = session.y_ref.iter().map(|&v| v as f32).collect();
    let mut rest = model.rest_pose();
    model.deform(&yf, &mut rest);
    let planar = &prepared[session.reference.0].planar;
    let strip = COIL_STRIP * session.scale as f32;
    let mut cands: Vec<Vec<[u32; 3]>> = Vec::with_capacity(markers.len());
    for (k, m) in markers.iter().enumerate() {
        if !planar.get(k).copied().unwrap_or(false) {
            cands.push(Vec::new());
            continue;
        }
        let region = lip_region(model, &m.name, m.mesh);
        let pos = &rest.positions[m.mesh];
        let lip_site = region
            .and(model.landmark(point_landmark(&m.name)))
            .filter(|at| at.mesh == m.mesh)
            .map(|at| pos[at.vertex as usize]);
        let radius = LIP_COIL_RADIUS * session.scale as f32;
        let on_tongue = Some(m.mesh) == model.mesh_index("tongue");
        let nrm = &rest.normals[m.mesh];
        let inside = |v: u32| {
            region.is_none_or(|r| r.vertices.binary_search(&v).is_ok())
                && lip_site.is_none_or(|c| (pos[v as usize] - c).length() <= radius)
                && (!on_tongue || nrm[v as usize].normalize_or_zero().y > TONGUE_COIL_MIN_UP)
        };
        let mut list = Vec::new();
        for t in &model.meshes[m.mesh].triangles {
            if t.iter()
                .all(|&v| inside(v) && pos[v as usize].x.abs() <= strip)
            {
                list.extend(t.iter().map(|&v| starting_at(t, v)));
            }
        }
        if list.is_empty() {
            list.push(m.vertices);
        }
        cands.push(list);
    }
    // Midsagittal: the out-of-plane coordinate hardly counts.
    let w = glam::DMat3::from_diagonal(DVec3::new(0.05, 1.0, 1.0));
    let acc = normal_equations(session, prepared, fitted, markers, &cands, w);
    (cands, acc)
}

/// Per point and candidate triangle `v1 v2 v3`, the normal equations of eq. 7's `(s, t, u)`
/// (`A = [v2 − v1, v3 − v1, n1]`, `d = p − v1`) weighted by `w` over every second fitted speech
/// frame (the model posed at the fit): `Σ AᵀWA`, `Σ AᵀWd`, `Σ dᵀWd` and the frame count.
fn normal_equations(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
    cands: &[Vec<[u32; 3]>],
    w: glam::DMat3,
) -> Vec<Vec<CoilAcc>> {
    let model = &session.model;
    let mut acc: Vec<Vec<CoilAcc>> = cands
        .iter()
        .map(|c| vec![(glam::DMat3::ZERO, DVec3::ZERO, 0.0, 0); c.len()])
        .collect();
    let mut pose = model.rest_pose();
    let mut y = vec![0.0f32; model.parameters.len()];
    // The fitted motion in the session's gauge (see `gauge`).
    let shift = gauge_shift(session, prepared, fitted);
    for (p, f) in prepared.iter().zip(fitted) {
        for i in (0..p.points.len()).filter(|&i| p.speech[i]).step_by(2) {
            if i >= f.track.len() {
                break;
            }
            y.copy_from_slice(f.track.frame(i));
            for &(k, d) in &shift {
                y[k] -= d as f32;
            }
            model.deform(&y, &mut pose);
            for (k, m) in markers.iter().enumerate() {
                if cands[k].is_empty() {
                    continue;
                }
                let Some(target) = p.points[i].get(k).copied().flatten() else {
                    continue;
                };
                let pos = &pose.positions[m.mesh];
                let nrm = &pose.normals[m.mesh];
                for (ci, v) in cands[k].iter().enumerate() {
                    let v1 = pos[v[0] as usize].as_dvec3();
                    let a = glam::DMat3::from_cols(
                        pos[v[1] as usize].as_dvec3() - v1,
                        pos[v[2] as usize].as_dvec3() - v1,
                        nrm[v[0] as usize].as_dvec3().normalize_or_zero(),
                    );
                    let d = target - v1;
                    let e = &mut acc[k][ci];
                    e.0 += a.transpose() * w * a;
                    e.1 += a.transpose() * (w * d);
                    e.2 += d.dot(w * d);
                    e.3 += 1;
                }
            }
        }
    }
    acc
}

/// The least-squares systems of one coil's candidates (a coil on a deformable surface kept
/// near it by [`COIL_HEIGHT_WEIGHT`]) and which coordinates it accepts (on a deformable
/// surface: within its triangle, and with `bound_height` within [`COIL_MAX_HEIGHT`] of it; off
/// it, another candidate covers it).
#[allow(clippy::type_complexity)]
fn coil_least_squares<'a>(
    session: &Session,
    m: &VirtualMarker,
    cands: &'a [[u32; 3]],
    acc: &'a [CoilAcc],
    bound_height: bool,
) -> (
    impl Iterator<Item = ([u32; 3], glam::DMat3, DVec3, f64)> + 'a,
    impl Fn(DVec3) -> bool,
) {
    let model = &session.model;
    // The jaw coil is on a rigid body; a lip coil's offset from the model's vermilion is
    // where this speaker's lip sits, not a height to pull down.
    let rigid = Some(m.mesh) == model.mesh_index("lower_teeth")
        || lip_region(model, &m.name, m.mesh).is_some();
    let systems =
        cands
            .iter()
            .zip(acc)
            .filter(|(_, e)| e.3 > 0)
            .map(move |(v, &(mut ata, atd, dd, n))| {
                if !rigid {
                    ata.z_axis.z += COIL_HEIGHT_WEIGHT * n as f64;
                }
                // A little ridge keeps (s, t) defined where the frames do not.
                for c in 0..3 {
                    ata.col_mut(c)[c] += 1e-6 * n as f64;
                }
                (*v, ata, atd, dd)
            });
    let max_height = if bound_height {
        COIL_MAX_HEIGHT * session.scale
    } else {
        f64::INFINITY
    };
    let accept = move |c: DVec3| {
        rigid || !(c.x < -0.25 || c.y < -0.25 || c.x + c.y > 1.25 || c.z.abs() > max_height)
    };
    (systems, accept)
}

/// Spacing of the candidate sites [`coil_site_candidates`] offers along a tongue coil's
/// midsagittal strip, mm (model scale 1).
pub const COIL_SITE_SPACING: f32 = 2.5;

/// How far along the tongue from its current site [`coil_site_candidates`] looks, mm (model
/// scale 1): tongue coils are glued within about 15 mm of their conventional sites.
pub const COIL_SITE_REACH: f32 = 16.0;

/// For every tongue coil, re-attachments spread along its midsagittal strip: per cell of
/// [`COIL_SITE_SPACING`] within [`COIL_SITE_REACH`] of its current site, the candidate of
/// [`refine_coils`] there with the least residual over the fitted frames. The multi-start of
/// the coil search ([`search_coil_sites`](super::placement::search_coil_sites)) refits the
/// session with each. Other points: none.
pub fn coil_site_candidates(
    session: &Session,
    prepared: &[Prepared],
    fitted: &[Fitted],
    markers: &[VirtualMarker],
) -> Vec<Vec<VirtualMarker>> {
    let model = &session.model;
    let tongue = model.mesh_index("tongue");
    let yf: Vec<f32> = session.y_ref.iter().map(|&v| v as f32).collect();
    let mut rest = model.rest_pose();
    model.deform(&yf, &mut rest);
    let (cands, acc) = coil_systems(session, prepared, fitted, markers);
    let cell = COIL_SITE_SPACING * session.scale as f32;
    let reach = COIL_SITE_REACH * session.scale as f32;
    markers
        .iter()
        .enumerate()
        .map(|(k, m)| {
            if Some(m.mesh) != tongue || cands[k].is_empty() {
                return Vec::new();
            }
            let here = m.position(&rest);
            let pos = &rest.positions[m.mesh];
            // (cell, residual, marker)
            let mut best: Vec<((i32, i32), f64, VirtualMarker)> = Vec::new();
            for (ci, v) in cands[k].iter().enumerate() {
                let p = pos[v[0] as usize];
                if (p - here).length() > reach {
                    continue;
                }
                let key = ((p.y / cell).floor() as i32, (p.z / cell).floor() as i32);
                let one = [*v];
                let (systems, accept) =
                    coil_least_squares(session, m, &one, &acc[k][ci..=ci], true);
                let Some((r, vm)) = least_squares_attachment_scored(m, systems, 1e-12, accept)
                    .or_else(|| {
                        let (systems, _) =
                            coil_least_squares(session, m, &one, &acc[k][ci..=ci], false);
                        clamped_attachment(m, systems)
                    })
                else {
                    continue;
                };
                match best.iter_mut().find(|b| b.0 == key) {
                    Some(b) if r < b.1 => *b = (key, r, vm),
                    Some(_) => {}
                    None => best.push((key, r, vm)),
                }
            }
            best.into_iter().map(|b| b.2).collect()
        })
        .collect()
}

/// The candidate triangle whose least-squares eq. 7 coordinates `c = (AᵀA)⁻¹ Aᵀd` leave the
/// smallest residual `Σ |A c − d|² = cᵀ AᵀA c − 2 cᵀ Aᵀd + Σ |d|²`, as `m` re-attached; `m`
/// itself when no candidate qualifies (a system with |det| below `min_det`, or coordinates
/// `accept` refuses). Each candidate is `(v1 v2 v3, AᵀA, Aᵀd, Σ |d|²)`.
fn least_squares_attachment(
    m: &VirtualMarker,
    systems: impl Iterator<Item = ([u32; 3], glam::DMat3, DVec3, f64)>,
    min_det: f64,
    accept: impl Fn(DVec3) -> bool,
) -> VirtualMarker {
    least_squares_attachment_scored(m, systems, min_det, accept).map_or_else(|| m.clone(), |b| b.1)
}

/// The attachment of a coil farther from the model's surface than [`COIL_MAX_HEIGHT`] (the
/// speaker's tongue is not the model's there): per candidate, eq. 7's `(s, t)` of the
/// least-squares solution brought into its triangle (a coil sits over the surface, not beside
/// it) and the height `u` solved for them, and the candidate with the least residual; `None`
/// when there is none. The unconstrained `(s, t)` leave every small triangle so far off (a
/// vertex normal not normal to its triangle turns height into sideways motion), and the coil
/// kept its attachment: the placement search's score then jumped with the jaw pivot
/// (docs/recordings.md, realistic seed 3).
fn clamped_attachment(
    m: &VirtualMarker,
    systems: impl Iterator<Item = ([u32; 3], glam::DMat3, DVec3, f64)>,
) -> Option<(f64, VirtualMarker)> {
    let mut best: Option<(f64, VirtualMarker)> = None;
    for (v, ata, atd, dd) in systems {
        if ata.determinant().abs() < 1e-12 || ata.z_axis.z <= 0.0 {
            continue;
        }
        let c = ata.inverse() * atd;
        let (mut s, mut t) = (c.x.max(0.0), c.y.max(0.0));
        if s + t > 1.0 {
            (s, t) = (s / (s + t), t / (s + t));
        }
        // The height minimising the quadratic for that foot (AᵀA is symmetric).
        let u = (atd.z - ata.x_axis.z * s - ata.y_axis.z * t) / ata.z_axis.z;
        keep_least(&mut best, m, v, DVec3::new(s, t, u), ata, atd, dd);
    }
    best
}

/// `best` replaced by `m` attached at `v` with coordinates `c` when `c`'s residual
/// `cᵀ AᵀA c − 2 cᵀ Aᵀd + Σ |d|²` is smaller.
fn keep_least(
    best: &mut Option<(f64, VirtualMarker)>,
    m: &VirtualMarker,
    v: [u32; 3],
    c: DVec3,
    ata: glam::DMat3,
    atd: DVec3,
    dd: f64,
) {
    let r = c.dot(ata * c) - 2.0 * c.dot(atd) + dd;
    if best.as_ref().is_none_or(|b| r < b.0) {
        *best = Some((
            r,
            VirtualMarker {
                name: m.name.clone(),
                mesh: m.mesh,
                vertices: v,
                coords: [c.x as f32, c.y as f32, c.z as f32],
            },
        ));
    }
}

/// [`least_squares_attachment`] with its residual; `None` when no candidate qualifies.
fn least_squares_attachment_scored(
    m: &VirtualMarker,
    systems: impl Iterator<Item = ([u32; 3], glam::DMat3, DVec3, f64)>,
    min_det: f64,
    accept: impl Fn(DVec3) -> bool,
) -> Option<(f64, VirtualMarker)> {
    let mut best: Option<(f64, VirtualMarker)> = None;
    for (v, ata, atd, dd) in systems {
        if ata.determinant().abs() < min_det {
            continue;
        }
        let c = ata.inverse() * atd;
        if accept(c) {
            keep_least(&mut best, m, v, c, ata, atd, dd);
        }
    }
    best
}

#[cfg(test)]
pub(crate) mod tests {
    use glam::Vec3;

    use super::*;
    use crate::fit::optimiser::tests::linear_model;
    use crate::fit::preprocess::Similarity;
    use crate::fit::reference::ReferenceKind;
    use crate::fit::session::scale_model;
    use crate::track::Track;

    /// A session over `model` at the zero pose, as alignment leaves it.
    pub(crate) fn session(model: Model) -> Session {
        Session {
            y_ref: vec![0.0; model.parameters.len()],
            model,
            scale: 1.0,
            tongue_scale: 1.0,
            placement_search: None,
            jaw_pivot_move: (0.0, 0.0),
            motion_gains: (1.0, 1.0),
            reference: (0, 0.0),
            reference_span: (0.0, 0.1),
            reference_kind: ReferenceKind::Given,
            attach: Attach::Landmarks,
            mount: Vec::new(),
            to_model: Similarity::IDENTITY,
            ema_place: None,
            icp_rms: 0.0,
            marker_cutoff: 0.0,
            phonetic_mean: Vec::new(),
        }
    }

    #[test]
    fn refine_markers_finds_where_a_marker_moves_with_the_surface() {
        // Triangles of 3 mm (within REFINE_RADIUS) that only translate: a marker's motion is
        // the same wherever it sits on its triangle, so the fit is exact where it truly is.
        let s = session(scale_model(&linear_model(), 0.3));
        let model = &s.model;
        let rest = model.rest_pose();
        let truth =
            VirtualMarker::fit("a", model, &rest, 0, [0, 1, 2], Vec3::new(0.6, 0.9, 0.45)).unwrap();
        let wrong = VirtualMarker {
            coords: [0.0, 0.0, 0.0],
            ..truth.clone()
        };
        let names = model.parameters.iter().map(|p| p.name.clone()).collect();
        let mut track = Track::new(names, 60.0, 0.0).unwrap();
        let mut points = Vec::new();
        let mut pose = model.rest_pose();
        for i in 0..20 {
            let mut y = vec![0.0f32; model.parameters.len()];
            y[0] = (i as f32 * 0.3).sin();
            y[1] = (i as f32 * 0.17).cos() - 0.5;
            model.deform(&y, &mut pose);
            points.push(vec![Some(truth.position(&pose).as_dvec3())]);
            track.push_frame(&y).unwrap();
        }
        let fitted = crate::fit::frames::tests::fitted(track);
        let prepared = Prepared {
            names: vec!["a".into()],
            planar: vec![false],
            measured: vec![Vec::new(); 20],
            speech: vec![true; 20],
            bilabial: vec![false; 20],
            points,
        };
        let got = refine_markers(&s, &[prepared], &[fitted], std::slice::from_ref(&wrong));
        let at = |m: &VirtualMarker| m.position(&rest);
        assert!((at(&wrong) - at(&truth)).length() > 0.5, "the start is off");
        assert!(
            (at(&got[0]) - at(&truth)).length() < 1e-3,
            "{} vs {}",
            at(&got[0]),
            at(&truth)
        );
    }
}
