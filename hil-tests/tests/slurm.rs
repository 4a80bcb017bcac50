//! `recd sweep` on a real Slurm cluster: Debian's `slurmctld` and `slurmd` (22.05) with `munge`,
//! started by the test in a temporary folder without systemd (foreground daemons, a localhost
//! `slurm.conf` on free ports, munge on its own socket and key), the shipped array script
//! (`cluster/slurm/recd-sweep.sbatch`) submitted as a 4-task array, merged, and compared cell for
//! cell with the one-process sweep of the same file. Then a task SIGKILLed mid-run: the merge
//! refuses the missing shard, and the task re-submitted alone completes the same table.
//!
//! The packages come from `cargo xtask setup`; where one is missing the test fails with one line
//! naming it and that command, and where Slurm cannot start it fails with the daemon's log. It
//! never skips. The daemons are stopped when the test ends, also when it fails (`Drop`).

use hil_tests::recd_path;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Polls `ready` every 200 ms until it holds or `limit` passes (a readiness condition, not a
/// fixed sleep); `why` describes what is awaited.
fn wait_for(limit: Duration, why: &str, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(
            start.elapsed() < limit,
            "timed out after {limit:?} waiting for {why}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// A one-node Slurm cluster in a temporary folder.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    fn start() -> Self {
        hil_tests::tools::require_for("slurm");
        // munged refuses a socket folder that is not world-executable all the way up: /tmp.
        let dir = PathBuf::from(format!("/tmp/recd-slurm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for sub in ["state", "spool", "work"] {
            std::fs::create_dir_all(dir.join(sub)).expect("temp dir");
        }
        let chmod = Command::new("chmod").arg("755").arg(&dir).status();
        assert!(
            chmod.is_ok_and(|s| s.success()),
            "chmod 755 {}",
            dir.display()
        );
        let mut cluster = Self {
            conf: dir.join("slurm.conf"),
            dir,
            daemons: Vec::new(),
        };
        cluster.start_munge();
        cluster.write_conf();
        let d = &cluster.dir;
        let ctld = Command::new("slurmctld")
            .arg("-D")
            .arg("-f")
            .arg(&cluster.conf)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(d.join("slurmctld.out")).expect("log"))
            .stderr(Stdio::from(
                std::fs::File::create(d.join("slurmctld.err")).expect("log"),
            ))
            .spawn()
            .expect("slurmctld starts");
        cluster.daemons.push(("slurmctld", ctld));
        let slurmd = Command::new("slurmd")
            .args(["-D", "-N", "localhost", "-f"])
            .arg(&cluster.conf)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(d.join("slurmd.out")).expect("log"))
            .stderr(Stdio::from(
                std::fs::File::create(d.join("slurmd.err")).expect("log"),
            ))
            .spawn()
            .expect("slurmd starts");
        cluster.daemons.push(("slurmd", slurmd));
        let started = Instant::now();
        wait_for(Duration::from_secs(60), "the Slurm node to be idle", || {
            cluster.check_daemons();
            let o = cluster.client("sinfo", &["-h", "-n", "localhost", "-o", "%T"]);
            text(&o).trim() == "idle"
        });
        eprintln!(
            "slurm: node idle {:.1} s after the daemons started ({})",
            started.elapsed().as_secs_f64(),
            cluster.dir.display()
        );
        cluster
    }

    fn start_munge(&mut self) {
        let d = self.dir.clone();
        let key = Command::new("mungekey")
            .arg("--create")
            .arg(format!("--keyfile={}", d.join("munge.key").display()))
            .output()
            .expect("mungekey runs");
        assert!(key.status.success(), "mungekey: {}", text(&key));
        let munged = Command::new("munged")
            .arg("--foreground")
            .arg(format!("--socket={}", d.join("munge.socket").display()))
            .arg(format!("--key-file={}", d.join("munge.key").display()))
            .arg(format!("--pid-file={}", d.join("munged.pid").display()))
            .arg(format!("--seed-file={}", d.join("munged.seed").display()))
            .arg(format!("--log-file={}", d.join("munged.log").display()))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::from(
                std::fs::File::create(d.join("munged.err")).expect("log"),
            ))
            .spawn()
            .expect("munged starts");
        self.daemons.push(("munged", munged));
        let socket = d.join("munge.socket");
        wait_for(Duration::from_secs(20), "munged to answer", || {
            self.check_daemons();
            let cred = Command::new("munge")
                .arg("-n")
                .arg("-S")
                .arg(&socket)
                .output();
            let Some(cred) = cred.ok().filter(|o| o.status.success()) else {
                return false;
            };
            let mut un = Command::new("unmunge")
                .arg("-S")
                .arg(&socket)
                .stdin(Stdio::piped())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("unmunge");
            use std::io::Write;
            let _ = un.stdin.take().expect("stdin").write_all(&cred.stdout);
            un.wait().is_ok_and(|s| s.success())
        });
    }

    fn write_conf(&self) {
        let d = &self.dir;
        let hw = Command::new("slurmd")
            .arg("-C")
            .output()
            .expect("slurmd -C");
        let hw = String::from_utf8_lossy(&hw.stdout).into_owned();
        let hw = hw.lines().next().unwrap_or_default();
        // `slurmd -C` prints `NodeName=HOST CPUs=…`: the node's real CPUs and memory.
        let hw = hw.split_once(' ').map_or("", |(_, rest)| rest);
        assert!(hw.contains("CPUs="), "slurmd -C gave no CPUs: {hw}");
        let user =
            String::from_utf8_lossy(&Command::new("id").arg("-un").output().expect("id").stdout)
                .trim()
                .to_string();
        std::fs::write(d.join("plugstack.conf"), "").expect("plugstack");
        let p = |name: &str| d.join(name).display().to_string();
        let conf = format!(
            "ClusterName=recdtest\nSlurmctldHost=localhost\nSlurmUser={user}\nSlurmdUser={user}\n\
             SlurmctldPort={}\nSlurmdPort={}\nAuthType=auth/munge\nCredType=cred/munge\n\
             AuthInfo=socket={}\nStateSaveLocation={}\nSlurmdSpoolDir={}\n\
             SlurmctldPidFile={}\nSlurmdPidFile={}\nSlurmctldLogFile={}\nSlurmdLogFile={}\n\
             PlugStackConfig={}\nMailProg=/bin/true\nProctrackType=proctrack/pgid\n\
             TaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\nJobCompType=jobcomp/none\n\
             SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\nMpiDefault=none\n\
             ReturnToService=2\nKillWait=5\nMinJobAge=300\n\
             NodeName=localhost {hw} State=UNKNOWN\n\
             PartitionName=debug Nodes=ALL Default=YES State=UP MaxTime=INFINITE\n",
            free_port(),
            free_port(),
            p("munge.socket"),
            p("state"),
            p("spool"),
            p("slurmctld.pid"),
            p("slurmd.pid"),
            p("slurmctld.log"),
            p("slurmd.log"),
            p("plugstack.conf"),
        );
        std::fs::write(&self.conf, conf).expect("slurm.conf");
    }

    /// Fails with the daemon's log when one has exited.
    fn check_daemons(&mut self) {
        for (name, child) in &mut self.daemons {
            if let Ok(Some(status)) = child.try_wait() {
                let log = |f: &str| std::fs::read_to_string(self.dir.join(f)).unwrap_or_default();
                panic!(
                    "Slurm cannot start: {name} exited ({status}):\n{}{}{}",
                    log(&format!("{name}.err")),
                    log(&format!("{name}.out")),
                    log(&format!("{name}.log"))
                );
            }
        }
    }

    fn client(&self, prog: &str, args: &[&str]) -> Output {
        Command::new(prog)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .output()
            .unwrap_or_else(|e| panic!("{prog}: {e}"))
    }

    /// Submits the shipped array script for `sweep` into `out`; returns the job id.
    fn submit(&self, array: &str, sweep: &Path, out: &Path, env: &[(&str, &str)]) -> String {
        let script = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../cluster/slurm/recd-sweep.sbatch"
        ));
        let mut c = Command::new("sbatch");
        c.env("SLURM_CONF", &self.conf)
            .env("RECD", recd_path())
            .current_dir(self.dir.join("work"))
            .arg("--parsable")
            .arg(format!("--array={array}"))
            // One CPU per task: two tasks at a time on a 2-core node.
            .arg("--cpus-per-task=1")
            .arg(format!(
                "--output={}/%x-%A-%a.out",
                self.dir.join("work").display()
            ))
            .arg(script)
            .arg(sweep)
            .arg(out);
        for (k, v) in env {
            c.env(k, v);
        }
        let o = c.output().expect("sbatch runs");
        assert!(o.status.success(), "sbatch: {}", text(&o));
        let id = String::from_utf8_lossy(&o.stdout).trim().to_string();
        let id = id.split(';').next().unwrap_or_default().to_string();
        assert!(!id.is_empty(), "sbatch gave no job id: {}", text(&o));
        id
    }

    /// Waits until job `id` has left the queue; each array task's state and exit code.
    fn wait_job(&self, id: &str) -> Vec<(u32, String, String)> {
        wait_for(
            Duration::from_secs(300),
            &format!("job {id} to finish"),
            || {
                let o = self.client("squeue", &["-h", "-j", id, "-o", "%i"]);
                o.status.success() && text(&o).trim().is_empty()
            },
        );
        let o = self.client("scontrol", &["-o", "show", "job", id]);
        let mut tasks: Vec<(u32, String, String)> = String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter_map(|l| {
                let field = |k: &str| {
                    l.split(' ')
                        .find_map(|f| f.strip_prefix(k))
                        .map(str::to_string)
                };
                Some((
                    field("ArrayTaskId=")?.parse().ok()?,
                    field("JobState=")?,
                    field("ExitCode=")?,
                ))
            })
            .collect();
        tasks.sort();
        tasks
    }

    /// The pid of the `recd sweep` process of array task `task` of job `job` (its environment
    /// names both).
    fn task_pid(&self, job: &str, task: u32) -> Option<u32> {
        std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
            let pid: u32 = e.file_name().to_str()?.parse().ok()?;
            let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
            if !String::from_utf8_lossy(&cmdline).contains("sweep") {
                return None;
            }
            let environ = std::fs::read(e.path().join("environ")).ok()?;
            let vars: Vec<&[u8]> = environ.split(|&b| b == 0).collect();
            let has = |v: String| vars.contains(&v.as_bytes());
            (has(format!("SLURM_ARRAY_JOB_ID={job}")) && has(format!("SLURM_ARRAY_TASK_ID={task}")))
                .then_some(pid)
        })
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = self.client("scancel", &["--quiet", "--user", &whoami()]);
        let _ = self.client("scontrol", &["shutdown"]);
        let deadline = Instant::now() + Duration::from_secs(15);
        for (name, child) in self.daemons.iter_mut().rev() {
            if *name == "munged" {
                let _ = Command::new("kill").arg(child.id().to_string()).status();
            }
            while child.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
        if std::thread::panicking() {
            eprintln!("slurm: logs kept in {}", self.dir.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

fn whoami() -> String {
    Command::new("id")
        .arg("-un")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

fn recd_ok(args: &[&str]) -> serde_json::Value {
    let o = hil_tests::recd(args);
    assert!(o.status.success(), "recd {args:?}: {}", text(&o));
    serde_json::from_slice(&o.stdout).expect("json")
}

fn table(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("results.csv")).unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
}

fn assert_all_completed(tasks: &[(u32, String, String)], n: u32) {
    assert_eq!(tasks.len() as u32, n, "{tasks:?}");
    for (task, state, exit) in tasks {
        assert_eq!(
            (state.as_str(), exit.as_str()),
            ("COMPLETED", "0:0"),
            "task {task}"
        );
    }
}

#[test]
fn a_sweep_sharded_on_slurm_merges_to_the_one_process_table() {
    let cluster = Cluster::start();
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let sweep = root.join("cluster/sweeps/smoke-40.toml");
    let s = |p: &Path| p.display().to_string();
    let one = cluster.dir.join("one");
    let t = Instant::now();
    let reference = recd_ok(&["sweep", &s(&sweep), "--out", &s(&one), "--json"]);
    let one_process_s = t.elapsed().as_secs_f64();
    assert!(reference["total_cases"].as_u64() >= Some(40), "{reference}");

    // 1. The shipped array script, 4 tasks, merged: the one-process table, byte for byte.
    let out = cluster.dir.join("slurm");
    let t = Instant::now();
    let job = cluster.submit("0-3", &sweep, &out, &[]);
    let tasks = cluster.wait_job(&job);
    let slurm_s = t.elapsed().as_secs_f64();
    assert_all_completed(&tasks, 4);
    let merged = recd_ok(&["sweep", "merge", &s(&out), "--sweep", &s(&sweep), "--json"]);
    assert_eq!(merged["shards"], 4);
    assert_eq!(merged["cases"], reference["total_cases"]);
    assert_eq!(
        table(&out),
        table(&one),
        "Slurm's merged table differs from the one-process one"
    );
    eprintln!(
        "slurm: {} cases in 4 array tasks: {slurm_s:.1} s from sbatch to the last task's end, \
         against {one_process_s:.2} s in one process ({:.0} ms of engine overhead per case)",
        reference["total_cases"],
        1000.0 * (slurm_s - one_process_s) / reference["total_cases"].as_f64().unwrap_or(1.0)
    );

    // 2. A task SIGKILLed mid-run, then re-submitted alone: the same table. Longer cases, so the
    // task is still running when its first case is done (its readiness signal on stderr).
    let slow = cluster.dir.join("slow.toml");
    let body = std::fs::read_to_string(&sweep).expect("sweep");
    std::fs::write(&slow, body.replace("duration = 2", "duration = 300")).expect("slow sweep");
    let slow_one = cluster.dir.join("slow-one");
    recd_ok(&["sweep", &s(&slow), "--out", &s(&slow_one), "--json"]);
    let out = cluster.dir.join("slow-slurm");
    let job = cluster.submit("0-3", &slow, &out, &[("RUST_LOG", "recd_campaigns=debug")]);
    let log = cluster.dir.join(format!("work/recd-sweep-{job}-2.out"));
    wait_for(
        Duration::from_secs(240),
        "task 2's first finished case",
        || std::fs::read_to_string(&log).is_ok_and(|l| l.contains("case done")),
    );
    let pid = cluster.task_pid(&job, 2).expect("task 2's recd process");
    let kill = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status();
    assert!(kill.is_ok_and(|s| s.success()), "kill -KILL {pid}");
    let tasks = cluster.wait_job(&job);
    eprintln!("slurm: after the kill: {tasks:?}");
    assert_eq!(tasks.len(), 4, "{tasks:?}");
    assert_ne!(
        tasks[2].1, "COMPLETED",
        "task 2 finished before the kill: {tasks:?}"
    );
    for t in [0, 1, 3] {
        assert_eq!(tasks[t].1, "COMPLETED", "{tasks:?}");
    }
    assert!(
        !out.join("shard-2-of-4.csv").exists(),
        "the killed task left a table"
    );
    let refused = hil_tests::recd(&["sweep", "merge", &s(&out)]);
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused));
    assert!(
        text(&refused).contains("shard-2-of-4.csv"),
        "{}",
        text(&refused)
    );
    let again = cluster.submit("2", &slow, &out, &[("RECD_SHARDS", "4")]);
    assert_all_completed(&cluster.wait_job(&again), 1);
    recd_ok(&["sweep", "merge", &s(&out), "--sweep", &s(&slow), "--json"]);
    assert_eq!(
        table(&out),
        table(&slow_one),
        "the re-run shard changed the merged table"
    );
}
