//! The mouth cavity: a tube that starts at the mouth slit (the lips' inner contour), runs along
//! the inside of the lips, over the vestibules, under the palate and down the pharynx, and is
//! closed at its lower end. Together with the skin it makes one closed surface, so an open jaw
//! shows the inside of a mouth, never the inside of the head. Millimetres, head frame.

use glam::Vec3;

use super::util::{fan, ring_bands, smoothstep};
use crate::model::{Material, Mesh};

/// The cavity mesh and its per-vertex metadata.
pub struct Cavity {
    /// The mesh (its first ring duplicates the skin's slit vertices).
    pub mesh: Mesh,
    /// Jaw weight per vertex.
    pub jaw_weight: Vec<f32>,
    /// Lip side per vertex: +1 upper lip, −1 lower lip, 0 elsewhere, scaled by how much the lip
    /// displacement fields move it (1 at the slit, fading inwards).
    pub lip_side: Vec<f32>,
    /// Vertices of the roof behind the teeth (hard and soft palate).
    pub palate: Vec<u32>,
    /// For ring 0: the skin vertex each cavity vertex coincides with.
    pub skin_twin: Vec<Option<u32>>,
    /// Number of vertices per ring.
    pub ring_len: usize,
}

/// A midsagittal point (y, z), millimetres.
type YZ = (f32, f32);

struct RingSpec {
    centre: Vec3,
    up: Vec3,
    half_width: f32,
    top: f32,
    bottom: f32,
    /// How far the lateral points fall back (mm at the half-width).
    arch: f32,
    colour_top: [f32; 3],
    colour_bottom: [f32; 3],
    lip: f32,
    palate: bool,
}

const LIPC: [f32; 3] = [0.55, 0.2, 0.2];
const MUCOSA: [f32; 3] = [0.62, 0.26, 0.27];
const GUM: [f32; 3] = [0.78, 0.40, 0.42];
const PALATE: [f32; 3] = [0.72, 0.40, 0.40];
const FLOOR: [f32; 3] = [0.60, 0.26, 0.28];
const PHARYNX: [f32; 3] = [0.45, 0.14, 0.16];

/// The ring after the last oral one (the mouth's floor ends there).
const LAST_ORAL: usize = 10;

/// The slit as one loop: the upper edge right→left, then the lower edge left→right without the
/// corners; with each point's coordinate across (c in [−1, 1]) and whether it is on the upper
/// half.
struct SlitLoop {
    vertices: Vec<u32>,
    coords: Vec<(f32, bool)>,
    n_up: usize,
}

impl SlitLoop {
    fn new(skin_pos: &[Vec3], upper: &[u32], lower: &[u32]) -> SlitLoop {
        let mut vertices: Vec<u32> = upper.to_vec();
        vertices.extend(lower[1..lower.len() - 1].iter().rev());
        let n_up = upper.len();
        let corner_x = skin_pos[upper[0] as usize]
            .x
            .abs()
            .max(skin_pos[upper[n_up - 1] as usize].x.abs());
        let coords = vertices
            .iter()
            .enumerate()
            .map(|(k, &v)| {
                let c = (skin_pos[v as usize].x / corner_x).clamp(-1.0, 1.0);
                (c, k < n_up)
            })
            .collect();
        SlitLoop {
            vertices,
            coords,
            n_up,
        }
    }
}

/// The rings behind the slit: along the lips, over the vestibules, under the palate, then the
/// bend into the pharynx.
fn ring_specs() -> Vec<RingSpec> {
    let r = |z: f32,
             yc: f32,
             w: f32,
             top: f32,
             bottom: f32,
             arch: f32,
             ct,
             cb,
             lip: f32,
             palate: bool| RingSpec {
        centre: Vec3::new(0.0, yc, z),
        up: Vec3::Y,
        half_width: w,
        top,
        bottom,
        arch,
        colour_top: ct,
        colour_bottom: cb,
        lip,
        palate,
    };
    let (lipc, mucosa, gum, palatec, floor) = (LIPC, MUCOSA, GUM, PALATE, FLOOR);
    let mut specs = vec![
        r(7.5, 0.0, 24.0, 2.5, 2.5, 9.0, lipc, lipc, 0.7, false),
        r(6.5, 0.0, 26.0, 8.0, 7.0, 12.0, mucosa, mucosa, 0.35, false),
        r(6.0, 0.0, 29.0, 13.5, 8.0, 16.0, gum, gum, 0.1, false),
        r(-2.0, 1.0, 31.0, 15.0, 20.0, 14.0, gum, gum, 0.0, false),
        r(-9.0, 1.0, 32.0, 11.0, 26.0, 8.0, palatec, floor, 0.0, true),
        r(-17.0, 0.0, 33.0, 17.5, 29.0, 4.0, palatec, floor, 0.0, true),
        r(-27.0, 0.0, 34.0, 20.0, 32.0, 2.0, palatec, floor, 0.0, true),
        r(-37.0, 0.0, 34.0, 19.5, 35.0, 0.0, palatec, floor, 0.0, true),
        r(-43.0, 0.0, 31.0, 17.0, 38.0, 0.0, palatec, floor, 0.0, true),
        r(
            -50.0, -1.0, 28.0, 13.5, 40.0, 0.0, palatec, floor, 0.0, true,
        ),
    ];
    // The bend into the pharynx: the roof becomes the back wall, the floor the front wall.
    // Each ring is given by its front (floor) and back (roof) midline points (y, z) and its
    // half-width; its plane contains x and the line between them.
    #[rustfmt::skip]
    let pharynx: [(YZ, YZ, f32); 8] = [
        ((-44.0, -46.0), (12.0, -61.0), 27.0),
        ((-47.0, -45.0), (3.0, -69.0), 25.0),
        ((-50.0, -45.0), (-12.0, -73.0), 23.0),
        ((-55.0, -46.0), (-32.0, -74.0), 21.0),
        ((-60.0, -47.0), (-50.0, -74.0), 19.0),
        ((-70.0, -47.0), (-68.0, -73.0), 17.0),
        ((-82.0, -48.0), (-82.0, -71.0), 15.0),
        ((-94.0, -49.0), (-94.0, -69.0), 13.0),
    ];
    for (k, &((fy, fz), (by, bz), w)) in pharynx.iter().enumerate() {
        let f = Vec3::new(0.0, fy, fz);
        let b = Vec3::new(0.0, by, bz);
        let half = (b - f).length() / 2.0;
        specs.push(RingSpec {
            centre: (f + b) / 2.0,
            up: (b - f).normalize(),
            half_width: w,
            top: half,
            bottom: half,
            arch: 0.0,
            colour_top: PHARYNX,
            colour_bottom: if k < 3 { FLOOR } else { PHARYNX },
            lip: 0.0,
            palate: false,
        });
    }
    specs
}

/// Jaw weight of the lower half at coordinate `c` across: full at the midline, half at the
/// corners (as the lower lip's skin).
fn lower_weight(c: f32) -> f32 {
    0.5 + 0.5 * smoothstep(0.0, 0.45, (1.0 - c * c).max(0.0).sqrt())
}

/// The cavity's vertices and their metadata while they are laid out ring by ring.
struct Layout {
    positions: Vec<Vec3>,
    colours: Vec<[f32; 3]>,
    jaw: Vec<f32>,
    lip_side: Vec<f32>,
    palate: Vec<u32>,
    skin_twin: Vec<Option<u32>>,
}

impl Layout {
    /// Ring 0: the skin's slit vertices themselves.
    fn slit(skin_pos: &[Vec3], slit: &SlitLoop) -> Layout {
        let (jaw, lip_side) = slit
            .coords
            .iter()
            .map(|&(c, up)| {
                let corner = c.abs() >= 0.999;
                let jaw = match (up, corner) {
                    (true, true) => 0.5,
                    (true, false) => 0.0,
                    (false, _) => lower_weight(c),
                };
                let side = match (corner, up) {
                    (true, _) => 0.0,
                    (false, true) => 1.0,
                    (false, false) => -1.0,
                };
                (jaw, side)
            })
            .unzip();
        Layout {
            positions: slit
                .vertices
                .iter()
                .map(|&v| skin_pos[v as usize])
                .collect(),
            colours: vec![LIPC; slit.vertices.len()],
            jaw,
            lip_side,
            palate: Vec::new(),
            skin_twin: slit.vertices.iter().map(|&v| Some(v)).collect(),
        }
    }

    /// Ring `depth` (from 1) of `spec`.
    fn ring(&mut self, skin_pos: &[Vec3], slit: &SlitLoop, depth: usize, s: &RingSpec) {
        for (k, &(c, up)) in slit.coords.iter().enumerate() {
            let sdir = (1.0 - c * c).max(0.0).sqrt();
            let v = if up {
                s.top * sdir.powf(0.55)
            } else {
                -s.bottom * sdir.powf(0.4)
            };
            let x = s.half_width * c;
            let mut p = s.centre + Vec3::X * x + s.up * v;
            if depth <= 3 {
                // Follow the lips' curve: start from the slit point and move inwards.
                let slit_point = skin_pos[slit.vertices[k] as usize];
                p.z = slit_point.z - (7.5 - s.centre.z) - s.arch * 0.15 * c * c;
            } else {
                p.z -= s.arch * c * c;
            }
            self.positions.push(p);
            self.colours
                .push(if up { s.colour_top } else { s.colour_bottom });
            // The back of the floor and the pharynx's front wall follow the jaw as little as the
            // tongue's root does, and less and less going down.
            let back = 0.45
                + 0.55 * (1.0 - smoothstep((LAST_ORAL - 2) as f32, LAST_ORAL as f32, depth as f32));
            let down = 1.0 - smoothstep(LAST_ORAL as f32, (LAST_ORAL + 5) as f32, depth as f32);
            let w = if up {
                0.0
            } else {
                lower_weight(c) * back * down
            };
            self.jaw.push(w);
            self.lip_side.push(if up { s.lip } else { -s.lip });
            self.skin_twin.push(None);
            if s.palate && up && sdir > 0.25 {
                self.palate.push((self.positions.len() - 1) as u32);
            }
        }
    }

    /// Joins the rings into bands, closes the last ring with a fan and orients the triangles so
    /// that their normals face the air inside the mouth.
    fn close(&mut self, rings: usize, m: usize, n_up: usize) -> Vec<[u32; 3]> {
        let mut tris = Vec::new();
        ring_bands(&mut tris, 0, m, rings, false);
        let last: Vec<u32> = ((rings - 1) * m..rings * m).map(|i| i as u32).collect();
        let centre = last
            .iter()
            .map(|&i| self.positions[i as usize])
            .sum::<Vec3>()
            / m as f32
            - Vec3::Y * 4.0;
        let apex = self.positions.len() as u32;
        self.positions.push(centre);
        self.colours.push(PHARYNX);
        self.jaw.push(0.0);
        self.lip_side.push(0.0);
        self.skin_twin.push(None);
        fan(&mut tris, apex, &last, false);
        // A triangle on the floor of ring 6 must face up.
        let probe = tris[(6 * m + n_up + (m - n_up) / 2) * 2];
        let [a, b, cc] = probe.map(|i| self.positions[i as usize]);
        if (b - a).cross(cc - a).y < 0.0 {
            for t in &mut tris {
                t.swap(1, 2);
            }
        }
        tris
    }
}

/// Builds the cavity from the skin's slit. `upper` and `lower` run from the right corner to the
/// left corner and share their end vertices.
pub fn build(skin_pos: &[Vec3], upper: &[u32], lower: &[u32]) -> Cavity {
    let slit = SlitLoop::new(skin_pos, upper, lower);
    let m = slit.vertices.len();
    let specs = ring_specs();
    let mut layout = Layout::slit(skin_pos, &slit);
    for (d, s) in specs.iter().enumerate() {
        layout.ring(skin_pos, &slit, d + 1, s);
    }
    let tris = layout.close(specs.len() + 1, m, slit.n_up);
    let mut mesh = Mesh::new("cavity", Material::Cavity, layout.positions, tris);
    mesh.colors = layout.colours;
    Cavity {
        mesh,
        jaw_weight: layout.jaw,
        lip_side: layout.lip_side,
        palate: layout.palate,
        skin_twin: layout.skin_twin,
        ring_len: m,
    }
}
