//! The paper's pipeline (sections 4–5): recording readers, a simulated speaker and session,
//! pre-processing, inner-lip estimation (eq. 1–6), the objective (eq. 7–12) on a sparse
//! evaluator with analytic Jacobians, the per-frame optimiser, and the session pipeline, one
//! module per step: [`session`] (alignment, 4.1), [`reference`] (reference frame and pose),
//! [`placement`] (EMA placement and its search), [`attach`] (virtual markers, eq. 7, and their
//! refinement), [`frames`] (per-frame fit, 4.3), [`resynth`] (the steps together),
//! [`accuracy`] (against a simulator's truth) and [`correlation`] (section 5).
//!
//! Formats: `docs/recordings.md`.

pub mod accuracy;
pub mod attach;
pub mod c3d;
pub mod corpus;
pub mod correlation;
pub mod formats;
pub mod frames;
pub mod gauge;
pub mod holdout;
pub mod innerlip;
pub mod labels;
pub mod layout;
pub mod objective;
pub mod optimiser;
pub mod placement;
pub mod preprocess;
pub mod recording;
pub mod reference;
pub mod report;
pub mod resynth;
pub mod session;
pub mod session_dir;
pub mod simulate;
pub mod sparse;

pub use accuracy::{accuracy, Accuracy};
pub use attach::{
    point_landmark, refine_coils, refine_markers, virtual_markers, Attach, COIL_HEIGHT_WEIGHT,
    COIL_STRIP, MARKER_HEIGHT, REFINE_RADIUS,
};
pub use correlation::{correlation_rows, CORRELATION_COILS};
pub use formats::{read_ema, read_markers, EmaFormat, EmaOptions};
pub use frames::{
    fit_utterance, objective, observable, optimiser, still_observable, Fitted, OBSERVABLE_MM,
};
pub use gauge::{gauge_shift, phonetic_means, GAUGED, GAUGED_FROM_EMA_ALONE};
pub use holdout::{predict_held_out, without_coil, HeldOut, HOLD_OUT_COILS};
pub use innerlip::{add_inner_lips, outer_lips};
pub use layout::{check_layout, LayoutFixes};
pub use objective::{Distance, Objective, Target, Weights};
pub use optimiser::{FrameFit, Optimiser, Settings};
pub use placement::{
    move_jaw_pivot, scale_group, scale_tongue, search_placement, unscale_tongue, PlacementEstimate,
    Prior, JAW_PIVOT_MOVES, MOTION_GAINS, PLACEMENT_ANGLES, PRIORS, PRIOR_COST, SATURATION_COST,
    TONGUE_SCALES,
};
pub use recording::{EmaRecording, MarkerRecording};
pub use reference::{
    choose_reference, estimate_reference, find_reference, find_reference_segment, reference_row,
    rest_parameters, ReferenceKind, FREEWAY_SPACE_MM,
};
pub use resynth::{resynthesise, thread_cpu_seconds, Options, Resynthesis};
pub use session::{Prepared, Recording, Session, FITTED_COILS, MARKER_CUTOFF, MOUNT_CUTOFF};
pub use sparse::SparseModel;
