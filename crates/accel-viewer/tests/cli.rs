//! The `accel-viewer` binary headless: `--screenshot` writes the frame and exits 0; a bad
//! scene exits 2 with one line naming the file. Shared scenes are used where
//! the scenes folder exists (`accel_testdata::scenes`).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use std::path::{Path, PathBuf};
use std::process::Command;

fn viewer() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_accel-viewer"));
    // A private runtime directory keeps Mesa's Wayland probe quiet.
    let runtime = std::env::temp_dir().join("accel-viewer-xdg");
    let _ = std::fs::create_dir_all(&runtime);
    c.env("XDG_RUNTIME_DIR", runtime);
    c
}

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("accel-viewer-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn png_size(path: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let reader = decoder.read_info().unwrap();
    (reader.info().width, reader.info().height)
}

#[test]
fn a_screenshot_of_the_demo_is_written_and_reported() {
    let dir = out_dir("demo");
    let png = dir.join("demo.png");
    let out = viewer()
        .args(["--screenshot", png.to_str().unwrap(), "--width", "480", "--height", "320", "--depth", "2..4"])
        .args(["--pick", "0.6,0.5", "--turn", "30,-10", "--time-frames", "2"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "stdout {stdout} stderr {}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(png_size(&png), (480, 320));
    assert!(stdout.contains("boxes and 279296 triangles drawn"), "{stdout}");
    assert!(stdout.contains("picked ray: hit instance"), "{stdout}");
    assert!(stdout.contains("frame time over 2 frames"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_scenes_and_arguments_exit_2_with_one_line() {
    let dir = out_dir("bad");
    let broken = dir.join("broken.gltf");
    std::fs::write(&broken, "{ not json").unwrap();
    let png = dir.join("never.png");
    for args in [
        vec![broken.to_str().unwrap(), "--screenshot", png.to_str().unwrap()],
        vec!["no/such/file.obj", "--screenshot", png.to_str().unwrap()],
        vec!["no/such/file.obj"],
        vec!["--screenshot", png.to_str().unwrap(), "--bins", "3"],
        vec!["--screenshot", png.to_str().unwrap(), "--select", "nonsense"],
        vec!["--screenshot", png.to_str().unwrap(), "--select", "tlas:0/2"],
        vec!["--screenshot", png.to_str().unwrap(), "--select", "blas:9999"],
        vec![
            "--screenshot",
            png.to_str().unwrap(),
            "--select",
            "blas:0:0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0",
        ],
        vec!["--select", "blas:"],
    ] {
        let out = viewer().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("accel-viewer:")).collect();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(lines.len(), 1, "{args:?}: {stderr}");
        assert!(!png.exists());
    }
    let out =
        viewer().args([broken.to_str().unwrap(), "--screenshot", png.to_str().unwrap()]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("broken.gltf"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shared_scenes_render_headless() {
    let Some(root) = accel_testdata::scenes() else { return };
    let dir = out_dir("shared");
    for (scene, args) in [
        ("obj/horse.obj", vec!["--mode", "heatmap"]),
        ("gltf/CesiumMilkTruck/CesiumMilkTruck.gltf", vec!["--boxes", "both", "--colour", "sah"]),
        ("obj/kitchen/kitchen.obj.gz", vec!["--leaves-only", "--colour", "leaf-size"]),
    ] {
        let png = dir.join("frame.png");
        let out = viewer()
            .arg(root.join(scene))
            .args(["--screenshot", png.to_str().unwrap(), "--width", "320", "--height", "240"])
            .args(&args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{scene}: {}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(png_size(&png), (320, 240));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn rgba(path: &Path) -> Vec<u8> {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

/// Issue 20: `--select NODE` renders the outline and the selected node's highlight
/// headless, and names the node on stdout; bad paths are in the test above.
#[test]
fn a_screenshot_with_a_selected_node_shows_the_outline_and_its_box() {
    let dir = out_dir("select");
    let plain = dir.join("plain.png");
    let selected = dir.join("selected.png");
    let run = |png: &Path, extra: &[&str]| {
        let out = viewer()
            .args(["--screenshot", png.to_str().unwrap(), "--width", "960", "--height", "600"])
            .args(extra)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(out.status.success(), "stdout {stdout} stderr {}", String::from_utf8_lossy(&out.stderr));
        stdout
    };
    run(&plain, &[]);
    let stdout = run(&selected, &["--select", "blas:0/1/0"]);
    assert!(stdout.contains("selected: blas:0:0/1/0:"), "{stdout}");
    let (a, b) = (rgba(&plain), rgba(&selected));
    assert_eq!(a.len(), b.len());
    let differ = a.chunks_exact(4).zip(b.chunks_exact(4)).filter(|(p, q)| p != q).count();
    assert!(differ > 10_000, "the outline and the highlight change the picture: {differ} pixels");
    // The selected box's colour is in the picture with the node selected, not without.
    let key = accel_viewer::selection::SELECTED;
    let cyan = |px: &[u8]| (0..3).all(|k| px[k].abs_diff(key[k]) < 10);
    let count = |v: &[u8]| v.chunks_exact(4).filter(|p| cyan(p)).count();
    assert!(
        count(&a) < 20 && count(&b) > 100,
        "selected-box pixels: {} without, {} with",
        count(&a),
        count(&b)
    );
    // Framed, the node's box fills the view: more of its colour.
    let framed = dir.join("framed.png");
    run(&framed, &["--select", "blas:0/1/0", "--frame-selection"]);
    let c = rgba(&framed);
    assert!(count(&c) > count(&b), "framed: {} selected-box pixels, {} before", count(&c), count(&b));
    let _ = std::fs::remove_dir_all(&dir);
}
