//! Wavefront OBJ: writing posed meshes (one group per mesh) and reading polygon meshes.

use std::fmt::Write as _;
use std::path::Path;

use glam::Vec3;

use super::{Model, Pose};
use crate::error::{Error, Result};

/// A mesh read from an OBJ file: positions and triangles (polygons fanned), in file units,
/// with the texture coordinates and materials its faces name.
#[derive(Debug, Clone, PartialEq, Default)]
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
    /// Texture coordinates (`vt`, as written: v up from the image's bottom).
    pub tex_coords: Vec<[f32; 2]>,
    /// Per triangle, the `vt` of each corner ([`NO_TEX`] where a corner has none); empty when
    /// the file has no `vt`.
    pub triangle_tex: Vec<[u32; 3]>,
    /// Per triangle, its `usemtl` material as an index into `materials`.
    pub triangle_material: Vec<u32>,
    /// Material names in order of first appearance (`""` before any `usemtl`).
    pub materials: Vec<String>,
    /// The material libraries the file names (`mtllib`), as written.
    pub mtllibs: Vec<String>,
}

/// A face corner without a texture coordinate.
pub const NO_TEX: u32 = u32::MAX;

/// Parses OBJ text. `name` is used in error messages (`file.obj:12: …`). Supports `v`, `vt`,
/// `f` (with `v`, `v/vt`, `v//vn`, `v/vt/vn` and negative indices), `g`, `o`, `usemtl` and
/// `mtllib`; other statements are ignored.
pub fn parse_obj(text: &str, name: &str) -> Result<ObjMesh> {
    let mut out = ObjMesh {
        groups: vec!["default".to_string()],
        materials: vec![String::new()],
        ..ObjMesh::default()
    };
    let mut face = FaceState::default();
    for (ln, line) in text.lines().enumerate() {
        let ln = ln + 1;
        let line = line.split('#').next().unwrap_or("").trim();
        let mut it = line.split_whitespace();
        let Some(tag) = it.next() else { continue };
        match tag {
            "v" => out
                .positions
                .push(Vec3::from(parse_floats(&mut it, name, ln, "vertex")?)),
            "vt" => {
                let vt = parse_floats(&mut it, name, ln, "texture coordinate")?;
                out.tex_coords.push(vt);
            }
            "usemtl" => {
                let m = it.collect::<Vec<_>>().join(" ");
                face.material = index_of(&mut out.materials, m);
            }
            "mtllib" => {
                let m = it.collect::<Vec<_>>().join(" ");
                if !m.is_empty() && !out.mtllibs.contains(&m) {
                    out.mtllibs.push(m);
                }
            }
            "f" => face.add(&mut out, it, name, ln)?,
            "g" | "o" => {
                let gname = it.collect::<Vec<_>>().join(" ");
                let gname = if gname.is_empty() {
                    "default".to_string()
                } else {
                    gname
                };
                face.group = index_of(&mut out.groups, gname);
            }
            _ => {}
        }
    }
    Ok(out)
}

/// The index of `name` in `names`, appended when it is new.
fn index_of(names: &mut Vec<String>, name: String) -> u32 {
    match names.iter().position(|x| *x == name) {
        Some(i) => i as u32,
        None => {
            names.push(name);
            (names.len() - 1) as u32
        }
    }
}

/// The first `N` numbers of a line after its keyword (`v`: 3 coordinates, `vt`: 2); `what`
/// names the line's kind in errors.
fn parse_floats<'a, const N: usize>(
    it: &mut impl Iterator<Item = &'a str>,
    name: &str,
    ln: usize,
    what: &str,
) -> Result<[f32; N]> {
    let mut c = [0f32; N];
    for (k, slot) in c.iter_mut().enumerate() {
        let tok = it.next().ok_or_else(|| {
            Error::parse(
                name,
                format!("line {ln}: {what} has {k} values, expected {N}"),
            )
        })?;
        *slot = tok
            .parse()
            .ok()
            .filter(|v: &f32| v.is_finite())
            .ok_or_else(|| {
                Error::parse(name, format!("line {ln}: `{tok}` is not a finite number"))
            })?;
    }
    Ok(c)
}

/// A 1-based (or negative, from the end) OBJ index among the `n` so far, 0-based; `None`
/// when it is 0 or out of range.
fn resolve_index(i: i64, n: usize) -> Option<u32> {
    let n = n as i64;
    let r = if i > 0 { i - 1 } else { n + i };
    (i != 0 && r >= 0 && r < n).then_some(r as u32)
}

/// The state `f` lines are read in: the current group and material, the faces so far, and
/// the corners of the face being read.
#[derive(Default)]
struct FaceState {
    group: u32,
    material: u32,
    faces: u32,
    corners: Vec<u32>,
    tex: Vec<u32>,
}

impl FaceState {
    /// Reads the corners of an `f` line and adds its fan of triangles (degenerate ones
    /// dropped) with their group, face, material and texture corners.
    fn add<'a>(
        &mut self,
        out: &mut ObjMesh,
        it: impl Iterator<Item = &'a str>,
        name: &str,
        ln: usize,
    ) -> Result<()> {
        self.corners.clear();
        self.tex.clear();
        for tok in it {
            let mut parts = tok.split('/');
            let idx = parts.next().unwrap_or("");
            let t = match parts.next().filter(|t| !t.is_empty()) {
                None => NO_TEX,
                Some(t) => {
                    let i: i64 = t.parse().map_err(|_| {
                        Error::parse(name, format!("line {ln}: bad texture index `{tok}`"))
                    })?;
                    let n = out.tex_coords.len();
                    resolve_index(i, n).ok_or_else(|| {
                        Error::parse(
                            name,
                            format!("line {ln}: texture index {i} out of range ({n} so far)"),
                        )
                    })?
                }
            };
            self.tex.push(t);
            let i: i64 = idx
                .parse()
                .map_err(|_| Error::parse(name, format!("line {ln}: bad face index `{tok}`")))?;
            let n = out.positions.len();
            let resolved = resolve_index(i, n).ok_or_else(|| {
                Error::parse(
                    name,
                    format!("line {ln}: face index {i} out of range ({n} vertices so far)"),
                )
            })?;
            self.corners.push(resolved);
        }
        let (corners, tex) = (&self.corners, &self.tex);
        if corners.len() < 3 {
            return Err(Error::parse(
                name,
                format!("line {ln}: a face needs at least 3 vertices"),
            ));
        }
        let face = self.faces;
        self.faces += 1;
        for k in 1..corners.len() - 1 {
            let t = [corners[0], corners[k], corners[k + 1]];
            if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
                out.triangles.push(t);
                out.triangle_group.push(self.group);
                out.triangle_face.push(face);
                out.triangle_material.push(self.material);
                if !out.tex_coords.is_empty() || !out.triangle_tex.is_empty() {
                    // Triangles before the first `vt` had none.
                    out.triangle_tex
                        .resize(out.triangles.len() - 1, [NO_TEX; 3]);
                    out.triangle_tex.push([tex[0], tex[k], tex[k + 1]]);
                }
            }
        }
        Ok(())
    }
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
