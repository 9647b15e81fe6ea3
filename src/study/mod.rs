//! The paper's studies, one file each, as thin layers over [`crate::fe`].

pub mod pulse;
