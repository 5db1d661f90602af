//! Safetensors files with string metadata, owned in and out: the data engine's shards and the stored
//! prompt embeddings. (candle's own safetensors helpers drop the metadata.)

use std::collections::HashMap;
use std::path::Path;

pub use safetensors::Dtype;

use crate::base::error::{Error, Result};

/// One tensor: element type, shape and little-endian bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct RawTensor {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    pub bytes: Vec<u8>,
}

impl RawTensor {
    pub fn f32(values: &[f32], shape: Vec<usize>) -> Self {
        RawTensor {
            dtype: Dtype::F32,
            shape,
            bytes: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        }
    }
    pub fn u8(values: Vec<u8>) -> Self {
        RawTensor {
            dtype: Dtype::U8,
            shape: vec![values.len()],
            bytes: values,
        }
    }
    pub fn i64(values: &[i64]) -> Self {
        RawTensor {
            dtype: Dtype::I64,
            shape: vec![values.len()],
            bytes: values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        }
    }
    pub fn to_f32(&self) -> Vec<f32> {
        self.bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    }
    pub fn to_i64(&self) -> Vec<i64> {
        self.bytes
            .chunks_exact(8)
            .map(|b| i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
            .collect()
    }
}

/// Tensors by name and the string metadata of one file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TensorFile {
    pub tensors: HashMap<String, RawTensor>,
    pub metadata: HashMap<String, String>,
}

fn file_err(path: &Path, message: String) -> Error {
    Error::Model {
        path: path.to_path_buf(),
        message,
    }
}

impl TensorFile {
    pub fn write(&self, path: &Path) -> Result<()> {
        let mut views = Vec::with_capacity(self.tensors.len());
        for (name, t) in &self.tensors {
            let view = safetensors::tensor::TensorView::new(t.dtype, t.shape.clone(), &t.bytes)
                .map_err(|e| file_err(path, format!("tensor `{name}`: {e}")))?;
            views.push((name.as_str(), view));
        }
        let bytes = safetensors::serialize(views, Some(self.metadata.clone()))
            .map_err(|e| file_err(path, e.to_string()))?;
        std::fs::write(path, bytes).map_err(|source| Error::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let st = safetensors::SafeTensors::deserialize(&bytes)
            .map_err(|e| file_err(path, format!("not a safetensors file: {e}")))?;
        let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes)
            .map_err(|e| file_err(path, format!("bad header: {e}")))?;
        let tensors = st
            .tensors()
            .into_iter()
            .map(|(name, view)| {
                (
                    name,
                    RawTensor {
                        dtype: view.dtype(),
                        shape: view.shape().to_vec(),
                        bytes: view.data().to_vec(),
                    },
                )
            })
            .collect();
        Ok(TensorFile {
            tensors,
            metadata: meta.metadata().clone().unwrap_or_default(),
        })
    }

    /// A metadata entry, or an error naming the file and the key.
    pub fn meta(&self, path: &Path, key: &str) -> Result<&str> {
        self.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| file_err(path, format!("metadata has no `{key}`")))
    }

    /// A tensor of the given type, or an error naming the file, the tensor and what was found.
    pub fn tensor(&self, path: &Path, name: &str, dtype: Dtype) -> Result<&RawTensor> {
        let t = self
            .tensors
            .get(name)
            .ok_or_else(|| file_err(path, format!("no tensor `{name}`")))?;
        if t.dtype != dtype {
            return Err(file_err(
                path,
                format!("tensor `{name}` is {:?}, expected {dtype:?}", t.dtype),
            ));
        }
        Ok(t)
    }
}
