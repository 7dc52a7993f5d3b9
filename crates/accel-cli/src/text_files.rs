//! The text formats of docs/CONTRACTS.md: ray files, entity/box files, point files (read), hit and
//! result files (written). Bad lines are errors that name the file and the line. Files are
//! read as the scene loader reads them (regular files only, size charged to the memory
//! limit first) and parsed line by line; a UTF-8 byte-order mark is skipped, and a CR that
//! does not start a CRLF ends a line.
//! Written files go through [`OutputFile`]: whole, or not at all.

use crate::budget::Budget;
use crate::failure::{Failure, Result};
use crate::output::OutputFile;
use accel_core::{Aabb3, Ray, Triangle, Vec3};
use std::io::Write as _;
use std::path::Path;

/// Bytes what a text file is parsed into takes, per byte of text, at most: a ray (44
/// bytes) needs at least 12 bytes of text, a box (24) 12, a point (12) 6, a path 14 bytes
/// of text for 28 of record and 24 of points — twice that, for the vector's spare capacity.
const PARSED_BYTES_PER_TEXT_BYTE: u64 = 8;

/// How far from the origin a ray (or a path point) may start: four times the triangles'
/// coordinate range, where the triangle tests still compute exactly.
const MAX_ORIGIN: f32 = 4.0 * Triangle::MAX_COORDINATE;

/// Reads `path` (charging its bytes, and what it parses into, to the budget) and parses
/// each data line — comments after `#` and blank lines skipped — with `item`, which gets
/// the line's numbers (all finite) and says what is wrong with them.
fn read_lines<T>(
    path: &Path,
    budget: &mut Budget,
    item: impl Fn(&[f32]) -> std::result::Result<T, String>,
) -> Result<Vec<T>> {
    let bytes = accel_import::read_input(path, &budget.import_limits())?;
    budget.spend(
        &format!("{} and what it parses into", path.display()),
        bytes.len(),
        1 + PARSED_BYTES_PER_TEXT_BYTE,
    )?;
    parse_lines(path, &bytes, item)
}

/// [`read_lines`] on bytes already read; `path` names the file in errors. Each line is
/// parsed as it is reached, into one reused buffer of numbers.
fn parse_lines<T>(
    path: &Path,
    bytes: &[u8],
    item: impl Fn(&[f32]) -> std::result::Result<T, String>,
) -> Result<Vec<T>> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let text =
        std::str::from_utf8(bytes).map_err(|e| Failure::in_file(path, format!("not UTF-8 text ({e})")))?;
    let mut out = Vec::new();
    let mut values = Vec::new();
    // A CR that does not start a CRLF ends a line too (old Mac line ends).
    let lines = text.split('\n').flat_map(|l| {
        let l = l.strip_suffix('\r').unwrap_or(l);
        l.split('\r')
    });
    for (i, raw) in lines.enumerate() {
        let line_no = i + 1;
        let bad = |why: String| Failure::in_file(path, format!("line {line_no}: {why}"));
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        values.clear();
        for w in content.split_whitespace() {
            match w.parse::<f32>() {
                Ok(v) if v.is_finite() => values.push(v),
                Ok(_) => return Err(bad(format!("'{w}' is not a finite number"))),
                Err(_) => return Err(bad(format!("'{w}' is not a number"))),
            }
        }
        out.push(item(&values).map_err(bad)?);
    }
    Ok(out)
}

/// Reads a ray file: `ox oy oz dx dy dz [tmin tmax]` a line. Directions are normalised, so
/// `t` is a distance; `tmin`/`tmax` default to 0 and infinity.
pub fn read_rays(path: &Path, budget: &mut Budget) -> Result<Vec<Ray>> {
    read_lines(path, budget, ray_line)
}

/// One ray line's numbers as a ray.
fn ray_line(v: &[f32]) -> std::result::Result<Ray, String> {
    if v.len() != 6 && v.len() != 8 {
        return Err(format!("expected 6 or 8 numbers (ox oy oz dx dy dz [tmin tmax]), found {}", v.len()));
    }
    let origin = Vec3::new(v[0], v[1], v[2]);
    if origin.abs().max_element() > MAX_ORIGIN {
        return Err(format!("the origin lies beyond ±{MAX_ORIGIN:e}, the supported range"));
    }
    let direction = Vec3::new(v[3], v[4], v[5]);
    // Scaled to its largest component first, so that a long direction such as 0 0 -1e30
    // (whose squared length overflows) normalises too.
    let largest = direction.abs().max_element();
    let unit = (largest > 0.0)
        .then(|| (direction / largest).try_normalize())
        .flatten()
        .ok_or("the direction is zero")?;
    let (t_min, t_max) = if v.len() == 8 { (v[6], v[7]) } else { (0.0, f32::INFINITY) };
    if t_min < 0.0 {
        return Err("tmin is negative: rays run from t = tmin ≥ 0 (move the origin back instead)".into());
    }
    if t_min >= t_max {
        return Err("tmin is not below tmax: the range is empty".into());
    }
    Ok(Ray::with_range(origin, unit, t_min, t_max))
}

/// Reads a box file: `minx miny minz maxx maxy maxz` a line; ids are line order (data
/// lines only). A box with `min > max` on some axis is an error.
pub fn read_boxes(path: &Path, budget: &mut Budget) -> Result<Vec<Aabb3>> {
    read_lines(path, budget, box_line)
}

/// One box line's numbers as a box.
fn box_line(v: &[f32]) -> std::result::Result<Aabb3, String> {
    if v.len() != 6 {
        return Err(format!("expected 6 numbers (minx miny minz maxx maxy maxz), found {}", v.len()));
    }
    let b = Aabb3::new(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
    if b.is_empty() {
        return Err("min is greater than max".into());
    }
    Ok(b)
}

/// Reads a point file: `x y z` a line.
pub fn read_points(path: &Path, budget: &mut Budget) -> Result<Vec<Vec3>> {
    read_lines(path, budget, point_line)
}

/// One point line's numbers as a point.
fn point_line(v: &[f32]) -> std::result::Result<Vec3, String> {
    if v.len() != 3 {
        return Err(format!("expected 3 numbers (x y z), found {}", v.len()));
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

/// A curved ray: its radius bound and its polyline.
pub struct PathLine {
    pub radius: f32,
    pub points: Vec<Vec3>,
}

/// Reads a path file: `r x0 y0 z0 x1 y1 z1 …` a line, at least two points, `r >= 0`.
pub fn read_paths(path: &Path, budget: &mut Budget) -> Result<Vec<PathLine>> {
    read_lines(path, budget, path_line)
}

/// One path line's numbers as a path.
fn path_line(v: &[f32]) -> std::result::Result<PathLine, String> {
    if v.len() < 7 || !(v.len() - 1).is_multiple_of(3) {
        return Err(format!("expected r and at least two x y z points, found {} numbers", v.len()));
    }
    if v[0] < 0.0 {
        return Err("the radius bound is negative".into());
    }
    let points: Vec<Vec3> = v[1..].chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    if points.iter().any(|p| p.abs().max_element() > MAX_ORIGIN) {
        return Err(format!("a point lies beyond ±{MAX_ORIGIN:e}, the supported range"));
    }
    Ok(PathLine { radius: v[0], points })
}

/// Writes a path hit file: `i segment t distance instance triangle`, or `i miss`.
pub fn write_path_hits(mut output: OutputFile, hits: &[Option<accel_core::PathHit>]) -> Result<()> {
    let path = output.path().to_owned();
    let w = output.writer();
    for (i, h) in hits.iter().enumerate() {
        let written = match h {
            Some(h) => writeln!(
                w,
                "{i} {} {} {} {} {}",
                h.segment, h.hit.hit.t, h.distance, h.hit.instance, h.hit.hit.triangle
            ),
            None => writeln!(w, "{i} miss"),
        };
        written.map_err(|e| Failure::in_file(&path, format!("cannot write: {e}")))?;
    }
    output.commit()
}

/// One ray's outcome for a hit file.
pub enum HitLine {
    Hit { t: f32, instance: u32, triangle: u32, u: f32, v: f32 },
    Miss,
}

/// Writes a hit file: `i t instance triangle u v`, or `i miss`.
pub fn write_hits(mut output: OutputFile, hits: &[HitLine]) -> Result<()> {
    let path = output.path().to_owned();
    let w = output.writer();
    for (i, h) in hits.iter().enumerate() {
        let written = match h {
            HitLine::Hit { t, instance, triangle, u, v } => {
                writeln!(w, "{i} {t} {instance} {triangle} {u} {v}")
            }
            HitLine::Miss => writeln!(w, "{i} miss"),
        };
        written.map_err(|e| Failure::in_file(&path, format!("cannot write: {e}")))?;
    }
    output.commit()
}

/// Writes a result file: `i id id …`, ids ascending.
/// Writes a nearest-point file: `i distance x y z instance triangle` a line (world space),
/// or `i none`.
pub fn write_nearest(
    mut output: OutputFile,
    answers: &[Option<accel_core::SceneClosestPoint>],
) -> Result<()> {
    let path = output.path().to_owned();
    let w = output.writer();
    for (i, answer) in answers.iter().enumerate() {
        let written = match answer {
            Some(a) => {
                let (c, p) = (a.closest, a.closest.point);
                writeln!(w, "{i} {} {} {} {} {} {}", c.distance, p.x, p.y, p.z, a.instance, c.triangle)
            }
            None => writeln!(w, "{i} none"),
        };
        written.map_err(|e| Failure::in_file(&path, format!("cannot write: {e}")))?;
    }
    output.commit()
}

/// A pair file: `a b` a line, in the order given (the caller sorts).
pub fn write_pairs(mut output: OutputFile, pairs: &[(u32, u32)]) -> Result<()> {
    let path = output.path().to_owned();
    let w = output.writer();
    for (a, b) in pairs {
        writeln!(w, "{a} {b}").map_err(|e| Failure::in_file(&path, format!("cannot write: {e}")))?;
    }
    output.commit()
}

pub fn write_results(mut output: OutputFile, results: &[Vec<u32>]) -> Result<()> {
    let path = output.path().to_owned();
    let w = output.writer();
    for (i, ids) in results.iter().enumerate() {
        let written = write!(w, "{i}")
            .and_then(|()| ids.iter().try_for_each(|id| write!(w, " {id}")))
            .and_then(|()| writeln!(w));
        written.map_err(|e| Failure::in_file(&path, format!("cannot write: {e}")))?;
    }
    output.commit()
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
            let parsed = match kind {
                0 => parse_lines(path, &data, ray_line).map(|v| v.len()),
                1 => parse_lines(path, &data, box_line).map(|v| v.len()),
                2 => parse_lines(path, &data, point_line).map(|v| v.len()),
                _ => parse_lines(path, &data, path_line).map(|v| v.len()),
            };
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
