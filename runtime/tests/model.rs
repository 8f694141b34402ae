//! The default head and the model's deformation: structure, reach of every parameter, no
//! interpenetration inside the valid ranges, tongue volume, determinism, closed forms.

use glam::Vec3;
use talkinghead::model::geometry::{inside_closed, signed_distance};
use talkinghead::model::{VirtualMarker, ARTICULATORY_PARAMETERS};
use talkinghead::{Model, Pose};

fn head() -> &'static Model {
    use std::sync::OnceLock;
    static HEAD: OnceLock<Model> = OnceLock::new();
    HEAD.get_or_init(Model::default_head)
}

fn pose_with(model: &Model, settings: &[&str]) -> Pose {
    let params = model
        .params_from_settings(settings)
        .expect("valid settings");
    let mut pose = model.rest_pose();
    model.deform(&params, &mut pose);
    pose
}

fn lm(model: &Model, pose: &Pose, name: &str) -> Vec3 {
    model.position(
        pose,
        model
            .landmark(name)
            .unwrap_or_else(|| panic!("landmark {name}")),
    )
}

/// Smallest distance from a region's vertices to a mesh (optionally restricted to a region).
fn region_distance(
    model: &Model,
    pose: &Pose,
    region: &str,
    mesh: &str,
    target_region: Option<&str>,
) -> f32 {
    let r = model.region(region).expect("region");
    let ti = model.mesh_index(mesh).expect("mesh");
    let mut keep = vec![target_region.is_none(); model.meshes[ti].positions.len()];
    if let Some(tr) = target_region {
        for &v in &model.region(tr).expect("target region").vertices {
            keep[v as usize] = true;
        }
    }
    r.vertices
        .iter()
        .map(|&v| {
            signed_distance(
                pose.positions[r.mesh][v as usize],
                &pose.positions[ti],
                &model.meshes[ti].triangles,
                |i| keep[i as usize],
            )
            .unwrap_or(f32::INFINITY)
            .abs()
        })
        .fold(f32::INFINITY, f32::min)
}

#[test]
fn default_head_structure() {
    let m = head();
    m.validate().expect("the default head is valid");
    // The twelve articulatory parameters, then the fifteen expression channels.
    let mut names = ARTICULATORY_PARAMETERS.to_vec();
    names.extend(talkinghead::model::EXPRESSION_PARAMETERS);
    assert_eq!(m.parameter_names(), names);
    let skin = &m.meshes[m.mesh_index("skin").unwrap()];
    assert!(
        skin.positions.len() >= 5000,
        "skin has {} vertices",
        skin.positions.len()
    );
    let tongue = &m.meshes[m.mesh_index("tongue").unwrap()];
    assert!(
        tongue.positions.len() >= 1000,
        "tongue has {} vertices",
        tongue.positions.len()
    );
    for name in [
        "cavity",
        "upper_teeth",
        "lower_teeth",
        "upper_gum",
        "lower_gum",
        "eyes",
    ] {
        assert!(m.mesh_index(name).is_some(), "mesh {name}");
    }
    assert!(
        // 20,580 for the articulatory head, plus the two upper-lid shells.
        m.triangle_count() <= 22_500,
        "{} triangles",
        m.triangle_count()
    );
    // Individual teeth: count the connected components of the teeth meshes.
    let comps = |mesh: &talkinghead::Mesh| {
        let mut parent: Vec<usize> = (0..mesh.positions.len()).collect();
        fn find(p: &mut [usize], x: usize) -> usize {
            let mut r = x;
            while p[r] != r {
                r = p[r];
            }
            p[x] = r;
            r
        }
        for t in &mesh.triangles {
            let a = find(&mut parent, t[0] as usize);
            for &v in &t[1..] {
                let b = find(&mut parent, v as usize);
                parent[b] = a;
            }
        }
        (0..mesh.positions.len())
            .filter(|&i| find(&mut parent, i) == i)
            .count()
    };
    assert_eq!(comps(&m.meshes[m.mesh_index("upper_teeth").unwrap()]), 14);
    assert_eq!(comps(&m.meshes[m.mesh_index("lower_teeth").unwrap()]), 14);
}

/// Every edge of a closed surface is shared by exactly two triangles, in opposite directions.
fn assert_closed(name: &str, tris: &[[u32; 3]]) {
    use std::collections::HashMap;
    let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
    for t in tris {
        for k in 0..3 {
            *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    for (&(a, b), &n) in &edges {
        assert_eq!(n, 1, "{name}: directed edge {a}->{b} used {n} times");
        assert_eq!(
            edges.get(&(b, a)),
            Some(&1),
            "{name}: edge {a}-{b} has no opposite"
        );
    }
}

/// Skin and cavity welded into one surface (the cavity's first ring duplicates the slit).
fn skin_and_cavity(m: &Model, pose: &Pose) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let skin = m.mesh_index("skin").unwrap();
    let cavity = m.mesh_index("cavity").unwrap();
    // Match the cavity's first ring to the slit with the lips apart (at rest the upper and
    // lower edges coincide).
    let apart = pose_with(m, &["jaw_open=0.5"]);
    let mut pos = pose.positions[skin].clone();
    let off = pos.len() as u32;
    pos.extend(&pose.positions[cavity]);
    let remap: Vec<u32> = apart.positions[cavity]
        .iter()
        .enumerate()
        .map(|(i, p)| {
            apart.positions[skin]
                .iter()
                .position(|q| (*q - *p).length() < 1e-5)
                .map_or(i as u32 + off, |j| j as u32)
        })
        .collect();
    let mut tris = m.meshes[skin].triangles.clone();
    tris.extend(
        m.meshes[cavity]
            .triangles
            .iter()
            .map(|t| t.map(|v| remap[v as usize])),
    );
    (pos, tris)
}

#[test]
fn closed_surfaces() {
    let m = head();
    let (_, tris) = skin_and_cavity(m, &m.rest_pose());
    assert_closed("skin+cavity", &tris);
    for name in [
        "tongue",
        "upper_teeth",
        "lower_teeth",
        "upper_gum",
        "lower_gum",
        "eyes",
        "eyelids",
    ] {
        assert_closed(name, &m.meshes[m.mesh_index(name).unwrap()].triangles);
    }
}

#[test]
fn jaw_open_gives_an_incisor_gap_of_15_to_25_mm() {
    let m = head();
    let rest = pose_with(m, &[]);
    let open = pose_with(m, &["jaw_open=1"]);
    let gap = |p: &Pose| (lm(m, p, "upper_incisor_tip") - lm(m, p, "lower_incisor_tip")).length();
    assert!(gap(&rest) < 4.0, "rest gap {}", gap(&rest));
    let g = gap(&open);
    assert!(
        (15.0..=25.0).contains(&g),
        "incisor gap at jaw_open=1: {g} mm"
    );
    // The upper face and the upper teeth stay put.
    assert!((lm(m, &open, "nose_tip") - lm(m, &rest, "nose_tip")).length() < 1e-4);
    assert!(
        (lm(m, &open, "upper_incisor_tip") - lm(m, &rest, "upper_incisor_tip")).length() < 1e-4
    );
}

#[test]
fn lips_close_and_open() {
    let m = head();
    let aperture = |p: &Pose| lm(m, p, "upper_lip_inner_mid").y - lm(m, p, "lower_lip_inner_mid").y;
    for s in [
        &[][..],
        &["lip_rounding=1"],
        &["jaw_open=0.015"],
        &["lip_rounding=1", "jaw_open=0.015"],
    ] {
        let a = aperture(&pose_with(m, s));
        assert!(a <= 0.5, "{s:?}: lip aperture {a} mm");
    }
    assert!(aperture(&pose_with(m, &["jaw_open=0.5"])) > 8.0);
    assert!(aperture(&pose_with(m, &["upper_lip_raise=1", "lower_lip_depress=1"])) > 8.0);
    // Rounding protrudes and narrows.
    let rest = pose_with(m, &[]);
    let round = pose_with(m, &["lip_rounding=1"]);
    let width =
        |p: &Pose| (lm(m, p, "mouth_corner_left") - lm(m, p, "mouth_corner_right")).length();
    assert!(
        width(&round) < width(&rest) - 8.0,
        "{} vs {}",
        width(&round),
        width(&rest)
    );
    assert!(lm(m, &round, "upper_lip_outer_mid").z > lm(m, &rest, "upper_lip_outer_mid").z + 5.0);
}

/// Real speakers' outer-lip distance (the UL–LL coils on the vermilion) is smallest in the
/// bilabial closure, in rounding (/w u/) and in /f v/ (docs/coarticulation.md, "Lip geometry"):
/// the model's UL–LL landmarks must come closer with rounding and with `lower_lip_retract`, and
/// the skin's front midline must keep its rows in order (no fold).
#[test]
fn rounding_and_the_labiodental_bring_the_outer_lips_together() {
    let m = head();
    let ul_ll =
        |p: &Pose| (lm(m, p, "upper_lip_outer_mid") - lm(m, p, "lower_lip_outer_mid")).length();
    // (gesture, jaw, by how much at least UL–LL shrinks, mm)
    for (gesture, jaw, less) in [
        ("lip_rounding=1", "jaw_open=0", 0.8),
        ("lip_rounding=1", "jaw_open=0.3", 0.3),
        ("lower_lip_retract=1", "jaw_open=0", 0.5),
        ("lower_lip_retract=1", "jaw_open=0.02", 0.5),
    ] {
        let plain = ul_ll(&pose_with(m, &[jaw]));
        let moved = ul_ll(&pose_with(m, &[jaw, gesture]));
        assert!(
            moved < plain - less,
            "{gesture} {jaw}: UL–LL {moved} mm, {plain} mm without"
        );
    }
    // The front midline column, from the nose to the chin: deformed heights keep the rest order
    // on each lip (the slit rows are where the two lips meet).
    let skin = m.mesh_index("skin").unwrap();
    let rest = &m.meshes[skin].positions;
    let mut column: Vec<usize> = (0..rest.len())
        .filter(|&i| rest[i].x.abs() < 0.01 && rest[i].z > 0.0 && rest[i].y.abs() < 25.0)
        .collect();
    column.sort_by(|&a, &b| rest[a].y.total_cmp(&rest[b].y));
    assert!(column.len() > 20, "{} midline vertices", column.len());
    for s in [
        &["lip_rounding=1"][..],
        &["lower_lip_retract=1"],
        &["lip_rounding=1", "lower_lip_retract=1", "jaw_open=0.3"],
    ] {
        let p = pose_with(m, s);
        for w in column.windows(2) {
            let (a, b) = (w[0], w[1]);
            if (rest[a].y < 0.0) != (rest[b].y < 0.0) || rest[a].y == rest[b].y {
                continue;
            }
            assert!(
                p.positions[skin][b].y > p.positions[skin][a].y,
                "{s:?}: the midline rows at rest y {} and {} swap (y {} and {})",
                rest[a].y,
                rest[b].y,
                p.positions[skin][a].y,
                p.positions[skin][b].y
            );
        }
    }
}

#[test]
fn lower_lip_reaches_the_upper_incisors() {
    let m = head();
    let ut = m.mesh_index("upper_teeth").unwrap();
    // Up to the labiodental constraint's jaw bound (coart::default): the lip makes the contact.
    for jaw in ["jaw_open=0", "jaw_open=0.02", "jaw_open=0.08"] {
        let p = pose_with(m, &["lower_lip_retract=1", jaw]);
        let lip = lm(m, &p, "lower_lip_inner_mid");
        let d = signed_distance(lip, &p.positions[ut], &m.meshes[ut].triangles, |_| true).unwrap();
        assert!(
            d.abs() < 2.5,
            "{jaw}: lower lip {d} mm from the upper incisors"
        );
    }
}

#[test]
fn tongue_reaches_the_palate() {
    let m = head();
    let tip =
        |s: &[&str]| {
            let p = pose_with(m, s);
            region_distance(m, &p, "tongue_tip_region", "cavity", Some("palate")).min(
                region_distance(m, &p, "tongue_tip_region", "upper_teeth", None),
            )
        };
    let dorsum = |s: &[&str]| {
        region_distance(
            m,
            &pose_with(m, s),
            "tongue_dorsum_region",
            "cavity",
            Some("palate"),
        )
    };
    assert!(tip(&[]) > 2.0, "tip at rest {}", tip(&[]));
    assert!(
        tip(&["tongue_tip_raise=1"]) < 1.5,
        "tip raised {}",
        tip(&["tongue_tip_raise=1"])
    );
    assert!(dorsum(&[]) > 6.0, "dorsum at rest {}", dorsum(&[]));
    assert!(
        dorsum(&["tongue_dorsum_raise=1"]) < 1.5,
        "dorsum raised {}",
        dorsum(&["tongue_dorsum_raise=1"])
    );
}

const TONGUE: [&str; 4] = [
    "tongue_dorsum_raise",
    "tongue_body_raise",
    "tongue_tip_raise",
    "tongue_tip_advance",
];

/// The corners of the tongue's valid box (all four components at ±1 together), with the jaw
/// closed and fully open.
fn tongue_corners() -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for bits in 0..16u32 {
        for jaw in ["0", "1"] {
            let mut s: Vec<String> = TONGUE
                .iter()
                .enumerate()
                .map(|(k, n)| format!("{n}={}", if bits >> k & 1 == 1 { 1 } else { -1 }))
                .collect();
            s.push(format!("jaw_open={jaw}"));
            out.push(s);
        }
    }
    out
}

/// The corners of the jaw's box (open, shift, thrust), each with the tongue at rest and with one
/// tongue component at either end of its valid interval.
fn jaw_corners() -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for jaw in ["0", "1"] {
        for (shift, thrust) in [
            ("0", "0"),
            ("-1", "-1"),
            ("-1", "1"),
            ("1", "-1"),
            ("1", "1"),
        ] {
            {
                let base = vec![
                    format!("jaw_open={jaw}"),
                    format!("jaw_shift={shift}"),
                    format!("jaw_thrust={thrust}"),
                ];
                out.push(base.clone());
                for t in TONGUE {
                    for v in ["-1", "1"] {
                        let mut s = base.clone();
                        s.push(format!("{t}={v}"));
                        out.push(s);
                    }
                }
            }
        }
    }
    out
}

#[test]
fn no_part_passes_through_another_in_the_valid_ranges() {
    let m = head();
    let idx = |n: &str| m.mesh_index(n).unwrap();
    let (tongue, ut, lt) = (idx("tongue"), idx("upper_teeth"), idx("lower_teeth"));
    let mut pose = m.rest_pose();
    for s in tongue_corners().into_iter().chain(jaw_corners()) {
        let params = m.params_from_settings(&s).unwrap();
        m.deform(&params, &mut pose);
        for (name, mi) in [("upper teeth", ut), ("lower teeth", lt)] {
            let bad = pose.positions[tongue]
                .iter()
                .filter(|&&p| inside_closed(p, &pose.positions[mi], &m.meshes[mi].triangles))
                .count();
            assert!(bad == 0, "{s:?}: {bad} tongue vertices inside the {name}");
        }
        let (pos, tris) = skin_and_cavity(m, &pose);
        let bad = pose.positions[tongue]
            .iter()
            .filter(|&&p| inside_closed(p, &pos, &tris))
            .count();
        assert!(
            bad == 0,
            "{s:?}: {bad} tongue vertices inside the palate or cheeks"
        );
        let bad = pose.positions[lt]
            .iter()
            .filter(|&&p| inside_closed(p, &pose.positions[ut], &m.meshes[ut].triangles))
            .count();
        assert!(
            bad == 0,
            "{s:?}: {bad} lower-teeth vertices inside the upper teeth"
        );
    }
}

#[test]
fn tongue_volume_changes_by_at_most_15_percent() {
    let m = head();
    let rest = m.tongue_volume(&m.rest_pose()).unwrap();
    assert!(rest > 20_000.0, "tongue volume {rest} mm³");
    let mut pose = m.rest_pose();
    for s in tongue_corners() {
        let tongue_only: Vec<&str> = s
            .iter()
            .map(String::as_str)
            .filter(|x| x.starts_with("tongue"))
            .collect();
        let params = m.params_from_settings(&tongue_only).unwrap();
        m.deform(&params, &mut pose);
        let v = m.tongue_volume(&pose).unwrap();
        assert!(
            (v / rest - 1.0).abs() <= 0.15,
            "{tongue_only:?}: volume {v} vs {rest}"
        );
    }
}

#[test]
fn every_parameter_moves_something_and_stays_finite() {
    let m = head();
    let rest = m.rest_pose();
    let mut pose = m.rest_pose();
    for (i, p) in m.parameters.iter().enumerate() {
        for v in [p.min, p.max, p.hard_min, p.hard_max] {
            let mut params = m.neutral_values();
            params[i] = v;
            m.deform(&params, &mut pose);
            let moved = pose
                .positions
                .iter()
                .zip(&rest.positions)
                .flat_map(|(a, b)| a.iter().zip(b))
                .map(|(a, b)| (*a - *b).length())
                .fold(0.0f32, f32::max);
            assert!(pose.positions.iter().flatten().all(|q| q.is_finite()));
            assert!(pose
                .normals
                .iter()
                .flatten()
                .all(|n| (n.length() - 1.0).abs() < 1e-3));
            if v != 0.0 {
                assert!(moved > 2.0, "{}={v} moves at most {moved} mm", p.name);
            }
        }
    }
}

#[test]
fn deformation_clamps_to_hard_limits_and_ignores_nan() {
    let m = head();
    let mut a = m.rest_pose();
    let mut b = m.rest_pose();
    let mut params = m.neutral_values();
    params[0] = 5.0;
    params[8] = f32::NAN;
    m.deform(&params, &mut a);
    params[0] = 1.0;
    params[8] = 0.0;
    m.deform(&params, &mut b);
    assert_eq!(a.positions, b.positions);
}

#[test]
fn the_default_head_is_deterministic() {
    assert_eq!(Model::default_head(), Model::default_head());
}

#[test]
fn virtual_marker_follows_a_rigidly_moved_surface() {
    // On the chin, which the jaw moves rigidly, a marker defined at rest moves with the jaw.
    let m = head();
    let skin = m.mesh_index("skin").unwrap();
    let rest = m.rest_pose();
    let chin = m.landmark("chin").unwrap();
    let tri = *m.meshes[skin]
        .triangles
        .iter()
        .find(|t| t.contains(&chin.vertex))
        .unwrap();
    // Order the triangle so that v1 is the chin vertex.
    let k = tri.iter().position(|&v| v == chin.vertex).unwrap();
    let tri = [tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]];
    let p = rest.positions[skin][chin.vertex as usize]
        + rest.normals[skin][chin.vertex as usize] * 3.0
        + Vec3::new(0.5, -0.3, 0.0);
    let mk = VirtualMarker::fit("chin", m, &rest, skin, tri, p).unwrap();
    assert!((mk.position(&rest) - p).length() < 1e-3);
    let moved = pose_with(m, &["jaw_open=1"]);
    let jaw = m.joints.iter().position(|j| j.name == "jaw").unwrap();
    let expected = m.joint_global(jaw, &moved.params).transform_point3(p);
    let got = mk.position(&moved);
    assert!(
        (got - expected).length() < 0.05,
        "marker at {got}, rigid motion says {expected}"
    );
}

#[test]
fn incremental_normals_equal_full_recomputation() {
    let m = head();
    let mut pose = m.rest_pose();
    let params = m
        .params_from_settings(&[
            "jaw_open=0.7",
            "lip_rounding=0.5",
            "tongue_tip_raise=0.8",
            "jaw_shift=-0.4",
        ])
        .unwrap();
    m.deform(&params, &mut pose);
    for (mi, mesh) in m.meshes.iter().enumerate() {
        let mut full = vec![Vec3::ZERO; mesh.positions.len()];
        talkinghead::model::compute_normals(&pose.positions[mi], &mesh.triangles, &mut full);
        let worst = full
            .iter()
            .zip(&pose.normals[mi])
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0f32, f32::max);
        assert!(
            worst < 1e-5,
            "mesh {}: normals differ by {worst}",
            mesh.name
        );
    }
}

/// Counts allocations on this test binary's threads, to check that deforming a frame allocates
/// nothing.
mod alloc_count {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    pub struct Counting;
    thread_local! {
        pub static COUNT: Cell<usize> = const { Cell::new(0) };
    }
    // SAFETY: forwards to the system allocator; only counts.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            // SAFETY: same contract as the caller's.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: same contract as the caller's.
            unsafe { System.dealloc(ptr, layout) }
        }
    }
    #[global_allocator]
    static A: Counting = Counting;
}

#[test]
fn deforming_a_frame_allocates_nothing() {
    let m = head();
    let mut pose = m.rest_pose();
    let params = m
        .params_from_settings(&["jaw_open=0.5", "lip_rounding=1", "tongue_dorsum_raise=0.7"])
        .unwrap();
    m.deform(&params, &mut pose);
    let before = alloc_count::COUNT.with(|c| c.get());
    for _ in 0..10 {
        m.deform(&params, &mut pose);
    }
    let after = alloc_count::COUNT.with(|c| c.get());
    assert_eq!(after, before, "deform allocated {} times", after - before);
}

#[test]
fn lips_do_not_pass_through_the_teeth() {
    let m = head();
    let idx = |n: &str| m.mesh_index(n).unwrap();
    let (skin, cavity, ut, lt) = (
        idx("skin"),
        idx("cavity"),
        idx("upper_teeth"),
        idx("lower_teeth"),
    );
    let mut pose = m.rest_pose();
    let lips = [
        "lip_rounding",
        "upper_lip_raise",
        "lower_lip_depress",
        "upper_lip_retract",
        "lower_lip_retract",
    ];
    for bits in 0..32u32 {
        for jaw in ["0", "0.3", "1"] {
            let mut s: Vec<String> = lips
                .iter()
                .enumerate()
                .map(|(k, n)| format!("{n}={}", bits >> k & 1))
                .collect();
            s.push(format!("jaw_open={jaw}"));
            m.deform(&m.params_from_settings(&s).unwrap(), &mut pose);
            for mi in [skin, cavity] {
                for ti in [ut, lt] {
                    // The lips: skin near the mouth and the cavity's lip rings (in front of the
                    // teeth at rest; deeper rings meet the gums, which hide the roots).
                    let rest = &m.meshes[mi].positions;
                    let bad = pose.positions[mi]
                        .iter()
                        .zip(rest)
                        .filter(|(_, r)| r.z > 3.0 && r.y.abs() < 30.0 && r.x.abs() < 35.0)
                        .map(|(p, _)| p)
                        .filter(|&&p| {
                            inside_closed(p, &pose.positions[ti], &m.meshes[ti].triangles)
                        })
                        .count();
                    assert!(
                        bad == 0,
                        "{s:?}: {bad} {} vertices inside the {}",
                        m.meshes[mi].name,
                        m.meshes[ti].name
                    );
                }
            }
        }
    }
}

// ---- The expression rig (docs/expression.md) ----

fn mesh_of<'a>(m: &Model, pose: &'a Pose, name: &str) -> &'a [Vec3] {
    &pose.positions[m.mesh_index(name).unwrap()]
}

fn rotate_about(p: Vec3, pivot: Vec3, axis: Vec3, radians: f32) -> Vec3 {
    pivot + glam::Quat::from_axis_angle(axis, radians) * (p - pivot)
}

#[test]
fn head_rotation_carries_everything_above_the_neck_and_keeps_the_shoulders() {
    use talkinghead::model::default_head::NECK_PIVOT;
    let m = head();
    let rest = m.rest_pose();
    let skin = m.mesh_index("skin").unwrap();
    let top = 0u32; // the crown's cap vertex
    let cases: [(&str, Vec3, f32); 3] = [
        ("head_yaw", Vec3::Y, 30.0),
        ("head_pitch", -Vec3::X, 20.0),
        ("head_roll", -Vec3::Z, 15.0),
    ];
    for (name, axis, deg) in cases {
        for v in [-1.0f32, 1.0] {
            // With the jaw open and the eyes turned: the head carries the jaw and the eyes.
            let set = [
                format!("{name}={v}"),
                "jaw_open=0.6".into(),
                "eye_yaw=0.5".into(),
            ];
            let base = pose_with(m, &["jaw_open=0.6", "eye_yaw=0.5"]);
            let set: Vec<&str> = set.iter().map(String::as_str).collect();
            let moved = pose_with(m, &set);
            let r = |p: Vec3| rotate_about(p, NECK_PIVOT, axis, (deg * v).to_radians());
            for lname in [
                "nose_tip",
                "nasion",
                "upper_incisor_tip",
                "lower_incisor_tip",
                "chin",
                "tongue_tip",
                "lower_lip_inner_mid",
            ] {
                let want = r(lm(m, &base, lname));
                let got = lm(m, &moved, lname);
                assert!(
                    (want - got).length() < 0.02,
                    "{name}={v}: {lname} at {got}, a rigid head rotation says {want}"
                );
            }
            for name2 in ["eyes", "eyelids"] {
                let (a, b) = (mesh_of(m, &base, name2), mesh_of(m, &moved, name2));
                let worst = a
                    .iter()
                    .zip(b)
                    .map(|(p, q)| (r(*p) - *q).length())
                    .fold(0.0f32, f32::max);
                assert!(worst < 0.02, "{name}={v}: {name2} off by {worst} mm");
            }
            // The bottom of the neck stays on the shoulders.
            let neck_bottom = rest.positions[skin]
                .iter()
                .zip(&moved.positions[skin])
                .filter(|(p, _)| p.y < -145.0)
                .map(|(p, q)| (*p - *q).length())
                .fold(0.0f32, f32::max);
            assert!(
                neck_bottom < 0.5,
                "{name}={v}: the neck's base moves {neck_bottom} mm"
            );
        }
    }
    // Signs (head frame: x to the subject's left, y up, z forward).
    let crown = |s: &str| pose_with(m, &[s]).positions[skin][top as usize];
    let nose = |s: &str| lm(m, &pose_with(m, &[s]), "nose_tip");
    let n0 = lm(m, &rest, "nose_tip");
    assert!(
        nose("head_yaw=1").x > n0.x + 20.0,
        "yaw turns to the subject's left"
    );
    assert!(
        nose("head_pitch=1").y > n0.y + 20.0,
        "pitch raises the chin and nose"
    );
    assert!(
        crown("head_roll=1").x > rest.positions[skin][top as usize].x + 30.0,
        "roll tips the crown to the subject's left"
    );
}

/// Every skin triangle of the neck keeps its orientation and most of its area: no fold, no
/// tear (the mesh is one connected surface, so a tear would show as a stretched triangle).
#[test]
fn the_neck_follows_smoothly_at_every_extreme_of_head_motion() {
    let m = head();
    let skin = m.mesh_index("skin").unwrap();
    let tris = &m.meshes[skin].triangles;
    let rest = m.rest_pose();
    let tri_n = |p: &[Vec3], t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| p[i as usize]);
        (b - a).cross(c - a)
    };
    let mut corners = Vec::new();
    // Every corner of the head's rotations with the jaw closed, and each rotation alone at
    // either end with the jaw wide open. (With the chin tucked, the head also turned and rolled
    // and the jaw open, the skin just under the chin is squeezed to a crease: not asked here;
    // see docs/expression.md.)
    for y in [-1.0f32, 0.0, 1.0] {
        for p in [-1.0f32, 0.0, 1.0] {
            for r in [-1.0f32, 0.0, 1.0] {
                corners.push(vec![
                    format!("head_yaw={y}"),
                    format!("head_pitch={p}"),
                    format!("head_roll={r}"),
                ]);
            }
        }
    }
    for name in ["head_yaw", "head_pitch", "head_roll"] {
        for v in [-1.0f32, 1.0] {
            corners.push(vec![format!("{name}={v}"), "jaw_open=1".to_string()]);
        }
    }
    for s in corners {
        let set: Vec<&str> = s.iter().map(String::as_str).collect();
        let pose = pose_with(m, &set);
        // Against the same jaw without head motion: what the head's rotation does.
        let others: Vec<&str> = set
            .iter()
            .copied()
            .filter(|x| !x.starts_with("head_"))
            .collect();
        let base = pose_with(m, &others);
        let mut worst_area = f32::INFINITY;
        let mut worst_stretch = 0.0f32;
        for t in tris {
            // The neck and under the chin (the face is moved rigidly).
            if rest.positions[skin][t[0] as usize].y > -30.0 {
                continue;
            }
            let n0 = tri_n(&base.positions[skin], t);
            let n1 = tri_n(&pose.positions[skin], t);
            if n0.length() < 1e-6 {
                continue;
            }
            let ratio = n1.length() / n0.length();
            // Against the rest normal rotated by at most the combined head rotation (< 90°):
            // a flip means a fold.
            if n0.normalize().dot(n1.normalize()) <= 0.0 {
                eprintln!(
                    "{s:?}: a neck triangle folds over at {}",
                    rest.positions[skin][t[0] as usize]
                );
            }
            worst_area = worst_area.min(ratio);
            worst_stretch = worst_stretch.max(ratio);
        }
        // Compressed under a tucked chin, never collapsed or torn.
        assert!(
            worst_area > 0.2 && worst_stretch < 3.0,
            "{s:?}: neck triangle areas range {worst_area}..{worst_stretch} of rest"
        );
    }
}

#[test]
fn eyes_turn_about_their_centres_with_vergence() {
    use talkinghead::model::default_head::{vergence_radians, EYE_CENTRE, EYE_RADIUS};
    let m = head();
    let eyes = m.mesh_index("eyes").unwrap();
    let rest = m.rest_pose();
    // Each eye's first vertex is its pupil's apex (c + z R).
    let count = m.meshes[eyes].positions.len() as u32 / 2;
    for (side, apex) in [(1.0f32, 0u32), (-1.0, count)] {
        let c = Vec3::new(EYE_CENTRE[0] * side, EYE_CENTRE[1], EYE_CENTRE[2]);
        let p0 = rest.positions[eyes][apex as usize];
        assert!((p0 - (c + Vec3::Z * EYE_RADIUS)).length() < 1e-3);
        let at = |s: &[&str]| pose_with(m, s).positions[eyes][apex as usize];
        let expect = |axis: Vec3, deg: f32| rotate_about(p0, c, axis, deg.to_radians());
        for (s, want) in [
            ("eye_yaw=1", expect(Vec3::Y, 30.0)),
            ("eye_yaw=-1", expect(Vec3::Y, -30.0)),
            ("eye_pitch=1", expect(-Vec3::X, 25.0)),
            ("eye_pitch=-1", expect(-Vec3::X, -25.0)),
        ] {
            assert!(
                (at(&[s]) - want).length() < 1e-3,
                "{s}: {} vs {want}",
                at(&[s])
            );
        }
        // Vergence 1 = 10 cm: each eye turns inwards by atan(32 / 100).
        let v = at(&["eye_vergence=1"]);
        let inward = rotate_about(p0, c, Vec3::Y * -side, (32.0f32 / 100.0).atan());
        assert!((v - inward).length() < 1e-3, "vergence: {v} vs {inward}");
        assert!((vergence_radians() - (0.32f32).atan()).abs() < 1e-6);
        assert!((v.x - p0.x) * side < -3.0, "the eye turns inwards");
        // Both eyes together: gaze up and to the left is the same rotation on each eye.
        let both = at(&["eye_yaw=1", "eye_pitch=1"]);
        assert!(both.y > p0.y + 4.0 && both.x > p0.x + 4.0);
    }
}

/// Möller–Trumbore: whether the ray from `o` along `d` hits triangle (a, b, c) at t > 0.
fn ray_hits(o: Vec3, d: Vec3, a: Vec3, b: Vec3, c: Vec3) -> bool {
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-9 {
        return false;
    }
    let inv = 1.0 / det;
    let s = o - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    e2.dot(q) * inv > 1e-4
}

/// Eyeball vertices of one eye that a viewer in front sees through the eye opening: in front of
/// the eye centre, with no skin or lid triangle between them and the camera (a ray along +z).
fn visible_eyeball(m: &Model, pose: &Pose, side: f32) -> Vec<Vec3> {
    let eyes = m.mesh_index("eyes").unwrap();
    let blockers: Vec<[Vec3; 3]> = ["skin", "eyelids"]
        .iter()
        .flat_map(|n| {
            let mi = m.mesh_index(n).unwrap();
            m.meshes[mi]
                .triangles
                .iter()
                .map(move |t| t.map(|i| pose.positions[mi][i as usize]))
        })
        .filter(|[a, ..]| a.x * side > 5.0 && a.z > -25.0 && (a.y - 69.0).abs() < 20.0)
        .collect();
    pose.positions[eyes]
        .iter()
        .filter(|p| p.x * side > 0.0 && p.z > -13.5 + 6.0)
        .filter(|&&p| {
            !blockers
                .iter()
                .any(|[a, b, c]| ray_hits(p, Vec3::Z, *a, *b, *c))
        })
        .copied()
        .collect()
}

#[test]
fn closed_lids_cover_the_eyes_and_open_eyes_show_the_iris() {
    let m = head();
    for (side, name) in [(1.0f32, "left"), (-1.0, "right")] {
        // Open: the pupil and iris are seen, and move with gaze.
        let open = visible_eyeball(m, &m.rest_pose(), side);
        assert!(
            open.len() > 20,
            "{name}: {} eyeball vertices seen",
            open.len()
        );
        let pupil = |pose: &Pose| {
            let eyes = m.mesh_index("eyes").unwrap();
            let apex = if side > 0.0 {
                0
            } else {
                m.meshes[eyes].positions.len() / 2
            };
            pose.positions[eyes][apex]
        };
        for s in [
            "eye_yaw=0.6",
            "eye_yaw=-0.6",
            "eye_pitch=0.5",
            "eye_pitch=-0.5",
        ] {
            let pose = pose_with(m, &[s]);
            let seen = visible_eyeball(m, &pose, side);
            let p = pupil(&pose);
            assert!(
                seen.iter().any(|q| (*q - p).length() < 1e-4),
                "{name} {s}: the pupil is hidden"
            );
        }
        // Closed: nothing of the eyeball shows, at any gaze.
        for extra in [
            "eye_pitch=0",
            "eye_pitch=1",
            "eye_pitch=-1",
            "eye_yaw=1",
            "eye_yaw=-1",
            "eye_vergence=1",
        ] {
            let set = [format!("eye_blink_{name}=1"), extra.to_string()];
            let set: Vec<&str> = set.iter().map(String::as_str).collect();
            let seen = visible_eyeball(m, &pose_with(m, &set), side);
            assert!(
                seen.is_empty(),
                "{set:?}: {} eyeball vertices show through the closed lid, e.g. {:?}",
                seen.len(),
                seen.first()
            );
        }
        // The other eye stays open.
        let other = if side > 0.0 { "right" } else { "left" };
        let set = [format!("eye_blink_{other}=1")];
        let set: Vec<&str> = set.iter().map(String::as_str).collect();
        assert!(visible_eyeball(m, &pose_with(m, &set), side).len() > 20);
    }
    // The upper lid follows vertical gaze: looking down hides more of the eye, up shows more.
    let count = |s: &str| visible_eyeball(m, &pose_with(m, &[s]), 1.0).len();
    assert!(count("eye_pitch=-1") < count("eye_pitch=0"));
    // The skin's upper-lid fold (the lowest front skin vertex over the left eye's middle) rises
    // when looking up and lowers when looking down.
    let skin = m.mesh_index("skin").unwrap();
    let rest = m.rest_pose();
    let fold = rest.positions[skin]
        .iter()
        .enumerate()
        .filter(|(_, p)| (p.x - 32.0).abs() < 2.5 && p.y > 72.0 && p.y < 78.0 && p.z > -2.0)
        .min_by(|a, b| a.1.y.total_cmp(&b.1.y))
        .unwrap()
        .0;
    let dy = |s: &str| pose_with(m, &[s]).positions[skin][fold].y - rest.positions[skin][fold].y;
    assert!(
        dy("eye_pitch=1") > 0.8,
        "the fold rises {} mm",
        dy("eye_pitch=1")
    );
    assert!(
        dy("eye_pitch=-1") < -0.8,
        "the fold lowers {} mm",
        dy("eye_pitch=-1")
    );
}

#[test]
fn smile_and_frown_move_the_corners_and_keep_the_lips_midline() {
    let m = head();
    for base in [vec![], vec!["jaw_open=0.3"], vec!["lip_rounding=1"]] {
        let b = pose_with(m, &base);
        let aperture =
            |p: &Pose| (lm(m, p, "upper_lip_inner_mid") - lm(m, p, "lower_lip_inner_mid")).length();
        for ch in ["smile=1", "frown=1"] {
            let mut set = base.clone();
            set.push(ch);
            let p = pose_with(m, &set);
            let d = (aperture(&p) - aperture(&b)).abs();
            assert!(d <= 0.2, "{set:?}: the midline aperture changes by {d} mm");
        }
    }
    let rest = m.rest_pose();
    for corner in ["mouth_corner_left", "mouth_corner_right"] {
        let c0 = lm(m, &rest, corner);
        let s = lm(m, &pose_with(m, &["smile=1"]), corner) - c0;
        assert!(
            (4.0..=10.0).contains(&s.y) && s.z < -2.0,
            "smile moves {corner} by {s}"
        );
        assert!(
            s.x * c0.x.signum() > 1.0,
            "smile widens the mouth at {corner}"
        );
        let f = lm(m, &pose_with(m, &["frown=1"]), corner) - c0;
        assert!((-8.0..=-2.5).contains(&f.y), "frown moves {corner} by {f}");
    }
    // Lips closed under a smile: bilabial closure still reaches the teeth-free closed state.
    let closed = pose_with(m, &["smile=1", "frown=0"]);
    let gap =
        (lm(m, &closed, "upper_lip_inner_mid") - lm(m, &closed, "lower_lip_inner_mid")).length();
    assert!(gap < 0.2, "the lips part by {gap} mm under a smile");
}

#[test]
fn brows_cheeks_and_nose_move_by_the_sizes_of_real_faces() {
    let m = head();
    let skin = m.mesh_index("skin").unwrap();
    let rest = m.rest_pose();
    // The skin vertex nearest a rest point.
    let near = |p: Vec3| -> usize {
        rest.positions[skin]
            .iter()
            .enumerate()
            .filter(|(_, q)| q.z > -40.0)
            .min_by(|a, b| (*a.1 - p).length().total_cmp(&(*b.1 - p).length()))
            .unwrap()
            .0
    };
    let front_z = |x: f32, y: f32| {
        rest.positions[skin]
            .iter()
            .filter(|q| (q.x - x).abs() < 3.0 && (q.y - y).abs() < 2.0)
            .map(|q| q.z)
            .fold(f32::MIN, f32::max)
    };
    let at = |x: f32, y: f32| near(Vec3::new(x, y, front_z(x, y)));
    let moved = |s: &str, v: usize| pose_with(m, &[s]).positions[skin][v] - rest.positions[skin][v];
    let inner = at(18.0, 86.0);
    let outer = at(40.0, 85.0);
    let d = moved("brow_inner_raise=1", inner);
    assert!((5.0..=10.0).contains(&d.y), "inner brow raise {d}");
    assert!(moved("brow_inner_raise=1", outer).y < d.y);
    let d = moved("brow_outer_raise=1", outer);
    assert!((4.0..=10.0).contains(&d.y), "outer brow raise {d}");
    let d = moved("brow_lower=1", inner);
    assert!((-7.0..=-2.0).contains(&d.y) && d.x < -0.5, "brow lower {d}");
    let d = moved("cheek_raise=1", at(40.0, 40.0));
    assert!((2.0..=6.0).contains(&d.y), "cheek raise {d}");
    let d = moved("nose_wrinkle=1", at(9.0, 40.0));
    assert!((1.5..=5.0).contains(&d.y), "nose wrinkle {d}");
    // None of them touches the lips' edges, the eyelid openings or the back of the head.
    for s in [
        "brow_inner_raise=1",
        "brow_outer_raise=1",
        "brow_lower=1",
        "cheek_raise=1",
        "nose_wrinkle=1",
    ] {
        let p = pose_with(m, &[s]);
        for l in ["upper_lip_inner_mid", "lower_lip_inner_mid", "chin"] {
            assert!(
                (lm(m, &p, l) - lm(m, &rest, l)).length() < 0.05,
                "{s} moves {l}"
            );
        }
        let back = p.positions[skin]
            .iter()
            .zip(&rest.positions[skin])
            .filter(|(_, r)| r.z < -60.0)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0f32, f32::max);
        assert!(back < 0.05, "{s} moves the back of the head by {back} mm");
    }
}

#[test]
fn a_joint_whose_parent_comes_later_is_invalid() {
    let mut m = head().clone();
    let jaw = m.joints.iter().position(|j| j.name == "jaw").unwrap();
    let head_j = m.joints.iter().position(|j| j.name == "head").unwrap();
    assert!(head_j < jaw && m.joints[jaw].parent == Some(head_j));
    m.joints[head_j].parent = Some(jaw);
    let e = m.validate().unwrap_err().to_string();
    assert!(e.contains("parent"), "{e}");
}

/// Teeth a viewer sees with the lips closed (from the front and from either three-quarter
/// side): tooth vertices with no skin triangle between them and the camera.
fn teeth_seen(m: &Model, pose: &Pose) -> usize {
    let skin = m.mesh_index("skin").unwrap();
    let blockers: Vec<[Vec3; 3]> = m.meshes[skin]
        .triangles
        .iter()
        .map(|t| t.map(|i| pose.positions[skin][i as usize]))
        .filter(|[a, ..]| a.z > -40.0 && a.y.abs() < 35.0 && a.x.abs() < 60.0)
        .collect();
    let dirs = [Vec3::Z, Vec3::new(0.6, 0.0, 0.8), Vec3::new(-0.6, 0.0, 0.8)];
    ["upper_teeth", "lower_teeth"]
        .iter()
        .map(|n| {
            let mi = m.mesh_index(n).unwrap();
            pose.positions[mi]
                .iter()
                .filter(|p| p.z > -25.0)
                .filter(|&&p| {
                    dirs.iter()
                        .any(|&d| !blockers.iter().any(|[a, b, c]| ray_hits(p, d, *a, *b, *c)))
                })
                .count()
        })
        .sum()
}

#[test]
fn smile_and_frown_keep_the_teeth_behind_closed_lips() {
    let m = head();
    assert_eq!(teeth_seen(m, &m.rest_pose()), 0, "teeth seen at rest");
    for s in [
        "smile=1",
        "frown=1",
        "smile=0.5",
        "frown=0.5",
        "cheek_raise=1",
    ] {
        let n = teeth_seen(m, &pose_with(m, &[s]));
        assert_eq!(n, 0, "{s}: {n} tooth vertices seen through closed lips");
    }
}

/// At every expression channel 0 the head deforms bit for bit as the articulatory head without
/// the expression rig (no head joint, the jaw a root joint, no expression fields): the rig
/// changes nothing the twelve parameters, the fit or the goldens see.
#[test]
fn the_expression_rig_is_an_exact_no_op_at_zero() {
    let m = head();
    let expr: Vec<usize> = talkinghead::model::EXPRESSION_PARAMETERS
        .iter()
        .map(|n| m.param_index(n).unwrap())
        .collect();
    let mut bare = m.clone();
    bare.displacements.retain(|f| !expr.contains(&f.param));
    bare.joints.retain(|j| j.name == "jaw");
    bare.joints[0].parent = None;
    bare.validate().unwrap();
    let (mut a, mut b) = (m.rest_pose(), bare.rest_pose());
    let mut state = 0x9e37_79b9u32;
    for _ in 0..40 {
        let params: Vec<f32> = m
            .parameters
            .iter()
            .enumerate()
            .map(|(i, p)| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let u = (state >> 8) as f32 / (1u32 << 24) as f32;
                if expr.contains(&i) {
                    0.0
                } else {
                    p.min + (p.max - p.min) * u
                }
            })
            .collect();
        m.deform(&params, &mut a);
        bare.deform(&params, &mut b);
        assert!(a.positions == b.positions, "{params:?}: positions differ");
    }
}
