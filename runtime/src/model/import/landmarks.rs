//! Landmarks, regions and the tongue of an imported head, given by OBJ vertex index in its
//! [`MeshLayout`], found in the split's meshes.

use super::layout::MeshLayout;
use super::split::{Split, NONE};
use crate::error::{Error, Result};
use crate::model::{Landmark, Region, TongueInfo, VertexRef};

/// The layout's landmarks, regions (each in one mesh) and tongue (in the mesh the layout
/// names) as places in the split's meshes; a vertex in no mesh is an error.
pub(super) fn from_layout(
    layout: &MeshLayout,
    sp: &Split,
) -> Result<(Vec<Landmark>, Vec<Region>, Option<TongueInfo>)> {
    let mut landmarks = Vec::new();
    let mut regions = Vec::new();
    let mut tongue = None;
    let find = |v: u32| {
        sp.meshes.iter().enumerate().find_map(|(mi, m)| {
            m.3.get(v as usize)
                .filter(|&&l| l != NONE)
                .map(|&l| (mi, l))
        })
    };
    for (name, v) in &layout.landmarks {
        let (mesh, vertex) = find(*v).ok_or_else(|| {
            Error::parse(
                &layout.source,
                format!("landmarks.{name}: vertex {v} is in no mesh"),
            )
        })?;
        landmarks.push(Landmark {
            name: name.clone(),
            at: VertexRef { mesh, vertex },
        });
    }
    for (name, ranges) in &layout.regions {
        let mut mesh = None;
        let mut vertices = Vec::new();
        for r in ranges {
            for v in r[0]..=r[1] {
                let (mi, l) = find(v).ok_or_else(|| {
                    Error::parse(
                        &layout.source,
                        format!("regions.{name}: vertex {v} is in no mesh"),
                    )
                })?;
                if *mesh.get_or_insert(mi) != mi {
                    return Err(Error::parse(
                        &layout.source,
                        format!("regions.{name}: vertices lie in more than one mesh"),
                    ));
                }
                vertices.push(l);
            }
        }
        vertices.sort_unstable();
        vertices.dedup();
        if let Some(mesh) = mesh {
            regions.push(Region {
                name: name.clone(),
                mesh,
                vertices,
            });
        }
    }
    if let Some((mname, v)) = &layout.tongue {
        let (mesh, vertex) = find(*v).ok_or_else(|| {
            Error::parse(&layout.source, format!("tongue: vertex {v} is in no mesh"))
        })?;
        if sp.meshes[mesh].0 != *mname {
            return Err(Error::parse(
                &layout.source,
                format!(
                    "tongue: vertex {v} is in mesh `{}`, not `{mname}`",
                    sp.meshes[mesh].0
                ),
            ));
        }
        tongue = Some(TongueInfo {
            mesh,
            root_vertex: vertex,
        });
    }
    Ok((landmarks, regions, tongue))
}
