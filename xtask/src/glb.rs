//! A minimal binary glTF (GLB) writer: positions and indices only, nodes with TRS or
//! matrix transforms. Deterministic byte for byte.

use accel_core::generate::IndexedMesh;
use serde_json::{Value, json};

/// A node: its name, transform, mesh and children (indices into the node list).
pub struct Node {
    pub name: String,
    pub transform: Transform,
    pub mesh: Option<usize>,
    pub children: Vec<usize>,
}

/// How a node's transform is written.
pub enum Transform {
    Identity,
    Trs { translation: [f32; 3], rotation: [f32; 4], scale: [f32; 3] },
    Matrix([f32; 16]),
}

/// Writes meshes and nodes as a GLB; `roots` are the scene's root nodes.
pub fn write(meshes: &[(String, IndexedMesh)], nodes: &[Node], roots: &[usize]) -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut gltf_meshes = Vec::new();
    for (name, mesh) in meshes {
        let (min, max) = mesh.vertices.iter().fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), v| {
            (
                [lo[0].min(v.x), lo[1].min(v.y), lo[2].min(v.z)],
                [hi[0].max(v.x), hi[1].max(v.y), hi[2].max(v.z)],
            )
        });
        let position_view = push_view(
            &mut bin,
            &mut views,
            mesh.vertices.iter().flat_map(|v| v.to_array()).flat_map(f32::to_le_bytes),
            Some(34962),
        );
        accessors.push(json!({"bufferView": position_view, "componentType": 5126, "count": mesh.vertices.len(), "type": "VEC3", "min": min, "max": max}));
        let small = mesh.vertices.len() <= u16::MAX as usize;
        let flat = mesh.indices.iter().flatten().copied();
        let index_view = if small {
            push_view(&mut bin, &mut views, flat.flat_map(|i| (i as u16).to_le_bytes()), Some(34963))
        } else {
            push_view(&mut bin, &mut views, flat.flat_map(u32::to_le_bytes), Some(34963))
        };
        accessors.push(json!({"bufferView": index_view, "componentType": if small { 5123 } else { 5125 }, "count": mesh.indices.len() * 3, "type": "SCALAR"}));
        gltf_meshes.push(json!({"name": name, "primitives": [{"attributes": {"POSITION": accessors.len() - 2}, "indices": accessors.len() - 1, "mode": 4}]}));
    }
    let gltf_nodes: Vec<Value> = nodes
        .iter()
        .map(|n| {
            let mut node = serde_json::Map::new();
            node.insert("name".into(), json!(n.name));
            if let Some(m) = n.mesh {
                node.insert("mesh".into(), json!(m));
            }
            if !n.children.is_empty() {
                node.insert("children".into(), json!(n.children));
            }
            match &n.transform {
                Transform::Identity => {}
                Transform::Trs { translation, rotation, scale } => {
                    node.insert("translation".into(), json!(translation));
                    node.insert("rotation".into(), json!(rotation));
                    node.insert("scale".into(), json!(scale));
                }
                Transform::Matrix(m) => {
                    node.insert("matrix".into(), json!(m));
                }
            }
            Value::Object(node)
        })
        .collect();
    let document = json!({
        "asset": {"version": "2.0", "generator": "accel xtask assets"},
        "scene": 0,
        "scenes": [{"name": "demo", "nodes": roots}],
        "nodes": gltf_nodes,
        "meshes": gltf_meshes,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    let mut json_bytes = serde_json::to_vec(&document).unwrap_or_default();
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// Appends bytes as a 4-aligned buffer view; returns its index.
fn push_view(
    bin: &mut Vec<u8>,
    views: &mut Vec<Value>,
    bytes: impl Iterator<Item = u8>,
    target: Option<u32>,
) -> usize {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let start = bin.len();
    bin.extend(bytes);
    let mut view = json!({"buffer": 0, "byteOffset": start, "byteLength": bin.len() - start});
    if let (Some(t), Some(obj)) = (target, view.as_object_mut()) {
        obj.insert("target".into(), json!(t));
    }
    views.push(view);
    views.len() - 1
}
