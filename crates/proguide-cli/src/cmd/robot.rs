//! `proguide robot info|fk|jacobian|rnea|mass|ik`: check a robot model, one
//! JSON object on stdout per call (reference: `docs/robot.md`).

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use proguide::robot::{
    chain_from_urdf_file, tool_offset, BuiltinRobot, Chain, IkConfig, IkSolver, IkTarget,
};
use serde_json::{json, Value};
use std::path::PathBuf;

/// `proguide robot`
#[derive(Args, Debug)]
pub struct RobotArgs {
    #[command(subcommand)]
    pub command: RobotCommand,
}

#[derive(Subcommand, Debug)]
pub enum RobotCommand {
    /// Joint names, position limits and the tip link of the chain.
    Info(ModelArgs),
    /// Tip pose in the base frame at a configuration.
    Fk(QArgs),
    /// Geometric Jacobian at the tip origin (6 x n, linear rows first, base frame).
    Jacobian(QArgs),
    /// Inverse dynamics (RNEA): joint torques for (q, qd, qdd) under gravity (0, 0, -9.81).
    Rnea(RneaArgs),
    /// Joint-space mass matrix (CRBA).
    Mass(QArgs),
    /// Inverse kinematics for a tip (or tool) position with a full orientation or the tool pointing down.
    Ik(IkArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum RobotName {
    /// KUKA LBR iiwa 14 (default tip lbr_iiwa_link_7).
    Iiwa14,
    /// Franka Emika Panda (default tip panda_link8).
    Panda,
}

/// Which robot model: a URDF file or a built-in robot, and the tip link.
#[derive(Args, Debug)]
pub struct ModelArgs {
    /// URDF file describing the robot (instead of --robot).
    #[arg(long, conflicts_with = "robot")]
    pub urdf: Option<PathBuf>,
    /// Built-in robot (its URDF is embedded in the binary).
    #[arg(long, value_enum, default_value_t = RobotName::Iiwa14)]
    pub robot: RobotName,
    /// Tip link of the chain (default: the robot's flange, or the URDF's only end link).
    #[arg(long)]
    pub tip: Option<String>,
}

impl ModelArgs {
    fn chain(&self) -> Result<Chain> {
        match &self.urdf {
            // The library error already names the file and the cause: keep it one line.
            Some(path) => chain_from_urdf_file(path, self.tip.as_deref())
                .map_err(|e| anyhow::anyhow!("--urdf: {e}")),
            None => {
                let r = match self.robot {
                    RobotName::Iiwa14 => BuiltinRobot::Iiwa14,
                    RobotName::Panda => BuiltinRobot::Panda,
                };
                Ok(r.chain(self.tip.as_deref())?)
            }
        }
    }
}

/// A model and one configuration.
#[derive(Args, Debug)]
pub struct QArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Joint positions q1,...,qn (rad or m; required).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub q: Option<Vec<f64>>,
}

/// `proguide robot rnea`
#[derive(Args, Debug)]
pub struct RneaArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Joint positions q1,...,qn (required).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub q: Option<Vec<f64>>,
    /// Joint velocities (required).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub qd: Option<Vec<f64>>,
    /// Joint accelerations (required).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub qdd: Option<Vec<f64>>,
}

/// `proguide robot ik`
#[derive(Args, Debug)]
pub struct IkArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Target position x,y,z of the tool origin in the base frame (m; required).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub position: Option<Vec<f64>>,
    /// Target orientation, a rotation matrix row-major: r11,r12,r13,r21,...,r33.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub rotation: Option<Vec<f64>>,
    /// Point the tool's z axis down (base -z), free to turn about it (instead of --rotation).
    #[arg(long, conflicts_with = "rotation")]
    pub tool_down: bool,
    /// Initial configuration (default: the middle of every joint's range).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub seed_q: Option<Vec<f64>>,
    /// Tool frame this far along the tip's z axis (m; default 0: the tip itself).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub tool_length: f64,
}

/// Print one JSON object on stdout; a closed pipe (e.g. `| head`) is not an error.
fn print(v: Value) -> Result<()> {
    use std::io::Write;
    let mut s = serde_json::to_string_pretty(&v).context("serializing JSON")?;
    s.push('\n');
    match std::io::stdout().lock().write_all(s.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

/// A joint vector flag that must be given and must fit the chain.
fn joint_flag<'a>(chain: &Chain, flag: &str, v: &'a Option<Vec<f64>>) -> Result<&'a [f64]> {
    let Some(v) = v else {
        bail!(
            "{flag}: required: one value per joint ({} for {}), comma-separated",
            chain.dof(),
            chain.name()
        );
    };
    chain.check_joint_vector(flag, v)?;
    Ok(v)
}

fn rows(m: &[Vec<f64>]) -> Value {
    json!(m)
}

pub fn run(a: RobotArgs) -> Result<()> {
    match a.command {
        RobotCommand::Info(m) => {
            let c = m.chain()?;
            print(json!({
                "robot": c.name(),
                "base": c.base_link(),
                "joints": c.joint_names(),
                "lower": finite_or_null(&c.lower()),
                "upper": finite_or_null(&c.upper()),
                "tip": c.tip_link(),
            }))
        }
        RobotCommand::Fk(a) => {
            let c = a.model.chain()?;
            let q = joint_flag(&c, "--q", &a.q)?;
            let p = c.tip_pose(q);
            let r = p.rotation.to_rotation_matrix();
            let rot: Vec<Vec<f64>> = (0..3)
                .map(|i| (0..3).map(|j| r[(i, j)]).collect())
                .collect();
            let t = p.translation.vector;
            print(json!({"position": [t.x, t.y, t.z], "rotation": rows(&rot)}))
        }
        RobotCommand::Jacobian(a) => {
            let c = a.model.chain()?;
            let q = joint_flag(&c, "--q", &a.q)?;
            let j = c.jacobian(q);
            let m: Vec<Vec<f64>> = (0..6)
                .map(|i| (0..c.dof()).map(|k| j[(i, k)]).collect())
                .collect();
            print(json!({"jacobian": rows(&m)}))
        }
        RobotCommand::Rnea(a) => {
            let c = a.model.chain()?;
            let q = joint_flag(&c, "--q", &a.q)?;
            let qd = joint_flag(&c, "--qd", &a.qd)?;
            let qdd = joint_flag(&c, "--qdd", &a.qdd)?;
            let mut tau = vec![0.0; c.dof()];
            c.rnea(q, qd, qdd, &mut tau);
            print(json!({"tau": tau}))
        }
        RobotCommand::Mass(a) => {
            let c = a.model.chain()?;
            let q = joint_flag(&c, "--q", &a.q)?;
            let m = c.mass_matrix(q);
            let n = c.dof();
            let rows_: Vec<Vec<f64>> = (0..n)
                .map(|i| (0..n).map(|k| m[(i, k)]).collect())
                .collect();
            print(json!({"mass": rows(&rows_)}))
        }
        RobotCommand::Ik(a) => ik(a),
    }
}

/// Infinite limits (continuous joints) as JSON null.
fn finite_or_null(v: &[f64]) -> Value {
    Value::Array(
        v.iter()
            .map(|x| if x.is_finite() { json!(x) } else { Value::Null })
            .collect(),
    )
}

fn ik(a: IkArgs) -> Result<()> {
    let c = a.model.chain()?;
    let Some(position) = &a.position else {
        bail!("--position: required: the target x,y,z in the base frame (m)");
    };
    if position.len() != 3 {
        bail!(
            "--position: expected 3 values x,y,z, got {}",
            position.len()
        );
    }
    proguide::error::check_finite("--position", position)?;
    if !a.tool_length.is_finite() {
        bail!("--tool-length: must be finite, got {}", a.tool_length);
    }
    let p = Vector3::new(position[0], position[1], position[2]);
    let target = match &a.rotation {
        Some(r) => {
            if r.len() != 9 {
                bail!("--rotation: expected 9 values r11,...,r33 (row-major), got {}", r.len());
            }
            proguide::error::check_finite("--rotation", r)?;
            let m = Matrix3::from_row_slice(r);
            let ortho = (m * m.transpose() - Matrix3::identity()).abs().max();
            if ortho > 1e-6 || (m.determinant() - 1.0).abs() > 1e-6 {
                bail!("--rotation: not a rotation matrix (orthonormal with determinant 1 to 1e-6)");
            }
            let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m));
            IkTarget::Pose(Isometry3::from_parts(Translation3::from(p), rot))
        }
        None if a.tool_down => IkTarget::ToolDown(p),
        None => bail!("--rotation or --tool-down: give the target orientation (a rotation matrix) or point the tool down"),
    };
    let seed: Vec<f64> = match &a.seed_q {
        Some(_) => joint_flag(&c, "--seed-q", &a.seed_q)?.to_vec(),
        None => c.joints().iter().map(|j| j.limits.middle()).collect(),
    };
    let solver = IkSolver::new(&c, tool_offset(a.tool_length), IkConfig::default())?;
    let sol = solver.solve(&target, &seed);
    if !sol.report.converged {
        eprintln!(
            "warning: IK did not converge in {} iterations (position error {:.3e} m, rotation error {:.3e} rad)",
            sol.report.iterations, sol.report.position_error, sol.report.rotation_error
        );
    }
    print(json!({
        "q": sol.q,
        "position_error": sol.report.position_error,
        "rotation_error": sol.report.rotation_error,
        "iterations": sol.report.iterations,
        "converged": sol.report.converged,
    }))
}
