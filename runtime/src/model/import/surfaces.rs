//! Textures in talkinghead model files: [`add_surfaces`] puts the texture coordinates and
//! textured materials of a model's meshes into the `.glb` that `model::file` wrote (as glTF
//! does: `TEXCOORD_0`, `baseColorTexture`, `emissiveTexture`, `normalTexture`, `alphaMode`,
//! PNG images in buffer views; a texture transform is baked into the coordinates), and
//! [`read_surfaces`] reads them back onto a model loaded from such a file. So an imported
//! avatar keeps its textures through `model import` and `--model`.

use std::collections::HashMap;
use std::sync::Arc;

use serde_json::{json, Value};

use super::accessor::read_floats;
use super::avatar::{load_buffers, read_surface};
use super::image::encode_png;
use crate::error::{Error, Result};
use crate::model::surface::{AlphaMode, Texture, IDENTITY_UV};
use crate::model::Model;

/// Adds the textures of `model` to `glb`, the bytes `model::file::to_glb` made of it.
pub fn add_surfaces(glb: Vec<u8>, model: &Model) -> Result<Vec<u8>> {
    if model
        .meshes
        .iter()
        .all(|m| m.uvs.is_empty() && m.surface.is_none())
    {
        return Ok(glb);
    }
    let bad = |m: String| Error::Model(format!("writing textures: {m}"));
    let (json, bin) = crate::model::file::unpack_glb(&glb).map_err(bad)?;
    let mut doc: Value = serde_json::from_str(json).map_err(|e| bad(e.to_string()))?;
    let mut bin = bin.to_vec();
    let mut views = doc["bufferViews"].as_array().cloned().unwrap_or_default();
    let mut accessors = doc["accessors"].as_array().cloned().unwrap_or_default();
    let mut view = |bin: &mut Vec<u8>, data: &[u8]| {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()}));
        bin.extend_from_slice(data);
        views.len() - 1
    };
    let mut images: Vec<Value> = Vec::new();
    let mut image_of: HashMap<*const Texture, usize> = HashMap::new();
    let mut texture = |bin: &mut Vec<u8>,
                       view: &mut dyn FnMut(&mut Vec<u8>, &[u8]) -> usize,
                       t: &Arc<Texture>| {
        *image_of.entry(Arc::as_ptr(t)).or_insert_with(|| {
            let v = view(bin, &encode_png(t.width, t.height, &t.rgba));
            images.push(json!({"bufferView": v, "mimeType": "image/png"}));
            images.len() - 1
        })
    };
    for (mi, mesh) in model.meshes.iter().enumerate() {
        let transform = mesh
            .surface
            .as_ref()
            .map_or(IDENTITY_UV, |s| s.uv_transform);
        if !mesh.uvs.is_empty() {
            let bytes: Vec<u8> = mesh
                .uvs
                .iter()
                .flat_map(|t| {
                    let r = |row: [f32; 3]| row[0] * t[0] + row[1] * t[1] + row[2];
                    [r(transform[0]), r(transform[1])]
                })
                .flat_map(f32::to_le_bytes)
                .collect();
            let v = view(&mut bin, &bytes);
            accessors.push(json!({
                "bufferView": v, "componentType": 5126, "count": mesh.uvs.len(), "type": "VEC2"
            }));
            doc["meshes"][mi]["primitives"][0]["attributes"]["TEXCOORD_0"] =
                json!(accessors.len() - 1);
        }
        let Some(s) = &mesh.surface else { continue };
        let m = &mut doc["materials"][mi];
        m["pbrMetallicRoughness"]["baseColorFactor"][3] = json!(s.alpha);
        if let Some(t) = &s.base_color {
            let i = texture(&mut bin, &mut view, t);
            m["pbrMetallicRoughness"]["baseColorTexture"] = json!({ "index": i });
        }
        if let Some(t) = &s.emissive_texture {
            let i = texture(&mut bin, &mut view, t);
            m["emissiveTexture"] = json!({ "index": i });
        }
        if s.emissive != [0.0; 3] || s.emissive_texture.is_some() {
            m["emissiveFactor"] = json!(s.emissive.map(|e| e.min(1.0)));
        }
        if let Some(t) = &s.normal_texture {
            let i = texture(&mut bin, &mut view, t);
            m["normalTexture"] = json!({ "index": i });
        }
        match s.alpha_mode {
            AlphaMode::Opaque => {}
            AlphaMode::Mask(c) => {
                m["alphaMode"] = json!("MASK");
                m["alphaCutoff"] = json!(c);
            }
            AlphaMode::Blend => m["alphaMode"] = json!("BLEND"),
        }
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    if !images.is_empty() {
        doc["textures"] = json!((0..images.len())
            .map(|i| json!({ "source": i }))
            .collect::<Vec<_>>());
        doc["images"] = json!(images);
    }
    doc["bufferViews"] = json!(views);
    doc["accessors"] = json!(accessors);
    doc["buffers"] = json!([{ "byteLength": bin.len() }]);
    let text = serde_json::to_vec(&doc).map_err(|e| bad(e.to_string()))?;
    Ok(crate::model::file::pack_glb(&text, &bin))
}

/// The `.glb` bytes of `model` with its textures: `model::file::to_glb` plus [`add_surfaces`].
pub fn to_glb_with_surfaces(model: &Model) -> Result<Vec<u8>> {
    add_surfaces(crate::model::file::to_glb(model)?, model)
}

/// Reads the texture coordinates and textured materials of a talkinghead `.glb` (mesh `i`
/// of the model is glTF mesh `i`) onto `model`. `source` names the file in errors.
pub fn read_surfaces(model: &mut Model, bytes: &[u8], source: &str) -> Result<()> {
    let err = |m: String| Error::parse(source, m);
    let (json, bin) = crate::model::file::unpack_glb(bytes).map_err(err)?;
    let doc = gltf::Gltf::from_slice(json.as_bytes())
        .map_err(|e| err(format!("glTF document: {e}")))?
        .document;
    let buffers = load_buffers(&doc, Some(bin), None, source)?;
    let mut images = HashMap::new();
    for (mesh, gm) in model.meshes.iter_mut().zip(doc.meshes()) {
        let Some(prim) = gm.primitives().next() else {
            continue;
        };
        let place = format!("meshes[{}].primitives[0]", gm.index());
        let (surface, set) = read_surface(
            &prim.material(),
            &buffers,
            &mut images,
            None,
            source,
            &place,
        )?;
        if let Some(a) = prim.get(&gltf::Semantic::TexCoords(set.unwrap_or(0))) {
            let t = read_floats(&a, 2, &buffers, &format!("{place} TEXCOORD")).map_err(err)?;
            if t.len() != mesh.positions.len() * 2 {
                return Err(err(format!(
                    "{place} TEXCOORD: {} coordinates for {} vertices",
                    t.len() / 2,
                    mesh.positions.len()
                )));
            }
            mesh.uvs = t.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        }
        if surface.is_textured() || surface.normal_texture.is_some() {
            if mesh.uvs.is_empty()
                && (surface.base_color.is_some() || surface.emissive_texture.is_some())
            {
                return Err(err(format!("{place}: a texture but no TEXCOORD")));
            }
            mesh.surface = Some(surface);
        }
    }
    model.validate()
}
