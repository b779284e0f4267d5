#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = localize::LocalizationModel::from_bytes(data, "fuzz");
});
