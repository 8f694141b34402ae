//! Splitting the neutral OBJ into meshes: by its groups, or by the face and vertex ranges of a
//! [`MeshLayout`].

use super::MeshLayout;
use crate::error::{Error, Result};
use crate::model::obj::ObjMesh;
use crate::model::Material;

/// Which OBJ vertices go to which mesh.
pub(super) struct Split {
    /// Per mesh: name, material, OBJ vertex of each local vertex, local index of each OBJ vertex.
    pub meshes: Vec<(String, Material, Vec<u32>, Vec<u32>)>,
    /// Per mesh: triangles in local indices.
    pub triangles: Vec<Vec<[u32; 3]>>,
    /// Per mesh: the OBJ triangle each of its triangles came from.
    pub sources: Vec<Vec<u32>>,
    /// OBJ triangles in no mesh.
    pub dropped_faces: usize,
}

/// "No mesh" / "not in this mesh".
pub(super) const NONE: u32 = u32::MAX;

fn guess_material(group: &str) -> Material {
    let g = group.to_ascii_lowercase();
    if let Some(m) = Material::from_name(&g) {
        return m;
    }
    [
        ("teeth", Material::Teeth),
        ("tooth", Material::Teeth),
        ("tongue", Material::Tongue),
        ("gum", Material::Gums),
        ("eye", Material::Eye),
        ("lip", Material::Lips),
        ("mouth", Material::Cavity),
    ]
    .into_iter()
    .find(|(k, _)| g.contains(k))
    .map_or(Material::Skin, |(_, m)| m)
}

pub(super) fn split(base: &ObjMesh, source: &str, layout: Option<&MeshLayout>) -> Result<Split> {
    let n = base.positions.len();
    let mut out = Split {
        meshes: Vec::new(),
        triangles: Vec::new(),
        sources: Vec::new(),
        dropped_faces: 0,
    };
    match layout {
        Some(layout) => {
            let nfaces = base.triangle_face.last().map_or(0, |&f| f as usize + 1);
            let mut face_owner = vec![NONE; nfaces];
            let mut vert_owner = vec![NONE; n];
            for (mi, m) in layout.meshes.iter().enumerate() {
                for (kind, ranges, owner, count) in [
                    ("faces", &m.faces, &mut face_owner, nfaces),
                    ("vertices", &m.vertices, &mut vert_owner, n),
                ] {
                    for r in ranges {
                        if r[1] as usize >= count {
                            return Err(Error::parse(
                                &layout.source,
                                format!(
                                    "mesh `{}`: {kind} range {r:?} goes past the last of the {count} {kind} of {source}",
                                    m.name
                                ),
                            ));
                        }
                        owner[r[0] as usize..=r[1] as usize].fill(mi as u32);
                    }
                }
            }
            let nm = layout.meshes.len();
            let mut used = vec![vec![false; n]; nm];
            let mut owner_of = Vec::with_capacity(base.triangles.len());
            for (t, (tri, &face)) in base.triangles.iter().zip(&base.triangle_face).enumerate() {
                let o = tri.map(|v| vert_owner[v as usize]);
                let mesh = if face_owner[face as usize] != NONE {
                    face_owner[face as usize]
                } else if o[0] != NONE && o[0] == o[1] && o[1] == o[2] {
                    o[0]
                } else if o.iter().all(|&x| x == NONE) {
                    NONE
                } else {
                    let name = |x: u32| {
                        if x == NONE {
                            "(none)".to_string()
                        } else {
                            format!("`{}`", layout.meshes[x as usize].name)
                        }
                    };
                    return Err(Error::parse(
                        &layout.source,
                        format!(
                            "triangle {t} (face {face}) of {source}, vertices {tri:?}, is in no face range and its vertices lie in meshes {}, {}, {}",
                            name(o[0]),
                            name(o[1]),
                            name(o[2])
                        ),
                    ));
                };
                if mesh == NONE {
                    out.dropped_faces += 1;
                } else {
                    for &v in tri {
                        used[mesh as usize][v as usize] = true;
                    }
                }
                owner_of.push(mesh);
            }
            for (mi, m) in layout.meshes.iter().enumerate() {
                for r in &m.vertices {
                    used[mi][r[0] as usize..=r[1] as usize].fill(true);
                }
                let mut verts = Vec::new();
                let mut local = vec![NONE; n];
                for v in 0..n {
                    if used[mi][v] {
                        local[v] = verts.len() as u32;
                        verts.push(v as u32);
                    }
                }
                out.meshes.push((m.name.clone(), m.material, verts, local));
                out.triangles.push(Vec::new());
                out.sources.push(Vec::new());
            }
            for (t, (tri, &mesh)) in base.triangles.iter().zip(&owner_of).enumerate() {
                if mesh != NONE {
                    let local = &out.meshes[mesh as usize].3;
                    out.triangles[mesh as usize].push(tri.map(|v| local[v as usize]));
                    out.sources[mesh as usize].push(t as u32);
                }
            }
        }
        None => {
            for (g, gname) in base.groups.iter().enumerate() {
                let mut verts = Vec::new();
                let mut local = vec![NONE; n];
                let mut tris = Vec::new();
                let mut sources = Vec::new();
                for (t, (tri, _)) in base
                    .triangles
                    .iter()
                    .zip(&base.triangle_group)
                    .enumerate()
                    .filter(|(_, (_, &tg))| tg as usize == g)
                {
                    sources.push(t as u32);
                    tris.push(tri.map(|v| {
                        if local[v as usize] == NONE {
                            local[v as usize] = verts.len() as u32;
                            verts.push(v);
                        }
                        local[v as usize]
                    }));
                }
                if tris.is_empty() {
                    continue;
                }
                out.meshes
                    .push((gname.clone(), guess_material(gname), verts, local));
                out.triangles.push(tris);
                out.sources.push(sources);
            }
        }
    }
    Ok(out)
}
