//! OBJ text, read in one pass of our own over the bytes: lines, words and numbers parsed
//! where they lie (no copy of the text; a string only for a line past ASCII, a name or an
//! error), what the parse keeps charged to the memory limit before it is allocated, and
//! a line's passing copy checked against it.
//!
//! What a file holds and how it is read:
//! - A UTF-8 byte-order mark is dropped; LF, CRLF and a lone CR (old Macs) end lines.
//! - A control byte other than tab, CR or form feed is refused with its line and column:
//!   binary data, not OBJ text.
//! - Words are split by whitespace. A line with bytes past ASCII is decoded first (UTF-8,
//!   or else Latin-1, as old exporters write names, with a warning) and split by Unicode
//!   whitespace, so a vertex keyword followed by an ideographic space is still a vertex.
//! - `v x y z` is a vertex; a fourth number is a weight that divides the three (zero is
//!   refused), three more are a colour (ignored). Other counts are refused.
//! - `f` is a face of corners `v`, `v/vt`, `v//vn` or `v/vt/vn` (an empty field after
//!   the last slash counts as none): the position index counts from 1, a negative one
//!   back from the latest vertex; the texture and normal indices are checked to be
//!   integers and otherwise ignored. A face of three or more corners is fanned around its
//!   first corner, and an index past the vertices is then an error (checked when its
//!   object ends, as vertices may follow their faces); fewer corners make no triangle and
//!   are not checked further.
//! - `o` and `g` end the current object when it has faces, and name the next one (the
//!   rest of the line; `unnamed_object` when empty).
//! - `l` (polylines) are skipped with a warning; `vt`, `vn`, materials, smoothing groups
//!   and every other statement are ignored; a word that starts with `#` starts a comment
//!   (inside a word, or in a name, it is text).
//!
//! Each object with triangles becomes a mesh whose vertices are those its faces use, in
//! the order they are first used, with one instance at the identity.

use crate::limits::{Budget, format_bytes};
use crate::{ImportError, InstanceData, MeshData, SceneData};
use accel_core::{Affine3A, MeshId, Vec3};
use std::io::Read;
use std::path::Path;

/// Decompresses a `.obj.gz` and loads it.
pub(crate) fn load_gz(path: &Path, bytes: &[u8], budget: &mut Budget) -> Result<SceneData, ImportError> {
    let text = gunzip(path, bytes, budget)?;
    load(path, &text, budget)
}

/// The gzip stream's content, charged as it comes out (three times its size: the old
/// and the new buffer while the vector doubles), so a decompression bomb is refused once
/// the text passes the budget, not at its end. What the parse keeps is charged as it
/// allocates it.
fn gunzip(path: &Path, bytes: &[u8], budget: &mut Budget) -> Result<Vec<u8>, ImportError> {
    let mut decoder = flate2::read::MultiGzDecoder::new(bytes);
    let mut text = Vec::new();
    let mut chunk = vec![0u8; 1 << 20];
    loop {
        let n =
            decoder.read(&mut chunk).map_err(|e| ImportError::obj(path, format!("bad gzip data: {e}")))?;
        if n == 0 {
            break;
        }
        budget.check("the decompressed text", (text.len() + n) as u64 * 3)?;
        text.extend_from_slice(&chunk[..n]);
    }
    // The vector's spare capacity is given back; the text stays charged while it is parsed.
    text.shrink_to_fit();
    budget.charge("the decompressed text", text.len() as u64, 1)?;
    Ok(text)
}

/// Loads OBJ text: every object/group with triangles is a mesh with one identity instance.
pub(crate) fn load(path: &Path, text: &[u8], budget: &mut Budget) -> Result<SceneData, ImportError> {
    let text = text.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(text);
    let mut reader = Reader::new(path, budget);
    let mut lines = Lines { text, at: 0, number: 0 };
    while let Some(line) = lines.next(path)? {
        reader.line(lines.number, line)?;
    }
    reader.finish()
}

/// The lines of a text, refusing control bytes on the way.
struct Lines<'t> {
    text: &'t [u8],
    at: usize,
    /// The number of the line last returned, from 1.
    number: usize,
}

/// A line's bytes, and whether any of them is past ASCII.
struct Line<'t> {
    bytes: &'t [u8],
    ascii: bool,
}

impl<'t> Lines<'t> {
    fn next(&mut self, path: &Path) -> Result<Option<Line<'t>>, ImportError> {
        if self.at >= self.text.len() {
            return Ok(None);
        }
        self.number += 1;
        let start = self.at;
        let mut high = 0u8;
        let mut end = self.text.len();
        for (i, &b) in self.text[start..].iter().enumerate() {
            high |= b;
            if b < 0x20 {
                match b {
                    b'\n' | b'\r' => {
                        end = start + i;
                        break;
                    }
                    b'\t' | 0x0C => {}
                    _ => {
                        return Err(ImportError::obj(
                            path,
                            format!(
                                "line {}: byte 0x{b:02x} at column {}: binary data, not OBJ text",
                                self.number,
                                i + 1
                            ),
                        ));
                    }
                }
            }
        }
        // CRLF is one line end; a lone CR or LF is one too.
        self.at = match self.text.get(end..end + 2) {
            Some(b"\r\n") => end + 2,
            _ => end + 1,
        };
        Ok(Some(Line { bytes: &self.text[start..end], ascii: high < 0x80 }))
    }
}

/// ASCII whitespace within a line (line ends never reach it; other control bytes are
/// refused).
fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | 0x0C)
}

/// The words of an ASCII line.
fn ascii_words(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|&b| is_space(b)).filter(|w| !w.is_empty())
}

/// The object being read.
struct Object {
    name: String,
    /// Whether a face (of any corner count) was read since the object began: such an
    /// object ends at the next `o` or `g`, as one without faces is only renamed.
    has_faces: bool,
    /// Its triangles, as indices into all the file's vertices.
    triangles: Vec<[u32; 3]>,
}

/// The parse's state: the file's vertices, the object being read and the meshes done.
struct Reader<'p, 'b, 'l> {
    path: &'p Path,
    budget: &'b mut Budget<'l>,
    vertices: Vec<Vec3>,
    object: Object,
    /// Per file vertex, the last object that used it (counted from 1) and its index in that
    /// object's mesh: a mesh's vertices are gathered without a map cleared per object.
    used_by: Vec<(u32, u32)>,
    objects: u32,
    /// The corners of the face being read, as file vertex indices.
    corners: Vec<u32>,
    data: SceneData,
    polylines: usize,
    empty_faces: usize,
    empty_objects: usize,
    latin1: bool,
}

/// Names an object without one.
const UNNAMED: &str = "unnamed_object";

impl<'p, 'b, 'l> Reader<'p, 'b, 'l> {
    fn new(path: &'p Path, budget: &'b mut Budget<'l>) -> Self {
        Self {
            path,
            budget,
            vertices: Vec::new(),
            object: Object { name: UNNAMED.into(), has_faces: false, triangles: Vec::new() },
            used_by: Vec::new(),
            objects: 0,
            corners: Vec::new(),
            data: SceneData::default(),
            polylines: 0,
            empty_faces: 0,
            empty_objects: 0,
            latin1: false,
        }
    }

    /// Reads one line (`number` counts from 1).
    fn line(&mut self, number: usize, line: Line<'_>) -> Result<(), ImportError> {
        if line.ascii {
            let mut words = ascii_words(line.bytes);
            let Some(keyword) = words.next() else { return Ok(()) };
            // The text after the keyword (the line's first word), for names.
            let rest = |keyword: &[u8]| {
                let after = &line.bytes.trim_ascii_start()[keyword.len()..];
                String::from_utf8_lossy(after.trim_ascii()).into_owned()
            };
            return self.statement(number, keyword, words, rest);
        }
        // Past ASCII: the line as text, split as text is. A Latin-1 line's copy takes up
        // to twice its bytes, three times while it grows.
        self.budget.check("a line as text", 3 * line.bytes.len() as u64)?;
        let text = match std::str::from_utf8(line.bytes) {
            Ok(text) => std::borrow::Cow::Borrowed(text),
            Err(_) => {
                self.latin1 = true;
                std::borrow::Cow::Owned(line.bytes.iter().map(|&b| b as char).collect::<String>())
            }
        };
        let text = text.trim_start();
        let mut words = text.split_whitespace().map(str::as_bytes);
        let Some(keyword) = words.next() else { return Ok(()) };
        let rest = |keyword: &[u8]| text[keyword.len()..].trim().to_owned();
        self.statement(number, keyword, words, rest)
    }

    /// Reads one statement: its keyword, the words after it, and (for names) a way to the
    /// text after the keyword.
    fn statement<'w>(
        &mut self,
        number: usize,
        keyword: &[u8],
        words: impl Iterator<Item = &'w [u8]>,
        rest: impl FnOnce(&[u8]) -> String,
    ) -> Result<(), ImportError> {
        match keyword {
            b"v" => self.vertex(number, words),
            b"f" => self.face(number, words),
            b"o" | b"g" => {
                if self.object.has_faces {
                    self.end_object()?;
                }
                let name = rest(keyword);
                self.budget.charge("the objects' names", name.len() as u64, 1)?;
                self.object.name = if name.is_empty() { UNNAMED.into() } else { name };
                Ok(())
            }
            b"l" => {
                self.polylines += 1;
                Ok(())
            }
            _ => Ok(()),
        }
    }

    fn error(&self, number: usize, message: impl std::fmt::Display) -> ImportError {
        ImportError::obj(self.path, format!("line {number}: {message}"))
    }

    /// `v x y z`, `v x y z w` or `v x y z r g b`.
    fn vertex<'w>(
        &mut self,
        number: usize,
        words: impl Iterator<Item = &'w [u8]>,
    ) -> Result<(), ImportError> {
        let mut numbers = [0.0f32; 6];
        let mut count = 0;
        for word in words.take_while(|w| w[0] != b'#') {
            if let Some(slot) = numbers.get_mut(count) {
                *slot = parse_float(word)
                    .ok_or_else(|| self.error(number, format!("'{}' is not a number", quoted(word))))?;
            }
            count += 1;
        }
        let [x, y, z, w, ..] = numbers;
        let position = match count {
            3 | 6 => Vec3::new(x, y, z),
            4 if w == 0.0 => return Err(self.error(number, "a vertex with weight 0")),
            4 => Vec3::new(x / w, y / w, z / w),
            _ => return Err(self.error(number, format!("a vertex takes 3, 4 or 6 numbers, not {count}"))),
        };
        // Vertex indices are `u32`, and `u32::MAX` is past every vertex.
        if self.vertices.len() >= (u32::MAX - 1) as usize {
            return Err(self.error(number, "more vertices than 4294967294"));
        }
        grow(self.budget, &mut self.vertices, "the vertices")?;
        self.vertices.push(position);
        Ok(())
    }

    /// `f` and its corners.
    fn face<'w>(&mut self, number: usize, words: impl Iterator<Item = &'w [u8]>) -> Result<(), ImportError> {
        self.corners.clear();
        let known = self.vertices.len() as i64;
        for word in words.take_while(|w| w[0] != b'#') {
            let corner = parse_corner(word, known).map_err(|bad| {
                let word = quoted(word);
                match bad {
                    BadCorner::Malformed => self.error(number, format!("'{word}' is not a face corner")),
                    BadCorner::Zero => {
                        self.error(number, format!("face corner '{word}': vertex indices count from 1"))
                    }
                    BadCorner::BeforeFirst => self.error(
                        number,
                        format!("face corner '{word}' reaches back past the first vertex ({known} read)"),
                    ),
                    BadCorner::PastAny => {
                        self.error(number, format!("face corner '{word}': past any vertex a file can hold"))
                    }
                }
            })?;
            grow(self.budget, &mut self.corners, "a face's corners")?;
            self.corners.push(corner);
        }
        if self.corners.is_empty() {
            self.empty_faces += 1;
            return Ok(());
        }
        self.object.has_faces = true;
        for k in 2..self.corners.len() {
            grow(self.budget, &mut self.object.triangles, "an object's triangles")?;
            self.object.triangles.push([self.corners[0], self.corners[k - 1], self.corners[k]]);
        }
        Ok(())
    }

    /// Ends the object being read: a mesh of the vertices its triangles use, in the order
    /// they are first used, or a count of objects without triangles.
    fn end_object(&mut self) -> Result<(), ImportError> {
        let name = std::mem::replace(&mut self.object.name, UNNAMED.into());
        self.object.has_faces = false;
        if self.object.triangles.is_empty() {
            self.empty_objects += 1;
            return Ok(());
        }
        // Objects are counted in `u32`, as the stamps that mark their vertices are.
        let Some(stamp) = self.objects.checked_add(1) else {
            return Err(ImportError::obj(self.path, "more objects with triangles than 4294967295"));
        };
        self.objects = stamp;
        grow(self.budget, &mut self.data.meshes, "the meshes")?;
        grow(self.budget, &mut self.data.instances, "the instances")?;
        // The instance's copy of the name (the mesh's was charged when it was read).
        self.budget.charge("the instances' names", name.len() as u64, 1)?;
        let count = self.vertices.len();
        if self.used_by.len() < count {
            let more = count - self.used_by.len();
            reserve(self.budget, &mut self.used_by, more, "the vertices' places in their meshes")?;
            self.used_by.resize(count, (0, 0));
        }
        let triangles = self.object.triangles.len();
        let mut indices = Vec::new();
        reserve(self.budget, &mut indices, triangles, "a mesh's triangles")?;
        let mut vertices = Vec::new();
        for triangle in &self.object.triangles {
            let mut local = [0u32; 3];
            for (l, &v) in local.iter_mut().zip(triangle) {
                let Some(used) = self.used_by.get_mut(v as usize) else {
                    return Err(ImportError::obj(
                        self.path,
                        format!("object '{name}' uses vertex {} of {count}", u64::from(v) + 1),
                    ));
                };
                if used.0 != stamp {
                    grow(self.budget, &mut vertices, "a mesh's vertices")?;
                    *used = (stamp, vertices.len() as u32);
                    vertices.push(self.vertices[v as usize]);
                }
                *l = used.1;
            }
            indices.push(local);
        }
        self.object.triangles.clear();
        let id = self.data.meshes.len() as u32;
        self.data.instances.push(InstanceData {
            mesh: MeshId(id),
            world_from_object: Affine3A::IDENTITY,
            name: name.clone(),
        });
        self.data.meshes.push(MeshData { name, vertices, indices });
        Ok(())
    }

    fn finish(mut self) -> Result<SceneData, ImportError> {
        // The last object ends with the file, faces or not: one that had none counts as
        // an object without triangles.
        self.end_object()?;
        let mut data = self.data;
        if self.polylines > 0 {
            data.warnings.push(format!("skipped {} line element(s) ('l')", self.polylines));
        }
        if self.empty_faces > 0 {
            data.warnings.push(format!("skipped {} face(s) without vertices", self.empty_faces));
        }
        if self.latin1 {
            data.warnings.push("the file is not UTF-8: read as Latin-1".into());
        }
        if self.empty_objects > 0 {
            data.warnings.push(format!("skipped {} object(s) without triangles", self.empty_objects));
        }
        Ok(data)
    }
}

/// Makes room for one more element of `v`, charging a doubling of its capacity to the
/// budget before it is allocated. Called for every element read: the test inline, the
/// growth out of line.
#[inline(always)]
fn grow<T>(budget: &mut Budget, v: &mut Vec<T>, what: &str) -> Result<(), ImportError> {
    if v.len() == v.capacity() {
        reserve(budget, v, v.capacity().max(16), what)?;
    }
    Ok(())
}

/// Charges room for `more` elements of `v` beyond its length, then makes it: refused,
/// not aborted, where the system has not the memory the limit allows.
#[inline(never)]
fn reserve<T>(budget: &mut Budget, v: &mut Vec<T>, more: usize, what: &str) -> Result<(), ImportError> {
    let bytes = (more as u64).saturating_mul(std::mem::size_of::<T>() as u64);
    budget.charge(what, bytes, 1)?;
    v.try_reserve_exact(more).map_err(|_| {
        ImportError::obj(
            budget.path(),
            format!("{what}: the system did not give the {} the memory limit allows", format_bytes(bytes)),
        )
    })
}

/// `word` as an error message quotes it: at most 40 characters.
fn quoted(word: &[u8]) -> String {
    let text = String::from_utf8_lossy(word);
    match text.char_indices().nth(40) {
        Some((at, _)) => format!("{}…", &text[..at]),
        None => text.into_owned(),
    }
}

/// A number as Rust reads `f32` (`1`, `-2.5e3`, `.5`, `inf`, `nan`…), the same value to
/// the bit. Most numbers in OBJ files are short plain decimals (`-0.037830`): those are
/// read here, the rest by the standard library.
fn parse_float(word: &[u8]) -> Option<f32> {
    plain_decimal(word).or_else(|| std::str::from_utf8(word).ok()?.parse().ok())
}

/// `[-+]digits[.digits]` whose digits, leading zeros left out, make an integer below
/// 2^53 with at most 22 of them after the point. Both are then exact in `f64`, and their
/// one quotient is the decimal correctly rounded to `f64` (Clinger's fast path). Rounding
/// that to `f32` gives the decimal correctly rounded to `f32`, what the standard
/// library's parse returns, unless an `f32` rounding midpoint lies within one `f64` step
/// of the quotient (the two roundings could then differ): those, like every other form,
/// are left to the standard library (`None`).
fn plain_decimal(word: &[u8]) -> Option<f32> {
    const POWERS: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17,
        1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    let (negative, digits) = split_sign(word);
    let mut mantissa = 0u64;
    let mut decimals: Option<usize> = None;
    let mut any = false;
    for &d in digits {
        match d {
            b'0'..=b'9' => {
                mantissa = mantissa * 10 + u64::from(d - b'0');
                if mantissa >= 1 << 53 {
                    return None;
                }
                any = true;
                if let Some(k) = decimals.as_mut() {
                    *k += 1;
                }
            }
            b'.' if decimals.is_none() => decimals = Some(0),
            _ => return None,
        }
    }
    let scale = *POWERS.get(decimals.unwrap_or(0))?;
    if !any {
        return None;
    }
    // Not zero, the quotient lies in 10^-22 ..= 2^53, where `f32` is normal and its
    // rounding drops the low 29 bits of the `f64` fraction (a midpoint there is 1 << 28).
    let quotient = mantissa as f64 / scale;
    let low = quotient.to_bits() & ((1 << 29) - 1);
    if quotient != 0.0 && low.abs_diff(1 << 28) <= 1 {
        return None;
    }
    let value = quotient as f32;
    Some(if negative { -value } else { value })
}

/// Whether `word` starts with `-`, and its digits after an optional sign.
fn split_sign(word: &[u8]) -> (bool, &[u8]) {
    match word {
        [b'-', rest @ ..] => (true, rest),
        [b'+', rest @ ..] => (false, rest),
        _ => (false, word),
    }
}

/// An integer of at most 18 digits with an optional sign.
fn parse_integer(word: &[u8]) -> Option<i64> {
    let (negative, digits) = split_sign(word);
    if digits.is_empty() || digits.len() > 18 {
        return None;
    }
    let mut value = 0i64;
    for &d in digits {
        if !d.is_ascii_digit() {
            return None;
        }
        value = value * 10 + i64::from(d - b'0');
    }
    Some(if negative { -value } else { value })
}

/// Why a face corner names no vertex.
enum BadCorner {
    /// Not `v[/vt[/vn]]` of integers.
    Malformed,
    /// Index 0.
    Zero,
    /// A negative index larger than the vertices read so far.
    BeforeFirst,
    /// An index past `u32::MAX - 1`: more vertices than a file may hold.
    PastAny,
}

/// A face corner `v[/vt[/vn]]` (`vt` may be empty) as the index of its vertex among the
/// `known` vertices read so far: from 1, or back from the latest when negative.
fn parse_corner(word: &[u8], known: i64) -> Result<u32, BadCorner> {
    let mut fields = word.split(|&b| b == b'/');
    let position = fields.next().and_then(parse_integer).ok_or(BadCorner::Malformed)?;
    for (k, field) in fields.enumerate() {
        if k >= 2 || !field.is_empty() && parse_integer(field).is_none() {
            return Err(BadCorner::Malformed);
        }
    }
    let index = match position {
        0 => return Err(BadCorner::Zero),
        p if p < 0 => known + p,
        p => p - 1,
    };
    match u32::try_from(index) {
        Ok(index) if index < u32::MAX => Ok(index),
        _ if index < 0 => Err(BadCorner::BeforeFirst),
        _ => Err(BadCorner::PastAny),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Limits;

    fn load_text(text: &[u8]) -> Result<SceneData, ImportError> {
        load(Path::new("t.obj"), text, &mut Budget::new(Path::new("t.obj"), &Limits::default()))
    }

    #[test]
    fn polylines_are_skipped_and_faces_kept() {
        let text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nl 1 2 3 4\n  l 1 2\nf 1 2 3\nlabel\n";
        let data = load_text(text).unwrap();
        assert_eq!(data.mesh_triangle_count(), 1);
        assert_eq!(data.warnings, ["skipped 2 line element(s) ('l')"]);
        let lines_only = load_text(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n").unwrap();
        assert!(lines_only.meshes.is_empty());
    }

    #[test]
    fn gzip_expansion_is_capped_by_the_budget() {
        use std::io::Write;
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        enc.write_all(&vec![b'#'; 1 << 20]).unwrap();
        let gz = enc.finish().unwrap();
        assert!(gz.len() < 10_000, "a compact bomb: {} bytes", gz.len());
        let path = Path::new("bomb.obj.gz");
        let mut tight = Budget::new(path, &Limits::default().with_max_bytes(1 << 16));
        let err = gunzip(path, &gz, &mut tight).unwrap_err();
        assert!(matches!(err, ImportError::OverLimit { limit: 65536, .. }), "{err}");
        assert!(err.to_string().starts_with("bomb.obj.gz: the decompressed text needs "), "{err}");
        let mut roomy = Budget::new(path, &Limits::default().with_max_bytes(6 << 20));
        assert_eq!(gunzip(path, &gz, &mut roomy).unwrap().len(), 1 << 20);
    }

    #[test]
    fn what_the_parse_allocates_is_charged_before_it_is_allocated() {
        // 1000 vertices and 500 quads in 18 KB of text: the vertices (16 → 1024 of 12 bytes)
        // fit in 20 kB, the quads' triangles after them do not.
        let text = "v 0 0 0\n".repeat(1000) + &"f 1 2 3 4\n".repeat(500);
        let path = Path::new("many.obj");
        let mut budget = Budget::new(path, &Limits::default().with_max_bytes(20_000));
        let err = load(path, text.as_bytes(), &mut budget).unwrap_err();
        assert!(matches!(err, ImportError::OverLimit { limit: 20_000, .. }), "{err}");
        assert!(err.to_string().contains("an object's triangles needs"), "{err}");
        let mut roomy = Budget::new(path, &Limits::default().with_max_bytes(100_000));
        assert_eq!(load(path, text.as_bytes(), &mut roomy).unwrap().mesh_triangle_count(), 1000);
    }

    #[test]
    fn long_words_names_and_latin1_lines_stay_within_the_budget() {
        // An error quotes at most 40 characters of the word at fault.
        let junk = format!("v 0 0 {}\n", "x".repeat(1 << 20));
        let err = load_text(junk.as_bytes()).unwrap_err().to_string();
        assert!(err.len() < 200 && err.contains("'xxxxxxxx"), "{} bytes", err.len());
        let path = Path::new("t.obj");
        let budget = || Budget::new(path, &Limits::default().with_max_bytes(64 << 10));
        // A name is charged when it is read ...
        let named = format!("o {}\n", "n".repeat(100 << 10));
        let err = load(path, named.as_bytes(), &mut budget()).unwrap_err().to_string();
        assert!(err.contains("the objects' names needs"), "{err}");
        // ... and a line past ASCII is checked before it is decoded (Latin-1 doubles it).
        let latin1 = [b"o ".as_slice(), &[0xE9; 30 << 10], b"\n"].concat();
        let err = load(path, &latin1, &mut budget()).unwrap_err().to_string();
        assert!(err.contains("a line as text needs"), "{err}");
    }

    #[test]
    fn a_gzip_bomb_stops_at_the_budget_not_at_its_end() {
        use std::io::Write;
        // 64 MiB of text in a few hundred KiB, against a budget of 64 MiB: refused while it
        // decompresses, before the whole text exists.
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        enc.write_all(&b"f 1 1 1 1 1 1 1 1\n".repeat(1 << 22)).unwrap();
        let gz = enc.finish().unwrap();
        let path = Path::new("bomb.obj.gz");
        let mut budget = Budget::new(path, &Limits::default().with_max_bytes(64 << 20));
        let err = gunzip(path, &gz, &mut budget).unwrap_err().to_string();
        assert!(err.contains("the decompressed text needs"), "{err}");
    }

    #[test]
    fn unicode_spaces_split_words() {
        // A polyline or vertex keyword followed by a Unicode space is read as one (a
        // 3-point polyline once became a triangle).
        let text = "v\u{3000}0 0 0\nv 1 0 0\nv 0 1 0\nl\u{a0}1 2 3\n";
        let data = load_text(text.as_bytes()).unwrap();
        assert_eq!(data.mesh_triangle_count(), 0, "the polyline is not a triangle");
        assert_eq!(
            data.warnings,
            ["skipped 1 line element(s) ('l')", "skipped 1 object(s) without triangles"]
        );
        let vertex = load_text("v\u{3000}0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".as_bytes()).unwrap();
        assert_eq!(vertex.meshes[0].vertices.len(), 3);
    }

    #[test]
    fn a_byte_order_mark_cr_line_ends_and_latin1_names_read_as_meant() {
        let plain = load_text(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        // The BOM once hid the first vertex and shifted every index.
        let bom = load_text(b"\xEF\xBB\xBFv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(bom.meshes[0].vertices, plain.meshes[0].vertices);
        let cr = load_text(b"v 0 0 0\rv 1 0 0\rv 0 1 0\rf 1 2 3\r").unwrap();
        assert_eq!(cr.meshes[0].vertices, plain.meshes[0].vertices);
        let crlf = load_text(b"v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n").unwrap();
        assert_eq!(crlf.meshes[0].indices, plain.meshes[0].indices);
        let latin1 = load_text(b"o caf\xe9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(latin1.meshes[0].name, "caf\u{e9}");
        assert_eq!(latin1.warnings, ["the file is not UTF-8: read as Latin-1"]);
        let err = load_text(b"v 0 0 0\nv 1 0\x07 0\n").unwrap_err().to_string();
        assert!(err.contains("line 2: byte 0x07 at column 6: binary data"), "{err}");
        // CRLF counts one line: the error is on line 3.
        let err = load_text(b"v 0 0 0\r\nv 0 0 0\r\nv 1 x 0\r\n").unwrap_err().to_string();
        assert!(err.contains("line 3: 'x' is not a number"), "{err}");
    }

    #[test]
    fn quads_and_polygons_are_fanned_and_groups_are_meshes() {
        let text =
            b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\ng a\nf 1 2 3 4\ng b\nf 1 2 3 4 5\nf -1 -2 -3\n";
        let data = load_text(text).unwrap();
        assert_eq!(data.meshes.len(), 2);
        assert_eq!(data.meshes[0].indices, [[0, 1, 2], [0, 2, 3]]);
        assert_eq!(data.meshes[1].indices, [[0, 1, 2], [0, 2, 3], [0, 3, 4], [4, 3, 2]]);
        assert_eq!(data.instances.len(), 2);
        assert_eq!(data.meshes[1].name, "b");
        let err = load_text(b"v 0 0 0\nf 1 2 9\n").unwrap_err().to_string();
        assert_eq!(err, "t.obj: malformed OBJ: object 'unnamed_object' uses vertex 2 of 1");
    }

    #[test]
    fn a_mesh_holds_the_vertices_its_faces_use_in_first_use_order() {
        let text = b"v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\no a\nf 4 2 3\no b\nf 3 4 1\nf 1 2 4\n";
        let data = load_text(text).unwrap();
        let xs = |m: usize| data.meshes[m].vertices.iter().map(|v| v.x).collect::<Vec<_>>();
        assert_eq!(xs(0), [3.0, 1.0, 2.0]);
        assert_eq!(data.meshes[0].indices, [[0, 1, 2]]);
        assert_eq!(xs(1), [2.0, 3.0, 0.0, 1.0]);
        assert_eq!(data.meshes[1].indices, [[0, 1, 2], [2, 3, 1]]);
        // Vertices may follow the faces that use them, within their object.
        let later = load_text(b"f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
        assert_eq!(later.mesh_triangle_count(), 1);
    }

    #[test]
    fn vertices_weights_colours_and_comments() {
        let data = load_text(b"v 2 4 6 2\nv 1 0 0 0.5 0.5 0.5 # red\nv 0 1 0\nf 1 2 3 # one\n").unwrap();
        assert_eq!(data.meshes[0].vertices[0], Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(data.meshes[0].vertices[1], Vec3::new(1.0, 0.0, 0.0));
        for (bad, why) in [
            (&b"v 1 2\n"[..], "line 1: a vertex takes 3, 4 or 6 numbers, not 2"),
            (b"v 1 2 3 4 5\n", "not 5"),
            (b"v 1 2 3 4 5 6 7 8\n", "not 8"),
            (b"v 1 2 3 0\n", "line 1: a vertex with weight 0"),
            (b"v 0 0 zero\n", "line 1: 'zero' is not a number"),
            (b"v 0 0 0\nf 0 1 1\n", "line 2: face corner '0': vertex indices count from 1"),
            (b"v 0 0 0\nf -2 1 1\n", "line 2: face corner '-2' reaches back past the first vertex (1 read)"),
            (b"v 0 0 0\nf 1 1 99999999999\n", "face corner '99999999999': past any vertex a file can hold"),
            (b"v 0 0 0\nf 1 1 4294967296\n", "'4294967296': past any"),
            (b"v 0 0 0\nf 1/x 1 1\n", "'1/x' is not a face corner"),
            (b"v 0 0 0\nf 1/1/1/1 1 1\n", "'1/1/1/1' is not a face corner"),
        ] {
            let err = load_text(bad).unwrap_err().to_string();
            assert!(err.starts_with("t.obj: malformed OBJ: ") && err.contains(why), "{err}");
        }
        let corners = load_text(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2//2 -1/3/3\n").unwrap();
        assert_eq!(corners.meshes[0].indices, [[0, 1, 2]]);
    }

    #[test]
    fn objects_without_triangles_are_counted_once() {
        // `b` has only a point; `c` nothing at all; the renamed `x` never held a face.
        let text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\no x\no a\nf 1 2 3\no b\nf 1\no c\n";
        let data = load_text(text).unwrap();
        assert_eq!(data.meshes.iter().map(|m| m.name.as_str()).collect::<Vec<_>>(), ["a"]);
        assert_eq!(data.warnings, ["skipped 2 object(s) without triangles"]);
        let empty = load_text(b"").unwrap();
        assert_eq!((empty.meshes.len(), empty.warnings.len()), (0, 1));
        assert_eq!(
            load_text(b"o\nf\n").unwrap().warnings,
            ["skipped 1 face(s) without vertices", "skipped 1 object(s) without triangles"]
        );
    }

    proptest::proptest! {
        /// Decimals of every shape read to the same bits as the standard library's parse,
        /// whether the fast path takes them or not.
        #[test]
        fn numbers_read_as_the_standard_library_reads_them(
            sign in 0u8..3,
            whole in proptest::collection::vec(0u8..10, 0..20),
            point in proptest::bool::ANY,
            fraction in proptest::collection::vec(0u8..10, 0..25),
        ) {
            let digits = |d: &[u8]| d.iter().map(|&d| char::from(b'0' + d)).collect::<String>();
            let text = format!("{}{}{}{}", ["", "-", "+"][usize::from(sign)], digits(&whole), if point { "." } else { "" }, digits(&fraction));
            let want = text.parse::<f32>().ok();
            let got = parse_float(text.as_bytes());
            proptest::prop_assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "{}", text);
        }

        /// Decimals of 15 to 17 digits next to an `f32` rounding midpoint (where rounding
        /// through `f64` could go the wrong way) read as the standard library reads them.
        #[test]
        fn numbers_beside_midpoints_read_as_the_standard_library_reads_them(
            bits in 0x0080_0000u32..0x7f00_0000,
            digits in 14usize..17,
            nudge in -2i64..=2,
        ) {
            let a = f64::from(f32::from_bits(bits));
            let b = f64::from(f32::from_bits(bits + 1));
            let midpoint = f64::from_bits(((a + b) / 2.0).to_bits().wrapping_add_signed(nudge));
            let text = format!("{midpoint:.digits$e}");
            // As a plain decimal, which the fast path reads (the exponent form it leaves).
            let plain = format!("{}", text.parse::<f64>().unwrap());
            for t in [text, plain] {
                let want = t.parse::<f32>().ok().map(f32::to_bits);
                proptest::prop_assert_eq!(parse_float(t.as_bytes()).map(f32::to_bits), want, "{}", t);
            }
        }

        /// Random objects written with every corner form, both index signs, tabs, runs
        /// of spaces, CRLF, comments and ignored statements read back as written: each
        /// object's vertices in first-use order, its faces fanned in order.
        #[test]
        fn written_objects_read_back(
            vertices in proptest::collection::vec((-1e6f32..1e6, -1e-3f32..1e-3, proptest::num::f32::NORMAL), 1..40),
            objects in proptest::collection::vec(
                (proptest::bool::ANY, proptest::collection::vec(
                    proptest::collection::vec((0usize..1000, 0u8..4, proptest::bool::ANY), 3..7), 0..6)),
                1..5),
            style in (0u8..3, proptest::bool::ANY, proptest::bool::ANY),
        ) {
            let (space, crlf, comments) = style;
            let gap = ["\x20", "\t", "\x20 \t "][usize::from(space)];
            let end = if crlf { "\r\n" } else { "\n" };
            let n = vertices.len();
            let mut text = String::new();
            for (k, &(x, y, z)) in vertices.iter().enumerate() {
                if k % 2 == 0 {
                    text += &format!("v{gap}{x}{gap}{y}{gap}{z}{end}");
                } else {
                    text += &format!("v {x:e} {y:e} {z:e}{end}");
                }
                if comments {
                    text += &format!("# vertex {k}{end}vn 0 0 1{end}vt 0.5 0.5{end}");
                }
            }
            let mut want: Vec<MeshData> = Vec::new();
            for (k, (group, faces)) in objects.iter().enumerate() {
                let name = format!("part{k}");
                text += &format!("{}{gap}{name}{end}", if *group { "g" } else { "o" });
                let mut mesh = MeshData { name, vertices: Vec::new(), indices: Vec::new() };
                let mut local = vec![u32::MAX; n];
                for face in faces {
                    text += "f";
                    let mut corners = Vec::new();
                    for &(v, form, negative) in face {
                        let v = v % n;
                        let index = if negative { v as i64 - n as i64 } else { v as i64 + 1 };
                        let corner = match form {
                            0 => format!("{index}"),
                            1 => format!("{index}/1"),
                            2 => format!("{index}//1"),
                            _ => format!("{index}/1/1"),
                        };
                        text += &format!("{gap}{corner}");
                        if local[v] == u32::MAX {
                            local[v] = mesh.vertices.len() as u32;
                            mesh.vertices.push(Vec3::new(vertices[v].0, vertices[v].1, vertices[v].2));
                        }
                        corners.push(local[v]);
                    }
                    text += if comments { " # face" } else { "" };
                    text += end;
                    for c in 2..corners.len() {
                        mesh.indices.push([corners[0], corners[c - 1], corners[c]]);
                    }
                }
                if !mesh.indices.is_empty() {
                    want.push(mesh);
                }
            }
            let data = load_text(text.as_bytes()).unwrap();
            proptest::prop_assert_eq!(data.meshes.len(), want.len());
            for (got, want) in data.meshes.iter().zip(&want) {
                proptest::prop_assert_eq!(&got.name, &want.name);
                proptest::prop_assert_eq!(&got.indices, &want.indices);
                let bits = |m: &MeshData| m.vertices.iter().map(|v| v.to_array().map(f32::to_bits)).collect::<Vec<_>>();
                proptest::prop_assert_eq!(bits(got), bits(want));
            }
            proptest::prop_assert_eq!(data.instances.len(), want.len());
        }
    }
}
