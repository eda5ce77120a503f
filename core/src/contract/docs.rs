//! docs/PLC.md's contract tables, generated from [`codes`](super::codes).
//! tests/docs_register_table.rs checks that the document carries exactly
//! these (`UPDATE_DOCS=1` rewrites them), between
//! `<!-- contract:<name>:begin -->` and `<!-- contract:<name>:end -->`.

use std::fmt::Write as _;

use super::codes::{Command, CommandResult, FaultCode, Stage, StatusBit};

/// `(name, Markdown table)` of every contract table, in document order.
pub fn tables() -> Vec<(&'static str, String)> {
    vec![
        ("commands", commands()),
        ("command-results", command_results()),
        ("stages", stages()),
        ("faults", faults()),
        ("status-bits", status_bits()),
    ]
}

fn commands() -> String {
    let mut s = String::from("| command | name | what the daemon does |\n|---|---|---|\n");
    for c in Command::ALL {
        let _ = writeln!(s, "| {} | {} | {} |", c.code(), c.name(), c.doc());
    }
    s
}

fn command_results() -> String {
    let mut s = String::from("| `command_result` | meaning |\n|---|---|\n");
    let _ = writeln!(s, "| {} | accepted |", CommandResult::Accepted.code());
    let _ = writeln!(
        s,
        "| {} | refused: the [fault code](#fault-codes) why; at standstill also latched in `fault` |",
        code_ranges(FaultCode::ALL.map(FaultCode::code))
    );
    let _ = writeln!(
        s,
        "| {} | not run: the `command_seq` found after a daemon (re)start, or changed in the cycle the PLC link came up; re-issue it with a new seq |",
        CommandResult::NotRunAfterRestart.code()
    );
    let _ = writeln!(
        s,
        "| {} | refused: no path keeps the load out of every protected zone (or the target is inside one); nothing moved, not latched |",
        CommandResult::NoClearPath.code()
    );
    let _ = writeln!(
        s,
        "| {} | refused: command 6 with an unknown `destination` id, or one without a coordinate for this axis; nothing moved, not latched |",
        CommandResult::UnknownDestination.code()
    );
    s
}

/// Ascending codes as runs: `1–6, 12` (the fault codes are not contiguous: 7 is a
/// result, 8–10 are reserved).
fn code_ranges<const N: usize>(codes: [u16; N]) -> String {
    let mut runs: Vec<(u16, u16)> = Vec::new();
    for c in codes {
        match runs.last_mut() {
            Some(r) if r.1 + 1 == c => r.1 = c,
            _ => runs.push((c, c)),
        }
    }
    runs.iter()
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}–{b}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn stages() -> String {
    let mut s = String::from("| stage | name | meaning | the PLC should |\n|---|---|---|---|\n");
    for st in Stage::ALL {
        let (meaning, plc) = st.doc();
        let _ = writeln!(s, "| {} | {} | {meaning} | {plc} |", st.code(), st.name());
    }
    s
}

fn faults() -> String {
    let mut s = String::from(
        "| code | meaning | raised when | the crane does | to clear |\n|---|---|---|---|---|\n",
    );
    for f in FaultCode::ALL {
        let i = f.info();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            f.code(),
            i.meaning,
            i.raised_when,
            i.crane_does,
            i.to_clear
        );
    }
    s
}

fn status_bits() -> String {
    let mut s = String::from("| bit | mask | name | set while |\n|---|---|---|---|\n");
    for b in StatusBit::ALL {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            b.bit(),
            b.mask(),
            b.name(),
            b.doc()
        );
    }
    s
}
