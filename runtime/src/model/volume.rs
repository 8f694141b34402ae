//! Enclosed volume of a triangulated surface (the paper's eq. 9).
//!
//! The printed formula is read as the sum of signed tetrahedra from the root vertex `v0`:
//! `V = 1/6 Σ ((v_i1 − v0) × (v_i2 − v0)) · (v_i3 − v0)`. For a closed, consistently
//! (counter-clockwise from outside) oriented surface this is its exact volume wherever `v0` is;
//! for an open surface it is the volume of the surface closed by a cone to `v0`.

use glam::{DVec3, Vec3};

/// Signed volume enclosed by `triangles` over `positions`, measured from `v0`, in the cube of
/// the positions' unit. Positive for outward-oriented closed surfaces. Accumulates in f64.
pub fn signed_volume(positions: &[Vec3], triangles: &[[u32; 3]], v0: Vec3) -> f64 {
    let o = v0.as_dvec3();
    let mut sum = 0.0;
    for t in triangles {
        let a = positions[t[0] as usize].as_dvec3() - o;
        let b = positions[t[1] as usize].as_dvec3() - o;
        let c = positions[t[2] as usize].as_dvec3() - o;
        sum += a.cross(b).dot(c);
    }
    sum / 6.0
}

/// Gradient of [`signed_volume`] with respect to each vertex position, added into `grad`
/// (`∂V/∂v = 1/6 Σ_{triangles at v} (cross product of the two other edges from v0)`).
/// The root `v0` is treated as fixed. `grad` must have the length of `positions`.
pub fn add_volume_gradient(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    v0: Vec3,
    grad: &mut [DVec3],
) {
    let o = v0.as_dvec3();
    for t in triangles {
        let [ia, ib, ic] = [t[0] as usize, t[1] as usize, t[2] as usize];
        let a = positions[ia].as_dvec3() - o;
        let b = positions[ib].as_dvec3() - o;
        let c = positions[ic].as_dvec3() - o;
        grad[ia] += b.cross(c) / 6.0;
        grad[ib] += c.cross(a) / 6.0;
        grad[ic] += a.cross(b) / 6.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(side: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let s = side;
        let p: Vec<Vec3> = (0..8)
            .map(|i| {
                Vec3::new(
                    (i & 1) as f32 * s,
                    ((i >> 1) & 1) as f32 * s,
                    ((i >> 2) & 1) as f32 * s,
                )
            })
            .collect();
        // Outward CCW faces.
        let quads = [
            [0, 2, 3, 1], // z = 0 (normal -z)
            [4, 5, 7, 6], // z = s
            [0, 1, 5, 4], // y = 0
            [2, 6, 7, 3], // y = s
            [0, 4, 6, 2], // x = 0
            [1, 3, 7, 5], // x = s
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        (p, t)
    }

    #[test]
    fn cube_volume_is_side_cubed_from_any_root() {
        let (p, t) = cube(3.0);
        for v0 in [
            Vec3::ZERO,
            Vec3::new(1.0, 2.0, 0.5),
            Vec3::new(-10.0, 4.0, 7.0),
            p[7],
        ] {
            let v = signed_volume(&p, &t, v0);
            assert!((v - 27.0).abs() < 1e-9, "volume {v} from {v0}");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let (mut p, t) = cube(2.0);
        p[5] += Vec3::new(0.3, -0.2, 0.1);
        let v0 = Vec3::new(0.5, 0.5, 0.5);
        let mut g = vec![DVec3::ZERO; p.len()];
        add_volume_gradient(&p, &t, v0, &mut g);
        let h = 1e-3;
        for vi in 0..p.len() {
            for axis in 0..3 {
                let mut q = p.clone();
                q[vi][axis] += h;
                let plus = signed_volume(&q, &t, v0);
                q[vi][axis] -= 2.0 * h;
                let minus = signed_volume(&q, &t, v0);
                let fd = (plus - minus) / (2.0 * h as f64);
                assert!(
                    (fd - g[vi][axis]).abs() < 1e-3,
                    "vertex {vi} axis {axis}: {fd} vs {}",
                    g[vi][axis]
                );
            }
        }
    }
}
