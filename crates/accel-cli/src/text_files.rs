//! The text formats of DESIGN.md: ray files, entity/box files, point files (read), hit and
//! result files (written). Bad lines are errors that name the file and the line.

use crate::failure::{Failure, Result};
use accel_core::{Aabb3, Ray, Vec3};
use std::fmt::Write as _;
use std::path::Path;

/// The numbers of each data line of `path` (comments after `#` and blank lines skipped),
/// with 1-based line numbers; every value must be a finite number.
fn numeric_lines(path: &Path) -> Result<Vec<(usize, Vec<f32>)>> {
    let bytes = std::fs::read(path).map_err(|e| Failure::in_file(path, e))?;
    let text =
        String::from_utf8(bytes).map_err(|e| Failure::in_file(path, format!("not UTF-8 text ({e})")))?;
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let values = content
            .split_whitespace()
            .map(|w| match w.parse::<f32>() {
                Ok(v) if v.is_finite() => Ok(v),
                Ok(_) => Err(Failure::in_file(path, format!("line {line_no}: '{w}' is not a finite number"))),
                Err(_) => Err(Failure::in_file(path, format!("line {line_no}: '{w}' is not a number"))),
            })
            .collect::<Result<Vec<f32>>>()?;
        out.push((line_no, values));
    }
    Ok(out)
}

/// Reads a ray file: `ox oy oz dx dy dz [tmin tmax]` a line. Directions are normalised, so
/// `t` is a distance; `tmin`/`tmax` default to 0 and infinity.
pub fn read_rays(path: &Path) -> Result<Vec<Ray>> {
    numeric_lines(path)?
        .into_iter()
        .map(|(line, v)| {
            let bad = |why: &str| Failure::in_file(path, format!("line {line}: {why}"));
            if v.len() != 6 && v.len() != 8 {
                return Err(bad(&format!(
                    "expected 6 or 8 numbers (ox oy oz dx dy dz [tmin tmax]), found {}",
                    v.len()
                )));
            }
            let direction = Vec3::new(v[3], v[4], v[5]);
            let unit = direction.try_normalize().ok_or_else(|| bad("the direction is zero"))?;
            let (t_min, t_max) = if v.len() == 8 { (v[6], v[7]) } else { (0.0, f32::INFINITY) };
            if t_min > t_max {
                return Err(bad("tmin is greater than tmax"));
            }
            Ok(Ray::with_range(Vec3::new(v[0], v[1], v[2]), unit, t_min, t_max))
        })
        .collect()
}

/// Reads a box file: `minx miny minz maxx maxy maxz` a line; ids are line order (data
/// lines only). A box with `min > max` on some axis is an error.
pub fn read_boxes(path: &Path) -> Result<Vec<Aabb3>> {
    numeric_lines(path)?
        .into_iter()
        .map(|(line, v)| {
            if v.len() != 6 {
                return Err(Failure::in_file(
                    path,
                    format!(
                        "line {line}: expected 6 numbers (minx miny minz maxx maxy maxz), found {}",
                        v.len()
                    ),
                ));
            }
            let b = Aabb3::new(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
            if b.is_empty() {
                return Err(Failure::in_file(path, format!("line {line}: min is greater than max")));
            }
            Ok(b)
        })
        .collect()
}

/// Reads a point file: `x y z` a line.
pub fn read_points(path: &Path) -> Result<Vec<Vec3>> {
    numeric_lines(path)?
        .into_iter()
        .map(|(line, v)| {
            if v.len() != 3 {
                return Err(Failure::in_file(
                    path,
                    format!("line {line}: expected 3 numbers (x y z), found {}", v.len()),
                ));
            }
            Ok(Vec3::new(v[0], v[1], v[2]))
        })
        .collect()
}

/// A curved ray: its radius bound and its polyline.
pub struct PathLine {
    pub radius: f32,
    pub points: Vec<Vec3>,
}

/// Reads a path file: `r x0 y0 z0 x1 y1 z1 …` a line, at least two points, `r >= 0`.
pub fn read_paths(path: &Path) -> Result<Vec<PathLine>> {
    numeric_lines(path)?
        .into_iter()
        .map(|(line, v)| {
            let bad = |why: String| Failure::in_file(path, format!("line {line}: {why}"));
            if v.len() < 7 || (v.len() - 1) % 3 != 0 {
                return Err(bad(format!(
                    "expected r and at least two x y z points, found {} numbers",
                    v.len()
                )));
            }
            if v[0] < 0.0 {
                return Err(bad("the radius bound is negative".into()));
            }
            Ok(PathLine {
                radius: v[0],
                points: v[1..].chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
            })
        })
        .collect()
}

/// Writes a path hit file: `i segment t distance instance triangle`, or `i miss`.
pub fn write_path_hits(path: &Path, hits: &[Option<accel_core::PathHit>]) -> Result<()> {
    let mut text = String::with_capacity(hits.len() * 40);
    for (i, h) in hits.iter().enumerate() {
        let _ = match h {
            Some(h) => {
                writeln!(text, "{i} {} {} {} {} {}", h.segment, h.t, h.distance, h.instance, h.triangle)
            }
            None => writeln!(text, "{i} miss"),
        };
    }
    std::fs::write(path, text).map_err(|e| Failure::in_file(path, e))
}

/// One ray's outcome for a hit file.
pub enum HitLine {
    Hit { t: f32, instance: u32, triangle: u32, u: f32, v: f32 },
    Miss,
}

/// Writes a hit file: `i t instance triangle u v`, or `i miss`.
pub fn write_hits(path: &Path, hits: &[HitLine]) -> Result<()> {
    let mut text = String::with_capacity(hits.len() * 40);
    for (i, h) in hits.iter().enumerate() {
        let _ = match h {
            HitLine::Hit { t, instance, triangle, u, v } => {
                writeln!(text, "{i} {t} {instance} {triangle} {u} {v}")
            }
            HitLine::Miss => writeln!(text, "{i} miss"),
        };
    }
    std::fs::write(path, text).map_err(|e| Failure::in_file(path, e))
}

/// Writes a result file: `i id id …`, ids ascending.
pub fn write_results(path: &Path, results: &[Vec<u32>]) -> Result<()> {
    let mut text = String::new();
    for (i, ids) in results.iter().enumerate() {
        let _ = write!(text, "{i}");
        for id in ids {
            let _ = write!(text, " {id}");
        }
        text.push('\n');
    }
    std::fs::write(path, text).map_err(|e| Failure::in_file(path, e))
}
