//! The integration tests, one binary: they start the real server on a loopback port or run the
//! real binary, and read their fixtures from examples/.
#![allow(dead_code)]
mod beyond;
mod cli;
mod common;
mod deploy;
mod exact;
mod fleet;
mod golden;
mod hardening;
mod honesty;
mod horizons;
mod http;
mod layout;
mod limits;
mod moving;
mod multistart;
mod openapi;
mod paper_cases;
mod plot;
mod properties;
mod readme;
mod reference;
mod robots;
