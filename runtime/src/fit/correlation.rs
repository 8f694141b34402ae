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
