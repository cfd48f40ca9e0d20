//! The run as a Rerun recording (.rrd), viewable in the Rerun 0.36 viewer: an [`Observer`] of the run's samples and events.
//!
//! Layout of the recording (timeline `sim_time`):
//!
//! | entity | what |
//! |---|---|
//! | `rig/plane` | the motion plane, y up (mirrored for the y-down 2D view) |
//! | `rig/plane/fixed/*` | rail and end stops (static), from the URDF geometry |
//! | `rig/plane/limit_switch` | the switch's actuation region, red while pressed |
//! | `rig/plane/cart` | transform: the cart's x; its shapes below it |
//! | `rig/plane/cart/pendulum` | transform: pivot offset and θ; rod and bob below it |
//! | `rig/plane/force` | the applied force as an arrow at the cart |
//! | `rig3d/...` | the same rig extruded into 3D |
//! | `plots/angle/*` | θ and θ̇, true and estimated |
//! | `plots/position/*` | x and ẋ, true and estimated |
//! | `plots/force/*` | force (N) and PWM duty (counts) |
//! | `plots/motor/*` | motor current and voltage |
//! | `plots/encoders/*` | both encoder counts |
//! | `plots/energy/*` | the pendulum's energy (true state, the world's rig) and the swing-up's target, units of m·g·l above hanging at rest (upright at rest is 2) |
//! | `plots/mode` | the controller mode as a number (see `MODE_CODES`) |
//! | `events` | mode transitions, kills, disturbances as text |
//!
//! Per-step signals are buffered and sent as columns (one chunk per
//! `FLUSH_ROWS` rows): one log call per step per entity would cost more
//! than the simulation.

use std::path::{Path, PathBuf};

use model::Rig;
use model::geometry::{Shape2, ShapeKind};
use crate::rr::blueprint::{Blueprint, Horizontal, Spatial2DView, Spatial3DView, TextLogView, TimeSeriesView, Vertical};
use crate::rr::{RecordingStream, TimeColumn};

use twin::TwinError;
use twin::sample::{Observer, Sample, SimEvent};

/// The timeline every time-varying value lives on.
pub const TIMELINE: &str = "sim_time";
/// Rows buffered before a columnar send.
const FLUSH_ROWS: usize = 2000;
/// Arrow length per newton of force, m/N.
const ARROW_M_PER_N: f64 = 0.03;

/// Numeric codes of the modes in `plots/mode`.
pub const MODE_CODES: [(&str, f64); 9] = [
    ("off", -1.0),
    ("homing", 0.0),
    ("backing_off", 1.0),
    ("centring", 2.0),
    ("waiting_still", 3.0),
    ("waiting_lift", 4.0),
    ("swinging_up", 4.5),
    ("running", 5.0),
    ("killed", 6.0),
];

fn mode_code(name: &str) -> f64 {
    MODE_CODES.iter().find(|(n, _)| *n == name).map_or(-1.0, |(_, c)| *c)
}

/// Column buffers, one per logged signal.
#[derive(Default)]
struct Columns {
    t: Vec<f64>,
    scalars: Vec<(&'static str, Vec<f64>)>,
    cart_x: Vec<f64>,
    theta: Vec<f64>,
    force: Vec<f64>,
}

/// A recording being written; an [`Observer`] of the run.
pub struct Recorder {
    rec: RecordingStream,
    every: u64,
    counter: u64,
    cols: Columns,
    pivot: [f64; 2],
    switch_pressed: Option<bool>,
    switch_box: Option<([f32; 2], [f32; 2])>,
    error: Option<String>,
    /// The file written, or the viewer streamed to, for errors.
    target: PathBuf,
    /// J / (2·m·g·l) of the world's pendulum: θ̇² into energy.
    energy_per_rate_sq: f64,
    /// The swing-up's energy target, when the run swings up.
    energy_target: Option<f64>,
}

fn rgba8(c: Option<[f32; 4]>, fallback: [u8; 4]) -> crate::rr::Color {
    match c {
        Some(c) => crate::rr::Color::from_unmultiplied_rgba(
            (c[0] * 255.0) as u8,
            (c[1] * 255.0) as u8,
            (c[2] * 255.0) as u8,
            (c[3] * 255.0) as u8,
        ),
        None => crate::rr::Color::from_unmultiplied_rgba(fallback[0], fallback[1], fallback[2], fallback[3]),
    }
}

fn err(e: impl std::fmt::Display) -> String {
    format!("recording: {e}")
}

/// The default layout: the animated rig in 2D and 3D beside the angle,
/// position, force/duty and motor plots, with the event log below.
pub fn blueprint() -> Blueprint {
    Blueprint::new(Horizontal::new([
        Vertical::new([
            Spatial2DView::new("rig").with_origin("/rig").into(),
            Spatial3DView::new("rig 3D").with_origin("/rig3d").into(),
            TextLogView::new("events").with_origin("/events").into(),
        ])
        .with_row_shares([0.45, 0.35, 0.2])
        .into(),
        Vertical::new([
            TimeSeriesView::new("angle θ [rad], θ̇ [rad/s]").with_origin("/plots/angle").into(),
            TimeSeriesView::new("position x [m], ẋ [m/s]").with_origin("/plots/position").into(),
            TimeSeriesView::new("force [N] and duty [counts]").with_origin("/plots/force").into(),
            TimeSeriesView::new("motor current [A], voltage [V]").with_origin("/plots/motor").into(),
            TimeSeriesView::new("pendulum energy [m·g·l above hanging] and target").with_origin("/plots/energy").into(),
            TimeSeriesView::new("mode").with_origin("/plots/mode").into(),
        ])
        .into(),
    ]))
}

impl Recorder {
    /// Start a recording to `path`, logging one row every `every` physics steps.
    pub fn create(path: &Path, rig: &Rig, title: &str, every: u64) -> Result<Recorder, TwinError> {
        let rec = crate::rr::RecordingStreamBuilder::new("cartpole-twin")
            .recording_name(title)
            .save(path)
            .map_err(|e| TwinError::io(path, format!("cannot write the recording: {e}")))?;
        Recorder::on_stream(rec, rig, every, path.to_path_buf()).map_err(|e| TwinError::io(path, e))
    }

    /// Spawn a viewer (`rerun` on PATH) and stream the run to it live.
    pub fn spawn(rig: &Rig, title: &str, every: u64) -> Result<Recorder, TwinError> {
        let viewer = PathBuf::from("rerun viewer");
        let rec = crate::rr::RecordingStreamBuilder::new("cartpole-twin")
            .recording_name(title)
            .spawn()
            .map_err(|e| TwinError::io(&viewer, format!("cannot spawn the Rerun viewer (is `rerun` 0.36 on PATH?): {e}")))?;
        Recorder::on_stream(rec, rig, every, viewer.clone()).map_err(|e| TwinError::io(&viewer, e))
    }

    /// The layout and the static rig first, then the run as it comes.
    fn on_stream(rec: RecordingStream, rig: &Rig, every: u64, target: PathBuf) -> Result<Recorder, String> {
        blueprint().send(&rec, crate::rr::blueprint::BlueprintActivation { make_active: true, make_default: true }).map_err(err)?;
        let mut r = Recorder {
            rec,
            every: every.max(1),
            counter: 0,
            cols: Columns::default(),
            pivot: rig.mechanics.pivot_in_cart_m,
            switch_pressed: None,
            switch_box: None,
            error: None,
            target,
            energy_per_rate_sq: 0.5 / controllers::design::swing_up::natural_frequency_sq(rig),
            energy_target: None,
        };
        r.log_rig(rig)?;
        Ok(r)
    }

    /// Logs the swing-up's energy target beside the energy (a run that
    /// swings up: `setup.config`'s swing-up).
    pub fn with_energy_target(mut self, target: Option<f64>) -> Recorder {
        self.energy_target = target;
        self
    }

    fn log_shapes(&self, entity: &str, shapes: &[Shape2], depth_m: f32, fallback: [u8; 4]) -> Result<(), String> {
        for (i, s) in shapes.iter().enumerate() {
            let base = format!("{entity}/{i}");
            let color = rgba8(s.rgba, fallback);
            let (x, y, a) = (s.x_m as f32, s.y_m as f32, s.angle_rad as f32);
            let e2 = format!("rig/plane/{base}");
            let e3 = format!("rig3d/{base}");
            match s.kind {
                ShapeKind::Rect { half_x_m, half_y_m } => {
                    let (mut hx, mut hy, mut a) = (half_x_m as f32, half_y_m as f32, a);
                    // A quarter turn is the same rectangle with its sides swapped
                    // (URDF cylinders along z come out that way): draw it as a box.
                    let quarter = std::f32::consts::FRAC_PI_2;
                    if (a.abs() - quarter).abs() < 1e-6 {
                        std::mem::swap(&mut hx, &mut hy);
                        a = 0.0;
                    }
                    if a.abs() < 1e-6 {
                        self.rec
                            .log_static(e2.as_str(), &crate::rr::Boxes2D::from_centers_and_half_sizes([(x, y)], [(hx, hy)]).with_colors([color]))
                            .map_err(err)?;
                    } else {
                        let (sn, cs) = a.sin_cos();
                        let corner = |u: f32, v: f32| (x + cs * u - sn * v, y + sn * u + cs * v);
                        let strip = vec![corner(-hx, -hy), corner(hx, -hy), corner(hx, hy), corner(-hx, hy), corner(-hx, -hy)];
                        self.rec.log_static(e2.as_str(), &crate::rr::LineStrips2D::new([strip]).with_colors([color])).map_err(err)?;
                    }
                    let q = crate::rr::RotationAxisAngle::new((0.0, -1.0, 0.0), crate::rr::Angle::from_radians(a));
                    self.rec
                        .log_static(
                            e3.as_str(),
                            &crate::rr::Boxes3D::from_centers_and_half_sizes([(x, 0.0, y)], [(hx, depth_m.max(hx.min(hy)), hy)])
                                .with_rotation_axis_angles([q])
                                .with_colors([color])
                                .with_fill_mode(crate::rr::FillMode::Solid),
                        )
                        .map_err(err)?;
                }
                ShapeKind::Circle { radius_m } => {
                    let r = radius_m as f32;
                    self.rec.log_static(e2.as_str(), &crate::rr::Ellipses2D::from_centers_and_half_sizes([(x, y)], [(r, r)]).with_colors([color])).map_err(err)?;
                    self.rec
                        .log_static(
                            e3.as_str(),
                            &crate::rr::Ellipsoids3D::from_centers_and_radii([(x, 0.0, y)], [r]).with_colors([color]).with_fill_mode(crate::rr::FillMode::Solid),
                        )
                        .map_err(err)?;
                }
                ShapeKind::Capsule { half_length_m, radius_m } => {
                    let (h, r) = (half_length_m as f32, radius_m as f32);
                    let (sn, cs) = a.sin_cos();
                    let strip = vec![(x - cs * h, y - sn * h), (x + cs * h, y + sn * h)];
                    self.rec.log_static(e2.as_str(), &crate::rr::LineStrips2D::new([strip]).with_radii([r]).with_colors([color])).map_err(err)?;
                }
            }
        }
        Ok(())
    }

    fn log_rig(&mut self, rig: &Rig) -> Result<(), String> {
        let g = &rig.mechanics.geometry;
        self.rec.log_static("rig3d", &crate::rr::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(err)?;
        // 2D views draw y downward; the rig's plane has y up, so mirror it once.
        self.rec.log_static("rig/plane", &crate::rr::Transform3D::from_scale((1.0, -1.0, 1.0))).map_err(err)?;
        self.log_shapes("fixed", &g.fixed_visual, 0.02, [150, 150, 160, 255])?;
        self.log_shapes("cart", &g.cart_visual, 0.03, [230, 120, 30, 255])?;
        self.log_shapes("cart/pendulum", &g.pendulum_visual, 0.004, [60, 90, 190, 255])?;
        if let Some(h) = &rig.hardware {
            let ls = &h.limit_switch;
            let w = h.track.cart_width_m.value as f32;
            let side = ls.position_m.value.signum() as f32;
            let close = ls.position_m.value as f32 - side * ls.actuation_travel_m.value as f32;
            // The region the cart's leading face enters when the switch closes.
            let face = close + side * 0.5 * w;
            let half = 0.5 * ls.actuation_travel_m.value.max(0.002) as f32;
            self.switch_box = Some(([face + side * half, 0.0], [half, 0.015]));
        }
        Ok(())
    }

    fn log_switch(&mut self, t_s: f64, pressed: bool) -> Result<(), String> {
        let Some((c, h)) = self.switch_box else { return Ok(()) };
        if self.switch_pressed == Some(pressed) {
            return Ok(());
        }
        self.switch_pressed = Some(pressed);
        let color = if pressed { crate::rr::Color::from_rgb(230, 30, 30) } else { crate::rr::Color::from_rgb(40, 160, 60) };
        self.rec.set_duration_secs(TIMELINE, t_s);
        self.rec
            .log("rig/plane/limit_switch", &crate::rr::Boxes2D::from_centers_and_half_sizes([(c[0], c[1])], [(h[0], h[1])]).with_colors([color]))
            .map_err(err)?;
        self.rec
            .log(
                "rig3d/limit_switch",
                &crate::rr::Boxes3D::from_centers_and_half_sizes([(c[0], 0.0, c[1])], [(h[0], 0.02, h[1])]).with_colors([color]).with_fill_mode(crate::rr::FillMode::Solid),
            )
            .map_err(err)?;
        Ok(())
    }

    fn push_scalar(&mut self, name: &'static str, v: f64) {
        match self.cols.scalars.iter_mut().find(|(n, _)| *n == name) {
            Some((_, col)) => col.push(v),
            None => {
                // A signal that starts late gets NaN-free history: pad with its first value.
                let mut col = vec![v; self.cols.t.len().saturating_sub(1)];
                col.push(v);
                self.cols.scalars.push((name, col));
            }
        }
    }

    fn flush_columns(&mut self) -> Result<(), String> {
        if self.cols.t.is_empty() {
            return Ok(());
        }
        let cols = std::mem::take(&mut self.cols);
        let time = || TimeColumn::new_duration_secs(TIMELINE, cols.t.iter().copied());
        for (name, values) in &cols.scalars {
            self.rec
                .send_columns(*name, [time()], crate::rr::Scalars::new(values.iter().copied()).columns_of_unit_batches().map_err(err)?)
                .map_err(err)?;
        }
        let translations: Vec<crate::rr::components::Translation3D> = cols.cart_x.iter().map(|&x| crate::rr::components::Translation3D::new(x as f32, 0.0, 0.0)).collect();
        self.rec
            .send_columns("rig/plane/cart", [time()], crate::rr::Transform3D::update_fields().with_many_translation(translations.clone()).columns_of_unit_batches().map_err(err)?)
            .map_err(err)?;
        self.rec
            .send_columns("rig3d/cart", [time()], crate::rr::Transform3D::update_fields().with_many_translation(translations).columns_of_unit_batches().map_err(err)?)
            .map_err(err)?;
        let (px, py) = (self.pivot[0] as f32, self.pivot[1] as f32);
        let rot2: Vec<crate::rr::RotationAxisAngle> =
            cols.theta.iter().map(|&th| crate::rr::RotationAxisAngle::new((0.0, 0.0, 1.0), crate::rr::Angle::from_radians(th as f32))).collect();
        let rot3: Vec<crate::rr::RotationAxisAngle> =
            cols.theta.iter().map(|&th| crate::rr::RotationAxisAngle::new((0.0, -1.0, 0.0), crate::rr::Angle::from_radians(th as f32))).collect();
        let n = cols.theta.len();
        self.rec
            .send_columns(
                "rig/plane/cart/pendulum",
                [time()],
                crate::rr::Transform3D::update_fields()
                    .with_many_translation(vec![crate::rr::components::Translation3D::new(px, py, 0.0); n])
                    .with_many_rotation_axis_angle(rot2)
                    .columns_of_unit_batches()
                    .map_err(err)?,
            )
            .map_err(err)?;
        self.rec
            .send_columns(
                "rig3d/cart/pendulum",
                [time()],
                crate::rr::Transform3D::update_fields()
                    .with_many_translation(vec![crate::rr::components::Translation3D::new(px, 0.0, py); n])
                    .with_many_rotation_axis_angle(rot3)
                    .columns_of_unit_batches()
                    .map_err(err)?,
            )
            .map_err(err)?;
        let origins: Vec<crate::rr::Position2D> = cols.cart_x.iter().map(|&x| crate::rr::Position2D::new(x as f32, 0.04)).collect();
        let vectors: Vec<crate::rr::Vector2D> = cols.force.iter().map(|&f| crate::rr::Vector2D::from([(f * ARROW_M_PER_N) as f32, 0.0])).collect();
        self.rec
            .send_columns(
                "rig/plane/force",
                [time()],
                crate::rr::Arrows2D::update_fields().with_vectors(vectors).with_origins(origins).columns_of_unit_batches().map_err(err)?,
            )
            .map_err(err)?;
        Ok(())
    }

    /// Send what is buffered and close the file; the first error of the run, if any.
    pub fn finish(mut self) -> Result<(), TwinError> {
        let target = self.target.clone();
        if let Some(e) = self.error.take() {
            return Err(TwinError::io(&target, e));
        }
        self.flush_columns().map_err(|e| TwinError::io(&target, e))?;
        self.rec.flush_blocking().map_err(|e| TwinError::io(&target, err(e)))?;
        Ok(())
    }
}

impl Observer for Recorder {
    fn sample(&mut self, s: &Sample) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.log_switch(s.t_s, s.limit_switch) {
            self.error = Some(e);
            return;
        }
        self.counter += 1;
        if (self.counter - 1) % self.every != 0 {
            return;
        }
        let st = s.state;
        self.cols.t.push(s.t_s);
        self.cols.cart_x.push(st.x_m);
        self.cols.theta.push(st.theta_rad);
        self.cols.force.push(s.force_n);
        self.push_scalar("plots/angle/theta", st.theta_rad);
        self.push_scalar("plots/angle/theta_dot", st.theta_dot_rad_s);
        self.push_scalar("plots/position/x", st.x_m);
        self.push_scalar("plots/position/x_dot", st.x_dot_m_s);
        if let Some(e) = s.estimate {
            self.push_scalar("plots/angle/theta_est", e.theta_rad as f64);
            self.push_scalar("plots/angle/theta_dot_est", e.theta_dot_rad_s as f64);
            self.push_scalar("plots/position/x_est", e.x_m as f64);
            self.push_scalar("plots/position/x_dot_est", e.x_dot_m_s as f64);
        }
        self.push_scalar("plots/force/force", s.force_n);
        self.push_scalar("plots/force/duty", s.duty as f64);
        self.push_scalar("plots/motor/current", s.current_a);
        self.push_scalar("plots/motor/voltage", s.voltage_v);
        self.push_scalar("plots/encoders/cart_counts", s.cart_counts as f64);
        self.push_scalar("plots/encoders/pendulum_counts", s.pendulum_counts as f64);
        let energy = st.theta_dot_rad_s * st.theta_dot_rad_s * self.energy_per_rate_sq + 1.0 + st.theta_rad.cos();
        self.push_scalar("plots/energy/energy", energy);
        if let Some(t) = self.energy_target {
            self.push_scalar("plots/energy/target", t);
        }
        self.push_scalar("plots/mode", mode_code(twin::output::mode_name(s)));
        if self.cols.t.len() >= FLUSH_ROWS
            && let Err(e) = self.flush_columns()
        {
            self.error = Some(e);
        }
    }

    /// The firmware's own telemetry (PIL), on its own entities beside the
    /// twin's signals, at each record's sample time.
    fn firmware_record(&mut self, t_s: f64, r: &controllers::telemetry::Record) {
        if self.error.is_some() {
            return;
        }
        self.rec.set_duration_secs(TIMELINE, t_s);
        for (path, v) in [
            ("firmware/step_cycles", r.step_cycles as f64),
            ("firmware/duty", r.duty as f64),
            ("firmware/cart_counts", r.cart_counts as f64),
            ("firmware/pendulum_counts", r.pendulum_counts as f64),
        ] {
            if let Err(e) = self.rec.log(path, &crate::rr::Scalars::single(v)) {
                self.error = Some(err(e));
                return;
            }
        }
    }

    fn event(&mut self, e: &SimEvent) {
        if self.error.is_some() {
            return;
        }
        let level = if e.is_kill() { crate::rr::TextLogLevel::WARN } else { crate::rr::TextLogLevel::INFO };
        self.rec.set_duration_secs(TIMELINE, e.t_s);
        if let Err(e) = self.rec.log("events", &crate::rr::TextLog::new(e.to_string()).with_level(level)) {
            self.error = Some(err(e));
        }
    }
}
