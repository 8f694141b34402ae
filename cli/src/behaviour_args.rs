//! The behaviour options every video command (`say`, `render`, `play`) shares: idle
//! behaviour (blinks, gaze, head motion, brows; on by default), mood, gaze target, seed and
//! an event file. See docs/behaviour.md.

use clap::Args;
use talkinghead::behaviour::{read_events, GazeTarget, Mood, Settings};
use talkinghead::render::Camera;
use talkinghead::{Error, Head, Result};

/// Behaviour options of a video command.
#[derive(Args, Debug, Clone, Default)]
pub struct BehaviourArgs {
    /// No idle behaviour: no blinks, gaze, head motion or brow raises (the frames of a head
    /// without a behaviour layer; a --mood or --events still applies).
    #[arg(long)]
    pub no_idle: bool,
    /// No blinks.
    #[arg(long)]
    pub no_blink: bool,
    /// No gaze generator (fixation, saccades, aversion): the eyes stay at rest.
    #[arg(long)]
    pub no_gaze: bool,
    /// No head motion (idle sway, nods, tilts).
    #[arg(long)]
    pub no_head_motion: bool,
    /// No brow raises on accents and questions.
    #[arg(long)]
    pub no_brows: bool,
    /// Seed of the behaviour's random draws (the same seed gives the same frames).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A mood over the speech: neutral, happy, sad, angry, surprised, thinking or a mood file
    /// NAME.json, with an intensity in [0, 1] after a colon (`happy:0.6`; default 1).
    #[arg(long, value_name = "NAME[:INTENSITY]")]
    pub mood: Option<String>,
    /// Where the eyes look: camera (the view's camera), away, or X,Y,Z millimetres from the
    /// midpoint between the eyes (x to the subject's left, y up, z forward).
    #[arg(long, value_name = "camera|away|X,Y,Z", allow_hyphen_values = true)]
    pub gaze: Option<String>,
    /// A behaviour event file: mood and gaze changes at times (JSON; see docs/formats.md).
    #[arg(long, value_name = "FILE.json")]
    pub events: Option<std::path::PathBuf>,
}

/// The time a command-line mood or gaze takes effect: long before the first frame.
const FROM_START_S: f64 = -1e9;

/// Parses `NAME[:INTENSITY]`.
fn parse_mood(s: &str) -> Result<(Mood, f32)> {
    let (name, intensity) = match s.rsplit_once(':') {
        Some((n, i)) if !n.is_empty() && i.trim().parse::<f32>().is_ok() => {
            (n, i.trim().parse::<f32>().unwrap_or(1.0))
        }
        _ => (s, 1.0),
    };
    if !(0.0..=1.0).contains(&intensity) {
        return Err(Error::Invalid(format!(
            "--mood `{s}`: the intensity {intensity} must lie in [0, 1]"
        )));
    }
    let mood = Mood::named_or_file(name).map_err(|e| Error::Invalid(format!("--mood: {e}")))?;
    Ok((mood, intensity))
}

impl BehaviourArgs {
    /// Whether any behaviour is asked for.
    fn any(&self) -> bool {
        !self.no_idle || self.mood.is_some() || self.gaze.is_some() || self.events.is_some()
    }

    /// Puts the behaviour layer on `head` (none with `--no-idle` and no mood or events);
    /// `camera` is the view's camera, the gaze target `camera` when it faces the head (within
    /// 45° of the front).
    pub fn apply(&self, head: &mut Head, camera: Option<Camera>) -> Result<()> {
        if !self.any() {
            return Ok(());
        }
        let idle = !self.no_idle;
        let settings = Settings {
            seed: self.seed,
            blink: idle && !self.no_blink,
            gaze: idle && !self.no_gaze,
            head_motion: idle && !self.no_head_motion,
            brows: idle && !self.no_brows,
        };
        head.enable_behaviour(settings);
        let model = head.model().clone();
        let b = head.behaviour_mut();
        if let Some(c) = camera.filter(|c| c.azimuth_deg.abs() <= 45.0) {
            let (az, el) = (
                f64::from(c.azimuth_deg).to_radians(),
                f64::from(c.elevation_deg).to_radians(),
            );
            b.set_camera([
                600.0 * az.sin() * el.cos(),
                600.0 * el.sin(),
                600.0 * az.cos() * el.cos(),
            ])?;
        }
        if let Some(g) = &self.gaze {
            let target =
                GazeTarget::parse(g).map_err(|e| Error::Invalid(format!("--gaze: {e}")))?;
            b.set_gaze(target, FROM_START_S)?;
        }
        let mut notes = Vec::new();
        if let Some(m) = &self.mood {
            let (mood, intensity) = parse_mood(m)?;
            notes.extend(
                b.set_mood(&model, &mood, intensity, FROM_START_S, 0.0)?
                    .into_iter()
                    .map(|p| format!("--mood {m}: the model has no `{p}`")),
            );
        }
        if let Some(path) = &self.events {
            notes.extend(read_events(path, &model, b)?);
        }
        for n in notes {
            eprintln!("talkinghead: note: {n} (skipped)");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moods_parse_with_an_intensity() {
        let (m, i) = parse_mood("happy:0.5").unwrap();
        assert_eq!((m.name.as_str(), i), ("happy", 0.5));
        assert_eq!(parse_mood("sad").unwrap().1, 1.0);
        assert!(parse_mood("happy:2").is_err());
        assert!(parse_mood("grumpy").is_err());
    }
}
