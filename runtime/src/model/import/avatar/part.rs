//! One primitive of an avatar read into a [`Part`]: positions at rest, triangles, colours,
//! texture coordinates, the material's surface and the morph targets.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use glam::{Mat3, Mat4, Vec3};

use super::buffers::read_uri;
use super::MAX_ELEMENTS;
use crate::error::{Error, Result};
use crate::model::import::accessor::{read_floats, read_uints};
use crate::model::import::image::decode_image;
use crate::model::surface::{AlphaMode, Surface, Texture};
use crate::model::Material;

/// One instance of a primitive in the scene, flattened.
pub(super) struct Part {
    pub(super) name: String,
    pub(super) mesh: usize,
    pub(super) material: Material,
    pub(super) positions: Vec<Vec3>,
    /// The linear part of each vertex's rest transform (for the morph deltas).
    pub(super) linear: Vec<Mat3>,
    pub(super) triangles: Vec<[u32; 3]>,
    pub(super) uvs: Vec<[f32; 2]>,
    pub(super) colors: Vec<[f32; 3]>,
    pub(super) surface: Option<Surface>,
    /// Morph target deltas (glTF units, before the vertex transform), by target index.
    pub(super) targets: Vec<Vec<Vec3>>,
}

/// The material a mesh is, guessed from its mesh, material and node names.
fn guess_material(names: &[&str]) -> Material {
    let n = names.join(" ").to_ascii_lowercase();
    let has = |k: &str| n.contains(k);
    if has("teeth") || has("tooth") {
        Material::Teeth
    } else if has("tongue") {
        Material::Tongue
    } else if has("gum") {
        Material::Gums
    } else if has("lash") || has("brow") || has("hair") || has("cloth") || has("highlight") {
        Material::Other
    } else if has("lid") {
        // Eyelids are skin (checked before "eye").
        Material::Skin
    } else if has("eye") || has("iris") || has("pupil") || has("cornea") {
        Material::Eye
    } else if has("lip") {
        Material::Lips
    } else if has("mouth") || has("cavity") {
        Material::Cavity
    } else {
        Material::Skin
    }
}

/// Reads one triangle primitive of `node`'s mesh `m`: positions at rest in millimetres (the
/// node's `world` matrix, or the blended `skin` matrices), triangles (winding kept under a
/// mirroring transform, degenerate ones dropped), colours, texture coordinates, the
/// material's surface and the morph targets, each checked against the vertex count.
#[allow(clippy::too_many_arguments)]
pub(super) fn read_part(
    node: &gltf::Node,
    m: &gltf::Mesh,
    prim: &gltf::Primitive,
    world: Mat4,
    skin: Option<&[Mat4]>,
    buffers: &[Vec<u8>],
    images: &mut HashMap<usize, Arc<Texture>>,
    dir: Option<&Path>,
    source: &str,
    place: &str,
) -> Result<Part> {
    let err = |m: String| Error::parse(source, m);
    let pos_acc = prim
        .get(&gltf::Semantic::Positions)
        .ok_or_else(|| err(format!("{place}: no POSITION attribute")))?;
    if pos_acc.count() > MAX_ELEMENTS {
        return Err(err(format!(
            "{place}: POSITION has {} elements, more than {MAX_ELEMENTS}",
            pos_acc.count()
        )));
    }
    let raw = read_floats(&pos_acc, 3, buffers, &format!("{place} POSITION")).map_err(err)?;
    let n = raw.len() / 3;
    let matrices = rest_matrices(prim, world, skin, n, buffers, place).map_err(err)?;
    let mat = |v: usize| matrices[v.min(matrices.len() - 1)];
    let positions: Vec<Vec3> = (0..n)
        .map(|v| mat(v).transform_point3(Vec3::new(raw[3 * v], raw[3 * v + 1], raw[3 * v + 2])))
        .collect();
    if let Some(v) = positions.iter().position(|p| !p.is_finite()) {
        return Err(err(format!("{place} POSITION: vertex {v} is not finite")));
    }
    let linear: Vec<Mat3> = (0..n).map(|v| Mat3::from_mat4(mat(v))).collect();
    // A mirroring transform flips the winding.
    let flip = Mat3::from_mat4(world).determinant() < 0.0;
    let triangles = read_triangles(prim, n, flip, buffers, place).map_err(err)?;
    let material = prim.material();
    let factor = material.pbr_metallic_roughness().base_color_factor();
    let colors = read_colors(prim, factor, n, buffers, place).map_err(err)?;
    let (surface, uv_set) = read_surface(&material, buffers, images, dir, source, place)?;
    let uvs: Vec<[f32; 2]> = match uv_set.and_then(|s| prim.get(&gltf::Semantic::TexCoords(s))) {
        Some(a) => {
            let t = read_floats(&a, 2, buffers, &format!("{place} TEXCOORD")).map_err(err)?;
            if t.len() != n * 2 {
                return Err(err(format!(
                    "{place} TEXCOORD: {} coordinates for {n} vertices",
                    t.len() / 2
                )));
            }
            t.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
        }
        None if surface.base_color.is_some() || surface.emissive_texture.is_some() => {
            return Err(err(format!(
                "{place}: the material has a texture but the primitive has no TEXCOORD_{}",
                uv_set.unwrap_or(0)
            )))
        }
        None => Vec::new(),
    };
    let targets = read_targets(prim, n, buffers, place).map_err(err)?;
    let name = m
        .name()
        .or(node.name())
        .map(str::to_string)
        .unwrap_or_else(|| format!("mesh{}", m.index()));
    let name = if m.primitives().len() > 1 {
        format!("{name}.{}", prim.index())
    } else {
        name
    };
    let surface = (surface.is_textured() || surface.normal_texture.is_some()).then_some(surface);
    Ok(Part {
        material: guess_material(&[
            &name,
            material.name().unwrap_or(""),
            node.name().unwrap_or(""),
        ]),
        name,
        mesh: m.index(),
        positions,
        linear,
        triangles,
        uvs,
        colors,
        surface,
        targets,
    })
}

/// Each vertex's rest transform: the node's `world` matrix (one, for every vertex), or the
/// `skin`'s joint matrices blended by `JOINTS_0`/`WEIGHTS_0`.
fn rest_matrices(
    prim: &gltf::Primitive,
    world: Mat4,
    skin: Option<&[Mat4]>,
    n: usize,
    buffers: &[Vec<u8>],
    place: &str,
) -> std::result::Result<Vec<Mat4>, String> {
    let (Some(joints), Some(ja), Some(wa)) = (
        skin,
        prim.get(&gltf::Semantic::Joints(0)),
        prim.get(&gltf::Semantic::Weights(0)),
    ) else {
        return Ok(vec![world; 1]);
    };
    let j = read_uints(&ja, 4, buffers, &format!("{place} JOINTS_0"))?;
    let w = read_floats(&wa, 4, buffers, &format!("{place} WEIGHTS_0"))?;
    if j.len() != n * 4 || w.len() != n * 4 {
        return Err(format!(
            "{place}: JOINTS_0/WEIGHTS_0 have {}/{} elements for {n} vertices",
            j.len() / 4,
            w.len() / 4
        ));
    }
    (0..n)
        .map(|v| {
            let mut sum = Mat4::ZERO;
            let mut total = 0.0;
            for k in 0..4 {
                let wt = w[v * 4 + k];
                if wt == 0.0 {
                    continue;
                }
                let joint = j[v * 4 + k] as usize;
                let jm = joints.get(joint).ok_or_else(|| {
                    format!(
                        "{place} JOINTS_0: vertex {v} names joint {joint}, the skin has {}",
                        joints.len()
                    )
                })?;
                sum += *jm * wt;
                total += wt;
            }
            Ok(if total > 0.0 {
                sum * (1.0 / total)
            } else {
                world
            })
        })
        .collect()
}

/// The primitive's triangles (its indices, or its vertices in order), each index checked
/// against the `n` vertices; degenerate triangles dropped, the winding reversed when `flip`.
fn read_triangles(
    prim: &gltf::Primitive,
    n: usize,
    flip: bool,
    buffers: &[Vec<u8>],
    place: &str,
) -> std::result::Result<Vec<[u32; 3]>, String> {
    let indices: Vec<u32> = match prim.indices() {
        Some(a) => read_uints(&a, 1, buffers, &format!("{place} indices"))?,
        None => (0..n as u32).collect(),
    };
    if indices.len() % 3 != 0 {
        return Err(format!(
            "{place} indices: {} indices is not a multiple of 3",
            indices.len()
        ));
    }
    let mut triangles = Vec::with_capacity(indices.len() / 3);
    for (t, c) in indices.chunks_exact(3).enumerate() {
        if let Some(&bad) = c.iter().find(|&&i| i as usize >= n) {
            return Err(format!(
                "{place} indices: triangle {t} names vertex {bad}, the primitive has {n}"
            ));
        }
        if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
            continue; // degenerate: drawn as nothing anyway
        }
        triangles.push(if flip {
            [c[0], c[2], c[1]]
        } else {
            [c[0], c[1], c[2]]
        });
    }
    Ok(triangles)
}

/// The vertex colours: `COLOR_0` (RGB or RGBA) times the base-colour factor, or the factor
/// for every vertex.
fn read_colors(
    prim: &gltf::Primitive,
    factor: [f32; 4],
    n: usize,
    buffers: &[Vec<u8>],
    place: &str,
) -> std::result::Result<Vec<[f32; 3]>, String> {
    let Some(a) = prim.get(&gltf::Semantic::Colors(0)) else {
        return Ok(vec![[factor[0], factor[1], factor[2]]; n]);
    };
    let k = match a.dimensions() {
        gltf::accessor::Dimensions::Vec4 => 4,
        _ => 3,
    };
    let c = read_floats(&a, k, buffers, &format!("{place} COLOR_0"))?;
    if c.len() != n * k {
        return Err(format!(
            "{place} COLOR_0: {} colours for {n} vertices",
            c.len() / k
        ));
    }
    Ok(c.chunks_exact(k)
        .map(|c| [c[0] * factor[0], c[1] * factor[1], c[2] * factor[2]])
        .collect())
}

/// The morph targets' position deltas (glTF units), by target index; a target without
/// positions moves nothing.
fn read_targets(
    prim: &gltf::Primitive,
    n: usize,
    buffers: &[Vec<u8>],
    place: &str,
) -> std::result::Result<Vec<Vec<Vec3>>, String> {
    let mut targets = Vec::new();
    for (k, t) in prim.morph_targets().enumerate() {
        match t.positions() {
            Some(a) => {
                let d = read_floats(&a, 3, buffers, &format!("{place} targets[{k}].POSITION"))?;
                if d.len() != n * 3 {
                    return Err(format!(
                        "{place} targets[{k}].POSITION: {} deltas for {n} vertices",
                        d.len() / 3
                    ));
                }
                targets.push(d.chunks_exact(3).map(Vec3::from_slice).collect());
            }
            None => targets.push(vec![Vec3::ZERO; n]),
        }
    }
    Ok(targets)
}

/// The [`Surface`] of a glTF material (base colour alpha, alpha mode, emission, textures and
/// the base colour's texture transform) and the texture-coordinate set it samples. Images are
/// decoded once per file (`images`).
pub(in crate::model::import) fn read_surface(
    material: &gltf::Material,
    buffers: &[Vec<u8>],
    images: &mut HashMap<usize, Arc<Texture>>,
    dir: Option<&Path>,
    source: &str,
    place: &str,
) -> Result<(Surface, Option<u32>)> {
    let err = |m: String| Error::parse(source, m);
    let pbr = material.pbr_metallic_roughness();
    let factor = pbr.base_color_factor();
    let mut surface = Surface {
        alpha: factor[3],
        alpha_mode: match material.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => {
                AlphaMode::Mask(material.alpha_cutoff().unwrap_or(0.5))
            }
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        },
        emissive: material
            .emissive_factor()
            .map(|e| e * material.emissive_strength().unwrap_or(1.0)),
        ..Surface::default()
    };
    let mut texture = |info_tex: gltf::Texture, what: &str| -> Result<Arc<Texture>> {
        let img = info_tex.source();
        if let Some(t) = images.get(&img.index()) {
            return Ok(t.clone());
        }
        let iplace = format!("{place} {what}: images[{}]", img.index());
        let bytes = match img.source() {
            gltf::image::Source::View { view, .. } => {
                let b = buffers.get(view.buffer().index()).ok_or_else(|| {
                    err(format!(
                        "{iplace}: buffer {} is missing",
                        view.buffer().index()
                    ))
                })?;
                view.offset()
                    .checked_add(view.length())
                    .and_then(|end| b.get(view.offset()..end))
                    .ok_or_else(|| {
                        err(format!(
                            "{iplace}: bufferViews[{}] goes past the end of its buffer",
                            view.index()
                        ))
                    })?
                    .to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => read_uri(uri, dir, source, &iplace)?,
        };
        let name = format!(
            "{source} images[{}]{}",
            img.index(),
            img.name().map(|n| format!(" `{n}`")).unwrap_or_default()
        );
        let t = Arc::new(decode_image(&bytes, &name).map_err(|e| err(format!("{iplace}: {e}")))?);
        images.insert(img.index(), t.clone());
        Ok(t)
    };
    let mut uv_set = None;
    if let Some(info) = pbr.base_color_texture() {
        surface.base_color = Some(texture(info.texture(), "base colour")?);
        uv_set = Some(info.tex_coord());
        if let Some(tt) = info.texture_transform() {
            surface.uv_transform =
                Surface::texture_transform(tt.offset(), tt.rotation(), tt.scale());
            if let Some(set) = tt.tex_coord() {
                uv_set = Some(set);
            }
        }
    }
    if let Some(info) = material.emissive_texture() {
        surface.emissive_texture = Some(texture(info.texture(), "emissive")?);
        uv_set.get_or_insert(info.tex_coord());
    }
    if let Some(info) = material.normal_texture() {
        surface.normal_texture = Some(texture(info.texture(), "normal")?);
    }
    Ok((surface, uv_set))
}
