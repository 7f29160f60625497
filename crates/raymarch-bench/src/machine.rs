//! The machine a benchmark ran on: CPU, cores, OS, commit and date.

use serde::{Deserialize, Serialize};
use std::process::Command;
use std::time::{SystemTime, UNIX_EPOCH};

/// Where and when the benchmark ran.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// CPU model (`model name` in /proc/cpuinfo), or "unknown".
    pub cpu: String,
    /// Logical cores the process may use.
    pub logical_cores: usize,
    /// Operating system: distribution, kernel and architecture.
    pub os: String,
    /// `git rev-parse --short HEAD` in the working directory, or "unknown".
    pub git_commit: String,
    /// Start of the run, UTC, RFC 3339.
    pub date: String,
    /// The command line as it was typed (arguments shell-quoted).
    pub command: String,
    /// `release` or `debug`: how raymarch-bench itself was built.
    pub build: String,
    /// The 1, 5 and 15 minute load averages (/proc/loadavg) at the start:
    /// other work on the machine makes the times noisy.
    #[serde(default)]
    pub load_average: String,
}

impl Machine {
    /// Describes this machine now, for a run started by `command`.
    pub fn detect(command: &str) -> Machine {
        Machine {
            cpu: cpu_model(),
            logical_cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            os: os(),
            git_commit: git_commit(),
            date: rfc3339_utc(SystemTime::now()),
            command: command.to_string(),
            build: if cfg!(debug_assertions) { "debug" } else { "release" }.into(),
            load_average: load_average(),
        }
    }
}

/// The CPU model from /proc/cpuinfo (`model name`, else `Hardware`, else `unknown`).
pub fn cpu_model() -> String {
    let text = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    for key in ["model name", "Hardware", "cpu model"] {
        let found = text.lines().find_map(|l| {
            let (k, v) = l.split_once(':')?;
            (k.trim() == key && !v.trim().is_empty()).then(|| v.trim().to_string())
        });
        if let Some(v) = found {
            return v;
        }
    }
    "unknown".into()
}

/// The first three fields of /proc/loadavg, or "unknown".
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

fn os() -> String {
    let pretty = std::fs::read_to_string("/etc/os-release").ok().and_then(|t| {
        t.lines()
            .find_map(|l| l.strip_prefix("PRETTY_NAME=").map(|v| v.trim_matches('"').to_string()))
    });
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .ok()
        .map(|s| s.trim().to_string());
    let mut s = pretty.unwrap_or_else(|| std::env::consts::OS.to_string());
    if let Some(k) = kernel {
        s.push_str(&format!(", kernel {k}"));
    }
    s.push_str(&format!(", {}", std::env::consts::ARCH));
    s
}

/// `git rev-parse --short HEAD`, or "unknown" when git or the repository is missing.
pub fn git_commit() -> String {
    Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// `t` as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn rfc3339_utc(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant, "chrono-compatible low-level date algorithms").
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Joins arguments into one line a POSIX shell would split back the same way.
pub fn shell_join<I, S>(args: I) -> String
where
    I: IntoIterator<Item = S>,
    S: AsRef<str>,
{
    args.into_iter()
        .map(|a| {
            let a = a.as_ref();
            let plain = !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c));
            if plain {
                a.to_string()
            } else {
                format!("'{}'", a.replace('\'', r"'\''"))
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn dates_are_rfc3339() {
        assert_eq!(rfc3339_utc(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        let t = UNIX_EPOCH + Duration::from_secs(951_782_400 + 3661); // 2000-02-29 01:01:01
        assert_eq!(rfc3339_utc(t), "2000-02-29T01:01:01Z");
        let t = UNIX_EPOCH + Duration::from_secs(1_767_225_599); // last second of 2025
        assert_eq!(rfc3339_utc(t), "2025-12-31T23:59:59Z");
    }

    #[test]
    fn shell_join_quotes_what_needs_it() {
        assert_eq!(
            shell_join(["raymarch", "bench", "--out", "a b", "it's"]),
            r"raymarch bench --out 'a b' 'it'\''s'"
        );
    }

    #[test]
    fn machine_has_cores_and_a_date() {
        let m = Machine::detect("x");
        assert!(m.logical_cores >= 1);
        assert_eq!(m.date.len(), 20);
        assert!(!m.cpu.is_empty() && !m.git_commit.is_empty());
    }
}
