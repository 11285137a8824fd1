//! Planar rotations and cross products, generic over the scalar.
use crate::nlp::Scalar;

/// `R(a) v`.
#[inline(always)]
pub fn rot<D: Scalar>(a: D, v: [D; 2]) -> [D; 2] {
    turn(a.sin_cos(), v)
}

/// `R(a) v` for a constant vector `v`.
#[inline(always)]
pub fn rot_c<D: Scalar>(a: D, v: [f64; 2]) -> [D; 2] {
    turn_c(a.sin_cos(), v)
}

/// `R(a) v` from `(sin a, cos a)`: vectors turned by one angle share its
/// sine and cosine (a dual number's are dear).
#[inline(always)]
pub fn turn<D: Scalar>((s, c): (D, D), v: [D; 2]) -> [D; 2] {
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// [`turn`] of a constant vector.
#[inline(always)]
pub fn turn_c<D: Scalar>((s, c): (D, D), v: [f64; 2]) -> [D; 2] {
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// The 2D cross product `a × b = a_x b_y - a_y b_x`.
#[inline(always)]
pub fn cross<D: Scalar>(a: [D; 2], b: [D; 2]) -> D {
    a[0] * b[1] - a[1] * b[0]
}

pub fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

pub fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
