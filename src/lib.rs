//! # softshear
//!
//! Molecular dynamics and analysis for the rheology of dense soft athermal spheres near
//! jamming, after Oyama, Kawasaki & Saitoh, *Front. Phys.* 9, 667103 (2021). The model, the
//! protocols and the choices made where the paper is silent are in `docs/model.md`, cited as
//! "docs/model.md §n" throughout.
//!
//! ## Model, units and signs
//! 3D, 50:50 bidisperse spheres of diameters d and 1.4 d, equal mass, linear spring-dashpot
//! normal contacts at zero restitution. Units d = k = eta = 1, so t0 = eta/k = 1 and
//! m = eta^2/(2k) = 1/2 (docs/model.md §1, §13). Rates are in 1/t0, stresses and pressures in k/d.
//! Flow is along +x with gradient along +y; sigma = -P_xy > 0 under positive shear, pressure
//! > 0 for repulsion.
//!
//! ## Layout
//! Data flows one way: [`config`] -> [`prepare`] -> a protocol loop ([`neighbor`] ->
//! [`forces`] -> [`integrate`] / [`minimize`] -> [`observe`], [`stats`]) -> outputs ([`io`],
//! [`run`]) -> analysis ([`sweep`], [`widom`], [`fit`]) -> figures and the report ([`plot`],
//! [`reproduce`]). Thread blocks are in [`parallel`]. The library prints nothing.
//!
//! ## Determinism
//! The same config and seed give the same bits for any thread count: every particle sums its
//! own neighbours in a fixed order and global sums are reduced over fixed chunks in a fixed
//! order ([`forces`]).

// `!(x > 0.0)` is how range checks here reject NaN along with out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod barostat;
pub mod bench;
pub mod config;
pub mod contact;
pub mod correlation;
pub mod counting_sort;
pub mod error;
pub mod fit;
pub mod forces;
pub mod friction;
pub mod integrate;
pub mod io;
pub mod isa;
pub mod ising;
pub mod lanes;
pub mod memory;
pub mod minimize;
pub mod neighbor;
pub mod observe;
pub mod parallel;
pub mod peak;
pub mod plot;
pub mod prepare;
pub mod protocol;
pub mod reproduce;
pub mod rng;
pub mod run;
pub mod sizes;
pub mod space;
pub mod state;
pub mod stats;
pub mod sweep;
pub mod widom;

pub use error::{Error, Result};
