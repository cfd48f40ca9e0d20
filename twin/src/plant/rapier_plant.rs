//! The twin's plant: the rig as a rapier2d (f64) multibody.
//!
//! A fixed rail body is the multibody's root; the cart hangs on it by a
//! prismatic joint along +x with the travel as joint limits (the hard end
//! stops); the pendulum hangs on the cart by a revolute joint at the pivot.
//! Reduced coordinates: the joints hold exactly, and the two generalised
//! coordinates are the cart's x and the hinge angle, which with the frames
//! below is the project's θ directly.
//!
//! Frames (those of `model::geometry`): the world's origin is the track
//! centre, y up; the cart body's origin is the cart joint; the pendulum
//! body's origin is the pivot with its centre of mass on +y at θ = 0 and the
//! body rotating counter-clockwise as θ grows (the bob moves toward −x).
//!
//! Everything comes from the [`Rig`]: masses, centre-of-mass distance,
//! inertia (as additional mass properties; colliders carry no mass), pivot
//! position, travel, friction and damping, and the collision shapes. The
//! colliders are in collision groups that interact with nothing: they exist
//! for geometry and queries, the dynamics see only the joints.

use model::dynamics::{self, PlantParams, State};
use model::geometry::{Shape2, ShapeKind};
use model::Rig;
use rapier2d_f64::prelude::*;

use super::{Plant, PlantInput};

/// Default rapier step, s. With [`DEFAULT_SOLVER_ITERATIONS`] it gives an
/// effective integration step of 0.25 ms; docs/fidelity.md (table, row
/// "1 ms, 4 iterations"): closed-loop LQR 9.2e-5 rad, free swing from 30°
/// off hanging 2.6e-3 rad over 10 s, ≈2e5 physics steps/s.
pub const DEFAULT_PHYSICS_DT_S: f64 = 0.001;
/// Default rapier solver iterations per step. Each iteration is a substep of
/// the multibody's first-order integration, so errors scale with
/// physics dt / iterations; 8 would halve them at ≈0.55× the speed.
pub const DEFAULT_SOLVER_ITERATIONS: usize = 4;

/// How the rapier world is set up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOptions {
    /// Coulomb + viscous belt friction on the cart and the pivot's damping and
    /// dry friction, from the rig, when true; no friction at all when false.
    pub friction: bool,
    /// Mass added to the cart's coordinate (rapier's per-DoF armature), kg:
    /// the motor's rotor inertia reflected through gear and pulley. The
    /// actuator supplies it (`Rig::actuator_model().reflected_inertia_kg`);
    /// 0 for an ideal force input.
    pub extra_cart_mass_kg: f64,
    /// The longest rapier step, s: `Plant::step(dt)` runs ⌈dt / physics_dt_s⌉
    /// equal rapier steps.
    pub physics_dt_s: f64,
    /// rapier's `num_solver_iterations`: each iteration is one substep of the
    /// multibody integration (first-order), so this divides the error.
    pub solver_iterations: usize,
    /// State values below this magnitude are flushed to exactly 0 after each
    /// step (0 disables): keeps a settled loop out of subnormal floats.
    pub flush_below: f64,
}

/// The defaults: friction on, no extra cart mass (the actuator adds it),
/// [`DEFAULT_PHYSICS_DT_S`] with [`DEFAULT_SOLVER_ITERATIONS`] iterations:
/// the cheapest effective step in docs/fidelity.md that keeps the
/// closed-loop LQR run within 1e-4 rad of the RK4 reference and the 10 s
/// free swing about hanging within 1e-2 rad (twin/tests/plant_fidelity.rs
/// recomputes both; measured on the seed rig).
impl Default for PlantOptions {
    fn default() -> PlantOptions {
        PlantOptions {
            friction: true,
            extra_cart_mass_kg: 0.0,
            physics_dt_s: DEFAULT_PHYSICS_DT_S,
            solver_iterations: DEFAULT_SOLVER_ITERATIONS,
            flush_below: super::analytic_plant::FLUSH_BELOW,
        }
    }
}

impl PlantOptions {
    /// The same without friction (an ideal cart and hinge).
    pub fn frictionless(mut self) -> PlantOptions {
        self.friction = false;
        self
    }
}

/// Collision groups: the rail and stops, the cart, the pendulum. Every
/// collider filters nothing, so rapier builds no contact pair.
pub const GROUP_FIXED: Group = Group::GROUP_1;
pub const GROUP_CART: Group = Group::GROUP_2;
pub const GROUP_PENDULUM: Group = Group::GROUP_3;

/// The rig as a rapier2d multibody world.
pub struct RapierPlant {
    world: PhysicsWorld,
    rail: RigidBodyHandle,
    cart: RigidBodyHandle,
    pendulum: RigidBodyHandle,
    /// The pendulum joint's handle (a multibody joint handle is its child's).
    pendulum_joint: MultibodyJointHandle,
    cart_colliders: Vec<ColliderHandle>,
    options: PlantOptions,
    params: PlantParams,
    travel_half_m: f64,
    /// Generalised-coordinate indices of the cart and the hinge.
    cart_dof: usize,
    hinge_dof: usize,
    pendulum_link: usize,
    cart_link: usize,
}

fn collider_for(shape: &Shape2, group: Group) -> ColliderBuilder {
    let b = match shape.kind {
        ShapeKind::Rect { half_x_m, half_y_m } => ColliderBuilder::cuboid(half_x_m, half_y_m),
        ShapeKind::Circle { radius_m } => ColliderBuilder::ball(radius_m),
        ShapeKind::Capsule { half_length_m, radius_m } => ColliderBuilder::capsule_x(half_length_m, radius_m),
    };
    b.position(Pose::new(Vector::new(shape.x_m, shape.y_m), shape.angle_rad))
        .density(0.0)
        .collision_groups(InteractionGroups::new(group, Group::NONE, InteractionTestMode::And))
        .solver_groups(InteractionGroups::new(group, Group::NONE, InteractionTestMode::And))
}

impl RapierPlant {
    /// Build the world for `rig`. The state starts at rest, upright, centred.
    pub fn new(rig: &Rig, options: PlantOptions) -> RapierPlant {
        assert!(options.physics_dt_s > 0.0 && options.physics_dt_s.is_finite(), "physics_dt_s must be positive, got {}", options.physics_dt_s);
        assert!(options.solver_iterations >= 1, "solver_iterations must be at least 1");
        assert!(options.extra_cart_mass_kg >= 0.0, "extra_cart_mass_kg must be ≥ 0, got {}", options.extra_cart_mass_kg);
        let mech = &rig.mechanics;
        let mut params = rig.plant();
        if !options.friction {
            params = params.frictionless();
        }
        let travel = mech.travel_half_m;

        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, -rig.gravity_m_s2);
        world.integration_parameters.num_solver_iterations = options.solver_iterations;
        world.integration_parameters.dt = options.physics_dt_s;
        // No speed cap on the multibody (default 400 m/s is harmless, but the
        // twin should not depend on it).
        world.integration_parameters.normalized_max_linear_velocity = Real::MAX;

        let rail = world.insert_body(RigidBodyBuilder::fixed());
        for s in &mech.geometry.fixed_collision {
            world.insert_collider(collider_for(s, GROUP_FIXED), Some(rail));
        }

        // The cart cannot rotate (the prismatic joint locks it), so its
        // rotational inertia never enters the dynamics; 0 means "none" here.
        let cart = world.insert_body(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .additional_mass_properties(MassProperties::new(Vector::ZERO, params.cart_mass_kg, 0.0)),
        );
        let mut cart_colliders = Vec::new();
        for s in &mech.geometry.cart_collision {
            cart_colliders.push(world.insert_collider(collider_for(s, GROUP_CART), Some(cart)));
        }

        let l = params.com_distance_m;
        let pivot = Vector::new(mech.pivot_in_cart_m[0], mech.pivot_in_cart_m[1]);
        let pendulum = world.insert_body(
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .translation(pivot)
                .additional_mass_properties(MassProperties::new(Vector::new(0.0, l), params.pendulum_mass_kg, params.inertia_com_kg_m2)),
        );
        for s in &mech.geometry.pendulum_collision {
            world.insert_collider(collider_for(s, GROUP_PENDULUM), Some(pendulum));
        }

        let slider = PrismaticJointBuilder::new(Vector::X)
            .local_anchor1(Vector::ZERO)
            .local_anchor2(Vector::ZERO)
            .limits([-travel, travel])
            .contacts_enabled(false);
        world.insert_multibody_joint(rail, cart, slider).expect("the cart's prismatic joint");
        let hinge = RevoluteJointBuilder::new().local_anchor1(pivot).local_anchor2(Vector::ZERO).contacts_enabled(false);
        let pendulum_joint = world.insert_multibody_joint(cart, pendulum, hinge).expect("the pendulum's revolute joint");

        let mut plant = RapierPlant {
            world,
            rail,
            cart,
            pendulum,
            pendulum_joint,
            cart_colliders,
            options,
            params,
            travel_half_m: travel,
            cart_dof: 0,
            hinge_dof: 1,
            pendulum_link: 0,
            cart_link: 0,
        };
        plant.finish_setup(&options, &params);
        // A step of zero length applies the pending changes (the bodies' mass
        // properties from the additional ones) without moving anything.
        plant.world.integration_parameters.dt = 0.0;
        plant.world.step();
        plant.world.integration_parameters.dt = options.physics_dt_s;
        plant
    }

    /// Resolve the root (the fixed rail drops the multibody's free root
    /// DoFs), then set damping, dry friction and armature per DoF.
    fn finish_setup(&mut self, options: &PlantOptions, params: &PlantParams) {
        let w = &mut self.world;
        let (mb, pend_link) = w.multibody_joints.get_mut(self.pendulum_joint).expect("the multibody");
        mb.forward_kinematics(&w.bodies, true);
        assert_eq!(mb.ndofs(), 2, "expected a 2-DoF multibody (cart x, hinge θ)");
        let cart_link = mb.link(pend_link).and_then(|l| l.parent_id()).expect("the cart link");
        let cart_dof = mb.link(cart_link).expect("cart link").assembly_id();
        let hinge_dof = mb.link(pend_link).expect("pendulum link").assembly_id();
        // rapier puts 0.1 of damping on every angular DoF by default: replace
        // it with what the model says.
        mb.damping_mut().fill(0.0);
        mb.frictions_mut().fill(0.0);
        mb.armature_mut().fill(0.0);
        mb.damping_mut()[cart_dof] = params.cart_viscous_n_s_m;
        mb.damping_mut()[hinge_dof] = params.pivot_damping_n_m_s_rad;
        mb.frictions_mut()[cart_dof] = params.cart_coulomb_n;
        mb.frictions_mut()[hinge_dof] = params.pivot_coulomb_n_m;
        mb.armature_mut()[cart_dof] = options.extra_cart_mass_kg;
        mb.update_rigid_bodies(&mut w.bodies, true);
        self.cart_dof = cart_dof;
        self.hinge_dof = hinge_dof;
        self.pendulum_link = pend_link;
        self.cart_link = cart_link;
    }

    pub fn options(&self) -> &PlantOptions {
        &self.options
    }

    /// The parameters the world was built with (frictionless when
    /// `options.friction` is false); the cart mass excludes the armature.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    pub fn travel_half_m(&self) -> f64 {
        self.travel_half_m
    }

    /// The cart's position from the track centre, m.
    pub fn cart_x_m(&self) -> f64 {
        self.world.bodies[self.cart].translation().x
    }

    /// The rapier world (read-only): bodies, colliders, query pipeline.
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }

    pub fn rail_body(&self) -> RigidBodyHandle {
        self.rail
    }
    pub fn cart_body(&self) -> RigidBodyHandle {
        self.cart
    }
    pub fn pendulum_body(&self) -> RigidBodyHandle {
        self.pendulum
    }

    /// The cart's collision shapes with their world poses, for a limit-switch
    /// query with parry2d.
    pub fn cart_shapes(&self) -> Vec<(SharedShape, Pose)> {
        // A collider's stored pose follows its body after a step; compose it
        // from the body pose so it is current right after `set_state` too.
        let body = *self.world.bodies[self.cart].position();
        self.cart_colliders
            .iter()
            .map(|h| {
                let c = &self.world.colliders[*h];
                let local = c.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY);
                (c.shared_shape().clone(), body * local)
            })
            .collect()
    }

    /// Mechanical energy of the current state under the rig's parameters, J
    /// (the armature's kinetic energy not included).
    pub fn energy_j(&self) -> f64 {
        dynamics::energy_j(&self.params, &self.state())
    }

    fn multibody(&self) -> &Multibody {
        self.world.multibody_joints.get(self.pendulum_joint).expect("the multibody").0
    }

    /// The joint-space mass matrix Σ Jᵀ·diag(m, m, I)·J + armature from
    /// rapier's own body jacobians (at the COMs) and mass properties.
    fn mass_matrix(&self) -> [[f64; 2]; 2] {
        let mb = self.multibody();
        let mut m = [[0.0; 2]; 2];
        let dofs = [self.cart_dof, self.hinge_dof];
        for link_id in [self.cart_link, self.pendulum_link] {
            let link = mb.link(link_id).expect("link");
            let rb = &self.world.bodies[link.rigid_body_handle()];
            let mass = rb.mass();
            let inertia = rb.mass_properties().effective_angular_inertia();
            let j = mb.body_jacobian(link_id);
            for (a, &da) in dofs.iter().enumerate() {
                for (b, &db) in dofs.iter().enumerate() {
                    m[a][b] += mass * (j[(0, da)] * j[(0, db)] + j[(1, da)] * j[(1, db)]) + inertia * j[(2, da)] * j[(2, db)];
                }
            }
        }
        let arm = mb.armature();
        m[0][0] += arm[self.cart_dof];
        m[1][1] += arm[self.hinge_dof];
        m
    }

    /// Put the generalised coordinates and velocities, then update the bodies.
    fn write_state(&mut self, q: [f64; 2], v: [f64; 2]) {
        let (cart_dof, hinge_dof) = (self.cart_dof, self.hinge_dof);
        let (cart_link, pend_link) = (self.cart_link, self.pendulum_link);
        let w = &mut self.world;
        let (mb, _) = w.multibody_joints.get_mut(self.pendulum_joint).expect("the multibody");
        let cur_x = mb.link(cart_link).expect("cart link").joint().coords()[0];
        let cur_th = mb.link(pend_link).expect("pendulum link").joint().coords()[2];
        let mut disp = [0.0; 2];
        disp[cart_dof] = q[0] - cur_x;
        disp[hinge_dof] = q[1] - cur_th;
        mb.apply_displacements(&disp);
        {
            let mut vel = mb.generalized_velocity_mut();
            vel[cart_dof] = v[0];
            vel[hinge_dof] = v[1];
        }
        mb.forward_kinematics(&w.bodies, false);
        mb.update_rigid_bodies(&mut w.bodies, true);
    }

    fn read_coords(&self) -> ([f64; 2], [f64; 2]) {
        let mb = self.multibody();
        let x = mb.link(self.cart_link).expect("cart link").joint().coords()[0];
        let th = mb.link(self.pendulum_link).expect("pendulum link").joint().coords()[2];
        let v = mb.generalized_velocity();
        ([x, th], [v[self.cart_dof], v[self.hinge_dof]])
    }
}

impl Plant for RapierPlant {
    /// θ is rapier's hinge coordinate, which it integrates without wrapping
    /// (continuous across ±π); x is the prismatic coordinate.
    fn state(&self) -> State {
        let (q, v) = self.read_coords();
        State { theta_rad: q[1], theta_dot_rad_s: v[1], x_m: q[0], x_dot_m_s: v[0] }
    }

    fn set_state(&mut self, s: &State) {
        let x = s.x_m.clamp(-self.travel_half_m, self.travel_half_m);
        self.write_state([x, s.theta_rad], [s.x_dot_m_s, s.theta_dot_rad_s]);
    }

    fn step(&mut self, input: &PlantInput, dt_s: f64) {
        if !(dt_s > 0.0) {
            return;
        }
        let n = (dt_s / self.options.physics_dt_s - 1e-9).ceil().max(1.0) as usize;
        self.world.integration_parameters.dt = dt_s / n as f64;
        let force = input.cart_force_n + input.cart_disturbance_n;
        {
            let cart = &mut self.world.bodies[self.cart];
            cart.reset_forces(false);
            cart.add_force(Vector::new(force, 0.0), false);
        }
        {
            // θ grows counter-clockwise in the plane (bob toward −x), as
            // rapier's positive torque turns.
            let pendulum = &mut self.world.bodies[self.pendulum];
            pendulum.reset_torques(false);
            pendulum.add_torque(input.pendulum_torque_n_m, false);
        }
        for _ in 0..n {
            self.world.step();
        }
        let eps = self.options.flush_below;
        if eps > 0.0 {
            let (q, v) = self.read_coords();
            let tiny = |a: f64| a != 0.0 && a.abs() < eps;
            if q.iter().chain(v.iter()).any(|&a| tiny(a)) {
                let f = |a: f64| if a.abs() < eps { 0.0 } else { a };
                self.write_state([f(q[0]), f(q[1])], [f(v[0]), f(v[1])]);
            }
        }
    }

    /// The impulse p along +x at the pendulum's COM: Δq̇ = M⁻¹·Jᵀ·p with J
    /// the COM's horizontal row of rapier's body jacobian.
    fn apply_pendulum_impulse(&mut self, impulse_n_s: f64) {
        let m = self.mass_matrix();
        let j = self.multibody().body_jacobian(self.pendulum_link);
        let g = [j[(0, self.cart_dof)] * impulse_n_s, j[(0, self.hinge_dof)] * impulse_n_s];
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        let dv = [(m[1][1] * g[0] - m[0][1] * g[1]) / det, (m[0][0] * g[1] - m[1][0] * g[0]) / det];
        let (q, v) = self.read_coords();
        self.write_state(q, [v[0] + dv[0], v[1] + dv[1]]);
    }
}
