//! The paper's success table (Table I of *Contact-Grounded Policy*), kept to print beside
//! ours and never mixed into it: the simulated columns come from the paper's FEM
//! simulator (mean over the last 5 checkpoints, 250 rollouts), the real ones from real
//! robots (15 consecutive rollouts). Our MuJoCo tasks map onto its columns as below; jar
//! opening and the Allegro box flip are real-robot tasks in the paper and simulated here.

/// One column of the paper's table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperColumn {
    /// The paper's column heading.
    pub heading: &'static str,
    /// Our task that re-creates it.
    pub task: &'static str,
    /// `FEM simulator` or `real robot`.
    pub setting: &'static str,
    /// Demonstrations the paper trained on.
    pub demos: usize,
    /// Success rates, %, in the order CGP, visuotactile DP, visuomotor DP.
    pub rates_pct: [f64; 3],
}

/// Table I, column by column.
pub const PAPER_TABLE: [PaperColumn; 5] = [
    PaperColumn {
        heading: "In-Hand Box Flipping",
        task: "box-flip",
        setting: "FEM simulator",
        demos: 60,
        rates_pct: [66.0, 58.0, 53.2],
    },
    PaperColumn {
        heading: "Fragile Egg Grasping",
        task: "egg",
        setting: "FEM simulator",
        demos: 100,
        rates_pct: [74.8, 70.0, 53.2],
    },
    PaperColumn {
        heading: "Dish Wiping",
        task: "dish-wipe",
        setting: "FEM simulator",
        demos: 100,
        rates_pct: [58.4, 43.6, 42.4],
    },
    PaperColumn {
        heading: "Jar Opening",
        task: "jar-open",
        setting: "real robot",
        demos: 45,
        rates_pct: [93.3, 66.7, 73.3],
    },
    PaperColumn {
        heading: "Real In-Hand Box Flipping",
        task: "box-flip-allegro",
        setting: "real robot",
        demos: 90,
        rates_pct: [80.0, 60.0, 60.0],
    },
];

#[cfg(test)]
mod tests {
    use super::PAPER_TABLE;

    #[test]
    fn every_paper_column_names_a_registered_task() {
        let tasks = cgp_tasks::task_names();
        for c in PAPER_TABLE {
            assert!(tasks.contains(&c.task), "{} is not a task", c.task);
        }
    }
}
