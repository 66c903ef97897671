//! The instruction sets this workspace's vector kernels dispatch on at run time (the oracle's
//! [`crate::oracle::SegmentBatch`] and `infer`'s forward pass). Every kernel of a function gives
//! bit-identical results; the choice changes speed only.

/// An instruction set a kernel can use, in increasing order of capability.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// What every target has (SSE2 on x86-64): the compiler's own vectorisation.
    Portable,
    Avx2,
    Avx512,
}

impl Kernel {
    /// The fastest kernel this CPU supports.
    pub fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                return Kernel::Avx512;
            }
            if std::is_x86_feature_detected!("avx2") {
                return Kernel::Avx2;
            }
        }
        Kernel::Portable
    }

    /// Every kernel this CPU can run (for tests and benchmarks).
    pub fn available() -> Vec<Kernel> {
        let best = Kernel::detect();
        [Kernel::Portable, Kernel::Avx2, Kernel::Avx512].into_iter().filter(|&k| k as u8 <= best as u8).collect()
    }

    /// `self` if this CPU can run it, else the portable kernel.
    pub fn or_portable(self) -> Kernel {
        if self as u8 <= Kernel::detect() as u8 { self } else { Kernel::Portable }
    }
}
