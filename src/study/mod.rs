//! The paper's studies, one file each, as thin layers over [`crate::fe`].

pub mod clearance;
pub mod convergence;
pub mod figures;
pub mod fit;
pub mod hinge_dissipation;
pub mod modal;
pub mod output;
pub mod paper;
pub mod pulse;
pub mod spinup;
pub mod static_dynamic;
pub mod static_test;
pub mod sweep;
pub mod tip_load;
