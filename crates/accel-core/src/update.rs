//! Per-frame updates of moving structures: refit, rebuild, or refit until the tree has
//! decayed too far.

/// How a structure follows its primitives from one frame to the next.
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
    /// use accel_core::{Aabb3, BuildError, BuildParams, EntityTlas, UpdatePolicy, Vec3};
    /// assert!(UpdatePolicy::Auto { max_sah_growth: 1.3 }.check().is_ok());
    /// assert!(UpdatePolicy::Auto { max_sah_growth: -1.0 }.check().is_err());
    /// // NaN once passed, and the tree was never rebuilt however far it decayed.
    /// let boxes = [Aabb3::new(Vec3::ZERO, Vec3::ONE)];
    /// let mut tlas = EntityTlas::build(&boxes, &BuildParams::sah())?;
    /// let nan = UpdatePolicy::Auto { max_sah_growth: f64::NAN };
    /// assert_eq!(tlas.update(&boxes, nan), Err(BuildError::InvalidSahGrowth));
    /// # Ok::<(), BuildError>(())
    /// ```
    pub fn check(&self) -> Result<(), crate::BuildError> {
        match *self {
            UpdatePolicy::Auto { max_sah_growth: g } if !(g.is_finite() && g > 0.0) => {
                Err(crate::BuildError::InvalidSahGrowth)
            }
            _ => Ok(()),
        }
    }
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
