//! Gains files tied to the rig they were designed for.

use std::path::Path;

use controllers::design::{GainsFile, RigStamp};
use model::Rig;

/// The stamp a gains file carries for `rig`.
pub fn rig_stamp(rig: &Rig) -> RigStamp {
    let p = rig.plant();
    RigStamp {
        id: rig.id.clone(),
        fingerprint: rig.fingerprint(),
        cart_mass_kg: p.cart_mass_kg,
        pendulum_mass_kg: p.pendulum_mass_kg,
        com_distance_m: p.com_distance_m,
        inertia_com_kg_m2: p.inertia_com_kg_m2,
        gravity_m_s2: p.gravity_m_s2,
    }
}

/// Read a gains file; a file that cannot be read or parsed is an error naming it.
pub fn load(path: &Path) -> Result<GainsFile, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    GainsFile::from_toml_str(&text, &path.display().to_string()).map_err(|e| e.to_string())
}

/// A warning when `gains` were designed for another rig than `rig`, naming
/// what differs; `None` when the stamps agree.
pub fn mismatch_warning(gains: &GainsFile, path: &Path, rig: &Rig) -> Option<String> {
    let here = rig_stamp(rig);
    if gains.rig.fingerprint == here.fingerprint {
        return None;
    }
    let there = &gains.rig;
    let mut diffs = Vec::new();
    if there.id != here.id {
        diffs.push(format!("rig id '{}' vs '{}'", there.id, here.id));
    }
    for (name, a, b) in [
        ("cart_mass_kg", there.cart_mass_kg, here.cart_mass_kg),
        ("pendulum_mass_kg", there.pendulum_mass_kg, here.pendulum_mass_kg),
        ("com_distance_m", there.com_distance_m, here.com_distance_m),
        ("inertia_com_kg_m2", there.inertia_com_kg_m2, here.inertia_com_kg_m2),
        ("gravity_m_s2", there.gravity_m_s2, here.gravity_m_s2),
    ] {
        if a != b {
            diffs.push(format!("{name} {a} vs {b}"));
        }
    }
    if diffs.is_empty() {
        diffs.push(format!("fingerprint {} vs {} (friction or motor parameters differ)", there.fingerprint, here.fingerprint));
    }
    Some(format!(
        "warning: {} was designed for another rig than the one simulated ({}): {}",
        path.display(),
        rig.id,
        diffs.join(", ")
    ))
}
