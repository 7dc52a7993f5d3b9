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
