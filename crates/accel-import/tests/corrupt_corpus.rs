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
    ("self_child.gltf", Err("cycle")),
    ("gigantic_count.gltf", Err("4000000000 elements need")),
    ("gigantic_chunk.glb", Err("malformed glTF")),
    ("empty.gltf", Err("malformed glTF")),
    // 10 000 nested nodes: walked without recursion; one instance at the bottom.
    ("deep_nesting.gltf", Ok(1)),
    // A strip of two indices holds no triangle: an empty mesh, not an error.
    ("short_strip.gltf", Ok(0)),
    ("non_utf8.obj", Err("malformed OBJ")),
    // Faces of 0, 1 and 2 vertices are dropped (tobj: no face / points / lines); the triangle stays.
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
];

#[test]
fn every_corrupt_file_has_its_documented_outcome() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corrupt");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "README.md")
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
