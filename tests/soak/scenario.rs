//! The move script crane-sim runs, and the commissioned config the daemon runs.

use std::path::{Path, PathBuf};

use crate::{AXES, BIN, SLOT_S, SLOT_WAIT_S, TARGETS};

pub fn scenario_toml(slots: usize, timeout_s: f64) -> String {
    let mut s = format!(
        "name = \"soak\"\n\
         description = \"issue 23 fault soak: a move per axis about every {SLOT_S} s\"\n\
         seed = 23\nrope_length_m = 4.0\ntimeout_s = {timeout_s}\nsettle_s = 1.0\n\n\
         [axes.bridge]\ninitial_position_m = 3.0\n\n[axes.trolley]\ninitial_position_m = 2.0\n"
    );
    for i in 0..slots {
        for axis in AXES {
            s.push_str(&format!(
                "\n[[steps]]\nkind = \"reset\"\naxis = \"{axis}\"\n"
            ));
        }
        for (a, axis) in AXES.iter().enumerate() {
            let wait = a == AXES.len() - 1;
            s.push_str(&format!(
                "\n[[steps]]\nkind = \"move\"\naxis = \"{axis}\"\ntarget_m = {:.1}\nwait = {wait}\n",
                TARGETS[a][i % 3]
            ));
        }
        s.push_str(&format!(
            "\n[[steps]]\nkind = \"wait\"\nwait_s = {SLOT_WAIT_S}\n"
        ));
    }
    s
}

/// `crane-sim commission` on the soak's plant, with the PLC (the proxy's
/// 127.0.0.2) the only writer, room for the readers and the fuzz connections,
/// and the state directory `state`.
pub fn config(dir: &Path, scenario: &Path, state: &Path) -> PathBuf {
    let out = dir.join("crane.toml");
    crane_testkit::console::commission(BIN, scenario, &out);
    let mut t: toml::Table = std::fs::read_to_string(&out).unwrap().parse().unwrap();
    set(&mut t, "server", "writers", vec!["127.0.0.2/32"].into());
    set(&mut t, "server", "max_connections", 32i64.into());
    set(
        &mut t,
        "learning",
        "state_dir",
        state.to_str().unwrap().into(),
    );
    std::fs::write(&out, toml::to_string(&t).unwrap()).unwrap();
    out
}

/// `[section] key = value` in `t`, the section made when missing.
fn set(t: &mut toml::Table, section: &str, key: &str, value: toml::Value) {
    t.entry(section)
        .or_insert_with(|| toml::Value::Table(Default::default()))
        .as_table_mut()
        .expect("a table")
        .insert(key.into(), value);
}
