//! The colour scale shared by the box colouring, the heatmap and their legends, so a
//! legend always matches what is drawn.

/// Control points of the scale, evenly spaced over 0..1: deep blue, teal, green, yellow,
/// orange, red — ordered so that neighbouring depths stay apart and the ends read as
/// "cheap" and "costly".
const STOPS: [[f32; 3]; 6] = [
    [0.18, 0.20, 0.75],
    [0.10, 0.62, 0.78],
    [0.22, 0.78, 0.35],
    [0.95, 0.88, 0.20],
    [0.98, 0.55, 0.12],
    [0.86, 0.13, 0.16],
];

/// The scale's colour at `t` in 0..1 (clamped; NaN reads as 0), as 8-bit sRGB.
///
/// ```
/// use accel_viewer::colour::scale;
/// assert_ne!(scale(0.0), scale(1.0));
/// assert_eq!(scale(-3.0), scale(0.0));
/// assert_eq!(scale(f32::NAN), scale(0.0));
/// ```
pub fn scale(t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (STOPS.len() - 1) as f32;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let channel = |k: usize| ((a[k] + (b[k] - a[k]) * f) * 255.0).round() as u8;
    [channel(0), channel(1), channel(2)]
}

/// Grey for boxes the chosen colouring says nothing about (inner nodes by leaf size).
pub const NEUTRAL: [u8; 3] = [120, 120, 128];

/// Packs an opaque colour as the shaders read it (`unpack4x8unorm`: red in the low byte).
pub fn pack(rgb: [u8; 3]) -> u32 {
    u32::from_le_bytes([rgb[0], rgb[1], rgb[2], 255])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_hits_its_stops_and_is_continuous() {
        assert_eq!(scale(0.0), [46, 51, 191]);
        assert_eq!(scale(1.0), [219, 33, 41]);
        let mut last = scale(0.0);
        for k in 1..=1000 {
            let c = scale(k as f32 / 1000.0);
            let step = c.iter().zip(&last).map(|(a, b)| (*a as i32 - *b as i32).abs()).max().unwrap_or(0);
            assert!(step <= 3, "jump at {k}: {last:?} -> {c:?}");
            last = c;
        }
        assert_eq!(pack([1, 2, 3]), 0xff03_0201);
    }
}
