//! Removal: a leaf's sibling takes its parent's place, and the path above is refitted
//! (and rotated) up to the root.

use super::DynamicTlas;
use super::pool::NONE;

impl DynamicTlas {
    /// Unlinks and frees `leaf` and its parent; the entity's `leaf` link is the caller's.
    pub(super) fn remove_leaf(&mut self, leaf: u32) {
        let parent = self.nodes[leaf as usize].parent;
        self.free_node(leaf);
        if parent == NONE {
            self.root = NONE;
            return;
        }
        let p = self.nodes[parent as usize];
        let sibling = if p.kids[0] == leaf { p.kids[1] } else { p.kids[0] };
        let grandparent = p.parent;
        self.nodes[sibling as usize].parent = grandparent;
        self.free_node(parent);
        if grandparent == NONE {
            self.root = sibling;
            return;
        }
        let kids = &mut self.nodes[grandparent as usize].kids;
        let k = usize::from(kids[1] == parent);
        kids[k] = sibling;
        self.refit_up(grandparent);
    }
}
