//! The mouth of an imported head, found from its `jaw_open` displacement fields.

use std::collections::HashMap;

use glam::Vec3;

use crate::model::{Landmark, Material, Model, VertexRef};

/// Finds the mouth of an imported head from its `jaw_open` displacement fields and returns
/// the landmarks `upper_lip_inner_mid`, `lower_lip_inner_mid`, `upper_lip_outer_mid`,
/// `lower_lip_outer_mid` and `chin`, with a line for the report.
///
/// Among the vertices of skin and lip meshes near the midline (|x| within 2 % of the head's
/// width, at least 1 mm), the lower lip's candidates are those `jaw_open` moves by at least a
/// quarter of its largest displacement, the upper lip's those it moves by at most a twentieth;
/// the inner-lip pair is the closest (upper, lower) pair (distance plus half their distances from
/// the midline, so that a pair on the midline wins a tie), and each outer-lip midpoint the most
/// forward candidate within 15 mm of its inner one. The chin is the vertex `jaw_open` moves
/// most. The head is assumed symmetric about x = 0 (as glTF avatars are modelled).
pub fn find_mouth(model: &Model) -> (Vec<Landmark>, String) {
    let none = |why: &str| (Vec::new(), format!("mouth: {why}; lip measures are NaN"));
    let Some(jaw) = model.parameters.iter().position(|p| p.name == "jaw_open") else {
        return none("no jaw_open parameter");
    };
    let face = |mi: usize| matches!(model.meshes[mi].material, Material::Skin | Material::Lips);
    let mut moved: HashMap<(usize, u32), f32> = HashMap::new();
    for d in model
        .displacements
        .iter()
        .filter(|d| d.param == jaw && face(d.mesh))
    {
        for (v, delta) in d.vertices.iter().zip(&d.deltas) {
            *moved.entry((d.mesh, *v)).or_default() += delta.length();
        }
    }
    let Some((&chin, &dmax)) = moved
        .iter()
        .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(a.0)))
    else {
        return none("no jaw_open morph on the face");
    };
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for m in model.meshes.iter().filter(|m| face_mat(m.material)) {
        for p in &m.positions {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
    }
    let tol = (0.02 * (hi.x - lo.x)).max(1.0);
    let mut upper = Vec::new();
    let mut lower = Vec::new();
    for (mi, m) in model.meshes.iter().enumerate() {
        if !face(mi) {
            continue;
        }
        for (v, p) in m.positions.iter().enumerate() {
            if p.x.abs() > tol {
                continue;
            }
            let d = moved.get(&(mi, v as u32)).copied().unwrap_or(0.0);
            if d >= 0.25 * dmax {
                lower.push((mi, v as u32, *p));
            } else if d <= 0.05 * dmax {
                upper.push((mi, v as u32, *p));
            }
        }
    }
    // The closest pair (nearest the midline among equally close ones), the upper one not
    // below the lower one's level by more than 2 mm.
    let mut best: Option<(f32, usize, usize)> = None;
    for (i, u) in upper.iter().enumerate() {
        for (j, l) in lower.iter().enumerate() {
            if u.2.y < l.2.y - 2.0 {
                continue;
            }
            let cost = u.2.distance(l.2) + 0.5 * (u.2.x.abs() + l.2.x.abs());
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, i, j));
            }
        }
    }
    let Some((_, i, j)) = best else {
        return none("no midline vertices above and below the jaw's reach");
    };
    let (u, l) = (upper[i], lower[j]);
    let outer = |set: &[(usize, u32, Vec3)], inner: Vec3| {
        set.iter()
            .filter(|c| c.2.distance(inner) < 15.0)
            .max_by(|a, b| a.2.z.total_cmp(&b.2.z))
            .copied()
    };
    let at = |c: (usize, u32, Vec3)| VertexRef {
        mesh: c.0,
        vertex: c.1,
    };
    let mut marks = vec![
        ("upper_lip_inner_mid", at(u)),
        ("lower_lip_inner_mid", at(l)),
        (
            "chin",
            VertexRef {
                mesh: chin.0,
                vertex: chin.1,
            },
        ),
    ];
    if let Some(o) = outer(&upper, u.2) {
        marks.push(("upper_lip_outer_mid", at(o)));
    }
    if let Some(o) = outer(&lower, l.2) {
        marks.push(("lower_lip_outer_mid", at(o)));
    }
    let note = format!(
        "mouth from the jaw_open morph: inner lips at ({:.1}, {:.1}, {:.1}) and ({:.1}, {:.1}, {:.1}) mm, {:.2} mm apart at rest; jaw_open moves the face up to {dmax:.1} mm",
        u.2.x,
        u.2.y,
        u.2.z,
        l.2.x,
        l.2.y,
        l.2.z,
        u.2.distance(l.2)
    );
    (
        marks
            .into_iter()
            .map(|(name, at)| Landmark {
                name: name.to_string(),
                at,
            })
            .collect(),
        note,
    )
}

fn face_mat(m: Material) -> bool {
    matches!(m, Material::Skin | Material::Lips)
}
