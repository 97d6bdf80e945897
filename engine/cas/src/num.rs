//! Exact rational numbers for the symbolic core.
//!
//! Symbolic work never touches `f64`: coefficients are arbitrary-size
//! rationals, and conversion to floating point happens only when an
//! expression is evaluated.

use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, ToPrimitive, Zero};

pub use fastq::Q;

mod fastq {
    //! `Q`: an exact rational that keeps small values inline.
    //!
    //! Mechanics coefficients are almost always small (`1/2`, `3`, `-12`),
    //! and a big-integer rational allocates and runs a big gcd on every
    //! operation. `Q` stores numerator and denominator as `i64` while they
    //! fit and falls back to `BigRational` otherwise. The representation is
    //! canonical (reduced, positive denominator, `Big` only when the value
    //! does not fit), so equality, hashing and ordering are structural or
    //! exact.

    use std::cmp::Ordering;
    use std::fmt;
    use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

    use num_bigint::BigInt;
    use num_rational::BigRational;
    use num_traits::{One, Signed, ToPrimitive, Zero};

    /// An exact rational of arbitrary size.
    #[derive(Clone, PartialEq, Eq, Hash)]
    pub enum Q {
        /// `n / d` with `d > 0` and `gcd(n, d) = 1`.
        Small(i64, i64),
        /// A value that does not fit in `Small`.
        Big(Box<BigRational>),
    }

    fn gcd_u64(mut a: u64, mut b: u64) -> u64 {
        if a == 0 {
            return b;
        }
        if b == 0 {
            return a;
        }
        let shift = (a | b).trailing_zeros();
        a >>= a.trailing_zeros();
        loop {
            b >>= b.trailing_zeros();
            if a > b {
                std::mem::swap(&mut a, &mut b);
            }
            b -= a;
            if b == 0 {
                return a << shift;
            }
        }
    }

    impl Q {
        /// From a numerator and a denominator in `i128` (reduced here).
        fn from_i128(n: i128, d: i128) -> Q {
            assert!(d != 0, "rational with zero denominator");
            // Machine-word values (nearly all) reduce without 128-bit division.
            if let (Ok(n), Ok(d)) = (i64::try_from(n), i64::try_from(d)) {
                if n != i64::MIN && d != i64::MIN {
                    let (n, d) = if d < 0 { (-n, -d) } else { (n, d) };
                    let g = gcd_u64(n.unsigned_abs(), d as u64) as i64;
                    return if g > 1 {
                        Q::Small(n / g, d / g)
                    } else {
                        Q::Small(n, d)
                    };
                }
            }
            let (mut n, mut d) = if d < 0 { (-n, -d) } else { (n, d) };
            let g = gcd_u128(n.unsigned_abs(), d as u128);
            if g > 1 {
                n /= g as i128;
                d /= g as i128;
            }
            match (i64::try_from(n), i64::try_from(d)) {
                (Ok(a), Ok(b)) => Q::Small(a, b),
                _ => Q::Big(Box::new(BigRational::new_raw(
                    BigInt::from(n),
                    BigInt::from(d),
                ))),
            }
        }

        fn from_big(r: BigRational) -> Q {
            match (r.numer().to_i64(), r.denom().to_i64()) {
                (Some(a), Some(b)) => Q::Small(a, b),
                _ => Q::Big(Box::new(r)),
            }
        }

        fn big(&self) -> BigRational {
            match self {
                Q::Small(n, d) => BigRational::new_raw(BigInt::from(*n), BigInt::from(*d)),
                Q::Big(b) => (**b).clone(),
            }
        }

        /// `n / d` (reduced). Panics if `d` is zero.
        pub fn new(n: BigInt, d: BigInt) -> Q {
            Q::from_big(BigRational::new(n, d))
        }

        /// An integer.
        pub fn from_integer(n: BigInt) -> Q {
            match n.to_i64() {
                Some(a) => Q::Small(a, 1),
                None => Q::Big(Box::new(BigRational::from_integer(n))),
            }
        }

        /// A machine integer.
        pub fn from_i64(n: i64) -> Q {
            Q::Small(n, 1)
        }

        /// The numerator (the sign is here).
        pub fn numer(&self) -> BigInt {
            match self {
                Q::Small(n, _) => BigInt::from(*n),
                Q::Big(b) => b.numer().clone(),
            }
        }

        /// The positive denominator.
        pub fn denom(&self) -> BigInt {
            match self {
                Q::Small(_, d) => BigInt::from(*d),
                Q::Big(b) => b.denom().clone(),
            }
        }

        /// `(numerator, denominator)` when both fit in `i64`.
        pub fn small(&self) -> Option<(i64, i64)> {
            match self {
                Q::Small(n, d) => Some((*n, *d)),
                Q::Big(_) => None,
            }
        }

        /// Whether the denominator is 1.
        pub fn is_integer(&self) -> bool {
            match self {
                Q::Small(_, d) => *d == 1,
                Q::Big(b) => b.is_integer(),
            }
        }

        /// The integer part, rounded towards zero.
        pub fn to_integer(&self) -> BigInt {
            match self {
                Q::Small(n, d) => BigInt::from(n / d),
                Q::Big(b) => b.to_integer(),
            }
        }

        /// `1 / self`. Panics on zero.
        pub fn recip(&self) -> Q {
            match self {
                Q::Small(n, d) => Q::from_i128(*d as i128, *n as i128),
                Q::Big(b) => Q::from_big(b.recip()),
            }
        }

        /// Whether `self < 0`.
        pub fn is_negative(&self) -> bool {
            match self {
                Q::Small(n, _) => *n < 0,
                Q::Big(b) => b.is_negative(),
            }
        }

        /// Whether `self > 0`.
        pub fn is_positive(&self) -> bool {
            match self {
                Q::Small(n, _) => *n > 0,
                Q::Big(b) => b.is_positive(),
            }
        }

        /// The size in bits of the larger of numerator and denominator.
        pub fn bits(&self) -> u64 {
            match self {
                Q::Small(n, d) => {
                    (64 - n.unsigned_abs().leading_zeros()).max(64 - d.leading_zeros()) as u64
                }
                Q::Big(b) => b.numer().bits().max(b.denom().bits()),
            }
        }

        /// The largest integer `≤ self`.
        pub fn floor(&self) -> Q {
            match self {
                Q::Small(n, d) => Q::Small(n.div_euclid(*d), 1),
                Q::Big(b) => Q::from_big(b.floor()),
            }
        }

        /// `|self|`.
        pub fn abs(&self) -> Q {
            if self.is_negative() {
                -self
            } else {
                self.clone()
            }
        }
    }

    fn gcd_u128(a: u128, b: u128) -> u128 {
        if let (Ok(x), Ok(y)) = (u64::try_from(a), u64::try_from(b)) {
            return gcd_u64(x, y) as u128;
        }
        let (mut a, mut b) = (a, b);
        while b != 0 {
            let t = a % b;
            a = b;
            b = t;
        }
        a
    }

    /// The numerator of an integer, without copying a big one.
    fn int_parts(a: &Q) -> Option<std::borrow::Cow<'_, BigInt>> {
        match a {
            Q::Small(n, 1) => Some(std::borrow::Cow::Owned(BigInt::from(*n))),
            Q::Big(b) if b.is_integer() => Some(std::borrow::Cow::Borrowed(b.numer())),
            _ => None,
        }
    }

    fn add(a: &Q, b: &Q) -> Q {
        if let (Q::Small(an, ad), Q::Small(bn, bd)) = (a, b) {
            if *ad == 1 && *bd == 1 {
                if let Some(n) = an.checked_add(*bn).filter(|&n| n != i64::MIN) {
                    return Q::Small(n, 1);
                }
            }
            if ad == bd {
                return Q::from_i128(*an as i128 + *bn as i128, *ad as i128);
            }
            let n = *an as i128 * *bd as i128 + *bn as i128 * *ad as i128;
            return Q::from_i128(n, *ad as i128 * *bd as i128);
        }
        // Integers need no gcd.
        if let (Some(x), Some(y)) = (int_parts(a), int_parts(b)) {
            return Q::from_integer(x.as_ref() + y.as_ref());
        }
        Q::from_big(a.big() + b.big())
    }

    fn mul(a: &Q, b: &Q) -> Q {
        if let (&Q::Small(an, ad), &Q::Small(bn, bd)) = (a, b) {
            // Cancel across first: the product of reduced fractions whose
            // cross factors are coprime is reduced, so no gcd of the product.
            if an == 0 || bn == 0 {
                return Q::Small(0, 1);
            }
            let g = |x: i64, d: i64| {
                if d == 1 {
                    1
                } else {
                    gcd_u64(x.unsigned_abs(), d as u64) as i64
                }
            };
            let (g1, g2) = (g(an, bd), g(bn, ad));
            let (an, bd) = (an / g1, bd / g1);
            let (bn, ad) = (bn / g2, ad / g2);
            if let (Some(n), Some(d)) = (an.checked_mul(bn), ad.checked_mul(bd)) {
                return Q::Small(n, d);
            }
            return Q::from_i128(an as i128 * bn as i128, ad as i128 * bd as i128);
        }
        if let (Some(x), Some(y)) = (int_parts(a), int_parts(b)) {
            return Q::from_integer(x.as_ref() * y.as_ref());
        }
        Q::from_big(a.big() * b.big())
    }

    fn neg(a: &Q) -> Q {
        match a {
            Q::Small(n, d) => match n.checked_neg() {
                Some(m) => Q::Small(m, *d),
                None => Q::from_big(-a.big()),
            },
            Q::Big(b) => Q::from_big(-(**b).clone()),
        }
    }

    fn div(a: &Q, b: &Q) -> Q {
        mul(a, &b.recip())
    }

    macro_rules! binop {
        ($tr:ident, $m:ident, $f:ident, $atr:ident, $am:ident) => {
            impl $tr<&Q> for &Q {
                type Output = Q;
                fn $m(self, o: &Q) -> Q {
                    $f(self, o)
                }
            }
            impl $tr<Q> for &Q {
                type Output = Q;
                fn $m(self, o: Q) -> Q {
                    $f(self, &o)
                }
            }
            impl $tr<&Q> for Q {
                type Output = Q;
                fn $m(self, o: &Q) -> Q {
                    $f(&self, o)
                }
            }
            impl $tr<Q> for Q {
                type Output = Q;
                fn $m(self, o: Q) -> Q {
                    $f(&self, &o)
                }
            }
            impl $atr<&Q> for Q {
                fn $am(&mut self, o: &Q) {
                    *self = $f(self, o);
                }
            }
            impl $atr<Q> for Q {
                fn $am(&mut self, o: Q) {
                    *self = $f(self, &o);
                }
            }
        };
    }

    fn sub(a: &Q, b: &Q) -> Q {
        add(a, &neg(b))
    }

    binop!(Add, add, add, AddAssign, add_assign);
    binop!(Sub, sub, sub, SubAssign, sub_assign);
    binop!(Mul, mul, mul, MulAssign, mul_assign);
    binop!(Div, div, div, DivAssign, div_assign);

    impl Neg for Q {
        type Output = Q;
        fn neg(self) -> Q {
            neg(&self)
        }
    }

    impl Neg for &Q {
        type Output = Q;
        fn neg(self) -> Q {
            neg(self)
        }
    }

    impl Ord for Q {
        fn cmp(&self, o: &Q) -> Ordering {
            if let (Q::Small(an, ad), Q::Small(bn, bd)) = (self, o) {
                return (*an as i128 * *bd as i128).cmp(&(*bn as i128 * *ad as i128));
            }
            self.big().cmp(&o.big())
        }
    }

    impl PartialOrd for Q {
        fn partial_cmp(&self, o: &Q) -> Option<Ordering> {
            Some(self.cmp(o))
        }
    }

    impl Zero for Q {
        fn zero() -> Q {
            Q::Small(0, 1)
        }
        fn is_zero(&self) -> bool {
            matches!(self, Q::Small(0, _))
        }
    }

    impl One for Q {
        fn one() -> Q {
            Q::Small(1, 1)
        }
        fn is_one(&self) -> bool {
            matches!(self, Q::Small(1, 1))
        }
    }

    impl ToPrimitive for Q {
        fn to_i64(&self) -> Option<i64> {
            match self {
                Q::Small(n, 1) => Some(*n),
                Q::Small(..) => None,
                Q::Big(b) => b.to_i64(),
            }
        }
        fn to_u64(&self) -> Option<u64> {
            self.to_i64().and_then(|n| u64::try_from(n).ok())
        }
        fn to_f64(&self) -> Option<f64> {
            match self {
                Q::Small(n, d) => Some(*n as f64 / *d as f64),
                Q::Big(b) => b.to_f64(),
            }
        }
    }

    impl fmt::Display for Q {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            match self {
                Q::Small(n, 1) => write!(f, "{n}"),
                Q::Small(n, d) => write!(f, "{n}/{d}"),
                Q::Big(b) => write!(f, "{b}"),
            }
        }
    }

    impl fmt::Debug for Q {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            fmt::Display::fmt(self, f)
        }
    }
}

/// `b ^ n` for an integer `n` (negative powers invert `b`, which must be non-zero).
pub fn pow_q(b: &Q, n: &BigInt) -> Q {
    let mag = n.abs().to_u64().expect("exponent checked by caller");
    let mut result = Q::one();
    let mut base = b.clone();
    let mut k = mag;
    while k > 0 {
        if k & 1 == 1 {
            result *= &base;
        }
        k >>= 1;
        if k > 0 {
            base = &base * &base;
        }
    }
    if n.is_negative() {
        result.recip()
    } else {
        result
    }
}

/// The exact `q`-th root of a non-negative integer, if there is one.
pub fn exact_root(n: &BigInt, q: u32) -> Option<BigInt> {
    if n.is_negative() || q == 0 {
        return None;
    }
    if n.is_zero() || n.is_one() || q == 1 {
        return Some(n.clone());
    }
    let r = n.nth_root(q);
    if num_traits::pow(r.clone(), q as usize) == *n {
        Some(r)
    } else {
        None
    }
}

/// Parses a decimal literal (`12`, `0.25`, `1.5e-3`) into an exact rational.
pub fn parse_decimal(s: &str) -> Option<Q> {
    let (mantissa, exponent) = match s.find(['e', 'E']) {
        Some(i) => (&s[..i], s[i + 1..].parse::<i64>().ok()?),
        None => (s, 0),
    };
    let (int_part, frac_part) = match mantissa.find('.') {
        Some(i) => (&mantissa[..i], &mantissa[i + 1..]),
        None => (mantissa, ""),
    };
    if int_part.is_empty() && frac_part.is_empty() {
        return None;
    }
    let digits = format!("{int_part}{frac_part}");
    let n: BigInt = digits.parse().ok()?;
    let scale = exponent.checked_sub(frac_part.len() as i64)?;
    if scale.unsigned_abs() > 10_000 {
        return None;
    }
    let ten = BigInt::from(10);
    let p = num_traits::pow(ten, scale.unsigned_abs() as usize);
    Some(if scale >= 0 {
        Q::from_integer(n * p)
    } else {
        Q::new(n, p)
    })
}

/// The gcd of the numerators and the lcm of the denominators: the positive
/// rational content of a list of coefficients.
pub fn content<'a>(qs: impl IntoIterator<Item = &'a Q>) -> Q {
    let mut g = BigInt::zero();
    let mut l = BigInt::one();
    // Small values first, in machine integers.
    let (mut sg, mut sl): (u64, u64) = (0, 1);
    let mut small = true;
    for q in qs {
        if small {
            if let Some((n, d)) = q.small() {
                sg = fastq_gcd(sg, n.unsigned_abs());
                let dl = d as u64 / fastq_gcd(sl, d as u64);
                match sl.checked_mul(dl) {
                    Some(v) if v <= i64::MAX as u64 => {
                        sl = v;
                        continue;
                    }
                    _ => {}
                }
            }
            small = false;
            g = BigInt::from(sg);
            l = BigInt::from(sl);
        }
        g = g.gcd(&q.numer());
        l = l.lcm(&q.denom());
    }
    if small {
        return if sg == 0 {
            Q::one()
        } else {
            Q::new(BigInt::from(sg), BigInt::from(sl))
        };
    }
    if g.is_zero() {
        Q::one()
    } else {
        Q::new(g, l)
    }
}

fn fastq_gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        let t = a % b;
        a = b;
        b = t;
    }
    a
}

/// The nearest `f64` to a rational.
pub fn to_f64(q: &Q) -> f64 {
    q.to_f64().unwrap_or(f64::NAN)
}

/// `a * b` (kept for call sites; `Q` has its own small-value fast path).
pub fn mul_q(a: &Q, b: &Q) -> Q {
    a * b
}

/// `a + b`.
pub fn add_q(a: &Q, b: &Q) -> Q {
    a + b
}

/// `a += b`.
pub fn add_assign_q(a: &mut Q, b: &Q) {
    *a += b;
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_rational::BigRational;
    use proptest::prelude::*;

    fn big(q: &Q) -> BigRational {
        BigRational::new(q.numer(), q.denom())
    }

    fn value() -> impl Strategy<Value = Q> {
        let edge = prop::sample::select(vec![
            i64::MIN,
            i64::MIN + 1,
            -1,
            0,
            1,
            i64::MAX - 1,
            i64::MAX,
            1 << 62,
            3,
        ]);
        (
            prop_oneof![edge.clone(), any::<i64>(), -1000i64..1000],
            prop_oneof![edge, any::<i64>(), 1i64..1000],
        )
            .prop_filter("non-zero denominator", |(_, d)| *d != 0)
            .prop_map(|(n, d)| Q::new(BigInt::from(n), BigInt::from(d)))
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

        /// Every operation agrees with `BigRational`, and the representation
        /// stays canonical (so `==` and hashing are exact).
        #[test]
        fn small_rationals_agree_with_big_rationals(a in value(), b in value()) {
            let (ba, bb) = (big(&a), big(&b));
            prop_assert_eq!(big(&(&a + &b)), &ba + &bb);
            prop_assert_eq!(big(&(&a - &b)), &ba - &bb);
            prop_assert_eq!(big(&(&a * &b)), &ba * &bb);
            if !b.is_zero() {
                prop_assert_eq!(big(&(&a / &b)), &ba / &bb);
            }
            prop_assert_eq!(big(&-&a), -ba.clone());
            // Results are canonical too: rebuilt from their value, they are equal.
            for r in [&a + &b, &a - &b, &a * &b] {
                prop_assert_eq!(Q::new(r.numer(), r.denom()), r);
            }
            prop_assert_eq!(a.cmp(&b), ba.cmp(&bb));
            prop_assert_eq!(big(&a.floor()), ba.floor());
            // Canonical: the same value built another way is equal.
            let again = Q::new(ba.numer().clone() * 3, ba.denom().clone() * 3);
            prop_assert_eq!(&again, &a);
            prop_assert!(matches!(a, Q::Big(_)) == (ba.numer().to_i64().is_none() || ba.denom().to_i64().is_none()));
        }
    }
}
