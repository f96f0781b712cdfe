//! Fuzz target: the ply reader (see `../entry.rs`). Run with
//! `RUSTC_BOOTSTRAP=1 cargo fuzz run ply` from the repository root.
#![no_main]

#[path = "../entry.rs"]
mod entry;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = entry::ply(data);
});
