//! Geometry queries against the shapes MuJoCo itself collides: a ray cast to the surface
//! of one geom or one flex, for every geom type the models use.
//!
//! **Why MuJoCo's queries and not parry3d.** Both sensors ask one question many times:
//! "along this ray, where is the surface of the thing I touch?". MuJoCo answers it with
//! `mju_rayGeom` (every primitive: plane, sphere, capsule, ellipsoid, cylinder, box),
//! `mj_rayMesh` (meshes, through the mesh's BVH), `mj_rayHfield` and `mj_rayFlex` (a
//! flex's elements, on the vertex positions of this step). These read the same sizes,
//! poses and deformed vertices the collider uses, so a taxel's or a gel pixel's contact
//! surface is exactly the one that produced the contact force, with no copy of the
//! geometry to keep in sync, and the deforming flex needs no rebuilt BVH each step, as a
//! parry3d trimesh copy of it would. Measured with `cgp bench sensors` (2-core CPU): a ray
//! costs 52 ns against a finger capsule, 32 ns against the palm box, 0.68 µs against an
//! egg shell fragment (mesh) and 2.4 µs against the dish-wipe sponge (flex). Agreement with the collider is tested: the gap a ray finds
//! between two overlapping primitives is MuJoCo's own contact distance (query tests).
//!
//! A ray that starts inside a convex shape reports where it leaves it, which is what the
//! sensors want: they cast from outside the skin towards the sensor, and the first
//! surface crossed is the touching surface even when the shape overlaps the start point.

use mujoco_rs::mujoco_c::{mj_rayFlex, mj_rayHfield, mj_rayMesh, mju_rayGeom};
use mujoco_rs::prelude::MjtGeomBase as G;
use nalgebra::Vector3;

use crate::sim::Sim;

/// What of a flex a ray meets: its vertex spheres (radius `flex_radius`) and its faces.
/// Its edges as capsules would close the gaps between the vertex spheres along the
/// edges, but cost 9× as much (measured on the dish-wipe sponge: 0.36 µs for the vertices,
/// 2.9 µs with the faces, 25 µs with the edges too), and the faces already cover them.
const FLEX_VERTICES: bool = true;
const FLEX_EDGES: bool = false;
const FLEX_FACES: bool = true;

/// One side of a contact: a geom or a flex.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Surface {
    /// A geom id.
    Geom(usize),
    /// A flex id.
    Flex(usize),
}

impl Surface {
    /// The two sides of a MuJoCo contact, from its `geom` and `flex` fields.
    pub fn of_contact(geom: [i32; 2], flex: [i32; 2]) -> [Option<Self>; 2] {
        [0, 1].map(|s| {
            usize::try_from(geom[s])
                .ok()
                .map(Self::Geom)
                .or_else(|| usize::try_from(flex[s]).ok().map(Self::Flex))
        })
    }
}

/// What a ray cast found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hit {
    /// The surface lies at this distance along the ray, m.
    At(f64),
    /// The ray misses the surface.
    Miss,
    /// MuJoCo has no ray query for this geom type (SDF plugins); reported, never dropped.
    Unsupported,
}

/// Casts the ray `origin + t · dir` (`dir` a unit vector, world frame) at `surface` in
/// its current pose (and, for a flex, its current vertex positions).
pub fn ray(sim: &Sim, surface: Surface, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Hit {
    let model = sim.model();
    let data = sim.data();
    let (pnt, vec): ([f64; 3], [f64; 3]) = ((*origin).into(), (*dir).into());
    let mut normal = [0.0; 3];
    let t = match surface {
        Surface::Geom(g) => {
            let gtype = model.geom_type()[g];
            let id = g as i32;
            match gtype {
                G::mjGEOM_PLANE
                | G::mjGEOM_SPHERE
                | G::mjGEOM_CAPSULE
                | G::mjGEOM_ELLIPSOID
                | G::mjGEOM_CYLINDER
                | G::mjGEOM_BOX => {
                    let pos = data.geom_xpos()[g];
                    let mat = data.geom_xmat()[g];
                    let size = model.geom_size()[g];
                    // SAFETY: all pointers are to live 3/9-element arrays on this stack
                    // frame; the geom type is one mju_rayGeom handles.
                    unsafe { mju_rayGeom(&pos, &mat, &size, &pnt, &vec, gtype as i32, &mut normal) }
                }
                // SAFETY (both): the geom id is in range for this model, the data belongs
                // to it and its kinematics are current; the vectors are live 3-arrays.
                G::mjGEOM_MESH => unsafe {
                    mj_rayMesh(model.ffi(), data.ffi(), id, &pnt, &vec, &mut normal)
                },
                G::mjGEOM_HFIELD => unsafe {
                    mj_rayHfield(model.ffi(), data.ffi(), id, &pnt, &vec, &mut normal)
                },
                _ => return Hit::Unsupported,
            }
        }
        Surface::Flex(f) => {
            let mut vert = -1;
            // SAFETY: the flex id is in range for this model; flex vertex positions
            // (`flexvert_xpos`) are current after the step; the out-pointers are live.
            unsafe {
                mj_rayFlex(
                    model.ffi(),
                    data.ffi(),
                    0,
                    FLEX_VERTICES,
                    FLEX_EDGES,
                    FLEX_FACES,
                    false,
                    f as i32,
                    &pnt,
                    &vec,
                    &mut vert,
                    &mut normal,
                )
            }
        }
    };
    if t >= 0.0 && t.is_finite() {
        Hit::At(t)
    } else {
        Hit::Miss
    }
}

/// The signed gap (m) between a point `p` on a sensor's surface with outward normal `n`
/// and `surface`, measured along the normal: positive when the surface lies outside,
/// negative when it overlaps the sensor by that much. The ray starts `reach_m` out along
/// `n` and runs back towards `p`; a surface not crossed within `reach_m + inside_m` gives
/// `None` (too far, or overlapping deeper than `inside_m`).
pub fn normal_gap(
    sim: &Sim,
    surface: Surface,
    p: &Vector3<f64>,
    n: &Vector3<f64>,
    reach_m: f64,
    inside_m: f64,
) -> Result<Option<f64>, Unsupported> {
    let origin = p + n * reach_m;
    match ray(sim, surface, &origin, &(-n)) {
        Hit::At(t) if t <= reach_m + inside_m => Ok(Some(reach_m - t)),
        Hit::At(_) | Hit::Miss => Ok(None),
        Hit::Unsupported => Err(Unsupported),
    }
}

/// Whether MuJoCo has a ray query for `surface` (every geom type but SDF plugins).
pub fn supported(sim: &Sim, surface: Surface) -> bool {
    match surface {
        Surface::Geom(g) => !matches!(sim.model().geom_type()[g], G::mjGEOM_SDF),
        Surface::Flex(_) => true,
    }
}

/// A box around a surface in world coordinates, inflated by `margin_m`: a point outside
/// it lies farther than `margin_m` from the surface, so no ray needs to be cast for it.
/// Geoms use their bounding sphere (`geom_rbound`; planes are unbounded), a flex the box
/// around its vertices grown by its radius.
#[derive(Debug, Clone, Copy)]
pub struct Bound {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
}

impl Bound {
    /// The bound of `surface` at the current state.
    pub fn of(sim: &Sim, surface: Surface, margin_m: f64) -> Self {
        let model = sim.model();
        let data = sim.data();
        let unbounded = Self {
            lo: Vector3::repeat(f64::NEG_INFINITY),
            hi: Vector3::repeat(f64::INFINITY),
        };
        match surface {
            Surface::Geom(g) => {
                let r = model.geom_rbound()[g];
                if model.geom_type()[g] == G::mjGEOM_PLANE || r <= 0.0 {
                    return unbounded;
                }
                let c = Vector3::from(data.geom_xpos()[g]);
                let e = Vector3::repeat(r + margin_m);
                Self {
                    lo: c - e,
                    hi: c + e,
                }
            }
            Surface::Flex(f) => {
                let (adr, n) = (
                    model.flex_vertadr()[f] as usize,
                    model.flex_vertnum()[f] as usize,
                );
                let verts = &data.flexvert_xpos()[adr..adr + n];
                let mut lo = Vector3::repeat(f64::INFINITY);
                let mut hi = Vector3::repeat(f64::NEG_INFINITY);
                for v in verts {
                    let v = Vector3::from(*v);
                    lo = lo.inf(&v);
                    hi = hi.sup(&v);
                }
                let e = Vector3::repeat(model.flex_radius()[f] + margin_m);
                if n == 0 {
                    return unbounded;
                }
                Self {
                    lo: lo - e,
                    hi: hi + e,
                }
            }
        }
    }

    /// Whether `p` lies inside the bound.
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|k| p[k] >= self.lo[k] && p[k] <= self.hi[k])
    }
}

/// A geom type without a MuJoCo ray query.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unsupported;

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<mujoco><asset><mesh name="tet" vertex="0 0 0  0.02 0 0  0 0.02 0  0 0 0.02"/></asset>
      <worldbody>
        <geom name="s" type="sphere" size="0.01" pos="0 0 0"/>
        <geom name="b" type="box" size="0.01 0.02 0.03" pos="1 0 0"/>
        <geom name="m" type="mesh" mesh="tet" pos="2 0 0"/>
      </worldbody></mujoco>"#;

    /// The gap a ray finds from one shape's surface to an overlapping one, along the
    /// contact normal at the deepest point, is MuJoCo's own contact distance.
    #[test]
    fn the_ray_gap_agrees_with_mujocos_contact_distance() {
        let xml = r#"<mujoco><asset><mesh name="cube" vertex="-0.01 -0.01 -0.01 0.01 -0.01 -0.01 -0.01 0.01 -0.01 0.01 0.01 -0.01 -0.01 -0.01 0.01 0.01 -0.01 0.01 -0.01 0.01 0.01 0.01 0.01 0.01"/></asset>
          <worldbody>
            <geom name="floor_box" type="box" size="0.05 0.05 0.02"/>
            <body pos="0 0 0.028"><freejoint/><geom name="ball" type="sphere" size="0.01"/></body>
            <body pos="0.03 0 0.0285"><freejoint/><geom name="cube" type="mesh" mesh="cube"/></body>
          </worldbody></mujoco>"#;
        let sim = Sim::from_xml_str(xml).expect("scene");
        let floor = sim.geom_id("floor_box").expect("geom").index();
        let mut checked = 0;
        for (i, c) in sim.data().contact().iter().enumerate() {
            let other = if c.geom1 as usize == floor {
                c.geom2
            } else {
                c.geom1
            } as usize;
            // The floor's surface point under the contact, and its outward normal (+z).
            let n = Vector3::z();
            let p = Vector3::new(c.pos[0], c.pos[1], 0.02);
            let gap = normal_gap(&sim, Surface::Geom(other), &p, &n, 0.01, 0.01)
                .expect("supported")
                .expect("in reach");
            assert!(
                (gap - c.dist).abs() < 1e-6,
                "contact {i}: ray gap {gap} vs MuJoCo's distance {}",
                c.dist
            );
            checked += 1;
        }
        assert!(
            checked >= 2,
            "both shapes touch the box ({checked} contacts)"
        );
    }

    #[test]
    fn rays_hit_primitives_and_meshes_where_the_surface_is() {
        let sim = Sim::from_xml_str(XML).expect("scene");
        let down = Vector3::new(0.0, 0.0, -1.0);
        let at = |g: &str, o: [f64; 3]| {
            let id = sim.geom_id(g).expect("geom").index();
            ray(&sim, Surface::Geom(id), &Vector3::from(o), &down)
        };
        assert!(matches!(at("s", [0.0, 0.0, 0.05]), Hit::At(t) if (t - 0.04).abs() < 1e-12));
        // From inside, the ray reports where it leaves the shape.
        assert!(matches!(at("s", [0.0, 0.0, 0.005]), Hit::At(t) if (t - 0.015).abs() < 1e-12));
        assert!(matches!(at("b", [1.0, 0.0, 0.1]), Hit::At(t) if (t - 0.07).abs() < 1e-12));
        assert_eq!(at("b", [1.5, 0.0, 0.1]), Hit::Miss);
        // The tetrahedron's slanted face x + y + z = 0.02 (mesh frame at its centroid
        // offset is compiled away, so compare with the box-independent plane).
        let m = sim.geom_id("m").expect("geom").index();
        let hit = ray(
            &sim,
            Surface::Geom(m),
            &Vector3::new(2.002, 0.002, 0.1),
            &down,
        );
        let Hit::At(t) = hit else {
            panic!("mesh ray missed: {hit:?}")
        };
        assert!((0.1 - t - 0.016).abs() < 1e-9, "hit z = {}", 0.1 - t);
        let gap = normal_gap(
            &sim,
            Surface::Geom(m),
            &Vector3::new(2.002, 0.002, 0.02),
            &Vector3::z(),
            0.01,
            0.01,
        )
        .expect("supported")
        .expect("in reach");
        assert!((gap + 0.004).abs() < 1e-9, "gap {gap}");
    }
}
