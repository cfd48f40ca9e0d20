//! A rig builder's own model, as the builder published it, as a predictor
//! beside the twin: the yardstick the twin has to beat on that rig's logs.
//!
//! One lumped form covers the published models of the rigs here
//! (`baseline.toml` in the rig's folder):
//!
//! - cart force F = k·(u − u0) − Fc·sign ẋ − b·ẋ, with u the command in the
//!   builder's unit (PWM counts or volts, from the duty the motor sees);
//! - pendulum (project convention, θ = 0 upright) with mass m, centre of
//!   mass l from the pivot, inertia about the pivot J and pivot damping;
//! - coupling `full`: the nonlinear cart-pole (`model::dynamics`, whose
//!   Karnopp stick band also holds the cart under Coulomb friction);
//!   `one-way`: the cart law alone moves the cart (the builder fitted it on
//!   the cart with the pendulum hanging, M the base alone) and the pendulum
//!   follows the cart's acceleration, J·θ̈ = m·l·(g·sin θ + cos θ·ẍ) − d·θ̇.
//!
//! Integrated by RK4 on 1 ms steps with the command held from each sample
//! to the next (after the log's latency), from the logged start state.

use std::path::Path;

use model::State;
use model::dynamics::{PlantParams, STICK_SPEED_M_S, accelerations};
use serde::Deserialize;

use crate::error::ReplayError;
use crate::schedule::{Piece, walk_from};

/// The integration step, s.
pub const STEP_S: f64 = 1e-3;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Coupling {
    #[serde(rename = "full")]
    Full,
    #[serde(rename = "one-way")]
    OneWay,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum CommandUnit {
    #[serde(rename = "pwm-counts")]
    PwmCounts,
    #[serde(rename = "volts")]
    Volts,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartLaw {
    pub mass_kg: f64,
    /// k, N per command unit.
    pub force_per_command_n: f64,
    /// u0, command units.
    #[serde(default)]
    pub command_offset: f64,
    /// Fc, N.
    #[serde(default)]
    pub coulomb_n: f64,
    /// b, N·s/m (back-EMF and viscous together).
    #[serde(default)]
    pub viscous_n_s_m: f64,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumLaw {
    pub mass_kg: f64,
    pub com_distance_m: f64,
    /// J about the pivot, kg·m².
    pub inertia_pivot_kg_m2: f64,
    #[serde(default)]
    pub damping_n_m_s_rad: f64,
}

/// The builder's model (`baseline.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuilderModel {
    /// What it is, for the report.
    pub name: String,
    /// Where its numbers come from.
    pub source: String,
    pub command_unit: CommandUnit,
    pub coupling: Coupling,
    pub gravity_m_s2: f64,
    pub cart: CartLaw,
    pub pendulum: PendulumLaw,
}

/// The file name in a rig's folder.
pub const FILE: &str = "baseline.toml";

impl BuilderModel {
    pub fn parse(text: &str, file: &Path) -> Result<BuilderModel, ReplayError> {
        let m: BuilderModel = toml::from_str(text).map_err(|e| {
            let place = e.span().map_or(String::new(), |s| format!(":{}", model::error::TextPos::of_offset(text, s.start)));
            ReplayError::Input(format!("{}{place}: {}", file.display(), e.message().trim()))
        })?;
        let positive = [
            ("gravity_m_s2", m.gravity_m_s2),
            ("cart.mass_kg", m.cart.mass_kg),
            ("pendulum.mass_kg", m.pendulum.mass_kg),
            ("pendulum.com_distance_m", m.pendulum.com_distance_m),
            ("pendulum.inertia_pivot_kg_m2", m.pendulum.inertia_pivot_kg_m2),
        ];
        for (k, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ReplayError::Input(format!("{}: {k} = {v}: expected a value > 0", file.display())));
            }
        }
        let p = &m.pendulum;
        // A point mass has exactly m·l² (to rounding).
        if p.inertia_pivot_kg_m2 < p.mass_kg * p.com_distance_m * p.com_distance_m * (1.0 - 1e-9) {
            return Err(ReplayError::Input(format!(
                "{}: pendulum.inertia_pivot_kg_m2 = {}: expected at least m·l² = {} (inertia about the pivot)",
                file.display(), p.inertia_pivot_kg_m2, p.mass_kg * p.com_distance_m * p.com_distance_m)));
        }
        for (k, v) in [("cart.force_per_command_n", m.cart.force_per_command_n), ("cart.command_offset", m.cart.command_offset)] {
            if !v.is_finite() {
                return Err(ReplayError::Input(format!("{}: {k} = {v}: expected a finite number", file.display())));
            }
        }
        for (k, v) in [("cart.coulomb_n", m.cart.coulomb_n), ("cart.viscous_n_s_m", m.cart.viscous_n_s_m), ("pendulum.damping_n_m_s_rad", p.damping_n_m_s_rad)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ReplayError::Input(format!("{}: {k} = {v}: expected a value ≥ 0", file.display())));
            }
        }
        Ok(m)
    }

    /// The model for a recording without the pendulum: the cart law alone.
    pub fn without_pendulum(&self) -> BuilderModel {
        let mut m = self.clone();
        m.coupling = Coupling::OneWay;
        m
    }

    /// The rig folder's `baseline.toml`, if it has one.
    pub fn of_rig_dir(dir: &Path) -> Result<Option<BuilderModel>, ReplayError> {
        let file = dir.join(FILE);
        if !file.exists() {
            return Ok(None);
        }
        let text = model::text_file::read_bounded(&file, model::text_file::MAX_TEXT_FILE_BYTES)
            .map_err(|e| ReplayError::Input(format!("{}: cannot read: {e}", file.display())))?;
        Ok(Some(BuilderModel::parse(&text, &file)?))
    }

    fn plant(&self) -> PlantParams {
        let p = &self.pendulum;
        PlantParams {
            cart_mass_kg: self.cart.mass_kg,
            pendulum_mass_kg: p.mass_kg,
            com_distance_m: p.com_distance_m,
            inertia_com_kg_m2: (p.inertia_pivot_kg_m2 - p.mass_kg * p.com_distance_m * p.com_distance_m).max(0.0),
            gravity_m_s2: self.gravity_m_s2,
            cart_viscous_n_s_m: self.cart.viscous_n_s_m,
            cart_coulomb_n: self.cart.coulomb_n,
            pivot_damping_n_m_s_rad: p.damping_n_m_s_rad,
            pivot_coulomb_n_m: 0.0,
        }
    }

    /// (θ̈, ẍ) with the command `u` held.
    fn accelerations(&self, plant: &PlantParams, s: &State, u: f64, cart_held: bool) -> (f64, f64) {
        let drive = self.cart.force_per_command_n * (u - self.cart.command_offset);
        match self.coupling {
            Coupling::Full if !cart_held => accelerations(plant, s, drive),
            _ => {
                let x_dd = if cart_held { 0.0 } else { self.cart_alone(s.x_dot_m_s, drive) };
                let p = &self.pendulum;
                let ml = p.mass_kg * p.com_distance_m;
                let (sin, cos) = s.theta_rad.sin_cos();
                let theta_dd = (ml * (self.gravity_m_s2 * sin + cos * x_dd) - p.damping_n_m_s_rad * s.theta_dot_rad_s) / p.inertia_pivot_kg_m2;
                (theta_dd, x_dd)
            }
        }
    }

    /// The cart law alone, with the same stick band as the twin's analytic
    /// plant: stuck while the drive is within the Coulomb level.
    fn cart_alone(&self, x_dot: f64, drive: f64) -> f64 {
        let c = &self.cart;
        let free = drive - c.viscous_n_s_m * x_dot;
        if x_dot.abs() < STICK_SPEED_M_S {
            if free.abs() <= c.coulomb_n {
                return 0.0;
            }
            return (free - c.coulomb_n * free.signum()) / c.mass_kg;
        }
        (free - c.coulomb_n * x_dot.signum()) / c.mass_kg
    }

    /// The command in the builder's unit for a duty at the motor.
    pub fn command(&self, duty: i16, full_duty: f64, supply_v: f64) -> f64 {
        match self.command_unit {
            CommandUnit::PwmCounts => duty as f64,
            CommandUnit::Volts => duty as f64 / full_duty * supply_v,
        }
    }

    /// States at the sample times `t_s` (from `t_s[0]`), from `initial`,
    /// with `duty[i]` held from sample i (after `latency_s`; `duty_before`
    /// acts until then).
    #[allow(clippy::too_many_arguments)]
    pub fn predict(&self, initial: State, t_s: &[f64], duty: &[i16], duty_before: i16, latency_s: f64, full_duty: f64, supply_v: f64, cart_held: bool) -> Vec<State> {
        let plant = self.plant();
        let t0 = t_s.first().copied().unwrap_or(0.0);
        let t_rel: Vec<f64> = t_s.iter().map(|t| t - t0).collect();
        let mut out = vec![initial; t_s.len()];
        let mut s = initial;
        walk_from(&t_rel, duty, latency_s, duty_before, |piece| match piece {
            Piece::Hold { h_s, duty } => {
                let u = self.command(duty, full_duty, supply_v);
                let steps = (h_s / STEP_S).ceil().max(1.0) as usize;
                let h = h_s / steps as f64;
                for _ in 0..steps {
                    s = self.rk4(&plant, &s, u, h, cart_held);
                }
            }
            Piece::Sample { index } => out[index] = s,
        });
        out
    }

    fn rk4(&self, plant: &PlantParams, s: &State, u: f64, h: f64, cart_held: bool) -> State {
        let d = |s: &State| {
            let (th_dd, x_dd) = self.accelerations(plant, s, u, cart_held);
            [s.theta_dot_rad_s, th_dd, if cart_held { 0.0 } else { s.x_dot_m_s }, x_dd]
        };
        let a = s.to_array();
        let add = |k: &[f64; 4], f: f64| State::from_array([a[0] + f * k[0], a[1] + f * k[1], a[2] + f * k[2], a[3] + f * k[3]]);
        let k1 = d(s);
        let k2 = d(&add(&k1, h / 2.0));
        let k3 = d(&add(&k2, h / 2.0));
        let k4 = d(&add(&k3, h));
        let mut next = [0.0; 4];
        for i in 0..4 {
            next[i] = a[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        // Coming to rest under dry friction: a step that reverses the cart
        // stops it (the stick band then holds it).
        if self.cart.coulomb_n > 0.0 && a[3] != 0.0 && next[3].signum() != a[3].signum() {
            next[3] = 0.0;
        }
        State::from_array(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(coupling: &str) -> BuilderModel {
        let text = format!(
            "name = \"t\"\nsource = \"s\"\ncommand_unit = \"pwm-counts\"\ncoupling = \"{coupling}\"\ngravity_m_s2 = 9.81\n\
             [cart]\nmass_kg = 0.5\nforce_per_command_n = 0.03\ncoulomb_n = 0.3\nviscous_n_s_m = 12.0\n\
             [pendulum]\nmass_kg = 0.06\ncom_distance_m = 0.3\ninertia_pivot_kg_m2 = 0.008\ndamping_n_m_s_rad = 0.0\n"
        );
        BuilderModel::parse(&text, Path::new("b.toml")).unwrap()
    }

    #[test]
    fn the_cart_law_reaches_its_steady_speed_and_sticks_below_friction() {
        let m = model("one-way");
        let t: Vec<f64> = (0..=300).map(|i| i as f64 * 0.005).collect();
        let hanging = State { theta_rad: std::f64::consts::PI, ..State::default() };
        let s = m.predict(hanging, &t, &vec![200; t.len()], 0, 0.0, 255.0, 12.0, false);
        // Steady speed (k·u − Fc)/b.
        let v = (0.03 * 200.0 - 0.3) / 12.0;
        assert!((s.last().unwrap().x_dot_m_s - v).abs() < 1e-6, "{} vs {v}", s.last().unwrap().x_dot_m_s);
        let s = m.predict(hanging, &t, &vec![9; t.len()], 0, 0.0, 255.0, 12.0, false);
        assert_eq!(s.last().unwrap().x_m, 0.0);
    }

    #[test]
    fn a_free_swing_keeps_its_period() {
        let m = model("one-way");
        let t: Vec<f64> = (0..=2000).map(|i| i as f64 * 0.001).collect();
        let start = State { theta_rad: std::f64::consts::PI + 0.05, ..State::default() };
        let s = m.predict(start, &t, &vec![0; t.len()], 0, 0.0, 255.0, 12.0, true);
        let w = (0.06 * 0.3 * 9.81 / 0.008f64).sqrt();
        let expected = std::f64::consts::PI + 0.05 * (w * 2.0).cos();
        assert!((s.last().unwrap().theta_rad - expected).abs() < 2e-4, "{} vs {expected}", s.last().unwrap().theta_rad);
        assert!(s.iter().all(|s| s.x_m == 0.0));
    }

    #[test]
    fn bad_values_name_the_key() {
        let e = BuilderModel::parse("name = \"t\"\nsource = \"s\"\ncommand_unit = \"volts\"\ncoupling = \"full\"\ngravity_m_s2 = 9.81\n[cart]\nmass_kg = -1\nforce_per_command_n = 1\n[pendulum]\nmass_kg = 0.1\ncom_distance_m = 0.2\ninertia_pivot_kg_m2 = 0.01\n", Path::new("b.toml")).unwrap_err().to_string();
        assert!(e.contains("b.toml") && e.contains("cart.mass_kg"), "{e}");
    }
}
