//! The identified cart and motor as the lumped values hand fits state.

use model::Rig;
use serde::Serialize;

/// Equivalent lumped values of the cart and motor, as hand fits state them:
/// force per command unit at standstill, velocity damping, Coulomb force
/// (also in command units), and the seed's ẍ = c·V + d·ẋ.
#[derive(Debug, Clone, Serialize)]
pub struct Lumped {
    pub force_per_volt_n: f64,
    pub force_per_count_n: f64,
    pub damping_n_s_m: f64,
    pub coulomb_n: f64,
    pub coulomb_counts: f64,
    pub offset_counts: f64,
    pub c_m_s2_per_v: f64,
    pub d_per_s: f64,
}

pub fn lumped(rig: &Rig) -> Option<Lumped> {
    let h = rig.hardware.as_ref()?;
    let g = h.transmission.gear_ratio.value;
    let r = h.transmission.pulley_radius_m.value;
    let (kt, ke, res) = (h.motor.torque_constant_n_m_a.value, h.motor.back_emf_v_s_rad.value, h.motor.resistance_ohm.value);
    let fv = g * kt / (res * r);
    let per_count = fv * h.supply.voltage_v.value / h.pwm.resolution_counts.value;
    let damping = g * g * kt * ke / (res * r * r) + rig.mechanics.cart_viscous_n_s_m;
    let a = rig.actuator_model()?;
    Some(Lumped {
        force_per_volt_n: fv,
        force_per_count_n: per_count,
        damping_n_s_m: damping,
        coulomb_n: rig.mechanics.cart_coulomb_n,
        coulomb_counts: rig.mechanics.cart_coulomb_n / per_count,
        // F = α·(u − u0) at standstill: the bias is −α·u0.
        offset_counts: -h.track.bias_force_n.value / per_count,
        c_m_s2_per_v: a.c_m_s2_per_v,
        d_per_s: a.d_per_s,
    })
}
