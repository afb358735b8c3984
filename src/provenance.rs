//! Where and when a result was measured: the build's git commit, the machine and the UTC
//! date. `cgp eval` writes it beside its (reproducible) records as `provenance.json`, and
//! `cgp compare` prints it in every cell, so a table says which code on which machine made
//! each number. Wall-clock facts only: nothing reproducible depends on it.

use serde::{Deserialize, Serialize};

/// The file an eval folder keeps it in.
pub const PROVENANCE_JSON: &str = "provenance.json";

/// The commit the binary was built from (`unknown` outside a git checkout), set by build.rs.
pub const GIT_COMMIT: &str = env!("CGP_GIT_COMMIT");

/// Where and when.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    /// UTC date, `YYYY-MM-DD`.
    pub date_utc: String,
    /// The git commit of the build (short).
    pub commit: String,
    /// CPU model, logical cores, memory, and the policy device.
    pub machine: String,
    /// The cgp version.
    pub cgp_version: String,
}

impl Provenance {
    /// This process, now, with the policy on `device`.
    pub fn now(device: &str) -> Self {
        Self {
            date_utc: utc_date(std::time::SystemTime::now()),
            commit: GIT_COMMIT.to_owned(),
            machine: machine(device),
            cgp_version: env!("CARGO_PKG_VERSION").to_owned(),
        }
    }

    /// One provenance for several parts of a result (shards): the latest date, and each
    /// distinct commit and machine once, joined by " + ".
    pub fn combine(parts: &[Self]) -> Option<Self> {
        let first = parts.first()?;
        let join = |f: fn(&Self) -> &str| {
            let mut seen: Vec<&str> = Vec::new();
            for p in parts {
                if !seen.contains(&f(p)) {
                    seen.push(f(p));
                }
            }
            seen.join(" + ")
        };
        Some(Self {
            date_utc: parts.iter().map(|p| p.date_utc.clone()).max()?,
            commit: join(|p| &p.commit),
            machine: join(|p| &p.machine),
            cgp_version: first.cgp_version.clone(),
        })
    }
}

/// A burn device in a word: `flex` (the CPU backend), `cuda`, `wgpu`.
pub fn device_label(device: &burn::tensor::Device) -> String {
    let text = format!("{device:?}");
    ["Flex", "Cuda", "Wgpu"]
        .iter()
        .find(|k| text.contains(*k))
        .map_or(text.clone(), |k| k.to_lowercase())
}

/// `model, N cores, M GiB, device`, from /proc where it exists.
pub fn machine(device: &str) -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.split_whitespace().collect::<Vec<_>>().join(" "))
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_owned());
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let mem = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemTotal:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kib| kib.parse::<f64>().ok())
    });
    match mem {
        Some(kib) => format!(
            "{cpu}, {cores} cores, {:.0} GiB, {device}",
            kib / 1024.0 / 1024.0
        ),
        None => format!("{cpu}, {cores} cores, {device}"),
    }
}

/// The UTC calendar date of `t` (`1970-01-01` before the epoch).
pub fn utc_date(t: std::time::SystemTime) -> String {
    let days = t
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    let (y, m, d) = civil_from_days(days);
    format!("{y:04}-{m:02}-{d:02}")
}

/// Days since 1970-01-01 to (year, month, day) in the proleptic Gregorian calendar
/// (H. Hinnant's `civil_from_days`).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_the_calendar_ones() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        // 2026-12-24 is day 20 811
        assert_eq!(civil_from_days(20_811), (2026, 12, 24));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        let t = std::time::UNIX_EPOCH + std::time::Duration::from_secs(20_811 * 86_400 + 5);
        assert_eq!(utc_date(t), "2026-12-24");
    }

    #[test]
    fn shards_combine_into_one_line() {
        let p = |d: &str, c: &str, m: &str| Provenance {
            date_utc: d.into(),
            commit: c.into(),
            machine: m.into(),
            cgp_version: "0.1.0".into(),
        };
        let all = Provenance::combine(&[p("2026-12-20", "abc", "x"), p("2026-12-21", "abc", "y")])
            .expect("some");
        assert_eq!(all.date_utc, "2026-12-21");
        assert_eq!(all.commit, "abc");
        assert_eq!(all.machine, "x + y");
        assert!(Provenance::combine(&[]).is_none());
    }
}
