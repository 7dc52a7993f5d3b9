//! The hand-made corpus in `tests/corrupt/`: every adversarial file gives a typed error or
//! a documented (partial) load — never a panic, never an allocation sized by a declared
//! count before it is checked against the data.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use std::path::Path;

/// What each file must do: `Err(fragment of the message)` or `Ok(triangles in the scene)`.
const EXPECTED: &[(&str, Result<usize, &str>)] = &[
    ("valid_triangle.gltf", Ok(1)),
    ("valid_triangle.glb", Ok(1)),
    ("truncated.glb", Err("malformed glTF")),
    ("wrong_magic.glb", Err("malformed glTF")),
    ("bad_json.gltf", Err("malformed glTF")),
    ("accessor_out_of_bounds.gltf", Err("1000 elements need")),
    ("buffer_length_lies.gltf", Err("declares 100000 bytes but holds 44")),
    ("index_past_vertex_count.gltf", Err("uses vertex 5 of 3")),
    ("missing_bin.gltf", Err("not_here.bin")),
    ("cyclic_nodes.gltf", Err("cycle")),
    // One node listed 20,000 times as a child once filled the walk's stack with 20,000
    // copies (N nodes × K listings from a small file: gigabytes); refused at the second.
    ("child_listed_20000_times.gltf", Err("node 1 is reached twice")),
    ("root_listed_twice.gltf", Err("node 0 is reached twice")),
    ("self_child.gltf", Err("cycle")),
    ("gigantic_count.gltf", Err("4000000000 elements need")),
    ("gigantic_chunk.glb", Err("malformed glTF")),
    ("empty.gltf", Err("malformed glTF")),
    // 10 000 nested nodes: walked without recursion; one instance at the bottom.
    ("deep_nesting.gltf", Ok(1)),
    // A strip of two indices holds no triangle: an empty mesh, not an error.
    ("short_strip.gltf", Ok(0)),
    // A Latin-1 byte in a comment: read as Latin-1 (with a warning), not refused.
    ("non_utf8.obj", Ok(1)),
    // Faces of 0, 1 and 2 vertices make no triangle and are dropped; the triangle stays.
    ("short_faces.obj", Ok(1)),
    ("negative_indices.obj", Ok(1)),
    ("negative_out_of_range.obj", Err("malformed OBJ")),
    // NaN and infinite vertices load; the BLAS leaves their triangles out (see the CLI test).
    ("nan_vertices.obj", Ok(2)),
    ("huge_coordinates.obj", Ok(2)),
    ("index_zero.obj", Err("malformed OBJ")),
    ("garbage_numbers.obj", Err("malformed OBJ")),
    ("binary_noise.obj", Err("malformed OBJ")),
    // Regressions from the fuzzer: each once panicked inside the gltf crate.
    ("position_accessor_out_of_range.gltf", Err("names accessor 7 of 2")),
    ("float_indices.gltf", Err("are not unsigned integer scalars")),
    ("integer_positions.gltf", Err("are not float VEC3")),
    ("zero_count_accessor.gltf", Ok(0)),
    ("glb_length_below_header.glb", Err("GLB header declares 4 bytes")),
    ("glb_version_1.glb", Err("GLB version 1")),
    // A scene reaches only its own folder: every other URI is refused before anything is
    // opened (the bytes of /etc/passwd once showed up as vertex indices, /dev/zero was read
    // until memory ran out).
    ("uri_absolute.gltf", Err("buffer 0 URI '/etc/passwd' refused: an absolute path")),
    ("uri_parent.gltf", Err("refused: '..' leads out of the scene's folder")),
    ("uri_percent_parent.gltf", Err("refused: '..' leads out of the scene's folder")),
    ("uri_dev_zero.gltf", Err("URI '/dev/zero' refused")),
    ("uri_file_scheme.gltf", Err("refused: the 'file:' scheme is not supported")),
    // A buffer in a file beside the glTF, the way exporters write them.
    ("external_buffer.gltf", Ok(1)),
    // 300 buffers naming one file: it is read once (see the test below).
    ("shared_buffer_300.gltf", Ok(1)),
    // Sizes are charged before allocating: 2^40 sparse elements without a buffer view
    // once aborted the process.
    (
        "sparse_without_view_huge.gltf",
        Err("mesh 0 primitive 0 positions needs 36.0 TiB, over the memory limit"),
    ),
    ("sparse_index_out_of_range.gltf", Err("sparse index 0 is 7, past the accessor's 3 elements")),
    // No silently wrong transforms or containers.
    ("non_unit_quaternion.gltf", Ok(1)),
    ("non_affine_matrix.gltf", Err("node 0: the matrix is not affine")),
    ("glb_trailing_bytes.glb", Err("GLB header declares 588 bytes, the file has 604")),
    ("glb_odd_chunk.glb", Err("has length 515, not a multiple of 4")),
    // Text that once loaded wrong or was refused without a line: a byte-order mark (it
    // hid the first vertex and shifted every index), CR-only line ends, Latin-1 names.
    ("bom.obj", Ok(1)),
    ("cr_only.obj", Ok(1)),
    ("latin1_names.obj", Ok(1)),
    // Loads; the BLAS leaves the triangle beyond the supported coordinate range out, and
    // counts it (see the CLI test).
    ("beyond_range.obj", Ok(2)),
];

#[test]
fn every_corrupt_file_has_its_documented_outcome() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corrupt");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| accel_import::Format::of(n.as_ref()).is_some())
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = EXPECTED.iter().map(|(n, _)| n.to_string()).collect();
    listed.sort();
    assert_eq!(on_disk, listed, "every corpus file needs an expected outcome");
    for (name, expected) in EXPECTED {
        let path = dir.join(name);
        let got = accel_import::load(&path);
        match (expected, &got) {
            (Ok(tris), Ok(data)) => assert_eq!(data.instanced_triangle_count(), *tris, "{name}"),
            (Err(fragment), Err(e)) => {
                let line = e.to_string();
                assert!(line.contains(fragment), "{name}: '{line}' lacks '{fragment}'");
                assert!(
                    line.starts_with(&path.display().to_string()),
                    "{name}: '{line}' does not start with the file"
                );
                assert!(!line.contains('\n'));
                assert!(
                    !matches!(e, accel_import::ImportError::Panicked { .. }),
                    "{name}: a parser panicked: {line}"
                );
            }
            _ => panic!(
                "{name}: expected {expected:?}, got {:?}",
                got.as_ref().map(|d| d.instanced_triangle_count())
            ),
        }
    }
}

#[test]
fn deep_nesting_accumulates_ten_thousand_transforms() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corrupt/deep_nesting.gltf");
    let data = accel_import::load(&path).unwrap();
    assert_eq!(data.instances.len(), 1);
    // 10 000 translations of 0.001 along x.
    let x = data.instances[0].world_from_object.w_axis.x;
    assert!((x - 10.0).abs() < 1e-2, "x = {x}");
}

fn corpus(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corrupt").join(name)
}

#[test]
fn files_read_as_meant_despite_a_bom_cr_line_ends_or_latin1() {
    let reference = accel_import::load(&corpus("valid_triangle.gltf")).unwrap();
    for name in ["bom.obj", "cr_only.obj", "latin1_names.obj"] {
        let data = accel_import::load(&corpus(name)).unwrap();
        assert_eq!(data.meshes[0].vertices, reference.meshes[0].vertices, "{name}");
        assert_eq!(data.meshes[0].indices, [[0, 1, 2]], "{name}");
    }
    let latin1 = accel_import::load(&corpus("latin1_names.obj")).unwrap();
    assert_eq!(latin1.meshes[0].name, "Sch\u{f6}nes_Haus");
}

#[test]
fn a_non_unit_quaternion_is_normalised_with_a_warning() {
    let data = accel_import::load(&corpus("non_unit_quaternion.gltf")).unwrap();
    let m = data.instances[0].world_from_object;
    // [0, 0, 0, 2] is the identity rotation at twice unit length: once, it scaled by 4.
    assert!(m.abs_diff_eq(accel_core::Affine3A::IDENTITY, 1e-6), "{m:?}");
    assert_eq!(data.warnings.len(), 1);
    assert!(data.warnings[0].contains("normalised 1 rotation quaternion(s)"), "{:?}", data.warnings);
}

#[test]
fn a_file_named_by_300_buffers_is_read_once() {
    // The corpus file loads; a megabyte buffer named 300 times would need 300 MB if each
    // name were read: within 64 MB it must be read once.
    assert_eq!(accel_import::load(&corpus("shared_buffer_300.gltf")).unwrap().instanced_triangle_count(), 1);
    let dir = std::env::temp_dir().join(format!("accel-import-300-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut bin = std::fs::read(corpus("external_buffer.bin")).unwrap();
    bin.resize(1 << 20, 0);
    std::fs::write(dir.join("big.bin"), &bin).unwrap();
    let json = std::fs::read_to_string(corpus("shared_buffer_300.gltf")).unwrap().replace(
        "\"byteLength\": 44, \"uri\": \"external_buffer.bin\"",
        &format!("\"byteLength\": {}, \"uri\": \"big.bin\"", 1 << 20),
    );
    assert_eq!(json.matches("big.bin").count(), 300);
    std::fs::write(dir.join("scene.gltf"), json).unwrap();
    let limits = accel_import::Limits::default().with_max_bytes(64 << 20);
    let data = accel_import::load_with(&dir.join("scene.gltf"), &limits).unwrap();
    assert_eq!(data.instanced_triangle_count(), 1);
    // The one file read is reported, for callers that must not overwrite it.
    assert_eq!(data.files_read, [dir.join("big.bin").canonicalize().unwrap()]);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn every_size_is_checked_against_the_limit_before_it_is_allocated() {
    let path = corpus("external_buffer.gltf");
    let file = std::fs::metadata(&path).unwrap().len();
    let limited =
        |bytes| accel_import::load_with(&path, &accel_import::Limits::default().with_max_bytes(bytes));
    match limited(file - 1) {
        Err(accel_import::ImportError::OverLimit { what, .. }) => assert_eq!(what, "the file"),
        other => panic!("{other:?}"),
    }
    // The least limit it loads in: the file, its buffer, and what they parse into.
    let (mut low, mut high) = (file, 1 << 20);
    assert!(limited(high).is_ok());
    while high - low > 1 {
        let mid = (low + high) / 2;
        if limited(mid).is_ok() { high = mid } else { low = mid }
    }
    assert!(high >= file + 44, "the 44-byte buffer is charged");
    assert!(matches!(limited(high - 1), Err(accel_import::ImportError::OverLimit { .. })));
}
