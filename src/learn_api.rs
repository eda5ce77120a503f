//! TEMPORARY compile shim for the learn-core API (LEARN_API.md) until branch
//! learn-core lands; replaced by `crate::planner::learn` at the merge. NOT COMMITTED.
#![allow(dead_code, unused_variables, missing_docs)]
use crate::planner::{PlanError, Planner};

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BrakingFit {
    pub a: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LearnedState {
    pub delay_s: Option<f64>,
    pub speed_ratio: Option<f64>,
    pub braking: Option<BrakingFit>,
    pub moves: u16,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Lesson {
    pub delay_s: (f64, f64),
    pub speed_ratio: (f64, f64),
    pub braking_distance_m: (f64, f64),
    pub measured_braking_m: Option<f64>,
    pub moves: u16,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("implausible")]
pub struct LearnError;

pub trait PlannerLearnExt {
    fn set_learning_enabled(&mut self, on: bool) {}
    fn delay_in_use_s(&self) -> f64 {
        0.15
    }
    fn speed_ratio_in_use(&self) -> f64 {
        1.0
    }
    fn learned_moves(&self) -> u16 {
        0
    }
    fn learned_state(&self) -> LearnedState {
        LearnedState {
            delay_s: None,
            speed_ratio: None,
            braking: None,
            moves: 0,
        }
    }
    fn restore_learned(&mut self, s: LearnedState) -> Result<(), LearnError> {
        Ok(())
    }
    fn forget_learned(&mut self) -> Result<(), PlanError> {
        Ok(())
    }
    fn take_lesson(&mut self) -> Option<Lesson> {
        None
    }
    fn mark_disturbed(&mut self) {}
}
impl PlannerLearnExt for Planner {}
