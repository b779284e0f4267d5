#![no_main]
use libfuzzer_sys::fuzz_target;

// A union model file (ONNX with its contract and, maybe, a spread head), loaded on the native
// engine and, if it loads, run on one pair.
fuzz_target!(|data: &[u8]| {
    if let Ok(model) = union::UnionModel::from_bytes(data, "fuzz") {
        let k = model.contract().recipe.k.min(64);
        let a: Vec<f32> = (1..=k).map(|i| i as f32).collect();
        let _ = model.run_f32_with_spread(&a, &a, 1);
    }
});
