//! The fragile egg in the scene: 8 convex fragment bodies held together by weld
//! equality constraints (`assets/objects/egg.xml`). The egg is placed by posing every
//! fragment at one pose; it breaks by switching the welds off, after which the fragments
//! are free bodies that fall apart; [`EggShell::restore`] switches them back on.

use cgp_env::tactile::contact_force_world;
use cgp_env::{BodyId, EqualityId, Sim, SimError};
use nalgebra::{UnitQuaternion, Vector3};

use crate::objects::FreeBody;

/// Number of fragments of the egg.
pub const FRAGMENTS: usize = 8;

/// The strongest contact load on the egg at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Load {
    /// Magnitude of the total contact force one other body applies to the egg, N.
    pub force_n: f64,
    /// That body.
    pub body: BodyId,
}

/// The egg's fragments and welds, resolved once.
#[derive(Debug, Clone)]
pub struct EggShell {
    fragments: Vec<FreeBody>,
    welds: Vec<EqualityId>,
    /// Body index → whether it is a fragment (for contact lookups).
    is_fragment: Vec<bool>,
}

impl EggShell {
    /// Resolves `egg_frag_0..7` and the welds `egg_weld_1..7`.
    ///
    /// # Errors
    /// [`SimError::UnknownName`] naming a missing fragment body or weld.
    pub fn new(sim: &Sim) -> Result<Self, SimError> {
        let fragments = (0..FRAGMENTS)
            .map(|i| FreeBody::new(sim, &format!("egg_frag_{i}")))
            .collect::<Result<Vec<_>, _>>()?;
        let welds = (1..FRAGMENTS)
            .map(|i| sim.id::<EqualityId>(&format!("egg_weld_{i}")))
            .collect::<Result<Vec<_>, _>>()?;
        let mut is_fragment = vec![false; sim.model().body_parentid().len()];
        for f in &fragments {
            is_fragment[f.body.index()] = true;
        }
        Ok(Self {
            fragments,
            welds,
            is_fragment,
        })
    }

    /// The fragment bodies.
    pub fn bodies(&self) -> Vec<BodyId> {
        self.fragments.iter().map(|f| f.body).collect()
    }

    /// Puts the whole egg at `pos` (its centre, m, world) with orientation `quat` (egg
    /// frame: long axis x, pointy end +x), at rest.
    pub fn set_pose(&self, sim: &mut Sim, pos: Vector3<f64>, quat: UnitQuaternion<f64>) {
        for f in &self.fragments {
            f.set_pose(sim, pos, quat);
        }
    }

    /// The egg centre: the mean of the fragment frames (all equal while intact), m.
    pub fn centre(&self, sim: &Sim) -> Vector3<f64> {
        let sum: Vector3<f64> = self.fragments.iter().map(|f| f.pos(sim)).sum();
        sum / FRAGMENTS as f64
    }

    /// The orientation of fragment 0 (the egg's, while intact).
    pub fn quat(&self, sim: &Sim) -> UnitQuaternion<f64> {
        self.fragments[0].quat(sim)
    }

    /// The largest linear speed of any fragment, m/s.
    pub fn speed_mps(&self, sim: &Sim) -> f64 {
        self.fragments
            .iter()
            .map(|f| f.speed_mps(sim))
            .fold(0.0, f64::max)
    }

    /// The largest distance between two fragment frames, m (0 while intact, up to the
    /// welds' sub-millimetre give).
    pub fn spread_m(&self, sim: &Sim) -> f64 {
        let c = self.centre(sim);
        self.fragments
            .iter()
            .map(|f| (f.pos(sim) - c).norm())
            .fold(0.0, f64::max)
            * 2.0
    }

    /// Whether the welds are on.
    pub fn intact(&self, sim: &Sim) -> bool {
        let active = sim.data().eq_active();
        self.welds.iter().all(|w| active[w.index()])
    }

    /// Switches every weld off: the egg falls apart.
    pub fn break_apart(&self, sim: &mut Sim) {
        self.set_welds(sim, false);
    }

    /// Switches every weld on again (call only with the fragments posed together).
    pub fn restore(&self, sim: &mut Sim) {
        self.set_welds(sim, true);
    }

    fn set_welds(&self, sim: &mut Sim, on: bool) {
        let active = sim.data_mut().eq_active_mut();
        for w in &self.welds {
            active[w.index()] = on;
        }
    }

    /// Whether any fragment touches any of `bodies` (penetrating contact).
    pub fn touches(&self, sim: &Sim, bodies: &[BodyId]) -> bool {
        crate::objects::touching(sim, &self.bodies(), bodies)
    }

    /// The contact load on the egg from every other body now: per body, the magnitude of
    /// the vector sum of the contact forces it applies to any fragment. Summing per body
    /// makes a fingertip pressing on a seam between fragments count once, with its whole
    /// force.
    pub fn loads(&self, sim: &Sim) -> Vec<Load> {
        let model = sim.model();
        let body_of = |g: i32| {
            usize::try_from(g)
                .ok()
                .and_then(|g| usize::try_from(model.geom_bodyid()[g]).ok())
        };
        let mut per_body: Vec<(usize, Vector3<f64>)> = Vec::new();
        for (i, c) in sim.data().contact().iter().enumerate() {
            let (Some(b1), Some(b2)) = (body_of(c.geom1), body_of(c.geom2)) else {
                continue;
            };
            let (f1, f2) = (self.is_fragment[b1], self.is_fragment[b2]);
            if f1 == f2 {
                continue;
            }
            // the world-frame force acts on geom2; the egg receives +f as geom2, -f as geom1
            let (other, sign) = if f2 { (b1, 1.0) } else { (b2, -1.0) };
            let f = contact_force_world(sim, i) * sign;
            match per_body.iter_mut().find(|(b, _)| *b == other) {
                Some((_, total)) => *total += f,
                None => per_body.push((other, f)),
            }
        }
        per_body
            .into_iter()
            .map(|(b, f)| Load {
                force_n: f.norm(),
                body: BodyId::from(b),
            })
            .collect()
    }

    /// The squeeze on the shell now, N: S = (Σ_i |f_i| − |Σ_i f_i|) / 2 over every contact
    /// force f_i another body applies to any fragment. It is the compressive part of the
    /// load: a plate force F of a two-plate compression test gives S = F (the figure
    /// published breaking forces are quoted in), forces that push the egg one way
    /// (resting on the table, a single-sided impact, a fingertip over a seam that makes
    /// two parallel contacts) give S = 0, and a power grasp spread over many phalanges
    /// counts every contact.
    pub fn squeeze_n(&self, sim: &Sim) -> f64 {
        let model = sim.model();
        let body_of = |g: i32| {
            usize::try_from(g)
                .ok()
                .and_then(|g| usize::try_from(model.geom_bodyid()[g]).ok())
        };
        let (mut sum_abs, mut net) = (0.0, Vector3::zeros());
        for (i, c) in sim.data().contact().iter().enumerate() {
            let (Some(b1), Some(b2)) = (body_of(c.geom1), body_of(c.geom2)) else {
                continue;
            };
            if self.is_fragment[b1] == self.is_fragment[b2] {
                continue;
            }
            let f = contact_force_world(sim, i);
            sum_abs += f.norm();
            net += if self.is_fragment[b2] { f } else { -f };
        }
        ((sum_abs - net.norm()) / 2.0).max(0.0)
    }

    /// The strongest of [`EggShell::loads`] (`None` without contacts).
    pub fn strongest_load(&self, sim: &Sim) -> Option<Load> {
        strongest(self.loads(sim))
    }
}

/// The largest load of `loads`.
pub fn strongest(loads: impl IntoIterator<Item = Load>) -> Option<Load> {
    loads
        .into_iter()
        .max_by(|a, b| a.force_n.total_cmp(&b.force_n))
}
