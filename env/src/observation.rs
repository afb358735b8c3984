//! Observations o_t = {images, tactile, state} and the history buffer O_t of the last
//! T_o of them, produced by [`Sensors`] from a [`RobotSim`].
//!
//! - images: `N_i × H × W × 3` u8, cameras in [`CAMERAS`] order (agent view, wrist view);
//! - tactile: the 748 × 3 taxel forces (f32, N) for the DG-5F, or the 4 × 72 × 72 × 3
//!   Digit360 images (u8) for the Allegro;
//! - state: x_t;
//! - object_state: the task's object features (filled in by the task's environment).
//!
//! **Camera resolution.** [`CameraConfig::default`] is 90 × 160 (H × W), the paper's 9:16
//! simulation aspect at half its 180 × 320 size, chosen for CPU rendering speed; the
//! paper's sizes (180 × 320 sim, 240 × 320 real) are supported by every scene, whose
//! offscreen buffer is 640 × 480.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::render::{OffscreenCamera, RenderError, View};
use crate::robot::TactileKind;
use crate::robot_sim::RobotSim;
use crate::tactile::{Digit360Array, Digit360Config, Digit360Error, LayoutError, TaxelArray};

/// Cameras of every scene, in observation order.
pub const CAMERAS: [&str; 2] = ["agentview", "wristview"];

/// Camera image size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CameraConfig {
    /// Height, px.
    pub height: usize,
    /// Width, px.
    pub width: usize,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            height: 90,
            width: 160,
        }
    }
}

impl CameraConfig {
    /// The paper's simulation camera size, 180 × 320.
    pub const PAPER_SIM: Self = Self {
        height: 180,
        width: 320,
    };
    /// The paper's real-robot camera size, 240 × 320.
    pub const PAPER_REAL: Self = Self {
        height: 240,
        width: 320,
    };
}

/// One tactile observation u_t.
#[derive(Debug, Clone, PartialEq)]
pub enum Tactile {
    /// `748 × 3` taxel forces [normal, shear-x, shear-y], N, row-major.
    Array(Vec<f32>),
    /// `4 × H × W × 3` Digit360 images.
    Images(Vec<u8>),
}

/// One observation o_t.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Simulation time, s.
    pub time_secs: f64,
    /// `N_i × H × W × 3` camera images.
    pub images: Vec<u8>,
    /// Camera size.
    pub camera: CameraConfig,
    /// u_t.
    pub tactile: Tactile,
    /// x_t.
    pub state: Vec<f64>,
    /// The task's object features (its `object_state_layout`), filled in by the task's
    /// environment (`cgp_tasks::TaskEnv::observe`); empty from bare [`Sensors`].
    pub object_state: Vec<f64>,
}

/// Why sensors could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SensorError {
    /// A camera failed.
    #[error("camera {camera}: {source}")]
    Camera {
        /// The camera name.
        camera: &'static str,
        /// The renderer error.
        source: RenderError,
    },
    /// A camera is missing from the scene.
    #[error(transparent)]
    Sim(#[from] crate::error::SimError),
    /// The taxel layout does not fit the model.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// The Digit360 setup is invalid.
    #[error(transparent)]
    Digit360(#[from] Digit360Error),
}

/// The tactile sensor of a robot.
#[derive(Debug)]
pub enum TactileSensor {
    /// The DG-5F taxel array.
    Array(Box<TaxelArray>),
    /// The Allegro's Digit360s.
    Digit360(Box<Digit360Array>),
}

impl TactileSensor {
    /// The columns of [`TactileSensor::account`] ([`crate::tactile::account`]).
    pub fn account_layout(&self) -> crate::spaces::Layout {
        crate::tactile::account::layout_for(match self {
            Self::Array(_) => TactileKind::TaxelArray,
            Self::Digit360(_) => TactileKind::Digit360,
        })
    }

    /// Where the robot's contact force went at the frame last observed, N, in
    /// [`TactileSensor::account_layout`]'s columns. Call it after [`Sensors::observe`],
    /// before the next step.
    pub fn account(&self, sim: &crate::sim::Sim) -> Vec<f64> {
        match self {
            Self::Array(a) => {
                let d = a.diagnostics();
                vec![
                    d.sensed_force_n,
                    d.unsensed_force_n,
                    d.bare_force_n,
                    d.surroundings_force_n,
                ]
            }
            Self::Digit360(d) => d.account(sim).to_vec(),
        }
    }

    /// Every robot contact of the frame last observed, with its column of
    /// [`TactileSensor::account`] (call it when `account` may be called).
    pub fn accounted_contacts(
        &self,
        sim: &crate::sim::Sim,
    ) -> Vec<crate::tactile::account::AccountedContact> {
        match self {
            Self::Array(a) => a.accounted_contacts(sim),
            Self::Digit360(d) => d.accounted_contacts(sim),
        }
    }

    /// The tactile sensor the robot carries, with default settings.
    ///
    /// # Errors
    /// [`SensorError`] if the layout or the Digit360 setup does not fit the model.
    pub fn for_robot(env: &RobotSim) -> Result<Self, SensorError> {
        let sim = env.sim();
        Ok(match env.robot().spec().tactile_kind {
            TactileKind::TaxelArray => Self::Array(Box::new(TaxelArray::dg5f(sim)?)),
            TactileKind::Digit360 => Self::Digit360(Box::new(Digit360Array::allegro(
                sim,
                Digit360Config::default(),
            )?)),
        })
    }
}

/// Where the time of the last [`Sensors::observe`] went, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ObserveTiming {
    /// Rendering both cameras (and reading the pixels back).
    pub render_secs: f64,
    /// Tactile synthesis (taxel forces or Digit360 images).
    pub tactile_secs: f64,
}

/// Cameras and tactile sensing of one robot scene.
#[derive(Debug)]
pub struct Sensors {
    cameras: Vec<(&'static str, OffscreenCamera)>,
    camera: CameraConfig,
    /// The tactile sensor.
    pub tactile: TactileSensor,
    timing: ObserveTiming,
}

impl Sensors {
    /// Builds the two cameras at `camera` size and the robot's tactile sensor.
    ///
    /// # Errors
    /// [`SensorError`] naming the camera or sensor that cannot be set up.
    pub fn new(env: &RobotSim, camera: CameraConfig) -> Result<Self, SensorError> {
        let sim = env.sim();
        let mut cameras = Vec::new();
        for name in CAMERAS {
            let id = sim.camera_id(name)?;
            let cam = OffscreenCamera::new(sim, View::Fixed(id), camera.width, camera.height)
                .map_err(|source| SensorError::Camera {
                    camera: name,
                    source,
                })?;
            cameras.push((name, cam));
        }
        Ok(Self {
            cameras,
            camera,
            tactile: TactileSensor::for_robot(env)?,
            timing: ObserveTiming::default(),
        })
    }

    /// The camera size.
    pub fn camera(&self) -> CameraConfig {
        self.camera
    }

    /// Where the time of the last [`Self::observe`] went.
    pub fn last_timing(&self) -> ObserveTiming {
        self.timing
    }

    /// Reseeds the sensors' noise (the taxel array's), e.g. per episode.
    pub fn reset_noise(&mut self, seed: u64) {
        if let TactileSensor::Array(array) = &mut self.tactile {
            array.reset_noise(seed);
        }
    }

    /// Reads o_t from the current state.
    ///
    /// # Errors
    /// [`SensorError::Camera`] if a frame cannot be rendered.
    pub fn observe(&mut self, env: &mut RobotSim) -> Result<Observation, SensorError> {
        let start = std::time::Instant::now();
        let mut images =
            Vec::with_capacity(self.cameras.len() * self.camera.height * self.camera.width * 3);
        for (name, cam) in &mut self.cameras {
            let frame = cam
                .render(env.sim_mut())
                .map_err(|source| SensorError::Camera {
                    camera: name,
                    source,
                })?;
            images.extend_from_slice(frame);
        }
        let rendered = std::time::Instant::now();
        let tactile = match &mut self.tactile {
            TactileSensor::Array(array) => Tactile::Array(
                array
                    .compute(env.sim())
                    .iter()
                    .flatten()
                    .map(|&v| v as f32)
                    .collect(),
            ),
            TactileSensor::Digit360(array) => Tactile::Images(array.render(env.sim()).to_vec()),
        };
        self.timing = ObserveTiming {
            render_secs: (rendered - start).as_secs_f64(),
            tactile_secs: rendered.elapsed().as_secs_f64(),
        };
        Ok(Observation {
            time_secs: env.sim().time_secs(),
            images,
            camera: self.camera,
            tactile,
            state: env.state(),
            object_state: Vec::new(),
        })
    }
}

/// The last T_o observations, oldest first. Until T_o have arrived, the first one is
/// repeated (diffusion_policy's padding at episode start).
#[derive(Debug, Clone)]
pub struct ObservationHistory {
    horizon: usize,
    buffer: VecDeque<Observation>,
}

impl ObservationHistory {
    /// An empty history of length `horizon` (T_o ≥ 1; 0 is treated as 1).
    pub fn new(horizon: usize) -> Self {
        Self {
            horizon: horizon.max(1),
            buffer: VecDeque::new(),
        }
    }

    /// T_o.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Drops everything (episode reset).
    pub fn clear(&mut self) {
        self.buffer.clear();
    }

    /// Appends o_t, dropping the oldest beyond T_o.
    pub fn push(&mut self, observation: Observation) {
        if self.buffer.is_empty() {
            for _ in 1..self.horizon {
                self.buffer.push_back(observation.clone());
            }
        }
        self.buffer.push_back(observation);
        while self.buffer.len() > self.horizon {
            self.buffer.pop_front();
        }
    }

    /// O_t = (o_{t−T_o+1}, …, o_t), oldest first; empty before the first push.
    pub fn window(&self) -> impl Iterator<Item = &Observation> {
        self.buffer.iter()
    }

    /// Number of observations held (T_o after the first push).
    pub fn len(&self) -> usize {
        self.buffer.len()
    }

    /// Whether nothing has been pushed since the last clear.
    pub fn is_empty(&self) -> bool {
        self.buffer.is_empty()
    }
}
