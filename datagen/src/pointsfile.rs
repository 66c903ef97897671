//! Point receivers in bulk: a safetensors file named by a scene file's
//! `[receivers] layout = "points_file"` (docs/SCENES.md). Inline TOML points reach the scene
//! file's 64 MiB cap at a few hundred thousand receivers; a G-buffer of a real image has 10^5-10^6
//! of them, each with its normal and albedo, so they come as three tensors instead:
//!
//! - `positions`: `[N, 3]`, `1 <= N <=` [`MAX_RECEIVERS`];
//! - `normals`: `[N, 3]`, or `[1, 3]` for one normal shared by every point;
//! - `albedo`: `[N, 3]` (linear RGB in [0, 1]), or `[1, 3]` for one shared albedo.
//!
//! Each is F64, or F32 (widened to f64 exactly). Nothing else may be in the file. A file that
//! carries `content_sha256` (what [`encode`] and [`crate::tensorfile`] write) is checked against
//! it; one written by another tool (`safetensors.numpy.save_file`) need not carry it.
//!
//! Invariants: a points file is read through [`crate::tensorfile::read_bounded`] (a regular
//! file of at most [`MAX_POINTS_FILE_BYTES`]), and every shape is checked before any value is
//! read, so a hostile header gets a [`DatagenError`] naming the file and the tensor, never a
//! panic or an allocation it declares; the values it yields go through the same checks as
//! inline points (finite, in range, normals of nonzero length, albedo in [0, 1], no receiver
//! inside a sphere: [`crate::scenefile::parse`]), so a scene read from a points file is the
//! scene the same points written inline would be, bit for bit.

use std::collections::BTreeMap;
use std::path::Path;

use safetensors::{Dtype, SafeTensors};

use crate::error::{DatagenError, Result};
use crate::receivers::MAX_RECEIVERS;
use crate::tensorfile::{self, Tensor, Values};

/// The tensors a points file holds, in the order they are described.
pub const TENSORS: [&str; 3] = ["positions", "normals", "albedo"];

/// Largest points file read: three F64 `[MAX_RECEIVERS, 3]` tensors and a 1 MiB header.
pub const MAX_POINTS_FILE_BYTES: u64 = 3 * (MAX_RECEIVERS as u64) * 3 * 8 + (1 << 20);

/// The receivers a points file describes, with one normal and albedo per point (a shared one
/// repeated).
#[derive(Clone, Debug, PartialEq)]
pub struct PointsData {
    pub positions: Vec<[f64; 3]>,
    pub normals: Vec<[f64; 3]>,
    pub albedo: Vec<[f64; 3]>,
}

impl PointsData {
    /// A scene's point receivers as a points file holds them (`None` for a grid).
    pub fn of(scene: &crate::Scene) -> Option<Self> {
        let crate::scene::Receivers::Points(p) = &scene.receivers else { return None };
        Some(PointsData {
            positions: p.positions.iter().map(|v| v.to_array()).collect(),
            normals: p.normals.iter().map(|v| v.to_array()).collect(),
            albedo: scene.albedo.clone(),
        })
    }
}

/// Read and check a points file (shapes and dtypes; the values are checked by the scene file's
/// parser, as inline points are).
pub fn load(path: &Path) -> Result<PointsData> {
    let bytes = tensorfile::read_bounded(path, MAX_POINTS_FILE_BYTES)?;
    decode(path, &bytes)
}

/// [`load`] of bytes already read (`path` names them in errors).
pub fn decode(path: &Path, bytes: &[u8]) -> Result<PointsData> {
    let refuse =
        |field: &str, why: String| DatagenError::SceneFile { path: path.into(), line: None, field: field.into(), why };
    let malformed = |e: safetensors::SafeTensorError| DatagenError::Malformed { path: path.into(), why: e.to_string() };
    // The header alone first: its tensor count and names are checked before the crate walks
    // every entry's offsets.
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(malformed)?;
    let described = header.tensors();
    // (The first unknown name in sorted order, so the message does not depend on hashing.)
    if let Some(name) = described.keys().filter(|n| !TENSORS.contains(&n.as_str())).min() {
        return Err(refuse(name, format!("unknown tensor: a points file holds exactly {}", TENSORS.join(", "))));
    }
    let st = SafeTensors::deserialize(bytes).map_err(malformed)?;
    let metadata: BTreeMap<String, String> = header.metadata().clone().unwrap_or_default().into_iter().collect();
    if let Some(recorded) = metadata.get("content_sha256") {
        let computed = tensorfile::content_checksum(&st);
        if *recorded != computed {
            return Err(DatagenError::Checksum { path: path.into(), recorded: recorded.clone(), computed });
        }
    }
    let rows = |name: &str, shared: bool| -> Result<Vec<[f64; 3]>> {
        let t = st
            .tensor(name)
            .map_err(|_| refuse(name, format!("missing: a points file holds {}", TENSORS.join(", "))))?;
        let shape = t.shape();
        let n = match shape {
            [n, 3] if (1..=MAX_RECEIVERS).contains(n) => *n,
            _ => {
                let want = if shared { "[N, 3] or [1, 3]" } else { "[N, 3]" };
                return Err(refuse(name, format!("shape {shape:?}, expected {want} with 1 <= N <= {MAX_RECEIVERS}")));
            }
        };
        let values: Vec<f64> = match t.dtype() {
            Dtype::F64 => {
                t.data().chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes"))).collect()
            }
            Dtype::F32 => {
                t.data().chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")) as f64).collect()
            }
            other => return Err(refuse(name, format!("dtype {other:?}, expected F64 or F32"))),
        };
        // (The crate checked that the data is exactly the shape's size.)
        debug_assert_eq!(values.len(), n * 3);
        Ok(values.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
    };
    let positions = rows("positions", false)?;
    let n = positions.len();
    let per_point = |name: &str| -> Result<Vec<[f64; 3]>> {
        let v = rows(name, true)?;
        match v.len() {
            1 => Ok(vec![v[0]; n]),
            m if m == n => Ok(v),
            m => Err(refuse(name, format!("{m} rows for {n} positions: give one row for all, or one per point"))),
        }
    };
    let normals = per_point("normals")?;
    let albedo = per_point("albedo")?;
    Ok(PointsData { positions, normals, albedo })
}

/// A points file's bytes (F64 tensors, with `content_sha256`): every point's normal and
/// albedo, or one shared row where all are equal.
pub fn encode(points: &PointsData) -> Vec<u8> {
    let flat = |rows: &[[f64; 3]]| -> Vec<f64> {
        match rows.split_first() {
            Some((first, rest)) if rest.iter().all(|r| r == first) => first.to_vec(),
            _ => rows.iter().flatten().copied().collect(),
        }
    };
    let positions: Vec<f64> = points.positions.iter().flatten().copied().collect();
    let (normals, albedo) = (flat(&points.normals), flat(&points.albedo));
    fn tensor<'a>(name: &'a str, v: &'a [f64]) -> Tensor<'a> {
        Tensor { name, shape: vec![v.len() / 3, 3], data: Values::F64(v) }
    }
    let tensors = [tensor("positions", &positions), tensor("normals", &normals), tensor("albedo", &albedo)];
    let mut metadata = BTreeMap::new();
    metadata.insert("format".to_string(), "aureole points file".to_string());
    tensorfile::encode(&tensors, &metadata)
}
