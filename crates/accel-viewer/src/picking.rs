//! A click's ray: cast with accel-core through the scene, recording every node it entered
//! at both levels, and turned into the highlight boxes the view draws.

use crate::boxes::BoxInstance;
use crate::document::Document;
use accel_core::{Affine3A, MeshId, NodeRecorder, QueryStats, Ray, SceneHit, SceneStats};
use glam::Vec3;

/// TLAS nodes the ray entered.
pub const TLAS_VISITED: [u8; 3] = [235, 235, 240];
/// BLAS inner nodes the ray entered.
pub const BLAS_VISITED: [u8; 3] = [250, 215, 50];
/// BLAS leaves whose triangles were tested.
pub const LEAF_TESTED: [u8; 3] = [255, 130, 20];
/// The leaf holding the hit, the hit triangle and the hit marker.
pub const HIT: [u8; 3] = [255, 50, 210];
/// The ray itself.
pub const RAY: [u8; 3] = [255, 255, 255];

/// What a picked ray hit.
#[derive(Clone, Debug, PartialEq)]
pub struct PickedHit {
    /// The hit as the scene reports it (distance, barycentrics, instance, triangle).
    pub hit: SceneHit,
    /// World-space hit point.
    pub point: Vec3,
    /// The instance's mesh.
    pub mesh: MeshId,
    /// The mesh's name (may be empty).
    pub mesh_name: String,
    /// The leaf of the mesh's BLAS that holds the hit triangle (its node index).
    pub leaf: Option<u32>,
}

/// A picked ray with its traversal.
#[derive(Clone, Debug, PartialEq)]
pub struct Pick {
    /// The world ray (unit direction, from the eye).
    pub ray: Ray,
    /// The hit, if any.
    pub hit: Option<PickedHit>,
    /// TLAS counters.
    pub tlas: QueryStats,
    /// BLAS counters, summed over the instances entered.
    pub blas: QueryStats,
    /// TLAS nodes entered.
    pub tlas_nodes: usize,
    /// BLAS nodes entered, over every instance entered.
    pub blas_nodes: usize,
    /// Instances whose BLAS was walked.
    pub instances_entered: usize,
    /// The boxes and segments that show it.
    pub highlight: Vec<BoxInstance>,
}

/// Casts `ray` through `doc`'s scene.
pub fn pick(doc: &Document, ray: Ray) -> Pick {
    let scene = &doc.scene;
    let mut recorded = SceneStats::<NodeRecorder, NodeRecorder>::default();
    let hit = scene.closest_hit_with_stats(&ray, &mut recorded);
    let SceneStats { tlas, blas } = recorded;
    let mut highlight = Vec::with_capacity(tlas.visits.len() + blas.visits.len() + 8);

    let tlas_nodes = scene.tlas().bvh().nodes();
    for visit in &tlas.visits {
        if let Some(n) = tlas_nodes.get(visit.node as usize) {
            highlight.push(BoxInstance::oriented(&Affine3A::IDENTITY, &n.bounds(), TLAS_VISITED));
        }
    }
    let hit_leaf = hit.and_then(|h| {
        let instance = scene.instances().get(h.instance.index())?;
        let bvh = scene.meshes().get(instance.mesh.index())?.bvh();
        let slot = bvh.indices().iter().position(|&id| id == h.hit.triangle)?;
        let leaf = bvh.nodes().iter().position(|n| n.is_leaf() && n.leaf_range().contains(&slot))?;
        Some((h.instance, leaf as u32))
    });
    let mut instances_entered = Vec::new();
    for visit in &blas.visits {
        let Some(instance_id) = visit.instance else { continue };
        if instances_entered.last() != Some(&instance_id) && !instances_entered.contains(&instance_id) {
            instances_entered.push(instance_id);
        }
        let Some(instance) = scene.instance(instance_id) else { continue };
        let Some(mesh) = scene.meshes().get(instance.mesh.index()) else { continue };
        let Some(node) = mesh.bvh().nodes().get(visit.node as usize) else { continue };
        let colour = if hit_leaf == Some((instance_id, visit.node)) {
            HIT
        } else if node.is_leaf() {
            LEAF_TESTED
        } else {
            BLAS_VISITED
        };
        highlight.push(BoxInstance::oriented(&instance.world_from_object, &node.bounds(), colour));
    }

    let radius = 0.5 * (scene.bounds().max - scene.bounds().min).length();
    let picked = hit.map(|h| {
        let point = ray.at(h.hit.t);
        let mesh = scene.instance(h.instance).map_or(MeshId(0), |i| i.mesh);
        let mesh_name = doc.data.meshes.get(mesh.index()).map(|m| m.name.clone()).unwrap_or_default();
        let leaf = hit_leaf.map(|(_, leaf)| leaf);
        PickedHit { hit: h, point, mesh, mesh_name, leaf }
    });
    let end = match &picked {
        Some(p) => p.point,
        None => {
            ray.origin + ray.direction() * (ray.origin.distance(scene.bounds().centroid()) + radius).max(1.0)
        }
    };
    highlight.push(BoxInstance::segment(ray.origin, end, RAY));
    if let Some(p) = &picked {
        let size = (radius * 0.015).max(1e-6);
        for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
            highlight.push(BoxInstance::segment(p.point - axis * size, p.point + axis * size, HIT));
        }
        if let Some(tri) = hit_triangle(doc, &p.hit) {
            for (a, b) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
                highlight.push(BoxInstance::segment(a, b, HIT));
            }
        }
    }
    Pick {
        ray,
        hit: picked,
        tlas: tlas.stats,
        blas: blas.stats,
        tlas_nodes: tlas.visits.len(),
        blas_nodes: blas.visits.len(),
        instances_entered: instances_entered.len(),
        highlight,
    }
}

/// The hit triangle's corners in world space, from the loaded mesh.
fn hit_triangle(doc: &Document, hit: &SceneHit) -> Option<[Vec3; 3]> {
    let instance = doc.scene.instances().get(hit.instance.index())?;
    let mesh = doc.data.meshes.get(instance.mesh.index())?;
    let [a, b, c] = *mesh.indices.get(hit.hit.triangle as usize)?;
    let corner =
        |i: u32| mesh.vertices.get(i as usize).map(|&v| instance.world_from_object.transform_point3(v));
    Some([corner(a)?, corner(b)?, corner(c)?])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::options::BuilderChoice;

    #[test]
    fn a_ray_at_the_demo_hits_and_highlights_its_path() {
        let doc = Document::open(None, BuilderChoice::default()).unwrap();
        let b = doc.scene.bounds();
        let target = doc.scene.instances()[0].world_bounds.centroid();
        let origin = target + Vec3::new(0.0, (b.max - b.min).length(), 0.0);
        let ray = Ray::new(origin, (target - origin).normalize());
        let p = pick(&doc, ray);
        let hit = p.hit.as_ref().expect("a ray down at an instance's centre hits the demo");
        assert_eq!(Some(hit.hit), doc.scene.closest_hit(&ray));
        assert!(p.tlas_nodes > 0 && p.blas_nodes > 0 && p.instances_entered > 0);
        // Each leaf the walk tests is one binary leaf or a gathered subtree of at most
        // eight triangles (the wide walk's gather size, so as many leaves at most), all
        // drawn; one is the hit's.
        let leaves_drawn =
            p.highlight.iter().filter(|h| h.colour_depth == crate::colour::pack(LEAF_TESTED)).count() + 1;
        let walk_leaves = p.blas.leaves_visited as usize;
        assert!(
            walk_leaves <= leaves_drawn && leaves_drawn <= walk_leaves * 8,
            "{walk_leaves} walk leaves, {leaves_drawn} drawn"
        );
        assert_eq!(p.highlight.len(), p.tlas_nodes + p.blas_nodes + 1 + 3 + 3);

        let away = pick(&doc, Ray::new(origin, Vec3::Y));
        assert!(away.hit.is_none());
        assert_eq!(away.blas_nodes, 0);
        assert_eq!(away.highlight.len(), away.tlas_nodes + 1);
    }
}
