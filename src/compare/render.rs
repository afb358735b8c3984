//! The comparison as text: the Markdown report (success table, the paper's table beside
//! it, failures, contact grounding, inference time) and the CSV of its cells.

use std::fmt::Write as _;

use super::inference::InferenceRow;
use super::{Cell, Comparison, DEMONSTRATOR, PAPER_TABLE};
use crate::eval::metrics::{InOut, Mean};

/// The row heading of a method (or the demonstrator), as the paper names it.
pub fn row_label(row: &str) -> String {
    if let Some(method) = row.strip_suffix(super::TRAINING_STARTS) {
        return format!("{}, from its training demos", row_label(method));
    }
    match row {
        "cgp" => "Contact-Grounded Policy (cgp)".to_owned(),
        "dp-vt" => "Visuotactile DP (dp-vt)".to_owned(),
        "dp-vm" => "Visuomotor DP (dp-vm)".to_owned(),
        "CGP" => "Contact-Grounded Policy (CGP)".to_owned(),
        "DP-VT" => "Visuotactile DP (DP-VT)".to_owned(),
        "DP-VM" => "Visuomotor DP (DP-VM)".to_owned(),
        "CGP-S" => "Contact-Grounded Policy, object state (CGP-S)".to_owned(),
        "DP-ST" => "DP, object state + touch (DP-ST)".to_owned(),
        "DP-S" => "DP, object state (DP-S)".to_owned(),
        DEMONSTRATOR => "Scripted demonstrator (reference)".to_owned(),
        other => match other.split_once(super::DEMOS_SEP) {
            Some((base, count)) => format!("{}, {count}", row_label(base)),
            None => other.to_owned(),
        },
    }
}

/// `12.3 %`.
pub fn pct(p: f64) -> String {
    format!("{:.1} %", 100.0 * p)
}

/// The machines of the cells, in first-use order, each once (`M1`, `M2`, …).
fn machines(c: &Comparison) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for cell in &c.cells {
        if let Some(p) = &cell.provenance
            && !out.contains(&p.machine)
        {
            out.push(p.machine.clone());
        }
    }
    out
}

fn cell_text(cell: &Cell, machines: &[String]) -> String {
    let mut s = format!(
        "**{}** [{:.1}, {:.1}]<br>{}/{}, {}",
        pct(cell.rate),
        100.0 * cell.ci95[0],
        100.0 * cell.ci95[1],
        cell.successes,
        cell.episodes,
        cell.protocol
    );
    if !cell.profile.is_empty() {
        let _ = write!(s, "<br>{} profile, ", cell.profile);
        if let Some(n) = cell.demos {
            let _ = write!(s, "{n} demos, ");
        }
        let _ = write!(s, "step {}", cell.last_step);
    }
    if let Some(p) = &cell.provenance {
        let m = machines
            .iter()
            .position(|m| *m == p.machine)
            .map_or(0, |i| i + 1);
        let _ = write!(s, "<br>{} · {} · M{m}", p.date_utc, p.commit);
    } else if !cell.method_id.is_empty() {
        s.push_str("<br>(no provenance)");
    }
    s
}

fn mean(m: Option<Mean>, scale: f64, digits: usize) -> String {
    match m {
        Some(m) if m.n > 0 => format!("{:.digits$}", m.mean * scale),
        _ => "–".to_owned(),
    }
}

fn in_out(g: InOut, scale: f64, digits: usize) -> String {
    format!(
        "{} / {}",
        mean(Some(g.contact), scale, digits),
        mean(Some(g.free), scale, digits)
    )
}

/// The Markdown report.
pub fn markdown(c: &Comparison) -> String {
    let machines = machines(c);
    let mut s = String::new();
    let _ = writeln!(s, "# Success rates, measured in cgp (MuJoCo)\n");
    let _ = writeln!(
        s,
        "Each cell: the mean success rate over the evaluated checkpoints (the paper's figure), \
         the 95 % Wilson interval of all its rollouts in brackets, successes/rollouts, the \
         protocol (checkpoints × rollouts per checkpoint; the paper's is 5 × 50, fewer is \
         marked reduced; a T_a other than the paper's 8 is named), the training profile, \
         the demos it trained on (the paper's counts: {}) and the last evaluated \
         checkpoint's step, then the date (UTC), commit and machine of the eval. The \
         demonstrator row is the scripted demonstrator's success over its collection \
         attempts.\n",
        paper_demo_counts()
    );
    header(&mut s, "method", &c.tasks);
    for row in &c.rows {
        let _ = write!(s, "| {} |", row_label(row));
        for task in &c.tasks {
            let text = c
                .cell(task, row)
                .map_or("–".to_owned(), |cell| cell_text(cell, &machines));
            let _ = write!(s, " {text} |");
        }
        s.push('\n');
    }
    if !machines.is_empty() {
        s.push('\n');
        for (i, m) in machines.iter().enumerate() {
            let _ = writeln!(s, "- M{}: {m}", i + 1);
        }
    }
    paper_table(&mut s);
    failures(&mut s, c);
    grounding(&mut s, c);
    if let Some(rows) = &c.inference {
        inference(&mut s, rows);
    }
    s
}

fn header(s: &mut String, first: &str, columns: &[String]) {
    let _ = write!(s, "| {first} |");
    for t in columns {
        let _ = write!(s, " {t} |");
    }
    let _ = write!(s, "\n| --- |");
    for _ in columns {
        s.push_str(" --- |");
    }
    s.push('\n');
}

fn paper_table(s: &mut String) {
    let _ = writeln!(
        s,
        "\n## The paper's Table I, for reference (not measured here)\n\n\
         From *Contact-Grounded Policy*: the first three columns are the paper's FEM-simulator \
         figures (mean over the last 5 checkpoints, 250 rollouts), the last two its \
         real-robot figures (15 consecutive rollouts). Our simulator is rigid-body MuJoCo, so \
         these are not expected to match the table above.\n"
    );
    let headings: Vec<String> = PAPER_TABLE
        .iter()
        .map(|p| {
            format!(
                "{} ({}; {}, {} demos)",
                p.heading, p.task, p.setting, p.demos
            )
        })
        .collect();
    header(s, "method", &headings);
    for (i, row) in ["cgp", "dp-vt", "dp-vm"].iter().enumerate() {
        let _ = write!(s, "| {} |", row_label(row));
        for p in &PAPER_TABLE {
            let _ = write!(s, " {:.1} % |", p.rates_pct[i]);
        }
        s.push('\n');
    }
}

fn failures(s: &mut String, c: &Comparison) {
    let _ = writeln!(s, "\n## Failures by kind\n");
    let _ = writeln!(s, "| task | method | failures |\n| --- | --- | --- |");
    for cell in &c.cells {
        let kinds: Vec<String> = cell
            .failures
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let kinds = if kinds.is_empty() {
            "none".to_owned()
        } else {
            kinds.join(", ")
        };
        let _ = writeln!(s, "| {} | {} | {kinds} |", cell.task, cell.method);
    }
}

fn grounding(s: &mut String, c: &Comparison) {
    let _ = writeln!(
        s,
        "\n## Contact grounding\n\n\
         Predicted against observed after k executed targets (k = 1..T_a), over all rollouts \
         (CGP predicts tactile and state; every method has a target–state gap). Tactile MAE: \
         mean |‖û‖ − ‖u‖| over taxels, N, and over taxels in contact (active). Digit360: \
         latent and image MAE (images in [0, 1]). Gaps: commanded target against the state \
         it produced, in contact / free.\n"
    );
    let _ = writeln!(
        s,
        "| task | method | tactile MAE (N) | active MAE (N) | Digit latent MAE | Digit image MAE | \
         state pos err (mm) | state rot err (°) | state hand MAE (rad) | gap pos (mm) | \
         gap rot (°) | gap hand (rad) |"
    );
    let _ = writeln!(s, "|{}", " --- |".repeat(12));
    for r in &c.grounding {
        let g = &r.grounding;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.task,
            r.method,
            mean(g.tactile_mae_n, 1.0, 4),
            mean(g.tactile_active_mae_n, 1.0, 3),
            mean(g.latent_mae, 1.0, 3),
            mean(g.image_mae, 1.0, 4),
            mean(g.state_pos_err_m, 1e3, 1),
            mean(g.state_rot_err_deg, 1.0, 1),
            mean(g.state_hand_mae_rad, 1.0, 3),
            in_out(g.gap_pos_m, 1e3, 1),
            in_out(g.gap_rot_deg, 1.0, 1),
            in_out(g.gap_hand_rad, 1.0, 3),
        );
    }
}

fn inference(s: &mut String, rows: &[InferenceRow]) {
    let _ = writeln!(
        s,
        "\n## Inference time per replanning (the paper's Fig. 8), measured here\n\n\
         One replanning of each method's last evaluated checkpoint on synthetic observations \
         of its task's shapes: observation encoding, the 8-step DDIM loop, and CGP's \
         decoding and mapping; the median of the repeats, ms. Batch B is one true batch of \
         B windows (per-row time = total / B). Wall-clock: machine-dependent.\n"
    );
    let _ = writeln!(
        s,
        "| task | method | profile | batch | encode (ms) | denoise (ms) | mapping (ms) | \
         total (ms) | per row (ms) | machine |\n|{}",
        " --- |".repeat(10)
    );
    for r in rows {
        for b in &r.batches {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {} |",
                r.task,
                r.method,
                r.profile,
                b.batch,
                b.encode_ms,
                b.denoise_ms,
                b.mapping_ms,
                b.total_ms,
                b.total_ms / b.batch.max(1) as f64,
                r.machine
            );
        }
    }
}

/// A CSV field, quoted when it holds a comma, quote or newline.
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_owned()
    }
}

/// "box-flip 60, egg 100, …": each registered task's demo count in the paper.
fn paper_demo_counts() -> String {
    cgp_tasks::task_names()
        .into_iter()
        .filter_map(|t| {
            cgp_tasks::task_spec(t)
                .ok()
                .map(|spec| format!("{t} {}", spec.demo_episodes))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The CSV table: one line per cell.
pub fn csv(c: &Comparison) -> String {
    let mut s = String::from(
        "task,row,rate,ci95_low,ci95_high,successes,episodes,checkpoints,\
         episodes_per_checkpoint,protocol,reduced,profile,demos,last_step,date_utc,commit,machine,source\n",
    );
    for cell in &c.cells {
        let p = cell.provenance.as_ref();
        let cols = [
            cell.task.clone(),
            cell.method.clone(),
            format!("{:.6}", cell.rate),
            format!("{:.6}", cell.ci95[0]),
            format!("{:.6}", cell.ci95[1]),
            cell.successes.to_string(),
            cell.episodes.to_string(),
            cell.checkpoints.to_string(),
            cell.episodes_per_checkpoint.to_string(),
            cell.protocol.clone(),
            cell.reduced.to_string(),
            cell.profile.clone(),
            cell.demos.map_or(String::new(), |n| n.to_string()),
            cell.last_step.to_string(),
            p.map_or(String::new(), |p| p.date_utc.clone()),
            p.map_or(String::new(), |p| p.commit.clone()),
            p.map_or(String::new(), |p| p.machine.clone()),
            cell.source.clone(),
        ];
        let line: Vec<String> = cols.iter().map(|c| field(c)).collect();
        s.push_str(&line.join(","));
        s.push('\n');
    }
    s
}
