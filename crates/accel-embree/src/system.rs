//! Embree 3 (Debian's `libembree-dev`, 3.13.5) over the same triangles: a handful of its C
//! functions declared by hand, wrapped so that the callers hold no `unsafe`.
//!
//! The device runs with `threads=1`, so its build is one thread like the others'; the scene
//! takes the build quality asked for (medium is Embree's default, high adds spatial
//! splits) and Embree's best kernels for this CPU.

#![allow(unsafe_code)]

use accel_core::{Ray, Triangle};
use std::ffi::{CStr, c_char, c_uint, c_void};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicIsize, Ordering};

const RTC_GEOMETRY_TYPE_TRIANGLE: c_uint = 0;
const RTC_BUFFER_TYPE_INDEX: c_uint = 0;
const RTC_BUFFER_TYPE_VERTEX: c_uint = 1;
const RTC_FORMAT_UINT3: c_uint = 0x5003;
const RTC_FORMAT_FLOAT3: c_uint = 0x9003;
const RTC_INVALID_GEOMETRY_ID: c_uint = u32::MAX;
const RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT: c_uint = 0;
const RTC_BUILD_QUALITY_MEDIUM: c_uint = 1;
const RTC_BUILD_QUALITY_HIGH: c_uint = 2;

/// Embree's build quality.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quality {
    /// `RTC_BUILD_QUALITY_MEDIUM`, Embree's default: binned SAH.
    Medium,
    /// `RTC_BUILD_QUALITY_HIGH`: SAH with spatial splits, slower to build.
    High,
}

impl Quality {
    fn raw(self) -> c_uint {
        match self {
            Quality::Medium => RTC_BUILD_QUALITY_MEDIUM,
            Quality::High => RTC_BUILD_QUALITY_HIGH,
        }
    }
}

/// `struct RTCIntersectContext` for `RTC_MAX_INSTANCE_LEVEL_COUNT == 1` and no
/// `RTC_MIN_WIDTH`, as Debian's `rtcore_config.h` defines them.
#[repr(C)]
struct IntersectContext {
    flags: c_uint,
    filter: Option<unsafe extern "C" fn(*const c_void)>,
    inst_id: [c_uint; 1],
}

/// `struct RTCRay`.
#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct RtcRay {
    org: [f32; 3],
    tnear: f32,
    dir: [f32; 3],
    time: f32,
    tfar: f32,
    mask: c_uint,
    id: c_uint,
    flags: c_uint,
}

/// `struct RTCHit`.
#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct RtcHit {
    ng: [f32; 3],
    u: f32,
    v: f32,
    prim_id: c_uint,
    geom_id: c_uint,
    inst_id: [c_uint; 1],
}

/// `struct RTCRayHit`.
#[repr(C)]
struct RtcRayHit {
    ray: RtcRay,
    hit: RtcHit,
}

#[link(name = "embree3")]
unsafe extern "C" {
    fn rtcNewDevice(config: *const c_char) -> *mut c_void;
    fn rtcReleaseDevice(device: *mut c_void);
    fn rtcSetDeviceMemoryMonitorFunction(
        device: *mut c_void,
        monitor: Option<unsafe extern "C" fn(*mut c_void, isize, bool) -> bool>,
        user: *mut c_void,
    );
    fn rtcNewScene(device: *mut c_void) -> *mut c_void;
    fn rtcReleaseScene(scene: *mut c_void);
    fn rtcCommitScene(scene: *mut c_void);
    fn rtcSetSceneBuildQuality(scene: *mut c_void, quality: c_uint);
    fn rtcSetGeometryBuildQuality(geometry: *mut c_void, quality: c_uint);
    fn rtcNewGeometry(device: *mut c_void, kind: c_uint) -> *mut c_void;
    fn rtcSetNewGeometryBuffer(
        geometry: *mut c_void,
        kind: c_uint,
        slot: c_uint,
        format: c_uint,
        stride: usize,
        count: usize,
    ) -> *mut c_void;
    fn rtcCommitGeometry(geometry: *mut c_void);
    fn rtcAttachGeometry(scene: *mut c_void, geometry: *mut c_void) -> c_uint;
    fn rtcReleaseGeometry(geometry: *mut c_void);
    fn rtcIntersect1(scene: *mut c_void, context: *mut IntersectContext, rayhit: *mut RtcRayHit);
    fn rtcOccluded1(scene: *mut c_void, context: *mut IntersectContext, ray: *mut RtcRay);
}

/// Embree's memory monitor: adds each allocation's bytes (a release's are negative) to
/// the counter `user` points to, and lets it go ahead.
///
/// # Safety
/// `user` is the `AtomicIsize` of the scene whose device calls this, alive as long as the
/// device (see `EmbreeScene`).
unsafe extern "C" fn count_bytes(user: *mut c_void, bytes: isize, _post: bool) -> bool {
    // SAFETY: the caller's contract; an atomic, as Embree may call from any thread.
    let live = unsafe { &*(user as *const AtomicIsize) };
    live.fetch_add(bytes, Ordering::Relaxed);
    true
}

/// An Embree device and a committed scene of one triangle mesh.
pub struct EmbreeScene {
    device: NonNull<c_void>,
    scene: NonNull<c_void>,
    /// The device's bytes in use, kept by its memory monitor. Boxed, so that the address
    /// the device holds stays put; dropped after the device (field order).
    live: Box<AtomicIsize>,
    /// What the scene's commit kept: its BVH and its primitives, the geometry's vertex and
    /// index buffers left out.
    bvh_bytes: usize,
}

impl EmbreeScene {
    /// Builds Embree's BVH over `triangles` (each one given its own three vertices, as
    /// accel and obvhs are given them) at `quality`. `None` when Embree refuses a call.
    pub fn new(triangles: &[Triangle], quality: Quality) -> Option<Self> {
        let config: &CStr = c"threads=1";
        // SAFETY: a NUL-terminated string; the returned handle is checked.
        let device = NonNull::new(unsafe { rtcNewDevice(config.as_ptr()) })?;
        let live = Box::new(AtomicIsize::new(0));
        // SAFETY: `live` outlives the device: `Self` drops its fields after releasing the
        // device in `drop`, and the error paths below release the device before returning.
        unsafe {
            rtcSetDeviceMemoryMonitorFunction(
                device.as_ptr(),
                Some(count_bytes),
                &*live as *const AtomicIsize as *mut c_void,
            )
        };
        // SAFETY: `device` is a live device; every handle made from it is checked before use,
        // and a failure releases what was made (the device last, through `Self`'s drop or here).
        unsafe {
            let Some(scene) = NonNull::new(rtcNewScene(device.as_ptr())) else {
                rtcReleaseDevice(device.as_ptr());
                return None;
            };
            let mut this = Self { device, scene, live, bvh_bytes: 0 };
            rtcSetSceneBuildQuality(this.scene.as_ptr(), quality.raw());
            let geometry = NonNull::new(rtcNewGeometry(device.as_ptr(), RTC_GEOMETRY_TYPE_TRIANGLE))?;
            rtcSetGeometryBuildQuality(geometry.as_ptr(), quality.raw());
            let n = triangles.len();
            let vertices = rtcSetNewGeometryBuffer(
                geometry.as_ptr(),
                RTC_BUFFER_TYPE_VERTEX,
                0,
                RTC_FORMAT_FLOAT3,
                12,
                3 * n,
            ) as *mut [f32; 3];
            let indices =
                rtcSetNewGeometryBuffer(geometry.as_ptr(), RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, n)
                    as *mut [c_uint; 3];
            if vertices.is_null() || indices.is_null() || 3 * n > u32::MAX as usize {
                rtcReleaseGeometry(geometry.as_ptr());
                return None;
            }
            // Embree allocated both buffers for exactly these counts (vertex buffers padded
            // for its 16-byte loads), so every write below is in bounds.
            let vertices = std::slice::from_raw_parts_mut(vertices, 3 * n);
            let indices = std::slice::from_raw_parts_mut(indices, n);
            for (k, t) in triangles.iter().enumerate() {
                vertices[3 * k] = t.v0.to_array();
                vertices[3 * k + 1] = t.v1.to_array();
                vertices[3 * k + 2] = t.v2.to_array();
                let first = (3 * k) as c_uint;
                indices[k] = [first, first + 1, first + 2];
            }
            rtcCommitGeometry(geometry.as_ptr());
            rtcAttachGeometry(this.scene.as_ptr(), geometry.as_ptr());
            // The scene holds its own reference now.
            rtcReleaseGeometry(geometry.as_ptr());
            let before = this.live.load(Ordering::Relaxed);
            rtcCommitScene(this.scene.as_ptr());
            this.bvh_bytes = usize::try_from(this.live.load(Ordering::Relaxed) - before).unwrap_or(0);
            Some(this)
        }
    }

    /// Bytes the scene's build kept (Embree's memory monitor, after the commit less
    /// before): its BVH and primitive blocks, the layout its traversal reads, without the
    /// vertex and index buffers it was given.
    pub fn bvh_bytes(&self) -> usize {
        self.bvh_bytes
    }

    fn context() -> IntersectContext {
        // What the header's inline `rtcInitIntersectContext` writes.
        IntersectContext {
            flags: RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT,
            filter: None,
            inst_id: [RTC_INVALID_GEOMETRY_ID],
        }
    }

    fn ray(r: &Ray) -> RtcRay {
        RtcRay {
            org: r.origin.to_array(),
            tnear: r.t_min,
            dir: r.direction().to_array(),
            time: 0.0,
            tfar: r.t_max,
            mask: u32::MAX,
            id: 0,
            flags: 0,
        }
    }

    /// The closest hit's `t` and triangle index, or `None`.
    pub fn closest_hit(&self, r: &Ray) -> Option<(f32, u32)> {
        let mut context = Self::context();
        let mut rayhit = RtcRayHit {
            ray: Self::ray(r),
            hit: RtcHit {
                ng: [0.0; 3],
                u: 0.0,
                v: 0.0,
                prim_id: RTC_INVALID_GEOMETRY_ID,
                geom_id: RTC_INVALID_GEOMETRY_ID,
                inst_id: [RTC_INVALID_GEOMETRY_ID],
            },
        };
        // SAFETY: a committed scene, an initialised context and a ray-hit record that live
        // for the call.
        unsafe { rtcIntersect1(self.scene.as_ptr(), &mut context, &mut rayhit) };
        (rayhit.hit.geom_id != RTC_INVALID_GEOMETRY_ID).then_some((rayhit.ray.tfar, rayhit.hit.prim_id))
    }

    /// True when anything is hit (Embree sets `tfar` to −∞ then).
    pub fn occluded(&self, r: &Ray) -> bool {
        let mut context = Self::context();
        let mut ray = Self::ray(r);
        // SAFETY: as in `intersect`.
        unsafe { rtcOccluded1(self.scene.as_ptr(), &mut context, &mut ray) };
        ray.tfar == f32::NEG_INFINITY
    }
}

// SAFETY: Embree documents `rtcIntersect1` and `rtcOccluded1` as safe to call from many
// threads at once on a committed scene, and `EmbreeScene` offers nothing else once built;
// the handles are released once, by `drop`, which takes `&mut self`.
unsafe impl Sync for EmbreeScene {}
// SAFETY: the handles are not tied to the thread that made them.
unsafe impl Send for EmbreeScene {}

impl Drop for EmbreeScene {
    fn drop(&mut self) {
        // SAFETY: both handles are live and owned by `self`; the scene goes first.
        unsafe {
            rtcReleaseScene(self.scene.as_ptr());
            rtcReleaseDevice(self.device.as_ptr());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use accel_core::{BuildParams, TriangleBlas};

    /// Embree agrees with accel on a terrain's closest hits (distance within a rounding)
    /// and on which rays are occluded, at both build qualities.
    #[test]
    fn embree_agrees_with_accel() {
        let tris = accel_core::generate::terrain(64, 100.0, 42).triangles();
        let mut rng = accel_core::generate::SplitMix64::new(7);
        let rays: Vec<Ray> = (0..2000)
            .map(|_| {
                // From above, at a random point of the terrain's square.
                let origin = accel_core::Vec3::new(rng.range(0.0, 100.0), 60.0, rng.range(0.0, 100.0));
                let target = accel_core::Vec3::new(rng.range(0.0, 100.0), 0.0, rng.range(0.0, 100.0));
                Ray::new(origin, target - origin)
            })
            .collect();
        let accel = TriangleBlas::from_triangles(&tris, &BuildParams::sah()).expect("valid parameters");
        for quality in [Quality::Medium, Quality::High] {
            let embree = EmbreeScene::new(&tris, quality).expect("Embree builds the terrain");
            let mut hits = 0;
            for r in &rays {
                let (ours, theirs) = (accel.closest_hit(r), embree.closest_hit(r));
                assert_eq!(ours.is_some(), theirs.is_some(), "{r:?}");
                if let (Some(a), Some((t, _))) = (ours, theirs) {
                    assert!((a.t - t).abs() <= 1e-4 * (1.0 + t.abs()), "{} vs {t}", a.t);
                    hits += 1;
                }
                assert_eq!(accel.any_hit(r).is_some(), embree.occluded(r), "{r:?}");
            }
            assert!(hits > 1000, "{hits} hits");
            // Embree's triangles alone take 36 bytes each (four to a 144-byte block), and
            // its nodes and ids more.
            let per_triangle = embree.bvh_bytes() as f64 / tris.len() as f64;
            assert!((36.0..400.0).contains(&per_triangle), "{quality:?}: {per_triangle} bytes a triangle");
        }
    }
}
