//! The edge of the system: the JSON contract, the HTTP service and the command line. Everything
//! here converts to and from the numerical core; none of the core depends on it.
//!
//! One module per resource, each with its routes and types: [`solve`], [`sweep`], [`fleet`], [`plot`]
//! and [`health`]; around them the [`router`], the [`server`] that accepts its connections, the shared
//! [`state`], the body [`extract`]or, the [`status`] names, the [`error`]s as problem+json,
//! [`metrics`], the [`openapi`] document, the [`cli`] and [`bench`].
pub mod bench;
pub mod cli;
pub mod error;
pub mod examples;
pub mod extract;
pub mod fleet;
pub mod health;
pub mod metrics;
pub mod object;
pub mod openapi;
pub mod plot;
pub mod router;
pub mod server;
pub mod solve;
pub mod state;
pub mod status;
pub mod sweep;

pub use router::app;
pub use state::AppState;
