//! The Sim layer: one MuJoCo model and its data, loaded from MJCF, stepped with
//! divergence detection, reset to defaults or to a keyframe.
//!
//! Divergence is a typed error, never a silent reset. After every [`Sim::step`] the Sim
//! checks `qpos`, `qvel` and `qacc` for NaN or inf, and compares MuJoCo's physics warning
//! counters (`mjData.warning`) with the values it last saw. MuJoCo answers BADQPOS,
//! BADQVEL and BADQACC by resetting the state and carrying on, so a counter that moved is
//! the only trace such an event leaves. Once diverged, the Sim refuses to step until it
//! is reset.

use std::path::Path;

use mujoco_rs::prelude::{MjData, MjModel, MjtWarning};

use crate::error::SimError;
use crate::ids::{ActuatorId, BodyId, CameraId, ElementKind, GeomId, JointId, KeyframeId, SiteId};
use crate::mjcf;

mod constraint;
mod params;

/// MuJoCo's warnings (all of `mjtWarning` in 3.17), with their names. Each one means
/// the physics diverged or lost something (inertia, contacts, constraints, controls).
const PHYSICS_WARNINGS: [(MjtWarning, &str); 7] = [
    (MjtWarning::mjWARN_INERTIA, "INERTIA"),
    (MjtWarning::mjWARN_CONTACTFULL, "CONTACTFULL"),
    (MjtWarning::mjWARN_CNSTRFULL, "CNSTRFULL"),
    (MjtWarning::mjWARN_BADQPOS, "BADQPOS"),
    (MjtWarning::mjWARN_BADQVEL, "BADQVEL"),
    (MjtWarning::mjWARN_BADQACC, "BADQACC"),
    (MjtWarning::mjWARN_BADCTRL, "BADCTRL"),
];

/// A MuJoCo simulation: the model, its data and the divergence monitor.
#[derive(Debug)]
pub struct Sim {
    data: MjData<Box<MjModel>>,
    /// Warning counters as of the last check, indexed like [`PHYSICS_WARNINGS`].
    warnings_seen: [i32; PHYSICS_WARNINGS.len()],
    /// The divergence that stopped the Sim, until the next reset.
    diverged: Option<SimError>,
    /// Between [`Sim::step1`] and [`Sim::step2`]: the constraint rows are new and their
    /// forces not yet solved.
    mid_step: bool,
    source_name: String,
}

impl Sim {
    /// Loads MJCF from a file. Relative `<include>` and asset paths resolve against the
    /// file's folder.
    ///
    /// # Errors
    /// [`SimError::MjcfNotFound`] naming the path, or [`SimError::MalformedMjcf`] with
    /// MuJoCo's message (which names the element and line).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = path.as_ref();
        let model = mjcf::load_file(path)?;
        Self::from_model(model, path.display().to_string())
    }

    /// Loads MJCF from a string (assets must be primitives or embedded).
    ///
    /// # Errors
    /// [`SimError::MalformedMjcf`] with MuJoCo's message.
    pub fn from_xml_str(xml: &str) -> Result<Self, SimError> {
        let model = mjcf::load_str(xml)?;
        Self::from_model(model, mjcf::STRING_SOURCE.to_owned())
    }

    /// Wraps an already compiled model, e.g. one built with `MjSpec`.
    ///
    /// # Errors
    /// [`SimError::AllocationFailed`] if MuJoCo cannot allocate `mjData`.
    pub fn from_model(model: MjModel, source_name: String) -> Result<Self, SimError> {
        let data = MjData::try_new(Box::new(model)).map_err(|_| SimError::AllocationFailed)?;
        let mut sim = Self {
            data,
            warnings_seen: [0; PHYSICS_WARNINGS.len()],
            diverged: None,
            mid_step: false,
            source_name,
        };
        sim.data.forward();
        sim.remember_warnings();
        Ok(sim)
    }

    /// Where the model came from: its file path, or `<string>`.
    pub fn source_name(&self) -> &str {
        &self.source_name
    }

    /// The compiled model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The simulation data (`qpos`, `xpos`, `contact`, ...).
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// Mutable simulation data: write `ctrl`, `qpos`, `qfrc_applied`, ... here.
    pub fn data_mut(&mut self) -> &mut MjData<Box<MjModel>> {
        &mut self.data
    }

    /// Resolves a name to a typed id, e.g. `sim.id::<BodyId>("hand")`.
    ///
    /// # Errors
    /// [`SimError::UnknownName`] naming the kind and the name.
    pub fn id<K: ElementKind + From<usize>>(&self, name: &str) -> Result<K, SimError> {
        let unknown = || SimError::UnknownName {
            kind: K::NAME,
            name: name.to_owned(),
        };
        if name.contains('\0') {
            return Err(unknown());
        }
        self.model()
            .name_to_id(K::OBJ, name)
            .map(K::from)
            .ok_or_else(unknown)
    }

    /// Resolves a body name. See [`Sim::id`].
    pub fn body_id(&self, name: &str) -> Result<BodyId, SimError> {
        self.id(name)
    }

    /// Resolves a joint name. See [`Sim::id`].
    pub fn joint_id(&self, name: &str) -> Result<JointId, SimError> {
        self.id(name)
    }

    /// Resolves a geom name. See [`Sim::id`].
    pub fn geom_id(&self, name: &str) -> Result<GeomId, SimError> {
        self.id(name)
    }

    /// Resolves a site name. See [`Sim::id`].
    pub fn site_id(&self, name: &str) -> Result<SiteId, SimError> {
        self.id(name)
    }

    /// Resolves an actuator name. See [`Sim::id`].
    pub fn actuator_id(&self, name: &str) -> Result<ActuatorId, SimError> {
        self.id(name)
    }

    /// Resolves a camera name. See [`Sim::id`].
    pub fn camera_id(&self, name: &str) -> Result<CameraId, SimError> {
        self.id(name)
    }

    /// Resolves a keyframe name. See [`Sim::id`].
    pub fn keyframe_id(&self, name: &str) -> Result<KeyframeId, SimError> {
        self.id(name)
    }

    /// The name of an element, if it has one.
    pub fn name_of<K: ElementKind>(&self, index: usize) -> Option<&str> {
        self.model().id_to_name(K::OBJ, index)
    }

    /// Simulation time in seconds.
    pub fn time_secs(&self) -> f64 {
        self.data.ffi().time
    }

    /// The physics timestep in seconds (`opt.timestep`).
    pub fn timestep_secs(&self) -> f64 {
        self.model().opt().timestep
    }

    /// Advances the simulation by one physics step (`mj_step`).
    ///
    /// # Errors
    /// [`SimError::NonFinite`] or [`SimError::Warning`] when the step diverged, and
    /// [`SimError::StillDiverged`] for any step after that until [`Sim::reset`].
    pub fn step(&mut self) -> Result<(), SimError> {
        if let Some(reason) = &self.diverged {
            return Err(SimError::StillDiverged(Box::new(reason.clone())));
        }
        self.data.step();
        self.check_divergence()
    }

    /// The first half of a step (`mj_step1`: kinematics, inertia, bias forces), after
    /// which a controller reads the state and writes `ctrl`; finish with [`Sim::step2`].
    ///
    /// # Errors
    /// [`SimError::StillDiverged`] after an unreset divergence.
    pub fn step1(&mut self) -> Result<(), SimError> {
        if let Some(reason) = &self.diverged {
            return Err(SimError::StillDiverged(Box::new(reason.clone())));
        }
        self.data.step1();
        self.mid_step = true;
        Ok(())
    }

    /// The second half of a step (`mj_step2`), with the divergence checks of [`Sim::step`].
    ///
    /// # Errors
    /// As [`Sim::step`].
    pub fn step2(&mut self) -> Result<(), SimError> {
        if let Some(reason) = &self.diverged {
            return Err(SimError::StillDiverged(Box::new(reason.clone())));
        }
        self.data.step2();
        self.mid_step = false;
        self.check_divergence()
    }

    /// Runs `n` physics steps, stopping at the first divergence.
    ///
    /// # Errors
    /// As [`Sim::step`].
    pub fn step_n(&mut self, n: usize) -> Result<(), SimError> {
        (0..n).try_for_each(|_| self.step())
    }

    /// Recomputes every derived quantity for the current state (`mj_forward`), e.g.
    /// after writing `qpos` by hand.
    pub fn forward(&mut self) {
        self.data.forward();
        self.mid_step = false;
    }

    /// Resets the data to the model defaults (`mj_resetData`) and clears a divergence.
    pub fn reset(&mut self) {
        self.data.reset();
        self.after_reset();
    }

    /// Resets the data to a keyframe (`mj_resetDataKeyframe`) and clears a divergence.
    ///
    /// # Errors
    /// [`SimError::KeyframeOutOfRange`] if the id is not a keyframe of this model.
    pub fn reset_to_keyframe(&mut self, key: KeyframeId) -> Result<(), SimError> {
        let nkey = usize::try_from(self.model().ffi().nkey).unwrap_or(0);
        self.data
            .reset_keyframe(key.index())
            .map_err(|_| SimError::KeyframeOutOfRange {
                index: key.index(),
                nkey,
            })?;
        self.after_reset();
        Ok(())
    }

    /// The divergence that stopped this Sim, if any.
    pub fn divergence(&self) -> Option<&SimError> {
        self.diverged.as_ref()
    }

    fn after_reset(&mut self) {
        self.diverged = None;
        self.data.forward();
        self.mid_step = false;
        self.remember_warnings();
    }

    fn remember_warnings(&mut self) {
        let warning = self.data.warning();
        for (seen, (kind, _)) in self.warnings_seen.iter_mut().zip(PHYSICS_WARNINGS) {
            *seen = warning[kind as usize].number;
        }
    }

    fn check_divergence(&mut self) -> Result<(), SimError> {
        let result = self.find_divergence();
        self.remember_warnings();
        if let Err(err) = &result {
            self.diverged = Some(err.clone());
        }
        result
    }

    fn find_divergence(&self) -> Result<(), SimError> {
        let time_secs = self.time_secs();
        let warning = self.data.warning();
        for (seen, (kind, name)) in self.warnings_seen.iter().zip(PHYSICS_WARNINGS) {
            let stat = &warning[kind as usize];
            // A reset inside MuJoCo zeroes the counters before counting again, so any
            // change at all means a new warning.
            if stat.number != *seen {
                let is_dof_warning = matches!(
                    kind,
                    MjtWarning::mjWARN_BADQPOS
                        | MjtWarning::mjWARN_BADQVEL
                        | MjtWarning::mjWARN_BADQACC
                );
                let dof_name = is_dof_warning
                    .then(|| self.joint_of_dof(stat.lastinfo))
                    .flatten();
                return Err(SimError::Warning {
                    warning: name,
                    info: stat.lastinfo,
                    dof_name,
                    time_secs,
                });
            }
        }
        let fields: [(&'static str, &[f64]); 3] = [
            ("qpos", self.data.qpos()),
            ("qvel", self.data.qvel()),
            ("qacc", self.data.qacc()),
        ];
        for (field, values) in fields {
            if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(SimError::NonFinite {
                    field,
                    index,
                    value,
                    time_secs,
                });
            }
        }
        Ok(())
    }

    /// The name of the joint owning dof `dof`, when there is one (qpos warnings report a
    /// qpos index, which MuJoCo also stores in `lastinfo`; both map through the dof table
    /// closely enough to name the joint for a human).
    fn joint_of_dof(&self, dof: i32) -> Option<String> {
        let dof = usize::try_from(dof).ok()?;
        let model = self.model();
        let dof_jntid = model.dof_jntid();
        let joint = usize::try_from(*dof_jntid.get(dof)?).ok()?;
        self.name_of::<JointId>(joint).map(str::to_owned)
    }
}
