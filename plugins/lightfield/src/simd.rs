//! CPU capability tokens: a value that only a detecting constructor can make, so that a kernel
//! compiled for AVX2 can be called safely wherever one is at hand.
//!
//! The kernels (`#[target_feature(enable = "avx2")]`) take a token by value; holding one is the
//! proof that the CPU has the features, so the one `unsafe` call to the kernel sits in a safe
//! wrapper next to it, with the token as its only precondition. Off x86-64 no token can be
//! made and the scalar arms run.

/// Proof that the CPU has AVX2 (`Avx2::detect`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Avx2 {
    _proof: (),
}

/// Proof that the CPU has AVX2 and the AVX-512 foundation with its 256-bit (VL), byte and
/// word (BW) and doubleword and quadword (DQ) instructions (`Avx512::detect`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Avx512 {
    _proof: (),
}

/// Proof that the CPU has AVX2 and FMA (`Avx2Fma::detect`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Avx2Fma {
    _proof: (),
}

/// Proof that the CPU has AVX2 and POPCNT (`Avx2Popcnt::detect`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Avx2Popcnt {
    _proof: (),
}

impl Avx2 {
    /// The token, if this CPU has AVX2.
    pub fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Some(Self { _proof: () });
        }
        None
    }
}

impl Avx2Fma {
    /// The token, if this CPU has AVX2 and FMA.
    pub fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            return Some(Self { _proof: () });
        }
        None
    }
}

impl Avx2Popcnt {
    /// The token, if this CPU has AVX2 and POPCNT.
    pub fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("popcnt")
        {
            return Some(Self { _proof: () });
        }
        None
    }
}

impl Avx512 {
    /// The token, if this CPU has AVX2 and AVX-512 F, VL, BW and DQ.
    pub fn detect() -> Option<Self> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512dq")
        {
            return Some(Self { _proof: () });
        }
        None
    }
}
