//! Import tests: synthetic OBJs for the rules and errors, and the ICT FaceKit head.

use std::path::PathBuf;

use glam::Vec3;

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

/// A folder of the test's own under the temporary directory, emptied.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("th-import-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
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

mod gltf;
mod textures;
