//! Lane types: a kernel written once over [`Lane`] runs on one `f64` ([`Lane`] for `f64`, the scalar
//! path) or on two independent values packed in one SIMD register ([`F64x2`], `wide`'s `f64x2`), so that
//! one pass can carry two evaluations side by side. Every operation is the IEEE operation lane by lane (no
//! fused multiply-add, no reassociation), so a lane's result is bit for bit the scalar one, whatever the
//! other lane holds.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub};

/// What a series or a kernel written once for `f64` and for lanes needs of its argument.
pub trait Real:
    Copy + Add<Output = Self> + Mul<Output = Self> + Add<f64, Output = Self> + Mul<f64, Output = Self>
{
}

impl Real for f64 {}

/// A value of `WIDTH` independent `f64` lanes, every operation lane by lane.
pub trait Lane:
    Real
    + Default
    + Sub<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + Sub<f64, Output = Self>
{
    /// Number of lanes.
    const WIDTH: usize;
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// Lane l is `f(l)`.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// Lane l.
    fn lane(self, l: usize) -> f64;
    /// |x| in every lane.
    fn abs(self) -> Self;
    /// √x in every lane (correctly rounded, as `f64::sqrt`).
    fn sqrt(self) -> Self;
    /// Whether every lane is below `bound`.
    fn all_below(self, bound: f64) -> bool;
}

impl Lane for f64 {
    const WIDTH: usize = 1;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn all_below(self, bound: f64) -> bool {
        self < bound
    }
}

/// Two `f64` lanes in one SIMD register.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(transparent)]
pub struct F64x2(wide::f64x2);

impl F64x2 {
    /// The lanes `[a, b]`.
    #[inline(always)]
    pub fn new(lanes: [f64; 2]) -> Self {
        Self(wide::f64x2::new(lanes))
    }

    /// The lanes as an array.
    #[inline(always)]
    pub fn to_array(self) -> [f64; 2] {
        self.0.to_array()
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident) => {
        impl $trait for F64x2 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: Self) -> Self {
                Self($trait::$method(self.0, rhs.0))
            }
        }
        impl $trait<f64> for F64x2 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: f64) -> Self {
                Self($trait::$method(self.0, wide::f64x2::splat(rhs)))
            }
        }
    };
}

lane_op!(Add, add);
lane_op!(Sub, sub);
lane_op!(Mul, mul);
lane_op!(Div, div);

impl Neg for F64x2 {
    type Output = Self;
    /// The sign bit flipped (as `-x` on `f64`, zeros included).
    #[inline(always)]
    fn neg(self) -> Self {
        Self(-self.0)
    }
}

impl AddAssign for F64x2 {
    #[inline(always)]
    fn add_assign(&mut self, rhs: Self) {
        *self = *self + rhs;
    }
}

impl Real for F64x2 {}

impl Lane for F64x2 {
    const WIDTH: usize = 2;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self(wide::f64x2::splat(x))
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let a = f(0);
        Self::new([a, f(1)])
    }
    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        self.to_array()[l]
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Self(self.0.abs())
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Self(self.0.sqrt())
    }
    #[inline(always)]
    fn all_below(self, bound: f64) -> bool {
        let [a, b] = self.to_array();
        a < bound && b < bound
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test] // Every operation is the scalar one in each lane, to the bit (signed zeros and a subnormal included).
    fn lanes_do_the_scalar_arithmetic() {
        let values = [1.5, -2.25, 1e-310, -0.0, 0.0, 3.0, 0.1, 7.0, -1e300];
        for &x in &values {
            for &y in &values {
                let (a, b) = (F64x2::new([x, y]), F64x2::new([y, x]));
                let bits = |v: F64x2| v.to_array().map(f64::to_bits);
                let want = |f: fn(f64, f64) -> f64| [f(x, y), f(y, x)].map(f64::to_bits);
                assert_eq!(bits(a + b), want(|p, q| p + q));
                assert_eq!(bits(a - b), want(|p, q| p - q));
                assert_eq!(bits(a * b), want(|p, q| p * q));
                assert_eq!(bits(a / b), want(|p, q| p / q));
                assert_eq!(bits(a * 0.3), [x * 0.3, y * 0.3].map(f64::to_bits));
                assert_eq!(bits(a - 0.3), [x - 0.3, y - 0.3].map(f64::to_bits));
                assert_eq!(bits(-a), [-x, -y].map(f64::to_bits));
                assert_eq!(bits(Lane::abs(a)), [x.abs(), y.abs()].map(f64::to_bits));
                assert_eq!(bits(Lane::sqrt(a)), [x.sqrt(), y.sqrt()].map(f64::to_bits));
                assert_eq!(a.all_below(2.0), x < 2.0 && y < 2.0);
                assert_eq!([a.lane(0), a.lane(1)].map(f64::to_bits), [x, y].map(f64::to_bits));
            }
        }
        assert_eq!(F64x2::splat(4.0).to_array(), [4.0, 4.0]);
        assert_eq!(F64x2::from_fn(|l| l as f64).to_array(), [0.0, 1.0]);
    }
}
