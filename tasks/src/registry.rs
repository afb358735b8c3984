//! The task registry: every task in one table ([`TASKS`]), looked up by name.

use crate::task::{TaskError, TaskSpec};

/// Every registered task, in `cgp tasks` order.
pub static TASKS: &[&TaskSpec] = &[
    // UR5e + DG-5F
    &crate::box_flip::BOX_FLIP,
    &crate::egg::EGG,
    &crate::dish_wipe::DISH_WIPE,
    // Panda + Allegro
    &crate::jar_open::JAR_OPEN,
    &crate::box_flip::BOX_FLIP_ALLEGRO,
];

/// The task called `name`.
///
/// # Errors
/// [`TaskError::UnknownTask`] listing the available names.
pub fn task_spec(name: &str) -> Result<&'static TaskSpec, TaskError> {
    TASKS
        .iter()
        .copied()
        .find(|t| t.name == name)
        .ok_or_else(|| TaskError::UnknownTask {
            name: name.to_owned(),
            available: task_names().join(", "),
        })
}

/// The registered task names, in table order.
pub fn task_names() -> Vec<&'static str> {
    TASKS.iter().map(|t| t.name).collect()
}
