//! The quantities [`search_placement`](super::search_placement) estimates: their grids, their
//! Gaussian priors and the estimate's report (moves in prior standard deviations, edges,
//! warnings).

/// Gains of the lip and of the tongue displacement fields [`search_placement`](super::search_placement) tries.
pub const MOTION_GAINS: [f64; 7] = [0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0];

/// Moves of the jaw pivot (mm, up and forward) [`search_placement`](super::search_placement) tries.
pub const JAW_PIVOT_MOVES: [f64; 7] = [-12.0, -8.0, -4.0, 0.0, 4.0, 8.0, 12.0];

/// Rotations (degrees) of the EMA placement [`search_placement`](super::search_placement) tries in its first round.
pub const PLACEMENT_ANGLES: [f64; 9] = [-16.0, -12.0, -8.0, -4.0, 0.0, 4.0, 8.0, 12.0, 16.0];

/// Tongue scales [`search_placement`](super::search_placement) tries.
pub const TONGUE_SCALES: [f64; 9] = [0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2];

/// Finer steps (degrees) about the best rotation [`search_placement`](super::search_placement) tries after each sweep.
pub(super) const FINE_ANGLES: [f64; 6] = [-6.0, -3.0, -1.5, 1.5, 3.0, 6.0];

/// One quantity [`search_placement`](super::search_placement) estimates, with its Gaussian prior: the speaker differs
/// from the model by about `sd` (one standard deviation) around `mean`.
#[derive(Debug, Clone, Copy)]
pub struct Prior {
    /// Name (as in the report).
    pub name: &'static str,
    /// Unit of the value ("" for a ratio).
    pub unit: &'static str,
    /// Prior mean (the model's own value).
    pub mean: f64,
    /// Prior standard deviation.
    pub sd: f64,
    /// The search's range: its smallest and largest candidate.
    pub range: (f64, f64),
    /// Why this width.
    pub why: &'static str,
}

/// The priors of [`search_placement`](super::search_placement)'s quantities, in [`PlacementEstimate::values`] order.
/// Widths are anatomical arguments, not fitted (docs/recordings.md):
pub const PRIORS: [Prior; 6] = [
    Prior {
        name: "rotation",
        unit: "deg",
        mean: 0.0,
        sd: 6.0,
        range: (-16.0, 16.0),
        why: "the head-fixed reference coils place the EMA; with one reference coil its axes are \
              the occlusal plane's, whose angle to the Frankfort plane varies about ±5° among adults",
    },
    Prior {
        name: "tongue_scale",
        unit: "",
        mean: 1.0,
        sd: 0.1,
        range: (0.8, 1.2),
        why: "adult tongue (and oral cavity) length differs by about ±10 % between speakers, \
              most of it between women and men",
    },
    Prior {
        name: "jaw_pivot_up",
        unit: "mm",
        mean: 0.0,
        sd: 5.0,
        range: (-12.0, 12.0),
        why: "the condyle's place relative to the incisors differs by a few mm between adults, and \
              the condyle's forward glide in speech moves the effective pivot by a few mm more",
    },
    Prior {
        name: "jaw_pivot_forward",
        unit: "mm",
        mean: 0.0,
        sd: 5.0,
        range: (-12.0, 12.0),
        why: "as for jaw_pivot_up",
    },
    Prior {
        name: "lip_gain",
        unit: "",
        mean: 1.0,
        sd: 0.25,
        range: (0.5, 2.0),
        why: "the model's lips move 4-9 mm per unit of a lip parameter, the span of real lip coil \
              excursions in speech (a few mm to about 10 mm): a speaker's lips should not need \
              more than a quarter more or less",
    },
    Prior {
        name: "tongue_gain",
        unit: "",
        mean: 1.0,
        sd: 0.25,
        range: (0.5, 2.0),
        why: "the model's tongue points move 5-12 mm per unit, as real tongue coils do between \
              vowels; the tongue's size is the tongue scale's business",
    },
];

/// Millimetres of the placement score per squared prior standard deviation (the MAP estimate's
/// prior term, `PRIOR_COST · Σ zᵢ²`): moving a quantity by 2 sd must buy 0.2 mm of mean coil
/// residual. A design choice, not fitted.
pub const PRIOR_COST: f64 = 0.05;

/// What [`search_placement`](super::search_placement) estimated, with how far each quantity moved from its prior.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementEstimate {
    /// In [`PRIORS`] order: the EMA placement's rotation about the upper incisor (degrees), the
    /// tongue scale, the jaw pivot's move up and forward (mm), the lip and the tongue gains.
    pub values: [f64; 6],
    /// The score (mm), the prior term included.
    pub score: f64,
    /// The prior term of the score, mm.
    pub prior_cost: f64,
}

impl PlacementEstimate {
    /// How far each value moved from its prior mean, in prior standard deviations.
    pub fn moved_sd(&self) -> [f64; 6] {
        std::array::from_fn(|i| (self.values[i] - PRIORS[i].mean) / PRIORS[i].sd)
    }

    /// Which values sit at an edge of the search's range (the data wanted more than the range
    /// allows, or the prior could not hold it).
    pub fn at_edge(&self) -> [bool; 6] {
        std::array::from_fn(|i| {
            let (lo, hi) = PRIORS[i].range;
            let v = self.values[i];
            v <= lo + 1e-9 || v >= hi - 1e-9
        })
    }

    /// Warnings: a value at its range's edge, or more than 2 prior standard deviations out.
    pub fn warnings(&self) -> Vec<String> {
        let (z, edge) = (self.moved_sd(), self.at_edge());
        let mut out = Vec::new();
        for (i, p) in PRIORS.iter().enumerate() {
            if edge[i] {
                out.push(format!(
                    "placement search: {} = {:.2}{} sits at the edge of its range [{}, {}]: \
                     the data ask for more than the search allows (check the coil placement \
                     and the channel mapping)",
                    p.name, self.values[i], p.unit, p.range.0, p.range.1
                ));
            } else if z[i].abs() > 2.0 {
                out.push(format!(
                    "placement search: {} = {:.2}{} is {:+.1} prior standard deviations from {}",
                    p.name, self.values[i], p.unit, z[i], p.mean
                ));
            }
        }
        out
    }

    /// The prior term for `values`, mm.
    pub fn prior_cost_of(values: &[f64; 6]) -> f64 {
        PRIOR_COST
            * values
                .iter()
                .zip(&PRIORS)
                .map(|(v, p)| ((v - p.mean) / p.sd).powi(2))
                .sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_reports_its_moves_in_prior_sds_and_its_edges() {
        let mut v = PRIORS.map(|p| p.mean);
        v[2] = PRIORS[2].mean + 2.2 * PRIORS[2].sd;
        v[4] = PRIORS[4].range.1;
        let e = PlacementEstimate {
            values: v,
            score: 1.0,
            prior_cost: PlacementEstimate::prior_cost_of(&v),
        };
        let z = e.moved_sd();
        assert!((z[2] - 2.2).abs() < 1e-12 && z[0] == 0.0 && z[1] == 0.0);
        assert_eq!(e.at_edge(), [false, false, false, false, true, false]);
        let w = e.warnings();
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[0].contains("jaw_pivot_up") && w[0].contains("+2.2"),
            "{w:?}"
        );
        assert!(w[1].contains("lip_gain") && w[1].contains("edge"), "{w:?}");
        let want = PRIOR_COST * (2.2f64.powi(2) + ((v[4] - 1.0) / PRIORS[4].sd).powi(2));
        assert!((e.prior_cost - want).abs() < 1e-12);
        // Every grid lies inside its prior's stated range, and the range's ends are on it.
        for (grid, p) in [
            (&TONGUE_SCALES[..], PRIORS[1]),
            (&JAW_PIVOT_MOVES[..], PRIORS[2]),
            (&MOTION_GAINS[..], PRIORS[4]),
            (&PLACEMENT_ANGLES[..], PRIORS[0]),
        ] {
            assert_eq!((grid[0], grid[grid.len() - 1]), p.range, "{}", p.name);
        }
    }
}
