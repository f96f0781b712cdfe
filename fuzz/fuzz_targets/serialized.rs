//! Fuzz target: the serialized reader (see `../entry.rs`). Run with
//! `RUSTC_BOOTSTRAP=1 cargo fuzz run serialized` from the repository root.
#![no_main]

#[path = "../entry.rs"]
mod entry;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = entry::serialized(data);
});
