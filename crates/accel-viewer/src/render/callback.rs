//! The egui-wgpu paint callback that puts the view inside an egui panel: `prepare` uploads
//! and renders the view into the renderer's own textures, `paint` copies the picture into
//! egui's pass at the panel's rectangle.

use super::{FrameRequest, SceneRenderer};
use egui_wgpu::{CallbackResources, CallbackTrait, ScreenDescriptor};

/// One frame of the view, as an egui paint callback. The [`SceneRenderer`] must have been
/// put into the egui-wgpu renderer's callback resources (the app does so when it starts).
pub struct ViewCallback {
    /// What to draw.
    pub frame: FrameRequest,
}

impl CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if let Some(renderer) = resources.get_mut::<SceneRenderer>() {
            renderer.prepare(device, queue, encoder, &self.frame);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(renderer) = resources.get::<SceneRenderer>() {
            renderer.paint(pass);
        }
    }
}
