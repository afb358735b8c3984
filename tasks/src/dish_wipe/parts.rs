//! The dish-wipe scene's parts: the soft sponge (a trilinear `flexcomp`: 8 node bodies
//! with 3 slide joints each) and the dish's dirt grid (visual-only cells hidden when a
//! sponge–dish contact presses on them hard enough).

use cgp_env::{GeomId, Sim, SimError};
use nalgebra::{UnitQuaternion, Vector3};

/// The sponge flex, resolved once.
#[derive(Debug, Clone)]
pub struct Sponge {
    /// Flex index.
    pub flex: i32,
    vert_adr: usize,
    vert_num: usize,
    /// `qpos` addresses of the node slide joints (x, y, z per node).
    node_qpos: Vec<usize>,
    /// `qvel` addresses of the same joints.
    node_dofs: Vec<usize>,
    /// Body ids of the nodes (for contact filtering of node bodies, which carry no geoms).
    pub node_bodies: Vec<usize>,
}

impl Sponge {
    /// Resolves flex `name` with its node joints.
    ///
    /// # Errors
    /// [`SimError::UnknownName`] if there is no such flex or it has no slide-jointed nodes.
    pub fn new(sim: &Sim, name: &str) -> Result<Self, SimError> {
        let model = sim.model();
        let nflex = usize::try_from(model.ffi().nflex).unwrap_or(0);
        let flex = (0..nflex)
            .find(|&f| sim.name_of::<FlexKind>(f) == Some(name))
            .ok_or_else(|| SimError::UnknownName {
                kind: "flex",
                name: name.to_owned(),
            })?;
        let to_usize = |v: i32| usize::try_from(v).unwrap_or(0);
        let node_adr = to_usize(model.flex_nodeadr()[flex]);
        let node_num = to_usize(model.flex_nodenum()[flex]);
        let node_bodies: Vec<usize> = (node_adr..node_adr + node_num)
            .map(|n| to_usize(model.flex_nodebodyid()[n]))
            .collect();
        let (mut node_qpos, mut node_dofs) = (Vec::new(), Vec::new());
        for &b in &node_bodies {
            let (adr, num) = (model.body_jntadr()[b], to_usize(model.body_jntnum()[b]));
            for j in usize::try_from(adr).into_iter().flat_map(|a| a..a + num) {
                node_qpos.push(to_usize(model.jnt_qposadr()[j]));
                node_dofs.push(to_usize(model.jnt_dofadr()[j]));
            }
        }
        if node_qpos.len() != 3 * node_bodies.len() || node_bodies.is_empty() {
            return Err(SimError::UnknownName {
                kind: "slide-jointed nodes of flex",
                name: name.to_owned(),
            });
        }
        Ok(Self {
            flex: i32::try_from(flex).unwrap_or(-1),
            vert_adr: to_usize(model.flex_vertadr()[flex]),
            vert_num: to_usize(model.flex_vertnum()[flex]),
            node_qpos,
            node_dofs,
            node_bodies,
        })
    }

    /// Moves the sponge rigidly by `offset_m` from its model pose, at rest (node joints
    /// measure displacement from the model pose).
    pub fn place(&self, sim: &mut Sim, offset_m: Vector3<f64>) {
        let data = sim.data_mut();
        for (k, &adr) in self.node_qpos.iter().enumerate() {
            data.qpos_mut()[adr] = offset_m[k % 3];
        }
        for &dof in &self.node_dofs {
            data.qvel_mut()[dof] = 0.0;
        }
    }

    /// The mean of the sponge's vertex positions, m (world).
    pub fn centre(&self, sim: &Sim) -> Vector3<f64> {
        let v = &sim.data().flexvert_xpos()[self.vert_adr..self.vert_adr + self.vert_num];
        let sum = v
            .iter()
            .fold(Vector3::zeros(), |acc, p| acc + Vector3::from(*p));
        sum / (self.vert_num.max(1) as f64)
    }

    /// The lowest vertex height, m (world; the vertex spheres reach `radius` lower).
    pub fn bottom_z(&self, sim: &Sim) -> f64 {
        let v = &sim.data().flexvert_xpos()[self.vert_adr..self.vert_adr + self.vert_num];
        v.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min)
    }

    /// The speed of the nodes' mean, m/s (the centroid of a trilinear grid).
    pub fn speed_mps(&self, sim: &Sim) -> f64 {
        self.velocity_mps(sim).norm()
    }

    /// The velocity of the nodes' mean, m/s (world).
    pub fn velocity_mps(&self, sim: &Sim) -> Vector3<f64> {
        let qvel = sim.data().qvel();
        let mut v = Vector3::zeros();
        for (k, &dof) in self.node_dofs.iter().enumerate() {
            v[k % 3] += qvel[dof];
        }
        v / (self.node_bodies.len().max(1) as f64)
    }

    /// Whether contact `c` involves this flex.
    pub fn in_contact(&self, flex: [i32; 2]) -> bool {
        flex[0] == self.flex || flex[1] == self.flex
    }
}

/// Name lookups for flexes (`mjOBJ_FLEX`).
#[derive(Debug, Clone, Copy)]
struct FlexKind;

impl cgp_env::ids::ElementKind for FlexKind {
    const OBJ: cgp_env::mujoco::prelude::MjtObjBase =
        cgp_env::mujoco::prelude::MjtObjBase::mjOBJ_FLEX;
    const NAME: &'static str = "flex";
}

/// The dirt grid on the dish: cell centres in the dish frame and their geoms.
#[derive(Debug, Clone)]
pub struct Dirt {
    /// Cell geoms.
    pub geoms: Vec<GeomId>,
    /// Cell centres in the dish body frame, m.
    pub centres: Vec<Vector3<f64>>,
    /// The colour of dirty cells (from the model).
    pub rgba: [f32; 4],
    /// Which cells are cleared.
    pub cleared: Vec<bool>,
    /// Wiping work accumulated on each cell, J (N·m).
    pub work_j: Vec<f64>,
    /// Half the grid pitch, m: a point belongs to the cell whose centre is within this
    /// distance along both plate axes.
    pub cell_half_m: f64,
}

impl Dirt {
    /// Resolves `dish_dirt_0`, `dish_dirt_1`, … until the first missing name.
    ///
    /// # Errors
    /// [`SimError::UnknownName`] if there is no cell at all.
    pub fn new(sim: &Sim, prefix: &str) -> Result<Self, SimError> {
        let mut geoms = Vec::new();
        while let Ok(g) = sim.geom_id(&format!("{prefix}{}", geoms.len())) {
            geoms.push(g);
        }
        let Some(first) = geoms.first() else {
            return Err(SimError::UnknownName {
                kind: "geom",
                name: format!("{prefix}0"),
            });
        };
        let model = sim.model();
        let centres: Vec<Vector3<f64>> = geoms
            .iter()
            .map(|g| Vector3::from(model.geom_pos()[g.index()]))
            .collect();
        let rgba = model.geom_rgba()[first.index()];
        let cleared = vec![false; geoms.len()];
        let cell_half_m =
            grid_half_pitch_m(&centres).unwrap_or_else(|| model.geom_size()[first.index()][0]);
        Ok(Self {
            work_j: vec![0.0; geoms.len()],
            geoms,
            centres,
            rgba,
            cleared,
            cell_half_m,
        })
    }

    /// Marks every cell dirty again and restores its colour.
    ///
    /// # Errors
    /// As [`Sim::set_geom_rgba`] (never for the model's own colour).
    pub fn reset(&mut self, sim: &mut Sim) -> Result<(), SimError> {
        self.cleared.fill(false);
        self.work_j.fill(0.0);
        self.geoms
            .iter()
            .try_for_each(|&g| sim.set_geom_rgba(g, self.rgba))
    }

    /// Clears (hides) every dirty cell whose centre lies within `radius_m` (in the dish's
    /// surface plane) of the world point `point`, given the dish pose. Returns how many.
    pub fn clear_near(
        &mut self,
        sim: &mut Sim,
        dish_pos: &Vector3<f64>,
        dish_quat: &UnitQuaternion<f64>,
        point: &Vector3<f64>,
        radius_m: f64,
    ) -> usize {
        let local = dish_quat.inverse_transform_vector(&(point - dish_pos));
        let mut n = 0;
        for (k, c) in self.centres.iter().enumerate() {
            if self.cleared[k] || (local.xy() - c.xy()).norm() > radius_m {
                continue;
            }
            self.cleared[k] = true;
            // A finite colour cannot fail.
            let _ = sim.set_geom_rgba(self.geoms[k], [0.0, 0.0, 0.0, 0.0]);
            n += 1;
        }
        n
    }

    /// Adds `work_j` of wiping work to the cell under the world point `point` (if any),
    /// given the dish pose, and clears the cell once its work reaches `clear_at_j`.
    /// Returns whether this cleared it.
    pub fn add_work(
        &mut self,
        sim: &mut Sim,
        (dish_pos, dish_quat): (&Vector3<f64>, &UnitQuaternion<f64>),
        point: &Vector3<f64>,
        work_j: f64,
        clear_at_j: f64,
    ) -> bool {
        let local = dish_quat.inverse_transform_vector(&(point - dish_pos));
        let half = self.cell_half_m;
        let Some(k) = self
            .centres
            .iter()
            .position(|c| (local.x - c.x).abs() <= half && (local.y - c.y).abs() <= half)
        else {
            return false;
        };
        self.work_j[k] += work_j;
        if self.cleared[k] || self.work_j[k] < clear_at_j {
            return false;
        }
        self.cleared[k] = true;
        // A finite colour cannot fail.
        let _ = sim.set_geom_rgba(self.geoms[k], [0.0, 0.0, 0.0, 0.0]);
        true
    }

    /// The fraction of cells cleared, 0..1.
    pub fn cleared_fraction(&self) -> f64 {
        let n = self.cleared.iter().filter(|&&c| c).count();
        n as f64 / self.cleared.len().max(1) as f64
    }
}

/// Half the smallest distance between two cell centres (the grid pitch), m.
fn grid_half_pitch_m(centres: &[Vector3<f64>]) -> Option<f64> {
    let mut best: Option<f64> = None;
    for (i, a) in centres.iter().enumerate() {
        for b in &centres[i + 1..] {
            let d = (a.xy() - b.xy()).norm();
            if d > 1e-9 {
                best = Some(best.map_or(d, |x: f64| x.min(d)));
            }
        }
    }
    best.map(|d| d / 2.0)
}
