//! The bundled demo scene: a terrain with villages, a forest and scattered rocks — a
//! two-level workload of about a quarter of a million triangles in a few hundred instances
//! of five generated meshes, under a node hierarchy that uses TRS and matrix transforms.
//! Fully deterministic: the same bytes every run.

use crate::glb::{self, Node, Transform};
use accel_core::generate::{IndexedMesh, SplitMix64, icosphere, terrain};
use accel_core::{Mat4, Vec3};
use glam::Quat;

/// Terrain cells per side: 192² cells, 73,728 triangles, vertices still u16-indexable.
const TERRAIN_CELLS: u32 = 192;
/// Terrain side length.
const TERRAIN_SIZE: f32 = 400.0;

/// A surface of revolution around +y through the profile points `(radius, height)`.
fn lathe(profile: &[(f32, f32)], segments: u32) -> IndexedMesh {
    let mut mesh = IndexedMesh::default();
    for &(r, y) in profile {
        for s in 0..segments {
            let a = s as f32 / segments as f32 * std::f32::consts::TAU;
            mesh.vertices.push(Vec3::new(r * a.cos(), y, r * a.sin()));
        }
    }
    for ring in 0..profile.len() - 1 {
        let r = ring as u32;
        for s in 0..segments {
            let (a, b) = (r * segments + s, r * segments + (s + 1) % segments);
            let (c, d) = (a + segments, b + segments);
            // A ring of radius 0 is a single point: one triangle per segment, not two.
            if profile[ring].0 > 0.0 {
                mesh.indices.push([a, c, b]);
            }
            if profile[ring + 1].0 > 0.0 {
                mesh.indices.push([b, c, d]);
            }
        }
    }
    mesh
}

/// A house: four walls and a floor (a box) under a gabled roof (a prism).
fn house() -> IndexedMesh {
    let mut m = IndexedMesh::default();
    let (w, d, h, ridge) = (4.0f32, 6.0f32, 3.0f32, 5.0f32);
    let corners = [
        Vec3::new(-w, 0.0, -d),
        Vec3::new(w, 0.0, -d),
        Vec3::new(w, 0.0, d),
        Vec3::new(-w, 0.0, d),
        Vec3::new(-w, h, -d),
        Vec3::new(w, h, -d),
        Vec3::new(w, h, d),
        Vec3::new(-w, h, d),
        Vec3::new(0.0, ridge, -d),
        Vec3::new(0.0, ridge, d),
    ];
    m.vertices.extend(corners);
    let quads = [
        [0, 1, 5, 4],
        [1, 2, 6, 5],
        [2, 3, 7, 6],
        [3, 0, 4, 7],
        [0, 3, 2, 1],
        [4, 5, 8, 8],
        [7, 4, 8, 9],
        [5, 6, 9, 8],
        [6, 7, 9, 9],
    ];
    for q in quads {
        m.indices.push([q[0], q[1], q[2]]);
        if q[2] != q[3] {
            m.indices.push([q[0], q[2], q[3]]);
        }
    }
    m
}

/// A rock: a subdivided icosahedron with its radius jittered per vertex.
fn rock(seed: u64) -> IndexedMesh {
    let mut m = icosphere(3);
    let mut rng = SplitMix64::new(seed);
    // The same vertex keeps one radius, so the surface stays closed.
    for v in &mut m.vertices {
        let r = 1.0 + 0.25 * rng.range(-1.0, 1.0) + 0.15 * (v.x * 5.0).sin();
        *v *= Vec3::new(1.6 * r, 0.9 * r, 1.2 * r);
    }
    m
}

fn trs(t: Vec3, yaw: f32, s: Vec3) -> Transform {
    let q = Quat::from_rotation_y(yaw);
    Transform::Trs { translation: t.to_array(), rotation: q.to_array(), scale: s.to_array() }
}

/// Generates the demo scene as GLB bytes.
pub fn generate() -> Vec<u8> {
    let ground = terrain(TERRAIN_CELLS, TERRAIN_SIZE, 2026);
    let n = TERRAIN_CELLS + 1;
    let step = TERRAIN_SIZE / TERRAIN_CELLS as f32;
    let height_at = |x: f32, z: f32| {
        let i = ((x / step).round() as u32).min(TERRAIN_CELLS);
        let j = ((z / step).round() as u32).min(TERRAIN_CELLS);
        ground.vertices[(j * n + i) as usize].y
    };
    let meshes = vec![
        ("terrain".to_string(), ground.clone()),
        ("rock".to_string(), rock(7)),
        (
            "tree".to_string(),
            lathe(
                &[
                    (0.35, 0.0),
                    (0.3, 2.5),
                    (2.4, 2.5),
                    (1.6, 4.0),
                    (1.2, 5.0),
                    (1.9, 5.0),
                    (1.2, 6.8),
                    (0.0, 8.5),
                ],
                24,
            ),
        ),
        ("house".to_string(), house()),
        (
            "tower".to_string(),
            lathe(&[(3.0, 0.0), (3.0, 10.0), (2.6, 14.0), (3.4, 14.0), (3.4, 15.0), (0.0, 21.0)], 32),
        ),
    ];
    let mut nodes: Vec<Node> = Vec::new();
    let add = |nodes: &mut Vec<Node>, name: String, transform: Transform, mesh: Option<usize>| {
        nodes.push(Node { name, transform, mesh, children: Vec::new() });
        nodes.len() - 1
    };
    let mut rng = SplitMix64::new(99);
    let root = add(&mut nodes, "world".into(), Transform::Identity, None);
    let ground_node = add(&mut nodes, "ground".into(), Transform::Identity, Some(0));
    nodes[root].children.push(ground_node);

    // Villages: a group node per village (TRS), houses and a tower as its children in
    // village-local coordinates.
    let villages = add(&mut nodes, "villages".into(), Transform::Identity, None);
    nodes[root].children.push(villages);
    for v in 0..6 {
        let centre = Vec3::new(rng.range(60.0, 340.0), 0.0, rng.range(60.0, 340.0));
        let yaw = rng.range(0.0, std::f32::consts::TAU);
        let village = add(&mut nodes, format!("village{v}"), trs(centre, yaw, Vec3::ONE), None);
        nodes[villages].children.push(village);
        let to_world = Mat4::from_translation(centre) * Mat4::from_rotation_y(yaw);
        let place = |nodes: &mut Vec<Node>, name: String, local: Vec3, yaw: f32, scale: f32, mesh: usize| {
            let world = to_world.transform_point3(local);
            let y = height_at(world.x, world.z);
            let node = add(
                nodes,
                name,
                trs(Vec3::new(local.x, y - 0.5, local.z), yaw, Vec3::splat(scale)),
                Some(mesh),
            );
            nodes[village].children.push(node);
        };
        place(&mut nodes, format!("village{v}/tower"), Vec3::ZERO, 0.0, 1.0, 4);
        for h in 0..10 {
            let a = h as f32 / 10.0 * std::f32::consts::TAU;
            let r = 22.0 + 6.0 * (h % 2) as f32;
            place(
                &mut nodes,
                format!("village{v}/house{h}"),
                Vec3::new(r * a.cos(), 0.0, r * a.sin()),
                -a,
                1.0,
                3,
            );
        }
    }

    // A forest: clusters of trees, each cluster a group node, trees scaled and turned.
    let forest = add(&mut nodes, "forest".into(), Transform::Identity, None);
    nodes[root].children.push(forest);
    for c in 0..12 {
        let centre = Vec3::new(rng.range(20.0, 380.0), 0.0, rng.range(20.0, 380.0));
        let cluster = add(&mut nodes, format!("grove{c}"), trs(centre, 0.0, Vec3::ONE), None);
        nodes[forest].children.push(cluster);
        for t in 0..20 {
            let local = Vec3::new(rng.range(-18.0, 18.0), 0.0, rng.range(-18.0, 18.0));
            let world = centre + local;
            let y = height_at(world.x.clamp(0.0, TERRAIN_SIZE), world.z.clamp(0.0, TERRAIN_SIZE));
            let s = rng.range(0.7, 1.5);
            let node = add(
                &mut nodes,
                format!("grove{c}/tree{t}"),
                trs(
                    Vec3::new(local.x, y - 0.2, local.z),
                    rng.range(0.0, std::f32::consts::TAU),
                    Vec3::new(s, s * rng.range(0.8, 1.3), s),
                ),
                Some(2),
            );
            nodes[cluster].children.push(node);
        }
    }

    // Rocks: written as matrices (non-uniform scale and tilt), so both transform forms
    // are exercised.
    let rocks = add(&mut nodes, "rocks".into(), Transform::Identity, None);
    nodes[root].children.push(rocks);
    for r in 0..100 {
        let (x, z) = (rng.range(5.0, 395.0), rng.range(5.0, 395.0));
        let s = rng.range(0.8, 3.5);
        let m = Mat4::from_translation(Vec3::new(x, height_at(x, z), z))
            * Mat4::from_quat(Quat::from_euler(
                glam::EulerRot::YXZ,
                rng.range(0.0, std::f32::consts::TAU),
                rng.range(-0.3, 0.3),
                rng.range(-0.3, 0.3),
            ))
            * Mat4::from_scale(Vec3::new(s, s * rng.range(0.5, 1.0), s * rng.range(0.7, 1.2)));
        let node = add(&mut nodes, format!("rock{r}"), Transform::Matrix(m.to_cols_array()), Some(1));
        nodes[rocks].children.push(node);
    }
    glb::write(&meshes, &nodes, &[root])
}
