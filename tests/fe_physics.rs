//! The FE core against exact and independent results.

use wingstrike::fe::model::FIXED;
use wingstrike::fe::newmark::SwitchMode;
use wingstrike::fe::*;
use wingstrike::study::pulse::{run_pulse, PulseSpec};

fn wing() -> WingParams {
    WingParams::yellowjacket_dried()
}

fn configs() -> [(WingCase, HingeState); 3] {
    [
        (WingCase::Homog, HingeState::Intact),
        (WingCase::Cb, HingeState::Intact),
        (WingCase::Buckle, HingeState::Buckled { positive: true }),
    ]
}

fn fe_hz(w: &WingParams, case: WingCase, s: HingeState, n: usize) -> Vec<f64> {
    let mut w = w.clone();
    w.elements = n;
    WingModel::with_damping(&w, case, DampingSpec::Coefficients(Rayleigh::NONE))
        .unwrap()
        .natural_frequencies_hz(s, 4)
        .unwrap()
}

#[test]
fn frequencies_converge_to_exact_at_fourth_order() {
    let w = wing();
    for (case, s) in configs() {
        let ex = exact::natural_frequencies_hz(&w, case, s.is_buckled(), 4);
        let err = |n| -> Vec<f64> {
            fe_hz(&w, case, s, n)
                .iter()
                .zip(&ex)
                .map(|(a, b)| (a - b) / b)
                .collect()
        };
        let (e8, e16) = (err(8), err(16));
        for k in 0..4 {
            // consistent-mass Hermite elements converge from above as h^4
            assert!(
                e8[k] > 0.0 && e16[k] > 0.0,
                "{case:?} mode {k}: FE must bound from above"
            );
            let order = (e8[k] / e16[k]).log2();
            assert!(
                (3.7..4.3).contains(&order),
                "{case:?} mode {}: observed order {order}",
                k + 1
            );
        }
        for (k, e) in err(100).iter().enumerate() {
            assert!(
                e.abs() < 2e-7,
                "{case:?} mode {}: error {e} at 100 elements",
                k + 1
            );
        }
    }
}

#[test]
fn homogeneous_wing_is_the_stiff_spring_limit() {
    let w = wing();
    let mut stiff = w.clone();
    stiff.hinge.k_t_nm_per_rad = 1e3;
    let h = exact::natural_frequencies_hz(&w, WingCase::Homog, false, 4);
    let c = exact::natural_frequencies_hz(&stiff, WingCase::Cb, false, 4);
    for k in 0..4 {
        assert!(
            (c[k] / h[k] - 1.0).abs() < 1e-6,
            "mode {k}: {} vs {}",
            c[k],
            h[k]
        );
    }
    // a series spring can only lower the first frequency (why 798 Hz is unreachable)
    let cb = exact::natural_frequencies_hz(&w, WingCase::Cb, false, 1)[0];
    assert!(cb < h[0]);
}

#[test]
fn unequal_sections_match_exact_determinant() {
    let mut w = wing();
    w.beam2.diameter_m = 70e-6;
    w.beam2.youngs_modulus_pa = 2.0e9;
    w.beam2.density_kg_m3 = 1200.0;
    w.beam1.diameter_m = 120e-6;
    for (case, s) in configs() {
        let ex = exact::natural_frequencies_hz(&w, case, s.is_buckled(), 4);
        let fe = fe_hz(&w, case, s, 200);
        for k in 0..4 {
            assert!(
                ((fe[k] - ex[k]) / ex[k]).abs() < 1e-6,
                "{case:?} mode {}: FE {} exact {}",
                k + 1,
                fe[k],
                ex[k]
            );
        }
    }
}

#[test]
fn rigid_rotation_is_in_the_null_space_of_k() {
    for (case, s) in configs() {
        let m = WingModel::new(&wing(), case).unwrap();
        let r = m.rigid_rotation();
        let mut kr = vec![0.0; m.n_dofs()];
        m.stiffness(s).mul_acc(&r, &mut kr);
        let scale = m.elements[0].ei / m.elements[0].length.powi(2);
        assert!(kr.iter().all(|v| v.abs() < 1e-9 * scale), "{case:?}");
    }
}

#[test]
fn rayleigh_damping_gives_ten_percent_on_modes_one_and_two() {
    for case in [WingCase::Homog, WingCase::Cb] {
        let m = WingModel::new(&wing(), case).unwrap();
        let f = m.natural_frequencies_hz(HingeState::Intact, 3).unwrap();
        for hz in &f[..2] {
            let z = m.damping[0].ratio_at(2.0 * std::f64::consts::PI * hz);
            assert!((z - 0.10).abs() < 1e-12, "{case:?}: ζ = {z}");
        }
        assert!(m.damping[0].ratio_at(2.0 * std::f64::consts::PI * f[2]) > 0.10);
    }
}

#[test]
fn static_tip_load_equals_closed_form() {
    let mut w = wing();
    w.beam2.diameter_m = 80e-6; // unequal sections exercise the piecewise integral
    for (case, s) in configs() {
        for n in [2, 10, 100] {
            let mut wn = w.clone();
            wn.elements = n;
            let m = WingModel::new(&wn, case).unwrap();
            let p = -1e-3;
            let mut f = vec![0.0; m.n_dofs()];
            m.add_point_force(&mut f, w.total_length_m(), p).unwrap();
            let q = m.static_solve(s, &f).unwrap();
            let ex = exact::static_tip_load(&w, case, s.is_buckled(), p);
            let rel = |a: f64, b: f64| ((a - b) / b).abs();
            // Hermite elements are nodally exact here; the tolerance is the round-off of a
            // stiffness whose condition number grows as N⁴
            let tol = 1e-13 * (n as f64).powi(4);
            assert!(
                rel(m.tip_deflection(&q), ex.tip_deflection_m) < tol,
                "{case:?} N={n}: tip {:e}",
                rel(m.tip_deflection(&q), ex.tip_deflection_m)
            );
            assert!(
                rel(m.base_moment(&q), ex.base_moment_nm) < tol,
                "{case:?} N={n}: base moment"
            );
            if case.has_hinge() {
                assert!(
                    rel(m.hinge_angle(&q), ex.hinge_angle_rad) < tol,
                    "{case:?} N={n}: hinge angle"
                );
            }
            // flexibility at an interior point (the load-cell position of the static tests)
            let x = m.nodes_x[(0.8 * n as f64) as usize];
            let mut f = vec![0.0; m.n_dofs()];
            m.add_point_force(&mut f, x, p).unwrap();
            let q = m.static_solve(s, &f).unwrap();
            let st = loads::PointStencil::at(&m, x).unwrap();
            let want = p * exact::static_flexibility(&w, case, s.is_buckled(), x, x);
            assert!(
                rel(st.interpolate(&q), want) < tol,
                "{case:?} N={n}: deflection at a node inside the wing"
            );
        }
    }
}

#[test]
fn linear_pulse_matches_modal_superposition() {
    let w = wing();
    for case in [WingCase::Homog, WingCase::Cb] {
        for td in [0.01, 0.02, 0.10] {
            let mut spec = PulseSpec::paper(case, td);
            spec.steps = 2000;
            let r = run_pulse(&w, &spec).unwrap();
            let pulse = HalfSinePulse::paper(&w, td, 150.0);
            let ex = exact::ExactPulseResponse::new(&w, case, &pulse, 0.10, 60);
            let (dl, pk) = ex.impulse_and_peak();
            let rel = |a: f64, b: f64| ((a - b) / b).abs();
            assert!(
                rel(r.peak_moment, pk) < 2e-5,
                "{case:?} {td}: M_peak {} vs {pk}",
                r.peak_moment
            );
            assert!(
                rel(r.angular_impulse, dl) < 1e-4,
                "{case:?} {td}: ΔL {} vs {dl}",
                r.angular_impulse
            );
            assert!(
                rel(r.tip_deflection_end, ex.tip_deflection(pulse.duration_s)) < 1e-5,
                "{case:?} {td}: tip"
            );
        }
    }
}

/// Exact time integration of the FE system itself (all its modes, Duhamel): Newmark's error
/// in M_base(T_d) falls as h².
#[test]
fn newmark_converges_at_second_order_to_exact_time_integration() {
    let mut w = wing();
    w.elements = 20;
    let m = WingModel::new(&w, WingCase::Cb).unwrap();
    let kd = m.stiffness(HingeState::Intact).trailing(FIXED).to_dense();
    let md = m.mass.trailing(FIXED).to_dense();
    let l = md.clone().cholesky().unwrap().l();
    let li = l.clone().try_inverse().unwrap();
    let eig = (&li * &kd * li.transpose()).symmetric_eigen();
    let phi = li.transpose() * &eig.eigenvectors; // M-orthonormal FE modes
    let pulse = HalfSinePulse::paper(&w, 0.02, 150.0);
    let tip = m.tip_w - FIXED;
    let e0 = &m.elements[0];
    let terms: Vec<exact::ModalTerm> = (0..eig.eigenvalues.len())
        .map(|j| {
            let om = eig.eigenvalues[j].sqrt();
            let (w1, t1) = (phi[(0, j)], phi[(1, j)]);
            exact::ModalTerm {
                omega: om,
                zeta: m.damping[0].ratio_at(om),
                participation: phi[(tip, j)],
                output_coeff: e0.end_moments([0.0, 0.0, w1, t1]).0,
            }
        })
        .collect();
    let exact_end =
        exact::half_sine_response(&terms, -pulse.f_max_n, pulse.duration_s, pulse.duration_s);
    let err = |steps: usize| {
        let integ =
            Integrator::average_acceleration(m.clone(), pulse.duration_s / steps as f64).unwrap();
        let st_tip = loads::PointStencil::at(&m, pulse.x_m).unwrap();
        let mut load = |t: f64, f: &mut [f64]| st_tip.add(f, pulse.force(t));
        let mut st = integ.rest_state(&mut load);
        for _ in 0..steps {
            integ.step(&mut st, &mut load).unwrap();
        }
        (m.base_moment(&st.q) - exact_end).abs() / exact_end.abs()
    };
    let (e1, e2, e3) = (err(250), err(500), err(1000));
    let (p1, p2) = ((e1 / e2).log2(), (e2 / e3).log2());
    assert!(
        (1.8..2.2).contains(&p1) && (1.8..2.2).contains(&p2),
        "orders {p1}, {p2} (errors {e1:e} {e2:e} {e3:e})"
    );
}

#[test]
fn energy_and_angular_momentum_balances_close() {
    let w = wing();
    for case in [WingCase::Homog, WingCase::Cb, WingCase::Buckle] {
        for sw in [SwitchMode::EndOfStep, SwitchMode::EventLocation] {
            for td in [0.01, 0.02, 0.10] {
                let mut spec = PulseSpec::paper(case, td);
                spec.theta_c_rad = Some(2f64.to_radians());
                spec.switch = sw;
                let r = run_pulse(&w, &spec).unwrap();
                assert!(
                    r.energy_error.abs() < 1e-8,
                    "{case:?} {sw:?} {td}: energy residual {}",
                    r.energy_error
                );
                assert!(
                    r.momentum_balance_error.abs() < 1e-8,
                    "{case:?} {sw:?} {td}: momentum residual {}",
                    r.momentum_balance_error
                );
                if case == WingCase::Buckle {
                    assert!(r.buckled_at_frac.is_some());
                    // buckling drops the spring energy by ½(1−α)k_T θc² (exactly, with event location)
                    let d = 0.5
                        * (1.0 - w.hinge.alpha)
                        * w.hinge.k_t_nm_per_rad
                        * 2f64.to_radians().powi(2);
                    let unbuckles = r.events.iter().any(|e| !e.to.is_buckled());
                    if !unbuckles {
                        let tol = if sw == SwitchMode::EventLocation {
                            1e-6
                        } else {
                            0.1
                        };
                        assert!(
                            (r.hinge_dissipation / d - 1.0).abs() < tol,
                            "{sw:?} {td}: hinge dissipation {} vs {d}",
                            r.hinge_dissipation
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn event_location_lands_on_the_critical_angle() {
    let w = wing();
    let mut spec = PulseSpec::paper(WingCase::Buckle, 0.02);
    spec.theta_c_rad = Some(5f64.to_radians());
    spec.switch = SwitchMode::EventLocation;
    let r = run_pulse(&w, &spec).unwrap();
    let ev = r
        .events
        .iter()
        .find(|e| e.to.is_buckled())
        .expect("buckles");
    assert!(
        (ev.hinge_angle.abs() - 5f64.to_radians()).abs() < 1e-10,
        "θ at event {}",
        ev.hinge_angle.to_degrees()
    );
    // the located time lies inside the step in which end-of-step switching buckled
    spec.switch = SwitchMode::EndOfStep;
    let r2 = run_pulse(&w, &spec).unwrap();
    let t_end = r2.buckled_at_frac.unwrap();
    let frac = r.buckled_at_frac.unwrap();
    assert!(
        frac <= t_end && frac > t_end - 1.0 / 500.0 - 1e-12,
        "{frac} vs {t_end}"
    );
}

#[test]
fn buckled_wing_follows_cb_until_it_buckles() {
    let w = wing();
    let mut spec = PulseSpec::paper(WingCase::Buckle, 0.02);
    spec.record = true;
    spec.theta_c_rad = Some(5f64.to_radians());
    let b = run_pulse(&w, &spec).unwrap();
    let mut spec_cb = PulseSpec::paper(WingCase::Cb, 0.02);
    spec_cb.record = true;
    let c = run_pulse(&w, &spec_cb).unwrap();
    let (sb, sc) = (b.series.unwrap(), c.series.unwrap());
    let k = sb.hinge_buckled.iter().position(|&s| s == 1).unwrap();
    for i in 0..=k {
        assert_eq!(sb.base_moment[i], sc.base_moment[i]);
    }
    assert!(
        sb.hinge_angle[k].abs() > 5f64.to_radians()
            && sb.hinge_angle[k - 1].abs() <= 5f64.to_radians()
    );
    assert_ne!(sb.base_moment[k + 1], sc.base_moment[k + 1]);
}

#[test]
fn reported_energy_terms_add_up() {
    let mut spec = PulseSpec::paper(WingCase::Buckle, 0.02);
    spec.theta_c_rad = Some(3f64.to_radians());
    let r = run_pulse(&wing(), &spec).unwrap();
    let sum = r.kinetic_energy
        + r.strain_energy_beams
        + r.strain_energy_spring
        + r.damping_dissipation
        + r.hinge_dissipation;
    assert!(
        (r.work_of_load - sum).abs() < 1e-9 * r.work_of_load.abs(),
        "W = {} vs T+U+D = {sum}",
        r.work_of_load
    );
    assert!(
        r.kinetic_energy > 0.0
            && r.strain_energy_beams > 0.0
            && r.damping_dissipation > 0.0
            && r.hinge_dissipation > 0.0
    );
}

/// A costal break as soft as the wing files allow (k_T = 1e-8 N·m/rad, α = 1e-4: the buckled
/// hinge's mode below 1 Hz, 2000× below the beams' first) is found by the exact solution too (its scan once started
/// above it, and paired every FE mode with the next exact one).
#[test]
fn a_very_soft_hinge_keeps_fe_and_exact_modes_paired() {
    let mut w = WingParams::yellowjacket_dried();
    w.hinge.k_t_nm_per_rad = 1e-8;
    w.hinge.alpha = 1e-4;
    let m = wingstrike::study::modal::run_modal(&w, 3, Deflection::Small).unwrap();
    for c in &m.configurations {
        for (fe, ex) in c.fe_hz.iter().zip(&c.exact_hz) {
            assert!(
                (fe / ex - 1.0).abs() < 1e-3,
                "{}: FE {fe} Hz, exact {ex} Hz",
                c.name
            );
        }
    }
    let buckled = m
        .configurations
        .iter()
        .find(|c| c.name == "buckled")
        .unwrap();
    assert!(buckled.exact_hz[0] < 1.0, "{:?}", buckled.exact_hz);
}

/// The hinge dashpot alone (wing file `[hinge] damping_ratio = 0.05`): with beams 70 times
/// stiffer than the vein, a spring 700 times softer and no Rayleigh damping, the wing's only
/// slow mode is the distal beam turning rigidly about the hinge, I θ̈ + c θ̇ + k θ = 0 with
/// I = ρA₂L₂³/3. Started with a hinge rate θ̇₀ it decays with the set ζ (log decrement over five
/// periods, to 1e-3 of ζ) and follows θ = (θ̇₀/ω_d) e^(−ζωt) sin ω_d t (to 2e-3 of the amplitude
/// over ten periods); the ledger's hinge dissipation equals ∫c θ̇² dt of the history (midpoint
/// rule, to 1e-9) and closes T + U + D = T₀ (to 1e-5; measured 1e-6, the stiff beams' round-off).
#[test]
fn the_hinge_dashpot_decays_the_hinge_mode_as_the_closed_form() {
    let mut w = wing();
    // stiff beams and a soft spring: the hinge mode's coupling to the beams' bending,
    // (ω_h/ω_beam)², falls to 3e-5
    w.beam1.youngs_modulus_pa = 1e11;
    w.beam2.youngs_modulus_pa = 1e11;
    w.hinge.k_t_nm_per_rad = 1e-8;
    w.damping_ratio = 0.0;
    let zeta = 0.05;
    w.hinge.damping_nms_per_rad = zeta * w.hinge_critical_damping();
    let (k, l1, l2) = (w.hinge.k_t_nm_per_rad, w.beam1.length_m, w.beam2.length_m);
    let inertia = w.beam2.rho_a() * l2.powi(3) / 3.0;
    let omega = (k / inertia).sqrt();
    let omega_d = omega * (1.0 - zeta * zeta).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let h = period / 2000.0;
    let model = WingModel::new(&w, WingCase::Cb).unwrap();
    let hd = model.hinge.unwrap();
    let integ = Integrator::average_acceleration(model, h)
        .unwrap()
        .with_energy_tracking(true);
    // the distal beam turning about the hinge at −θ̇₀ (so θ = θ⁻ − θ⁺ grows at θ̇₀): from θ⁺ on,
    // the DOFs alternate θ (rate −θ̇₀) and w (rate −θ̇₀ (x − L1), x read off the rigid rotation)
    let r = integ.model().rigid_rotation();
    let rate0 = 1.0;
    let mut v = vec![0.0; r.len()];
    for kk in hd.theta_plus..r.len() {
        v[kk] = if (kk - hd.theta_plus).is_multiple_of(2) {
            -rate0
        } else {
            -rate0 * (r[kk] - l1)
        };
    }
    let mut st = integ.state_from(
        0.0,
        vec![0.0; r.len()],
        v,
        HingeState::Intact,
        &mut |_, _| {},
    );
    let t0_energy = integ.kinetic_energy(&st);
    let amp = rate0 / omega_d;
    let c = w.hinge.damping_nms_per_rad;
    let (mut worst, mut quad) = (0.0f64, 0.0);
    let mut theta_prev = 0.0;
    // the largest θ of each damped period
    let period_d = 2.0 * std::f64::consts::PI / omega_d;
    let mut peaks = [0.0f64; 12];
    let steps = 20_000;
    for _ in 0..steps {
        integ.step(&mut st, &mut |_, _| {}).unwrap();
        let t = st.t;
        let exact = amp * (-zeta * omega * t).exp() * (omega_d * t).sin();
        worst = worst.max((integ.model().hinge_angle(&st.q) - exact).abs());
        // ∫cθ̇² dt by the midpoint rule, θ̇ from the angle history (the start excites the stiff
        // beams' modes, unresolved at this step: their rates alternate from step to step, and a
        // trapezoidal sum of θ̇² at the nodes would count that)
        let theta = integ.model().hinge_angle(&st.q);
        let rate_mid = (theta - theta_prev) / h;
        quad += h * c * rate_mid * rate_mid;
        theta_prev = theta;
        let k = (t / period_d) as usize;
        peaks[k] = peaks[k].max(integ.model().hinge_angle(&st.q));
    }
    // the decay: ζ from the log decrement over the first five peaks
    let n = 5;
    let delta = (peaks[0] / peaks[n - 1]).ln() / (n - 1) as f64;
    let zeta_fe = delta / (4.0 * std::f64::consts::PI.powi(2) + delta * delta).sqrt();
    assert!(
        (zeta_fe - zeta).abs() < 1e-3 * zeta,
        "ζ from the decay {zeta_fe}"
    );
    // the whole history (the FE mode takes a little less of the initial rate than the rigid
    // distal beam's: measured 7.6e-4 of the amplitude at worst)
    assert!(worst < 2e-3 * amp, "worst {:.3e} of {amp:.3e}", worst);
    // the ledger's sum is h·c·θ̇̄² (midpoint rates); the trapezoidal ∫cθ̇² dt of the history
    // differs by the stiff beams' unresolved vibration the start excites (ω_beam·h ≈ 8):
    // measured 0.4 %
    let d = st.energy.hinge_damping_dissipation;
    assert!(
        (d - quad).abs() < 1e-2 * d,
        "ledger {d:e} vs quadrature {quad:e}"
    );
    // without Rayleigh damping all the damping is the dashpot's, and the balance closes
    assert_eq!(d, st.energy.damping_dissipation);
    let (ub, us) = integ.strain_energy(&st);
    let t1 = integ.kinetic_energy(&st);
    assert!(
        (t1 + ub + us + d - t0_energy).abs() < 1e-5 * t0_energy,
        "{t1} + {ub} + {us} + {d} vs {t0_energy}"
    );
    // ten periods at ζ = 0.05: most of the energy gone
    assert!(d > 0.9 * t0_energy);
}

/// The snap at buckling (`[hinge] snap_fraction = 0.5`) takes half the spring energy released
/// at each buckling, ½(1 − α)k_Tθc², from the wing's motion, small and large wing, with event
/// location; the ledger (kinetic and strain energy from the state) still closes.
#[test]
fn the_snap_takes_the_set_fraction_of_the_released_spring_energy() {
    let mut w = wing();
    w.hinge.snap_fraction = 0.5;
    let tc = 5f64.to_radians();
    let released = 0.5 * (1.0 - w.hinge.alpha) * w.hinge.k_t_nm_per_rad * tc * tc;
    for deflection in [Deflection::Small, Deflection::Large] {
        let mut spec = PulseSpec::paper(WingCase::Buckle, 0.02);
        spec.theta_c_rad = Some(tc);
        spec.switch = SwitchMode::EventLocation;
        spec.deflection = deflection;
        let r = run_pulse(&w, &spec).unwrap();
        let bucklings = r.events.iter().filter(|e| e.to.is_buckled()).count();
        assert!(bucklings >= 1);
        let expected = 0.5 * released * bucklings as f64;
        assert!(
            (r.snap_dissipation - expected).abs() < 1e-6 * expected,
            "{deflection:?}: snap took {:e}, expected {expected:e}",
            r.snap_dissipation
        );
        let tol = if deflection == Deflection::Small {
            1e-8
        } else {
            1e-5
        };
        assert!(
            r.energy_error.abs() < tol,
            "{deflection:?}: {}",
            r.energy_error
        );
        // and it changed the response against no snap
        let mut plain = w.clone();
        plain.hinge.snap_fraction = 0.0;
        let r0 = run_pulse(&plain, &spec).unwrap();
        assert!(r0.snap_dissipation == 0.0 && r0.angular_impulse != r.angular_impulse);
    }
}

/// The hinge dashpot's stiff limit: as c → ∞ the hinge cannot turn within the pulse, and the
/// costal-break wing becomes the homogeneous one (same Rayleigh coefficients on both, here none).
/// The difference falls as 1/c, both beam theories.
#[test]
fn a_locked_hinge_dashpot_turns_the_costal_break_wing_into_the_homogeneous_one() {
    let w = wing();
    for deflection in [Deflection::Small, Deflection::Large] {
        let mut spec = PulseSpec::paper(WingCase::Homog, 0.02);
        spec.deflection = deflection;
        spec.damping = Some(DampingSpec::Coefficients(Rayleigh {
            mass_coeff: 0.0,
            stiffness_coeff: 0.0,
        }));
        let homog = run_pulse(&w, &spec).unwrap();
        spec.case = WingCase::Cb;
        let gap = |zeta: f64| {
            let mut wz = w.clone();
            wz.hinge.damping_nms_per_rad = zeta * w.hinge_critical_damping();
            let r = run_pulse(&wz, &spec).unwrap();
            assert_eq!(r.hinge_damping_dissipation > 0.0, zeta > 0.0);
            (
                (r.angular_impulse / homog.angular_impulse - 1.0).abs(),
                (r.peak_moment / homog.peak_moment - 1.0).abs(),
            )
        };
        let (free, _) = gap(0.0);
        let (d1, m1) = gap(100.0);
        let (d2, m2) = gap(1000.0);
        assert!(
            free > 0.1,
            "{deflection:?}: the free hinge differs by {free}"
        );
        assert!(d1 < 1e-3 && m1 < 1e-3, "{deflection:?}: {d1} {m1}");
        for (a, b) in [(d1, d2), (m1, m2)] {
            let ratio = a / b;
            assert!(
                (7.0..14.0).contains(&ratio),
                "{deflection:?}: gap ratio {ratio} for 10× the dashpot (1/c expected)"
            );
        }
    }
}
