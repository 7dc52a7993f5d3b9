//! The heat colour ramp.

/// The ramp's control points, linear RGB in 0..1, evenly spaced over 0..1: dark blue,
/// blue, cyan, green, yellow, red.
const STOPS: [[f32; 3]; 6] = [
    [0.05, 0.03, 0.25],
    [0.1, 0.3, 0.85],
    [0.1, 0.8, 0.85],
    [0.3, 0.85, 0.2],
    [0.95, 0.85, 0.1],
    [0.85, 0.1, 0.05],
];

/// The heat colour ramp at `t` as 8-bit RGB: dark blue at 0 through blue, cyan, green and
/// yellow to red at 1, linear between six evenly spaced stops, so "cheap" and "costly"
/// read at a glance and a legend drawn with it matches the picture.
///
/// `t` is clamped to 0..=1 (so −∞ gives the colour of 0 and +∞ that of 1); NaN reads as
/// 0. Each channel is rounded to the nearest of 0..=255.
///
/// ```
/// use accel_picture::heat;
/// assert_eq!(heat(0.0), [13, 8, 64]);
/// assert_eq!(heat(1.0), [217, 26, 13]);
/// assert_eq!(heat(-3.0), heat(0.0));
/// assert_eq!(heat(f32::NAN), heat(0.0));
/// assert_eq!(heat(f32::INFINITY), heat(1.0));
/// ```
pub fn heat(t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (STOPS.len() - 1) as f32;
    let i = (x as usize).min(STOPS.len() - 2);
    let f = x - i as f32;
    let mix = |k: usize| ((STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f) * 255.0).round() as u8;
    [mix(0), mix(1), mix(2)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ramp_hits_its_stops() {
        let expected =
            [[13, 8, 64], [26, 77, 217], [26, 204, 217], [77, 217, 51], [242, 217, 26], [217, 26, 13]];
        for (k, want) in expected.iter().enumerate() {
            assert_eq!(heat(k as f32 / 5.0), *want, "stop {k}");
            let stop = STOPS[k].map(|c| (c * 255.0).round() as u8);
            assert_eq!(stop, *want, "stop {k} as written");
        }
    }

    #[test]
    fn the_ramp_is_continuous_and_clamped() {
        let mut last = heat(0.0);
        for k in 1..=1000 {
            let c = heat(k as f32 / 1000.0);
            let step = c.iter().zip(&last).map(|(a, b)| a.abs_diff(*b)).max().unwrap_or(0);
            // The steepest channel runs 0.75 of its range between two stops: under one
            // level per thousandth, so at most 2 after rounding.
            assert!(step <= 2, "jump at {k}: {last:?} -> {c:?}");
            last = c;
        }
        assert_eq!(heat(-0.5), heat(0.0));
        assert_eq!(heat(f32::NEG_INFINITY), heat(0.0));
        assert_eq!(heat(1.5), heat(1.0));
        assert_eq!(heat(7.0), heat(1.0));
        assert_eq!(heat(f32::INFINITY), heat(1.0));
        assert_eq!(heat(f32::NAN), heat(0.0));
    }
}
