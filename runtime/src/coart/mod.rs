//! Coarticulation: phone-to-parameter mappings, Cohen–Massaro dominance blending with
//! post-blend constraints, streaming evaluation and training from tracks.
//!
//! For parameter `p` and segments `s` with target `T_sp` and centre `c_s` (seconds):
//! `D_sp(t) = α_sp · exp(−θ_sp± · |t − c_s|^c)`,
//! `y_p(t) = (ε·R_p + Σ_s D_sp T_sp) / (ε + Σ_s D_sp)`, where dominance below the mapping's
//! threshold `ε` counts as 0 (that truncation bounds the look-ahead) and the rest target `R`
//! enters with weight `ε` so that far from every segment `y` is the rest.

mod compiled;
mod default;
mod evaluator;
pub mod mapping;
mod stream;
pub mod train;

pub use compiled::Fallback;
pub use default::default_mapping;
pub use evaluator::Evaluator;
pub use mapping::{Bound, Constraint, Mapping, PhoneEntry, Undershoot};
pub use stream::{Stream, MAX_PENDING, OPEN_SEGMENT_S};

#[cfg(test)]
mod tests;
