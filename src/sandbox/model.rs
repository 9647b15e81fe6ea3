//! The sandbox's immutable model, compiled once from a scene: the wing's formulation, the
//! contact law, the stroke plane and the root's kinematics, the step sizes, and what the
//! obstacles are (as MuJoCo's mjModel: nothing here changes while a run goes on).

use super::contact::ContactLaw;
use super::scene::{FlightKind, KinematicsKind, Scene};
use super::units::*;
use super::wing::{formulation_of, RootPose, StrokePlane};
use super::world::WorldModel;
use crate::error::{Error, Result};
use crate::fe::{Deflection, Formulation, WingParams};
use rapier3d_f64::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The immutable set-up of a sandbox.
#[derive(Debug)]
pub struct SandboxModel {
    pub scene: Scene,
    pub wing: WingParams,
    pub deflection: Deflection,
    /// The FE wing's formulation (its state is the data's).
    pub form: Box<dyn Formulation>,
    pub law: ContactLaw,
    pub plane: StrokePlane,
    /// Vein radius and membrane chord of the proxies [mm].
    pub radius_mm: f64,
    pub chord_mm: f64,
    /// Contacts within this distance [mm] enter the FE substep (0: touching only).
    pub margin_mm: f64,
    pub h_fe: f64,
    pub n_sub: usize,
    /// What the Rapier side is made of.
    pub world: Arc<WorldModel>,
}

/// The free body's rotation about the stroke axis: the angle at the start of the coupled step,
/// the angular velocity held over it and the angular acceleration of the last step; and, in
/// free flight, its displacement [m] at the start of the step and velocity [m/s] held over it.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct BodyRotation {
    pub angle: f64,
    pub omega: f64,
    pub alpha: f64,
    pub x_m: Vector,
    pub v_m_s: Vector,
}

impl SandboxModel {
    /// The model of `scene`: the wing, its formulation (time step `dt_s/fe_substeps`), the
    /// contact law (damping from restitution on one element's mass), the obstacles; refuses a
    /// step the explicit side of the coupling cannot take.
    pub fn compile(scene: Scene) -> Result<Self> {
        let wing = scene.wing_params()?;
        let src = scene.source.clone();
        let deflection = scene.deflection(&wing);
        let n_sub = scene.time.fe_substeps;
        let h_fe = scene.time.dt_s / n_sub as f64;
        let plane = StrokePlane::new(
            scene.body.root_position_m,
            scene.kinematics.stroke_axis,
            scene.wing.span_direction_at_zero,
        );
        let form = formulation_of(
            &wing,
            scene.wing.case,
            scene.wing.damping_ratio,
            deflection,
            h_fe,
            scene.record.energy,
            &scene.time,
        )
        .map_err(|e| e.within(&src, None))?;
        let contact = scene.contact_spec();
        // the contact acts on the vein locally: its mass is one element's, ρA·ℓ_e
        let k = contact.normal_stiffness_n_per_m;
        let m_el = form.mesh().min_element_mass_kg();
        // damping from restitution: ζ = −ln e / √(π² + ln² e) on that mass
        let c = match (contact.normal_damping_ns_per_m, contact.restitution) {
            (Some(c), _) => c,
            (None, Some(e)) => {
                let l = e.ln();
                2.0 * (-l / (std::f64::consts::PI.powi(2) + l * l).sqrt()) * (k * m_el).sqrt()
            }
            (None, None) => 0.0,
        };
        if form.info().explicit_loads {
            let h_max = stable_step(m_el, k, c);
            if h_fe > h_max {
                return Err(Error::invalid(
                    &src,
                    "time.dt_s",
                    format!(
                        "the FE step dt_s/fe_substeps = {h_fe:.3e} s is too large for contact.normal_stiffness_n_per_m = {k} with the {} wing (explicit contact): the largest stable FE step is {:.3e} s (dt_s <= {:.3e} s with {n_sub} substeps)",
                        deflection.name(),
                        floor_4(h_max),
                        floor_4(h_max * n_sub as f64)
                    ),
                ));
            }
        }
        let world = Arc::new(WorldModel::from_scene(&scene, scene.activity.enabled)?);
        let m_obst = world
            .obstacles
            .iter()
            .map(|o| o.min_mass_kg)
            .fold(f64::INFINITY, f64::min);
        let dt_max = stable_step(m_obst, k, c);
        if scene.time.dt_s > dt_max {
            return Err(Error::invalid(
                &src,
                "time.dt_s",
                format!("{} s is too large for contact.normal_stiffness_n_per_m = {k} on the lightest obstacle body ({m_obst:.3e} kg): the largest stable step is {:.3e} s", scene.time.dt_s, floor_4(dt_max)),
            ));
        }
        let radius_mm = m_to_mm(wing.min_diameter_m() / 2.0);
        Ok(SandboxModel {
            law: ContactLaw {
                stiffness_n_per_m: k,
                damping_ns_per_m: c,
                friction: contact.friction,
                slip_velocity_m_s: 1e-3,
            },
            plane,
            radius_mm,
            chord_mm: m_to_mm(scene.wing.membrane_chord_m),
            margin_mm: form.info().contact_margin_frac * radius_mm,
            h_fe,
            n_sub,
            deflection,
            form,
            wing,
            world,
            scene,
        })
    }

    /// The root's pose at t in a coupled step that began at t_step: the stroke plus the body's
    /// rotation, which turns at the body's angular velocity over the step.
    pub fn root_pose(&self, body: &BodyRotation, t_step: f64, t: f64) -> RootPose {
        let (a, r, acc) = stroke(&self.scene, t);
        let (offset_m, velocity_m_s) = match &self.scene.flight {
            None => (Vector::ZERO, Vector::ZERO),
            Some(f) if f.kind == FlightKind::Free => {
                (body.x_m + body.v_m_s * (t - t_step), body.v_m_s)
            }
            Some(f) => {
                let (x, v) = f.prescribed(t);
                (Vector::new(x[0], x[1], x[2]), Vector::new(v[0], v[1], v[2]))
            }
        };
        RootPose {
            angle: a + body.angle + body.omega * (t - t_step),
            rate: r + body.omega,
            acc: acc + body.alpha,
            offset_m,
            velocity_m_s,
        }
    }

    /// Mass of the lightest obstacle body [kg] (∞ without movable obstacles).
    pub fn lightest_obstacle_kg(&self) -> f64 {
        self.world
            .obstacles
            .iter()
            .map(|o| o.min_mass_kg)
            .fold(f64::INFINITY, f64::min)
    }

    /// Largest stable coupled step for this contact law.
    pub fn stable_dt_s(&self) -> f64 {
        let (k, c) = (self.law.stiffness_n_per_m, self.law.damping_ns_per_m);
        let obstacle_side = stable_step(self.lightest_obstacle_kg(), k, c);
        if self.form.info().explicit_loads {
            let m_el = self.form.mesh().min_element_mass_kg();
            (stable_step(m_el, k, c) * self.n_sub as f64).min(obstacle_side)
        } else {
            obstacle_side
        }
    }

    /// Number of coupled steps of the scene's duration.
    pub fn total_steps(&self) -> usize {
        (self.scene.duration_s() / self.scene.time.dt_s).round() as usize
    }

    /// Whether the body turns under the wing's reaction (body.kind = "free").
    pub fn body_is_free(&self) -> bool {
        self.scene.body.kind == super::scene::BodyKind::Free
    }

    /// Whether the body's translation is integrated (flight.kind = "free").
    pub fn flies_free(&self) -> bool {
        self.scene
            .flight
            .as_ref()
            .is_some_and(|f| f.kind == FlightKind::Free)
    }
}

/// Root angle about the stroke axis [rad], rate and acceleration at t.
pub fn stroke(scene: &Scene, t: f64) -> (f64, f64, f64) {
    let k = &scene.kinematics;
    match k.kind {
        KinematicsKind::Sinusoidal => {
            let w = 2.0 * std::f64::consts::PI * k.frequency_hz;
            let a = k.amplitude_deg.to_radians();
            let arg = w * t + k.phase_deg.to_radians();
            (
                a * arg.sin() + k.offset_deg.to_radians(),
                a * w * arg.cos(),
                -a * w * w * arg.sin(),
            )
        }
        KinematicsKind::ConstantRate => (
            k.start_angle_deg.to_radians() + k.rate_rad_per_s * t,
            k.rate_rad_per_s,
            0.0,
        ),
        KinematicsKind::Fixed => (k.start_angle_deg.to_radians(), 0.0, 0.0),
        KinematicsKind::Table => match scene.stroke_table.as_ref() {
            Some(table) => table.at(t),
            None => (0.0, 0.0, 0.0),
        },
        KinematicsKind::Ramp => crate::util::ramp(
            k.start_angle_deg.to_radians(),
            k.rate_rad_per_s,
            k.ramp_s,
            t,
        ),
    }
}

/// x rounded down to 4 significant digits (a bound quoted in a message is then accepted).
pub fn floor_4(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let e = 10f64.powi(x.log10().floor() as i32 - 3);
    let y = (x / e).floor() * e;
    if y > x {
        // round-off of the product
        y - e
    } else {
        y
    }
}

/// Largest step for an explicitly integrated spring–damper (k, c) on mass m:
/// h·ω ≤ 2(√(1+ζ²) − ζ), ω = √(k/m), ζ = c/(2√(km)), with a safety factor ½.
pub fn stable_step(m: f64, k: f64, c: f64) -> f64 {
    if !m.is_finite() {
        return f64::INFINITY;
    }
    let w = (k / m).sqrt();
    let z = c / (2.0 * (k * m).sqrt());
    0.5 * 2.0 * ((1.0 + z * z).sqrt() - z) / w
}
