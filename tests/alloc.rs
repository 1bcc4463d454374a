//! The step loop does not allocate: a counting global allocator sees zero allocations during
//! `solve` for every scheme on problems of each noise kind (caches, workspace, path and
//! observer are built before the loop).


use jetsde::brownian::{BrownianTree, TreeSpec, rng::trajectory_key};
use jetsde::catalogue::{TestProblem, gbm::Gbm, kubo::Kubo, maxwell::Maxwell, tilted::TiltedDrag};
use jetsde::control::ConstantStep;
use jetsde::observe::SaveAt;
use jetsde::scheme::{self, SchemeName};
use jetsde::sde::Diffusion;
use jetsde::solve::{SolveOptions, Workspace, solve};

// Per-thread count: the test harness's own threads may allocate while the loop runs.
mod common;
use common::allocs;

fn check<P: TestProblem>(p: &P) {
    let info = p.info();
    let n = 1000u64;
    let keys: Vec<u64> = (0..p.diffusion().noise_dim()).map(|j| p.noise_key(j)).collect();
    for s in SchemeName::ALL {
        let Ok(mut sch) = scheme::build(p, s, info.name) else { continue };
        let spec = TreeSpec::for_step_counts(0.0, info.t_end, &[n], 0).unwrap();
        let mut path = BrownianTree::new(spec, trajectory_key(1, 0), &keys).unwrap();
        let mut ws = Workspace::for_model(p);
        let mut obs = SaveAt::new((1..=4).map(|k| info.t_end * k as f64 / 4.0).collect(), p.dim());
        let mut ctl = ConstantStep::new(info.t_end / n as f64);
        let mut x = p.x0();
        let before = allocs();
        let st = solve(p, sch.as_mut(), &mut path, &mut ctl, &mut obs, &mut ws, &mut x, 0.0, info.t_end, SolveOptions::default()).unwrap();
        let after = allocs();
        assert_eq!(st.accepted, n);
        assert_eq!(obs.saved(), 4, "{s}: the observer saw every requested time");
        assert_eq!(obs.state(3), &x[..], "{s}: the last saved state is the final one");
        assert_eq!(after - before, 0, "{s} on {}: {} allocations in the step loop", info.name, after - before);
    }
}

#[test]
fn step_loop_does_not_allocate() {
    check(&TiltedDrag::three_beads());
    check(&TiltedDrag::standard());
    check(&Gbm::strong_set());
    check(&Kubo::standard());
    check(&Maxwell::oscillatory());
}
