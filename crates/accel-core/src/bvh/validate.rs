//! Structural invariants of a built tree.

use super::{Bvh, MAX_DEPTH, NodeKind};
use crate::Aabb3;
use std::fmt;

/// A broken invariant found by [`Bvh::validate`].
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ValidationError {
    /// The tree has no root node.
    NoRoot,
    /// A child index does not come after its parent, or is out of range.
    BadChild {
        /// The parent node.
        node: usize,
        /// The offending child index.
        child: u32,
    },
    /// A node is reachable from the root more than once, or not at all.
    Reachability {
        /// The node.
        node: usize,
    },
    /// A leaf's slot range leaves the primitive array.
    BadLeafRange {
        /// The leaf node.
        node: usize,
    },
    /// A primitive appears in no leaf or in several, or an invalid one appears.
    PrimitiveCount {
        /// The primitive.
        primitive: u32,
        /// How many leaves hold it.
        times: u32,
    },
    /// A node's bounds do not contain a child's or a primitive's bounds.
    NotContained {
        /// The node whose bounds are too small.
        node: usize,
    },
    /// A leaf is deeper than [`MAX_DEPTH`], or deeper than the recorded depth.
    TooDeep {
        /// The leaf node.
        node: usize,
        /// Its depth.
        depth: u32,
    },
    /// The bounds passed in are not the ones the tree was built over.
    WrongInput {
        /// Boxes passed.
        given: usize,
        /// Boxes the tree was built over.
        built: usize,
    },
}

impl fmt::Display for ValidationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoRoot => write!(f, "the tree has no root"),
            Self::BadChild { node, child } => write!(f, "node {node} has bad child {child}"),
            Self::Reachability { node } => write!(f, "node {node} is not reached exactly once"),
            Self::BadLeafRange { node } => write!(f, "leaf {node} names slots out of range"),
            Self::PrimitiveCount { primitive, times } => {
                write!(f, "primitive {primitive} appears {times} times")
            }
            Self::NotContained { node } => {
                write!(f, "node {node}'s bounds do not contain its contents")
            }
            Self::TooDeep { node, depth } => write!(f, "leaf {node} sits at depth {depth}"),
            Self::WrongInput { given, built } => {
                write!(f, "validated against {given} boxes, built over {built}")
            }
        }
    }
}

impl std::error::Error for ValidationError {}

impl Bvh {
    /// Checks every invariant against the primitives' boxes (as built, or as last refitted):
    /// every valid primitive in exactly one leaf, none twice (in at least one, for a tree
    /// with [spatial splits](Self::has_spatial_splits)); children after parents and
    /// each node reached once; every node's bounds containing its children's (and a leaf's,
    /// its primitives'); every leaf within [`MAX_DEPTH`].
    pub fn validate(&self, bounds: &[Aabb3]) -> Result<(), ValidationError> {
        if bounds.len() != self.input_count() {
            return Err(ValidationError::WrongInput { given: bounds.len(), built: self.input_count() });
        }
        if self.nodes.is_empty() {
            return Err(ValidationError::NoRoot);
        }
        let mut depth = vec![u32::MAX; self.nodes.len()];
        depth[0] = 0;
        let mut seen = vec![0u32; bounds.len()];
        let spatial = self.has_spatial_splits();
        for (i, node) in self.nodes.iter().enumerate() {
            if depth[i] == u32::MAX {
                return Err(ValidationError::Reachability { node: i });
            }
            let outer = node.bounds();
            match node.kind() {
                NodeKind::Inner { left, right } => {
                    for child in [left, right] {
                        let c = child as usize;
                        if c <= i || c >= self.nodes.len() {
                            return Err(ValidationError::BadChild { node: i, child });
                        }
                        if depth[c] != u32::MAX {
                            return Err(ValidationError::Reachability { node: c });
                        }
                        depth[c] = depth[i] + 1;
                        if !outer.contains_aabb(&self.nodes[c].bounds()) {
                            return Err(ValidationError::NotContained { node: i });
                        }
                    }
                }
                NodeKind::Leaf(range) => {
                    if depth[i] > MAX_DEPTH || depth[i] > self.max_depth {
                        return Err(ValidationError::TooDeep { node: i, depth: depth[i] });
                    }
                    let Some(slots) = self.indices.get(range) else {
                        return Err(ValidationError::BadLeafRange { node: i });
                    };
                    for &p in slots {
                        let Some(b) = bounds.get(p as usize) else {
                            return Err(ValidationError::PrimitiveCount { primitive: p, times: 1 });
                        };
                        seen[p as usize] += 1;
                        // An invalid box (one that became NaN in a refit) adds nothing. A
                        // spatial split's leaf holds a part of the box, so meets it.
                        let held = if spatial { outer.overlaps(b) } else { outer.contains_aabb(b) };
                        if b.is_valid() && !held {
                            return Err(ValidationError::NotContained { node: i });
                        }
                    }
                }
            }
        }
        for (p, (&times, b)) in seen.iter().zip(bounds).enumerate() {
            // Valid boxes exactly once. An invalid one may sit in a leaf at most once: a
            // refit keeps primitives whose new box is invalid, and queries reject them.
            // With spatial splits, a primitive may be in several leaves.
            let bad = match (b.is_valid(), spatial) {
                (true, false) => times != 1,
                (true, true) => times == 0,
                (false, false) => times > 1,
                (false, true) => false,
            };
            if bad {
                return Err(ValidationError::PrimitiveCount { primitive: p as u32, times });
            }
        }
        Ok(())
    }
}
