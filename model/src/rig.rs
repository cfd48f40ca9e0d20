//! The rig: mechanics from the URDF, the hardware profile, gravity. Immutable
//! during a run (like MuJoCo's mjModel); overrides and samples make a new one.

use std::path::{Path, PathBuf};

use crate::dynamics::PlantParams;
use crate::error::ModelError;
use crate::params::{self, Place};
use crate::profile::HardwareProfile;
use crate::spread::IdentifiedSpread;
use crate::urdf::{Mechanics, embedded_path, parse_urdf, read_urdf_file};

/// The embedded default rig's files, compiled into the binary.
pub const SEED_URDF: &str = include_str!("../rigs/seed/cartpole.urdf");
pub const SEED_PROFILE: &str = include_str!("../rigs/seed/rig.toml");
pub const SEED_GAINS: &str = include_str!("../rigs/seed/gains.toml");

/// Gravity used for a bare URDF when none is given.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.81;
/// Campaigns draw identified parameters within this many standard errors
/// ([`IdentifiedSpread`]).
pub const IDENTIFIED_SIGMAS: f64 = 3.0;

/// Where a rig was loaded from.
#[derive(Debug, Clone, PartialEq)]
pub enum RigOrigin {
    Embedded,
    Directory(PathBuf),
    Urdf(PathBuf),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    pub id: String,
    pub origin: RigOrigin,
    pub mechanics: Mechanics,
    pub gravity_m_s2: f64,
    /// `None` for a bare URDF: only what needs no hardware can run.
    pub hardware: Option<HardwareProfile>,
    /// The rig's default gains file (path for messages, text), when its
    /// profile names one. Parsed by whoever needs gains (model does not
    /// depend on the controller crate).
    pub default_gains: Option<(PathBuf, String)>,
}

impl Rig {
    /// The embedded seed rig (the builder's), valid by construction: the
    /// tests load it.
    pub fn seed() -> Rig {
        let mut rig = Rig::from_texts(RigOrigin::Embedded, &embedded_path("rig.toml"), SEED_PROFILE, &embedded_path("cartpole.urdf"), SEED_URDF)
            .expect("the embedded seed rig must load; its test checks this");
        rig.default_gains = Some((embedded_path("gains.toml"), SEED_GAINS.to_string()));
        rig
    }

    /// A rig folder: `DIR/rig.toml` naming its URDF (relative to DIR).
    pub fn load_dir(dir: &Path) -> Result<Rig, ModelError> {
        let profile_path = dir.join("rig.toml");
        let profile_text = read(&profile_path)?;
        let profile = HardwareProfile::parse(&profile_path, &profile_text)?;
        let urdf_path = dir.join(&profile.urdf);
        let urdf_text = read(&urdf_path)?;
        let gains = match &profile.gains {
            Some(g) => {
                let path = dir.join(g);
                let text = read(&path)?;
                Some((path, text))
            }
            None => None,
        };
        let mut rig = Rig::assemble(RigOrigin::Directory(dir.to_path_buf()), &profile_path, &profile_text, profile, &urdf_path, &urdf_text)?;
        rig.default_gains = gains;
        Ok(rig)
    }

    /// A bare URDF: mechanics only, with the given gravity.
    pub fn from_urdf_file(path: &Path, gravity_m_s2: f64) -> Result<Rig, ModelError> {
        let mechanics = read_urdf_file(path)?;
        Ok(Rig { id: mechanics.robot_name.clone(), origin: RigOrigin::Urdf(path.to_path_buf()), mechanics, gravity_m_s2, hardware: None, default_gains: None })
    }

    /// Build from in-memory texts (the embedded rig, tests).
    pub fn from_texts(origin: RigOrigin, profile_path: &Path, profile_text: &str, urdf_path: &Path, urdf_text: &str) -> Result<Rig, ModelError> {
        let profile = HardwareProfile::parse(profile_path, profile_text)?;
        Rig::assemble(origin, profile_path, profile_text, profile, urdf_path, urdf_text)
    }

    fn assemble(origin: RigOrigin, profile_path: &Path, profile_text: &str, profile: HardwareProfile, urdf_path: &Path, urdf_text: &str) -> Result<Rig, ModelError> {
        let mechanics = parse_urdf(urdf_path, urdf_text)?;
        let travel = profile.travel_half_m();
        if (travel - mechanics.travel_half_m).abs() > 1e-4 {
            return Err(ModelError::Inconsistent { file: profile_path.to_path_buf(), message: format!(
                "track.length_m − track.cart_width_m gives a usable travel of ±{travel:.4} m, but the prismatic joint '{}' in {} limits the cart to ±{:.4} m: expected them to agree within 0.1 mm",
                mechanics.cart_joint_name, urdf_path.display(), mechanics.travel_half_m) });
        }
        let switch = profile.limit_switch.position_m.value;
        if switch.abs() > mechanics.travel_half_m + 1e-9 {
            return Err(ModelError::Inconsistent { file: profile_path.to_path_buf(), message: format!(
                "limit_switch.position_m = {switch} lies beyond the end of travel ±{} m: expected it within the travel", mechanics.travel_half_m) });
        }
        let rig = Rig {
            id: profile.id.clone(),
            origin,
            gravity_m_s2: profile.environment.gravity_m_s2.value,
            mechanics,
            hardware: Some(profile),
            default_gains: None,
        };
        rig.check_measured(profile_path, profile_text)?;
        Ok(rig)
    }

    /// `[measured]` names known parameters, each inside the value ± tol the
    /// profile declares: a measurement outside what we said we believe means
    /// the tolerance (or the measurement) is wrong, and a campaign sampling
    /// that tolerance would not cover the real rig.
    fn check_measured(&self, profile_path: &Path, text: &str) -> Result<(), ModelError> {
        let Some(h) = &self.hardware else { return Ok(()) };
        let Some(m) = &h.measured else { return Ok(()) };
        let fail = |key: &str, span: std::ops::Range<usize>, message: String| {
            let pos = (span.end > 0 && span.end <= text.len()).then(|| crate::error::TextPos::of_offset(text, span.start));
            ModelError::Profile { file: profile_path.to_path_buf(), pos, key: format!("measured.values.{key}"), message }
        };
        for (key, v) in &m.values {
            let value = *v.get_ref();
            let Some((nominal, tol)) = self.nominal_and_tol(key) else {
                return Err(fail(key, v.span(), format!("unknown parameter '{key}': expected one of {}", params::known_keys())));
            };
            if let Err(e) = self.overridden(key, value) {
                return Err(fail(key, v.span(), e.to_string()));
            }
            // An identified value carries its own uncertainty (the campaign
            // samples around it, as wide as that); a value without one is a
            // hand measurement the profile's tolerance must cover.
            if !m.standard_errors.contains_key(key) && (value - nominal).abs() > tol * (1.0 + 1e-12) {
                return Err(fail(key, v.span(), format!(
                    "measured {key} = {value} lies outside the profile's {nominal} ± {tol}: expected a value within the tolerance (widen tol if the measurement is right, or give its standard error)")));
            }
        }
        for (key, se) in &m.standard_errors {
            let pos = (se.span().end > 0 && se.span().end <= text.len()).then(|| crate::error::TextPos::of_offset(text, se.span().start));
            let fail = |message: String| ModelError::Profile { file: profile_path.to_path_buf(), pos, key: format!("measured.standard_errors.{key}"), message };
            if !m.values.contains_key(key) {
                return Err(fail(format!("a standard error for '{key}', which [measured] values does not give: expected one of its keys")));
            }
            if !(se.get_ref().is_finite() && *se.get_ref() >= 0.0) {
                return Err(fail(format!("{} : expected a standard error ≥ 0", se.get_ref())));
            }
        }
        for (a, row) in &m.correlations {
            for (b, rho) in row {
                let pos = (rho.span().end > 0 && rho.span().end <= text.len()).then(|| crate::error::TextPos::of_offset(text, rho.span().start));
                let fail = |message: String| ModelError::Profile { file: profile_path.to_path_buf(), pos, key: format!("measured.correlations.{a}.{b}"), message };
                if !(m.standard_errors.contains_key(a) && m.standard_errors.contains_key(b)) || a == b {
                    return Err(fail(format!("a correlation of '{a}' with '{b}': expected two different keys that both have a standard error")));
                }
                if !(rho.get_ref().abs() <= 1.0) {
                    return Err(fail(format!("{}: expected a correlation within [-1, 1]", rho.get_ref())));
                }
            }
        }
        if let Some(spread) = self.identified_spread()
            && let Err(e) = spread.cholesky()
        {
            return Err(ModelError::Profile { file: profile_path.to_path_buf(), pos: None, key: "measured.correlations".into(), message: e });
        }
        Ok(())
    }

    /// The value and tolerance of a parameter key ([`params::PARAMS`]):
    /// URDF values with their `[urdf_tolerances]`, rig.toml values as
    /// written. `None` for an unknown key, a bare URDF, or a URDF value the
    /// URDF does not give (an effort limit of 0).
    pub fn nominal_and_tol(&self, key: &str) -> Option<(f64, f64)> {
        let def = params::find(key)?;
        let h = self.hardware.as_ref()?;
        match def.place {
            Place::Urdf { value, tol, .. } => Some((value(&self.mechanics)?, tol(&h.urdf_tolerances).tol)),
            Place::Gravity => Some((self.gravity_m_s2, h.environment.gravity_m_s2.tol)),
            Place::Profile { param, .. } => {
                let p = param(h);
                Some((p.value, p.tol))
            }
        }
    }

    /// The rig as its plant was measured: the profile's `[measured]` values
    /// in place of the written ones (checked when the rig was loaded). The
    /// controller is built from `self`; the simulated world from this. A rig
    /// without `[measured]` is returned as it is.
    pub fn as_measured(&self) -> Result<Rig, ModelError> {
        let Some(m) = self.hardware.as_ref().and_then(|h| h.measured.as_ref()) else { return Ok(self.clone()) };
        let mut rig = self.clone();
        for (key, v) in &m.values {
            rig = rig.overridden(key, *v.get_ref())?;
        }
        if let Some(h) = rig.hardware.as_mut() {
            h.measured = None;
        }
        Ok(rig)
    }

    /// The identified values' joint uncertainty: the `[measured]` keys
    /// that have a standard error, with their correlations. `None`: no
    /// identified values.
    pub fn identified_spread(&self) -> Option<IdentifiedSpread> {
        let m = self.hardware.as_ref()?.measured.as_ref()?;
        let keys: Vec<String> = m.standard_errors.keys().filter(|k| m.values.contains_key(*k)).cloned().collect();
        if keys.is_empty() {
            return None;
        }
        let n = keys.len();
        let mut corr = vec![vec![0.0; n]; n];
        for (a, ka) in keys.iter().enumerate() {
            corr[a][a] = 1.0;
            for (b, kb) in keys.iter().enumerate() {
                let rho = m.correlations.get(ka).and_then(|r| r.get(kb)).or_else(|| m.correlations.get(kb).and_then(|r| r.get(ka)));
                if let (true, Some(rho)) = (a != b, rho) {
                    corr[a][b] = *rho.get_ref();
                }
            }
        }
        Some(IdentifiedSpread {
            values: keys.iter().map(|k| *m.values[k].get_ref()).collect(),
            sigmas: keys.iter().map(|k| *m.standard_errors[k].get_ref()).collect(),
            correlation: corr,
            keys,
        })
    }

    /// The `[measured]` values and their source, for reports.
    pub fn measured_values(&self) -> Option<(&str, Vec<(&str, f64)>)> {
        let m = self.hardware.as_ref()?.measured.as_ref()?;
        Some((m.source.as_str(), m.values.iter().map(|(k, v)| (k.as_str(), *v.get_ref())).collect()))
    }

    /// The same rig under another gravity (its profile's value too, so a
    /// campaign samples around it).
    pub fn with_gravity(mut self, gravity_m_s2: f64) -> Rig {
        self.gravity_m_s2 = gravity_m_s2;
        if let Some(h) = self.hardware.as_mut() {
            h.environment.gravity_m_s2.value = gravity_m_s2;
        }
        self
    }

    /// Plain plant parameters for the analytic model.
    pub fn plant(&self) -> PlantParams {
        let m = &self.mechanics;
        PlantParams {
            cart_mass_kg: m.cart_mass_kg,
            pendulum_mass_kg: m.pendulum_mass_kg,
            com_distance_m: m.com_distance_m,
            inertia_com_kg_m2: m.inertia_com_kg_m2,
            gravity_m_s2: self.gravity_m_s2,
            cart_viscous_n_s_m: m.cart_viscous_n_s_m,
            cart_coulomb_n: m.cart_coulomb_n,
            pivot_damping_n_m_s_rad: m.pivot_damping_n_m_s_rad,
            pivot_coulomb_n_m: m.pivot_coulomb_n_m,
        }
    }

    /// The identified actuator model ẍ = c·V + d·ẋ that the motor constants
    /// imply for the bare cart (no friction, no inductance): see
    /// docs/motor-model.md. `None` without a hardware profile.
    pub fn actuator_model(&self) -> Option<ActuatorModel> {
        let h = self.hardware.as_ref()?;
        let k_t = h.motor.torque_constant_n_m_a.value;
        let k_e = h.motor.back_emf_v_s_rad.value;
        let r_ohm = h.motor.resistance_ohm.value;
        let gear = h.transmission.gear_ratio.value;
        let r_m = h.transmission.pulley_radius_m.value;
        let reflected_kg = h.motor.rotor_inertia_kg_m2.value * gear * gear / (r_m * r_m);
        let mass_kg = self.mechanics.cart_mass_kg + reflected_kg;
        Some(ActuatorModel {
            c_m_s2_per_v: gear * k_t / (r_ohm * r_m * mass_kg),
            d_per_s: -gear * gear * k_t * k_e / (r_ohm * r_m * r_m * mass_kg),
            reflected_inertia_kg: reflected_kg,
        })
    }

    /// A stable hash of every parameter the dynamics depend on, so a gains
    /// file can say which rig it was designed for (FNV-1a over the values' bits).
    pub fn fingerprint(&self) -> String {
        let p = self.plant();
        let mut h: u64 = 0xcbf29ce484222325;
        let mut feed = |v: f64| {
            for b in v.to_bits().to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        };
        for v in [
            p.cart_mass_kg, p.pendulum_mass_kg, p.com_distance_m, p.inertia_com_kg_m2, p.gravity_m_s2,
            p.cart_viscous_n_s_m, p.cart_coulomb_n, p.pivot_damping_n_m_s_rad, p.pivot_coulomb_n_m,
        ] {
            feed(v);
        }
        if let Some(a) = self.actuator_model() {
            feed(a.c_m_s2_per_v);
            feed(a.d_per_s);
        }
        format!("{h:016x}")
    }
}

/// ẍ = c·V + d·ẋ for the cart driven by the motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorModel {
    pub c_m_s2_per_v: f64,
    pub d_per_s: f64,
    /// Rotor inertia seen at the cart through gear and pulley.
    pub reflected_inertia_kg: f64,
}

fn read(path: &Path) -> Result<String, ModelError> {
    crate::text_file::read_bounded(path, crate::text_file::MAX_TEXT_FILE_BYTES).map_err(|message| ModelError::Io { file: path.to_path_buf(), message })
}

impl Rig {
    /// A new rig with `key` ([`params::PARAMS`]) set to `value`; the
    /// original is untouched. The value must obey the key's rule (a mass
    /// > 0, a count a whole number ≥ 1, ...).
    pub fn overridden(&self, key: &str, value: f64) -> Result<Rig, ModelError> {
        let fail = |message: String| ModelError::Param { key: key.to_string(), message };
        let Some(def) = params::find(key) else {
            return Err(fail(format!("override {key}: unknown parameter; expected one of {}", params::known_keys())));
        };
        if let Some(expected) = def.rule.expected(value) {
            return Err(fail(format!("override {key} = {value}: expected {expected}")));
        }
        let mut r = self.clone();
        match def.place {
            Place::Urdf { set, .. } => set(&mut r.mechanics, value),
            Place::Gravity => r = r.with_gravity(value),
            Place::Profile { param_mut, .. } => {
                let Some(h) = r.hardware.as_mut() else {
                    return Err(fail(format!("override {key}: this rig has no hardware profile (a bare URDF); expected one of {}", params::urdf_keys())));
                };
                param_mut(h).value = value;
            }
        }
        Ok(r)
    }
}
