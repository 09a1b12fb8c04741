//! wheelopt: time-energy optimal motions of a differential-drive robot by the direct method
//! (Shahab, Khoukhi & Al-Sunni), served over HTTP/JSON.
//!
//! Layers, from the maths outwards:
//! - [`model`]: the robot (M, V, τ = M u + V ν, body velocities) and its discrete steps: the
//!   exact step (the default), the paper's Taylor step f_D of eq. 7 and RK4; [`jet`]: the
//!   second-order automatic differentiation the RK4 and obstacle derivatives use;
//! - [`problem`]: the NLP of eq. (25) — cost, constraints g1–g8, validation;
//! - [`solver`]: a structure-exploiting interior-point method with exact derivatives;
//! - [`guess`]: default initial guesses; [`plan`]: re-simulation and the reported figures;
//! - [`search`]: the multi-start solve; [`sweep`]: weight grids; [`fleet`]: several robots
//!   kept apart by prioritised planning;
//! - [`api`]: the JSON contract, the HTTP service and the command line.
//!
//! The numerical core (`model`, `problem`, `solver`, `guess`, `plan`) knows nothing of HTTP.
#![warn(missing_docs)]

pub mod api;
pub mod config;
pub mod fleet;
pub mod guess;
pub mod jet;
pub mod model;
pub mod plan;
pub mod plot;
pub mod problem;
pub mod reference;
pub mod search;
pub mod simulate;
pub mod solver;
pub mod sweep;
