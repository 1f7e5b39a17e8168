//! Tests of declared tasks and their files.

use super::*;

const PARTICLE: &str = r#"
dofs = 2
dof_names = ["x", "y"]
steps = 200
basis = 10
beta = 20.0
samples = 100
max_iterations = 200
relevance_samples = 100
alpha = 1e-3

[environment]
names = ["xc", "yc", "xg", "yg"]
low = [2.0, 1.0, "xc + 1.5", 0.0]
high = [8.0, 9.0, 10.0, 10.0]

[[objective]]
kind = "start"
point = [0.5, 5.0]
success_max = 0.1

[[objective]]
kind = "walls"
env = ["xc", "yc", "xg", "yg"]
success_max = 0.0

[[objective]]
kind = "end"
point = ["xg", "yg"]
success_max = 0.1
"#;

#[test]
fn the_particle_task_as_a_file_matches_the_built_in_one() {
    use crate::tasks::particle::ParticleTask;
    let t = DeclaredTask::parse(PARTICLE, Path::new("particle.toml")).unwrap();
    let b = ParticleTask::default();
    assert_eq!(t.env_dim(), 4);
    assert_eq!(t.shape(), b.shape());
    assert_eq!(t.name(), "particle");
    let (ft, fb) = (t.fit_config(), b.fit_config());
    assert_eq!(ft.validate().unwrap(), fb.validate().unwrap());
    assert_eq!((ft.ridge, ft.steps), (fb.ridge, fb.steps));
    assert_eq!(t.optim_config(), b.optim_config());
    // Same draws, same environments.
    for i in 0..50 {
        let mut r1 = crate::rng::stream(1, "env", i);
        let mut r2 = crate::rng::stream(1, "env", i);
        let e = t.sample_env(&mut r1);
        assert_eq!(e, b.sample_env(&mut r2));
        assert_eq!(t.objectives(&e).unwrap(), b.objectives(&e).unwrap());
    }
    // Same success test.
    let env = [5.0, 5.0, 8.0, 2.0];
    let traj: Vec<f64> = (0..200)
        .flat_map(|k| {
            let z = k as f64 / 199.0;
            // start (0.5, 5) -> hole (5, 5) -> goal (8, 2)
            if z < 0.5 {
                [0.5 + 9.0 * z, 5.0]
            } else {
                [5.0 + 6.0 * (z - 0.5), 5.0 - 6.0 * (z - 0.5)]
            }
        })
        .collect();
    let mt = t.metrics(&env, &traj);
    let mb = b.metrics(&env, &traj);
    assert_eq!(t.solved(&mt), b.solved(&mb));
    assert_eq!(mt.start_error, mb.start_error);
    assert_eq!(mt.end_error, mb.end_error);
    assert_eq!(mt.clearance, mb.clearance);
    assert_eq!(mt.values.len(), 3);
    assert_eq!(t.value_names(), ["start", "walls", "end"]);
}

#[test]
fn cov_full_matches_the_particle_task_with_a_full_covariance() {
    use crate::optimizer::CovChoice;
    use crate::tasks::particle::ParticleTask;
    let text = format!("cov = \"full\"\n{PARTICLE}");
    let t = DeclaredTask::parse(&text, Path::new("particle.toml")).unwrap();
    assert!(t.optim_config().full_covariance);
    let mut b = ParticleTask::default();
    b.pro.cov = CovChoice::Full;
    assert_eq!(t.optim_config(), b.optim_config());
    // The default stays diagonal, and a bad value names the line.
    let d = DeclaredTask::parse(PARTICLE, Path::new("particle.toml")).unwrap();
    assert!(!d.optim_config().full_covariance);
    let e = DeclaredTask::parse(&format!("cov = \"dense\"\n{PARTICLE}"), Path::new("p.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("p.toml") && e.contains("line 1") && e.contains("dense"),
        "{e}"
    );
}

#[test]
fn dependent_bounds_and_names() {
    let text = PARTICLE
        .replace(
            r#"names = ["xc", "yc", "xg", "yg"]
low = [2.0, 1.0, "xc + 1.5", 0.0]
high = [8.0, 9.0, 10.0, 10.0]"#,
            r#"names = ["xs", "ys", "xc", "yc", "xg", "yg"]
low = [0.0, 0.0, 2.0, 1.0, "xc + 1.5", 0.0]
high = ["xc - 1.5", 10.0, 8.0, 9.0, 10.0, 10.0]"#,
        )
        .replace("point = [0.5, 5.0]", r#"point = ["xs", "ys"]"#)
        .replace(
            r#"env = ["xc", "yc", "xg", "yg"]"#,
            r#"env = ["xc", "yc", 0, 0]"#,
        );
    let t = DeclaredTask::parse(&text, Path::new("free.toml")).unwrap();
    assert_eq!(t.order, vec![1, 2, 0, 3, 4, 5]);
    for i in 0..2000 {
        let e = t.sample_env(&mut crate::rng::stream(0, "env", i));
        assert!(e[0] >= 0.0 && e[0] <= e[2] - 1.5, "{e:?}");
        assert!(e[4] >= e[2] + 1.5 && e[4] <= 10.0, "{e:?}");
        let objs = t.objectives(&e).unwrap();
        assert_eq!(
            objs[0].kind,
            Kind::Start {
                point: vec![e[0], e[1]]
            }
        );
    }
    assert_eq!(t.env_ranges()[0], [0.0, 6.5]);
}

#[test]
fn errors_name_the_field() {
    let bad = |from: &str, to: &str| -> String {
        let text = PARTICLE.replacen(from, to, 1);
        assert_ne!(text, PARTICLE, "{from:?} not found");
        DeclaredTask::parse(&text, Path::new("t.toml"))
            .unwrap_err()
            .to_string()
    };
    let e = bad(r#"point = ["xg", "yg"]"#, r#"point = ["xg", "zg"]"#);
    assert!(
        e.contains("objective[2].point[1]")
            && e.contains("zg")
            && e.contains("known: xc, yc, xg, yg"),
        "{e}"
    );
    let e = bad(r#""xc + 1.5""#, r#""xc * 1.5""#);
    assert!(e.contains("environment.low[2]"), "{e}");
    let e = bad(r#""xc + 1.5""#, r#""xq + 1.5""#);
    assert!(e.contains("environment.low[2]") && e.contains("xq"), "{e}");
    let e = bad(
        "high = [8.0, 9.0, 10.0, 10.0]",
        "high = [8.0, 9.0, 9.0, 10.0]",
    );
    assert!(e.contains("environment.low[2]") && e.contains("9.5"), "{e}");
    let e = bad(
        "high = [8.0, 9.0, 10.0, 10.0]",
        r#"high = ["yc", "xc", 10.0, 10.0]"#,
    );
    assert!(e.contains("circle"), "{e}");
    let e = bad("high = [8.0, 9.0, 10.0, 10.0]", "high = [8.0, 9.0, 10.0]");
    assert!(
        e.contains("environment.high") && e.contains("3 bounds for 4"),
        "{e}"
    );
    let e = bad(
        r#"names = ["xc", "yc", "xg", "yg"]"#,
        r#"names = ["xc", "yc", "xc", "yg"]"#,
    );
    assert!(
        e.contains("environment.names[2]") && e.contains("twice"),
        "{e}"
    );
    let e = bad(
        "success_max = 0.1\n\n[[objective]]\nkind = \"walls\"",
        "success_max = \"a\"\n\n[[objective]]\nkind = \"walls\"",
    );
    assert!(e.contains("objective[0].success_max"), "{e}");
    let e = bad("kind = \"end\"", "kind = \"finish\"");
    assert!(
        e.contains("objective[2].kind") && e.contains("finish"),
        "{e}"
    );
    let e = bad("point = [0.5, 5.0]", "point = [0.5, 5.0, 1.0]");
    assert!(
        e.contains("objective[0].point") && e.contains("expected 2"),
        "{e}"
    );
    let e = bad("dofs = 2", "dofs = 2\nbogus = 1");
    assert!(e.contains("line") && e.contains("bogus"), "{e}");
    let e = bad("beta = 20.0", "beta = -1.0");
    assert!(e.contains("field \"beta\""), "{e}");
    let only = PARTICLE
        .replace("success_max = 0.1\n", "")
        .replace("success_max = 0.0\n", "");
    let e = DeclaredTask::parse(&only, Path::new("t.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("success_max"), "{e}");
    let t = DeclaredTask::parse(PARTICLE, Path::new("t.toml")).unwrap();
    let e = t.objectives(&[1.0, 2.0]).unwrap_err().to_string();
    assert!(e.contains("needs 4 values") && e.contains("got 2"), "{e}");
}
