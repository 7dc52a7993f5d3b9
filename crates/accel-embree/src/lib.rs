//! Embree 3 over the same triangles as accel: what `accel bench` and the criterion
//! benchmarks measure accel against when the system has Embree.
//!
//! Everything is behind the `system` feature, which links the system's `libembree3`
//! (Debian's `libembree-dev`, 3.13): `cargo run --release -p accel-cli --features embree --
//! bench SCENE`, or `cargo bench -p accel-benches --features embree`. Without the feature
//! the crate is empty, so nothing else in the workspace needs Embree.

#[cfg(feature = "system")]
mod system;

#[cfg(feature = "system")]
pub use system::{EmbreeScene, Quality};
