//! OBJ through tobj.

use crate::{ImportError, InstanceData, MeshData, SceneData};
use accel_core::{Mat4, Vec3};
use std::io::Read;
use std::path::Path;

/// The most a `.obj.gz` may expand to: a cap on memory against decompression bombs (the
/// largest real OBJ scenes are a few GiB of text).
const MAX_GUNZIPPED: u64 = 8 << 30;

/// Decompresses a `.obj.gz` and loads it.
pub(crate) fn load_gz(path: &Path, bytes: &[u8]) -> Result<SceneData, ImportError> {
    load(path, &gunzip(path, bytes, MAX_GUNZIPPED)?)
}

/// The gzip stream's content, refused past `limit` bytes.
fn gunzip(path: &Path, bytes: &[u8], limit: u64) -> Result<Vec<u8>, ImportError> {
    let mut text = Vec::new();
    flate2::read::MultiGzDecoder::new(bytes)
        .take(limit + 1)
        .read_to_end(&mut text)
        .map_err(|e| ImportError::obj(path, format!("bad gzip data: {e}")))?;
    if text.len() as u64 > limit {
        return Err(ImportError::obj(path, format!("expands past {limit} bytes")));
    }
    Ok(text)
}

/// Loads OBJ text: every object/group is a mesh with one identity instance.
pub(crate) fn load(path: &Path, bytes: &[u8]) -> Result<SceneData, ImportError> {
    let options = load_options();
    // tobj reads `l a b c …` polylines as faces and would triangulate them, and refuses a
    // whole file over one `f` without vertices: drop both first.
    let (text, polylines, empty_faces) = without_polylines(bytes);
    let mut reader = std::io::BufReader::new(text.as_slice());
    // Materials are not needed: refusing every .mtl also makes a missing one harmless.
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &options, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| ImportError::obj(path, e.to_string()))?;
    let mut data = SceneData::default();
    if polylines > 0 {
        data.warnings.push(format!("skipped {polylines} line element(s) ('l')"));
    }
    if empty_faces > 0 {
        data.warnings.push(format!("skipped {empty_faces} face(s) without vertices"));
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

/// The OBJ text without its `l` (polyline) statements and its `f` statements that name no
/// vertex, with how many of each were removed.
fn without_polylines(bytes: &[u8]) -> (Vec<u8>, usize, usize) {
    let mut out = Vec::with_capacity(bytes.len());
    let (mut polylines, mut empty_faces) = (0, 0);
    for line in bytes.split_inclusive(|&b| b == b'\n') {
        let mut words = line.split(|b| b.is_ascii_whitespace()).filter(|w| !w.is_empty());
        let keyword = words.next();
        let drop = match keyword {
            Some(b"l") => {
                polylines += 1;
                true
            }
            Some(b"f") if words.next().is_none() => {
                empty_faces += 1;
                true
            }
            _ => false,
        };
        if drop {
            out.push(b'\n'); // keep line numbers in tobj's messages stable
        } else {
            out.extend_from_slice(line);
        }
    }
    (out, polylines, empty_faces)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polylines_are_removed_and_faces_kept() {
        let text = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nl 1 2 3 4\n  l 1 2\nf 1 2 3\nlabel\n";
        let (out, n, empty) = without_polylines(text);
        assert_eq!((n, empty), (2, 0));
        assert_eq!(out, b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n\n\nf 1 2 3\nlabel\n");
        let data = load(Path::new("t.obj"), text).unwrap();
        assert_eq!(data.mesh_triangle_count(), 1);
        assert_eq!(data.warnings, ["skipped 2 line element(s) ('l')"]);
        let lines_only = load(Path::new("t.obj"), b"v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2 3\n").unwrap();
        assert!(lines_only.meshes.is_empty());
    }

    #[test]
    fn gzip_expansion_is_capped() {
        use std::io::Write;
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        enc.write_all(&vec![b'#'; 1 << 20]).unwrap();
        let gz = enc.finish().unwrap();
        assert!(gz.len() < 10_000, "a compact bomb: {} bytes", gz.len());
        let err = gunzip(Path::new("bomb.obj.gz"), &gz, 1 << 16).unwrap_err().to_string();
        assert!(err.starts_with("bomb.obj.gz: ") && err.contains("expands past 65536 bytes"), "{err}");
        assert_eq!(gunzip(Path::new("ok.obj.gz"), &gz, 1 << 21).unwrap().len(), 1 << 20);
    }

    #[test]
    fn quads_and_polygons_are_fanned_and_groups_are_meshes() {
        let text =
            b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\ng a\nf 1 2 3 4\ng b\nf 1 2 3 4 5\nf -1 -2 -3\n";
        let data = load(Path::new("t.obj"), text).unwrap();
        assert_eq!(data.meshes.len(), 2);
        assert_eq!(data.meshes[0].indices.len(), 2);
        assert_eq!(data.meshes[1].indices.len(), 4);
        assert_eq!(data.instances.len(), 2);
        assert_eq!(data.meshes[1].name, "b");
        assert!(
            load(Path::new("bad.obj"), b"v 0 0 0\nf 1 2 9\n")
                .unwrap_err()
                .to_string()
                .starts_with("bad.obj: ")
        );
    }
}
