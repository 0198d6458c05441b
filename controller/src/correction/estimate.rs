//! The longitudinal- and lateral-deviation estimate of thesis section 6.4.2, (6.6)-(6.8): the
//! no-correction deviations of a sweep over Table 6.1 against the test-condition variables
//!
//! `K_x = V (R / h)^(1/3)` (6.6), `K_y = V / (R^(1/3) h^(1/4))` (6.7),
//! `|Delta E_i| = m_i K_i + n_i`, i = x, y (6.8),
//!
//! m_i and n_i by linear least squares. V the running speed, R the curve radius, h the
//! super-elevation (cant), in the thesis' units: V in m/s, R in m, h in mm (with h in m the
//! thesis' m_x = -0.9, n_x = 121 would give negative |Delta E_x| over all of Table 6.1). The
//! deviations fitted are the right wheel's (the thesis shows the right wheel for the lateral
//! force, Figure 6.7(d); left and right longitudinal deviations are nearly equal).

use serde::Serialize;

/// Test conditions of one case, in the units of (6.6)-(6.7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditions {
    /// V, m/s.
    pub speed: f64,
    /// R, m.
    pub radius: f64,
    /// h, mm.
    pub cant_mm: f64,
}

impl Conditions {
    /// The conditions of a Table 6.1 case.
    pub fn of_case(c: &rig_plant::track::TrackCase) -> Conditions {
        Conditions {
            speed: c.speed,
            radius: c.radius,
            cant_mm: c.cant * 1e3,
        }
    }

    /// K_x = V (R / h)^(1/3) (6.6).
    pub fn k_x(&self) -> f64 {
        self.speed * (self.radius / self.cant_mm).cbrt()
    }

    /// K_y = V / (R^(1/3) h^(1/4)) (6.7).
    pub fn k_y(&self) -> f64 {
        self.speed / (self.radius.cbrt() * self.cant_mm.powf(0.25))
    }
}

/// A straight line `y = m x + n` fitted by least squares (6.8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearFit {
    pub m: f64,
    pub n: f64,
    /// Coefficient of determination R^2 (1 for points on the line).
    pub r2: f64,
    pub points: usize,
}

/// Least-squares line through `(x, y)` points; None for fewer than two distinct x.
pub fn fit_line(points: &[(f64, f64)]) -> Option<LinearFit> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = points.iter().map(|p| (p.1 - my) * (p.1 - my)).sum();
    if sxx <= 1e-12 * mx.abs().max(1.0).powi(2) * n {
        return None;
    }
    let m = sxy / sxx;
    let b = my - m * mx;
    let sse: f64 = points.iter().map(|p| (p.1 - m * p.0 - b).powi(2)).sum();
    let r2 = if syy > 0.0 { 1.0 - sse / syy } else { 1.0 };
    Some(LinearFit {
        m,
        n: b,
        r2,
        points: points.len(),
    })
}

/// The fitted estimate (6.8) for the longitudinal (x) and lateral (y) deviations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub m_x: f64,
    pub n_x: f64,
    pub r2_x: f64,
    pub m_y: f64,
    pub n_y: f64,
    pub r2_y: f64,
    pub cases: usize,
}

/// One case of the sweep: its conditions and its no-correction deviations of the right wheel's
/// longitudinal and lateral forces, %.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    pub conditions: Conditions,
    pub longitudinal_pct: f64,
    pub lateral_pct: f64,
}

/// Fits (6.8) on a sweep: |Delta E_x| against K_x and |Delta E_y| against K_y.
pub fn fit(sweep: &[SweepPoint]) -> Option<Estimate> {
    let x: Vec<(f64, f64)> = sweep
        .iter()
        .map(|p| (p.conditions.k_x(), p.longitudinal_pct.abs()))
        .collect();
    let y: Vec<(f64, f64)> = sweep
        .iter()
        .map(|p| (p.conditions.k_y(), p.lateral_pct.abs()))
        .collect();
    let fx = fit_line(&x)?;
    let fy = fit_line(&y)?;
    Some(Estimate {
        m_x: fx.m,
        n_x: fx.n,
        r2_x: fx.r2,
        m_y: fy.m,
        n_y: fy.n,
        r2_y: fy.r2,
        cases: sweep.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The conditions of Table 6.1 (V, R, h as chosen in the track model).
    fn table() -> Vec<Conditions> {
        (1..=15)
            .map(|n| Conditions::of_case(&rig_plant::track::TrackCase::table_6_1(n).unwrap()))
            .collect()
    }

    #[test]
    fn k_by_hand() {
        // Case 1: V 45 m/s, R 600 m, h 150 mm: K_x = 45 * 4^(1/3), K_y = 45 / (600^(1/3) 150^(1/4)).
        let c = Conditions {
            speed: 45.0,
            radius: 600.0,
            cant_mm: 150.0,
        };
        assert!((c.k_x() - 45.0 * 1.587_401_051_968_199_4).abs() < 1e-12);
        let ky = 45.0 / (8.434_326_653_017_491 * 3.499_635_511_580_583);
        assert!((c.k_y() - ky).abs() < 1e-9, "{} {ky}", c.k_y());
    }

    /// Deviations made from known coefficients (the thesis' m_x = -0.9, n_x = 121, m_y = 30,
    /// n_y = -12) on the conditions of Table 6.1 are fitted back to those coefficients, and the
    /// absolute value of (6.8) is what is fitted (the sign of a deviation does not matter).
    #[test]
    fn fit_recovers_known_coefficients() {
        let sweep: Vec<SweepPoint> = table()
            .into_iter()
            .enumerate()
            .map(|(i, c)| {
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                SweepPoint {
                    conditions: c,
                    longitudinal_pct: sign * (-0.9 * c.k_x() + 121.0),
                    lateral_pct: -sign * (30.0 * c.k_y() - 12.0),
                }
            })
            .collect();
        let e = fit(&sweep).expect("fit");
        assert!((e.m_x + 0.9).abs() < 1e-9, "{e:?}");
        assert!((e.n_x - 121.0).abs() < 1e-7, "{e:?}");
        assert!((e.m_y - 30.0).abs() < 1e-9, "{e:?}");
        assert!((e.n_y + 12.0).abs() < 1e-8, "{e:?}");
        assert!(e.r2_x > 1.0 - 1e-12 && e.r2_y > 1.0 - 1e-12);
        assert_eq!(e.cases, 15);
    }

    /// Least squares on noisy points: the residuals are orthogonal to 1 and to x (the normal
    /// equations), and R^2 is below 1.
    #[test]
    fn fit_line_solves_the_normal_equations() {
        let pts = [(1.0, 2.1), (2.0, 3.9), (3.0, 6.2), (4.0, 7.8), (6.0, 12.3)];
        let f = fit_line(&pts).expect("fit");
        let r: Vec<f64> = pts.iter().map(|p| p.1 - f.m * p.0 - f.n).collect();
        assert!(r.iter().sum::<f64>().abs() < 1e-12);
        assert!(r.iter().zip(&pts).map(|(r, p)| r * p.0).sum::<f64>().abs() < 1e-11);
        assert!(f.r2 < 1.0 && f.r2 > 0.99, "{f:?}");
        assert!(fit_line(&[(1.0, 1.0), (1.0, 2.0)]).is_none());
        assert!(fit_line(&[(1.0, 1.0)]).is_none());
    }
}
