//! Building a [`Chain`] from a URDF description (parsed with `urdf-rs`).
//!
//! The chain runs from the root link (the one link that is no joint's child)
//! to the requested tip link. Visual and collision geometry is ignored.
//! Fixed joints are folded: their transform into the next movable joint's
//! origin (or the tip offset), their child link's inertia into the body
//! before them. Links off the base-to-tip path (e.g. a gripper's fingers when
//! the tip is the flange) are not part of the model: choose a deeper tip to
//! include them. URDF `<dynamics>` damping and friction are ignored.

use super::chain::{Chain, ChainLink, Inertia, Joint, JointKind, Limits};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;
use std::path::Path;

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    // URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll), which is nalgebra's convention.
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

fn inertia(l: &urdf_rs::Link) -> Inertia {
    let i = &l.inertial.inertia;
    let local = Inertia {
        mass: l.inertial.mass.value,
        com: Vector3::zeros(),
        inertia: Matrix3::new(
            i.ixx, i.ixy, i.ixz, //
            i.ixy, i.iyy, i.iyz, //
            i.ixz, i.iyz, i.izz,
        ),
    };
    local.transformed(&pose(&l.inertial.origin))
}

/// Which link is the tip when none is named: the only leaf, if there is one.
fn default_tip(robot: &urdf_rs::Robot, source: &str) -> Result<String> {
    let parents: std::collections::HashSet<&str> = robot
        .joints
        .iter()
        .map(|j| j.parent.link.as_str())
        .collect();
    let leaves: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parents.contains(n))
        .collect();
    match leaves.as_slice() {
        [one] => Ok(one.to_string()),
        _ => Err(Error::invalid(
            "--tip",
            format!(
                "{source} has several end links; name the tip, one of: {}",
                leaves.join(", ")
            ),
        )),
    }
}

/// Build the chain from URDF text. `source` names the text in errors (a file
/// path or a built-in robot name); `tip` defaults to the only leaf link.
pub fn chain_from_urdf_str(text: &str, tip: Option<&str>, source: &str) -> Result<Chain> {
    let robot = urdf_rs::read_from_string(text)
        .map_err(|e| Error::parse(source, "URDF", e.to_string().replace('\n', " ")))?;
    chain_from_robot(&robot, tip, source)
}

/// Build the chain from a URDF file.
pub fn chain_from_urdf_file(path: &Path, tip: Option<&str>) -> Result<Chain> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    chain_from_urdf_str(&text, tip, &path.display().to_string())
}

/// Build the chain from a parsed URDF robot.
pub fn chain_from_robot(robot: &urdf_rs::Robot, tip: Option<&str>, source: &str) -> Result<Chain> {
    let bad = |msg: String| Error::parse(source, "URDF", msg);
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    if links.is_empty() {
        return Err(bad("no links".into()));
    }
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        for end in [&j.parent.link, &j.child.link] {
            if !links.contains_key(end.as_str()) {
                return Err(bad(format!(
                    "joint \"{}\" refers to the unknown link \"{end}\"",
                    j.name
                )));
            }
        }
        if parent_joint.insert(j.child.link.as_str(), j).is_some() {
            return Err(bad(format!(
                "link \"{}\" is the child of more than one joint",
                j.child.link
            )));
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parent_joint.contains_key(n))
        .collect();
    if roots.len() != 1 {
        return Err(bad(format!(
            "expected one root link, found {}: {}",
            roots.len(),
            roots.join(", ")
        )));
    }
    let tip = match tip {
        Some(t) => t.to_string(),
        None => default_tip(robot, source)?,
    };
    if !links.contains_key(tip.as_str()) {
        let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        return Err(Error::invalid(
            "--tip",
            format!(
                "link \"{tip}\" not found in {source}; links: {}",
                names.join(", ")
            ),
        ));
    }
    // Walk from the tip up to the root.
    let mut path: Vec<&urdf_rs::Joint> = Vec::new();
    let mut at = tip.as_str();
    while let Some(j) = parent_joint.get(at) {
        if path.len() > robot.joints.len() {
            return Err(bad("the joints form a cycle".into()));
        }
        path.push(j);
        at = j.parent.link.as_str();
    }
    path.reverse();
    let base = at.to_string();

    let mut joints: Vec<Joint> = Vec::new();
    let mut chain_links: Vec<ChainLink> = vec![ChainLink {
        name: base.clone(),
        body: 0,
        offset: Isometry3::identity(),
    }];
    // Transform from the current body's frame to the frame of the link reached so far.
    let mut acc = Isometry3::identity();
    for j in path {
        let origin = acc * pose(&j.origin);
        let child = links[j.child.link.as_str()];
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => None,
            urdf_rs::JointType::Revolute => Some(JointKind::Revolute),
            urdf_rs::JointType::Continuous => Some(JointKind::Continuous),
            urdf_rs::JointType::Prismatic => Some(JointKind::Prismatic),
            ref other => {
                return Err(bad(format!(
                    "joint \"{}\" is of type {other:?}; only revolute, continuous, prismatic and fixed joints are supported",
                    j.name
                )))
            }
        };
        let Some(kind) = kind else {
            // Fixed: the child link is rigidly part of the current body.
            acc = origin;
            if let Some(last) = joints.last_mut() {
                last.inertia = last.inertia.combined(&inertia(child).transformed(&acc));
            }
            chain_links.push(ChainLink {
                name: child.name.clone(),
                body: joints.len(),
                offset: acc,
            });
            continue;
        };
        if j.mimic.is_some() {
            return Err(bad(format!(
                "joint \"{}\" mimics another joint; mimic joints on the chain are not supported",
                j.name
            )));
        }
        let axis = Vector3::from(j.axis.xyz.0);
        if !(axis.norm() > 1e-12) || !axis.iter().all(|v| v.is_finite()) {
            return Err(bad(format!("joint \"{}\" has a zero axis", j.name)));
        }
        let l = &j.limit;
        let (lower, upper) = if kind == JointKind::Continuous {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (l.lower, l.upper)
        };
        let positive_or_inf = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            axis: Unit::new_normalize(axis),
            origin,
            limits: Limits {
                lower,
                upper,
                velocity: positive_or_inf(l.velocity),
                effort: positive_or_inf(l.effort),
            },
            link: child.name.clone(),
            inertia: inertia(child),
        });
        acc = Isometry3::identity();
        chain_links.push(ChainLink {
            name: child.name.clone(),
            body: joints.len(),
            offset: acc,
        });
    }
    Chain::new(robot.name.clone(), base, tip, joints, acc, chain_links).map_err(|e| match e {
        Error::Invalid { field, message } if field == "robot" => Error::invalid("--tip", message),
        Error::Invalid { field, message } => bad(format!("{field}: {message}")),
        other => other,
    })
}
