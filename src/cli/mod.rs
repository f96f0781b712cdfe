//! Sub-commands of the binary.
pub mod batch;
pub mod converge;
pub mod merge;
pub mod render;
pub mod replay;
pub mod state;
