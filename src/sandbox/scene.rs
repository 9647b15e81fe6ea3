//! Scene files (TOML): the wing, the insect body, root kinematics, obstacles (stems, leaves,
//! fixed shapes), the contact law, time stepping and recording. Every field carries its SI
//! unit in its name; unknown fields are refused; every value is checked on load and errors
//! name the file and the field. Schema: docs §5.1.

use crate::error::{within, Error, Result};
use crate::fe::line_contact::LineLaw;
use crate::fe::{WingCase, WingParams};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub name: String,
    pub wing: WingSpec,
    #[serde(default)]
    pub body: BodySpec,
    pub kinematics: Kinematics,
    #[serde(default, rename = "stem")]
    pub stems: Vec<StemSpec>,
    /// Stems at positions drawn from a seeded generator, appended after `stem`.
    #[serde(default)]
    pub random_stems: Option<RandomStems>,
    /// A procedural meadow; its stems (`meadow_stems`, made on load) come after every other
    /// obstacle and have no time-series columns.
    #[serde(default)]
    pub meadow: Option<super::meadow::MeadowSpec>,
    #[serde(skip)]
    pub meadow_stems: Vec<StemSpec>,
    /// Dormant stems and sleeping bodies (see `world.rs`).
    #[serde(default)]
    pub activity: ActivitySpec,
    /// The body's translation through the scene (none: the root stays where it is).
    #[serde(default)]
    pub flight: Option<FlightSpec>,
    #[serde(default, rename = "leaf")]
    pub leaves: Vec<LeafSpec>,
    #[serde(default, rename = "shape")]
    pub shapes: Vec<ShapeSpec>,
    /// The contact law (needed only when there are obstacles).
    #[serde(default)]
    pub contact: Option<ContactSpec>,
    pub time: TimeSpec,
    #[serde(default)]
    pub record: RecordSpec,
    /// Directory of the scene file (wing files are read relative to it).
    #[serde(skip)]
    pub dir: PathBuf,
    #[serde(skip)]
    pub source: String,
    /// The scene's text as read, and its file when it came from one.
    #[serde(skip)]
    pub text: String,
    #[serde(skip)]
    pub file: Option<PathBuf>,
    /// The `table` kinematics, read on load.
    #[serde(skip)]
    pub stroke_table: Option<std::sync::Arc<super::kinematics::CubicSpline>>,
    /// The `stroke-3d` kinematics' table, read on load.
    #[serde(skip)]
    pub stroke_table_3d: Option<std::sync::Arc<super::kinematics::StrokeTable3d>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WingSpec {
    /// Built-in wing (default `yellowjacket-dried`), or `file`.
    pub preset: Option<String>,
    /// A wing TOML file, relative to the scene file.
    pub file: Option<PathBuf>,
    #[serde(default = "default_case")]
    pub case: WingCase,
    pub theta_c_deg: Option<f64>,
    pub elements: Option<usize>,
    /// Modal damping ratio on the first two modes (paper: 0.10).
    #[serde(default = "default_zeta")]
    pub damping_ratio: f64,
    /// Chord of the optional membrane plates behind the vein [m] (0: vein capsules only).
    #[serde(default)]
    pub membrane_chord_m: f64,
    /// Span direction at zero stroke angle (perpendicular to the stroke axis).
    #[serde(default = "default_span_dir")]
    pub span_direction_at_zero: [f64; 3],
    /// Beam theory: `large` (co-rotational, the default for scenes) or `small` (the paper's);
    /// unset: the wing file's `deflection`, else `large`.
    pub deflection: Option<crate::fe::Deflection>,
}

fn default_case() -> WingCase {
    WingCase::Buckle
}
fn default_zeta() -> f64 {
    0.10
}
fn default_span_dir() -> [f64; 3] {
    [1.0, 0.0, 0.0]
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BodyKind {
    #[default]
    Fixed,
    /// Turns about the stroke axis under the wing's clamp moment (`inertia_kg_m2`).
    Free,
    /// A free rigid body in 3D (a Rapier body): the stroke plane is fixed to it, it takes the
    /// wing root's force and moment, and strikes report its Δω in the body frame (spatial
    /// wing only).
    Rigid,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    #[serde(default)]
    pub kind: BodyKind,
    /// Wing root position in the world [m].
    #[serde(default)]
    pub root_position_m: [f64; 3],
    /// Free body only: mass [kg] and rotational inertia about the stroke axis [kg m²].
    pub mass_kg: Option<f64>,
    pub inertia_kg_m2: Option<f64>,
    /// Rigid body: principal moments of inertia about the body axes at the centre of mass
    /// [kg m²] (roll, pitch, yaw axes).
    pub principal_inertia_kg_m2: Option<[f64; 3]>,
    /// Rigid body: the centre of mass in the world at t = 0 [m] (default: the wing root).
    pub centre_of_mass_m: Option<[f64; 3]>,
    /// Rigid body: the body axes in the world at t = 0, R = R_z(yaw)R_y(pitch)R_x(roll)
    /// [roll, pitch, yaw in degrees].
    #[serde(default)]
    pub orientation_deg: [f64; 3],
    /// Rigid body: velocity of the centre of mass at t = 0 (world) [m/s], and angular velocity
    /// (body axes) [rad/s].
    #[serde(default)]
    pub velocity_m_s: [f64; 3],
    #[serde(default)]
    pub angular_velocity_rad_s: [f64; 3],
    /// Rigid body: gravity on it (world) [m/s²]; 0 by default.
    #[serde(default)]
    pub gravity_m_s2: [f64; 3],
}

impl Default for BodySpec {
    fn default() -> Self {
        BodySpec {
            kind: BodyKind::Fixed,
            root_position_m: [0.0; 3],
            mass_kg: None,
            inertia_kg_m2: None,
            principal_inertia_kg_m2: None,
            centre_of_mass_m: None,
            orientation_deg: [0.0; 3],
            velocity_m_s: [0.0; 3],
            angular_velocity_rad_s: [0.0; 3],
            gravity_m_s2: [0.0; 3],
        }
    }
}

impl BodySpec {
    /// The rigid body's axes in the world at t = 0: R_z(yaw)R_y(pitch)R_x(roll).
    pub fn initial_axes(&self) -> [[f64; 3]; 3] {
        use crate::fe::rotation::{exp_so3, mat_mul};
        let [r, p, y] = self.orientation_deg.map(f64::to_radians);
        mat_mul(
            &exp_so3([0.0, 0.0, y]),
            &mat_mul(&exp_so3([0.0, p, 0.0]), &exp_so3([r, 0.0, 0.0])),
        )
    }

    /// The rigid body's centre of mass at t = 0 [m].
    pub fn initial_centre_of_mass_m(&self) -> [f64; 3] {
        self.centre_of_mass_m.unwrap_or(self.root_position_m)
    }

    /// The rigid body's arm from its centre of mass to the wing root at t = 0 (world) [m].
    pub fn root_arm_m(&self) -> [f64; 3] {
        let c = self.initial_centre_of_mass_m();
        std::array::from_fn(|k| self.root_position_m[k] - c[k])
    }

    /// `[body]` of kind "rigid": mass, inertia (a rigid body's: each moment at most the sum of
    /// the other two), pose and velocities within bounds; the planar body's fields refused.
    fn check_rigid(&self, src: &str, flight: bool) -> Result<()> {
        within(
            src,
            "body.mass_kg",
            self.mass_kg.unwrap_or(f64::NAN),
            1e-9,
            10.0,
        )?;
        let Some(i) = self.principal_inertia_kg_m2 else {
            return Err(Error::invalid(
                src,
                "body.principal_inertia_kg_m2",
                "a rigid body needs its principal moments of inertia [kg m^2] (three numbers)",
            ));
        };
        for v in i {
            within(src, "body.principal_inertia_kg_m2", v, 1e-20, 1e-2)?;
        }
        let sum: f64 = i.iter().sum();
        check(
            src,
            "body.principal_inertia_kg_m2",
            i.iter().all(|v| *v <= (sum - v) * (1.0 + 1e-9)),
            format!("{i:?} is no rigid body's: each principal moment must be at most the sum of the other two"),
        )?;
        check(
            src,
            "body.inertia_kg_m2",
            self.inertia_kg_m2.is_none(),
            "is the turning (\"free\") body's; a rigid body takes principal_inertia_kg_m2",
        )?;
        check(
            src,
            "flight",
            !flight,
            "a rigid body translates by itself under its forces: leave out [flight]",
        )?;
        if let Some(c) = &self.centre_of_mass_m {
            point_within(src, "body.centre_of_mass_m", c, MAX_COORD_M)?;
        }
        bounded3(
            src,
            "body.orientation_deg",
            &self.orientation_deg,
            360.0,
            "deg",
        )?;
        bounded3(src, "body.velocity_m_s", &self.velocity_m_s, 100.0, "m/s")?;
        let w = &self.angular_velocity_rad_s;
        bounded3(src, "body.angular_velocity_rad_s", w, 1e4, "rad/s")?;
        bounded3(src, "body.gravity_m_s2", &self.gravity_m_s2, 1e3, "m/s^2")
    }

    /// The rigid body's fields on a body of another kind are refused (never silently unused).
    fn check_not_rigid(&self, src: &str) -> Result<()> {
        let unused = [
            (
                "body.principal_inertia_kg_m2",
                self.principal_inertia_kg_m2.is_some(),
            ),
            ("body.centre_of_mass_m", self.centre_of_mass_m.is_some()),
            ("body.orientation_deg", self.orientation_deg != [0.0; 3]),
            ("body.velocity_m_s", self.velocity_m_s != [0.0; 3]),
            (
                "body.angular_velocity_rad_s",
                self.angular_velocity_rad_s != [0.0; 3],
            ),
            ("body.gravity_m_s2", self.gravity_m_s2 != [0.0; 3]),
        ];
        match unused.iter().find(|u| u.1) {
            Some((field, _)) => Err(Error::invalid(
                src,
                *field,
                "is a rigid body's field: set body.kind = \"rigid\"",
            )),
            None => Ok(()),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KinematicsKind {
    /// φ(t) = Φ sin(2πft + phase) + offset.
    Sinusoidal,
    /// φ(t) = start + ω t.
    ConstantRate,
    /// The root held at `start_angle_deg`.
    Fixed,
    /// Measured stroke angles: `file` (CSV `t_s,angle_rad`), interpolated C² (natural cubic).
    Table,
    /// Smooth spin-up to `rate_rad_per_s` over `ramp_s`, from `start_angle_deg`.
    Ramp,
    /// Stroke φ, deviation θ and pitch α (docs §5.13): harmonic series `stroke`, `deviation`,
    /// `pitch` at `frequency_hz`, or a one-wingbeat `file` (CSV
    /// `t_s,stroke_rad,deviation_rad,pitch_rad`) played periodically; in a stroke plane
    /// inclined by `stroke_plane_deg` and turned by `heading_deg`.
    #[serde(rename = "stroke-3d")]
    Stroke3d,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kinematics {
    pub kind: KinematicsKind,
    /// Stroke axis (world, normalised on load); positive φ turns the span by the right-hand rule.
    #[serde(default = "default_axis")]
    pub stroke_axis: [f64; 3],
    #[serde(default)]
    pub amplitude_deg: f64,
    #[serde(default)]
    pub frequency_hz: f64,
    #[serde(default)]
    pub phase_deg: f64,
    #[serde(default)]
    pub offset_deg: f64,
    #[serde(default)]
    pub rate_rad_per_s: f64,
    #[serde(default)]
    pub start_angle_deg: f64,
    /// `table`: the CSV file, relative to the scene file.
    #[serde(default)]
    pub file: Option<String>,
    /// `ramp`: the spin-up time T [s].
    #[serde(default)]
    pub ramp_s: f64,
    /// `stroke-3d`: the stroke φ, deviation θ and pitch α as harmonic series (absent: 0).
    #[serde(default)]
    pub stroke: Option<super::kinematics::HarmonicSeries>,
    #[serde(default)]
    pub deviation: Option<super::kinematics::HarmonicSeries>,
    #[serde(default)]
    pub pitch: Option<super::kinematics::HarmonicSeries>,
    /// `stroke-3d`: the stroke plane's inclination β [deg]: tipped about the mid-stroke span so
    /// that positive stroke descends (axis' = cos β·axis + sin β·(axis × span)).
    #[serde(default)]
    pub stroke_plane_deg: f64,
    /// `stroke-3d`: the stroke plane turned about the stroke axis [deg] (the body's heading),
    /// before it is inclined.
    #[serde(default)]
    pub heading_deg: f64,
}

fn default_axis() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StemSpec {
    /// Base point on the ground [m]; the stem grows along +y.
    pub base_m: [f64; 3],
    pub height_m: f64,
    pub radius_m: f64,
    pub youngs_modulus_pa: f64,
    pub density_kg_m3: f64,
    #[serde(default = "default_links")]
    pub links: usize,
    /// Damping ratio of the stem's first mode.
    #[serde(default = "default_stem_zeta")]
    pub damping_ratio: f64,
}

pub(crate) fn default_links() -> usize {
    10
}
pub(crate) fn default_stem_zeta() -> f64 {
    0.05
}

/// `count` stems at stroke angles and radii drawn uniformly (seeded, reproducible) from the
/// given ranges around the root, bases at `base_y_m`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomStems {
    pub count: usize,
    pub seed: u64,
    pub radial_min_m: f64,
    pub radial_max_m: f64,
    pub angle_min_deg: f64,
    pub angle_max_deg: f64,
    pub base_y_m: f64,
    pub height_m: f64,
    pub radius_m: f64,
    pub youngs_modulus_pa: f64,
    pub density_kg_m3: f64,
    #[serde(default = "default_links")]
    pub links: usize,
    #[serde(default = "default_stem_zeta")]
    pub damping_ratio: f64,
}

impl RandomStems {
    /// The stems, for a stroke about +y with the span along +x at zero angle.
    pub fn generate(&self, root: [f64; 3]) -> Vec<StemSpec> {
        let mut rng = crate::util::Stream::of(self.seed, 0, 0);
        let mut uniform = move || rng.uniform();
        (0..self.count)
            .map(|_| {
                let r = self.radial_min_m + (self.radial_max_m - self.radial_min_m) * uniform();
                let a = (self.angle_min_deg
                    + (self.angle_max_deg - self.angle_min_deg) * uniform())
                .to_radians();
                StemSpec {
                    base_m: [root[0] + r * a.cos(), self.base_y_m, root[2] - r * a.sin()],
                    height_m: self.height_m,
                    radius_m: self.radius_m,
                    youngs_modulus_pa: self.youngs_modulus_pa,
                    density_kg_m3: self.density_kg_m3,
                    links: self.links,
                    damping_ratio: self.damping_ratio,
                }
            })
            .collect()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FlightKind {
    /// x(t) = v t.
    ConstantVelocity,
    /// x(t) linear between the rows of (table_t_s, table_position_m), held after the last.
    Table,
    /// Integrated by Rapier under the wing's reaction force (and the cruise control).
    Free,
}

/// `[flight]`: the root's displacement x(t) from `body.root_position_m` [m]; the stroke plane,
/// the root and the wing move with it. The wing is treated as massless for the body's
/// translation: its inertial load from the body's acceleration (ρA·a, a ≈ F/m_body) is not
/// applied to the FE wing.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightSpec {
    pub kind: FlightKind,
    /// Constant-velocity: the velocity; free: the initial velocity [m/s].
    #[serde(default)]
    pub velocity_m_s: [f64; 3],
    #[serde(default)]
    pub table_t_s: Vec<f64>,
    #[serde(default)]
    pub table_position_m: Vec<[f64; 3]>,
    /// Free: the body's mass [kg].
    pub mass_kg: Option<f64>,
    /// Free: thrust − drag = m (v_set − v·d) / τ along d = the initial velocity's direction,
    /// which keeps the speed at v_set; absent: no thrust and no drag.
    pub cruise_speed_m_s: Option<f64>,
    #[serde(default = "default_cruise_tau")]
    pub speed_time_constant_s: f64,
}

fn default_cruise_tau() -> f64 {
    5e-3
}

impl FlightSpec {
    /// Prescribed flights: the displacement [m] and velocity [m/s] at t.
    pub fn prescribed(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        match self.kind {
            FlightKind::ConstantVelocity | FlightKind::Free => {
                let v = self.velocity_m_s;
                ([v[0] * t, v[1] * t, v[2] * t], v)
            }
            FlightKind::Table => {
                let ts = &self.table_t_s;
                let ps = &self.table_position_m;
                let i = ts.partition_point(|&x| x <= t);
                if i == 0 {
                    return (ps[0], [0.0; 3]);
                }
                if i == ts.len() {
                    return (ps[ts.len() - 1], [0.0; 3]);
                }
                let (t0, t1) = (ts[i - 1], ts[i]);
                let a = (t - t0) / (t1 - t0);
                let mut x = [0.0; 3];
                let mut v = [0.0; 3];
                for k in 0..3 {
                    x[k] = ps[i - 1][k] + a * (ps[i][k] - ps[i - 1][k]);
                    v[k] = (ps[i][k] - ps[i - 1][k]) / (t1 - t0);
                }
                (x, v)
            }
        }
    }

    fn check(&self, src: &str, body_mass: Option<f64>) -> Result<()> {
        let f = |n: &str| format!("flight.{n}");
        for (k, v) in self.velocity_m_s.iter().enumerate() {
            within(src, &format!("flight.velocity_m_s[{k}]"), *v, -100.0, 100.0)?;
        }
        match self.kind {
            FlightKind::Table => {
                let n = self.table_t_s.len();
                check(
                    src,
                    &f("table_t_s"),
                    n >= 2,
                    "a table needs at least two rows",
                )?;
                check(
                    src,
                    &f("table_position_m"),
                    self.table_position_m.len() == n,
                    format!(
                        "needs as many rows as table_t_s ({n}), got {}",
                        self.table_position_m.len()
                    ),
                )?;
                count_within(src, &f("table_t_s"), n, 2, 1_000_000, false)?;
                for (i, t) in self.table_t_s.iter().enumerate() {
                    within(src, &format!("flight.table_t_s[{i}]"), *t, 0.0, 1e6)?;
                    if i > 0 {
                        check(
                            src,
                            &format!("flight.table_t_s[{i}]"),
                            *t > self.table_t_s[i - 1],
                            "times must increase",
                        )?;
                    }
                }
                for (i, p) in self.table_position_m.iter().enumerate() {
                    point_within(
                        src,
                        &format!("flight.table_position_m[{i}]"),
                        p,
                        MAX_COORD_M,
                    )?;
                }
            }
            FlightKind::Free => {
                let m = self.mass_kg.or(body_mass).ok_or_else(|| {
                    Error::invalid(
                        src,
                        "flight.mass_kg",
                        "a free flight needs the body's mass (flight.mass_kg or body.mass_kg)",
                    )
                })?;
                within(src, &f("mass_kg"), m, 1e-9, 10.0)?;
                if let Some(v) = self.cruise_speed_m_s {
                    within(src, &f("cruise_speed_m_s"), v, 0.0, 100.0)?;
                    let d = self.velocity_m_s;
                    check(
                        src,
                        &f("velocity_m_s"),
                        d.iter().any(|x| *x != 0.0),
                        "the cruise control keeps the speed along the initial velocity: give a non-zero velocity_m_s",
                    )?;
                }
                within(
                    src,
                    &f("speed_time_constant_s"),
                    self.speed_time_constant_s,
                    1e-6,
                    100.0,
                )?;
            }
            FlightKind::ConstantVelocity => {}
        }
        Ok(())
    }
}

/// `[activity]`: obstacles out of the wing's reach cost no solver step. A stem at rest starts
/// dormant (outside Rapier: its parameters and, once it has moved, its link poses) and is built
/// when the wing's swept box comes within `wake_margin_m`; an awake stem or leaf whose kinetic
/// energy has stayed below `sleep_energy_fraction` of its peak since it woke (and below
/// `SLEEP_ENERGY_FLOOR_J`) for a full period of its slowest mode (at least
/// `min_sleep_window_s`), and that is beyond twice the margin, goes dormant again at its pose.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActivitySpec {
    #[serde(default = "default_true")]
    pub enabled: bool,
    #[serde(default = "default_wake_margin")]
    pub wake_margin_m: f64,
    #[serde(default = "default_sleep_fraction")]
    pub sleep_energy_fraction: f64,
    #[serde(default = "default_sleep_window")]
    pub min_sleep_window_s: f64,
}

fn default_wake_margin() -> f64 {
    1e-3
}
fn default_sleep_fraction() -> f64 {
    1e-4
}
fn default_sleep_window() -> f64 {
    2e-3
}

impl Default for ActivitySpec {
    fn default() -> Self {
        ActivitySpec {
            enabled: true,
            wake_margin_m: default_wake_margin(),
            sleep_energy_fraction: default_sleep_fraction(),
            min_sleep_window_s: default_sleep_window(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeafSpec {
    /// Blade length (along its petiole direction), width and thickness [m].
    pub length_m: f64,
    pub width_m: f64,
    pub thickness_m: f64,
    pub density_kg_m3: f64,
    /// Blade tilt about the vertical, and its pitch from horizontal [deg].
    #[serde(default)]
    pub yaw_deg: f64,
    #[serde(default)]
    pub tilt_deg: f64,
    /// Attach to stem number `stem` (0-based) at `height_m`, or to the ground at `position_m`.
    pub stem: Option<usize>,
    pub height_m: Option<f64>,
    pub position_m: Option<[f64; 3]>,
    /// Petiole: bending stiffness [N m/rad] and damping [N m s/rad] of the joint at the blade's base.
    pub petiole_stiffness_nm_per_rad: f64,
    #[serde(default)]
    pub petiole_damping_nms_per_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    Cylinder,
    Capsule,
    Cuboid,
    Convex,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeSpec {
    pub kind: ShapeKind,
    pub position_m: [f64; 3],
    /// Rotation as a scaled axis [deg] (direction = axis, length = angle).
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    /// Cylinder and capsule: along local y.
    pub half_height_m: Option<f64>,
    pub radius_m: Option<f64>,
    pub half_extents_m: Option<[f64; 3]>,
    pub points_m: Option<Vec<[f64; 3]>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// The line law's stiffness k_l [N/m²]: force per unit length of vein per metre of
    /// penetration (default: the rigid design κ·EI/r⁴ of the vein, docs §2.6).
    #[serde(default)]
    pub normal_stiffness_n_per_m2: Option<f64>,
    /// Normal damping per unit length [N s/m²], or `restitution` (0 < e ≤ 1) to derive it
    /// (neither: none).
    #[serde(default)]
    pub normal_damping_ns_per_m2: Option<f64>,
    #[serde(default)]
    pub restitution: Option<f64>,
    /// The point law's fields of earlier versions, refused with what replaced them.
    #[serde(default)]
    pub normal_stiffness_n_per_m: Option<f64>,
    #[serde(default)]
    pub normal_damping_ns_per_m: Option<f64>,
    /// Coulomb friction coefficient.
    #[serde(default)]
    pub friction: f64,
    /// Separations from an obstacle shorter than this are one strike [s].
    #[serde(default = "default_strike_gap")]
    pub strike_gap_s: f64,
    /// Obstacles collide with one another through Rapier's contacts (a struck stem hitting a
    /// leaf or another stem); a stem and the leaves on it do not.
    #[serde(default = "default_true")]
    pub obstacles_collide: bool,
}

impl Default for ContactSpec {
    /// The law of a scene without obstacles (it never acts).
    fn default() -> Self {
        ContactSpec {
            normal_stiffness_n_per_m2: None,
            normal_damping_ns_per_m2: None,
            restitution: None,
            normal_stiffness_n_per_m: None,
            normal_damping_ns_per_m: None,
            friction: 0.0,
            strike_gap_s: default_strike_gap(),
            obstacles_collide: true,
        }
    }
}

impl ContactSpec {
    /// The line law on `wing` (docs §2.6): k_l as given or the rigid design; c_l as given, or
    /// from the restitution e on the vein's mass per length, c_l = 2ζ√(k_l ρA) with
    /// ζ = −ln e / √(π² + ln² e).
    pub fn law(&self, wing: &WingParams) -> LineLaw {
        let k = self
            .normal_stiffness_n_per_m2
            .unwrap_or_else(|| LineLaw::rigid_stiffness_of(wing));
        let c = match (self.normal_damping_ns_per_m2, self.restitution) {
            (Some(c), _) => c,
            (None, Some(e)) => {
                let l = e.ln();
                2.0 * (-l / (std::f64::consts::PI.powi(2) + l * l).sqrt())
                    * (k * wing.min_rho_a()).sqrt()
            }
            (None, None) => 0.0,
        };
        LineLaw {
            stiffness_n_per_m2: k,
            damping_ns_per_m2: c,
            friction: self.friction,
            slip_velocity_m_s: SLIP_VELOCITY_M_S,
            pull_off_n_per_m: 0.0,
        }
    }
}

/// Slip velocity of the scenes' regularised friction [m/s].
pub const SLIP_VELOCITY_M_S: f64 = 1e-3;

/// 0.1 ms: merges contact chatter and quick re-contacts within one strike, and keeps the
/// strikes of successive half-strokes (≥ 1/(2f) = 3.3 ms apart at 150 Hz) apart.
pub fn default_strike_gap() -> f64 {
    1.0e-4
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Coupled (Rapier) step [s].
    pub dt_s: f64,
    /// FE steps per coupled step.
    #[serde(default = "default_substeps")]
    pub fe_substeps: usize,
    pub duration_wingbeats: Option<f64>,
    pub duration_s: Option<f64>,
    /// Rapier solver iterations (TGS substeps) per step, at least: more where a stem chain is
    /// stiff (`world::rapier_substeps`).
    #[serde(default = "default_iterations")]
    pub solver_iterations: usize,
    /// Most parts a coupled step is divided into while a light obstacle is within reach of
    /// the wing (its side of the coupling explicit; docs §2.11); 1: never divided.
    #[serde(default = "default_max_divisions")]
    pub max_divisions: usize,
    /// Newton's tolerance of an implicit wing, on the residual relative to its largest force
    /// term.
    #[serde(default = "default_newton_tolerance")]
    pub newton_tolerance: f64,
    /// HHT-α of an implicit wing (0: the trapezoidal rule; numerical damping of the period-2
    /// oscillations that contacts start), in [0, 1/3].
    #[serde(default = "default_hht_alpha")]
    pub hht_alpha: f64,
    /// Lifts the size limits (FE substeps, stem links, stems, wing elements) for runs that
    /// really need them.
    #[serde(default)]
    pub allow_large: bool,
}

fn default_substeps() -> usize {
    2
}
fn default_iterations() -> usize {
    1
}
fn default_max_divisions() -> usize {
    super::model::MAX_DIVISIONS as usize
}
fn default_newton_tolerance() -> f64 {
    super::wing::SANDBOX_NEWTON_TOLERANCE
}
fn default_hht_alpha() -> f64 {
    super::wing::SANDBOX_HHT_ALPHA
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Record every n-th coupled step.
    #[serde(default = "default_every")]
    pub every: usize,
    /// Keep the FE energy ledger (one more mat-vec per FE step).
    #[serde(default = "default_true")]
    pub energy: bool,
    /// Most samples kept in memory for figures and the viewer (decimated by two beyond);
    /// a streamed time series (`run --out`) keeps every `every`-th step regardless.
    #[serde(default = "default_max_samples")]
    pub max_samples: usize,
    /// The first strikes that keep their force and moment histories (for `compare`); the
    /// others keep their values only.
    #[serde(default = "default_max_strike_histories")]
    pub max_strike_histories: usize,
}

fn default_max_strike_histories() -> usize {
    super::observe::MAX_HISTORY_STRIKES
}

fn default_max_samples() -> usize {
    super::observe::MAX_SAMPLES
}

fn default_true() -> bool {
    true
}

fn default_every() -> usize {
    10
}

impl Default for RecordSpec {
    fn default() -> Self {
        RecordSpec {
            every: default_every(),
            energy: true,
            max_samples: default_max_samples(),
            max_strike_histories: default_max_strike_histories(),
        }
    }
}

/// Size limits of an ordinary run (lifted by `time.allow_large`).
pub use crate::fe::params::MAX_ELEMENTS;
pub const MAX_LINKS: usize = 200;
/// `time.allow_large` lifts each size limit by this factor.
pub const LARGE_FACTOR: usize = 1000;
/// Most links of a meadow's stems even with `time.allow_large`.
pub const MAX_LINKS_LARGE: usize = MAX_LINKS * LARGE_FACTOR;
pub const MAX_STEMS: usize = 2000;
pub const MAX_SUBSTEPS: usize = 1000;
/// FE steps of a run (coupled steps × substeps): about an hour of the large wing.
pub const MAX_FE_STEPS: f64 = 1e8;
/// Bounds on the samples a run keeps (`record.max_samples`; 10⁶ ≈ 1.7 GB).
pub const MIN_SAMPLES: usize = 10;
pub const MAX_KEPT_SAMPLES: usize = 1_000_000;
/// Bound on `record.max_strike_histories` (each history up to 640 kB).
pub const MAX_STRIKE_HISTORIES: usize = 10_000;
/// Bound on coordinates [m].
pub const MAX_COORD_M: f64 = 100.0;
/// Bound on a constant root rate [rad/s] (10⁴: 1600 turns per second).
pub const MAX_RATE_RAD_PER_S: f64 = 1e4;

fn check(source: &str, field: &str, ok: bool, reason: impl Into<String>) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(source, field, reason))
    }
}

/// A count n in [lo, hi]; above `hi` only with `time.allow_large = true`.
fn count_within(
    source: &str,
    field: &str,
    n: usize,
    lo: usize,
    hi: usize,
    allow_large: bool,
) -> Result<()> {
    // lifted a thousandfold, never to unbounded (a count past it would not fit in memory)
    let hi = if allow_large {
        hi.saturating_mul(LARGE_FACTOR)
    } else {
        hi
    };
    crate::error::count_within(
        source,
        field,
        n,
        (lo, hi),
        Some("set time.allow_large = true"),
    )
}

/// Three finite coordinates, each within ±`bound`.
fn point_within(source: &str, field: &str, v: &[f64; 3], bound: f64) -> Result<()> {
    bounded3(source, field, v, bound, "m")
}

/// Three finite numbers, each within ±`bound` [`unit`].
fn bounded3(source: &str, field: &str, v: &[f64; 3], bound: f64, unit: &str) -> Result<()> {
    check(
        source,
        field,
        v.iter().all(|x| x.is_finite() && x.abs() <= bound),
        format!("must be three finite numbers within ±{bound} {unit}, got {v:?}"),
    )
}

/// A direction scaled to unit length without overflow (components up to f64::MAX).
pub fn unit(v: [f64; 3]) -> [f64; 3] {
    let m = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let w = [v[0] / m, v[1] / m, v[2] / m];
    let n = norm(w);
    [w[0] / n, w[1] / n, w[2] / n]
}

fn finite3(source: &str, field: &str, v: &[f64; 3]) -> Result<()> {
    check(
        source,
        field,
        v.iter().all(|x| x.is_finite()),
        "must be three finite numbers",
    )
}

pub fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

impl Scene {
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = crate::util::read_input(path, "scene")?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut s = Self::from_str_in(&text, &path.display().to_string(), dir)?;
        s.file = Some(path.to_path_buf());
        Ok(s)
    }

    /// The files the scene was read from: its own (when it came from a file), its wing file
    /// and its kinematics table.
    pub fn input_files(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = self.file.iter().cloned().collect();
        if let Some(f) = &self.wing.file {
            v.push(self.dir.join(f));
        }
        if let Some(f) = &self.kinematics.file {
            v.push(self.dir.join(f));
        }
        v
    }

    /// A scene from text; files it names are read relative to the working directory.
    pub fn from_str_named(text: &str, source: &str) -> Result<Self> {
        Self::from_str_in(text, source, PathBuf::new())
    }

    /// A scene from text whose files are read relative to `dir`.
    pub fn from_str_in(text: &str, source: &str, dir: PathBuf) -> Result<Self> {
        let mut s: Scene = toml::from_str(text).map_err(|e| Error::toml(source, text, &e))?;
        s.source = source.to_string();
        s.text = text.to_string();
        s.dir = dir;
        if s.kinematics.kind == KinematicsKind::Table {
            let f = s.kinematics.file.clone().ok_or_else(|| {
                Error::invalid(
                    source,
                    "kinematics.file",
                    "kind = \"table\" needs file = \"x.csv\" (columns t_s,angle_rad)",
                )
            })?;
            let table = super::kinematics::CubicSpline::from_csv(&s.dir.join(f))?;
            s.stroke_table = Some(std::sync::Arc::new(table));
        }
        if let (KinematicsKind::Stroke3d, Some(f)) = (s.kinematics.kind, &s.kinematics.file) {
            let table = super::kinematics::StrokeTable3d::from_csv(&s.dir.join(f))?;
            s.stroke_table_3d = Some(std::sync::Arc::new(table));
        }
        if let Some(rs) = &s.random_stems {
            let src = source;
            count_within(
                src,
                "random_stems.count",
                rs.count,
                1,
                MAX_STEMS,
                s.time.allow_large,
            )?;
            count_within(
                src,
                "random_stems.links",
                rs.links,
                1,
                MAX_LINKS,
                s.time.allow_large,
            )?;
            check(
                src,
                "random_stems.radial_min_m",
                rs.radial_min_m > 0.0 && rs.radial_max_m >= rs.radial_min_m,
                "need 0 < radial_min_m <= radial_max_m",
            )?;
            check(
                src,
                "random_stems.angle_min_deg",
                rs.angle_max_deg >= rs.angle_min_deg,
                "need angle_min_deg <= angle_max_deg",
            )?;
            let extra = rs.generate(s.body.root_position_m);
            s.stems.extend(extra);
        }
        if let Some(m) = &s.meadow {
            m.check(source, s.time.allow_large)?;
            s.meadow_stems = m.generate(s.body.root_position_m, source)?;
        }
        s.validate()?;
        // directions to unit length (a scale of 1e200 would overflow later)
        s.kinematics.stroke_axis = unit(s.kinematics.stroke_axis);
        s.wing.span_direction_at_zero = unit(s.wing.span_direction_at_zero);
        Ok(s)
    }

    /// The scene's contact law (the default of a scene without obstacles when it gives none).
    pub fn contact_spec(&self) -> ContactSpec {
        self.contact.clone().unwrap_or_default()
    }

    /// Whether the scene has any obstacle.
    pub fn has_obstacles(&self) -> bool {
        !(self.stems.is_empty()
            && self.leaves.is_empty()
            && self.shapes.is_empty()
            && self.meadow_stems.is_empty())
    }

    /// The wing with the scene's overrides.
    pub fn wing_params(&self) -> Result<WingParams> {
        let src = &self.source;
        let mut w = match (&self.wing.preset, &self.wing.file) {
            (Some(_), Some(_)) => {
                return Err(Error::invalid(
                    src,
                    "wing",
                    "give `preset` or `file`, not both",
                ))
            }
            (_, Some(f)) => WingParams::from_toml_file(&self.dir.join(f))
                .map_err(|e| Error::invalid(src, "wing.file", e.to_string()))?,
            (p, None) => {
                let name = p.clone().unwrap_or_else(|| "yellowjacket-dried".into());
                WingParams::preset(&name).ok_or_else(|| {
                    Error::invalid(src, "wing.preset", format!("unknown preset `{name}`"))
                })?
            }
        };
        if let Some(t) = self.wing.theta_c_deg {
            w.hinge.theta_c_rad = t.to_radians();
        }
        if let Some(n) = self.wing.elements {
            w.elements = n;
        }
        w.validate(src)?;
        Ok(w)
    }

    /// The beam theory of the scene's wing: the scene's, else the wing file's, else `large`.
    pub fn deflection(&self, wing: &WingParams) -> crate::fe::Deflection {
        self.wing
            .deflection
            .or(wing.deflection)
            .unwrap_or(crate::fe::Deflection::SCENE_DEFAULT)
    }

    pub fn duration_s(&self) -> f64 {
        match (self.time.duration_s, self.time.duration_wingbeats) {
            (Some(d), _) => d,
            (None, Some(n)) => n / self.wingbeat_hz(),
            (None, None) => 0.0,
        }
    }

    /// Wingbeat frequency: the sinusoid's or 3D stroke's (a 3D table's own beat without
    /// one), or for a constant rate, a ramp, a fixed root or a table, the paper's 150 Hz.
    pub fn wingbeat_hz(&self) -> f64 {
        match self.kinematics.kind {
            KinematicsKind::Sinusoidal => self.kinematics.frequency_hz,
            KinematicsKind::Stroke3d => match (&self.stroke_table_3d, self.kinematics.frequency_hz)
            {
                (Some(t), 0.0) => 1.0 / t.period_s(),
                (_, f) => f,
            },
            KinematicsKind::ConstantRate
            | KinematicsKind::Fixed
            | KinematicsKind::Table
            | KinematicsKind::Ramp => crate::fe::loads::PAPER_WINGBEAT_HZ,
        }
    }

    /// Every field's range and the fields' consistency, table by table (the first refused
    /// field is named).
    fn validate(&self) -> Result<()> {
        let src = self.source.as_str();
        let big = self.time.allow_large;
        self.validate_name_wing_body(src, big)?;
        self.validate_kinematics(src)?;
        self.validate_flight_activity(src, big)?;
        self.validate_obstacles(src, big)?;
        self.validate_contact(src)?;
        self.validate_time_record(src, big)
    }

    /// `name`, `[wing]`, `[body]`.
    fn validate_name_wing_body(&self, src: &str, big: bool) -> Result<()> {
        // the name becomes file names (`NAME-view.html`): one plain path component
        check(
            src,
            "name",
            !self.name.is_empty()
                && self.name.len() <= 100
                && !self.name.starts_with('.')
                && self
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')),
            "must be 1 to 100 characters of letters, digits, '-', '_' and '.', not starting with '.' (it names output files)",
        )?;
        let w = &self.wing;
        if let Some(t) = w.theta_c_deg {
            within(src, "wing.theta_c_deg", t, 1e-6, 90.0)?;
        }
        if let Some(n) = w.elements {
            count_within(src, "wing.elements", n, 2, MAX_ELEMENTS, big)?;
        }
        check(
            src,
            "wing.damping_ratio",
            w.damping_ratio.is_finite() && (0.0..1.0).contains(&w.damping_ratio),
            format!(
                "must satisfy 0 <= damping_ratio < 1, got {}",
                w.damping_ratio
            ),
        )?;
        within(src, "wing.membrane_chord_m", w.membrane_chord_m, 0.0, 0.1)?;
        finite3(
            src,
            "wing.span_direction_at_zero",
            &w.span_direction_at_zero,
        )?;
        check(
            src,
            "wing.span_direction_at_zero",
            w.span_direction_at_zero.iter().any(|x| *x != 0.0),
            "must not be zero",
        )?;
        let b = &self.body;
        point_within(src, "body.root_position_m", &b.root_position_m, MAX_COORD_M)?;
        if b.kind == BodyKind::Rigid {
            b.check_rigid(src, self.flight.is_some())?;
        } else {
            b.check_not_rigid(src)?;
        }
        if b.kind == BodyKind::Free {
            within(
                src,
                "body.mass_kg",
                b.mass_kg.unwrap_or(f64::NAN),
                1e-9,
                10.0,
            )?;
            within(
                src,
                "body.inertia_kg_m2",
                b.inertia_kg_m2.unwrap_or(f64::NAN),
                1e-20,
                1e-2,
            )?;
        }
        Ok(())
    }

    /// `[kinematics]` and its plane with `wing.span_direction_at_zero`.
    fn validate_kinematics(&self, src: &str) -> Result<()> {
        let (k, w) = (&self.kinematics, &self.wing);
        finite3(src, "kinematics.stroke_axis", &k.stroke_axis)?;
        check(
            src,
            "kinematics.stroke_axis",
            k.stroke_axis.iter().any(|x| *x != 0.0),
            "must not be zero",
        )?;
        let (a, s) = (unit(k.stroke_axis), unit(w.span_direction_at_zero));
        let cos = a[0] * s[0] + a[1] * s[1] + a[2] * s[2];
        check(
            src,
            "wing.span_direction_at_zero",
            cos.abs() < 1e-6,
            "must be perpendicular to kinematics.stroke_axis",
        )?;
        match k.kind {
            KinematicsKind::Sinusoidal => {
                within(
                    src,
                    "kinematics.amplitude_deg",
                    k.amplitude_deg,
                    1e-6,
                    180.0,
                )?;
                within(src, "kinematics.frequency_hz", k.frequency_hz, 1e-3, 1e4)?;
            }
            KinematicsKind::ConstantRate | KinematicsKind::Ramp => {
                check(
                    src,
                    "kinematics.rate_rad_per_s",
                    k.rate_rad_per_s.is_finite()
                        && k.rate_rad_per_s != 0.0
                        && k.rate_rad_per_s.abs() <= MAX_RATE_RAD_PER_S,
                    format!(
                        "must be non-zero and within ±{MAX_RATE_RAD_PER_S:e} rad/s, got {}",
                        k.rate_rad_per_s
                    ),
                )?;
                if k.kind == KinematicsKind::Ramp {
                    within(src, "kinematics.ramp_s", k.ramp_s, 1e-9, 1e3)?;
                }
            }
            KinematicsKind::Fixed => {}
            KinematicsKind::Stroke3d => self.validate_stroke_3d(src)?,
            KinematicsKind::Table => {
                let Some(t) = self.stroke_table.as_ref() else {
                    return Err(Error::invalid(
                        src,
                        "kinematics.file",
                        "kind = \"table\" needs the table's file (read when the scene loads)",
                    ));
                };
                check(
                    src,
                    "kinematics.file",
                    t.start() <= 0.0 && t.end() >= self.duration_s(),
                    format!(
                        "the table covers t = {} .. {} s; it must cover the run, 0 .. {} s",
                        t.start(),
                        t.end(),
                        self.duration_s()
                    ),
                )?;
            }
        }
        within(src, "kinematics.phase_deg", k.phase_deg, -360.0, 360.0)?;
        within(src, "kinematics.offset_deg", k.offset_deg, -180.0, 180.0)?;
        within(
            src,
            "kinematics.start_angle_deg",
            k.start_angle_deg,
            -360.0,
            360.0,
        )?;
        if !matches!(k.kind, KinematicsKind::Table | KinematicsKind::Stroke3d) && k.file.is_some() {
            return Err(Error::invalid(
                src,
                "kinematics.file",
                "only kind = \"table\" or \"stroke-3d\" reads a file",
            ));
        }
        if k.kind != KinematicsKind::Stroke3d {
            for (field, given) in [
                ("stroke", k.stroke.is_some()),
                ("deviation", k.deviation.is_some()),
                ("pitch", k.pitch.is_some()),
                ("stroke_plane_deg", k.stroke_plane_deg != 0.0),
                ("heading_deg", k.heading_deg != 0.0),
            ] {
                check(
                    src,
                    &format!("kinematics.{field}"),
                    !given,
                    "only kind = \"stroke-3d\" takes it",
                )?;
            }
        }
        if k.kind != KinematicsKind::Ramp && k.ramp_s != 0.0 {
            return Err(Error::invalid(
                src,
                "kinematics.ramp_s",
                "only kind = \"ramp\" has a ramp time",
            ));
        }
        Ok(())
    }

    /// `kind = "stroke-3d"`: series or a table (not both), the frequency, the plane's angles;
    /// the planar kinds' fields refused.
    fn validate_stroke_3d(&self, src: &str) -> Result<()> {
        let k = &self.kinematics;
        let series = [
            ("stroke", &k.stroke),
            ("deviation", &k.deviation),
            ("pitch", &k.pitch),
        ];
        for (name, s) in series {
            if let Some(s) = s {
                s.check(src, &format!("kinematics.{name}"))?;
                check(
                    src,
                    &format!("kinematics.{name}"),
                    k.file.is_none(),
                    "give the 3D stroke as series or as a table (file), not both",
                )?;
            }
        }
        if k.file.is_some() && k.frequency_hz == 0.0 {
            // the table's own wingbeat
        } else {
            within(src, "kinematics.frequency_hz", k.frequency_hz, 1e-3, 1e4)?;
        }
        for (field, v) in [
            ("amplitude_deg", k.amplitude_deg),
            ("phase_deg", k.phase_deg),
            ("offset_deg", k.offset_deg),
            ("rate_rad_per_s", k.rate_rad_per_s),
            ("start_angle_deg", k.start_angle_deg),
        ] {
            check(
                src,
                &format!("kinematics.{field}"),
                v == 0.0,
                "kind = \"stroke-3d\" gives its angles as stroke = { offset_deg, amplitudes_deg, phases_deg } (and deviation, pitch)",
            )?;
        }
        within(
            src,
            "kinematics.stroke_plane_deg",
            k.stroke_plane_deg,
            -90.0,
            90.0,
        )?;
        within(src, "kinematics.heading_deg", k.heading_deg, -360.0, 360.0)
    }

    /// Whether the root leaves the stroke plane (a 3D stroke with deviation or pitch).
    pub fn root_leaves_stroke_plane(&self) -> bool {
        let k = &self.kinematics;
        k.kind == KinematicsKind::Stroke3d
            && (self
                .stroke_table_3d
                .as_ref()
                .is_some_and(|t| !t.is_planar())
                || [&k.deviation, &k.pitch]
                    .iter()
                    .any(|s| s.as_ref().is_some_and(|s| !s.is_zero())))
    }

    /// The stem count, `[flight]`, `[activity]`.
    fn validate_flight_activity(&self, src: &str, big: bool) -> Result<()> {
        count_within(src, "stem", self.stems.len(), 0, MAX_STEMS, big)?;
        if let Some(fl) = &self.flight {
            fl.check(src, self.body.mass_kg)?;
        }
        let a = &self.activity;
        within(src, "activity.wake_margin_m", a.wake_margin_m, 1e-5, 1.0)?;
        within(
            src,
            "activity.sleep_energy_fraction",
            a.sleep_energy_fraction,
            1e-12,
            0.1,
        )?;
        within(
            src,
            "activity.min_sleep_window_s",
            a.min_sleep_window_s,
            1e-5,
            10.0,
        )?;
        Ok(())
    }

    /// Every stem, leaf and shape.
    fn validate_obstacles(&self, src: &str, big: bool) -> Result<()> {
        for (i, st) in self.stems.iter().enumerate() {
            let f = |n: &str| format!("stem[{i}].{n}");
            point_within(src, &f("base_m"), &st.base_m, MAX_COORD_M)?;
            within(src, &f("height_m"), st.height_m, 1e-5, 10.0)?;
            within(src, &f("radius_m"), st.radius_m, 1e-7, 0.1)?;
            within(
                src,
                &f("youngs_modulus_pa"),
                st.youngs_modulus_pa,
                1e3,
                1e12,
            )?;
            within(src, &f("density_kg_m3"), st.density_kg_m3, 1.0, 1e5)?;
            count_within(src, &f("links"), st.links, 1, MAX_LINKS, big)?;
            within(src, &f("damping_ratio"), st.damping_ratio, 0.0, 10.0)?;
            check(
                src,
                &f("radius_m"),
                st.radius_m * 2.0 < st.height_m / st.links as f64,
                "links must be longer than the stem is thick (fewer links or a thinner stem)",
            )?;
        }
        for (i, l) in self.leaves.iter().enumerate() {
            let f = |n: &str| format!("leaf[{i}].{n}");
            within(src, &f("length_m"), l.length_m, 1e-6, 1.0)?;
            within(src, &f("width_m"), l.width_m, 1e-6, 1.0)?;
            within(src, &f("thickness_m"), l.thickness_m, 1e-7, 0.1)?;
            within(src, &f("density_kg_m3"), l.density_kg_m3, 1.0, 1e5)?;
            within(
                src,
                &f("petiole_stiffness_nm_per_rad"),
                l.petiole_stiffness_nm_per_rad,
                1e-15,
                1e3,
            )?;
            within(
                src,
                &f("petiole_damping_nms_per_rad"),
                l.petiole_damping_nms_per_rad,
                0.0,
                1e3,
            )?;
            within(src, &f("yaw_deg"), l.yaw_deg, -360.0, 360.0)?;
            within(src, &f("tilt_deg"), l.tilt_deg, -360.0, 360.0)?;
            match (l.stem, l.height_m, l.position_m) {
                (Some(s), Some(h), None) => {
                    check(src, &f("stem"), s < self.stems.len(), format!("no stem number {s} (the scene has {})", self.stems.len()))?;
                    check(src, &f("height_m"), h > 0.0 && h <= self.stems[s].height_m, "must lie on the stem (0 < height <= stem height)")?;
                }
                (None, None, Some(p)) => point_within(src, &f("position_m"), &p, MAX_COORD_M)?,
                _ => return Err(Error::invalid(src, f("stem"), "attach a leaf to a stem (`stem` and `height_m`) or to the ground (`position_m`)")),
            }
        }
        for (i, sh) in self.shapes.iter().enumerate() {
            let f = |n: &str| format!("shape[{i}].{n}");
            point_within(src, &f("position_m"), &sh.position_m, MAX_COORD_M)?;
            check(
                src,
                &f("rotation_deg"),
                sh.rotation_deg
                    .iter()
                    .all(|x| x.is_finite() && x.abs() <= 360.0),
                format!(
                    "must be three finite angles within ±360 deg, got {:?}",
                    sh.rotation_deg
                ),
            )?;
            match sh.kind {
                ShapeKind::Cylinder | ShapeKind::Capsule => {
                    within(
                        src,
                        &f("half_height_m"),
                        sh.half_height_m.unwrap_or(f64::NAN),
                        1e-7,
                        10.0,
                    )?;
                    within(
                        src,
                        &f("radius_m"),
                        sh.radius_m.unwrap_or(f64::NAN),
                        1e-7,
                        10.0,
                    )?;
                }
                ShapeKind::Cuboid => {
                    let h = sh
                        .half_extents_m
                        .ok_or_else(|| Error::invalid(src, f("half_extents_m"), "missing"))?;
                    for (j, v) in h.iter().enumerate() {
                        within(
                            src,
                            &format!("shape[{i}].half_extents_m[{j}]"),
                            *v,
                            1e-7,
                            10.0,
                        )?;
                    }
                }
                ShapeKind::Convex => {
                    let p = sh
                        .points_m
                        .as_ref()
                        .ok_or_else(|| Error::invalid(src, f("points_m"), "missing"))?;
                    check(
                        src,
                        &f("points_m"),
                        p.len() >= 4
                            && p.len() <= 10_000
                            && p.iter()
                                .all(|q| q.iter().all(|x| x.is_finite() && x.abs() <= MAX_COORD_M)),
                        "needs 4 to 10000 finite points within ±100 m",
                    )?;
                }
            }
        }
        Ok(())
    }

    /// `[contact]` (needed when the scene has obstacles).
    fn validate_contact(&self, src: &str) -> Result<()> {
        let c = match &self.contact {
            Some(c) => c,
            None if self.has_obstacles() => {
                return Err(Error::invalid(
                    src,
                    "contact",
                    "a scene with obstacles needs its contact law: a [contact] table (normal_stiffness_n_per_m2, normal_damping_ns_per_m2 or restitution, friction; docs §5)",
                ))
            }
            None => &ContactSpec::default(),
        };
        for (old, new) in [
            ("normal_stiffness_n_per_m", c.normal_stiffness_n_per_m),
            ("normal_damping_ns_per_m", c.normal_damping_ns_per_m),
        ] {
            if new.is_some() {
                return Err(Error::invalid(
                    src,
                    format!("contact.{old}"),
                    format!("contact is a line law along the vein (a force per unit length): give `{old}2` in N/m² (N s/m²), about the point value divided by the contact's length (docs §2.6), or leave the stiffness out for the rigid design"),
                ));
            }
        }
        if let Some(k) = c.normal_stiffness_n_per_m2 {
            within(src, "contact.normal_stiffness_n_per_m2", k, 1.0, 1e13)?;
        }
        match (c.normal_damping_ns_per_m2, c.restitution) {
            (Some(d), None) => within(src, "contact.normal_damping_ns_per_m2", d, 0.0, 1e6)?,
            (None, Some(e)) => check(
                src,
                "contact.restitution",
                e > 0.0 && e <= 1.0,
                format!("must satisfy 0 < e <= 1, got {e}"),
            )?,
            (Some(_), Some(_)) => {
                return Err(Error::invalid(
                    src,
                    "contact",
                    "give `normal_damping_ns_per_m2` or `restitution`, not both",
                ))
            }
            (None, None) => {}
        }
        within(src, "contact.friction", c.friction, 0.0, 10.0)?;
        within(src, "contact.strike_gap_s", c.strike_gap_s, 0.0, 1.0)?;
        Ok(())
    }

    /// `[time]` and `[record]`.
    fn validate_time_record(&self, src: &str, big: bool) -> Result<()> {
        let t = &self.time;
        within(src, "time.dt_s", t.dt_s, 1e-10, 1e-3)?;
        within(
            src,
            "time.newton_tolerance",
            t.newton_tolerance,
            1e-13,
            1e-3,
        )?;
        within(src, "time.hht_alpha", t.hht_alpha, 0.0, 1.0 / 3.0)?;
        count_within(src, "time.fe_substeps", t.fe_substeps, 1, MAX_SUBSTEPS, big)?;
        count_within(
            src,
            "time.solver_iterations",
            t.solver_iterations,
            1,
            100,
            big,
        )?;
        count_within(
            src,
            "time.max_divisions",
            t.max_divisions,
            1,
            MAX_SUBSTEPS,
            big,
        )?;
        match (t.duration_s, t.duration_wingbeats) {
            (Some(d), None) => within(src, "time.duration_s", d, 1e-12, 1e4)?,
            (None, Some(n)) => within(src, "time.duration_wingbeats", n, 1e-6, 1e7)?,
            _ => {
                return Err(Error::invalid(
                    src,
                    "time",
                    "give `duration_s` or `duration_wingbeats` (one of them)",
                ))
            }
        }
        let steps = self.duration_s() / t.dt_s;
        check(
            src,
            "time.duration_s",
            steps >= 1.0,
            format!(
                "the run ({:e} s) is shorter than one coupled step (time.dt_s = {:e} s)",
                self.duration_s(),
                t.dt_s
            ),
        )?;
        check(
            src,
            "time.duration_s",
            steps * t.fe_substeps as f64 <= MAX_FE_STEPS || big,
            format!(
                "{steps:.3e} coupled steps of {} FE substeps is more than {MAX_FE_STEPS:e} FE steps (hours of computing; set time.allow_large = true to run it)",
                t.fe_substeps
            ),
        )?;
        check(
            src,
            "record.every",
            self.record.every >= 1,
            "must be at least 1",
        )?;
        count_within(
            src,
            "record.max_samples",
            self.record.max_samples,
            MIN_SAMPLES,
            MAX_KEPT_SAMPLES,
            big,
        )?;
        count_within(
            src,
            "record.max_strike_histories",
            self.record.max_strike_histories,
            0,
            MAX_STRIKE_HISTORIES,
            big,
        )?;
        Ok(())
    }
}
