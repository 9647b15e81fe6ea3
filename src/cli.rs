//! The command line: a thin layer over the library's studies.

use crate::api::{self, WingSource};
use crate::error::{Error, Result};
use crate::fe::WingParams;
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
    /// TOML wing file (every parameter; docs §3.1).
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
        #[command(flatten)]
        opts: api::ModalOptions,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Fig. 3: frequencies 1-4 against element count, and the dynamic convergence of a buckling run.
    Convergence {
        #[command(flatten)]
        opts: api::ConvergenceOptions,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// One half-sine tip pulse run (paper §4.2).
    Pulse {
        #[command(flatten)]
        opts: api::PulseOptions,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Fig. 8: theta_c sweep for T_d = 1, 2, 10 % with the cb and homog wings beside.
    Sweep {
        #[command(flatten)]
        opts: api::SweepOptions,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Static tests: Fig. 6 (trimmed, intact: the base turned in steps into a load cell, loading
    /// then unloading) and tip-load (a dead tip force, beside the exact solution).
    Static {
        #[command(flatten)]
        opts: api::StaticOptions,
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
        #[command(flatten)]
        opts: api::ClearanceOptions,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// A rate-dependent costal break: the Fig. 8 pulses and a clearance case with the hinge
    /// dashpot (zeta_h of the hinge mode's critical damping) and the snap at buckling.
    HingeDissipation {
        #[command(flatten)]
        opts: api::HingeDissipationOptions,
        #[command(flatten)]
        wing: WingArgs,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// An ensemble: a base scene, pulse or clearance case run over grid axes and random draws
    /// (docs §6); in parallel here, or a shard of it (Slurm job arrays).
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
        #[command(flatten)]
        slurm: api::SlurmOptions,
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
        #[command(flatten)]
        opts: api::SpinupOptions,
        #[command(flatten)]
        output: OutputArgs,
    },
    /// Run a scene: the FE wing, flapped into Rapier obstacles; collisions from contact. With
    /// --out, SIGTERM or Ctrl-C stops it with a checkpoint (exit status 75), and
    /// `run --resume DIR` goes on from the last one.
    Run {
        /// Scene file (TOML; docs §5.1); not with --resume.
        #[arg(required_unless_present = "resume")]
        scene: Option<PathBuf>,
        #[command(flatten)]
        opts: api::SceneRunOptions,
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
        Command::Modal { opts, wing, output } => {
            let m = api::modal(&wing.load()?, &opts, output.out.as_deref())?;
            emit(output.json, &m, || output::modal_table(&m))
        }
        Command::Convergence { opts, wing, output } => {
            let c = api::convergence(&wing.load()?, &opts, output.out.as_deref())?;
            emit(output.json, &c, || c.table())
        }
        Command::Pulse { opts, wing, output } => {
            let mut r = api::pulse(&wing.load()?, &opts, false, output.out.as_deref())?;
            // the summary: the run without its time series
            r.series = None;
            emit(output.json, &r, || output::pulse_table(&r))
        }
        Command::Sweep { opts, wing, output } => {
            let w = wing.load()?;
            let s = with_spinner("sweep runs", None, |tick| {
                api::sweep(&w, &opts, output.out.as_deref(), tick)
            })?;
            emit(output.json, &s, || output::sweep_table(&s))
        }
        Command::Static { opts, wing, output } => {
            let r = api::static_test(&wing.load()?, &opts, output.out.as_deref())?;
            emit(output.json, &r, || r.table())
        }
        Command::Clearance { opts, wing, output } => {
            let r = api::clearance(&wing.load()?, &opts, output.out.as_deref())?;
            emit(output.json, &r, || r.table())
        }
        Command::HingeDissipation { opts, wing, output } => {
            let w = wing.load()?;
            let n = opts.spec(&w).run_count() as u64;
            let r = with_spinner("hinge-dissipation runs", Some(n), |tick| {
                api::hinge_dissipation(&w, &opts, output.out.as_deref(), tick)
            })?;
            emit(output.json, &r, || r.table())
        }
        Command::Ensemble {
            file,
            out,
            shard,
            show_run,
            slurm_script,
            slurm,
            checkpoint_every_s,
            json,
        } => ensemble_command(EnsembleArgs {
            file,
            out,
            shard,
            show_run,
            slurm_script,
            slurm,
            checkpoint_every_s,
            json,
        }),
        Command::Merge { dir, json } => {
            let (_, _, s) = api::merge(&dir)?;
            emit(json, &s, || s.table())
        }
        Command::Spinup { opts, output } => spinup_command(&opts, &output),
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
            emit(o.json, &r, || r.table())
        }
        Command::Run {
            scene,
            opts,
            resume,
            output,
        } => run_command(scene, opts, resume, output),
        Command::View { run_dir } => {
            let out = api::view(&run_dir)?;
            say(&format!("viewer written to {}\n", out.display()))
        }
        Command::Compare { scene, json, out } => {
            let sc = Scene::from_file(&scene)?;
            let r = with_progress(|tick| api::compare(sc, out.as_deref(), tick))?;
            emit(json, &r, || sandbox::output::compare_table(&r.collisions))
        }
        Command::Paper { wing, json, out } => {
            let w = wing.load()?;
            let t0 = std::time::Instant::now();
            let rep = api::paper(&w, &out)?;
            if json {
                print_json(&rep)
            } else {
                say(&format!(
                    "{}\nreport written to {} in {:.2} s\n",
                    rep.text(),
                    out.display(),
                    t0.elapsed().as_secs_f64()
                ))
            }
        }
    }
}

/// Runs `f` with a spinner (or a bar of `len` steps) on a terminal; `f` ticks it.
fn with_spinner<T>(
    message: &'static str,
    len: Option<u64>,
    f: impl FnOnce(&(dyn Fn() + Sync)) -> T,
) -> T {
    let bar = std::io::stdout().is_terminal().then(|| {
        let b = match len {
            Some(n) => indicatif::ProgressBar::new(n),
            None => indicatif::ProgressBar::new_spinner(),
        };
        b.set_message(message);
        b
    });
    let tick = || {
        if let Some(b) = &bar {
            b.inc(1)
        }
    };
    let r = f(&tick);
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    r
}

fn spinup_command(opts: &api::SpinupOptions, o: &OutputArgs) -> Result<()> {
    let runs = api::spinup(opts, o.out.as_deref())?;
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
    })
}

/// `wingstrike ensemble`'s arguments.
struct EnsembleArgs {
    file: PathBuf,
    out: Option<PathBuf>,
    shard: Option<String>,
    show_run: Option<usize>,
    slurm_script: bool,
    slurm: api::SlurmOptions,
    checkpoint_every_s: Option<f64>,
    json: bool,
}

/// SIGTERM (a Slurm time limit or preemption) and Ctrl-C set the returned flag: the command
/// stops after its step with a checkpoint.
fn stop_on_signals() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone())
            .map_err(|e| Error::Other(format!("cannot handle signal {sig}: {e}")))?;
    }
    Ok(stop)
}

fn ensemble_command(a: EnsembleArgs) -> Result<()> {
    use crate::ensemble::{shard, Ensemble};
    let e = Ensemble::from_file(&a.file)?;
    if let Some(id) = a.show_run {
        return say(&e.show_run(id)?);
    }
    let dir = a.out.ok_or_else(|| {
        Error::invalid("ensemble", "out", "give the ensemble directory (--out DIR)")
    })?;
    if a.slurm_script {
        let so = shard::SlurmOptions {
            shards: a.slurm.shards,
            partition: a.slurm.partition,
            time: a.slurm.time,
            account: a.slurm.account,
            cpus: a.slurm.cpus,
            checkpoint_every_s: a.checkpoint_every_s.unwrap_or(300.0),
        };
        return say(&shard::slurm_script(&e, &a.file, &dir, &so)?);
    }
    let sh = match a.shard.as_deref() {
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
    let ck = crate::ensemble::run::Checkpointing {
        dir: None,
        every_s: a.checkpoint_every_s,
        stop: Some(stop_on_signals()?),
    };
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(0);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{msg} {wide_bar} {pos}/{len} runs, ETA {eta}")
        {
            b.set_style(style);
        }
        b.set_message(format!("ensemble {}", e.name));
        b
    });
    let tick = |done: usize, of: usize| {
        if let Some(b) = &bar {
            b.set_length(of as u64);
            b.set_position(done as u64);
        }
    };
    let run = api::ensemble(&e, &dir, sh, &ck, &tick)?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    match &run.summary {
        Some(s) => emit(a.json, s, || s.table()),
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
            ))
        }
    }
}

/// `wingstrike run`: a scene, or the resumption of a stopped one.
fn run_command(
    scene: Option<PathBuf>,
    opts: api::SceneRunOptions,
    resume: Option<PathBuf>,
    o: OutputArgs,
) -> Result<()> {
    opts.validate()?;
    if opts.checkpoint_every_s.is_some() && o.out.is_none() && resume.is_none() {
        return Err(Error::invalid(
            "run",
            "checkpoint_every_s",
            "checkpoints go into the output directory: give --out DIR",
        ));
    }
    let stop = (o.out.is_some() || resume.is_some())
        .then(stop_on_signals)
        .transpose()?;
    let control = api::RunControl {
        checkpoint_every_s: opts.checkpoint_every_s,
        stop,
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
                api::run_controlled(sb, o.out.as_deref(), opts.view, &control, None, tick)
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
            source_name: format!("--{}", field.trim_start_matches("--").replace('_', "-")),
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
    let result = result.map_err(|e| match &wing_file {
        Some(w) if e.source_name().is_none() && !matches!(e, Error::BrokenPipe) => {
            e.within(w.as_str(), None)
        }
        _ => e,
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
