//! The CPU's SIMD lanes: [`F64x4`], four f64 that every operation treats alike, and the
//! [`Real`] trait that lets one function body run on one voxel (`f64`) or on four (`F64x4`).
//!
//! `F64x4` is a plain array whose operations are element-wise, with selects (bitwise, on
//! all-ones or all-zero masks) instead of branches, written so that the compiler's
//! superword-level vectoriser turns each into one packed instruction (the profile of
//! `dexmap bench` shows them; the README gives the gain). Built for baseline x86-64 these are
//! pairs of SSE2 instructions; where the CPU has AVX2, `crate::cpu` runs the voxel loop compiled
//! for it, one AVX2 instruction each. FMA is left out on purpose: every operation stays one correctly rounded IEEE
//! operation, so both builds give the same bits, and the same as the one-voxel functions.

use std::ops::{Add, BitOr, Div, Mul, Sub};

/// Voxels per lane group.
pub const LANES: usize = 4;

/// Whether the CPU has AVX2 (detected once, then cached by std).
#[inline]
pub fn wide() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// What a kernel written once for one voxel and for [`LANES`] needs of its numbers.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// One truth value per lane.
    type Mask: Copy + BitOr<Output = Self::Mask>;
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    fn lt(self, other: Self) -> Self::Mask;
    fn le(self, other: Self) -> Self::Mask;
    fn gt(self, other: Self) -> Self::Mask;
    /// `a` where `mask`, else `b`, lane by lane.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn lt(self, other: f64) -> bool {
        self < other
    }
    #[inline(always)]
    fn le(self, other: f64) -> bool {
        self <= other
    }
    #[inline(always)]
    fn gt(self, other: f64) -> bool {
        self > other
    }
    #[inline(always)]
    fn select(mask: bool, a: f64, b: f64) -> f64 {
        if mask {
            a
        } else {
            b
        }
    }
}

/// Four f64 lanes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64x4(pub [f64; LANES]);

/// Four truth values, one per lane of an [`F64x4`], as all-ones or all-zero 64-bit words (what
/// a packed comparison gives), so that selects are bitwise operations on lanes of one width.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask4(pub [u64; LANES]);

impl F64x4 {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> F64x4 {
        F64x4([f(self.0[0]), f(self.0[1]), f(self.0[2]), f(self.0[3])])
    }
    #[inline(always)]
    fn zip(self, o: F64x4, f: impl Fn(f64, f64) -> f64) -> F64x4 {
        let (a, b) = (self.0, o.0);
        F64x4([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }
    #[inline(always)]
    fn test(self, o: F64x4, f: impl Fn(f64, f64) -> bool) -> Mask4 {
        let (a, b) = (self.0, o.0);
        let m = |t: bool| if t { u64::MAX } else { 0 };
        Mask4([
            m(f(a[0], b[0])),
            m(f(a[1], b[1])),
            m(f(a[2], b[2])),
            m(f(a[3], b[3])),
        ])
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $method(self, o: F64x4) -> F64x4 {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl BitOr for Mask4 {
    type Output = Mask4;
    #[inline(always)]
    fn bitor(self, o: Mask4) -> Mask4 {
        Mask4(std::array::from_fn(|l| self.0[l] | o.0[l]))
    }
}

impl Real for F64x4 {
    type Mask = Mask4;
    #[inline(always)]
    fn splat(x: f64) -> F64x4 {
        F64x4([x; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> F64x4 {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn lt(self, o: F64x4) -> Mask4 {
        self.test(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: F64x4) -> Mask4 {
        self.test(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, o: F64x4) -> Mask4 {
        self.test(o, |a, b| a > b)
    }
    #[inline(always)]
    fn select(mask: Mask4, a: F64x4, b: F64x4) -> F64x4 {
        let (m, a, b) = (mask.0, a.0, b.0);
        let pick = |l: usize| f64::from_bits(a[l].to_bits() & m[l] | b[l].to_bits() & !m[l]);
        F64x4([pick(0), pick(1), pick(2), pick(3)])
    }
}
