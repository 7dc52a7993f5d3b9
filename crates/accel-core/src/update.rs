//! Per-frame updates of moving structures: refit, rebuild, or refit until the tree has
//! decayed too far.

/// How a structure follows its primitives from one frame to the next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UpdatePolicy {
    /// Build a fresh tree every frame (the specification's renderer does this).
    Rebuild,
    /// Refit the existing tree every frame: cheapest, but its quality decays as primitives
    /// move away from where they were at build time.
    Refit,
    /// Refit, and rebuild once the SAH cost has grown past `max_sah_growth` times the cost
    /// at the last build (e.g. 1.3 = 30% worse).
    Auto {
        /// Largest accepted [`Bvh::sah_growth`](crate::Bvh::sah_growth) before a rebuild.
        max_sah_growth: f64,
    },
}

/// What an update did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpdateAction {
    /// A fresh tree was built.
    Rebuilt,
    /// The tree was refitted.
    Refitted,
}

/// The outcome of one update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateReport {
    /// What was done.
    pub action: UpdateAction,
    /// SAH cost after the update.
    pub sah_cost: f64,
    /// SAH cost after the update over the cost at the last build (1 after a rebuild).
    pub sah_growth: f64,
}
