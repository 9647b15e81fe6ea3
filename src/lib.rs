//! wingstrike: insect wings with a costal-break hinge striking vegetation.
//!
//! - [`fe`]: the FE wing core (model, hinge law, Newmark integrator, modal analysis, exact references).

pub mod cli;
pub mod error;
pub mod fe;
pub mod report;
pub mod study;

pub use error::{Error, Result};
