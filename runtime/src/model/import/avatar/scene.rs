//! The node tree of a glTF scene: world matrices and skinning matrices at rest.

use glam::Mat4;

use crate::model::import::accessor::read_floats;

/// The deepest node hierarchy followed (deeper, or a cycle, is an error).
const MAX_DEPTH: usize = 256;

/// World matrices (millimetres, after `root`) of the nodes of the default scene (or of the
/// first scene, or of every root node without scenes); `None` for nodes outside it.
pub(super) fn world_matrices(
    doc: &gltf::Document,
    root: Mat4,
) -> std::result::Result<Vec<Option<Mat4>>, String> {
    let n = doc.nodes().count();
    let mut world: Vec<Option<Mat4>> = vec![None; n];
    let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(s) => s.nodes().collect(),
        None => {
            let mut child = vec![false; n];
            for node in doc.nodes() {
                for c in node.children() {
                    child[c.index()] = true;
                }
            }
            doc.nodes().filter(|x| !child[x.index()]).collect()
        }
    };
    let mut stack: Vec<(gltf::Node, Mat4, usize)> =
        roots.into_iter().map(|r| (r, root, 0)).collect();
    while let Some((node, parent, depth)) = stack.pop() {
        if depth > MAX_DEPTH {
            return Err(format!(
                "nodes[{}]: the node hierarchy is deeper than {MAX_DEPTH} (or has a cycle)",
                node.index()
            ));
        }
        if world[node.index()].is_some() {
            return Err(format!(
                "nodes[{}]: reached twice (a node has two parents, or the hierarchy has a cycle)",
                node.index()
            ));
        }
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let w = parent * local;
        if !w.is_finite() {
            return Err(format!(
                "nodes[{}]: its transform is not finite",
                node.index()
            ));
        }
        world[node.index()] = Some(w);
        for c in node.children() {
            stack.push((c, w, depth + 1));
        }
    }
    Ok(world)
}

/// The skinning matrices of `skin` at rest: joint world matrix times inverse bind matrix.
pub(super) fn skin_matrices(
    skin: &gltf::Skin,
    world: &[Option<Mat4>],
    root: Mat4,
    buffers: &[Vec<u8>],
) -> std::result::Result<Vec<Mat4>, String> {
    let place = format!("skins[{}]", skin.index());
    let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let ibm = match skin.inverse_bind_matrices() {
        Some(a) => {
            let m = read_floats(&a, 16, buffers, &format!("{place}.inverseBindMatrices"))?;
            if m.len() / 16 < joints.len() {
                return Err(format!(
                    "{place}: {} inverse bind matrices for {} joints",
                    m.len() / 16,
                    joints.len()
                ));
            }
            m.chunks_exact(16).map(Mat4::from_cols_slice).collect()
        }
        None => vec![Mat4::IDENTITY; joints.len()],
    };
    joints
        .iter()
        .zip(ibm)
        .map(|(&j, b)| {
            // A joint outside the scene stays where the scene root puts it.
            let w = world[j].unwrap_or(root);
            Ok(w * b)
        })
        .collect()
}
