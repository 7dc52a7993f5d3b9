//! # accel-picture
//!
//! The parts of a picture that the `accel` command line and `accel-viewer` must agree on,
//! defined once so that they cannot drift apart:
//!
//! - [`heat`]: the colour ramp of every heatmap, box colouring and legend;
//! - [`Framing`]: where the default view of a scene puts the camera (eye, target, up,
//!   vertical field of view), and [`PinholeCamera`], the primary ray through a pixel.
//!
//! `accel trace --camera`, `accel bench` and `accel render` cast their rays through
//! [`PinholeCamera::framing`]; the viewer opens on the same [`Framing`] and traces its
//! heatmap with the same camera, so a viewer heatmap and `accel render --mode heatmap`
//! show the same view in the same colours.
//!
//! ```
//! use accel_core::{Aabb3, Vec3};
//! use accel_picture::{Framing, PinholeCamera, heat};
//!
//! let bounds = Aabb3::new(Vec3::ZERO, Vec3::new(4.0, 2.0, 3.0));
//! let framing = Framing::of(&bounds);
//! assert_eq!(framing.target, bounds.centroid());
//! let camera = PinholeCamera::framing(&bounds);
//! // The middle of the picture looks at the middle of the box.
//! let ray = camera.ray_through([0.5, 0.5], 4.0 / 3.0);
//! assert!(ray.direction().dot((framing.target - framing.eye).normalize()) > 0.9999);
//! assert_eq!(heat(0.0), [13, 8, 64]);
//! ```

mod camera;
mod colour;

pub use camera::{Framing, PinholeCamera, TILE, tile_order};
pub use colour::heat;
