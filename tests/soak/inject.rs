//! The injections (a)–(c) on the script's clock, and what each did.

use crate::{QUIET_END_S, ROUND_S};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inject {
    KillShort,
    KillLong,
    Stop,
    DiskBreak,
    DiskRestore,
}

/// The schedule on the script's clock (s from its first command).
pub fn schedule(end_s: f64) -> Vec<(f64, Inject)> {
    let mut v = Vec::new();
    let mut r = 0usize;
    loop {
        let base = r as f64 * ROUND_S;
        let ev = [
            (base + 3.0 + (r % 5) as f64 * 1.5, Inject::KillShort),
            (base + 8.0, Inject::DiskBreak),
            (base + 23.0 + (r % 4) as f64 * 2.0, Inject::Stop),
            (base + 26.0, Inject::DiskRestore),
            (base + 43.0 + (r % 3) as f64 * 2.0, Inject::KillLong),
        ];
        let last = end_s - QUIET_END_S;
        // A break only with its restore: the last moves write the learned state.
        let restored = ev
            .iter()
            .any(|(t, i)| *i == Inject::DiskRestore && *t < last);
        let mut any = false;
        for (t, i) in ev {
            if t < last && (restored || i != Inject::DiskBreak) {
                v.push((t, i));
                any = true;
            }
        }
        if !any {
            break;
        }
        r += 1;
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

#[derive(Debug, Clone)]
pub struct Done {
    /// On the script's clock.
    pub t_s: f64,
    pub what: Inject,
    /// Kills: connections reset; disk: whether a write failed afterwards.
    pub detail: String,
    /// Kills: until the PLC's link was relayed again, s.
    pub gap_s: Option<f64>,
}
