//! Colours of the boxes and the picked ray as the shaders read them, and the colour ramps.
//! The BLAS boxes, the heatmap and their legends use [`accel_picture::heat`], the ramp
//! `accel render` draws with, so the viewer's heatmap reads like the command line's; the
//! TLAS boxes have a ramp of their own ([`Ramp::Violet`]), so that in "both" mode a box
//! says which hierarchy it is of. Legends draw from the same [`Ramp`] as the boxes.

/// Grey for boxes the chosen colouring says nothing about (inner nodes by leaf size).
pub const NEUTRAL: [u8; 3] = [120, 120, 128];

/// Packs an opaque colour as the shaders read it (`unpack4x8unorm`: red in the low byte).
///
/// ```
/// assert_eq!(accel_viewer::colour::pack([1, 2, 3]), 0xff03_0201);
/// ```
pub fn pack(rgb: [u8; 3]) -> u32 {
    u32::from_le_bytes([rgb[0], rgb[1], rgb[2], 255])
}

/// A colour ramp from `t = 0` to `t = 1`: six stops evenly spaced, mixed linearly (the
/// shader mixes the same stops, [`Ramp::stops`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Ramp {
    /// [`accel_picture::heat`]: dark blue, blue, cyan, green, yellow, red.
    Heat,
    /// Dark violet to pale lilac: no colour of it is one of the heat ramp's.
    Violet,
}

/// The TLAS boxes' ramp.
pub const TLAS_RAMP: Ramp = Ramp::Violet;
/// The BLAS boxes' ramp.
pub const BLAS_RAMP: Ramp = Ramp::Heat;

const VIOLET: [[f32; 3]; 6] = [
    [0.22, 0.06, 0.30],
    [0.40, 0.10, 0.52],
    [0.56, 0.20, 0.72],
    [0.72, 0.34, 0.86],
    [0.86, 0.54, 0.94],
    [0.96, 0.76, 0.99],
];

impl Ramp {
    /// The colour at `t` (clamped to `0..=1`; NaN is 0).
    ///
    /// ```
    /// use accel_viewer::colour::Ramp;
    /// assert_eq!(Ramp::Heat.at(1.0), accel_picture::heat(1.0));
    /// assert_ne!(Ramp::Violet.at(0.0), Ramp::Heat.at(0.0));
    /// ```
    pub fn at(self, t: f32) -> [u8; 3] {
        match self {
            Ramp::Heat => accel_picture::heat(t),
            Ramp::Violet => {
                let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
                let x = t * (VIOLET.len() - 1) as f32;
                let i = (x as usize).min(VIOLET.len() - 2);
                let f = x - i as f32;
                let mix =
                    |k: usize| ((VIOLET[i][k] * (1.0 - f) + VIOLET[i + 1][k] * f) * 255.0).round() as u8;
                [mix(0), mix(1), mix(2)]
            }
        }
    }

    /// The six stops, as the shader mixes them.
    pub fn stops(self) -> [[u8; 3]; 6] {
        std::array::from_fn(|k| self.at(k as f32 / 5.0))
    }
}
