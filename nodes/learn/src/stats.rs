//! The interval every paired comparison and every table of this project reports.

use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean of `values` and the half-width of its 95% Student-t interval (NaN with fewer than two values).
pub fn t_interval(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n.max(1) as f64;
    if n < 2 {
        return (mean, f64::NAN);
    }
    let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let t = StudentsT::new(0.0, 1.0, (n - 1) as f64).map(|d| d.inverse_cdf(0.975)).unwrap_or(f64::NAN);
    (mean, t * sd / (n as f64).sqrt())
}
