//! Linear estimators, the ten-part jackknife and the correlation table of section 5
//! (eq. 13–14, Table 1).
//!
//! An estimator predicts a row `y` from a row `x` as `y = T · [x, 1]` (the bias column of eq. 4
//! and 13); `T` is the least-squares solution `T = Y X'ᵀ (X' X'ᵀ)⁻¹` (eq. 6 and 14), computed
//! by SVD, which also copes with rank-deficient data.

use std::fmt::Write as _;

use nalgebra::DMatrix;

use crate::error::{Error, Result};

/// A linear estimator with a bias: `y = W x + b`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearEstimator {
    /// `(inputs + 1) × outputs`, the last row the bias.
    pub t: DMatrix<f64>,
}

impl LinearEstimator {
    /// Least-squares fit from rows `xs` (inputs) to rows `ys` (outputs).
    pub fn fit(xs: &[Vec<f64>], ys: &[Vec<f64>]) -> Result<LinearEstimator> {
        let n = xs.len();
        if n == 0 || ys.len() != n {
            return Err(Error::Invalid(
                "a linear estimator needs as many output rows as input rows, at least one".into(),
            ));
        }
        let (ni, no) = (xs[0].len(), ys[0].len());
        if xs.iter().any(|r| r.len() != ni) || ys.iter().any(|r| r.len() != no) {
            return Err(Error::Invalid("rows of unequal length".into()));
        }
        let x = DMatrix::from_fn(n, ni + 1, |r, c| if c < ni { xs[r][c] } else { 1.0 });
        let y = DMatrix::from_fn(n, no, |r, c| ys[r][c]);
        let svd = x.svd(true, true);
        let t = svd
            .solve(&y, 1e-10 * svd.singular_values.max().max(1e-300))
            .map_err(|e| Error::Invalid(format!("least squares failed: {e}")))?;
        Ok(LinearEstimator { t })
    }

    /// The prediction for one input row.
    pub fn predict(&self, x: &[f64]) -> Vec<f64> {
        let ni = self.t.nrows() - 1;
        (0..self.t.ncols())
            .map(|c| {
                let mut v = self.t[(ni, c)];
                for (r, xv) in x.iter().enumerate().take(ni) {
                    v += self.t[(r, c)] * xv;
                }
                v
            })
            .collect()
    }
}

/// Pearson's correlation coefficient over the first `min(a.len(), b.len())` pairs: the one
/// correlation of the crate (analysis, fit accuracy, evaluation, training). `None` where it is
/// undefined: fewer than two pairs, a non-finite value, or a side without variance (its sum of
/// squared deviations at most 1e-12 of its scale, so that rounding noise on a constant series is
/// not read as signal). Callers say what an undefined r means to them.
pub fn correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len().min(b.len());
    if n < 2 {
        return None;
    }
    let (a, b) = (&a[..n], &b[..n]);
    let nf = n as f64;
    let ma = a.iter().sum::<f64>() / nf;
    let mb = b.iter().sum::<f64>() / nf;
    if !(ma.is_finite() && mb.is_finite()) {
        return None;
    }
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (da, db) = (x - ma, y - mb);
        sab += da * db;
        saa += da * da;
        sbb += db * db;
    }
    let scale = |m: f64| 1e-12 * (1.0 + m.abs()).powi(2) * nf;
    if saa <= scale(ma) || sbb <= scale(mb) {
        return None;
    }
    Some((sab / (saa * sbb).sqrt()).clamp(-1.0, 1.0))
}

/// The jackknife prediction of `ys` from `xs`: the rows are split into `parts` contiguous parts;
/// each part is predicted by an estimator trained on the others (eq. 13–14). Returns the
/// predicted rows.
pub fn jackknife(xs: &[Vec<f64>], ys: &[Vec<f64>], parts: usize) -> Result<Vec<Vec<f64>>> {
    let n = xs.len();
    if parts < 2 || n < parts * 2 {
        return Err(Error::Invalid(format!(
            "a {parts}-part jackknife needs at least {} frames, got {n}",
            parts * 2
        )));
    }
    let mut out = vec![Vec::new(); n];
    for p in 0..parts {
        let (lo, hi) = (p * n / parts, (p + 1) * n / parts);
        let tx: Vec<Vec<f64>> = xs[..lo].iter().chain(&xs[hi..]).cloned().collect();
        let ty: Vec<Vec<f64>> = ys[..lo].iter().chain(&ys[hi..]).cloned().collect();
        let est = LinearEstimator::fit(&tx, &ty)?;
        for i in lo..hi {
            out[i] = est.predict(&xs[i]);
        }
    }
    Ok(out)
}

/// Per-column correlation between predicted and measured rows.
pub fn column_correlations(predicted: &[Vec<f64>], measured: &[Vec<f64>]) -> Vec<f64> {
    let nc = measured.first().map_or(0, Vec::len);
    (0..nc)
        .map(|c| {
            let a: Vec<f64> = predicted.iter().map(|r| r[c]).collect();
            let b: Vec<f64> = measured.iter().map(|r| r[c]).collect();
            // A constant column predicts nothing: 0, as the paper's table counts it.
            correlation(&a, &b).unwrap_or(0.0)
        })
        .collect()
}

/// One row of Table 1: a corpus's mean correlations, EMA from face and face from EMA, for 3, 4
/// and 5 coils, and the per-coil mean correlations (EMA from face, 5 coils).
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// Corpus name.
    pub corpus: String,
    /// Frames used.
    pub frames: usize,
    /// EMA from face, K = 3, 4, 5.
    pub ema_from_face: [f64; 3],
    /// Face from EMA, K = 3, 4, 5.
    pub face_from_ema: [f64; 3],
    /// Per coil (in the order given): mean correlation of its coordinates predicted from face.
    pub per_coil: Vec<(String, f64)>,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Computes a table row: `face` rows are N×75 (25 points), `ema` rows N×10 (5 coils × x, y, in
/// the order tongue ×3, jaw, upper lip); K = 3, 4, 5 take the first 2K columns.
pub fn table_row(
    corpus: &str,
    face: &[Vec<f64>],
    ema: &[Vec<f64>],
    coil_names: &[String],
) -> Result<TableRow> {
    let mut row = TableRow {
        corpus: corpus.to_string(),
        frames: face.len(),
        ema_from_face: [0.0; 3],
        face_from_ema: [0.0; 3],
        per_coil: Vec::new(),
    };
    for (ki, k) in [3usize, 4, 5].into_iter().enumerate() {
        let y: Vec<Vec<f64>> = ema.iter().map(|r| r[..2 * k].to_vec()).collect();
        let pe = jackknife(face, &y, 10)?;
        let ce = column_correlations(&pe, &y);
        row.ema_from_face[ki] = mean(&ce);
        let pf = jackknife(&y, face, 10)?;
        row.face_from_ema[ki] = mean(&column_correlations(&pf, face));
        if k == 5 {
            row.per_coil = coil_names
                .iter()
                .enumerate()
                .map(|(c, n)| (n.clone(), mean(&ce[2 * c..2 * c + 2])))
                .collect();
        }
    }
    Ok(row)
}

/// Prints rows in the layout of the paper's Table 1, then the per-coil correlations.
pub fn format_table(rows: &[TableRow]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12}{:>8} | {:^26} | {:^26}",
        "Corpus", "frames", "EMA from face", "Face from EMA"
    );
    let _ = writeln!(
        s,
        "{:<12}{:>8} | {:>8}{:>9}{:>9} | {:>8}{:>9}{:>9}",
        "", "", "3 coils", "4 coils", "5 coils", "3 coils", "4 coils", "5 coils"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<12}{:>8} | {:>8.3}{:>9.3}{:>9.3} | {:>8.3}{:>9.3}{:>9.3}",
            r.corpus,
            r.frames,
            r.ema_from_face[0],
            r.ema_from_face[1],
            r.ema_from_face[2],
            r.face_from_ema[0],
            r.face_from_ema[1],
            r.face_from_ema[2]
        );
    }
    let _ = writeln!(s, "\nPer coil (EMA from face, 5 coils):");
    if let Some(first) = rows.first() {
        let _ = write!(s, "{:<12}", "Corpus");
        for (n, _) in &first.per_coil {
            let _ = write!(s, "{n:>15}");
        }
        s.push('\n');
        for r in rows {
            let _ = write!(s, "{:<12}", r.corpus);
            for (_, c) in &r.per_coil {
                let _ = write!(s, "{c:>15.3}");
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_linear_relation_gives_correlation_one() {
        let xs: Vec<Vec<f64>> = (0..100)
            .map(|i| {
                let t = i as f64 * 0.1;
                vec![t.sin(), (1.3 * t).cos(), t * 0.01]
            })
            .collect();
        let ys: Vec<Vec<f64>> = xs
            .iter()
            .map(|x| vec![2.0 * x[0] - x[1] + 3.0, 0.5 * x[2] + x[0] - 1.0])
            .collect();
        let est = LinearEstimator::fit(&xs, &ys).unwrap();
        let p = est.predict(&xs[7]);
        assert!((p[0] - ys[7][0]).abs() < 1e-9 && (p[1] - ys[7][1]).abs() < 1e-9);
        let pred = jackknife(&xs, &ys, 10).unwrap();
        for c in column_correlations(&pred, &ys) {
            assert!((c - 1.0).abs() < 1e-9, "{c}");
        }
        assert!((correlation(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
    }

    #[test]
    fn correlation_is_undefined_on_degenerate_input() {
        assert_eq!(correlation(&[], &[]), None);
        assert_eq!(correlation(&[1.0], &[2.0]), None);
        assert_eq!(correlation(&[1.0, 1.0, 1.0], &[1.0, 2.0, 3.0]), None);
        assert_eq!(correlation(&[0.3; 5], &[0.3 + 1e-17; 5]), None);
        assert_eq!(correlation(&[1.0, f64::NAN], &[1.0, 2.0]), None);
        // Unequal lengths: the common prefix.
        let r = correlation(&[1.0, 2.0, 3.0, 9.0], &[2.0, 4.0, 6.0]).unwrap();
        assert!((r - 1.0).abs() < 1e-12);
    }

    #[test]
    fn independent_noise_gives_low_correlation() {
        let mut rng = crate::fit::innerlip::Rng::new(9);
        let xs: Vec<Vec<f64>> = (0..400).map(|_| vec![rng.normal(), rng.normal()]).collect();
        let ys: Vec<Vec<f64>> = (0..400).map(|_| vec![rng.normal()]).collect();
        let pred = jackknife(&xs, &ys, 10).unwrap();
        assert!(column_correlations(&pred, &ys)[0].abs() < 0.2);
        assert!(jackknife(&xs[..5], &ys[..5], 10).is_err());
    }
}
