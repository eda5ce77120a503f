//! The configuration error: every problem found, each naming its key.

use std::fmt;

/// One problem: the dotted key (or the file) and what is wrong with it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Dotted key, e.g. `axes.trolley.v_min`; or a file path for I/O and syntax errors.
    pub key: String,
    pub message: String,
}

impl Problem {
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Problem {
            key: key.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

/// Why a configuration was refused; Display prints one line per problem.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", lines(.problems))]
pub struct ConfigError {
    /// Never empty.
    pub problems: Vec<Problem>,
}

impl ConfigError {
    pub fn single(key: impl Into<String>, message: impl Into<String>) -> Self {
        ConfigError {
            problems: vec![Problem::new(key, message)],
        }
    }

    /// True if some problem's key is `key` and its message contains `needle`.
    pub fn mentions(&self, key: &str, needle: &str) -> bool {
        self.problems
            .iter()
            .any(|p| p.key == key && p.message.contains(needle))
    }
}

fn lines(problems: &[Problem]) -> String {
    problems
        .iter()
        .map(|p| p.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

/// The problems one validation run collects: every rule pushes its
/// `key: problem` and validation goes on (the config modules share it).
pub(super) struct Problems(pub(super) Vec<Problem>);

impl Problems {
    pub(super) fn push(&mut self, key: impl Into<String>, msg: impl Into<String>) {
        self.0.push(Problem::new(key, msg));
    }
    /// An integer in `range`, or a problem.
    pub(super) fn int<T: TryFrom<i64>>(
        &mut self,
        key: &str,
        v: i64,
        range: std::ops::RangeInclusive<i64>,
    ) -> Option<T> {
        if !range.contains(&v) {
            self.push(
                key,
                format!("must be in {}..={}, got {v}", range.start(), range.end()),
            );
            return None;
        }
        T::try_from(v).ok()
    }
    /// A timeout in ms: an integer in `range` ([`Self::int`]) that must also be
    /// above `control.cycle_ms` (when that is valid), else a problem. The value is
    /// returned in range either way, as `int` does.
    pub(super) fn timeout_ms(
        &mut self,
        key: &str,
        v: i64,
        range: std::ops::RangeInclusive<i64>,
        cycle_ms: Option<u64>,
    ) -> Option<u64> {
        let t: Option<u64> = self.int(key, v, range);
        if let (Some(t), Some(cy)) = (t, cycle_ms) {
            if t <= cy {
                self.push(
                    key,
                    format!("must be above control.cycle_ms ({cy}), got {t}"),
                );
            }
        }
        t
    }
    /// `[min, max]`, finite, min < max (and min > 0 if `positive`).
    pub(super) fn limits(&mut self, key: &str, v: &[f64], positive: bool) -> Option<(f64, f64)> {
        let &[lo, hi] = v else {
            self.push(key, format!("must be [min, max], got {} values", v.len()));
            return None;
        };
        if !(lo.is_finite() && hi.is_finite()) {
            self.push(key, format!("must be finite, got [{lo:?}, {hi:?}]"));
        } else if lo >= hi {
            self.push(key, format!("min must be below max, got [{lo:?}, {hi:?}]"));
        } else if positive && lo <= 0.0 {
            self.push(key, format!("must be > 0, got [{lo:?}, {hi:?}]"));
        } else {
            return Some((lo, hi));
        }
        None
    }
}
