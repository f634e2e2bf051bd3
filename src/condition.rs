//! 1/κ, the inverse condition number of a 3 × 3 Jacobian, from the rows of its scaled form:
//! one voxel at a time ([`inverse_condition`]) or four at a time in SIMD lanes
//! ([`inverse_condition_many`]), with the same operations in the same order, so the two agree
//! bit for bit. Read it beside `inverse_condition` in `shaders/common.wgsl`, its f32 twin.
//!
//! No branch and no library call: the trigonometric root of the characteristic cubic,
//! cos(acos(r)/3), is a polynomial ([`cos_third_acos`]), and the special cases are selects, so
//! that the compiler turns the loop over lanes into packed instructions.

use crate::geometry::Vec3;
use crate::lanes::{F64x4, Real, LANES};

/// The coefficients (constant first) of the degree-17 polynomial P with
/// P(√(2 + 2r) − 1) = cos(acos(r)/3) to within 1.5e-15 for r ∈ [−1, 1] (evaluated as
/// [`cos_third_acos`] does).
///
/// Why this variable: with u = √((1 + r)/2), acos(r) = 2 acos(u), and cos(2/3 · acos(u)) is
/// analytic on u ∈ [0, 1] (the square-root branch point of acos at r = −1, where the cubic has
/// a double root, is taken out by the square root; at r = 1, cos(x/3) is even in x = acos(r)).
/// On t = 2u − 1 ∈ [−1, 1] its Chebyshev coefficients fall by about 6.6 per degree, so degree 17
/// reaches rounding; these are the Chebyshev interpolant's, converted to monomials exactly (they
/// fall like 0.3^k, so evaluating them in t loses nothing). `condition_tests` checks the bound.
const COS_THIRD_ACOS: [f64; 18] = [
    0.7660444431189782,
    0.24740906632285953,
    -0.015509188436483273,
    0.0024663528148393217,
    -0.000504124691372343,
    0.00011642545592279035,
    -2.8919932978852177e-05,
    7.541061946386707e-06,
    -2.035889855986765e-06,
    5.64201550523613e-07,
    -1.594786097927107e-07,
    4.577010352946331e-08,
    -1.3466814962802334e-08,
    4.0286485258889115e-09,
    -1.061293733463649e-09,
    2.899433582115307e-10,
    -1.6156939882896832e-10,
    5.418598902906524e-11,
];

/// cos(acos(r)/3) for r ∈ [−1, 1], branch free (see [`COS_THIRD_ACOS`]).
#[inline(always)]
pub fn cos_third_acos<T: Real>(r: T) -> T {
    let t = (T::splat(2.0) + T::splat(2.0) * r).sqrt() - T::splat(1.0);
    // Estrin's scheme: pairs, then pairs of pairs in t², t⁴, t⁸, t¹⁶, so that the chain of
    // dependent operations is 6 long instead of Horner's 34 (macros, not closures, which are not
    // always inlined).
    macro_rules! c {
        ($k:expr) => {
            T::splat(COS_THIRD_ACOS[$k])
        };
    }
    macro_rules! q {
        ($i:expr) => {
            c!(2 * $i) + c!(2 * $i + 1) * t
        };
    }
    let t2 = t * t;
    let t4 = t2 * t2;
    let t8 = t4 * t4;
    let t16 = t8 * t8;
    let r = [
        q!(0) + q!(1) * t2,
        q!(2) + q!(3) * t2,
        q!(4) + q!(5) * t2,
        q!(6) + q!(7) * t2,
    ];
    let u = (r[0] + r[1] * t4) + (r[2] + r[3] * t4) * t8;
    u + q!(8) * t16
}

/// 1/κ = sqrt(λ_min / λ_max) of the Gram matrix G = R Rᵀ of the rows R, in closed form.
///
/// λ_max comes from the trigonometric solution of the characteristic cubic (accurate relative to
/// itself). λ_min is not taken from the same formula, which loses it to cancellation near a
/// singularity; it comes from the invariants s2 = λ1λ2 + λ1λ3 + λ2λ3 = Σ |r_i × r_j|² and
/// s3 = λ1λ2λ3 = (r_1·(r_2 × r_3))², sums of squares that need no subtraction of large terms.
/// Then λ_mid + λ_min = (s2 - s3/λ_max)/λ_max and λ_mid λ_min = s3/λ_max, a quadratic solved
/// stably. The triple product is accurate to about ε|r_1||r_2||r_3|, so when the rows are close to
/// rank 1 (σ_2/σ_1 ≲ 1e-6, all three links nearly parallel) λ_min/λ_max from it is rounding over
/// rounding; it is capped by λ_mid/λ_max (λ_min ≤ λ_mid), so 1/κ there is at most about σ_2/σ_1
/// (0 to rounding for rows of rank 1); elsewhere (tested down to σ_2/σ_1 = 1e-5) it agrees with
/// an SVD to 1e-9.
#[inline(always)]
pub fn inverse_condition(rows: &[Vec3; 3]) -> f64 {
    let [a, b, c] = rows;
    inverse_condition_of([a.x, a.y, a.z], [b.x, b.y, b.z], [c.x, c.y, c.z])
}

/// [`inverse_condition`] of many row sets, in order, bit for bit the same values: four at a
/// time in [`F64x4`] lanes (one per coordinate), the same arithmetic on each lane.
#[inline(always)]
pub fn inverse_condition_many(rows: &[[Vec3; 3]], mut emit: impl FnMut(f64)) {
    for group in rows.chunks(LANES) {
        // The identity for the lanes past the end: a cheap, well-defined value nobody reads.
        let mut r = [[[0.0; LANES]; 3]; 3];
        for (k, row) in r.iter_mut().enumerate() {
            row[k] = [1.0; LANES];
        }
        for (l, rows) in group.iter().enumerate() {
            for (k, v) in rows.iter().enumerate() {
                r[k][0][l] = v.x;
                r[k][1][l] = v.y;
                r[k][2][l] = v.z;
            }
        }
        let row = |k: usize| {
            let [x, y, z] = r[k];
            [F64x4(x), F64x4(y), F64x4(z)]
        };
        let out = inverse_condition_of(row(0), row(1), row(2));
        for &v in &out.0[..group.len()] {
            emit(v);
        }
    }
}

/// A mechanism's scaled Jacobian rows at four points given in lanes (each coordinate an
/// [`F64x4`]; row k's x, y, z likewise), for [`inverse_conditions_in_lanes`]. A trait method
/// inlined always, not a closure: a closure this long was not inlined into the AVX2 callers,
/// and then ran its lanes one by one (15 % slower).
pub trait RowsInLanes {
    fn rows_in_lanes(&self, p: [F64x4; 3]) -> [[F64x4; 3]; 3];
}

/// 1/κ at each of `points`, in order, four at a time, from `m`'s rows in lanes: each lane's 1/κ
/// bit for bit what [`inverse_condition`] gives those rows (for a mechanism that computes its
/// rows in lanes too: `VoxelKernel::feasible_inverse_conditions`). The lanes past the end of
/// the last group repeat its last point, and are not emitted.
#[inline(always)]
pub fn inverse_conditions_in_lanes<M: RowsInLanes>(
    m: &M,
    points: &[Vec3],
    mut emit: impl FnMut(f64),
) {
    for group in points.chunks(LANES) {
        let mut p = [F64x4([0.0; LANES]); 3];
        for l in 0..LANES {
            let q = group[l.min(group.len() - 1)];
            for (a, lanes) in p.iter_mut().enumerate() {
                lanes.0[l] = q[a];
            }
        }
        let [r0, r1, r2] = m.rows_in_lanes(p);
        let out = inverse_condition_of(r0, r1, r2);
        for &v in &out.0[..group.len()] {
            emit(v);
        }
    }
}

/// The dot product of two vectors given in lanes, in the order of nalgebra's (x, then y, then
/// z), so that lanes give its bits.
#[inline(always)]
pub fn dot_lanes(a: [F64x4; 3], b: [F64x4; 3]) -> F64x4 {
    dot(a, b)
}

/// The arithmetic of [`inverse_condition`], on one voxel or on lanes, with selects for the
/// special cases (G = 0, or G a multiple of I).
#[inline(always)]
fn dot<T: Real>(a: [T; 3], b: [T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline(always)]
fn inverse_condition_of<T: Real>(r0: [T; 3], r1: [T; 3], r2: [T; 3]) -> T {
    let k = T::splat;
    let m00 = dot(r0, r0);
    let m11 = dot(r1, r1);
    let m22 = dot(r2, r2);
    let m01 = dot(r0, r1);
    let m02 = dot(r0, r2);
    let m12 = dot(r1, r2);
    let x01 = cross(r0, r1);
    let x02 = cross(r0, r2);
    let x12 = cross(r1, r2);
    let s2 = dot(x01, x01) + dot(x02, x02) + dot(x12, x12);
    let det = dot(r0, x12);
    let s3 = det * det;

    let q = (m00 + m11 + m22) / k(3.0);
    let b00 = m00 - q;
    let b11 = m11 - q;
    let b22 = m22 - q;
    let p1 = m01 * m01 + m02 * m02 + m12 * m12;
    let p2 = b00 * b00 + b11 * b11 + b22 * b22 + k(2.0) * p1;
    // G = 0 has 1/κ = 0; G a multiple of the identity is perfectly conditioned.
    let zero = q.le(k(0.0));
    let identity = p2.le(k(1e-30) * q * q);
    let special = zero | identity;
    let p = (p2 * k(1.0 / 6.0)).sqrt();
    let det_b = b00 * (b11 * b22 - m12 * m12) - m01 * (m01 * b22 - m12 * m02)
        + m02 * (m01 * m12 - b11 * m02);
    // det_b / (2p³) with p³ = p·p2/6, in [−1, 1]; 0 where a special case answers.
    let r = k(3.0) * det_b / T::select(special, k(1.0), p * p2);
    let r = T::select(special, k(0.0), r);
    let r = T::select(r.lt(k(-1.0)), k(-1.0), r);
    let r = T::select(r.gt(k(1.0)), k(1.0), r);

    let lambda_max = q + k(2.0) * p * cos_third_acos(r);
    let inv_max = k(1.0) / T::select(special, k(1.0), lambda_max);
    let prod = s3 * inv_max;
    let sum = (s2 - prod) * inv_max;
    let disc = sum * sum - k(4.0) * prod;
    let disc = T::select(disc.gt(k(0.0)), disc, k(0.0));
    let lambda_mid = k(0.5) * (sum + disc.sqrt());
    // λ_min / λ_max = prod / (λ_mid λ_max).
    let positive = lambda_mid.gt(k(0.0));
    let ratio = prod * inv_max / T::select(positive, lambda_mid, k(1.0));
    let ratio = T::select(positive, ratio, k(0.0));
    // λ_min ≤ λ_mid: near rank 1 (three links parallel, as everywhere in a 3-PUU with a = b,
    // θ = 0 and vertical rails) prod and λ_mid are both rounding, and their quotient was seen to
    // give 1/κ = 0.056 for rows of rank 1; λ_mid/λ_max bounds it by σ₂/σ₁, as it must.
    let cap = lambda_mid * inv_max;
    let ratio = T::select(ratio.gt(cap), cap, ratio);
    let ratio = T::select(ratio.lt(k(0.0)), k(0.0), ratio);
    let ratio = T::select(ratio.gt(k(1.0)), k(1.0), ratio);
    let value = ratio.sqrt();
    T::select(zero, k(0.0), T::select(identity, k(1.0), value))
}

#[cfg(test)]
mod condition_tests {
    use super::*;

    fn random_rows(n: usize, seed: u64) -> Vec<[Vec3; 3]> {
        let mut seed = seed;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        (0..n)
            .map(|_| std::array::from_fn(|_| Vec3::new(next(), next(), next())))
            .collect()
    }

    /// The polynomial meets its stated bound against the library's acos and cos, on a dense
    /// grid of r and towards the double root at r = −1.
    #[test]
    fn cos_third_acos_is_within_its_bound() {
        let mut worst: f64 = 0.0;
        let mut check = |r: f64| {
            let exact = (r.acos() / 3.0).cos();
            worst = worst.max((cos_third_acos(r) - exact).abs());
        };
        for i in 0..=200_000 {
            check(-1.0 + 2.0 * f64::from(i) / 200_000.0);
        }
        for e in 0..160 {
            let s = 10f64.powf(-f64::from(e) / 10.0);
            check(-1.0 + s);
            check(1.0 - s);
        }
        assert!(worst <= 1.5e-15, "worst error {worst:e}");
        assert!((cos_third_acos(1.0) - 1.0).abs() <= 1e-15);
        assert!((cos_third_acos(-1.0) - 0.5).abs() <= 1e-15);
    }

    /// The earlier closed form, with the library's acos and cos: what the lanes replace.
    fn inverse_condition_with_library_trigonometry(rows: &[Vec3; 3]) -> f64 {
        let [r0, r1, r2] = rows;
        let (m00, m11, m22) = (r0.dot(r0), r1.dot(r1), r2.dot(r2));
        let (m01, m02, m12) = (r0.dot(r1), r0.dot(r2), r1.dot(r2));
        let (x01, x02, x12) = (r0.cross(r1), r0.cross(r2), r1.cross(r2));
        let s2 = x01.dot(&x01) + x02.dot(&x02) + x12.dot(&x12);
        let s3 = r0.dot(&x12).powi(2);
        let q = (m00 + m11 + m22) / 3.0;
        let (b00, b11, b22) = (m00 - q, m11 - q, m22 - q);
        let p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (m01 * m01 + m02 * m02 + m12 * m12);
        if q <= 0.0 {
            return 0.0;
        }
        if p2 <= 1e-30 * q * q {
            return 1.0;
        }
        let p = (p2 / 6.0).sqrt();
        let det_b = b00 * (b11 * b22 - m12 * m12) - m01 * (m01 * b22 - m12 * m02)
            + m02 * (m01 * m12 - b11 * m02);
        let r = (3.0 * det_b / (p * p2)).clamp(-1.0, 1.0);
        let lambda_max = q + 2.0 * p * (r.acos() / 3.0).cos();
        let prod = s3 / lambda_max;
        let sum = (s2 - prod) / lambda_max;
        let lambda_mid = 0.5 * (sum + (sum * sum - 4.0 * prod).max(0.0).sqrt());
        if lambda_mid > 0.0 {
            (prod / lambda_max / lambda_mid).clamp(0.0, 1.0).sqrt()
        } else {
            0.0
        }
    }

    /// The branch-free form agrees with the library trigonometry to 1e-12, on random rows and
    /// near-singular ones (nearly parallel rows). Where two eigenvalues nearly coincide (r near
    /// ±1, a double root of the cubic), λ_max depends on r like a square root, so that the
    /// rounding of r, the same in both, moves 1/κ by up to about 1e-9 in either form: there
    /// both are checked against the exact value (2e-9), and against each other at 1e-9.
    #[test]
    fn inverse_condition_matches_the_library_trigonometry() {
        let mut rows = random_rows(20_000, 11);
        let mut repeated = Vec::new();
        for (k, r) in random_rows(2_000, 12).into_iter().enumerate() {
            let e = 10f64.powi(-(k as i32 % 9) - 1);
            // Rank loss: the third row close to the first two's plane.
            rows.push([r[0], r[1], r[0] * 0.3 - r[1] * 0.7 + r[2] * e]);
            // Singular values (1, 1 + e, 1 + e) and (1 + e, 1 + e, 1): 1/κ = 1/(1 + e). (Below
            // e = 1e-6 the closed form's error grows like 1e-16/e: G is then within 1e-6 of a
            // multiple of the identity, and 1/κ within 1e-6 of 1.)
            let e = e.max(1e-6);
            let u = r[0].normalize();
            let v = r[1].cross(&u).normalize();
            let w = u.cross(&v);
            repeated.push(([u, v * (1.0 + e), w * (1.0 + e)], 1.0 / (1.0 + e)));
            repeated.push(([u * (1.0 + e), v * (1.0 + e), w], 1.0 / (1.0 + e)));
        }
        for r in &rows {
            let got = inverse_condition(r);
            let expected = inverse_condition_with_library_trigonometry(r);
            assert!(
                (got - expected).abs() <= 1e-12,
                "{r:?}: {got} vs {expected}"
            );
        }
        for (r, exact) in &repeated {
            let got = inverse_condition(r);
            let library = inverse_condition_with_library_trigonometry(r);
            assert!((got - exact).abs() <= 2e-9, "{r:?}: {got} vs exact {exact}");
            assert!((got - library).abs() <= 1e-9, "{r:?}: {got} vs {library}");
        }
    }

    /// Rows of rank 1 (three parallel links) have 1/κ = 0 to rounding, and rows near rank 1
    /// at most about σ₂/σ₁, as an SVD gives. Seen: 1/κ = 0.056 for rows of rank 1.
    #[test]
    fn rows_near_rank_one_have_1_over_kappa_below_sigma2_over_sigma1() {
        for r in random_rows(2_000, 13) {
            let v = r[0];
            assert!(inverse_condition(&[v, v * -0.7, v * 1.3]) <= 1e-7, "{v:?}");
            for e in [1e-3, 1e-6, 1e-9, 1e-12] {
                let rows = [v, v * -0.7 + r[1] * e, v * 1.3 + r[2] * e];
                let mut sigma: Vec<f64> =
                    nalgebra::Matrix3::from_rows(&rows.map(|x| x.transpose()))
                        .singular_values()
                        .iter()
                        .copied()
                        .collect();
                sigma.sort_by(f64::total_cmp);
                let bound = sigma[1] / sigma[2];
                let got = inverse_condition(&rows);
                assert!(
                    got <= 2.0 * bound + 1e-7,
                    "{rows:?}: {got} > σ₂/σ₁ = {bound}"
                );
            }
        }
    }

    /// The lanes give the one-at-a-time values bit for bit, special cases and a short last
    /// group included.
    #[test]
    fn inverse_condition_many_equals_scalar_bit_for_bit() {
        let mut rows = random_rows(203, 7);
        rows.push([Vec3::zeros(); 3]);
        rows.push([Vec3::x(), Vec3::y(), Vec3::z()]);
        rows.push([Vec3::x(), Vec3::x(), Vec3::z()]);
        let mut many = Vec::new();
        inverse_condition_many(&rows, |v| many.push(v));
        assert_eq!(many.len(), rows.len());
        for (r, v) in rows.iter().zip(&many) {
            assert_eq!(inverse_condition(r).to_bits(), v.to_bits());
        }
        assert_eq!(many[203], 0.0);
        assert_eq!(many[204], 1.0);
        assert_eq!(many[205], 0.0);
    }
}
