//! What a run keeps: strikes (contact episodes with one obstacle), peaks, the coupling energy
//! balance and the recorded rows. Observers read the state after each FE substep and after each
//! coupled step; they never change it.

use serde::Serialize;

/// A strike: a contact episode with one obstacle, from the first substep with a contact force
/// to the last; separations shorter than the scene's `contact.strike_gap_s` belong to it (SI).
#[derive(Debug, Clone, Serialize)]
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
    pub max_hinge_angle: f64,
    pub buckled: bool,
    /// Change of the body's angular velocity about the stroke axis [rad/s] (0 for a fixed body).
    pub body_delta_omega: f64,
    /// Impulse-weighted contact position along the span [m].
    pub mean_x: f64,
    /// (t, F·e_w) and (t, M_base) at every FE substep of the strike.
    #[serde(skip)]
    pub force_history: Vec<(f64, f64)>,
    #[serde(skip)]
    pub moment_history: Vec<(f64, f64)>,
}

#[derive(Debug, Clone)]
struct OpenStrike {
    c: Collision,
    body_omega_start: f64,
    x_impulse: f64,
    last_t: f64,
    last_m: f64,
    /// Time of the last release, while separated.
    released_at: Option<f64>,
}

impl OpenStrike {
    fn close(mut self, body_omega: f64) -> Collision {
        self.c.duration = self.c.end - self.c.start;
        self.c.body_delta_omega = body_omega - self.body_omega_start;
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

/// One recorded row (SI).
#[derive(Debug, Clone, Serialize)]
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
    /// Per obstacle: transverse force on the wing F·e_w [N], contact x [m] (NaN without contact).
    pub obstacle_force: Vec<f64>,
    pub obstacle_x: Vec<f64>,
    /// Per obstacle: position of its last body (stems: the top link) [m].
    pub obstacle_pos: Vec<[f64; 3]>,
    /// For the viewer: the FE nodes in the root frame (along e_s, along e_w) [m]; per obstacle
    /// the outline (stems: link centres; leaves: the blade's four corners; shapes: their
    /// position) [m]; contacts (obstacle, point [m], force on the obstacle [N]).
    #[serde(skip)]
    pub wing_nodes: Vec<[f64; 2]>,
    #[serde(skip)]
    pub outlines: Vec<Vec<[f64; 3]>>,
    #[serde(skip)]
    pub contacts: Vec<(usize, [f64; 3], [f64; 3])>,
}

/// Energy accounting of the coupling, all in J: the small wing's in the rotating root frame,
/// the large wing's in the inertial frame.
#[derive(Debug, Clone, Copy, Default, Serialize)]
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
}

impl CouplingEnergy {
    /// W_wing + W_obstacles + E_penalty + D_damping + D_friction = 0, relative to the
    /// largest term of the run.
    pub fn error(&self) -> f64 {
        let r = self.contact_work_on_wing
            + self.contact_work_on_obstacles
            + self.penalty_energy
            + self.damping_dissipation
            + self.friction_dissipation;
        r / self.largest_term.max(1e-300)
    }

    /// Updates `largest_term` (after each substep).
    pub fn track_scale(&mut self) {
        self.largest_term = self
            .largest_term
            .max(self.contact_work_on_wing.abs())
            .max(self.contact_work_on_obstacles.abs())
            .max(self.penalty_energy)
            .max(self.damping_dissipation + self.friction_dissipation);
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
}

/// Strikes, peaks and energy of a run.
#[derive(Debug, Clone, Default)]
pub struct Observers {
    pub strike_gap_s: f64,
    open: Vec<Option<OpenStrike>>,
    pub collisions: Vec<Collision>,
    pub energy: CouplingEnergy,
    pub peak_stress: (f64, f64),
    /// (t, M_base) at every FE substep, when `keep_moment_history` is set.
    pub moment_history: Vec<(f64, f64)>,
    pub keep_moment_history: bool,
    /// Largest |tip deflection| and |θ| of the run.
    pub max_tip_deflection: f64,
    pub max_hinge_angle: f64,
    pub samples: Vec<Sample>,
    /// The samples are every `record.every × sample_stride` coupled steps: the stride doubles
    /// (every other sample dropped) whenever more than `MAX_SAMPLES` are kept, so memory stays
    /// bounded however long the run.
    pub sample_stride: usize,
    /// Per obstacle: this substep's transverse force and x (NaN x without contact).
    pub last_force: Vec<(f64, f64)>,
    touched: Vec<bool>,
}

/// Most samples a run keeps (about 1.7 kB each with the wing's nodes: ≈ 35 MB).
pub const MAX_SAMPLES: usize = 20_000;
/// Most points of one strike's force history (decimated by 2 beyond).
pub const MAX_HISTORY: usize = 20_000;

impl Observers {
    pub fn new(n_obstacles: usize, strike_gap_s: f64) -> Self {
        Observers {
            strike_gap_s,
            open: vec![None; n_obstacles],
            last_force: vec![(0.0, f64::NAN); n_obstacles],
            touched: vec![false; n_obstacles],
            sample_stride: 1,
            ..Default::default()
        }
    }

    /// Keeps a sample (the caller takes one every `record.every × sample_stride` steps).
    pub fn keep_sample(&mut self, s: Sample) {
        self.samples.push(s);
        if self.samples.len() > MAX_SAMPLES {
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
        body_omega: f64,
        names: &dyn Fn(usize) -> String,
    ) {
        let mb = wing.base_moment;
        if self.keep_moment_history {
            self.moment_history.push((t, mb));
        }
        let ps = wing.peak_stress;
        if ps.0 > self.peak_stress.0 {
            self.peak_stress = ps;
        }
        let theta = wing.hinge_angle.abs();
        self.max_hinge_angle = self.max_hinge_angle.max(theta);
        self.max_tip_deflection = self.max_tip_deflection.max(wing.tip_deflection.abs());
        for v in self.last_force.iter_mut() {
            *v = (0.0, f64::NAN);
        }
        self.touched.iter_mut().for_each(|x| *x = false);
        for c in contacts {
            let o = c.obstacle;
            self.touched[o] = true;
            self.last_force[o] = (c.transverse_force, c.x_m);
            let oc = self.open[o].get_or_insert_with(|| OpenStrike {
                c: Collision {
                    obstacle: names(o),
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
                    max_hinge_angle: 0.0,
                    buckled: false,
                    body_delta_omega: 0.0,
                    mean_x: 0.0,
                    force_history: vec![(t - h, 0.0)],
                    moment_history: vec![],
                },
                body_omega_start: body_omega,
                x_impulse: 0.0,
                last_t: t - h,
                last_m: mb,
                released_at: None,
            });
            if oc.released_at.take().is_some() {
                oc.c.contact_intervals += 1;
                oc.c.force_history.push((t - h, 0.0));
            }
            let c2 = &mut oc.c;
            c2.end = t;
            c2.impulse += c.transverse_force * h;
            c2.normal_impulse += c.normal_force * h;
            oc.x_impulse += c.transverse_force.abs() * h * c.x_m;
            c2.peak_force = c2.peak_force.max(c.transverse_force.abs());
            c2.force_history.push((t, c.transverse_force));
            if c2.force_history.len() > MAX_HISTORY {
                // a sustained contact: every other point, the first kept
                let mut i = 0;
                c2.force_history.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
            }
        }
        // every open strike (in contact or in a short separation) follows the wing
        for (o, slot) in self.open.iter_mut().enumerate() {
            let Some(oc) = slot else { continue };
            if !self.touched[o] {
                match oc.released_at {
                    None => {
                        oc.released_at = Some(t - h);
                        oc.c.force_history.push((t - h, 0.0));
                    }
                    Some(r) if t - r > self.strike_gap_s => {
                        let done = slot.take().unwrap();
                        self.collisions.push(done.close(body_omega));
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
                c.max_hinge_angle = c.max_hinge_angle.max(theta);
                c.buckled |= wing.buckled;
                c.moment_history.push((t, mb));
            }
            oc.last_t = t;
            oc.last_m = mb;
        }
    }

    /// Closes the strikes still open at the end of the run.
    pub fn finish(&mut self, body_omega: f64) {
        for slot in self.open.iter_mut() {
            if let Some(oc) = slot.take() {
                self.collisions.push(oc.close(body_omega));
            }
        }
        self.collisions.sort_by(|a, b| a.start.total_cmp(&b.start));
    }
}
