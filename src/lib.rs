#![doc = include_str!("../README.md")]

pub mod api;
#[cfg(feature = "cli")]
pub mod cli;
pub mod ensemble;
pub mod error;
pub mod fe;
pub mod report;
pub mod sandbox;
pub mod study;
pub mod util;

pub use error::{Error, Result};
