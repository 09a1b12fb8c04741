//! The integration tests, one binary: each module talks to the real server or binary.
mod golden;
