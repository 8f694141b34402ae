//! Import tests: synthetic OBJs for the rules and errors, and the ICT FaceKit head.

use std::path::PathBuf;

use super::*;
use crate::model::obj::parse_obj;
use crate::model::surface::{AlphaMode, Surface};
use crate::model::Material;

const QUAD: &str = "g face\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\ng teeth\nv 0 0 -1\nv 1 0 -1\nv 0 1 -1\nf 5 6 7\n";

fn shape(name: &str, text: &str) -> Shape {
    Shape {
        name: name.into(),
        source: format!("{name}.obj"),
        mesh: parse_obj(text, &format!("{name}.obj")).unwrap(),
    }
}

fn moved(dx: f32, dy: f32) -> String {
    format!("g face\nv 0 0 0\nv 1 0 0\nv {} {} 0\nv 0 1 0\nf 1 2 3 4\ng teeth\nv 0 0 -1\nv 1 0 -1\nv 0 1 -1\nf 5 6 7\n", 1.0 + dx, 1.0 + dy)
}

fn mapping(map: &str) -> BlendshapeMapping {
    BlendshapeMapping::from_json(
        &format!(r#"{{"format":"talkinghead-blendshape-mapping","version":1,"map":{map}}}"#),
        "map.json",
    )
    .unwrap()
}

#[test]
fn groups_become_meshes_and_sides_combine_linearly() {
    let base = parse_obj(QUAD, "n.obj").unwrap();
    let shapes = [
        shape("left", &moved(2.0, 0.1)),
        shape("right", &moved(-2.0, 0.1)),
        shape("open", &moved(0.0, -1.0)),
    ];
    let m = mapping(
        r#"{"jaw_shift":[{"shape":"left","side":"positive"},{"shape":"right","side":"negative"}],
            "jaw_open":[{"shape":["jawOpen","open"],"weight":0.5}]}"#,
    );
    let opts = ImportOptions {
        scale: 10.0,
        ..Default::default()
    };
    let (model, report) = import_head(&base, "n.obj", &shapes, &m, &opts).unwrap();
    assert_eq!(
        report.meshes,
        vec![("face".to_string(), 4, 2), ("teeth".to_string(), 3, 1)]
    );
    assert_eq!(model.meshes[1].material, Material::Teeth);
    let mut pose = model.rest_pose();
    let s = model.param_index("jaw_shift").unwrap();
    let o = model.param_index("jaw_open").unwrap();
    let mut p = model.neutral_values();
    p[s] = 1.0;
    model.deform(&p, &mut pose);
    // (P − N)/2 = x 20 mm; the symmetric y part (1 mm) is the reported residual.
    assert!(
        (pose.positions[0][2] - Vec3::new(30.0, 10.0, 0.0)).length() < 1e-5,
        "{:?}",
        pose.positions[0][2]
    );
    assert!((report.two_sided_residual[0].1 - 1.0).abs() < 1e-5);
    p[s] = -0.5;
    p[o] = 1.0;
    model.deform(&p, &mut pose);
    assert!(
        (pose.positions[0][2] - Vec3::new(0.0, 5.0, 0.0)).length() < 1e-5,
        "{:?}",
        pose.positions[0][2]
    );
    assert!(report.undriven.contains(&"tongue_tip_raise".to_string()));
    assert!(!report.tongue);
}

#[test]
fn bad_inputs_name_the_file_and_the_problem() {
    let base = parse_obj(QUAD, "n.obj").unwrap();
    let opts = ImportOptions::default();
    let m = mapping(r#"{"jaw_open":[{"shape":"open"}]}"#);
    // A blendshape with another vertex count.
    let short = shape("open", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n");
    let e = import_head(&base, "n.obj", &[short], &m, &opts)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("open.obj: ") && e.contains("3 vertices") && e.contains("n.obj has 7"),
        "{e}"
    );
    // Same count, other faces.
    let other = shape("open", &QUAD.replace("f 5 6 7", "f 5 7 6"));
    let e = import_head(&base, "n.obj", &[other], &m, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("triangle 2"), "{e}");
    // An unknown parameter.
    let bad = mapping(r#"{"jaw_opne":[{"shape":"open"}]}"#);
    let e = import_head(
        &base,
        "n.obj",
        &[shape("open", &moved(0.0, 1.0))],
        &bad,
        &opts,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("map.json: map.jaw_opne: unknown parameter") && e.contains("jaw_open,"),
        "{e}"
    );
    // A missing blendshape.
    let e = import_head(&base, "n.obj", &[], &m, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("map.jaw_open[0]: no blendshape `open`"), "{e}");
    // The negative side of a one-sided parameter.
    let neg = mapping(r#"{"jaw_open":[{"shape":"open","side":"negative"}]}"#);
    let e = import_head(
        &base,
        "n.obj",
        &[shape("open", &moved(0.0, 1.0))],
        &neg,
        &opts,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("never goes below 0"), "{e}");
    // A layout range past the mesh, and a face across two meshes.
    let lay = |json: &str| {
        MeshLayout::from_json(
            &format!(r#"{{"format":"talkinghead-mesh-layout","version":1,"meshes":{json}}}"#),
            "lay.json",
        )
        .unwrap()
    };
    let o = ImportOptions {
        layout: Some(lay(
            r#"[{"name":"a","material":"skin","vertices":[[0,9]]}]"#,
        )),
        ..Default::default()
    };
    let e = import_head(&base, "n.obj", &[], &mapping("{}"), &o)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("lay.json: mesh `a`: vertices range [0, 9] goes past"),
        "{e}"
    );
    let o = ImportOptions {
        layout: Some(lay(
            r#"[{"name":"a","material":"skin","vertices":[[0,2]]},{"name":"b","material":"teeth","vertices":[[3,6]]}]"#,
        )),
        ..Default::default()
    };
    let e = import_head(&base, "n.obj", &[], &mapping("{}"), &o)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("triangle 1 (face 0) of n.obj") && e.contains("`a`, `a`, `b`"),
        "{e}"
    );
    // Face ranges take whole polygons, copying shared vertices.
    let o = ImportOptions {
        layout: Some(lay(
            r#"[{"name":"a","material":"skin","faces":[[0,0]]},{"name":"b","material":"teeth","faces":[[1,1]]}]"#,
        )),
        ..Default::default()
    };
    let (_, r) = import_head(&base, "n.obj", &[], &mapping("{}"), &o).unwrap();
    assert_eq!(
        r.meshes,
        vec![("a".to_string(), 4, 2), ("b".to_string(), 3, 1)]
    );
    let e = MeshLayout::from_json(r#"{"format":"talkinghead-mesh-layout","version":1,"meshes":[{"name":"a","material":"skin","vertices":[[0,5]]},{"name":"b","material":"plastic","vertices":[[3,6]]}]}"#, "l.json").unwrap_err().to_string();
    assert!(e.contains("unknown material `plastic`"), "{e}");
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The ICT FaceKit head's folder in the project (the neutral and the 18 shapes the ARKit
/// mapping uses; see its SOURCE.md).
fn ict_facekit() -> PathBuf {
    repo().join("data/third_party/ict-facekit/FaceXModel")
}

/// The ICT FaceKit head (data/third_party/ict-facekit): imports with the shipped ARKit
/// mapping and layout, opens its jaw to a 15–25 mm incisor gap, exports to a valid .glb and
/// loads back. The data is part of the repository: the test fails, not skips, without it.
#[test]
fn imports_the_ict_facekit_head() {
    let dir = ict_facekit();
    assert!(dir.is_dir(), "{} is missing", dir.display());
    let layout = MeshLayout::read(&repo().join("data/ict-facekit-layout.json")).unwrap();
    let opts = ImportOptions {
        name: "ICT FaceKit".into(),
        scale: 10.0,
        layout: Some(layout),
        ..Default::default()
    };
    let t = std::time::Instant::now();
    let (model, report) = import_files(
        &dir.join("generic_neutral_mesh.obj.xz"),
        std::slice::from_ref(&dir),
        &BlendshapeMapping::arkit(),
        &opts,
    )
    .unwrap();
    println!(
        "ICT import in {:.1} s:\n{report}",
        t.elapsed().as_secs_f32()
    );
    assert_eq!(report.obj_vertices, 26_719);
    assert_eq!(
        model.vertex_count() + report.dropped.0,
        26_719 + report.shared
    );
    assert_eq!(report.shapes_used.len(), 18);
    assert!(
        report.shapes_unused.is_empty(),
        "{:?}",
        report.shapes_unused
    );
    assert_eq!(model.vertex_count(), 26_117);
    // The trimmed ICT head has mouthSmile_L/_R only: `smile` is the expression channel (group
    // expression), the other expression channels are left out and reported.
    let smile = &model.parameters[model.param_index("smile").unwrap()];
    assert_eq!(smile.group, crate::model::ParamGroup::Expression);
    assert!(!report.undriven.contains(&"smile".to_string()));
    for name in crate::model::EXPRESSION_PARAMETERS {
        if name != "smile" {
            assert!(model.param_index(name).is_err(), "{name}");
            assert!(
                report.expression_missing.contains(&name.to_string()),
                "{name}"
            );
        }
    }
    assert!(report.to_string().contains("expression channels left out"));
    for p in &crate::model::ARTICULATORY_PARAMETERS[..8] {
        assert!(
            !report.undriven.contains(&p.to_string()),
            "{p} moves nothing"
        );
    }
    // Incisor gap at jaw_open = 0 and 1.
    let gap = |open: f32| {
        let mut p = model.neutral_values();
        p[model.param_index("jaw_open").unwrap()] = open;
        let mut pose = model.rest_pose();
        model.deform(&p, &mut pose);
        let y = |name: &str, f: fn(f32, f32) -> f32, init: f32| {
            let r = model.region(name).unwrap();
            r.vertices
                .iter()
                .map(|&v| pose.positions[r.mesh][v as usize].y)
                .fold(init, f)
        };
        y("upper_central_incisors", f32::min, f32::MAX)
            - y("lower_central_incisors", f32::max, f32::MIN)
    };
    let (closed, open) = (gap(0.0), gap(1.0));
    println!("incisor gap: {closed:.1} mm closed, {open:.1} mm at jaw_open = 1");
    assert!(
        (15.0..=25.0).contains(&open),
        "incisor gap {open} mm at jaw_open = 1"
    );
    let bytes = crate::model::file::to_glb(&model).unwrap();
    let report = crate::model::file::tests::validate_with_khronos(&bytes, "ict");
    println!("{report}");
    let back = crate::model::file::from_glb(&bytes, "ict.glb").unwrap();
    let mut p = model.neutral_values();
    for (i, v) in p.iter_mut().enumerate() {
        *v = if i % 2 == 0 {
            0.7
        } else {
            -0.4f32.max(model.parameters[i].min)
        };
    }
    let (mut a, mut b) = (model.rest_pose(), back.rest_pose());
    model.deform(&p, &mut a);
    back.deform(&p, &mut b);
    assert_eq!(a.positions, b.positions);
}

/// Truncated and corrupted OBJ input (plain and xz-compressed) is an error naming the file,
/// never a panic.
#[test]
fn truncated_and_corrupted_objs_are_errors() {
    let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1/1/1 3/2/2 4/3/3\n";
    for cut in 0..text.len() {
        // Any prefix either parses or names the file and a line.
        if let Err(e) = parse_obj(&text[..cut], "cut.obj") {
            let e = e.to_string();
            assert!(e.starts_with("cut.obj: line "), "{e}");
        }
    }
    let e = parse_obj("v 0 0 0\nv 1 0 0\nf 1 2 9\n", "f.obj")
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 3") && e.contains("out of range"), "{e}");
    let xz = ict_facekit().join("jawOpen.obj.xz");
    let bytes = std::fs::read(&xz).unwrap();
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/tmp-import-test");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("broken-{}.obj.xz", std::process::id()));
    let mut s = 99u64;
    for k in 0..6 {
        let mut b = bytes[..bytes.len() * (k + 1) / 8].to_vec();
        if k % 2 == 1 {
            for _ in 0..8 {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let at = (s >> 33) as usize % b.len();
                b[at] ^= (s >> 20) as u8 | 1;
            }
        }
        std::fs::write(&path, &b).unwrap();
        let e = read_obj(&path).unwrap_err().to_string();
        assert!(e.contains("broken-") && e.contains("xz"), "{e}");
    }
    let _ = std::fs::remove_file(&path);
}

// ---- glTF / VRM avatars ----

use crate::model::import::sample::{sample_avatar_glb, CHECKER_DARK};
use serde_json::json;

/// A one-triangle glTF (a quad of two triangles, in metres) with a morph target `jawOpen`
/// moving vertex 0 down by 1 cm and a 2 × 2 PNG texture; `edit` changes the document or the
/// binary buffer before packing.
fn tiny_glb(edit: impl FnOnce(&mut serde_json::Value, &mut Vec<u8>)) -> Vec<u8> {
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

fn import_bytes(bytes: &[u8]) -> Result<(Model, ImportReport)> {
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

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("th-import-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A quad whose two triangles use two textured materials, with a UV seam on vertex 2 (two
/// `vt` for it), a blendshape moving vertex 2, and an MTL + PNGs written beside it.
#[test]
fn obj_textures_from_the_mtl_split_meshes_by_material_and_copy_seam_vertices() {
    let dir = temp_dir("mtl");
    let obj = "mtllib head.mtl\ng face\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n\
               vt 0 0\nvt 1 0\nvt 1 1\nvt 0.5 1\nvt 0 1\n\
               usemtl skin\nf 1/1 2/2 3/3\nusemtl iris\nf 1/1 3/4 4/5\n";
    std::fs::write(dir.join("n.obj"), obj).unwrap();
    std::fs::write(
        dir.join("jawOpen.obj"),
        "v 0 0 0\nv 1 0 0\nv 1 0.5 0\nv 0 1 0\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("head.mtl"),
        "newmtl skin\nKd 1 1 1\nmap_Kd -s 1 1 1 skin.png\nnewmtl iris\nmap_Kd iris.png\n",
    )
    .unwrap();
    let png = |c: [u8; 4]| super::image::encode_png(1, 1, &c);
    std::fs::write(dir.join("skin.png"), png([200, 150, 120, 255])).unwrap();
    std::fs::write(dir.join("iris.png"), png([40, 90, 200, 255])).unwrap();
    let m = mapping(r#"{"jaw_open":[{"shape":"jawOpen"}]}"#);
    let (model, report) = import_files(
        &dir.join("n.obj"),
        &[dir.join("jawOpen.obj")],
        &m,
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(model.meshes.len(), 2, "{report}");
    let (a, b) = (&model.meshes[0], &model.meshes[1]);
    assert_eq!((a.name.as_str(), b.name.as_str()), ("face", "face.iris"));
    let tex = |m: &Mesh| {
        m.surface
            .as_ref()
            .unwrap()
            .base_color
            .as_ref()
            .unwrap()
            .rgba
            .clone()
    };
    assert_eq!(tex(a), [200, 150, 120, 255]);
    assert_eq!(tex(b), [40, 90, 200, 255]);
    // OBJ's v runs up, glTF's (ours) down.
    assert_eq!(a.uvs, [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0]]);
    assert_eq!(b.uvs, [[0.0, 1.0], [0.5, 0.0], [0.0, 0.0]]);
    // Vertex 2 is in both meshes, and both copies move with jawOpen.
    let moved: Vec<(usize, Vec<u32>)> = model
        .displacements
        .iter()
        .map(|d| (d.mesh, d.vertices.clone()))
        .collect();
    assert_eq!(moved, [(0, vec![2]), (1, vec![1])], "{report}");
    assert!(
        report.to_string().contains("face.iris: base colour"),
        "{report}"
    );
    // A missing texture is reported, not fatal; a corrupt one is an error naming it.
    std::fs::remove_file(dir.join("iris.png")).unwrap();
    let (model, report) = import_files(
        &dir.join("n.obj"),
        &[dir.join("jawOpen.obj")],
        &m,
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(model.meshes.len(), 1);
    assert!(
        report
            .notes
            .iter()
            .any(|n| n.contains("iris.png is missing")),
        "{report}"
    );
    std::fs::write(dir.join("iris.png"), b"\x89PNG\r\n\x1a\nbroken").unwrap();
    let e = import_files(
        &dir.join("n.obj"),
        &[dir.join("jawOpen.obj")],
        &m,
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("head.mtl") && e.contains("material `iris`") && e.contains("PNG"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// ICT FaceKit's eyes get their textures when an MTL gives them (its textures are not in the
/// repository: a generated MTL and PNGs stand in), instead of the blank eye material.
#[test]
fn the_ict_facekit_eyes_are_textured_from_a_given_mtl() {
    let dir = temp_dir("ict-mtl");
    let png = |c: [u8; 4]| super::image::encode_png(2, 2, &c.repeat(4));
    std::fs::write(dir.join("sclera.png"), png([235, 230, 225, 255])).unwrap();
    std::fs::write(dir.join("iris.png"), png([60, 110, 40, 255])).unwrap();
    let mtl = dir.join("ict.mtl");
    std::fs::write(
        &mtl,
        "newmtl M_ScleraLeft\nmap_Kd sclera.png\nnewmtl M_ScleraRight\nmap_Kd sclera.png\n\
         newmtl M_IrisLeft\nmap_Kd iris.png\nnewmtl M_IrisRight\nmap_Kd iris.png\n",
    )
    .unwrap();
    let layout = MeshLayout::read(&repo().join("data/ict-facekit-layout.json")).unwrap();
    let opts = ImportOptions {
        scale: 10.0,
        layout: Some(layout),
        mtl: Some(mtl),
        ..Default::default()
    };
    let (model, report) = import_files(
        &ict_facekit().join("generic_neutral_mesh.obj.xz"),
        &[ict_facekit().join("jawOpen.obj.xz")],
        &mapping(r#"{"jaw_open":[{"shape":"jawOpen","weight":0.6}]}"#),
        &opts,
    )
    .unwrap();
    let eyes: Vec<&Mesh> = model
        .meshes
        .iter()
        .filter(|m| m.name.starts_with("eyes"))
        .collect();
    assert!(eyes.len() >= 2, "{report}");
    assert!(
        eyes.iter()
            .all(|m| m.is_textured() && m.uvs.len() == m.positions.len()),
        "{report}"
    );
    assert!(
        !model.meshes[0].is_textured(),
        "the skin has no texture in this MTL"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_imported_avatar_keeps_its_textures_through_a_talkinghead_glb() {
    let (m, _) = import_bytes(&tiny_glb(|_, _| {})).unwrap();
    let dir = temp_dir("roundtrip");
    let path = dir.join("a.glb");
    std::fs::write(&path, surfaces::to_glb_with_surfaces(&m).unwrap()).unwrap();
    let (back, report) = load_model_file(&path).unwrap();
    assert!(report.is_none(), "a talkinghead file is read, not imported");
    let (a, b) = (&m.meshes[0], &back.meshes[0]);
    assert_eq!(a.uvs, b.uvs);
    let (sa, sb) = (a.surface.as_ref().unwrap(), b.surface.as_ref().unwrap());
    assert_eq!(sa.alpha_mode, sb.alpha_mode);
    let rgba = |s: &Surface| s.base_color.as_ref().unwrap().rgba.clone();
    assert_eq!(rgba(sa), rgba(sb));
    assert_eq!(back.landmarks, m.landmarks);
    // A plain talkinghead file stays without textures.
    let plain = dir.join("plain.glb");
    crate::model::file::write_glb(&Model::default_head(), &plain).unwrap();
    let (head, _) = load_model_file(&plain).unwrap();
    assert!(head
        .meshes
        .iter()
        .all(|m| m.surface.is_none() && m.uvs.is_empty()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn jpeg_textures_decode() {
    let bytes = include_bytes!("../../../tests/data/blue-16x8.jpg");
    let t = super::image::decode_image(bytes, "blue.jpg").unwrap();
    assert_eq!((t.width, t.height, t.rgba.len()), (16, 8, 16 * 8 * 4));
    // #3366cc within the JPEG's rounding.
    for px in t.rgba.chunks_exact(4) {
        let d = |a: u8, b: u8| (a as i32 - b as i32).abs();
        assert!(
            d(px[0], 0x33) <= 6 && d(px[1], 0x66) <= 6 && d(px[2], 0xcc) <= 6 && px[3] == 255,
            "{px:?}"
        );
    }
    // Truncated: an error naming the image, not a panic.
    for n in [3, 20, 100, bytes.len() - 10] {
        let _ = super::image::decode_image(&bytes[..n], "blue.jpg");
    }
    assert!(super::image::decode_image(&bytes[..20], "blue.jpg")
        .unwrap_err()
        .contains("blue.jpg"));
}
