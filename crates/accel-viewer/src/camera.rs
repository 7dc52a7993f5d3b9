//! The orbit camera: a target, two angles and a distance. Its projection is the one the
//! renderer draws with and the one picking and the heatmap cast rays through, so a click
//! lands where the pixel shows. Its framing and its rays are accel-picture's, the ones
//! `accel render` and `accel trace --camera` use.

use accel_core::{Aabb3, Ray};
use accel_picture::{Framing, PinholeCamera};
use glam::{Mat4, Vec2, Vec3};

/// Pitch stays short of the poles so that "up" stays defined.
const MAX_PITCH: f32 = 1.55;

/// A camera orbiting `target` at `distance`, `yaw` around +Y and `pitch` above the
/// horizon (radians), looking at the target. Framed, it stands where the shared
/// [`Framing`] puts the camera, with its field of view.
///
/// ```
/// use accel_viewer::OrbitCamera;
/// use accel_core::{Aabb3, Vec3};
/// let mut camera = OrbitCamera::default();
/// camera.frame(&Aabb3::new(Vec3::splat(-1.0), Vec3::splat(1.0)));
/// let ray = camera.ray_through([0.5, 0.5], 1.0);
/// // The centre of the view looks at the target.
/// assert!(ray.direction().normalize().dot((camera.target - camera.eye()).normalize()) > 0.999);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at and orbited.
    pub target: Vec3,
    /// Rotation around +Y, radians.
    pub yaw: f32,
    /// Elevation above the XZ plane, radians, within ±1.55.
    pub pitch: f32,
    /// Distance from the target.
    pub distance: f32,
    /// Size of the framed scene, which sets the clip planes.
    pub scene_radius: f32,
    /// Vertical field of view, radians: the framing's.
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    /// The framing of an empty scene ([`Framing::of`]'s fallback around the origin).
    fn default() -> Self {
        Self::framing(&Framing::of(&Aabb3::EMPTY))
    }
}

impl OrbitCamera {
    /// The orbit camera standing at `framing`: the angles and distance of its eye around
    /// its target, with its field of view. (Its up is +Y, as the orbit's.)
    pub fn framing(framing: &Framing) -> Self {
        let offset = framing.eye - framing.target;
        let distance = offset.length();
        let pitch = if distance > 0.0 { (offset.y / distance).asin() } else { 0.0 };
        Self {
            target: framing.target,
            yaw: offset.x.atan2(offset.z),
            pitch: pitch.clamp(-MAX_PITCH, MAX_PITCH),
            distance,
            scene_radius: framing.radius,
            fov_y: framing.fov_y,
        }
    }

    /// Returns to the default view of `bounds` ([`Framing::of`], the view `accel render`
    /// draws): target, angles, distance and field of view. Bounds that are empty or not
    /// finite frame the origin.
    pub fn frame(&mut self, bounds: &Aabb3) {
        *self = Self::framing(&Framing::of(bounds));
    }

    /// Moves the camera to fit `bounds` in a view of `aspect` = width / height, keeping its
    /// angles (so the user's view of the scene only comes closer): the box's bounding sphere
    /// touches the narrower side of the view. The clip planes stay the scene's, so the rest
    /// of the scene stays drawn around it. Bounds that are empty or not finite leave the
    /// camera as it was; a box smaller than a thousandth of the scene is framed as that.
    pub fn fit(&mut self, bounds: &Aabb3, aspect: f32) {
        if bounds.is_empty() || !bounds.min.is_finite() || !bounds.max.is_finite() {
            return;
        }
        let radius = (0.5 * (bounds.max - bounds.min).length()).max(self.scene_radius * 1e-3).max(1e-6);
        let half_y = 0.5 * self.fov_y;
        let half_x = (half_y.tan() * aspect.max(1e-3)).atan();
        self.target = bounds.centroid();
        self.distance =
            (radius / half_y.min(half_x).sin()).clamp(self.scene_radius * 1e-4, self.scene_radius * 1e4);
    }

    /// The eye position.
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * sy, sp, cp * cy)
    }

    /// Turns the camera by a mouse drag of `delta` points.
    pub fn orbit(&mut self, delta: Vec2) {
        self.yaw -= delta.x * 0.008;
        self.pitch = (self.pitch + delta.y * 0.008).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Slides the target in the view plane by a drag of `delta` points in a view
    /// `view_height` points tall, so the scene follows the mouse.
    pub fn pan(&mut self, delta: Vec2, view_height: f32) {
        let view = self.pinhole();
        let (right, up) = (view.right(), view.up());
        let per_point = 2.0 * self.distance * (0.5 * self.fov_y).tan() / view_height.max(1.0);
        self.target += (-delta.x * right + delta.y * up) * per_point;
    }

    /// Zooms by a scroll of `amount` (positive: closer).
    pub fn zoom(&mut self, amount: f32) {
        // One step changes the distance by at most e^±4, and it stays within sight of
        // the scene: wild scroll deltas can neither pass through the target nor reach
        // infinity.
        let step = (-amount * 0.002).clamp(-4.0, 4.0).exp();
        self.distance = (self.distance * step).clamp(self.scene_radius * 1e-4, self.scene_radius * 1e4);
    }

    fn clip_planes(&self) -> (f32, f32) {
        let far = self.distance + 2.0 * self.scene_radius;
        let near = (self.distance - 2.0 * self.scene_radius).max(far * 1e-4);
        (near, far)
    }

    /// World to clip space for a view of `aspect` = width / height (depth 0..1).
    pub fn view_projection(&self, aspect: f32) -> Mat4 {
        let (near, far) = self.clip_planes();
        // WebGPU's clip space: depth 0..1, Y up.
        let projection =
            glam::camera::rh::proj::directx::perspective(self.fov_y, aspect.max(1e-3), near, far);
        projection * glam::camera::rh::view::look_at_mat4(self.eye(), self.target, Vec3::Y)
    }

    /// The pinhole camera of this view, whose rays are those of [`Self::ray_through`]; its
    /// [`PinholeCamera::ray`] gives a pixel's ray.
    pub fn pinhole(&self) -> PinholeCamera {
        PinholeCamera::look_at(self.eye(), self.target, Vec3::Y, self.fov_y)
    }

    /// The primary ray through a point of the view given as fractions `[x, y]` of its width
    /// and height (from the top left), for a view of `aspect` = width / height. Its
    /// direction is unit length, so `t` is a distance.
    pub fn ray_through(&self, fraction: [f32; 2], aspect: f32) -> Ray {
        self.pinhole().ray_through(fraction, aspect.max(1e-3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_land_where_the_projection_draws() {
        let mut camera = OrbitCamera::default();
        camera.frame(&Aabb3::new(Vec3::new(-3.0, 0.0, -1.0), Vec3::new(5.0, 2.0, 4.0)));
        camera.orbit(Vec2::new(37.0, -12.0));
        let aspect = 1.6;
        let view_projection = camera.view_projection(aspect);
        for fraction in [[0.5, 0.5], [0.1, 0.2], [0.9, 0.7], [0.0, 1.0]] {
            let ray = camera.ray_through(fraction, aspect);
            let point = ray.origin + ray.direction() * camera.distance;
            let clip = view_projection * point.extend(1.0);
            let ndc = clip.truncate() / clip.w;
            let back = [(ndc.x + 1.0) * 0.5, (1.0 - ndc.y) * 0.5];
            assert!(
                (back[0] - fraction[0]).abs() < 1e-4 && (back[1] - fraction[1]).abs() < 1e-4,
                "{fraction:?} -> {back:?}"
            );
            assert!((0.0..=1.0).contains(&ndc.z));
        }
    }

    #[test]
    fn framing_stands_where_the_shared_framing_does() {
        let bounds = Aabb3::new(Vec3::splat(-10.0), Vec3::splat(10.0));
        let mut camera = OrbitCamera::default();
        camera.orbit(Vec2::new(300.0, 80.0));
        camera.zoom(500.0);
        camera.frame(&bounds);
        let framing = Framing::of(&bounds);
        assert_eq!(
            (camera.target, camera.fov_y, camera.scene_radius),
            (framing.target, framing.fov_y, framing.radius)
        );
        assert!(
            (camera.eye() - framing.eye).length() < 1e-5 * camera.distance,
            "{} vs {}",
            camera.eye(),
            framing.eye
        );
        // The rays are the command line's (up to the rounding of the eye's angles).
        let (shared, ours) = (framing.camera(), camera.pinhole());
        for (x, y) in [(0, 0), (31, 17), (63, 47)] {
            let (a, b) = (shared.ray(x, y, 64, 48), ours.ray(x, y, 64, 48));
            assert!((a.direction() - b.direction()).length() < 1e-5, "pixel ({x}, {y})");
        }
        // The box's middle is in the middle of the view, and all of it within the depth range.
        let view_projection = camera.view_projection(1.0);
        let centre = view_projection * Vec3::ZERO.extend(1.0);
        assert!((centre.truncate() / centre.w).truncate().length() < 1e-5);
        for corner in 0..8 {
            let p = Vec3::new(
                if corner & 1 == 0 { -10.0 } else { 10.0 },
                if corner & 2 == 0 { -10.0 } else { 10.0 },
                if corner & 4 == 0 { -10.0 } else { 10.0 },
            );
            let clip = view_projection * p.extend(1.0);
            let ndc = clip.truncate() / clip.w;
            assert!((0.0..=1.0).contains(&ndc.z), "{p} -> {ndc}");
        }
    }

    #[test]
    fn fitting_a_box_keeps_the_angles_and_shows_all_of_it() {
        let mut camera = OrbitCamera::default();
        camera.frame(&Aabb3::new(Vec3::splat(-10.0), Vec3::splat(10.0)));
        camera.orbit(Vec2::new(40.0, 25.0));
        let (yaw, pitch) = (camera.yaw, camera.pitch);
        let small = Aabb3::new(Vec3::new(2.0, 3.0, -1.0), Vec3::new(3.0, 3.5, 0.0));
        for aspect in [0.5, 1.0, 2.0] {
            camera.fit(&small, aspect);
            assert_eq!((camera.yaw, camera.pitch), (yaw, pitch));
            assert_eq!(camera.target, small.centroid());
            let view_projection = camera.view_projection(aspect);
            for corner in 0..8 {
                let p = Vec3::new(
                    if corner & 1 == 0 { small.min.x } else { small.max.x },
                    if corner & 2 == 0 { small.min.y } else { small.max.y },
                    if corner & 4 == 0 { small.min.z } else { small.max.z },
                );
                let clip = view_projection * p.extend(1.0);
                let ndc = clip.truncate() / clip.w;
                assert!(
                    ndc.x.abs() <= 1.0 && ndc.y.abs() <= 1.0 && (0.0..=1.0).contains(&ndc.z),
                    "{p} -> {ndc}"
                );
            }
        }
        let before = camera;
        camera.fit(&Aabb3::EMPTY, 1.0);
        assert_eq!(camera, before);
    }

    #[test]
    fn framing_survives_empty_boxes_and_wild_zooms() {
        let mut camera = OrbitCamera::default();
        camera.frame(&Aabb3::EMPTY);
        assert_eq!(camera, OrbitCamera::default());
        assert!(camera.distance.is_finite() && camera.distance > 0.0);
        camera.zoom(-1e9);
        assert!(camera.distance.is_finite());
        camera.zoom(1e9);
        assert!(camera.distance > 0.0);
    }
}
