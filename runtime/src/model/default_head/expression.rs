//! The expression rig of the default head (see docs/expression.md): the head joint about the
//! neck pivot and its weights down the neck, the eye joints, the upper eyelids (thin skin
//! shells that rotate about the eye centres, hidden under the skin's lid fold when open) and the
//! displacement fields of the brows, smile, frown, cheeks and nose on the skin.

use glam::Vec3;

use super::face::{fissure, EYE_CENTRE, EYE_RADIUS, MOUTH_HALF_WIDTH};
use super::util::{gauss, smoothstep};
use crate::model::{Material, Mesh};

/// The neck pivot, about the atlanto-axial joint (C1/C2): on the midline, 18 mm below and
/// 12 mm behind the jaw's condyles (`JAW_PIVOT` = (0, 28, −78)), millimetres.
pub const NECK_PIVOT: Vec3 = Vec3::new(0.0, 10.0, -90.0);
/// Degrees per unit of head_yaw, head_pitch, head_roll.
pub const HEAD_DEGREES: [f32; 3] = [30.0, 20.0, 15.0];
/// Degrees per unit of eye_yaw, eye_pitch.
pub const EYE_DEGREES: [f32; 2] = [30.0, 25.0];
/// Half the distance between the eye centres, millimetres (the interpupillary distance is 64).
pub const HALF_IPD: f32 = EYE_CENTRE[0];
/// Each eye's inward turn at eye_vergence = 1 (a fixation distance of 100 mm): atan(32/100),
/// radians. The rig is linear in the value, exact at 0 and 1 (see docs/expression.md).
pub fn vergence_radians() -> f32 {
    (HALF_IPD / 100.0).atan()
}
/// How far the upper lid follows vertical gaze (lid rotation per eye rotation).
pub const LID_FOLLOWS_PITCH: f32 = 0.8;
/// Outer radius of the upper lid shell at the front of the eye, millimetres (the cornea's apex
/// is at 13.1).
pub const LID_RADIUS: f32 = 13.5;
/// Thickness of the lid shell, millimetres.
const LID_THICKNESS: f32 = 0.25;
/// The lid shell's rest edge sits this far (mm) above the fissure's upper edge, under the fold.
const LID_EDGE_ABOVE: f32 = 0.4;
/// How far beyond the closing rotation the shell extends (radians of arc above its edge).
const LID_SPAN: f32 = 1.7;

/// Head-joint weight of a rest position: 1 over the head, falling smoothly to 0 down the neck
/// (the shoulders do not move). Uses the height only, so a row of the neck turns as one ring.
pub fn head_weight(p: Vec3) -> f32 {
    smoothstep(-150.0, -30.0, p.y)
}

/// The lid shell's outer radius at distance `dx` (mm, from the eye centre, either side): near
/// the corners the skin lies closer to the eyeball, so the shell comes in.
fn lid_radius(dx: f32) -> f32 {
    LID_RADIUS - 0.75 * smoothstep(8.0, 12.5, dx.abs())
}

/// The fissure's upper edge height above the eye centre at `dx` (mm, positive towards the
/// outer corner), from [`fissure`]: the largest dy with fissure(dx, dy) ≤ 0.
fn upper_edge(dx: f32) -> f32 {
    if fissure(dx, 0.0) > 0.0 && fissure(dx, -0.5) > 0.0 {
        return -0.5 + 0.08 * dx;
    }
    bisect(-6.0, 8.0, |dy| fissure(dx, dy) <= 0.0).0
}

/// The fissure's lower edge at `dx`.
fn lower_edge(dx: f32) -> f32 {
    bisect(-8.0, upper_edge(dx), |dy| fissure(dx, dy) > 0.0).1
}

/// Forty bisection steps on `[lo, hi]` where `below(lo)` holds and `below(hi)` does not:
/// the final bracket `(lo, hi)`.
fn bisect(mut lo: f32, mut hi: f32, below: impl Fn(f32) -> bool) -> (f32, f32) {
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if below(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo, hi)
}

/// Angle of a point (dy, radius ρ of its circle about the eye's x axis) on that circle,
/// measured up from the front.
fn circle_angle(dy: f32, rho: f32) -> f32 {
    (dy / rho).clamp(-1.0, 1.0).asin()
}

/// The rotation (radians, about the eye's x axis, downwards) that closes the upper lid: its
/// edge passes the fissure's lower edge by a margin everywhere across the fissure.
pub fn lid_close_radians() -> f32 {
    let mut worst = 0.0f32;
    for k in 0..=48 {
        let dx = -12.0 + 24.0 * k as f32 / 48.0;
        let r = lid_radius(dx);
        let rho = (r * r - dx * dx).max(1.0).sqrt();
        let top = circle_angle(upper_edge(dx) + LID_EDGE_ABOVE, rho);
        let bottom = circle_angle(lower_edge(dx) - 0.8, rho);
        worst = worst.max(top - bottom);
    }
    worst + 0.05
}

/// The upper lid shells of both eyes in one mesh (skin material, a closed thin shell each), and
/// for each vertex which eye it belongs to (+1 left, −1 right).
pub fn eyelids() -> (Mesh, Vec<f32>) {
    let (na, ne) = (17usize, 11usize);
    let mut pos = Vec::new();
    let mut col = Vec::new();
    let mut side_of = Vec::new();
    let mut tris = Vec::new();
    let skin = [0.70, 0.46, 0.37];
    let lash = [0.16, 0.10, 0.08];
    for side in [1.0f32, -1.0] {
        let c = Vec3::new(EYE_CENTRE[0] * side, EYE_CENTRE[1], EYE_CENTRE[2]);
        let base = pos.len() as u32;
        // Grid: dx across the fissure (outer corner positive), angle from the edge up.
        for layer in 0..2 {
            for i in 0..na {
                // Denser towards the corners, where the shell's curvature across is largest.
                let u = -1.0 + 2.0 * i as f32 / (na - 1) as f32;
                let dx = 12.3 * (u * std::f32::consts::FRAC_PI_2).sin();
                let r = lid_radius(dx) - LID_THICKNESS * layer as f32;
                let rho = (r * r - dx * dx).max(1.0).sqrt();
                let a0 = circle_angle(upper_edge(dx) + LID_EDGE_ABOVE, rho);
                for j in 0..ne {
                    let t = j as f32 / (ne - 1) as f32;
                    // Denser at the edge.
                    let a = a0 + LID_SPAN * t * t.max(0.15);
                    let p = Vec3::new(dx * side, rho * a.sin(), rho * a.cos());
                    pos.push(c + p);
                    col.push(if j == 0 { lash } else { skin });
                    side_of.push(side);
                }
            }
        }
        let at = |layer: usize, i: usize, j: usize| base + ((layer * na + i) * ne + j) as u32;
        let mut side_tris: Vec<[u32; 3]> = Vec::new();
        // Outer layer (i, j) → (i + 1, j) → (i + 1, j + 1) → (i, j + 1), the inner layer the
        // other way round, and the four borders between them: one consistently wound closed
        // shell, turned outwards below by the sign of its volume.
        let mut quad = |a: u32, b: u32, c2: u32, d: u32| {
            side_tris.push([a, b, c2]);
            side_tris.push([a, c2, d]);
        };
        let (li, lj) = (na - 1, ne - 1);
        for i in 0..li {
            for j in 0..lj {
                quad(
                    at(0, i, j),
                    at(0, i + 1, j),
                    at(0, i + 1, j + 1),
                    at(0, i, j + 1),
                );
                quad(
                    at(1, i, j),
                    at(1, i, j + 1),
                    at(1, i + 1, j + 1),
                    at(1, i + 1, j),
                );
            }
            quad(at(0, i + 1, 0), at(0, i, 0), at(1, i, 0), at(1, i + 1, 0));
            quad(
                at(0, i, lj),
                at(0, i + 1, lj),
                at(1, i + 1, lj),
                at(1, i, lj),
            );
        }
        for j in 0..lj {
            quad(at(0, 0, j), at(0, 0, j + 1), at(1, 0, j + 1), at(1, 0, j));
            quad(
                at(0, li, j + 1),
                at(0, li, j),
                at(1, li, j),
                at(1, li, j + 1),
            );
        }
        let volume: f32 = side_tris
            .iter()
            .map(|t| {
                let [a, b, d] = t.map(|v| pos[v as usize] - c);
                a.cross(b).dot(d)
            })
            .sum();
        if volume < 0.0 {
            for t in &mut side_tris {
                t.swap(1, 2);
            }
        }
        tris.extend(side_tris);
    }
    let mut m = Mesh::new("eyelids", Material::Skin, pos, tris);
    m.colors = col;
    (m, side_of)
}

/// Which skin fields the expression channels get: (field name, parameter name).
pub const SKIN_FIELDS: [(&str, &str); 10] = [
    ("brow_inner_raise", "brow_inner_raise"),
    ("brow_outer_raise", "brow_outer_raise"),
    ("brow_lower", "brow_lower"),
    ("smile", "smile"),
    ("frown", "frown"),
    ("cheek_raise", "cheek_raise"),
    ("nose_wrinkle", "nose_wrinkle"),
    ("lower_lid_left", "eye_blink_left"),
    ("lower_lid_right", "eye_blink_right"),
    ("upper_lid_fold_follows_gaze", "eye_pitch"),
];

/// Displacement of a skin vertex at rest position `p` (rest normal `n`) for `param = 1`,
/// millimetres. The wanted motion is slid along the skin (its normal component removed) and a
/// bulge along the normal is added where the muscle bunches the skin. Independent of the lip a
/// vertex belongs to, so the two edges of the mouth slit move together: no expression field
/// opens or closes the lips.
pub fn skin_delta(field: &str, p: Vec3, n: Vec3) -> Vec3 {
    let ax = p.x.abs();
    let sx = p.x.signum();
    let front = smoothstep(-45.0, -15.0, p.z);
    let slide = |d: Vec3| d - n * n.dot(d);
    // The brows: above the fissure's fold only (the upper lid's edge is at y ≈ 74).
    let above_lid = smoothstep(75.0, 86.0, p.y);
    let forehead_fade = 1.0 - smoothstep(92.0, 135.0, p.y);
    match field {
        "brow_inner_raise" => {
            // AU 1: the inner third of the brow up, the forehead's middle with it.
            let w = gauss(ax, 17.0, 11.0) * above_lid * forehead_fade * front;
            slide(Vec3::new(0.0, 8.0, 0.0)) * w
        }
        "brow_outer_raise" => {
            // AU 2: the outer brow up.
            let w = gauss(ax, 40.0, 10.0) * above_lid * forehead_fade * front;
            slide(Vec3::new(0.0, 7.0, 0.0)) * w
        }
        "brow_lower" => {
            // AU 4: brows down and drawn together, the skin between them bunched forward.
            let w =
                gauss(ax, 22.0, 14.0) * above_lid * (1.0 - smoothstep(90.0, 115.0, p.y)) * front;
            let knit = gauss(ax, 12.0, 8.0)
                * smoothstep(74.0, 84.0, p.y)
                * (1.0 - smoothstep(88.0, 100.0, p.y))
                * front;
            slide(Vec3::new(-2.5 * sx, -5.0, 0.0)) * w + n * (1.2 * knit)
        }
        "smile" | "frown" => {
            // AU 12 / AU 15: the corners of the mouth and the skin around them, nothing at the
            // midline (the lips' middle stays where the articulation puts it).
            let mid_free = smoothstep(3.0, 16.0, ax);
            let corner =
                gauss(ax, MOUTH_HALF_WIDTH + 3.0, 12.0) * gauss(p.y, 0.0, 11.0) * mid_free * front;
            if field == "smile" {
                // Up, back and out at the corners; the cheeks up and bunched forward.
                let cheek = gauss(ax, 40.0, 12.0)
                    * gauss(p.y, 28.0, 13.0)
                    * (1.0 - smoothstep(52.0, 62.0, p.y))
                    * front;
                slide(Vec3::new(3.5 * sx, 7.0, -6.0)) * corner
                    + slide(Vec3::new(0.0, 3.0, 0.0)) * cheek
                    + n * (2.0 * cheek)
            } else {
                let chin = gauss(ax, 18.0, 10.0) * gauss(p.y, -18.0, 9.0) * front;
                slide(Vec3::new(1.0 * sx, -4.0, 0.0)) * corner
                    + n * (2.5 * corner)
                    + slide(Vec3::new(0.0, -1.5, 0.0)) * chin
            }
        }
        "cheek_raise" => {
            // AU 6: the cheeks up towards the eyes (the lower lids bunched by the lid field).
            let w = gauss(ax, 40.0, 13.0)
                * gauss(p.y, 42.0, 13.0)
                * (1.0 - smoothstep(55.0, 63.0, p.y))
                * front;
            slide(Vec3::new(0.0, 4.0, 0.0)) * w + n * (1.5 * w)
        }
        "nose_wrinkle" => {
            // AU 9: the skin of the nose's sides and bridge up and bunched; the alae lifted.
            let w =
                gauss(ax, 8.0, 8.0) * gauss(p.y, 42.0, 16.0) * smoothstep(14.0, 22.0, p.y) * front;
            let bridge = gauss(ax, 4.0, 8.0) * gauss(p.y, 58.0, 8.0) * front;
            slide(Vec3::new(0.0, 3.5, 0.0)) * w + n * (1.0 * bridge)
        }
        "lower_lid_left" | "lower_lid_right" => {
            // The lower lid rises a little as the upper one closes, along the eyeball.
            let want = if field == "lower_lid_left" { 1.0 } else { -1.0 };
            if sx != want {
                return Vec3::ZERO;
            }
            let (dx, dy) = (ax - EYE_CENTRE[0], p.y - EYE_CENTRE[1]);
            let under = smoothstep(1.0, -2.0, dy) * (1.0 - smoothstep(-5.0, -13.0, dy));
            let across = 1.0 - smoothstep(9.0, 15.0, dx.abs());
            let w = under * across * front;
            // Tangent of the eyeball's vertical circle through the vertex.
            let c = Vec3::new(EYE_CENTRE[0] * sx, EYE_CENTRE[1], EYE_CENTRE[2]);
            let r = p - c;
            let t = Vec3::new(0.0, r.z, -r.y).normalize_or_zero();
            let radius_ok = smoothstep(EYE_RADIUS - 2.0, EYE_RADIUS, r.length());
            t * (1.3 * w * radius_ok)
        }
        "upper_lid_fold_follows_gaze" => {
            // The skin's upper-lid fold rises a little when the eyes look up (and lowers when
            // they look down), along the eyeball; the lid shell under it moves further.
            let (dx, dy) = (ax - EYE_CENTRE[0], p.y - EYE_CENTRE[1]);
            let over = smoothstep(-1.0, 3.0, dy) * (1.0 - smoothstep(7.0, 12.0, dy));
            let across = 1.0 - smoothstep(9.0, 15.0, dx.abs());
            let c = Vec3::new(EYE_CENTRE[0] * sx, EYE_CENTRE[1], EYE_CENTRE[2]);
            let r = p - c;
            let t = Vec3::new(0.0, r.z, -r.y).normalize_or_zero();
            let radius_ok = smoothstep(EYE_RADIUS - 2.0, EYE_RADIUS, r.length());
            t * (1.5 * over * across * front * radius_ok)
        }
        _ => Vec3::ZERO,
    }
}
