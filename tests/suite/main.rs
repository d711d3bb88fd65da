//! The integration tests, one module per file, in one test binary: each binary links the
//! optimised library anew (the release profile's thin LTO), about a minute of one core each,
//! so 23 binaries spent most of the test build linking (docs/performance.md, "The test build").
//! `tests/isa.rs` stays a binary of its own: the instruction path it selects is process-wide.

#[path = "../common/mod.rs"]
mod common;

mod aqs;
mod campaign_scripts;
mod cli;
mod constant_pressure;
mod correlation;
mod determinism;
mod dissipation;
mod dynamics;
mod flow_curve;
mod friction;
mod golden;
mod hardening;
mod hertz;
mod invariants;
mod lees_edwards;
mod neighbor_list;
mod polydisperse;
mod pressure;
mod reproduce;
mod susceptibility;
mod sweep;
mod trajectory;
mod two_body;
mod two_dimensions;
