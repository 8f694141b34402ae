//! Small numeric helpers for the procedural head.

use glam::Vec3;

/// Hermite smoothstep from 0 at `e0` to 1 at `e1` (either order).
pub fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Linear interpolation.
pub fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

/// A Gaussian bump of unit height, centred at `c` with width `w`.
pub fn gauss(x: f32, c: f32, w: f32) -> f32 {
    let d = (x - c) / w;
    (-d * d).exp()
}

/// Piecewise-linear, then smoothed, interpolation in a table of `(x, y)` with ascending `x`.
/// Between knots it uses a cubic Hermite curve with Catmull-Rom tangents, clamped at the ends.
pub fn curve(table: &[(f32, f32)], x: f32) -> f32 {
    let n = table.len();
    if x <= table[0].0 {
        return table[0].1;
    }
    if x >= table[n - 1].0 {
        return table[n - 1].1;
    }
    let i = table
        .windows(2)
        .position(|w| x >= w[0].0 && x <= w[1].0)
        .unwrap_or(n - 2);
    let (x0, y0) = table[i];
    let (x1, y1) = table[i + 1];
    let h = x1 - x0;
    let t = (x - x0) / h;
    let slope = |k: usize| -> f32 {
        if k == 0 || k == n - 1 {
            let (a, b) = if k == 0 { (0, 1) } else { (n - 2, n - 1) };
            (table[b].1 - table[a].1) / (table[b].0 - table[a].0)
        } else {
            (table[k + 1].1 - table[k - 1].1) / (table[k + 1].0 - table[k - 1].0)
        }
    };
    // Monotone-friendly: limit tangents to avoid overshoot (Fritsch–Carlson style).
    let d = (y1 - y0) / h;
    let mut m0 = slope(i);
    let mut m1 = slope(i + 1);
    if d == 0.0 {
        m0 = 0.0;
        m1 = 0.0;
    } else {
        if m0 / d > 3.0 {
            m0 = 3.0 * d;
        }
        if m1 / d > 3.0 {
            m1 = 3.0 * d;
        }
        if m0 * d < 0.0 {
            m0 = 0.0;
        }
        if m1 * d < 0.0 {
            m1 = 0.0;
        }
    }
    let t2 = t * t;
    let t3 = t2 * t;
    (2.0 * t3 - 3.0 * t2 + 1.0) * y0
        + (t3 - 2.0 * t2 + t) * h * m0
        + (-2.0 * t3 + 3.0 * t2) * y1
        + (t3 - t2) * h * m1
}

/// Appends the quads between consecutive closed rings of `n` vertices each, the first ring
/// starting at vertex `base`: `rings` rings make `rings − 1` bands. Quads run
/// `(r, k) (r, k+1) (r+1, k+1) (r+1, k)`, or the other way round with `reverse`.
pub fn ring_bands(tris: &mut Vec<[u32; 3]>, base: u32, n: usize, rings: usize, reverse: bool) {
    for r in 0..rings.saturating_sub(1) {
        for k in 0..n {
            let k1 = (k + 1) % n;
            let a = base + (r * n + k) as u32;
            let b = base + (r * n + k1) as u32;
            let c = base + ((r + 1) * n + k1) as u32;
            let d = base + ((r + 1) * n + k) as u32;
            if reverse {
                quad(tris, a, d, c, b, false);
            } else {
                quad(tris, a, b, c, d, false);
            }
        }
    }
}

/// Appends quad `a b c d` (counter-clockwise) as two triangles.
pub fn quad(tris: &mut Vec<[u32; 3]>, a: u32, b: u32, c: u32, d: u32, flip: bool) {
    if flip {
        tris.push([a, c, b]);
        tris.push([a, d, c]);
    } else {
        tris.push([a, b, c]);
        tris.push([a, c, d]);
    }
}

/// Appends a fan from `apex` to a closed ring of vertices.
pub fn fan(tris: &mut Vec<[u32; 3]>, apex: u32, ring: &[u32], flip: bool) {
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        if flip {
            tris.push([apex, b, a]);
        } else {
            tris.push([apex, a, b]);
        }
    }
}

/// Makes every triangle of a closed mesh face away from `inside` (a point inside it), by
/// flipping those whose normal points towards it. Only for star-shaped parts like teeth.
pub fn orient_outward(positions: &[Vec3], tris: &mut [[u32; 3]], inside: Vec3) {
    for t in tris.iter_mut() {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(c - a);
        let centre = (a + b + c) / 3.0;
        if n.dot(centre - inside) < 0.0 {
            t.swap(1, 2);
        }
    }
}
