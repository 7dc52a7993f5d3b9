//! The default framing of a scene and the pinhole camera that casts its primary rays.

use accel_core::{Aabb3, Ray, Vec3};

/// Where the default view of a scene puts the camera: it looks at the middle of the
/// scene's bounds from above and to the side, +y up, with a 50° vertical field of view,
/// close enough that the scene fills the picture.
///
/// `accel trace --camera`, `accel bench` (primary rays) and `accel render` cast their
/// rays from it, so published figures depend on these numbers; the viewer opens on it
/// and returns to it with "frame".
///
/// ```
/// use accel_core::{Aabb3, Vec3};
/// use accel_picture::Framing;
/// let f = Framing::of(&Aabb3::new(Vec3::splat(-1.0), Vec3::splat(1.0)));
/// assert_eq!(f.target, Vec3::ZERO);
/// assert_eq!(f.up, Vec3::Y);
/// assert!(f.eye.x > 0.0 && f.eye.y > 0.0 && f.eye.z > 0.0);
/// // An empty box (or one with NaN or infinite corners) frames the cube of radius 1
/// // around the origin instead.
/// let fallback = Framing::of(&Aabb3::EMPTY);
/// assert_eq!(fallback.target, Vec3::ZERO);
/// assert_eq!(fallback.radius, 1.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Framing {
    /// The camera's position.
    pub eye: Vec3,
    /// The point looked at: the centre of the bounds.
    pub target: Vec3,
    /// The world's up direction, which keeps the horizon level: always +y.
    pub up: Vec3,
    /// Vertical field of view, radians ([`Framing::FOV_Y_DEGREES`]).
    pub fov_y: f32,
    /// Radius of the framed bounds' bounding sphere (half the box diagonal, at least
    /// 1e-6; 1 for the fallback), which sets a renderer's clip planes.
    pub radius: f32,
}

impl Framing {
    /// The vertical field of view, degrees.
    pub const FOV_Y_DEGREES: f32 = 50.0;

    /// The direction from the target to the eye, before normalising: above the scene,
    /// to the side and in front.
    const BACK: Vec3 = Vec3::new(0.5, 0.7, 0.8);

    /// How far back the eye sits, as a fraction of the distance at which the bounding
    /// sphere would just fit the vertical field of view: closer, since the sphere's
    /// silhouette is larger than most scenes' own.
    const CLOSENESS: f32 = 0.62;

    /// The default framing of `bounds`. A box that is empty or has a NaN or infinite
    /// coordinate ([`Aabb3::is_valid`] false) frames the origin with radius 1.
    pub fn of(bounds: &Aabb3) -> Self {
        let (target, radius) = if bounds.is_valid() {
            (bounds.centroid(), (bounds.extent().length() * 0.5).max(1e-6))
        } else {
            (Vec3::ZERO, 1.0)
        };
        let fov_y = Self::FOV_Y_DEGREES.to_radians();
        let tan_half_fov = (0.5 * fov_y).tan();
        let back = Self::BACK.normalize();
        // sin(atan(tan(θ/2))) is sin(θ/2) up to rounding; it is written as it was first
        // computed, so that the rays, and the figures measured with them, stay the same
        // to the bit.
        let eye = target + back * (radius / tan_half_fov.atan().sin()) * Self::CLOSENESS;
        Self { eye, target, up: Vec3::Y, fov_y, radius }
    }

    /// The pinhole camera at this framing.
    pub fn camera(&self) -> PinholeCamera {
        PinholeCamera::look_at(self.eye, self.target, self.up, self.fov_y)
    }
}

/// A pinhole camera: an eye, an orthonormal view basis and a vertical field of view.
/// Its primary rays start at the eye and have unit-length directions, so a hit's `t` is
/// a distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    eye: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    tan_half_fov: f32,
}

impl PinholeCamera {
    /// A camera at `eye` looking at `target`, with `up` pointing up in the picture as far
    /// as it can (it need not be perpendicular to the view direction), and a vertical
    /// field of view of `fov_y` radians.
    ///
    /// If `eye` and `target` coincide the camera looks down −z; if the view direction is
    /// parallel to `up`, +x is the picture's right.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3, fov_y: f32) -> Self {
        let forward = (target - eye).normalize_or(Vec3::NEG_Z);
        let right = forward.cross(up).normalize_or(Vec3::X);
        let up = right.cross(forward);
        Self { eye, forward, right, up, tan_half_fov: (0.5 * fov_y).tan() }
    }

    /// The camera of the default [`Framing`] of `bounds`.
    pub fn framing(bounds: &Aabb3) -> Self {
        Framing::of(bounds).camera()
    }

    /// The eye: where every primary ray starts.
    pub fn eye(&self) -> Vec3 {
        self.eye
    }

    /// The unit view direction, through the middle of the picture.
    pub fn forward(&self) -> Vec3 {
        self.forward
    }

    /// The unit direction to the right in the picture.
    pub fn right(&self) -> Vec3 {
        self.right
    }

    /// The unit direction up in the picture.
    pub fn up(&self) -> Vec3 {
        self.up
    }

    /// The primary ray through a point of the picture given as fractions `[x, y]` of its
    /// width and height from the top left (`[0.5, 0.5]` is the middle), for a picture of
    /// `aspect` = width / height.
    pub fn ray_through(&self, fraction: [f32; 2], aspect: f32) -> Ray {
        let sx = (fraction[0] * 2.0 - 1.0) * self.tan_half_fov * aspect;
        let sy = (1.0 - fraction[1] * 2.0) * self.tan_half_fov;
        Ray::new(self.eye, (self.forward + self.right * sx + self.up * sy).normalize())
    }

    /// The primary ray through the centre of pixel (`x`, `y`) of a `w` × `h` picture, row 0
    /// at the top.
    pub fn ray(&self, x: u32, y: u32, w: u32, h: u32) -> Ray {
        let aspect = w as f32 / h.max(1) as f32;
        self.ray_through([(x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32], aspect)
    }

    /// Every primary ray of a `w` × `h` picture, row by row from the top.
    pub fn rays(&self, w: u32, h: u32) -> Vec<Ray> {
        (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| self.ray(x, y, w, h)).collect()
    }

    /// Every primary ray of a `w` × `h` picture in [`tile_order`]: the order in which a
    /// batch (`Scene::closest_hit_batch`) walks them as coherent packets. Ray `i` is
    /// pixel `tile_order(w, h).nth(i)`.
    ///
    /// ```
    /// use accel_core::{Aabb3, Vec3};
    /// use accel_picture::{PinholeCamera, tile_order};
    /// let camera = PinholeCamera::framing(&Aabb3::new(Vec3::ZERO, Vec3::ONE));
    /// let rays = camera.rays_in_tiles(10, 6);
    /// for (ray, (x, y)) in rays.iter().zip(tile_order(10, 6)) {
    ///     assert_eq!(*ray, camera.ray(x, y, 10, 6));
    /// }
    /// ```
    pub fn rays_in_tiles(&self, w: u32, h: u32) -> Vec<Ray> {
        tile_order(w, h).map(|(x, y)| self.ray(x, y, w, h)).collect()
    }
}

/// Side of a tile of [`tile_order`], in pixels: 4 × 4 pixels make one packet of the ray
/// batches.
pub const TILE: u32 = 4;

/// The pixels `(x, y)` of a `w` × `h` picture tile by tile: the whole tiles of [`TILE`] ×
/// [`TILE`] pixels left to right, then top to bottom, each row by row; then the pixels the
/// whole tiles leave at the right edge (a strip narrower than a tile, tile row by tile row)
/// and at the bottom (left to right, a tile's width at a time). Every pixel once. The
/// whole tiles come first so that each fills one group of `TILE * TILE` rays of a batch
/// (`Scene::closest_hit_batch` walks groups of 16 as packets): with the cut-short edge
/// tiles between the rows of a picture whose width is not a multiple of the tile's, every
/// other row of tiles would fall half into one group and half into the next, too spread
/// for a packet.
///
/// ```
/// let order: Vec<(u32, u32)> = accel_picture::tile_order(6, 8).collect();
/// assert_eq!(order.len(), 48);
/// // The first whole tile, row by row; the second, below it.
/// assert_eq!(&order[..5], &[(0, 0), (1, 0), (2, 0), (3, 0), (0, 1)]);
/// assert_eq!(order[16], (0, 4));
/// // Then the right edge's two columns the tiles left, tile row by tile row.
/// assert_eq!(&order[32..35], &[(4, 0), (5, 0), (4, 1)]);
/// ```
pub fn tile_order(w: u32, h: u32) -> impl Iterator<Item = (u32, u32)> {
    let (across, down) = (w / TILE, h / TILE);
    let (right, bottom) = (across * TILE..w, down * TILE..h);
    let whole = (0..down).flat_map(move |ty| {
        (0..across)
            .flat_map(move |tx| (0..TILE * TILE).map(move |k| (tx * TILE + k % TILE, ty * TILE + k / TILE)))
    });
    let right_edge = (0..down).flat_map(move |ty| {
        let xs = right.clone();
        (ty * TILE..ty * TILE + TILE).flat_map(move |y| xs.clone().map(move |x| (x, y)))
    });
    let bottom_edge = (0..w.div_ceil(TILE)).flat_map(move |tx| {
        let ys = bottom.clone();
        ys.flat_map(move |y| (tx * TILE..(tx * TILE + TILE).min(w)).map(move |x| (x, y)))
    });
    whole.chain(right_edge).chain(bottom_edge)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pixel exactly once, for pictures whose sides are and are not multiples of a
    /// tile.
    #[test]
    fn the_tile_order_covers_every_pixel_once() {
        for (w, h) in [(1, 1), (4, 4), (5, 3), (17, 9), (3, 21), (422, 237), (8, 2), (2, 8)] {
            let mut seen = vec![0u32; (w * h) as usize];
            for (x, y) in tile_order(w, h) {
                seen[(y * w + x) as usize] += 1;
            }
            assert!(seen.iter().all(|&n| n == 1), "{w}x{h}: {seen:?}");
        }
    }

    /// Each group of 16 pixels the whole tiles fill is one whole tile, whatever the
    /// picture's sides: what makes a batch's groups packets.
    #[test]
    fn whole_tiles_fill_whole_groups() {
        for (w, h) in [(4, 4), (17, 9), (422, 237), (640, 360), (13, 30)] {
            let order: Vec<(u32, u32)> = tile_order(w, h).collect();
            let whole = ((w / TILE) * (h / TILE) * TILE * TILE) as usize;
            for group in order[..whole].chunks(16) {
                let (x0, y0) = (group[0].0 / TILE, group[0].1 / TILE);
                assert!(group.iter().all(|&(x, y)| (x / TILE, y / TILE) == (x0, y0)), "{w}x{h}: {group:?}");
            }
            assert!(order[whole..].iter().all(|&(x, y)| x >= w / TILE * TILE || y >= h / TILE * TILE));
        }
    }

    #[test]
    fn the_framing_keeps_its_numbers() {
        // The placement `accel` has always used; figures measured with it stay comparable.
        let f = Framing::of(&Aabb3::new(Vec3::new(-3.0, 0.0, -1.0), Vec3::new(5.0, 2.0, 4.0)));
        assert_eq!(f.target, Vec3::new(1.0, 1.0, 1.5));
        assert_eq!(f.fov_y, 50f32.to_radians());
        assert_eq!((0.5 * f.fov_y).tan(), 25f32.to_radians().tan());
        let radius = Vec3::new(8.0, 2.0, 5.0).length() * 0.5;
        assert_eq!(f.radius, radius);
        let distance = radius / 25f32.to_radians().sin() * 0.62;
        let offset = f.eye - f.target;
        assert!((offset.length() - distance).abs() < 1e-5 * distance, "{offset} vs {distance}");
        assert!(offset.normalize().dot(Vec3::new(0.5, 0.7, 0.8).normalize()) > 0.99999);
    }

    #[test]
    fn bad_bounds_fall_back_to_the_unit_sphere() {
        let nan = Aabb3::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::ONE);
        let inf = Aabb3::new(Vec3::ZERO, Vec3::new(f32::INFINITY, 1.0, 1.0));
        for bounds in [Aabb3::EMPTY, nan, inf] {
            let f = Framing::of(&bounds);
            assert_eq!((f.target, f.radius), (Vec3::ZERO, 1.0), "{bounds:?}");
            assert!(f.eye.is_finite());
            assert!(f.camera().rays(3, 2).iter().all(|r| r.direction().is_finite()));
        }
        // A point scene still gets a camera that looks at it.
        let point = Framing::of(&Aabb3::new(Vec3::ONE, Vec3::ONE));
        assert!(point.radius > 0.0 && point.eye != point.target);
    }

    #[test]
    fn pixel_rays_are_unit_rays_through_pixel_centres() {
        let camera =
            PinholeCamera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 90f32.to_radians());
        let rays = camera.rays(4, 2);
        assert_eq!(rays.len(), 8);
        for r in &rays {
            assert_eq!(r.origin, camera.eye());
            assert!((r.direction().length() - 1.0).abs() < 1e-6);
        }
        // Row 0 is the top, column 0 the left: pixel (0, 0) looks up and to the left.
        assert!(rays[0].direction().x < 0.0 && rays[0].direction().y > 0.0);
        assert!(rays[7].direction().x > 0.0 && rays[7].direction().y < 0.0);
        // A 90° field of view: the top edge of the picture is 45° above the view direction,
        // and a 4 × 2 picture is twice as wide.
        let edge = camera.ray_through([1.0, 0.0], 2.0).direction();
        assert!((edge - Vec3::new(2.0, 1.0, -1.0).normalize()).length() < 1e-6, "{edge}");
        assert_eq!(camera.ray(1, 1, 4, 2), camera.ray_through([1.5 / 4.0, 0.75], 2.0));
    }

    #[test]
    fn a_degenerate_view_still_gives_finite_rays() {
        let up = PinholeCamera::look_at(Vec3::ZERO, Vec3::Y, Vec3::Y, 1.0);
        let same = PinholeCamera::look_at(Vec3::ONE, Vec3::ONE, Vec3::Y, 1.0);
        for camera in [up, same] {
            assert!(camera.rays(3, 3).iter().all(|r| r.direction().is_finite()));
        }
    }
}
