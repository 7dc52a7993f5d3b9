//! Picking among instances: which instance, mesh and triangle lies under a cursor ray,
//! which instances and triangles the cursor's neighbourhood box touches, and which surface
//! point is nearest to the cursor — the questions an editor asks on every click.
//!
//! `cargo run --release -p accel-import --example picking -- [SCENE]`

use accel_core::{Aabb3, Ray, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let data = match std::env::args().nth(1) {
        Some(path) => accel_import::load(path.as_ref())?,
        None => accel_import::load_demo()?,
    };
    let scene = data.build_scene(&accel_core::BuildParams::sah())?;
    let bounds = scene.bounds();
    // A "cursor" ray straight down through the middle of the scene.
    let above = bounds.centroid() + Vec3::Y * bounds.extent().y;
    let ray = Ray::new(above, -Vec3::Y);
    match scene.closest_hit(&ray) {
        Some(hit) => {
            let instance = &scene.instances()[hit.instance.index()];
            let name = &data.instances[hit.instance.index()].name;
            println!(
                "picked instance {} ('{name}'), mesh {}, triangle {}, at distance {:.3}",
                hit.instance, instance.mesh, hit.hit.triangle, hit.hit.t
            );
            // Everything within a small box around the picked point. The TLAS answers with
            // instances whose boxes overlap it, into a caller buffer, without allocating;
            // `truncated` says if the buffer was too small.
            let point = ray.at(hit.hit.t);
            let near = Aabb3::new(point, point).expand(0.05 * bounds.extent().max_element());
            let mut ids = [0u32; 64];
            let found = scene.tlas().query(near, &mut ids);
            println!(
                "{} instance(s) near it{}: {:?}",
                found.count,
                if found.truncated { " (more than the buffer holds)" } else { "" },
                &ids[..found.count]
            );
            // The scene answers the same box with the world's triangles that really cross
            // it (exact tests, each instance's triangles carried into world space).
            let mut triangles = scene.iter(near);
            let first = triangles.next();
            println!(
                "{} triangle(s) cross that box, the first {:?}",
                first.iter().count() + triangles.count(),
                first.map(|t| (t.instance.0, t.triangle))
            );
        }
        None => println!("nothing under the cursor"),
    }
    // Snapping: the surface point nearest to where the cursor ray starts, measured in world
    // space whatever the instances' transforms.
    if let Some(near) = scene.closest_point(above, f32::INFINITY) {
        let p = near.closest.point;
        println!(
            "nearest surface point to the cursor: ({:.3}, {:.3}, {:.3}) on instance {} triangle {}, {:.3} away",
            p.x, p.y, p.z, near.instance, near.closest.triangle, near.closest.distance
        );
    }
    Ok(())
}
