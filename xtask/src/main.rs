//! Project automation, run as `cargo xtask <task>`.
//!
//! - `ci`: runs `.ci/run`, where the CI steps are defined (formatting check, clippy and
//!   rustdoc with warnings denied, the whole test suite).
//! - `assets`: regenerates `assets/demo.glb`, the bundled demo scene (deterministic).
//! - `bench`: runs the criterion suites and writes `docs/BENCHMARKS.md` from their
//!   medians (`bench --report`: from the results criterion saved last, without running;
//!   `bench --embree`: with Embree 3 in the side-by-side groups, which needs Debian's
//!   `libembree-dev`).
//! - `screenshots`: renders the README's viewer pictures (`docs/viewer-*.png`) with
//!   `accel-viewer --screenshot` (headless: no window, no display).

mod bench_report;
mod demo_scene;
mod glb;

use std::path::PathBuf;
use std::process::{Command, ExitCode};

fn run_cargo(args: &[&str]) -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    eprintln!("xtask: cargo {}", args.join(" "));
    let status = Command::new(&cargo).args(args).status().map_err(|e| format!("cannot run {cargo}: {e}"))?;
    if status.success() { Ok(()) } else { Err(format!("cargo {} failed ({status})", args.join(" "))) }
}

/// Runs `.ci/run`: the CI steps live there only, so this cannot drift from what CI runs.
fn ci() -> Result<(), String> {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.ci/run");
    eprintln!("xtask: bash {}", script.display());
    let status = Command::new("bash").arg(&script).status().map_err(|e| format!("cannot run bash: {e}"))?;
    if status.success() { Ok(()) } else { Err(format!(".ci/run failed ({status})")) }
}

/// Where the demo scene lives in the repository.
fn demo_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/demo.glb")
}

fn assets() -> Result<(), String> {
    let bytes = demo_scene::generate();
    let path = demo_path();
    std::fs::write(&path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    eprintln!("xtask: wrote {} ({} bytes)", path.display(), bytes.len());
    Ok(())
}

/// Writes the saved-file bench's terrain ([`accel_core::generate::scan_terrain`]) as a
/// GLB at `out`, so that `accel bench` times the same work through a file a user loads.
fn terrain(out: Option<&str>) -> Result<(), String> {
    let out = out.ok_or("terrain: name the GLB to write, e.g. cargo xtask terrain /tmp/terrain.glb")?;
    let mesh = accel_core::generate::scan_terrain();
    let node = glb::Node {
        name: "terrain".into(),
        transform: glb::Transform::Identity,
        mesh: Some(0),
        children: Vec::new(),
    };
    let bytes = glb::write(&[("terrain".into(), mesh)], &[node], &[0]);
    std::fs::write(out, &bytes).map_err(|e| format!("{out}: {e}"))?;
    eprintln!("xtask: wrote {out} ({} bytes)", bytes.len());
    Ok(())
}

/// The README's viewer pictures: file name under `docs/`, and the viewer's arguments.
const SCREENSHOTS: &[(&str, &[&str])] = &[
    ("viewer-blas-boxes.png", &[]),
    ("viewer-depth-range.png", &["--depth", "3..5"]),
    ("viewer-picked-ray.png", &["--boxes", "none", "--pick", "0.58,0.52", "--turn", "55,-8"]),
    ("viewer-heatmap.png", &["--mode", "heatmap", "--boxes", "none"]),
    ("viewer-tlas-boxes.png", &["--boxes", "tlas", "--colour", "sah"]),
    ("viewer-outline.png", &["--select", "blas:0:1/0/0/1", "--frame-selection"]),
];

fn screenshots() -> Result<(), String> {
    let docs = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs");
    for (name, args) in SCREENSHOTS {
        let out = docs.join(name);
        let out = out.to_str().ok_or("the docs path is not UTF-8")?;
        let mut all = vec!["run", "--release", "--quiet", "-p", "accel-viewer", "--", "--screenshot", out];
        all.extend_from_slice(args);
        run_cargo(&all)?;
    }
    Ok(())
}

/// Runs the suites (unless `report_only`; with Embree when `embree`) and writes the report
/// from what they saved.
fn bench(report_only: bool, embree: bool) -> Result<(), String> {
    // Criterion's file times have a coarse grain on some file systems: a second of slack.
    let start = std::time::SystemTime::now() - std::time::Duration::from_secs(1);
    let since = if report_only {
        None
    } else {
        if embree {
            run_cargo(&["bench", "-p", "accel-benches", "--features", "embree"])?;
        } else {
            run_cargo(&["bench", "-p", "accel-benches"])?;
        }
        Some(start)
    };
    let estimates = bench_report::read_estimates(&bench_report::criterion_dir(), since)?;
    if estimates.is_empty() {
        return Err("criterion saved no estimates".into());
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/BENCHMARKS.md");
    std::fs::write(&out, bench_report::render(&estimates, cores))
        .map_err(|e| format!("{}: {e}", out.display()))?;
    eprintln!("xtask: wrote {} ({} benchmarks)", out.display(), estimates.len());
    Ok(())
}

fn main() -> ExitCode {
    let task = std::env::args().nth(1);
    let result = match task.as_deref() {
        Some("ci") => ci(),
        Some("assets") => assets(),
        Some("screenshots") => screenshots(),
        Some("terrain") => terrain(std::env::args().nth(2).as_deref()),
        Some("bench") => {
            let flags: Vec<String> = std::env::args().skip(2).collect();
            match flags.iter().find(|f| !matches!(f.as_str(), "--report" | "--embree")) {
                Some(unknown) => Err(format!("bench: unknown flag {unknown} (--report, --embree)")),
                None => bench(flags.iter().any(|f| f == "--report"), flags.iter().any(|f| f == "--embree")),
            }
        }
        _ => {
            eprintln!(
                "usage: cargo xtask <task>\n\ntasks:\n  ci       fmt check, clippy -D warnings, cargo test --workspace (what .ci/run runs)\n  assets   regenerate assets/demo.glb\n  bench    run the criterion suites, write docs/BENCHMARKS.md (--report: write it from the saved results; --embree: with Embree, needs libembree-dev)\n  screenshots  render docs/viewer-*.png with accel-viewer --screenshot\n  terrain OUT  write the saved-file bench's 871,200-triangle terrain as a GLB (for accel bench)"
            );
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_committed_demo_scene_is_what_the_generator_makes() {
        let fresh = demo_scene::generate();
        assert_eq!(fresh, demo_scene::generate(), "the generator is not deterministic");
        let committed = std::fs::read(demo_path()).unwrap();
        assert!(committed == fresh, "assets/demo.glb is stale: run `cargo xtask assets`");
    }

    #[test]
    fn the_demo_scene_loads_as_a_two_level_workload() {
        let data =
            accel_import::load_bytes(&demo_path(), &demo_scene::generate(), accel_import::Format::Gltf)
                .unwrap();
        assert_eq!(data.meshes.len(), 5);
        assert_eq!(data.instances.len(), 1 + 6 * 11 + 12 * 20 + 100);
        let tris = data.instanced_triangle_count();
        assert!((200_000..400_000).contains(&tris), "{tris} triangles");
        assert!(data.warnings.is_empty(), "{:?}", data.warnings);
        // Every generated triangle is a real one: nothing for the BLAS builder to exclude.
        for mesh in &data.meshes {
            let tris = accel_core::Triangle::from_indexed(&mesh.vertices, &mesh.indices).unwrap();
            assert!(
                tris.iter().all(accel_core::Triangle::is_usable),
                "{} has degenerate triangles",
                mesh.name
            );
        }
    }
}
