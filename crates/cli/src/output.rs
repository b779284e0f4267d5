//! Writing results: to stdout or to a new file, never over an existing file unless asked.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// Where output goes.
pub enum Sink {
    Stdout,
    /// Written to a temporary file beside the target, renamed over it on success.
    File {
        target: PathBuf,
        temporary: PathBuf,
        writer: BufWriter<File>,
    },
}

impl Sink {
    /// Stdout for `None`; otherwise a new file, refusing an existing one unless `overwrite`.
    pub fn open(path: Option<&Path>, overwrite: bool) -> Result<Self> {
        let Some(target) = path else {
            return Ok(Sink::Stdout);
        };
        refuse_existing(target, overwrite)?;
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let temporary = target.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        let file = File::create(&temporary)
            .with_context(|| format!("{}: cannot create", temporary.display()))?;
        Ok(Sink::File {
            target: target.to_owned(),
            temporary,
            writer: BufWriter::new(file),
        })
    }

    /// Writes all of `text`.
    pub fn write(&mut self, text: &str) -> Result<()> {
        self.write_bytes(text.as_bytes())
    }

    /// Writes all of `bytes`.
    pub fn write_bytes(&mut self, bytes: &[u8]) -> Result<()> {
        match self {
            Sink::Stdout => {
                let mut out = std::io::stdout().lock();
                out.write_all(bytes).context("writing to stdout")?;
                out.flush().context("writing to stdout")
            }
            Sink::File {
                temporary, writer, ..
            } => writer
                .write_all(bytes)
                .with_context(|| format!("{}: write failed", temporary.display())),
        }
    }

    /// Flushes and moves the file into place.
    pub fn finish(self) -> Result<()> {
        if let Sink::File {
            target,
            temporary,
            writer,
        } = self
        {
            writer
                .into_inner()
                .map_err(|e| e.into_error())
                .and_then(|f| f.sync_all())
                .with_context(|| format!("{}: write failed", temporary.display()))?;
            std::fs::rename(&temporary, &target).with_context(|| {
                format!("{}: cannot move the output into place", target.display())
            })?;
        }
        Ok(())
    }
}

/// Errors when `path` exists and `overwrite` is false.
pub fn refuse_existing(path: &Path, overwrite: bool) -> Result<()> {
    if path.exists() && !overwrite {
        bail!(
            "{}: the file exists; pass --force to overwrite it",
            path.display()
        );
    }
    Ok(())
}

/// Writes a row-major f64 matrix as a NumPy `.npy` file (format 1.0, little-endian `<f8`).
pub fn write_npy(
    path: &Path,
    rows: usize,
    cols: usize,
    values: impl Iterator<Item = f64>,
) -> Result<()> {
    let mut header =
        format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    // Magic (6) + version (2) + header length (2) + header, padded with spaces to a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut bytes = Vec::with_capacity(10 + header.len() + 8 * rows * cols);
    bytes.extend_from_slice(b"\x93NUMPY\x01\x00");
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    std::fs::write(path, bytes).with_context(|| format!("{}: cannot write", path.display()))
}

/// Eigenvalues per row of [`numbers`].
const PER_ROW: usize = 5;

/// The eigenvalues as a table for text output: rows of five, each led by the index of its first
/// (`\n    λ1   0  3.057320 ...`, [`significant`] digits each, columns aligned), where an
/// eigenvalue within the solver's accuracy of 0 ([`spectrum::zero_level`]) is written `0`; JSON
/// keeps the exact values.
pub fn numbers(values: &[f64], area: Option<f64>) -> String {
    let zero = spectrum::zero_level(values, area);
    let width = values.len().to_string().len() + 1;
    let mut out = String::new();
    for (row, chunk) in values.chunks(PER_ROW).enumerate() {
        out.push_str(&format!(
            "\n    {:<width$}",
            format!("λ{}", row * PER_ROW + 1)
        ));
        for &v in chunk {
            let text = if v.abs() <= zero {
                "0".to_string()
            } else {
                significant(v)
            };
            out.push_str(&format!(" {text:>13}"));
        }
    }
    out
}

/// A result's 90 % interval for text output: a line with its coverage, spread and novelty, and
/// each eigenvalue's interval λᵢ·exp(±hᵢ) as ±(exp(hᵢ) − 1) in percent, in the rows of [`numbers`].
pub fn interval_lines(interval: &union::Interval) -> String {
    let width = interval.log_half_width.len().to_string().len() + 2;
    let mut out = format!(
        "\n  {:.0} % interval, λᵢ·exp(±hᵢ) as ±(exp(hᵢ) − 1) (spread {:.3}, novelty {:.2}{}):",
        100.0 * interval.coverage,
        interval.spread(),
        interval.novelty,
        if interval.beyond_training() {
            ", beyond the training world"
        } else {
            ""
        }
    );
    for (row, chunk) in interval.log_half_width.chunks(PER_ROW).enumerate() {
        out.push_str(&format!(
            "\n    {:<width$}",
            format!("±λ{}", row * PER_ROW + 1)
        ));
        for &h in chunk {
            let text = format!("±{:.1} %", 100.0 * h.exp_m1());
            out.push_str(&format!(" {text:>12}")); // under [`numbers`]' columns: the label is one longer
        }
    }
    out
}

/// The warning on stderr for a result beyond the training world (`quiet`: none).
pub fn warn_novel(interval: Option<&union::Interval>, label: &str, quiet: bool) {
    if let Some(w) = interval.and_then(|x| x.warning(label)) {
        if !quiet {
            eprintln!("warning: {w}");
        }
    }
}

/// The two models of a gate, as written in JSON.
#[derive(serde::Serialize)]
pub struct Gate<'a> {
    /// The rule, in words.
    rule: String,
    general: &'a union::ModelInfo,
    whole_body: &'a union::ModelInfo,
}

/// When the gate takes the whole-body model's union (`UnionModel::with_whole_body`).
fn gate_rule() -> String {
    format!(
        "the general model's union is closed (λ1 < {} λ2)",
        union::CLOSED_RATIO
    )
}

impl<'a> Gate<'a> {
    /// `model`'s gate, if it has one.
    pub fn of(model: &'a union::UnionModel) -> Option<Self> {
        model.whole_body().map(|w| Gate {
            rule: format!("the whole-body model where {}", gate_rule()),
            general: model.info(),
            whole_body: w.info(),
        })
    }

    /// The text output's line for `model`'s gate (empty without one): which of its two models
    /// gave `u`, and why.
    pub fn line(model: &'a union::UnionModel, u: &union::TracedSpectrum) -> String {
        let Some(gate) = Self::of(model) else {
            return String::new();
        };
        let whole_body = u
            .model()
            .is_some_and(|m| m.unions == union::Unions::WholeBody);
        if whole_body {
            format!(
                "  gate: {} (the whole-body model) answered, as {}; the general model ({}) \
                 answers elsewhere\n",
                gate.whole_body.source,
                gate_rule(),
                gate.general.source
            )
        } else {
            format!(
                "  gate: {} (the general model) answered; the whole-body model ({}) answers where \
                 {}\n",
                gate.general.source,
                gate.whole_body.source,
                gate_rule()
            )
        }
    }
}

/// One line naming a model: source, version, variant, training hash, engine, and a placeholder
/// mark.
pub fn describe_model(info: &union::ModelInfo) -> String {
    let hash: String = info.train_hash.chars().take(12).collect();
    format!(
        "{} (version {}, variant {}, {}, {} engine){}",
        info.source,
        info.version,
        info.variant,
        match info.unions {
            union::Unions::Any => format!("trained on the unions of training data {hash}"),
            union::Unions::WholeBody => {
                format!("predicts the whole body of its parts; training data {hash}")
            }
        },
        match info.engine {
            union::Engine::Native => "native",
            union::Engine::Tract => "tract",
        },
        if info.placeholder.is_some() {
            " [UNTRAINED PLACEHOLDER: outputs are meaningless]"
        } else {
            ""
        }
    )
}

pub use spectrum::notes::significant;

#[cfg(test)]
mod tests {
    use super::{numbers, significant};

    #[test]
    fn eigenvalues_in_rows_of_five_with_a_rounding_zero_as_0() {
        let mut values: Vec<f64> = (1..=12).map(|i| 2.5 * i as f64).collect();
        values[0] = -1.276756e-14;
        let text = numbers(&values, None);
        let rows: Vec<&str> = text.lines().skip(1).collect();
        assert_eq!(rows.len(), 3, "{text}");
        assert!(rows[0].trim_start().starts_with("λ1 "), "{text}");
        assert!(rows[1].trim_start().starts_with("λ6 "), "{text}");
        assert!(rows[2].trim_start().starts_with("λ11 "), "{text}");
        let first: Vec<&str> = rows[0].split_whitespace().collect();
        assert_eq!(first[1], "0", "{text}");
        assert_eq!(first[2], "5.000000", "{text}");
        assert!(rows.iter().all(|r| r.chars().count() < 80), "{text}");
        // A small eigenvalue that is not rounding is kept.
        values[0] = 1e-3;
        assert!(numbers(&values, None).contains("0.001000000"));
    }

    #[test]
    fn seven_significant_digits_at_any_scale() {
        assert_eq!(significant(3.0573201445404297), "3.057320");
        assert_eq!(significant(61.709935624082906), "61.70994");
        assert_eq!(significant(1999991.89), "1999992");
        assert_eq!(significant(1999991890007.1956), "1.999992e12");
        assert_eq!(significant(0.0012345678), "0.001234568");
        assert_eq!(significant(-1.1842378929335002e-15), "-1.184238e-15");
        assert_eq!(significant(9.9999996), "10.00000");
        assert_eq!(significant(0.0), "0");
        assert_eq!(significant(f64::NAN), "NaN");
    }
}
