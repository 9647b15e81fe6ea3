//! The command line: a thin layer over the library's studies.

use crate::api::{self, WingSource};
use crate::error::{Error, Result};
use crate::fe::{Deflection, WingCase, WingParams};
use crate::report::OutDir;
use crate::sandbox::{self, scene::Scene};
use crate::study::output;
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "wingstrike",
    version,
    about = "Insect wings with a costal-break hinge striking vegetation: the FE model and the studies of Jankauski et al. (2022)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Args, Debug, Clone)]
pub struct WingArgs {
    /// TOML wing file (every parameter; see README, "Wing files").
    #[arg(long, value_name = "FILE")]
    pub wing: Option<PathBuf>,
    /// Built-in wing when no file is given.
    #[arg(long, default_value = "yellowjacket-dried")]
    pub preset: String,
}

impl WingArgs {
    pub fn load(&self) -> Result<WingParams> {
        api::load_wing(&match &self.wing {
            Some(p) => WingSource::File(p),
            None => WingSource::Preset(&self.preset),
        })
    }
}

/// The beam theory of a study.
#[derive(Args, Debug, Clone)]
pub struct TheoryArgs {
    /// small (the paper's Euler-Bernoulli wing) or large (co-rotational); default: the wing file's, else small.
    #[arg(long, value_parser = deflection_parser())]
    pub deflection: Option<Deflection>,
}

impl TheoryArgs {
    pub fn resolve(&self, w: &WingParams) -> Deflection {
        self.deflection
            .or(w.deflection)
            .unwrap_or(Deflection::Small)
    }
}

fn case_parser() -> impl clap::builder::TypedValueParser<Value = WingCase> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(["homog", "cb", "buckle"]).map(|s| match s.as_str() {
        "homog" => WingCase::Homog,
        "cb" => WingCase::Cb,
        _ => WingCase::Buckle,
    })
}

fn deflection_parser() -> impl clap::builder::TypedValueParser<Value = Deflection> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(["small", "large"]).map(|s| match s.as_str() {
        "small" => Deflection::Small,
        _ => Deflection::Large,
    })
}

#[derive(Args, Debug, Clone)]
pub struct OutputArgs {
    /// Print one JSON object to stdout instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Write CSV tables and time series into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Natural frequencies (FE and exact) and mode shapes of the homogeneous, intact and buckled wing (Fig. 7).
    Modal {
        /// Element count (default: the wing's, 100 for the preset).
        #[arg(long)]
        elements: Option<usize>,
        #[arg(long, default_value_t = 4)]
        modes: usize,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        theory: TheoryArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Fig. 3: frequencies 1-4 against element count, and the dynamic convergence of a buckling run.
    Convergence {
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        theory: TheoryArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// One half-sine tip pulse run (paper §4.2).
    Pulse {
        /// homog (no costal break), cb (never buckles) or buckle.
        #[arg(long, value_parser = case_parser())]
        case: WingCase,
        /// Pulse duration T_d as a fraction of the wingbeat period T_wb (0.02 = 2 %).
        #[arg(long)]
        td_frac: f64,
        /// Critical hinge angle [deg] (default: the wing's).
        #[arg(long, allow_negative_numbers = true)]
        theta_c_deg: Option<f64>,
        #[arg(long, default_value_t = 500)]
        steps: usize,
        /// Element count (default: the wing's, 100 for the preset).
        #[arg(long)]
        elements: Option<usize>,
        /// Locate hinge transitions inside a step instead of switching at its end.
        #[arg(long)]
        event_location: bool,
        #[command(flatten)]
        theory: TheoryArgs,
        /// Large deflection: the tip load turns with the tip section (default: dead, along -w of the undeformed wing).
        #[arg(long)]
        follower: bool,
        /// Large deflection: HHT-alpha numerical dissipation in [0, 1/3] (0: average acceleration).
        #[arg(long, default_value_t = 0.0)]
        hht_alpha: f64,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Fig. 8: theta_c sweep for T_d = 1, 2, 10 % with the cb and homog wings beside.
    Sweep {
        #[arg(long, default_value_t = 500)]
        steps: usize,
        #[command(flatten)]
        theory: TheoryArgs,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Static tests: Fig. 6 (trimmed, intact: the base turned in steps into a load cell, loading
    /// then unloading) and tip-load (a dead tip force, beside the exact solution).
    Static {
        /// trimmed, intact (Fig. 6) or tip-load.
        #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(["trimmed", "intact", "tip-load"]))]
        test: String,
        /// Fig. 6: load-cell position X [m] along the wing (trimmed: 0 < X <= L1; intact: L1 < X <= L).
        #[arg(long, allow_negative_numbers = true)]
        load_cell_x: Option<f64>,
        /// tip-load: the force [N] across the undeformed span (positive along -w).
        #[arg(long, allow_negative_numbers = true)]
        tip_force_n: Option<f64>,
        /// tip-load: homog, cb (intact hinge) or buckled (hinge at alpha k_T).
        #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(["homog", "cb", "buckled"]))]
        case: Option<String>,
        #[command(flatten)]
        theory: TheoryArgs,
        /// Largest base angle [deg] if the hinge does not buckle first.
        #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
        max_angle_deg: f64,
        #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
        step_deg: f64,
        /// intact: run the protocol dynamically, the base turning at this rate [deg/s] (small
        /// wing; with the wing file's hinge dashpot and snap); the slow limit is the static test.
        #[arg(long, allow_negative_numbers = true)]
        rate_deg_per_s: Option<f64>,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Table 1: E from the trimmed test, then k_T, alpha and theta_c from the intact test.
    Fit {
        /// CSV `base_angle_deg,force_n,phase` of the trimmed test.
        #[arg(long, value_name = "FILE")]
        trimmed: PathBuf,
        #[arg(long, allow_negative_numbers = true)]
        trimmed_load_cell_x: f64,
        /// CSV of the intact test.
        #[arg(long, value_name = "FILE")]
        intact: PathBuf,
        #[arg(long, allow_negative_numbers = true)]
        intact_load_cell_x: f64,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// The paper's open question (§5): the base turns the wing into a post at r < L; does
    /// buckling clear it with a smaller base angle and a lower peak stress? (large deflection)
    Clearance {
        /// Post position r/L along the span.
        #[arg(long, allow_negative_numbers = true, default_value_t = 0.9)]
        radius_frac: f64,
        #[arg(long, allow_negative_numbers = true, default_value_t = 100e-6)]
        post_radius_m: f64,
        /// Coulomb friction coefficient between wing and post.
        #[arg(long, allow_negative_numbers = true, default_value_t = 0.3)]
        friction: f64,
        /// Adhesive pull-off force per node [N] (0: none).
        #[arg(long, allow_negative_numbers = true, default_value_t = 0.0)]
        pull_off_n: f64,
        #[arg(long, allow_negative_numbers = true, default_value_t = 200.0)]
        stiffness_n_per_m: f64,
        /// Base rotation rate [rad/s] (default: the paper's 2π·150).
        #[arg(long, allow_negative_numbers = true)]
        rate_rad_per_s: Option<f64>,
        /// Critical angles [deg] of the buckling wing, comma-separated.
        #[arg(
            long,
            allow_negative_numbers = true,
            value_delimiter = ',',
            default_value = "2,4,6,8,10,12,15,19.1"
        )]
        theta_c_deg: Vec<f64>,
        #[arg(long, allow_negative_numbers = true, default_value_t = 2e-7)]
        time_step_s: f64,
        /// Largest base rotation after first contact [deg].
        #[arg(long, allow_negative_numbers = true, default_value_t = 70.0)]
        max_base_angle_deg: f64,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// A rate-dependent costal break: the Fig. 8 pulses and a clearance case with the hinge
    /// dashpot (zeta_h of the hinge mode's critical damping) and the snap at buckling.
    HingeDissipation {
        /// Critical hinge angle of the buckling wing in the pulses [deg].
        #[arg(long, allow_negative_numbers = true, default_value_t = 2.0)]
        theta_c_deg: f64,
        /// Hinge dashpot ratios zeta_h, comma-separated.
        #[arg(
            long,
            allow_negative_numbers = true,
            value_delimiter = ',',
            default_value = "0,0.05,0.1,0.2,0.5,1,2"
        )]
        damping_ratio: Vec<f64>,
        /// Snap fractions of the spring energy released at buckling, comma-separated.
        #[arg(
            long,
            allow_negative_numbers = true,
            value_delimiter = ',',
            default_value = "0,0.5,1"
        )]
        snap_fraction: Vec<f64>,
        #[arg(long, default_value_t = 500)]
        steps: usize,
        /// Critical angle of the buckling wing in the clearance case [deg].
        #[arg(long, allow_negative_numbers = true, default_value_t = 6.0)]
        clearance_theta_c_deg: f64,
        /// Pulses only.
        #[arg(long)]
        no_clearance: bool,
        #[command(flatten)]
        theory: TheoryArgs,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// An ensemble: a base scene, pulse or clearance case run over grid axes and random draws
    /// (see docs/ensembles.md); in parallel here, or a shard of it (Slurm job arrays).
    Ensemble {
        /// Ensemble file (TOML).
        file: PathBuf,
        /// Ensemble directory: results.csv, statistics and figures (a shard: its records).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Run shard K of N (K/N, 1 <= K <= N), or `slurm`: K and N from the job array.
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Print run ID's fully resolved document and stop.
        #[arg(long, value_name = "ID")]
        show_run: Option<usize>,
        /// Print an sbatch job-array script running the ensemble as --shards shards into --out.
        #[arg(long)]
        slurm_script: bool,
        /// Slurm: the number of shards (array tasks).
        #[arg(long, default_value_t = 4)]
        shards: usize,
        /// Slurm: partition (default: the cluster's).
        #[arg(long)]
        partition: Option<String>,
        /// Slurm: time limit per task (HH:MM:SS or D-HH:MM:SS).
        #[arg(long, default_value = "01:00:00")]
        time: String,
        /// Slurm: account to charge (default: the user's).
        #[arg(long)]
        account: Option<String>,
        /// Slurm: CPUs per task (the shard's threads).
        #[arg(long, default_value_t = 2)]
        cpus: usize,
        /// Checkpoint each scene run in progress every T seconds of wall time (a SIGTERM or
        /// Ctrl-C always checkpoints them and exits 75; the shard's next start resumes them).
        #[arg(long, value_name = "T")]
        checkpoint_every_s: Option<f64>,
        /// Print the summary as one JSON object instead of tables.
        #[arg(long)]
        json: bool,
    },
    /// Merge an ensemble's shards in DIR into DIR/results.csv (the same bytes as one machine's run).
    Merge {
        dir: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Validation of the large-deflection wing: the spin-up of Simo & Vu-Quoc (1986), beside the
    /// rotating-frame linear model without geometric stiffening.
    Spinup {
        /// Final rates Omega [rad/s], comma-separated (ramp time 15 s).
        #[arg(
            long,
            allow_negative_numbers = true,
            value_delimiter = ',',
            default_value = "4,6,10"
        )]
        omega: Vec<f64>,
        #[arg(long, allow_negative_numbers = true, default_value_t = 30.0)]
        t_end_s: f64,
        #[arg(long, allow_negative_numbers = true, default_value_t = 0.005)]
        time_step_s: f64,
        #[arg(long, default_value_t = 20)]
        elements: usize,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Run a scene: the FE wing, flapped into Rapier obstacles; collisions from contact. With
    /// --out, SIGTERM or Ctrl-C stops it with a checkpoint (exit status 75), and
    /// `run --resume DIR` goes on from the last one.
    Run {
        /// Scene file (TOML; see docs/scenes.md); not with --resume.
        #[arg(required_unless_present = "resume")]
        scene: Option<PathBuf>,
        /// Also write a self-contained HTML viewer (into --out, or <scene>-view.html here).
        #[arg(long)]
        view: bool,
        /// With --out: write a checkpoint into DIR.partial every T seconds of wall time.
        #[arg(long, value_name = "T")]
        checkpoint_every_s: Option<f64>,
        /// Resume the run that was stopped while writing DIR from its last checkpoint.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["scene", "view"])]
        resume: Option<PathBuf>,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Each collision of a scene beside the half-sine pulse of the same impulse and duration.
    Compare {
        scene: PathBuf,
        /// Print one JSON object to stdout instead of tables.
        #[arg(long)]
        json: bool,
        /// Write compare.json and the force histories' figure into this directory.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Write the HTML viewer of a run directory made by `run --out` (RUN_DIR/view.html).
    View { run_dir: PathBuf },
    /// The main job: every study, and the reproduction table against the paper.
    Paper {
        #[command(flatten)]
        wing: WingArgs,
        /// Print one JSON object to stdout instead of tables.
        #[arg(long)]
        json: bool,
        /// Report directory.
        #[arg(long, value_name = "DIR", default_value = "report")]
        out: PathBuf,
    },
}

/// Prints one JSON object when `json`, else the readable table.
fn emit(json: bool, v: &impl serde::Serialize, table: impl FnOnce() -> String) -> Result<()> {
    if json {
        print_json(v)
    } else {
        say(&table())
    }
}

fn print_json(v: &impl serde::Serialize) -> Result<()> {
    let mut text = serde_json::to_string(v).map_err(|e| Error::Other(e.to_string()))?;
    text.push('\n');
    say(&text)
}

/// Writes `text` to stdout and flushes: a reader that went away is [`Error::BrokenPipe`] (a quiet
/// exit), any other failure (a full disk, a closed descriptor) an error naming stdout.
fn say(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => Error::BrokenPipe,
            _ => Error::Other(format!("cannot write to stdout: {e}")),
        })
}

/// Runs a parsed command.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Modal {
            elements,
            modes,
            wing,
            theory,
            output: o,
        } => {
            let w = wing.load()?;
            let opts = api::ModalOptions {
                elements,
                modes,
                deflection: theory.deflection,
            };
            let m = api::modal(&w, &opts, o.out.as_deref())?;
            emit(o.json, &m, || output::modal_table(&m))?;
        }
        Command::Convergence {
            wing,
            theory,
            output: o,
        } => {
            let w = wing.load()?;
            let c = api::convergence(&w, theory.deflection, o.out.as_deref())?;
            emit(o.json, &c, || c.table())?;
        }
        Command::Pulse {
            case,
            td_frac,
            theta_c_deg,
            steps,
            elements,
            event_location,
            theory,
            follower,
            hht_alpha,
            wing,
            output: o,
        } => {
            let w = wing.load()?;
            let opts = api::PulseOptions {
                theta_c_deg,
                steps,
                elements,
                event_location,
                deflection: theory.deflection,
                follower,
                hht_alpha,
                ..api::PulseOptions::new(case, td_frac)
            };
            let mut r = api::pulse(&w, &opts, o.out.as_deref())?;
            // the summary: the run without its time series
            r.series = None;
            emit(o.json, &r, || output::pulse_table(&r))?;
        }
        Command::Sweep {
            steps,
            theory,
            wing,
            output: o,
        } => {
            let w = wing.load()?;
            let bar = std::io::stdout().is_terminal().then(|| {
                let b = indicatif::ProgressBar::new_spinner();
                b.set_message("sweep runs");
                b
            });
            let tick = || {
                if let Some(b) = &bar {
                    b.inc(1)
                }
            };
            let s = api::sweep(&w, steps, theory.deflection, o.out.as_deref(), &tick)?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            emit(o.json, &s, || output::sweep_table(&s))?;
        }
        Command::Static {
            test,
            load_cell_x,
            tip_force_n,
            case,
            theory,
            max_angle_deg,
            step_deg,
            rate_deg_per_s,
            wing,
            output: o,
        } => {
            let w = wing.load()?;
            let opts = api::StaticOptions {
                load_cell_x_m: load_cell_x,
                tip_force_n,
                tip_case: case,
                deflection: theory.deflection,
                max_angle_deg,
                step_deg,
                rate_deg_per_s,
                ..api::StaticOptions::new(api::StaticKind::from_name(&test)?)
            };
            let r = api::static_test(&w, &opts, o.out.as_deref())?;
            emit(o.json, &r, || r.table())?;
        }
        Command::Clearance {
            radius_frac,
            post_radius_m,
            friction,
            pull_off_n,
            stiffness_n_per_m,
            rate_rad_per_s,
            theta_c_deg,
            time_step_s,
            max_base_angle_deg,
            wing,
            output: o,
        } => {
            let w = wing.load()?;
            let opts = api::ClearanceOptions {
                radius_frac,
                post_radius_m,
                friction,
                pull_off_n,
                stiffness_n_per_m,
                rate_rad_per_s,
                theta_c_deg,
                time_step_s,
                max_base_angle_deg,
            };
            let r = api::clearance(&w, &opts, o.out.as_deref())?;
            emit(o.json, &r, || r.table())?;
        }
        Command::HingeDissipation {
            theta_c_deg,
            damping_ratio,
            snap_fraction,
            steps,
            clearance_theta_c_deg,
            no_clearance,
            theory,
            wing,
            output: o,
        } => {
            use crate::study::hinge_dissipation::HingeDissipationSpec;
            let w = wing.load()?;
            let spec = HingeDissipationSpec {
                theta_c_deg,
                damping_ratios: damping_ratio,
                snap_fractions: snap_fraction,
                steps,
                deflection: api::theory_of(theory.deflection, &w),
                clearance: (!no_clearance).then(|| {
                    (
                        crate::study::clearance::ClearanceSpec::default(),
                        clearance_theta_c_deg,
                    )
                }),
            };
            let bar = std::io::stdout().is_terminal().then(|| {
                let b = indicatif::ProgressBar::new(spec.run_count() as u64);
                b.set_message("hinge-dissipation runs");
                b
            });
            let tick = || {
                if let Some(b) = &bar {
                    b.inc(1)
                }
            };
            let r = api::hinge_dissipation(&w, &spec, o.out.as_deref(), &tick)?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            emit(o.json, &r, || r.table())?;
        }
        Command::Ensemble {
            file,
            out,
            shard,
            show_run,
            slurm_script,
            shards,
            partition,
            time,
            account,
            cpus,
            checkpoint_every_s,
            json,
        } => {
            use crate::ensemble::{shard, Ensemble};
            let e = Ensemble::from_file(&file)?;
            if let Some(id) = show_run {
                return say(&e.show_run(id)?);
            }
            let dir = out.ok_or_else(|| {
                Error::invalid("ensemble", "out", "give the ensemble directory (--out DIR)")
            })?;
            if slurm_script {
                let script = shard::slurm_script(
                    &e,
                    &file,
                    &dir,
                    &shard::SlurmOptions {
                        shards,
                        partition,
                        time,
                        account,
                        cpus,
                        checkpoint_every_s: checkpoint_every_s.unwrap_or(300.0),
                    },
                )?;
                return say(&script);
            }
            let sh = match shard.as_deref() {
                Some(s) => shard::Shard::parse(s)?,
                None => match shard::Shard::from_slurm() {
                    Some(s) => {
                        let s = s?;
                        eprintln!(
                            "wingstrike: inside a Slurm job array: running shard {}/{} (give --shard to choose)",
                            s.k, s.n
                        );
                        s
                    }
                    None => shard::Shard::WHOLE,
                },
            };
            let bar = std::io::stderr().is_terminal().then(|| {
                let b = indicatif::ProgressBar::new(0);
                b.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{msg} {wide_bar} {pos}/{len} runs, ETA {eta}",
                    )
                    .expect("a valid template"),
                );
                b.set_message(format!("ensemble {}", e.name));
                b
            });
            let tick = |done: usize, of: usize| {
                if let Some(b) = &bar {
                    b.set_length(of as u64);
                    b.set_position(done as u64);
                }
            };
            let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
                signal_hook::flag::register(sig, stop.clone())
                    .map_err(|e| Error::Other(format!("cannot handle signal {sig}: {e}")))?;
            }
            let ck = crate::ensemble::run::Checkpointing {
                dir: None,
                every_s: checkpoint_every_s,
                stop: Some(stop),
            };
            let run = api::ensemble(&e, &dir, sh, &ck, &tick)?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            match &run.summary {
                Some(s) => emit(json, s, || s.table())?,
                None => {
                    let failed = run.records.iter().filter(|r| r.status != "ok").count();
                    say(&format!(
                        "shard {}/{} of `{}`: {} runs ({} not ok) in {}; when every shard is done: wingstrike merge {}\n",
                        sh.k,
                        sh.n,
                        e.name,
                        run.records.len(),
                        failed,
                        dir.join(sh.dir_name()).display(),
                        dir.display()
                    ))?;
                }
            }
        }
        Command::Merge { dir, json } => {
            let (_, _, s) = api::merge(&dir)?;
            emit(json, &s, || s.table())?;
        }
        Command::Spinup {
            omega,
            t_end_s,
            time_step_s,
            elements,
            output: o,
        } => {
            let runs = api::spinup(&omega, t_end_s, time_step_s, elements, o.out.as_deref())?;
            let summary = api::spinup_summary(&runs);
            emit(o.json, &summary, || {
                let mut s = String::from("Spin-up (Simo & Vu-Quoc): largest |tip deflection| in the rotating frame\nOmega [rad/s]  co-rotational [m]  linear, no stiffening\n");
                for r in &runs {
                    s += &format!(
                        "{:>13}  {:>17.4}  {}\n",
                        r.omega_rad_per_s,
                        r.corotational_max_m,
                        if r.linear_diverged {
                            "diverged"
                        } else {
                            "bounded"
                        }
                    );
                }
                s
            })?;
        }
        Command::Fit {
            trimmed,
            trimmed_load_cell_x,
            intact,
            intact_load_cell_x,
            wing,
            output: o,
        } => {
            let w = wing.load()?;
            let t = api::Measured::from_csv(&trimmed, trimmed_load_cell_x)?;
            let i = api::Measured::from_csv(&intact, intact_load_cell_x)?;
            let r = api::fit(&w, &t, &i, o.out.as_deref())?;
            emit(o.json, &r, || r.table())?;
        }
        Command::Run {
            scene,
            view,
            checkpoint_every_s,
            resume,
            output: o,
        } => run_command(scene, view, checkpoint_every_s, resume, o)?,
        Command::View { run_dir } => {
            let out = api::view(&run_dir)?;
            say(&format!("viewer written to {}\n", out.display()))?;
        }
        Command::Compare { scene, json, out } => {
            let sc = Scene::from_file(&scene)?;
            let r = with_progress(|tick| api::compare(sc, out.as_deref(), tick))?;
            emit(json, &r, || sandbox::output::compare_table(&r.collisions))?;
        }
        Command::Paper { wing, json, out } => {
            let w = wing.load()?;
            let t0 = std::time::Instant::now();
            let rep = api::paper(&w, &out)?;
            if json {
                print_json(&rep)?;
            } else {
                say(&format!(
                    "{}\nreport written to {} in {:.2} s\n",
                    rep.text(),
                    out.display(),
                    t0.elapsed().as_secs_f64()
                ))?;
            }
        }
    }
    Ok(())
}

/// `wingstrike run`: a scene, or the resumption of a stopped one.
fn run_command(
    scene: Option<PathBuf>,
    view: bool,
    checkpoint_every_s: Option<f64>,
    resume: Option<PathBuf>,
    o: OutputArgs,
) -> Result<()> {
    if checkpoint_every_s.is_some() && o.out.is_none() && resume.is_none() {
        return Err(Error::invalid(
            "run",
            "checkpoint_every_s",
            "checkpoints go into the output directory: give --out DIR",
        ));
    }
    // SIGTERM (a Slurm time limit or preemption) and Ctrl-C stop a run with an output
    // directory after its step, with a checkpoint
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    if o.out.is_some() || resume.is_some() {
        for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
            signal_hook::flag::register(sig, stop.clone())
                .map_err(|e| Error::Other(format!("cannot handle signal {sig}: {e}")))?;
        }
    }
    let control = api::RunControl {
        checkpoint_every_s,
        stop: Some(stop),
    };
    let r = match (&resume, scene) {
        (Some(dir), _) => {
            eprintln!("wingstrike: resuming the run into {}", dir.display());
            with_progress(|tick| api::resume_scene(dir, &control, tick))?
        }
        (None, Some(scene)) => {
            let sc = Scene::from_file(&scene)?;
            if let Some(p) = &o.out {
                OutDir::check(p)?;
            }
            let sb = sandbox::run::Sandbox::new(sc)?;
            // what the run will cost, before it starts (stderr: stdout carries the results)
            eprintln!("{}: {}", sb.scene().name, sb.estimate());
            // a failed run still writes what it had (summary status "failed"), then exits
            // non-zero with its error
            with_progress(|tick| {
                api::run_controlled(sb, o.out.as_deref(), view, &control, None, tick)
            })?
        }
        (None, None) => {
            return Err(Error::invalid(
                "run",
                "scene",
                "give a scene file, or --resume DIR",
            ))
        }
    };
    emit(o.json, &r.summary, || {
        sandbox::output::run_table(&r.summary)
    })?;
    match r.failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Runs `f` with a progress bar of coupled steps on a terminal.
fn with_progress<T>(f: impl FnOnce(&mut dyn FnMut(usize, usize)) -> T) -> T {
    let bar = std::io::stderr()
        .is_terminal()
        .then(|| indicatif::ProgressBar::new(0));
    let mut tick = |done: usize, total: usize| {
        if let Some(b) = &bar {
            if done == 1 {
                b.set_length(total as u64);
            }
            if done.is_multiple_of(1000) || done == total {
                b.set_position(done as u64);
            }
        }
    };
    let r = f(&mut tick);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    r
}

impl Command {
    /// The subcommand's name, as the facade's errors give it.
    fn name(&self) -> &'static str {
        match self {
            Command::Modal { .. } => "modal",
            Command::Convergence { .. } => "convergence",
            Command::Pulse { .. } => "pulse",
            Command::Sweep { .. } => "sweep",
            Command::Static { .. } => "static",
            Command::Fit { .. } => "fit",
            Command::Clearance { .. } => "clearance",
            Command::HingeDissipation { .. } => "hinge-dissipation",
            Command::Ensemble { .. } => "ensemble",
            Command::Merge { .. } => "merge",
            Command::Spinup { .. } => "spinup",
            Command::Run { .. } => "run",
            Command::Compare { .. } => "compare",
            Command::View { .. } => "view",
            Command::Paper { .. } => "paper",
        }
    }
}

/// The facade names a refused option `<command>: field `<option>`` (or `wing` for the preset);
/// on the command line that option is the flag `--<option>`.
fn as_flag(e: Error, command: &str) -> Error {
    match e {
        Error::Invalid {
            source_name,
            field,
            reason,
        } if source_name == command || source_name == "wing" => Error::Invalid {
            source_name: format!("--{}", field.replace('_', "-")),
            field,
            reason,
        },
        e => e,
    }
}

/// Entry point: parse, run, print errors; never panics on bad input.
pub fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let command = cli.command.name();
    // every output directory's manifest says how the command ended
    let result = api::finishing_outputs(|| run(cli)).map_err(|e| as_flag(e, command));
    // a failure deep in a study (a singular eigenproblem, a Newton step) names the wing file
    // it came from when it does not already
    let wing_file = std::env::args()
        .skip_while(|a| a != "--wing")
        .nth(1)
        .or_else(|| std::env::args().find_map(|a| a.strip_prefix("--wing=").map(String::from)));
    let result = result.map_err(|e| match (e, &wing_file) {
        (Error::Other(m), Some(w)) if !m.contains(w.as_str()) => {
            Error::Other(format!("{m} (with the wing of {w})"))
        }
        (e, _) => e,
    });
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // 128 + SIGPIPE, what a shell reports for a tool stopped by a closed pipe
        Err(Error::BrokenPipe) => std::process::ExitCode::from(141),
        Err(e @ Error::Interrupted { .. }) => {
            eprintln!("wingstrike: {e}");
            std::process::ExitCode::from(crate::error::EXIT_INTERRUPTED)
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
