//! Teeth (seven per quadrant, each its own closed crown) and the gums they sit in.
//! Millimetres, head frame. The upper arch is fixed to the skull; the lower moves with the jaw.

use glam::Vec3;

use super::util::{fan, orient_outward, ring_bands};
use crate::model::{Material, Mesh};

/// How far the lower arch sits below occlusion at rest (the freeway space), millimetres.
pub const LOWER_DROP: f32 = 3.3;

/// Which jaw an arch belongs to.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Arch {
    /// The maxillary arch.
    Upper,
    /// The mandibular arch.
    Lower,
}

/// The dental arch: the centre line of the teeth at the occlusal level, z as a function of x.
fn arch_z(arch: Arch, x: f32) -> f32 {
    match arch {
        Arch::Upper => 0.3 - x * x / 20.0,
        Arch::Lower => -1.7 - x * x / 19.0,
    }
}

/// Walks the arch from the midline by arc length `s` on the left side (x > 0); returns the
/// point (x, z) and the unit tangent (dx, dz).
fn arch_point(arch: Arch, s: f32) -> (f32, f32, f32, f32) {
    let mut x = 0.0f32;
    let mut acc = 0.0f32;
    let h = 0.05;
    while acc < s {
        let dz = arch_z(arch, x + h) - arch_z(arch, x);
        acc += (h * h + dz * dz).sqrt();
        x += h;
    }
    let dz = (arch_z(arch, x + h) - arch_z(arch, x - h)) / (2.0 * h);
    let len = (1.0 + dz * dz).sqrt();
    (x, arch_z(arch, x), 1.0 / len, dz / len)
}

struct ToothSpec {
    width: f32,
    thickness: f32,
    crown: f32,
    kind: u8, // 0 incisor, 1 canine, 2 premolar, 3 molar
}

/// The seven teeth of a quadrant from the midline: kind (0 incisor, 1 canine, 2 premolar,
/// 3 molar), then the upper and the lower tooth's width, thickness and crown height in mm.
const QUADRANT: [(u8, [f32; 3], [f32; 3]); 7] = [
    (0, [8.2, 6.8, 10.0], [5.2, 5.8, 8.8]),
    (0, [6.4, 6.0, 9.0], [5.8, 6.0, 9.0]),
    (1, [7.4, 7.8, 9.5], [6.8, 7.4, 9.5]),
    (2, [6.8, 8.8, 8.0], [7.0, 7.6, 8.0]),
    (2, [6.4, 8.8, 7.5], [7.0, 8.0, 7.5]),
    (3, [9.8, 10.6, 7.0], [10.8, 10.2, 7.0]),
    (3, [9.0, 10.2, 6.5], [10.2, 9.8, 6.5]),
];

fn specs(arch: Arch) -> [ToothSpec; 7] {
    QUADRANT.map(|(kind, upper, lower)| {
        let [width, thickness, crown] = match arch {
            Arch::Upper => upper,
            Arch::Lower => lower,
        };
        ToothSpec {
            width,
            thickness,
            crown,
            kind,
        }
    })
}

/// A built arch: teeth and gum meshes, and the incisal-edge midpoint vertex of the left central
/// incisor (the landmark of the incisor tip).
pub struct Dentition {
    /// All teeth of the arch, one closed crown each.
    pub teeth: Mesh,
    /// The gum band the teeth sit in.
    pub gum: Mesh,
    /// Vertex (in `teeth`) at the middle of the left central incisor's cutting edge nearest the
    /// midline.
    pub incisor_tip: u32,
}

/// Builds one arch.
pub fn build(arch: Arch) -> Dentition {
    let (up, occlusal) = match arch {
        Arch::Upper => (1.0f32, -1.5f32),
        Arch::Lower => (-1.0f32, 1.5f32 - LOWER_DROP),
    };
    let mut pos = Vec::new();
    let mut tris = Vec::new();
    let mut colours = Vec::new();
    let mut incisor_tip = 0u32;
    let seg = 8usize;
    let levels = 5usize;
    for side in [1.0f32, -1.0] {
        let mut s = 0.2; // half of the midline gap
        for (i, sp) in specs(arch).iter().enumerate() {
            let (x, z, tx, tz) = arch_point(arch, s + sp.width / 2.0);
            s += sp.width + 0.15;
            let tangent = Vec3::new(tx * side, 0.0, tz);
            let outward = Vec3::new(tz.abs() * side, 0.0, tx).normalize(); // towards the lips/cheeks
            let centre = Vec3::new(x * side, 0.0, z);
            // Front teeth meet at the incisal overlap; back teeth at the occlusal plane.
            let base_y = if sp.kind <= 1 {
                occlusal
            } else {
                0.15 * up - if up < 0.0 { LOWER_DROP } else { 0.0 }
            };
            let base = pos.len() as u32;
            for l in 0..levels {
                let f = l as f32 / (levels - 1) as f32; // 0 at the biting end, 1 at the neck
                let h = base_y
                    + up * (sp.crown * f.powf(0.9) + if l == levels - 1 { 4.0 } else { 0.0 });
                // Cross-section scale along the crown.
                let (sw, st) = match sp.kind {
                    0 => (0.92 + 0.08 * f, 0.25 + 0.75 * f.powf(0.6)),
                    1 => (0.55 + 0.45 * f.powf(0.5), 0.5 + 0.5 * f.powf(0.5)),
                    2 => (0.9 + 0.1 * f, 0.85 + 0.15 * f),
                    _ => (0.95 + 0.05 * f, 0.92 + 0.08 * f),
                };
                let sw = if l == levels - 1 { sw * 0.8 } else { sw };
                let st = if l == levels - 1 { st * 0.8 } else { st };
                // Incisors lean labially towards their neck.
                let lean = if sp.kind == 0 {
                    outward * (1.6 * f)
                } else {
                    Vec3::ZERO
                };
                for k in 0..seg {
                    let a = k as f32 / seg as f32 * std::f32::consts::TAU;
                    let (sa, ca) = a.sin_cos();
                    let e = 0.7; // superelliptic, boxy
                    let cx = ca.signum() * ca.abs().powf(e);
                    let cz = sa.signum() * sa.abs().powf(e);
                    let mut p = centre
                        + tangent * (cx * sp.width * 0.5 * sw)
                        + outward * (cz * sp.thickness * 0.5 * st)
                        + lean;
                    p.y = h;
                    if l == 0 && sp.kind >= 2 {
                        // Cusps: the corners stand higher than the middle of the occlusal face.
                        p.y -= up * 0.6 * (cx * cz).abs();
                    }
                    pos.push(p);
                    let shade = 0.93 - 0.08 * f;
                    colours.push([shade, shade * 0.97, shade * 0.86]);
                }
            }
            // Caps: the biting end and the root end.
            let tip_c = {
                let ring: Vec<Vec3> = (0..seg).map(|k| pos[base as usize + k]).collect();
                ring.iter().sum::<Vec3>() / seg as f32
                    + Vec3::Y * (if sp.kind >= 2 { up * 0.5 } else { 0.0 })
            };
            let tip = pos.len() as u32;
            pos.push(tip_c);
            colours.push([0.95, 0.93, 0.84]);
            let root_ring: Vec<u32> = (0..seg as u32)
                .map(|k| base + ((levels - 1) * seg) as u32 + k)
                .collect();
            let root_c = root_ring.iter().map(|&v| pos[v as usize]).sum::<Vec3>() / seg as f32
                + Vec3::Y * up * 1.5;
            let root = pos.len() as u32;
            pos.push(root_c);
            colours.push([0.85, 0.82, 0.72]);
            let first: Vec<u32> = (0..seg as u32).map(|k| base + k).collect();
            let mut t_local = Vec::new();
            fan(&mut t_local, tip, &first, false);
            ring_bands(&mut t_local, base, seg, levels, false);
            fan(&mut t_local, root, &root_ring, true);
            let inside = (tip_c + root_c) * 0.5;
            orient_outward(&pos, &mut t_local, inside);
            tris.extend(t_local);
            if i == 0 && side > 0.0 {
                // The incisal edge vertex nearest the midline on the labial side.
                incisor_tip = (0..seg as u32)
                    .map(|k| base + k)
                    .min_by(|&a, &b| {
                        let pa = pos[a as usize];
                        let pb = pos[b as usize];
                        (pa.x.abs() - pa.z * 0.3).total_cmp(&(pb.x.abs() - pb.z * 0.3))
                    })
                    .unwrap_or(base);
            }
        }
    }
    let mut teeth = Mesh::new(
        match arch {
            Arch::Upper => "upper_teeth",
            Arch::Lower => "lower_teeth",
        },
        Material::Teeth,
        pos,
        tris,
    );
    teeth.colors = colours;
    Dentition {
        teeth,
        gum: gum(arch),
        incisor_tip,
    }
}

/// The gum band: a closed tube along the arch around the necks of the teeth.
fn gum(arch: Arch) -> Mesh {
    let (up, neck) = match arch {
        Arch::Upper => (1.0f32, 7.0f32),
        Arch::Lower => (-1.0f32, -6.0f32 - LOWER_DROP),
    };
    let total = 52.0;
    let segs = 22usize;
    // Cross-section: (outward offset, height above the neck) around the band.
    let profile: [(f32, f32); 6] = [
        (4.6, -0.5),
        (5.6, 4.0),
        (2.0, 8.0),
        (-4.0, 7.0),
        (-5.2, 1.5),
        (-4.2, -1.0),
    ];
    let mut pos = Vec::new();
    let mut colours = Vec::new();
    for i in 0..=segs {
        let s = -total + 2.0 * total * i as f32 / segs as f32;
        let side = if s < 0.0 { -1.0 } else { 1.0 };
        let (x, z, tx, tz) = arch_point(arch, s.abs());
        let outward = Vec3::new(tz.abs() * side, 0.0, tx).normalize();
        // The band thins at its ends behind the last molars.
        let end = 1.0 - 0.35 * ((s.abs() / total).powi(6));
        let _ = tx;
        for &(o, h) in &profile {
            let p = Vec3::new(x * side, neck + up * h * end, z) + outward * (o * end);
            pos.push(p);
            colours.push([0.80, 0.42, 0.45]);
        }
    }
    let np = profile.len();
    let mut tris = Vec::new();
    ring_bands(&mut tris, 0, np, segs + 1, false);
    // End caps.
    for (ring_start, flip) in [(0usize, true), (segs * np, false)] {
        let ring: Vec<u32> = (0..np).map(|k| (ring_start + k) as u32).collect();
        let c = ring.iter().map(|&v| pos[v as usize]).sum::<Vec3>() / np as f32;
        let apex = pos.len() as u32;
        pos.push(c);
        colours.push([0.80, 0.42, 0.45]);
        fan(&mut tris, apex, &ring, flip);
    }
    // Orient the closed band outward: its enclosed volume must be positive.
    let c = pos.iter().sum::<Vec3>() / pos.len() as f32;
    if crate::model::volume::signed_volume(&pos, &tris, c) < 0.0 {
        for t in &mut tris {
            t.swap(1, 2);
        }
    }
    let mut m = Mesh::new(
        match arch {
            Arch::Upper => "upper_gum",
            Arch::Lower => "lower_gum",
        },
        Material::Gums,
        pos,
        tris,
    );
    m.colors = colours;
    m
}
