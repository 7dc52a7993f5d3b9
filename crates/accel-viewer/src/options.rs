//! What the view shows and how the structures are built: the state behind the panel's
//! controls, also set from the command line for headless frames.

use accel_core::{BuildParams, BuildStrategy};
use std::fmt;
use std::str::FromStr;

/// Which hierarchy's boxes are overlaid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum BoxLayer {
    /// No boxes: the shaded scene only.
    None,
    /// The TLAS over the instances, in world space.
    Tlas,
    /// Every instance's BLAS, transformed into world space.
    #[default]
    Blas,
    /// Both, each with its own depths.
    Both,
}

impl BoxLayer {
    /// Every choice, in panel order.
    pub const ALL: [BoxLayer; 4] = [BoxLayer::None, BoxLayer::Tlas, BoxLayer::Blas, BoxLayer::Both];

    /// Whether TLAS boxes are drawn.
    pub fn shows_tlas(self) -> bool {
        matches!(self, BoxLayer::Tlas | BoxLayer::Both)
    }

    /// Whether BLAS boxes are drawn.
    pub fn shows_blas(self) -> bool {
        matches!(self, BoxLayer::Blas | BoxLayer::Both)
    }

    /// The panel's label.
    pub fn label(self) -> &'static str {
        match self {
            BoxLayer::None => "none",
            BoxLayer::Tlas => "TLAS",
            BoxLayer::Blas => "BLAS",
            BoxLayer::Both => "both",
        }
    }

    /// The panel's tooltip: what the choice draws.
    pub fn hint(self) -> &'static str {
        match self {
            BoxLayer::None => "no boxes: the shaded scene only",
            BoxLayer::Tlas => "the TLAS's boxes, over the instances, in world space",
            BoxLayer::Blas => "every instance's BLAS boxes, moved into world space",
            BoxLayer::Both => "the TLAS's boxes and every BLAS's, each with its own colour ramp",
        }
    }
}

/// What colours the boxes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ColourBy {
    /// The node's depth in its tree.
    #[default]
    Depth,
    /// A leaf's primitive count (inner nodes grey).
    LeafSize,
    /// The node's share of the tree's SAH cost (log scale).
    Sah,
}

impl ColourBy {
    /// Every choice, in panel order.
    pub const ALL: [ColourBy; 3] = [ColourBy::Depth, ColourBy::LeafSize, ColourBy::Sah];

    /// The panel's label.
    pub fn label(self) -> &'static str {
        match self {
            ColourBy::Depth => "depth",
            ColourBy::LeafSize => "leaf size",
            ColourBy::Sah => "SAH contribution",
        }
    }

    /// The panel's tooltip: what the colour says.
    pub fn hint(self) -> &'static str {
        match self {
            ColourBy::Depth => "each box coloured by its depth in its tree, over the depths shown",
            ColourBy::LeafSize => "each leaf coloured by its primitive count; inner nodes grey",
            ColourBy::Sah => "each box coloured by its share of its tree's SAH cost, on a log scale",
        }
    }
}

/// How the scene itself is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum ViewMode {
    /// Shaded triangles (with the boxes chosen on top).
    #[default]
    Shaded,
    /// The traversal-cost image of the view (nodes visited per pixel) over the scene.
    Heatmap,
    /// The view ray traced on the GPU (accel-core's GPU layout walked by a WGSL compute
    /// shader), drawn as `GpuLook` says.
    Gpu(GpuLook),
}

/// What the GPU ray traced view draws of each pixel's hit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum GpuLook {
    /// Distance along the ray: white near, black far.
    #[default]
    Depth,
    /// The world-space normal facing the camera, as a colour.
    Normals,
    /// Nodes entered at both levels, on the heatmap's colours.
    Heatmap,
}

impl GpuLook {
    /// Every look, in the panel's order.
    pub const ALL: [GpuLook; 3] = [GpuLook::Depth, GpuLook::Normals, GpuLook::Heatmap];

    /// The panel's name for it.
    pub fn name(self) -> &'static str {
        match self {
            GpuLook::Depth => "distance",
            GpuLook::Normals => "normals",
            GpuLook::Heatmap => "nodes visited",
        }
    }
}

/// The heatmap's colour scale: what node count its top colour stands for.
///
/// By default each trace has its own scale (its 99.5th percentile), which reads best for
/// one view but changes with every build; a fixed scale keeps one count for every trace,
/// so that two builders' heatmaps of the same view can be compared colour for colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct HeatScale {
    /// Whether [`Self::max_nodes`] is the scale (true) or each trace its own.
    pub fixed: bool,
    /// The node count of the top colour while the scale is fixed. Options survive a
    /// rebuild, so this count does too.
    pub max_nodes: u32,
}

impl HeatScale {
    /// The largest fixed count the panel offers: far more nodes than any ray of a real
    /// scene visits.
    pub const MAX_NODES: u32 = 10_000;

    /// The node count of the top colour for a heatmap whose own scale is `own`.
    ///
    /// ```
    /// use accel_viewer::HeatScale;
    /// assert_eq!(HeatScale { fixed: false, max_nodes: 40 }.top(75), 75);
    /// assert_eq!(HeatScale { fixed: true, max_nodes: 40 }.top(75), 40);
    /// ```
    pub fn top(self, own: u32) -> u32 {
        if self.fixed { self.max_nodes.clamp(1, Self::MAX_NODES) } else { own.max(1) }
    }
}

impl Default for HeatScale {
    fn default() -> Self {
        Self { fixed: false, max_nodes: 100 }
    }
}

/// An inclusive range of tree depths, `0` being the root.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct DepthRange {
    /// Shallowest depth shown.
    pub first: u32,
    /// Deepest depth shown.
    pub last: u32,
}

impl DepthRange {
    /// Every depth.
    pub const ALL: DepthRange = DepthRange { first: 0, last: u32::MAX };

    /// The depths of a tree `deepest` deep this range shows, as the colour ramp spans them:
    /// the end cut to `deepest`, the start to the end.
    ///
    /// ```
    /// use accel_viewer::DepthRange;
    /// assert_eq!(DepthRange { first: 3, last: u32::MAX }.clamped(5), 3..=5);
    /// assert_eq!(DepthRange { first: 7, last: 9 }.clamped(5), 5..=5);
    /// ```
    pub fn clamped(self, deepest: u32) -> std::ops::RangeInclusive<u32> {
        let last = self.last.min(deepest);
        self.first.min(last)..=last
    }
}

impl Default for DepthRange {
    fn default() -> Self {
        Self::ALL
    }
}

/// Why a command-line value was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ParseError(String);

impl FromStr for DepthRange {
    type Err = ParseError;

    /// `A..B` (inclusive), `A..` (to the deepest) or `A` (one depth).
    fn from_str(s: &str) -> Result<Self, ParseError> {
        let bad = || ParseError(format!("depth range {s:?}: expected A..B, A.. or A with whole numbers"));
        let number = |t: &str| t.trim().parse::<u32>().map_err(|_| bad());
        match s.split_once("..") {
            Some((a, b)) => {
                let first = number(a)?;
                let last = if b.trim().is_empty() { u32::MAX } else { number(b.trim_start_matches('='))? };
                if last < first {
                    return Err(ParseError(format!("depth range {s:?}: the end is before the start")));
                }
                Ok(DepthRange { first, last })
            }
            None => {
                let d = number(s)?;
                Ok(DepthRange { first: d, last: d })
            }
        }
    }
}

impl fmt::Display for DepthRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.last == u32::MAX {
            write!(f, "{}..", self.first)
        } else {
            write!(f, "{}..{}", self.first, self.last)
        }
    }
}

/// How the panel's builder splits nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SplitChoice {
    /// The object-median split.
    Median,
    /// Binned SAH.
    Sah,
    /// Binned SAH with spatial splits for the BLASes (the TLAS gets binned SAH).
    Spatial,
}

/// The builder chosen in the panel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BuilderChoice {
    /// How nodes are split.
    pub split: SplitChoice,
    /// SAH bins, `BuildParams::MIN_BINS..=MAX_BINS`.
    pub bins: u32,
    /// Largest leaf, `1..=BuildParams::MAX_LEAF_SIZE`.
    pub max_leaf_size: u32,
    /// Reinsertion after the build (the high-quality mode's refinement).
    pub reinsertion: bool,
}

impl Default for BuilderChoice {
    fn default() -> Self {
        Self::from_params(&BuildParams::sah())
    }
}

impl BuilderChoice {
    /// The choice matching `params`.
    pub fn from_params(params: &BuildParams) -> Self {
        let reinsertion = params.reinsertion_passes > 0;
        let max_leaf_size = params.max_leaf_size;
        match params.strategy {
            BuildStrategy::BinnedSah { bins } => {
                Self { split: SplitChoice::Sah, bins, max_leaf_size, reinsertion }
            }
            BuildStrategy::Spatial { bins } => {
                Self { split: SplitChoice::Spatial, bins, max_leaf_size, reinsertion }
            }
            BuildStrategy::Median => Self {
                split: SplitChoice::Median,
                bins: BuildParams::DEFAULT_BINS,
                max_leaf_size,
                reinsertion,
            },
        }
    }

    /// The BLAS build parameters (checked when built).
    pub fn params(&self) -> BuildParams {
        let base = match self.split {
            SplitChoice::Median => BuildParams::median(),
            SplitChoice::Sah => BuildParams::sah().with_bins(self.bins),
            SplitChoice::Spatial => BuildParams::spatial().with_bins(self.bins),
        };
        let passes = if self.reinsertion { BuildParams::high_quality().reinsertion_passes } else { 0 };
        base.with_max_leaf_size(self.max_leaf_size).with_reinsertion(passes)
    }

    /// One line for the panel and reports.
    pub fn describe(&self) -> String {
        let refined = if self.reinsertion { ", reinsertion" } else { "" };
        match self.split {
            SplitChoice::Sah => {
                format!("binned SAH, {} bins, leaves ≤ {}{refined}", self.bins, self.max_leaf_size)
            }
            SplitChoice::Spatial => {
                format!("spatial splits, {} bins, leaves ≤ {}{refined}", self.bins, self.max_leaf_size)
            }
            SplitChoice::Median => format!("median split, leaves ≤ {}{refined}", self.max_leaf_size),
        }
    }
}

/// Everything that decides what the view draws, apart from the camera. The default shows
/// every BLAS box, coloured by depth, through the geometry, over the shaded scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewOptions {
    /// Which boxes.
    pub layer: BoxLayer,
    /// Their colouring.
    pub colour_by: ColourBy,
    /// Depths shown.
    pub depth: DepthRange,
    /// Leaves only.
    pub leaves_only: bool,
    /// Boxes drawn through the geometry (true) or hidden behind it.
    pub xray: bool,
    /// Shaded or heatmap.
    pub mode: ViewMode,
    /// The heatmap's colour scale.
    pub heat_scale: HeatScale,
}

impl Default for ViewOptions {
    fn default() -> Self {
        Self {
            layer: BoxLayer::default(),
            colour_by: ColourBy::default(),
            depth: DepthRange::ALL,
            leaves_only: false,
            xray: true,
            mode: ViewMode::default(),
            heat_scale: HeatScale::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_ranges_parse_and_refuse() {
        assert_eq!("2..5".parse(), Ok(DepthRange { first: 2, last: 5 }));
        assert_eq!("2..=5".parse(), Ok(DepthRange { first: 2, last: 5 }));
        assert_eq!("3..".parse(), Ok(DepthRange { first: 3, last: u32::MAX }));
        assert_eq!("7".parse(), Ok(DepthRange { first: 7, last: 7 }));
        for bad in ["", "a..b", "5..2", "-1..3", "1...", "..4x"] {
            assert!(bad.parse::<DepthRange>().is_err(), "{bad:?} accepted");
        }
        assert_eq!("3..".parse::<DepthRange>().map(|r| r.to_string()), Ok("3..".to_owned()));
    }

    #[test]
    fn builder_choices_round_trip_and_stay_checked() {
        for params in [
            BuildParams::sah(),
            BuildParams::median(),
            BuildParams::sah().with_bins(32).with_max_leaf_size(2),
            BuildParams::high_quality(),
            BuildParams::spatial().with_bins(24),
        ] {
            assert_eq!(BuilderChoice::from_params(&params).params(), params);
        }
        let bad = BuilderChoice { split: SplitChoice::Sah, bins: 3, max_leaf_size: 4, reinsertion: false };
        assert!(bad.params().check().is_err());
    }
}
