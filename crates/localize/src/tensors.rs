//! Named tensors in a safetensors file (the format `python_train` writes its small models in) and
//! the dense layers read from them: shared by the localization model and the body decoder of the
//! `reconstruct` crate.

use std::collections::BTreeMap;

use safetensors::{Dtype, SafeTensors};
use spectrum::Recipe;

/// A Linear layer y = W x + b (f32).
pub struct Dense {
    pub rows: usize,
    pub cols: usize,
    /// Row-major rows × cols.
    pub weight: Vec<f32>,
    pub bias: Vec<f32>,
}

impl Dense {
    /// `out` = W x + b.
    pub fn apply(&self, x: &[f32], out: &mut Vec<f32>) {
        out.clear();
        out.extend(
            self.weight
                .chunks_exact(self.cols)
                .zip(&self.bias)
                .map(|(row, b)| row.iter().zip(x).map(|(w, v)| w * v).sum::<f32>() + b),
        );
    }
}

/// Typed reads of named tensors, with errors that name the tensor (`bad` turns a message into
/// the caller's error).
pub struct Reader<'a, E, F: Fn(String) -> E> {
    pub st: &'a SafeTensors<'a>,
    pub bad: &'a F,
}

impl<E, F: Fn(String) -> E> Reader<'_, E, F> {
    pub fn view(&self, name: &str) -> Result<safetensors::tensor::TensorView<'_>, E> {
        self.st
            .tensor(name)
            .map_err(|_| (self.bad)(format!("no tensor {name:?}")))
    }

    /// F32 or F16 (widened) values and the shape.
    pub fn floats(&self, name: &str) -> Result<(Vec<f32>, Vec<usize>), E> {
        let v = self.view(name)?;
        let d = v.data();
        let out = match v.dtype() {
            Dtype::F32 => d
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
            Dtype::F16 => d
                .chunks_exact(2)
                .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
                .collect(),
            other => {
                return Err((self.bad)(format!(
                    "{name}: dtype {other:?}, expected F32 or F16"
                )))
            }
        };
        Ok((out, v.shape().to_vec()))
    }

    /// U16, U32 or non-negative I64 values (as u32) and the shape.
    pub fn indices(&self, name: &str) -> Result<(Vec<u32>, Vec<usize>), E> {
        let v = self.view(name)?;
        let d = v.data();
        let out: Vec<u32> = match v.dtype() {
            Dtype::U16 => d
                .chunks_exact(2)
                .map(|b| u16::from_le_bytes([b[0], b[1]]) as u32)
                .collect(),
            Dtype::U32 => d
                .chunks_exact(4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
            Dtype::I64 => d
                .chunks_exact(8)
                .map(|b| i64::from_le_bytes(b.try_into().expect("8 bytes")))
                .map(|i| {
                    u32::try_from(i)
                        .map_err(|_| (self.bad)(format!("{name}: index {i} out of range")))
                })
                .collect::<Result<_, _>>()?,
            other => {
                return Err((self.bad)(format!(
                    "{name}: dtype {other:?}, expected an integer type"
                )))
            }
        };
        Ok((out, v.shape().to_vec()))
    }

    /// `{prefix}.weight` (rows × cols) and `{prefix}.bias` (rows).
    pub fn dense(&self, prefix: &str, cols: usize) -> Result<Dense, E> {
        let (weight, shape) = self.floats(&format!("{prefix}.weight"))?;
        let (bias, _) = self.floats(&format!("{prefix}.bias"))?;
        if shape.len() != 2 || shape[1] != cols || bias.len() != shape[0] {
            return Err((self.bad)(format!(
                "{prefix}: weight {shape:?} and bias ({}) do not take {cols} inputs",
                bias.len()
            )));
        }
        Ok(Dense {
            rows: shape[0],
            cols,
            weight,
            bias,
        })
    }
}

/// A small model file: its tensors, its metadata (checked to say `format`) and its `recipe`.
pub struct ModelFile<'a> {
    pub tensors: SafeTensors<'a>,
    pub metadata: BTreeMap<String, String>,
    pub recipe: Recipe,
}

/// Opens a model file written by `python_train` (safetensors with a `format` and a JSON `recipe`
/// in its metadata), `bad` turning a message into the caller's error.
pub fn open<'a, E>(
    bytes: &'a [u8],
    format: &str,
    bad: &impl Fn(String) -> E,
) -> Result<ModelFile<'a>, E> {
    let tensors =
        SafeTensors::deserialize(bytes).map_err(|e| bad(format!("not safetensors: {e}")))?;
    let (_, header) =
        SafeTensors::read_metadata(bytes).map_err(|e| bad(format!("not safetensors: {e}")))?;
    let metadata: BTreeMap<String, String> = header
        .metadata()
        .clone()
        .unwrap_or_default()
        .into_iter()
        .collect();
    match metadata.get("format") {
        Some(f) if f == format => {}
        Some(f) => return Err(bad(format!("format {f:?}, this build reads {format:?}"))),
        None => return Err(bad(format!("no `format` metadata (expected {format:?})"))),
    }
    let recipe: Recipe = metadata
        .get("recipe")
        .ok_or_else(|| bad("no `recipe` metadata".into()))
        .and_then(|r| {
            serde_json::from_str(r).map_err(|e| bad(format!("bad `recipe` metadata: {e}")))
        })?;
    Ok(ModelFile {
        tensors,
        metadata,
        recipe,
    })
}
