//! The loaders against real files from the scenes folder (`accel_testdata::scenes`, read in
//! place, never copied): triangle counts equal the independently counted ones in
//! `scenes.tsv`, and every malformed file gives a typed error or a load — never a panic.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_testdata::scenes;

#[test]
fn triangle_counts_match_the_independent_count() {
    let Some(dir) = scenes() else { return };
    let table = std::fs::read_to_string(dir.join("scenes.tsv")).unwrap();
    let mut checked = 0;
    for line in table.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let cols: Vec<&str> = line.split('\t').collect();
        let (file, once, in_scene): (&str, usize, usize) =
            (cols[0], cols[1].parse().unwrap(), cols[2].parse().unwrap());
        let data = accel_import::load(&dir.join(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(data.mesh_triangle_count(), once, "{file}: triangles per mesh once");
        assert_eq!(data.instanced_triangle_count(), in_scene, "{file}: triangles in the default scene");
        checked += 1;
    }
    assert!(checked >= 40, "only {checked} scenes checked");
    eprintln!("{checked} scenes match scenes.tsv");
}

#[test]
fn malformed_files_never_panic() {
    let Some(dir) = scenes() else { return };
    let mut files = Vec::new();
    let mut stack = vec![dir.join("malformed")];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if accel_import::Format::of(&p).is_some() {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(files.len() > 50, "found only {} malformed files", files.len());
    for f in &files {
        // A panic here fails the test: the loader must contain every one.
        match accel_import::load(f) {
            Ok(d) => eprintln!(
                "loads  {}: {} meshes, {} triangles",
                f.strip_prefix(&dir).unwrap().display(),
                d.meshes.len(),
                d.instanced_triangle_count()
            ),
            Err(e) => {
                let line = e.to_string();
                assert!(!line.contains('\n'), "multi-line error: {line}");
                assert!(
                    line.contains(&*f.file_name().unwrap().to_string_lossy()),
                    "error does not name the file: {line}"
                );
                eprintln!("error  {line}");
            }
        }
    }
}
