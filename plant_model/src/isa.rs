//! Which instruction set the hot loops of the contact core run on (FASTSIM's sweep and the
//! KP/EKP 1/r integrals are compiled for the build's baseline and for AVX2; the AVX2 build is
//! taken where the processor has it, with the same results to the bit).

/// Whether the processor has AVX2. The first call asks the processor (`cpuid`, which a virtual
/// machine may trap); later ones read a cached flag: no lock, no allocation. The contact core
/// calls it when it is built, so the real-time step only reads the flag.
#[inline]
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
