//! deploy/slurm on a real Slurm: a single-node cluster started on this machine (munged, slurmctld and
//! slurmd from Debian's `slurm-wlm` and `munge`, a generated slurm.conf for this host), grasp20-quick
//! submitted as a 4-task array with deploy/slurm/grasp20.sbatch plus deploy/slurm/merge.sbatch on an
//! `afterok` dependency, and the merged records compared with a plain local run.
//!
//! `#[ignore]`d in a plain `cargo test` (it needs the packages and root or passwordless sudo, and
//! starts daemons); `.ci/run` installs the packages and runs it with `-- --ignored`. It stops every
//! daemon it started, also when it fails.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::{partgrasp, records_without_timings as records, root};

const SCENARIO: &str = "scenarios/grasp20-quick.toml";
const TASKS: usize = 4;
/// The whole array plus the merge, on a 2-core machine: about a minute; the bound leaves room for a
/// slow machine without letting a stuck job hang CI.
const JOB_TIMEOUT: Duration = Duration::from_secs(900);

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// `program` as root: itself when the test is root, else through `sudo -n`.
fn privileged(program: &str) -> Command {
    let path = found(program).unwrap_or_else(|| PathBuf::from(program));
    if is_root() {
        Command::new(path)
    } else {
        let mut c = Command::new("sudo");
        c.args(["-n", "-E"]).arg(path);
        c
    }
}

/// Where `program` is installed (the daemons live in /usr/sbin, which a user's PATH may lack).
fn found(program: &str) -> Option<PathBuf> {
    ["/usr/bin", "/usr/sbin", "/bin", "/sbin"]
        .iter()
        .map(|d| Path::new(d).join(program))
        .find(|p| p.exists())
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn output(c: &mut Command) -> String {
    let o = c.output().unwrap_or_else(|e| panic!("{c:?}: {e}"));
    assert!(
        o.status.success(),
        "{c:?}: {}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

/// A running single-node cluster; dropping it stops its daemons.
struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
}

impl Cluster {
    fn start() -> Self {
        for p in [
            "munged",
            "slurmctld",
            "slurmd",
            "sbatch",
            "scontrol",
            "sinfo",
        ] {
            assert!(
                found(p).is_some(),
                "{p} is not installed: apt-get install slurm-wlm munge (.ci/run does)"
            );
        }
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for sub in ["munge", "state", "spool", "log", "out"] {
            std::fs::create_dir_all(d.join(sub)).unwrap();
        }
        let mut key = vec![0u8; 1024];
        std::io::Read::read_exact(&mut std::fs::File::open("/dev/urandom").unwrap(), &mut key)
            .unwrap();
        std::fs::write(d.join("munge/munge.key"), key).unwrap();
        output(
            Command::new("chmod")
                .args(["600"])
                .arg(d.join("munge/munge.key")),
        );
        let socket = d.join("munge/munge.socket");
        output(
            privileged("munged")
                .arg("--force")
                .arg(format!("--socket={}", socket.display()))
                .arg(format!(
                    "--key-file={}",
                    d.join("munge/munge.key").display()
                ))
                .arg(format!(
                    "--pid-file={}",
                    d.join("munge/munged.pid").display()
                ))
                .arg(format!(
                    "--log-file={}",
                    d.join("munge/munged.log").display()
                ))
                .arg(format!(
                    "--seed-file={}",
                    d.join("munge/munged.seed").display()
                )),
        );
        let conf = d.join("slurm.conf");
        std::fs::write(&conf, slurm_conf(d, &socket)).unwrap();
        let cluster = Cluster { dir, conf };
        output(privileged("slurmctld").arg("-f").arg(&cluster.conf));
        output(privileged("slurmd").arg("-f").arg(&cluster.conf));
        cluster.wait_idle();
        cluster
    }

    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn wait_idle(&self) {
        let started = Instant::now();
        loop {
            let o = self.command("sinfo").args(["-h", "-o", "%T"]).output();
            if o.is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle") {
                return;
            }
            assert!(
                started.elapsed() < Duration::from_secs(60),
                "the node did not come up: {}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(500));
        }
    }

    /// `JobState` of `job` (for an array, of its first task still known).
    fn state(&self, job: &str) -> (String, String) {
        let o = self
            .command("scontrol")
            .args(["show", "job", "-o", job])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        let field = |name: &str| {
            text.split_whitespace()
                .find_map(|w| w.strip_prefix(&format!("{name}=")))
                .unwrap_or("")
                .to_string()
        };
        (field("JobState"), field("Reason"))
    }

    fn logs(&self) -> String {
        let mut s = String::new();
        for f in ["log/slurmctld.log", "log/slurmd.log", "munge/munged.log"] {
            let text = std::fs::read_to_string(self.dir.path().join(f)).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            s.push_str(&format!("\n--- {f}\n"));
            for l in tail.into_iter().rev() {
                s.push_str(l);
                s.push('\n');
            }
        }
        for e in std::fs::read_dir(self.dir.path().join("out"))
            .unwrap()
            .flatten()
        {
            let text = std::fs::read_to_string(e.path()).unwrap_or_default();
            s.push_str(&format!("\n--- {}\n{text}", e.path().display()));
        }
        s
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = self
            .command("scontrol")
            .arg("shutdown")
            .env("SLURM_CONF", &self.conf)
            .output();
        std::thread::sleep(Duration::from_secs(1));
        for pid in ["slurmd.pid", "slurmctld.pid", "munge/munged.pid"] {
            if let Ok(p) = std::fs::read_to_string(self.dir.path().join(pid)) {
                let _ = privileged("kill").arg(p.trim()).output();
            }
        }
    }
}

fn slurm_conf(d: &Path, socket: &Path) -> String {
    let host = output(Command::new("hostname").arg("-s"));
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    // 90 % of the machine's memory, so `--mem` requests are checked against something real.
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    let mem_mb = meminfo
        .lines()
        .find_map(|l| l.strip_prefix("MemTotal:"))
        .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
        .map_or(2048, |kb| kb / 1024 * 9 / 10);
    let p = |f: &str| d.join(f).display().to_string();
    format!(
        "ClusterName=partgrasp-ci\n\
         SlurmctldHost={host}\n\
         SlurmUser=root\n\
         SlurmdUser=root\n\
         AuthType=auth/munge\n\
         AuthInfo=socket={socket}\n\
         StateSaveLocation={state}\n\
         SlurmdSpoolDir={spool}\n\
         SlurmctldPidFile={ctldpid}\n\
         SlurmdPidFile={dpid}\n\
         SlurmctldLogFile={ctldlog}\n\
         SlurmdLogFile={dlog}\n\
         SlurmctldPort={ctldport}\n\
         SlurmdPort={dport}\n\
         ProctrackType=proctrack/linuxproc\n\
         TaskPlugin=task/none\n\
         SchedulerType=sched/backfill\n\
         SelectType=select/cons_tres\n\
         SelectTypeParameters=CR_Core\n\
         ReturnToService=2\n\
         MpiDefault=none\n\
         JobAcctGatherType=jobacct_gather/none\n\
         AccountingStorageType=accounting_storage/none\n\
         MinJobAge=3600\n\
         NodeName={host} CPUs={cpus} RealMemory={mem_mb} State=UNKNOWN\n\
         PartitionName=ci Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
        socket = socket.display(),
        state = p("state"),
        spool = p("spool"),
        ctldpid = p("slurmctld.pid"),
        dpid = p("slurmd.pid"),
        ctldlog = p("log/slurmctld.log"),
        dlog = p("log/slurmd.log"),
        ctldport = free_port(),
        dport = free_port(),
    )
}

#[test]
#[ignore = "starts a single-node Slurm (slurm-wlm, munge, root); .ci/run runs it"]
fn an_sbatch_array_and_its_dependent_merge_reproduce_a_local_run() {
    let cluster = Cluster::start();
    let d = cluster.dir.path();
    let runs = d.join("runs");
    let export = format!(
        "ALL,PARTGRASP={},SCENARIO={SCENARIO},RUNS={}",
        env!("CARGO_BIN_EXE_partgrasp"),
        runs.display()
    );
    // One CPU per task so two shards run at once on a 2-core machine; the scripts' own requests
    // (2 CPUs, 4 GB) are for a real cluster.
    let array = output(
        cluster
            .command("sbatch")
            .args(["--parsable", "--cpus-per-task=1", "--mem=1G"])
            .arg(format!("--array=0-{}", TASKS - 1))
            .arg(format!("--output={}/out/shard-%A_%a.out", d.display()))
            .arg(format!("--chdir={}", root().display()))
            .arg(format!("--export={export}"))
            .arg(root().join("deploy/slurm/grasp20.sbatch")),
    );
    let array = array.split(';').next().unwrap().to_string();
    let merge = output(
        cluster
            .command("sbatch")
            .arg("--parsable")
            .arg(format!("--dependency=afterok:{array}"))
            .arg(format!("--output={}/out/merge-%j.out", d.display()))
            .arg(format!("--chdir={}", root().display()))
            .arg(format!("--export={export},ARRAY_JOB={array}"))
            .arg(root().join("deploy/slurm/merge.sbatch")),
    );
    let merge = merge.split(';').next().unwrap().to_string();

    // Meanwhile, the same scenario on this machine.
    let local = d.join("local");
    let o = partgrasp()
        .args(["run", SCENARIO, "--quiet", "--record", "none", "--out"])
        .arg(&local)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let started = Instant::now();
    loop {
        let (state, reason) = cluster.state(&merge);
        match state.as_str() {
            "COMPLETED" => break,
            "PENDING" if reason == "DependencyNeverSatisfied" => {
                panic!("a shard failed: {}", cluster.logs())
            }
            "FAILED" | "CANCELLED" | "TIMEOUT" | "NODE_FAIL" | "OUT_OF_MEMORY" => {
                panic!("merge job {merge}: {state}: {}", cluster.logs())
            }
            _ => {}
        }
        assert!(
            started.elapsed() < JOB_TIMEOUT,
            "jobs not done after {JOB_TIMEOUT:?} (merge {state} {reason}): {}",
            cluster.logs()
        );
        std::thread::sleep(Duration::from_secs(1));
    }

    let job_dir = runs.join(format!("grasp20-quick/slurm-{array}"));
    for k in 0..TASKS {
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(job_dir.join(format!("shard-{k}/manifest.json"))).unwrap(),
        )
        .unwrap();
        // The shard came from SLURM_ARRAY_TASK_ID and _COUNT: the script passes no --shard.
        assert_eq!(
            m["options"]["shard"],
            serde_json::json!({"index": k, "count": TASKS})
        );
        let log = d.join(format!("out/shard-{array}_{k}.out"));
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        assert!(
            text.contains("Slurm array task"),
            "{}: {text}",
            log.display()
        );
    }
    let merged = records(&job_dir.join("merged"));
    assert_eq!(merged.len(), 20);
    assert_eq!(
        merged,
        records(&local),
        "merged Slurm run differs from the local run"
    );
}
