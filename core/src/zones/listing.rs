//! The destinations and zones as Markdown tables (`crane-planner map`,
//! docs): what the PLC engineer writes to `<axis>.destination` and where the
//! load never goes.

use std::fmt::Write as _;

use super::{Destination, Zone};

/// Both tables, or "" when the config has neither.
pub fn markdown(axes: &[String], destinations: &[Destination], zones: &[Zone]) -> String {
    let mut s = String::new();
    let header = |last: &str| {
        let mut cols: Vec<String> = axes.iter().map(|a| format!("{a} (m)")).collect();
        cols.extend((!last.is_empty()).then(|| last.to_string()));
        format!(
            "| id | name | {} |\n|---|---|{}\n",
            cols.join(" | "),
            "---|".repeat(cols.len())
        )
    };
    if !destinations.is_empty() {
        s += "Destinations (command 6 with `<axis>.destination` = id):\n\n";
        s += &header("");
        for d in destinations {
            let cells: Vec<String> = d
                .coordinates_m
                .iter()
                .map(|c| c.map_or_else(|| "—".to_string(), |x| format!("{x}")))
                .collect();
            let _ = writeln!(s, "| {} | {} | {} |", d.id, d.name, cells.join(" | "));
        }
    }
    if !zones.is_empty() {
        if !s.is_empty() {
            s += "\n";
        }
        s += "Protected zones (the load keeps `clearance` off them):\n\n";
        s += &header("clearance (m)");
        for z in zones {
            let cells: Vec<String> = z
                .ranges_m
                .iter()
                .map(|r| r.map_or_else(|| "any".to_string(), |(lo, hi)| format!("{lo} – {hi}")))
                .collect();
            let id = z.id.map_or_else(|| "—".to_string(), |i| i.to_string());
            let _ = writeln!(
                s,
                "| {id} | {} | {} | {} |",
                z.name,
                cells.join(" | "),
                z.clearance_m
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_ids_names_and_coordinates_per_axis() {
        let axes = ["bridge".to_string(), "trolley".to_string()];
        let d = [Destination {
            id: 1,
            name: "press 2 infeed".into(),
            coordinates_m: vec![Some(12.5), None],
        }];
        let z = [Zone {
            id: None,
            name: "press 2".into(),
            ranges_m: vec![Some((10.0, 14.0)), None],
            clearance_m: 0.2,
        }];
        let s = markdown(&axes, &d, &z);
        assert!(
            s.contains("| id | name | bridge (m) | trolley (m) |\n|---|---|---|---|\n"),
            "{s}"
        );
        assert!(s.contains("| 1 | press 2 infeed | 12.5 | — |"), "{s}");
        assert!(
            s.contains(
                "| id | name | bridge (m) | trolley (m) | clearance (m) |\n|---|---|---|---|---|\n"
            ),
            "{s}"
        );
        assert!(s.contains("| — | press 2 | 10 – 14 | any | 0.2 |"), "{s}");
        assert_eq!(markdown(&axes, &[], &[]), "");
    }
}
