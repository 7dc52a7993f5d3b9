//! `accel build` and saved BVH files end to end: every command takes a saved file where
//! it takes a scene and answers as it does on the scene, and a damaged or misused file
//! is one error line naming it, never a panic.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use common::{accel, assert_one_line_error, scratch};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// An OBJ of six objects, each placed once (so the build merges them for rays): ridged
/// sheets at different heights, one with a degenerate and one with a NaN triangle (left
/// out of the build, so the saved file must give them back as left out).
fn objects_obj(dir: &Path) -> PathBuf {
    let mut text = String::new();
    let mut next = 1;
    for k in 0..6 {
        writeln!(text, "o sheet_{k}").unwrap();
        let n = 12;
        for i in 0..=n {
            for j in 0..=n {
                let (x, z) = (i as f32 * 0.5 + k as f32 * 3.0, j as f32 * 0.5);
                writeln!(text, "v {x} {} {z}", ((i + j + k) % 3) as f32 * 0.2 + k as f32 * 0.1).unwrap();
            }
        }
        for i in 0..n {
            for j in 0..n {
                let a = next + i * (n + 1) + j;
                writeln!(text, "f {a} {} {}", a + n + 1, a + 1).unwrap();
                writeln!(text, "f {} {} {}", a + 1, a + n + 1, a + n + 2).unwrap();
            }
        }
        next += (n + 1) * (n + 1);
        if k == 2 {
            writeln!(text, "f {} {} {}", next - 1, next - 1, next - 2).unwrap();
        }
    }
    writeln!(text, "o broken\nv nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nv 1 1 1\nv 1 0 1").unwrap();
    writeln!(text, "f {} {} {}\nf {} {} {}", next, next + 1, next + 2, next + 3, next + 4, next + 5).unwrap();
    let path = dir.join("objects.obj");
    std::fs::write(&path, text).unwrap();
    path
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `accel build SCENE -o FILE`, checked.
fn build(scene: Option<&Path>, out: &Path) -> serde_json::Value {
    let mut args = vec!["build"];
    args.extend(scene.map(s));
    args.extend(["-o", s(out), "--json"]);
    let run = accel(&args);
    assert_eq!(run.code, 0, "{}", run.stderr);
    run.json()
}

/// The same command (`{scene}` for the scene, `{out}` for its output) on the scene and
/// on its saved file: both succeed, and the outputs are the same, byte for byte.
fn same_output(dir: &Path, scene: &Path, saved: &Path, args: &[&str], out_name: &str) {
    let mut outputs = Vec::new();
    for (k, source) in [scene, saved].iter().enumerate() {
        let out = dir.join(format!("{k}-{out_name}"));
        let all: Vec<&str> = args
            .iter()
            .map(|a| match *a {
                "{out}" => s(&out),
                "{scene}" => s(source),
                other => other,
            })
            .collect();
        let run = accel(&all);
        assert_eq!(run.code, 0, "{all:?}: {}", run.stderr);
        outputs.push(std::fs::read(&out).unwrap());
    }
    assert!(outputs[0] == outputs[1], "{args:?}: the saved file's output differs");
}

#[test]
fn every_command_answers_on_a_saved_file_as_on_its_scene() {
    let dir = scratch("saved-commands");
    let scene = objects_obj(&dir);
    let saved = dir.join("objects.accel");
    let report = build(Some(&scene), &saved);
    assert_eq!(report["meshes"], 7);
    assert_eq!(report["baked_instances"], 7);
    assert_eq!(report["file_bytes"].as_u64().unwrap(), std::fs::metadata(&saved).unwrap().len());
    let points = dir.join("q.points");
    std::fs::write(&points, "1 0.5 1\n7 2 3\n-4 0 0\n12 0.3 5.5\n").unwrap();
    let boxes = dir.join("q.boxes");
    std::fs::write(&boxes, "0 0 0 4 1 6\n5 -1 0 20 2 1\n").unwrap();
    same_output(
        &dir,
        &scene,
        &saved,
        &["trace", "{scene}", "--random", "4000", "--seed", "5", "--hits", "{out}"],
        "r.hits",
    );
    same_output(
        &dir,
        &scene,
        &saved,
        &["trace", "{scene}", "--random", "2000", "--any-hit", "--hits", "{out}"],
        "a.hits",
    );
    same_output(
        &dir,
        &scene,
        &saved,
        &["trace", "{scene}", "--camera", "48", "27", "--hits", "{out}"],
        "c.hits",
    );
    same_output(
        &dir,
        &scene,
        &saved,
        &["query", "{scene}", "--points", s(&points), "--out", "{out}"],
        "p.out",
    );
    same_output(&dir, &scene, &saved, &["query", "{scene}", "--aabbs", s(&boxes), "--out", "{out}"], "b.out");
    same_output(
        &dir,
        &scene,
        &saved,
        &["query", "nearest", "{scene}", "--points", s(&points), "--out", "{out}"],
        "n.out",
    );
    same_output(
        &dir,
        &scene,
        &saved,
        &["render", "{scene}", "-o", "{out}", "--width", "64", "--height", "48"],
        "r.png",
    );
    let from_scene = accel(&["stats", s(&scene), "--json"]).json();
    let run = accel(&["stats", s(&saved), "--json"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let from_file = run.json();
    for key in
        ["triangles", "unique_triangles", "excluded_triangles", "meshes", "instances", "bounds", "baked"]
    {
        assert_eq!(from_file[key], from_scene[key], "stats {key}");
    }
    assert_eq!(
        (from_file["saved_file"].clone(), from_scene["saved_file"].clone()),
        (true.into(), false.into())
    );
    assert_eq!(from_file["totals"]["build_seconds"], 0.0);
    let names = |j: &serde_json::Value| -> Vec<String> {
        j["blas"].as_array().unwrap().iter().map(|b| b["name"].as_str().unwrap().to_owned()).collect()
    };
    assert_eq!(names(&from_file), names(&from_scene));
    assert_eq!(names(&from_file)[6], "broken");
    // The file keeps no corners of the two triangles the build left out: validate counts
    // them as degenerate.
    let checked = accel(&["validate", s(&saved)]);
    assert_eq!(checked.code, 0, "{}", checked.stdout);
    assert!(checked.stdout.contains("2 degenerate (no area) triangle(s) excluded"), "{}", checked.stdout);
    let moved = accel(&["animate", s(&saved), "--frames", "3", "--json"]);
    assert_eq!(moved.code, 0, "{}", moved.stderr);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_demo_scene_saved_traces_as_built() {
    let dir = scratch("saved-demo");
    let saved = dir.join("demo.accel");
    let report = build(None, &saved);
    assert_eq!((report["meshes"].clone(), report["instances"].clone()), (5.into(), 407.into()));
    let hits = |source: Option<&Path>, name: &str| {
        let out = dir.join(name);
        let mut args = vec!["trace"];
        args.extend(source.map(s));
        args.extend(["--random", "3000", "--hits", s(&out)]);
        let run = accel(&args);
        assert_eq!(run.code, 0, "{}", run.stderr);
        std::fs::read(out).unwrap()
    };
    assert!(hits(None, "built.hits") == hits(Some(&saved), "loaded.hits"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_damaged_or_misused_saved_file_is_one_error_line() {
    let dir = scratch("saved-errors");
    let scene = objects_obj(&dir);
    let saved = dir.join("objects.accel");
    build(Some(&scene), &saved);
    let good = std::fs::read(&saved).unwrap();
    // Build flags do not apply to a file that is built already.
    assert_one_line_error(&accel(&["stats", s(&saved), "--builder", "median"]), s(&saved));
    assert_one_line_error(&accel(&["trace", s(&saved), "--random", "10", "--watertight"]), s(&saved));
    let cases: [(&str, Vec<u8>, &str); 4] = [
        ("truncated.accel", good[..good.len() / 2].to_vec(), "truncated"),
        ("header-only.accel", good[..70].to_vec(), "truncated"),
        (
            "flipped.accel",
            {
                let mut b = good.clone();
                let at = b.len() - 100;
                b[at] ^= 0x04;
                b
            },
            "checksum",
        ),
        (
            "newer.accel",
            {
                let mut b = good.clone();
                b[12] = b[12].wrapping_add(1);
                b
            },
            "format version",
        ),
    ];
    for (name, bytes, why) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        for args in
            [vec!["stats", s(&path)], vec!["trace", s(&path), "--random", "5"], vec!["validate", s(&path)]]
        {
            let run = accel(&args);
            assert_one_line_error(&run, s(&path));
            assert!(run.stderr.contains(why), "{name}: {}", run.stderr);
        }
    }
    // The output is checked before the build: not over an input, not into a missing folder.
    assert_one_line_error(&accel(&["build", s(&scene), "-o", s(&scene)]), s(&scene));
    let nowhere = dir.join("missing").join("x.accel");
    assert_one_line_error(&accel(&["build", s(&scene), "-o", s(&nowhere)]), s(&nowhere));
    let left: Vec<_> =
        std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
    assert!(left.iter().all(|n| !n.to_string_lossy().ends_with("accel-tmp")), "{left:?}");
    let _ = std::fs::remove_dir_all(dir);
}
