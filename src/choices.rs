//! The values `--task`, `--method`, `--robot` and `--device` accept, generated from the
//! registries (`cgp_tasks::TASKS`, `cgp_policy::methods::METHODS`, `cgp_env::robot::ROBOTS`,
//! `cgp_policy::backend::available_devices`), so that `--help`, shell completions and the
//! usage errors list them and can never drift from what the code accepts.

use clap::builder::{PossibleValue, PossibleValuesParser};

fn parser(values: impl IntoIterator<Item = PossibleValue>) -> PossibleValuesParser {
    PossibleValuesParser::new(values)
}

/// Every registered task, with its robot as help.
pub fn task() -> PossibleValuesParser {
    parser(
        cgp_tasks::TASKS
            .iter()
            .map(|t| PossibleValue::new(t.name).help(t.robot)),
    )
}

/// Every method (`cgp`, `dp-vt`, `dp-vm`).
pub fn method() -> PossibleValuesParser {
    parser(
        cgp_policy::methods::METHODS
            .iter()
            .map(|m| PossibleValue::new(m.name())),
    )
}

/// Every registered robot, with its arm and hand as help.
pub fn robot() -> PossibleValuesParser {
    parser(
        cgp_env::robot::ROBOTS
            .iter()
            .map(|r| PossibleValue::new(r.name).help(r.hand)),
    )
}

/// The burn devices this build has (`cpu` is an alias of `flex`).
pub fn device() -> PossibleValuesParser {
    parser(
        cgp_policy::backend::available_devices()
            .into_iter()
            .map(|d| {
                let v = PossibleValue::new(d);
                if d == "flex" { v.alias("cpu") } else { v }
            }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each parser lists exactly its registry.
    #[test]
    fn the_choices_are_the_registries() {
        let names = |p: PossibleValuesParser| -> Vec<String> {
            use clap::builder::TypedValueParser;
            p.possible_values()
                .expect("values")
                .map(|v| v.get_name().to_owned())
                .collect()
        };
        assert_eq!(names(task()), cgp_tasks::task_names());
        assert_eq!(names(method()), ["cgp", "dp-vt", "dp-vm"]);
        assert_eq!(
            names(robot()),
            cgp_env::robot::ROBOTS
                .iter()
                .map(|r| r.name)
                .collect::<Vec<_>>()
        );
        assert_eq!(names(device()), cgp_policy::backend::available_devices());
    }

    /// The built-in profiles' per-task settings name registered tasks only (a typo would
    /// silently fall back to the default).
    #[test]
    fn per_task_profile_settings_name_registered_tasks() {
        let tasks = cgp_tasks::task_names();
        for name in cgp_policy::profile::BUILTIN_PROFILES {
            let p = cgp_policy::profile::Profile::builtin(name).expect("valid");
            for vae in [&p.tactile_array_vae, &p.digit_vae] {
                for task in vae.kl_weight_by_task.keys() {
                    assert!(
                        tasks.contains(&task.as_str()),
                        "{name}: {task} is not a task"
                    );
                }
            }
        }
    }
}
