//! The two-level walk of a coherent packet of world rays: the TLAS walked once for the
//! packet (see the wide tree's packet walk), and each instance it reaches entered by the
//! packet's rays that hit its world box, carried into object space together and walked
//! through its BLAS as one packet again.

use super::{Scene, SceneHit};
use crate::Hit;
use crate::Ray;
#[cfg(target_arch = "x86_64")]
use crate::bvh::Avx;
use crate::bvh::{Frustum, PacketRays, leaf_packets};
use crate::packet::{LeafTest, PacketRay, WatertightPacketRay};
#[cfg(target_arch = "x86_64")]
use crate::packet_avx::{PacketRay8, WatertightPacketRay8};
use crate::query::{PACKET_RAYS, coherent, may_be_coherent};
use crate::triangle::Intersector;

impl Scene {
    /// `hits[i] = self.closest_hit(&rays[i])` (or with `ANY`, `any_hit`) for a group of
    /// up to [`PACKET_RAYS`] rays of a batch, walked as one packet where they are
    /// coherent.
    #[allow(unsafe_code)]
    pub(crate) fn packet<const ANY: bool>(&self, rays: &[Ray], hits: &mut [Option<SceneHit>]) {
        let n = rays.len().min(hits.len()).min(PACKET_RAYS);
        let (rays, hits) = (&rays[..n], &mut hits[..n]);
        hits.fill(None);
        // One BLAS to walk: its packet query looks at the rays' coherence itself.
        if let Some(target) = self.lone_target(self.ray_view(false)) {
            let mut found = [None; PACKET_RAYS];
            if target.moves_rays() {
                // The rays in the BLAS's space (an affine map keeps them coherent).
                let mut local = [rays[0]; PACKET_RAYS];
                for (l, r) in local.iter_mut().zip(rays) {
                    *l = target.local_ray(r);
                }
                target.blas().packet::<ANY>(&local[..n], &mut found[..n]);
            } else {
                target.blas().packet::<ANY>(rays, &mut found[..n]);
            }
            for (hit, found) in hits.iter_mut().zip(found) {
                *hit = found.map(|f| target.scene_hit(f));
            }
            return;
        }
        let lanes = may_be_coherent(rays).then(|| PacketRays::new(rays));
        let frustum = lanes.as_ref().filter(|l| coherent(l, &self.bounds())).and_then(Frustum::of);
        let (Some(frustum), Some(lanes)) = (frustum, lanes) else {
            for (r, h) in rays.iter().zip(hits) {
                *h = if ANY { self.any_hit(r) } else { self.closest_hit(r) };
            }
            return;
        };
        // The meshes' triangle test (a scene's meshes share one, as its builder makes
        // them): chosen once here, so that the walk inlines one leaf test; a mesh with
        // another is walked ray by ray.
        let intersector = self.meshes.first().map_or(Intersector::default(), |m| m.intersector());
        #[cfg(target_arch = "x86_64")]
        if let Some(avx) = Avx::detect() {
            // SAFETY: `avx` proves that this CPU runs AVX.
            return unsafe {
                match intersector {
                    Intersector::MollerTrumbore => {
                        self.packet_avx::<ANY, PacketRay8>(avx, &frustum, rays, &lanes, hits)
                    }
                    Intersector::Watertight => {
                        self.packet_avx::<ANY, WatertightPacketRay8>(avx, &frustum, rays, &lanes, hits)
                    }
                }
            };
        }
        match intersector {
            Intersector::MollerTrumbore => {
                self.packet_with::<ANY, PacketRay>((), &frustum, rays, &lanes, hits)
            }
            Intersector::Watertight => {
                self.packet_with::<ANY, WatertightPacketRay>((), &frustum, rays, &lanes, hits)
            }
        }
    }

    /// [`Self::packet_with`] compiled with AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn packet_avx<const ANY: bool, P: LeafTest<Proof = Avx>>(
        &self,
        avx: Avx,
        frustum: &Frustum,
        rays: &[Ray],
        lanes: &PacketRays<{ PACKET_RAYS / 4 }>,
        hits: &mut [Option<SceneHit>],
    ) {
        self.packet_with::<ANY, P>(avx, frustum, rays, lanes, hits);
    }

    /// The packet walk with leaf test `P` in the BLASes.
    #[inline(always)]
    fn packet_with<const ANY: bool, P: LeafTest>(
        &self,
        proof: P::Proof,
        frustum: &Frustum,
        rays: &[Ray],
        packet_rays: &PacketRays<{ PACKET_RAYS / 4 }>,
        hits: &mut [Option<SceneHit>],
    ) {
        let mut reach = packet_rays.reach();
        let view = self.ray_view(false);
        let (tlas, tlas_wide) = self.ray_tlas(view);
        let ids = tlas.bvh().indices();
        tlas_wide.traverse_packet(
            frustum,
            &mut reach,
            #[inline(always)]
            |node, lanes, reach| {
                for &lane in lanes {
                    let lane_rays = packet_rays.lane_hits(frustum.near_side(), node, lane, reach);
                    let (packets, count) = leaf_packets(node, lane);
                    for slot in tlas_wide.leaf_slots(packets.start, count) {
                        let target = self.ray_target(view, ids[slot]);
                        let mut bits = lane_rays
                            & packet_rays.box_hits(frustum.near_side(), target.world_bounds(), reach);
                        if bits == 0 {
                            continue;
                        }
                        // The rays that reach the target's world box, in the BLAS's space.
                        let mut local = [rays[0]; PACKET_RAYS];
                        let mut which = [0usize; PACKET_RAYS];
                        let mut t_max = [0f32; PACKET_RAYS];
                        let mut k = 0;
                        while bits != 0 {
                            let r = bits.trailing_zeros() as usize % PACKET_RAYS;
                            bits &= bits - 1;
                            local[k] = target.local_ray(&rays[r]);
                            which[k] = r;
                            t_max[k] = reach[r / 4][r % 4];
                            k += 1;
                        }
                        let mut found: [Option<Hit>; PACKET_RAYS] = [None; PACKET_RAYS];
                        target.blas().packet_hits::<ANY, P>(
                            proof,
                            &local[..k],
                            &mut t_max[..k],
                            &mut found[..k],
                        );
                        for ((&r, hit), t) in which[..k].iter().zip(found).zip(t_max) {
                            if let Some(hit) = hit {
                                hits[r] = Some(target.scene_hit(hit));
                                reach[r / 4][r % 4] = if ANY { f32::NEG_INFINITY } else { t };
                            }
                        }
                    }
                }
            },
        );
    }
}
