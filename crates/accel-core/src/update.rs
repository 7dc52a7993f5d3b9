//! Per-frame updates of moving structures: refit, rebuild, or refit until the tree has
//! decayed too far.

use crate::{BuildError, MeshId};

/// Why a refit or an update was refused; nothing changed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum UpdateError {
    /// An [`UpdatePolicy::Auto`] threshold that is not a finite positive number (NaN
    /// would never rebuild).
    #[error("max_sah_growth must be a finite positive number")]
    InvalidSahGrowth,
    /// A different number of primitives than the tree was built over (a mesh refit, or a
    /// scene's instances: an entity TLAS follows a changed count by rebuilding).
    #[error("{given} primitives given, but the tree was built over {built}")]
    CountMismatch {
        /// Primitives given.
        given: usize,
        /// Primitives the tree was built over.
        built: usize,
    },
    /// A scene was asked to refit or place a mesh it does not have.
    #[error("mesh {0} does not exist")]
    UnknownMesh(MeshId),
    /// The new primitives could not be built over (an index past the vertices).
    #[error(transparent)]
    Build(#[from] BuildError),
}

/// How a structure follows its primitives from one frame to the next.
///
/// Which policy fits which motion (`accel animate` compares them; `docs/PERFORMANCE.md`,
/// "Moving scenes and curved rays", gives the commands and the figures):
///
/// - **Small jitter** (each entity moves a fraction of its size per frame):
///   [`Refit`](Self::Refit). A refit costs a fraction of a rebuild, but the tree
///   decays as entities wander from where it was built: after some frames of steady
///   drift, queries visit many times the nodes that a fresh tree's queries visit — so
///   jitter, not drift.
/// - **Large motion** (entities cross the world, swap places): [`Auto`](Self::Auto) —
///   refits while the SAH cost stays within its bound, rebuilds when it does not —
///   or [`Rebuild`](Self::Rebuild) when nearly every frame would rebuild anyway;
///   under steady motion `Auto` rebuilds now and then and keeps queries close to a fresh
///   tree's cost; when some entities teleport every frame it rebuilds every frame.
/// - **Entities appearing and disappearing continuously**: none of these — a
///   [`DynamicTlas`](crate::DynamicTlas) inserts, removes and moves (with a fat margin)
///   one entity at a time, with stable handles; `accel animate --policy dynamic` keeps
///   its SAH cost within a small factor of a fresh build with no rebuild whatever the
///   churn, an entity that leaves its fat box costing a reinsertion and one that stays
///   inside far less — so it pays when a few entities change per frame, not when all of
///   them move (then a frame costs more than a rebuild). An
///   [`EntityTlas::update`](crate::EntityTlas::update) given a different number of boxes
///   rebuilds under every policy ([`UpdateAction::Resized`]), as it does when an entity
///   left out for an invalid box (a NaN, a singular placement) gets a valid one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UpdatePolicy {
    /// Build a fresh tree every frame (what a renderer that rebuilds per frame does).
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

impl UpdatePolicy {
    /// Checks the policy's parameters: an [`Auto`](Self::Auto) threshold must be finite
    /// and positive. Updates check this first and change nothing when it fails.
    ///
    /// ```
    /// use accel_core::{Aabb3, BuildParams, EntityTlas, UpdateError, UpdatePolicy, Vec3};
    /// assert!(UpdatePolicy::Auto { max_sah_growth: 1.3 }.check().is_ok());
    /// assert!(UpdatePolicy::Auto { max_sah_growth: -1.0 }.check().is_err());
    /// // NaN once passed, and the tree was never rebuilt however far it decayed.
    /// let boxes = [Aabb3::new(Vec3::ZERO, Vec3::ONE)];
    /// let mut tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
    /// let nan = UpdatePolicy::Auto { max_sah_growth: f64::NAN };
    /// assert_eq!(tlas.update(&boxes, nan), Err(UpdateError::InvalidSahGrowth));
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn check(&self) -> Result<(), UpdateError> {
        match *self {
            UpdatePolicy::Auto { max_sah_growth: g } if !(g.is_finite() && g > 0.0) => {
                Err(UpdateError::InvalidSahGrowth)
            }
            _ => Ok(()),
        }
    }
}

/// What an update did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum UpdateAction {
    /// A fresh tree was built.
    Rebuilt,
    /// The entities changed — their number, or one the build left out for an invalid box
    /// has a valid one now — so a fresh tree was built over them, whatever the policy (a
    /// refit follows only the entities a tree has).
    Resized,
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
