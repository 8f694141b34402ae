//! Round-trip, glTF-semantics, validator and corrupted-input tests of the model file.

use std::path::PathBuf;

use glam::{DMat4, DVec3, Mat4, Vec3};

use super::document::Glb;
use super::*;
use crate::model::*;

/// A closed UV sphere, counter-clockwise seen from outside.
fn sphere(c: Vec3, r: Vec3, rings: u32, segs: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut p = vec![c + Vec3::new(0.0, r.y, 0.0)];
    for i in 1..rings {
        let th = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segs {
            let ph = std::f32::consts::TAU * j as f32 / segs as f32;
            p.push(c + r * Vec3::new(th.sin() * ph.sin(), th.cos(), th.sin() * ph.cos()));
        }
    }
    p.push(c - Vec3::new(0.0, r.y, 0.0));
    let south = p.len() as u32 - 1;
    let at = |i: u32, j: u32| 1 + (i - 1) * segs + j % segs;
    let mut t = Vec::new();
    for j in 0..segs {
        t.push([0, at(1, j), at(1, j + 1)]);
        t.push([south, at(rings - 1, j + 1), at(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            let (a, b, c2, d) = (at(i, j), at(i, j + 1), at(i + 1, j), at(i + 1, j + 1));
            t.push([a, c2, b]);
            t.push([b, c2, d]);
        }
    }
    (p, t)
}

/// A small synthetic head: skin with colours, lower teeth, a tongue, an eye; two displacement
/// fields, a jaw (rotation + translations) and three overlapping joints (five influences on
/// some vertices, so two JOINTS/WEIGHTS sets), landmarks, a region, a marker and a tongue.
pub(crate) fn synthetic_model() -> Model {
    let parameters = standard_parameters();
    let meshes = synthetic_meshes();
    let lower: Vec<u32> = (0..meshes[0].positions.len() as u32)
        .filter(|&v| meshes[0].positions[v as usize].y < -20.0)
        .collect();
    let front: Vec<u32> = lower
        .iter()
        .copied()
        .filter(|&v| meshes[0].positions[v as usize].z > 40.0)
        .collect();
    let displacements = synthetic_fields(&parameters, &meshes, &front);
    let joints = synthetic_joints(&parameters, &meshes, &lower, &front);
    let mut model = Model {
        name: "synthetic".into(),
        parameters,
        meshes,
        displacements,
        joints,
        landmarks: vec![Landmark {
            name: "chin".into(),
            at: VertexRef {
                mesh: 0,
                vertex: front[0],
            },
        }],
        regions: vec![Region {
            name: "lower_face".into(),
            mesh: 0,
            vertices: lower.clone(),
        }],
        markers: Vec::new(),
        tongue: Some(TongueInfo {
            mesh: 2,
            root_vertex: 0,
        }),
    };
    let pose = model.rest_pose();
    let p = pose.positions[0][front[1] as usize] + Vec3::new(0.5, 0.2, 1.0);
    let tri = model.meshes[0].triangles[front.len()];
    let mk = VirtualMarker::fit("lip_marker", &model, &pose, 0, tri, p).unwrap();
    model.markers.push(mk);
    model.validate().unwrap();
    model
}

/// The synthetic head's meshes: skin with colours, lower teeth, a tongue, an eye.
fn synthetic_meshes() -> Vec<Mesh> {
    let (skin_p, skin_t) = sphere(
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(75.0, 110.0, 90.0),
        14,
        20,
    );
    let mut skin = Mesh::new("skin", Material::Skin, skin_p, skin_t);
    skin.colors = (0..skin.positions.len())
        .map(|i| [0.8, 0.5 + (i % 7) as f32 * 0.05, 0.4])
        .collect();
    let (teeth_p, teeth_t) = sphere(
        Vec3::new(0.0, -35.0, 60.0),
        Vec3::new(20.0, 5.0, 10.0),
        4,
        8,
    );
    let (tongue_p, tongue_t) = sphere(
        Vec3::new(0.0, -30.0, 35.0),
        Vec3::new(20.0, 12.0, 30.0),
        8,
        12,
    );
    let (eye_p, eye_t) = sphere(Vec3::new(32.0, 35.0, 70.0), Vec3::splat(12.0), 6, 8);
    vec![
        skin,
        Mesh::new("lower_teeth", Material::Teeth, teeth_p, teeth_t),
        Mesh::new("tongue", Material::Tongue, tongue_p, tongue_t),
        Mesh::new("eye_left", Material::Eye, eye_p, eye_t),
    ]
}

/// Two displacement fields (the lips' `front` vertices of the skin, every third tongue
/// vertex) and an empty one.
fn synthetic_fields(
    parameters: &[Parameter],
    meshes: &[Mesh],
    front: &[u32],
) -> Vec<DisplacementField> {
    let pi = |n: &str| parameters.iter().position(|p| p.name == n).unwrap();
    let all = |m: usize| (0..meshes[m].positions.len() as u32).collect::<Vec<_>>();
    vec![
        DisplacementField {
            name: "lip_rounding".into(),
            param: pi("lip_rounding"),
            mesh: 0,
            deltas: front
                .iter()
                .map(|&v| Vec3::new(0.0, 0.5, 4.0 + v as f32 * 0.01))
                .collect(),
            vertices: front.to_vec(),
        },
        DisplacementField {
            name: "tongue_tip_raise".into(),
            param: pi("tongue_tip_raise"),
            mesh: 2,
            vertices: all(2).into_iter().filter(|v| v % 3 == 0).collect(),
            deltas: all(2)
                .into_iter()
                .filter(|v| v % 3 == 0)
                .map(|v| Vec3::new(0.0, 3.0, -(v as f32) * 0.02))
                .collect(),
        },
        DisplacementField {
            name: "empty".into(),
            param: pi("upper_lip_raise"),
            mesh: 0,
            vertices: vec![],
            deltas: vec![],
        },
    ]
}

/// The jaw (a rotation, a translation, a second rotation) over the `lower` skin, the teeth
/// and the tongue, and three lip joints over the `front` skin (one a child of the jaw).
fn synthetic_joints(
    parameters: &[Parameter],
    meshes: &[Mesh],
    lower: &[u32],
    front: &[u32],
) -> Vec<Joint> {
    let pi = |n: &str| parameters.iter().position(|p| p.name == n).unwrap();
    let all = |m: usize| (0..meshes[m].positions.len() as u32).collect::<Vec<_>>();
    let w = |verts: &[u32], f: f32| {
        verts
            .iter()
            .map(|&v| f * (0.5 + (v % 5) as f32 * 0.1))
            .collect()
    };
    let jaw = Joint {
        name: "jaw".into(),
        parent: None,
        motions: vec![
            Motion::Rotation {
                param: pi("jaw_open"),
                pivot: Vec3::new(0.0, 10.0, -10.0),
                axis: Vec3::X,
                radians_per_unit: 0.25,
            },
            Motion::Translation {
                param: pi("jaw_thrust"),
                mm_per_unit: Vec3::new(0.0, 0.0, 4.0),
            },
            Motion::Rotation {
                param: pi("jaw_shift"),
                pivot: Vec3::new(0.0, 10.0, -60.0),
                axis: Vec3::Y,
                radians_per_unit: 0.05,
            },
        ],
        weights: vec![
            JointWeights {
                mesh: 0,
                vertices: lower.to_vec(),
                weights: w(lower, 0.5),
            },
            JointWeights {
                mesh: 1,
                vertices: all(1),
                weights: vec![1.0; meshes[1].positions.len()],
            },
            JointWeights {
                mesh: 2,
                vertices: all(2),
                weights: vec![1.0; meshes[2].positions.len()],
            },
        ],
    };
    let extra = |name: &str, p: &str, t: Vec3| Joint {
        name: name.into(),
        parent: None,
        motions: vec![Motion::Translation {
            param: pi(p),
            mm_per_unit: t,
        }],
        weights: vec![JointWeights {
            mesh: 0,
            vertices: front.to_vec(),
            weights: w(front, 0.1),
        }],
    };
    vec![
        jaw,
        extra("lip_a", "upper_lip_retract", Vec3::new(0.0, 0.0, -3.0)),
        extra("lip_b", "lower_lip_depress", Vec3::new(0.0, -3.0, 0.0)),
        // A child of the jaw: the node hierarchy (G = G_jaw · M) goes through the file too.
        Joint {
            parent: Some(0),
            ..extra("lip_c", "lower_lip_retract", Vec3::new(1.0, 0.0, -2.0))
        },
    ]
}

/// Deterministic pseudo-random parameter vectors over the hard limits.
fn random_params(model: &Model, seed: u64) -> Vec<f32> {
    let mut rng = crate::behaviour::rng::Rng::new(seed, 0, 0);
    model
        .parameters
        .iter()
        .map(|p| rng.range(f64::from(p.hard_min), f64::from(p.hard_max)) as f32)
        .collect()
}

/// The largest vertex difference between `a` and `b` posed at `params`, millimetres.
fn max_pose_error(a: &Model, b: &Model, params: &[f32]) -> f32 {
    let (mut pa, mut pb) = (a.rest_pose(), b.rest_pose());
    a.deform(params, &mut pa);
    b.deform(params, &mut pb);
    pa.positions
        .iter()
        .flatten()
        .zip(pb.positions.iter().flatten())
        .map(|(x, y)| (*x - *y).abs().max_element())
        .fold(0.0, f32::max)
}

#[test]
fn export_load_deform_reproduces_vertices() {
    let model = synthetic_model();
    let bytes = to_glb(&model).unwrap();
    let back = from_glb(&bytes, "synthetic.glb").unwrap();
    assert_eq!(back.parameters, model.parameters);
    assert_eq!(back.landmarks, model.landmarks);
    assert_eq!(back.regions, model.regions);
    assert_eq!(back.markers, model.markers);
    assert_eq!(back.tongue, model.tongue);
    assert_eq!(back.meshes, model.meshes);
    let mut worst = 0.0f32;
    for seed in 0..50 {
        worst = worst.max(max_pose_error(&model, &back, &random_params(&model, seed)));
    }
    println!("synthetic round trip: max vertex error {worst:e} mm over 50 random poses");
    assert!(worst <= 1e-5, "round trip moved a vertex by {worst} mm");
}

/// Evaluates the file as a glTF viewer would: morph targets weighted by the bound parameters,
/// then skinning with the node hierarchy, the inverse bind matrices and JOINTS/WEIGHTS, each
/// joint node posed as `T(−p_parent) · M_j(params) · T(p_parent) · rest_local`, where `p_parent`
/// is the parent joint node's rest translation in the head frame (zero for a root joint; what
/// docs/model-format.md prescribes). In metres, f64.
fn gltf_semantics_pose(bytes: &[u8], model: &Model, params: &[f32]) -> Vec<Vec<DVec3>> {
    let g = Glb::parse(bytes, "t.glb").unwrap();
    let x = g.extras().unwrap();
    let nodes = &g.doc.nodes;
    let mut parent = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        for &c in &n.children {
            parent[c] = Some(i);
        }
    }
    let mut posed_local: Vec<DMat4> = nodes.iter().map(|n| n.local().as_dmat4()).collect();
    for (k, ji) in x.joints.iter().enumerate() {
        let m = Mat4::from(model.joints[k].transform(params)).as_dmat4();
        let pp = model.joints[k].parent.map_or(Vec3::ZERO, |p| {
            super::write::joint_pivot(model, &model.joints[p])
        });
        let t = DMat4::from_translation(pp.as_dvec3());
        posed_local[ji.node] = t.inverse() * m * t * posed_local[ji.node];
    }
    let global = |mut n: usize| {
        let mut m = posed_local[n];
        while let Some(p) = parent[n] {
            m = posed_local[p] * m;
            n = p;
        }
        m
    };
    let mut out = Vec::new();
    for (ni, node) in nodes.iter().enumerate() {
        let Some(mi) = node.mesh else { continue };
        let prim = &g.doc.meshes[mi].primitives[0];
        let pos = g
            .read_f32(prim.attributes["POSITION"], "VEC3", "p")
            .unwrap();
        let mut v: Vec<DVec3> = pos
            .chunks(3)
            .map(|c| DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64))
            .collect();
        for mt in x.morph_targets.iter().filter(|t| t.mesh == mi) {
            let w = (mt.gain * params[model.param_index(&mt.parameter).unwrap()]) as f64;
            let d = g
                .read_f32(prim.targets[mt.target]["POSITION"], "VEC3", "t")
                .unwrap();
            for (vi, c) in d.chunks(3).enumerate() {
                v[vi] += DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * w;
            }
        }
        let res: Vec<DVec3> = match node.skin {
            None => v.iter().map(|p| global(ni).transform_point3(*p)).collect(),
            Some(s) => {
                let skin = &g.doc.skins[s];
                let ibm = g
                    .read_f32(skin.inverse_bind_matrices.unwrap(), "MAT4", "ibm")
                    .unwrap();
                let mats: Vec<DMat4> = skin
                    .joints
                    .iter()
                    .enumerate()
                    .map(|(k, &jn)| {
                        let ibm = Mat4::from_cols_slice(&ibm[16 * k..16 * k + 16]).as_dmat4();
                        global(jn) * ibm
                    })
                    .collect();
                let mut acc = vec![DVec3::ZERO; v.len()];
                let mut sums = vec![0.0f64; v.len()];
                for (_, ja, wa) in prim.skin_sets() {
                    let js = g.read_uint(ja, "VEC4", "j").unwrap();
                    let ws = g.read_f32(wa, "VEC4", "w").unwrap();
                    for i in 0..js.len() {
                        let vi = i / 4;
                        acc[vi] += mats[js[i] as usize].transform_point3(v[vi]) * ws[i] as f64;
                        sums[vi] += ws[i] as f64;
                    }
                }
                assert!(
                    sums.iter().all(|s| (s - 1.0).abs() < 1e-6),
                    "weights do not sum to 1"
                );
                acc
            }
        };
        out.push((mi, res));
    }
    out.sort_by_key(|(mi, _)| *mi);
    out.into_iter().map(|(_, r)| r).collect()
}

/// The file, read as plain glTF (nodes, skin, morph targets), poses like the model, in metres.
pub(crate) fn check_gltf_semantics(model: &Model, seeds: std::ops::Range<u64>) -> f64 {
    let bytes = to_glb(model).unwrap();
    let mut worst = 0.0f64;
    for seed in seeds {
        let params = random_params(model, seed);
        let mut pose = model.rest_pose();
        model.deform(&params, &mut pose);
        let clamped = pose.params.clone();
        let g = gltf_semantics_pose(&bytes, model, &clamped);
        for (mi, verts) in g.iter().enumerate() {
            for (vi, p) in verts.iter().enumerate() {
                let e = (*p * 1000.0 - pose.positions[mi][vi].as_dvec3())
                    .abs()
                    .max_element();
                worst = worst.max(e);
            }
        }
    }
    worst
}

#[test]
fn the_file_read_as_plain_gltf_poses_in_metres() {
    let worst = check_gltf_semantics(&synthetic_model(), 0..20);
    println!("synthetic, read as plain glTF: max vertex error {worst:e} mm over 20 poses");
    // f32 vertex data around 100 mm carries about 1e-5 mm of rounding per operation.
    assert!(
        worst < 1e-4,
        "glTF skinning differs from the model by {worst} mm"
    );
}

/// Runs the Khronos glTF validator on `bytes`; panics (fails the test) when node or the
/// validator is missing or the report has errors.
pub(crate) fn validate_with_khronos(bytes: &[u8], name: &str) -> String {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = root.join("target").join("tmp-gltf-validate");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{name}-{}.glb", std::process::id()));
    std::fs::write(&file, bytes).unwrap();
    let out = std::process::Command::new("node")
        .arg(root.join("scripts").join("validate-gltf.mjs"))
        .arg(&file)
        .output()
        .expect("node is required for the glTF validator test (run scripts/install-deps.sh)");
    let _ = std::fs::remove_file(&file);
    let report = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "glTF validator failed:\n{report}");
    report
}

#[test]
fn khronos_validator_accepts_the_synthetic_model() {
    let report = validate_with_khronos(&to_glb(&synthetic_model()).unwrap(), "synthetic");
    println!("{report}");
    assert!(report.contains(" 0 errors"), "{report}");
}

#[test]
fn khronos_validator_accepts_the_default_head() {
    let head = Model::default_head();
    let report = validate_with_khronos(&to_glb(&head).unwrap(), "default-head");
    assert!(report.contains(" 0 errors"), "{report}");
    let back = from_glb(&to_glb(&head).unwrap(), "default-head.glb").unwrap();
    let mut worst = 0.0f32;
    for seed in 0..10 {
        worst = worst.max(max_pose_error(&head, &back, &random_params(&head, seed)));
    }
    assert!(
        worst <= 1e-5,
        "default head round trip moved a vertex by {worst} mm"
    );
    let semantic = check_gltf_semantics(&head, 0..3);
    println!(
        "default head ({} vertices): round trip {worst:e} mm, read as plain glTF {semantic:e} mm\n{report}",
        head.vertex_count()
    );
    assert!(
        semantic < 1e-4,
        "default head: glTF skinning differs by {semantic} mm"
    );
}

#[test]
fn truncated_and_corrupted_files_give_errors_not_panics() {
    let bytes = to_glb(&synthetic_model()).unwrap();
    // Truncations: every prefix near the start, then a spread over the file.
    let mut cuts: Vec<usize> = (0..64).collect();
    cuts.extend((1..200).map(|k| k * bytes.len() / 200));
    for cut in cuts {
        let err = from_glb(&bytes[..cut], "cut.glb").unwrap_err().to_string();
        assert!(err.starts_with("cut.glb: "), "{err}");
    }
    // A truncated file whose header was patched to its new length fails on the chunk or data.
    let mut short = bytes[..bytes.len() - 100].to_vec();
    let n = short.len() as u32;
    short[8..12].copy_from_slice(&n.to_le_bytes());
    let err = from_glb(&short, "patched.glb").unwrap_err().to_string();
    assert!(err.contains("chunk"), "{err}");
    // Random byte corruption anywhere: an error or a (differently shaped) model, never a panic.
    let mut s = 12345u64;
    let mut errors = 0;
    for _ in 0..400 {
        let mut c = bytes.clone();
        for _ in 0..4 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let at = 12 + (s >> 33) as usize % (c.len() - 12);
            c[at] = (s >> 13) as u8;
        }
        if let Err(e) = from_glb(&c, "bad.glb") {
            assert!(e.to_string().starts_with("bad.glb: "), "{e}");
            errors += 1;
        }
    }
    assert!(errors > 0);
    // Targeted edits of the JSON chunk.
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = std::str::from_utf8(&bytes[20..20 + json_len]).unwrap();
    let edits: [(&str, &str, &str); 5] = [
        ("\"count\":", "\"count\":99999999", "accessor"),
        ("\"byteOffset\":", "\"byteOffset\":9999999", "bufferView"),
        ("\"version\":1", "\"version\":7", "version"),
        (
            "\"parameter\":\"lip_rounding\"",
            "\"parameter\":\"nope\"",
            "nope",
        ),
        ("\"POSITION\":", "\"POSITION\":999,\"X\":", "accessor 999"),
    ];
    for (from, to, expect) in edits {
        let edited = json.replacen(from, to, 1);
        assert_ne!(edited, json, "edit `{from}` did not apply");
        let glb = super::glb::pack(edited.as_bytes(), super::glb::unpack(&bytes).unwrap().1);
        let err = from_glb(&glb, "edit.glb").unwrap_err().to_string();
        assert!(err.contains(expect), "edit `{to}`: {err}");
    }
    let err = from_glb(b"hello world, this is not a glb", "text.glb")
        .unwrap_err()
        .to_string();
    assert!(err.contains("magic"), "{err}");
}
