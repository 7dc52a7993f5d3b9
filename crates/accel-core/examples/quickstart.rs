//! The README's first example: a scene of one mesh placed twice, and a ray into it.
//! `cargo run -p accel-core --example quickstart`
use accel_core::{Affine3A, BuildParams, Ray, SceneBuilder, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A unit quad as two triangles, placed twice: its BLAS is built once.
    let vertices = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
    let mut builder = SceneBuilder::new(BuildParams::sah());
    let quad = builder.add_mesh(&vertices, &[[0, 1, 2], [0, 2, 3]])?;
    builder.add_instance(quad, Affine3A::IDENTITY)?;
    builder.add_instance(quad, Affine3A::from_translation(Vec3::new(3.0, 0.0, 0.0)))?;
    let scene = builder.build()?;

    // What does this ray hit first? The moved quad (instance 1), triangle 1, 2 units away.
    let ray = Ray::new(Vec3::new(3.25, 0.75, 2.0), -Vec3::Z);
    let hit = scene.closest_hit(&ray).ok_or("the ray points at the second quad")?;
    assert_eq!((hit.instance.0, hit.hit.triangle, hit.hit.t), (1, 1, 2.0));
    println!("instance {} triangle {} at t = {}", hit.instance, hit.hit.triangle, hit.hit.t);
    Ok(())
}
