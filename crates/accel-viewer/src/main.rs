//! `accel-viewer [SCENE]`: the window, or with `--screenshot FILE.png` one frame rendered
//! offscreen and written as a PNG.

use accel_viewer::headless::{self, HeadlessFrame};
use accel_viewer::{
    BoxLayer, BuilderChoice, ColourBy, DepthRange, GpuLook, SplitChoice, Startup, ViewMode, ViewOptions,
    ViewerApp,
};
use clap::{Parser, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Boxes {
    None,
    Tlas,
    Blas,
    Both,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Colour {
    Depth,
    LeafSize,
    Sah,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Mode {
    Shaded,
    Heatmap,
    /// Ray traced on the GPU: depth.
    GpuDepth,
    /// Ray traced on the GPU: normals.
    GpuNormals,
    /// Ray traced on the GPU: the traversal heatmap.
    GpuHeatmap,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Builder {
    Sah,
    Median,
    /// Binned SAH, then reinsertion (cheaper trees, slower builds).
    Quality,
    /// Spatial splits for the BLASes (cheaper trees where large and small triangles
    /// overlap, slower builds).
    Spatial,
}

/// View a scene with its BVH bounds (OBJ, .obj.gz, glTF, GLB; the bundled demo scene when
/// none is given).
#[derive(Debug, Parser)]
#[command(name = "accel-viewer", version)]
struct Args {
    /// The scene file.
    scene: Option<PathBuf>,
    /// Render one frame offscreen (no window, no display), write it here and exit.
    #[arg(long, value_name = "FILE.png")]
    screenshot: Option<PathBuf>,
    /// Picture width in pixels (with --screenshot).
    #[arg(long, default_value_t = 1280)]
    width: u32,
    /// Picture height in pixels (with --screenshot).
    #[arg(long, default_value_t = 800)]
    height: u32,
    /// Depths shown: A..B, A.. or A.
    #[arg(long, value_name = "A..B")]
    depth: Option<DepthRange>,
    /// Shaded scene, traversal-cost heatmap, or ray traced on the GPU.
    #[arg(long, value_enum, default_value_t = Mode::Shaded)]
    mode: Mode,
    /// Which boxes to overlay.
    #[arg(long, value_enum, default_value_t = Boxes::Blas)]
    boxes: Boxes,
    /// What colours the boxes.
    #[arg(long, value_enum, default_value_t = Colour::Depth)]
    colour: Colour,
    /// Only leaf boxes.
    #[arg(long)]
    leaves_only: bool,
    /// Hide boxes behind geometry (default: drawn through it).
    #[arg(long)]
    occluded_boxes: bool,
    /// The builder.
    #[arg(long, value_enum, default_value_t = Builder::Sah)]
    builder: Builder,
    /// SAH bins.
    #[arg(long, default_value_t = accel_core::BuildParams::DEFAULT_BINS)]
    bins: u32,
    /// Largest leaf.
    #[arg(long)]
    max_leaf_size: Option<u32>,
    /// With --screenshot: cast a ray through the view at X,Y (fractions of its width and
    /// height from the top left) and show its visited nodes.
    #[arg(long, value_name = "X,Y", value_parser = parse_pair)]
    pick: Option<[f32; 2]>,
    /// With --screenshot: turn the camera by YAW,PITCH degrees after picking, so the ray is
    /// seen from the side.
    #[arg(long, value_name = "YAW,PITCH", value_parser = parse_pair, allow_hyphen_values = true)]
    turn: Option<[f32; 2]>,
    /// Select this node with the BVH outline open: tlas, tlas:0/1 (child steps from the
    /// root, 0 = left, 1 = right), blas:M (mesh M's root), blas:M:0/1/0, or blas:0/1/0 for
    /// mesh 0. A path that names no node exits 2.
    #[arg(long, value_name = "NODE")]
    select: Option<String>,
    /// With --screenshot and --select: move the camera to fit the selected node's box.
    #[arg(long, requires = "select")]
    frame_selection: bool,
    /// With --screenshot: time this many more frames and print their median. In the
    /// window: draw this many frames back to back, print their times and close.
    #[arg(long, default_value_t = 0)]
    time_frames: usize,
    /// In the window: the folder the Screenshot button writes to (default: the current
    /// directory).
    #[arg(long, value_name = "DIR")]
    screenshot_dir: Option<PathBuf>,
    /// In the window: the folder where the viewer keeps its recent files between runs
    /// (default: accel-viewer in the user's config folder).
    #[arg(long, value_name = "DIR", env = "ACCEL_VIEWER_STATE")]
    state_dir: Option<PathBuf>,
}

fn parse_pair(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("{s:?}: expected two numbers, X,Y"))?;
    let n = |t: &str| {
        t.trim()
            .parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{s:?}: {t:?} is not a number"))
    };
    Ok([n(a)?, n(b)?])
}

fn startup(args: &Args) -> Startup {
    let options = ViewOptions {
        layer: match args.boxes {
            Boxes::None => BoxLayer::None,
            Boxes::Tlas => BoxLayer::Tlas,
            Boxes::Blas => BoxLayer::Blas,
            Boxes::Both => BoxLayer::Both,
        },
        colour_by: match args.colour {
            Colour::Depth => ColourBy::Depth,
            Colour::LeafSize => ColourBy::LeafSize,
            Colour::Sah => ColourBy::Sah,
        },
        depth: args.depth.unwrap_or_default(),
        leaves_only: args.leaves_only,
        xray: !args.occluded_boxes,
        mode: match args.mode {
            Mode::Shaded => ViewMode::Shaded,
            Mode::Heatmap => ViewMode::Heatmap,
            Mode::GpuDepth => ViewMode::Gpu(GpuLook::Depth),
            Mode::GpuNormals => ViewMode::Gpu(GpuLook::Normals),
            Mode::GpuHeatmap => ViewMode::Gpu(GpuLook::Heatmap),
        },
        ..ViewOptions::default()
    };
    let split = match args.builder {
        Builder::Median => SplitChoice::Median,
        Builder::Sah | Builder::Quality => SplitChoice::Sah,
        Builder::Spatial => SplitChoice::Spatial,
    };
    let default_leaf = match split {
        SplitChoice::Median => accel_core::BuildParams::median(),
        _ => accel_core::BuildParams::sah(),
    }
    .max_leaf_size;
    let builder = BuilderChoice {
        split,
        bins: args.bins,
        max_leaf_size: args.max_leaf_size.unwrap_or(default_leaf),
        reinsertion: matches!(args.builder, Builder::Quality),
    };
    // No state folder here: only the window keeps recent files (see `main`), so that
    // scripted `--screenshot` runs over many scenes leave the user's list alone.
    Startup {
        scene: args.scene.clone(),
        options,
        builder,
        select: None,
        state_dir: None,
        screenshot_dir: args.screenshot_dir.clone(),
    }
}

/// The window drawing frames back to back for `--time-frames`: it prints the time between
/// frames (what a user waits for: UI, view render, present) and closes.
struct TimedWindow {
    app: ViewerApp,
    frames: usize,
    times: Vec<f64>,
    last: Option<std::time::Instant>,
}

impl eframe::App for TimedWindow {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        if let Some(seconds) = frame.info().cpu_usage {
            self.app.report_frame_work(f64::from(seconds));
        }
        self.app.ui(ui);
        let now = std::time::Instant::now();
        if let Some(last) = self.last.replace(now) {
            self.times.push(now.duration_since(last).as_secs_f64());
        }
        if self.times.len() == self.frames {
            let mut t = self.times.clone();
            t.sort_by(f64::total_cmp);
            println!(
                "window: {} frames, {} boxes drawn: median {:.1} ms, min {:.1} ms, max {:.1} ms",
                t.len(),
                self.app.drawn_boxes(),
                t[t.len() / 2] * 1e3,
                t[0] * 1e3,
                t[t.len() - 1] * 1e3
            );
            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
        } else {
            ui.ctx().request_repaint();
        }
    }
}

fn fail(message: impl std::fmt::Display) -> ExitCode {
    eprintln!("accel-viewer: {message}");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let args = Args::parse();
    let mut startup = startup(&args);
    if let Some(text) = &args.select {
        match text.parse() {
            Ok(path) => startup.select = Some(path),
            Err(e) => return fail(format!("--select: {e}")),
        }
    }
    if let Err(e) = startup.builder.params().check() {
        return fail(format!("builder: {e}"));
    }
    if let Some(out) = &args.screenshot {
        let frame = HeadlessFrame {
            startup,
            width: args.width,
            height: args.height,
            pick: args.pick,
            turn: args.turn.unwrap_or([0.0, 0.0]),
            frame_selection: args.frame_selection,
            timed_frames: args.time_frames,
        };
        let report = match headless::run(&frame) {
            Ok(r) => r,
            Err(e) => return fail(e),
        };
        if let Err(e) = headless::write_png(out, &report.rgba, report.size) {
            return fail(e);
        }
        println!(
            "{}: {}×{} on {}, {} boxes and {} triangles drawn",
            out.display(),
            report.size[0],
            report.size[1],
            report.adapter,
            report.drawn_boxes,
            report.drawn_triangles
        );
        if let Some(p) = &report.pick {
            println!("picked ray: {p}");
        }
        if let Some(s) = &report.selection {
            println!("selected: {s}");
        }
        if !report.frame_seconds.is_empty() {
            let mut t = report.frame_seconds.clone();
            t.sort_by(f64::total_cmp);
            println!(
                "frame time over {} frames: median {:.1} ms, min {:.1} ms, max {:.1} ms",
                t.len(),
                t[t.len() / 2] * 1e3,
                t[0] * 1e3,
                t[t.len() - 1] * 1e3
            );
        }
        return ExitCode::SUCCESS;
    }
    // A bad scene named on the command line is refused before any window opens.
    if let Some(path) = &startup.scene
        && let Err(e) = accel_import::load(path)
    {
        return fail(e);
    }
    let startup = Startup {
        state_dir: args.state_dir.clone().or_else(|| dirs::config_dir().map(|d| d.join("accel-viewer"))),
        ..startup
    };
    let options = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_drag_and_drop(true)
            .with_title("accel viewer"),
        ..Default::default()
    };
    let timed_frames = args.time_frames;
    let result = eframe::run_native(
        "accel viewer",
        options,
        Box::new(move |cc| {
            let state = cc.wgpu_render_state.as_ref().ok_or("eframe started without its wgpu renderer")?;
            let app = ViewerApp::new(state, startup);
            if timed_frames == 0 {
                Ok(Box::new(app))
            } else {
                Ok(Box::new(TimedWindow { app, frames: timed_frames, times: Vec::new(), last: None }))
            }
        }),
    );
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(e),
    }
}
