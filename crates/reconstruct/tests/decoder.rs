//! The embedded body decoder against PyTorch's test vectors, its derivatives against perturbed
//! spectra, and the refinement's contract.

use reconstruct::refine::eigenvalue_gradients;
use reconstruct::{misfit, reconstruct, BodyDecoder, ReconstructError, RefineOptions};
use serde_json::Value;
use spectrum::{compute_spectrum, EigenOptions};

const VECTORS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/models/body_decoder_test_vectors.json"
);

fn vectors() -> Vec<Value> {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(VECTORS).unwrap()).unwrap();
    v["bodies"].as_array().unwrap().clone()
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn the_code_and_the_body_are_pytorchs() {
    let decoder = BodyDecoder::embedded().unwrap();
    let info = decoder.info();
    assert_eq!((info.vertices, info.faces), (13348, 26692));
    for b in vectors() {
        let code = decoder.code(&numbers(&b["eigenvalues"]), "vector").unwrap();
        let want = numbers(&b["code_pytorch"]);
        let worst = code
            .iter()
            .zip(&want)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "code {worst:e} from PyTorch's");
        // PyTorch's code decoded with the file's half-precision basis: the decoding alone.
        let v = decoder.vertices(&want);
        for (p, q) in v.iter().zip(b["vertices_head"].as_array().unwrap()) {
            let q = numbers(q);
            for i in 0..3 {
                assert!((p[i] - q[i]).abs() < 1e-6, "{p:?} vs {q:?}");
            }
        }
    }
}

#[test]
fn the_template_is_the_localization_models() {
    let decoder = BodyDecoder::embedded().unwrap();
    let template = localize::LocalizationModel::embedded().unwrap();
    let faces: Vec<[usize; 3]> = template
        .template()
        .faces
        .iter()
        .map(|f| f.map(|i| i as usize))
        .collect();
    assert_eq!(decoder.faces(), &faces[..]);
}

/// ∂λᵢ/∂c_j by the triangle derivatives against central differences of whole spectra.
#[test]
fn eigenvalue_derivatives_match_perturbed_spectra() {
    let decoder = BodyDecoder::embedded().unwrap();
    let target = numbers(&vectors()[0]["eigenvalues"]);
    let code = decoder.code(&target, "vector").unwrap();
    let recipe = decoder.info().recipe;
    let options = EigenOptions::default();
    let mesh = decoder.mesh(&code).unwrap();
    let (s, phi) = compute_spectrum(&mesh, &recipe, &options, true).unwrap();
    let g = eigenvalue_gradients(&mesh, &s.eigenvalues, &phi.unwrap(), 1..recipe.k);
    let h = 1e-4;
    for j in [0, 5, 20] {
        let dir = decoder.direction(j);
        let along = |sign: f64| {
            let mut c = code.clone();
            c[j] += sign * h;
            compute_spectrum(&decoder.mesh(&c).unwrap(), &recipe, &options, false)
                .unwrap()
                .0
                .eigenvalues
        };
        let (plus, minus) = (along(1.0), along(-1.0));
        for i in 1..recipe.k {
            let analytic: f64 = g[i - 1].iter().zip(dir).map(|(a, b)| a * b).sum();
            let numeric = (plus[i] - minus[i]) / (2.0 * h);
            // Near-degenerate pairs (left and right) trade derivatives; their sums still agree.
            let gap = (s.eigenvalues[i] - s.eigenvalues[i - 1])
                .abs()
                .min((s.eigenvalues.get(i + 1).unwrap_or(&f64::INFINITY) - s.eigenvalues[i]).abs());
            if gap < 1e-3 * s.eigenvalues[i] {
                continue;
            }
            assert!(
                (analytic - numeric).abs() <= 1e-4 * s.eigenvalues[i] + 1e-3 * numeric.abs(),
                "λ{} along c{j}: {analytic} vs {numeric}",
                i + 1
            );
        }
    }
}

#[test]
fn refinement_brings_the_spectrum_to_the_target() {
    let decoder = BodyDecoder::embedded().unwrap();
    for b in vectors().iter().take(2) {
        let target = numbers(&b["eigenvalues"]);
        let r = reconstruct(&decoder, &target, "vector", Some(&RefineOptions::default())).unwrap();
        let plain = reconstruct(&decoder, &target, "vector", None).unwrap();
        assert_eq!(plain.code, plain.start_code);
        assert_eq!(r.start_code, plain.code);
        assert!((r.start_misfit - plain.misfit).abs() < 1e-9);
        assert!(
            r.misfit < r.start_misfit,
            "{} → {}",
            r.start_misfit,
            r.misfit
        );
        assert!(r.misfit < 0.005, "misfit {}", r.misfit);
        assert!((misfit(&r.eigenvalues, &target) - r.misfit).abs() < 1e-15);
        assert!(
            r.height > 1.0 && r.height < 2.5 && r.area > 1.0 && r.area < 4.0,
            "{} m, {} m²",
            r.height,
            r.area
        );
    }
}

#[test]
fn bad_spectra_are_refused_with_their_label() {
    let decoder = BodyDecoder::embedded().unwrap();
    let short = decoder.code(&[1.0; 5], "short.json").unwrap_err();
    assert!(matches!(
        short,
        ReconstructError::Length {
            expected: 20,
            found: 5,
            ..
        }
    ));
    assert!(short.to_string().contains("short.json"));
    let mut zero = numbers(&vectors()[0]["eigenvalues"]);
    zero[3] = 0.0;
    let e = decoder.code(&zero, "zero.json").unwrap_err();
    assert!(
        matches!(e, ReconstructError::Eigenvalue { index: 4, .. }),
        "{e}"
    );
    assert!(BodyDecoder::from_bytes(b"not a file", "x.safetensors").is_err());
}

#[test]
fn weights_scale_to_mean_one_and_uniform_ones_change_nothing() {
    let w = reconstruct::weights_from_log_sd(&[5.0, 0.1, 0.2, 0.4]);
    assert_eq!(w[0], 1.0);
    assert!((w[1..].iter().sum::<f64>() / 3.0 - 1.0).abs() < 1e-12);
    assert!((w[1] / w[3] - 4.0).abs() < 1e-12, "1 / log-sd");
    let decoder = BodyDecoder::embedded().unwrap();
    let target = numbers(&vectors()[1]["eigenvalues"]);
    let start = decoder.code(&target, "vector").unwrap();
    let options = RefineOptions {
        iterations: 2,
        ..Default::default()
    };
    let uniform = RefineOptions {
        weights: Some(vec![1.0; 20]),
        ..options.clone()
    };
    let (a, b) = (
        reconstruct::refine(&decoder, &target, &start, &options).unwrap(),
        reconstruct::refine(&decoder, &target, &start, &uniform).unwrap(),
    );
    assert_eq!(a.code, b.code);
}

/// Damaged decoder files (bytes flipped in the header and the tensors, truncations) are refused or
/// loaded, never a panic.
#[test]
fn damaged_decoder_files_never_panic() {
    let bytes = reconstruct::EMBEDDED_DECODER;
    let header = 8 + u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut state = 12345u64;
    let mut next = move |n: usize| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as usize % n
    };
    let mut refused = 0;
    for round in 0..300 {
        let mut damaged = bytes.to_vec();
        match round % 3 {
            0 => {
                let at = next(header);
                damaged[at] = next(256) as u8;
            }
            1 => {
                let at = header + next(bytes.len() - header);
                damaged[at] ^= 1 << next(8);
            }
            _ => damaged.truncate(next(bytes.len())),
        }
        let result = std::panic::catch_unwind(|| BodyDecoder::from_bytes(&damaged, "damaged"));
        match result {
            Ok(Err(e)) => {
                refused += 1;
                assert!(e.to_string().contains("damaged"), "{e}");
            }
            Ok(Ok(_)) => {}
            Err(_) => panic!("round {round}: a damaged file panicked the decoder"),
        }
    }
    assert!(refused > 100, "{refused} of 300 refused");
}
