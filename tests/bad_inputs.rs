//! The bad-input corpus (issue 17): every bad scene (`tests/bad_scenes/`), JETSPIN input
//! (`tests/bad_jetspin/`) and command-line flag (the table below) is refused by the real
//! binary with a non-zero exit, its pinned message and no panic, within a time limit, and
//! leaves no output file behind. The scenes' messages are also checked through the library
//! in tests/scenes.rs; here they go through `jetsde run`, so the refusal happens before any
//! output is written.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Every case must end well within this (they are refused before any work; the slowest, the
/// `dt` study with an off-ladder `--n-max`, runs a short ladder first). A hang fails the test.
const DEADLINE: Duration = Duration::from_secs(60);

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh scratch directory for one case.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("jetsde-bad-inputs-{}", std::process::id())).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct Outcome {
    code: Option<i32>,
    stderr: String,
}

/// Run the binary in `cwd`, killing it at the deadline. Output goes to files, not pipes, so
/// a chatty child cannot block on a full pipe while we wait.
fn jetsde(args: &[OsString], cwd: &Path, log: &Path) -> Outcome {
    let (out, err) = (log.join("stdout"), log.join("stderr"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_jetsde"))
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > DEADLINE {
            let _ = child.kill();
            let _ = child.wait();
            panic!("`jetsde {}` still running after {DEADLINE:?}: killed", show(args));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Outcome { code: status.code(), stderr: std::fs::read_to_string(&err).unwrap() }
}

fn show(args: &[OsString]) -> String {
    args.iter().map(|a| a.to_string_lossy()).collect::<Vec<_>>().join(" ")
}

/// Files (at any depth) under `dir`; none may exist after a refused run.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut v = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() { v.extend(files_under(&p)) } else { v.push(p) }
        }
    }
    v
}

/// Run one case and check the refusal; `out` is the directory the command was told to write.
fn refused(args: &[OsString], cwd: &Path, out: &Path, log: &Path, expect: &[&str]) {
    let o = jetsde(args, cwd, log);
    let cmd = show(args);
    assert!(o.code.is_some_and(|c| c != 0), "`jetsde {cmd}` exited with {:?}:\n{}", o.code, o.stderr);
    assert!(!o.stderr.contains("panicked"), "`jetsde {cmd}` panicked:\n{}", o.stderr);
    for e in expect {
        assert!(o.stderr.contains(e), "`jetsde {cmd}`:\n  got:  {}\n  want: {e}", o.stderr.trim());
    }
    let left = files_under(out);
    assert!(left.is_empty(), "`jetsde {cmd}` was refused but wrote {left:?}");
}

/// The first line of a corpus file pins its message: `<comment>expect: <fragment>`.
fn pinned(p: &Path, comment: &str) -> String {
    let text = String::from_utf8_lossy(&std::fs::read(p).unwrap()).into_owned();
    let first = text.lines().next().unwrap_or("");
    first.strip_prefix(comment).and_then(|l| l.strip_prefix("expect: ")).unwrap_or_else(|| panic!("{}: first line must pin the message", p.display())).to_string()
}

/// Corpus files with extension `ext`, sorted (so failures are reproducible).
fn corpus(dir: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join(dir)).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|x| x == ext)).collect();
    v.sort();
    v
}

fn os(v: &[&str]) -> Vec<OsString> {
    v.iter().map(OsString::from).collect()
}

/// Every bad scene through `jetsde run`: refused on load, nothing written to --out.
fn scene_cases() -> usize {
    let files = corpus("tests/bad_scenes", "toml");
    for p in &files {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let dir = scratch(&format!("scene-{name}"));
        let out = dir.join("out");
        let expect = pinned(p, "# ");
        let mut args = os(&["run"]);
        args.push(p.into());
        args.extend(os(&["--out"]));
        args.push(out.clone().into());
        refused(&args, &dir, &out, &dir, &[&expect, &name]);
    }
    files.len()
}

/// Every bad JETSPIN input through `jetsde import-jetspin`, run in the corpus directory with
/// the file's bare name (the name the pinned message was taken with): refused, naming the
/// file, and no scene written.
fn jetspin_cases() -> usize {
    let files = corpus("tests/bad_jetspin", "dat");
    for p in &files {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let dir = scratch(&format!("jetspin-{name}"));
        let out = dir.join("out");
        let expect = pinned(p, "! ");
        let mut args = os(&["import-jetspin", &name, "-o"]);
        args.push(out.join("scene.toml").into());
        refused(&args, p.parent().unwrap(), &out, &dir, &[&expect, &format!("JETSPIN input `{name}`")]);
    }
    files.len()
}

/// Command-line flags: (arguments, message fragments). `SCENE` is a valid scene, `OUT` the
/// case's output directory, `FILE` a regular file (so `FILE/out` cannot be created).
/// Bad sweep files (`tests/bad_sweeps/`, the first line pins the message): run from their
/// directory, so the message names the file as given.
fn sweep_cases() -> usize {
    let files = corpus("tests/bad_sweeps", "toml");
    for p in &files {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let dir = scratch(&format!("sweep-{name}"));
        let out = dir.join("out");
        let expect = pinned(p, "# ");
        let mut args = os(&["sweep", &name, "--out"]);
        args.push(out.clone().into());
        refused(&args, p.parent().unwrap(), &out, &dir, &[&expect, &name]);
    }
    files.len()
}

const CLI: &[(&[&str], &[&str])] = &[
    (&["run", "SCENE", "--until", "inf", "--out", "OUT"], &["invalid --until = inf: valid: first-hit, or a positive, finite end time in seconds"]),
    (&["run", "SCENE", "--until", "nan", "--out", "OUT"], &["invalid --until = nan: valid: first-hit"]),
    (&["run", "SCENE", "--until", "-1", "--out", "OUT"], &["invalid --until = -1: valid: first-hit"]),
    (&["run", "SCENE", "--until=0", "--out", "OUT"], &["invalid --until = 0: valid: first-hit"]),
    (&["run", "SCENE", "--until", "forever", "--out", "OUT"], &["invalid --until = forever: valid: first-hit"]),
    (&["run", "SCENE", "--dt", "0", "--out", "OUT"], &["invalid --dt = 0: must be a positive, finite time step in seconds"]),
    (&["run", "SCENE", "--dt", "-1", "--out", "OUT"], &["invalid --dt = -1: must be a positive, finite time step"]),
    (&["run", "SCENE", "--dt", "-1e-8", "--out", "OUT"], &["invalid --dt = -0.00000001: must be a positive, finite time step"]),
    (&["run", "SCENE", "--dt", "nan", "--out", "OUT"], &["invalid --dt = NaN: must be a positive, finite time step"]),
    (&["run", "SCENE", "--dt", "inf", "--out", "OUT"], &["invalid --dt = inf: must be a positive, finite time step"]),
    (&["run", "SCENE", "--dt", "1e-6s", "--out", "OUT"], &["invalid value '1e-6s' for '--dt <DT>'"]),
    (&["run", "SCENE", "--print-every", "0", "--out", "OUT"], &["invalid --print-every = 0: must be a positive, finite time in seconds"]),
    (&["run", "SCENE", "--print-every", "-1e-4", "--out", "OUT"], &["invalid --print-every = -0.0001: must be a positive, finite"]),
    (&["run", "SCENE", "--print-every", "inf", "--out", "OUT"], &["invalid --print-every = inf: must be a positive, finite"]),
    (&["--threads", "0", "run", "SCENE", "--out", "OUT"], &["invalid --threads = 0: must be at least 1"]),
    (&["run", "SCENE", "--threads", "-2", "--out", "OUT"], &["invalid value '-2' for '--threads <THREADS>'"]),
    (&["run", "SCENE", "--seed", "-1", "--out", "OUT"], &["invalid value '-1' for '--seed <SEED>'"]),
    (&["run", "SCENE", "--adaptive", "--tol", "0", "--out", "OUT"], &["invalid --tol = 0: must be a positive finite (dimensionless) tolerance"]),
    (&["run", "SCENE", "--adaptive", "--tol", "-1e-3", "--out", "OUT"], &["invalid --tol = -0.001: must be a positive finite"]),
    (&["run", "SCENE", "--adaptive", "--tol", "nan", "--out", "OUT"], &["invalid --tol = NaN: must be a positive finite"]),
    (&["run", "SCENE", "--adaptive", "--out", "OUT"], &["invalid --tol = missing: --adaptive needs a tolerance"]),
    (&["run", "SCENE", "--adaptive", "--tol", "1e-3", "--h-max=-1", "--out", "OUT"], &["invalid --h-max = -1: must be a positive finite number"]),
    (&["run", "SCENE", "--adaptive", "--tol", "1e-3", "--atol-r", "0", "--out", "OUT"], &["invalid --atol-r = 0: must be a positive finite number"]),
    (&["run", "SCENE", "--adaptive", "--tol", "1e-3", "--max-steps", "0", "--out", "OUT"], &["invalid --max-steps = 0: must be at least 1"]),
    (&["run", "SCENE", "--adaptive", "--tol", "1e-3", "--estimator", "magic", "--out", "OUT"], &["unknown error estimator `magic`; valid: auto, embedded, doubling"]),
    (&["run", "SCENE", "--path", "tree", "--tree-cell", "0", "--out", "OUT"], &["invalid --tree-cell = 0: must be a positive lattice cell in seconds"]),
    (&["run", "SCENE", "--path", "bush", "--out", "OUT"], &["invalid --path = bush: valid: grid"]),
    (&["run", "SCENE", "--scheme", "rk4", "--out", "OUT"], &["unknown scheme `rk4`; valid: em,"]),
    (&["run", "missing-scene.toml", "--out", "OUT"], &["I/O error on `missing-scene.toml`: No such file or directory"]),
    (&["run", "SCENE", "--dt", "1e-6", "--until", "1e-5", "--out", "FILE/out"], &["invalid --out = FILE/out: cannot create the output directory"]),
    (&["scene", "show", "missing-scene.toml"], &["I/O error on `missing-scene.toml`: No such file or directory"]),
    (&["ensemble", "SCENE", "--trajectories", "0", "--out", "OUT"], &["invalid --trajectories = 0: need at least 1"]),
    (&["ensemble", "SCENE", "--trajectories", "-3", "--out", "OUT"], &["invalid value '-3' for '--trajectories <TRAJECTORIES>'"]),
    (&["ensemble", "SCENE", "--trajectories", "2", "--until", "-1", "--out", "OUT"], &["invalid --until = -1: valid: first-hit"]),
    (&["ensemble", "SCENE", "--trajectories", "2", "--dt", "nan", "--out", "OUT"], &["invalid --dt = NaN: must be a positive, finite time step"]),
    (&["ensemble", "SCENE", "--trajectories", "2", "--series", "--print-every", "0", "--out", "OUT"], &["invalid --print-every = 0: must be a positive interval in seconds"]),
    (&["ensemble", "SCENE", "--trajectories", "2", "--out", "FILE/out"], &["invalid --out = FILE/out: cannot create the output directory"]),
    (&["ensemble", "SCENE", "--trajectories", "2", "--shard", "2/2", "--out", "OUT"], &["invalid --shard = 2/2: I must be below N (shards count from 0); give I/N with 0 <= I < N"]),
    (&["ensemble", "SCENE", "--trajectories", "2", "--shard", "1of2", "--out", "OUT"], &["invalid --shard = 1of2: not of the form I/N"]),
    (&["ensemble", "SCENE", "--trajectories", "2", "--shard", "0/0", "--out", "OUT"], &["invalid --shard = 0/0: N must be at least 1"]),
    (&["sweep", "missing-sweep.toml", "--out", "OUT"], &["I/O error on `missing-sweep.toml`: No such file or directory"]),
    (&["sweep", "missing-sweep.toml", "--shard", "3/2", "--out", "OUT"], &["invalid --shard = 3/2: I must be below N"]),
    (&["merge", "FILE", "--out", "OUT"], &["invalid FILE = no meta.json: not a finished shard"]),
    (&["merge", "missing-shard", "--out", "OUT"], &["invalid missing-shard = no meta.json: not a finished shard"]),
    (&["slurm", "SCENE", "--shards", "0", "--trajectories", "4", "--out", "OUT"], &["invalid --shards = 0: need at least 1"]),
    (&["slurm", "SCENE", "--shards", "2", "--out", "OUT"], &["invalid --trajectories = missing: a scene's ensemble needs --trajectories"]),
    (&["slurm", "SCENE", "--shards", "2", "--trajectories", "4", "--out", "OUT", "--", "--out", "x"], &["invalid slurm -- arguments = --out: --out and --shard are set by the scripts"]),
    (&["dt", "--problem", "ou", "--scheme", "em", "--tol", "0", "--out", "OUT"], &["invalid --tol = 0: must be a positive finite error"]),
    (&["dt", "--problem", "ou", "--scheme", "em", "--tol", "-1", "--out", "OUT"], &["invalid --tol = -1: must be a positive finite error"]),
    (&["dt", "--problem", "ou", "--scheme", "em", "--tol", "nan", "--out", "OUT"], &["invalid --tol = NaN: must be a positive finite error"]),
    (&["dt", "--problem", "ou", "--scheme", "em", "--tol", "inf", "--out", "OUT"], &["invalid --tol = inf: must be a positive finite error"]),
    (&["dt", "--problem", "ou", "--scheme", "em", "--tol", "abc", "--out", "OUT"], &["invalid --tol = abc: must be a number, e.g. 1e-3"]),
    // An n_max that is not n_start·2^k once made the ladder search cycle forever.
    (
        &["dt", "--problem", "ou", "--scheme", "em", "--tol", "1e-12", "--n-max", "300", "--paths", "20", "--no-adaptive", "--out", "OUT"],
        &["invalid --tol = 0.000000000001: no step down to h = T/256", "within --n-max 300", "raise the target or --n-max"],
    ),
    (&["dt", "--problem", "ou", "--scheme", "em", "--tol", "1e-3", "--n-max", "0", "--out", "OUT"], &["invalid --n-max = 0: must be at least the ladder's first step count"]),
    (&["dt", "--problem", "bogus", "--scheme", "em", "--tol", "1e-3", "--out", "OUT"], &["bogus", "double-well"]),
    (&["dt", "--problem", "ou", "--scheme", "em", "--tol", "1e-3", "--out", "FILE/out"], &["invalid --out = FILE/out: cannot create the output directory"]),
    (&["dt", "--scene", "SCENE", "--scheme", "legacy-jetspin", "--tol", "t_first=0", "--out", "OUT"], &["invalid --tol = t_first=0: must be a positive finite relative error"]),
    (&["dt", "--scene", "SCENE", "--scheme", "legacy-jetspin", "--tol", "1e-3", "--dts", "0", "--out", "OUT"], &["invalid --dts = 0: steps must be positive times in seconds"]),
    (&["convergence", "--problem", "ou", "--schemes", "em", "--paths", "1", "--out", "OUT"], &["invalid --paths = 1: need at least 2"]),
    (&["convergence", "--problem", "ou", "--schemes", "em", "--steps", "8", "--out", "OUT"], &["invalid --steps = [8]: give at least two positive step counts"]),
    (&["convergence", "--problem", "ou", "--schemes", "em", "--ci-rel", "2", "--out", "OUT"], &["invalid --ci-rel = 2: must be in (0, 1)"]),
    (&["work-precision", "--problem", "ou", "--schemes", "em", "--repeats", "0", "--out", "OUT"], &["invalid --repeats/--timing-paths = 0/200: both must be at least 1"]),
    (&["work-precision", "--problem", "ou", "--schemes", "em", "--steps", "8", "--adaptive", "--out", "OUT"], &["invalid --steps = [8]: give at least two positive step counts"]),
    (&["work-precision", "--problem", "ou", "--schemes", "em", "--paths", "1", "--adaptive", "--out", "OUT"], &["invalid --paths = 1: need at least 2"]),
    (&["import-jetspin", "missing-input.dat", "-o", "OUT/scene.toml"], &["I/O error on `missing-input.dat`: No such file or directory"]),
    (&["import-jetspin", "INPUT3", "--conventions", "jetspin-9", "-o", "OUT/scene.toml"], &["unknown convention set `jetspin-9`; valid: jetspin-1.20, jetspin-1.21, physical"]),
];

fn cli_cases() -> usize {
    let scene = root().join("experiments/scenes/paper-case-2.toml");
    let input3 = root().join("tests/data/jetspin/input-3/input.dat");
    for (i, (args, expect)) in CLI.iter().enumerate() {
        let dir = scratch(&format!("cli-{i}"));
        std::fs::write(dir.join("FILE"), "a regular file").unwrap();
        let out = dir.join("out");
        let fill = |a: &str| -> OsString {
            match a {
                "SCENE" => scene.clone().into(),
                "INPUT3" => input3.clone().into(),
                _ => a.replace("OUT", "out").into(),
            }
        };
        let args: Vec<OsString> = args.iter().map(|a| fill(a)).collect();
        refused(&args, &dir, &out, &dir, expect);
    }
    CLI.len()
}

/// One test for the three corpora, so that the total is counted where it is asserted.
#[test]
fn bad_inputs_are_refused_with_their_pinned_message() {
    let (s, j, c, w) = (scene_cases(), jetspin_cases(), cli_cases(), sweep_cases());
    eprintln!("bad-input corpus: {s} scenes, {j} JETSPIN inputs, {c} command lines, {w} sweep files");
    assert!(w >= 10, "{w} sweep files");
    // The counts guard against a corpus directory silently emptied or moved.
    assert!(s >= 80 && j >= 35 && c >= 50, "{s} scenes, {j} JETSPIN inputs, {c} command lines");
    assert!(s + j + c >= 60);
}
