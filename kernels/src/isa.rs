//! Which instruction set the kernels run on, chosen once per process at run time.
//!
//! Every kernel exists as a scalar reference and as one generic SIMD body compiled for each
//! [`Isa`] (`simd`): the baseline 128-bit path (SSE2 on x86-64, `wide`'s portable code
//! elsewhere), AVX2 + FMA and AVX-512 (F, BW, VL, DQ). The first kernel call picks the fastest
//! path the CPU supports ([`Isa::detect`]), unless the environment variable `REGTRACK_SIMD`
//! (`scalar`, `sse2`, `avx2`, `avx512`; `portable` is an alias of `sse2`) forces one. A program
//! can validate that variable up front with [`init`] (the engine does, so a bad value is a clear
//! error there) and force a path itself with [`set_active`]. The choice is process-wide: one
//! relaxed atomic load per kernel call, never per pixel.
use std::fmt;
use std::sync::atomic::{AtomicU8, Ordering};

/// The environment variable that forces a path.
pub const ENV_VAR: &str = "REGTRACK_SIMD";

/// A kernel code path, slowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// The scalar references: plain loops that are the specification.
    Scalar,
    /// 8 lanes as two 128-bit halves: SSE2 on x86-64 (part of every x86-64 CPU), `wide`'s
    /// portable code on other targets.
    Baseline,
    /// 8 lanes with AVX2 and FMA (gathers, fused multiply-add).
    Avx2,
    /// 16 lanes with AVX-512 F, BW, VL and DQ (gathers, masks, fused multiply-add).
    Avx512,
}

/// The CPU features the paths need.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cpu {
    /// AVX2 and FMA.
    pub avx2_fma: bool,
    /// AVX-512 F, BW, VL and DQ.
    pub avx512: bool,
}

impl Cpu {
    /// This CPU's features (run-time detection, cached by `std`; none on non-x86 targets).
    pub fn detect() -> Cpu {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            Cpu {
                avx2_fma: has!("avx2") && has!("fma"),
                avx512: has!("avx512f") && has!("avx512bw") && has!("avx512vl") && has!("avx512dq"),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Cpu { avx2_fma: false, avx512: false }
    }

    fn names(self) -> String {
        Isa::ALL.into_iter().filter(|i| i.runs_on(self)).map(|i| i.name()).collect::<Vec<_>>().join(", ")
    }
}

/// Why a requested path cannot be used.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum IsaError {
    /// The name is not one of the paths.
    Unknown(String),
    /// The path exists, but the CPU `cpu` (or the target) cannot run it.
    Unsupported {
        /// The path asked for.
        isa: Isa,
        /// The CPU's features.
        cpu: Cpu,
    },
}

impl fmt::Display for IsaError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IsaError::Unknown(s) => write!(
                f,
                "{ENV_VAR}={s:?} is not a SIMD path; use one of scalar, sse2, avx2, avx512 (supported here: {})",
                Cpu::detect().names()
            ),
            IsaError::Unsupported { isa, cpu } => write!(
                f,
                "{ENV_VAR}={}: this CPU does not support the {} path; supported here: {}",
                isa.name(),
                isa.name(),
                cpu.names()
            ),
        }
    }
}

impl std::error::Error for IsaError {}

impl Isa {
    /// Every path, slowest first.
    pub const ALL: [Isa; 4] = [Isa::Scalar, Isa::Baseline, Isa::Avx2, Isa::Avx512];

    /// The name `REGTRACK_SIMD` takes and the programs report: `scalar`, `sse2` (`portable` on
    /// non-x86 targets), `avx2` or `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Baseline if cfg!(target_arch = "x86_64") => "sse2",
            Isa::Baseline => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Parses a path name (case-insensitive; `portable` and `sse2` both name [`Isa::Baseline`]).
    pub fn parse(s: &str) -> Result<Isa, IsaError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "scalar" => Ok(Isa::Scalar),
            "sse2" | "portable" | "baseline" => Ok(Isa::Baseline),
            "avx2" => Ok(Isa::Avx2),
            "avx512" => Ok(Isa::Avx512),
            _ => Err(IsaError::Unknown(s.to_string())),
        }
    }

    /// Whether this CPU can run the path (run-time feature detection, cached by `std`).
    pub fn is_supported(self) -> bool {
        self.runs_on(Cpu::detect())
    }

    /// Whether a CPU with the features `cpu` can run the path.
    pub fn runs_on(self, cpu: Cpu) -> bool {
        match self {
            Isa::Scalar | Isa::Baseline => true,
            Isa::Avx2 => cpu.avx2_fma,
            Isa::Avx512 => cpu.avx2_fma && cpu.avx512,
        }
    }

    /// The paths this CPU supports, slowest first.
    pub fn supported() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|i| i.is_supported()).collect()
    }

    /// The fastest path this CPU supports.
    pub fn detect() -> Isa {
        *Isa::supported().last().expect("the scalar path is always supported")
    }

    /// The path named `name` if a CPU with the features `cpu` can run it.
    pub fn request(name: &str, cpu: Cpu) -> Result<Isa, IsaError> {
        let isa = Isa::parse(name)?;
        if isa.runs_on(cpu) {
            Ok(isa)
        } else {
            Err(IsaError::Unsupported { isa, cpu })
        }
    }

    /// The path `REGTRACK_SIMD` asks for (checked against the CPU), or [`Isa::detect`] when the
    /// variable is unset or empty.
    pub fn from_env() -> Result<Isa, IsaError> {
        match std::env::var(ENV_VAR) {
            Ok(v) if !v.trim().is_empty() => Isa::request(&v, Cpu::detect()),
            _ => Ok(Isa::detect()),
        }
    }

    fn code(self) -> u8 {
        self as u8 + 1
    }

    fn from_code(c: u8) -> Isa {
        Isa::ALL[(c - 1) as usize]
    }
}

impl fmt::Display for Isa {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// 0 until the path is chosen, then `Isa::code`.
static ACTIVE: AtomicU8 = AtomicU8::new(0);

/// Chooses the process's path from `REGTRACK_SIMD` (or detection) if none is chosen yet, and
/// returns it; an invalid or unsupported `REGTRACK_SIMD` is an error and chooses nothing.
pub fn init() -> Result<Isa, IsaError> {
    match ACTIVE.load(Ordering::Relaxed) {
        0 => {
            let isa = Isa::from_env()?;
            // Another thread may have chosen meanwhile; the first choice stays.
            let _ = ACTIVE.compare_exchange(0, isa.code(), Ordering::Relaxed, Ordering::Relaxed);
            Ok(Isa::from_code(ACTIVE.load(Ordering::Relaxed)))
        }
        c => Ok(Isa::from_code(c)),
    }
}

/// The path the kernels run on. Chosen on first use as [`init`] does.
///
/// # Panics
/// On first use, if `REGTRACK_SIMD` is invalid or names a path this CPU lacks (call [`init`]
/// first to get that as an error).
#[inline]
pub fn active() -> Isa {
    match ACTIVE.load(Ordering::Relaxed) {
        0 => init().unwrap_or_else(|e| panic!("{e}")),
        c => Isa::from_code(c),
    }
}

/// Forces the process's path (tests, benchmarks, embedders that choose themselves); an
/// unsupported path is an error and changes nothing.
pub fn set_active(isa: Isa) -> Result<(), IsaError> {
    let cpu = Cpu::detect();
    if !isa.runs_on(cpu) {
        return Err(IsaError::Unsupported { isa, cpu });
    }
    ACTIVE.store(isa.code(), Ordering::Relaxed);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_are_errors() {
        for isa in Isa::ALL {
            assert_eq!(Isa::parse(isa.name()), Ok(isa));
        }
        assert_eq!(Isa::parse(" AVX2 "), Ok(Isa::Avx2));
        assert_eq!(Isa::parse("portable"), Ok(Isa::Baseline));
        let e = Isa::parse("avx3").unwrap_err();
        assert!(e.to_string().contains("not a SIMD path") && e.to_string().contains("scalar"), "{e}");
    }

    #[test]
    fn detection_is_ordered_and_unsupported_paths_are_refused() {
        let s = Isa::supported();
        assert_eq!(&s[..2], &[Isa::Scalar, Isa::Baseline]);
        assert_eq!(Isa::detect(), *s.last().unwrap());
        // A CPU with AVX2 but not AVX-512, and one with neither.
        let avx2 = Cpu { avx2_fma: true, avx512: false };
        let old = Cpu { avx2_fma: false, avx512: false };
        assert_eq!(Isa::request("avx2", avx2), Ok(Isa::Avx2));
        let e = Isa::request("avx512", avx2).unwrap_err();
        assert_eq!(e, IsaError::Unsupported { isa: Isa::Avx512, cpu: avx2 });
        let msg = e.to_string();
        assert!(msg.contains("does not support the avx512 path") && msg.ends_with("scalar, sse2, avx2"), "{msg}");
        assert!(Isa::request("avx2", old).unwrap_err().to_string().ends_with("supported here: scalar, sse2"));
        assert!(matches!(Isa::request("avx9", avx2), Err(IsaError::Unknown(_))));
        // On this CPU: the unsupported paths are refused by `set_active` too.
        for isa in Isa::ALL {
            if !isa.is_supported() {
                assert!(matches!(set_active(isa), Err(IsaError::Unsupported { .. })));
            }
        }
    }
}
