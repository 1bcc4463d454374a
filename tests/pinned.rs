//! Outputs the one-loop change (issue 15) must not move, pinned by their bytes.
//!
//! The hashes below were computed by the code at commit 3e691b3 (before the jet's time loop
//! moved into `solve`), with `JETSDE_PIN_PRINT=1 cargo test --release --test pinned --
//! --nocapture`, which prints the table instead of checking it. Any change to one of these
//! files — a different step, event order, rounding — changes its hash; a change that is meant
//! to move them must say so and re-pin with that command.
//!
//! Columns appended since (`orders.csv`'s `dropped`) are cut before hashing (`content`), so
//! the pins still hold every earlier byte.
//!
//! Re-pinned once on purpose: `late-ensemble/stationary.csv` and `summary.csv`, when the
//! crate's two mean/SE functions became one (`stats::mean_sd`, SE `√(s²/n)` instead of
//! `s/√n`): their `se` column moved in the last digit, every other byte of every file stayed.
//!
//! What is pinned: fixed-step case II to the first hit with `legacy-jetspin`, `sra3` and
//! `imex` (`result.json`, `final.xyz`, `timeseries.csv`); a fixed-step run to 0.025 s with
//! snapshots, impacts and the late observables; a two-trajectory ensemble to 0.03 s with its
//! series and every late-observable file; the showcase's `orders.csv`; `stability`'s CSVs.

use std::path::{Path, PathBuf};
use std::process::Command;

fn jetsde() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jetsde"))
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn run(args: &[&str], out: &Path) {
    let o = jetsde().args(args).arg("--out").arg(out).output().unwrap();
    assert!(o.status.success(), "jetsde {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

fn scene(name: &str) -> String {
    format!("{}/experiments/scenes/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Every file under `dir` whose name ends in one of `exts`, relative, sorted.
fn files(dir: &Path, exts: &[&str]) -> Vec<PathBuf> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if exts.iter().any(|x| p.to_string_lossy().ends_with(x)) {
                v.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    v.sort();
    v
}

/// The bytes a file is pinned by. An ensemble writes `first_hit.csv` and
/// `stationary_trajectories.csv` a row as each trajectory finishes, so on two threads their
/// row order is the finishing order: those two are pinned by their header and their sorted rows.
fn content(p: &Path) -> Vec<u8> {
    let bytes = std::fs::read(p).unwrap();
    let name = p.file_name().unwrap().to_string_lossy();
    if name == "orders.csv" {
        // `dropped` (the fit window's left-out levels, issue 19) was appended after the pin:
        // the pinned bytes are those of every earlier column, which must not move.
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.starts_with("scheme,order,") && text.lines().next().unwrap().ends_with(",levels,dropped"), "{text}");
        let kept: Vec<&str> = text.split('\n').map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a)).collect();
        return kept.join("\n").into_bytes();
    }
    if name != "first_hit.csv" && name != "stationary_trajectories.csv" {
        return bytes;
    }
    let text = String::from_utf8(bytes).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[1..].sort_unstable();
    lines.join("\n").into_bytes()
}

/// (file, FNV-1a 64 of its bytes) at commit 3e691b3.
const PINNED: &[(&str, u64)] = &[
    ("first-hit-legacy-jetspin/result.json", 0x2a39c75100b70d6e),
    ("first-hit-legacy-jetspin/final.xyz", 0xaf846c95d4026ca4),
    ("first-hit-legacy-jetspin/timeseries.csv", 0xcf9b572245e30c7d),
    ("first-hit-sra3/result.json", 0x67041101c1ca822c),
    ("first-hit-sra3/final.xyz", 0x7a567d94e3337ac5),
    ("first-hit-sra3/timeseries.csv", 0x37616c0fd6302ba7),
    ("first-hit-imex/result.json", 0xbe545c33f5b8ada8),
    ("first-hit-imex/final.xyz", 0x2649d32f95733eb0),
    ("first-hit-imex/timeseries.csv", 0xe66b607ae1412989),
    ("late-run/density.csv", 0x4ea3262f3ff40036),
    ("late-run/density.vtk", 0x18215678f2ee511f),
    ("late-run/density_xy.svg", 0xfe2a155f69c24b12),
    ("late-run/deposition.csv", 0x08965a71dabefe84),
    ("late-run/deposition.svg", 0x0d5e2e6de9c45d44),
    ("late-run/fibre_radius.csv", 0x65b73154f1e48ee8),
    ("late-run/fibre_radius.svg", 0x219243ad56815e0d),
    ("late-run/final.vtk", 0x9e40ec67ca07accb),
    ("late-run/final.xyz", 0x882fbcaa43d832d6),
    ("late-run/impacts.csv", 0xab5928fbc246fe19),
    ("late-run/profiles.csv", 0x5dc7fc7d7b9b0bc4),
    ("late-run/profiles_curvature.svg", 0x99e467c21523279c),
    ("late-run/profiles_radius.svg", 0xb0a3e583722b6682),
    ("late-run/snapshots/frame_000000.vtk", 0x209620e86026dba2),
    ("late-run/snapshots/frame_000000.xyz", 0xbf309cec690827f5),
    ("late-run/snapshots/frame_000001.vtk", 0x38bb800465c75fb3),
    ("late-run/snapshots/frame_000001.xyz", 0x5d19b32d5902beac),
    ("late-run/snapshots/frame_000002.vtk", 0x98157c5abc2407da),
    ("late-run/snapshots/frame_000002.xyz", 0x165d01885ea7f3c8),
    ("late-run/snapshots/frame_000003.vtk", 0x5ee8cc16d4a8f714),
    ("late-run/snapshots/frame_000003.xyz", 0x54513dbb153a7957),
    ("late-run/snapshots/frame_000004.vtk", 0x2163d6b415c7e4b3),
    ("late-run/snapshots/frame_000004.xyz", 0xacc6dd04e977af18),
    ("late-run/snapshots/frame_000005.vtk", 0x9e40ec67ca07accb),
    ("late-run/snapshots/frame_000005.xyz", 0x882fbcaa43d832d6),
    ("late-run/stationary.csv", 0x4140ed3a48d87017),
    ("late-run/timeseries.csv", 0x721712fbeee84641),
    ("late-run/result.json", 0x06213d1eb3337354),
    ("late-ensemble/density.csv", 0x7715c29e9ea5aac2),
    ("late-ensemble/density.vtk", 0xf77d1d59b23c1cee),
    ("late-ensemble/density_xy.svg", 0x218fed170b1825db),
    ("late-ensemble/deposition.csv", 0x8adc48fc82371239),
    ("late-ensemble/deposition.svg", 0xce52200917bf0474),
    ("late-ensemble/fibre_radius.csv", 0xccd70c00f70f8c6b),
    ("late-ensemble/fibre_radius.svg", 0x8943766dcf53892e),
    ("late-ensemble/first_hit.csv", 0xe544048ecd64952d),
    ("late-ensemble/mean_series.csv", 0xcf97ce1608cb150a),
    ("late-ensemble/profiles.csv", 0x458d349d605fdc53),
    ("late-ensemble/profiles_curvature.svg", 0x11b02ee8da6a3ce7),
    ("late-ensemble/profiles_radius.svg", 0x8ab9e0b09dc4c9e8),
    ("late-ensemble/series/trajectory_0000.csv", 0xd198cbb0634a4709),
    ("late-ensemble/series/trajectory_0001.csv", 0xf1bde759cc3bd1c7),
    ("late-ensemble/stationary.csv", 0x7cd4dd97e6454b45),
    ("late-ensemble/stationary_trajectories.csv", 0xd95e2e3be713eb6b),
    ("late-ensemble/summary.csv", 0xdc0b482e8b89735d),
    ("showcase/double-well/orders.csv", 0xb38dfc7b6ce3e2e6),
    ("showcase/gbm/orders.csv", 0x55ea2466d830f7e0),
    ("showcase/ou/orders.csv", 0x18aa7acb440b002a),
    ("stability/ms_region.csv", 0x3490874544bfbbc7),
    ("stability/ou_variance.csv", 0xc3f06950c842ba4c),
];

#[test]
fn outputs_are_bit_identical_to_before_the_one_loop_change() {
    let root = std::env::temp_dir().join(format!("jetsde-pinned-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let case2 = scene("paper-case-2.toml");
    for (scheme, dt) in [("legacy-jetspin", "1e-7"), ("sra3", "1e-6"), ("imex", "1e-6")] {
        run(&["run", &case2, "--scheme", scheme, "--dt", dt, "--threads", "1"], &root.join(format!("first-hit-{scheme}")));
    }
    // Snapshots and impacts on top of the scene's late observables.
    let extra = root.join("case-2-outputs.toml");
    std::fs::create_dir_all(&root).unwrap();
    let text = std::fs::read_to_string(&case2).unwrap() + "\n[outputs.snapshots]\nevery_s = 0.005\n[outputs.impacts]\n";
    std::fs::write(&extra, text).unwrap();
    run(&["run", extra.to_str().unwrap(), "--dt", "1e-6", "--until", "0.025", "--print-every", "1e-3", "--threads", "2"], &root.join("late-run"));
    run(&["ensemble", &case2, "--trajectories", "2", "--dt", "1e-6", "--until", "0.03", "--series", "--print-every", "1e-3", "--threads", "2"], &root.join("late-ensemble"));
    run(&["showcase", "--paths", "200"], &root.join("showcase"));
    // The schemes registered when the pins were taken, in their order (a scheme added since
    // adds rows to the default run, which is not a change of the pinned ones).
    let pinned_schemes = "em,milstein,platen15,sra1,sra3,heun-weak2,theta-em,theta-em:1,theta-milstein,theta-milstein:1,ssbe,trapezoidal15,baoab-j";
    run(&["stability", "--schemes", pinned_schemes], &root.join("stability"));

    let mut got = Vec::new();
    for sub in ["first-hit-legacy-jetspin", "first-hit-sra3", "first-hit-imex"] {
        for f in ["result.json", "final.xyz", "timeseries.csv"] {
            got.push(format!("{sub}/{f}"));
        }
    }
    for sub in ["late-run", "late-ensemble"] {
        for f in files(&root.join(sub), &[".csv", ".xyz", ".vtk", ".svg"]) {
            got.push(format!("{sub}/{}", f.display()));
        }
        got.push(format!("{sub}/result.json"));
    }
    got.retain(|f| root.join(f).exists());
    for f in files(&root.join("showcase"), &["orders.csv"]) {
        got.push(format!("showcase/{}", f.display()));
    }
    for f in ["ms_region.csv", "ou_variance.csv"] {
        got.push(format!("stability/{f}"));
    }
    let hashes: Vec<(String, u64)> = got.iter().map(|f| (f.clone(), fnv1a(&content(&root.join(f))))).collect();
    if std::env::var_os("JETSDE_PIN_PRINT").is_some() {
        for (f, h) in &hashes {
            println!("    (\"{f}\", 0x{h:016x}),");
        }
        return;
    }
    let mut bad = Vec::new();
    for (f, h) in PINNED {
        match hashes.iter().find(|(g, _)| g == f) {
            None => bad.push(format!("{f}: not written")),
            Some((_, g)) if g != h => bad.push(format!("{f}: hash 0x{g:016x}, pinned 0x{h:016x}")),
            _ => {}
        }
    }
    for (f, _) in &hashes {
        if !PINNED.iter().any(|(p, _)| p == f) {
            bad.push(format!("{f}: written but not pinned"));
        }
    }
    assert!(bad.is_empty(), "outputs moved (files under {}):\n{}", root.display(), bad.join("\n"));
    let _ = std::fs::remove_dir_all(&root);
}
