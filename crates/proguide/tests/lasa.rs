//! ProMPs on real human demonstrations: the LASA handwriting data set
//! (`data/lasa/`, vendored in the repository, 7 demonstrations x 1000 samples x 2 DoFs per
//! shape, coordinates in mm-ish units spanning about 50-100).
//!
//! Reconstruction error: for each demonstration, its own ridge weights
//! (docs/math.md, `lambda = 1e-6`, default width `0.7 / (N - 1)`) give a
//! trajectory that is compared with the demonstration resampled to `T = 100`.
//! The error of a shape is the largest Euclidean distance over all steps and
//! all 7 demonstrations, divided by the diagonal of the bounding box of all
//! its demonstrations. Measured maxima (relative to the diagonal):
//!
//! | shape    | N = 10 | N = 15 | N = 20 | N = 25 | N = 30 |
//! |----------|--------|--------|--------|--------|--------|
//! | Angle    | 0.0230 | 0.0086 | 0.0047 | 0.0036 | 0.0017 |
//! | CShape   | 0.0197 | 0.0057 | 0.0035 | 0.0023 | 0.0017 |
//! | GShape   | 0.0218 | 0.0130 | 0.0062 | 0.0044 | 0.0032 |
//! | Sshape   | 0.0344 | 0.0136 | 0.0051 | 0.0029 | 0.0020 |
//! | WShape   | 0.0280 | 0.0174 | 0.0080 | 0.0039 | 0.0029 |
//! | heee     | 0.0221 | 0.0138 | 0.0069 | 0.0036 | 0.0023 |
//! | **max**  | 0.0344 | 0.0174 | 0.0080 | 0.0044 | 0.0032 |
//!
//! (Bounding-box diagonals 58.6-70.7, so at `N = 10` the worst point is
//! about 2.4 units off, at `N = 30` about 0.2.)
//!
//! The bounds in [`MAX_REL_ERROR`] sit a little above the worst case over
//! these shapes for each `N`.

use proguide::io::read_demos;
use proguide::promp::{fit_weights, trajectory_from_design};
use proguide::{FitConfig, ProMp};
use std::path::PathBuf;

const SHAPES: [&str; 6] = ["Angle", "CShape", "GShape", "Sshape", "WShape", "heee"];
const BASES: [usize; 5] = [10, 15, 20, 25, 30];
const STEPS: usize = 100;

fn lasa(shape: &str) -> proguide::io::DemoSet {
    let path = PathBuf::from(format!(
        "{}/../../data/lasa/{shape}.csv",
        env!("CARGO_MANIFEST_DIR")
    ));
    assert!(
        path.exists(),
        "LASA data missing: {} does not exist",
        path.display()
    );
    read_demos(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
}

/// Diagonal of the bounding box of every sample of every demonstration.
fn extent(set: &proguide::io::DemoSet) -> f64 {
    let d = set.dof_names.len();
    let mut lo = vec![f64::INFINITY; d];
    let mut hi = vec![f64::NEG_INFINITY; d];
    for demo in &set.demos {
        for p in demo.points.chunks(d) {
            for k in 0..d {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    lo.iter()
        .zip(&hi)
        .map(|(a, b)| (b - a).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Largest reconstruction error over steps and demonstrations, relative to the extent.
fn reconstruction_error(set: &proguide::io::DemoSet, n: usize) -> f64 {
    let config = FitConfig {
        basis: n,
        steps: STEPS,
        ..FitConfig::default()
    };
    let (fitter, ws) = fit_weights(&set.demos, &config).unwrap();
    let d = set.dof_names.len();
    let mut worst = 0.0f64;
    for (demo, w) in set.demos.iter().zip(&ws) {
        let target = demo.resample(STEPS).unwrap();
        let rec = trajectory_from_design(fitter.design(), STEPS, n, d, w);
        for (a, b) in target.chunks(d).zip(rec.chunks(d)) {
            let e = a
                .iter()
                .zip(b)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
                .sqrt();
            worst = worst.max(e);
        }
    }
    worst / extent(set)
}

/// Bound on the relative reconstruction error for each `N` in [`BASES`]
/// (measured worst case over [`SHAPES`] plus about 15 %).
const MAX_REL_ERROR: [f64; 5] = [0.040, 0.020, 0.0095, 0.0052, 0.0037];

#[test]
fn lasa_reconstruction_error_is_bounded_and_decreases_with_n() {
    for shape in SHAPES {
        let set = lasa(shape);
        assert_eq!(set.demos.len(), 7, "{shape}");
        let errs: Vec<f64> = BASES
            .iter()
            .map(|&n| reconstruction_error(&set, n))
            .collect();
        for ((&n, &e), &bound) in BASES.iter().zip(&errs).zip(&MAX_REL_ERROR) {
            assert!(
                e <= bound,
                "{shape}, N = {n}: relative reconstruction error {e:.4} exceeds {bound}"
            );
        }
        for k in 1..errs.len() {
            assert!(
                errs[k] <= 1.05 * errs[k - 1],
                "{shape}: error grows from N = {} ({:.4}) to N = {} ({:.4})",
                BASES[k - 1],
                errs[k - 1],
                BASES[k],
                errs[k]
            );
        }
    }
}

/// The fitted ProMP's mean trajectory at phase `z` (evaluated exactly there).
fn mean_at(p: &ProMp, z: f64) -> Vec<f64> {
    let a = p.basis().activations(z);
    let n = p.basis().n();
    (0..p.dofs())
        .map(|d| {
            a.iter()
                .zip(&p.weights().mean[d * n..(d + 1) * n])
                .map(|(x, w)| x * w)
                .sum()
        })
        .collect()
}

/// Per-DoF variance of the ProMP at phase `z`: `phi^T Sigma_dd phi`.
fn var_at(p: &ProMp, z: f64) -> Vec<f64> {
    let a = p.basis().activations(z);
    let n = p.basis().n();
    let w = p.num_weights();
    let cov = p.weights().full_cov();
    (0..p.dofs())
        .map(|d| {
            let mut v = 0.0;
            for i in 0..n {
                for j in 0..n {
                    v += a[i] * cov[(d * n + i) * w + d * n + j] * a[j];
                }
            }
            v
        })
        .collect()
}

#[test]
fn lasa_conditioning_passes_through_via_points() {
    let phases = [0.3, 0.7];
    for shape in SHAPES {
        let set = lasa(shape);
        let config = FitConfig {
            basis: 10,
            steps: STEPS,
            ..FitConfig::default()
        };
        let p = ProMp::fit(&set.demos, Some(set.dof_names.clone()), &config).unwrap();
        // Resampling to 11 steps puts samples exactly at phases 0.3 and 0.7.
        let rows: Vec<Vec<f64>> = set.demos.iter().map(|d| d.resample(11).unwrap()).collect();
        let at = |r: &Vec<f64>, z: f64| {
            let t = (z * 10.0_f64).round() as usize;
            r[t * 2..t * 2 + 2].to_vec()
        };
        // Two targets: the mean demonstration's point, and demonstration 3's
        // point (a point of the distribution away from its mean).
        let mean_pt = |z: f64| {
            let mut m = vec![0.0; 2];
            for r in &rows {
                for (a, b) in m.iter_mut().zip(at(r, z)) {
                    *a += b / rows.len() as f64;
                }
            }
            m
        };
        for (label, target) in [
            ("mean demo", phases.map(mean_pt)),
            ("demo 3", phases.map(|z| at(&rows[3], z))),
        ] {
            let via: Vec<(f64, Vec<f64>)> = phases.iter().copied().zip(target.clone()).collect();
            let c = p.condition_many(&via, None).unwrap();
            for (z, y) in &via {
                let m = mean_at(&c, *z);
                let err = m
                    .iter()
                    .zip(y)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
                    .sqrt();
                assert!(
                    err <= 1e-3,
                    "{shape}, {label}: conditioned mean at phase {z} is {m:?}, target {y:?} (error {err:.2e})"
                );
            }
            // The variance at the via points shrinks to about the
            // observation variance (1e-6).
            for (z, _) in &via {
                let (before, after) = (var_at(&p, *z), var_at(&c, *z));
                for k in 0..2 {
                    assert!(
                        after[k] <= before[k] && after[k] < 1e-5,
                        "{shape}, {label}: variance at phase {z}, DoF {k}: {} -> {}",
                        before[k],
                        after[k]
                    );
                }
            }
        }
    }
}
