//! Geometric queries on deformed meshes: closest points on triangles and signed distances.

use glam::Vec3;

/// The point of triangle `(a, b, c)` closest to `p` (Ericson, Real-Time Collision Detection
/// 5.1.5). Degenerate triangles work: a collinear one is treated as its three edges, a point as
/// the point.
pub fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = va + vb + vc;
    if denom.abs() < f32::MIN_POSITIVE {
        // Degenerate (collinear) triangle: the nearest point of its edges.
        let seg = |u: Vec3, v: Vec3| {
            let d = v - u;
            let l2 = d.length_squared();
            let s = if l2 > 0.0 {
                ((p - u).dot(d) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            u + d * s
        };
        let candidates = [seg(a, b), seg(b, c), seg(a, c)];
        return candidates
            .into_iter()
            .min_by(|x, y| p.distance_squared(*x).total_cmp(&p.distance_squared(*y)))
            .unwrap_or(a);
    }
    let v = vb / denom;
    let w = vc / denom;
    a + ab * v + ac * w
}

/// Distance from `p` to the nearest triangle of a mesh, signed by that triangle's face normal
/// (positive on the side the counter-clockwise normal points to). Considers only triangles with
/// at least one vertex for which `keep` is true; `None` if there are none.
pub fn signed_distance(
    p: Vec3,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    keep: impl Fn(u32) -> bool,
) -> Option<f32> {
    let mut best: Option<(f32, f32)> = None;
    for t in triangles {
        if !(keep(t[0]) || keep(t[1]) || keep(t[2])) {
            continue;
        }
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let q = closest_point_on_triangle(p, a, b, c);
        let d2 = (p - q).length_squared();
        if best.is_none_or(|(bd, _)| d2 < bd) {
            let n = (b - a).cross(c - a);
            let side = if n.dot(p - q) >= 0.0 { 1.0 } else { -1.0 };
            best = Some((d2, side));
        }
    }
    best.map(|(d2, s)| s * d2.sqrt())
}

/// Whether `p` lies inside the closed surface made of `triangles`: ray-parity tests along three
/// fixed skew directions, decided by majority, so that a ray grazing an edge cannot flip the
/// answer. The surface must be closed (every edge shared by two triangles) for the answer to
/// mean anything; several disjoint closed parts are fine.
pub fn inside_closed(p: Vec3, positions: &[Vec3], triangles: &[[u32; 3]]) -> bool {
    const DIRS: [Vec3; 3] = [
        Vec3::new(0.5773, 0.1543, 0.8018),
        Vec3::new(-0.2672, 0.8018, -0.5345),
        Vec3::new(0.6963, -0.6247, -0.3534),
    ];
    let a = ray_parity(p, DIRS[0].normalize(), positions, triangles);
    let b = ray_parity(p, DIRS[1].normalize(), positions, triangles);
    if a == b {
        a
    } else {
        ray_parity(p, DIRS[2].normalize(), positions, triangles)
    }
}

/// Whether the ray from `p` along `dir` crosses the triangles an odd number of times.
fn ray_parity(p: Vec3, dir: Vec3, positions: &[Vec3], triangles: &[[u32; 3]]) -> bool {
    let mut crossings = 0u32;
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        // Möller–Trumbore.
        let e1 = b - a;
        let e2 = c - a;
        let h = dir.cross(e2);
        let det = e1.dot(h);
        if det.abs() < 1e-12 {
            continue;
        }
        let inv = 1.0 / det;
        let s = p - a;
        let u = s.dot(h) * inv;
        if !(0.0..=1.0).contains(&u) {
            continue;
        }
        let q = s.cross(e1);
        let v = dir.dot(q) * inv;
        if v < 0.0 || u + v > 1.0 {
            continue;
        }
        if e2.dot(q) * inv > 0.0 {
            crossings += 1;
        }
    }
    crossings % 2 == 1
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let q = closest_point_on_triangle(Vec3::new(0.2, 0.2, 5.0), a, b, c);
        assert!((q - Vec3::new(0.2, 0.2, 0.0)).length() < 1e-6);
        assert_eq!(
            closest_point_on_triangle(Vec3::new(-1.0, -1.0, 0.0), a, b, c),
            a
        );
        assert_eq!(
            closest_point_on_triangle(Vec3::new(2.0, -0.5, 0.0), a, b, c),
            b
        );
        let e = closest_point_on_triangle(Vec3::new(0.5, -2.0, 1.0), a, b, c);
        assert!((e - Vec3::new(0.5, 0.0, 0.0)).length() < 1e-6);
        let h = closest_point_on_triangle(Vec3::new(1.0, 1.0, 0.0), a, b, c);
        assert!((h - Vec3::new(0.5, 0.5, 0.0)).length() < 1e-6);
    }

    #[test]
    fn inside_a_tetrahedron() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        let t = [[0u32, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        assert!(inside_closed(Vec3::splat(0.1), &p, &t));
        assert!(!inside_closed(Vec3::splat(0.5), &p, &t));
        assert!(!inside_closed(Vec3::new(-0.1, 0.1, 0.1), &p, &t));
    }

    #[test]
    fn signed_distance_sides() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let t = [[0u32, 1, 2]];
        assert!(
            (signed_distance(Vec3::new(0.1, 0.1, 2.0), &p, &t, |_| true).unwrap() - 2.0).abs()
                < 1e-6
        );
        assert!(
            (signed_distance(Vec3::new(0.1, 0.1, -3.0), &p, &t, |_| true).unwrap() + 3.0).abs()
                < 1e-6
        );
        assert!(signed_distance(Vec3::ZERO, &p, &t, |_| false).is_none());
    }
}
