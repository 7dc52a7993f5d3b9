//! OBJ through tobj, after one pass of our own over the text that makes it what tobj
//! reads reliably: a UTF-8 byte-order mark dropped, CR-only line ends made LF, Latin-1
//! bytes (as old exporters write in names) decoded, binary data refused with its line,
//! polylines and empty faces removed — and the vertices and triangles counted, so their
//! memory is checked against the limit before tobj allocates it.

use crate::limits::Budget;
use crate::{ImportError, InstanceData, MeshData, SceneData};
use accel_core::{Mat4, Vec3};
use std::io::Read;
use std::path::Path;

/// Decompresses a `.obj.gz` (at most what the budget has room for) and loads it.
pub(crate) fn load_gz(path: &Path, bytes: &[u8], budget: &mut Budget) -> Result<SceneData, ImportError> {
    let text = gunzip(path, bytes, budget)?;
    load(path, text, budget)
}

/// The gzip stream's content, refused as soon as it expands past what the budget could
/// hold: the text and, at the least, what the densest OBJ text (`v 0 0 0` lines) parses
/// into. A decompression bomb stops there, not at its end.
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
        let len = (text.len() + n) as u64;
        budget.check("the decompressed text with its geometry", len.saturating_mul(DENSEST_TEXT_COST) / 8)?;
        text.extend_from_slice(&chunk[..n]);
    }
    budget.charge("the decompressed text", text.len() as u64, 1)?;
    Ok(text)
}

/// What 8 bytes of the densest OBJ text (`v 0 0 0\n`) cost: themselves and a vertex.
const DENSEST_TEXT_COST: u64 = 8 + BYTES_PER_VERTEX;

/// Bytes a vertex and a triangle take while loading: as tobj reads them (with its vectors'
/// spare capacity) and as kept.
const BYTES_PER_VERTEX: u64 = 36;
const BYTES_PER_TRIANGLE: u64 = 36;

/// Loads OBJ text: every object/group is a mesh with one identity instance.
pub(crate) fn load(path: &Path, bytes: Vec<u8>, budget: &mut Budget) -> Result<SceneData, ImportError> {
    let options = load_options();
    let cleaned = clean(path, bytes, budget)?;
    budget.charge("the vertices", cleaned.vertices, BYTES_PER_VERTEX)?;
    budget.charge("the triangles", cleaned.triangles, BYTES_PER_TRIANGLE)?;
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
            mesh: id,
            world_from_object: Mat4::IDENTITY,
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
    /// `v` statements.
    vertices: u64,
    /// Triangles the `f` statements fan into.
    triangles: u64,
    /// The text was not UTF-8 and was read as Latin-1.
    latin1: bool,
}

/// Cleans OBJ text for tobj (see the module notes), in place where it can. Removed
/// statements leave an empty line, so line numbers stay those of the file.
fn clean(path: &Path, mut bytes: Vec<u8>, budget: &mut Budget) -> Result<Cleaned, ImportError> {
    if bytes.starts_with(b"\xEF\xBB\xBF") {
        bytes.drain(..3);
    }
    // Old Mac line ends: CR alone ends a line. (CR before LF is whitespace to tobj.)
    if !bytes.contains(&b'\n') {
        for b in bytes.iter_mut().filter(|b| **b == b'\r') {
            *b = b'\n';
        }
    }
    let mut out =
        Cleaned { text: Vec::new(), polylines: 0, empty_faces: 0, vertices: 0, triangles: 0, latin1: false };
    for (number, line) in bytes.split_mut(|&b| b == b'\n').enumerate() {
        if let Some(at) = line.iter().position(|&b| b < 0x20 && !matches!(b, b'\t' | b'\r' | 0x0C)) {
            return Err(ImportError::obj(
                path,
                format!(
                    "line {}: byte 0x{:02x} at column {}: binary data, not OBJ text",
                    number + 1,
                    line[at],
                    at + 1
                ),
            ));
        }
        let mut words = line.split(|b| b.is_ascii_whitespace()).filter(|w| !w.is_empty());
        match words.next() {
            Some(b"l") => {
                out.polylines += 1;
                line.fill(b' ');
            }
            Some(b"f") => {
                let corners = words.count() as u64;
                if corners == 0 {
                    out.empty_faces += 1;
                    line.fill(b' ');
                }
                out.triangles += corners.saturating_sub(2);
            }
            Some(b"v") => out.vertices += 1,
            _ => {}
        }
    }
    if std::str::from_utf8(&bytes).is_ok() {
        out.text = bytes;
        return Ok(out);
    }
    // Lines that are not UTF-8 are read as Latin-1, where every byte is a character:
    // names come out as their authors wrote them. Each such byte takes two in UTF-8.
    out.latin1 = true;
    budget.charge("the text as UTF-8", bytes.len() as u64, 2)?;
    let mut text = Vec::with_capacity(bytes.len() * 2);
    for (number, line) in bytes.split(|&b| b == b'\n').enumerate() {
        if number > 0 {
            text.push(b'\n');
        }
        match std::str::from_utf8(line) {
            Ok(_) => text.extend_from_slice(line),
            Err(_) => text.extend(line.iter().map(|&b| b as char).collect::<String>().bytes()),
        }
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
        assert_eq!((out.polylines, out.empty_faces, out.vertices, out.triangles), (2, 0, 4, 1));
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
        assert!(
            err.to_string().starts_with("bomb.obj.gz: the decompressed text with its geometry needs "),
            "{err}"
        );
        let mut roomy = Budget::new(path, &Limits::default().with_max_bytes(6 << 20));
        assert_eq!(gunzip(path, &gz, &mut roomy).unwrap().len(), 1 << 20);
    }

    #[test]
    fn the_vertices_and_triangles_are_charged_before_tobj_reads_them() {
        let text = "v 0 0 0\n".repeat(1000) + &"f 1 2 3 4\n".repeat(500);
        let path = Path::new("many.obj");
        let mut budget = Budget::new(path, &Limits::default().with_max_bytes(20_000));
        let err = load(path, text.into_bytes(), &mut budget).unwrap_err().to_string();
        assert!(err.contains("the vertices needs 35.2 KiB"), "{err}");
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
