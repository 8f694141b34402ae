//! The deformed meshes of a head through the C ABI: counts, names, triangle indices, and the
//! positions and normals at time `t`, into caller buffers.

use std::ffi::c_char;

use crate::args::{copy_info, finite, index, out_slice};
use crate::handle::{read, set, write};
use crate::head::th_head;
use crate::status::th_status;

/// `*count` gets the number of meshes (skin, teeth, tongue, …).
///
/// # Safety
/// `head` a live handle; `count` writable.
#[no_mangle]
pub extern "C" fn th_head_mesh_count(
    head: Option<&th_head>,
    count: Option<&mut usize>,
) -> th_status {
    read(head, |h| set(count, "count", h.model().meshes.len()))
}

/// Mesh `mesh`'s name (into `buf[0..cap]` with a NUL; `*needed` gets the size required; `buf`
/// may be NULL with `cap` 0 when only the counts are wanted), and its vertex and triangle
/// counts (`vertices`, `triangles`, each may be NULL).
///
/// # Safety
/// `head` a live handle; `buf` NULL or writable for `cap` bytes; the others NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn th_head_mesh_info(
    head: Option<&th_head>,
    mesh: usize,
    buf: *mut c_char,
    cap: usize,
    needed: Option<&mut usize>,
    vertices: Option<&mut usize>,
    triangles: Option<&mut usize>,
) -> th_status {
    read(head, |h| {
        let m = &h.model().meshes[index(mesh, h.model().meshes.len(), "mesh")?];
        let counts = [
            (vertices, m.positions.len()),
            (triangles, m.triangles.len()),
        ];
        // SAFETY: the caller's contract.
        unsafe { copy_info(&m.name, (buf, cap), needed, counts) }
    })
}

/// Mesh `mesh`'s triangles as vertex indices into `out[0..len]` (`len` ≥ 3 × triangles;
/// counter-clockwise seen from outside). They do not change with `t`.
///
/// # Safety
/// `head` a live handle; `out` writable for `len` values.
#[no_mangle]
pub unsafe extern "C" fn th_head_mesh_indices(
    head: Option<&th_head>,
    mesh: usize,
    out: *mut u32,
    len: usize,
) -> th_status {
    read(head, |h| {
        let tris = &h.model().meshes[index(mesh, h.model().meshes.len(), "mesh")?].triangles;
        // SAFETY: the caller's contract.
        let out = unsafe { out_slice(out, len, tris.len() * 3, "out")? };
        for (o, t) in out.chunks_exact_mut(3).zip(tris) {
            o.copy_from_slice(t);
        }
        Ok(())
    })
}

fn write_vectors<V: Copy + Into<[f32; 3]>>(out: &mut [f32], v: &[V]) {
    for (o, p) in out.chunks_exact_mut(3).zip(v) {
        o.copy_from_slice(&(*p).into());
    }
}

/// Which per-vertex array of a pose.
#[derive(Clone, Copy)]
enum PoseArray {
    Positions,
    Normals,
}

/// # Safety
/// `out` NULL or writable for `len` floats.
unsafe fn mesh_array(
    head: Option<&mut th_head>,
    mesh: usize,
    t: f64,
    out: *mut f32,
    len: usize,
    which: PoseArray,
) -> th_status {
    write(head, |h| {
        let t = finite(t, "t")?;
        let i = index(mesh, h.model().meshes.len(), "mesh")?;
        let n = h.model().meshes[i].positions.len() * 3;
        // SAFETY: the caller's contract.
        let out = unsafe { out_slice(out, len, n, "out")? };
        let pose = h.pose_at(t)?;
        let v = match which {
            PoseArray::Positions => &pose.positions[i],
            PoseArray::Normals => &pose.normals[i],
        };
        write_vectors(out, v);
        Ok(())
    })
}

/// Mesh `mesh`'s deformed vertex positions at `t` seconds, x y z per vertex, millimetres, into
/// `out[0..len]` (`len` ≥ 3 × vertices).
///
/// # Safety
/// `head` a live handle; `out` writable for `len` floats.
#[no_mangle]
pub unsafe extern "C" fn th_head_mesh_positions(
    head: Option<&mut th_head>,
    mesh: usize,
    t: f64,
    out: *mut f32,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { mesh_array(head, mesh, t, out, len, PoseArray::Positions) }
}

/// Mesh `mesh`'s unit vertex normals at `t` seconds, x y z per vertex, into `out[0..len]`
/// (`len` ≥ 3 × vertices).
///
/// # Safety
/// `head` a live handle; `out` writable for `len` floats.
#[no_mangle]
pub unsafe extern "C" fn th_head_mesh_normals(
    head: Option<&mut th_head>,
    mesh: usize,
    t: f64,
    out: *mut f32,
    len: usize,
) -> th_status {
    // SAFETY: the caller's contract.
    unsafe { mesh_array(head, mesh, t, out, len, PoseArray::Normals) }
}
