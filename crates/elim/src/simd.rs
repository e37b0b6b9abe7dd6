//! One f64 per lane ([`LANES`] independent problems side by side): a plain `[f64; LANES]`
//! ([`Portable`], any CPU), two AVX2 registers ([`Avx2`], x86-64 with AVX2 and FMA) or one
//! AVX-512 register ([`Avx512`], x86-64 with AVX-512F), each for code compiled with the
//! matching `#[target_feature]` and called after a run-time check ([`level`]). Kernels written
//! against [`Simd`] keep every intermediate in a register; written on arrays, the compiler
//! split them into 2-wide and scalar pieces.
//!
//! Used by the lane executor ([`crate::Plan::solve_lanes`]) and by `fgdyn-dynamics`' lane fill.
//!
//! Soundness: values are made only by the `unsafe` constructors [`Simd::splat`] and
//! [`Simd::load`], whose contract is that the CPU supports the type (always for [`Portable`];
//! AVX2 and FMA for [`Avx2`]; AVX-512F, AVX2 and FMA for [`Avx512`]). Once a value exists, the
//! CPU is known to support it, so every other operation is safe.

use std::alloc::{alloc_zeroed, dealloc, handle_alloc_error, Layout};
use std::ptr::NonNull;

/// Number of value sets solved together by [`Plan::solve_lanes`](crate::Plan::solve_lanes).
pub const LANES: usize = 8;

/// One scalar location of every lane.
pub type Lane = [f64; LANES];

/// Alignment of [`LaneBuf`]: a cache line, so that no lane load straddles two lines (an
/// unaligned 32- or 64-byte load that does costs about twice as much).
pub const LANE_ALIGN: usize = 64;

/// A zero-initialised, fixed-length run of [`Lane`]s aligned to [`LANE_ALIGN`] bytes (a `Vec`
/// is only aligned to 8 or 16). Derefs to `[Lane]`.
pub struct LaneBuf {
    ptr: NonNull<Lane>,
    len: usize,
}

// SAFETY: `LaneBuf` owns its lanes like a `Vec<Lane>` (plain f64s, no shared state).
unsafe impl Send for LaneBuf {}
// SAFETY: as above; `&LaneBuf` only gives `&[Lane]`.
unsafe impl Sync for LaneBuf {}

impl LaneBuf {
    fn layout(len: usize) -> Layout {
        Layout::array::<Lane>(len)
            .and_then(|l| l.align_to(LANE_ALIGN))
            .expect("lane buffer size overflows")
    }

    /// `len` lanes, every element zero.
    pub fn zeros(len: usize) -> Self {
        if len == 0 {
            return LaneBuf {
                ptr: NonNull::dangling(),
                len,
            };
        }
        let layout = Self::layout(len);
        // SAFETY: the layout has a non-zero size (len > 0, a lane is not zero-sized); zeroed
        // bytes are valid f64s (0.0).
        let raw = unsafe { alloc_zeroed(layout) };
        let Some(ptr) = NonNull::new(raw.cast::<Lane>()) else {
            handle_alloc_error(layout)
        };
        LaneBuf { ptr, len }
    }
}

impl std::ops::Deref for LaneBuf {
    type Target = [Lane];
    fn deref(&self) -> &[Lane] {
        // SAFETY: `ptr` holds `len` initialised lanes (or is dangling with len 0).
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl std::ops::DerefMut for LaneBuf {
    fn deref_mut(&mut self) -> &mut [Lane] {
        // SAFETY: as in `deref`, and `&mut self` is unique.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

impl Drop for LaneBuf {
    fn drop(&mut self) {
        if self.len != 0 {
            // SAFETY: allocated in `zeros` with this layout.
            unsafe { dealloc(self.ptr.as_ptr().cast(), Self::layout(self.len)) }
        }
    }
}

impl Clone for LaneBuf {
    fn clone(&self) -> Self {
        let mut b = LaneBuf::zeros(self.len);
        b.copy_from_slice(self);
        b
    }
}

impl std::fmt::Debug for LaneBuf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LaneBuf").field("len", &self.len).finish()
    }
}

/// The instruction sets the dispatched copies of the hot loops may use, in increasing order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Whatever the compile target has (SSE2 on x86-64): [`Portable`].
    Portable,
    /// AVX2 and FMA: [`Avx2`], and the scalar executor's 6-row kernels.
    Avx2,
    /// AVX-512F (with AVX2 and FMA): [`Avx512`].
    Avx512,
}

impl Level {
    /// `"portable"`, `"avx2"` or `"avx512"`.
    pub fn name(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }
}

/// The level the dispatchers use: the best the CPU supports, capped by the environment
/// variable `FGDYN_SIMD` (`portable`, `avx2` or `avx512`; other values are ignored) if it is
/// set, e.g. to time or test the AVX2 copies on an AVX-512 machine. Decided once per process.
pub fn level() -> Level {
    use std::sync::atomic::{AtomicU8, Ordering};
    static LEVEL: AtomicU8 = AtomicU8::new(0);
    let code = |l: Level| l as u8 + 1;
    let cached = LEVEL.load(Ordering::Relaxed);
    if cached != 0 {
        return [Level::Portable, Level::Avx2, Level::Avx512][cached as usize - 1];
    }
    let mut l = cpu_level();
    let cap = std::env::var("FGDYN_SIMD").ok().and_then(|v| {
        [Level::Portable, Level::Avx2, Level::Avx512]
            .into_iter()
            .find(|c| c.name() == v.trim().to_ascii_lowercase())
    });
    if let Some(cap) = cap {
        l = l.min(cap);
    }
    LEVEL.store(code(l), Ordering::Relaxed);
    l
}

/// The best level the CPU supports.
pub fn cpu_level() -> Level {
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma");
        if avx2 && std::is_x86_feature_detected!("avx512f") {
            return Level::Avx512;
        }
        if avx2 {
            return Level::Avx2;
        }
    }
    Level::Portable
}

/// Whether [`level`] allows AVX2 and FMA, i.e. whether [`Avx2`] may be used (and code compiled
/// with `#[target_feature(enable = "avx2,fma")]` may run).
#[inline]
pub fn has_avx2_fma() -> bool {
    level() >= Level::Avx2
}

/// Splits interleaved lanes into one scalar buffer per lane: `dst[j][l] = src[l][j]`. Every
/// `dst[j]` must be as long as `src` (the callers check their buffers; a mismatch panics).
/// Four entries of four lanes at a time, transposed in AVX registers where [`level`] allows
/// AVX2 (whose CPUs have AVX); else entry by entry.
pub(crate) fn split_lanes(src: &[Lane], dst: [&mut [f64]; LANES]) {
    assert!(
        dst.iter().all(|d| d.len() == src.len()),
        "split_lanes: buffer lengths differ"
    );
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: `has_avx2_fma` checked that the CPU has AVX2 (and so AVX); the lengths were
        // checked above.
        unsafe { x86::split_lanes_avx(src, dst) };
        return;
    }
    split_lanes_portable(src, dst, 0);
}

/// [`split_lanes`] entry by entry from entry `from` on.
fn split_lanes_portable(src: &[Lane], mut dst: [&mut [f64]; LANES], from: usize) {
    for (l, v) in src.iter().enumerate().skip(from) {
        for (d, &x) in dst.iter_mut().zip(v) {
            d[l] = x;
        }
    }
}

/// One f64 per lane.
pub trait Simd: Copy {
    /// Every lane `x`.
    ///
    /// # Safety
    /// The CPU must support the type (AVX2 and FMA for [`Avx2`], also AVX-512F for
    /// [`Avx512`]).
    unsafe fn splat(x: f64) -> Self;
    /// From memory.
    ///
    /// # Safety
    /// As for [`Simd::splat`].
    unsafe fn load(l: &Lane) -> Self;
    /// To memory.
    fn store(self, l: &mut Lane);
    /// `self + o`.
    fn add(self, o: Self) -> Self;
    /// `self − o`.
    fn sub(self, o: Self) -> Self;
    /// `self · o`.
    fn mul(self, o: Self) -> Self;
    /// `−self`.
    fn neg(self) -> Self;
    /// `self · b + c` (one rounding where the CPU has FMA: [`Avx2`], [`Avx512`]).
    fn madd(self, b: Self, c: Self) -> Self;
    /// `c − self · b` (one rounding where the CPU has FMA).
    fn nmadd(self, b: Self, c: Self) -> Self;
    /// `self · c + acc` for a constant `c`.
    #[inline(always)]
    fn madd_c(self, c: f64, acc: Self) -> Self {
        // SAFETY: `self` exists, so the CPU supports the type.
        self.madd(unsafe { Self::splat(c) }, acc)
    }
    /// `self · s` for a constant `s`.
    #[inline(always)]
    fn scale(self, s: f64) -> Self {
        // SAFETY: `self` exists, so the CPU supports the type.
        self.mul(unsafe { Self::splat(s) })
    }
}

/// Bit `j` is set iff lane `j` of every entry of `lanes` is finite: `x − x` is 0 for finite
/// `x` and NaN otherwise, so the lane sums stay exactly 0 only in the lanes that are finite
/// throughout (one subtraction and one addition per entry instead of a test per lane).
///
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
pub unsafe fn finite_mask<'a, S: Simd>(lanes: impl IntoIterator<Item = &'a Lane>) -> u32 {
    let mut nan = S::splat(0.0);
    for l in lanes {
        let v = S::load(l);
        nan = nan.add(v.sub(v));
    }
    let mut sum = [0.0; LANES];
    nan.store(&mut sum);
    sum.iter()
        .enumerate()
        .fold(0, |m, (j, &x)| m | (u32::from(x == 0.0) << j))
}

/// `[f64; LANES]`, element-wise (two roundings in [`Simd::madd`]).
#[derive(Clone, Copy, Debug)]
pub struct Portable(pub Lane);

impl Portable {
    /// The lanes.
    #[inline(always)]
    pub fn lanes(self) -> Lane {
        self.0
    }
}

impl Simd for Portable {
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self {
        Portable([x; LANES])
    }
    #[inline(always)]
    unsafe fn load(l: &Lane) -> Self {
        Portable(*l)
    }
    #[inline(always)]
    fn store(self, l: &mut Lane) {
        *l = self.0;
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Portable(std::array::from_fn(|j| self.0[j] + o.0[j]))
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Portable(std::array::from_fn(|j| self.0[j] - o.0[j]))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Portable(std::array::from_fn(|j| self.0[j] * o.0[j]))
    }
    #[inline(always)]
    fn neg(self) -> Self {
        Portable(std::array::from_fn(|j| -self.0[j]))
    }
    #[inline(always)]
    fn madd(self, b: Self, c: Self) -> Self {
        Portable(std::array::from_fn(|j| self.0[j] * b.0[j] + c.0[j]))
    }
    #[inline(always)]
    fn nmadd(self, b: Self, c: Self) -> Self {
        Portable(std::array::from_fn(|j| c.0[j] - self.0[j] * b.0[j]))
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx2, Avx512};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{Lane, Simd, LANES};
    use std::arch::x86_64::*;

    /// [`super::split_lanes`] on AVX: entries `l..l + 4` of lanes `4h..4h + 4` (four 256-bit
    /// rows) transposed with two unpacks and two 128-bit permutes per pair of rows, then
    /// stored as four entries of each lane.
    ///
    /// # Safety
    /// The CPU must support AVX, and every `dst[j]` must be as long as `src`.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn split_lanes_avx(src: &[Lane], mut dst: [&mut [f64]; LANES]) {
        let full = src.len() / 4 * 4;
        let s = src.as_ptr().cast::<f64>();
        let d = dst.each_mut().map(|d| d.as_mut_ptr());
        for l in (0..full).step_by(4) {
            for h in 0..2 {
                // SAFETY: `l + 3 < src.len()`, so the rows `src[l + i][4h..4h + 4]` are in
                // bounds (a `Lane` is 8 contiguous f64), and the stores `dst[4h + c][l..l + 4]`
                // are in bounds of buffers as long as `src` (the caller's precondition).
                unsafe {
                    // Four loads written out (a closure here would not be inlined).
                    let r0 = _mm256_loadu_pd(s.add(l * LANES + 4 * h));
                    let r1 = _mm256_loadu_pd(s.add((l + 1) * LANES + 4 * h));
                    let r2 = _mm256_loadu_pd(s.add((l + 2) * LANES + 4 * h));
                    let r3 = _mm256_loadu_pd(s.add((l + 3) * LANES + 4 * h));
                    let (t0, t1) = (_mm256_unpacklo_pd(r0, r1), _mm256_unpackhi_pd(r0, r1));
                    let (t2, t3) = (_mm256_unpacklo_pd(r2, r3), _mm256_unpackhi_pd(r2, r3));
                    let cols = [
                        _mm256_permute2f128_pd::<0x20>(t0, t2),
                        _mm256_permute2f128_pd::<0x20>(t1, t3),
                        _mm256_permute2f128_pd::<0x31>(t0, t2),
                        _mm256_permute2f128_pd::<0x31>(t1, t3),
                    ];
                    for (c, v) in cols.into_iter().enumerate() {
                        _mm256_storeu_pd(d[4 * h + c].add(l), v);
                    }
                }
            }
        }
        super::split_lanes_portable(src, dst, full);
    }

    /// Two AVX2 registers (lanes 0–3, 4–7). For speed its methods must inline into functions
    /// compiled with `#[target_feature(enable = "avx2,fma")]` (called after checking the CPU).
    #[derive(Clone, Copy, Debug)]
    pub struct Avx2(__m256d, __m256d);

    impl Avx2 {
        /// From registers (lanes 0–3, 4–7).
        ///
        /// # Safety
        /// The CPU must support AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn from_raw(lo: __m256d, hi: __m256d) -> Self {
            Avx2(lo, hi)
        }
        /// The registers (lanes 0–3, 4–7).
        #[inline(always)]
        pub fn raw(self) -> (__m256d, __m256d) {
            (self.0, self.1)
        }
    }

    /// `Avx2(op(a.0, b.0), op(a.1, b.1))`.
    macro_rules! both {
        ($op:ident, $a:expr, $b:expr) => {
            // SAFETY: a value exists, so the CPU supports the type (module note).
            unsafe { Avx2($op($a.0, $b.0), $op($a.1, $b.1)) }
        };
    }

    impl Simd for Avx2 {
        #[inline(always)]
        unsafe fn splat(x: f64) -> Self {
            let v = _mm256_set1_pd(x);
            Avx2(v, v)
        }
        #[inline(always)]
        unsafe fn load(l: &Lane) -> Self {
            Avx2(
                _mm256_loadu_pd(l.as_ptr()),
                _mm256_loadu_pd(l.as_ptr().add(4)),
            )
        }
        #[inline(always)]
        fn store(self, l: &mut Lane) {
            unsafe {
                // SAFETY: a value exists, so the CPU supports the type (module note).
                _mm256_storeu_pd(l.as_mut_ptr(), self.0);
                _mm256_storeu_pd(l.as_mut_ptr().add(4), self.1);
            }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            both!(_mm256_add_pd, self, o)
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            both!(_mm256_sub_pd, self, o)
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            both!(_mm256_mul_pd, self, o)
        }
        #[inline(always)]
        fn neg(self) -> Self {
            // SAFETY: a value exists, so the CPU supports the type (module note).
            let m = unsafe { Avx2::splat(-0.0) };
            both!(_mm256_xor_pd, self, m)
        }
        #[inline(always)]
        fn madd(self, b: Self, c: Self) -> Self {
            unsafe {
                // SAFETY: a value exists, so the CPU supports the type (module note).
                Avx2(
                    _mm256_fmadd_pd(self.0, b.0, c.0),
                    _mm256_fmadd_pd(self.1, b.1, c.1),
                )
            }
        }
        #[inline(always)]
        fn nmadd(self, b: Self, c: Self) -> Self {
            unsafe {
                // SAFETY: a value exists, so the CPU supports the type (module note).
                Avx2(
                    _mm256_fnmadd_pd(self.0, b.0, c.0),
                    _mm256_fnmadd_pd(self.1, b.1, c.1),
                )
            }
        }
    }

    /// One AVX-512 register. For speed its methods must inline into functions compiled with
    /// `#[target_feature(enable = "avx512f,avx2,fma")]` (called after checking the CPU).
    #[derive(Clone, Copy, Debug)]
    pub struct Avx512(__m512d);

    impl Avx512 {
        /// From a register.
        ///
        /// # Safety
        /// The CPU must support AVX-512F, AVX2 and FMA.
        #[inline(always)]
        pub unsafe fn from_raw(v: __m512d) -> Self {
            Avx512(v)
        }
        /// The register.
        #[inline(always)]
        pub fn raw(self) -> __m512d {
            self.0
        }
    }

    impl Simd for Avx512 {
        #[inline(always)]
        unsafe fn splat(x: f64) -> Self {
            Avx512(_mm512_set1_pd(x))
        }
        #[inline(always)]
        unsafe fn load(l: &Lane) -> Self {
            Avx512(_mm512_loadu_pd(l.as_ptr()))
        }
        #[inline(always)]
        fn store(self, l: &mut Lane) {
            // SAFETY: a value exists, so the CPU supports the type (module note).
            unsafe { _mm512_storeu_pd(l.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            // SAFETY: a value exists, so the CPU supports the type (module note).
            unsafe { Avx512(_mm512_add_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            // SAFETY: a value exists, so the CPU supports the type (module note).
            unsafe { Avx512(_mm512_sub_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            // SAFETY: a value exists, so the CPU supports the type (module note).
            unsafe { Avx512(_mm512_mul_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn neg(self) -> Self {
            // xor of the sign bits (AVX-512F has the integer xor; `_mm512_xor_pd` needs DQ).
            unsafe {
                // SAFETY: a value exists, so the CPU supports the type (module note).
                let sign = _mm512_set1_epi64(i64::MIN);
                Avx512(_mm512_castsi512_pd(_mm512_xor_si512(
                    _mm512_castpd_si512(self.0),
                    sign,
                )))
            }
        }
        #[inline(always)]
        fn madd(self, b: Self, c: Self) -> Self {
            // SAFETY: a value exists, so the CPU supports the type (module note).
            unsafe { Avx512(_mm512_fmadd_pd(self.0, b.0, c.0)) }
        }
        #[inline(always)]
        fn nmadd(self, b: Self, c: Self) -> Self {
            // SAFETY: a value exists, so the CPU supports the type (module note).
            unsafe { Avx512(_mm512_fnmadd_pd(self.0, b.0, c.0)) }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `FGDYN_SIMD` caps the level (CI runs the tests again with `avx2` and `portable`).
    #[test]
    fn level_is_the_cpu_level_capped_by_fgdyn_simd() {
        let l = level();
        assert!(l <= cpu_level());
        let cap = std::env::var("FGDYN_SIMD").map(|v| v.trim().to_ascii_lowercase());
        match cap.as_deref() {
            Ok("portable") => assert_eq!(l, Level::Portable),
            Ok("avx2") => assert_eq!(l, cpu_level().min(Level::Avx2)),
            _ => assert_eq!(l, cpu_level()),
        }
        assert_eq!(has_avx2_fma(), l >= Level::Avx2);
    }

    /// `split_lanes` (the AVX transpose where the CPU has it) writes `src[l][j]` to
    /// `dst[j][l]`, the last entries of a length that is not a multiple of four included; so
    /// does the portable copy.
    #[test]
    fn split_lanes_transposes_every_entry() {
        for len in [0, 1, 3, 4, 5, 13, 64] {
            let src: Vec<Lane> = (0..len)
                .map(|l| std::array::from_fn(|j| (100 * l + j) as f64))
                .collect();
            for portable in [false, true] {
                let mut bufs = vec![vec![-1.0; len]; LANES];
                let dst: [&mut [f64]; LANES] = {
                    let mut it = bufs.iter_mut();
                    std::array::from_fn(|_| &mut it.next().expect("LANES buffers")[..])
                };
                if portable {
                    split_lanes_portable(&src, dst, 0);
                } else {
                    split_lanes(&src, dst);
                }
                for (j, b) in bufs.iter().enumerate() {
                    for (l, &x) in b.iter().enumerate() {
                        assert_eq!(x, (100 * l + j) as f64, "len {len}, lane {j}, entry {l}");
                    }
                }
            }
        }
    }

    #[test]
    fn lane_buffers_are_aligned_zeroed_and_clone() {
        for len in [0, 1, 7, 1000] {
            let mut b = LaneBuf::zeros(len);
            assert_eq!(b.len(), len);
            if len > 0 {
                assert!((b.as_ptr() as usize).is_multiple_of(LANE_ALIGN));
            }
            assert!(b.iter().all(|l| l.iter().all(|&x| x == 0.0)));
            for (k, l) in b.iter_mut().enumerate() {
                l[k % LANES] = k as f64 + 1.0;
            }
            let c = b.clone();
            assert_eq!(&*c, &*b);
            assert!(len == 0 || (c.as_ptr() as usize).is_multiple_of(LANE_ALIGN));
        }
    }
}
