//! Which rig a command works on: a rig folder, a bare URDF, or the embedded
//! seed rig, with an optional gravity. Its flags (`--rig`, `--urdf`,
//! `--gravity`) are shared by `twin` and `replay`.

use std::path::PathBuf;

use clap::Args;
use model::Rig;

use twin::error::TwinError;

/// Which rig to load: the embedded seed rig unless told otherwise.
#[derive(Args, Debug, Clone)]
pub struct RigArgs {
    /// A rig folder holding rig.toml and the URDF it names.
    #[arg(long, value_name = "DIR", conflicts_with = "urdf")]
    pub rig: Option<PathBuf>,
    /// A bare URDF file (no hardware profile; gravity 9.81 unless --gravity).
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Override gravity, m/s².
    #[arg(long, value_name = "G", value_parser = parse_gravity)]
    pub gravity: Option<f64>,
}

fn parse_gravity(s: &str) -> Result<f64, String> {
    let g: f64 = s.parse().map_err(|_| format!("'{s}' is not a number: expected gravity in m/s², e.g. 9.81"))?;
    if g.is_finite() && g > 0.0 {
        Ok(g)
    } else {
        Err(format!("{g}: expected gravity > 0 m/s²"))
    }
}

impl RigArgs {
    pub fn load(&self) -> Result<Rig, TwinError> {
        let rig = match (&self.rig, &self.urdf) {
            (Some(dir), _) => Rig::load_dir(dir)?,
            (None, Some(file)) => Rig::from_urdf_file(file, model::rig::STANDARD_GRAVITY_M_S2)?,
            (None, None) => Rig::seed(),
        };
        Ok(match self.gravity {
            Some(g) => rig.with_gravity(g),
            None => rig,
        })
    }
}

