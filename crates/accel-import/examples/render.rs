//! Closest-hit rendering: loads a scene (or the bundled demo), shoots one primary ray per
//! pixel through `Scene::intersect`, shades each hit by its geometric normal and writes a
//! PNG.
//!
//! `cargo run --release -p accel-import --example render -- [OUT.png] [SCENE]`

use accel_core::{Ray, Vec3};
use std::io::BufWriter;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = args.next().unwrap_or_else(|| "render.png".into());
    let data = match args.next() {
        Some(path) => accel_import::load(path.as_ref())?,
        None => accel_import::load_demo()?,
    };
    let scene = data.build_scene(&accel_core::BuildParams::sah())?;

    // A pinhole camera looking at the scene's centre from above and to the side.
    let bounds = scene.bounds();
    let centre = bounds.centroid();
    let eye = centre + Vec3::new(0.6, 0.5, 0.8).normalize() * bounds.extent().length();
    let forward = (centre - eye).normalize();
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    let (width, height) = (640u32, 400u32);
    let light = Vec3::new(0.4, 0.9, 0.3).normalize();

    let mut pixels = Vec::with_capacity((width * height * 3) as usize);
    for y in 0..height {
        for x in 0..width {
            let sx = (x as f32 + 0.5) / width as f32 * 2.0 - 1.0;
            let sy = 1.0 - (y as f32 + 0.5) / height as f32 * 2.0;
            let direction = forward + right * sx * 0.6 + up * sy * 0.6 * height as f32 / width as f32;
            let ray = Ray::new(eye, direction.normalize());
            let shade = match scene.closest_hit(&ray) {
                None => [235, 240, 250],
                Some(hit) => {
                    // The hit names the instance and the triangle in its mesh (input order):
                    // the normal comes from the file's own data, carried into world space.
                    let instance = &scene.instances()[hit.instance.index()];
                    let mesh = &data.meshes[instance.mesh.index()];
                    let [a, b, c] =
                        mesh.indices[hit.hit.triangle as usize].map(|i| mesh.vertices[i as usize]);
                    let object_normal = (b - a).cross(c - a);
                    // Normals carry into world space by the inverse transpose.
                    let normal =
                        instance.object_from_world.matrix3.transpose() * glam::Vec3A::from(object_normal);
                    let lit = 0.2 + 0.8 * Vec3::from(normal).normalize_or_zero().dot(light).abs();
                    let g = (lit * 255.0) as u8;
                    [g, g, g]
                }
            };
            pixels.extend_from_slice(&shade);
        }
    }
    let mut encoder = png::Encoder::new(BufWriter::new(std::fs::File::create(&out)?), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.write_header()?.write_image_data(&pixels)?;
    println!("wrote {out} ({width}x{height}, {} instances)", scene.instances().len());
    Ok(())
}
