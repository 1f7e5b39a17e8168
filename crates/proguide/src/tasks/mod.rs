//! Task geometry and task-specific synthetic demonstration sets (docs/tasks.md).
//!
//! - [`arm`]: the 7-DoF arm reaching around a cylinder (paper §5.3; docs/arm.md).
//! - [`fig4`]: the unit-square "trajectory through a window" task (docs/tasks.md).
//! - [`particle`]: the point particle and the moving wall with a hole (docs/tasks.md).
//! - [`beam`]: the beam through a window in a wall (paper §5.1).
//! - [`declared`]: a user's task declared in a TOML file.

pub mod arm;
pub mod beam;
pub mod declared;
pub mod fig4;
pub mod particle;

pub use particle::{min_signed_distance, ParticleEnv};

use crate::error::{Error, Result};
use crate::mapping::{PrompShape, TaskInfo};
use crate::task::Task;

/// The task a model was trained for, rebuilt from the model's record (to
/// score its modes, [`crate::modes`]): the arm (on the built-in iiwa 14,
/// with the model's basis and steps) or a task declared in a file (from the
/// file's text the model carries). `None` for other tasks, which have one
/// mode and need no scoring.
pub fn from_info(info: &TaskInfo, shape: &PrompShape) -> Result<Option<Box<dyn Task>>> {
    if let Some(text) = &info.source {
        let path = std::path::PathBuf::from(format!("{}.toml", info.name));
        let t = declared::DeclaredTask::parse(text, &path)?;
        return Ok(Some(Box::new(t)));
    }
    match info.name.as_str() {
        "arm" => {
            if shape.dofs != 2 {
                return Err(Error::invalid(
                    "task",
                    format!("an arm model has 2 DoFs, this one {}", shape.dofs),
                ));
            }
            let settings = arm::ArmSettings::for_shape(shape);
            Ok(Some(Box::new(arm::ArmTask::new(settings)?)))
        }
        _ => Ok(None),
    }
}
