//! Named shapes of an avatar: morph targets by name, VRM 0.x blend-shape groups and VRM 1.0
//! expressions.

use serde_json::Value;

/// A morph target of a mesh with a weight: (mesh, target, weight).
pub(super) type Bind = (usize, usize, f32);

/// A named shape: weighted morph targets of meshes.
#[derive(Debug, Clone, Default)]
pub(super) struct ShapeDef {
    /// The weighted morph targets.
    pub(super) binds: Vec<Bind>,
}

/// Morph target names of a mesh: `mesh.extras.targetNames`, else the first primitive's.
fn target_names(m: &gltf::Mesh) -> Vec<String> {
    let from = |e: &gltf::json::Extras| -> Option<Vec<String>> {
        let raw = e.as_ref()?;
        let v: Value = serde_json::from_str(raw.get()).ok()?;
        let names = v.get("targetNames")?.as_array()?;
        Some(
            names
                .iter()
                .map(|n| n.as_str().unwrap_or("").to_string())
                .collect(),
        )
    };
    from(m.extras())
        .or_else(|| m.primitives().next().and_then(|p| from(p.extras())))
        .unwrap_or_default()
}

/// VRM 0.x blend-shape groups and VRM 1.0 expressions: name and binds (mesh, target,
/// weight 0..1).
fn vrm_shapes(doc: &gltf::Document) -> Vec<(String, Vec<Bind>)> {
    let mut out = Vec::new();
    let num = |v: &Value, k: &str| v.get(k).and_then(Value::as_f64);
    if let Some(groups) = doc
        .extension_value("VRM")
        .and_then(|v| v.pointer("/blendShapeMaster/blendShapeGroups"))
        .and_then(Value::as_array)
    {
        for g in groups {
            let binds: Vec<Bind> = g
                .get("binds")
                .and_then(Value::as_array)
                .map(|b| {
                    b.iter()
                        .filter_map(|b| {
                            Some((
                                num(b, "mesh")? as usize,
                                num(b, "index")? as usize,
                                (num(b, "weight").unwrap_or(100.0) / 100.0) as f32,
                            ))
                        })
                        .collect()
                })
                .unwrap_or_default();
            for key in ["name", "presetName"] {
                if let Some(n) = g.get(key).and_then(Value::as_str) {
                    if !n.is_empty() && n != "unknown" {
                        out.push((n.to_string(), binds.clone()));
                    }
                }
            }
        }
    }
    if let Some(ex) = doc
        .extension_value("VRMC_vrm")
        .and_then(|v| v.get("expressions"))
    {
        let node_mesh: Vec<Option<usize>> =
            doc.nodes().map(|n| n.mesh().map(|m| m.index())).collect();
        for kind in ["preset", "custom"] {
            let Some(map) = ex.get(kind).and_then(Value::as_object) else {
                continue;
            };
            for (name, e) in map {
                let binds = e
                    .get("morphTargetBinds")
                    .and_then(Value::as_array)
                    .map(|b| {
                        b.iter()
                            .filter_map(|b| {
                                let node = num(b, "node")? as usize;
                                Some((
                                    (*node_mesh.get(node)?)?,
                                    num(b, "index")? as usize,
                                    num(b, "weight").unwrap_or(1.0) as f32,
                                ))
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                out.push((name.clone(), binds));
            }
        }
    }
    out
}

/// The avatar's named shapes: every mesh's morph targets by name, then the VRM blend-shape
/// groups / expressions (their count noted in the report). A name seen twice gathers the binds
/// of both, each (mesh, target) once.
pub(super) fn named_shapes(
    doc: &gltf::Document,
    report: &mut super::ImportReport,
) -> Vec<(String, ShapeDef)> {
    let mut shapes: Vec<(String, ShapeDef)> = Vec::new();
    let mut add =
        |name: &str, bind: (usize, usize, f32)| match shapes.iter_mut().find(|(n, _)| n == name) {
            Some((_, d)) => {
                if !d.binds.iter().any(|b| b.0 == bind.0 && b.1 == bind.1) {
                    d.binds.push(bind)
                }
            }
            None => shapes.push((name.to_string(), ShapeDef { binds: vec![bind] })),
        };
    for m in doc.meshes() {
        let names = target_names(&m);
        for (k, n) in names.iter().enumerate() {
            add(n, (m.index(), k, 1.0));
        }
    }
    let mut vrm_groups = 0;
    for (name, binds) in vrm_shapes(doc) {
        vrm_groups += 1;
        for b in binds {
            add(&name, b);
        }
    }
    if vrm_groups > 0 {
        report.notes.push(format!(
            "{vrm_groups} VRM blend-shape groups / expressions read as named shapes"
        ));
    }
    shapes
}
