//! Exact rational numbers for the symbolic core.
//!
//! Symbolic work never touches `f64`: coefficients are arbitrary-size
//! rationals, and conversion to floating point happens only when an
//! expression is evaluated.

use num_bigint::BigInt;
use num_integer::Integer;
use num_traits::{One, Signed, ToPrimitive, Zero};

/// An exact rational of arbitrary size.
pub type Q = num_rational::BigRational;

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
    for q in qs {
        g = g.gcd(q.numer());
        l = l.lcm(q.denom());
    }
    if g.is_zero() {
        Q::one()
    } else {
        Q::new(g, l)
    }
}

/// The nearest `f64` to a rational.
pub fn to_f64(q: &Q) -> f64 {
    q.to_f64().unwrap_or(f64::NAN)
}

/// `a * b`, with a fast path for integers (no gcd needed).
pub fn mul_q(a: &Q, b: &Q) -> Q {
    if a.denom().is_one() && b.denom().is_one() {
        Q::from_integer(a.numer() * b.numer())
    } else {
        a * b
    }
}

/// `a + b`, with a fast path for integers.
pub fn add_q(a: &Q, b: &Q) -> Q {
    if a.denom().is_one() && b.denom().is_one() {
        Q::from_integer(a.numer() + b.numer())
    } else {
        a + b
    }
}

/// `a += b`, with a fast path for integers.
pub fn add_assign_q(a: &mut Q, b: &Q) {
    if a.denom().is_one() && b.denom().is_one() {
        *a = Q::from_integer(a.numer() + b.numer());
    } else {
        *a += b;
    }
}
