//! Figures read from the daemon's `/metrics` text and its log lines.

use std::collections::BTreeMap;

/// p99 of the `crane_cycle_lateness_seconds` histogram: the upper edge of its bucket, s.
pub fn lateness_p99_bucket(metrics: &str) -> Option<(String, f64)> {
    let mut buckets: Vec<(String, f64)> = Vec::new();
    for l in metrics.lines() {
        if let Some(rest) = l.strip_prefix("crane_cycle_lateness_seconds_bucket{le=\"") {
            let (le, count) = rest.split_once("\"}")?;
            buckets.push((le.to_string(), count.trim().parse().ok()?));
        }
    }
    let total = buckets.last()?.1;
    buckets
        .into_iter()
        .find(|(_, c)| *c >= 0.99 * total)
        .map(|(le, _)| (le, total))
}

/// `crane_faults_total` per (axis, code) with a non-zero count.
pub fn faults_total(metrics: &str) -> BTreeMap<String, u64> {
    metrics
        .lines()
        .filter(|l| l.starts_with("crane_faults_total{"))
        .filter_map(|l| {
            let (labels, v) = l.rsplit_once(' ')?;
            let v: u64 = v.parse().ok()?;
            (v > 0).then(|| {
                (
                    labels.trim_start_matches("crane_faults_total").to_string(),
                    v,
                )
            })
        })
        .collect()
}

/// The sum of every series of `name`.
pub fn sum_of(metrics: &str, name: &str) -> f64 {
    metrics
        .lines()
        .filter(|l| l.starts_with(name) && l[name.len()..].starts_with([' ', '{']))
        .filter_map(|l| l.rsplit_once(' ')?.1.parse::<f64>().ok())
        .sum()
}

pub fn metric(metrics: &str, name: &str) -> Option<f64> {
    metrics
        .lines()
        .find(|l| l.starts_with(name) && l[name.len()..].starts_with([' ', '{']))
        .and_then(|l| l.rsplit_once(' '))
        .and_then(|(_, v)| v.parse().ok())
}

pub fn field_of(line: &str, key: &str) -> Option<u64> {
    let rest = line.split(&format!("{key}=")).nth(1)?;
    rest.chars()
        .take_while(char::is_ascii_digit)
        .collect::<String>()
        .parse()
        .ok()
}
