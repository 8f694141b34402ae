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

#[cfg(test)]
mod icosphere_tests {
    use super::*;

    /// The regular icosahedron with circumradius 1 and its subdivisions projected to the sphere.
    fn icosphere(level: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let t = (1.0 + 5.0f32.sqrt()) / 2.0;
        let mut p: Vec<Vec3> = [
            (-1.0, t, 0.0),
            (1.0, t, 0.0),
            (-1.0, -t, 0.0),
            (1.0, -t, 0.0),
            (0.0, -1.0, t),
            (0.0, 1.0, t),
            (0.0, -1.0, -t),
            (0.0, 1.0, -t),
            (t, 0.0, -1.0),
            (t, 0.0, 1.0),
            (-t, 0.0, -1.0),
            (-t, 0.0, 1.0),
        ]
        .iter()
        .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
        .collect();
        #[rustfmt::skip]
        let mut f: Vec<[u32; 3]> = vec![
            [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
            [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
            [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
        ];
        for _ in 0..level {
            let mut mid = std::collections::HashMap::new();
            let mut m = |a: u32, b: u32, p: &mut Vec<Vec3>| -> u32 {
                *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    p.push(((p[a as usize] + p[b as usize]) / 2.0).normalize());
                    (p.len() - 1) as u32
                })
            };
            let mut g = Vec::new();
            for [a, b, c] in f {
                let (ab, bc, ca) = (m(a, b, &mut p), m(b, c, &mut p), m(c, a, &mut p));
                g.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            f = g;
        }
        (p, f)
    }

    #[test]
    fn icosahedron_volume_is_exact() {
        let (p, f) = icosphere(0);
        let edge = (p[0] - p[11]).length() as f64;
        let exact = 5.0 / 12.0 * (3.0 + 5.0f64.sqrt()) * edge.powi(3);
        for v0 in [Vec3::ZERO, p[3], Vec3::new(5.0, -2.0, 1.0)] {
            let v = signed_volume(&p, &f, v0);
            assert!((v - exact).abs() < 1e-5, "{v} vs {exact}");
        }
    }

    #[test]
    fn icospheres_converge_to_the_sphere() {
        let sphere = 4.0 / 3.0 * std::f64::consts::PI;
        let mut last = 0.0;
        for level in 0..4 {
            let (p, f) = icosphere(level);
            let v = signed_volume(&p, &f, p[0]);
            assert!(v > last && v < sphere, "level {level}: {v}");
            last = v;
        }
        assert!(
            (sphere - last) / sphere < 0.01,
            "level 3: {last} vs {sphere}"
        );
    }
}
