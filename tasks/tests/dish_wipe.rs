//! dish-wipe: the success predicate on constructed states (clean and off the dish; dirty;
//! sponge left on the dish; dropped), seeded initial states, and the demonstrator on
//! fixed seeds.

use cgp_tasks::dish_wipe::{DishWipe, DishWipeConfig};
use cgp_tasks::{Task, TaskEnv, TaskEnvOptions, episode_seed, rollout_demo};

fn env() -> TaskEnv {
    TaskEnv::new("dish-wipe", &TaskEnvOptions::default()).expect("dish-wipe builds")
}

/// A DishWipe bound and reset in its own env (so tests can call its methods directly).
fn bound_task(seed: u64) -> (DishWipe, TaskEnv) {
    // Bind on the freshly loaded (nominal) scene, as TaskEnv does, then reset by hand.
    let mut e = env();
    let mut task = DishWipe::new(DishWipeConfig::default());
    task.bind(e.env()).expect("bind");
    e.env_mut().reset_home();
    let mut rng = cgp_tasks::seeding::stream_rng(seed, cgp_tasks::seeding::Stream::Reset);
    task.reset(e.env_mut(), &mut rng).expect("reset task");
    e.env_mut().sim_mut().forward();
    (task, e)
}

/// Lets the scene settle for `steps` physics steps with the robot holding still.
fn settle(task: &mut DishWipe, e: &mut TaskEnv, steps: usize) {
    for _ in 0..steps {
        e.env_mut().step().expect("step");
        task.after_physics_step(e.env_mut());
    }
}

/// Moves the sponge (already reset) by an offset, m.
fn move_sponge(task: &DishWipe, e: &mut TaskEnv, to_xy: [f64; 2], lift_m: f64) {
    let layout = task.layout();
    let sim = e.env_mut().sim_mut();
    let model = sim.model();
    let nflexnode = usize::try_from(model.ffi().nflexnode).unwrap_or(0);
    let bodies: Vec<usize> = (0..nflexnode)
        .map(|n| model.flex_nodebodyid()[n] as usize)
        .collect();
    let adrs: Vec<usize> = bodies
        .iter()
        .flat_map(|&b| {
            let a = model.body_jntadr()[b] as usize;
            (a..a + 3)
                .map(|j| model.jnt_qposadr()[j] as usize)
                .collect::<Vec<_>>()
        })
        .collect();
    let dx = to_xy[0] - layout.sponge[0];
    let dy = to_xy[1] - layout.sponge[1];
    let data = sim.data_mut();
    for (k, &adr) in adrs.iter().enumerate() {
        data.qpos_mut()[adr] += [dx, dy, lift_m][k % 3];
    }
    sim.forward();
}

#[test]
fn success_needs_clean_dish_and_sponge_set_aside() {
    let seed = episode_seed(0, 3);
    // Clean, sponge where it started (beside the dish, resting, not held): success.
    let (mut task, mut e) = bound_task(seed);
    settle(&mut task, &mut e, 50);
    assert!(!task.success(e.env()), "dirty at the start");
    assert!(
        task.shortfall(e.env()).starts_with("dirty"),
        "{}",
        task.shortfall(e.env())
    );
    task.clear_all(e.env_mut());
    assert!(
        task.success(e.env()),
        "clean and set aside: {}",
        task.shortfall(e.env())
    );
    assert!(task.failure(e.env()).is_none());

    // Sponge left on the dish (clean): not a success.
    let dish = task.layout().dish;
    move_sponge(&task, &mut e, [dish[0], dish[1]], 0.015);
    settle(&mut task, &mut e, 150);
    assert!(
        !task.success(e.env()),
        "sponge on the dish must not succeed: {} {:?}",
        task.metrics(e.env()),
        task.layout()
    );
    assert!(
        task.shortfall(e.env())
            .starts_with("sponge left on the dish"),
        "{}",
        task.shortfall(e.env())
    );

    // The sponge resting on the dish under its own weight clears no dirt.
    let (mut task2, mut e2) = bound_task(seed);
    let dish = task2.layout().dish;
    move_sponge(&task2, &mut e2, [dish[0], dish[1]], 0.015);
    settle(&mut task2, &mut e2, 150);
    assert!(
        task2.cleared_fraction() < 0.05,
        "resting sponge cleaned {}",
        task2.cleared_fraction()
    );
}

#[test]
fn sponge_off_the_table_is_dropped() {
    let (mut task, mut e) = bound_task(episode_seed(0, 4));
    task.clear_all(e.env_mut());
    move_sponge(&task, &mut e, [0.55, -0.6], -0.3);
    let f = task.failure(e.env()).expect("dropped");
    assert_eq!(f.kind, "dropped");
    assert!(!task.success(e.env()));
}

#[test]
fn bad_settings_are_named() {
    let cfg = DishWipeConfig {
        clean_fraction: 1.5,
        ..DishWipeConfig::default()
    };
    let err = cfg.validate().expect_err("bad fraction");
    assert!(err.to_string().contains("clean_fraction"), "{err}");
    let cfg = DishWipeConfig {
        clean_work_j: -1.0,
        ..DishWipeConfig::default()
    };
    assert!(
        cfg.validate()
            .expect_err("bad force")
            .to_string()
            .contains("clean_work_j")
    );
}

#[test]
fn seeds_give_different_initial_states_within_ranges_and_repeat() {
    let mut e = env();
    let cfg = DishWipeConfig::default();
    let mut states = Vec::new();
    for index in 0..3 {
        e.reset(episode_seed(0, index)).expect("reset");
        states.push(e.env().sim().data().qpos().to_vec());
        let m = e.task().metrics(e.env());
        let sponge = m["sponge"]
            .as_array()
            .expect("sponge")
            .iter()
            .filter_map(|v| v.as_f64())
            .collect::<Vec<_>>();
        assert!(
            sponge[0] >= cfg.sponge_x_m[0] - 1e-3 && sponge[0] <= cfg.sponge_x_m[1] + 1e-3,
            "{sponge:?}"
        );
        assert!(
            sponge[1] >= cfg.sponge_y_m[0] - 1e-3 && sponge[1] <= cfg.sponge_y_m[1] + 1e-3,
            "{sponge:?}"
        );
        let table = cgp_tasks::dish_wipe::table_top_z(e.env()).expect("table");
        assert!(
            (table - 0.75).abs() <= cfg.table_height_m + 1e-9,
            "table {table}"
        );
    }
    assert_ne!(states[0], states[1]);
    assert_ne!(states[1], states[2]);
    e.reset(episode_seed(0, 1)).expect("reset");
    let again = e.env().sim().data().qpos().to_vec();
    assert!(
        again
            .iter()
            .zip(&states[1])
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "same seed, same state"
    );
}

#[test]
fn demonstrator_succeeds_on_fixed_seeds() {
    let mut e = env();
    // Seed 7: the sponge slips out on the way to the side and the demonstrator regrasps it.
    for index in [0_u64, 2, 7] {
        let rec = rollout_demo(&mut e, episode_seed(0, index), false).expect("rollout");
        assert!(
            rec.outcome.success,
            "seed index {index}: {:?} {}",
            rec.outcome.failure, rec.outcome.metrics
        );
    }
}

/// A static press clears nothing: the sponge on the plate pushed down with 4 N (about
/// the demonstrator's press, spread over the sponge's nodes) for 1 s makes many
/// sponge–plate contacts over the threshold of the old force rule, but no sliding, so
/// no wiping work. (The demonstrator test above is the other half: a wipe at the
/// demonstrator's force clears the plate.)
#[test]
fn a_static_press_clears_nothing() {
    const PRESS_N: f64 = 4.0;
    let (mut task, mut e) = bound_task(episode_seed(0, 3));
    let dish = task.layout().dish;
    move_sponge(&task, &mut e, [dish[0], dish[1]], 0.015);
    settle(&mut task, &mut e, 150);
    let sim = e.env().sim();
    let model = sim.model();
    let nodes: Vec<usize> = (0..usize::try_from(model.ffi().nflexnode).unwrap_or(0))
        .map(|n| model.flex_nodebodyid()[n] as usize)
        .collect();
    let per_node = PRESS_N / nodes.len() as f64;
    let mut peak_n: f64 = 0.0;
    for _ in 0..500 {
        let data = e.env_mut().sim_mut().data_mut();
        for &b in &nodes {
            data.xfrc_applied_mut()[b][2] = -per_node;
        }
        e.env_mut().step().expect("step");
        task.after_physics_step(e.env_mut());
        peak_n = peak_n.max(
            task.metrics(e.env())["peak_press_n"]
                .as_f64()
                .unwrap_or(0.0),
        );
    }
    let work = task.metrics(e.env())["cell_work_j"].clone();
    eprintln!("static {PRESS_N} N press: peak contact sum {peak_n:.2} N, cell work {work}");
    assert!(peak_n > PRESS_N, "the press reaches the plate: {peak_n} N");
    assert_eq!(
        task.cleared_fraction(),
        0.0,
        "a static press cleared dirt: {work}"
    );
}
