//! `accel-viewer`: a scene drawn with wgpu inside an egui window, its BVH bounds overlaid
//! as lines — TLAS boxes, every instance's BLAS boxes in world space, or both — coloured by
//! depth, leaf size or SAH contribution, with a depth range, "leaves only", the structure
//! figures and the builder, picked rays with the nodes they visited, and a traversal-cost
//! heatmap traced with accel-core on every core.
//!
//! The same [`ViewerApp`] runs in the window, headless ([`headless::run`]: a PNG, no
//! display) and in the UI tests. The parts:
//!
//! - [`document`] — the open scene, built, with its figures;
//! - [`geometry`], [`boxes`] — what the GPU draws, laid out once per build (boxes sorted by
//!   depth, so a depth range is one contiguous draw);
//! - [`render`] — the wgpu renderer and the egui paint callback;
//! - [`camera`], [`picking`], [`heatmap`] — the view's rays;
//! - [`selection`] — a node of the trees: its path (`blas:0:0/1/0`), its figures, the node
//!   a click lands on, what the view draws for it;
//! - [`app`], `panel`, `outline`, `help` — the state, its actions and the UI (the side
//!   panel, the BVH outline, the help window);
//! - [`recent`], `screenshot` — the recent files kept between runs, the screenshot button.

pub mod app;
pub mod boxes;
pub mod camera;
pub mod colour;
pub mod document;
mod files;
pub mod geometry;
pub mod gpu;
pub mod headless;
pub mod heatmap;
mod help;
pub mod options;
mod outline;
mod panel;
pub mod picking;
pub mod recent;
pub mod render;
mod screenshot;
pub mod selection;

pub use app::{Startup, ViewerApp};
pub use camera::OrbitCamera;
pub use options::{
    BoxLayer, BuilderChoice, ColourBy, DepthRange, GpuLook, HeatScale, SplitChoice, ViewMode, ViewOptions,
};
