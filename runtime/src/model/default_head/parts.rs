//! Eyes and ears.

use glam::Vec3;

use super::face::{EYE_CENTRE, EYE_RADIUS};
use super::util::{fan, quad, ring_bands};
use crate::model::{Material, Mesh};

/// Both eyeballs in one mesh, iris and pupil by vertex colour, looking along +z.
pub fn eyes() -> Mesh {
    let lat = [
        0.0f32, 0.13, 0.26, 0.36, 0.44, 0.52, 0.75, 1.1, 1.6, 2.2, 2.8,
    ];
    let seg = 16usize;
    let mut pos = Vec::new();
    let mut col = Vec::new();
    let mut tris = Vec::new();
    for side in [1.0f32, -1.0] {
        let c = Vec3::new(EYE_CENTRE[0] * side, EYE_CENTRE[1], EYE_CENTRE[2]);
        let base = pos.len() as u32;
        pos.push(c + Vec3::Z * EYE_RADIUS);
        col.push([0.02, 0.02, 0.02]);
        for &phi in &lat[1..] {
            for k in 0..seg {
                let a = k as f32 / seg as f32 * std::f32::consts::TAU;
                let d = Vec3::new(phi.sin() * a.cos(), phi.sin() * a.sin(), phi.cos());
                // The cornea bulges a little over the iris.
                let r = if phi < 0.5 {
                    EYE_RADIUS + 0.6 * (1.0 - phi / 0.5)
                } else {
                    EYE_RADIUS
                };
                pos.push(c + d * r);
                col.push(if phi < 0.2 {
                    [0.02, 0.02, 0.02]
                } else if phi < 0.47 {
                    [0.16, 0.22, 0.30]
                } else {
                    [0.88, 0.86, 0.82]
                });
            }
        }
        let back = pos.len() as u32;
        pos.push(c - Vec3::Z * EYE_RADIUS);
        col.push([0.8, 0.78, 0.75]);
        let ring = |i: usize| -> Vec<u32> {
            (0..seg as u32)
                .map(|k| base + 1 + (i * seg) as u32 + k)
                .collect()
        };
        fan(&mut tris, base, &ring(0), false);
        ring_bands(&mut tris, base + 1, seg, lat.len() - 1, true);
        fan(&mut tris, back, &ring(lat.len() - 2), true);
    }
    orient(&pos, &mut tris, |p| {
        Vec3::new(EYE_CENTRE[0] * p.x.signum(), EYE_CENTRE[1], EYE_CENTRE[2])
    });
    let mut m = Mesh::new("eyes", Material::Eye, pos, tris);
    m.colors = col;
    m
}

/// Both ears: flattened shells with a hollow concha, attached to the sides of the head.
pub fn ears() -> Mesh {
    let mut pos = Vec::new();
    let mut col = Vec::new();
    let mut tris = Vec::new();
    let (nu, nv) = (14usize, 10usize);
    for side in [1.0f32, -1.0] {
        let centre = Vec3::new(71.0 * side, 47.0, -90.0);
        let base = pos.len() as u32;
        for i in 0..nu {
            let a = i as f32 / nu as f32 * std::f32::consts::TAU;
            for j in 0..nv {
                let b = j as f32 / nv as f32 * std::f32::consts::TAU;
                // Outline: taller than wide, wider at the top (helix), narrow lobe.
                let (sa, ca) = a.sin_cos();
                let h = 30.0 * sa;
                let w = if sa > 0.0 { 17.0 } else { 13.0 - 3.0 * (-sa) } * ca;
                let rim = b.cos(); // +1 at the outer rim, −1 at the inner rim
                let r = 0.7 + 0.3 * rim; // radial position from the ear's centre
                let lateral = b.sin(); // thickness direction
                let hollow = if lateral > 0.0 {
                    -5.0 * (1.0 - r).max(0.0) * 2.2
                } else {
                    0.0
                };
                let mut p = Vec3::new(side * (4.0 * lateral + hollow + 2.0 * r), h * r, w * r);
                // Lean the ear back.
                let tilt = 0.25f32;
                let (st, ct) = tilt.sin_cos();
                p = Vec3::new(p.x, p.y * ct + p.z * st, -p.y * st + p.z * ct);
                pos.push(centre + p);
                col.push([0.74, 0.46, 0.38]);
            }
        }
        for i in 0..nu {
            for j in 0..nv {
                let i1 = (i + 1) % nu;
                let j1 = (j + 1) % nv;
                let a = base + (i * nv + j) as u32;
                let b = base + (i1 * nv + j) as u32;
                let c = base + (i1 * nv + j1) as u32;
                let d = base + (i * nv + j1) as u32;
                // Mirroring flips the winding: keep both ears facing out.
                quad(&mut tris, a, b, c, d, side > 0.0);
            }
        }
    }
    let mut m = Mesh::new("ears", Material::Skin, pos, tris);
    m.colors = col;
    m
}

fn orient(pos: &[Vec3], tris: &mut [[u32; 3]], centre_of: impl Fn(Vec3) -> Vec3) {
    for t in tris.iter_mut() {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let n = (b - a).cross(c - a);
        let m = (a + b + c) / 3.0;
        if n.dot(m - centre_of(m)) < 0.0 {
            t.swap(1, 2);
        }
    }
}
