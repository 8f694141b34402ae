//! The face's shape: a head outline (rows of superelliptic contours) plus facial features as
//! forward offsets, and the vertex colours of skin, lips, brows and hair. Millimetres, head frame.

use super::util::{curve, gauss, lerp, smoothstep};

/// Centre of the left eyeball (the right one is mirrored), millimetres.
pub const EYE_CENTRE: [f32; 3] = [32.0, 69.0, -13.5];
/// Eyeball radius, millimetres.
pub const EYE_RADIUS: f32 = 12.5;
/// Half-width of the mouth at rest (corner x), millimetres.
pub const MOUTH_HALF_WIDTH: f32 = 25.0;

/// One row of the skin grid: a closed contour around the head.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    /// Height of the contour at the front midline, at the sides and at the back.
    pub y_front: f32,
    /// Height at the sides (x extreme).
    pub y_side: f32,
    /// Height at the back midline.
    pub y_back: f32,
    /// z of the front midline point (without features).
    pub z_front: f32,
    /// z of the back midline point.
    pub z_back: f32,
    /// Half-width.
    pub width: f32,
    /// Fraction from back to front where the contour is widest.
    pub widest: f32,
    /// Superellipse exponent of the front half.
    pub n_front: f32,
    /// Whether facial features apply to this row.
    pub features: bool,
}

impl Row {
    /// The contour point at column angle `theta` (0 = front midline, ±π = back), before
    /// features: returns (x, y, z).
    pub fn point(&self, theta: f32) -> [f32; 3] {
        let (s, c) = theta.sin_cos();
        let zc = lerp(self.z_back, self.z_front, self.widest);
        let n = if c >= 0.0 { self.n_front } else { 2.2 };
        let e = 2.0 / n;
        let x = self.width * s.signum() * s.abs().powf(e);
        let z = if c >= 0.0 {
            zc + (self.z_front - zc) * c.abs().powf(e)
        } else {
            zc - (zc - self.z_back) * c.abs().powf(e)
        };
        let front = c.max(0.0);
        let back = (-c).max(0.0);
        let side = 1.0 - front.max(back);
        let y = (self.y_front * front + self.y_back * back + self.y_side * side)
            / (front + back + side);
        [x, y, z]
    }
}

/// The cranium: an ellipsoid-ish vault (front semi-axis 90, back 100, vertical 80, centred at
/// y = 100, z = −85).
fn cranium(y: f32) -> (f32, f32, f32) {
    let t = ((y - 100.0) / 80.0).clamp(-1.0, 1.0);
    let k = (1.0 - t * t).max(0.0).sqrt();
    (72.0 * k.powf(0.9), -85.0 + 90.0 * k, -85.0 - 100.0 * k)
}

/// The midline face profile without the nose and the lips: z at the front midline by height.
pub fn midline_base(y: f32) -> f32 {
    curve(
        &[
            (-36.0, 5.0),
            (-30.0, 8.0),
            (-24.0, 7.5),
            (-17.0, 3.5),
            (-12.0, 6.5),
            (-6.0, 9.0),
            (0.0, 9.5),
            (8.0, 11.5),
            (16.0, 12.0),
            (24.0, 9.0),
            (40.0, 5.0),
            (60.0, 3.5),
            (72.0, 4.0),
            (86.0, 9.5),
            (100.0, 6.0),
            (112.0, 3.0),
        ],
        y,
    )
}

/// The base row (outline without features) at height `y`, for the rows above the chin.
pub fn head_row(y: f32) -> Row {
    let (cw, cf, cb) = cranium(y);
    let width = if y > 95.0 {
        cw
    } else {
        curve(
            &[
                (-36.0, 47.0),
                (-20.0, 52.0),
                (0.0, 57.0),
                (20.0, 63.0),
                (45.0, 69.0),
                (70.0, 70.0),
                (95.0, 72.0),
            ],
            y,
        )
    };
    let z_front = if y > 112.0 {
        lerp(midline_base(112.0), cf, smoothstep(112.0, 140.0, y)).min(3.0)
    } else {
        midline_base(y)
    };
    let z_back = if y > 40.0 {
        cb
    } else {
        curve(
            &[
                (-36.0, -126.0),
                (-20.0, -128.0),
                (0.0, -134.0),
                (20.0, -143.0),
                (40.0, cranium(40.0).2),
            ],
            y,
        )
    };
    let n_front = lerp(1.7, 2.0, smoothstep(-30.0, 5.0, y)) + 0.7 * smoothstep(20.0, 70.0, y)
        - 0.3 * smoothstep(95.0, 140.0, y);
    Row {
        y_front: y,
        y_side: y,
        y_back: y,
        z_front,
        z_back,
        width,
        widest: if y > 95.0 {
            0.47
        } else {
            lerp(0.36, 0.47, smoothstep(-30.0, 95.0, y))
        },
        n_front,
        features: y < 115.0,
    }
}

/// The left eye's lid opening: returns the signed distance-like value of (dx, dy) from the
/// eyeball centre's projection: negative inside the palpebral fissure.
pub fn fissure(dx: f32, dy: f32) -> f32 {
    let a = 13.0;
    let u = (dx / a).clamp(-1.0, 1.0);
    let k = (1.0 - u * u).max(0.0);
    let tilt = 0.08 * dx; // outer corner higher
    let upper = 5.6 * k.powf(0.65) + tilt - 0.5;
    let lower = -4.2 * k.powf(0.8) + tilt - 0.5;
    let outside_x = dx.abs() - a;
    let d_y = if dy > upper {
        dy - upper
    } else if dy < lower {
        lower - dy
    } else {
        -(dy - lower).min(upper - dy)
    };
    if outside_x > 0.0 {
        d_y.max(0.0).max(outside_x)
    } else {
        d_y
    }
}

/// Forward offset of the facial features at (x, y) relative to the base outline, millimetres.
/// `base_z` is the outline's z at this point (used to set the eyelids on the eyeball).
pub fn feature_offset(x: f32, y: f32, base_z: f32) -> f32 {
    let ax = x.abs();
    // Nose: a ridge from the nasion to the tip, widening to the alae.
    let nose_h = curve(
        &[
            (14.0, 0.0),
            (17.0, 1.5),
            (20.0, 9.0),
            (23.0, 17.0),
            (27.0, 22.5),
            (32.0, 24.5),
            (38.0, 21.0),
            (48.0, 14.5),
            (60.0, 8.0),
            (70.0, 2.5),
            (78.0, 0.0),
        ],
        y,
    );
    let nose_w = curve(
        &[
            (16.0, 13.0),
            (22.0, 10.0),
            (30.0, 8.5),
            (45.0, 6.5),
            (60.0, 6.0),
            (75.0, 9.0),
        ],
        y,
    );
    let nose = nose_h * (-(ax / nose_w).powf(2.2)).exp();
    // Alae (nostril wings) and the nostril openings underneath.
    let alae = 6.0 * gauss(ax, 12.5, 4.5) * gauss(y, 23.0, 5.0);
    let nostril = -3.0 * gauss(ax, 6.5, 2.5) * gauss(y, 19.5, 1.6);
    // Brow ridge, cheekbones, cheeks, chin.
    let brow = 3.5 * gauss(ax, 30.0, 16.0) * gauss(y, 86.0, 6.0);
    let cheekbone = 5.0 * gauss(ax, 47.0, 11.0) * gauss(y, 52.0, 9.0);
    let cheek = 2.5 * gauss(ax, 40.0, 12.0) * gauss(y, 20.0, 12.0);
    let chin = 3.0 * gauss(ax, 0.0, 14.0) * gauss(y, -31.0, 6.0);
    // Lips: upper and lower vermilion bulges, tapering to the corners.
    let lx = (1.0 - (ax / (MOUTH_HALF_WIDTH + 3.0)).powi(2))
        .max(0.0)
        .powf(0.7);
    let upper = curve(
        &[
            (0.0, 1.5),
            (1.5, 3.8),
            (3.5, 5.2),
            (6.0, 3.8),
            (8.5, 1.2),
            (12.0, 0.0),
        ],
        y,
    );
    let lower = curve(
        &[
            (-13.0, 0.0),
            (-9.5, 1.8),
            (-5.0, 5.0),
            (-2.0, 4.0),
            (0.0, 1.5),
        ],
        y,
    );
    let lips = if y >= 0.0 { upper * lx } else { lower * lx };
    // Philtrum: a shallow groove above the upper lip.
    let philtrum = -0.7 * gauss(ax, 0.0, 2.5) * gauss(y, 11.5, 3.0)
        + 0.4 * gauss(ax, 4.0, 1.5) * gauss(y, 11.5, 3.0);
    // Mouth corners sink in a little.
    let corners = -2.0 * gauss(ax, MOUTH_HALF_WIDTH, 4.0) * gauss(y, 0.0, 3.0);
    let mut z = nose + alae + nostril + brow + cheekbone + cheek + chin + lips + philtrum + corners;
    // Eyes: a socket, eyelids lying on the eyeball, and the fissure behind it.
    let [ex, ey, ez] = EYE_CENTRE;
    let (dx, dy) = (ax - ex, y - ey);
    let r2 = dx * dx + dy * dy;
    let socket = -6.0 * (-(r2 / (17.0 * 17.0))).exp();
    z += socket;
    // The eyeball's front surface (flattened outside its silhouette).
    let eye_surface = ez + (EYE_RADIUS * EYE_RADIUS - r2).max(0.0).sqrt();
    // dx > 0 is towards the outer corner for either eye.
    let f = fissure(dx, dy);
    if r2 < (EYE_RADIUS + 9.0).powi(2) {
        // Near the fissure the lids lie on the eyeball; further out they blend into the socket.
        let near = 1.0 - smoothstep(1.0, 7.0, f);
        z = lerp(z, eye_surface + 1.6 - base_z, near);
        // Inside the fissure the skin is pushed behind the eyeball's surface.
        let inside = smoothstep(0.0, -0.9, f);
        z = lerp(z, eye_surface - 3.5 - base_z, inside);
    }
    z
}

/// Linear-RGB albedo of the skin at rest position (x, y, z) (before features are applied the
/// caller passes the final position).
pub fn skin_colour(x: f32, y: f32, z: f32, hair: f32) -> [f32; 3] {
    let ax = x.abs();
    let base = [0.72, 0.47, 0.37];
    // Rosy cheeks and nose tip.
    let rosy = 0.35 * gauss(ax, 42.0, 12.0) * gauss(y, 30.0, 12.0)
        + 0.25 * gauss(ax, 0.0, 8.0) * gauss(y, 30.0, 6.0);
    let mut c = [
        base[0] + 0.08 * rosy,
        base[1] - 0.05 * rosy,
        base[2] - 0.02 * rosy,
    ];
    // Lip vermilion.
    let lip = lip_amount(x, y, z);
    let lipc = [0.62, 0.25, 0.24];
    for k in 0..3 {
        c[k] = lerp(c[k], lipc[k], lip);
    }
    // Eyebrows.
    let brow_y = 84.0 + 3.5 * gauss(ax, 30.0, 8.0) - 0.05 * (ax - 30.0);
    let brow = gauss(y, brow_y, 1.8)
        * smoothstep(14.0, 19.0, ax)
        * (1.0 - smoothstep(44.0, 50.0, ax))
        * smoothstep(-40.0, -10.0, z);
    let browc = [0.16, 0.10, 0.07];
    for k in 0..3 {
        c[k] = lerp(c[k], browc[k], 0.85 * brow);
    }
    // Nostrils.
    let nos = gauss(ax, 6.5, 2.3) * gauss(y, 19.5, 1.4);
    for v in &mut c {
        *v *= 1.0 - 0.75 * nos;
    }
    let hairc = [0.11, 0.07, 0.045];
    for k in 0..3 {
        c[k] = lerp(c[k], hairc[k], hair);
    }
    c
}

/// How much of the lip vermilion (0..1) the skin at (x, y, z) shows.
pub fn lip_amount(x: f32, y: f32, _z: f32) -> f32 {
    let ax = x.abs();
    let w = MOUTH_HALF_WIDTH + 1.0;
    if ax > w {
        return 0.0;
    }
    let k = (1.0 - (ax / w).powi(2)).max(0.0).sqrt();
    let bow = 1.0 - 0.9 * gauss(ax, 0.0, 2.5) + 0.5 * gauss(ax, 5.0, 2.5);
    let top = (6.5 + bow) * k;
    let bottom = -10.0 * k;
    smoothstep(top + 0.8, top - 0.8, y) * smoothstep(bottom - 0.8, bottom + 0.8, y)
}

/// Hair coverage (0..1) at a point of the head outline.
pub fn hair_amount(x: f32, y: f32, z: f32) -> f32 {
    // The hairline by the angle around the head's vertical axis: high on the forehead, over the
    // temples, above the ears, down behind them to the nape.
    let angle = x.abs().atan2(z + 80.0);
    #[rustfmt::skip]
    let line = curve(&[(0.0, 121.0), (0.45, 114.0), (0.85, 99.0), (1.3, 88.0), (1.75, 84.0), (2.15, 52.0), (2.6, 8.0), (3.2, -6.0)], angle);
    smoothstep(line - 4.0, line + 4.0, y)
}
