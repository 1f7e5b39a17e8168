//! Robot-model benchmarks (targets in BENCHMARKS.md, iiwa 14): FK + Jacobian
//! <= 1 µs, one warm-started IK step along a path <= 20 µs, RNEA <= 2 µs;
//! also CRBA, forward dynamics and one 1 kHz controller tick (computed torque
//! plus an RK4 step of the mismatched plant).
//!
//! `cargo bench -p proguide --bench robot`

use divan::{black_box, Bencher};
use nalgebra::{Isometry3, Vector3};
use proguide::robot::{
    tool_offset, Chain, Executor, ExecutorConfig, IkConfig, IkSolver, IkTarget, Integrator, Plan,
    ARM_TOOL_LENGTH,
};

fn main() {
    divan::main();
}

const HOME: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];

/// 64 configurations spread over the joint ranges.
fn configs(c: &Chain) -> Vec<[f64; 7]> {
    (0..64)
        .map(|k| {
            let mut q = [0.0; 7];
            for (i, j) in c.joints().iter().enumerate() {
                let r = 0.5 * (j.limits.upper - j.limits.lower);
                q[i] = j.limits.middle() + 0.8 * r * ((k * 7 + i) as f64 * 0.731).sin();
            }
            q
        })
        .collect()
}

/// A 100-step tool-down table-top path at z = 0.25 m.
fn path() -> Vec<IkTarget> {
    (0..100)
        .map(|k| {
            let s = k as f64 / 99.0;
            IkTarget::ToolDown(Vector3::new(
                0.45 + 0.2 * s + 0.12 * (std::f64::consts::PI * s).sin(),
                -0.3 + 0.6 * s,
                0.25,
            ))
        })
        .collect()
}

/// Tip pose alone.
#[divan::bench]
fn fk(b: Bencher) {
    let c = Chain::iiwa14();
    let qs = configs(&c);
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        c.tip_pose(black_box(&qs[i]))
    });
}

/// Tool pose and the geometric Jacobian at the tool point, one pass (target <= 1 µs).
#[divan::bench]
fn fk_and_jacobian(b: Bencher) {
    let c = Chain::iiwa14();
    let tool = tool_offset(ARM_TOOL_LENGTH);
    let qs = configs(&c);
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        c.tool_pose_and_jacobian(black_box(&qs[i]), &tool)
    });
}

/// One warm-started tool-down IK solve, stepping along a 100-step path
/// (each solve seeded from the previous one; target <= 20 µs).
#[divan::bench]
fn ik_path_step(b: Bencher) {
    let s = IkSolver::new(
        &Chain::iiwa14(),
        tool_offset(ARM_TOOL_LENGTH),
        IkConfig::default(),
    )
    .unwrap();
    let targets = path();
    let start = s.solve(&targets[0], &HOME).q;
    let mut q = start.clone();
    let mut out = [0.0; 7];
    let mut k = 0;
    b.bench_local(|| {
        k += 1;
        if k == targets.len() {
            k = 1;
            q.copy_from_slice(&start);
        }
        let r = s.solve_into(&targets[k], &q, &mut out);
        q.copy_from_slice(&out);
        r
    });
}

/// One full-pose IK solve from a seed 0.1 rad away from the solution.
#[divan::bench]
fn ik_pose_nearby(b: Bencher) {
    let c = Chain::iiwa14();
    let s = IkSolver::new(&c, Isometry3::identity(), IkConfig::default()).unwrap();
    let qs = configs(&c);
    let cases: Vec<(IkTarget, [f64; 7])> = qs
        .iter()
        .map(|q| {
            let mut seed = *q;
            for (i, v) in seed.iter_mut().enumerate() {
                *v += 0.1 * (i as f64).cos();
            }
            (IkTarget::Pose(c.tip_pose(q)), seed)
        })
        .collect();
    let mut out = [0.0; 7];
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % cases.len();
        s.solve_into(&cases[i].0, &cases[i].1, &mut out)
    });
}

/// Inverse dynamics (target <= 2 µs).
#[divan::bench]
fn rnea(b: Bencher) {
    let c = Chain::iiwa14();
    let qs = configs(&c);
    let qd = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6];
    let qdd = [1.0, -0.5, 0.3, 2.0, -1.0, 0.7, 0.2];
    let mut tau = [0.0; 7];
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        c.rnea(black_box(&qs[i]), &qd, &qdd, &mut tau);
        tau
    });
}

/// Mass matrix.
#[divan::bench]
fn crba(b: Bencher) {
    let c = Chain::iiwa14();
    let qs = configs(&c);
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        c.mass_matrix(black_box(&qs[i]))
    });
}

/// Forward dynamics (CRBA + RNEA bias + Cholesky).
#[divan::bench]
fn forward_dynamics(b: Bencher) {
    let c = Chain::iiwa14();
    let qs = configs(&c);
    let qd = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6];
    let tau = [10.0, -20.0, 5.0, 8.0, -1.0, 0.5, 0.1];
    let mut qdd = [0.0; 7];
    let mut i = 0;
    b.bench_local(|| {
        i = (i + 1) % qs.len();
        c.forward_dynamics(black_box(&qs[i]), &qd, &tau, &mut qdd)
            .unwrap();
        qdd
    });
}

fn executor(integrator: Integrator) -> Executor {
    let c = Chain::iiwa14();
    let s = IkSolver::new(&c, tool_offset(ARM_TOOL_LENGTH), IkConfig::default()).unwrap();
    let targets = path();
    let start = s.solve(&targets[0], &HOME).q;
    let q = s.solve_path(&targets, &start).q;
    let cfg = ExecutorConfig {
        integrator,
        ..ExecutorConfig::default()
    };
    Executor::new(&c, Plan::new(&q, 3.0).unwrap(), s.tool(), cfg).unwrap()
}

/// One control tick: reference, computed torque (CRBA + RNEA of the model),
/// two tool-tip FKs for the record, and one plant step (RK4 = 4 forward
/// dynamics, or semi-implicit Euler = 1). The executor restarts every 3 s.
#[divan::bench(args = ["rk4", "semi_implicit_euler"])]
fn controller_tick(b: Bencher, integrator: &str) {
    let integrator = match integrator {
        "rk4" => Integrator::Rk4,
        _ => Integrator::SemiImplicitEuler,
    };
    let template = executor(integrator);
    let mut ex = template.clone();
    b.bench_local(|| {
        if ex.done() {
            ex = template.clone();
        }
        ex.step().unwrap()
    });
}
