//! The lips' deformers: jaw weights of the lower face and the lip displacement fields, as
//! functions of a vertex's rest position and which lip it belongs to.

use glam::Vec3;

use super::face::MOUTH_HALF_WIDTH;
use super::util::smoothstep;

/// Displacement fields made for each lip parameter: (field name, parameter name).
pub const LIP_PARAMETERS: [(&str, &str); 5] = [
    ("lip_rounding", "lip_rounding"),
    ("upper_lip_raise", "upper_lip_raise"),
    ("lower_lip_depress", "lower_lip_depress"),
    ("upper_lip_retract", "upper_lip_retract"),
    ("lower_lip_retract", "lower_lip_retract"),
];

/// How far `lower_lip_retract` raises the lower lip's inner edge, millimetres (head frame, before
/// the jaw): 2.5 mm over the upper incisors' edge with the jaw closed (1.3 mm, a rise of −0.2, until
/// issue 12's labiodental reach). The jaw lowers the lip about 2.1 mm per 0.1 of `jaw_open`, so the
/// lip still lies within 1 mm of the teeth with the jaw at 0.15 (about 5 mm incisor gap, the
/// labiodental constraint's bound in `coart::default`). With the jaw closed the edge lies against
/// the incisors' labial face; a higher one would pass into the teeth
/// (`deformation::lips_do_not_pass_through_the_teeth`). A field linear in one parameter cannot
/// raise the lip more as the jaw opens, so this is the reach.
pub const LL_EDGE_RISE: f32 = 1.0;

/// Jaw weight of a skin vertex of the lower face (below the mouth slit).
pub fn skin_jaw_weight(p: Vec3) -> f32 {
    let ax = p.x.abs();
    let d = (-p.y).max(0.0);
    let c = (ax / MOUTH_HALF_WIDTH).min(1.0);
    // The lower lip: full weight at the midline, half at the corners.
    let lip = if ax < MOUTH_HALF_WIDTH {
        0.5 + 0.5 * smoothstep(0.0, 0.45, (1.0 - c * c).sqrt())
    } else {
        0.0
    };
    let below = smoothstep(0.0, 12.0, d + (MOUTH_HALF_WIDTH - ax).max(0.0) * 0.4);
    let lateral = 1.0 - smoothstep(28.0, 62.0, ax + 0.25 * (-p.z - 40.0).max(0.0));
    let w = lip.max(below * lateral);
    // Under the chin and down the neck the skin follows the jaw less and less.
    w * smoothstep(-78.0, -46.0, p.y) * smoothstep(-115.0, -65.0, p.z)
}

/// Displacement of a lip vertex for `param = 1`, millimetres. `side` is +1 for the upper lip,
/// −1 for the lower lip and 0 at the corners (which move half as much).
pub fn lip_delta(param: &str, p: Vec3, side: f32) -> Vec3 {
    let ax = p.x.abs();
    let w = MOUTH_HALF_WIDTH;
    // Region of the mouth, 1 on the lips, falling off over the surrounding skin.
    let region = (-(((ax - 0.6 * w).max(0.0) / 14.0).powi(2)) - (p.y / 13.0).powi(2)).exp()
        * smoothstep(-40.0, -10.0, p.z);
    let upper = if side > 0.0 {
        1.0
    } else if side == 0.0 {
        0.5
    } else {
        0.0
    };
    let lower = if side < 0.0 {
        1.0
    } else if side == 0.0 {
        0.5
    } else {
        0.0
    };
    let across = (1.0 - (ax / (w + 8.0)).powi(2)).max(0.0); // 1 mid-lip, 0 beyond the corners
    match param {
        "lip_rounding" => {
            // The orbicularis oris is a sphincter: it protrudes the lips and draws them towards
            // the mouth's centre, narrowing the mouth and bringing the vermilion of both lips
            // towards the slit (rounded vowels have the smaller lip opening; docs/coarticulation.md
            // "Lip geometry"). The slit itself stays where it is, so closed lips stay closed and
            // never cross; the jaw opens them.
            let protrude = 8.0 * region * (0.35 + 0.65 * across);
            let narrow = -0.38 * p.x * region;
            let h = p.y.abs();
            let toward_slit = if side == 0.0 {
                0.0
            } else {
                // Linear in the height from the slit (slope 0.13 < 1: rows keep their order),
                // 0.6 mm at the vermilion's most forward point, none above the lip.
                0.6 * (h / 4.5).min(1.0) * (1.0 - smoothstep(4.5, 14.0, h)) * region * across
            };
            Vec3::new(narrow, -side.signum() * toward_slit, protrude)
        }
        "upper_lip_raise" => {
            let f = upper
                * (-(ax / 20.0).powf(2.5)).exp()
                * (1.0 - smoothstep(2.0, 20.0, p.y))
                * smoothstep(-40.0, -5.0, p.z);
            Vec3::new(0.0, 5.5, 1.2) * f
        }
        "lower_lip_depress" => {
            let f = lower
                * (-(ax / 20.0).powf(2.5)).exp()
                * (1.0 - smoothstep(2.0, 22.0, -p.y))
                * smoothstep(-40.0, -5.0, p.z);
            Vec3::new(0.0, -6.5, 1.5) * f
        }
        "upper_lip_retract" => {
            let f = upper
                * (-(ax / 22.0).powf(2.5)).exp()
                * (1.0 - smoothstep(3.0, 16.0, p.y))
                * smoothstep(-40.0, -5.0, p.z);
            Vec3::new(0.0, -0.8, -4.0) * f
        }
        "lower_lip_retract" => {
            // Labiodental: the lower lip is drawn up and back until its inner edge meets the
            // upper incisors' edge. The inner edge goes back 8.4 mm and up 2.5 mm over the
            // incisal edge (which lies 1.5 mm below the slit and 10 mm behind it), so the contact
            // holds with the jaw up to 0.15 open ([`LL_EDGE_RISE`]): the lip, not the jaw, makes
            // the constriction (lip–jaw motor equivalence), and the jaw stays free to follow the
            // vowels. The vermilion below the edge goes back less and rises more, so the lip's
            // outer face comes up under the upper lip and the outer-lip distance (UL–LL) is
            // smaller than at rest, as in real /f v/, also with the jaw open.
            let d = (-p.y).max(0.0);
            // Linear up to the vermilion's most forward point (the row order is kept: the rise
            // grows by 0.73 mm per mm of depth, so the vermilion rises 4.3 mm and stays under the
            // upper lip with the jaw closed), then fading out over the chin.
            let a = (d / 4.5).min(1.0);
            let fade = 1.0 - smoothstep(4.5, 18.0, d);
            let f = lower * (-(ax / 22.0).powf(2.5)).exp() * fade * smoothstep(-40.0, -5.0, p.z);
            Vec3::new(0.0, LL_EDGE_RISE + 3.3 * a, -8.4 + 5.1 * a) * f
        }
        _ => Vec3::ZERO,
    }
}
