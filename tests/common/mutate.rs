//! A stable-toolchain fuzzer for our safetensors-based files (issue 12, part 5): raw byte
//! mutations of valid files, and structure-aware mutations that edit the header (shapes,
//! dtypes, offsets, names, metadata) or tensor values and then re-sign the content checksum, so
//! mutants get past the checksum into the loaders' deeper checks. Deterministic (ChaCha).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::time::Instant;

use datagen::rng::{SceneRng, Stream};

pub struct Mutator(pub SceneRng);

const INTERESTING_U64: [u64; 9] = [0, 1, 7, 8, 255, 1 << 20, 1 << 32, (1 << 63) - 1, u64::MAX];
const INTERESTING_DIMS: [i64; 9] = [0, 1, 2, 15, 16, 17, 1 << 20, 1 << 40, -1];
const INTERESTING_F64: [f64; 9] =
    [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e300, -1e300, f64::MIN_POSITIVE, 5e-324];
const INTERESTING_STR: [&str; 10] =
    ["", "NaN", "-1", "0", "99999999999999999999999", "[]", "[\"a\"]", "{", "1e400", "null"];
const DTYPES: [&str; 7] = ["F32", "F64", "U8", "U32", "I64", "BF16", "BOOL"];

impl Mutator {
    pub fn new(tag: &str) -> Self {
        Mutator(SceneRng::new(tag, Stream::Labels))
    }
    fn below(&mut self, n: usize) -> usize {
        self.0.below(n.max(1) as u64) as usize
    }

    /// One to four raw byte edits: bit flips, interesting bytes, insertions, deletions,
    /// duplications, truncation, and header-length rewrites.
    pub fn raw(&mut self, seed: &[u8]) -> Vec<u8> {
        let mut b = seed.to_vec();
        for _ in 0..1 + self.below(4) {
            let n = b.len();
            match self.below(7) {
                0 if n > 0 => {
                    let i = self.below(n);
                    b[i] ^= 1 << self.below(8);
                }
                1 if n > 0 => {
                    let i = self.below(n);
                    b[i] = [0, 0xff, 0x7f, 0x80, b'"', b'{', b'0'][self.below(7)];
                }
                2 => {
                    let i = self.below(n + 1);
                    let k = 1 + self.below(16);
                    let ins: Vec<u8> = (0..k).map(|_| self.below(256) as u8).collect();
                    b.splice(i..i, ins);
                }
                3 if n > 1 => {
                    let i = self.below(n);
                    let k = 1 + self.below((n - i).min(64));
                    b.drain(i..i + k);
                }
                4 if n > 1 => {
                    let i = self.below(n);
                    let k = 1 + self.below((n - i).min(64));
                    let dup = b[i..i + k].to_vec();
                    b.splice(i..i, dup);
                }
                5 => b.truncate(self.below(n + 1)),
                _ if n >= 8 => {
                    let v = INTERESTING_U64[self.below(INTERESTING_U64.len())];
                    b[..8].copy_from_slice(&v.to_le_bytes());
                }
                _ => {}
            }
        }
        b
    }

    /// A structure-aware mutant: edit the parsed header or tensor values, then re-sign.
    pub fn structured(&mut self, seed: &[u8]) -> Vec<u8> {
        // Seeds are valid files written by our encoder.
        let n = u64::from_le_bytes(seed[..8].try_into().unwrap()) as usize;
        let mut header: serde_json::Map<String, serde_json::Value> = serde_json::from_slice(&seed[8..8 + n]).unwrap();
        let mut body = seed[8 + n..].to_vec();
        let names: Vec<String> = header.keys().filter(|k| *k != "__metadata__").cloned().collect();
        let name = names[self.below(names.len())].clone();
        for _ in 0..1 + self.below(3) {
            match self.below(8) {
                0 => {
                    // A shape edit: one dimension to an interesting value, or a dimension added or dropped.
                    let Some(shape) =
                        header.get_mut(&name).and_then(|e| e.get_mut("shape")).and_then(|s| s.as_array_mut())
                    else {
                        continue;
                    };
                    match self.below(3) {
                        0 if !shape.is_empty() => {
                            let i = self.below(shape.len());
                            shape[i] = INTERESTING_DIMS[self.below(INTERESTING_DIMS.len())].into();
                        }
                        1 => shape.push(INTERESTING_DIMS[self.below(4)].into()),
                        _ => {
                            shape.pop();
                        }
                    }
                }
                1 => {
                    let d = DTYPES[self.below(DTYPES.len())];
                    if let Some(e) = header.get_mut(&name).and_then(|e| e.as_object_mut()) {
                        e.insert("dtype".into(), d.into());
                    }
                }
                2 => {
                    let Some(offs) =
                        header.get_mut(&name).and_then(|e| e.get_mut("data_offsets")).and_then(|s| s.as_array_mut())
                    else {
                        continue;
                    };
                    if offs.len() != 2 {
                        continue;
                    }
                    let i = self.below(2);
                    let v = offs[i].as_u64().unwrap_or(0);
                    offs[i] = [0, v.saturating_sub(1), v + 1, v + 4, 1 << 40][self.below(5)].into();
                }
                3 => {
                    // Rename, drop or duplicate a tensor entry.
                    let Some(entry) = header.get(&name).cloned() else { continue };
                    match self.below(3) {
                        0 => {
                            header.remove(&name);
                            header.insert(format!("{name}x"), entry);
                        }
                        1 => {
                            header.remove(&name);
                        }
                        _ => {
                            header.insert(format!("net.{}.weight", 2 * (10 + self.below(100))), entry);
                        }
                    }
                }
                4 | 5 => {
                    // Metadata: a key set to an interesting string, or removed.
                    let Some(meta) = header.get_mut("__metadata__").and_then(|m| m.as_object_mut()) else { continue };
                    let keys: Vec<String> = meta.keys().cloned().collect();
                    if keys.is_empty() {
                        continue;
                    }
                    let k = keys[self.below(keys.len())].clone();
                    if self.below(4) == 0 {
                        meta.remove(&k);
                    } else {
                        meta.insert(k, INTERESTING_STR[self.below(INTERESTING_STR.len())].into());
                    }
                }
                _ if body.len() >= 8 => {
                    // A value: 4 or 8 bytes at an aligned offset to an interesting float.
                    let x = INTERESTING_F64[self.below(INTERESTING_F64.len())];
                    if self.below(2) == 0 {
                        let i = 4 * self.below(body.len() / 4);
                        body[i..i + 4].copy_from_slice(&(x as f32).to_le_bytes());
                    } else {
                        let i = 8 * self.below(body.len() / 8);
                        body[i..i + 8].copy_from_slice(&x.to_le_bytes());
                    }
                }
                _ => {}
            }
        }
        let encode = |header: &serde_json::Map<String, serde_json::Value>, body: &[u8]| {
            let mut h = serde_json::to_vec(header).unwrap();
            while !h.len().is_multiple_of(8) {
                h.push(b' ');
            }
            let mut out = (h.len() as u64).to_le_bytes().to_vec();
            out.extend_from_slice(&h);
            out.extend_from_slice(body);
            out
        };
        let mut out = encode(&header, &body);
        // Re-sign when the mutant still parses, so the loader's own checks are what refuse it.
        if let Ok(st) = safetensors::SafeTensors::deserialize(&out) {
            let sum = datagen::tensorfile::content_checksum(&st);
            if let Some(m) = header.get_mut("__metadata__").and_then(|m| m.as_object_mut()) {
                m.insert("content_sha256".into(), sum.into());
                out = encode(&header, &body);
            }
        }
        out
    }

    /// Half raw, half structured.
    pub fn any(&mut self, seed: &[u8]) -> Vec<u8> {
        if self.below(2) == 0 { self.raw(seed) } else { self.structured(seed) }
    }
}

/// What a fuzz campaign did.
#[derive(Debug, Default)]
pub struct Campaign {
    pub executions: u64,
    pub accepted: u64,
    pub slowest_seconds: f64,
}

impl Mutator {
    /// A text mutant: raw byte edits, or one number token replaced by a hostile value.
    pub fn text(&mut self, seed: &[u8]) -> Vec<u8> {
        if self.below(2) == 0 {
            return self.raw(seed);
        }
        let starts: Vec<usize> = (0..seed.len())
            .filter(|&i| seed[i].is_ascii_digit() && (i == 0 || !seed[i - 1].is_ascii_alphanumeric()))
            .collect();
        if starts.is_empty() {
            return self.raw(seed);
        }
        let at = starts[self.below(starts.len())];
        let end =
            (at..seed.len()).find(|&i| !(seed[i].is_ascii_digit() || b".e-+".contains(&seed[i]))).unwrap_or(seed.len());
        const HOSTILE: [&str; 12] =
            ["nan", "inf", "-inf", "-1", "0", "1e400", "-0.0", "1e300", "\"x\"", "[]", "99999999999999999999", "3.0.0"];
        let mut b = seed[..at].to_vec();
        b.extend_from_slice(HOSTILE[self.below(HOSTILE.len())].as_bytes());
        b.extend_from_slice(&seed[end..]);
        b
    }
}

/// Run `target` on `executions` mutants of `seeds`; a panic saves the input under
/// `tests/data/fuzz-crashes/` and fails. `target` returns whether the input was accepted.
pub fn campaign(tag: &str, seeds: &[Vec<u8>], executions: u64, target: impl FnMut(&[u8]) -> bool) -> Campaign {
    campaign_with(tag, seeds, executions, Mutator::any, target)
}

/// [`campaign`] with a chosen mutation (e.g. [`Mutator::text`] for text formats).
pub fn campaign_with(
    tag: &str,
    seeds: &[Vec<u8>],
    executions: u64,
    mutate: fn(&mut Mutator, &[u8]) -> Vec<u8>,
    mut target: impl FnMut(&[u8]) -> bool,
) -> Campaign {
    let mut m = Mutator::new(tag);
    let mut c = Campaign::default();
    for k in 0..executions {
        let seed = &seeds[k as usize % seeds.len()];
        let input = if k < seeds.len() as u64 { seed.clone() } else { mutate(&mut m, seed) };
        let t0 = Instant::now();
        let r = catch_unwind(AssertUnwindSafe(|| target(&input)));
        c.slowest_seconds = c.slowest_seconds.max(t0.elapsed().as_secs_f64());
        match r {
            Ok(accepted) => c.accepted += accepted as u64,
            Err(_) => {
                let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz-crashes");
                std::fs::create_dir_all(&dir).unwrap();
                let p = dir.join(format!("{tag}-{k}.bin"));
                std::fs::write(&p, &input).unwrap();
                panic!("{tag}: execution {k} panicked; input saved to {}", p.display());
            }
        }
        c.executions += 1;
    }
    c
}
