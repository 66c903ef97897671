//! Deterministic safetensors files, written atomically.
//!
//! The `safetensors` crate serialises `__metadata__` from a `std::HashMap`, whose iteration
//! order is randomised per process, so two runs would write different bytes for identical
//! content. We therefore write the (tiny, fully specified) format ourselves: sorted metadata,
//! tensors ordered by alignment then name, header padded to 8 bytes. Reading and structural
//! validation stay with the `safetensors` crate.
//!
//! Every file carries `content_sha256`: SHA-256 over each tensor, in name order, of its name,
//! dtype, shape and little-endian bytes. [`content_checksum`] recomputes it from a parsed file.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use safetensors::{Dtype, SafeTensors};
use sha2::{Digest, Sha256};

use crate::error::{DatagenError, Result};

/// A tensor to write: name, shape and its values.
pub struct Tensor<'a> {
    pub name: &'a str,
    pub shape: Vec<usize>,
    pub data: Values<'a>,
}

/// The element types our files use.
pub enum Values<'a> {
    F64(&'a [f64]),
    F32(&'a [f32]),
    U32(&'a [u32]),
    U8(&'a [u8]),
}

impl Values<'_> {
    fn dtype(&self) -> Dtype {
        match self {
            Values::F64(_) => Dtype::F64,
            Values::F32(_) => Dtype::F32,
            Values::U32(_) => Dtype::U32,
            Values::U8(_) => Dtype::U8,
        }
    }
    fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::F32(v) => v.len(),
            Values::U32(v) => v.len(),
            Values::U8(v) => v.len(),
        }
    }
    fn bytes(&self) -> Vec<u8> {
        match self {
            Values::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Values::U8(v) => v.to_vec(),
        }
    }
}

fn hash_tensor(h: &mut Sha256, name: &str, dtype: Dtype, shape: &[usize], bytes: &[u8]) {
    h.update((name.len() as u64).to_le_bytes());
    h.update(name.as_bytes());
    h.update(format!("{dtype:?}").as_bytes());
    h.update((shape.len() as u64).to_le_bytes());
    for &d in shape {
        h.update((d as u64).to_le_bytes());
    }
    h.update(bytes);
}

/// Encode tensors and metadata as safetensors bytes; `content_sha256` is added to the metadata.
pub fn encode(tensors: &[Tensor<'_>], metadata: &BTreeMap<String, String>) -> Vec<u8> {
    let mut order: Vec<&Tensor> = tensors.iter().collect();
    for t in &order {
        assert_eq!(t.shape.iter().product::<usize>(), t.data.len(), "shape of {} does not match its data", t.name);
    }
    // Largest element first keeps every tensor aligned to its element size (header is 8-aligned).
    order.sort_by(|a, b| b.data.dtype().bitsize().cmp(&a.data.dtype().bitsize()).then(a.name.cmp(b.name)));

    let mut meta = metadata.clone();
    meta.insert("content_sha256".into(), content_sha256(tensors));

    let mut header = serde_json::Map::new();
    header.insert("__metadata__".into(), serde_json::to_value(&meta).expect("strings serialise"));
    let mut body = Vec::new();
    for t in order {
        let bytes = t.data.bytes();
        let entry = serde_json::json!({
            "dtype": format!("{:?}", t.data.dtype()),
            "shape": t.shape,
            "data_offsets": [body.len(), body.len() + bytes.len()],
        });
        header.insert(t.name.to_string(), entry);
        body.extend_from_slice(&bytes);
    }
    let mut head = serde_json::to_vec(&header).expect("header serialises");
    while !head.len().is_multiple_of(8) {
        head.push(b' ');
    }
    let mut out = Vec::with_capacity(8 + head.len() + body.len());
    out.extend_from_slice(&(head.len() as u64).to_le_bytes());
    out.extend_from_slice(&head);
    out.extend_from_slice(&body);
    out
}

/// The `content_sha256` that [`encode`] records for these tensors: the identity of a file's
/// content, independent of its metadata and layout.
pub fn content_sha256(tensors: &[Tensor<'_>]) -> String {
    let mut by_name: Vec<&Tensor> = tensors.iter().collect();
    by_name.sort_by_key(|t| t.name);
    let mut h = Sha256::new();
    for t in by_name {
        hash_tensor(&mut h, t.name, t.data.dtype(), &t.shape, &t.data.bytes());
    }
    hex(&h.finalize())
}

/// Recompute `content_sha256` of a parsed file.
pub fn content_checksum(st: &SafeTensors<'_>) -> String {
    let mut names: Vec<String> = st.names().into_iter().map(|s| s.to_string()).collect();
    names.sort();
    let mut h = Sha256::new();
    for n in names {
        let v = st.tensor(&n).expect("name came from the file");
        hash_tensor(&mut h, &n, v.dtype(), v.shape(), v.data());
    }
    hex(&h.finalize())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of `bytes` as lowercase hex (a file's identity in run records).
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Parse a file's bytes, verify its checksum and return its metadata (sorted).
pub fn parse_verified<'a>(path: &Path, bytes: &'a [u8]) -> Result<(SafeTensors<'a>, BTreeMap<String, String>)> {
    let (_, meta) = SafeTensors::read_metadata(bytes)
        .map_err(|e| DatagenError::Malformed { path: path.into(), why: e.to_string() })?;
    let st = SafeTensors::deserialize(bytes)
        .map_err(|e| DatagenError::Malformed { path: path.into(), why: e.to_string() })?;
    let meta: BTreeMap<String, String> = meta.metadata().clone().unwrap_or_default().into_iter().collect();
    let recorded = meta.get("content_sha256").cloned().ok_or_else(|| DatagenError::Metadata {
        path: path.into(),
        key: "content_sha256".into(),
        expected: "a SHA-256 hex digest".into(),
        found: None,
    })?;
    let computed = content_checksum(&st);
    if recorded != computed {
        return Err(DatagenError::Checksum { path: path.into(), recorded, computed });
    }
    Ok((st, meta))
}

/// Read a regular file of at most `max` bytes. A directory, a device (`/dev/zero`), a FIFO or
/// an oversized file is refused before anything is read, and the read itself stops at
/// `max + 1` bytes, so a file that grows meanwhile cannot exhaust memory either.
pub fn read_bounded(path: &Path, max: u64) -> Result<Vec<u8>> {
    use std::io::Read;
    let io = |source| DatagenError::Io { path: path.into(), source };
    let refuse = |why: String| DatagenError::Refused { path: path.into(), why };
    let file = std::fs::File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(refuse("not a regular file".into()));
    }
    if meta.len() > max {
        return Err(refuse(format!("{} bytes, more than the {max} this loader reads", meta.len())));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(max + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > max {
        return Err(refuse(format!("grew past {max} bytes while being read")));
    }
    Ok(bytes)
}

/// Write `bytes` to `path` atomically and durably: a fresh temporary file in the same
/// directory (random name, created exclusively, so no symlink or stale file is followed),
/// fsync, rename, fsync of the directory. With `overwrite == false` an existing file is an
/// error and is left untouched, also one created between the check and the rename (the final
/// step is a no-clobber link, not a rename).
pub fn write_atomic(path: &Path, bytes: &[u8], overwrite: bool) -> Result<()> {
    let io = |source| DatagenError::Io { path: path.into(), source };
    if !overwrite && std::fs::symlink_metadata(path).is_ok() {
        return Err(DatagenError::Exists { path: path.into() });
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if path.file_name().is_none() {
        return Err(io(std::io::Error::other("path has no file name")));
    }
    let mut builder = tempfile::Builder::new();
    builder.prefix(".aureole-").suffix(".tmp");
    // tempfile creates 0600 files; outputs are ordinary files (0644, less the umask).
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644));
    // (tempfile's own message names its random temporary file, which the user never asked for.)
    let mut tmp = builder.tempfile_in(dir).map_err(|e| {
        let why = match e.kind() {
            std::io::ErrorKind::NotFound => format!("the folder {} does not exist", dir.display()),
            std::io::ErrorKind::PermissionDenied => format!("no permission to write in {}", dir.display()),
            kind => format!("cannot create a file in {}: {kind}", dir.display()),
        };
        io(std::io::Error::new(e.kind(), why))
    })?;
    tmp.write_all(bytes).map_err(io)?;
    tmp.as_file().sync_all().map_err(io)?;
    if overwrite {
        tmp.persist(path).map_err(|e| io(e.error))?;
    } else {
        tmp.persist_noclobber(path).map_err(|e| {
            if e.error.kind() == std::io::ErrorKind::AlreadyExists {
                DatagenError::Exists { path: path.into() }
            } else {
                io(e.error)
            }
        })?;
    }
    // The rename is durable only once the directory entry is on disk.
    if let Ok(d) = std::fs::File::open(dir) {
        d.sync_all().map_err(io)?;
    }
    Ok(())
}
