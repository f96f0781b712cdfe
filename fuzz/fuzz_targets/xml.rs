//! Fuzz target: the xml reader (see `../entry.rs`). Run with
//! `RUSTC_BOOTSTRAP=1 cargo fuzz run xml` from the repository root.
#![no_main]

#[path = "../entry.rs"]
mod entry;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = entry::xml(
        data,
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets"),
    );
});
