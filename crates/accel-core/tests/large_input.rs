//! A 10-million-triangle generated mesh: builds, validates, stays within the depth limit,
//! and peaks at a known multiple of the memory the finished BLAS reports. Measured with a
//! counting global allocator, so it runs without the test harness.

// A global allocator is `unsafe` to implement; this one only forwards to `System`.
#![allow(unsafe_code)]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_core::generate::terrain;
use accel_core::{BuildParams, MAX_DEPTH, Ray, TriangleBlas, Vec3};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

struct Tracking;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let live = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(live, Ordering::Relaxed);
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged, so the
// `GlobalAlloc` contract is `System`'s; the counters do not touch the memory.
unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        grew(layout.size());
        // SAFETY: forwarded as is (see the impl).
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: forwarded as is (see the impl).
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        grew(new_size);
        // SAFETY: forwarded as is (see the impl).
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Tracking = Tracking;

fn main() {
    let mesh = terrain(2237, 1000.0, 3);
    let n = mesh.indices.len();
    assert!(n >= 10_000_000);
    let before = LIVE.load(Ordering::SeqCst);
    PEAK.store(before, Ordering::SeqCst);
    let start = Instant::now();
    let blas = TriangleBlas::from_indexed(&mesh.vertices, &mesh.indices, &BuildParams::sah()).unwrap();
    let seconds = start.elapsed().as_secs_f64();
    let peak = PEAK.load(Ordering::SeqCst) - before;
    let kept = LIVE.load(Ordering::SeqCst) - before;
    let reported = blas.bytes();
    let stats = blas.bvh().stats();
    println!(
        "{n} triangles: SAH build {seconds:.1} s; reported {reported} bytes ({:.1} per triangle), kept {kept} ({:.1}), peak during build {peak} ({:.1}); depth {}, {} nodes",
        reported as f64 / n as f64,
        kept as f64 / n as f64,
        peak as f64 / n as f64,
        stats.max_depth,
        stats.nodes
    );
    assert!(stats.max_depth <= MAX_DEPTH);
    // What stays allocated is what `bytes()` reports (plus Vec slack).
    assert!(kept as f64 <= reported as f64 * 1.05, "kept {kept} vs reported {reported}");
    // The build's working set (a triangle copy, boxes, centroids, the index array and a
    // node array reserved for 2n - 1 nodes) stays within 300 bytes per triangle, about
    // three and a half times what the finished BLAS keeps.
    assert!(peak <= 300 * n, "peak {peak} for {n} triangles");
    blas.validate(&mesh.triangles()).unwrap();
    let hit = blas.closest_hit(&Ray::new(Vec3::new(500.0, 100.0, 500.0), -Vec3::Y));
    assert!(hit.is_some(), "a ray straight down must hit the terrain");
    println!("\n1 passed, 0 failed");
}
