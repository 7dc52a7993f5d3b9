//! The scene's triangles as the GPU draws them: every mesh once (positions and indices in
//! shared buffers) and one transform per instance, instances grouped by mesh so that each
//! mesh is one instanced draw however many times it is placed.

use accel_import::SceneData;
use bytemuck::{Pod, Zeroable};
use std::ops::Range;

/// One instance's object-to-world transform: the first three rows of the matrix.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct InstanceTransform {
    /// Row 0, 1 and 2 of the affine matrix.
    pub rows: [[f32; 4]; 3],
}

/// One mesh's draw: its index range (offsets into [`MeshGeometry::indices`]) and the
/// instances that place it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshDraw {
    /// Index range.
    pub indices: Range<u32>,
    /// Range in [`MeshGeometry::instances`].
    pub instances: Range<u32>,
}

/// Every mesh and instance of a scene, ready to upload.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshGeometry {
    /// Every mesh's vertices, mesh after mesh.
    pub positions: Vec<[f32; 3]>,
    /// Every mesh's triangles, as indices into [`Self::positions`] (absolute, so that no
    /// draw needs a base vertex: the GL fallback may lack it).
    pub indices: Vec<u32>,
    /// Instance transforms, grouped by mesh.
    pub instances: Vec<InstanceTransform>,
    /// One draw per mesh that has instances.
    pub draws: Vec<MeshDraw>,
}

impl MeshGeometry {
    /// Lays out `data`: instances of meshes that do not exist are skipped (the importer
    /// never makes them).
    pub fn from_scene(data: &SceneData) -> Self {
        let mut geometry = MeshGeometry::default();
        let mut by_mesh: Vec<Vec<InstanceTransform>> = vec![Vec::new(); data.meshes.len()];
        for instance in &data.instances {
            if let Some(list) = by_mesh.get_mut(instance.mesh.index()) {
                let m = accel_core::Mat4::from(instance.world_from_object).transpose();
                list.push(InstanceTransform {
                    rows: [m.x_axis.to_array(), m.y_axis.to_array(), m.z_axis.to_array()],
                });
            }
        }
        for (mesh, placed) in data.meshes.iter().zip(by_mesh) {
            if placed.is_empty() || mesh.indices.is_empty() {
                continue;
            }
            let base_vertex = geometry.positions.len() as u32;
            geometry.positions.extend(mesh.vertices.iter().map(|v| v.to_array()));
            let first_index = geometry.indices.len() as u32;
            geometry.indices.extend(mesh.indices.iter().flatten().map(|&i| base_vertex + i));
            let first_instance = geometry.instances.len() as u32;
            geometry.instances.extend(placed);
            geometry.draws.push(MeshDraw {
                indices: first_index..geometry.indices.len() as u32,
                instances: first_instance..geometry.instances.len() as u32,
            });
        }
        geometry
    }

    /// Triangles drawn per frame (each instance counts its mesh's).
    pub fn drawn_triangles(&self) -> u64 {
        self.draws.iter().map(|d| (d.indices.len() / 3) as u64 * d.instances.len() as u64).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use accel_core::{Affine3A, MeshId};
    use accel_import::{InstanceData, MeshData};
    use glam::Vec3;

    #[test]
    fn instances_group_by_mesh_and_keep_their_transforms() {
        let tri = |x: f32| MeshData {
            name: String::new(),
            vertices: vec![Vec3::ZERO, Vec3::X * x, Vec3::Y],
            indices: vec![[0, 1, 2]],
        };
        let place = |mesh, x: f32| InstanceData {
            mesh,
            world_from_object: Affine3A::from_translation(Vec3::new(x, 0.0, 0.0)),
            name: String::new(),
        };
        let data = SceneData {
            meshes: vec![tri(1.0), tri(2.0), tri(3.0)],
            instances: vec![
                place(MeshId(1), 5.0),
                place(MeshId(0), 1.0),
                place(MeshId(1), 7.0),
                place(MeshId(9), 0.0),
            ],
            ..SceneData::default()
        };
        let g = MeshGeometry::from_scene(&data);
        assert_eq!(g.draws.len(), 2, "mesh 2 has no instance, mesh 9 does not exist");
        assert_eq!(g.draws[1].instances, 1..3);
        assert_eq!(g.indices[3..6], [3, 4, 5]);
        assert_eq!(g.instances[1].rows[0], [1.0, 0.0, 0.0, 5.0]);
        assert_eq!(g.drawn_triangles(), 3);
        assert_eq!(g.positions[4], [2.0, 0.0, 0.0]);
    }
}
