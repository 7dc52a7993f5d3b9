//! A physics broadphase over moving boxes: every frame the boxes drift, the TLAS follows
//! them under an update policy (refit, and rebuild once the tree has decayed), and each
//! box asks which others it may touch — the candidate pairs a narrowphase then tests.
//!
//! `cargo run --release -p accel-core --example broadphase`

use accel_core::generate::{SplitMix64, random_boxes};
use accel_core::{Aabb3, BuildParams, EntityTlas, UpdateAction, UpdatePolicy, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut boxes = random_boxes(2_000, 100.0, 6.0, 7);
    let mut rng = SplitMix64::new(8);
    let velocity: Vec<Vec3> = boxes.iter().map(|_| rng.unit_vector() * 0.4).collect();
    let mut tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
    let policy = UpdatePolicy::Auto { max_sah_growth: 1.3 };
    // One buffer for every query: no allocation per frame.
    let mut touching = vec![0u32; boxes.len()];
    for frame in 1..=30 {
        for (b, v) in boxes.iter_mut().zip(&velocity) {
            *b = Aabb3::new(b.min + *v, b.max + *v);
        }
        let report = tlas.update(&boxes, policy)?;
        let mut pairs = 0;
        for (id, b) in boxes.iter().enumerate() {
            let found = tlas.query(*b, &mut touching);
            // Each pair once (the other id is larger), and not a box with itself.
            pairs += touching[..found.count].iter().filter(|&&other| other as usize > id).count();
        }
        if frame % 10 == 0 || report.action == UpdateAction::Rebuilt {
            println!(
                "frame {frame:>2}: {:?}, SAH growth {:.2}, {pairs} candidate pairs",
                report.action, report.sah_growth
            );
        }
    }
    Ok(())
}
