//! Headless offscreen rendering through MuJoCo's renderer on EGL (Mesa's software
//! rasteriser on a CPU-only machine).
//!
//! MuJoCo stops the process when an offscreen buffer larger than the model's
//! `<visual><global offwidth offheight/>` is requested, so [`OffscreenCamera::new`] checks
//! the size first and returns [`RenderError::TooLarge`] instead.

use std::path::Path;
use std::time::Instant;

use mujoco_rs::prelude::MjvCamera;
use mujoco_rs::renderer::MjRenderer;

use crate::ids::CameraId;
use crate::sim::Sim;

/// What went wrong while setting up or running the offscreen renderer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// No offscreen OpenGL context could be created (EGL or Mesa missing).
    #[error(
        "offscreen rendering is unavailable: {reason}. On Debian/Ubuntu install EGL and Mesa: \
         `sudo apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri` (scripts/setup.sh does this as root)"
    )]
    Unavailable {
        /// The EGL/glutin error text.
        reason: String,
    },
    /// The requested image does not fit the model's offscreen buffer.
    #[error(
        "image {width}x{height} exceeds the model's offscreen buffer {offwidth}x{offheight}; \
         raise <visual><global offwidth=... offheight=.../> in the MJCF"
    )]
    TooLarge {
        /// Requested width in pixels.
        width: usize,
        /// Requested height in pixels.
        height: usize,
        /// The model's `offwidth`.
        offwidth: usize,
        /// The model's `offheight`.
        offheight: usize,
    },
    /// A zero width or height.
    #[error("image size {width}x{height} must be positive")]
    ZeroSize {
        /// Requested width in pixels.
        width: usize,
        /// Requested height in pixels.
        height: usize,
    },
    /// Rendering a frame or writing it out failed.
    #[error("rendering failed: {0}")]
    Failed(String),
}

/// Which viewpoint to render.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// A camera defined in the MJCF.
    Fixed(CameraId),
    /// MuJoCo's default free camera, framing the whole model.
    Free,
}

/// An offscreen RGB camera bound to one model.
#[derive(Debug)]
pub struct OffscreenCamera {
    renderer: MjRenderer,
    width: usize,
    height: usize,
}

impl OffscreenCamera {
    /// Creates an offscreen RGB renderer of `width`×`height` for `sim`'s model.
    ///
    /// # Errors
    /// [`RenderError::ZeroSize`], [`RenderError::TooLarge`] or
    /// [`RenderError::Unavailable`].
    pub fn new(sim: &Sim, view: View, width: usize, height: usize) -> Result<Self, RenderError> {
        if width == 0 || height == 0 {
            return Err(RenderError::ZeroSize { width, height });
        }
        let global = &sim.model().vis().global;
        let (offwidth, offheight) = (dim(global.offwidth), dim(global.offheight));
        if width > offwidth || height > offheight {
            return Err(RenderError::TooLarge {
                width,
                height,
                offwidth,
                offheight,
            });
        }
        let ncam = usize::try_from(sim.model().ffi().ncam).unwrap_or(0);
        let camera = match view {
            View::Fixed(id) if id.index() >= ncam => {
                return Err(RenderError::Failed(format!(
                    "camera id {} out of range: the model has {ncam} cameras",
                    id.index()
                )));
            }
            View::Fixed(id) => MjvCamera::new_fixed(id.index()),
            View::Free => MjvCamera::new_free(sim.model()),
        };
        let size = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
        let renderer = MjRenderer::builder()
            .width(size(width))
            .height(size(height))
            .rgb(true)
            .depth(false)
            .camera(camera)
            .build(sim.model())
            .map_err(|e| RenderError::Unavailable {
                reason: e.to_string(),
            })?;
        Ok(Self {
            renderer,
            width,
            height,
        })
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Renders the current state of `sim`. Returns `height × width × 3` RGB bytes,
    /// row-major, top row first.
    ///
    /// # Errors
    /// [`RenderError::Failed`] if the GL context or the read-back fails.
    pub fn render(&mut self, sim: &mut Sim) -> Result<&[u8], RenderError> {
        self.renderer
            .sync_data(sim.data_mut())
            .map_err(|e| RenderError::Failed(e.to_string()))?;
        self.renderer
            .render()
            .map_err(|e| RenderError::Failed(e.to_string()))?;
        self.renderer
            .rgb_flat()
            .ok_or_else(|| RenderError::Failed("RGB buffer missing".into()))
    }

    /// Writes the last rendered frame as a PNG.
    ///
    /// # Errors
    /// [`RenderError::Failed`] naming the path when it cannot be written.
    pub fn save_png(&self, path: &Path) -> Result<(), RenderError> {
        self.renderer
            .save_rgb(path)
            .map_err(|e| RenderError::Failed(format!("writing {}: {e}", path.display())))
    }
}

/// The result of [`probe`]: one small frame rendered offscreen.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderProbe {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Wall time of the first frame, context creation included.
    pub first_frame_secs: f64,
    /// Fraction of pixels that differ from the clear colour of the top-left corner:
    /// zero would mean nothing was drawn.
    pub drawn_fraction: f64,
}

/// A model with a bright sphere on a plane, framed by a fixed camera.
const PROBE_MJCF: &str = r#"
<mujoco model="render_probe">
  <visual><global offwidth="64" offheight="64"/><quality shadowsize="0" offsamples="0"/></visual>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom type="plane" size="1 1 0.1" rgba="0.2 0.3 0.4 1"/>
    <geom type="sphere" pos="0 0 0.2" size="0.2" rgba="1 0.5 0 1"/>
    <camera name="probe" pos="0 -1.5 0.8" xyaxes="1 0 0 0 0.5 1"/>
  </worldbody>
</mujoco>
"#;

/// Renders one small frame offscreen to prove that EGL rendering works here.
///
/// # Errors
/// [`RenderError::Unavailable`] when no offscreen context can be made, or
/// [`RenderError::Failed`] when the frame comes back blank.
pub fn probe() -> Result<RenderProbe, RenderError> {
    let mut sim = Sim::from_xml_str(PROBE_MJCF).map_err(|e| RenderError::Failed(e.to_string()))?;
    let camera = sim
        .camera_id("probe")
        .map_err(|e| RenderError::Failed(e.to_string()))?;
    let start = Instant::now();
    let mut cam = OffscreenCamera::new(&sim, View::Fixed(camera), 64, 64)?;
    let rgb = cam.render(&mut sim)?;
    let first_frame_secs = start.elapsed().as_secs_f64();
    let Some(corner) = rgb.get(..3) else {
        return Err(RenderError::Failed("the probe frame is empty".into()));
    };
    let differing = rgb.chunks_exact(3).filter(|px| *px != corner).count();
    let drawn_fraction = differing as f64 / (rgb.len() / 3) as f64;
    if drawn_fraction == 0.0 {
        return Err(RenderError::Failed("the probe frame is blank".into()));
    }
    Ok(RenderProbe {
        width: 64,
        height: 64,
        first_frame_secs,
        drawn_fraction,
    })
}

fn dim(v: i32) -> usize {
    usize::try_from(v).unwrap_or(0)
}
