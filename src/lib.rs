//! ranc: compile robot behaviour rules into a verified reflex action
//! network (Nakasuka & Shirasaka, "Subsumption-based Architecture for
//! Autonomous Movement Planning for Planetary Rovers").
//!
//! The pipeline: [`spec`] (text to [`Model`]) -> [`ran`] (networks and
//! their meaning) -> [`verify`] (the independent checker).

pub mod adapt;
pub mod bitset;
pub mod compile;
pub mod diag;
pub mod exec;
pub mod export;
pub mod gen;
pub mod learn;
pub mod model;
pub mod ran;
pub mod rng;
pub mod sim;
pub mod spec;
pub mod spec_plant;
pub mod svg;
pub mod text;
pub mod verify;

pub use diag::{Diagnostic, Severity, Source, Span};
pub use model::{ActionId, Domain, Formula, Model, SensorId};
