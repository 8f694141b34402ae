//! OBJ + MTL textures, and textures kept through a talkinghead GLB.

use super::gltf::{import_bytes, tiny_glb};
use super::*;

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
    // The same files imported again after each change to the textures.
    let import = || {
        import_files(
            &dir.join("n.obj"),
            &[dir.join("jawOpen.obj")],
            &m,
            &ImportOptions::default(),
        )
    };
    let (model, report) = import().unwrap();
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
    let (model, report) = import().unwrap();
    assert_eq!(model.meshes.len(), 1);
    assert!(
        report
            .notes
            .iter()
            .any(|n| n.contains("iris.png is missing")),
        "{report}"
    );
    std::fs::write(dir.join("iris.png"), b"\x89PNG\r\n\x1a\nbroken").unwrap();
    let e = import().unwrap_err().to_string();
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
    let bytes = include_bytes!("../../../../tests/data/blue-16x8.jpg");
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
