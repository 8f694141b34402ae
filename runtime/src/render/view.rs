//! Views and camera framing.
//!
//! Cameras orbit the model's bounding box (head frame, millimetres: x to the subject's left,
//! y up, z forward). Azimuth 0 puts the camera in front of the face, +90° on the subject's left
//! (+x), which shows the profile facing the left edge of the image as phonetics figures do.

use std::fmt;
use std::str::FromStr;

use glam::{Mat4, Vec3};

use crate::error::{Error, Result};
use crate::model::Model;

/// `Display` by `name()` and `FromStr` by name or alias (ignoring case, surrounding space, and
/// `_` for `-`) for an enum with `ALL` and `name()`; `$what` names it in errors.
macro_rules! named_enum {
    ($ty:ident, $what:literal, [$($alias:literal => $name:literal),* $(,)?]) => {
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $ty {
            type Err = Error;
            fn from_str(s: &str) -> Result<$ty> {
                parse_named(s, &$ty::ALL, $ty::name, &[$(($alias, $name)),*], $what)
            }
        }
    };
}

/// The value of `all` whose `name` is `s` or the name an alias of `s` stands for.
fn parse_named<T: Copy>(
    s: &str,
    all: &[T],
    name: fn(T) -> &'static str,
    aliases: &[(&str, &str)],
    what: &str,
) -> Result<T> {
    let key = s.trim().to_ascii_lowercase().replace('_', "-");
    let key = aliases
        .iter()
        .find(|(alias, _)| *alias == key)
        .map_or(key.as_str(), |&(_, n)| n);
    all.iter()
        .copied()
        .find(|&v| name(v) == key)
        .ok_or_else(|| {
            let names: Vec<&str> = all.iter().map(|&v| name(v)).collect();
            Error::Invalid(format!(
                "unknown {what} `{s}`; valid {what}s: {}",
                names.join(", ")
            ))
        })
}

/// What to show: a camera direction and a way of drawing the skin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum View {
    /// Opaque head from the front.
    Front,
    /// Opaque head from the subject's left, facing the left edge of the image.
    Profile,
    /// Opaque head from 35° to the subject's left and a little above.
    ThreeQuarter,
    /// Translucent skin and lips over opaque teeth, tongue, mouth cavity and eyes, from the
    /// same angle as [`View::ThreeQuarter`] but further to the side.
    Xray,
    /// The head cut at the midsagittal plane x = 0, seen from the cut (see [`CutSide`]); cut
    /// surfaces are drawn flat in a per-material section colour.
    Cutaway,
}

impl View {
    /// Every view, in the order of the CLI's help.
    pub const ALL: [View; 5] = [
        View::Front,
        View::Profile,
        View::ThreeQuarter,
        View::Xray,
        View::Cutaway,
    ];

    /// The name used on the command line (`front`, `profile`, `three-quarter`, `xray`, `cutaway`).
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Profile => "profile",
            View::ThreeQuarter => "three-quarter",
            View::Xray => "xray",
            View::Cutaway => "cutaway",
        }
    }
}

named_enum!(View, "view", [
    "three-quarters" => "three-quarter",
    "3/4" => "three-quarter",
    "threequarter" => "three-quarter",
    "x-ray" => "xray",
    "translucent" => "xray",
    "cut" => "cutaway",
    "cut-away" => "cutaway",
    "midsagittal" => "cutaway",
    "sagittal" => "cutaway",
    "side" => "profile",
]);

/// Which half of the head the cut-away view keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CutSide {
    /// Keep the subject's right half (x ≤ 0), seen from the left: the face looks to the left
    /// of the image.
    #[default]
    Right,
    /// Keep the subject's left half (x ≥ 0), seen from the right: the face looks to the right.
    Left,
}

/// An axis-aligned box in the head frame, millimetres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Bounds {
    /// The box around `points`; `None` when there are none (or none finite).
    pub fn of_points<'a>(points: impl IntoIterator<Item = &'a Vec3>) -> Option<Bounds> {
        let mut b: Option<Bounds> = None;
        for p in points.into_iter().filter(|p| p.is_finite()) {
            b = Some(match b {
                None => Bounds { min: *p, max: *p },
                Some(b) => Bounds {
                    min: b.min.min(*p),
                    max: b.max.max(*p),
                },
            });
        }
        b
    }

    /// The box a camera frames for `model`: its rest meshes, cut below the chin (when the
    /// model has a `chin` landmark) at 30 % of the chin-to-crown height so that the neck does
    /// not shrink the face. `None` for a model without vertices.
    pub fn head_of(model: &Model) -> Option<Bounds> {
        let mut b = Bounds::of_points(model.meshes.iter().flat_map(|m| &m.positions))?;
        if let Some(chin) = model.landmark("chin") {
            let y = model.meshes[chin.mesh].positions[chin.vertex as usize].y;
            b.min.y = b.min.y.max(y - 0.3 * (b.max.y - y));
        }
        Some(b)
    }

    /// The box of the vocal tract of `model`: its mouth cavity, tongue, teeth and gums, with
    /// the nose tip, nasion and chin landmarks where present, padded by 12 mm. `None` when the
    /// model has none of these.
    pub fn vocal_tract_of(model: &Model) -> Option<Bounds> {
        use crate::model::Material::{Cavity, Gums, Teeth, Tongue};
        let inner = model
            .meshes
            .iter()
            .filter(|m| matches!(m.material, Cavity | Tongue | Teeth | Gums))
            .flat_map(|m| &m.positions);
        let marks: Vec<Vec3> = ["nose_tip", "nasion", "chin"]
            .iter()
            .filter_map(|n| model.landmark(n))
            .map(|v| model.meshes[v.mesh].positions[v.vertex as usize])
            .collect();
        let b = Bounds::of_points(inner.chain(&marks))?;
        Some(Bounds {
            min: b.min - Vec3::splat(12.0),
            max: b.max + Vec3::splat(12.0),
        })
    }

    /// The box of the face of `model`: from below the chin to the forehead's hairline (from
    /// the `chin` and `nasion` landmarks: 0.1 and 0.5 chin-to-nasion heights beyond them), as
    /// wide as the head's box less its outer tenth on each side (the ears). `None` without
    /// those landmarks.
    pub fn face_of(model: &Model) -> Option<Bounds> {
        let head = Bounds::head_of(model)?;
        let y = |n: &str| {
            model
                .landmark(n)
                .and_then(|v| model.meshes.get(v.mesh)?.positions.get(v.vertex as usize))
                .map(|p| p.y)
        };
        let (chin, nasion) = (y("chin")?, y("nasion")?);
        let u = nasion - chin;
        if !u.is_finite() || u <= 1.0 {
            return None;
        }
        let inset = 0.1 * (head.max.x - head.min.x);
        Some(Bounds {
            min: Vec3::new(head.min.x + inset, chin - 0.1 * u, head.min.z),
            max: Vec3::new(
                head.max.x - inset,
                (nasion + 0.5 * u).min(head.max.y),
                head.max.z,
            ),
        })
    }

    /// The box of a head-and-shoulders shot of `model`: the head's box extended down by 0.7
    /// of its height and widened to 1.8 times its width about its centre (room for shoulders
    /// whether or not the model has them).
    pub fn shoulders_of(model: &Model) -> Option<Bounds> {
        let head = Bounds::head_of(model)?;
        let c = head.center();
        let half = 0.9 * (head.max.x - head.min.x);
        Some(Bounds {
            min: Vec3::new(
                c.x - half,
                head.min.y - 0.7 * (head.max.y - head.min.y),
                head.min.z,
            ),
            max: Vec3::new(c.x + half, head.max.y, head.max.z),
        })
    }

    /// The centre, millimetres.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// The eight corners.
    pub fn corners(&self) -> [Vec3; 8] {
        let (a, b) = (self.min, self.max);
        [
            Vec3::new(a.x, a.y, a.z),
            Vec3::new(b.x, a.y, a.z),
            Vec3::new(a.x, b.y, a.z),
            Vec3::new(b.x, b.y, a.z),
            Vec3::new(a.x, a.y, b.z),
            Vec3::new(b.x, a.y, b.z),
            Vec3::new(a.x, b.y, b.z),
            Vec3::new(b.x, b.y, b.z),
        ]
    }
}

/// What a camera fits into the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Framing {
    /// The face, chin to hairline ([`Bounds::face_of`]); the head's box for a model without
    /// `chin` and `nasion` landmarks.
    Face,
    /// The whole head down to the top of the neck ([`Bounds::head_of`]).
    #[default]
    Head,
    /// Head and shoulders ([`Bounds::shoulders_of`]): the head smaller, with room below.
    Shoulders,
    /// The face and the vocal tract, from the nasion to below the tongue root
    /// ([`Bounds::vocal_tract_of`]); the head's box for a model without inner parts.
    VocalTract,
}

impl Framing {
    /// Every framing, in the order of the CLI's help.
    pub const ALL: [Framing; 4] = [
        Framing::Face,
        Framing::Head,
        Framing::Shoulders,
        Framing::VocalTract,
    ];

    /// The name used on the command line (`face`, `head`, `shoulders`, `vocal-tract`).
    pub fn name(self) -> &'static str {
        match self {
            Framing::Face => "face",
            Framing::Head => "head",
            Framing::Shoulders => "shoulders",
            Framing::VocalTract => "vocal-tract",
        }
    }
}

named_enum!(Framing, "framing", [
    "tract" => "vocal-tract",
    "mouth" => "vocal-tract",
    "vocaltract" => "vocal-tract",
    "head-and-shoulders" => "shoulders",
    "bust" => "shoulders",
]);

/// A camera that frames a bounding box: direction by azimuth and elevation, a perspective
/// field of view, and a margin. The distance is chosen so that the whole box fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Which box to fit.
    pub framing: Framing,
    /// Angle about the vertical axis, degrees: 0 in front (+z), 90 on the subject's left (+x).
    pub azimuth_deg: f32,
    /// Angle above the horizontal plane, degrees, in (−80, 80).
    pub elevation_deg: f32,
    /// Vertical field of view, degrees, in [1, 120].
    pub fov_deg: f32,
    /// Empty space around the box as a fraction of the image (0.05 = 5 % each side), in [0, 0.45].
    pub margin: f32,
    /// Magnification after fitting: 2 shows the central half. In [0.1, 20].
    pub zoom: f32,
    /// Moves the point looked at from the box's centre, millimetres in the head frame.
    pub offset: Vec3,
}

impl Camera {
    /// The camera a view uses by default.
    pub fn for_view(view: View, cut: CutSide) -> Camera {
        let base = Camera {
            framing: Framing::Head,
            azimuth_deg: 0.0,
            elevation_deg: 0.0,
            fov_deg: 18.0,
            margin: 0.06,
            zoom: 1.0,
            offset: Vec3::ZERO,
        };
        match view {
            View::Front => Camera {
                elevation_deg: 4.0,
                ..base
            },
            View::Profile => Camera {
                azimuth_deg: 90.0,
                ..base
            },
            View::ThreeQuarter => Camera {
                azimuth_deg: 35.0,
                elevation_deg: 6.0,
                ..base
            },
            View::Xray => Camera {
                azimuth_deg: 55.0,
                elevation_deg: 4.0,
                ..base
            },
            View::Cutaway => Camera {
                framing: Framing::VocalTract,
                azimuth_deg: match cut {
                    CutSide::Right => 90.0,
                    CutSide::Left => -90.0,
                },
                ..base
            },
        }
    }

    /// Checks the ranges stated on the fields. The error names the field and, in brackets,
    /// the command-line option that sets it.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, value: String, want: &str, option: &str| {
            Err(Error::Invalid(format!(
                "camera {what} {value}: must be {want} ({option})"
            )))
        };
        if !self.azimuth_deg.is_finite() {
            return bad(
                "azimuth",
                format!("{}°", self.azimuth_deg),
                "a finite number of degrees",
                "--azimuth",
            );
        }
        if !(self.elevation_deg > -80.0 && self.elevation_deg < 80.0) {
            return bad(
                "elevation",
                format!("{}°", self.elevation_deg),
                "strictly between -80° and 80°",
                "--elevation",
            );
        }
        if !(1.0..=120.0).contains(&self.fov_deg) {
            return bad(
                "field of view",
                format!("{}°", self.fov_deg),
                "in [1°, 120°]",
                "the camera's fov_deg",
            );
        }
        if !(0.0..=0.45).contains(&self.margin) {
            return bad(
                "margin",
                self.margin.to_string(),
                "in [0, 0.45]",
                "the camera's margin",
            );
        }
        if !(0.1..=20.0).contains(&self.zoom) {
            return bad("zoom", self.zoom.to_string(), "in [0.1, 20]", "--zoom");
        }
        if !self.offset.is_finite() {
            return bad(
                "offset",
                format!("{}", self.offset),
                "finite millimetres",
                "the camera's offset",
            );
        }
        Ok(())
    }

    /// Unit vector from the target towards the camera.
    pub fn backward(&self) -> Vec3 {
        let (az, el) = (
            self.azimuth_deg.to_radians(),
            self.elevation_deg.to_radians(),
        );
        Vec3::new(az.sin() * el.cos(), el.sin(), az.cos() * el.cos())
    }

    /// The view-projection matrix (wgpu clip space, depth in [0, 1]) and the eye position in
    /// millimetres, framing `bounds` in an image of aspect `width / height`.
    pub fn matrices(&self, bounds: &Bounds, aspect: f32) -> (Mat4, Vec3) {
        let back = self.backward();
        let right = Vec3::Y.cross(back).normalize();
        let up = back.cross(right);
        let center = bounds.center();
        let fill = 1.0 - 2.0 * self.margin;
        let tan_y = (self.fov_deg.to_radians() * 0.5).tan() * fill;
        let tan_x = tan_y * aspect;
        let mut distance: f32 = 1.0;
        let mut radius: f32 = 1.0;
        for c in bounds.corners() {
            let d = c - center;
            let (x, y, z) = (d.dot(right), d.dot(up), d.dot(back));
            distance = distance.max(z + x.abs() / tan_x).max(z + y.abs() / tan_y);
            radius = radius.max(d.length());
        }
        let target = center + self.offset;
        let eye = target + back * distance;
        let near = (distance - radius * 1.2).max(distance * 0.05);
        let far = distance + radius * 1.2;
        let fov = 2.0 * ((self.fov_deg.to_radians() * 0.5).tan() / self.zoom).atan();
        let proj = Mat4::perspective_rh(fov, aspect, near, far);
        let view = Mat4::look_at_rh(eye, target, up);
        (proj * view, eye)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_parse_by_name_and_alias() {
        for v in View::ALL {
            assert_eq!(v.name().parse::<View>().unwrap(), v);
        }
        assert_eq!("three_quarter".parse::<View>().unwrap(), View::ThreeQuarter);
        let e = "top".parse::<View>().unwrap_err().to_string();
        assert!(e.contains("top") && e.contains("cutaway"), "{e}");
    }

    #[test]
    fn framing_puts_every_corner_inside_the_image() {
        let b = Bounds {
            min: Vec3::new(-80.0, -120.0, -100.0),
            max: Vec3::new(80.0, 110.0, 110.0),
        };
        for v in View::ALL {
            let cam = Camera::for_view(v, CutSide::Right);
            let (m, eye) = cam.matrices(&b, 4.0 / 3.0);
            assert!(eye.is_finite());
            for c in b.corners() {
                let p = m.project_point3(c);
                assert!(p.x.abs() <= 1.0 && p.y.abs() <= 1.0, "{v}: {p}");
                assert!(p.z > 0.0 && p.z < 1.0, "{v}: depth {}", p.z);
            }
        }
    }

    #[test]
    fn camera_errors_name_the_option_not_the_struct() {
        let d = Camera::for_view(View::Front, CutSide::Right);
        let cases = [
            (
                Camera {
                    azimuth_deg: f32::NAN,
                    ..d
                },
                "--azimuth",
            ),
            (
                Camera {
                    elevation_deg: 85.0,
                    ..d
                },
                "--elevation",
            ),
            (Camera { zoom: 0.0, ..d }, "--zoom"),
            (Camera { fov_deg: 0.5, ..d }, "field of view"),
        ];
        for (c, want) in cases {
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(want) && !e.contains("Camera {"), "{e}");
        }
        assert!(d.validate().is_ok());
    }

    #[test]
    fn framings_parse_and_the_face_is_inside_the_head() {
        for f in Framing::ALL {
            assert_eq!(f.name().parse::<Framing>().unwrap(), f);
        }
        let e = "feet".parse::<Framing>().unwrap_err().to_string();
        assert!(e.contains("feet") && e.contains("shoulders"), "{e}");
        let m = Model::default_head();
        let (head, face, sh) = (
            Bounds::head_of(&m).unwrap(),
            Bounds::face_of(&m).unwrap(),
            Bounds::shoulders_of(&m).unwrap(),
        );
        let size = |b: &Bounds| b.max - b.min;
        assert!(size(&face).y < 0.8 * size(&head).y && size(&face).x < size(&head).x);
        assert!(face.min.cmpge(head.min).all() && face.max.cmple(head.max).all());
        assert!(size(&sh).y > 1.5 * size(&head).y && size(&sh).x > 1.5 * size(&head).x);
    }

    #[test]
    fn profile_shows_the_face_on_the_left() {
        let b = Bounds {
            min: Vec3::splat(-50.0),
            max: Vec3::splat(50.0),
        };
        let (m, _) = Camera::for_view(View::Profile, CutSide::Right).matrices(&b, 1.0);
        let nose = m.project_point3(Vec3::new(0.0, 0.0, 50.0));
        assert!(nose.x < -0.3, "{nose}");
    }
}
