//! The node layout shared by every BVH level.

use crate::Aabb3;
use glam::Vec3;
use std::ops::Range;

/// One BVH node: 32 bytes, two per 64-byte cache line.
///
/// The encoding: an inner node has `left` and `right` child
/// indices; a leaf has `left = -(leaf_start + 1)` (so `left < 0` marks a leaf) and
/// `right = count`, naming `count` consecutive entries of the BVH's primitive array from
/// `leaf_start`. Children are always stored after their parent.
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct BvhNode {
    /// Lower corner of the node's bounds.
    pub min: Vec3,
    /// Child index, or `-(leaf_start + 1)` for a leaf.
    pub left: i32,
    /// Upper corner of the node's bounds.
    pub max: Vec3,
    /// Child index, or the leaf's primitive count.
    pub right: i32,
}

/// What a node is, decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum NodeKind {
    /// An inner node with its two child indices.
    Inner {
        /// Index of the first child.
        left: u32,
        /// Index of the second child.
        right: u32,
    },
    /// A leaf naming a range of the primitive array.
    Leaf(Range<usize>),
}

impl BvhNode {
    /// An inner node over two children.
    #[inline]
    pub(crate) fn inner(bounds: Aabb3, left: u32, right: u32) -> Self {
        Self { min: bounds.min, left: left as i32, max: bounds.max, right: right as i32 }
    }

    /// A leaf over `count` primitive slots from `start`.
    #[inline]
    pub(crate) fn leaf(bounds: Aabb3, start: u32, count: u32) -> Self {
        Self { min: bounds.min, left: -(start as i32) - 1, max: bounds.max, right: count as i32 }
    }

    /// Points this inner node's right (or left) child link at node `child`: how a layout
    /// written parents first links each child once it knows where the child landed.
    #[inline]
    pub(crate) fn link_child(&mut self, is_right: bool, child: usize) {
        if is_right {
            self.right = child as i32;
        } else {
            self.left = child as i32;
        }
    }

    /// The node's bounds.
    #[inline]
    pub fn bounds(&self) -> Aabb3 {
        Aabb3::new(self.min, self.max)
    }

    /// True for a leaf (`left < 0`).
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.left < 0
    }

    /// The slots of the primitive array a leaf covers (empty for an inner node).
    #[inline]
    pub fn leaf_range(&self) -> Range<usize> {
        if self.is_leaf() {
            let start = (-(self.left as i64) - 1) as usize;
            start..start + self.right as usize
        } else {
            0..0
        }
    }

    /// Decodes the node.
    #[inline]
    pub fn kind(&self) -> NodeKind {
        if self.is_leaf() {
            NodeKind::Leaf(self.leaf_range())
        } else {
            NodeKind::Inner { left: self.left as u32, right: self.right as u32 }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_is_32_bytes_and_encodes_the_spec_way() {
        assert_eq!(std::mem::size_of::<BvhNode>(), 32);
        let b = Aabb3::new(Vec3::ZERO, Vec3::ONE);
        let leaf = BvhNode::leaf(b, 7, 3);
        assert_eq!(leaf.left, -8);
        assert_eq!(leaf.right, 3);
        assert!(leaf.is_leaf());
        assert_eq!(leaf.kind(), NodeKind::Leaf(7..10));
        let first = BvhNode::leaf(b, 0, 4);
        assert_eq!(first.left, -1);
        let inner = BvhNode::inner(b, 1, 5);
        assert!(!inner.is_leaf());
        assert_eq!(inner.kind(), NodeKind::Inner { left: 1, right: 5 });
        assert_eq!(inner.leaf_range(), 0..0);
    }
}
