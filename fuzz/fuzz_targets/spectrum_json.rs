#![no_main]
use libfuzzer_sys::fuzz_target;

// A spectrum JSON file (one record or an array, as `specunion spectrum --format json` writes) read
// as the union commands read their parts: the shared SpectrumRecord, the array and error handling.
fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("specunion-fuzz-json-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("part.json");
    if std::fs::write(&path, data).is_ok() {
        let recipe = spectrum::Recipe::default();
        let _ = pipeline::parts::load_each(&path, &recipe, &pipeline::PartOptions::default());
    }
});
