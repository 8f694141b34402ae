//! The displacement fields of an imported head: per parameter, its mapping terms resolved to
//! blendshapes, their weighted differences from the neutral mesh combined (sides antisymmetric),
//! and the result cut into one sparse field per mesh it moves.

use glam::Vec3;

use super::split::Split;
use super::{BlendshapeMapping, ImportOptions, ImportReport, Shape, ShapeTerm, Side};
use crate::error::{Error, Result};
use crate::model::obj::ObjMesh;
use crate::model::{DisplacementField, Parameter};

/// The fields of every mapped parameter (those in `expression_missing` left out); the report
/// gets the shapes used, the optional terms skipped, the two-sided residuals and each field's
/// size.
#[allow(clippy::too_many_arguments)]
pub(super) fn displacement_fields(
    base: &ObjMesh,
    sp: &Split,
    shapes: &[Shape],
    mapping: &BlendshapeMapping,
    parameters: &[Parameter],
    expression_missing: &[String],
    options: &ImportOptions,
    report: &mut ImportReport,
) -> Result<Vec<DisplacementField>> {
    let n = base.positions.len();
    let mut displacements = Vec::new();
    let mut used: Vec<String> = Vec::new();
    let mut sides = Sides {
        dense: vec![Vec3::ZERO; n],
        positive: vec![Vec3::ZERO; n],
        negative: vec![Vec3::ZERO; n],
    };
    for (pname, terms) in &mapping.terms {
        if expression_missing.contains(pname) {
            continue;
        }
        let pi = parameters
            .iter()
            .position(|p| p.name == *pname)
            .ok_or_else(|| {
                Error::parse(
                    &mapping.source,
                    format!(
                        "map.{pname}: unknown parameter `{pname}`; valid parameters: {}",
                        parameters
                            .iter()
                            .map(|p| p.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
        let resolved = resolve_terms(pname, terms, &parameters[pi], shapes, mapping, report)?;
        if resolved.is_empty() {
            continue;
        }
        for (_, shape) in &resolved {
            if !used.contains(&shape.name) {
                used.push(shape.name.clone());
            }
        }
        if let Some(r) = sides.combine(&resolved, base, options.scale) {
            report.two_sided_residual.push((pname.clone(), r));
        }
        for (mi, (mname, _, verts, _)) in sp.meshes.iter().enumerate() {
            let mut vertices = Vec::new();
            let mut deltas = Vec::new();
            for (local, &v) in verts.iter().enumerate() {
                let d = sides.dense[v as usize];
                if d.abs().max_element() > options.threshold_mm {
                    vertices.push(local as u32);
                    deltas.push(d);
                }
            }
            if vertices.is_empty() {
                continue;
            }
            let max = deltas.iter().map(|d: &Vec3| d.length()).fold(0.0, f32::max);
            report
                .fields
                .push((pname.clone(), mname.clone(), vertices.len(), max));
            displacements.push(DisplacementField {
                name: pname.clone(),
                param: pi,
                mesh: mi,
                vertices,
                deltas,
            });
        }
    }
    report.shapes_used = used;
    Ok(displacements)
}

/// Each term of parameter `pname` with the first of its shapes the head has; a missing
/// optional term is reported, a missing required one is an error, as is a negative side on a
/// parameter that never goes below 0.
fn resolve_terms<'a>(
    pname: &str,
    terms: &'a [ShapeTerm],
    parameter: &Parameter,
    shapes: &'a [Shape],
    mapping: &BlendshapeMapping,
    report: &mut ImportReport,
) -> Result<Vec<(&'a ShapeTerm, &'a Shape)>> {
    let mut resolved = Vec::new();
    for (k, term) in terms.iter().enumerate() {
        match term
            .shapes
            .iter()
            .find_map(|name| shapes.iter().find(|s| s.name == *name))
        {
            Some(s) => resolved.push((term, s)),
            None if term.optional => report
                .skipped_optional
                .push(format!("{pname} ← {}", term.shapes[0])),
            None => {
                let given: Vec<&str> = shapes.iter().map(|s| s.name.as_str()).collect();
                return Err(no_blendshape(mapping, pname, k, term, &given, "given"));
            }
        }
        if term.side == Side::Negative && parameter.min >= 0.0 {
            return Err(Error::parse(
                &mapping.source,
                format!("map.{pname}[{k}]: side `negative` on `{pname}`, which never goes below 0"),
            ));
        }
    }
    Ok(resolved)
}

/// One parameter's displacement per OBJ vertex (`dense`, millimetres) and its positive and
/// negative sides' own (for the residual of a two-sided parameter).
struct Sides {
    dense: Vec<Vec3>,
    positive: Vec<Vec3>,
    negative: Vec<Vec3>,
}

impl Sides {
    /// Combines the resolved terms: `Σ weight · (shape − neutral) · scale`, a side given
    /// alone taken as it is, both sides as their antisymmetric mean. Returns, for a
    /// two-sided parameter, what that mean loses: `max |P + N| / 2`.
    fn combine(
        &mut self,
        resolved: &[(&ShapeTerm, &Shape)],
        base: &ObjMesh,
        scale: f32,
    ) -> Option<f32> {
        let has_pos = resolved.iter().any(|(t, _)| t.side == Side::Positive);
        let has_neg = resolved.iter().any(|(t, _)| t.side == Side::Negative);
        let sides = (has_pos as u32 + has_neg as u32).max(1) as f32;
        self.dense.fill(Vec3::ZERO);
        self.positive.fill(Vec3::ZERO);
        self.negative.fill(Vec3::ZERO);
        for (term, shape) in resolved {
            let w = term.weight * scale;
            for (v, (p, q)) in shape.mesh.positions.iter().zip(&base.positions).enumerate() {
                let d = (*p - *q) * w;
                match term.side {
                    Side::Both => self.dense[v] += d,
                    Side::Positive => {
                        self.dense[v] += d / sides;
                        self.positive[v] += d;
                    }
                    Side::Negative => {
                        self.dense[v] -= d / sides;
                        self.negative[v] += d;
                    }
                }
            }
        }
        (has_pos && has_neg).then(|| {
            self.positive
                .iter()
                .zip(&self.negative)
                .map(|(p, q)| ((*p + *q) * 0.5).abs().max_element())
                .fold(0.0, f32::max)
        })
    }
}

/// The error for term `k` of parameter `pname`, none of whose shapes is among `names` (the
/// blendshapes `what`: "given", "files given").
pub(super) fn no_blendshape(
    mapping: &BlendshapeMapping,
    pname: &str,
    k: usize,
    term: &ShapeTerm,
    names: &[impl AsRef<str>],
    what: &str,
) -> Error {
    let names: Vec<&str> = names.iter().map(AsRef::as_ref).collect();
    Error::parse(
        &mapping.source,
        format!(
            "map.{pname}[{k}]: no blendshape `{}` among the {} {what} ({})",
            term.shapes.join("` or `"),
            names.len(),
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            }
        ),
    )
}
