//! Typed element ids. Names are resolved once, at construction, with
//! [`crate::Sim::body_id`] and friends; afterwards the hot paths index by id and a body
//! id can never be passed where a joint id is expected.

use mujoco_rs::prelude::MjtObjBase;

/// A MuJoCo element kind that has a typed id.
pub trait ElementKind {
    /// MuJoCo's object type.
    const OBJ: MjtObjBase;
    /// The lower-case kind name used in error messages (`body`, `joint`, ...).
    const NAME: &'static str;
}

macro_rules! typed_id {
    ($(#[$doc:meta] $id:ident => $obj:ident, $name:literal;)*) => {$(
        #[$doc]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub struct $id(pub(crate) usize);

        impl $id {
            /// The raw MuJoCo index.
            pub fn index(self) -> usize {
                self.0
            }
        }

        impl ElementKind for $id {
            const OBJ: MjtObjBase = MjtObjBase::$obj;
            const NAME: &'static str = $name;
        }

        impl From<usize> for $id {
            fn from(index: usize) -> Self {
                Self(index)
            }
        }
    )*};
}

typed_id! {
    /// Id of a body (`mjOBJ_BODY`).
    BodyId => mjOBJ_BODY, "body";
    /// Id of a joint (`mjOBJ_JOINT`).
    JointId => mjOBJ_JOINT, "joint";
    /// Id of a geom (`mjOBJ_GEOM`).
    GeomId => mjOBJ_GEOM, "geom";
    /// Id of a site (`mjOBJ_SITE`).
    SiteId => mjOBJ_SITE, "site";
    /// Id of an actuator (`mjOBJ_ACTUATOR`).
    ActuatorId => mjOBJ_ACTUATOR, "actuator";
    /// Id of a camera (`mjOBJ_CAMERA`).
    CameraId => mjOBJ_CAMERA, "camera";
    /// Id of a keyframe (`mjOBJ_KEY`).
    KeyframeId => mjOBJ_KEY, "keyframe";
    /// Id of an equality constraint (`mjOBJ_EQUALITY`).
    EqualityId => mjOBJ_EQUALITY, "equality";
    /// Id of a flex (`mjOBJ_FLEX`).
    FlexId => mjOBJ_FLEX, "flex";
}
