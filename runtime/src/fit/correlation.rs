//! The data of the correlation analysis (section 5): face and EMA rows of the speech frames.

use super::session::Prepared;

/// The coils of the correlation analysis, in order (K = 3, 4, 5 take the first K).
pub const CORRELATION_COILS: [&str; 5] = [
    "tongue_tip",
    "tongue_body",
    "tongue_dorsum",
    "lower_incisor",
    "upper_lip",
];

/// Face rows (3 coordinates of every face marker) and EMA rows (midsagittal `z`, `y` of the
/// five coils) of the speech frames of `p` where all are present (section 5).
pub fn correlation_rows(p: &Prepared) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let face: Vec<usize> = (0..p.names.len())
        .filter(|&k| !p.planar[k] && !p.names[k].starts_with("inner_"))
        .collect();
    let coils: Option<Vec<usize>> = CORRELATION_COILS
        .iter()
        .map(|c| p.names.iter().position(|n| n == c))
        .collect();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    let Some(coils) = coils else {
        return (xs, ys);
    };
    'frames: for (i, row) in p.points.iter().enumerate() {
        if !p.speech[i] {
            continue;
        }
        let mut x = Vec::with_capacity(face.len() * 3);
        for &k in &face {
            let Some(v) = row[k] else { continue 'frames };
            x.extend([v.x, v.y, v.z]);
        }
        let mut y = Vec::with_capacity(10);
        for &k in &coils {
            let Some(v) = row[k] else { continue 'frames };
            y.extend([v.z, v.y]);
        }
        xs.push(x);
        ys.push(y);
    }
    (xs, ys)
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;

    #[test]
    fn rows_are_the_complete_speech_frames_face_xyz_and_coil_zy() {
        let mut names: Vec<String> = vec!["m0".into(), "inner_upper".into()];
        names.extend(CORRELATION_COILS.iter().map(|c| c.to_string()));
        let planar: Vec<bool> = names
            .iter()
            .map(|n| n.contains('_') && n != "inner_upper")
            .collect();
        let row = |f: f64| -> Vec<Option<DVec3>> {
            (0..names.len())
                .map(|k| Some(DVec3::new(f, k as f64, 10.0 * k as f64)))
                .collect()
        };
        let mut gap = row(2.0);
        gap[3] = None; // a coil missing
        let p = Prepared {
            points: vec![row(0.0), row(1.0), gap, row(3.0)],
            measured: vec![Vec::new(); 4],
            speech: vec![true, false, true, true],
            bilabial: vec![false; 4],
            names,
            planar,
        };
        let (xs, ys) = correlation_rows(&p);
        assert_eq!(xs, vec![vec![0.0, 0.0, 0.0], vec![3.0, 0.0, 0.0]]);
        let y: Vec<f64> = (2..7).flat_map(|k| [10.0 * k as f64, k as f64]).collect();
        assert_eq!(ys, vec![y.clone(), y]);
    }
}
