//! The speaker's differences from the model: the model with its tongue scaled, its jaw pivot
//! moved or a group's motion scaled, and the EMA placement rotated.

use glam::DVec3;

use crate::fit::preprocess::Midsagittal;
use crate::model::Model;

/// The model with its tongue scaled by `k` about its root vertex (a per-session tongue
/// length: the speaker's tongue is longer or shorter than the model's).
pub fn scale_tongue(model: &Model, k: f32) -> Model {
    let mut m = model.clone();
    let Some(t) = m.tongue else {
        return m;
    };
    let c = m.meshes[t.mesh].positions[t.root_vertex as usize];
    for p in &mut m.meshes[t.mesh].positions {
        *p = c + (*p - c) * k;
    }
    for f in m.displacements.iter_mut().filter(|f| f.mesh == t.mesh) {
        for d in &mut f.deltas {
            *d *= k;
        }
    }
    m
}

/// The point of the model's own tongue that [`scale_tongue`]`(model, k)` moves to `p`: `p`
/// scaled by `1/k` about the tongue's root vertex (unchanged by the scaling; `model` may be
/// either the scaled model or the original). Where on the tongue a point of a scaled tongue
/// sits, comparable between tongues of different lengths; `p` itself without a tongue.
pub fn unscale_tongue(model: &Model, k: f64, p: DVec3) -> DVec3 {
    match model.tongue {
        Some(t) if k > 0.0 => {
            let c = model.meshes[t.mesh].positions[t.root_vertex as usize].as_dvec3();
            c + (p - c) / k
        }
        _ => p,
    }
}

/// The model with the pivot of every rotation driven by `jaw_open` moved by `(0, dy, dz)` mm
/// (the speaker's condyle is not where the model's is).
pub fn move_jaw_pivot(model: &Model, dy: f32, dz: f32) -> Model {
    let mut m = model.clone();
    let Ok(k) = m.param_index("jaw_open") else {
        return m;
    };
    for j in &mut m.joints {
        for mo in &mut j.motions {
            if let crate::model::Motion::Rotation { param, pivot, .. } = mo {
                if *param == k {
                    pivot.y += dy;
                    pivot.z += dz;
                }
            }
        }
    }
    m
}

/// The model with the displacement fields of every parameter of `group` scaled by `k` (the
/// speaker's lips or tongue move further per unit than the model's).
pub fn scale_group(model: &Model, group: crate::model::ParamGroup, k: f32) -> Model {
    let mut m = model.clone();
    let params: Vec<usize> = (0..m.parameters.len())
        .filter(|&i| m.parameters[i].group == group)
        .collect();
    for f in m
        .displacements
        .iter_mut()
        .filter(|f| params.contains(&f.param))
    {
        for d in &mut f.deltas {
            *d *= k;
        }
    }
    m
}

/// `place` rotated by `angle` radians about the model point `c` (midsagittal `y`, `z`).
pub(super) fn rotate_place(place: Midsagittal, angle: f64, c: DVec3) -> Midsagittal {
    let (s, co) = angle.sin_cos();
    let (z, y) = (place.tz - c.z, place.ty - c.y);
    Midsagittal {
        angle: place.angle + angle,
        tz: co * z - s * y + c.z,
        ty: s * z + co * y + c.y,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::optimiser::tests::linear_model;
    use crate::model::ParamGroup;

    #[test]
    fn a_rotated_placement_rotates_every_placed_point_about_the_centre() {
        let place = Midsagittal {
            angle: 0.3,
            ty: -4.0,
            tz: 7.0,
        };
        let c = DVec3::new(0.0, 12.0, -30.0);
        let a = 10f64.to_radians();
        let r = rotate_place(place, a, c);
        for e in [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(15.0, -3.0, 0.0),
            DVec3::new(-40.0, 22.0, 0.0),
        ] {
            let q = place.apply(e);
            let (s, co) = a.sin_cos();
            let (z, y) = (q.z - c.z, q.y - c.y);
            let want = DVec3::new(0.0, s * z + co * y + c.y, co * z - s * y + c.z);
            assert!(
                (r.apply(e) - want).length() < 1e-9,
                "{} vs {want}",
                r.apply(e)
            );
        }
    }

    #[test]
    fn scale_group_scales_only_that_groups_fields() {
        let mut model = linear_model();
        model.parameters[1].group = ParamGroup::Lips;
        let group = model.parameters[0].group;
        let scaled = scale_group(&model, group, 2.5);
        for (a, b) in model.displacements.iter().zip(&scaled.displacements) {
            let k = if model.parameters[a.param].group == group {
                2.5
            } else {
                1.0
            };
            for (da, db) in a.deltas.iter().zip(&b.deltas) {
                assert!((*da * k - *db).length() < 1e-6);
            }
        }
        assert_ne!(
            model.parameters[1].group, group,
            "the test needs two groups"
        );
        assert_eq!(scale_group(&model, ParamGroup::Tongue, 3.0), model);
    }
}
