//! Wavefront OBJ: writing posed meshes (one group per mesh) and reading polygon meshes.

use std::fmt::Write as _;
use std::path::Path;

use glam::Vec3;

use super::{Model, Pose};
use crate::error::{Error, Result};

/// A mesh read from an OBJ file: positions and triangles (polygons fanned), in file units.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjMesh {
    /// Vertex positions in file order.
    pub positions: Vec<Vec3>,
    /// Triangles (faces with more than three corners are fanned from their first corner).
    pub triangles: Vec<[u32; 3]>,
    /// Group (`g`) or object (`o`) name of each triangle, as an index into `groups`.
    pub triangle_group: Vec<u32>,
    /// The OBJ face (0-based, in file order) each triangle was fanned from.
    pub triangle_face: Vec<u32>,
    /// Group names in order of first appearance (`default` before any `g`/`o`).
    pub groups: Vec<String>,
}

/// Parses OBJ text. `name` is used in error messages (`file.obj:12: …`). Supports `v`, `f` (with
/// `v`, `v/vt`, `v//vn`, `v/vt/vn` and negative indices), `g` and `o`; other statements are
/// ignored.
pub fn parse_obj(text: &str, name: &str) -> Result<ObjMesh> {
    let mut out = ObjMesh {
        positions: Vec::new(),
        triangles: Vec::new(),
        triangle_group: Vec::new(),
        triangle_face: Vec::new(),
        groups: vec!["default".to_string()],
    };
    let mut group = 0u32;
    let mut faces = 0u32;
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    for (ln, line) in text.lines().enumerate() {
        let ln = ln + 1;
        let line = line.split('#').next().unwrap_or("").trim();
        let mut it = line.split_whitespace();
        let Some(tag) = it.next() else { continue };
        match tag {
            "v" => {
                let mut c = [0f32; 3];
                for (k, slot) in c.iter_mut().enumerate() {
                    let tok = it.next().ok_or_else(|| {
                        Error::parse(
                            name,
                            format!("line {ln}: vertex has {k} coordinates, expected 3"),
                        )
                    })?;
                    let v: f32 = tok.parse().map_err(|_| {
                        Error::parse(name, format!("line {ln}: `{tok}` is not a number"))
                    })?;
                    if !v.is_finite() {
                        return Err(Error::parse(
                            name,
                            format!("line {ln}: non-finite coordinate `{tok}`"),
                        ));
                    }
                    *slot = v;
                }
                out.positions.push(Vec3::from(c));
            }
            "f" => {
                corners.clear();
                for tok in it {
                    let idx = tok.split('/').next().unwrap_or("");
                    let i: i64 = idx.parse().map_err(|_| {
                        Error::parse(name, format!("line {ln}: bad face index `{tok}`"))
                    })?;
                    let n = out.positions.len() as i64;
                    let resolved = if i > 0 { i - 1 } else { n + i };
                    if i == 0 || resolved < 0 || resolved >= n {
                        return Err(Error::parse(
                            name,
                            format!("line {ln}: face index {i} out of range ({n} vertices so far)"),
                        ));
                    }
                    corners.push(resolved as u32);
                }
                if corners.len() < 3 {
                    return Err(Error::parse(
                        name,
                        format!("line {ln}: a face needs at least 3 vertices"),
                    ));
                }
                let face = faces;
                faces += 1;
                for k in 1..corners.len() - 1 {
                    let t = [corners[0], corners[k], corners[k + 1]];
                    if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                        out.triangles.push(t);
                        out.triangle_group.push(group);
                        out.triangle_face.push(face);
                    }
                }
            }
            "g" | "o" => {
                let gname = it.collect::<Vec<_>>().join(" ");
                let gname = if gname.is_empty() {
                    "default".to_string()
                } else {
                    gname
                };
                group = match out.groups.iter().position(|g| *g == gname) {
                    Some(i) => i as u32,
                    None => {
                        out.groups.push(gname);
                        (out.groups.len() - 1) as u32
                    }
                };
            }
            _ => {}
        }
    }
    Ok(out)
}

/// Reads an OBJ file; a `.xz` suffix is decompressed first.
pub fn read_obj(path: &Path) -> Result<ObjMesh> {
    let bytes = crate::limits::read_binary_file(path)?;
    let bytes = if path.extension().is_some_and(|e| e == "xz") {
        // Decompressed into a writer that refuses to grow past the binary-file limit.
        let mut out = crate::limits::Bounded::new(crate::limits::MAX_BINARY_FILE_BYTES);
        lzma_rs::xz_decompress(&mut &bytes[..], &mut out)
            .map_err(|e| Error::parse(path, format!("xz decompression failed: {e}")))?;
        out.bytes
    } else {
        bytes
    };
    let text =
        String::from_utf8(bytes).map_err(|e| Error::parse(path, format!("not UTF-8 text: {e}")))?;
    parse_obj(&text, &path.display().to_string())
}

/// Writes the meshes of `pose` as OBJ text: one group per mesh, with vertex normals, in
/// millimetres.
pub fn pose_to_obj(model: &Model, pose: &Pose) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# talkinghead posed model `{}` (millimetres)",
        model.name
    );
    let settings: Vec<String> = model
        .parameters
        .iter()
        .zip(&pose.params)
        .map(|(p, v)| format!("{}={v}", p.name))
        .collect();
    let _ = writeln!(s, "# {}", settings.join(" "));
    let mut base = 1usize;
    for (mi, mesh) in model.meshes.iter().enumerate() {
        let _ = writeln!(s, "g {}", mesh.name);
        let _ = writeln!(s, "usemtl {}", mesh.material.name());
        for p in &pose.positions[mi] {
            let _ = writeln!(s, "v {:.5} {:.5} {:.5}", p.x, p.y, p.z);
        }
        for n in &pose.normals[mi] {
            let _ = writeln!(s, "vn {:.5} {:.5} {:.5}", n.x, n.y, n.z);
        }
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| i as usize + base);
            let _ = writeln!(s, "f {a}//{a} {b}//{b} {c}//{c}");
        }
        base += mesh.positions.len();
    }
    s
}
