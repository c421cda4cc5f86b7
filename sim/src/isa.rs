//! The instruction set of the hand-written kernels of both crates (the caster's column path,
//! perception's softmax, gathers and scatters), chosen once per process: the widest the CPU
//! runs, capped by the environment variable `TACOOD_ISA` (`base`, `v3` or `v4`), so one machine
//! can run the narrower paths too. Every kernel computes the same values on every variant
//! (tested per variant, see the README's "Instruction sets").

use std::io::Write;
use std::sync::OnceLock;

/// A build of the kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum Isa {
    /// x86-64 baseline (SSE2), or any other architecture.
    #[default]
    Base,
    /// x86-64-v3: AVX2, FMA, BMI1/2, LZCNT, POPCNT.
    V3,
    /// V3 with AVX-512 F, DQ, VL and BW.
    V4,
}

/// The variable that caps the instruction set.
pub const CAP_VAR: &str = "TACOOD_ISA";

impl Isa {
    /// Every variant, narrowest first.
    pub const ALL: [Isa; 3] = [Isa::Base, Isa::V3, Isa::V4];

    /// The widest variant this process uses: the CPU's, capped by `TACOOD_ISA`.
    pub fn best() -> Isa {
        *Isa::available().last().expect("Base is always available")
    }

    /// Every variant this process may use, narrowest first (Base at least).
    pub fn available() -> &'static [Isa] {
        static AVAILABLE: OnceLock<Vec<Isa>> = OnceLock::new();
        AVAILABLE.get_or_init(|| {
            let cap = std::env::var(CAP_VAR).ok().filter(|v| !v.is_empty());
            let cap = match cap.as_deref().map(Isa::parse) {
                None => Isa::V4,
                Some(Ok(isa)) => isa,
                // A typo must not silently run another build than the user asked for.
                Some(Err(e)) => panic!("{CAP_VAR}: {e}"),
            };
            Isa::ALL.into_iter().filter(|&i| i <= cap && i.cpu_has()).collect()
        })
    }

    /// Whether this process may use `self` (the CPU has it and `TACOOD_ISA` allows it).
    pub fn is_available(self) -> bool {
        Isa::available().contains(&self)
    }

    /// Whether the CPU has every feature the variant is compiled with.
    pub fn cpu_has(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let v3 = || {
                has!("avx2")
                    && has!("fma")
                    && has!("bmi1")
                    && has!("bmi2")
                    && has!("lzcnt")
                    && has!("popcnt")
            };
            match self {
                Isa::Base => true,
                Isa::V3 => v3(),
                Isa::V4 => {
                    v3() && has!("avx512f")
                        && has!("avx512dq")
                        && has!("avx512vl")
                        && has!("avx512bw")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Isa::Base
        }
    }

    /// `base`, `v3` or `v4`.
    pub fn parse(s: &str) -> Result<Isa, String> {
        match s.to_ascii_lowercase().as_str() {
            "base" => Ok(Isa::Base),
            "v3" => Ok(Isa::V3),
            "v4" => Ok(Isa::V4),
            _ => Err(format!("unknown instruction set {s:?}: expected base, v3 or v4")),
        }
    }

    /// The lower-case name `parse` reads.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Base => "base",
            Isa::V3 => "v3",
            Isa::V4 => "v4",
        }
    }
}

/// For tests that compare instruction-set paths: reports on the test binary's stderr (not
/// captured by the test harness, so it shows in every `cargo test`) which variants `test`
/// could not run here, and returns the ones it can.
pub fn variants_for_test(test: &str) -> &'static [Isa] {
    let skipped: Vec<&str> =
        Isa::ALL.iter().filter(|i| !i.is_available()).map(|i| i.name()).collect();
    if !skipped.is_empty() {
        let why = if std::env::var(CAP_VAR).is_ok_and(|v| !v.is_empty()) {
            format!("capped by {CAP_VAR}")
        } else {
            "the CPU lacks it".to_string()
        };
        // Straight to the stream: the harness captures `eprintln!`, not `std::io::stderr()`.
        let _ = writeln!(std::io::stderr(), "SKIPPED {test}: {} ({why})", skipped.join(", "));
    }
    Isa::available()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_reads_every_name_and_refuses_others() {
        for i in Isa::ALL {
            assert_eq!(Isa::parse(i.name()), Ok(i));
        }
        assert_eq!(Isa::parse("V4"), Ok(Isa::V4));
        let e = Isa::parse("avx512").unwrap_err();
        assert!(e.contains("avx512") && e.contains("base, v3 or v4"), "{e}");
    }

    #[test]
    fn available_is_ordered_and_within_the_cpu() {
        let a = Isa::available();
        assert_eq!(a[0], Isa::Base);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert!(a.iter().all(|i| i.cpu_has()));
        assert_eq!(Isa::best(), *a.last().unwrap());
    }
}
