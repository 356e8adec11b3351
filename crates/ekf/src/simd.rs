//! Which build of the hot paths runs. `Ekf::step` and the lanes of [`crate::incline_many`] are
//! compiled twice, for baseline x86-64 and for AVX2, and the AVX2 build is chosen at run time
//! where the CPU has it. Both builds perform the same operations in the same order (no FMA
//! contraction), so their results are the same bit for bit; [`with_baseline_build`] runs code
//! on the baseline build, which is how the tests check that, and what profilers that do not
//! decode every AVX instruction need (as does building with `--cfg kneel_no_simd_dispatch`).

use std::cell::Cell;

thread_local! {
    static BASELINE: Cell<bool> = const { Cell::new(false) };
}

/// Whether the calling thread takes the AVX2 builds now: the CPU has AVX2, the crate was not
/// built with `--cfg kneel_no_simd_dispatch`, and no [`with_baseline_build`] is running.
#[inline(always)]
pub fn uses_avx2() -> bool {
    #[cfg(all(target_arch = "x86_64", not(kneel_no_simd_dispatch)))]
    {
        !BASELINE.with(Cell::get) && std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(all(target_arch = "x86_64", not(kneel_no_simd_dispatch))))]
    {
        false
    }
}

/// Runs `f` with the baseline build of the filter's hot paths in the calling thread (filters
/// stepped on other threads are not affected), then restores the previous choice, also when
/// `f` panics. The results are the same as with the AVX2 build, only slower.
///
/// ```
/// let (t, g, a) = (vec![0.0, 0.01], vec![[0.0; 3]; 2], vec![[0.0, 0.0, 9.81]; 2]);
/// let p = kneel_ekf::Params::default();
/// let fast = kneel_ekf::incline(&t, &g, &a, &p).unwrap();
/// let base = kneel_ekf::with_baseline_build(|| kneel_ekf::incline(&t, &g, &a, &p)).unwrap();
/// assert_eq!(fast[1].roll_deg.to_bits(), base[1].roll_deg.to_bits());
/// ```
pub fn with_baseline_build<R>(f: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            BASELINE.with(|b| b.set(self.0));
        }
    }
    let _restore = Restore(BASELINE.with(|b| b.replace(true)));
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_choice_is_restored_after_a_panic_and_nests() {
        let before = uses_avx2();
        let r = std::panic::catch_unwind(|| with_baseline_build(|| panic!("inside")));
        assert!(r.is_err());
        assert_eq!(uses_avx2(), before);
        with_baseline_build(|| {
            assert!(!uses_avx2());
            with_baseline_build(|| assert!(!uses_avx2()));
            assert!(!uses_avx2());
        });
        assert_eq!(uses_avx2(), before);
        // Other threads keep their own choice.
        with_baseline_build(|| assert_eq!(std::thread::spawn(uses_avx2).join().ok(), Some(before)));
    }
}
