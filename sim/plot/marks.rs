//! Where an axis's stage and fault change in a trace: the stage strip and the
//! vertical marks of the plots (pure, unit-tested).

use crate::trace::TraceRow;

/// One run of rows with the same stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub from_s: f64,
    /// The time of the next segment's first row (the last row's for the last).
    pub to_s: f64,
    pub stage: u16,
    /// `<axis>.fault` in the segment's first row.
    pub fault: u16,
}

/// A vertical mark: a stage change, or a fault latched.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mark {
    Stage { t_s: f64, stage: u16 },
    Fault { t_s: f64, code: u16 },
}

/// The stage runs of one axis's rows (in time order).
pub fn segments<'a>(rows: impl IntoIterator<Item = &'a TraceRow>) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    for r in rows {
        match out.last_mut() {
            Some(s) if s.stage == r.stage => s.to_s = r.t_s,
            Some(s) => {
                s.to_s = r.t_s;
                out.push(Segment {
                    from_s: r.t_s,
                    to_s: r.t_s,
                    stage: r.stage,
                    fault: r.fault,
                });
            }
            None => out.push(Segment {
                from_s: r.t_s,
                to_s: r.t_s,
                stage: r.stage,
                fault: r.fault,
            }),
        }
    }
    out
}

/// Every stage change after the first row, and every fault code that appears
/// (a change to a non-zero code), in time order.
pub fn marks<'a>(rows: impl IntoIterator<Item = &'a TraceRow>) -> Vec<Mark> {
    let mut out = Vec::new();
    let mut last: Option<(u16, u16)> = None;
    for r in rows {
        if let Some((stage, fault)) = last {
            if r.fault != fault && r.fault != 0 {
                out.push(Mark::Fault {
                    t_s: r.t_s,
                    code: r.fault,
                });
            }
            if r.stage != stage {
                out.push(Mark::Stage {
                    t_s: r.t_s,
                    stage: r.stage,
                });
            }
        } else if r.fault != 0 {
            out.push(Mark::Fault {
                t_s: r.t_s,
                code: r.fault,
            });
        }
        last = Some((r.stage, r.fault));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t_s: f64, stage: u16, fault: u16) -> TraceRow {
        TraceRow {
            t_s,
            axis: 0,
            speed_ref_mps: 0.0,
            drive_ref_mps: 0.0,
            speed_mps: 0.0,
            position_m: 0.0,
            laser_m: 0.0,
            sway_rad: 0.0,
            stage,
            request_mps: 0.0,
            rope_length_m: 4.0,
            fault,
            target_m: f64::NAN,
            sway_estimate_deg: 0.0,
            sway_sensor_deg: f64::NAN,
        }
    }

    #[test]
    fn a_move_gives_one_mark_per_stage_change_and_its_segments() {
        let rows = [
            row(0.0, 0, 0),
            row(0.1, 1, 0),
            row(0.2, 1, 0),
            row(0.3, 2, 0),
            row(0.4, 6, 0),
            row(0.5, 6, 0),
        ];
        assert_eq!(
            marks(&rows),
            vec![
                Mark::Stage { t_s: 0.1, stage: 1 },
                Mark::Stage { t_s: 0.3, stage: 2 },
                Mark::Stage { t_s: 0.4, stage: 6 },
            ]
        );
        let s = segments(&rows);
        assert_eq!(s.len(), 4);
        assert_eq!((s[1].from_s, s[1].to_s, s[1].stage), (0.1, 0.3, 1));
        assert_eq!((s[3].from_s, s[3].to_s, s[3].stage), (0.4, 0.5, 6));
    }

    #[test]
    fn a_fault_is_marked_once_with_its_code_and_a_reset_is_a_stage_change() {
        let rows = [
            row(0.0, 2, 0),
            row(1.0, 8, 2),
            row(1.1, 8, 2),
            row(2.0, 0, 0),
            row(3.0, 8, 3),
        ];
        assert_eq!(
            marks(&rows),
            vec![
                Mark::Fault { t_s: 1.0, code: 2 },
                Mark::Stage { t_s: 1.0, stage: 8 },
                Mark::Stage { t_s: 2.0, stage: 0 },
                Mark::Fault { t_s: 3.0, code: 3 },
                Mark::Stage { t_s: 3.0, stage: 8 },
            ]
        );
        assert_eq!(segments(&rows)[1].fault, 2);
        // A trace that starts faulted marks the fault at its first row.
        assert_eq!(
            marks(&[row(0.0, 8, 1), row(0.1, 8, 1)]),
            vec![Mark::Fault { t_s: 0.0, code: 1 }]
        );
        assert!(marks(&[]).is_empty() && segments(&[]).is_empty());
    }
}
