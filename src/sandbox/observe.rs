//! What a run keeps: strikes (contact episodes with one obstacle), peaks, the coupling energy
//! balance and the recorded rows. Observers read the state after each FE substep and after each
//! coupled step; they never change it.

use crate::fe::formulation::SpatialOutputs;
use serde::{Deserialize, Serialize};

/// A strike: a contact episode with one obstacle, from the first substep with a contact force
/// to the last; separations shorter than the scene's `contact.strike_gap_s` belong to it (SI).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Collision {
    pub obstacle: String,
    pub start: f64,
    pub end: f64,
    pub duration: f64,
    /// Maximal intervals of non-zero contact force within the strike.
    pub contact_intervals: usize,
    /// ∫ F·e_w dt: the impulse of the transverse component on the wing [N s].
    pub impulse: f64,
    /// ∫ F_n dt [N s].
    pub normal_impulse: f64,
    /// max |F·e_w| [N].
    pub peak_force: f64,
    /// ∫ M_base dt over the strike [N m s].
    pub angular_impulse: f64,
    pub peak_moment: f64,
    pub peak_stress: f64,
    pub peak_stress_x: f64,
    /// The spatial vein's largest von Mises stress √(σ² + 3τ²) over the strike [Pa] (0 for a
    /// planar wing).
    #[serde(default)]
    pub peak_von_mises: f64,
    pub max_hinge_angle: f64,
    pub buckled: bool,
    /// Change of the body's angular velocity about the stroke axis [rad/s] (0 for a fixed body).
    pub body_delta_omega: f64,
    /// A rigid body's change of angular velocity in its own axes (roll, pitch, yaw) [rad/s]
    /// (0 for other bodies).
    #[serde(default)]
    pub body_delta_omega_rpy_rad_s: [f64; 3],
    /// Impulse-weighted contact position along the span [m].
    pub mean_x: f64,
    /// The coupling's energy balance over the strike's episode (the strike and those that
    /// overlap it in time, directly or through one another; they share it): ΔW_wing +
    /// ΔW_obstacles + ΔE_penalty + ΔD over the largest of those changes (NaN for a half-sine
    /// pulse, which has no obstacle).
    pub energy_balance: f64,
    /// (t, F·e_w) and (t, M_base) at every FE substep of the strike (not in the summary; a
    /// checkpoint keeps them, see [`with_histories`]).
    #[serde(skip)]
    pub force_history: Vec<(f64, f64)>,
    #[serde(skip)]
    pub moment_history: Vec<(f64, f64)>,
}

/// Serde of collisions with their histories (for checkpoints; the summary leaves them out).
mod with_histories {
    use super::Collision;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    type History = Vec<(f64, f64)>;
    type Full = (Collision, History, History);

    pub fn serialize<S: Serializer>(v: &[Collision], s: S) -> Result<S::Ok, S::Error> {
        let full: Vec<(&Collision, &History, &History)> = v
            .iter()
            .map(|c| (c, &c.force_history, &c.moment_history))
            .collect();
        full.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Collision>, D::Error> {
        let full: Vec<Full> = Vec::deserialize(d)?;
        Ok(full
            .into_iter()
            .map(|(mut c, f, m)| {
                c.force_history = f;
                c.moment_history = m;
                c
            })
            .collect())
    }

    /// One collision likewise.
    pub mod one {
        use super::Collision;
        use serde::{Deserializer, Serializer};
        pub fn serialize<S: Serializer>(c: &Collision, s: S) -> Result<S::Ok, S::Error> {
            super::serialize(std::slice::from_ref(c), s)
        }
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Collision, D::Error> {
            let mut v = super::deserialize(d)?;
            v.pop()
                .ok_or_else(|| serde::de::Error::custom("an open strike without its collision"))
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct OpenStrike {
    #[serde(with = "with_histories::one")]
    c: Collision,
    body_omega_start: f64,
    #[serde(default)]
    body_rpy_start: [f64; 3],
    x_impulse: f64,
    last_t: f64,
    last_m: f64,
    /// Time of the last release, while separated.
    released_at: Option<f64>,
    /// One of the run's first `max_strike_histories` strikes: it keeps its histories.
    keep_history: bool,
}

/// Strikes that overlap in time, directly or through one another: the coupling's ledger as
/// the first began, the largest change of a term since, and those already closed (they
/// take the episode's balance when the last closes).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Episode {
    start: CouplingEnergy,
    scale: f64,
    #[serde(with = "with_histories")]
    closed: Vec<Collision>,
}

/// Appends to a history of at most `MAX_HISTORY` points: beyond, every other point goes (the
/// first kept), as in a sustained contact.
fn push_bounded(v: &mut Vec<(f64, f64)>, p: (f64, f64)) {
    v.push(p);
    if v.len() > MAX_HISTORY {
        let mut i = 0;
        v.retain(|_| {
            i += 1;
            i % 2 == 1
        });
    }
}

impl OpenStrike {
    fn new(obstacle: String, t: f64, h: f64, mb: f64, body: BodyRate, keep_history: bool) -> Self {
        OpenStrike {
            c: Collision {
                obstacle,
                start: t - h,
                end: t,
                duration: 0.0,
                contact_intervals: 1,
                impulse: 0.0,
                normal_impulse: 0.0,
                peak_force: 0.0,
                angular_impulse: 0.0,
                peak_moment: 0.0,
                peak_stress: 0.0,
                peak_stress_x: 0.0,
                peak_von_mises: 0.0,
                max_hinge_angle: 0.0,
                buckled: false,
                body_delta_omega: 0.0,
                body_delta_omega_rpy_rad_s: [0.0; 3],
                mean_x: 0.0,
                energy_balance: f64::NAN,
                force_history: if keep_history {
                    vec![(t - h, 0.0)]
                } else {
                    vec![]
                },
                moment_history: vec![],
            },
            keep_history,
            body_omega_start: body.about_axis,
            body_rpy_start: body.body_axes,
            x_impulse: 0.0,
            last_t: t - h,
            last_m: mb,
            released_at: None,
        }
    }

    fn push_force(&mut self, t: f64, f: f64) {
        if self.keep_history {
            push_bounded(&mut self.c.force_history, (t, f));
        }
    }

    fn close(mut self, body: BodyRate) -> Collision {
        self.c.duration = self.c.end - self.c.start;
        self.c.body_delta_omega = body.about_axis - self.body_omega_start;
        self.c.body_delta_omega_rpy_rad_s =
            std::array::from_fn(|k| body.body_axes[k] - self.body_rpy_start[k]);
        self.c.mean_x = if self.c.impulse != 0.0 {
            self.x_impulse / self.c.impulse.abs()
        } else {
            f64::NAN
        };
        // the moment history ends where the strike does
        self.c.moment_history.retain(|p| p.0 <= self.c.end);
        self.c
    }
}

/// The body's angular velocity: about the stroke axis, and (a rigid body) in its own axes
/// [rad/s].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BodyRate {
    pub about_axis: f64,
    pub body_axes: [f64; 3],
}

/// One recorded row (SI).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sample {
    pub t: f64,
    pub stroke_angle: f64,
    pub base_moment: f64,
    pub clamp_moment: f64,
    pub hinge_angle: f64,
    pub hinge_buckled: u8,
    pub tip_deflection: f64,
    pub peak_stress_so_far: f64,
    pub body_omega: f64,
    /// In flight or on a rigid body: the root's displacement from its start [m].
    pub root_offset: Option<[f64; 3]>,
    /// The spatial vein's outputs in the root frame.
    #[serde(default)]
    pub spatial: Option<SpatialOutputs>,
    /// Per obstacle: transverse force on the wing F·e_w [N], contact x [m] (NaN without contact).
    pub obstacle_force: Vec<f64>,
    pub obstacle_x: Vec<f64>,
    /// Per obstacle: position of its last body (stems: the top link) [m].
    pub obstacle_pos: Vec<[f64; 3]>,
    /// For the viewer: the FE nodes in the root frame (along e_s, along e_w) [m]; per obstacle
    /// the outline (stems: link centres; leaves: the blade's four corners; shapes: their
    /// position) [m]; contacts (obstacle, point [m], force on the obstacle [N]).
    pub wing_nodes: Vec<[f64; 2]>,
    pub outlines: Vec<Vec<[f64; 3]>>,
    pub contacts: Vec<(usize, [f64; 3], [f64; 3])>,
}

/// The spatial vein's columns (root frame: x along the span at rest, z along the stroke axis).
pub const SPATIAL_COLUMNS: [&str; 11] = [
    "tip_x_m",
    "tip_y_m",
    "tip_z_m",
    "tip_twist_rad",
    "base_moment_x_nm",
    "base_moment_y_nm",
    "base_moment_z_nm",
    "root_force_x_n",
    "root_force_y_n",
    "root_force_z_n",
    "von_mises_pa",
];

/// The columns of a run's time series (`timeseries.csv`): the scalars (with a moving root, its
/// displacement; on the spatial wing, [`SPATIAL_COLUMNS`]), then per tracked obstacle its force,
/// contact x and position.
pub fn timeseries_header(
    obstacle_names: impl Iterator<Item = impl AsRef<str>>,
    flight: bool,
    spatial: bool,
) -> Vec<String> {
    let mut header: Vec<String> = [
        "t_s",
        "stroke_angle_rad",
        "base_moment_nm",
        "clamp_moment_nm",
        "hinge_angle_rad",
        "hinge_buckled",
        "tip_deflection_m",
        "peak_stress_so_far_pa",
        "body_omega_rad_s",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if flight {
        header.extend(["root_dx_m", "root_dy_m", "root_dz_m"].map(String::from));
    }
    if spatial {
        header.extend(SPATIAL_COLUMNS.map(String::from));
    }
    for name in obstacle_names {
        for c in ["force_n", "contact_x_m", "pos_x_m", "pos_y_m", "pos_z_m"] {
            header.push(format!("{}_{c}", name.as_ref()));
        }
    }
    header
}

impl Sample {
    /// The sample as a row of [`timeseries_header`], into `r`.
    pub fn row_into(&self, r: &mut Vec<f64>) {
        r.clear();
        r.extend([
            self.t,
            self.stroke_angle,
            self.base_moment,
            self.clamp_moment,
            self.hinge_angle,
            self.hinge_buckled as f64,
            self.tip_deflection,
            self.peak_stress_so_far,
            self.body_omega,
        ]);
        if let Some(d) = self.root_offset {
            r.extend(d);
        }
        if let Some(s) = &self.spatial {
            r.extend(s.tip_position_m);
            r.push(s.tip_twist_rad);
            r.extend(s.base_moment_nm);
            r.extend(s.root_force_n);
            r.push(s.peak_von_mises.0);
        }
        for i in 0..self.obstacle_force.len() {
            r.extend([
                self.obstacle_force[i],
                self.obstacle_x[i],
                self.obstacle_pos[i][0],
                self.obstacle_pos[i][1],
                self.obstacle_pos[i][2],
            ]);
        }
    }
}

/// Energy accounting of the coupling, all in J: the small wing's in the rotating root frame,
/// the large wing's in the inertial frame.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct CouplingEnergy {
    /// Work of the contact loads on the FE wing.
    pub contact_work_on_wing: f64,
    /// Work of the contact forces on the obstacles (relative to the wing's frame).
    pub contact_work_on_obstacles: f64,
    pub penalty_energy: f64,
    pub damping_dissipation: f64,
    pub friction_dissipation: f64,
    /// The largest of |W_wing|, |W_obstacles|, E_penalty and D over the run so far (the scale
    /// of the balance: an elastic strike returns W_wing to about 0 at its end).
    pub largest_term: f64,
    /// The energy the run's strikes exchanged: Σ over the closed strike episodes of each
    /// one's largest term change [J]. On a fixed post the strikes' work returns to the wing and
    /// no term grows, so a long run's residual is measured against this.
    #[serde(default)]
    pub exchanged: f64,
}

impl CouplingEnergy {
    /// W_wing + W_obstacles + E_penalty + D_damping + D_friction [J] (0 when balanced).
    pub fn residual(&self) -> f64 {
        self.contact_work_on_wing
            + self.contact_work_on_obstacles
            + self.penalty_energy
            + self.damping_dissipation
            + self.friction_dissipation
    }

    /// The residual relative to the larger of the run's largest term and the energy its
    /// strikes exchanged.
    pub fn error(&self) -> f64 {
        self.residual() / self.scale().max(1e-300)
    }

    /// The balance's scale [J]: the larger of `largest_term` and `exchanged`.
    pub fn scale(&self) -> f64 {
        self.largest_term.max(self.exchanged)
    }

    /// The largest of the terms as they stand.
    fn largest_term_now(&self) -> f64 {
        self.contact_work_on_wing
            .abs()
            .max(self.contact_work_on_obstacles.abs())
            .max(self.penalty_energy.abs())
            .max((self.damping_dissipation + self.friction_dissipation).abs())
    }

    /// Updates `largest_term` (after each substep).
    pub fn track_scale(&mut self) {
        self.largest_term = self.largest_term.max(self.largest_term_now());
    }

    /// The change of every term since `before` (the scale left at 0).
    fn minus(&self, before: &CouplingEnergy) -> CouplingEnergy {
        CouplingEnergy {
            contact_work_on_wing: self.contact_work_on_wing - before.contact_work_on_wing,
            contact_work_on_obstacles: self.contact_work_on_obstacles
                - before.contact_work_on_obstacles,
            penalty_energy: self.penalty_energy - before.penalty_energy,
            damping_dissipation: self.damping_dissipation - before.damping_dissipation,
            friction_dissipation: self.friction_dissipation - before.friction_dissipation,
            largest_term: 0.0,
            exchanged: 0.0,
        }
    }
}

/// A contact's contribution to one substep's observation.
#[derive(Debug, Clone, Copy)]
pub struct SubstepContact {
    pub obstacle: usize,
    /// F·e_w on the wing [N], normal force [N], contact x [m].
    pub transverse_force: f64,
    pub normal_force: f64,
    pub x_m: f64,
}

/// The wing's outputs after one substep.
#[derive(Debug, Clone, Copy)]
pub struct WingOutputs {
    pub base_moment: f64,
    pub peak_stress: (f64, f64),
    pub hinge_angle: f64,
    pub tip_deflection: f64,
    pub buckled: bool,
    /// The spatial vein's peak von Mises stress now [Pa] (0 for a planar wing).
    pub peak_von_mises: f64,
}

/// Strikes, peaks and energy of a run.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Observers {
    pub strike_gap_s: f64,
    /// The open strikes, by obstacle index (few: the obstacles the wing is touching).
    open: Vec<(usize, OpenStrike)>,
    #[serde(with = "with_histories")]
    pub collisions: Vec<Collision>,
    pub energy: CouplingEnergy,
    pub peak_stress: (f64, f64),
    /// (t, M_base) at every FE substep, when `keep_moment_history` is set (only inside
    /// `moment_windows` when it is not empty: see `keep_moments_within`).
    pub moment_history: Vec<(f64, f64)>,
    pub keep_moment_history: bool,
    moment_windows: Vec<(f64, f64)>,
    /// Strikes opened so far (those past `max_strike_histories` keep no histories).
    strikes_opened: usize,
    pub max_strike_histories: usize,
    /// Largest |tip deflection| and |θ| of the run.
    pub max_tip_deflection: f64,
    pub max_hinge_angle: f64,
    pub samples: Vec<Sample>,
    /// The samples are every `record.every × sample_stride` coupled steps: the stride doubles
    /// (every other sample dropped) whenever more than `MAX_SAMPLES` are kept, so memory stays
    /// bounded however long the run.
    pub sample_stride: usize,
    /// The most samples kept (`record.max_samples`).
    pub max_samples: usize,
    /// Per tracked obstacle (the first `last_force.len()`, those of the time series): this
    /// substep's transverse force and x (NaN x without contact).
    pub last_force: Vec<(f64, f64)>,
    /// The entries of `last_force` set in the last substep (reset in the next).
    last_set: Vec<usize>,
    /// The ledger at the end of the substep observed last (where a strike opening now began).
    energy_before: CouplingEnergy,
    /// The strikes open now and those they overlapped.
    episode: Option<Episode>,
}

/// Most samples a run keeps by default (`record.max_samples`; about 1.7 kB each with the
/// wing's nodes: ≈ 35 MB).
pub const MAX_SAMPLES: usize = 20_000;
/// Most points of one strike's force and moment histories (decimated by 2 beyond).
pub const MAX_HISTORY: usize = 20_000;
/// Strikes of a run that keep their histories by default (`record.max_strike_histories`; for
/// `compare` and its figures); later strikes keep their values and no histories, so memory
/// does not grow with the strikes of a long run.
pub const MAX_HISTORY_STRIKES: usize = 200;

impl Observers {
    /// Observers of a scene whose first `n_tracked` obstacles have time-series columns.
    pub fn new(n_tracked: usize, strike_gap_s: f64) -> Self {
        Observers {
            strike_gap_s,
            last_force: vec![(0.0, f64::NAN); n_tracked],
            sample_stride: 1,
            max_samples: MAX_SAMPLES,
            max_strike_histories: MAX_HISTORY_STRIKES,
            ..Default::default()
        }
    }

    /// Keeps the moment history only within these intervals [s] (the strikes of a run being
    /// compared with free flight): the union, sorted, searched by bisection.
    pub fn keep_moments_within(&mut self, windows: impl IntoIterator<Item = (f64, f64)>) {
        let mut w: Vec<(f64, f64)> = windows.into_iter().collect();
        w.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut union: Vec<(f64, f64)> = vec![];
        for (a, b) in w {
            match union.last_mut() {
                Some(last) if a <= last.1 => last.1 = last.1.max(b),
                _ => union.push((a, b)),
            }
        }
        self.keep_moment_history = true;
        self.moment_windows = union;
    }

    fn in_moment_windows(&self, t: f64) -> bool {
        let w = &self.moment_windows;
        if w.is_empty() {
            return true;
        }
        let i = w.partition_point(|x| x.0 <= t);
        i > 0 && t <= w[i - 1].1
    }

    /// Keeps a sample (the caller takes one every `record.every × sample_stride` steps).
    pub fn keep_sample(&mut self, s: Sample) {
        self.samples.push(s);
        if self.samples.len() > self.max_samples {
            // the samples at the doubled stride are the odd ones (steps 2k·every·stride)
            let mut i = 0;
            self.samples.retain(|_| {
                i += 1;
                i % 2 == 0
            });
            self.sample_stride *= 2;
        }
    }

    /// After each FE substep ending at t (length h): peaks, and the strikes of the obstacles
    /// touched now.
    pub fn after_substep(
        &mut self,
        t: f64,
        h: f64,
        wing: &WingOutputs,
        contacts: &[SubstepContact],
        body_omega: BodyRate,
        names: &dyn Fn(usize) -> String,
    ) {
        let mb = wing.base_moment;
        if self.keep_moment_history && self.in_moment_windows(t) {
            self.moment_history.push((t, mb));
        }
        let ps = wing.peak_stress;
        if ps.0 > self.peak_stress.0 {
            self.peak_stress = ps;
        }
        let theta = wing.hinge_angle.abs();
        self.max_hinge_angle = self.max_hinge_angle.max(theta);
        self.max_tip_deflection = self.max_tip_deflection.max(wing.tip_deflection.abs());
        for &o in &self.last_set {
            self.last_force[o] = (0.0, f64::NAN);
        }
        self.last_set.clear();
        for c in contacts {
            let o = c.obstacle;
            if o < self.last_force.len() {
                self.last_force[o] = (c.transverse_force, c.x_m);
                self.last_set.push(o);
            }
            let i = match self.open.binary_search_by_key(&o, |s| s.0) {
                Ok(i) => i,
                Err(i) => {
                    self.strikes_opened += 1;
                    let keep_history = self.strikes_opened <= self.max_strike_histories;
                    let strike = OpenStrike::new(names(o), t, h, mb, body_omega, keep_history);
                    self.episode.get_or_insert(Episode {
                        start: self.energy_before,
                        scale: 0.0,
                        closed: vec![],
                    });
                    self.open.insert(i, (o, strike));
                    i
                }
            };
            let oc = &mut self.open[i].1;
            if oc.released_at.take().is_some() {
                oc.c.contact_intervals += 1;
                oc.push_force(t - h, 0.0);
            }
            let c2 = &mut oc.c;
            c2.end = t;
            c2.impulse += c.transverse_force * h;
            c2.normal_impulse += c.normal_force * h;
            oc.x_impulse += c.transverse_force.abs() * h * c.x_m;
            c2.peak_force = c2.peak_force.max(c.transverse_force.abs());
            oc.push_force(t, c.transverse_force);
        }
        // every open strike (in contact or in a short separation) follows the wing; strikes
        // that close at once are listed by obstacle index
        let mut k = 0;
        while k < self.open.len() {
            let (o, oc) = &mut self.open[k];
            if !contacts.iter().any(|c| c.obstacle == *o) {
                match oc.released_at {
                    None => {
                        oc.released_at = Some(t - h);
                        oc.push_force(t - h, 0.0);
                    }
                    Some(r) if t - r > self.strike_gap_s => {
                        let (_, done) = self.open.remove(k);
                        if let Some(ep) = &mut self.episode {
                            ep.closed.push(done.close(body_omega));
                        }
                        continue;
                    }
                    _ => {}
                }
            }
            let c = &mut oc.c;
            if oc.released_at.is_none() {
                c.angular_impulse += 0.5 * (oc.last_m + mb) * (t - oc.last_t);
                c.peak_moment = c.peak_moment.max(mb.abs());
                if ps.0 > c.peak_stress {
                    c.peak_stress = ps.0;
                    c.peak_stress_x = ps.1;
                }
                c.peak_von_mises = c.peak_von_mises.max(wing.peak_von_mises);
                c.max_hinge_angle = c.max_hinge_angle.max(theta);
                c.buckled |= wing.buckled;
                if oc.keep_history {
                    push_bounded(&mut c.moment_history, (t, mb));
                }
            }
            oc.last_t = t;
            oc.last_m = mb;
            k += 1;
        }
        self.track_episode();
        self.energy_before = self.energy;
    }

    /// The episode follows the ledger; when no strike is open any more, its strikes take its
    /// balance: ΔW_wing + ΔW_obstacles + ΔE_penalty + ΔD over the largest of those changes.
    fn track_episode(&mut self) {
        let Some(ep) = &mut self.episode else { return };
        let d = self.energy.minus(&ep.start);
        ep.scale = ep.scale.max(d.largest_term_now());
        if self.open.is_empty() {
            let balance = d.residual() / ep.scale.max(1e-300);
            self.energy.exchanged += ep.scale;
            for mut c in std::mem::take(&mut ep.closed) {
                c.energy_balance = balance;
                self.collisions.push(c);
            }
            self.episode = None;
        }
    }

    /// Whether obstacle `o` is in an open strike (touching, or in a short separation).
    pub fn in_strike(&self, o: usize) -> bool {
        self.open.binary_search_by_key(&o, |s| s.0).is_ok()
    }

    /// Closes the strikes still open at the end of the run.
    pub fn finish(&mut self, body_omega: BodyRate) {
        for (_, oc) in std::mem::take(&mut self.open) {
            if let Some(ep) = &mut self.episode {
                ep.closed.push(oc.close(body_omega));
            }
        }
        self.track_episode();
        self.collisions.sort_by(|a, b| a.start.total_cmp(&b.start));
    }
}
