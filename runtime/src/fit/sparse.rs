//! A sparse evaluator of a model: the positions and analytic Jacobians of only the vertices that
//! the virtual markers use, the markers themselves (eq. 7) and the tongue volume (eq. 9).
//!
//! A vertex is `v(y) = d + Σ_j w_j (M_j(y) d − d)` with `d = rest + Σ_f y_f δ_f` (see
//! [`crate::model::deform`]). Displacement fields are linear in their parameter; a joint's rigid
//! transform `M_j` is a product of elementary [`Motion`]s, differentiated by the product rule.
//! The normal `e1` at `v1` is the normalised area-weighted sum of the face normals of its 1-ring
//! (as [`crate::model::compute_normals`]) and is differentiated too.
//!
//! The volume: when every joint moves all tongue vertices with one weight (the default head),
//! the tongue is an affine image `L d + c` of its displaced rest shape, so
//! `V(y) = det L(y) · V_d(y)`, where `V_d` is a cubic polynomial in the parameters of the tongue's
//! displacement fields whose coefficients are summed once over the triangles. Otherwise every
//! tongue vertex is evaluated (exact, slower).

use glam::{DMat3, DVec3};

use crate::model::{Model, Motion, VirtualMarker};

/// A rigid transform `x ↦ a x + b` in f64.
#[derive(Debug, Clone, Copy)]
struct Rigid {
    a: DMat3,
    b: DVec3,
}

impl Rigid {
    const ID: Rigid = Rigid {
        a: DMat3::IDENTITY,
        b: DVec3::ZERO,
    };
    fn then(self, next: Rigid) -> Rigid {
        Rigid {
            a: next.a * self.a,
            b: next.a * self.b + next.b,
        }
    }
}

fn motion_rigid(m: &Motion, value: f64) -> (Rigid, Rigid) {
    // Returns the transform and its derivative with respect to the parameter value.
    match *m {
        Motion::Rotation {
            pivot,
            axis,
            radians_per_unit,
            ..
        } => {
            let axis = axis.as_dvec3();
            let p = pivot.as_dvec3();
            let rpu = f64::from(radians_per_unit);
            let r = DMat3::from_axis_angle(axis, rpu * value);
            let k = DMat3::from_cols(
                DVec3::new(0.0, axis.z, -axis.y),
                DVec3::new(-axis.z, 0.0, axis.x),
                DVec3::new(axis.y, -axis.x, 0.0),
            );
            let dr = k * r * rpu;
            (
                Rigid { a: r, b: p - r * p },
                Rigid {
                    a: dr,
                    b: -(dr * p),
                },
            )
        }
        Motion::Translation { mm_per_unit, .. } => (
            Rigid {
                a: DMat3::IDENTITY,
                b: mm_per_unit.as_dvec3() * value,
            },
            Rigid {
                a: DMat3::ZERO,
                b: mm_per_unit.as_dvec3(),
            },
        ),
    }
}

#[derive(Debug, Clone)]
struct JointDef {
    motions: Vec<Motion>,
    parent: Option<usize>,
    /// The parameters of this joint's motions and of its ancestors' (its global transform's).
    params: Vec<usize>,
}

#[derive(Debug, Clone)]
struct MarkerDef {
    v: [usize; 3],
    ring: Vec<[usize; 3]>,
    stu: [f64; 3],
}

#[derive(Debug, Clone)]
enum Volume {
    Poly {
        params: Vec<usize>,
        coef: Vec<f64>, // (n+1)^3, symmetric sums of det(a_i, b_j, c_k) / 6
        weights: Vec<(usize, f64)>,
    },
    Full {
        tris: Vec<[usize; 3]>,
        root: usize,
    },
}

/// The sparse evaluator. Built once per (scaled) model and marker set; evaluation allocates
/// nothing after the first call with a given [`SparseState`].
#[derive(Debug, Clone)]
pub struct SparseModel {
    np: usize,
    rest: Vec<DVec3>,
    field_start: Vec<usize>,
    field_param: Vec<usize>,
    field_delta: Vec<DVec3>,
    joint_start: Vec<usize>,
    joint_index: Vec<usize>,
    joint_weight: Vec<f64>,
    joints: Vec<JointDef>,
    markers: Vec<MarkerDef>,
    volume: Option<Volume>,
    /// The first this many vertices of the set (those of the markers) need Jacobian rows; the
    /// tongue-only vertices of the exact volume get its gradient by the adjoint form instead.
    jac_vertices: usize,
}

/// Work buffers and results of one evaluation.
#[derive(Debug, Clone, Default)]
pub struct SparseState {
    /// Marker positions, millimetres.
    pub q: Vec<DVec3>,
    /// Marker Jacobians, `dq[i * np + k] = ∂q_i/∂y_k`.
    pub dq: Vec<DVec3>,
    /// Tongue volume, mm³ (0 without a tongue).
    pub volume: f64,
    /// Its gradient, one entry per parameter.
    pub dvolume: Vec<f64>,
    pos: Vec<DVec3>,
    jac: Vec<DVec3>,
    jt: Vec<Rigid>,
    djt: Vec<Vec<(usize, Rigid)>>,
    grad: Vec<DVec3>,
    acc: Vec<(DMat3, DVec3)>,
    elems: Vec<(Rigid, Rigid)>,
    /// Per vertex: its displaced rest position and the linear part of its blended transform.
    disp: Vec<DVec3>,
    lin: Vec<DMat3>,
}

/// `a bᵀ`.
fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

struct VertexSet {
    keys: Vec<(usize, u32)>,
}

impl VertexSet {
    fn add(&mut self, mesh: usize, v: u32) -> usize {
        if let Some(i) = self.keys.iter().position(|&k| k == (mesh, v)) {
            return i;
        }
        self.keys.push((mesh, v));
        self.keys.len() - 1
    }
}

impl SparseModel {
    /// Builds the evaluator for `markers` on `model` (markers must be valid for the model).
    pub fn new(model: &Model, markers: &[VirtualMarker]) -> SparseModel {
        let mut set = VertexSet { keys: Vec::new() };
        let mut mdefs = Vec::new();
        for mk in markers {
            let v = mk.vertices.map(|i| set.add(mk.mesh, i));
            let tris = &model.meshes[mk.mesh].triangles;
            let ring: Vec<[usize; 3]> = tris
                .iter()
                .filter(|t| t.contains(&mk.vertices[0]))
                .map(|t| t.map(|i| set.add(mk.mesh, i)))
                .collect();
            mdefs.push(MarkerDef {
                v,
                ring,
                stu: mk.coords.map(f64::from),
            });
        }
        let np = model.parameters.len();
        let marker_vertices = set.keys.len();
        let joints: Vec<JointDef> = model
            .joints
            .iter()
            .map(|j| {
                let mut params: Vec<usize> = Vec::new();
                let mut at = Some(j);
                while let Some(jj) = at {
                    params.extend(jj.motions.iter().map(Motion::param));
                    at = jj.parent.map(|p| &model.joints[p]);
                }
                params.sort_unstable();
                params.dedup();
                JointDef {
                    motions: j.motions.clone(),
                    parent: j.parent,
                    params,
                }
            })
            .collect();
        // Volume.
        let volume = model.tongue.map(|t| {
            let mesh = &model.meshes[t.mesh];
            let nv = mesh.positions.len();
            let mut uniform: Vec<(usize, f64)> = Vec::new();
            let mut ok = true;
            for (ji, j) in model.joints.iter().enumerate() {
                for jw in j.weights.iter().filter(|w| w.mesh == t.mesh) {
                    let w0 = jw.weights.first().copied().unwrap_or(0.0);
                    if jw.vertices.len() != nv || jw.weights.iter().any(|&w| w != w0) {
                        ok = false;
                    }
                    uniform.push((ji, f64::from(w0)));
                }
            }
            if ok {
                let mut params: Vec<usize> = model
                    .displacements
                    .iter()
                    .filter(|f| f.mesh == t.mesh)
                    .map(|f| f.param)
                    .collect();
                params.sort_unstable();
                params.dedup();
                let n = params.len() + 1;
                // basis[v][0] = rest, basis[v][1 + i] = Σ deltas of fields driven by params[i].
                let mut basis = vec![DVec3::ZERO; nv * n];
                for (v, p) in mesh.positions.iter().enumerate() {
                    basis[v * n] = p.as_dvec3();
                }
                for f in model.displacements.iter().filter(|f| f.mesh == t.mesh) {
                    let i = 1 + params.iter().position(|&p| p == f.param).unwrap_or(0);
                    for (&v, &d) in f.vertices.iter().zip(&f.deltas) {
                        basis[v as usize * n + i] += d.as_dvec3();
                    }
                }
                let root = t.root_vertex as usize;
                let mut coef = vec![0.0; n * n * n];
                for tri in &mesh.triangles {
                    let rel = |v: u32, i: usize| basis[v as usize * n + i] - basis[root * n + i];
                    for i in 0..n {
                        let a = rel(tri[0], i);
                        for j in 0..n {
                            let ab = a.cross(rel(tri[1], j));
                            for k in 0..n {
                                coef[(i * n + j) * n + k] += ab.dot(rel(tri[2], k)) / 6.0;
                            }
                        }
                    }
                }
                Volume::Poly {
                    params,
                    coef,
                    weights: uniform,
                }
            } else {
                let tris = mesh
                    .triangles
                    .iter()
                    .map(|tr| tr.map(|i| set.add(t.mesh, i)))
                    .collect();
                let root = set.add(t.mesh, t.root_vertex);
                Volume::Full { tris, root }
            }
        });
        // Per-vertex deformers in CSR form.
        let mut rest = Vec::new();
        let (mut field_start, mut field_param, mut field_delta) = (vec![0], Vec::new(), Vec::new());
        let (mut joint_start, mut joint_index, mut joint_weight) =
            (vec![0], Vec::new(), Vec::new());
        for &(mesh, v) in &set.keys {
            rest.push(model.meshes[mesh].positions[v as usize].as_dvec3());
            for f in model.displacements.iter().filter(|f| f.mesh == mesh) {
                if let Ok(i) = f.vertices.binary_search(&v) {
                    field_param.push(f.param);
                    field_delta.push(f.deltas[i].as_dvec3());
                }
            }
            field_start.push(field_param.len());
            for (ji, j) in model.joints.iter().enumerate() {
                for jw in j.weights.iter().filter(|w| w.mesh == mesh) {
                    if let Ok(i) = jw.vertices.binary_search(&v) {
                        joint_index.push(ji);
                        joint_weight.push(f64::from(jw.weights[i]));
                    }
                }
            }
            joint_start.push(joint_index.len());
        }
        SparseModel {
            np,
            rest,
            field_start,
            field_param,
            field_delta,
            joint_start,
            joint_index,
            joint_weight,
            joints,
            markers: mdefs,
            volume,
            jac_vertices: marker_vertices,
        }
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.np
    }

    /// Number of markers.
    pub fn marker_count(&self) -> usize {
        self.markers.len()
    }

    /// Number of vertices evaluated per call (the sparse set).
    pub fn vertex_count(&self) -> usize {
        self.rest.len()
    }

    /// Whether the volume uses the cubic-polynomial form (else every tongue vertex).
    pub fn polynomial_volume(&self) -> bool {
        matches!(self.volume, Some(Volume::Poly { .. }))
    }

    /// Evaluates markers, volume and (when `jacobian`) their derivatives at `y` (one value per
    /// parameter, within the hard limits) into `st`.
    pub fn eval(&self, y: &[f64], jacobian: bool, st: &mut SparseState) {
        let np = self.np;
        let nv = self.rest.len();
        st.pos.resize(nv, DVec3::ZERO);
        st.jt.resize(self.joints.len(), Rigid::ID);
        st.djt.resize(self.joints.len(), Vec::new());
        if jacobian {
            st.jac.clear();
            st.jac.resize(self.jac_vertices * np, DVec3::ZERO);
            st.disp.resize(nv, DVec3::ZERO);
            st.lin.resize(nv, DMat3::IDENTITY);
        }
        self.eval_joints(y, jacobian, st);
        self.eval_vertices(y, jacobian, st);
        self.eval_markers(jacobian, st);
        // Volume (eq. 9).
        st.dvolume.clear();
        st.dvolume.resize(np, 0.0);
        st.volume = 0.0;
        match &self.volume {
            None => {}
            Some(Volume::Full { tris, root }) => self.full_volume(tris, *root, jacobian, st),
            Some(Volume::Poly {
                params,
                coef,
                weights,
            }) => self.poly_volume(params, coef, weights, y, jacobian, st),
        }
    }

    /// The joints' global transforms and (with `jacobian`) their derivatives by each
    /// parameter that moves them.
    fn eval_joints(&self, y: &[f64], jacobian: bool, st: &mut SparseState) {
        // Joint transforms and their derivatives (product rule over the motions).
        let mut elems = std::mem::take(&mut st.elems);
        for (ji, j) in self.joints.iter().enumerate() {
            elems.clear();
            elems.extend(j.motions.iter().map(|m| motion_rigid(m, y[m.param()])));
            let mut m = Rigid::ID;
            for e in &elems {
                m = m.then(e.0);
            }
            // Parents come first (validated): their global transforms are ready.
            let parent = j.parent.map(|p| st.jt[p]);
            st.jt[ji] = match parent {
                Some(pm) => m.then(pm),
                None => m,
            };
            let (before, from) = st.djt.split_at_mut(ji);
            let d = &mut from[0];
            d.clear();
            if jacobian {
                for &k in &j.params {
                    let mut acc = Rigid {
                        a: DMat3::ZERO,
                        b: DVec3::ZERO,
                    };
                    for (i, mo) in j.motions.iter().enumerate() {
                        if mo.param() != k {
                            continue;
                        }
                        let mut t = Rigid::ID;
                        for e in &elems[..i] {
                            t = t.then(e.0);
                        }
                        t = t.then(elems[i].1);
                        // A derivative composes with the later motions' linear parts only.
                        for e in &elems[i + 1..] {
                            t = Rigid {
                                a: e.0.a * t.a,
                                b: e.0.a * t.b,
                            };
                        }
                        acc.a += t.a;
                        acc.b += t.b;
                    }
                    // d(P ∘ M) = P_lin · dM + dP ∘ M.
                    if let (Some(pm), Some(pi)) = (parent, j.parent) {
                        acc = Rigid {
                            a: pm.a * acc.a,
                            b: pm.a * acc.b,
                        };
                        if let Some(&(_, dp)) = before[pi].iter().find(|&&(kk, _)| kk == k) {
                            acc.a += dp.a * m.a;
                            acc.b += dp.a * m.b + dp.b;
                        }
                    }
                    d.push((k, acc));
                }
            }
        }
        st.elems = elems;
    }

    /// Every vertex's position (displacement fields, then the joints' blend) and, for the
    /// first `jac_vertices`, its Jacobian row; the displacement and blended linear part kept
    /// for the volume's gradient.
    fn eval_vertices(&self, y: &[f64], jacobian: bool, st: &mut SparseState) {
        let np = self.np;
        let nv = self.rest.len();
        for vi in 0..nv {
            let fr = self.field_start[vi]..self.field_start[vi + 1];
            let mut d = self.rest[vi];
            for f in fr.clone() {
                d += self.field_delta[f] * y[self.field_param[f]];
            }
            let jr = self.joint_start[vi]..self.joint_start[vi + 1];
            let mut lin = DMat3::IDENTITY;
            let mut p = d;
            for j in jr.clone() {
                let (ji, w) = (self.joint_index[j], self.joint_weight[j]);
                let m = st.jt[ji];
                p += (m.a * d + m.b - d) * w;
                lin += (m.a - DMat3::IDENTITY) * w;
            }
            st.pos[vi] = p;
            if jacobian {
                st.disp[vi] = d;
                st.lin[vi] = lin;
            }
            if jacobian && vi < self.jac_vertices {
                let row = &mut st.jac[vi * np..(vi + 1) * np];
                for f in fr {
                    row[self.field_param[f]] += lin * self.field_delta[f];
                }
                for j in jr {
                    let (ji, w) = (self.joint_index[j], self.joint_weight[j]);
                    for &(k, dm) in &st.djt[ji] {
                        row[k] += (dm.a * d + dm.b) * w;
                    }
                }
            }
        }
    }

    /// The virtual markers (eq. 7) and their Jacobians.
    fn eval_markers(&self, jacobian: bool, st: &mut SparseState) {
        let np = self.np;
        // Markers (eq. 7).
        let nm = self.markers.len();
        st.q.resize(nm, DVec3::ZERO);
        if jacobian {
            st.dq.clear();
            st.dq.resize(nm * np, DVec3::ZERO);
        }
        for (mi, mk) in self.markers.iter().enumerate() {
            let [a, b, c] = mk.v;
            let [s, t, u] = mk.stu;
            let mut n = DVec3::ZERO;
            for r in &mk.ring {
                let (pa, pb, pc) = (st.pos[r[0]], st.pos[r[1]], st.pos[r[2]]);
                n += (pb - pa).cross(pc - pa);
            }
            let len = n.length().max(1e-12);
            let e = n / len;
            let (v1, v2, v3) = (st.pos[a], st.pos[b], st.pos[c]);
            st.q[mi] = v1 + (v2 - v1) * s + (v3 - v1) * t + e * u;
            if jacobian {
                for k in 0..np {
                    let jv = |i: usize| st.jac[i * np + k];
                    let mut dn = DVec3::ZERO;
                    if u != 0.0 {
                        for r in &mk.ring {
                            let (pa, pb, pc) = (st.pos[r[0]], st.pos[r[1]], st.pos[r[2]]);
                            let (da, db, dc) = (jv(r[0]), jv(r[1]), jv(r[2]));
                            dn += (db - da).cross(pc - pa) + (pb - pa).cross(dc - da);
                        }
                    }
                    let de = (dn - e * e.dot(dn)) / len;
                    let (d1, d2, d3) = (jv(a), jv(b), jv(c));
                    st.dq[mi * np + k] = d1 + (d2 - d1) * s + (d3 - d1) * t + de * u;
                }
            }
        }
    }

    /// The volume of a closed surface about its root vertex and (adjoint form) its gradient.
    fn full_volume(&self, tris: &[[usize; 3]], root: usize, jacobian: bool, st: &mut SparseState) {
        let nv = self.rest.len();
        // V = 1/6 Σ (a − o) × (b − o) · (c − o); its gradient by the adjoint form:
        // g_v = ∂V/∂v per vertex, then ∂V/∂y = Σ_v g_v · ∂v/∂y without per-vertex
        // Jacobians (fields: (L_vᵀ g_v) · δ; joints: tr(dAᵀ Σ w g dᵀ) + db · Σ w g).
        let o = st.pos[root];
        if jacobian {
            st.grad.clear();
            st.grad.resize(nv, DVec3::ZERO);
        }
        for tr in tris {
            let (pa, pb, pc) = (st.pos[tr[0]] - o, st.pos[tr[1]] - o, st.pos[tr[2]] - o);
            st.volume += pa.cross(pb).dot(pc) / 6.0;
            if jacobian {
                let g = [pb.cross(pc), pc.cross(pa), pa.cross(pb)];
                st.grad[tr[0]] += g[0] / 6.0;
                st.grad[tr[1]] += g[1] / 6.0;
                st.grad[tr[2]] += g[2] / 6.0;
                st.grad[root] -= (g[0] + g[1] + g[2]) / 6.0;
            }
        }
        if jacobian {
            let nj = self.joints.len();
            st.acc.clear();
            st.acc.resize(nj, (DMat3::ZERO, DVec3::ZERO));
            for vi in 0..nv {
                let g = st.grad[vi];
                if g == DVec3::ZERO {
                    continue;
                }
                let fr = self.field_start[vi]..self.field_start[vi + 1];
                let jr = self.joint_start[vi]..self.joint_start[vi + 1];
                let d = st.disp[vi];
                for j in jr {
                    let (ji, w) = (self.joint_index[j], self.joint_weight[j]);
                    let (m, v) = &mut st.acc[ji];
                    *m += outer(g * w, d);
                    *v += g * w;
                }
                let lg = st.lin[vi].transpose() * g;
                for f in fr {
                    st.dvolume[self.field_param[f]] += lg.dot(self.field_delta[f]);
                }
            }
            for ji in 0..nj {
                let (m, v) = st.acc[ji];
                for &(k, dm) in &st.djt[ji] {
                    let a = dm.a.to_cols_array();
                    let b = m.to_cols_array();
                    let tr: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
                    st.dvolume[k] += tr + dm.b.dot(v);
                }
            }
        }
    }

    /// The polynomial volume model: a cubic in the parameters times the joints' linear
    /// determinant, and its gradient.
    fn poly_volume(
        &self,
        params: &[usize],
        coef: &[f64],
        weights: &[(usize, f64)],
        y: &[f64],
        jacobian: bool,
        st: &mut SparseState,
    ) {
        let n = params.len() + 1;
        let mut yt = [0.0f64; 16];
        yt[0] = 1.0;
        for (i, &p) in params.iter().enumerate() {
            yt[i + 1] = y[p];
        }
        let mut vd = 0.0;
        let mut gd = [0.0f64; 16];
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let c = coef[(i * n + j) * n + k];
                    vd += c * yt[i] * yt[j] * yt[k];
                    gd[i] += c * yt[j] * yt[k];
                    gd[j] += c * yt[i] * yt[k];
                    gd[k] += c * yt[i] * yt[j];
                }
            }
        }
        let mut l = DMat3::IDENTITY;
        for &(ji, w) in weights {
            l += (st.jt[ji].a - DMat3::IDENTITY) * w;
        }
        let det = l.determinant();
        st.volume = det * vd;
        if jacobian {
            for (i, &p) in params.iter().enumerate() {
                st.dvolume[p] += det * gd[i + 1];
            }
            let linv = l.inverse();
            for &(ji, w) in weights {
                for &(k, dm) in &st.djt[ji] {
                    let dl = dm.a * w;
                    let tr = (linv * dl).to_cols_array();
                    st.dvolume[k] += vd * det * (tr[0] + tr[4] + tr[8]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::VirtualMarker;

    #[test]
    fn matches_full_deformation_and_finite_differences() {
        let model = Model::default_head();
        if model.meshes.is_empty() {
            return;
        }
        let mut pose = model.rest_pose();
        let skin = model.mesh_index("skin").unwrap();
        let tongue = model.tongue.unwrap().mesh;
        let mut markers = Vec::new();
        for (mesh, tri) in [
            (skin, 100usize),
            (skin, 5000),
            (tongue, 300),
            (tongue, 1500),
        ] {
            let t = model.meshes[mesh].triangles[tri];
            let p = model.position(&pose, crate::model::VertexRef { mesh, vertex: t[0] })
                + glam::Vec3::new(0.3, 0.5, 1.0);
            markers.push(VirtualMarker::fit("m", &model, &pose, mesh, t, p).unwrap());
        }
        let sm = SparseModel::new(&model, &markers);
        let mut y: Vec<f64> = vec![0.4, 0.2, -0.3, 0.5, 0.2, 0.3, 0.1, 0.2, 0.5, -0.4, 0.3, 0.2];
        // The expression channels too (eyelids, gaze, head, brows, smile): small values.
        // Inside the hard limits, as the fit keeps them (one-sided channels stay ≥ 0).
        y.extend((12..model.parameters.len()).map(|k| {
            let p = &model.parameters[k];
            (0.05 * ((k % 5) as f64 - 2.0) + 0.12)
                .clamp(f64::from(p.hard_min), f64::from(p.hard_max))
        }));
        let yf: Vec<f32> = y.iter().map(|&v| v as f32).collect();
        model.deform(&yf, &mut pose);
        let mut st = SparseState::default();
        sm.eval(&y, true, &mut st);
        for (i, mk) in markers.iter().enumerate() {
            let full = mk.position(&pose).as_dvec3();
            assert!((full - st.q[i]).length() < 1e-3, "{full} vs {}", st.q[i]);
        }
        let v = model.tongue_volume(&pose).unwrap();
        assert!(
            (v - st.volume).abs() < 1e-3 * v.abs(),
            "{v} vs {}",
            st.volume
        );
        let h = 1e-5;
        let mut sp = SparseState::default();
        let mut sm2 = SparseState::default();
        for k in 0..y.len() {
            let mut yp = y.clone();
            yp[k] += h;
            sm.eval(&yp, false, &mut sp);
            let mut ym = y.clone();
            ym[k] -= h;
            sm.eval(&ym, false, &mut sm2);
            for i in 0..markers.len() {
                let fd = (sp.q[i] - sm2.q[i]) / (2.0 * h);
                let an = st.dq[i * y.len() + k];
                assert!(
                    (fd - an).length() < 1e-4,
                    "marker {i} param {k}: {fd} vs {an}"
                );
            }
            let fdv = (sp.volume - sm2.volume) / (2.0 * h);
            assert!(
                (fdv - st.dvolume[k]).abs() < 1e-3 * (1.0 + fdv.abs()),
                "volume param {k}: {fdv} vs {}",
                st.dvolume[k]
            );
        }
    }
}
