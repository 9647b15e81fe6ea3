//! The collision sandbox (docs §5, §12.4): the FE wing (same hinge law) driven by a flapping root into
//! a Rapier scene of stems, leaves and shapes; parry finds the contacts, whose forces load the FE
//! wing and, equal and opposite, the obstacles.

pub mod checkpoint;
pub mod compare;
pub mod contact;
pub mod figures;
pub mod kinematics;
pub mod meadow;
pub mod model;
pub mod observe;
pub mod output;
pub mod run;
pub mod scene;
pub mod summary;
pub mod units;
pub mod view;
pub mod wing;
pub mod world;
