//! Air-to-ground channel: Al-Hourani LoS probability, path gain and the ULA steering vector.

use crate::config::WorldConfig;
use nalgebra::{Complex, DVector, Dim, Matrix, StorageMut, Vector3, U1};

pub type C64 = Complex<f64>;

/// Geometry and large-scale gain of one UAV → ground point link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// 3-D distance d, metres.
    pub distance: f64,
    /// Direction cosine u = (p_x − q_x) / d along the array axis.
    pub cosine: f64,
    /// Power gain β = β0 · d⁻² · 10^(−η/10).
    pub gain: f64,
}

/// Al-Hourani probability of line of sight at elevation `elevation_deg` (degrees).
pub fn los_probability(elevation_deg: f64, a: f64, b: f64) -> f64 {
    1.0 / (1.0 + a * (-b * (elevation_deg - a)).exp())
}

/// Distance d and direction cosine u from a UAV to a ground point: all that sensing needs.
pub fn geometry(uav: &Vector3<f64>, ground_x: f64, ground_y: f64) -> (f64, f64) {
    let offset = Vector3::new(ground_x - uav.x, ground_y - uav.y, -uav.z);
    let distance = offset.norm();
    (distance, offset.x / distance)
}

/// The link from a UAV at `uav` to the ground point `ground` (z = 0).
pub fn link(cfg: &WorldConfig, uav: &Vector3<f64>, ground_x: f64, ground_y: f64) -> Link {
    let (distance, cosine) = geometry(uav, ground_x, ground_y);
    let elevation_deg = (uav.z / distance).asin().to_degrees();
    let p_los = los_probability(elevation_deg, cfg.los_a, cfg.los_b);
    let excess_loss_db = p_los * cfg.eta_los_db + (1.0 - p_los) * cfg.eta_nlos_db;
    // 10^(x/10) written as exp so one transcendental call serves both β0 and η.
    let gain_db = cfg.reference_gain_db - excess_loss_db;
    let gain = (gain_db * std::f64::consts::LN_10 / 10.0).exp() / (distance * distance);
    Link { distance, cosine, gain }
}

/// Writes the half-wavelength ULA steering vector a(u)_n = exp(jπ n u) into `out`.
pub fn fill_steering<R: Dim, S: StorageMut<C64, R, U1>>(cosine: f64, out: &mut Matrix<C64, R, U1, S>) {
    // Successive powers of one phasor: one sin/cos per vector instead of one per element.
    let step = C64::from_polar(1.0, std::f64::consts::PI * cosine);
    let mut phasor = C64::new(1.0, 0.0);
    for element in out.iter_mut() {
        *element = phasor;
        phasor *= step;
    }
}

/// The steering vector a(u) of an `antennas`-element array.
pub fn steering_vector(cosine: f64, antennas: usize) -> DVector<C64> {
    let mut a = DVector::zeros(antennas);
    fill_steering(cosine, &mut a);
    a
}

/// |xᴴ y|².
pub fn gain_between<R: Dim, S1, S2>(x: &Matrix<C64, R, U1, S1>, y: &Matrix<C64, R, U1, S2>) -> f64
where
    S1: nalgebra::Storage<C64, R, U1>,
    S2: nalgebra::Storage<C64, R, U1>,
{
    x.dotc(y).norm_sqr()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steering_vector_matches_hand_values() {
        // u = 0.5: phases 0, π/2, π, 3π/2 → 1, j, −1, −j
        let a = steering_vector(0.5, 4);
        let expected = [C64::new(1.0, 0.0), C64::new(0.0, 1.0), C64::new(-1.0, 0.0), C64::new(0.0, -1.0)];
        for (got, want) in a.iter().zip(expected) {
            assert!((got - want).norm() < 1e-12, "{got} vs {want}");
        }
        // Matches exp(jπnu) element by element for an arbitrary direction.
        let u = -0.3137;
        for (n, got) in steering_vector(u, 8).iter().enumerate() {
            let want = C64::from_polar(1.0, std::f64::consts::PI * n as f64 * u);
            assert!((got - want).norm() < 1e-12);
        }
        // Array gain: |a(u)ᴴ a(u)|² = N_t².
        let a = steering_vector(0.77, 4);
        assert!((gain_between(&a, &a) - 16.0).abs() < 1e-9);
    }

    #[test]
    fn los_probability_at_three_elevations() {
        let (a, b) = (9.61, 0.16);
        // By hand: 1 / (1 + 9.61 · exp(−0.16 (θ − 9.61)))
        let cases = [(9.61, 1.0 / 10.61), (30.0, 1.0 / (1.0 + 9.61 * (-0.16f64 * 20.39).exp())), (90.0, 0.999_975_07)];
        for (theta, want) in cases {
            let got = los_probability(theta, a, b);
            assert!((got - want).abs() < 1e-6, "θ={theta}: {got} vs {want}");
        }
        // At 30°: 9.61 · exp(−3.2624) = 0.36803, so P = 1 / 1.36803 = 0.73098
        assert!((los_probability(30.0, a, b) - 0.730_98).abs() < 1e-5);
    }

    #[test]
    fn link_gain_directly_below_is_reference_gain_over_distance_squared() {
        let cfg = WorldConfig::default();
        let l = link(&cfg, &Vector3::new(100.0, 100.0, 100.0), 100.0, 100.0);
        assert!((l.distance - 100.0).abs() < 1e-12);
        assert!(l.cosine.abs() < 1e-15);
        // θ = 90°, P_LoS ≈ 0.9999746, η ≈ 1.000482 dB → β = 10^((10 − η)/10) / 100²
        let p = los_probability(90.0, 9.61, 0.16);
        let eta = p * 1.0 + (1.0 - p) * 20.0;
        let want = 10f64.powf((10.0 - eta) / 10.0) / 1e4;
        assert!((l.gain - want).abs() / want < 1e-12);
    }
}
