//! Articulatory measures on a deformed model, in millimetres: what phoneticians read off a
//! frame, and what the control tests check.
//!
//! They read landmarks (`upper_lip_inner_mid`, `lower_lip_inner_mid`, `upper_lip_outer_mid`,
//! `lower_lip_outer_mid`, `mouth_corner_left`, `mouth_corner_right`, `upper_incisor_tip`,
//! `lower_incisor_tip`), regions (`tongue_tip_region`, `tongue_dorsum_region`, `palate`,
//! `lower_lip`) and the mesh `upper_teeth`. A measure whose parts a model lacks is NaN.

use glam::Vec3;

use crate::model::{Model, Pose, VertexRef};

/// Names of the measures, in the order of [`Measures::values`].
pub const MEASURE_NAMES: [&str; 7] = [
    "lip_aperture_mm",
    "lip_width_mm",
    "lip_protrusion_mm",
    "incisor_gap_mm",
    "tongue_tip_palate_mm",
    "tongue_dorsum_palate_mm",
    "lower_lip_teeth_mm",
];

/// One frame's measures, millimetres; NaN where the model lacks what a measure reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measures {
    /// Inner-lip opening at the midline: upper inner lip's y minus lower inner lip's y, floored
    /// at 0 (pressed lips read 0).
    pub lip_aperture_mm: f32,
    /// Distance between the mouth corners.
    pub lip_width_mm: f32,
    /// Mean forward (z) position of the lips' outer midpoints relative to the upper incisor tip.
    pub lip_protrusion_mm: f32,
    /// Distance between the upper and lower incisor tips.
    pub incisor_gap_mm: f32,
    /// Smallest distance from the tongue-tip region to the palate or the upper teeth.
    pub tongue_tip_palate_mm: f32,
    /// Smallest distance from the tongue-dorsum region to the palate or the upper teeth.
    pub tongue_dorsum_palate_mm: f32,
    /// Smallest distance from the lower lip (its region, else its inner midpoint) to the upper
    /// teeth (the /f v/ contact).
    pub lower_lip_teeth_mm: f32,
}

impl Measures {
    /// The values in the order of [`MEASURE_NAMES`].
    pub fn values(&self) -> [f32; 7] {
        [
            self.lip_aperture_mm,
            self.lip_width_mm,
            self.lip_protrusion_mm,
            self.incisor_gap_mm,
            self.tongue_tip_palate_mm,
            self.tongue_dorsum_palate_mm,
            self.lower_lip_teeth_mm,
        ]
    }
}

/// A set of triangles of one mesh (for point-to-surface distances).
#[derive(Debug, Clone)]
struct Surface {
    mesh: usize,
    triangles: Vec<[u32; 3]>,
}

/// The parts of a model the measures read, resolved once.
#[derive(Debug, Clone)]
pub struct MeasureSet {
    upper_inner: Option<VertexRef>,
    lower_inner: Option<VertexRef>,
    upper_outer: Option<VertexRef>,
    lower_outer: Option<VertexRef>,
    corner_l: Option<VertexRef>,
    corner_r: Option<VertexRef>,
    upper_incisor: Option<VertexRef>,
    lower_incisor: Option<VertexRef>,
    tip: Vec<VertexRef>,
    dorsum: Vec<VertexRef>,
    lower_lip: Vec<VertexRef>,
    palate: Vec<Surface>,
    teeth: Vec<Surface>,
}

fn region_refs(model: &Model, name: &str) -> Vec<VertexRef> {
    model.region(name).map_or(Vec::new(), |r| {
        r.vertices
            .iter()
            .map(|&vertex| VertexRef {
                mesh: r.mesh,
                vertex,
            })
            .collect()
    })
}

impl MeasureSet {
    /// Resolves the landmarks, regions and meshes of `model` (missing ones make NaN measures).
    pub fn new(model: &Model) -> MeasureSet {
        let mut palate = Vec::new();
        if let Some(r) = model.region("palate") {
            if let Some(mesh) = model.meshes.get(r.mesh) {
                let tris: Vec<[u32; 3]> = mesh
                    .triangles
                    .iter()
                    .filter(|t| t.iter().all(|v| r.vertices.binary_search(v).is_ok()))
                    .copied()
                    .collect();
                // A region without whole triangles still measures point to point.
                let tris = if tris.is_empty() {
                    r.vertices.iter().map(|&v| [v, v, v]).collect()
                } else {
                    tris
                };
                palate.push(Surface {
                    mesh: r.mesh,
                    triangles: tris,
                });
            }
        }
        let teeth = model
            .mesh_index("upper_teeth")
            .map(|i| Surface {
                mesh: i,
                triangles: model.meshes[i].triangles.clone(),
            })
            .into_iter()
            .collect();
        let lower_lip = {
            let r = region_refs(model, "lower_lip");
            if r.is_empty() {
                model.landmark("lower_lip_inner_mid").into_iter().collect()
            } else {
                r
            }
        };
        MeasureSet {
            upper_inner: model.landmark("upper_lip_inner_mid"),
            lower_inner: model.landmark("lower_lip_inner_mid"),
            upper_outer: model.landmark("upper_lip_outer_mid"),
            lower_outer: model.landmark("lower_lip_outer_mid"),
            corner_l: model.landmark("mouth_corner_left"),
            corner_r: model.landmark("mouth_corner_right"),
            upper_incisor: model.landmark("upper_incisor_tip"),
            lower_incisor: model.landmark("lower_incisor_tip"),
            tip: region_refs(model, "tongue_tip_region"),
            dorsum: region_refs(model, "tongue_dorsum_region"),
            lower_lip,
            palate,
            teeth,
        }
    }

    /// The measures of `pose` (a pose of the model this set was made for).
    pub fn measure(&self, pose: &Pose) -> Measures {
        let at = |r: Option<VertexRef>| -> Option<Vec3> {
            let r = r?;
            pose.positions.get(r.mesh)?.get(r.vertex as usize).copied()
        };
        let nan = f32::NAN;
        let lip_aperture_mm = match (at(self.upper_inner), at(self.lower_inner)) {
            (Some(u), Some(l)) => (u.y - l.y).max(0.0),
            _ => nan,
        };
        let lip_width_mm = match (at(self.corner_l), at(self.corner_r)) {
            (Some(a), Some(b)) => a.distance(b),
            _ => nan,
        };
        let lip_protrusion_mm = match (
            at(self.upper_outer),
            at(self.lower_outer),
            at(self.upper_incisor),
        ) {
            (Some(u), Some(l), Some(i)) => 0.5 * (u.z + l.z) - i.z,
            _ => nan,
        };
        let incisor_gap_mm = match (at(self.upper_incisor), at(self.lower_incisor)) {
            (Some(u), Some(l)) => u.distance(l),
            _ => nan,
        };
        let roof: Vec<&Surface> = self.palate.iter().chain(&self.teeth).collect();
        let teeth: Vec<&Surface> = self.teeth.iter().collect();
        Measures {
            lip_aperture_mm,
            lip_width_mm,
            lip_protrusion_mm,
            incisor_gap_mm,
            tongue_tip_palate_mm: min_distance(pose, &self.tip, &roof),
            tongue_dorsum_palate_mm: min_distance(pose, &self.dorsum, &roof),
            lower_lip_teeth_mm: min_distance(pose, &self.lower_lip, &teeth),
        }
    }
}

/// Smallest distance from the points `from` to the surfaces (NaN if either is empty).
fn min_distance(pose: &Pose, from: &[VertexRef], to: &[&Surface]) -> f32 {
    let mut best = f32::INFINITY;
    let points: Vec<Vec3> = from
        .iter()
        .filter_map(|r| pose.positions.get(r.mesh)?.get(r.vertex as usize).copied())
        .collect();
    if points.is_empty() {
        return f32::NAN;
    }
    let (lo, hi) = points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let mut any = false;
    for s in to {
        let Some(pos) = pose.positions.get(s.mesh) else {
            continue;
        };
        for t in &s.triangles {
            let (Some(&a), Some(&b), Some(&c)) = (
                pos.get(t[0] as usize),
                pos.get(t[1] as usize),
                pos.get(t[2] as usize),
            ) else {
                continue;
            };
            any = true;
            // Cull triangles whose bounding box is farther from the points' box than `best`.
            let tlo = a.min(b).min(c);
            let thi = a.max(b).max(c);
            let gap = (tlo - hi).max(lo - thi).max(Vec3::ZERO);
            if gap.length() >= best {
                continue;
            }
            for &p in &points {
                let d = point_triangle_distance(p, a, b, c);
                if d < best {
                    best = d;
                }
            }
        }
    }
    if any {
        best
    } else {
        f32::NAN
    }
}

/// Distance from `p` to triangle `abc` (degenerate triangles work: a point or a segment).
pub fn point_triangle_distance(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> f32 {
    p.distance(crate::model::geometry::closest_point_on_triangle(
        p, a, b, c,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Landmark, Material, Mesh, Region};

    #[test]
    fn point_triangle_closed_forms() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        assert!((point_triangle_distance(Vec3::new(0.2, 0.2, 3.0), a, b, c) - 3.0).abs() < 1e-6);
        assert!(
            (point_triangle_distance(Vec3::new(-1.0, -1.0, 0.0), a, b, c) - 2f32.sqrt()).abs()
                < 1e-6
        );
        assert!(
            (point_triangle_distance(Vec3::new(1.0, 1.0, 0.0), a, b, c) - 0.5f32.sqrt()).abs()
                < 1e-6
        );
        assert!((point_triangle_distance(Vec3::new(0.5, -2.0, 0.0), a, b, c) - 2.0).abs() < 1e-6);
        assert!((point_triangle_distance(Vec3::new(5.0, 0.0, 0.0), a, a, a) - 5.0).abs() < 1e-6);
    }

    #[test]
    fn synthetic_model_and_graceful_absence() {
        let mut m = Model::default_head();
        m.meshes.clear();
        m.landmarks.clear();
        m.regions.clear();
        m.displacements.clear();
        m.joints.clear();
        m.tongue = None;
        let pose = m.rest_pose();
        let all = MeasureSet::new(&m).measure(&pose);
        assert!(all.values().iter().all(|v| v.is_nan()));
        // Lips 6 mm apart, teeth as one triangle, a tongue point 2 mm under it.
        let pts = vec![
            Vec3::new(0.0, 3.0, 10.0),
            Vec3::new(0.0, -3.0, 10.0),
            Vec3::new(25.0, 0.0, 5.0),
            Vec3::new(-25.0, 0.0, 5.0),
            Vec3::new(0.0, 4.0, 12.0),
            Vec3::new(0.0, -4.0, 10.0),
        ];
        m.meshes
            .push(Mesh::new("skin", Material::Skin, pts, vec![]));
        m.meshes.push(Mesh::new(
            "upper_teeth",
            Material::Teeth,
            vec![
                Vec3::new(-5.0, 0.0, 0.0),
                Vec3::new(5.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -10.0),
            ],
            vec![[0, 1, 2]],
        ));
        m.meshes.push(Mesh::new(
            "tongue",
            Material::Tongue,
            vec![Vec3::new(0.0, -2.0, -3.0)],
            vec![],
        ));
        let lm = |name: &str, mesh: usize, vertex: u32| Landmark {
            name: name.into(),
            at: VertexRef { mesh, vertex },
        };
        m.landmarks = vec![
            lm("upper_lip_inner_mid", 0, 0),
            lm("lower_lip_inner_mid", 0, 1),
            lm("mouth_corner_left", 0, 2),
            lm("mouth_corner_right", 0, 3),
            lm("upper_lip_outer_mid", 0, 4),
            lm("lower_lip_outer_mid", 0, 5),
            lm("upper_incisor_tip", 1, 1),
        ];
        m.regions = vec![Region {
            name: "tongue_tip_region".into(),
            mesh: 2,
            vertices: vec![0],
        }];
        m.validate().unwrap();
        let pose = m.rest_pose();
        let r = MeasureSet::new(&m).measure(&pose);
        assert_eq!(r.lip_aperture_mm, 6.0);
        assert_eq!(r.lip_width_mm, 50.0);
        assert_eq!(r.lip_protrusion_mm, 11.0);
        assert!(r.incisor_gap_mm.is_nan());
        assert!((r.tongue_tip_palate_mm - 2.0).abs() < 1e-6);
        assert!(r.tongue_dorsum_palate_mm.is_nan());
        assert!((r.lower_lip_teeth_mm - 3.0f32.hypot(10.0)).abs() < 1e-4);
    }
}
