#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| specunion_fuzz::mesh(data, spectrum::io::Format::Stl));
