//! Where a task's demos put the robot's contact force, contact by contact: each demo is
//! run by the demonstrator, its stored targets are replayed in a sensing environment (the
//! same states, bit for bit: the replay rung), and at every stored step each robot
//! contact's `|f|` is summed by (robot geom, what it touched, the account's column).
//! Summed over the sites, the columns are the dataset's contact account
//! (`data/contact_force_n`); the sites say which geoms carry the unsensed rest.
//! `cgp sensors --where TASK` prints them.

use std::collections::BTreeMap;

use cgp_env::control::Target;
use cgp_env::ids::{BodyId, FlexId, GeomId};
use cgp_env::observation::CameraConfig;
use cgp_env::sim::Sim;
use cgp_env::tactile::account::Touched;
use serde::Serialize;

use crate::env::{Status, TaskEnv, TaskEnvOptions};
use crate::rollout::rollout_demo;
use crate::task::TaskError;

/// One (robot geom, touched, column) with its force summed over the demos.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactSite {
    /// The robot geom's name.
    pub robot_geom: String,
    /// What it touched: the geom's body (`body:NAME`) or the flex (`flex:NAME`).
    pub touched: String,
    /// The account column.
    pub column: String,
    /// Σ |f| over the stored steps, N.
    pub force_n: f64,
    /// Stored steps with this site in contact.
    pub steps: usize,
}

/// The sites of a task's demos.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactSites {
    /// The task.
    pub task: String,
    /// The episode seeds of the demos.
    pub episode_seeds: Vec<u64>,
    /// Stored steps in all.
    pub steps: usize,
    /// Σ |f| per account column, in the layout's order, N.
    pub columns: Vec<(String, f64)>,
    /// Every site, the largest force first.
    pub sites: Vec<ContactSite>,
}

fn geom_name(sim: &Sim, g: usize) -> String {
    sim.name_of::<GeomId>(g)
        .map_or_else(|| format!("geom {g}"), str::to_owned)
}

fn touched_name(sim: &Sim, t: Touched) -> String {
    match t {
        Touched::Geom(g) => {
            let body = sim.model().geom_bodyid()[g] as usize;
            match sim.name_of::<BodyId>(body) {
                Some(name) if body != 0 => format!("body:{name}"),
                _ if body == 0 => "body:world".to_owned(),
                _ => format!("body {body}"),
            }
        }
        Touched::Flex(f) => sim
            .name_of::<FlexId>(f)
            .map_or_else(|| format!("flex {f}"), |n| format!("flex:{n}")),
    }
}

/// Runs the demos of `task` from `episode_seeds` and sums their contacts by site.
///
/// # Errors
/// [`TaskError`] for an unknown task, a failed reset, or a sensor that fails.
pub fn contact_sites(task: &str, episode_seeds: &[u64]) -> Result<ContactSites, TaskError> {
    let mut demo_env = TaskEnv::new(task, &TaskEnvOptions::default())?;
    let options = TaskEnvOptions {
        // only the tactile stream is read
        camera: Some(CameraConfig {
            height: 24,
            width: 32,
        }),
        control: None,
    };
    let mut env = TaskEnv::new(task, &options)?;
    // built with a camera, the environment has its sensors
    let names: Vec<String> = env.sensors().map_or_else(Vec::new, |s| {
        let layout = s.tactile.account_layout();
        layout.fields().iter().map(|f| f.name.to_owned()).collect()
    });
    let mut columns = vec![0.0; names.len()];
    let mut by_site: BTreeMap<(usize, Touched, usize), (f64, usize)> = BTreeMap::new();
    let mut steps = 0;
    let mut names_of: BTreeMap<(usize, Touched), (String, String)> = BTreeMap::new();
    for &seed in episode_seeds {
        let rec = rollout_demo(&mut demo_env, seed, false)?;
        env.reset(seed)?;
        let target_layout = env.env().target_layout().clone();
        for row in rec.target.chunks_exact(target_layout.dim()) {
            if *env.status() != Status::Running {
                break;
            }
            env.observe()?;
            let sim = env.env().sim();
            let Some(sensors) = env.sensors() else { break };
            let sensor = &sensors.tactile;
            let mut seen = std::collections::BTreeSet::new();
            for c in sensor.accounted_contacts(sim) {
                columns[c.column] += c.force_n;
                let key = (c.robot_geom, c.touched, c.column);
                let entry = by_site.entry(key).or_insert((0.0, 0));
                entry.0 += c.force_n;
                if seen.insert(key) {
                    entry.1 += 1;
                }
                names_of
                    .entry((c.robot_geom, c.touched))
                    .or_insert_with(|| {
                        (geom_name(sim, c.robot_geom), touched_name(sim, c.touched))
                    });
            }
            steps += 1;
            let action: Vec<f64> = row.iter().map(|&v| f64::from(v)).collect();
            env.step(Target::from_action(&target_layout, &action)?)?;
        }
    }
    let mut sites: Vec<ContactSite> = by_site
        .into_iter()
        .map(|((g, t, col), (force_n, steps))| {
            let (robot_geom, touched) = names_of[&(g, t)].clone();
            ContactSite {
                robot_geom,
                touched,
                column: names[col].clone(),
                force_n,
                steps,
            }
        })
        .collect();
    sites.sort_by(|a, b| b.force_n.total_cmp(&a.force_n));
    Ok(ContactSites {
        task: task.to_owned(),
        episode_seeds: episode_seeds.to_vec(),
        steps,
        columns: names.into_iter().zip(columns).collect(),
        sites,
    })
}
