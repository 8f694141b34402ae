//! Importing a real head: an OBJ neutral mesh plus blendshape OBJs that share its topology,
//! mapped onto our parameters by a [`BlendshapeMapping`], split into meshes by OBJ groups or by
//! a [`MeshLayout`] of vertex ranges.
//!
//! Every parameter becomes one sparse [`DisplacementField`] per mesh it moves:
//! `Δ = Σ_terms weight · (shape − neutral) · scale` (millimetres). The model's fields are linear,
//! so a two-sided parameter whose sides map to different shapes (`jaw_shift` ← `jawLeft` for +1,
//! `jawRight` for −1) becomes their antisymmetric mean `(P − N) / 2`; what that loses,
//! `max |P + N| / 2`, is reported. A side given alone is extrapolated linearly (`jaw_thrust` ←
//! `jawForward`: −1 is the opposite motion). The import has no joints: jaw motion comes from the
//! jaw blendshapes.

mod accessor;
pub mod avatar;
mod fields;
pub mod image;
mod landmarks;
pub mod layout;
pub mod mapping;
pub mod mtl;
pub mod sample;
mod split;
pub mod surfaces;

use std::fmt;
use std::path::{Path, PathBuf};

pub use avatar::{
    find_mouth, import_gltf, import_gltf_file, is_gltf_name, is_talkinghead_file, load_model_file,
};
pub use layout::{MeshLayout, MeshRanges};
pub use mapping::{BlendshapeMapping, ShapeTerm, Side};

use crate::error::{Error, Result};
use crate::model::obj::{read_obj, ObjMesh};
use crate::model::{expression_parameters, standard_parameters, Mesh, Model, Parameter};
use split::{split, Split, NONE};

/// How to import.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// Name of the resulting model.
    pub name: String,
    /// Millimetres per OBJ unit (10 for a head in centimetres, such as ICT FaceKit).
    pub scale: f32,
    /// Vertex ranges for the meshes; `None` splits by OBJ groups.
    pub layout: Option<MeshLayout>,
    /// Displacements at or below this size (millimetres, largest component; 0.01 by default)
    /// are dropped from the sparse fields, so that the noise of exported blendshapes does not
    /// make them dense.
    pub threshold_mm: f32,
    /// The OBJ's material library (its `map_Kd` textures go onto the meshes); `None` reads
    /// the `mtllib` the neutral OBJ names, beside it, when that file exists.
    pub mtl: Option<PathBuf>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            name: "imported head".to_string(),
            scale: 1.0,
            layout: None,
            threshold_mm: 0.01,
            mtl: None,
        }
    }
}

/// A blendshape: its name (the file name without `.obj`/`.obj.xz`), where it came from, and
/// its mesh.
#[derive(Debug, Clone)]
pub struct Shape {
    /// Blendshape name, e.g. `jawOpen`.
    pub name: String,
    /// The file (for error messages).
    pub source: String,
    /// The parsed OBJ.
    pub mesh: ObjMesh,
}

/// What an import produced.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportReport {
    /// Mesh name, vertex count, triangle count.
    pub meshes: Vec<(String, usize, usize)>,
    /// Vertices of the neutral OBJ.
    pub obj_vertices: usize,
    /// Vertices and faces of the OBJ left out of every mesh (by the layout).
    pub dropped: (usize, usize),
    /// OBJ vertices used by more than one mesh (each mesh has its own copy; they move alike).
    pub shared: usize,
    /// Blendshapes read and used.
    pub shapes_used: Vec<String>,
    /// Blendshapes given but not named by the mapping (not read).
    pub shapes_unused: Vec<String>,
    /// Optional mapping terms skipped because the head lacks the blendshape.
    pub skipped_optional: Vec<String>,
    /// Displacement fields: parameter, mesh, vertices moved, largest displacement at value 1
    /// (millimetres).
    pub fields: Vec<(String, String, usize, f32)>,
    /// Parameters of the model that move nothing (no mapping, or no blendshape for them).
    pub undriven: Vec<String>,
    /// Two-sided parameters with different shapes per side, and the largest error of their
    /// linear field at ±1 (millimetres).
    pub two_sided_residual: Vec<(String, f32)>,
    /// Whether the model has a tongue (needed for the tongue volume of eq. 9).
    pub tongue: bool,
    /// Textured meshes and what they use (glTF/VRM and OBJ+MTL imports).
    pub textures: Vec<String>,
    /// Other facts of the import: skins baked, primitives left out, VRM version, how the
    /// mouth was found.
    pub notes: Vec<String>,
    /// Expression channels left out of the model: the mapping has no term for them or the head
    /// none of their blendshapes.
    pub expression_missing: Vec<String>,
}

/// Writes `label: a, b, c` on a line of its own, or nothing when `items` is empty.
fn list(f: &mut fmt::Formatter<'_>, label: &str, items: &[String]) -> fmt::Result {
    if items.is_empty() {
        return Ok(());
    }
    writeln!(f, "{label}: {}", items.join(", "))
}

impl fmt::Display for ImportReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (v, t): (usize, usize) = self
            .meshes
            .iter()
            .fold((0, 0), |a, m| (a.0 + m.1, a.1 + m.2));
        writeln!(
            f,
            "neutral mesh: {} vertices; {} meshes: {v} vertices ({} shared by two meshes, copied), {t} triangles",
            self.obj_vertices,
            self.meshes.len(),
            self.shared
        )?;
        for (name, v, t) in &self.meshes {
            writeln!(f, "  {name:<16} {v:>6} vertices {t:>6} triangles")?;
        }
        if self.dropped != (0, 0) {
            writeln!(
                f,
                "left out by the layout: {} vertices, {} faces",
                self.dropped.0, self.dropped.1
            )?;
        }
        let n_used = self.shapes_used.len();
        writeln!(
            f,
            "blendshapes used ({n_used}): {}",
            self.shapes_used.join(", ")
        )?;
        let n_unused = self.shapes_unused.len();
        let unused = format!("blendshapes not in the mapping ({n_unused})");
        list(f, &unused, &self.shapes_unused)?;
        let optional = "optional terms skipped (no such blendshape)";
        list(f, optional, &self.skipped_optional)?;
        writeln!(f, "displacement fields ({}):", self.fields.len())?;
        for (p, m, n, max) in &self.fields {
            writeln!(f, "  {p:<20} on {m:<14} {n:>6} vertices, up to {max:.2} mm")?;
        }
        for (p, r) in &self.two_sided_residual {
            writeln!(
                f,
                "two-sided `{p}`: linear field is off by up to {r:.2} mm at ±1"
            )?;
        }
        let left_out = "expression channels left out (no blendshapes for them)";
        list(f, left_out, &self.expression_missing)?;
        writeln!(
            f,
            "parameters that move nothing: {}",
            if self.undriven.is_empty() {
                "none".to_string()
            } else {
                self.undriven.join(", ")
            }
        )?;
        writeln!(
            f,
            "tongue: {}",
            if self.tongue {
                "yes"
            } else {
                "none (no tongue volume; tongue parameters move nothing)"
            }
        )?;
        for t in &self.textures {
            writeln!(f, "textured: {t}")?;
        }
        for n in &self.notes {
            writeln!(f, "{n}")?;
        }
        Ok(())
    }
}

/// The blendshape name of a file: its name without `.xz` and `.obj`.
pub fn shape_name(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = name.strip_suffix(".xz").unwrap_or(&name);
    name.strip_suffix(".obj").unwrap_or(name).to_string()
}

/// Lists the OBJ files (`.obj`, `.obj.xz`) of a directory, sorted.
fn list_shapes(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let p = entry.map_err(|e| Error::io(dir, e))?.path();
        let n = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if n.ends_with(".obj") || n.ends_with(".obj.xz") {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

/// Reads the neutral OBJ and the blendshapes (files, or every OBJ of a directory other than
/// the neutral one) and imports them. Only the blendshapes the mapping names are read.
pub fn import_files(
    neutral: &Path,
    shapes: &[PathBuf],
    mapping: &BlendshapeMapping,
    options: &ImportOptions,
) -> Result<(Model, ImportReport)> {
    let mut files = Vec::new();
    for s in shapes {
        if s.is_dir() {
            files.extend(list_shapes(s)?);
        } else {
            files.push(s.clone());
        }
    }
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    };
    files.retain(|f| !same(f, neutral));
    let wanted = |name: &str| {
        mapping
            .terms
            .iter()
            .flat_map(|(_, t)| t)
            .any(|t| t.shapes.iter().any(|s| s == name))
    };
    let names: Vec<String> = files.iter().map(|f| shape_name(f)).collect();
    for (pname, terms) in &mapping.terms {
        for (k, term) in terms.iter().enumerate() {
            if !term.optional && !term.shapes.iter().any(|s| names.contains(s)) {
                return Err(fields::no_blendshape(
                    mapping,
                    pname,
                    k,
                    term,
                    &names,
                    "files given",
                ));
            }
        }
    }
    let base = read_obj(neutral)?;
    let mut loaded = Vec::new();
    let mut unused = Vec::new();
    for f in &files {
        let name = shape_name(f);
        if wanted(&name) {
            loaded.push((name, f.clone()));
        } else {
            unused.push(name);
        }
    }
    // Decompressing and parsing dominate: read on two threads.
    let results: Vec<Result<Shape>> = std::thread::scope(|scope| {
        let half = loaded.len().div_ceil(2);
        let handles: Vec<_> = loaded
            .chunks(half.max(1))
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|(name, path)| {
                            Ok(Shape {
                                name: name.clone(),
                                source: path.display().to_string(),
                                mesh: read_obj(path)?,
                            })
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| {
                h.join().unwrap_or_else(|_| {
                    vec![Err(Error::Invalid("a reader thread panicked".into()))]
                })
            })
            .collect()
    });
    let shapes: Vec<Shape> = results.into_iter().collect::<Result<_>>()?;
    let source = neutral.display().to_string();
    let (mut model, mut report) = import_head(&base, &source, &shapes, mapping, options)?;
    report.shapes_unused = unused;
    let mtl = match &options.mtl {
        Some(p) => Some(p.clone()),
        None => base.mtllibs.first().and_then(|m| {
            let p = neutral.parent().unwrap_or(Path::new(".")).join(m);
            if p.is_file() {
                Some(p)
            } else {
                report.notes.push(format!(
                    "{source} names the material library {}, which is not there: no textures",
                    p.display()
                ));
                None
            }
        }),
    };
    if let Some(mtl) = mtl {
        mtl::apply_materials(
            &mut model,
            &base,
            &source,
            options.layout.as_ref(),
            &mtl,
            &mut report,
        )?;
    }
    Ok((model, report))
}

/// Imports parsed OBJs: `base` is the neutral mesh (read from `source`), `shapes` the
/// blendshapes. Errors name the file, the place and the problem (mismatched topology, unknown
/// parameters in the mapping, missing blendshapes, layout ranges past the mesh).
pub fn import_head(
    base: &ObjMesh,
    source: &str,
    shapes: &[Shape],
    mapping: &BlendshapeMapping,
    options: &ImportOptions,
) -> Result<(Model, ImportReport)> {
    if !(options.scale.is_finite() && options.scale > 0.0) {
        return Err(Error::Invalid(format!(
            "import scale {} must be a positive number",
            options.scale
        )));
    }
    let (parameters, expression_missing) = import_parameters(mapping, shapes)?;
    check_topology(base, source, shapes)?;
    let sp = split(base, source, options.layout.as_ref())?;
    let mut report = ImportReport {
        expression_missing: expression_missing.clone(),
        ..ImportReport::default()
    };
    let meshes = build_meshes(base, &sp, options.scale, &mut report);
    let displacements = fields::displacement_fields(
        base,
        &sp,
        shapes,
        mapping,
        &parameters,
        &expression_missing,
        options,
        &mut report,
    )?;
    report.undriven = parameters
        .iter()
        .enumerate()
        .filter(|(i, _)| !displacements.iter().any(|d| d.param == *i))
        .map(|(_, p)| p.name.clone())
        .collect();
    let (landmarks, regions, tongue) = match &options.layout {
        Some(layout) => landmarks::from_layout(layout, &sp)?,
        None => (Vec::new(), Vec::new(), None),
    };
    report.tongue = tongue.is_some();
    let model = Model {
        name: options.name.clone(),
        parameters,
        meshes,
        displacements,
        joints: Vec::new(),
        landmarks,
        regions,
        markers: Vec::new(),
        tongue,
    };
    model.validate()?;
    Ok((model, report))
}

/// The imported head's parameters: the standard ones, the expression channels the mapping
/// names and the head has a blendshape for (in the default head's order; the names of the
/// others are returned, to be reported), and the mapping's own.
fn import_parameters(
    mapping: &BlendshapeMapping,
    shapes: &[Shape],
) -> Result<(Vec<Parameter>, Vec<String>)> {
    let mut parameters = standard_parameters();
    let has_shape = |terms: &[ShapeTerm]| {
        terms.iter().any(|t| {
            t.shapes
                .iter()
                .any(|name| shapes.iter().any(|s| s.name == *name))
        })
    };
    let mut expression_missing = Vec::new();
    for p in expression_parameters() {
        if mapping.extra_parameters.iter().any(|q| q.name == p.name) {
            continue; // the mapping defines its own
        }
        match mapping.terms.iter().find(|(n, _)| *n == p.name) {
            Some((_, terms)) if has_shape(terms) => parameters.push(p),
            _ => expression_missing.push(p.name),
        }
    }
    for (i, p) in mapping.extra_parameters.iter().enumerate() {
        if parameters.iter().any(|q| q.name == p.name) {
            return Err(Error::parse(
                &mapping.source,
                format!("parameters[{i}]: `{}` is already a parameter", p.name),
            ));
        }
        parameters.push(p.clone());
    }
    Ok((parameters, expression_missing))
}

/// Every blendshape has the neutral mesh's vertex count and (when it has faces) its
/// triangles.
fn check_topology(base: &ObjMesh, source: &str, shapes: &[Shape]) -> Result<()> {
    let n = base.positions.len();
    for s in shapes {
        if s.mesh.positions.len() != n {
            return Err(Error::parse(
                &s.source,
                format!(
                    "blendshape `{}` has {} vertices but the neutral mesh {source} has {n}; blendshapes must share its topology",
                    s.name,
                    s.mesh.positions.len()
                ),
            ));
        }
        // A blendshape with no faces (only `v` lines) takes the neutral's topology.
        if !s.mesh.triangles.is_empty() && s.mesh.triangles.len() != base.triangles.len() {
            return Err(Error::parse(
                &s.source,
                format!(
                    "blendshape `{}` has {} triangles but the neutral mesh {source} has {}; blendshapes must share its topology",
                    s.name,
                    s.mesh.triangles.len(),
                    base.triangles.len()
                ),
            ));
        }
        if let Some(t) =
            (0..s.mesh.triangles.len()).find(|&t| s.mesh.triangles[t] != base.triangles[t])
        {
            return Err(Error::parse(
                &s.source,
                format!(
                    "blendshape `{}`: triangle {t} is {:?} (0-based vertices) but {:?} in the neutral mesh {source}; blendshapes must share its topology",
                    s.name, s.mesh.triangles[t], base.triangles[t]
                ),
            ));
        }
    }
    Ok(())
}

/// The split's meshes in millimetres (`scale` per OBJ unit), with their counts, the shared
/// and the dropped vertices in the report.
fn build_meshes(base: &ObjMesh, sp: &Split, scale: f32, report: &mut ImportReport) -> Vec<Mesh> {
    let n = base.positions.len();
    let users = |v: usize| sp.meshes.iter().filter(|m| m.3[v] != NONE).count();
    let kept = (0..n).filter(|&v| users(v) > 0).count();
    report.obj_vertices = n;
    report.shared = (0..n).filter(|&v| users(v) > 1).count();
    report.dropped = (n - kept, sp.dropped_faces);
    let meshes: Vec<Mesh> = sp
        .meshes
        .iter()
        .zip(&sp.triangles)
        .map(|((name, material, verts, _), tris)| {
            let positions = verts
                .iter()
                .map(|&v| base.positions[v as usize] * scale)
                .collect();
            Mesh::new(name, *material, positions, tris.clone())
        })
        .collect();
    for m in &meshes {
        report
            .meshes
            .push((m.name.clone(), m.positions.len(), m.triangles.len()));
    }
    meshes
}

#[cfg(test)]
mod tests;
