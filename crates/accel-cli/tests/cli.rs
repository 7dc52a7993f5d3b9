//! The `accel` binary end to end, on the bundled demo scene and on small scenes written
//! here: JSON keys, exit codes, file formats, brute-force agreement of query files.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::SplitMix64;
use accel_core::{Aabb3, Vec3, reference};
use common::{accel, assert_one_line_error, scratch};
use serde_json::Value;
use std::fmt::Write as _;

#[test]
fn help_works_for_every_command() {
    for cmd in ["stats", "trace", "query", "validate", "render"] {
        let run = accel(&[cmd, "--help"]);
        assert_eq!(run.code, 0, "{cmd} --help: {}", run.stderr);
        assert!(run.stdout.contains("--json"), "{cmd} --help lacks --json");
    }
    assert_eq!(accel(&["--help"]).code, 0);
    assert_eq!(accel(&["frobnicate"]).code, 2);
    assert_eq!(accel(&["trace"]).code, 2, "trace needs a ray source");
}

#[test]
fn stats_json_on_the_demo_scene() {
    let run = accel(&["stats", "--json"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let j = run.json();
    for key in ["triangles", "meshes", "instances", "tlas", "blas", "instances_list", "totals", "bounds"] {
        assert!(j.get(key).is_some(), "missing key {key}");
    }
    assert_eq!(j["meshes"], 5);
    assert_eq!(j["instances"], 407);
    let blas = j["blas"].as_array().unwrap();
    assert_eq!(blas.len(), 5);
    // Instanced triangle count = Σ over BLASes of triangles × users.
    let instanced: u64 =
        blas.iter().map(|b| b["triangles"].as_u64().unwrap() * b["instances"].as_u64().unwrap()).sum();
    assert_eq!(j["triangles"].as_u64().unwrap(), instanced);
    assert!(instanced > 200_000);
    assert_eq!(j["totals"]["blas_builds"], 5);
    let list = j["instances_list"].as_array().unwrap();
    assert_eq!(list.len(), 407);
    for (i, inst) in list.iter().enumerate() {
        assert_eq!(inst["id"], i);
        let b = inst["world_bounds"].as_array().unwrap();
        assert_eq!(b.len(), 6);
        assert!((0..3).all(|k| b[k].as_f64().unwrap() <= b[k + 3].as_f64().unwrap()));
    }
    for level in std::iter::once(&j["tlas"]).chain(blas) {
        let sah = level["sah_cost"].as_f64().unwrap();
        assert!((1.0..100.0).contains(&sah), "SAH cost {sah}");
        assert!(level["depth"].as_u64().unwrap() <= 64);
        let hist: u64 =
            level["leaf_size_histogram"].as_array().unwrap().iter().map(|c| c.as_u64().unwrap()).sum();
        assert_eq!(hist, level["leaves"].as_u64().unwrap());
    }
    // The median builder gives another tree over the same scene.
    let median = accel(&["stats", "--json", "--builder", "median", "--leaf-size", "4"]).json();
    assert_eq!(median["triangles"], j["triangles"]);
    assert!(median["blas"][0]["sah_cost"].as_f64().unwrap() > blas[0]["sah_cost"].as_f64().unwrap());
    // Without the reinsertion probe: plain binned SAH, whose trees the probe can only
    // keep or make cheaper.
    let plain = accel(&["stats", "--json", "--no-probe"]).json();
    let plain_blas = plain["blas"].as_array().unwrap();
    assert_eq!(plain_blas.len(), blas.len());
    for (p, d) in plain_blas.iter().zip(blas) {
        assert!(
            p["sah_cost"].as_f64().unwrap() >= d["sah_cost"].as_f64().unwrap() * (1.0 - 1e-12),
            "{p} vs {d}"
        );
    }
    // Without --json: a table, not JSON.
    let text = accel(&["stats"]);
    assert!(text.stdout.contains("SAH cost") && text.stdout.contains("terrain"));
}

#[test]
fn trace_json_and_hit_files_are_consistent_across_threads() {
    let dir = scratch("trace");
    let (one, two) = (dir.join("one.hits"), dir.join("two.hits"));
    let a = accel(&[
        "trace",
        "--random",
        "20000",
        "--seed",
        "3",
        "--threads",
        "1",
        "--json",
        "--hits",
        one.to_str().unwrap(),
    ]);
    assert_eq!(a.code, 0, "{}", a.stderr);
    let b = accel(&[
        "trace",
        "--random",
        "20000",
        "--seed",
        "3",
        "--threads",
        "2",
        "--json",
        "--hits",
        two.to_str().unwrap(),
    ]);
    let (ja, jb) = (a.json(), b.json());
    for key in [
        "rays",
        "hits",
        "build_seconds",
        "trace_seconds",
        "mrays_per_s",
        "threads",
        "nodes_visited",
        "leaves_visited",
        "triangle_tests",
        "nodes_per_ray",
        "triangle_tests_per_ray",
    ] {
        assert!(ja.get(key).is_some(), "missing {key}");
    }
    assert_eq!(ja["rays"], 20000);
    assert_eq!(ja["threads"], 1);
    assert_eq!(jb["threads"], 2);
    assert_eq!(ja["hits"], jb["hits"]);
    assert_eq!(ja["nodes_visited"], jb["nodes_visited"]);
    let hits = std::fs::read_to_string(&one).unwrap();
    assert_eq!(hits, std::fs::read_to_string(&two).unwrap(), "hit files differ between thread counts");
    let eight = dir.join("eight.hits");
    let c = accel(&[
        "trace",
        "--random",
        "20000",
        "--seed",
        "3",
        "--threads",
        "8",
        "--json",
        "--hits",
        eight.to_str().unwrap(),
    ]);
    assert_eq!(c.json()["nodes_visited"], ja["nodes_visited"]);
    assert_eq!(hits, std::fs::read_to_string(&eight).unwrap(), "hit files differ with 8 threads");
    assert_eq!(hits.lines().count(), 20000);
    let hit_lines = hits.lines().filter(|l| !l.ends_with(" miss")).count();
    assert_eq!(hit_lines as u64, ja["hits"].as_u64().unwrap());
    for (i, line) in hits.lines().enumerate() {
        let f: Vec<&str> = line.split(' ').collect();
        assert_eq!(f[0], i.to_string());
        assert!(f.len() == 2 && f[1] == "miss" || f.len() == 6, "bad hit line {line}");
    }
    let any = accel(&["trace", "--random", "20000", "--seed", "3", "--any-hit", "--json"]).json();
    assert_eq!(any["hits"], ja["hits"], "any-hit and closest-hit must agree on which rays hit");
    assert!(any["nodes_visited"].as_u64() < ja["nodes_visited"].as_u64());
    let cam = accel(&["trace", "--camera", "64", "36", "--json"]).json();
    assert_eq!(cam["rays"], 64 * 36);
}

/// Camera rays are traced tile by tile (as packets) but reported pixel by pixel, row by
/// row: line `y·W + x` is the closest hit of pixel (x, y), on a picture whose sides are
/// not multiples of a tile.
#[test]
fn camera_hits_are_reported_pixel_by_pixel() {
    let dir = scratch("camera-order");
    let out = dir.join("hits.txt");
    let (w, h) = (37u32, 22u32);
    let run = accel(&["trace", "--camera", "37", "22", "--hits", out.to_str().unwrap(), "--json"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let scene = accel_import::load_demo().unwrap().build_scene(&accel_core::BuildParams::sah()).unwrap();
    let camera = accel_picture::PinholeCamera::framing(&scene.bounds());
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), (w * h) as usize);
    let mut hits = 0;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let f: Vec<&str> = lines[i].split(' ').collect();
            assert_eq!(f[0], i.to_string());
            match scene.closest_hit(&camera.ray(x, y, w, h)) {
                None => assert_eq!(f[1], "miss", "pixel ({x}, {y})"),
                Some(hit) => {
                    let t: f32 = f[1].parse().unwrap();
                    assert!(
                        (t - hit.hit.t).abs() <= 1e-5 * hit.hit.t,
                        "pixel ({x}, {y}): {t} vs {}",
                        hit.hit.t
                    );
                    assert_eq!(f[2], hit.instance.0.to_string(), "pixel ({x}, {y})");
                    assert_eq!(f[3], hit.hit.triangle.to_string(), "pixel ({x}, {y})");
                    hits += 1;
                }
            }
        }
    }
    assert!(hits > 100, "{hits} hits: the camera should see the scene");
}

#[test]
fn ray_files_are_read_as_documented() {
    let dir = scratch("rayfile");
    let rays = dir.join("rays.txt");
    // Straight down onto the terrain from high above its middle, with an unnormalised
    // direction; the second stops short; the third points up and misses.
    std::fs::write(
        &rays,
        "# a comment\n200 500 200 0 -10 0\n\n200 500 200 0 -1 0 0 10 # short\n200 500 200 0 1 0\n",
    )
    .unwrap();
    let out = dir.join("hits.txt");
    let run = accel(&["trace", "--rays", rays.to_str().unwrap(), "--hits", out.to_str().unwrap(), "--json"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_eq!(run.json()["rays"], 3);
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let first: Vec<&str> = lines[0].split(' ').collect();
    let t: f32 = first[1].parse().unwrap();
    // Directions are normalised: t is the distance from y = 500 down to the ground (|y| < 50).
    assert!((450.0..550.0).contains(&t), "t = {t}");
    assert_eq!(first[2], "0", "the terrain is instance 0");
    assert_eq!(lines[1], "1 miss");
    assert_eq!(lines[2], "2 miss");
}

#[test]
fn bad_text_files_name_the_file_and_line() {
    let dir = scratch("badtext");
    let cases = [
        ("short.rays", "0 0 0 1 0\n", "line 1"),
        ("nan.rays", "0 0 0 1 0 0\n0 nan 0 1 0 0\n", "line 2"),
        ("zero.rays", "\n\n0 0 0 0 0 0\n", "line 3"),
        ("word.rays", "0 0 0 1 0 x\n", "line 1"),
    ];
    for (name, text, line) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let run = accel(&["trace", "--rays", p.to_str().unwrap()]);
        assert_one_line_error(&run, name);
        assert!(run.stderr.contains(line), "{name}: {}", run.stderr);
    }
    let ents = dir.join("bad.entities");
    std::fs::write(&ents, "0 0 0 1 1 1\n1 1 1 0 0 0\n").unwrap();
    let q = dir.join("q.points");
    std::fs::write(&q, "0 0 0\n").unwrap();
    let run = accel(&["query", "--entities", ents.to_str().unwrap(), "--points", q.to_str().unwrap()]);
    assert_one_line_error(&run, "bad.entities");
    assert!(run.stderr.contains("line 2"));
    let missing = accel(&["stats", "/no/such/scene.obj"]);
    assert_one_line_error(&missing, "/no/such/scene.obj");
    let unknown = dir.join("scene.ply");
    std::fs::write(&unknown, "ply\n").unwrap();
    assert_one_line_error(&accel(&["stats", unknown.to_str().unwrap()]), "scene.ply");
    let bad_obj = dir.join("bad.obj");
    std::fs::write(&bad_obj, "v 0 0 0\nv 1 0 0\nf 1 2 7\n").unwrap();
    assert_one_line_error(&accel(&["trace", bad_obj.to_str().unwrap(), "--random", "10"]), "bad.obj");
    assert_eq!(accel(&["stats", "--bins", "3"]).code, 2);
}

#[test]
fn nearest_point_files_equal_brute_force_in_world_space() {
    let dir = scratch("nearest");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let demo = root.join("assets/demo.glb");
    let data = accel_import::load(&demo).unwrap();
    let scene = data.build_scene(&accel_core::BuildParams::sah()).unwrap();
    let meshes: Vec<Vec<accel_core::Triangle>> = data
        .meshes
        .iter()
        .map(|m| accel_core::Triangle::from_indexed(&m.vertices, &m.indices).unwrap())
        .collect();
    let twin = reference::Scene::new(&meshes, scene.instances(), accel_core::Intersector::default());
    let b = scene.bounds();
    let mut rng = SplitMix64::new(9);
    let points: Vec<Vec3> =
        (0..200).map(|_| rng.point_in(&b.expand(b.extent().max_element() * 0.2))).collect();
    let text: String = points.iter().map(|p| format!("{:?} {:?} {:?}\n", p.x, p.y, p.z)).collect();
    let (pf, out) = (dir.join("p.txt"), dir.join("near.txt"));
    std::fs::write(&pf, text).unwrap();
    for max in ["inf", "2.5"] {
        let run = accel(&[
            "query",
            "nearest",
            demo.to_str().unwrap(),
            "--points",
            pf.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--max-distance",
            max,
            "--json",
        ]);
        assert_eq!(run.code, 0, "{}", run.stderr);
        let j = run.json();
        let limit: f32 = max.parse().unwrap();
        let (mut found, mut none) = (0, 0);
        for (i, line) in std::fs::read_to_string(&out).unwrap().lines().enumerate() {
            let fields: Vec<&str> = line.split(' ').collect();
            assert_eq!(fields[0], i.to_string());
            let want = twin.closest_point(points[i], limit);
            if fields[1] == "none" {
                assert!(want.is_none(), "point {i}: brute force finds {want:?}");
                none += 1;
                continue;
            }
            let w = want.unwrap_or_else(|| panic!("point {i}: the file has {line}, brute force nothing"));
            let distance: f32 = fields[1].parse().unwrap();
            assert!(
                (distance - w.closest.distance).abs() <= 1e-5 * w.closest.distance.max(1.0),
                "point {i}: {line} vs {w:?}"
            );
            let (instance, triangle): (u32, u32) = (fields[5].parse().unwrap(), fields[6].parse().unwrap());
            if (instance, triangle) == (w.instance.0, w.closest.triangle) {
                let p = Vec3::new(
                    fields[2].parse().unwrap(),
                    fields[3].parse().unwrap(),
                    fields[4].parse().unwrap(),
                );
                assert_eq!(p, w.closest.point, "point {i}");
            }
            found += 1;
        }
        assert_eq!(j["points"], 200);
        assert_eq!(j["found"], found);
        assert_eq!(found + none, 200);
        assert!(found > 0);
        if max == "inf" {
            assert_eq!(none, 0);
        }
    }
    // A bad points file is one error line naming it.
    let bad = dir.join("bad.txt");
    std::fs::write(&bad, "1 2\n").unwrap();
    assert_one_line_error(&accel(&["query", "nearest", "--points", bad.to_str().unwrap()]), "bad.txt");
}

#[test]
fn query_result_files_equal_brute_force() {
    let dir = scratch("query");
    let mut rng = SplitMix64::new(5);
    let boxes: Vec<Aabb3> = (0..3000)
        .map(|_| {
            let p = Vec3::new(rng.range(0.0, 50.0), rng.range(0.0, 50.0), rng.range(0.0, 50.0));
            Aabb3::new(p, p + Vec3::new(rng.range(0.0, 4.0), rng.range(0.0, 4.0), rng.range(0.0, 4.0)))
        })
        .collect();
    let mut text = String::from("# entities\n");
    for b in &boxes {
        // `{:?}` prints f32s so that they parse back exactly.
        writeln!(text, "{:?} {:?} {:?} {:?} {:?} {:?}", b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z)
            .unwrap();
        text.push_str("\n# blank lines and comments are not counted\n");
    }
    let ents = dir.join("e.txt");
    std::fs::write(&ents, text).unwrap();
    let queries: Vec<Aabb3> = (0..500)
        .map(|_| {
            let p = Vec3::new(rng.range(-5.0, 55.0), rng.range(-5.0, 55.0), rng.range(-5.0, 55.0));
            Aabb3::new(p, p + Vec3::splat(rng.range(0.0, 6.0)))
        })
        .collect();
    let qtext: String = queries
        .iter()
        .map(|q| {
            format!("{:?} {:?} {:?} {:?} {:?} {:?}\n", q.min.x, q.min.y, q.min.z, q.max.x, q.max.y, q.max.z)
        })
        .collect();
    let ptext: String =
        queries.iter().map(|q| format!("{:?} {:?} {:?}\n", q.min.x, q.min.y, q.min.z)).collect();
    let (qf, pf, out) = (dir.join("q.txt"), dir.join("p.txt"), dir.join("out.txt"));
    std::fs::write(&qf, qtext).unwrap();
    std::fs::write(&pf, ptext).unwrap();
    for builder in ["sah", "median", "spatial"] {
        for (flag, file) in [("--aabbs", &qf), ("--points", &pf)] {
            let run = accel(&[
                "query",
                "--entities",
                ents.to_str().unwrap(),
                flag,
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--builder",
                builder,
                "--json",
            ]);
            assert_eq!(run.code, 0, "{}", run.stderr);
            let j = run.json();
            for key in ["queries", "candidates", "seconds", "nodes_visited"] {
                assert!(j.get(key).is_some(), "missing {key}");
            }
            assert_eq!(j["queries"], 500);
            let result = std::fs::read_to_string(&out).unwrap();
            let mut total = 0;
            for (i, line) in result.lines().enumerate() {
                let mut fields = line.split(' ');
                assert_eq!(fields.next().unwrap(), i.to_string());
                let ids: Vec<u32> = fields.map(|f| f.parse().unwrap()).collect();
                let want = if flag == "--aabbs" {
                    reference::EntityTlas::new(&boxes).query(queries[i])
                } else {
                    reference::EntityTlas::new(&boxes).query(queries[i].min)
                };
                assert_eq!(ids, want, "query {i} ({flag}, {builder})");
                total += ids.len();
            }
            assert_eq!(j["candidates"], total);
            assert!(total > 0);
        }
    }
    // With a scene, the entities are its instances.
    let scene = accel(&["query", "--points", pf.to_str().unwrap(), "--json"]).json();
    assert_eq!(scene["entities"], 407);
}

#[test]
fn validate_agrees_on_the_demo_scene() {
    let run = accel(&["validate", "--rays", "3000", "--json"]);
    assert_eq!(run.code, 0, "{}\n{}", run.stdout, run.stderr);
    let j = run.json();
    assert_eq!(j["pass"], true);
    let checks = j["checks"].as_array().unwrap();
    assert!(checks.len() >= 6);
    for c in checks {
        assert_eq!(c["disagree"], 0, "{c}");
        assert!(c["checked"].as_u64().unwrap() > 0, "{c}");
    }
    let table = accel(&["validate", "--rays", "500"]);
    assert_eq!(table.code, 0);
    assert!(table.stdout.contains("closest hit vs obvhs BVH2"));
}

/// Built with spatial splits (triangles in several leaves), every query still agrees
/// with brute force and obvhs.
#[test]
fn validate_agrees_with_spatial_splits() {
    let run = accel(&["validate", "--builder", "spatial", "--rays", "500", "--json"]);
    assert_eq!(run.code, 0, "{}\n{}", run.stdout, run.stderr);
    let j = run.json();
    assert_eq!(j["pass"], true);
    for c in j["checks"].as_array().unwrap() {
        assert_eq!(c["disagree"], 0, "{c}");
    }
    let stats = accel(&["stats", "--builder", "spatial", "--json"]).json();
    assert_eq!(stats["builder"], "Spatial { bins: 16 }");
}

#[test]
fn render_writes_pngs_in_every_mode() {
    let dir = scratch("render");
    for mode in ["shaded", "depth", "normals", "heatmap"] {
        let out = dir.join(format!("{mode}.png"));
        let run = accel(&[
            "render",
            "-o",
            out.to_str().unwrap(),
            "--mode",
            mode,
            "--width",
            "160",
            "--height",
            "100",
            "--json",
        ]);
        assert_eq!(run.code, 0, "{mode}: {}", run.stderr);
        let bytes = std::fs::read(&out).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        // IHDR: width and height, big-endian, at bytes 16..24.
        assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), 160);
        assert_eq!(u32::from_be_bytes(bytes[20..24].try_into().unwrap()), 100);
        let j = run.json();
        assert!(j["hits"].as_u64().unwrap() > 1000, "{mode}: the camera should see the scene");
        if mode == "heatmap" {
            assert!(j["max_nodes_visited"].as_u64().unwrap() > 10);
        }
    }
    assert_eq!(accel(&["render", "-o", "/tmp/x.png", "--width", "0"]).code, 2);
}

/// A glTF written here: one triangle mesh used by two nodes (a shared BLAS), a parent
/// with a matrix and a child with TRS, and a second, non-default scene.
fn small_gltf() -> String {
    use base64::Engine;
    let mut bin = Vec::new();
    for v in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let b64 = base64::engine::general_purpose::STANDARD.encode(&bin);
    // Parent: translate by (10, 0, 0) as a column-major matrix. Child: TRS with a 90° turn
    // about z (quaternion [0, 0, sin 45°, cos 45°]), scale 2, translation (0, 5, 0).
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":1,
"scenes":[{{"nodes":[2]}},{{"nodes":[0,2]}}],
"nodes":[{{"matrix":[1,0,0,0, 0,1,0,0, 0,0,1,0, 10,0,0,1],"mesh":0,"children":[1]}},
{{"translation":[0,5,0],"rotation":[0,0,0.70710677,0.70710677],"scale":[2,2,2],"mesh":0}},
{{"mesh":0,"translation":[0,0,-3]}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
{{"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}}],
"bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36}},{{"buffer":0,"byteOffset":36,"byteLength":6}}],
"buffers":[{{"byteLength":44,"uri":"data:application/octet-stream;base64,{b64}"}}]}}"#
    )
}

#[test]
fn gltf_transforms_accumulate_and_shared_meshes_are_built_once() {
    let dir = scratch("gltf");
    let scene = dir.join("small.gltf");
    std::fs::write(&scene, small_gltf()).unwrap();
    let j = accel(&["stats", scene.to_str().unwrap(), "--json"]).json();
    assert_eq!(j["meshes"], 1);
    assert_eq!(j["instances"], 3, "default scene 1: nodes 0, its child 1, and 2");
    assert_eq!(j["totals"]["blas_builds"], 1);
    assert_eq!(j["triangles"], 3);
    let bounds = |i: usize| -> Vec<f64> {
        j["instances_list"][i]["world_bounds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
    // Node 0: the triangle moved to x = 10..11.
    assert!(close(&bounds(0), &[10.0, 0.0, 0.0, 11.0, 1.0, 0.0]), "{:?}", bounds(0));
    // Node 1 (child of 0): scaled by 2, turned 90° about z (x → y, y → -x), moved up 5, then by the parent.
    assert!(close(&bounds(1), &[8.0, 5.0, 0.0, 10.0, 7.0, 0.0]), "{:?}", bounds(1));
    assert!(close(&bounds(2), &[0.0, 0.0, -3.0, 1.0, 1.0, -3.0]), "{:?}", bounds(2));
    // A ray down the z axis through the child instance hits it at the expected place.
    let rays = dir.join("r.txt");
    std::fs::write(&rays, "9.5 5.5 5 0 0 -1\n0.25 0.25 5 0 0 -1\n").unwrap();
    let hits = dir.join("h.txt");
    assert_eq!(
        accel(&[
            "trace",
            scene.to_str().unwrap(),
            "--rays",
            rays.to_str().unwrap(),
            "--hits",
            hits.to_str().unwrap()
        ])
        .code,
        0
    );
    let text = std::fs::read_to_string(&hits).unwrap();
    let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split(' ').collect()).collect();
    assert_eq!((lines[0][1], lines[0][2], lines[0][3]), ("5", "1", "0"));
    assert_eq!((lines[1][1], lines[1][2]), ("8", "2"));
}

#[test]
fn trace_paths_reports_hits_and_the_prune_audit() {
    let dir = scratch("paths");
    // A unit quad at z = 0 in an OBJ.
    let scene = dir.join("quad.obj");
    std::fs::write(&scene, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
    let paths = dir.join("p.txt");
    // Path 0 goes down through the quad on its second segment; path 1 stays above it;
    // path 2 is a zero-length first segment then down (radius 0).
    std::fs::write(
        &paths,
        "0.1 0.5 0.5 3  0.5 0.5 1  0.5 0.5 -1\n0.5 -1 -1 1  2 2 1\n0 0.25 0.25 2  0.25 0.25 2  0.25 0.25 -2\n",
    )
    .unwrap();
    let hits = dir.join("h.txt");
    let run = accel(&[
        "trace",
        scene.to_str().unwrap(),
        "--paths",
        paths.to_str().unwrap(),
        "--hits",
        hits.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let j = run.json();
    for key in [
        "paths",
        "hits",
        "segments_tested",
        "envelope_candidates",
        "capsule_candidates",
        "exact_hits",
        "trace_seconds",
        "nodes_visited",
    ] {
        assert!(j.get(key).is_some(), "missing {key}");
    }
    assert_eq!((j["paths"].as_u64(), j["hits"].as_u64()), (Some(3), Some(2)));
    assert!(j["envelope_candidates"].as_u64() >= j["capsule_candidates"].as_u64());
    assert!(j["capsule_candidates"].as_u64() >= j["exact_hits"].as_u64());
    let text = std::fs::read_to_string(&hits).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "0 1 1 3 0 0", "segment 1, t 1, distance 2 + 1, instance 0, triangle 0");
    assert_eq!(lines[1], "1 miss");
    let third: Vec<&str> = lines[2].split(' ').collect();
    assert_eq!((third[1], third[2], third[3]), ("1", "2", "2"));
    let bad = dir.join("bad.txt");
    std::fs::write(&bad, "0.1 0 0 0 1 1 1\n0.1 0 0 0\n").unwrap();
    let run = accel(&["trace", scene.to_str().unwrap(), "--paths", bad.to_str().unwrap()]);
    assert_one_line_error(&run, "bad.txt");
    assert!(run.stderr.contains("line 2"));
}

#[test]
fn animate_reports_each_policy() {
    for (policy, expect) in [("rebuild", Some("rebuild")), ("refit", Some("refit")), ("auto", None)] {
        let run = accel(&["animate", "--entities", "3000", "--frames", "12", "--policy", policy, "--json"]);
        assert_eq!(run.code, 0, "{policy}: {}", run.stderr);
        let j = run.json();
        let frames = j["frames"].as_array().unwrap();
        assert_eq!(frames.len(), 12);
        for f in frames {
            if let Some(a) = expect {
                assert_eq!(f["action"], a, "{policy}");
            }
            let g = f["sah_growth"].as_f64().unwrap();
            assert!(g >= 0.5, "{policy}: growth {g}");
            if policy == "auto" {
                assert!(g <= 1.3 + 1e-9, "auto must keep growth under its threshold, got {g}");
            }
            assert!(f["nodes_per_query"].as_f64().unwrap() > 0.0);
        }
        assert!(j["summary"]["fresh_build_nodes_per_query"].as_f64().unwrap() > 0.0);
    }
    // Refitting a drifting set decays: later frames cost more than a fresh build.
    let refit =
        accel(&["animate", "--entities", "3000", "--frames", "40", "--policy", "refit", "--json"]).json();
    let s = &refit["summary"];
    assert!(s["final_nodes_per_query"].as_f64() > s["fresh_build_nodes_per_query"].as_f64());
    // The demo scene's instances move too.
    let scene = accel(&["animate", "--frames", "3", "--policy", "refit", "--json"]);
    assert_eq!(scene.code, 0, "{}", scene.stderr);
    assert_eq!(scene.json()["entities"], 407);
    assert_eq!(accel(&["animate", "--frames", "0"]).code, 2);
}

#[test]
fn the_corrupt_corpus_gives_exit_2_or_a_load_never_a_panic() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../accel-import/tests/corrupt");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| accel_import::Format::of(p).is_some())
        .collect();
    files.sort();
    assert!(files.len() >= 25);
    let (mut loaded, mut refused) = (0, 0);
    for f in &files {
        let run = accel(&["stats", f.to_str().unwrap(), "--json"]);
        if run.code == 0 {
            loaded += 1;
            let j = run.json();
            if f.ends_with("nan_vertices.obj") {
                // The triangle with a NaN and an infinite corner is left out of the BLAS, and counted.
                assert_eq!((j["triangles"].as_u64(), j["excluded_triangles"].as_u64()), (Some(2), Some(1)));
            }
        } else {
            refused += 1;
            assert_one_line_error(&run, &f.file_name().unwrap().to_string_lossy());
        }
    }
    eprintln!("{} corrupt files: {loaded} load, {refused} exit 2", files.len());
    assert!(loaded >= 5 && refused >= 15);
}

#[test]
fn bench_on_one_thread_names_its_threaded_rows() {
    // A small mesh, so that the bench is quick: a 12 × 12 grid of quads.
    let mut obj = String::new();
    for y in 0..13 {
        for x in 0..13 {
            writeln!(obj, "v {x} {y} {}", (x * y) % 3).unwrap();
        }
    }
    for y in 0..12 {
        for x in 0..12 {
            let v = y * 13 + x + 1;
            writeln!(obj, "f {v} {} {} {}", v + 1, v + 14, v + 13).unwrap();
        }
    }
    let file = scratch("bench-one-thread").join("grid.obj");
    std::fs::write(&file, obj).unwrap();
    let run = accel(&["bench", file.to_str().unwrap(), "--rays", "500", "--repeats", "1", "--threads", "1"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    // Two ray kinds, each with its run on the (one-thread) pool named as such.
    assert_eq!(run.stdout.matches("closest-hit, threaded run on 1 thread").count(), 2, "{}", run.stdout);
    assert_eq!(run.stdout.matches("closest-hit, 1 thread Mrays/s").count(), 2, "{}", run.stdout);
    assert!(run.stdout.contains("build ms (threaded run on 1 thread)"), "{}", run.stdout);
    assert!(run.stdout.contains("build ms (Scene's first build, every core)"), "{}", run.stdout);
}

#[test]
fn bench_reports_both_sides_and_their_ratios() {
    let run = accel(&["bench", "--rays", "4000", "--repeats", "1", "--presets", "--json"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let j = run.json();
    for key in
        ["triangles", "build_seconds", "sah_cost", "trace", "agreement_with_obvhs_bvh2", "obvhs_config"]
    {
        assert!(j.get(key).is_some(), "missing {key}");
    }
    assert_eq!(j["triangles"], 279_296);
    for side in ["accel", "obvhs_bvh2", "obvhs_cwbvh"] {
        assert!(j["build_seconds"][side].as_f64().unwrap() > 0.0, "{side}");
    }
    // Leaves rounded up to whole packets cost at least their triangles, and more where
    // some leaf is not a multiple of four.
    for side in ["accel", "obvhs_bvh2"] {
        let plain = j["sah_cost"][side].as_f64().unwrap();
        let in_packets = j["sah_cost"][format!("{side}_in_packets")].as_f64().unwrap();
        assert!(plain > 1.0 && in_packets >= plain, "{side}: {plain} plain, {in_packets} in packets");
    }
    assert!(j["sah_cost"]["obvhs_bvh2_in_packets"].as_f64() > j["sah_cost"]["obvhs_bvh2"].as_f64());
    let rows = j["trace"].as_array().unwrap();
    assert_eq!(rows.len(), 6, "primary and random × closest, any, closest threaded");
    for r in rows {
        for side in ["accel", "accel_scene", "accel_scene_batch", "obvhs_bvh2", "obvhs_cwbvh"] {
            assert!(r["mrays_per_s"][side].as_f64().unwrap() > 0.0, "{r}");
        }
        assert!(r["ratio_vs_best_obvhs"].as_f64().unwrap() > 0.0);
        assert!(r["scene_batch_ratio_vs_best_obvhs"].as_f64().unwrap() > 0.0);
        // The best peer is the fastest other library on the row, and the ratio is the
        // scene's faster form over it.
        let m = &r["mrays_per_s"];
        let peers = ["obvhs_bvh2", "obvhs_cwbvh", "embree_medium", "embree_high"];
        let best = peers.iter().filter_map(|p| m[p].as_f64()).fold(0.0, f64::max);
        let scene = m["accel_scene"].as_f64().unwrap().max(m["accel_scene_batch"].as_f64().unwrap());
        let ratio = r["scene_ratio_vs_best_peer"].as_f64().unwrap();
        assert!((ratio - scene / best).abs() <= 1e-9 * ratio, "{r}");
        assert!(r["best_peer"].as_str().unwrap().starts_with("obvhs"), "no Embree in this build: {r}");
    }
    assert!(j["build_seconds"]["accel_scene"].as_f64().unwrap() > 0.0);
    assert!(j["build_seconds"]["accel_scene_threaded"].as_f64().unwrap() > 0.0);
    let threaded: Vec<bool> = rows.iter().map(|r| r["threaded"].as_bool().unwrap()).collect();
    assert_eq!(threaded, [false, false, true, false, false, true]);
    // Memory: every engine over the world triangles holds at least them (36 bytes each);
    // the demo's scene, whose instances share five meshes, holds far less per world
    // triangle.
    let memory = &j["memory_bytes_per_triangle"];
    for side in ["accel", "obvhs_bvh2", "obvhs_cwbvh"] {
        let bytes = memory[side].as_f64().unwrap();
        assert!((36.0..1000.0).contains(&bytes), "{side}: {bytes} bytes per triangle");
    }
    let scene = memory["accel_scene"].as_f64().unwrap();
    assert!(scene > 0.0 && scene < memory["accel"].as_f64().unwrap() / 2.0, "{memory}");
    for a in j["agreement_with_obvhs_bvh2"].as_array().unwrap() {
        let (agree, of) = (a["agree"].as_u64().unwrap(), a["of"].as_u64().unwrap());
        assert!(agree as f64 >= 0.999 * of as f64, "{a}");
    }
    // The preset sweep: all six obvhs presets and accel's three SAH builders, each matched
    // with the fastest preset that reaches its cost (or none) and the lowest-cost one.
    let sweep = &j["build_presets"];
    let presets = sweep["obvhs_bvh2"].as_array().unwrap();
    let names: Vec<&str> = presets.iter().map(|p| p["preset"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["fastest_build", "very_fast_build", "fast_build", "medium_build", "slow_build", "very_slow_build"]
    );
    let lowest = presets
        .iter()
        .min_by(|a, b| a["sah_cost"].as_f64().unwrap().total_cmp(&b["sah_cost"].as_f64().unwrap()))
        .unwrap();
    let accel_builds = sweep["accel"].as_array().unwrap();
    let builders: Vec<&str> = accel_builds.iter().map(|a| a["builder"].as_str().unwrap()).collect();
    assert_eq!(builders, ["sah", "quality", "spatial"]);
    for a in accel_builds {
        let (cost, seconds) = (a["sah_cost"].as_f64().unwrap(), a["seconds"].as_f64().unwrap());
        assert!(cost > 0.0 && seconds > 0.0, "{a}");
        let reaching: Vec<&Value> =
            presets.iter().filter(|p| p["sah_cost"].as_f64().unwrap() <= cost).collect();
        match a["fastest_obvhs_reaching_cost"].as_str() {
            None => assert!(reaching.is_empty() && a["ratio_vs_fastest_reaching"].is_null(), "{a}"),
            Some(name) => {
                let fastest = reaching
                    .iter()
                    .min_by(|x, y| x["seconds"].as_f64().unwrap().total_cmp(&y["seconds"].as_f64().unwrap()))
                    .unwrap();
                assert_eq!(fastest["preset"], name);
                let ratio = a["ratio_vs_fastest_reaching"].as_f64().unwrap();
                assert!((ratio - seconds / fastest["seconds"].as_f64().unwrap()).abs() < 1e-9 * ratio);
            }
        }
        assert_eq!(a["lowest_cost_obvhs"], lowest["preset"]);
    }
    let quality = accel_builds.iter().find(|a| a["builder"] == "quality").unwrap();
    let sah = accel_builds.iter().find(|a| a["builder"] == "sah").unwrap();
    assert!(quality["sah_cost"].as_f64().unwrap() <= sah["sah_cost"].as_f64().unwrap());
    assert_eq!(accel(&["bench", "--rays", "0"]).code, 2);
}

#[test]
fn pair_files_equal_brute_force() {
    let dir = scratch("pairs");
    let out = dir.join("pairs.txt");
    let read_pairs = |path: &std::path::Path| -> Vec<(u32, u32)> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .map(|l| {
                let (a, b) = l.split_once(' ').unwrap();
                (a.parse().unwrap(), b.parse().unwrap())
            })
            .collect()
    };
    // An entity file: every overlapping pair of lines, a < b, sorted.
    let mut rng = SplitMix64::new(4);
    let world = Aabb3::new(Vec3::ZERO, Vec3::splat(20.0));
    let boxes: Vec<Aabb3> = (0..400)
        .map(|_| {
            let p = rng.point_in(&world);
            Aabb3::new(p, p + Vec3::new(rng.range(0.0, 2.0), rng.range(0.0, 2.0), rng.range(0.0, 2.0)))
        })
        .collect();
    let text: String = boxes
        .iter()
        .map(|b| {
            format!("{:?} {:?} {:?} {:?} {:?} {:?}\n", b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z)
        })
        .collect();
    let entities = dir.join("entities.txt");
    std::fs::write(&entities, text).unwrap();
    let run = accel(&[
        "query",
        "pairs",
        "--entities",
        entities.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let want = reference::EntityTlas::new(&boxes).pairs();
    assert!(want.len() > 20, "{} pairs: too few to mean anything", want.len());
    assert_eq!(read_pairs(&out), want);
    assert_eq!(run.json()["pairs"], want.len());
    // The demo scene's instances, by their world bounds; across two copies of it; and
    // with --exact, the instance pairs whose triangles intersect.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let demo = root.join("assets/demo.glb");
    let data = accel_import::load(&demo).unwrap();
    let scene = data.build_scene(&accel_core::BuildParams::sah()).unwrap();
    let bounds: Vec<Aabb3> = scene.instances().iter().map(|i| i.world_bounds).collect();
    let demo_s = demo.to_str().unwrap();
    let run = accel(&["query", "pairs", demo_s, "--out", out.to_str().unwrap()]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_eq!(read_pairs(&out), reference::EntityTlas::new(&bounds).pairs());
    let run = accel(&["query", "pairs", demo_s, "--between", demo_s, "--out", out.to_str().unwrap()]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let twin = reference::EntityTlas::new(&bounds);
    let across = twin.pairs_between(&twin, &accel_core::Affine3A::IDENTITY);
    assert!(across.len() >= bounds.len(), "every instance overlaps its own copy");
    assert_eq!(read_pairs(&out), across);
    // --exact on a small OBJ (each object a mesh and an instance): balls 0 and 1 cut each
    // other, ball 2 is alone, the plane runs through ball 0.
    let ball = accel_core::generate::icosphere(2);
    let mut obj = String::new();
    let mut base = 1;
    for (k, x) in [0.0f32, 1.5, 5.0].into_iter().enumerate() {
        writeln!(obj, "o ball{k}").unwrap();
        for v in &ball.vertices {
            writeln!(obj, "v {:?} {:?} {:?}", v.x + x, v.y, v.z).unwrap();
        }
        for f in &ball.indices {
            writeln!(obj, "f {} {} {}", f[0] + base, f[1] + base, f[2] + base).unwrap();
        }
        base += ball.vertices.len() as u32;
    }
    writeln!(obj, "o plane\nv -1 0.2 -1\nv 0.9 0.2 -1\nv -1 0.2 1").unwrap();
    writeln!(obj, "f {} {} {}", base, base + 1, base + 2).unwrap();
    let balls = dir.join("balls.obj");
    std::fs::write(&balls, obj).unwrap();
    let run = accel(&[
        "query",
        "pairs",
        balls.to_str().unwrap(),
        "--exact",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let data = accel_import::load(&balls).unwrap();
    let scene = data.build_scene(&accel_core::BuildParams::sah()).unwrap();
    let meshes: Vec<Vec<accel_core::Triangle>> = data
        .meshes
        .iter()
        .map(|m| accel_core::Triangle::from_indexed(&m.vertices, &m.indices).unwrap())
        .collect();
    let exact = reference::Scene::new(&meshes, scene.instances(), accel_core::Intersector::default())
        .intersecting_pairs();
    let mut instances: Vec<(u32, u32)> = exact.iter().map(|(a, b)| (a.instance.0, b.instance.0)).collect();
    instances.sort_unstable();
    instances.dedup();
    assert_eq!(instances, [(0, 1), (0, 3)]);
    assert_eq!(read_pairs(&out), instances);
    assert_eq!(run.json()["pairs"], 2);
    // Without --exact, the plane's bounds reach ball 1 too.
    let run = accel(&["query", "pairs", balls.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_eq!(read_pairs(&out), [(0, 1), (0, 3), (1, 3)]);
    // A bad entity file is one error line naming it; --exact needs triangles.
    let bad = dir.join("bad.txt");
    std::fs::write(&bad, "1 2 3 0 0 0\n").unwrap();
    assert_one_line_error(&accel(&["query", "pairs", "--entities", bad.to_str().unwrap()]), "bad.txt");
    assert_eq!(accel(&["query", "pairs", "--entities", entities.to_str().unwrap(), "--exact"]).code, 2);
}

#[test]
fn animate_dynamic_follows_churning_entities() {
    let run = accel(&[
        "animate",
        "--entities",
        "3000",
        "--frames",
        "10",
        "--policy",
        "dynamic",
        "--churn",
        "0.05",
        "--margin",
        "0.25",
        "--json",
    ]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    let j = run.json();
    assert_eq!(j["policy"], "dynamic");
    assert_eq!(j["entities"], 3000, "churn removes and adds as many");
    assert_eq!(j["margin"], 0.25);
    let frames = j["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 10);
    for f in frames {
        assert_eq!(f["action"], "dynamic");
        // The incremental tree stays near a fresh SAH build however much churns.
        let g = f["sah_growth"].as_f64().unwrap();
        assert!((0.8..2.0).contains(&g), "growth {g}");
        assert!(f["nodes_per_query"].as_f64().unwrap() > 0.0);
    }
    let s = &j["summary"];
    assert_eq!(s["rebuilds"], 0);
    assert!(s["final_sah_cost"].as_f64().unwrap() > 0.0);
    assert!(s["fresh_build_sah_cost"].as_f64().unwrap() > 0.0);
    // The same churn under an entity TLAS: every policy follows (churn keeps the count).
    for policy in ["refit", "auto", "rebuild"] {
        let run = accel(&[
            "animate",
            "--entities",
            "2000",
            "--frames",
            "4",
            "--policy",
            policy,
            "--churn",
            "0.1",
            "--json",
        ]);
        assert_eq!(run.code, 0, "{policy}: {}", run.stderr);
        assert_eq!(run.json()["frames"].as_array().unwrap().len(), 4);
    }
    // Out-of-range values and a scene workload are refused as usage or input errors.
    for bad in [
        &["animate", "--entities", "10", "--churn", "1.5"][..],
        &["animate", "--entities", "10", "--policy", "dynamic", "--margin", "-1"],
        &["animate", "--entities", "10", "--margin", "nan"],
        &["animate", "--policy", "dynamic", "--frames", "1"],
        &["animate", "--churn", "0.5", "--frames", "1"],
    ] {
        assert_eq!(accel(bad).code, 2, "{bad:?}");
    }
}

/// A file of several objects, each placed once as it is: `stats` reports them merged into
/// one BLAS for the rays, and `trace` reports the same hits, bit for bit, as with
/// `--instanced` (every instance walked through the TLAS).
#[test]
fn objects_placed_once_are_merged_for_rays_with_the_same_hits() {
    let dir = scratch("baked");
    let obj = dir.join("rooms.obj");
    let mut text = String::new();
    let mut v = 0;
    for (k, z) in [0.0f32, 0.3, 0.6, 0.9].into_iter().enumerate() {
        // Four objects, overlapping in x and y, one behind the other.
        writeln!(text, "o wall{k}").unwrap();
        for (x, y) in [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)] {
            writeln!(text, "v {} {} {z}", x + 0.2 * k as f32, y).unwrap();
        }
        writeln!(text, "f {} {} {}\nf {} {} {}", v + 1, v + 2, v + 3, v + 1, v + 3, v + 4).unwrap();
        v += 4;
    }
    std::fs::write(&obj, text).unwrap();
    let path = obj.to_str().unwrap();
    let baked = accel(&["stats", path, "--json"]).json();
    assert_eq!(baked["baked"]["instances"], 4);
    assert!(baked["baked"]["bytes"].as_u64().unwrap() > 0);
    // Bytes a triangle: the merged BLAS's over the eight triangles it holds, and each
    // mesh's over its own two.
    assert_eq!(baked["baked"]["triangles"], 8);
    let per = baked["baked"]["bytes"].as_f64().unwrap() / 8.0;
    assert_eq!(baked["baked"]["bytes_per_triangle"].as_f64().unwrap(), per);
    for b in baked["blas"].as_array().unwrap() {
        let per = b["bytes"].as_f64().unwrap() / b["primitives"].as_f64().unwrap();
        assert_eq!(b["bytes_per_triangle"].as_f64().unwrap(), per);
    }
    let instanced = accel(&["stats", path, "--instanced", "--json"]).json();
    assert_eq!(instanced["baked"]["instances"], 0);
    assert_eq!(instanced["baked"]["bytes"], 0);
    assert_eq!(instanced["baked"]["bytes_per_triangle"], 0.0);
    assert_eq!(
        baked["totals"]["bytes"].as_u64().unwrap(),
        instanced["totals"]["bytes"].as_u64().unwrap() + baked["baked"]["bytes"].as_u64().unwrap()
    );
    for source in [&["--camera", "48", "32"][..], &["--random", "3000"][..]] {
        let mut files = Vec::new();
        for (name, flags) in [("baked", &[][..]), ("instanced", &["--instanced"][..])] {
            let out = dir.join(format!("{name}-{}.txt", source[0].trim_start_matches('-')));
            let mut args = vec!["trace", path, "--hits", out.to_str().unwrap(), "--json"];
            args.extend_from_slice(source);
            args.extend_from_slice(flags);
            let run = accel(&args);
            assert_eq!(run.code, 0, "{}", run.stderr);
            files.push(std::fs::read_to_string(&out).unwrap());
        }
        assert_eq!(files[0], files[1], "{source:?}: the merged BLAS answered otherwise");
        let hits = files[0].lines().filter(|l| !l.contains("miss")).count();
        assert!(hits > 100, "{source:?}: {hits} hits");
        // The hits name every wall: instance ids are the file's objects, not the merge's.
        for wall in 0..4 {
            assert!(files[0].lines().any(|l| l.split(' ').nth(2) == Some(&wall.to_string())), "wall {wall}");
        }
    }
}
