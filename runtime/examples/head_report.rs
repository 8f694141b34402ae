//! Prints the default head's articulatory reach: incisor gap, lip aperture, tongue-palate
//! distances and tongue volume over parameter settings. A development aid for tuning the head.
use talkinghead::model::geometry::signed_distance;
use talkinghead::{Model, Pose};

fn min_dist(
    model: &Model,
    pose: &Pose,
    region: &str,
    target_mesh: &str,
    target_region: Option<&str>,
) -> f32 {
    let r = model.region(region).expect("region");
    let ti = model.mesh_index(target_mesh).expect("mesh");
    let keep: Vec<bool> = match target_region {
        Some(tr) => {
            let reg = model.region(tr).expect("target region");
            let mut k = vec![false; model.meshes[ti].positions.len()];
            for &v in &reg.vertices {
                k[v as usize] = true;
            }
            k
        }
        None => vec![true; model.meshes[ti].positions.len()],
    };
    r.vertices
        .iter()
        .map(|&v| {
            let p = pose.positions[r.mesh][v as usize];
            signed_distance(p, &pose.positions[ti], &model.meshes[ti].triangles, |i| {
                keep[i as usize]
            })
            .unwrap_or(f32::INFINITY)
        })
        .fold(f32::INFINITY, f32::min)
}

fn main() {
    let model = Model::default_head();
    model.validate().expect("valid");
    let mut pose = model.rest_pose();
    let v0 = model.tongue_volume(&pose).unwrap();
    let settings: Vec<Vec<String>> = std::env::args()
        .skip(1)
        .map(|a| {
            a.split(',')
                .filter(|x| !x.is_empty())
                .map(str::to_string)
                .collect()
        })
        .collect();
    let settings = if settings.is_empty() {
        vec![vec![]]
    } else {
        settings
    };
    for s in settings {
        let params = model.params_from_settings(&s).expect("settings");
        model.deform(&params, &mut pose);
        let lm = |n: &str| model.position(&pose, model.landmark(n).unwrap());
        let ui = lm("upper_incisor_tip");
        let li = lm("lower_incisor_tip");
        let ul = lm("upper_lip_inner_mid");
        let ll = lm("lower_lip_inner_mid");
        let tip_pal = min_dist(&model, &pose, "tongue_tip_region", "cavity", Some("palate"));
        let tip_teeth = min_dist(&model, &pose, "tongue_tip_region", "upper_teeth", None);
        let dor_pal = min_dist(
            &model,
            &pose,
            "tongue_dorsum_region",
            "cavity",
            Some("palate"),
        );
        let v = model.tongue_volume(&pose).unwrap();
        println!(
            "{:?}\n  incisor gap {:.1} mm (dy {:.1}); lip aperture {:.2} mm (ul {:?} ll {:?})\n  tip-palate {:.2} tip-upper-teeth {:.2} dorsum-palate {:.2} mm; tongue volume {:+.1} %",
            s,
            (ui - li).length(),
            ui.y - li.y,
            ul.y - ll.y,
            ul,
            ll,
            tip_pal,
            tip_teeth,
            dor_pal,
            (v / v0 - 1.0) * 100.0
        );
    }
}
