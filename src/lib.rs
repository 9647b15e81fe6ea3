#![doc = include_str!("../README.md")]

pub mod api;
#[cfg(feature = "cli")]
pub mod cli;
pub mod ensemble;
pub mod error;
pub mod fe;
pub mod options;
pub mod report;
pub mod sandbox;
pub mod study;
pub mod util;

pub use error::{Error, Result};

/// The code blocks of the documentation compile and run (`cargo test --doc`).
#[cfg(doctest)]
#[doc = include_str!("../docs/01-commands.md")]
#[doc = include_str!("../docs/12-architecture.md")]
pub struct DocsExamples;
