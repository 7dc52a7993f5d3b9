//! Procedural inputs for examples, tests, benchmarks and the demo scene: deterministic
//! (seeded), dependency-free, and the same on every platform.

use crate::{Aabb3, Triangle};
use glam::Vec3;

/// A small deterministic pseudo-random generator (SplitMix64): not for cryptography, only
/// for reproducible test and benchmark inputs.
///
/// ```
/// use accel_core::generate::SplitMix64;
/// let mut a = SplitMix64::new(7);
/// let mut b = SplitMix64::new(7);
/// assert_eq!(a.next_u64(), b.next_u64());
/// assert!((0.0..1.0).contains(&a.next_f32()));
/// ```
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }

    /// Uniform in the box.
    pub fn point_in(&mut self, b: &Aabb3) -> Vec3 {
        Vec3::new(self.range(b.min.x, b.max.x), self.range(b.min.y, b.max.y), self.range(b.min.z, b.max.z))
    }

    /// A uniformly distributed unit vector.
    pub fn unit_vector(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            let len2 = v.length_squared();
            if len2 > 1e-4 && len2 <= 1.0 {
                return v / len2.sqrt();
            }
        }
    }
}

/// An indexed triangle mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IndexedMesh {
    /// Vertex positions.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex index triples.
    pub indices: Vec<[u32; 3]>,
}

impl IndexedMesh {
    /// The mesh as a triangle soup.
    pub fn triangles(&self) -> Vec<Triangle> {
        self.indices
            .iter()
            .map(|t| {
                Triangle::new(
                    self.vertices[t[0] as usize],
                    self.vertices[t[1] as usize],
                    self.vertices[t[2] as usize],
                )
            })
            .collect()
    }
}

/// A rolling height field of `cells × cells` quads (two triangles each) over
/// `[0, size]²` in x and z, heights in y. `2 · cells²` triangles.
pub fn terrain(cells: u32, size: f32, seed: u64) -> IndexedMesh {
    let mut rng = SplitMix64::new(seed);
    // A few random sine waves make hills without any noise library.
    let waves: Vec<(f32, f32, f32, f32)> = (0..6)
        .map(|k| {
            let freq = (k + 1) as f32 * 0.9 / size * std::f32::consts::TAU;
            (
                rng.range(-1.0, 1.0) * freq,
                rng.range(-1.0, 1.0) * freq,
                rng.range(0.0, 6.3),
                size * 0.04 / (k + 1) as f32,
            )
        })
        .collect();
    let height = |x: f32, z: f32| {
        waves.iter().map(|&(fx, fz, ph, amp)| amp * (fx * x + fz * z + ph).sin()).sum::<f32>()
    };
    let n = cells + 1;
    let step = size / cells as f32;
    let mut vertices = Vec::with_capacity((n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            let (x, z) = (i as f32 * step, j as f32 * step);
            vertices.push(Vec3::new(x, height(x, z), z));
        }
    }
    let mut indices = Vec::with_capacity((2 * cells * cells) as usize);
    for j in 0..cells {
        for i in 0..cells {
            let a = j * n + i;
            let b = a + 1;
            let c = a + n;
            let d = c + 1;
            indices.push([a, c, b]);
            indices.push([b, c, d]);
        }
    }
    IndexedMesh { vertices, indices }
}

/// The scan-size terrain that the saved-file benchmarks time (`cargo bench --bench saved`
/// and, written out by `cargo xtask terrain`, `accel bench`): 660 × 660 cells, 871,200
/// triangles, about the size of a large scanned mesh.
pub fn scan_terrain() -> IndexedMesh {
    terrain(660, 100.0, 3)
}

/// A closed unit sphere: an icosahedron subdivided `subdivisions` times
/// (`20 · 4^subdivisions` triangles), vertices shared between faces.
pub fn icosphere(subdivisions: u32) -> IndexedMesh {
    let t = (1.0 + 5.0f32.sqrt()) / 2.0;
    let mut vertices: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut indices: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoints = std::collections::HashMap::new();
        let mut midpoint = |a: u32, b: u32, vertices: &mut Vec<Vec3>| -> u32 {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                vertices.push(((vertices[a as usize] + vertices[b as usize]) * 0.5).normalize());
                (vertices.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(indices.len() * 4);
        for &[a, b, c] in &indices {
            let ab = midpoint(a, b, &mut vertices);
            let bc = midpoint(b, c, &mut vertices);
            let ca = midpoint(c, a, &mut vertices);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        indices = next;
    }
    IndexedMesh { vertices, indices }
}

/// `count` random boxes inside `[0, world]³` with sides up to `max_size`.
pub fn random_boxes(count: usize, world: f32, max_size: f32, seed: u64) -> Vec<Aabb3> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|_| {
            let min = Vec3::new(rng.range(0.0, world), rng.range(0.0, world), rng.range(0.0, world));
            let size =
                Vec3::new(rng.range(0.0, max_size), rng.range(0.0, max_size), rng.range(0.0, max_size));
            Aabb3::new(min, min + size)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generators_have_the_promised_sizes_and_are_deterministic() {
        let t = terrain(10, 100.0, 1);
        assert_eq!(t.indices.len(), 200);
        assert_eq!(t.vertices.len(), 121);
        assert_eq!(t, terrain(10, 100.0, 1));
        assert_ne!(t, terrain(10, 100.0, 2));
        let s = icosphere(2);
        assert_eq!(s.indices.len(), 320);
        // A closed surface of genus 0: V - E + F = 2 with E = 3F/2.
        assert_eq!(s.vertices.len() as i64 - 480 + 320, 2);
        assert!(s.vertices.iter().all(|v| (v.length() - 1.0).abs() < 1e-6));
        let b = random_boxes(50, 10.0, 1.0, 3);
        assert!(b.iter().all(|b| b.is_valid() && b.max.cmple(Vec3::splat(11.0)).all()));
    }
}
