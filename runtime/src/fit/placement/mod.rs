//! The EMA placement and the speaker's differences from the model: the EMA's midsagittal
//! placement at alignment (`initial.rs`), and its search (`search.rs`) with the jaw pivot, the
//! motion gains and the tongue's scale (coils attached from the data), the model edits that
//! search applies (`speaker.rs`) and its priors and report (`estimate.rs`).

mod estimate;
mod initial;
mod search;
mod speaker;

pub use estimate::{
    PlacementEstimate, Prior, JAW_PIVOT_MOVES, MOTION_GAINS, PLACEMENT_ANGLES, PRIORS, PRIOR_COST,
    TONGUE_SCALES,
};
pub(super) use initial::{place_at_landmarks, place_from_references};
pub use search::{search_coil_sites, search_placement, COIL_SEARCH_FRAMES, SATURATION_COST};
pub use speaker::{move_jaw_pivot, scale_group, scale_tongue, unscale_tongue};
