//! The determinism contract of the forward pass: the same bits on every CPU. Our kernels compute
//! one canonical sequence of correctly rounded operations (fused multiply-adds in a fixed order;
//! unit test `blocked_kernel_is_bit_identical_to_the_naive_forward`), and a CPU without FMA
//! instructions computes each fused step in software (`fma_soft`, checked against the
//! instruction by unit test `software_fma_is_the_correctly_rounded_fma`; its whole forward pass
//! is compared below). The one library call left is the sigmoid's `expf`, for which glibc picks
//! an FMA or an SSE2 implementation at run time. This test runs the same evaluation in a child
//! process with glibc's FMA, AVX2 and AVX-512 variants masked off (`GLIBC_TUNABLES`) and
//! compares every output bit, so a CPU without FMA is simulated on this one.

use std::process::Command;

const CHILD: &str = "AUREOLE_CPU_FEATURES_CHILD";

/// Every term of scene 100 through the shipped prior, with every kernel this CPU has; the
/// outputs' bits folded into one line.
fn outputs_digest() -> String {
    let ck = infer::Checkpoint::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../checkpoints/prior.safetensors"
    )))
    .unwrap();
    let s = datagen::Scene::generate(100);
    let c = s.canonical_spheres().unwrap();
    let mut x: Vec<f64> = Vec::new();
    for i in 0..datagen::scene::RECEIVERS {
        for j in 0..datagen::scene::EMITTERS {
            x.extend(s.features(i, j, &c));
        }
    }
    // Also extreme logits, where expf's rounding matters most.
    for k in 0..4096 {
        x.extend((0..16).map(|f| ((k * 16 + f) as f64 * 0.37).sin() * 40.0));
    }
    let rows = x.len() / 16;
    let mut digest = String::new();
    for k in infer::Kernel::available() {
        let mut out = vec![0.0f32; rows];
        ck.predict_with(&x, &mut out, k);
        // FNV-1a over the bits.
        let mut h: u64 = 0xcbf29ce484222325;
        for v in &out {
            for b in v.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x100000001b3);
            }
        }
        digest += &format!("{k:?}={h:016x} ");
    }
    // The no-FMA path (every fused step in software) on the first 8,192 scene rows and the
    // extreme rows.
    let few: Vec<f64> = x[..8192 * 16].iter().chain(&x[x.len() - 4096 * 16..]).copied().collect();
    let (mut soft, mut fast) = (vec![0.0f32; few.len() / 16], vec![0.0f32; few.len() / 16]);
    ck.predict_without_fma_instructions(&few, &mut soft);
    ck.predict_into(&few, &mut fast);
    let same = soft.iter().zip(&fast).all(|(a, b)| a.to_bits() == b.to_bits());
    digest += &format!("software_fma_matches={same}");
    digest
}

#[test]
fn outputs_do_not_depend_on_the_cpus_fma_or_vector_units() {
    if std::env::var_os(CHILD).is_some() {
        println!("DIGEST {}", outputs_digest());
        return;
    }
    let here = outputs_digest();
    // All kernels agree with each other.
    assert!(here.ends_with("software_fma_matches=true"), "the no-FMA path differs: {here}");
    let values: Vec<&str> = here
        .split_whitespace()
        .filter(|kv| !kv.starts_with("software"))
        .map(|kv| kv.split_once('=').unwrap().1)
        .collect();
    assert!(values.windows(2).all(|w| w[0] == w[1]), "kernels disagree: {here}");
    let exe = std::env::current_exe().unwrap();
    let child = Command::new(exe)
        .args([
            "--exact",
            "outputs_do_not_depend_on_the_cpus_fma_or_vector_units",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env(CHILD, "1")
        // glibc >= 2.33 names: mask the FMA/AVX2/AVX-512 ifunc variants (expf falls back to SSE2).
        .env("GLIBC_TUNABLES", "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4,-AVX512F,-AVX_Fast_Unaligned_Load")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&child.stdout);
    let line =
        text.lines().find_map(|l| l.split_once("DIGEST ").map(|p| p.1)).unwrap_or_else(|| panic!("child said: {text}"));
    // The child's kernels are those of this CPU (our dispatch reads CPUID, not glibc), so the
    // digests compare one to one; only expf's implementation differs.
    assert_eq!(line.trim(), here.trim(), "outputs depend on glibc's expf variant");
}
