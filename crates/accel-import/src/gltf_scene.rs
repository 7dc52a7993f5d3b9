//! glTF through the `gltf` crate: document, buffers, the node walk and the primitives.

use crate::buffers::{self, Buffers};
use crate::limits::Budget;
use crate::{ImportError, InstanceData, MeshData, SceneData};
use accel_core::{Affine3A, Mat4, MeshId, Vec3};
use glam::{Quat, Vec4};
use gltf::mesh::Mode;
use std::path::Path;

pub(crate) fn load(path: &Path, bytes: &[u8], budget: &mut Budget) -> Result<SceneData, ImportError> {
    if bytes.starts_with(b"glTF") {
        check_glb_layout(path, bytes)?;
    }
    // What parsing the JSON allocates, charged before parsing: each object or array (the
    // base64 text of data URIs holds neither), and the copy of a GLB's binary chunk.
    let json = glb_json_chunk(bytes).unwrap_or(bytes);
    let structures = json.iter().filter(|&&b| b == b'{' || b == b'[').count() as u64;
    budget.charge("the JSON structure", structures, BYTES_PER_JSON_STRUCTURE)?;
    budget.charge("the GLB binary chunk", (bytes.len() - json.len()) as u64, 1)?;
    let gltf = gltf::Gltf::from_slice_without_validation(bytes)
        .map_err(|e| ImportError::gltf(path, shorten(&e.to_string())))?;
    let blob = gltf.blob;
    // gltf's validation indexes POSITION accessors unchecked: check those indices first,
    // then validate.
    let root = gltf.document.into_json();
    check_position_indices(path, &root)?;
    let document =
        &gltf::Document::from_json(root).map_err(|e| ImportError::gltf(path, shorten(&e.to_string())))?;
    let buffers = buffers::resolve(path, document, blob, budget)?;
    let mut data = SceneData { files_read: buffers.files.clone(), ..SceneData::default() };
    let mut skipped = SkippedPrimitives::default();
    for mesh in document.meshes() {
        budget.charge("the meshes", 1, BYTES_PER_MESH)?;
        data.meshes.push(load_mesh(path, &mesh, &buffers, &mut skipped, budget)?);
    }
    skipped.warn(&mut data.warnings);
    let scene = document.default_scene().or_else(|| document.scenes().next());
    match scene {
        Some(scene) => walk_scene(path, document, &scene, &mut data, budget)?,
        None => data.warnings.push("the file has no scene: no instances".into()),
    }
    Ok(data)
}

/// A GLB's JSON chunk (once [`check_glb_layout`] passed), or `None` for a `.gltf`.
fn glb_json_chunk(bytes: &[u8]) -> Option<&[u8]> {
    let len = u32::from_le_bytes(bytes.get(12..16)?.try_into().ok()?) as usize;
    bytes.get(20..20 + len).filter(|_| bytes.starts_with(b"glTF"))
}

/// The GLB container's own consistency, checked before the gltf crate reads it (it
/// subtracts unchecked, and misreads a misaligned chunk as an unknown chunk type): magic,
/// version 2, a declared length equal to the file's, and chunks of whole 4-byte words
/// that tile the rest of the file exactly, the first one JSON.
fn check_glb_layout(path: &Path, bytes: &[u8]) -> Result<(), ImportError> {
    let word = |at: usize| bytes.get(at..at + 4).map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]));
    let (Some(version), Some(length)) = (word(4), word(8)) else {
        return Err(ImportError::gltf(path, "GLB header is truncated"));
    };
    if version != 2 {
        return Err(ImportError::gltf(path, format!("GLB version {version} (only 2 is supported)")));
    }
    if (length as usize) < 20 || length as usize != bytes.len() {
        return Err(ImportError::gltf(
            path,
            format!("GLB header declares {length} bytes, the file has {}", bytes.len()),
        ));
    }
    const JSON: u32 = 0x4E4F_534A;
    let mut at = 12usize;
    let mut chunk = 0;
    while at < bytes.len() {
        let (Some(len), Some(kind)) = (word(at), word(at + 4)) else {
            return Err(ImportError::gltf(
                path,
                format!("GLB chunk {chunk} header at byte {at} is truncated"),
            ));
        };
        if len % 4 != 0 {
            return Err(ImportError::gltf(
                path,
                format!("GLB chunk {chunk} at byte {at} has length {len}, not a multiple of 4"),
            ));
        }
        let end = (at + 8).checked_add(len as usize).filter(|&e| e <= bytes.len()).ok_or_else(|| {
            ImportError::gltf(path, format!("GLB chunk {chunk} at byte {at} ({len} bytes) runs past the end"))
        })?;
        if chunk == 0 && kind != JSON {
            return Err(ImportError::gltf(path, "the first GLB chunk is not JSON"));
        }
        at = end;
        chunk += 1;
    }
    Ok(())
}

/// Every primitive's POSITION accessor index names an accessor.
fn check_position_indices(path: &Path, root: &gltf::json::Root) -> Result<(), ImportError> {
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &primitive.attributes {
                if index.value() >= root.accessors.len() {
                    return Err(ImportError::gltf(
                        path,
                        format!(
                            "mesh {m} primitive {p} attribute {semantic:?} names accessor {} of {}",
                            index.value(),
                            root.accessors.len()
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The first few of a long list of validation errors (they come `;`-separated), so an
/// error stays one readable line.
fn shorten(message: &str) -> String {
    let parts: Vec<&str> = message.split("; ").filter(|p| !p.trim().is_empty()).collect();
    if parts.len() <= 3 {
        return message.trim_end_matches([';', ' ']).to_owned();
    }
    format!("{}; … and {} more", parts[..3].join("; "), parts.len() - 3)
}

/// Depth-first over the scene's nodes with an explicit stack (no recursion, so deep
/// hierarchies cannot overflow the call stack), accumulating transforms; one instance per
/// node with a mesh, in visit order. In a valid file every node has at most one parent, so
/// each node is pushed at most once: a second push (a cycle, a shared child, a root listed
/// twice) is refused at once, which also bounds the stack by the node count.
fn walk_scene(
    path: &Path,
    document: &gltf::Document,
    scene: &gltf::Scene,
    data: &mut SceneData,
    budget: &mut Budget,
) -> Result<(), ImportError> {
    let mut reached = vec![false; document.nodes().len()];
    let mut reach = |node: &gltf::Node| match reached.get_mut(node.index()) {
        Some(seen @ false) => {
            *seen = true;
            Ok(())
        }
        _ => Err(ImportError::gltf(
            path,
            format!("node {} is reached twice (a cycle, or a node with two parents)", node.index()),
        )),
    };
    let mut stack: Vec<(gltf::Node, Affine3A)> = Vec::new();
    for root in scene.nodes() {
        reach(&root)?;
        stack.push((root, Affine3A::IDENTITY));
    }
    stack.reverse();
    // Nodes whose rotation was renormalised: the first one and how many.
    let mut off_unit: Option<(usize, usize)> = None;
    while let Some((node, parent)) = stack.pop() {
        let (local, renormalised) = node_matrix(path, &node)?;
        if renormalised {
            off_unit.get_or_insert((node.index(), 0)).1 += 1;
        }
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            budget.charge("the instances", 1, BYTES_PER_INSTANCE)?;
            data.instances.push(InstanceData {
                mesh: MeshId(mesh.index() as u32),
                world_from_object: world,
                name: node.name().unwrap_or_default().to_owned(),
            });
        }
        let first_child = stack.len();
        for child in node.children() {
            reach(&child)?;
            stack.push((child, world));
        }
        stack[first_child..].reverse();
    }
    if let Some((first, count)) = off_unit {
        data.warnings.push(format!(
            "normalised {count} rotation quaternion(s) that were off unit length (node {first} first)"
        ));
    }
    Ok(())
}

/// What an instance costs while loading and once built: its record here, its placement in
/// the scene (two transforms, bounds) and its share of the TLAS.
const BYTES_PER_INSTANCE: u64 = 400;
/// What a mesh costs beyond its vertices and triangles: its records and its BLAS's root.
const BYTES_PER_MESH: u64 = 1024;
/// What one JSON object or array costs once parsed (gltf-json's structs are up to a few
/// hundred bytes; `{}` is two bytes of text).
const BYTES_PER_JSON_STRUCTURE: u64 = 512;

/// A node's local transform. A matrix must be finite and affine (last row 0 0 0 1, as
/// glTF requires: it must decompose into translation, rotation and scale); a rotation
/// quaternion is normalised, with a warning when it was noticeably off unit length (a
/// non-unit quaternion would otherwise scale the geometry). Returns the matrix, and
/// whether the rotation had to be renormalised.
fn node_matrix(path: &Path, node: &gltf::Node) -> Result<(Affine3A, bool), ImportError> {
    let bad = |why: String| ImportError::gltf(path, format!("node {}: {why}", node.index()));
    match node.transform() {
        gltf::scene::Transform::Matrix { matrix } => {
            let m = Mat4::from_cols_array_2d(&matrix);
            if !m.is_finite() {
                return Err(bad("the matrix is not finite".into()));
            }
            let last_row = m.row(3);
            if (last_row - Vec4::W).abs().max_element() > 1e-5 {
                return Err(bad(format!(
                    "the matrix is not affine (its last row is {} {} {} {}, not 0 0 0 1)",
                    last_row.x, last_row.y, last_row.z, last_row.w
                )));
            }
            Ok((Affine3A::from_mat4(m), false))
        }
        gltf::scene::Transform::Decomposed { translation, rotation, scale } => {
            let (t, s, q) =
                (Vec3::from_array(translation), Vec3::from_array(scale), Quat::from_array(rotation));
            if !(t.is_finite() && s.is_finite() && q.is_finite()) {
                return Err(bad("the translation, rotation or scale is not finite".into()));
            }
            let length = q.length();
            if length < 1e-6 {
                return Err(bad("the rotation quaternion is zero".into()));
            }
            let matrix = Affine3A::from_scale_rotation_translation(s, q / length, t);
            Ok((matrix, (length - 1.0).abs() > 1e-3))
        }
    }
}

/// Counts of primitives that carry no triangles, for one warning line.
#[derive(Default)]
struct SkippedPrimitives {
    points: usize,
    lines: usize,
    no_positions: usize,
}

impl SkippedPrimitives {
    fn warn(&self, warnings: &mut Vec<String>) {
        if self.points > 0 {
            warnings.push(format!("skipped {} point primitive(s)", self.points));
        }
        if self.lines > 0 {
            warnings.push(format!("skipped {} line primitive(s)", self.lines));
        }
        if self.no_positions > 0 {
            warnings.push(format!("skipped {} primitive(s) without positions", self.no_positions));
        }
    }
}

fn load_mesh(
    path: &Path,
    mesh: &gltf::Mesh,
    buffers: &Buffers,
    skipped: &mut SkippedPrimitives,
    budget: &mut Budget,
) -> Result<MeshData, ImportError> {
    let mut out = MeshData { name: mesh.name().unwrap_or_default().to_owned(), ..Default::default() };
    for primitive in mesh.primitives() {
        match primitive.mode() {
            Mode::Points => {
                skipped.points += 1;
                continue;
            }
            Mode::Lines | Mode::LineLoop | Mode::LineStrip => {
                skipped.lines += 1;
                continue;
            }
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan => {}
        }
        let Some(positions) = primitive.get(&gltf::Semantic::Positions) else {
            skipped.no_positions += 1;
            continue;
        };
        let what = |name: &str| format!("mesh {} primitive {} {name}", mesh.index(), primitive.index());
        use gltf::accessor::{DataType, Dimensions};
        // The reader asserts these kinds; the spec requires them.
        if (positions.data_type(), positions.dimensions()) != (DataType::F32, Dimensions::Vec3) {
            return Err(ImportError::gltf(path, format!("{} are not float VEC3", what("positions"))));
        }
        check_accessor(path, &positions, buffers, &what("positions"))?;
        if let Some(indices) = primitive.indices() {
            let integer = matches!(indices.data_type(), DataType::U8 | DataType::U16 | DataType::U32);
            if !integer || indices.dimensions() != Dimensions::Scalar {
                return Err(ImportError::gltf(
                    path,
                    format!("{} are not unsigned integer scalars", what("indices")),
                ));
            }
            check_accessor(path, &indices, buffers, &what("indices"))?;
            if indices.count() == 0 {
                continue;
            }
        }
        if positions.count() == 0 {
            continue;
        }
        // What reading allocates, charged before the reader allocates it: the positions
        // as read and as kept, with the kept vector's spare capacity (12 bytes each, three
        // times), the indices as read (4 bytes each) and the triangles made of them (up to
        // one of 12 bytes per index for strips and fans; one index per vertex when there
        // are none).
        let vertices_count = positions.count() as u64;
        budget.charge(&what("positions"), vertices_count, 36)?;
        let index_count = primitive.indices().map_or(vertices_count, |i| i.count() as u64);
        budget.charge(&what("indices"), index_count, 16)?;
        let reader = primitive.reader(|b| buffers.get(b.index()));
        let vertices: Vec<Vec3> = reader
            .read_positions()
            .ok_or_else(|| ImportError::gltf(path, format!("{} cannot be read", what("positions"))))?
            .map(Vec3::from_array)
            .collect();
        let indices: Vec<u32> = match reader.read_indices() {
            Some(indices) => indices.into_u32().collect(),
            None => (0..vertices.len() as u32).collect(),
        };
        if let Some(&bad) = indices.iter().find(|&&i| i as usize >= vertices.len()) {
            return Err(ImportError::gltf(
                path,
                format!("{} uses vertex {bad} of {}", what("indices"), vertices.len()),
            ));
        }
        let base = u32::try_from(out.vertices.len())
            .ok()
            .filter(|b| b.checked_add(vertices.len() as u32).is_some())
            .ok_or_else(|| {
                ImportError::gltf(path, format!("mesh {} has more than 2^32 vertices", mesh.index()))
            })?;
        out.indices.extend(assemble(primitive.mode(), &indices).map(|t| t.map(|i| i + base)));
        out.vertices.extend(vertices);
    }
    Ok(out)
}

/// Triangles of a list, strip or fan, as index triples (strips alternate winding).
fn assemble(mode: Mode, indices: &[u32]) -> Box<dyn Iterator<Item = [u32; 3]> + '_> {
    match mode {
        Mode::TriangleStrip => Box::new(
            indices
                .windows(3)
                .enumerate()
                .map(|(k, w)| if k % 2 == 0 { [w[0], w[1], w[2]] } else { [w[1], w[0], w[2]] }),
        ),
        Mode::TriangleFan => match indices.split_first() {
            Some((&first, rest)) => Box::new(rest.windows(2).map(move |w| [first, w[0], w[1]])),
            None => Box::new(std::iter::empty()),
        },
        _ => Box::new(indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]])),
    }
}

/// Checks that an accessor's elements (and a sparse accessor's index and value lists) lie
/// inside their buffer views and the views inside their buffers, before anything is read
/// or allocated from its declared count.
fn check_accessor(
    path: &Path,
    accessor: &gltf::Accessor,
    buffers: &Buffers,
    what: &str,
) -> Result<(), ImportError> {
    let fail = |why: String| ImportError::gltf(path, format!("{what}: {why}"));
    let element = accessor.size();
    if let Some(view) = accessor.view() {
        let stride = view.stride().unwrap_or(element);
        check_range(&view, buffers, accessor.offset(), accessor.count(), stride, element).map_err(fail)?;
    }
    if let Some(sparse) = accessor.sparse() {
        let count = sparse.count();
        if count > accessor.count() {
            return Err(fail(format!("{count} sparse values for {} elements", accessor.count())));
        }
        let indices = sparse.indices();
        let index_size = match indices.index_type() {
            gltf::accessor::sparse::IndexType::U8 => 1,
            gltf::accessor::sparse::IndexType::U16 => 2,
            gltf::accessor::sparse::IndexType::U32 => 4,
        };
        check_range(&indices.view(), buffers, indices.offset(), count, index_size, index_size)
            .map_err(fail)?;
        let values = sparse.values();
        check_range(&values.view(), buffers, values.offset(), count, element, element).map_err(fail)?;
        check_sparse_indices(&indices, index_size, count, accessor.count(), buffers).map_err(fail)?;
    }
    Ok(())
}

/// A sparse accessor's indices each name one of its elements, in strictly increasing
/// order, as glTF requires (the reader would silently skip one past the end). The range
/// was checked by [`check_range`].
fn check_sparse_indices(
    indices: &gltf::accessor::sparse::Indices,
    size: usize,
    count: usize,
    elements: usize,
    buffers: &Buffers,
) -> Result<(), String> {
    let view = indices.view();
    let start = view.offset().checked_add(indices.offset());
    let end = start.and_then(|s| count.checked_mul(size).and_then(|n| s.checked_add(n)));
    let bytes = buffers
        .get(view.buffer().index())
        .zip(start.zip(end))
        .and_then(|(b, (start, end))| b.get(start..end))
        .ok_or("sparse indices lie outside their buffer")?;
    let mut previous: Option<u64> = None;
    for (k, raw) in bytes.chunks_exact(size).enumerate() {
        let index = raw.iter().rev().fold(0u64, |acc, &b| acc << 8 | b as u64);
        if index >= elements as u64 {
            return Err(format!("sparse index {k} is {index}, past the accessor's {elements} elements"));
        }
        if previous.is_some_and(|p| index <= p) {
            return Err(format!("sparse index {k} is {index}, not above the one before it"));
        }
        previous = Some(index);
    }
    Ok(())
}

fn check_range(
    view: &gltf::buffer::View,
    buffers: &Buffers,
    offset: usize,
    count: usize,
    stride: usize,
    element: usize,
) -> Result<(), String> {
    let buffer_len = buffers.len_of(view.buffer().index());
    let view_end = view.offset().checked_add(view.length()).ok_or("buffer view overflows")?;
    if view_end > buffer_len {
        return Err(format!(
            "buffer view {} ends at byte {view_end} of a {buffer_len}-byte buffer",
            view.index()
        ));
    }
    if count == 0 {
        return Ok(());
    }
    let end = (count - 1)
        .checked_mul(stride)
        .and_then(|x| x.checked_add(offset))
        .and_then(|x| x.checked_add(element))
        .ok_or("declared count overflows")?;
    if end > view.length() {
        return Err(format!("{count} elements need {end} bytes of a {}-byte buffer view", view.length()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_and_fans() {
        let strip: Vec<_> = assemble(Mode::TriangleStrip, &[0, 1, 2, 3, 4]).collect();
        assert_eq!(strip, [[0, 1, 2], [2, 1, 3], [2, 3, 4]]);
        let fan: Vec<_> = assemble(Mode::TriangleFan, &[0, 1, 2, 3]).collect();
        assert_eq!(fan, [[0, 1, 2], [0, 2, 3]]);
        let list: Vec<_> = assemble(Mode::Triangles, &[0, 1, 2, 3, 4]).collect();
        assert_eq!(list, [[0, 1, 2]]);
        assert_eq!(assemble(Mode::TriangleFan, &[]).count(), 0);
        assert_eq!(assemble(Mode::TriangleStrip, &[0, 1]).count(), 0);
    }
}
