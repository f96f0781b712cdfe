//! Fuzz target: the obj reader (see `../entry.rs`). Run with
//! `RUSTC_BOOTSTRAP=1 cargo fuzz run obj` from the repository root.
#![no_main]

#[path = "../entry.rs"]
mod entry;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = entry::obj(data);
});
