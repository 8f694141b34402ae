//! The default head's structure and what its speech parameters reach: closed surfaces, jaw, lips, tongue.

use super::*;

#[test]
fn default_head_structure() {
    let m = head();
    m.validate().expect("the default head is valid");
    // The articulatory parameters (the paper's twelve and `tongue_advance`), then the fifteen
    // expression channels.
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
    for jaw in [
        "jaw_open=0",
        "jaw_open=0.02",
        "jaw_open=0.1",
        "jaw_open=0.15",
    ] {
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
