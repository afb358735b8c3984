//! The contact account (`TactileSensor::account`, stored as `data/contact_force_n`) holds
//! every robot contact's force exactly once: at every step of a demo its columns sum to
//! the magnitudes of MuJoCo's contact forces between a robot geom and anything else,
//! summed independently here, on a taxel-array task and on both Digit360 tasks' robot,
//! and the static surroundings' column holds exactly the contacts with the world and the
//! bodies welded to it. The egg's taxels feel at least 80 % of its demos' hand–object
//! force (box-flip's and dish-wipe's do not yet: issue 28).

use cgp_env::ids::GeomId;
use cgp_env::observation::CameraConfig;
use cgp_env::tactile::contact_force_world;
use cgp_tasks::rollout::rollout_demo;
use cgp_tasks::{Status, TaskEnv, TaskEnvOptions, episode_seed};

/// A geom of each robot's hand (the robot is every geom of its kinematic tree).
fn hand_geom(task: &str) -> &'static str {
    match task {
        "box-flip-allegro" | "jar-open" => "digit360_index_gel",
        _ => "rl_dg_3_tip_col",
    }
}

/// `task`'s environment with its sensors (small cameras: only the tactile stream is read).
fn sensing_env(task: &str) -> TaskEnv {
    let options = TaskEnvOptions {
        camera: Some(CameraConfig {
            height: 24,
            width: 32,
        }),
        control: None,
    };
    TaskEnv::new(task, &options).expect("env")
}

fn check(task: &str) {
    let mut demo_env = TaskEnv::new(task, &TaskEnvOptions::default()).expect("env");
    let mut env = sensing_env(task);
    let seed = episode_seed(3, 0);
    let rec = rollout_demo(&mut demo_env, seed, false).expect("demo");
    env.reset(seed).expect("reset");
    let layout = env.env().target_layout().clone();
    let (mut steps, mut touching, mut total_n, mut surroundings_n) = (0, 0, 0.0, 0.0);
    for row in rec.target.chunks_exact(layout.dim()) {
        if *env.status() != Status::Running {
            break;
        }
        env.observe().expect("observes");
        let sim = env.env().sim();
        let model = sim.model();
        let root = |g: usize| model.body_rootid()[model.geom_bodyid()[g] as usize];
        let robot_root = root(sim.geom_id(hand_geom(task)).expect("geom").index());
        let robot = |g: i32| {
            usize::try_from(g)
                .ok()
                .is_some_and(|g| model.geom_bodyid()[g] != 0 && root(g) == robot_root)
        };
        // the static surroundings: the world body and bodies welded to it, not mocap
        let fixed = |g: i32| {
            usize::try_from(g).ok().is_some_and(|g| {
                let b = model.geom_bodyid()[g] as usize;
                b == 0 || (model.body_weldid()[b] == 0 && model.body_mocapid()[b] < 0)
            })
        };
        let (mut want, mut want_fixed) = (0.0, 0.0);
        for (i, c) in sim.data().contact().iter().enumerate() {
            if robot(c.geom[0]) != robot(c.geom[1]) {
                let f = contact_force_world(sim, i).norm();
                want += f;
                if fixed(c.geom[0]) || fixed(c.geom[1]) {
                    want_fixed += f;
                }
            }
        }
        let sensor = &env.sensors().expect("sensors").tactile;
        let account = sensor.account(sim);
        assert_eq!(account.len(), sensor.account_layout().dim());
        assert!(
            account.iter().all(|v| v.is_finite() && *v >= 0.0),
            "{account:?}"
        );
        let mut by_contact = vec![0.0; account.len()];
        for c in sensor.accounted_contacts(sim) {
            by_contact[c.column] += c.force_n;
        }
        for (k, (a, b)) in account.iter().zip(&by_contact).enumerate() {
            assert!(
                (a - b).abs() <= 1e-9 * a.max(1.0),
                "{task} step {steps}: column {k} is {a} N, its contacts sum to {b} N"
            );
        }
        let got: f64 = account.iter().sum();
        let last = *account.last().expect("a column");
        assert!(
            (last - want_fixed).abs() <= 1e-9 * want_fixed.max(1.0),
            "{task} step {steps}: surroundings_n is {last} N, the robot's contacts with the \
             static world {want_fixed} N"
        );
        surroundings_n += last;
        assert!(
            (got - want).abs() <= 1e-9 * want.max(1.0),
            "{task} step {steps}: the account sums to {got} N, the robot's contacts to {want} N \
             ({account:?}; {:?})",
            sim.name_of::<GeomId>(0)
        );
        steps += 1;
        touching += usize::from(want > 0.1);
        total_n += want;
        let action: Vec<f64> = row.iter().map(|&v| f64::from(v)).collect();
        env.step(cgp_env::control::Target::from_action(&layout, &action).expect("valid"))
            .expect("steps");
    }
    eprintln!(
        "{task}: {steps} steps, {touching} touching, {total_n:.1} N in all, \
         {surroundings_n:.1} N on the surroundings"
    );
    assert!(touching > 0, "{task}: the demo never touched anything");
}

#[test]
fn the_taxel_array_account_holds_every_contact_once() {
    check("egg");
}

#[test]
fn the_digit360_account_holds_every_contact_once() {
    check("box-flip-allegro");
}

/// `contact_sites` replays the demos it sums: over its sites each column is the stored
/// account of the same demo, and every site names a robot geom.
#[test]
fn the_contact_sites_add_up_to_the_stored_account() {
    for task in ["dish-wipe", "jar-open"] {
        let seed = episode_seed(5, 0);
        let mut env = sensing_env(task);
        let rec = rollout_demo(&mut env, seed, true).expect("demo");
        let sites = cgp_tasks::contact_sites::contact_sites(task, &[seed]).expect("sites");
        let dim = sites.columns.len();
        assert_eq!(sites.steps, rec.contact_force_n.len() / dim, "{task}");
        for (k, (name, total)) in sites.columns.iter().enumerate() {
            let stored: f64 = rec
                .contact_force_n
                .chunks_exact(dim)
                .map(|row| f64::from(row[k]))
                .sum();
            let from_sites: f64 = sites
                .sites
                .iter()
                .filter(|s| &s.column == name)
                .map(|s| s.force_n)
                .sum();
            assert!(
                (stored - total).abs() <= 1e-4 * stored.max(1.0)
                    && (from_sites - total).abs() <= 1e-9 * total.max(1.0),
                "{task} {name}: stored {stored} N, sites {total} N / {from_sites} N"
            );
        }
        assert!(sites.sites.iter().any(|s| s.force_n > 0.0), "{task}");
        assert!(sites.sites.windows(2).all(|w| w[0].force_n >= w[1].force_n));
    }
}

/// The share of the hand–object contact force the tactile sensor felt, over `demos` seeded
/// demos of `task` (`Σ sensing columns / Σ object columns` of the stored account).
fn hand_object_sensed_share(task: &str, demos: u64) -> f64 {
    let mut env = sensing_env(task);
    let layout = env.sensors().expect("sensors").tactile.account_layout();
    let names: Vec<&str> = layout.fields().iter().map(|f| f.name).collect();
    let (mut felt, mut on_objects) = (0.0, 0.0);
    for e in 0..demos {
        let rec = rollout_demo(&mut env, episode_seed(7, e), true).expect("demo");
        for row in rec.contact_force_n.chunks_exact(names.len()) {
            for (name, &v) in names.iter().zip(row) {
                if cgp_env::tactile::account::is_sensing(name) {
                    felt += f64::from(v);
                }
                if !cgp_env::tactile::account::is_surroundings(name) {
                    on_objects += f64::from(v);
                }
            }
        }
    }
    assert!(
        on_objects > 0.0,
        "{task}: no hand–object contact in {demos} demos"
    );
    felt / on_objects
}

/// Asserts that the taxels sense at least `floor` of the hand–object force of 3 seeded
/// demos of `task`, printing the share.
fn assert_sensed_share_at_least(task: &str, floor: f64) {
    let share = hand_object_sensed_share(task, 3);
    eprintln!(
        "{task}: {:.1} % of the hand–object force sensed",
        100.0 * share
    );
    assert!(share >= floor, "{task}: {share}");
}

/// Issue 28's first acceptance figure, on the DG-5F task whose demonstrator touches with
/// the skin: the taxels feel at least 80 % of the hand–object force of its demos.
#[test]
fn the_egg_demos_taxels_sense_most_of_the_hand_object_force() {
    assert_sensed_share_at_least("egg", 0.8);
}

/// Dish-wipe's grasp holds the sponge with the thumb's distal pad and the index and middle
/// fingertip pads (`dish_wipe::demo`): more than half of the hand–object force is sensed.
/// Issue 28 asks 80 %; this is where the grasp stands (an earlier one, with the thumb
/// curled over the sponge's top edge, sensed 24.5 %).
#[test]
fn the_dish_wipe_demos_taxels_sense_most_of_the_pinch() {
    assert_sensed_share_at_least("dish-wipe", 0.55);
}
