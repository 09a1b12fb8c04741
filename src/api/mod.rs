//! The edge of the system: the JSON contract, the HTTP service and the command line. Everything
//! here converts to and from the numerical core; none of the core depends on it.
pub mod bench;
pub mod cli;
pub mod dto;
pub mod error;
pub mod http;
pub mod metrics;
pub mod object;
pub mod openapi;
pub mod plot;
pub mod sweep;
