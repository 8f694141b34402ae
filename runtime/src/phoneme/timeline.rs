//! Phone segments on a time axis, and the one rule that turns any sequence of pushed segments
//! into a well-formed timeline (used by the file readers, the batch evaluator and the streaming
//! timeline alike, so that they agree exactly).

use serde::{Deserialize, Serialize};

use super::inventory::{is_pause, PAUSE};

/// One phone on the time axis. Times are seconds from the start of the utterance.
///
/// Guarantees inside a [`Timeline`]: `start` and `end` are finite, `start < end`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// IPA symbol (possibly with a length mark, `aː`); [`PAUSE`] (`_`) for silence.
    pub phone: String,
    /// Onset, seconds.
    pub start: f64,
    /// Offset, seconds.
    pub end: f64,
}

impl Segment {
    /// A segment; pause labels (`sil`, `_`, empty, …) become [`PAUSE`].
    pub fn new(phone: &str, start: f64, end: f64) -> Segment {
        let phone = if is_pause(phone) {
            PAUSE.to_string()
        } else {
            phone.trim().to_string()
        };
        Segment { phone, start, end }
    }

    /// The centre `(start + end) / 2`, seconds.
    pub fn centre(&self) -> f64 {
        0.5 * (self.start + self.end)
    }

    /// Duration, seconds.
    pub fn duration(&self) -> f64 {
        self.end - self.start
    }

    /// Whether the segment is silence.
    pub fn is_pause(&self) -> bool {
        self.phone == PAUSE
    }
}

/// Why a pushed segment was not accepted.
#[derive(Debug, Clone, PartialEq)]
pub enum Rejected {
    /// A time is NaN or infinite, or the end is not after the start.
    Malformed(String),
    /// The onset is before the onset of the last accepted segment (out of order).
    OutOfOrder {
        /// Onset of the rejected segment, seconds.
        onset: f64,
        /// Onset of the last accepted segment, seconds.
        last_onset: f64,
    },
}

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejected::Malformed(m) => write!(f, "{m}"),
            Rejected::OutOfOrder { onset, last_onset } => write!(
                f,
                "onset {onset:.4} s is before the onset {last_onset:.4} s of the previous segment"
            ),
        }
    }
}

/// Appends `seg` to `segs` by the timeline rule:
///
/// 1. Times must be finite and `end > start`, else the segment is rejected.
/// 2. An onset before the previous segment's onset is rejected (out of order).
/// 3. An onset before the previous segment's end cuts the previous segment at that onset (the
///    newer segment wins); a previous segment cut to nothing is removed.
/// 4. A gap after the previous segment's end is filled with a pause; so is a gap between 0 and
///    the first segment's onset (when the onset is positive).
///
/// Only the last segment is ever changed by a later push (rule 3), which is what lets the
/// streaming timeline finalise everything before it.
pub fn push_segment(segs: &mut Vec<Segment>, seg: Segment) -> Result<(), Rejected> {
    if !(seg.start.is_finite() && seg.end.is_finite()) {
        return Err(Rejected::Malformed(format!(
            "segment `{}` has a non-finite time",
            seg.phone
        )));
    }
    if seg.end <= seg.start {
        return Err(Rejected::Malformed(format!(
            "segment `{}`: end {:.4} s is not after start {:.4} s",
            seg.phone, seg.end, seg.start
        )));
    }
    match segs.last_mut() {
        None => {
            if seg.start > 0.0 {
                segs.push(Segment::new(PAUSE, 0.0, seg.start));
            }
        }
        Some(prev) => {
            if seg.start < prev.start {
                return Err(Rejected::OutOfOrder {
                    onset: seg.start,
                    last_onset: prev.start,
                });
            }
            if seg.start < prev.end {
                prev.end = seg.start;
                if prev.end <= prev.start {
                    segs.pop();
                }
            } else if seg.start > prev.end {
                let gap = Segment::new(PAUSE, prev.end, seg.start);
                segs.push(gap);
            }
        }
    }
    segs.push(seg);
    Ok(())
}

/// A well-formed sequence of segments: ordered, contiguous from its first onset, no overlaps,
/// gaps filled with pauses (see [`push_segment`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Timeline {
    segments: Vec<Segment>,
}

impl Timeline {
    /// An empty timeline.
    pub fn new() -> Timeline {
        Timeline::default()
    }

    /// Builds a timeline from segments by [`push_segment`]; the first rejected segment gives
    /// an error naming its index.
    pub fn from_segments(segs: impl IntoIterator<Item = Segment>) -> Result<Timeline, String> {
        let mut t = Timeline::new();
        for (i, s) in segs.into_iter().enumerate() {
            t.push(s).map_err(|e| format!("segment {}: {e}", i + 1))?;
        }
        Ok(t)
    }

    /// Appends a segment by the timeline rule of [`push_segment`].
    pub fn push(&mut self, seg: Segment) -> Result<(), Rejected> {
        push_segment(&mut self.segments, seg)
    }

    /// The segments, in order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// End of the last segment (0 when empty), seconds.
    pub fn end(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.end)
    }

    /// Whether there are no segments.
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// A copy with a pause of `seconds` before (shifting everything later) and after.
    pub fn padded(&self, seconds: f64) -> Timeline {
        let mut t = Timeline::new();
        for s in &self.segments {
            let _ = t.push(Segment::new(&s.phone, s.start + seconds, s.end + seconds));
        }
        let end = t.end();
        let _ = t.push(Segment::new(PAUSE, end, end + seconds));
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_fill_overlaps_cut_and_disorder_rejects() {
        let mut t = Timeline::new();
        t.push(Segment::new("a", 0.1, 0.2)).unwrap();
        t.push(Segment::new("p", 0.25, 0.35)).unwrap();
        t.push(Segment::new("a", 0.3, 0.5)).unwrap();
        let s = t.segments();
        let phones: Vec<_> = s.iter().map(|s| s.phone.as_str()).collect();
        assert_eq!(phones, ["_", "a", "_", "p", "a"]);
        assert_eq!(s[3].end, 0.3);
        assert!(matches!(
            t.push(Segment::new("m", 0.2, 0.6)),
            Err(Rejected::OutOfOrder { .. })
        ));
        assert!(t.push(Segment::new("m", 0.6, 0.6)).is_err());
        assert!(t.push(Segment::new("m", f64::NAN, 0.7)).is_err());
        // A same-onset segment replaces the previous one.
        t.push(Segment::new("m", 0.3, 0.6)).unwrap();
        assert_eq!(t.segments().last().unwrap().phone, "m");
        assert_eq!(t.segments().len(), 5);
        t.push(Segment::new("sil", 0.7, 0.8)).unwrap();
        assert_eq!(t.segments().len(), 7, "a gap pause, then the pause");
    }
}
