//! Sub-commands of the binary.
pub mod converge;
pub mod render;
pub mod replay;
pub mod state;
