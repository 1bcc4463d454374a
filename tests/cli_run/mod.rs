//! Running the `jetsde` binary and comparing the directories it writes, shared by test files
//! (`mod cli_run;`).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The binary under test.
pub fn jetsde() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jetsde"))
}

/// Run `jetsde args…`, which must succeed (its stderr is the failure message).
pub fn run(args: &[&str]) -> std::process::Output {
    let out = jetsde().args(args).output().unwrap();
    assert!(out.status.success(), "jetsde {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
    out
}

/// Every file under `dir` (relative paths, sorted).
pub fn files(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, d: &Path, v: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() { walk(root, &p, v) } else { v.push(p.strip_prefix(root).unwrap().to_path_buf()) }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

/// The same files with the same bytes under `a` and `b`, every `meta.json` aside (run facts).
pub fn assert_same_files(a: &Path, b: &Path) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(fa, fb, "{} and {} hold different files", a.display(), b.display());
    for f in fa.iter().filter(|f| f.file_name().unwrap() != "meta.json") {
        assert!(std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(), "{} differs between {} and {}", f.display(), a.display(), b.display());
    }
}
