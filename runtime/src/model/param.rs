//! Articulatory parameters: names, neutral values, valid intervals and hard limits.
//!
//! Parameters are dimensionless so that a mapping made for one head carries over to another:
//! 0 is neutral, one-sided parameters run over [0, 1], two-sided ones over [−1, 1], and 1 is the
//! model's largest physiological excursion. For tongue parameters the valid interval is a *soft*
//! limit (the paper's eq. 11): values beyond it are allowed, at a cost when fitting, up to a hard
//! limit that deformation clamps to. The default head's `lower_lip_depress` is soft too (hard
//! limit 1.5, fitted beyond 1 without eq. 11's cost, which the paper defines for the tongue).

use serde::{Deserialize, Serialize};

/// The articulatory parameters of the default head, in their canonical order: the paper's
/// twelve ([`PAPER_PARAMETERS`]), then `tongue_advance`, the whole tongue forward or back (the
/// "tongue advance" of Engwall's KTH tongue model, which the paper's four tongue components
/// lack; docs/recordings.md says why it was added).
pub const ARTICULATORY_PARAMETERS: [&str; 13] = [
    "jaw_open",
    "jaw_shift",
    "jaw_thrust",
    "lip_rounding",
    "upper_lip_raise",
    "lower_lip_depress",
    "upper_lip_retract",
    "lower_lip_retract",
    "tongue_dorsum_raise",
    "tongue_body_raise",
    "tongue_tip_raise",
    "tongue_tip_advance",
    "tongue_advance",
];

/// The twelve articulatory parameters of the paper, in their canonical order (the first twelve
/// of [`ARTICULATORY_PARAMETERS`]). The weight maps (`weights`) read these, so that a map made
/// before a parameter was added stays valid.
pub const PAPER_PARAMETERS: [&str; 12] = match ARTICULATORY_PARAMETERS.first_chunk::<12>() {
    Some(paper) => *paper,
    None => unreachable!(),
};

/// The expression parameters of the default head, in their canonical order after the
/// articulatory ones (issue 14): eyelids, gaze, head rotation about the neck, brows, mouth
/// corners, cheeks and nose. Front ends address them by name; imported heads may lack any.
pub const EXPRESSION_PARAMETERS: [&str; 15] = [
    "eye_blink_left",
    "eye_blink_right",
    "eye_yaw",
    "eye_pitch",
    "eye_vergence",
    "head_yaw",
    "head_pitch",
    "head_roll",
    "brow_inner_raise",
    "brow_outer_raise",
    "brow_lower",
    "smile",
    "frown",
    "cheek_raise",
    "nose_wrinkle",
];

/// Which articulator a parameter belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamGroup {
    /// Jaw rotation and translation.
    Jaw,
    /// Lip shape.
    Lips,
    /// Tongue components (soft limits, eq. 11).
    Tongue,
    /// Expression channels: eyelids, gaze, head rotation, brows, smile (not articulatory;
    /// fitting and coarticulation leave them at neutral).
    Expression,
    /// Anything else a model adds (an imported head's extra shapes).
    Other,
}

impl ParamGroup {
    /// The group's name as files write it (`jaw`, `lips`, `tongue`, `expression`, `other`).
    pub fn name(self) -> &'static str {
        match self {
            ParamGroup::Jaw => "jaw",
            ParamGroup::Lips => "lips",
            ParamGroup::Tongue => "tongue",
            ParamGroup::Expression => "expression",
            ParamGroup::Other => "other",
        }
    }
}

/// One named, dimensionless model parameter.
///
/// Guarantees (checked by [`Parameter::validate`]): all numbers are finite,
/// `hard_min <= min <= neutral <= max <= hard_max`, and `min < max`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// Public name, e.g. `jaw_open`.
    pub name: String,
    /// Articulator group.
    pub group: ParamGroup,
    /// Neutral (rest) value; 0 for the articulatory parameters.
    pub neutral: f32,
    /// Lower end of the valid interval (`a_i` of eq. 11).
    pub min: f32,
    /// Upper end of the valid interval (`b_i` of eq. 11).
    pub max: f32,
    /// Lowest value deformation accepts (values below are clamped). Equals `min` unless soft.
    pub hard_min: f32,
    /// Highest value deformation accepts (values above are clamped). Equals `max` unless soft.
    pub hard_max: f32,
    /// Whether the valid interval is a soft limit (tongue parameters, the default head's
    /// `lower_lip_depress`).
    pub soft: bool,
    /// One line for people: what the parameter does.
    #[serde(default)]
    pub description: String,
}

impl Parameter {
    /// A one-sided parameter over [0, 1] with hard limits equal to the valid interval.
    pub fn one_sided(name: &str, group: ParamGroup, description: &str) -> Self {
        Parameter {
            name: name.to_string(),
            group,
            neutral: 0.0,
            min: 0.0,
            max: 1.0,
            hard_min: 0.0,
            hard_max: 1.0,
            soft: false,
            description: description.to_string(),
        }
    }

    /// A two-sided parameter over [−1, 1] with hard limits equal to the valid interval.
    pub fn two_sided(name: &str, group: ParamGroup, description: &str) -> Self {
        Parameter {
            min: -1.0,
            hard_min: -1.0,
            ..Parameter::one_sided(name, group, description)
        }
    }

    /// A two-sided tongue parameter over [−1, 1], soft, with hard limits at ±`hard`.
    pub fn tongue(name: &str, hard: f32, description: &str) -> Self {
        Parameter {
            hard_min: -hard,
            hard_max: hard,
            soft: true,
            ..Parameter::two_sided(name, ParamGroup::Tongue, description)
        }
    }

    /// Clamps `value` to the hard limits (what deformation uses). NaN becomes the neutral value.
    pub fn clamp_hard(&self, value: f32) -> f32 {
        if value.is_nan() {
            self.neutral
        } else {
            value.clamp(self.hard_min, self.hard_max)
        }
    }

    /// The soft-limit penalty of eq. 11 for this parameter:
    /// `(a − min(y, a))² + (max(y, b) − b)²`.
    pub fn range_penalty(&self, value: f32) -> f32 {
        let below = self.min - value.min(self.min);
        let above = value.max(self.max) - self.max;
        below * below + above * above
    }

    /// Checks the guarantees stated on the type.
    pub fn validate(&self) -> Result<(), String> {
        let nums = [
            self.neutral,
            self.min,
            self.max,
            self.hard_min,
            self.hard_max,
        ];
        if nums.iter().any(|v| !v.is_finite()) {
            return Err(format!("parameter `{}` has a non-finite limit", self.name));
        }
        if self.name.is_empty() {
            return Err("a parameter has an empty name".into());
        }
        let ordered = self.hard_min <= self.min
            && self.min <= self.neutral
            && self.neutral <= self.max
            && self.max <= self.hard_max
            && self.min < self.max;
        if !ordered {
            return Err(format!(
                "parameter `{}`: limits must satisfy hard_min <= min <= neutral <= max <= hard_max and min < max (got {} {} {} {} {})",
                self.name, self.hard_min, self.min, self.neutral, self.max, self.hard_max
            ));
        }
        Ok(())
    }
}

/// The standard parameter table of the default head: the articulatory parameters
/// ([`ARTICULATORY_PARAMETERS`]).
pub fn standard_parameters() -> Vec<Parameter> {
    use ParamGroup::*;
    vec![
        Parameter::one_sided(
            "jaw_open",
            Jaw,
            "jaw rotation about the condyle axis; 1 gives the widest incisor gap",
        ),
        Parameter::two_sided(
            "jaw_shift",
            Jaw,
            "lateral jaw movement, positive towards the subject's left",
        ),
        Parameter::two_sided(
            "jaw_thrust",
            Jaw,
            "jaw protrusion (positive) and retraction (negative)",
        ),
        Parameter::one_sided("lip_rounding", Lips, "rounding and protrusion of both lips"),
        Parameter::one_sided("upper_lip_raise", Lips, "upper lip raised off the teeth"),
        // Soft: speakers whose lower lip moves further from the jaw than the default head's
        // speech range (a larger or more mobile mouth) are fitted up to 1.5 instead of held
        // at its edge; the default mapping stays within [0, 1].
        Parameter {
            hard_max: 1.5,
            soft: true,
            ..Parameter::one_sided(
                "lower_lip_depress",
                Lips,
                "lower lip pulled down from the teeth",
            )
        },
        Parameter::one_sided("upper_lip_retract", Lips, "upper lip pulled back and in"),
        Parameter::one_sided(
            "lower_lip_retract",
            Lips,
            "lower lip pulled back and in, towards the upper teeth (/f v/)",
        ),
        Parameter::tongue(
            "tongue_dorsum_raise",
            1.5,
            "raises the back of the tongue towards the soft palate (velars)",
        ),
        Parameter::tongue(
            "tongue_body_raise",
            1.5,
            "raises the tongue body towards the hard palate (front vowels, palatals)",
        ),
        Parameter::tongue(
            "tongue_tip_raise",
            1.5,
            "raises the tongue tip towards the alveolar ridge",
        ),
        Parameter::tongue(
            "tongue_tip_advance",
            1.5,
            "moves the tongue tip forward (positive) or back (negative)",
        ),
        Parameter::tongue(
            "tongue_advance",
            1.5,
            "moves the whole tongue forward (positive: front vowels) or back (negative: back \
             vowels, pharyngeals)",
        ),
    ]
}

/// The expression parameter table of the default head, in [`EXPRESSION_PARAMETERS`] order.
/// Angles per unit and the vergence scale are stated in each description.
pub fn expression_parameters() -> Vec<Parameter> {
    use ParamGroup::Expression;
    let one = |name: &str, d: &str| Parameter::one_sided(name, Expression, d);
    let two = |name: &str, d: &str| Parameter::two_sided(name, Expression, d);
    vec![
        one("eye_blink_left", "the subject's left upper eyelid closed at 1"),
        one("eye_blink_right", "the subject's right upper eyelid closed at 1"),
        two(
            "eye_yaw",
            "both eyes turn, positive towards the subject's left; 1 is 30 degrees",
        ),
        two(
            "eye_pitch",
            "both eyes turn, positive up; 1 is 25 degrees; the upper lids follow",
        ),
        one(
            "eye_vergence",
            "convergence: 100 mm divided by the fixation distance (0 is infinity, 1 is 10 cm)",
        ),
        two(
            "head_yaw",
            "head turns about the neck, positive towards the subject's left; 1 is 30 degrees",
        ),
        two("head_pitch", "head tilts about the neck, positive chin up; 1 is 20 degrees"),
        two(
            "head_roll",
            "head rolls about the neck, positive top of the head to the subject's left; 1 is 15 degrees",
        ),
        one("brow_inner_raise", "inner ends of both brows raised"),
        one("brow_outer_raise", "outer ends of both brows raised"),
        one("brow_lower", "both brows lowered and drawn together (frown)"),
        one("smile", "mouth corners pulled up and back, cheeks raised"),
        one("frown", "mouth corners pulled down"),
        one("cheek_raise", "cheeks raised (squint)"),
        one("nose_wrinkle", "nose wrinkled, upper lip pulled up at the sides (sneer)"),
    ]
}
