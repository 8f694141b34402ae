//! glTF / VRM avatars: tiny files written by the tests, the sample avatar, hostile files.

use serde_json::json;

use super::*;
use crate::model::import::sample::{sample_avatar_glb, CHECKER_DARK};

/// A one-triangle glTF (a quad of two triangles, in metres) with a morph target `jawOpen`
/// moving vertex 0 down by 1 cm and a 2 × 2 PNG texture; `edit` changes the document or the
/// binary buffer before packing.
pub(super) fn tiny_glb(edit: impl FnOnce(&mut serde_json::Value, &mut Vec<u8>)) -> Vec<u8> {
    let mut bin = Vec::new();
    let f = |bin: &mut Vec<u8>, v: &[f32]| bin.extend(v.iter().flat_map(|x| x.to_le_bytes()));
    f(
        &mut bin,
        &[
            0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.01, 0.01, 0.0, 0.0, 0.01, 0.0,
        ],
    ); // 0..48
    bin.extend([0u16, 1, 2, 0, 2, 3].iter().flat_map(|i| i.to_le_bytes())); // 48..60
    f(
        &mut bin,
        &[0.0, -0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ); // 60..108
    f(&mut bin, &[0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0]); // 108..140
    let png = super::image::encode_png(
        2,
        2,
        &[
            255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 255,
        ],
    );
    let png_at = bin.len();
    bin.extend_from_slice(&png);
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let mut doc = json!({
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "translation": [0.0, 0.1, 0.0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 3}, "indices": 1,
            "material": 0, "targets": [{"POSITION": 2}]}], "extras": {"targetNames": ["jawOpen"]}}],
        "materials": [{"name": "face", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}},
            "alphaMode": "MASK", "alphaCutoff": 0.3}],
        "textures": [{"source": 0}],
        "images": [{"bufferView": 4, "mimeType": "image/png"}],
        "buffers": [{"byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 12},
            {"buffer": 0, "byteOffset": 60, "byteLength": 48},
            {"buffer": 0, "byteOffset": 108, "byteLength": 32},
            {"buffer": 0, "byteOffset": png_at, "byteLength": png.len()}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [0.0, 0.0, 0.0], "max": [0.01, 0.01, 0.0]},
            {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC2"}
        ]
    });
    edit(&mut doc, &mut bin);
    crate::model::file::pack_glb(&serde_json::to_vec(&doc).unwrap(), &bin)
}

pub(super) fn import_bytes(bytes: &[u8]) -> Result<(Model, ImportReport)> {
    import_gltf(
        bytes,
        "a.glb",
        None,
        &BlendshapeMapping::arkit(),
        &ImportOptions::gltf(),
    )
}

#[test]
fn a_tiny_gltf_imports_with_node_transform_units_morph_and_texture() {
    let (m, r) = import_bytes(&tiny_glb(|_, _| {})).unwrap();
    assert_eq!(m.meshes.len(), 1);
    let mesh = &m.meshes[0];
    assert_eq!(mesh.material, Material::Skin);
    // Metres to millimetres, the node's translation applied.
    let ys: Vec<f32> = mesh.positions.iter().map(|p| p.y).collect();
    assert!(
        ys.iter()
            .all(|y| (*y - 100.0).abs() < 1e-3 || (*y - 110.0).abs() < 1e-3),
        "{ys:?}"
    );
    let s = mesh.surface.as_ref().unwrap();
    let t = s.base_color.as_ref().unwrap();
    assert_eq!(
        (t.width, t.height, &t.rgba[..4]),
        (2, 2, &[255u8, 0, 0, 255][..])
    );
    assert_eq!(s.alpha_mode, AlphaMode::Mask(0.3));
    assert_eq!(mesh.uvs.len(), 4);
    // jaw_open ← 0.6 · jawOpen: vertex 0 moves 6 mm down at jaw_open = 1.
    let f = m
        .displacements
        .iter()
        .find(|d| m.parameters[d.param].name == "jaw_open")
        .unwrap();
    assert_eq!(f.vertices.len(), 1);
    assert!(
        (f.deltas[0] - Vec3::new(0.0, -6.0, 0.0)).length() < 1e-4,
        "{:?}",
        f.deltas
    );
    // Missing ARKit shapes are reported, not fatal.
    assert!(
        r.skipped_optional.iter().any(|s| s.contains("mouthPucker")),
        "{r}"
    );
    assert!(r.undriven.contains(&"lip_rounding".to_string()));
    assert!(r.textures[0].contains("2 × 2"), "{:?}", r.textures);
    let text = r.to_string();
    assert!(text.contains("alpha mask"), "{text}");
}

#[test]
fn the_sample_avatar_imports_as_the_default_head_with_its_morphs_and_texture() {
    let bytes = sample_avatar_glb().unwrap();
    let (m, r) = import_bytes(&bytes).unwrap();
    let head = Model::default_head();
    assert_eq!(m.meshes.len(), head.meshes.len(), "{r}");
    for (a, b) in m.meshes.iter().zip(&head.meshes) {
        assert_eq!((a.name.as_str(), a.material), (b.name.as_str(), b.material));
        assert_eq!(a.triangles.len(), b.triangles.len());
    }
    let skin = &m.meshes[0];
    let tex = skin
        .surface
        .as_ref()
        .and_then(|s| s.base_color.as_ref())
        .unwrap();
    assert!(
        tex.rgba.contains(&CHECKER_DARK),
        "the checker's grey is in the texture"
    );
    assert_eq!(skin.uvs.len(), skin.positions.len());
    for name in [
        "jawOpen",
        "mouthPucker",
        "mouthRollLower",
        "mouthUpperUpLeft",
    ] {
        assert!(r.shapes_used.iter().any(|s| s == name), "{name}: {r}");
    }
    assert!(r.shapes_unused.contains(&"tongueOut".to_string()), "{r}");
    // No mouthSmile shape: the expression channel `smile` is left out and reported.
    assert!(r.expression_missing.iter().any(|s| s == "smile"), "{r}");
    // The mouth found from the jaw morph lies on the default head's inner lips.
    for name in ["upper_lip_inner_mid", "lower_lip_inner_mid"] {
        let p = |model: &Model| {
            let v = model.landmark(name).unwrap();
            model.meshes[v.mesh].positions[v.vertex as usize]
        };
        let d = p(&m).distance(p(&head));
        assert!(
            d < 3.0,
            "{name}: {:?} vs the default head's {:?} ({d} mm)\n{r}",
            p(&m),
            p(&head)
        );
    }
    // Posed through the mapping, the avatar is the default head: jaw_open = 0.5 with lip
    // rounding, both parameters' fields made from the head's own deformation.
    let set = ["jaw_open=0.5", "lip_rounding=0.6", "lower_lip_depress=0.4"];
    let (pa, ph) = (
        m.params_from_settings(&set).unwrap(),
        head.params_from_settings(&set).unwrap(),
    );
    let (mut a, mut h) = (m.rest_pose(), head.rest_pose());
    m.deform(&pa, &mut a);
    head.deform(&ph, &mut h);
    // The import orders vertices by their first use in a triangle.
    let mut order = Vec::new();
    let mut seen = vec![false; head.meshes[0].positions.len()];
    for &v in head.meshes[0].triangles.iter().flatten() {
        if !std::mem::replace(&mut seen[v as usize], true) {
            order.push(v as usize);
        }
    }
    assert_eq!(order.len(), a.positions[0].len());
    let worst = order
        .iter()
        .enumerate()
        .map(|(k, &v)| a.positions[0][k].distance(h.positions[0][v]))
        .fold(0.0f32, f32::max);
    // The jaw is a rotation in the head and a linear morph in the avatar: they agree at 0
    // and 1, and within 1.5 mm between (the chord of the jaw's arc).
    assert!(worst < 1.5, "skin differs by up to {worst} mm");
    let ms = crate::measures::MeasureSet::new(&m);
    let open = ms.measure(&a);
    assert!(open.lip_aperture_mm > 3.0, "{open:?}");
    let rest = ms.measure(&m.rest_pose());
    assert!(rest.lip_aperture_mm < 0.5, "{rest:?}");
}

#[test]
fn hostile_gltf_files_are_errors_naming_the_file_and_the_place() {
    let good = tiny_glb(|_, _| {});
    let check = |bytes: &[u8], want: &str| {
        let e = import_bytes(bytes).unwrap_err().to_string();
        assert!(e.starts_with("a.glb"), "{e}");
        assert!(e.contains(want), "wanted `{want}` in: {e}");
    };
    // Every truncation is an error, never a panic.
    for n in (0..good.len()).step_by(7) {
        assert!(import_bytes(&good[..n]).is_err(), "{n} bytes");
    }
    check(&good[..good.len() - 8], "truncated");
    let mut bad = good.clone();
    bad[0] = b'x';
    check(&bad, "not a glTF file");
    // Corrupt bytes anywhere in the BIN chunk: an error or an import, never a panic.
    for at in (good.len() - 200..good.len()).step_by(3) {
        let mut b = good.clone();
        b[at] ^= 0xA5;
        let _ = import_bytes(&b);
    }
    check(
        &tiny_glb(|d, _| d["buffers"][0]["byteLength"] = json!(1u64 << 40)),
        "buffers[0]: declares 1099511627776 bytes",
    );
    check(
        &tiny_glb(|d, _| d["accessors"][0]["count"] = json!(1u64 << 30)),
        "POSITION has 1073741824 elements, more than",
    );
    check(
        &tiny_glb(|d, _| d["accessors"][0]["count"] = json!(1u64 << 20)),
        "do not fit in bufferViews[0]",
    );
    check(
        &tiny_glb(|d, _| d["bufferViews"][2]["byteOffset"] = json!(1000)),
        "goes past the end of buffer 0",
    );
    check(
        &tiny_glb(|d, _| d["buffers"][0] = json!({"byteLength": 10, "uri": "missing.bin"})),
        "buffers[0]: refers to the file `missing.bin`",
    );
    check(
        &tiny_glb(|d, _| d["meshes"][0]["primitives"][0]["indices"] = json!(9)),
        "glTF document",
    );
    check(
        &tiny_glb(|_, bin| bin[50] = 40), // index 2 → 40
        "triangle 0 names vertex 40, the primitive has 4",
    );
    check(
        &tiny_glb(|d, _| d["accessors"][1]["componentType"] = json!(5126)),
        "expected unsigned integers",
    );
    // A PNG declaring 100000 × 100000 texels is refused before decoding.
    let mut header = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
    header.extend_from_slice(&100_000u32.to_be_bytes());
    header.extend_from_slice(&100_000u32.to_be_bytes());
    header.extend_from_slice(&[8, 6, 0, 0, 0]);
    let crc = {
        // CRC-32 of the chunk type and data, as PNG requires.
        let mut c = 0xFFFF_FFFFu32;
        for &b in &header[12..] {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    };
    header.extend_from_slice(&crc.to_be_bytes());
    let e = super::image::decode_image(&header, "big.png").unwrap_err();
    assert!(e.contains("100000 × 100000"), "{e}");
    check(
        &tiny_glb(|d, bin| {
            let at = bin.len();
            bin.extend_from_slice(&header);
            while bin.len() % 4 != 0 {
                bin.push(0);
            }
            d["bufferViews"][4] =
                json!({"buffer": 0, "byteOffset": at, "byteLength": header.len()});
            d["buffers"][0]["byteLength"] = json!(bin.len());
        }),
        "images[0]",
    );
    check(
        &tiny_glb(|d, bin| {
            let at = bin.len();
            bin.extend_from_slice(b"GIF89a..");
            d["bufferViews"][4] = json!({"buffer": 0, "byteOffset": at, "byteLength": 8});
            d["buffers"][0]["byteLength"] = json!(bin.len());
        }),
        "not a PNG or JPEG image",
    );
    check(
        &tiny_glb(|d, _| d["nodes"] = json!([{"mesh": 0, "children": [0]}])),
        "reached twice",
    );
}

#[test]
fn vrm_blend_shape_groups_and_expressions_become_named_shapes() {
    // VRM 0.x: a group `JawOpen` (perfect-sync spelling) binding target 0 at weight 50 (of
    // 100); the avatar faces −z and is turned.
    let v0 = tiny_glb(|d, _| {
        d["meshes"][0]["extras"] = json!({});
        d["extensions"] = json!({"VRM": {"blendShapeMaster": {"blendShapeGroups": [
            {"name": "JawOpen", "presetName": "unknown", "binds": [{"mesh": 0, "index": 0, "weight": 50}]}
        ]}}});
    });
    let (m, r) = import_bytes(&v0).unwrap();
    let f = m
        .displacements
        .iter()
        .find(|d| m.parameters[d.param].name == "jaw_open")
        .unwrap();
    assert!((f.deltas[0].y + 3.0).abs() < 1e-4, "{:?} {r}", f.deltas);
    assert!(
        m.meshes[0].positions.iter().all(|p| p.x <= 1e-4),
        "turned about y"
    );
    assert!(r.notes.iter().any(|n| n.contains("VRM 0.x")), "{r}");
    // VRM 1.0: a custom expression `jawOpen` by node.
    let v1 = tiny_glb(|d, _| {
        d["meshes"][0]["extras"] = json!({});
        d["extensions"] = json!({"VRMC_vrm": {"expressions": {"custom": {
            "jawOpen": {"morphTargetBinds": [{"node": 0, "index": 0, "weight": 1.0}]}
        }}}});
    });
    let (m, _) = import_bytes(&v1).unwrap();
    let f = m
        .displacements
        .iter()
        .find(|d| m.parameters[d.param].name == "jaw_open")
        .unwrap();
    assert!((f.deltas[0].y + 6.0).abs() < 1e-4, "{:?}", f.deltas);
}

// ---- OBJ + MTL textures ----
