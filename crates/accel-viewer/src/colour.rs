//! Colours of the boxes and the picked ray as the shaders read them. The colour ramp of
//! the box colourings, the heatmap and their legends is [`accel_picture::heat`], the one
//! `accel render` draws with, so a legend always matches what is drawn and the viewer's
//! heatmap reads like the command line's.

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
