//! Chi-square quantiles (for NIS gates and NEES consistency bands) and small helpers.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// One draw of N(0, 1): the one definition every seeded draw (simulator, evaluation, Monte-Carlo)
/// takes, so the same seed gives the same stream everywhere.
pub fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng)
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; ~1e-15 relative).
pub fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised lower incomplete gamma P(a, x).
pub fn gamma_p(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        // series
        let mut ap = a;
        let mut sum = 1.0 / a;
        let mut del = sum;
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (sum.ln() - x + a * x.ln() - gln).exp()
    } else {
        // continued fraction (Lentz) for Q
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        1.0 - (-x + a * x.ln() - gln).exp() * h
    }
}

/// Chi-square CDF with `dof` degrees of freedom.
pub fn chi2_cdf(x: f64, dof: f64) -> f64 {
    gamma_p(0.5 * dof, 0.5 * x)
}

/// Chi-square quantile: the x with `chi2_cdf(x, dof) = prob` (bisection to 1e-12 relative).
pub fn chi2_quantile(prob: f64, dof: f64) -> f64 {
    assert!(prob > 0.0 && prob < 1.0 && dof > 0.0, "chi2_quantile({prob}, {dof})");
    let (mut lo, mut hi) = (0.0, dof.max(1.0));
    while chi2_cdf(hi, dof) < prob {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_cdf(mid, dof) < prob {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Two-sided `1 − alpha` band for the average of `runs` independent χ²(dof) values
/// (the ANEES band of Bar-Shalom, Li & Kirubarajan §5.4).
pub fn anees_band(dof: usize, runs: usize, alpha: f64) -> (f64, f64) {
    let k = (dof * runs) as f64;
    (chi2_quantile(alpha / 2.0, k) / runs as f64, chi2_quantile(1.0 - alpha / 2.0, k) / runs as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_quantiles() {
        // tabulated values
        assert!((chi2_quantile(0.95, 1.0) - 3.841_458_820_694_124).abs() < 1e-9);
        assert!((chi2_quantile(0.95, 2.0) - 5.991_464_547_107_979).abs() < 1e-9);
        assert!((chi2_quantile(0.025, 10.0) - 3.246_972_780_236_841).abs() < 1e-9);
        assert!((chi2_quantile(0.975, 300.0) - 349.874_468_829_915_26).abs() < 1e-6);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
    }

    #[test]
    fn anees_band_for_3_states_100_runs() {
        let (lo, hi) = anees_band(3, 100, 0.05);
        assert!((lo - 2.54).abs() < 0.01 && (hi - 3.50).abs() < 0.01, "{lo} {hi}");
    }
}
