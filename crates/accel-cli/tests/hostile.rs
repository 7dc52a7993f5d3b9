//! The `accel` binary against a hostile user: scene files that point outside their folder,
//! sizes from files and flags meant to exhaust memory (run under a 4 GiB address-space
//! limit, where an unchecked allocation aborts), closed and full output streams, outputs
//! that would overwrite inputs or land half-written, inputs that once gave silently wrong
//! answers, and random command lines. Every case must end in exit 0, 1 or 2 (141 for a
//! closed stdout) with at most one error line — never a panic, an abort or a hang.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

mod common;

use accel_core::generate::SplitMix64;
use common::{Run, accel, assert_one_line_error, scratch};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_accel");

/// The corrupt corpus of accel-import.
fn corpus(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../accel-import/tests/corrupt").join(name)
}

/// Runs `command` to its end, killing it after `limit` (a hang fails the test).
fn finish(mut command: Command, limit: Duration) -> Run {
    let mut child = command.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("accel starts");
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("{command:?} still ran after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// `accel args` under a 4 GiB address-space limit (`ulimit -v`), killed after a minute.
fn accel_in_4_gib(args: &[&str]) -> Run {
    let mut command = Command::new("sh");
    command.arg("-c").arg("ulimit -v 4194304 && exec \"$@\"").arg("sh").arg(BIN).args(args);
    finish(command, Duration::from_secs(60))
}

/// No panic, no abort, no allocation failure: what an unchecked size would print.
fn assert_contained(run: &Run, what: &str) {
    for bad in ["panicked", "internal error", "memory allocation", "capacity overflow", "Aborted"] {
        assert!(!run.stderr.contains(bad), "{what}: {bad}:\n{}", run.stderr);
    }
    assert!(matches!(run.code, 0..=2), "{what}: exit {} ({})", run.code, run.stderr);
}

/// A triangle in an OBJ of its own.
fn triangle_obj(dir: &Path) -> PathBuf {
    let path = dir.join("tri.obj");
    std::fs::write(&path, "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    path
}

/// A `.obj.gz` of 2 MB that expands to 1 GiB of `v 0 0 0` lines: 1024 copies of one gzip
/// member (a multi-member stream, as `cat a.gz b.gz` makes).
fn gzip_bomb(dir: &Path) -> PathBuf {
    let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    encoder.write_all(&b"v 0 0 0\n".repeat(1 << 17)).unwrap();
    let member = encoder.finish().unwrap();
    let path = dir.join("bomb.obj.gz");
    std::fs::write(&path, member.repeat(1024)).unwrap();
    path
}

#[test]
fn a_scene_file_reaches_only_its_own_folder() {
    for name in [
        "uri_absolute.gltf",
        "uri_parent.gltf",
        "uri_percent_parent.gltf",
        "uri_dev_zero.gltf",
        "uri_file_scheme.gltf",
    ] {
        let path = corpus(name);
        let run = accel_in_4_gib(&["stats", path.to_str().unwrap()]);
        assert_one_line_error(&run, name);
        assert!(run.stderr.contains("refused"), "{}", run.stderr);
        // The bytes of /etc/passwd once came back as vertex indices in the message.
        assert!(!run.stderr.contains("root"), "{}", run.stderr);
    }
    let inside = accel(&["stats", corpus("external_buffer.gltf").to_str().unwrap(), "--json"]);
    assert_eq!(inside.code, 0, "{}", inside.stderr);
    assert_eq!(inside.json()["triangles"], 1);
}

#[test]
fn sizes_from_files_and_flags_are_refused_before_they_are_allocated() {
    let dir = scratch("sizes");
    let bomb = gzip_bomb(&dir);
    let png = dir.join("big.png");
    let cases: Vec<Vec<String>> = [
        vec!["trace", "--random", "10000000000"],
        vec!["trace", "--camera", "100000", "100000"],
        vec!["animate", "--entities", "1000000000"],
        vec!["animate", "--frames", "18446744073709551615"],
        vec!["animate", "--queries", "18446744073709551615"],
        vec!["validate", "--rays", "1000000000000"],
        vec!["bench", "--rays", "1000000000000"],
        vec!["render", "--width", "8000", "--height", "8000", "-o", png.to_str().unwrap()],
        vec!["stats", bomb.to_str().unwrap()],
        vec!["stats", corpus("sparse_without_view_huge.gltf").to_str().unwrap()],
        vec!["trace", "--random", "1000", "--max-memory", "1M"],
    ]
    .iter()
    .map(|c| c.iter().map(|s| s.to_string()).collect())
    .collect();
    for case in &cases {
        let args: Vec<&str> = case.iter().map(String::as_str).collect();
        let run = accel_in_4_gib(&args);
        assert_contained(&run, &case.join(" "));
        assert_eq!(run.code, 2, "{case:?}: {}", run.stderr);
        let line = run.stderr.lines().find(|l| l.contains("memory limit")).unwrap_or_else(|| {
            panic!("{case:?}: no line names the memory limit:\n{}", run.stderr);
        });
        assert!(line.contains("--max-memory") && line.contains("ACCEL_MAX_MEMORY"), "{line}");
        assert!(!png.exists(), "no picture under the output name");
    }
    // Usage limits that no memory raises: parsed, refused, at once.
    for args in [
        &["trace", "--random", "10", "--threads", "100000"][..],
        &["bench", "--repeats", "18446744073709551615"],
        &["bench", "--repeats", "0"],
        &["animate", "--max-sah-growth", "nan"],
        &["animate", "--max-sah-growth", "-1"],
        &["stats", "--max-memory", "lots"],
    ] {
        let run = accel_in_4_gib(args);
        assert_contained(&run, &args.join(" "));
        assert_eq!(run.code, 2, "{args:?}: {}", run.stderr);
    }
    // And the limit can be raised: the same --random with room for it.
    let roomy = accel(&["trace", "--random", "1000", "--max-memory", "3G"]);
    assert_eq!(roomy.code, 0, "{}", roomy.stderr);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_closed_stdout_ends_quietly_and_a_full_one_is_exit_2() {
    for args in
        [&["stats"][..], &["stats", "--json"], &["trace", "--random", "2000"], &["animate", "--frames", "3"]]
    {
        let mut child =
            Command::new(BIN).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        // Close the read end at once, as `| head -0` would.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(141), "{args:?}: {stderr}");
        assert!(stderr.is_empty(), "{args:?}: {stderr}");
    }
    #[cfg(target_os = "linux")]
    {
        let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
        let out = Command::new(BIN).args(["stats", "--json"]).stdout(full()).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains("cannot write to stdout"));
        // An error (and a warning) with stderr on a full device: still exit 2, no abort.
        let out = Command::new(BIN).args(["stats", "/no/such/scene.obj"]).stderr(full()).output().unwrap();
        assert_eq!(out.status.code(), Some(2));
    }
}

#[test]
fn outputs_never_overwrite_inputs_and_never_appear_half_written() {
    let dir = scratch("outputs");
    let tri = triangle_obj(&dir);
    let original = std::fs::read(&tri).unwrap();
    let t = tri.to_str().unwrap();
    let run = accel(&["render", t, "-o", t]);
    assert_one_line_error(&run, "is also an input");
    let rays = dir.join("r.rays");
    std::fs::write(&rays, "0 0 1 0 0 -1\n").unwrap();
    let r = rays.to_str().unwrap();
    assert_one_line_error(&accel(&["trace", t, "--rays", r, "--hits", r]), "is also an input");
    assert_eq!(std::fs::read(&tri).unwrap(), original);
    assert_eq!(std::fs::read_to_string(&rays).unwrap(), "0 0 1 0 0 -1\n");
    // Nor a file the scene itself read: a glTF's buffer.
    for f in ["external_buffer.gltf", "external_buffer.bin"] {
        std::fs::copy(corpus(f), dir.join(f)).unwrap();
    }
    let bin = dir.join("external_buffer.bin");
    let gltf = dir.join("external_buffer.gltf");
    let run = accel(&[
        "render",
        gltf.to_str().unwrap(),
        "-o",
        bin.to_str().unwrap(),
        "--width",
        "16",
        "--height",
        "16",
    ]);
    assert_one_line_error(&run, "is also an input");
    assert_eq!(std::fs::read(&bin).unwrap(), std::fs::read(corpus("external_buffer.bin")).unwrap());
    for f in ["external_buffer.gltf", "external_buffer.bin"] {
        std::fs::remove_file(dir.join(f)).unwrap();
    }
    #[cfg(target_os = "linux")]
    {
        // A device is no output file (the render once reported "wrote /dev/full").
        assert_one_line_error(&accel(&["render", t, "-o", "/dev/full"]), "/dev/full");
        // An unwritable output fails before the work, not after the whole render: with
        // too little memory for the scene, the error is still the output's.
        let run = accel(&["render", "-o", "/no/such/folder/x.png", "--max-memory", "1K"]);
        assert_one_line_error(&run, "/no/such/folder/x.png");
        // A disk that fills up mid-write: file size limited to 8 KiB, SIGXFSZ ignored so
        // the write fails instead of killing the process.
        let png = dir.join("full-disk.png");
        let mut command = Command::new("sh");
        command.arg("-c").arg("trap '' XFSZ; ulimit -f 16 && exec \"$@\"").arg("sh").arg(BIN).args([
            "render",
            "--width",
            "640",
            "--height",
            "480",
            "-o",
            png.to_str().unwrap(),
        ]);
        let run = finish(command, Duration::from_secs(120));
        assert_one_line_error(&run, "full-disk.png");
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert!(!png.exists(), "a partial PNG under the output name");
        assert_eq!(left.len(), 2, "temporary files left behind: {left:?}");
    }
    // Interrupted: killed mid-render, nothing under the output name.
    let png = dir.join("killed.png");
    let mut child = Command::new(BIN)
        .args([
            "render",
            "--width",
            "3000",
            "--height",
            "3000",
            "--threads",
            "1",
            "-o",
            png.to_str().unwrap(),
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let _ = child.kill();
    let _ = child.wait();
    assert!(!png.exists(), "a half picture under the output name");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn inputs_that_once_gave_silently_wrong_answers() {
    let dir = scratch("wrong");
    let tri = triangle_obj(&dir);
    // A byte-order mark once dropped the first vertex and shifted every index.
    let bom = dir.join("bom.obj");
    std::fs::write(&bom, [b"\xEF\xBB\xBF".as_slice(), &std::fs::read(&tri).unwrap()].concat()).unwrap();
    let rays = dir.join("down.rays");
    // Also a long direction, once called zero, and CR-only line ends.
    std::fs::write(&rays, "0 0 1 0 0 -1\r0.2 -0.2 3 0 0 -1e30\r").unwrap();
    let hits = |scene: &Path| {
        let out = dir.join("hits.txt");
        let run = accel(&[
            "trace",
            scene.to_str().unwrap(),
            "--rays",
            rays.to_str().unwrap(),
            "--hits",
            out.to_str().unwrap(),
        ]);
        assert_eq!(run.code, 0, "{}", run.stderr);
        std::fs::read_to_string(out).unwrap()
    };
    let plain = hits(&tri);
    assert_eq!(plain.lines().filter(|l| !l.ends_with("miss")).count(), 2, "{plain}");
    assert_eq!(hits(&bom), plain);
    // A negative tmin was accepted and its hits never returned: now refused.
    let negative = dir.join("neg.rays");
    std::fs::write(&negative, "0 0 1 0 0 1 -5 5\n").unwrap();
    let run = accel(&["trace", tri.to_str().unwrap(), "--rays", negative.to_str().unwrap()]);
    assert_one_line_error(&run, "line 1: tmin is negative");
    // Triangles beyond the coordinate range are excluded and counted, and validate does
    // not say all agree on them.
    let beyond = corpus("beyond_range.obj");
    let stats = accel(&["stats", beyond.to_str().unwrap(), "--json"]);
    assert_eq!(stats.code, 0, "{}", stats.stderr);
    assert_eq!(
        (stats.json()["triangles"].as_u64(), stats.json()["excluded_triangles"].as_u64()),
        (Some(2), Some(1))
    );
    let validate = accel(&["validate", beyond.to_str().unwrap(), "--rays", "2000", "--json"]);
    assert_eq!(validate.code, 1, "{}", validate.stdout);
    let geometry = validate.json()["checks"].as_array().unwrap()[0].clone();
    assert_eq!(
        (geometry["check"].as_str(), geometry["pass"].as_bool()),
        (Some("geometry traceable"), Some(false))
    );
    assert_eq!(accel(&["validate", tri.to_str().unwrap(), "--rays", "2000"]).code, 0);
    // bench once panicked on NaN vertices: obvhs got the triangles accel leaves out.
    let nan = corpus("nan_vertices.obj");
    let run = accel(&["bench", nan.to_str().unwrap(), "--rays", "2000", "--repeats", "1", "--json"]);
    assert_eq!(run.code, 0, "{}", run.stderr);
    assert_eq!(run.json()["triangles"], 1);
    // validate did too, on a triangle with NaN in every corner (obvhs's builder indexed
    // out of bounds); and a NaN in one coordinate of one corner was called a degenerate
    // triangle, because box min and max pass over NaN.
    let nans = dir.join("nans.obj");
    let mut text = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan nan nan\nv 0 0 1\nv nan 0 0\nf 1 2 3\n");
    for _ in 0..20 {
        text += "f 4 4 4\nf 6 2 3\n";
    }
    std::fs::write(&nans, text).unwrap();
    let run = accel(&["validate", nans.to_str().unwrap(), "--rays", "500", "--json"]);
    assert_eq!(run.code, 1, "{}{}", run.stdout, run.stderr);
    let geometry = run.json()["checks"].as_array().unwrap()[0].clone();
    assert_eq!(
        (geometry["check"].as_str(), geometry["disagree"].as_u64()),
        (Some("geometry traceable"), Some(40))
    );
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
#[cfg(unix)]
fn a_fifo_is_refused_instead_of_waited_on() {
    let dir = scratch("fifo");
    let fifo = dir.join("pipe.obj");
    if !Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()) {
        eprintln!("skipped: no mkfifo");
        return;
    }
    let mut command = Command::new(BIN);
    command.args(["stats", fifo.to_str().unwrap()]);
    assert_one_line_error(&finish(command, Duration::from_secs(20)), "not a regular file");
    let rays = dir.join("pipe.rays");
    assert!(Command::new("mkfifo").arg(&rays).status().unwrap().success());
    let mut command = Command::new(BIN);
    command.args(["trace", "--rays", rays.to_str().unwrap()]);
    assert_one_line_error(&finish(command, Duration::from_secs(20)), "not a regular file");
    let _ = std::fs::remove_dir_all(dir);
}

/// Random command lines from the real flags and hostile values, on small inputs, under the
/// 4 GiB limit: each ends by itself with exit 0, 1 or 2 and no panic. `ACCEL_FUZZ_RUNS`
/// (default 150) runs more.
#[test]
fn fuzzed_command_lines_end_cleanly() {
    let dir = scratch("argv");
    let tri = triangle_obj(&dir);
    let rays = dir.join("a.rays");
    std::fs::write(&rays, "0 0 1 0 0 -1\n0 0 -1 0 0 1 0 10\n").unwrap();
    let boxes = dir.join("a.boxes");
    std::fs::write(&boxes, "0 0 0 1 1 1\n-1 -1 -1 0 0 0\n").unwrap();
    let points = dir.join("a.points");
    std::fs::write(&points, "0.5 0.5 0.5\n").unwrap();
    let paths = dir.join("a.paths");
    std::fs::write(&paths, "0.1 0 0 2 0 0 -2\n").unwrap();
    // Inputs may be anything readable; outputs stay in the scratch folder (or are devices,
    // which must be refused): a fuzzer run as root must not replace a system file.
    let inputs: Vec<String> = [&tri, &rays, &boxes, &points, &paths, &corpus("uri_parent.gltf")]
        .iter()
        .map(|p| p.to_str().unwrap().to_owned())
        .chain(["/dev/zero".into(), "/etc/passwd".into(), "-".into(), "".into(), "/".into()])
        .collect();
    let outputs: Vec<String> = [dir.join("out.txt"), dir.join("out.png"), rays.clone()]
        .iter()
        .map(|p| p.to_str().unwrap().to_owned())
        .chain(["/dev/zero".into(), "".into(), dir.to_str().unwrap().to_owned()])
        .collect();
    let commands = ["stats", "trace", "query", "validate", "render", "animate", "bench"];
    let flags = [
        "--json",
        "--rays",
        "--camera",
        "--random",
        "--seed",
        "--paths",
        "--any-hit",
        "--threads",
        "--hits",
        "--entities",
        "--aabbs",
        "--points",
        "--out",
        "--builder",
        "--leaf-size",
        "--bins",
        "--no-probe",
        "--watertight",
        "--moller-trumbore",
        "--frames",
        "--policy",
        "--max-sah-growth",
        "--queries",
        "--repeats",
        "--presets",
        "--width",
        "--height",
        "--mode",
        "-o",
        "--max-memory",
    ];
    let values = [
        "0",
        "1",
        "2",
        "3",
        "7",
        "-1",
        "64",
        "65",
        "1e9",
        "1e30",
        "nan",
        "inf",
        "-0",
        "18446744073709551615",
        "4294967296",
        "99999999999",
        "sah",
        "median",
        "quality",
        "spatial",
        "auto",
        "refit",
        "rebuild",
        "heatmap",
        "depth",
        "1K",
        "1G",
        "x",
    ];
    let runs: usize = std::env::var("ACCEL_FUZZ_RUNS").ok().and_then(|s| s.parse().ok()).unwrap_or(150);
    let mut rng = SplitMix64::new(77);
    let pick =
        |rng: &mut SplitMix64, list: &[&str]| list[(rng.next_u64() % list.len() as u64) as usize].to_owned();
    let mut codes = [0usize; 3];
    for _ in 0..runs {
        // Always the small scene, so that no combination of flags turns into a long job
        // on the demo scene.
        let command = pick(&mut rng, &commands);
        let mut args = vec![command.clone(), tri.to_str().unwrap().to_owned()];
        let choose = |rng: &mut SplitMix64, list: &[String]| {
            list[(rng.next_u64() % list.len() as u64) as usize].clone()
        };
        for _ in 0..rng.next_u64() % 6 {
            let flag = pick(&mut rng, &flags);
            let file_flag = matches!(flag.as_str(), "--paths" | "--entities" | "--aabbs" | "--points")
                || (flag == "--rays" && command == "trace");
            let value = match flag.as_str() {
                "--hits" | "--out" | "-o" => choose(&mut rng, &outputs),
                _ if file_flag && !rng.next_u64().is_multiple_of(4) => choose(&mut rng, &inputs),
                _ => pick(&mut rng, &values),
            };
            args.push(flag);
            if !rng.next_u64().is_multiple_of(8) {
                args.push(value);
            }
        }
        // Keep each run small: few rays, frames, repetitions and pixels, unless the case
        // sets them itself.
        let small: &[(&str, &str)] = match command.as_str() {
            "validate" => &[("--rays", "500")],
            "bench" => &[("--rays", "500"), ("--repeats", "1")],
            "animate" => &[("--frames", "3")],
            "render" => &[("--width", "32"), ("--height", "48")],
            _ => &[],
        };
        for (flag, value) in small {
            if !args.iter().any(|a| a == flag) {
                args.extend([flag.to_string(), value.to_string()]);
            }
        }
        if !args.iter().any(|a| a == "--max-memory") {
            args.extend(["--max-memory".to_owned(), "256M".to_owned()]);
        }
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let run = accel_in_4_gib(&refs);
        assert_contained(&run, &args.join(" "));
        codes[run.code as usize] += 1;
        if run.code == 2 && !run.stderr.starts_with("error:") {
            // One of accel's own error lines (clap's usage errors have their own form).
            assert_eq!(
                run.stderr.lines().filter(|l| l.starts_with("accel: ") && !l.contains(": warning: ")).count(),
                1,
                "{args:?}: {}",
                run.stderr
            );
        }
    }
    eprintln!("{runs} command lines: {} exit 0, {} exit 1, {} exit 2", codes[0], codes[1], codes[2]);
    assert!(codes[0] > 0 && codes[2] > 0);
    let _ = std::fs::remove_dir_all(dir);
}
