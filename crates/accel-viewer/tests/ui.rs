//! UI tests: the real app (eframe through egui_kittest, rendered with wgpu on whatever
//! adapter is there — Mesa's lavapipe or llvmpipe on machines without a GPU). The panel's
//! controls change what is drawn, clicks cast rays, and snapshots of the whole window are
//! compared with committed baselines (`UPDATE_SNAPSHOTS=1 cargo test -p accel-viewer --test
//! ui` rewrites them).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on failure

use accel_viewer::{BoxLayer, GpuLook, SplitChoice, Startup, ViewMode, ViewerApp};
use egui::accesskit::Role;
use egui_kittest::kittest::{NodeT, Queryable};
use egui_kittest::{Harness, SnapshotOptions};

const SIZE: [f32; 2] = [1000.0, 840.0];

fn harness(startup: Startup) -> Harness<'static, ViewerApp> {
    harness_sized(startup, SIZE)
}

fn harness_sized(startup: Startup, size: [f32; 2]) -> Harness<'static, ViewerApp> {
    let mut harness = Harness::builder().with_size(size).wgpu().build_eframe(move |cc| {
        let state = cc.wgpu_render_state.as_ref().expect("kittest's wgpu renderer gives a render state");
        let mut app = ViewerApp::new(state, startup);
        app.show_timings = false;
        app
    });
    harness.run();
    harness
}

fn demo() -> Harness<'static, ViewerApp> {
    harness(Startup::default())
}

/// Clicks the primary button at `pos` (a press and a release without moving: a click).
fn click_at(harness: &mut Harness<'_, ViewerApp>, pos: egui::Pos2) {
    harness.hover_at(pos);
    harness.run();
    harness.drag_at(pos);
    harness.drop_at(pos);
    harness.run();
}

#[test]
fn the_depth_sliders_choose_the_boxes_drawn() {
    let mut h = demo();
    let boxes = h.state().boxes().expect("the demo opened").clone();
    let all = h.state().drawn_boxes();
    assert_eq!(all as usize, boxes.blas.range(0, u32::MAX).len());
    assert!(all > 10_000, "the demo's BLAS boxes: {all}");

    h.get_by_role_and_label(Role::Slider, "depth to").set_value_accesskit(2.0);
    h.run();
    let shallow = h.state().drawn_boxes();
    assert_eq!(shallow as usize, boxes.blas.range(0, 2).len());
    assert!(shallow < all);

    h.get_by_role_and_label(Role::Slider, "depth from").set_value_accesskit(2.0);
    h.run();
    assert_eq!(h.state().drawn_boxes() as usize, boxes.blas.range(2, 2).len());
    // One depth of every instance's BLAS: at most 4 nodes per root.
    assert!(h.state().drawn_boxes() <= 4 * h.state().document().map_or(0, |d| d.data.instances.len()) as u32);
}

#[test]
fn layers_and_leaves_only_choose_the_boxes_drawn() {
    let mut h = demo();
    let boxes = h.state().boxes().expect("the demo opened").clone();
    h.get_by_label("leaves only").click();
    h.run();
    assert_eq!(h.state().drawn_boxes() as usize, boxes.blas_leaves.range(0, u32::MAX).len());

    h.get_by_role_and_label(Role::RadioButton, "TLAS").click();
    h.run();
    assert_eq!(h.state().options.layer, BoxLayer::Tlas);
    assert_eq!(h.state().drawn_boxes() as usize, boxes.tlas_leaves.range(0, u32::MAX).len());

    h.get_by_role_and_label(Role::RadioButton, "both").click();
    h.run();
    let both = boxes.tlas_leaves.range(0, u32::MAX).len() + boxes.blas_leaves.range(0, u32::MAX).len();
    assert_eq!(h.state().drawn_boxes() as usize, both);

    h.get_by_role_and_label(Role::RadioButton, "none").click();
    h.run();
    assert_eq!(h.state().drawn_boxes(), 0);
}

#[test]
fn a_click_on_the_mesh_hits_and_a_click_on_empty_space_misses() {
    let mut h = demo();
    let view = h.state().view_rect();
    assert!(view.width() > 100.0 && view.height() > 100.0, "{view:?}");

    click_at(&mut h, view.center());
    let pick = h.state().pick().expect("a click casts a ray");
    let hit = pick.hit.as_ref().expect("the middle of the framed demo is terrain");
    assert!(pick.blas.primitive_tests > 0 && pick.blas_nodes > 0);
    let doc = h.state().document().expect("open");
    assert_eq!(
        doc.scene.closest_hit(&pick.ray).map(|x| (x.instance, x.hit.triangle)),
        Some((hit.hit.instance, hit.hit.hit.triangle))
    );
    h.get_by_label_contains("hit: instance");

    // The top right corner of the view looks past the scene.
    click_at(&mut h, view.right_top() + egui::vec2(-4.0, 4.0));
    let pick = h.state().pick().expect("a click casts a ray");
    assert!(pick.hit.is_none(), "{:?}", pick.hit);
    h.get_by_label("no hit");

    h.get_by_label("Clear ray").click_accesskit();
    h.run();
    assert!(h.state().pick().is_none());
}

#[test]
fn dragging_orbits_with_fewer_boxes_and_scrolling_zooms() {
    let mut h = demo();
    let all = h.state().drawn_boxes();
    let (yaw, distance) = (h.state().camera.yaw, h.state().camera.distance);
    let view = h.state().view_rect();
    let start = view.center();
    h.hover_at(start);
    h.drag_at(start);
    h.run();
    h.hover_at(start + egui::vec2(60.0, 0.0));
    // One frame: each harness step is a quarter second, past `SETTLE_SECONDS`, so the
    // frame after it sees a camera that has stopped.
    h.step();
    assert!(h.state().camera.yaw != yaw, "a drag turns the camera");
    let moving = h.state().drawn_boxes();
    assert!(moving <= accel_viewer::app::MOVING_BOX_BUDGET && moving > 0, "{moving} boxes while moving");
    h.drop_at(start + egui::vec2(60.0, 0.0));
    h.run();
    assert_eq!(h.state().drawn_boxes(), all, "every box again once the camera stops");
    assert!(h.state().pick().is_none(), "a drag is not a click");

    h.hover_at(start);
    h.event(egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Point,
        delta: egui::vec2(0.0, 120.0),
        modifiers: egui::Modifiers::NONE,
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Wheel,
    });
    h.run();
    assert!(h.state().camera.distance < distance, "scrolling up comes closer");
    h.key_press(egui::Key::F);
    h.run();
    assert!((h.state().camera.distance - distance).abs() < 1e-3 * distance, "F frames the scene again");
}

#[test]
fn changing_the_builder_rebuilds_and_updates_the_figures() {
    let mut h = demo();
    let before = h.state().document().expect("open").blas;
    h.get_by_role_and_label(Role::RadioButton, "median").click();
    h.run();
    let doc = h.state().document().expect("still open");
    assert!(doc.builder.split == SplitChoice::Median);
    assert_ne!(doc.blas.sah_cost, before.sah_cost);
    assert_eq!(doc.blas.primitives, before.primitives);
    h.get_by_label_contains("median split");

    // A BLAS gathers its subtrees of up to 8 triangles into leaves (the ones its rays
    // test together): a larger leaf size is what changes them.
    let median = doc.blas.leaves;
    h.get_by_role_and_label(Role::Slider, "max leaf size").set_value_accesskit(32.0);
    h.run();
    let doc = h.state().document().expect("still open");
    assert!(doc.builder.split == SplitChoice::Median && doc.builder.max_leaf_size == 32);
    assert!(doc.blas.leaves < median, "larger leaves make fewer of them: {} vs {median}", doc.blas.leaves);

    h.get_by_role_and_label(Role::RadioButton, "binned SAH").click();
    h.run();
    let doc = h.state().document().expect("still open");
    assert!(doc.builder.split == SplitChoice::Sah);
    let plain = doc.blas.sah_cost;
    h.get_by_label_contains("reinsertion").click_accesskit();
    h.run();
    let doc = h.state().document().expect("still open");
    assert!(doc.builder.reinsertion);
    assert!(doc.blas.sah_cost < plain, "reinsertion lowers the SAH cost: {plain} -> {}", doc.blas.sah_cost);
    h.get_by_label_contains("leaves ≤ 32, reinsertion");

    // Spatial splits: the same triangles, each still counted once.
    h.get_by_role_and_label(Role::RadioButton, "spatial").click();
    h.run();
    let doc = h.state().document().expect("still open");
    assert!(doc.builder.split == SplitChoice::Spatial);
    assert_eq!(doc.blas.primitives, before.primitives);
    h.get_by_label_contains("spatial splits, 16 bins");
}

#[test]
fn a_bad_file_shows_its_error_and_keeps_the_scene() {
    let dir = std::env::temp_dir().join(format!("accel-viewer-ui-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("broken.glb");
    std::fs::write(&bad, b"glTF\x02\x00\x00\x00garbage").expect("write");

    let mut h = demo();
    let field = h.get_by_role(Role::TextInput);
    field.focus();
    field.type_text(&bad.display().to_string());
    h.run();
    h.get_by_label("Open").click();
    h.run();
    let error = h.state().error().expect("the broken file is refused").to_owned();
    assert!(error.contains("broken.glb"), "{error}");
    assert!(h.state().document().is_some_and(|d| d.name() == "demo.glb"), "the demo stays open");
    h.get_by_label_contains("broken.glb");

    // A bad scene at start-up: an empty viewer that says why, not a crash.
    let h = harness(Startup { scene: Some(dir.join("missing.obj")), ..Startup::default() });
    assert!(h.state().document().is_none());
    assert!(h.state().error().is_some_and(|e| e.contains("missing.obj")));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A file dropped on the window, as an integration hands it to egui.
#[derive(Debug)]
struct Dropped(std::path::PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &std::path::Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

#[test]
fn a_file_dropped_on_the_window_opens() {
    let dir = std::env::temp_dir().join(format!("accel-viewer-drop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let quad = dir.join("quad.obj");
    std::fs::write(&quad, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").expect("write");

    let mut h = demo();
    h.input_mut().dropped_files.push(std::sync::Arc::new(Dropped(quad.clone())));
    h.run();
    let doc = h.state().document().expect("open");
    assert_eq!(doc.name(), "quad.obj");
    assert_eq!(doc.data.instanced_triangle_count(), 2);
    assert!(h.state().error().is_none());
    h.get_by_label("quad.obj");
    h.get_by_label("1 mesh · 1 instance · 2 triangles (2 instanced)");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn heatmap_mode_traces_the_view_with_its_scale() {
    let mut h = demo();
    h.get_by_role_and_label(Role::RadioButton, "heatmap").click_accesskit();
    h.run();
    assert_eq!(h.state().options.mode, ViewMode::Heatmap);
    let view = h.state().view_rect();
    let map = h.state().heatmap().expect("traced");
    assert_eq!((map.width, map.height), (view.width().round() as u32, view.height().round() as u32));
    assert!(map.max_nodes > 1 && map.mean_nodes > 1.0);
    h.get_by_label_contains("nodes visited per pixel");
}

#[test]
fn the_gpu_view_traces_the_view_on_the_gpu() {
    let mut h = demo();
    h.get_by_role_and_label(Role::RadioButton, "GPU ray traced").click_accesskit();
    h.run();
    assert_eq!(h.state().options.mode, ViewMode::Gpu(GpuLook::Depth));
    let view = h.state().view_rect();
    let size = [view.width().round() as u32, view.height().round() as u32];
    for (label, look) in
        [("normals", GpuLook::Normals), ("nodes visited", GpuLook::Heatmap), ("distance", GpuLook::Depth)]
    {
        h.get_by_role_and_label(Role::RadioButton, label).click_accesskit();
        h.run();
        assert_eq!(h.state().options.mode, ViewMode::Gpu(look));
        let gpu = h.state().gpu_view();
        assert!(gpu.error.is_none(), "{:?}", gpu.error);
        let shot = gpu.shot().expect("traced");
        assert_eq!(shot.size, size, "{label}: one ray per pixel of the view");
        assert!(shot.mean_nodes > 1.0, "{label}: {}", shot.mean_nodes);
        h.get_by_label_contains("rays on");
        h.get_by_label_contains("scene on the GPU");
    }
    h.get_by_role_and_label(Role::RadioButton, "normals").click_accesskit();
    h.get_by_role_and_label(Role::RadioButton, "none").click_accesskit();
    h.run();
    h.snapshot_options("demo_gpu_normals", &snapshot_options());
    // Leaving the view drops the picture.
    h.get_by_role_and_label(Role::RadioButton, "shaded").click_accesskit();
    h.run();
    assert!(h.state().gpu_view().shot().is_none());
}

fn snapshot_options() -> SnapshotOptions {
    // Baselines come from lavapipe (Vulkan). The GL fallback (llvmpipe) rasterises lines
    // by other rules: on the densest picture, all BLAS boxes, 5 348 of its 840 000 pixels
    // differ; anything that changes what is drawn (a depth range, a layer, the highlight)
    // changes far more.
    SnapshotOptions::new().max_failed_pixels(6_500)
}

#[test]
fn snapshots_of_the_demo() {
    let mut h = demo();
    h.snapshot_options("demo_blas_boxes", &snapshot_options());

    h.get_by_role_and_label(Role::Slider, "depth from").set_value_accesskit(3.0);
    h.get_by_role_and_label(Role::Slider, "depth to").set_value_accesskit(5.0);
    h.run();
    h.snapshot_options("demo_depth_3_to_5", &snapshot_options());

    let view = h.state().view_rect();
    click_at(&mut h, view.center());
    h.state_mut().camera.yaw += 0.9;
    h.run();
    h.snapshot_options("demo_picked_ray", &snapshot_options());

    h.get_by_role_and_label(Role::RadioButton, "heatmap").click_accesskit();
    h.run();
    h.snapshot_options("demo_heatmap", &snapshot_options());
}

/// Runs frames as the window would: until the app stops asking for them, including the
/// repaints it asks for later (a timer), which eframe honours and `Harness::run` does not
/// wait for. Each step advances egui's clock by the harness's step (a quarter second).
fn settle(h: &mut Harness<'_, ViewerApp>) {
    for _ in 0..20 {
        h.step();
        let delay = h
            .output()
            .viewport_output
            .get(&egui::ViewportId::ROOT)
            .map_or(std::time::Duration::MAX, |v| v.repaint_delay);
        // Nothing asked for within a few seconds: what is on screen stays until input.
        if delay > std::time::Duration::from_secs(5) {
            return;
        }
    }
    panic!("the app keeps asking for frames");
}

fn wheel(h: &mut Harness<'_, ViewerApp>, at: egui::Pos2, amount: f32) {
    h.hover_at(at);
    h.event(egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Point,
        delta: egui::vec2(0.0, amount),
        modifiers: egui::Modifiers::NONE,
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Wheel,
    });
}

/// Issue 20: after a wheel zoom the view stayed at the moving budget until the mouse moved.
#[test]
fn every_box_is_drawn_again_once_a_zoom_stops() {
    let mut h = demo();
    let all = h.state().drawn_boxes();
    assert!(all > accel_viewer::app::MOVING_BOX_BUDGET, "the demo has more boxes than the budget: {all}");
    let distance = h.state().camera.distance;
    let centre = h.state().view_rect().center();
    wheel(&mut h, centre, 120.0);
    h.step();
    assert!(h.state().camera.distance < distance, "the wheel zooms");
    assert!(h.state().drawn_boxes() <= accel_viewer::app::MOVING_BOX_BUDGET, "fewer boxes while zooming");
    settle(&mut h);
    assert_eq!(h.state().drawn_boxes(), all, "every box again once the zoom stops, with no mouse move");
    // And the panel says so (it is drawn before the view counts its boxes).
    h.get_by_label(&format!("boxes drawn: {all}"));

    // A drag held still (the button still down) is not a moving camera either.
    h.hover_at(centre);
    h.drag_at(centre);
    h.run();
    h.hover_at(centre + egui::vec2(40.0, 10.0));
    h.step();
    assert!(h.state().drawn_boxes() <= accel_viewer::app::MOVING_BOX_BUDGET);
    settle(&mut h);
    assert_eq!(h.state().drawn_boxes(), all, "every box once the mouse stops, button still down");
    h.drop_at(centre + egui::vec2(40.0, 10.0));
    settle(&mut h);
    assert_eq!(h.state().drawn_boxes(), all);
}

/// Issue 20: the heatmap traced for the old view stayed over the orbiting geometry.
#[test]
fn the_heatmap_hides_while_the_camera_moves_and_is_traced_again_when_it_stops() {
    let mut h = demo();
    h.get_by_role_and_label(Role::RadioButton, "heatmap").click_accesskit();
    settle(&mut h);
    assert!(h.state().heatmap_drawn(), "the heatmap is laid over the view");
    let first = h.state().heatmap().expect("traced").clone();

    let start = h.state().view_rect().center();
    h.hover_at(start);
    h.drag_at(start);
    h.run();
    h.hover_at(start + egui::vec2(80.0, 0.0));
    h.step();
    assert!(!h.state().heatmap_drawn(), "no heatmap of the old view over the moving one");
    wheel(&mut h, start, -60.0);
    h.step();
    assert!(!h.state().heatmap_drawn(), "nor while zooming");

    settle(&mut h);
    assert!(h.state().heatmap_drawn(), "traced again once the camera stops");
    assert_ne!(h.state().heatmap().expect("traced").nodes, first.nodes, "for the new view");
    h.drop_at(start + egui::vec2(80.0, 0.0));
    settle(&mut h);
    assert!(h.state().heatmap_drawn());
}

/// Issue 20: the frame time counted the idle time between repaints.
#[test]
fn the_frame_time_is_the_work_of_a_frame_not_the_wait_between_frames() {
    let mut h = demo();
    h.state_mut().show_timings = true;
    let mut slowest = 0.0f64;
    let mut step = |h: &mut Harness<'_, ViewerApp>| {
        let start = std::time::Instant::now();
        h.step();
        slowest = slowest.max(start.elapsed().as_secs_f64());
    };
    // Every frame the figure can stand for is one timed here.
    for _ in 0..accel_viewer::app::FRAMES_TIMED {
        step(&mut h);
    }
    for _ in 0..3 {
        // The user reads the panel; nothing repaints.
        std::thread::sleep(std::time::Duration::from_secs(1));
        step(&mut h);
    }
    let shown = h.state().frame_seconds();
    assert!(shown > 0.0, "a figure is shown");
    assert!(shown <= slowest, "{:.1} ms shown, the slowest frame took {:.1} ms", shown * 1e3, slowest * 1e3);
    h.get_by_label_contains("ms to build and draw");
}

/// Issue 20: a rebuild cleared the picked ray, so two builders could not be compared on it.
#[test]
fn the_picked_ray_survives_a_rebuild_and_is_traced_through_the_new_tree() {
    let mut h = demo();
    let centre = h.state().view_rect().center();
    click_at(&mut h, centre);
    let before = h.state().pick().expect("a click casts a ray").clone();
    h.get_by_role_and_label(Role::RadioButton, "median").click();
    h.run();
    assert!(
        h.state().document().expect("open").builder.split == SplitChoice::Median,
        "rebuilt with the median builder"
    );
    let after = h.state().pick().expect("the ray stays").clone();
    assert_eq!(after.ray, before.ray, "the same ray");
    let fresh = accel_viewer::picking::pick(h.state().document().expect("open"), before.ray);
    assert_eq!(after, fresh, "traced through the new tree");
    assert_ne!(
        (after.blas.nodes_visited, after.blas_nodes),
        (before.blas.nodes_visited, before.blas_nodes),
        "another tree, other counters"
    );
    assert_eq!(after.hit.map(|x| x.hit), before.hit.map(|x| x.hit), "the same hit");
    h.get_by_label_contains("hit: instance");

    // A new scene is another scene: its ray is gone.
    h.get_by_label("Demo").click();
    h.run();
    assert!(h.state().pick().is_none());
}

fn write_temp(name: &str, files: &[(&str, &str)]) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("accel-viewer-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    for (file, text) in files {
        std::fs::write(dir.join(file), text).expect("write");
    }
    dir
}

fn open_in_panel(h: &mut Harness<'_, ViewerApp>, path: &std::path::Path) {
    h.get_by_role(Role::TextInput).focus();
    h.run();
    // Replace what the field holds (the last file typed), as a user selecting it all would.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    h.key_press(egui::Key::Backspace);
    h.run();
    h.get_by_role(Role::TextInput).type_text(&path.display().to_string());
    h.run();
    h.get_by_label("Open").click();
    h.run();
}

/// Issue 20: an opened scene kept the camera's direction, and nothing reset the view.
#[test]
fn an_opened_scene_gets_its_default_view_and_the_view_can_be_reset() {
    let dir = write_temp("reset", &[("quad.obj", "v 0 0 0\nv 4 0 0\nv 4 1 0\nv 0 1 0\nf 1 2 3 4\n")]);
    let mut h = demo();
    let default_view = |h: &Harness<'_, ViewerApp>| {
        let mut camera = accel_viewer::OrbitCamera::default();
        camera.frame(&h.state().document().expect("open").scene.bounds());
        camera
    };
    assert_eq!(h.state().camera, default_view(&h));
    let turn = |h: &mut Harness<'_, ViewerApp>| {
        let start = h.state().view_rect().center();
        h.hover_at(start);
        h.drag_at(start);
        h.run();
        h.hover_at(start + egui::vec2(150.0, 40.0));
        h.run();
        h.drop_at(start + egui::vec2(150.0, 40.0));
        settle(h);
        wheel(h, start, 200.0);
        settle(h);
    };
    turn(&mut h);
    assert_ne!(h.state().camera, default_view(&h));
    open_in_panel(&mut h, &dir.join("quad.obj"));
    assert_eq!(h.state().document().expect("open").name(), "quad.obj");
    assert_eq!(h.state().camera, default_view(&h), "the quad from its own default view");

    turn(&mut h);
    h.get_by_label("Reset view").click();
    h.run();
    assert_eq!(h.state().camera, default_view(&h), "the button resets the view");
    for key in [egui::Key::Home, egui::Key::R] {
        turn(&mut h);
        // Click the view first, as a user would, so that the file field lets go of the keys.
        let corner = h.state().view_rect().left_top() + egui::vec2(3.0, 3.0);
        click_at(&mut h, corner);
        h.key_press(key);
        h.run();
        assert_eq!(h.state().camera, default_view(&h), "{key:?} resets the view");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 20: a file without triangles silently replaced the scene with an empty one.
#[test]
fn a_file_without_triangles_is_a_warning_and_the_scene_stays() {
    let dir = write_temp(
        "empty",
        &[
            ("empty.obj", ""),
            ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\np 1 2 3\n"),
            ("lines.obj", "v 0 0 0\nv 1 0 0\nl 1 2\n"),
        ],
    );
    let mut h = demo();
    for file in ["empty.obj", "points.obj", "lines.obj"] {
        open_in_panel(&mut h, &dir.join(file));
        assert!(h.state().document().is_some_and(|d| d.name() == "demo.glb"), "{file}: the demo stays open");
        let warning = h.state().warning().unwrap_or_else(|| panic!("{file}: a warning")).to_owned();
        assert!(warning.contains(file) && warning.contains("no triangles"), "{warning}");
        assert!(h.state().error().is_none(), "{file}: a warning, not an error");
        h.get_by_label_contains(&format!("{file}: no triangles"));
        h.get_by_label_contains("meshes ·");
    }
    // A good file clears the warning.
    h.get_by_label("Demo").click();
    h.run();
    assert!(h.state().warning().is_none());

    // At start-up there is no scene to keep: an empty viewer that says why.
    let h = harness(Startup { scene: Some(dir.join("points.obj")), ..Startup::default() });
    assert!(h.state().document().is_none());
    assert!(h.state().warning().is_some_and(|w| w.contains("points.obj")));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The view's pixels (RGBA8, rows from the top) as the last frame drew them.
fn view_pixels(h: &mut Harness<'_, ViewerApp>) -> Vec<[u8; 4]> {
    let view = h.state().view_rect();
    let image = h.render().expect("kittest renders with wgpu");
    let ppp = h.ctx.pixels_per_point();
    let (x0, y0) = ((view.min.x * ppp).round() as u32, (view.min.y * ppp).round() as u32);
    let (x1, y1) = ((view.max.x * ppp).round() as u32, (view.max.y * ppp).round() as u32);
    let mut out = Vec::new();
    for y in y0..y1.min(image.height()) {
        for x in x0..x1.min(image.width()) {
            out.push(image.get_pixel(x, y).0);
        }
    }
    out
}

/// Issue 20: at 1280×800 the pick counters were cut off at the bottom of the panel.
#[test]
fn the_pick_readout_is_on_screen_in_a_1280_by_800_window() {
    let size = [1280.0, 800.0];
    let mut h = harness_sized(Startup::default(), size);
    let centre = h.state().view_rect().center();
    click_at(&mut h, centre);
    assert!(h.state().pick().is_some_and(|p| p.hit.is_some()), "the centre of the demo is terrain");
    let screen = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(size[0], size[1]));
    for label in ["hit: instance", "instance test", "triangle test", "Clear ray"] {
        let rect = h.get_by_label_contains(label).rect();
        assert!(screen.contains_rect(rect), "{label:?} at {rect:?}, off the {screen:?} window");
    }
}

/// Issue 20: the picked ray's yellow "BLAS entered" boxes vanished among the depth colours.
#[test]
fn a_picked_ray_dims_the_other_boxes() {
    // Box colours are saturated; the shaded terrain and the background are grey.
    let saturated = |pixels: &[[u8; 4]]| {
        pixels
            .iter()
            .filter(|p| {
                let (hi, lo) = (p[0].max(p[1]).max(p[2]), p[0].min(p[1]).min(p[2]));
                hi - lo > 90
            })
            .count()
    };
    let mut h = demo();
    let before = saturated(&view_pixels(&mut h));
    let centre = h.state().view_rect().center();
    click_at(&mut h, centre);
    assert!(h.state().pick().is_some_and(|p| p.blas_nodes > 0));
    let pixels = view_pixels(&mut h);
    let after = saturated(&pixels);
    assert!(before > 20_000, "the demo's boxes colour the view: {before} pixels");
    assert!(after * 3 < before, "{before} saturated pixels before the pick, {after} after");
    let [r, g, b] = accel_viewer::picking::BLAS_VISITED;
    let yellow = pixels
        .iter()
        .filter(|p| p[0].abs_diff(r) < 8 && p[1].abs_diff(g) < 8 && p[2].abs_diff(b) < 8)
        .count();
    assert!(yellow > 50, "the entered BLAS boxes are drawn in full: {yellow} pixels");
}

/// Issue 20: in "both" mode the TLAS and the BLAS shared one colour ramp.
#[test]
fn tlas_and_blas_boxes_have_their_own_ramps() {
    let mut h = demo();
    h.get_by_role_and_label(Role::RadioButton, "both").click();
    h.run();
    let boxes = h.state().boxes().expect("open").clone();
    let colours = |segment: &accel_viewer::boxes::Segment,
                   pick: fn(&accel_viewer::boxes::BoxInstance) -> u32| {
        let r = segment.range(0, u32::MAX);
        let mut c: Vec<u32> = boxes.boxes[r.start as usize..r.end as usize].iter().map(pick).collect();
        c.sort_unstable();
        c.dedup();
        c.retain(|&c| c != accel_viewer::colour::pack(accel_viewer::colour::NEUTRAL));
        c
    };
    let by: [fn(&accel_viewer::boxes::BoxInstance) -> u32; 3] =
        [|b| b.colour_depth, |b| b.colour_leaf, |b| b.colour_sah];
    for (k, pick) in by.into_iter().enumerate() {
        let tlas = colours(&boxes.tlas, pick);
        let blas = colours(&boxes.blas, pick);
        assert!(!tlas.is_empty() && !blas.is_empty());
        let shared: Vec<_> = tlas.iter().filter(|c| blas.binary_search(c).is_ok()).collect();
        assert!(shared.is_empty(), "colouring {k}: TLAS and BLAS share {} colours", shared.len());
    }
    h.get_by_label("TLAS depth");
    h.get_by_label("BLAS depth");
}

/// Issue 20: the ramp was not stretched to the chosen depths (3..5 all one colour).
#[test]
fn the_depth_ramp_spans_the_chosen_depths() {
    let mut h = demo();
    h.get_by_role_and_label(Role::Slider, "depth from").set_value_accesskit(3.0);
    h.get_by_role_and_label(Role::Slider, "depth to").set_value_accesskit(5.0);
    h.run();
    let pixels = view_pixels(&mut h);
    let near = |p: &[u8; 4], c: [u8; 3]| (0..3).all(|k| p[k].abs_diff(c[k]) < 12);
    let low = pixels.iter().filter(|p| near(p, accel_picture::heat(0.0))).count();
    let high = pixels.iter().filter(|p| near(p, accel_picture::heat(1.0))).count();
    assert!(
        low > 200 && high > 200,
        "depth 3 in the ramp's first colour ({low} px), 5 in its last ({high} px)"
    );
}

/// Issue 20: the heatmap's scale was each trace's own, so two builders could not be
/// compared on it.
#[test]
fn a_fixed_heatmap_scale_stays_across_rebuilds() {
    let mut h = demo();
    h.get_by_role_and_label(Role::RadioButton, "heatmap").click_accesskit();
    settle(&mut h);
    let own = h.state().heatmap().expect("traced").scale_top;
    assert_eq!(h.state().heatmap_scale(), Some(own), "by default the scale is the view's own");
    h.get_by_label_contains("99.5% of this view");

    h.get_by_role_and_label(Role::CheckBox, "fixed scale").click_accesskit();
    h.run();
    assert_eq!(h.state().heatmap_scale(), Some(own), "ticking it keeps the scale on screen");
    h.get_by_role_and_label(Role::Slider, "max nodes").set_value_accesskit(40.0);
    h.run();
    assert_eq!(h.state().heatmap_scale(), Some(40));
    h.get_by_label_contains("40+ (fixed scale");

    h.get_by_role_and_label(Role::RadioButton, "median").click();
    settle(&mut h);
    assert!(h.state().document().expect("open").builder.split == SplitChoice::Median, "rebuilt");
    let median = h.state().heatmap().expect("traced for the new tree").scale_top;
    assert_eq!(h.state().heatmap_scale(), Some(40), "the fixed scale stays across the rebuild");
    h.get_by_label_contains("40+ (fixed scale");

    h.get_by_role_and_label(Role::CheckBox, "fixed scale").click_accesskit();
    h.run();
    assert_eq!(h.state().heatmap_scale(), Some(median), "unticked: the view's own scale again");
}

/// Issue 20: nothing in the panel said what it was.
#[test]
fn every_control_and_figure_in_the_panel_has_a_tooltip() {
    let mut h = demo();
    h.get_by_role_and_label(Role::RadioButton, "heatmap").click_accesskit();
    settle(&mut h);
    let centre = h.state().view_rect().center();
    click_at(&mut h, centre);
    assert!(h.state().pick().is_some());
    let interactive = [
        Role::Button,
        Role::CheckBox,
        Role::RadioButton,
        Role::Slider,
        Role::SpinButton,
        Role::TextInput,
        Role::ComboBox,
        Role::Switch,
    ];
    let undescribed = |h: &Harness<'_, ViewerApp>| {
        let described =
            |n: &egui_kittest::kittest::AccessKitNode<'_>| n.description().is_some_and(|d| !d.is_empty());
        // A slider's number field is the other half of the slider (egui labels both with the
        // slider's text, and its tooltip shows over either): the slider's tooltip covers it.
        let described_sliders: Vec<Option<String>> = h
            .query_all_by(move |n| n.role() == Role::Slider && described(n))
            .map(|n| n.accesskit_node().label())
            .collect();
        h.query_all_by(move |n| interactive.contains(&n.role()) && !described(n))
            .map(|n| (n.accesskit_node().role(), n.accesskit_node().label()))
            .filter(|(role, label)| !(*role == Role::SpinButton && described_sliders.contains(label)))
            .map(|(role, label)| format!("{role:?} {label:?}"))
            .collect::<Vec<_>>()
    };
    let controls = h.query_all_by(move |n| interactive.contains(&n.role())).count();
    assert!(controls > 20, "the panel's controls: {controls}");
    assert_eq!(undescribed(&h), Vec::<String>::new(), "controls without a tooltip");
    // The median builder disables the bins slider: still described.
    h.get_by_role_and_label(Role::RadioButton, "median").click();
    h.run();
    assert_eq!(undescribed(&h), Vec::<String>::new(), "controls without a tooltip (median)");

    // The figures: each row of the structure table, and the legends.
    for figure in ["trees", "nodes", "leaves", "primitives", "depth", "SAH cost", "bytes", "BLAS depth"] {
        let nodes: Vec<_> = h.query_all_by_label(figure).collect();
        assert!(!nodes.is_empty(), "{figure:?} shown");
        for node in nodes {
            let described = node.accesskit_node().description().is_some_and(|d| !d.is_empty());
            assert!(described, "{figure:?}: no tooltip");
        }
    }
    let drawn = h.get_by_label_contains("boxes drawn");
    assert!(drawn.accesskit_node().description().is_some_and(|d| !d.is_empty()), "boxes drawn: no tooltip");
    // And a tooltip shows when hovered.
    h.get_by_label("leaves only").hover();
    h.run();
    h.get_by_label_contains("only the leaves");

    // The BVH outline's controls and rows, with nothing selected, then a node selected and
    // its row expanded.
    h.get_by_role_and_label(Role::Button, "BVH outline").click();
    h.run();
    assert_eq!(undescribed(&h), Vec::<String>::new(), "outline controls without a tooltip");
    h.get_by_label_contains("BLAS 0 (").click();
    h.run();
    h.get_all_by_label("expand").nth(1).expect("BLAS 0's toggle").click();
    h.run();
    assert!(h.state().selection().is_some());
    assert_eq!(undescribed(&h), Vec::<String>::new(), "outline controls without a tooltip (selected)");
    for figure in ["selected: blas:0", "box min", "SAH term", "below it"] {
        let node = h.get_by_label_contains(figure);
        assert!(node.accesskit_node().description().is_some_and(|d| !d.is_empty()), "{figure:?}: no tooltip");
    }
    // A row's tooltip holds the node's figures.
    h.get_by_label_contains("left · d1").hover();
    h.run();
    h.get_by_label_contains("of the tree's SAH cost");
}

/// Issue 20: the panel counted fewer BLAS primitives than the scene had triangles, and did
/// not say why.
#[test]
fn triangles_left_out_of_the_blas_are_counted_and_explained() {
    // A good triangle, one with three points on a line, one with a NaN corner.
    let dir = write_temp(
        "excluded",
        &[("bad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 2 0 0\nv nan 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 5\n")],
    );
    let mut h = demo();
    assert_eq!(h.state().document().expect("open").blas.excluded, 0);
    assert!(h.query_by_label_contains("left out").is_none(), "nothing to explain for the demo");
    open_in_panel(&mut h, &dir.join("bad.obj"));
    let doc = h.state().document().expect("bad.obj opens: one usable triangle");
    assert_eq!(doc.name(), "bad.obj");
    assert_eq!(doc.data.mesh_triangle_count(), 3);
    assert_eq!((doc.blas.primitives, doc.blas.excluded), (1, 2));
    h.get_by_label_contains("2 triangles left out");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The pick readout counts in words that agree with their numbers: a scene of one
/// triangle gives "1 leaf" and "1 instance", not "1 leaves" and "1 instances".
#[test]
fn the_pick_readout_says_one_leaf_not_one_leaves() {
    let dir = write_temp("one_triangle", &[("one.obj", "v -50 -50 0\nv 50 -50 0\nv 0 50 0\nf 1 2 3\n")]);
    let mut h = demo();
    open_in_panel(&mut h, &dir.join("one.obj"));
    assert_eq!(h.state().document().expect("one.obj opens").name(), "one.obj");
    let centre = h.state().view_rect().center();
    click_at(&mut h, centre);
    assert!(h.state().pick().is_some_and(|p| p.hit.is_some()), "the view centres the triangle");
    assert_eq!(h.get_all_by_label_contains("1 leaf,").count(), 2, "one leaf in each tree");
    h.get_by_label_contains("BLAS (1 instance)");
    h.get_by_label_contains("1 triangle test");
    assert!(
        h.query_by_label_contains("1 leaves").is_none() && h.query_by_label_contains("1 instances").is_none()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 20: the side panel took 80% of a 420×300 window and could not be narrowed or
/// hidden, and the controls jumped as the error line came and went.
#[test]
fn the_panel_can_be_narrowed_and_hidden_and_its_controls_stay_put() {
    let size = [420.0, 300.0];
    let mut h = harness_sized(Startup::default(), size);
    let view = h.state().view_rect();
    assert!(view.width() >= 0.4 * size[0], "the view gets room by default: {view:?}");

    // Drag the panel's edge to the left.
    let edge = egui::pos2(view.min.x - 1.0, 150.0);
    h.hover_at(edge);
    h.run();
    h.drag_at(edge);
    h.run();
    h.hover_at(edge - egui::vec2(60.0, 0.0));
    h.run();
    h.drop_at(edge - egui::vec2(60.0, 0.0));
    h.run();
    let narrowed = h.state().view_rect();
    assert!(narrowed.min.x < view.min.x - 40.0, "narrowed from {view:?} to {narrowed:?}");

    // Hide it, and bring it back.
    h.get_by_role_and_label(Role::Button, "«").click();
    h.run();
    let hidden = h.state().view_rect();
    assert!(hidden.width() > 0.9 * size[0], "the view takes the window: {hidden:?}");
    assert!(h.query_by_label("median").is_none(), "the controls are hidden");
    h.get_by_role_and_label(Role::Button, "»").click();
    h.run();
    h.get_by_role_and_label(Role::RadioButton, "median");
    let _ = h.state().view_rect();

    // The controls stay put as the scene summary, an error and a warning come and go.
    let dir = write_temp(
        "steady",
        &[("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"), ("empty.obj", "")],
    );
    let mut h = demo();
    let at = |h: &Harness<'_, ViewerApp>| h.get_by_role_and_label(Role::RadioButton, "median").rect();
    let before = at(&h);
    let long = dir.join("a/very/long/path/to/a/scene/that/does/not/exist/anywhere/at/all/missing.obj");
    open_in_panel(&mut h, &long);
    assert!(h.state().error().is_some());
    assert_eq!(at(&h), before, "an error line");
    open_in_panel(&mut h, &dir.join("empty.obj"));
    assert!(h.state().warning().is_some());
    assert_eq!(at(&h), before, "a warning line");
    open_in_panel(&mut h, &dir.join("quad.obj"));
    assert!(h.state().error().is_none() && h.state().warning().is_none());
    assert_eq!(at(&h), before, "another scene's summary");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The window title the last frame asked for, if it asked.
fn title_asked(h: &Harness<'_, ViewerApp>) -> Option<String> {
    h.output().viewport_output.get(&egui::ViewportId::ROOT).and_then(|v| {
        v.commands.iter().rev().find_map(|c| match c {
            egui::ViewportCommand::Title(t) => Some(t.clone()),
            _ => None,
        })
    })
}

/// Issue 20: the window's title did not name the scene.
#[test]
fn the_window_title_names_the_scene() {
    let mut h = Harness::builder().with_size(SIZE).wgpu().build_eframe(|cc| {
        let state = cc.wgpu_render_state.as_ref().expect("kittest's wgpu renderer gives a render state");
        ViewerApp::new(state, Startup::default())
    });
    // The harness ran its first frames as it was built: the command has gone by.
    assert_eq!(h.state().title(), Some("demo.glb — accel viewer"));
    h.step();
    assert_eq!(title_asked(&h), None, "asked once, not every frame");

    let dir = write_temp("title", &[("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")]);
    h.state_mut().open(Some(&dir.join("quad.obj")));
    h.step();
    assert_eq!(title_asked(&h).as_deref(), Some("quad.obj — accel viewer"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 20: times the frames between a click on the view and the frame that shows its
/// pick, with every box drawn (the demo's default). A measure, not a check (times vary by
/// machine): `cargo test -p accel-viewer --test ui -- --ignored --nocapture pick_latency`.
#[test]
#[ignore]
fn pick_latency() {
    use std::time::Instant;
    let mut h = demo();
    println!("boxes drawn: {}", h.state().drawn_boxes());
    let centre = h.state().view_rect().center();
    let timed = |h: &mut Harness<'_, ViewerApp>, what: &str| {
        let t = Instant::now();
        h.step();
        h.render().expect("kittest renders with wgpu");
        println!("{what}: {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
    };
    for i in 0..3 {
        h.hover_at(centre + egui::vec2(i as f32, 0.0));
        timed(&mut h, "hover frame");
    }
    h.drag_at(centre + egui::vec2(2.0, 0.0));
    timed(&mut h, "press frame");
    h.drop_at(centre + egui::vec2(2.0, 0.0));
    timed(&mut h, "release (pick) frame");
    assert!(h.state().pick().is_some());
    timed(&mut h, "next frame");
    timed(&mut h, "next frame");
}

/// Issue 20: a pick showed 1.5–2.2 s after the click with the demo's 285k boxes drawn:
/// every frame drew them all again, also the hover and press frames before the click
/// (about 0.65 s each on lavapipe), so the click's frame waited behind them. Frames that
/// leave the view as it was now draw nothing; the click's frame draws the pick, and never
/// uploads the boxes again.
#[test]
fn only_a_frame_that_changes_the_view_draws_it_again() {
    let mut h = demo();
    h.render().expect("kittest renders with wgpu");
    let stats = |h: &Harness<'_, ViewerApp>| {
        let s = h.state().render_stats();
        (s.view_renders(), s.box_uploads())
    };
    let frame = |h: &mut Harness<'_, ViewerApp>| {
        h.step();
        h.render().expect("kittest renders with wgpu");
    };
    let (renders, uploads) = stats(&h);
    assert!(renders > 0 && uploads == 1, "{renders} renders, {uploads} uploads");
    let every = h.state().boxes().expect("the demo opened").blas.range(0, u32::MAX).len();
    assert_eq!(h.state().drawn_boxes() as usize, every, "every box is drawn");
    assert!(every > 50_000, "enough boxes that drawing them costs: {every}");
    let centre = h.state().view_rect().center();
    for i in 0..3 {
        h.hover_at(centre + egui::vec2(i as f32, 0.0));
        frame(&mut h);
    }
    h.drag_at(centre);
    frame(&mut h);
    assert_eq!(stats(&h), (renders, uploads), "hovering and pressing leave the view as it was");
    h.drop_at(centre);
    frame(&mut h);
    assert!(h.state().pick().is_some(), "the release is a click: it picks");
    assert_eq!(stats(&h), (renders + 1, uploads), "the click's own frame draws the pick, once");
    frame(&mut h);
    assert_eq!(stats(&h), (renders + 1, uploads), "the panel's follow-up frame draws no boxes");
}

/// Issue 20 (viewer II): nothing in the window said which keys and buttons do what, or
/// what the colours mean. F1 and '?' open the help; Escape, F1, '?' and its close button
/// close it; the panel's '?' button opens it too.
#[test]
fn f1_and_question_mark_open_the_help_and_escape_closes_it() {
    let mut h = demo();
    assert!(!h.state().help_open());
    assert!(h.query_by_label("Keys and mouse").is_none(), "closed at start");

    h.key_press(egui::Key::F1);
    h.run();
    assert!(h.state().help_open(), "F1 opens it");
    h.get_by_label("Keys and mouse");
    for binding in ["drag", "right drag", "scroll", "click", "F", "Home or R", "F1 or ?", "Ctrl+Q"] {
        h.get_by_label(binding);
    }
    h.get_by_label("Colours");
    h.key_press(egui::Key::Escape);
    h.run();
    assert!(!h.state().help_open(), "Escape closes it");
    assert!(h.query_by_label("Keys and mouse").is_none());

    h.key_press(egui::Key::Questionmark);
    h.run();
    assert!(h.state().help_open(), "'?' opens it");
    h.key_press(egui::Key::Questionmark);
    h.run();
    assert!(!h.state().help_open(), "'?' again closes it");
    h.key_press(egui::Key::F1);
    h.run();
    h.key_press(egui::Key::F1);
    h.run();
    assert!(!h.state().help_open(), "F1 again closes it");

    h.get_by_role_and_label(Role::Button, "?").click();
    h.run();
    assert!(h.state().help_open(), "the panel's button opens it");
    h.get_by_role_and_label(Role::Button, "Close window").click();
    h.run();
    assert!(!h.state().help_open(), "its close button closes it");

    // A '?' typed into the file field is a character of the name, not the help.
    h.get_by_role(Role::TextInput).focus();
    h.run();
    h.key_press(egui::Key::Questionmark);
    h.run();
    assert!(!h.state().help_open(), "the file field keeps its keys");
}

fn png_image(path: &std::path::Path) -> ([u32; 2], Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().expect("a PNG");
    let mut rgba = vec![0; reader.output_buffer_size().expect("a size")];
    let info = reader.next_frame(&mut rgba).expect("decodable");
    assert_eq!((info.color_type, info.bit_depth), (png::ColorType::Rgba, png::BitDepth::Eight));
    rgba.truncate(info.buffer_size());
    ([info.width, info.height], rgba)
}

/// Issue 20 (viewer II): a picture of the window could only be had from the command line.
/// The panel's screenshot button writes the window's picture — the one `--screenshot`
/// renders — to a new file each time, and says where.
#[test]
fn the_screenshot_button_writes_the_window_to_a_new_png() {
    let dir = write_temp("shots", &[]);
    let mut h = harness(Startup { screenshot_dir: Some(dir.clone()), ..Startup::default() });
    h.get_by_role_and_label(Role::Button, "Screenshot").click_accesskit();
    h.run();
    let first = dir.join("accel-demo-1.png");
    let ppp = h.ctx.pixels_per_point();
    let window = [(SIZE[0] * ppp).round() as u32, (SIZE[1] * ppp).round() as u32];
    let (size, pixels) = png_image(&first);
    assert_eq!(size, window, "the PNG is the window's size");
    assert_eq!(h.state().screenshot(), Some(first.as_path()));
    h.get_by_label_contains("accel-demo-1.png");

    // The same picture as `--screenshot` of the same view. Only the view is compared: the
    // panel's text differs (`--screenshot` shows the build time).
    let headless = accel_viewer::headless::run(&accel_viewer::headless::HeadlessFrame {
        startup: Startup::default(),
        width: window[0],
        height: window[1],
        pick: None,
        turn: [0.0, 0.0],
        timed_frames: 0,
        frame_selection: false,
    })
    .expect("headless");
    assert_eq!(headless.size, window);
    let view = h.state().view_rect();
    let (x0, x1) = ((view.min.x * ppp).ceil() as usize, (view.max.x * ppp).floor() as usize);
    let (y0, y1) = ((view.min.y * ppp).ceil() as usize, (view.max.y * ppp).floor() as usize);
    let mut differ = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let k = 4 * (y * window[0] as usize + x);
            let (a, b) = (&pixels[k..k + 4], &headless.rgba[k..k + 4]);
            differ += usize::from(a.iter().zip(b).any(|(p, q)| p.abs_diff(*q) > 24));
        }
    }
    let area = (x1 - x0) * (y1 - y0);
    assert!(
        area > 100_000 && differ < area / 100,
        "{differ} of {area} view pixels differ from --screenshot's"
    );

    // A second one does not overwrite the first, and no temporary file is left behind.
    h.get_by_role_and_label(Role::Button, "Screenshot").click_accesskit();
    h.run();
    let second = dir.join("accel-demo-2.png");
    assert_eq!(png_image(&second).0, window);
    assert_eq!(png_image(&first).1, pixels, "the first is kept");
    let mut names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
    names.sort();
    assert_eq!(names, ["accel-demo-1.png", "accel-demo-2.png"]);
    h.get_by_label_contains("accel-demo-2.png");

    // A folder that cannot be written to: the error line, no file, no crash.
    let missing = dir.join("no such folder");
    let mut h = harness(Startup { screenshot_dir: Some(missing.clone()), ..Startup::default() });
    h.get_by_role_and_label(Role::Button, "Screenshot").click_accesskit();
    h.run();
    let error = h.state().error().expect("the failure is shown").to_owned();
    assert!(error.contains("screenshot") && error.contains("no such folder"), "{error}");
    assert!(h.state().screenshot().is_none());
    h.get_by_label_contains("no such folder");
    assert!(h.state().document().is_some_and(|d| d.name() == "demo.glb"), "the scene stays");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 20 (viewer II): every scene had to be typed or dropped again. The last ten opened
/// files are kept (in a folder the test chooses, never the user's), persist into the next
/// viewer, open from the Recent menu, and a missing one is marked and dropped when it fails.
#[test]
fn recent_files_are_recorded_persisted_and_dropped_when_missing() {
    let quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
    let dir = write_temp("recent", &[("a.obj", quad), ("b.obj", quad), ("c.obj", quad)]);
    let state = dir.join("state");
    let startup = || Startup { state_dir: Some(state.clone()), ..Startup::default() };
    assert!(Startup::default().state_dir.is_none(), "by default nothing is kept on disk");
    let [a, b, c] = ["a.obj", "b.obj", "c.obj"].map(|f| dir.join(f));

    let mut h = harness(startup());
    assert!(h.state().recent().is_empty(), "the demo is not a file of the user's");
    for file in [&a, &b, &a] {
        open_in_panel(&mut h, file);
        assert!(h.state().error().is_none());
    }
    assert_eq!(h.state().recent(), [a.clone(), b.clone()], "the newest first, once each");
    drop(h);

    // Another viewer with the same storage.
    let mut h = harness(startup());
    assert_eq!(h.state().recent(), [a.clone(), b.clone()], "kept across runs");
    h.get_by_role_and_label(Role::Button, "Recent").click();
    h.run();
    h.get_by_label("b.obj").click();
    h.run();
    assert_eq!(h.state().document().expect("open").name(), "b.obj");
    assert_eq!(h.state().recent(), [b.clone(), a.clone()]);

    // A file that has gone is marked in the menu, and opening it drops it with the error.
    std::fs::remove_file(&a).unwrap();
    h.get_by_role_and_label(Role::Button, "Recent").click();
    h.run();
    h.get_by_label("a.obj (missing)").click();
    h.run();
    assert!(h.state().error().is_some_and(|e| e.contains("a.obj")), "{:?}", h.state().error());
    assert_eq!(h.state().document().expect("still open").name(), "b.obj");
    assert_eq!(h.state().recent(), std::slice::from_ref(&b), "dropped");
    h.state_mut().open(Some(&c));
    assert_eq!(h.state().recent(), [c.clone(), b.clone()]);
    drop(h);
    let h = harness(Startup { scene: Some(b.clone()), ..startup() });
    assert_eq!(h.state().recent(), [b.clone(), c.clone()], "the start-up scene is recorded too");
    drop(h);

    // Ten at most.
    let mut h = harness(startup());
    let many: Vec<_> = (0..12).map(|k| dir.join(format!("many{k}.obj"))).collect();
    for file in &many {
        std::fs::write(file, quad).unwrap();
        h.state_mut().open(Some(file));
    }
    let newest: Vec<_> = many.iter().rev().take(10).cloned().collect();
    assert_eq!(h.state().recent(), newest);
    drop(h);
    assert_eq!(harness(startup()).state().recent(), newest);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Opens the BVH outline with the panel's toggle.
fn open_outline(h: &mut Harness<'_, ViewerApp>) {
    h.get_by_role_and_label(Role::Button, "BVH outline").click();
    h.run();
    assert!(h.state().outline_open(), "the toggle opens the outline");
}

/// Types `path` into the outline's path field and presses Go.
fn select_in_outline(h: &mut Harness<'_, ViewerApp>, path: &str) {
    // The side panel's file field comes first, the outline's path field second.
    h.get_all_by_role(Role::TextInput).nth(1).expect("the path field").focus();
    h.run();
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    h.key_press(egui::Key::Backspace);
    h.get_all_by_role(Role::TextInput).nth(1).expect("the path field").type_text(path);
    h.run();
    h.get_by_role_and_label(Role::Button, "Go").click();
    h.run();
}

/// Pixels of the view near `rgb`.
fn pixels_near(h: &mut Harness<'_, ViewerApp>, rgb: [u8; 3]) -> usize {
    view_pixels(h).iter().filter(|p| (0..3).all(|k| p[k].abs_diff(rgb[k]) < 10)).count()
}

/// Issue 20, the BVH outline: a row selects its node, whose box, children and triangles
/// the view draws over the dimmed tree; expanding a row lists its two children.
#[test]
fn selecting_a_node_in_the_outline_highlights_its_box_children_and_triangles() {
    use accel_viewer::selection::{CHILDREN, NodeRef, PRIMITIVES, SELECTED, Tree};
    let mut h = demo();
    let before = pixels_near(&mut h, SELECTED);
    open_outline(&mut h);
    let meshes = h.state().document().expect("open").scene.meshes().len();
    assert_eq!(h.state_mut().outline_rows(), 1 + meshes, "a root row per tree, nothing expanded");
    h.get_by_label_contains("BLAS 0 (").click();
    h.run();
    let sel = *h.state().selection().expect("the row's node is selected");
    assert_eq!(sel.node, NodeRef::root(Tree::Blas(0)));
    assert_eq!(h.state_mut().selection_path().map(|p| p.to_string()).as_deref(), Some("blas:0"));
    h.get_by_label_contains("selected: blas:0");

    let shown = h.state().selection_highlight().expect("drawn").clone();
    let doc = h.state().document().expect("open");
    let instances = doc.scene.instances().iter().filter(|i| i.mesh.0 == 0).count();
    assert_eq!((shown.placements, shown.placements_total), (instances.min(64), instances));
    let count = |rgb: [u8; 3]| {
        shown.boxes.iter().filter(|b| b.colour_depth == accel_viewer::colour::pack(rgb)).count()
    };
    assert_eq!(count(SELECTED), shown.placements, "its box in each instance");
    assert_eq!(count(CHILDREN), 2 * shown.placements, "its two children's boxes");
    assert_eq!(count(PRIMITIVES), 3 * shown.primitives_drawn, "three edges per triangle");
    assert!(shown.primitives_drawn > 0);
    let after = pixels_near(&mut h, SELECTED);
    assert!(before < 20 && after > 200, "the selected box in the view: {before} px before, {after} px after");

    // Expanding the row lists its children; selecting one draws it instead.
    let rows = h.state_mut().outline_rows();
    h.get_all_by_label("expand").nth(1).expect("BLAS 0's toggle (the TLAS's is first)").click();
    h.run();
    assert!(h.state().outline_expanded(NodeRef::root(Tree::Blas(0))));
    assert_eq!(h.state_mut().outline_rows(), rows + 2);
    h.get_all_by_label_contains("right · d1").next().expect("the right child's row").click();
    h.run();
    assert_eq!(h.state_mut().selection_path().map(|p| p.to_string()).as_deref(), Some("blas:0:1"));
    let child = h.state().selection_highlight().expect("drawn");
    assert!(child.primitives_total < shown.primitives_total, "fewer triangles under a child");

    h.get_by_role_and_label(Role::Button, "Clear selection").click();
    h.run();
    assert!(h.state().selection().is_none() && h.state().selection_highlight().is_none());
    assert!(pixels_near(&mut h, SELECTED) < 20, "no selected box once cleared");
}

/// Issue 20, the BVH outline: a click in the view selects the leaf it hit, in the instance
/// it hit, and the outline opens down to that leaf's row and scrolls it into sight.
#[test]
fn a_click_in_the_view_selects_the_node_under_it_and_reveals_it() {
    use accel_viewer::selection::Tree;
    let mut h = demo();
    open_outline(&mut h);
    let centre = h.state().view_rect().center();
    click_at(&mut h, centre);
    let hit = h.state().pick().and_then(|p| p.hit.clone()).expect("the centre of the demo is terrain");
    let sel = *h.state().selection().expect("the click selects a node");
    assert_eq!(sel.node.tree, Tree::Blas(hit.mesh.0));
    assert_eq!(sel.instance, Some(hit.hit.instance));
    let doc = h.state().document().expect("open");
    let bvh = doc.scene.meshes()[hit.mesh.index()].bvh();
    let leaf = &bvh.nodes()[sel.node.node as usize];
    assert!(leaf.is_leaf(), "the hit leaf");
    assert!(
        leaf.leaf_range().any(|slot| bvh.indices()[slot] == hit.hit.hit.triangle),
        "it holds the hit triangle"
    );

    let path = h.state_mut().selection_path().expect("a path");
    assert_eq!(path.resolve(&h.state().document().expect("open").scene), Ok(sel.node));
    assert!(path.steps.len() > 3, "a deep leaf: {path}");
    h.run();
    h.get_by_label_contains(&format!("selected: {path} in instance {}", hit.hit.instance));
    // Its row is listed, selected, and in sight in the outline.
    let depth = path.steps.len();
    let window = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(SIZE[0], SIZE[1]));
    let rows: Vec<egui::Rect> = h
        .get_all_by_label_contains(&format!(" · d{depth} leaf"))
        .map(|n| n.rect())
        .filter(|r| window.contains_rect(*r))
        .collect();
    assert!(!rows.is_empty(), "the leaf's row is in sight");
    assert!(
        rows.iter().all(|r| r.min.x > h.state().view_rect().max.x - 1.0),
        "in the outline, right of the view"
    );

    // A click past the scene enters no box: nothing selected.
    let corner = h.state().view_rect().right_top() + egui::vec2(-4.0, 4.0);
    click_at(&mut h, corner);
    assert!(h.state().pick().is_some_and(|p| p.hit.is_none()));
    assert!(h.state().selection().is_none());
}

/// Issue 20, the BVH outline: "Frame selection" (and F) moves the camera to fit the
/// selected node's box, keeping its angles.
#[test]
fn frame_selection_fits_the_camera_to_the_selected_box() {
    let mut h = demo();
    open_outline(&mut h);
    select_in_outline(&mut h, "blas:0/1/0/1/1/0");
    assert!(h.state().select_error().is_none(), "{:?}", h.state().select_error());
    assert_eq!(h.state_mut().selection_path().map(|p| p.to_string()).as_deref(), Some("blas:0:0/1/0/1/1/0"));
    let bounds = h.state().selection_highlight().expect("drawn").world_bounds;
    let before = h.state().camera;
    let inside = |h: &Harness<'_, ViewerApp>| {
        let view = h.state().view_rect();
        let camera = h.state().camera;
        let vp = camera.view_projection(view.width() / view.height());
        (0..8).all(|c| {
            let p = glam::Vec3::new(
                if c & 1 == 0 { bounds.min.x } else { bounds.max.x },
                if c & 2 == 0 { bounds.min.y } else { bounds.max.y },
                if c & 4 == 0 { bounds.min.z } else { bounds.max.z },
            );
            let clip = vp * p.extend(1.0);
            let ndc = clip.truncate() / clip.w;
            ndc.x.abs() <= 1.0 && ndc.y.abs() <= 1.0 && (0.0..=1.0).contains(&ndc.z)
        })
    };
    h.get_by_role_and_label(Role::Button, "Frame selection").click();
    h.run();
    let framed = h.state().camera;
    assert_ne!(framed, before, "the camera moved");
    assert_eq!((framed.yaw, framed.pitch), (before.yaw, before.pitch), "the same angles");
    assert_eq!(framed.target, bounds.centroid());
    assert!(framed.distance < before.distance, "closer to a node than to the scene");
    assert!(inside(&h), "every corner of the box in the view");

    // F does the same; Home goes back to the scene.
    h.key_press(egui::Key::Home);
    h.run();
    assert_eq!(h.state().camera, before);
    h.key_press(egui::Key::F);
    h.run();
    let again = h.state().camera;
    assert_eq!((again.target, again.yaw, again.pitch), (framed.target, framed.yaw, framed.pitch));
    // (Within the rounding of the view's size to pixels, which sets the aspect framed for.)
    assert!((again.distance / framed.distance - 1.0).abs() < 0.01, "F frames the selection: {again:?}");
    assert!(inside(&h));

    // A path that names no node: one line saying why, the selection as it was.
    select_in_outline(&mut h, "blas:0/2");
    assert!(h.state().select_error().is_some_and(|e| e.contains("not a node path")));
    h.get_by_label_contains("\"blas:0/2\" is not a node path");
    assert_eq!(h.state_mut().selection_path().map(|p| p.to_string()).as_deref(), Some("blas:0:0/1/0/1/1/0"));
}

/// Issue 20: a BVH outline that stays responsive on the largest shared scene, expanded
/// deep: times its frames (UI, view, render) with the deepest leaf of the largest BLAS
/// selected, every node above it expanded, and the first few thousand nodes of the tree
/// expanded too. A measure, not a check: `cargo test -p accel-viewer --test ui
/// -- --ignored --nocapture outline_frame_time`.
#[test]
#[ignore]
fn outline_frame_time() {
    use accel_viewer::selection::{NodePath, NodeRef, Tree};
    use std::time::Instant;
    let Some(root) = accel_testdata::scenes() else {
        println!("no shared scenes here");
        return;
    };
    // The largest by its triangles in the default scene, as the folder's index counts them.
    let index = std::fs::read_to_string(root.join("scenes.tsv")).expect("the scenes' index");
    let largest = index
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let fields: Vec<&str> = l.split('\t').collect();
            Some((fields.get(2)?.trim().parse::<u64>().ok()?, fields[0].to_owned()))
        })
        .max()
        .expect("scenes listed");
    let scene = root.join(&largest.1);
    let mut h = harness_sized(Startup { scene: Some(scene.clone()), ..Startup::default() }, [1280.0, 800.0]);
    let doc = h.state().document().expect("the horse opens");
    let (mesh, bvh) = doc
        .scene
        .meshes()
        .iter()
        .enumerate()
        .max_by_key(|(_, m)| m.bvh().nodes().len())
        .map(|(i, m)| (i as u32, m.bvh().clone()))
        .expect("a mesh");
    println!(
        "{}: {} triangles, BLAS {mesh}: {} nodes, depth {}",
        scene.display(),
        doc.data.instanced_triangle_count(),
        bvh.nodes().len(),
        bvh.depth()
    );
    // The deepest leaf, by its path.
    let mut deepest = (0u32, Vec::new());
    let mut stack = vec![(0u32, Vec::<u8>::new())];
    while let Some((node, path)) = stack.pop() {
        match bvh.nodes()[node as usize].kind() {
            accel_core::NodeKind::Inner { left, right } => {
                for (child, step) in [(left, 0), (right, 1)] {
                    let mut p = path.clone();
                    p.push(step);
                    stack.push((child, p));
                }
            }
            accel_core::NodeKind::Leaf(_) => {
                if path.len() > deepest.1.len() {
                    deepest = (node, path);
                }
            }
        }
    }
    let path = NodePath { tree: Tree::Blas(mesh), steps: deepest.1 };
    h.state_mut().select(&path).expect("the deepest leaf");
    // And the first few thousand nodes, breadth first: thousands of rows listed.
    let t = Instant::now();
    h.state_mut().expand_outline_breadth_first(Tree::Blas(mesh), 4_000);
    let rows = h.state_mut().outline_rows();
    println!("expanded 4000 nodes in {:.1} ms: {rows} rows listed", t.elapsed().as_secs_f64() * 1e3);
    assert!(h.state().outline_expanded(NodeRef::root(Tree::Blas(mesh))));
    h.run();
    let outline = egui::pos2(1280.0 - 150.0, 400.0);
    let timed = |h: &mut Harness<'_, ViewerApp>, scroll: bool| {
        let (mut ui, mut frame) = (Vec::new(), Vec::new());
        let renders = h.state().render_stats().view_renders();
        for i in 0..30 {
            // The mouse moves over the rows (hover, tooltips) and the wheel scrolls them.
            h.hover_at(outline + egui::vec2(0.0, (i % 10) as f32 * 7.0));
            if scroll && i % 3 == 0 {
                wheel(h, outline, -120.0);
            }
            let t = Instant::now();
            h.step();
            ui.push(t.elapsed().as_secs_f64() * 1e3);
            h.render().expect("kittest renders with wgpu");
            frame.push(t.elapsed().as_secs_f64() * 1e3);
        }
        ui.sort_by(f64::total_cmp);
        frame.sort_by(f64::total_cmp);
        println!(
            "(the view was drawn {} times in those frames)",
            h.state().render_stats().view_renders() - renders
        );
        (ui[15], frame[15], frame[29])
    };
    let (ui, frame, max) = timed(&mut h, true);
    println!(
        "outline open, {path} selected ({} steps deep), {rows} rows: median UI frame {ui:.1} ms, \
         median frame with render {frame:.1} ms (max {max:.1} ms) over 30 frames",
        path.steps.len()
    );
    // The same frames with the outline closed: the mouse then moves over the view, with no
    // wheel (which would zoom and draw the view again). What the outline adds.
    h.state_mut().set_outline_open(false);
    h.run();
    let (ui, frame, max) = timed(&mut h, false);
    println!(
        "outline closed: median UI frame {ui:.1} ms, median frame with render {frame:.1} ms (max {max:.1} ms)"
    );
}

/// Issue 20, the BVH outline: hovering and scrolling its rows leaves the view as it was, so
/// an outline kept open costs its rows, not a redraw of every box per frame.
#[test]
fn frames_that_only_change_the_outline_leave_the_view_as_it_was() {
    let mut h = demo();
    h.state_mut().select(&"blas:0/1/0".parse().expect("a path")).expect("a node of the demo");
    h.run();
    h.render().expect("kittest renders with wgpu");
    let renders = h.state().render_stats().view_renders();
    let rows = egui::pos2(SIZE[0] - 120.0, 300.0);
    for i in 0..4 {
        h.hover_at(rows + egui::vec2(0.0, 9.0 * i as f32));
        wheel(&mut h, rows, -60.0);
        h.step();
        h.render().expect("kittest renders with wgpu");
    }
    assert_eq!(h.state().render_stats().view_renders(), renders, "the view was drawn again");
}
