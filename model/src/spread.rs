//! The joint uncertainty of identified parameters, as a campaign samples it.
//!
//! `replay identify` writes each value's standard error and the
//! correlations of their errors into `[measured]`. Parameters identified
//! from the same logs are strongly correlated (the seed's torque constant,
//! resistance and Coulomb friction at |ρ| > 0.9: the logs fix the force law
//! they make together much better than each), so drawing them one by one
//! within ±3σ would put the campaign on plants the logs rule out. A draw
//! here is value + σ ⊙ (L z) with L the Cholesky factor of the correlation
//! matrix and z standard normals clipped at [`IDENTIFIED_SIGMAS`].

use crate::rig::IDENTIFIED_SIGMAS;

/// Identified keys, their values, standard errors and correlation matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifiedSpread {
    pub keys: Vec<String>,
    pub values: Vec<f64>,
    pub sigmas: Vec<f64>,
    pub correlation: Vec<Vec<f64>>,
}

impl IdentifiedSpread {
    /// The lower Cholesky factor of the correlation matrix; `Err` names the
    /// first pivot that is not positive (not a correlation matrix).
    pub fn cholesky(&self) -> Result<Vec<Vec<f64>>, String> {
        let n = self.keys.len();
        let c = &self.correlation;
        let mut l = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in 0..=i {
                let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
                if i == j {
                    let d = c[i][i] - s;
                    // Rounded correlations of ±0.999… leave a pivot a hair
                    // below zero: accept that as 0 (a combination fixed
                    // exactly), refuse anything clearly negative.
                    if d < -1e-9 || !d.is_finite() {
                        return Err(format!("the correlations of {} with the keys before it are not a valid correlation matrix (pivot {d:.3e})", self.keys[i]));
                    }
                    l[i][i] = d.max(0.0).sqrt();
                } else {
                    l[i][j] = if l[j][j] > 0.0 { (c[i][j] - s) / l[j][j] } else { 0.0 };
                }
            }
        }
        Ok(l)
    }

    /// One joint draw, from `gaussian` (standard normals).
    pub fn draw(&self, l: &[Vec<f64>], mut gaussian: impl FnMut() -> f64) -> Vec<f64> {
        let n = self.keys.len();
        let z: Vec<f64> = (0..n).map(|_| gaussian().clamp(-IDENTIFIED_SIGMAS, IDENTIFIED_SIGMAS)).collect();
        (0..n).map(|i| self.values[i] + self.sigmas[i] * (0..=i).map(|j| l[i][j] * z[j]).sum::<f64>()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spread(rho: f64) -> IdentifiedSpread {
        IdentifiedSpread { keys: vec!["a".into(), "b".into()], values: vec![1.0, 2.0], sigmas: vec![0.1, 0.2], correlation: vec![vec![1.0, rho], vec![rho, 1.0]] }
    }

    /// A simple deterministic normal source (Box–Muller on an LCG).
    fn normals() -> impl FnMut() -> f64 {
        let mut s: u64 = 12345;
        let mut u = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        move || (-2.0 * u().ln()).sqrt() * (std::f64::consts::TAU * u()).cos()
    }

    #[test]
    fn draws_have_the_written_spread_and_correlation() {
        let s = spread(0.9);
        let l = s.cholesky().unwrap();
        let mut g = normals();
        let n = 20_000;
        let draws: Vec<Vec<f64>> = (0..n).map(|_| s.draw(&l, &mut g)).collect();
        let mean = |k: usize| draws.iter().map(|d| d[k]).sum::<f64>() / n as f64;
        let (ma, mb) = (mean(0), mean(1));
        let sd = |k: usize, m: f64| (draws.iter().map(|d| (d[k] - m).powi(2)).sum::<f64>() / n as f64).sqrt();
        let (sa, sb) = (sd(0, ma), sd(1, mb));
        let rho = draws.iter().map(|d| (d[0] - ma) * (d[1] - mb)).sum::<f64>() / n as f64 / (sa * sb);
        assert!((ma - 1.0).abs() < 0.01 && (mb - 2.0).abs() < 0.01, "means {ma} {mb}");
        assert!((sa / 0.1 - 1.0).abs() < 0.05 && (sb / 0.2 - 1.0).abs() < 0.05, "sds {sa} {sb}");
        assert!((rho - 0.9).abs() < 0.02, "correlation {rho}");
        // Clipped at 3σ on the first key.
        assert!(draws.iter().all(|d| (d[0] - 1.0).abs() <= 0.3 + 1e-12));
    }

    #[test]
    fn an_impossible_correlation_matrix_is_refused() {
        let mut s = spread(0.5);
        s.keys.push("c".into());
        s.values.push(3.0);
        s.sigmas.push(0.1);
        // a ~ b and a ~ c strongly positive but b ~ c strongly negative.
        s.correlation = vec![vec![1.0, 0.9, 0.9], vec![0.9, 1.0, -0.9], vec![0.9, -0.9, 1.0]];
        assert!(s.cholesky().unwrap_err().contains("c "), "names the key");
        assert!(spread(0.999999).cholesky().is_ok());
    }
}
