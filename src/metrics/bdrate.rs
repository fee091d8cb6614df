//! Bjøntegaard delta rate and PSNR between two rate-distortion curves.
//!
//! BD-rate: fit log10(rate) as a function of PSNR for each curve, integrate both fits over the
//! PSNR range the curves share, and report `10^(mean difference) − 1` (negative: the test curve
//! needs less rate for the same quality). BD-PSNR swaps the roles: PSNR as a function of
//! log10(rate), over the shared rate range. Two fits are offered:
//! - [`Fit::Cubic`]: the original least-squares cubic polynomial (VCEG-M33), which needs at
//!   least 4 points per curve;
//! - [`Fit::Pchip`]: piecewise cubic Hermite interpolation (the variant in JCTVC/JVET tools),
//!   monotone and exact through every point, which needs at least 2.
//!
//! This work is based on: G. Bjøntegaard, "Calculation of average PSNR differences between
//! RD-curves", VCEG-M33, 2001; F. N. Fritsch, J. Butland, "A method for constructing local
//! monotone piecewise cubic interpolants", 1984.

/// Which curve fit to integrate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fit {
    /// Bjøntegaard's cubic polynomial through the points (at least 4).
    Cubic,
    /// A piecewise cubic Hermite interpolant, monotone (at least 2).
    Pchip,
}

/// Why a BD figure could not be computed.
#[derive(Clone, Debug, PartialEq)]
pub enum BdError {
    /// A curve has fewer points than the fit needs.
    TooFewPoints {
        /// Points the fit needs.
        need: usize,
        /// Points the curve has.
        have: usize,
    },
    /// The curves' ranges do not overlap.
    NoOverlap,
    /// A rate or PSNR is not finite and positive.
    NotFinite,
    /// Sorted by rate, a curve's PSNR must rise strictly from point to point, and no two
    /// points may share a rate: otherwise neither rate nor PSNR is a function of the other,
    /// and the integrals mean nothing (a falling curve once gave "BD-rate +0.00%").
    NotIncreasing {
        /// Which curve: anchor or test.
        curve: &'static str,
        /// The rate of the first point out of order.
        rate: f64,
        /// Its PSNR.
        psnr: f64,
    },
}

impl std::fmt::Display for BdError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BdError::TooFewPoints { need, have } => {
                write!(f, "bdrate: a curve has {have} points, the fit needs {need}")
            }
            BdError::NoOverlap => write!(f, "bdrate: the curves share no range"),
            BdError::NotFinite => write!(f, "bdrate: a rate or PSNR is not finite and positive"),
            BdError::NotIncreasing { curve, rate, psnr } => write!(
                f,
                "bdrate: the {curve} curve is not an RD curve: sorted by rate, its point ({rate}, {psnr} dB) has no more rate or no more PSNR than the one before"
            ),
        }
    }
}

/// Least-squares polynomial of degree 3: coefficients c0..c3 of y = Σ c_k x^k.
fn polyfit3(x: &[f64], y: &[f64]) -> [f64; 4] {
    // Normal equations on centred, scaled x for conditioning.
    let (mut a, mut b) = ([[0.0f64; 4]; 4], [0.0f64; 4]);
    for (&xi, &yi) in x.iter().zip(y) {
        let p = [1.0, xi, xi * xi, xi * xi * xi];
        for r in 0..4 {
            for c in 0..4 {
                a[r][c] += p[r] * p[c];
            }
            b[r] += p[r] * yi;
        }
    }
    // Gaussian elimination with partial pivoting.
    for col in 0..4 {
        let piv = (col..4).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).unwrap_or(col);
        a.swap(col, piv);
        b.swap(col, piv);
        let d = a[col][col];
        if d == 0.0 {
            continue;
        }
        let pivot_row = a[col];
        for r in col + 1..4 {
            let f = a[r][col] / d;
            for (x, p) in a[r][col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            b[r] -= f * b[col];
        }
    }
    let mut c = [0.0; 4];
    for r in (0..4).rev() {
        let s: f64 = (r + 1..4).map(|k| a[r][k] * c[k]).sum();
        c[r] = if a[r][r] != 0.0 { (b[r] - s) / a[r][r] } else { 0.0 };
    }
    c
}

fn poly_integral(c: &[f64; 4], lo: f64, hi: f64) -> f64 {
    let f = |x: f64| c[0] * x + c[1] * x * x / 2.0 + c[2] * x.powi(3) / 3.0 + c[3] * x.powi(4) / 4.0;
    f(hi) - f(lo)
}

/// Integral over [lo, hi] of the PCHIP interpolant through (x, y), x strictly increasing.
fn pchip_integral(x: &[f64], y: &[f64], lo: f64, hi: f64) -> f64 {
    let n = x.len();
    let h: Vec<f64> = (0..n - 1).map(|i| x[i + 1] - x[i]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    let mut d = vec![0.0; n];
    if n == 2 {
        d = vec![delta[0]; 2];
    } else {
        for i in 1..n - 1 {
            if delta[i - 1] * delta[i] > 0.0 {
                let (w1, w2) = (2.0 * h[i] + h[i - 1], h[i] + 2.0 * h[i - 1]);
                d[i] = (w1 + w2) / (w1 / delta[i - 1] + w2 / delta[i]);
            }
        }
        let end = |h0: f64, h1: f64, d0: f64, d1: f64| {
            let e = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
            if e.signum() != d0.signum() {
                0.0
            } else if d0.signum() != d1.signum() && e.abs() > 3.0 * d0.abs() {
                3.0 * d0
            } else {
                e
            }
        };
        d[0] = end(h[0], h[1], delta[0], delta[1]);
        d[n - 1] = end(h[n - 2], h[n - 3], delta[n - 2], delta[n - 3]);
    }
    // Integrate each Hermite segment over its part of [lo, hi] (Simpson is exact for cubics).
    let mut total = 0.0;
    for i in 0..n - 1 {
        let (a, b) = (x[i].max(lo), x[i + 1].min(hi));
        if a >= b {
            continue;
        }
        let eval = |t: f64| {
            let s = (t - x[i]) / h[i];
            let (h00, h10, h01, h11) = (
                2.0 * s.powi(3) - 3.0 * s * s + 1.0,
                s.powi(3) - 2.0 * s * s + s,
                -2.0 * s.powi(3) + 3.0 * s * s,
                s.powi(3) - s * s,
            );
            h00 * y[i] + h10 * h[i] * d[i] + h01 * y[i + 1] + h11 * h[i] * d[i + 1]
        };
        total += (b - a) / 6.0 * (eval(a) + 4.0 * eval((a + b) / 2.0) + eval(b));
    }
    total
}

/// Mean over [lo, hi] of curve y(x) under the fit. Points are sorted by x first (their x are
/// distinct: [`check`]).
fn mean_over(x: &[f64], y: &[f64], lo: f64, hi: f64, fit: Fit) -> f64 {
    let mut pts: Vec<(f64, f64)> = x.iter().copied().zip(y.iter().copied()).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (xs, ys): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
    let integral = match fit {
        Fit::Cubic => poly_integral(&polyfit3(&xs, &ys), lo, hi),
        Fit::Pchip => pchip_integral(&xs, &ys, lo, hi),
    };
    integral / (hi - lo)
}

fn check(curve: &'static str, rate: &[f64], psnr: &[f64], fit: Fit) -> Result<(), BdError> {
    let need = if fit == Fit::Cubic { 4 } else { 2 };
    if rate.len() < need || psnr.len() != rate.len() {
        return Err(BdError::TooFewPoints { need, have: rate.len().min(psnr.len()) });
    }
    if rate.iter().chain(psnr).any(|v| !v.is_finite()) || rate.iter().any(|&r| r <= 0.0) {
        return Err(BdError::NotFinite);
    }
    let mut pts: Vec<(f64, f64)> = rate.iter().copied().zip(psnr.iter().copied()).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    if let Some(w) = pts.windows(2).find(|w| w[1].0 <= w[0].0 || w[1].1 <= w[0].1) {
        return Err(BdError::NotIncreasing { curve, rate: w[1].0, psnr: w[1].1 });
    }
    Ok(())
}

fn overlap(a: &[f64], b: &[f64]) -> Result<(f64, f64), BdError> {
    let lo = a.iter().copied().fold(f64::INFINITY, f64::min).max(b.iter().copied().fold(f64::INFINITY, f64::min));
    let hi =
        a.iter().copied().fold(f64::NEG_INFINITY, f64::max).min(b.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    if hi > lo { Ok((lo, hi)) } else { Err(BdError::NoOverlap) }
}

/// Checks both curves and returns their log10 rates.
fn log_rates(
    anchor_rate: &[f64],
    anchor_psnr: &[f64],
    test_rate: &[f64],
    test_psnr: &[f64],
    fit: Fit,
) -> Result<(Vec<f64>, Vec<f64>), BdError> {
    check("anchor", anchor_rate, anchor_psnr, fit)?;
    check("test", test_rate, test_psnr, fit)?;
    let log = |r: &[f64]| r.iter().map(|x| x.log10()).collect::<Vec<f64>>();
    Ok((log(anchor_rate), log(test_rate)))
}

/// BD-rate of `test` against `anchor`, as a fraction (−0.10 = 10% less rate).
pub fn bd_rate(
    anchor_rate: &[f64],
    anchor_psnr: &[f64],
    test_rate: &[f64],
    test_psnr: &[f64],
    fit: Fit,
) -> Result<f64, BdError> {
    let (la, lt) = log_rates(anchor_rate, anchor_psnr, test_rate, test_psnr, fit)?;
    let (lo, hi) = overlap(anchor_psnr, test_psnr)?;
    let diff = mean_over(test_psnr, &lt, lo, hi, fit) - mean_over(anchor_psnr, &la, lo, hi, fit);
    Ok(10f64.powf(diff) - 1.0)
}

/// BD-PSNR of `test` against `anchor`, in dB (positive: better quality at the same rate).
pub fn bd_psnr(
    anchor_rate: &[f64],
    anchor_psnr: &[f64],
    test_rate: &[f64],
    test_psnr: &[f64],
    fit: Fit,
) -> Result<f64, BdError> {
    let (la, lt) = log_rates(anchor_rate, anchor_psnr, test_rate, test_psnr, fit)?;
    let (lo, hi) = overlap(&la, &lt)?;
    Ok(mean_over(&lt, test_psnr, lo, hi, fit) - mean_over(&la, anchor_psnr, lo, hi, fit))
}

/// An RD curve read from CSV: rates and one or more named PSNR series.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// The name of the column the rates came from.
    pub rate_column: String,
    /// The rates, one per row.
    pub rate: Vec<f64>,
    /// Each PSNR column's name and values, one per row.
    pub psnr: Vec<(String, Vec<f64>)>,
}

/// Reads a simple CSV: a header row, then one RD point per row. The rate is the first column
/// named `total_bits`, `bits`, `rate`, `kbps` or `bytes`; every column named `d1_psnr`,
/// `d2_psnr` or `psnr` is a PSNR series. Other columns are ignored, except `last`: where it
/// is present (`ztmesh eval`'s rd.csv, one row per pass), only the rows with `last` = 1, each
/// rate point's all-passes point, are read.
pub fn read_curve(text: &str) -> Result<Curve, String> {
    let table = crate::io::csv::parse(text, "bdrate")?;
    let header = &table.header;
    let rate_col = ["total_bits", "bits", "rate", "kbps", "bytes"]
        .iter()
        .find_map(|n| table.column(n))
        .ok_or("bdrate: no rate column (total_bits, bits, rate, kbps or bytes)")?;
    let psnr_cols: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| ["d1_psnr", "d2_psnr", "psnr"].contains(&h.as_str()))
        .map(|(i, _)| i)
        .collect();
    if psnr_cols.is_empty() {
        return Err("bdrate: no PSNR column (d1_psnr, d2_psnr or psnr)".into());
    }
    let last_col = table.column("last");
    let mut rate = Vec::new();
    let mut psnr: Vec<(String, Vec<f64>)> = psnr_cols.iter().map(|&i| (header[i].clone(), Vec::new())).collect();
    for row in &table.rows {
        if let Some(l) = last_col {
            if !matches!(row.get(l), Some("1") | Some("true")) {
                continue;
            }
        }
        // Named where it is read: a NaN, an infinity or a rate of 0 or below would only be
        // refused later, by the fit, without saying which line.
        let line = row.line;
        let num = |i: usize| {
            let v = row
                .get(i)
                .and_then(|c| c.parse::<f64>().ok())
                .ok_or(format!("bdrate: line {line}: bad number in column {}", header[i]))?;
            match (v.is_finite(), i == rate_col && v <= 0.0) {
                (false, _) => Err(format!("bdrate: line {line}: {} is {v}, not a finite number", header[i])),
                (_, true) => Err(format!("bdrate: line {line}: {} is {v}; a rate must be positive", header[i])),
                _ => Ok(v),
            }
        };
        rate.push(num(rate_col)?);
        for (k, &i) in psnr_cols.iter().enumerate() {
            psnr[k].1.push(num(i)?);
        }
    }
    Ok(Curve { rate_column: header[rate_col].clone(), rate, psnr })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve() -> (Vec<f64>, Vec<f64>) {
        (vec![100.0, 180.0, 330.0, 610.0, 1150.0], vec![30.1, 33.0, 35.8, 38.2, 40.9])
    }

    #[test]
    fn verify_self_is_zero() {
        let (r, p) = curve();
        for fit in [Fit::Cubic, Fit::Pchip] {
            assert!(bd_rate(&r, &p, &r, &p, fit).unwrap().abs() < 1e-12, "{fit:?}");
            assert!(bd_psnr(&r, &p, &r, &p, fit).unwrap().abs() < 1e-12);
        }
    }

    #[test]
    fn verify_scaled_rates_give_minus_ten_percent() {
        let (r, p) = curve();
        let r9: Vec<f64> = r.iter().map(|x| x * 0.9).collect();
        for fit in [Fit::Cubic, Fit::Pchip] {
            let bd = bd_rate(&r, &p, &r9, &p, fit).unwrap();
            assert!((bd + 0.10).abs() < 1e-9, "{fit:?}: {bd}");
            // And the other way round: +11.1%.
            let back = bd_rate(&r9, &p, &r, &p, fit).unwrap();
            assert!((back - 1.0 / 0.9 + 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn verify_psnr_shift_is_bd_psnr() {
        let (r, p) = curve();
        let p1: Vec<f64> = p.iter().map(|x| x + 0.5).collect();
        for fit in [Fit::Cubic, Fit::Pchip] {
            assert!((bd_psnr(&r, &p, &r, &p1, fit).unwrap() - 0.5).abs() < 1e-9, "{fit:?}");
            assert!(bd_rate(&r, &p, &r, &p1, fit).unwrap() < 0.0, "better quality at the same rate saves rate");
        }
    }

    #[test]
    fn verify_csv() {
        let c = read_curve("qp,pass,total_bits,d1_psnr,d2_psnr\n22,1,1000,60.5,62.0\n22,2,2000,64.0,65.5\n").unwrap();
        assert_eq!(c.rate_column, "total_bits");
        assert_eq!(c.rate, vec![1000.0, 2000.0]);
        assert_eq!(c.psnr[1], ("d2_psnr".to_string(), vec![62.0, 65.5]));
        assert!(read_curve("a,b\n1,2\n").is_err());
        assert!(read_curve("bits,psnr\n1,x\n").unwrap_err().contains("line 2"));
        // Values the fit cannot take are refused where they are read, by line and column: the
        // file's line, comments and blank lines counted.
        let e = read_curve("bits,d1_psnr\n100,30\n200,nan\n").unwrap_err();
        assert!(e.contains("line 3") && e.contains("d1_psnr is NaN"), "{e}");
        let e = read_curve("# a comment\nbits,psnr\n100,30\n\ninf,31\n").unwrap_err();
        assert!(e.contains("line 5") && e.contains("bits is inf"), "{e}");
        let e = read_curve("kbps,psnr\n0,30\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("a rate must be positive"), "{e}");
        // A spreadsheet's export: byte-order mark, CRLF, quoted header.
        let c = read_curve("\u{feff}\"Bits\",\"PSNR\"\r\n100,30\r\n200,33\r\n").unwrap();
        assert_eq!((c.rate, c.psnr[0].1.clone()), (vec![100.0, 200.0], vec![30.0, 33.0]));
        // rd.csv: only each rate point's last pass counts.
        let rd =
            read_curve("rate_point,pass,last,total_bits,d1_psnr\nr1,1,0,10,40\nr1,2,1,20,50\nr2,1,1,30,55\n").unwrap();
        assert_eq!((rd.rate, rd.psnr[0].1.clone()), (vec![20.0, 30.0], vec![50.0, 55.0]));
    }

    #[test]
    fn verify_errors() {
        let (r, p) = curve();
        assert_eq!(bd_rate(&r[..3], &p[..3], &r, &p, Fit::Cubic), Err(BdError::TooFewPoints { need: 4, have: 3 }));
        assert!(bd_rate(&r[..3], &p[..3], &r, &p, Fit::Pchip).is_ok());
        let far: Vec<f64> = p.iter().map(|x| x + 100.0).collect();
        assert_eq!(bd_rate(&r, &p, &r, &far, Fit::Pchip), Err(BdError::NoOverlap));
        assert_eq!(bd_rate(&[0.0, 1.0], &[1.0, 2.0], &r, &p, Fit::Pchip), Err(BdError::NotFinite));
        // Not RD curves: PSNR falling with rate, flat, or two PSNRs at one rate (each gave a
        // number before: +0.00%, or −21.39% from whichever duplicate came first).
        let falling: Vec<f64> = p.iter().rev().copied().collect();
        let flat = vec![35.0; p.len()];
        let mut dup = r.clone();
        dup[1] = dup[0];
        for (tr, tp) in [(&r, &falling), (&r, &flat), (&dup, &p)] {
            for fit in [Fit::Cubic, Fit::Pchip] {
                let e = bd_rate(&r, &p, tr, tp, fit).unwrap_err();
                assert!(matches!(e, BdError::NotIncreasing { curve: "test", .. }), "{e:?}");
                assert!(matches!(bd_psnr(tr, tp, &r, &p, fit), Err(BdError::NotIncreasing { curve: "anchor", .. })));
            }
        }
        // Points in any order are sorted first.
        let (mut rr, mut pr) = (r.clone(), p.clone());
        rr.reverse();
        pr.reverse();
        assert!(bd_rate(&r, &p, &rr, &pr, Fit::Pchip).unwrap().abs() < 1e-12);
    }
}
