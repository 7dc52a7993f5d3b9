//! The text formats of DESIGN.md: ray files, entity/box files, point files (read), hit and
//! result files (written). Bad lines are errors that name the file and the line. Files are
//! read as the scene loader reads them (regular files only, size charged to the memory
//! limit first); a UTF-8 byte-order mark is skipped, and CR-only line ends are line ends.
//! Written files go through [`OutputFile`]: whole, or not at all.

use crate::budget::Budget;
use crate::failure::{Failure, Result};
use crate::output::OutputFile;
use accel_core::{Aabb3, Ray, Triangle, Vec3};
use std::fmt::Write as _;
use std::path::Path;

/// Bytes the parsed lines of a text file take, per byte of text, at most: a line of `n`
/// numbers of at least two bytes each becomes `4n` bytes of values plus a vector and a
/// line number, and then what it is parsed into (a ray: 44 bytes for 12 of text).
const PARSED_BYTES_PER_TEXT_BYTE: u64 = 12;

/// How far from the origin a ray may start: four times the triangles' coordinate range,
/// where the triangle tests still compute exactly.
const MAX_ORIGIN: f32 = 4.0 * Triangle::MAX_COORDINATE;

/// The numbers of each data line of `path` (comments after `#` and blank lines skipped),
/// with 1-based line numbers; every value must be a finite number.
fn numeric_lines(path: &Path, budget: &mut Budget) -> Result<Vec<(usize, Vec<f32>)>> {
    let bytes = accel_import::read_input(path, &budget.import_limits())?;
    budget.spend(&format!("{} parsed", path.display()), bytes.len(), PARSED_BYTES_PER_TEXT_BYTE)?;
    parse_numeric(path, &bytes)
}

/// [`numeric_lines`] on bytes already read; `path` names the file in errors.
fn parse_numeric(path: &Path, bytes: &[u8]) -> Result<Vec<(usize, Vec<f32>)>> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let text =
        std::str::from_utf8(bytes).map_err(|e| Failure::in_file(path, format!("not UTF-8 text ({e})")))?;
    // CR alone ends lines only in a file without LF (CR before LF is stripped by `lines`).
    let lines: Box<dyn Iterator<Item = &str>> =
        if text.contains('\n') { Box::new(text.lines()) } else { Box::new(text.split('\r')) };
    let mut out = Vec::new();
    for (i, raw) in lines.enumerate() {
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
pub fn read_rays(path: &Path, budget: &mut Budget) -> Result<Vec<Ray>> {
    rays_from(path, numeric_lines(path, budget)?)
}

fn rays_from(path: &Path, lines: Vec<(usize, Vec<f32>)>) -> Result<Vec<Ray>> {
    lines
        .into_iter()
        .map(|(line, v)| {
            let bad = |why: &str| Failure::in_file(path, format!("line {line}: {why}"));
            if v.len() != 6 && v.len() != 8 {
                return Err(bad(&format!(
                    "expected 6 or 8 numbers (ox oy oz dx dy dz [tmin tmax]), found {}",
                    v.len()
                )));
            }
            let origin = Vec3::new(v[0], v[1], v[2]);
            if origin.abs().max_element() > MAX_ORIGIN {
                return Err(bad(&format!("the origin lies beyond ±{MAX_ORIGIN:e}, the supported range")));
            }
            let direction = Vec3::new(v[3], v[4], v[5]);
            // Scaled to its largest component first, so that a long direction such as
            // 0 0 -1e30 (whose squared length overflows) normalises too.
            let largest = direction.abs().max_element();
            let unit = (largest > 0.0)
                .then(|| (direction / largest).try_normalize())
                .flatten()
                .ok_or_else(|| bad("the direction is zero"))?;
            let (t_min, t_max) = if v.len() == 8 { (v[6], v[7]) } else { (0.0, f32::INFINITY) };
            if t_min < 0.0 {
                return Err(bad(
                    "tmin is negative: rays run from t = tmin ≥ 0 (move the origin back instead)",
                ));
            }
            if t_min > t_max {
                return Err(bad("tmin is greater than tmax"));
            }
            Ok(Ray::with_range(origin, unit, t_min, t_max))
        })
        .collect()
}

/// Reads a box file: `minx miny minz maxx maxy maxz` a line; ids are line order (data
/// lines only). A box with `min > max` on some axis is an error.
pub fn read_boxes(path: &Path, budget: &mut Budget) -> Result<Vec<Aabb3>> {
    boxes_from(path, numeric_lines(path, budget)?)
}

fn boxes_from(path: &Path, lines: Vec<(usize, Vec<f32>)>) -> Result<Vec<Aabb3>> {
    lines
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
pub fn read_points(path: &Path, budget: &mut Budget) -> Result<Vec<Vec3>> {
    points_from(path, numeric_lines(path, budget)?)
}

fn points_from(path: &Path, lines: Vec<(usize, Vec<f32>)>) -> Result<Vec<Vec3>> {
    lines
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
pub fn read_paths(path: &Path, budget: &mut Budget) -> Result<Vec<PathLine>> {
    paths_from(path, numeric_lines(path, budget)?)
}

fn paths_from(path: &Path, lines: Vec<(usize, Vec<f32>)>) -> Result<Vec<PathLine>> {
    lines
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
pub fn write_path_hits(output: OutputFile, hits: &[Option<accel_core::PathHit>]) -> Result<()> {
    let mut text = String::with_capacity(hits.len() * 40);
    for (i, h) in hits.iter().enumerate() {
        let _ = match h {
            Some(h) => {
                writeln!(text, "{i} {} {} {} {} {}", h.segment, h.t, h.distance, h.instance, h.triangle)
            }
            None => writeln!(text, "{i} miss"),
        };
    }
    output.write_all(text.as_bytes())
}

/// One ray's outcome for a hit file.
pub enum HitLine {
    Hit { t: f32, instance: u32, triangle: u32, u: f32, v: f32 },
    Miss,
}

/// Writes a hit file: `i t instance triangle u v`, or `i miss`.
pub fn write_hits(output: OutputFile, hits: &[HitLine]) -> Result<()> {
    let mut text = String::with_capacity(hits.len() * 40);
    for (i, h) in hits.iter().enumerate() {
        let _ = match h {
            HitLine::Hit { t, instance, triangle, u, v } => {
                writeln!(text, "{i} {t} {instance} {triangle} {u} {v}")
            }
            HitLine::Miss => writeln!(text, "{i} miss"),
        };
    }
    output.write_all(text.as_bytes())
}

/// Writes a result file: `i id id …`, ids ascending.
pub fn write_results(output: OutputFile, results: &[Vec<u32>]) -> Result<()> {
    let mut text = String::new();
    for (i, ids) in results.iter().enumerate() {
        let _ = write!(text, "{i}");
        for id in ids {
            let _ = write!(text, " {id}");
        }
        text.push('\n');
    }
    output.write_all(text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use accel_core::generate::SplitMix64;

    /// A bounded mutation fuzzer over the four text formats: every input parses or gives
    /// one error line that names the file and a line number; nothing panics.
    #[test]
    fn fuzzed_text_files_parse_or_fail_with_a_line_number() {
        let seeds: [&[u8]; 4] = [
            b"# rays\n0 0 0 1 0 0\n1 2 3 0 -1 0 0.5 10\n",
            b"0 0 0 1 1 1\n-1 -1 -1 2 2 2 # a box\n",
            b"0.5 0.5 0.5\n1e3 -2e-3 7\n",
            b"0.1 0 0 0 1 1 1 2 0 2\n0 0 0 0 0 0 1\n",
        ];
        let path = Path::new("fuzz.txt");
        let mut rng = SplitMix64::new(99);
        let (mut ok, mut errors) = (0usize, 0usize);
        let start = std::time::Instant::now();
        let mut runs = 0usize;
        while start.elapsed().as_secs_f64() < 2.0 {
            let kind = runs % 4;
            let mut data = seeds[kind].to_vec();
            for _ in 0..1 + rng.next_u64() % 6 {
                let at = (rng.next_u64() as usize) % (data.len() + 1);
                match rng.next_u64() % 5 {
                    0 => data.insert(at, b" 0123456789.-+eE#\nnaif\xff"[(rng.next_u64() % 20) as usize]),
                    1 if at < data.len() => {
                        data.remove(at);
                    }
                    2 => data.truncate(at),
                    3 => data.splice(at..at, b"nan ".iter().copied()).for_each(drop),
                    _ => data.splice(at..at, b"1e39 ".iter().copied()).for_each(drop),
                }
            }
            runs += 1;
            let parsed = parse_numeric(path, &data).and_then(|lines| match kind {
                0 => rays_from(path, lines).map(|v| v.len()),
                1 => boxes_from(path, lines).map(|v| v.len()),
                2 => points_from(path, lines).map(|v| v.len()),
                _ => paths_from(path, lines).map(|v| v.len()),
            });
            match parsed {
                Ok(_) => ok += 1,
                Err(e) => {
                    errors += 1;
                    assert!(e.message.starts_with("fuzz.txt: "), "{}", e.message);
                    assert!(!e.message.contains('\n'), "{}", e.message);
                    assert!(e.message.contains("line ") || e.message.contains("UTF-8"), "{}", e.message);
                    assert_eq!(e.code, 2);
                }
            }
        }
        crate::output::note(&format!(
            "text formats: {runs} runs, {ok} parsed, {errors} refused with a line number"
        ));
        assert!(ok > 0 && errors > 0);
    }
}
