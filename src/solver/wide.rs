//! AVX2 + FMA twins of the solver's hot code, chosen at run time.
//!
//! [`wide_twin!`] defines a method three times over: the method itself, which runs the AVX2 + FMA
//! build where the CPU has both ([`available`]) and the portable build elsewhere; the AVX2 build;
//! and the code both inline. Only the target features differ between the builds: the same
//! operations in the same order, so the same results bit for bit, with the loops in wider
//! registers. The compiler never fuses a multiply and an add by itself; the kernels ask for fused
//! multiply-adds where they want them (`f64::mul_add`), which are exactly rounded in either build
//! (one instruction with FMA, the C library's `fma` without). The Riccati kernels, the
//! interior-point iteration's stage loops and the robot problem's stage evaluations (with and
//! without moving obstacles) use it.

/// Whether the AVX2 + FMA builds can run here (detected once; tests may turn them off for the
/// current thread with `force_portable`).
#[cfg(target_arch = "x86_64")]
pub(crate) fn available() -> bool {
    static WIDE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    #[cfg(test)]
    if PORTABLE.with(|p| p.get()) {
        return false;
    }
    *WIDE.get_or_init(|| {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    })
}

#[cfg(test)]
thread_local! {
    static PORTABLE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs the portable builds on this thread while `on` (tests only).
#[cfg(test)]
pub(crate) fn force_portable(on: bool) {
    PORTABLE.with(|p| p.set(on));
}

/// `fn name / name_avx2 / name_impl (&self or &mut self, args) -> R { code }` defines `name`
/// (dispatching), `name_avx2` (the AVX2 + FMA build) and `name_impl` (the code, inlined into
/// both).
/// Attributes (docs included) go on all three.
macro_rules! wide_twin {
    ($(#[$attr:meta])* $vis:vis fn $name:ident / $wide:ident / $body:ident
        (&mut $self:ident $(, $a:ident: $t:ty)* $(,)?) $(-> $r:ty)? $code:block) => {
        $crate::solver::wide::wide_twin!(@emit [$(#[$attr])*] $vis $name $wide $body
            [&mut $self] $self [$($a: $t),*] [$(-> $r)?] $code);
    };
    ($(#[$attr:meta])* $vis:vis fn $name:ident / $wide:ident / $body:ident
        (&$self:ident $(, $a:ident: $t:ty)* $(,)?) $(-> $r:ty)? $code:block) => {
        $crate::solver::wide::wide_twin!(@emit [$(#[$attr])*] $vis $name $wide $body
            [&$self] $self [$($a: $t),*] [$(-> $r)?] $code);
    };
    (@emit [$($attr:tt)*] $vis:vis $name:ident $wide:ident $body:ident
        [$($recv:tt)*] $self:ident [$($a:ident: $t:ty),*] [$($ret:tt)*] $code:block) => {
        $($attr)*
        #[inline]
        $vis fn $name($($recv)* $(, $a: $t)*) $($ret)* {
            #[cfg(target_arch = "x86_64")]
            if $crate::solver::wide::available() {
                // SAFETY: the CPU has AVX2 and FMA (checked at run time).
                return unsafe { $self.$wide($($a),*) };
            }
            $self.$body($($a),*)
        }
        $($attr)*
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $wide($($recv)* $(, $a: $t)*) $($ret)* {
            $self.$body($($a),*)
        }
        $($attr)*
        #[inline(always)]
        fn $body($($recv)* $(, $a: $t)*) $($ret)* $code
    };
}
pub(crate) use wide_twin;
