//! OBJ through tobj, after one pass of our own over the text that makes it what tobj
//! reads reliably: a UTF-8 byte-order mark dropped, lone CR line ends made LF, lines that
//! are not UTF-8 read as Latin-1 (as old exporters write names), binary data refused with
//! its line, polylines and empty faces removed — and every statement's memory counted the
//! way tobj will allocate it, so it is checked against the limit before tobj runs.
//! Statements are split into words as tobj splits them (`str::split_whitespace`, Unicode
//! spaces included), so what is counted and removed is what tobj would read.

use crate::limits::Budget;
use crate::{ImportError, InstanceData, MeshData, SceneData};
use accel_core::{Affine3A, MeshId, Vec3};
use std::borrow::Cow;
use std::io::Read;
use std::path::Path;

/// Decompresses a `.obj.gz` and loads it.
pub(crate) fn load_gz(path: &Path, bytes: &[u8], budget: &mut Budget) -> Result<SceneData, ImportError> {
    let text = gunzip(path, bytes, budget)?;
    load(path, text, budget)
}

/// The gzip stream's content. Its lines are costed as they come out, so a decompression
/// bomb is refused once the text and what it parses into pass the budget, not at its end.
fn gunzip(path: &Path, bytes: &[u8], budget: &mut Budget) -> Result<Vec<u8>, ImportError> {
    let mut decoder = flate2::read::MultiGzDecoder::new(bytes);
    let mut text = Vec::new();
    let mut chunk = vec![0u8; 1 << 20];
    let mut cost = ParseCost::default();
    let mut costed = 0;
    loop {
        let n =
            decoder.read(&mut chunk).map_err(|e| ImportError::obj(path, format!("bad gzip data: {e}")))?;
        if n == 0 {
            break;
        }
        budget.check("the decompressed text", (text.len() + n) as u64 * 2)?;
        text.extend_from_slice(&chunk[..n]);
        // Whole lines only; the rest waits for the next chunk. (CR alone counts as a line
        // end here too: a split CRLF only adds an empty line, which costs nothing.)
        if let Some(last) = text[costed..].iter().rposition(|&b| b == b'\n' || b == b'\r') {
            let end = costed + last;
            for line in text[costed..end].split(|&b| b == b'\n' || b == b'\r') {
                cost.add(&decode(line).0);
            }
            costed = end + 1;
            budget.check("the decompressed text with its geometry", text.len() as u64 + cost.bytes())?;
        }
    }
    // The vector's spare capacity is given back; the text stays charged while it is parsed.
    text.shrink_to_fit();
    budget.charge("the decompressed text", text.len() as u64, 1)?;
    Ok(text)
}

/// What tobj allocates for the statements of a text (with its vectors' spare capacity),
/// and what the loader keeps of them.
#[derive(Default, Debug, PartialEq, Eq)]
struct ParseCost {
    /// `v` statements.
    vertices: u64,
    /// `vt` and `vn` statements.
    attributes: u64,
    /// `f` statements with at least one corner.
    faces: u64,
    /// Their corners.
    corners: u64,
    /// Triangles the faces fan into.
    triangles: u64,
    /// `o` and `g` statements (each may start a mesh).
    objects: u64,
}

impl ParseCost {
    /// A position: tobj's three floats and the loader's `Vec3`.
    const VERTEX: u64 = 36;
    /// A texture coordinate or normal: up to three floats.
    const ATTRIBUTE: u64 = 24;
    /// A face: tobj's face record (104 bytes whatever the corner count).
    const FACE: u64 = 208;
    /// A corner: its index triple in the face, its entry in tobj's index map, its indices.
    const CORNER: u64 = 120;
    /// A triangle as tobj's and the loader's index triples.
    const TRIANGLE: u64 = 36;
    /// An object: tobj's model and mesh records, the loader's mesh and instance.
    const OBJECT: u64 = 1024;

    /// Counts one line, split as tobj splits it; returns whether it is a statement the
    /// cleaning removes (a polyline, or a face without vertices).
    fn add(&mut self, line: &str) -> Removed {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => self.vertices += 1,
            Some("vt" | "vn") => self.attributes += 1,
            Some("o" | "g") => self.objects += 1,
            Some("l") => return Removed::Polyline,
            Some("f") => {
                let corners = words.count() as u64;
                if corners == 0 {
                    return Removed::EmptyFace;
                }
                self.faces += 1;
                self.corners += corners;
                self.triangles += corners.saturating_sub(2);
            }
            _ => {}
        }
        Removed::No
    }

    /// Bytes in all.
    fn bytes(&self) -> u64 {
        [
            (self.vertices, Self::VERTEX),
            (self.attributes, Self::ATTRIBUTE),
            (self.faces, Self::FACE),
            (self.corners, Self::CORNER),
            (self.triangles, Self::TRIANGLE),
            (self.objects, Self::OBJECT),
        ]
        .iter()
        .fold(0u64, |sum, &(n, each)| sum.saturating_add(n.saturating_mul(each)))
    }
}

/// Whether the cleaning removes a line.
enum Removed {
    No,
    Polyline,
    EmptyFace,
}

/// A line as text: UTF-8 as it is, anything else as Latin-1 (where every byte is a
/// character); says which.
fn decode(line: &[u8]) -> (Cow<'_, str>, bool) {
    match std::str::from_utf8(line) {
        Ok(text) => (Cow::Borrowed(text), false),
        Err(_) => (Cow::Owned(line.iter().map(|&b| b as char).collect()), true),
    }
}

/// Loads OBJ text: every object/group is a mesh with one identity instance.
pub(crate) fn load(path: &Path, bytes: Vec<u8>, budget: &mut Budget) -> Result<SceneData, ImportError> {
    let options = load_options();
    let cleaned = clean(path, bytes, budget)?;
    budget.charge("the statements as parsed", cleaned.cost.bytes(), 1)?;
    let mut reader = std::io::BufReader::new(cleaned.text.as_slice());
    // Materials are not needed: refusing every .mtl also makes a missing one harmless.
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &options, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| ImportError::obj(path, e.to_string()))?;
    let mut data = SceneData::default();
    if cleaned.polylines > 0 {
        data.warnings.push(format!("skipped {} line element(s) ('l')", cleaned.polylines));
    }
    if cleaned.empty_faces > 0 {
        data.warnings.push(format!("skipped {} face(s) without vertices", cleaned.empty_faces));
    }
    if cleaned.latin1 {
        data.warnings.push("the file is not UTF-8: read as Latin-1".into());
    }
    let mut empty = 0;
    for model in models {
        let mesh = model.mesh;
        if mesh.indices.is_empty() {
            // Only points, lines or faces of fewer than three vertices: nothing to trace.
            empty += 1;
            continue;
        }
        if mesh.positions.len() % 3 != 0 || mesh.indices.len() % 3 != 0 {
            return Err(ImportError::obj(
                path,
                format!("object '{}' has incomplete vertices or faces", model.name),
            ));
        }
        let vertices: Vec<Vec3> =
            mesh.positions.chunks_exact(3).map(|p| Vec3::new(p[0], p[1], p[2])).collect();
        let indices: Vec<[u32; 3]> = mesh.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        if let Some(bad) = mesh.indices.iter().find(|&&i| i as usize >= vertices.len()) {
            return Err(ImportError::obj(
                path,
                format!("object '{}' uses vertex {bad} of {}", model.name, vertices.len()),
            ));
        }
        let id = data.meshes.len() as u32;
        data.instances.push(InstanceData {
            mesh: MeshId(id),
            world_from_object: Affine3A::IDENTITY,
            name: model.name.clone(),
        });
        data.meshes.push(MeshData { name: model.name, vertices, indices });
    }
    if empty > 0 {
        data.warnings.push(format!("skipped {empty} object(s) without triangles"));
    }
    Ok(data)
}

/// Fan triangulation, points and lines ignored. Set field by field: tobj has more fields
/// behind features that another crate in a build may enable.
#[allow(clippy::field_reassign_with_default)]
fn load_options() -> tobj::LoadOptions {
    let mut options = tobj::LoadOptions::default();
    options.triangulate = true;
    options.single_index = false;
    options.ignore_points = true;
    options.ignore_lines = true;
    options
}

/// OBJ text as tobj gets it, with what the cleaning found.
struct Cleaned {
    text: Vec<u8>,
    /// `l` statements removed.
    polylines: usize,
    /// `f` statements without vertices removed.
    empty_faces: usize,
    /// What parsing the text will allocate.
    cost: ParseCost,
    /// Some lines were not UTF-8 and were read as Latin-1.
    latin1: bool,
}

/// Cleans OBJ text for tobj (see the module notes), in place where it can. Removed
/// statements become spaces, so line numbers and columns stay those of the file.
fn clean(path: &Path, mut bytes: Vec<u8>, budget: &mut Budget) -> Result<Cleaned, ImportError> {
    if bytes.starts_with(b"\xEF\xBB\xBF") {
        bytes.drain(..3);
    }
    // A CR that does not start a CRLF ends a line, as on old Macs (CR before LF is
    // whitespace to tobj).
    for i in 0..bytes.len() {
        if bytes[i] == b'\r' && bytes.get(i + 1) != Some(&b'\n') {
            bytes[i] = b'\n';
        }
    }
    let mut out =
        Cleaned { text: Vec::new(), polylines: 0, empty_faces: 0, cost: ParseCost::default(), latin1: false };
    let mut start = 0;
    for number in 1.. {
        let end = bytes[start..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |at| start + at);
        let line = &bytes[start..end];
        if let Some(at) = line.iter().position(|&b| b < 0x20 && !matches!(b, b'\t' | b'\r' | 0x0C)) {
            return Err(ImportError::obj(
                path,
                format!(
                    "line {number}: byte 0x{:02x} at column {}: binary data, not OBJ text",
                    line[at],
                    at + 1
                ),
            ));
        }
        let (text, latin1) = decode(line);
        out.latin1 |= latin1;
        let removed = out.cost.add(&text);
        drop(text);
        match removed {
            Removed::No => {}
            Removed::Polyline => out.polylines += 1,
            Removed::EmptyFace => out.empty_faces += 1,
        }
        if !matches!(removed, Removed::No) {
            bytes[start..end].fill(b' ');
        }
        if end == bytes.len() {
            break;
        }
        start = end + 1;
    }
    if !out.latin1 {
        out.text = bytes;
        return Ok(out);
    }
    // Each Latin-1 byte takes two in UTF-8.
    budget.charge("the text as UTF-8", bytes.len() as u64, 2)?;
    let mut text = Vec::with_capacity(bytes.len() * 2);
    for (number, line) in bytes.split(|&b| b == b'\n').enumerate() {
        if number > 0 {
            text.push(b'\n');
        }
        text.extend_from_slice(decode(line).0.as_bytes());
    }
    out.text = text;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Limits;

    fn load_text(text: &[u8]) -> Result<SceneData, ImportError> {
        load(Path::new("t.obj"), text.to_vec(), &mut Budget::new(Path::new("t.obj"), &Limits::default()))
    }

    #[test]
    fn polylines_are_removed_and_faces_kept() {
        let text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nl 1 2 3 4\n  l 1 2\nf 1 2 3\nlabel\n";
        let mut budget = Budget::new(Path::new("t.obj"), &Limits::default());
        let out = clean(Path::new("t.obj"), text.to_vec(), &mut budget).unwrap();
        assert_eq!((out.polylines, out.empty_faces, out.cost.vertices, out.cost.triangles), (2, 0, 4, 1));
        assert_eq!(out.text, b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n         \n       \nf 1 2 3\nlabel\n");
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
    fn every_statement_is_charged_before_tobj_reads_it() {
        let text = "v 0 0 0\n".repeat(1000) + &"f 1 2 3 4\n".repeat(500);
        let path = Path::new("many.obj");
        let mut budget = Budget::new(path, &Limits::default().with_max_bytes(20_000));
        let err = load(path, text.into_bytes(), &mut budget).unwrap_err().to_string();
        // 1000 × 36 + 500 × (208 + 4 × 120 + 2 × 36) bytes.
        assert!(err.contains("the statements as parsed needs 406.2 KiB"), "{err}");
        // Faces of one or two corners cost tobj a face record each, though they make no
        // triangle: they are charged too.
        let mut cost = ParseCost::default();
        cost.add("f 1");
        assert_eq!(cost.bytes(), ParseCost::FACE + ParseCost::CORNER);
    }

    #[test]
    fn statements_split_as_tobj_splits_them() {
        // A polyline or vertex keyword followed by a Unicode space is what tobj reads:
        // counted and removed alike (a 3-point polyline once became a triangle).
        let text = "v\u{3000}0 0 0\nv 1 0 0\nv 0 1 0\nl\u{a0}1 2 3\n";
        let data = load_text(text.as_bytes()).unwrap();
        assert_eq!(data.mesh_triangle_count(), 0, "the polyline is not a triangle");
        assert_eq!(
            data.warnings,
            ["skipped 1 line element(s) ('l')", "skipped 1 object(s) without triangles"]
        );
        let mut cost = ParseCost::default();
        cost.add("v\u{3000}0 0 0");
        assert_eq!(cost.vertices, 1);
    }

    #[test]
    fn a_gzip_bomb_stops_at_the_budget_not_at_its_end() {
        use std::io::Write;
        // 64 MiB of the costliest line there is (`f 1`: a face record for 4 bytes of
        // text), in a few hundred KiB.
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        enc.write_all(&b"f 1\n".repeat(1 << 24)).unwrap();
        let gz = enc.finish().unwrap();
        let path = Path::new("bomb.obj.gz");
        let mut budget = Budget::new(path, &Limits::default().with_max_bytes(64 << 20));
        let err = gunzip(path, &gz, &mut budget).unwrap_err().to_string();
        assert!(err.contains("the decompressed text with its geometry needs"), "{err}");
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
    }

    #[test]
    fn quads_and_polygons_are_fanned_and_groups_are_meshes() {
        let text =
            b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\ng a\nf 1 2 3 4\ng b\nf 1 2 3 4 5\nf -1 -2 -3\n";
        let data = load_text(text).unwrap();
        assert_eq!(data.meshes.len(), 2);
        assert_eq!(data.meshes[0].indices.len(), 2);
        assert_eq!(data.meshes[1].indices.len(), 4);
        assert_eq!(data.instances.len(), 2);
        assert_eq!(data.meshes[1].name, "b");
        assert!(load_text(b"v 0 0 0\nf 1 2 9\n").unwrap_err().to_string().starts_with("t.obj: "));
    }
}
