//! The same solver for stage problems with a sixth state: the time at the start of the stage,
//! t_{k+1} = t_k + T_s(k), which problems with moving obstacles need to place each obstacle.
//!
//! The files of [`super::ocp`], [`super::riccati`], [`super::scaling`] and [`super::ipm`] are
//! compiled a second time here with `NX` = 6, so that the common five-state problems keep their
//! smaller kernels; settings and statuses are shared.

/// Items only the five-state build has (its tests).
macro_rules! five_states_only {
    ($($item:item)*) => {};
}

/// States per stage: (x, y, φ, v_R, v_L, t).
const STATES: usize = 6;

pub use super::{Settings, SettingsField, Status};
pub(crate) use super::{refill, wide};

#[path = "ipm/mod.rs"]
pub mod ipm;
#[path = "ocp.rs"]
pub mod ocp;
#[path = "riccati.rs"]
pub mod riccati;
#[path = "scaling.rs"]
pub mod scaling;

pub use ipm::{Guess, Solution, Solver};
