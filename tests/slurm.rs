//! A real Slurm job array: a one-node cluster started here from Debian's packages (installed
//! when missing and this runs as root), the generated sbatch script submitted as 4 array tasks,
//! the shards merged, and the result compared byte for byte with the single-machine run. What
//! the test started it stops. Skipped with a notice where Slurm cannot run, unless
//! WINGSTRIKE_REQUIRE_SLURM=1 (CI), where that is a failure.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn sh(cmd: &str, conf: Option<&Path>) -> std::io::Result<std::process::Output> {
    let mut c = Command::new("bash");
    c.args(["-c", cmd]);
    if let Some(conf) = conf {
        c.env("SLURM_CONF", conf);
    }
    c.output()
}

fn have(bin: &str) -> bool {
    sh(&format!("command -v {bin}"), None).is_ok_and(|o| o.status.success())
}

/// Installs Slurm and munge when missing (root only). Err: why Slurm cannot run here.
fn install() -> Result<(), String> {
    if have("sbatch") && have("slurmctld") && have("slurmd") && have("munged") {
        return Ok(());
    }
    let root = sh("id -u", None).is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root || !have("apt-get") {
        return Err("Slurm is not installed and this is not root with apt-get".into());
    }
    let o = sh(
        "apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge",
        None,
    )
    .map_err(|e| e.to_string())?;
    if !o.status.success() {
        return Err(format!(
            "apt-get install slurm-wlm munge failed: {}",
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    Ok(())
}

/// The daemons this test started (stopped on drop, by pid).
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    munged: Vec<u32>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for pid in ["slurmd.pid", "slurmctld.pid"] {
            if let Ok(p) = std::fs::read_to_string(self.dir.join(pid)) {
                let _ = sh(&format!("kill {}", p.trim()), None);
            }
        }
        for pid in &self.munged {
            let _ = sh(&format!("kill {pid}"), None);
        }
    }
}

fn munged_pids() -> Vec<u32> {
    sh("pgrep -x munged", None)
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .split_whitespace()
                .filter_map(|s| s.parse().ok())
                .collect()
        })
        .unwrap_or_default()
}

fn start(dir: &Path) -> Result<Cluster, String> {
    let conf = dir.join("slurm.conf");
    let host = sh("hostname -s", None).map_err(|e| e.to_string())?;
    let host = String::from_utf8_lossy(&host.stdout).trim().to_string();
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mem_mb = sh("free -m | awk '/Mem:/{print $2}'", None)
        .ok()
        .and_then(|o| {
            String::from_utf8_lossy(&o.stdout)
                .trim()
                .parse::<u64>()
                .ok()
        })
        .unwrap_or(2048)
        .saturating_sub(1024)
        .max(512);
    let d = dir.display();
    std::fs::create_dir_all(dir.join("state")).map_err(|e| e.to_string())?;
    std::fs::create_dir_all(dir.join("spool")).map_err(|e| e.to_string())?;
    std::fs::write(
        &conf,
        format!(
            "ClusterName=local\nSlurmctldHost={host}\nSlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\n\
             StateSaveLocation={d}/state\nSlurmdSpoolDir={d}/spool\nSlurmctldPidFile={d}/slurmctld.pid\n\
             SlurmdPidFile={d}/slurmd.pid\nProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
             JobAcctGatherType=jobacct_gather/none\nSelectType=select/cons_tres\nSelectTypeParameters=CR_Core\n\
             SchedulerType=sched/backfill\nReturnToService=2\nSlurmctldLogFile={d}/ctld.log\nSlurmdLogFile={d}/d.log\n\
             NodeName={host} CPUs={cpus} RealMemory={mem_mb} State=UNKNOWN\n\
             PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP\n"
        ),
    )
    .map_err(|e| e.to_string())?;
    let before = munged_pids();
    let mut cluster = Cluster {
        dir: dir.to_path_buf(),
        conf: conf.clone(),
        munged: vec![],
    };
    if before.is_empty() {
        let o = sh(
            "mkdir -p /etc/munge /var/lib/munge /var/log/munge /run/munge && \
             ([ -f /etc/munge/munge.key ] || mungekey -c) && chmod 400 /etc/munge/munge.key && munged --force",
            None,
        )
        .map_err(|e| e.to_string())?;
        if !o.status.success() {
            return Err(format!("munged: {}", String::from_utf8_lossy(&o.stderr)));
        }
        // munged forks into the background: what runs a moment later is what we started
        std::thread::sleep(Duration::from_millis(500));
        cluster.munged = munged_pids()
            .into_iter()
            .filter(|p| !before.contains(p))
            .collect();
    }
    let o = sh("slurmctld && slurmd", Some(&conf)).map_err(|e| e.to_string())?;
    if !o.status.success() {
        return Err(format!(
            "slurmctld/slurmd: {}",
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    let t0 = Instant::now();
    loop {
        let o = sh("sinfo -h -o %t", Some(&conf)).map_err(|e| e.to_string())?;
        let state = String::from_utf8_lossy(&o.stdout).trim().to_string();
        if o.status.success() && (state.starts_with("idle") || state.starts_with("mix")) {
            return Ok(cluster);
        }
        if t0.elapsed() > Duration::from_secs(60) {
            return Err(format!(
                "the node did not come up within 60 s (state `{state}`)"
            ));
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

const ENSEMBLE: &str = r#"name = "slurm-test"
draws = 4
seed = 3

[base]
wing_preset = "yellowjacket-dried"

[base.pulse]
case = "buckle"
td_frac = 0.02
theta_c_deg = 3.0
steps = 300

[[axis]]
path = "pulse.case"
values = ["homog", "cb", "buckle"]
paired = true

[[vary]]
path = "pulse.theta_c_deg"
distribution = "uniform"
low = 1.0
high = 5.0
"#;

#[test]
fn a_slurm_job_array_merges_to_the_single_machine_run() {
    let required = std::env::var("WINGSTRIKE_REQUIRE_SLURM").is_ok_and(|v| v == "1");
    let skip = |why: String| {
        if required {
            panic!("Slurm is required here (WINGSTRIKE_REQUIRE_SLURM=1) but cannot run: {why}");
        }
        eprintln!("notice: the Slurm test is skipped: {why}");
    };
    if let Err(why) = install() {
        return skip(why);
    }
    let d = tempfile::tempdir().unwrap();
    let cluster = match start(&d.path().join("slurm")) {
        Ok(c) => c,
        Err(why) => return skip(why),
    };
    let ens = d.path().join("e.toml");
    std::fs::write(&ens, ENSEMBLE).unwrap();
    let out = d.path().join("out");
    let script = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .args(["ensemble"])
        .arg(&ens)
        .arg("--out")
        .arg(&out)
        .args([
            "--slurm-script",
            "--shards",
            "4",
            "--cpus",
            "1",
            "--time",
            "00:10:00",
            "--partition",
            "debug",
        ])
        .output()
        .unwrap();
    assert!(
        script.status.success(),
        "{}",
        String::from_utf8_lossy(&script.stderr)
    );
    let script_path = d.path().join("job.sh");
    std::fs::write(&script_path, &script.stdout).unwrap();
    // sbatch from elsewhere: the script names everything by absolute path
    let o = Command::new("sbatch")
        .arg("--parsable")
        .arg(&script_path)
        .current_dir("/")
        .env("SLURM_CONF", &cluster.conf)
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "sbatch: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let job = String::from_utf8_lossy(&o.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap()
        .to_string();
    let t0 = Instant::now();
    loop {
        let q = sh(&format!("squeue -h -j {job}"), Some(&cluster.conf)).unwrap();
        if String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "the array did not finish in 600 s"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    for k in 1..=4 {
        assert!(
            out.join(format!("shard-{k}-of-4/shard.json")).exists(),
            "task {k} wrote no shard; logs: {:?}",
            std::fs::read_dir(&out).map(|r| r.flatten().map(|e| e.path()).collect::<Vec<_>>())
        );
    }
    let merge = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .arg("merge")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        merge.status.success(),
        "{}",
        String::from_utf8_lossy(&merge.stderr)
    );
    let local = d.path().join("local");
    let o = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .arg("ensemble")
        .arg(&ens)
        .arg("--out")
        .arg(&local)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(
        std::fs::read(out.join("results.csv")).unwrap()
            == std::fs::read(local.join("results.csv")).unwrap(),
        "the Slurm array's merged results differ from the local run"
    );
    preempted_tasks_are_requeued_and_resume_their_runs(&cluster, d.path());
    drop(cluster);
}

/// Submits the script of `ens` as `shards` array tasks; returns the job id.
fn submit(cluster: &Cluster, ens: &Path, out: &Path, shards: usize, dir: &Path) -> String {
    let script = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .arg("ensemble")
        .arg(ens)
        .arg("--out")
        .arg(out)
        .args([
            "--slurm-script",
            "--shards",
            &shards.to_string(),
            "--cpus",
            "1",
        ])
        .args(["--time", "00:10:00", "--checkpoint-every-s", "1"])
        .output()
        .unwrap();
    assert!(
        script.status.success(),
        "{}",
        String::from_utf8_lossy(&script.stderr)
    );
    let p = dir.join("job2.sh");
    std::fs::write(&p, &script.stdout).unwrap();
    let o = Command::new("sbatch")
        .arg("--parsable")
        .arg(&p)
        .env("SLURM_CONF", &cluster.conf)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "sbatch: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap()
        .to_string()
}

fn queue(cluster: &Cluster, job: &str) -> String {
    let q = sh(&format!("squeue -h -j {job} -o %T"), Some(&cluster.conf)).unwrap();
    String::from_utf8_lossy(&q.stdout).trim().to_string()
}

/// Preemption: SIGTERM to running array tasks (what Slurm sends at a time limit or on
/// preemption) makes each checkpoint the scene runs it was in, exit 75 and requeue itself; the
/// requeued tasks resume those runs, and the merge equals the single-machine run byte for byte.
fn preempted_tasks_are_requeued_and_resume_their_runs(cluster: &Cluster, dir: &Path) {
    let scene = std::fs::read_to_string("scenes/single-stem.toml")
        .unwrap()
        .replace("duration_wingbeats = 1.0", "duration_wingbeats = 5.0");
    std::fs::write(dir.join("long.toml"), scene).unwrap();
    let ens = dir.join("scenes.toml");
    std::fs::write(
        &ens,
        "name = \"preempted\"\ndraws = 2\nseed = 5\n\n[base]\nscene = \"long.toml\"\n\n[[axis]]\npath = \"wing.case\"\nvalues = [\"cb\", \"buckle\"]\npaired = true\n",
    )
    .unwrap();
    let out = dir.join("preempted");
    let job = submit(cluster, &ens, &out, 2, dir);
    // wait until both tasks run and have taken a checkpoint, then preempt them
    let t0 = Instant::now();
    loop {
        let ckpts = ["shard-1-of-2", "shard-2-of-2"]
            .iter()
            .filter(|s| {
                std::fs::read_dir(out.join(s).join("runs"))
                    .map(|r| {
                        r.flatten()
                            .any(|e| e.path().extension().is_some_and(|x| x == "ckpt"))
                    })
                    .unwrap_or(false)
            })
            .count();
        if ckpts == 2 {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "the tasks never checkpointed: {}",
            queue(cluster, &job)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let o = sh(
        &format!("scancel --signal=TERM --full {job}"),
        Some(&cluster.conf),
    )
    .unwrap();
    assert!(
        o.status.success(),
        "scancel: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let t0 = Instant::now();
    while !queue(cluster, &job).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "the requeued array did not finish"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    let logs: String = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("slurm-"))
        .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
        .collect();
    assert!(logs.contains("was stopped"), "no task was stopped: {logs}");
    let merge = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .arg("merge")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        merge.status.success(),
        "{}\n{logs}",
        String::from_utf8_lossy(&merge.stderr)
    );
    let local = dir.join("preempted-local");
    let o = Command::new(env!("CARGO_BIN_EXE_wingstrike"))
        .arg("ensemble")
        .arg(&ens)
        .arg("--out")
        .arg(&local)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(
        std::fs::read(out.join("results.csv")).unwrap()
            == std::fs::read(local.join("results.csv")).unwrap(),
        "the preempted array's merged results differ from the local run"
    );
}
