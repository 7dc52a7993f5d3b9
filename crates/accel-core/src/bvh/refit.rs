//! Refit: new bounds for the same tree, in one bottom-up sweep; and the measure of how far
//! a refitted tree has decayed from a fresh build.

use super::{Bvh, NodeKind, half_area_f64 as area};
use crate::Aabb3;
use crate::UpdateError;
use crate::parallel;

impl Bvh {
    /// Recomputes every node's bounds from `bounds` (primitive `i` now has box
    /// `bounds[i]`), keeping the topology: one reverse sweep over the node array (children
    /// follow their parents), no allocation.
    ///
    /// Primitives left out at build time stay out. A primitive whose new box is not
    /// [valid](Aabb3::is_valid) stays in its leaf but adds nothing to the bounds, so it
    /// cannot poison its ancestors; callers' exact tests must reject it (the TLAS and BLAS
    /// do). Use [`Bvh::sah_growth`] to see how much the tree has decayed.
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildParams, Bvh, Vec3};
    /// let mut boxes: Vec<Aabb3> = (0..64).map(|i| Aabb3::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 1.0))).collect();
    /// let mut bvh = Bvh::build(&boxes, &BuildParams::sah())?;
    /// for b in &mut boxes {
    ///     *b = Aabb3::new(b.min * 2.0, b.max * 2.0);
    /// }
    /// bvh.refit(&boxes)?;
    /// bvh.validate(&boxes)?;
    /// assert_eq!(bvh.bounds().max, Vec3::splat(128.0));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn refit(&mut self, bounds: &[Aabb3]) -> Result<(), UpdateError> {
        if bounds.len() != self.input_count() {
            return Err(UpdateError::CountMismatch { given: bounds.len(), built: self.input_count() });
        }
        // Taken out (not copied) so the sweep can read it while it writes the nodes.
        let indices = std::mem::take(&mut self.indices);
        self.refit_slots(|slot| bounds[indices[slot] as usize]);
        self.indices = indices;
        Ok(())
    }

    /// The sweep behind every refit: `slot_bounds(slot)` is the new box of the primitive
    /// in that slot of the index array.
    pub(crate) fn refit_slots(&mut self, slot_bounds: impl Fn(usize) -> Aabb3) {
        for i in (0..self.nodes.len()).rev() {
            let b = match self.nodes[i].kind() {
                NodeKind::Leaf(range) => range.fold(Aabb3::EMPTY, |acc, slot| {
                    let b = slot_bounds(slot);
                    if b.is_valid() { acc.union(b) } else { acc }
                }),
                NodeKind::Inner { left, right } => {
                    self.nodes[left as usize].bounds().union(self.nodes[right as usize].bounds())
                }
            };
            self.nodes[i].min = b.min;
            self.nodes[i].max = b.max;
        }
    }

    /// The SAH cost the tree had when it was built (see [`BvhStats::sah_cost`](super::BvhStats)).
    #[inline]
    pub fn build_sah_cost(&self) -> f64 {
        self.build_sah_cost
    }

    /// The SAH cost of the tree as it is now: one pass over the nodes, no allocation.
    pub fn sah_cost(&self) -> f64 {
        self.sah_cost_from(parallel::sum_by_chunks_in_order(self.nodes.len(), |i| self.sah_term(i)))
    }

    /// [`Self::sah_cost`], the nodes summed on rayon's threads (with the `parallel`
    /// feature): the same bits, for the builder's one-off measure of a large tree.
    pub(super) fn sah_cost_on_threads(&self) -> f64 {
        self.sah_cost_from(parallel::sum_by_chunks(self.nodes.len(), |i| self.sah_term(i)))
    }

    /// Node `i`'s share of the SAH sum: its area, times its primitive count for a leaf.
    fn sah_term(&self, i: usize) -> f64 {
        self.nodes.get(i).map_or(0.0, |n| {
            let a = area(&n.bounds());
            if n.is_leaf() { a * n.right as f64 } else { a }
        })
    }

    /// The SAH sum over the root's area; 0 for an empty tree or a root without area.
    fn sah_cost_from(&self, sum: f64) -> f64 {
        let root_area = area(&self.bounds());
        if root_area > 0.0 && root_area.is_finite() { sum / root_area } else { 0.0 }
    }

    /// How much the tree has decayed since its build: current SAH cost over the cost at
    /// build time (1 for a fresh tree; refits of moving primitives make it grow). A tree
    /// whose build cost was 0 (empty, or a root of zero area) reports 1.
    pub fn sah_growth(&self) -> f64 {
        if self.build_sah_cost > 0.0 { self.sah_cost() / self.build_sah_cost } else { 1.0 }
    }
}
