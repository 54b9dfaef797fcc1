//! Taylor series in t = θ² of every coefficient of the exponential and the tangent operator, generated at
//! compile time, for the branch below [`SMALL_ANGLE_RAD`](super::SMALL_ANGLE_RAD) (1 rad). With
//! [`TERMS`] terms each is exact to ~1e-17 relative there, where the closed forms lose up to ~1e-11 to
//! cancellation (the gₙ and a₃′/θ just above 0.1 rad).
//!
//! - a₁ = sin θ/θ, a₂ = (1 − cos θ)/θ², a₃ = (θ − sin θ)/θ³: (−1)ᵏ tᵏ/(2k + o)!, o = 1, 2, 3.
//! - a₂′/θ, a₃′/θ (the planar step's derivatives): 2 d/dt of a₂, a₃.
//! - fₙ of T(Ω) = Σ_{m≥0} ad_Ωᵐ/(m+1)! = I + f₁ ad + f₂ ad² + f₃ ad³ + f₄ ad⁴: the powers of ad_Ω reduced by
//!   its minimal polynomial, ad⁵ = −2t ad³ − t² ad (eigenvalues 0 and ±iθ, each twice), so that
//!   adᵐ = Σₙ cₙ⁽ᵐ⁾(t) adⁿ with c⁽ᵐ⁺¹⁾ = (−t² c₄, c₁, c₂ − 2t c₄, c₃), and fₙ = Σₘ cₙ⁽ᵐ⁾/(m+1)!.
//! - gₙ = f′ₙ(θ)/θ = 2 dfₙ/dt.

use super::lanes::Real;

/// Terms of every series (powers t⁰ … t¹¹).
pub const TERMS: usize = 12;

/// Powers of ad summed into the fₙ (a later power's weight 1/(m+1)! is below 1/61!: it changes no kept
/// coefficient in f64).
const AD_POWERS: usize = 60;

/// The Taylor coefficients (−1)ᵏ/(2k + o)! of the exponential's coefficient with offset o (`derivative`
/// false), or those of 2 d/dt of it (true: (−1)ᵏ⁺¹ 2(k + 1)/(2k + 2 + o)!).
const fn exp_like(offset: u64, derivative: bool) -> [f64; TERMS] {
    let mut c = [0.0; TERMS];
    let mut k = 0;
    while k < TERMS {
        let (index, factor) = if derivative {
            (k + 1, 2.0 * (k + 1) as f64)
        } else {
            (k, 1.0)
        };
        let mut factorial = 1.0;
        let mut i = 2;
        while i <= 2 * index as u64 + offset {
            factorial *= i as f64;
            i += 1;
        }
        let sign = if index % 2 == 0 { 1.0 } else { -1.0 };
        c[k] = sign * factor / factorial;
        k += 1;
    }
    c
}

/// f₁..f₄ with one term more than [`TERMS`] (for the gₙ).
const fn tangent_f() -> [[f64; TERMS + 1]; 4] {
    const K: usize = TERMS + 1;
    // c[n] is the polynomial (in t, K coefficients) multiplying ad^(n+1) in adᵐ; m = 1: ad itself.
    let mut c = [[0.0; K]; 4];
    c[0][0] = 1.0;
    let mut f = [[0.0; K]; 4];
    let mut inv_factorial = 0.5; // 1/(m+1)! at m = 1
    let mut m = 1;
    while m <= AD_POWERS {
        let mut n = 0;
        while n < 4 {
            let mut k = 0;
            while k < K {
                f[n][k] += c[n][k] * inv_factorial;
                k += 1;
            }
            n += 1;
        }
        let mut next = [[0.0; K]; 4];
        let mut k = 0;
        while k < K {
            if k >= 2 {
                next[0][k] = -c[3][k - 2];
            }
            next[1][k] = c[0][k];
            next[2][k] = if k >= 1 {
                c[1][k] - 2.0 * c[3][k - 1]
            } else {
                c[1][k]
            };
            next[3][k] = c[2][k];
            k += 1;
        }
        c = next;
        m += 1;
        inv_factorial /= (m + 1) as f64;
    }
    f
}

const fn truncated(full: &[[f64; TERMS + 1]; 4]) -> [[f64; TERMS]; 4] {
    let mut out = [[0.0; TERMS]; 4];
    let mut n = 0;
    while n < 4 {
        let mut k = 0;
        while k < TERMS {
            out[n][k] = full[n][k];
            k += 1;
        }
        n += 1;
    }
    out
}

const fn derivatives(full: &[[f64; TERMS + 1]; 4]) -> [[f64; TERMS]; 4] {
    let mut out = [[0.0; TERMS]; 4];
    let mut n = 0;
    while n < 4 {
        let mut k = 0;
        while k < TERMS {
            out[n][k] = 2.0 * (k + 1) as f64 * full[n][k + 1];
            k += 1;
        }
        n += 1;
    }
    out
}

const TANGENT_F: [[f64; TERMS + 1]; 4] = tangent_f();

/// a₁, a₂, a₃.
pub const EXP: [[f64; TERMS]; 3] = [exp_like(1, false), exp_like(2, false), exp_like(3, false)];
/// a₂′/θ, a₃′/θ.
pub const EXP_DERIVATIVE: [[f64; TERMS]; 2] = [exp_like(2, true), exp_like(3, true)];
/// f₁..f₄.
pub const F: [[f64; TERMS]; 4] = truncated(&TANGENT_F);
/// g₁..g₄.
pub const G: [[f64; TERMS]; 4] = derivatives(&TANGENT_F);

/// Σ cₖ tᵏ by Estrin's scheme (at one `f64` or lane by lane): pairs first, so the dependent chain is four products long (Horner's is
/// twelve).
#[inline(always)]
pub fn evaluate<T: Real>(c: &[f64; TERMS], t: T) -> T {
    let t2 = t * t;
    let t4 = t2 * t2;
    // c[k] + c[k + 1] t, written with t on the left for the lanes (the same rounding).
    let pair = |k: usize| t * c[k + 1] + c[k];
    let (q0, q1, q2) = (
        pair(0) + pair(2) * t2,
        pair(4) + pair(6) * t2,
        pair(8) + pair(10) * t2,
    );
    (q0 + q1 * t4) + q2 * (t4 * t4)
}

/// Several series evaluated at one t side by side: the coefficients stored by power (`by_power[k][s]` is
/// series s's cₖ), so that each step of [`evaluate`]'s scheme is one S-wide vector operation across the
/// series. Lane s does [`evaluate`]'s operations in its order, so it is series s's value bit for bit.
pub struct Packed<const S: usize> {
    by_power: [[f64; S]; TERMS],
}

impl<const S: usize> Packed<S> {
    /// The series `series[s]` side by side.
    pub const fn new(series: [&[f64; TERMS]; S]) -> Self {
        let mut by_power = [[0.0; S]; TERMS];
        let mut k = 0;
        while k < TERMS {
            let mut s = 0;
            while s < S {
                by_power[k][s] = series[s][k];
                s += 1;
            }
            k += 1;
        }
        Self { by_power }
    }

    /// Every series at `t` (series s in lane s), as [`evaluate`] gives each.
    #[inline(always)]
    pub fn evaluate(&self, t: f64) -> [f64; S] {
        let c = &self.by_power;
        let t2 = t * t;
        let t4 = t2 * t2;
        let t8 = t4 * t4;
        let mut out = [0.0; S];
        for (s, out) in out.iter_mut().enumerate() {
            let pair = |k: usize| t * c[k + 1][s] + c[k][s];
            let (q0, q1, q2) = (
                pair(0) + pair(2) * t2,
                pair(4) + pair(6) * t2,
                pair(8) + pair(10) * t2,
            );
            *out = (q0 + q1 * t4) + q2 * t8;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The six leading Taylor coefficients of a₁..a₃, f₁..f₄ and g₁..g₄, from sympy (the tables this module
    // replaced).
    const SYMPY_EXP: [[f64; 6]; 3] = [
        [
            1.0,
            -1.0 / 6.0,
            1.0 / 120.0,
            -1.0 / 5040.0,
            1.0 / 362880.0,
            -1.0 / 39916800.0,
        ],
        [
            0.5,
            -1.0 / 24.0,
            1.0 / 720.0,
            -1.0 / 40320.0,
            1.0 / 3628800.0,
            -1.0 / 479001600.0,
        ],
        [
            1.0 / 6.0,
            -1.0 / 120.0,
            1.0 / 5040.0,
            -1.0 / 362880.0,
            1.0 / 39916800.0,
            -1.0 / 6227020800.0,
        ],
    ];
    const SYMPY_F: [[f64; 6]; 4] = [
        [
            0.5,
            0.0,
            -1.0 / 720.0,
            1.0 / 20160.0,
            -1.0 / 1209600.0,
            1.0 / 119750400.0,
        ],
        [
            1.0 / 6.0,
            0.0,
            -1.0 / 5040.0,
            1.0 / 181440.0,
            -1.0 / 13305600.0,
            1.0 / 1556755200.0,
        ],
        [
            1.0 / 24.0,
            -1.0 / 360.0,
            1.0 / 13440.0,
            -1.0 / 907200.0,
            1.0 / 95800320.0,
            -1.0 / 14529715200.0,
        ],
        [
            1.0 / 120.0,
            -1.0 / 2520.0,
            1.0 / 120960.0,
            -1.0 / 9979200.0,
            1.0 / 1245404160.0,
            -1.0 / 217945728000.0,
        ],
    ];
    const SYMPY_G: [[f64; 6]; 4] = [
        [
            0.0,
            -1.0 / 180.0,
            1.0 / 3360.0,
            -1.0 / 151200.0,
            1.0 / 11975040.0,
            -1.0 / 1452971520.0,
        ],
        [
            0.0,
            -1.0 / 1260.0,
            1.0 / 30240.0,
            -1.0 / 1663200.0,
            1.0 / 155675520.0,
            -1.0 / 21794572800.0,
        ],
        [
            -1.0 / 180.0,
            1.0 / 3360.0,
            -1.0 / 151200.0,
            1.0 / 11975040.0,
            -1.0 / 1452971520.0,
            1.0 / 249080832000.0,
        ],
        [
            -1.0 / 1260.0,
            1.0 / 30240.0,
            -1.0 / 1663200.0,
            1.0 / 155675520.0,
            -1.0 / 21794572800.0,
            1.0 / 4234374144000.0,
        ],
    ];

    fn assert_leading(generated: &[[f64; TERMS]], sympy: &[[f64; 6]], what: &str) {
        for (n, (g, s)) in generated.iter().zip(sympy).enumerate() {
            for k in 0..6 {
                let tol = 4.0 * f64::EPSILON * s[k].abs();
                assert!(
                    (g[k] - s[k]).abs() <= tol,
                    "{what}{} t^{k}: {:e} vs {:e}",
                    n + 1,
                    g[k],
                    s[k]
                );
            }
        }
    }

    #[test] // The generated series begin with sympy's coefficients (zeros exactly, the rest to 4 ulp).
    fn generated_series_begin_with_the_sympy_coefficients() {
        assert_leading(&EXP, &SYMPY_EXP, "a");
        assert_leading(&F, &SYMPY_F, "f");
        assert_leading(&G, &SYMPY_G, "g");
        assert_eq!(EXP_DERIVATIVE[0][0], -1.0 / 12.0);
        assert_eq!(EXP_DERIVATIVE[1][0], -1.0 / 60.0);
    }

    #[test] // Estrin's scheme gives the polynomial (against Horner, to rounding).
    fn estrin_is_the_polynomial() {
        for &t in &[0.0, 0.01, 0.3, 0.999] {
            for c in EXP.iter().chain(&F).chain(&G) {
                let horner = c.iter().rev().fold(0.0, |acc, ck| acc * t + ck);
                let size: f64 = c.iter().rev().fold(0.0, |acc, ck| acc * t + ck.abs());
                assert!((evaluate(c, t) - horner).abs() <= 8.0 * f64::EPSILON * size);
            }
        }
    }

    #[test] // Each lane of a packed evaluation is its series' `evaluate`, bit for bit, at angles up to the switch.
    fn packed_lanes_are_the_series() {
        const ALL: Packed<13> = Packed::new([
            &EXP[0],
            &EXP[1],
            &EXP[2],
            &EXP_DERIVATIVE[0],
            &EXP_DERIVATIVE[1],
            &F[0],
            &F[1],
            &F[2],
            &F[3],
            &G[0],
            &G[1],
            &G[2],
            &G[3],
        ]);
        let series: Vec<&[f64; TERMS]> = EXP.iter().chain(&EXP_DERIVATIVE).chain(&F).chain(&G).collect();
        for i in 0..=1000 {
            let theta = f64::from(i) * 1e-3 + if i % 7 == 0 { 1e-9 } else { 0.0 };
            for t in [theta * theta, 0.0, 1e-300] {
                let packed = ALL.evaluate(t);
                for (s, c) in series.iter().enumerate() {
                    assert_eq!(
                        packed[s].to_bits(),
                        evaluate(c, t).to_bits(),
                        "series {s} at t = {t:e}"
                    );
                }
            }
        }
    }
}
