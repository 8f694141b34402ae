//! Virtual markers (the paper's eq. 7).
//!
//! A virtual marker `q` is attached to three non-collinear vertices `v1, v2, v3` of a mesh and the
//! unit vertex normal `e1` at `v1`:
//! `q = v1 + s (v2 − v1) + t (v3 − v1) + u e1`. The coordinates `(s, t, u)` are solved so that
//! `q` equals a measured point `p` in a reference pose (a 3×3 linear system); afterwards the marker
//! follows the deformed surface, so that static shape differences between the model and a speaker
//! are not penalised.

use glam::{DMat3, DVec3, Vec3};
use serde::{Deserialize, Serialize};

use super::{Model, Pose};
use crate::error::{Error, Result};

/// A virtual marker: three vertices of one mesh and coordinates `(s, t, u)` of eq. 7.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VirtualMarker {
    /// Name (usually the measured marker's or coil's name).
    pub name: String,
    /// Mesh index.
    pub mesh: usize,
    /// The vertices `v1, v2, v3`.
    pub vertices: [u32; 3],
    /// The coordinates `(s, t, u)`; `u` is in the model's unit (millimetres).
    pub coords: [f32; 3],
}

impl VirtualMarker {
    /// Solves `(s, t, u)` so that the marker sits at `p` in `pose` (eq. 7 with `q = p`).
    /// Fails when the three vertices are (nearly) collinear or the normal lies in their plane.
    pub fn fit(
        name: &str,
        model: &Model,
        pose: &Pose,
        mesh: usize,
        vertices: [u32; 3],
        p: Vec3,
    ) -> Result<Self> {
        let pos = &pose.positions[mesh];
        let v = vertices.map(|i| pos[i as usize].as_dvec3());
        let e1 = pose.normals[mesh][vertices[0] as usize]
            .as_dvec3()
            .normalize_or_zero();
        let a = DMat3::from_cols(v[1] - v[0], v[2] - v[0], e1);
        let det = a.determinant();
        let scale = (v[1] - v[0]).length() * (v[2] - v[0]).length();
        if det.is_nan() || det.abs() <= 1e-9 * scale.max(1e-12) {
            return Err(Error::Invalid(format!(
                "virtual marker `{name}`: vertices {vertices:?} of mesh `{}` are collinear or their normal lies in their plane",
                model.meshes[mesh].name
            )));
        }
        let stu = a.inverse() * (p.as_dvec3() - v[0]);
        Ok(VirtualMarker {
            name: name.to_string(),
            mesh,
            vertices,
            coords: [stu.x as f32, stu.y as f32, stu.z as f32],
        })
    }

    /// The marker's position `q` in `pose` (eq. 7), millimetres.
    pub fn position(&self, pose: &Pose) -> Vec3 {
        let pos = &pose.positions[self.mesh];
        let [i1, i2, i3] = self.vertices.map(|i| i as usize);
        let e1 = pose.normals[self.mesh][i1].normalize_or_zero();
        let [s, t, u] = self.coords;
        pos[i1] + (pos[i2] - pos[i1]) * s + (pos[i3] - pos[i1]) * t + e1 * u
    }

    /// The marker's position computed in f64 from explicit vertex positions and normal.
    pub fn position_from(&self, v1: DVec3, v2: DVec3, v3: DVec3, e1: DVec3) -> DVec3 {
        let [s, t, u] = self.coords.map(f64::from);
        v1 + (v2 - v1) * s + (v3 - v1) * t + e1.normalize_or_zero() * u
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{standard_parameters, Joint, JointWeights, Material, Mesh, Motion};
    use glam::Vec3;

    /// A one-triangle model whose triangle a joint rotates and translates rigidly.
    fn rigid_triangle() -> Model {
        let mesh = Mesh::new(
            "plate",
            Material::Other,
            vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(0.0, 8.0, 0.0),
            ],
            vec![[0, 1, 2]],
        );
        Model {
            name: "plate".into(),
            parameters: standard_parameters(),
            meshes: vec![mesh],
            displacements: Vec::new(),
            joints: vec![Joint {
                name: "j".into(),
                parent: None,
                motions: vec![
                    Motion::Rotation {
                        param: 0,
                        pivot: Vec3::new(3.0, -20.0, 5.0),
                        axis: Vec3::new(1.0, 2.0, 2.0).normalize(),
                        radians_per_unit: 0.9,
                    },
                    Motion::Translation {
                        param: 1,
                        mm_per_unit: Vec3::new(4.0, -1.0, 7.0),
                    },
                ],
                weights: vec![JointWeights {
                    mesh: 0,
                    vertices: vec![0, 1, 2],
                    weights: vec![1.0; 3],
                }],
            }],
            landmarks: Vec::new(),
            regions: Vec::new(),
            markers: Vec::new(),
            tongue: None,
        }
    }

    #[test]
    fn a_marker_follows_a_rigidly_moved_triangle_exactly() {
        let m = rigid_triangle();
        m.validate().unwrap();
        let rest = m.rest_pose();
        for p in [
            Vec3::new(2.0, 3.0, 4.0),
            Vec3::new(-5.0, 12.0, -3.0),
            Vec3::new(1.0, 1.0, 0.0),
        ] {
            let mk = VirtualMarker::fit("q", &m, &rest, 0, [0, 1, 2], p).unwrap();
            assert!((mk.position(&rest) - p).length() < 1e-4);
            let mut pose = m.rest_pose();
            let mut params = m.neutral_values();
            params[0] = 0.8;
            params[1] = -0.6;
            m.deform(&params, &mut pose);
            let expected = m.joints[0].transform(&pose.params).transform_point3(p);
            assert!(
                (mk.position(&pose) - expected).length() < 1e-3,
                "{} vs {expected}",
                mk.position(&pose)
            );
        }
    }

    #[test]
    fn collinear_vertices_are_an_error() {
        let mut m = rigid_triangle();
        m.meshes[0].positions[2] = Vec3::new(20.0, 0.0, 0.0);
        let rest = m.rest_pose();
        assert!(VirtualMarker::fit("q", &m, &rest, 0, [0, 1, 2], Vec3::ONE).is_err());
    }
}
